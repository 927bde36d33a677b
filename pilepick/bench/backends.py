"""Where episodes run: ``local`` (this machine's cores, worker processes) or ``ray`` (a Ray cluster,
see :mod:`pilepick.bench.ray_backend`). Both run :class:`~pilepick.bench.episode.EpisodeTask` s on
workers that each keep one env (:class:`~pilepick.bench.episode.EpisodeWorker`) and yield each
task with its row, or its failure after one retry, as it finishes (in no particular order).

Local workers are started with "spawn"; start them before the calling process renders anything
(a process holding an OpenGL context can hang its children on start).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
import threading
from collections.abc import Iterator, Sequence
from typing import Protocol

from pilepick.bench.episode import EpisodeFailure, EpisodeRow, EpisodeTask, EpisodeWorker
from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.core.limits import available_cores, check_workers

__all__ = ["BACKENDS", "Backend", "LocalBackend", "make_backend"]

#: Backend names.
BACKENDS = ("local", "ray")


class Backend(Protocol):
    """Runs episode tasks; a context manager (``close`` ends its workers)."""

    name: str

    def run(self, tasks: Sequence[EpisodeTask]) -> Iterator[tuple[EpisodeTask, EpisodeRow | EpisodeFailure]]: ...

    def close(self) -> None: ...

    def __enter__(self) -> Backend: ...

    def __exit__(self, *exc: object) -> None: ...


# The worker of a local worker process (or of the calling process when there is one worker).
_WORKER = EpisodeWorker()


def _ignore_sigint() -> None:
    """Worker processes leave Ctrl-C to the caller, which stops them: a terminal's SIGINT reaches
    every process of its group, and each worker would print its own KeyboardInterrupt traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """Ignore SIGINT while worker processes start, so that they inherit it ignored from their very
    start (Python keeps an ignored SIGINT ignored): a Ctrl-C while a worker still imports its
    modules, before :func:`_ignore_sigint` runs there, gives no traceback either. A no-op outside
    the main thread, where signal handlers cannot be set."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _work(task: EpisodeTask) -> tuple[EpisodeTask, EpisodeRow | EpisodeFailure]:
    return task, _WORKER.run(task)


class LocalBackend:
    """Worker processes on this machine (``workers`` of them, default: all cores; 1: in this process).

    At most :func:`~pilepick.core.limits.available_cores` workers. On Ctrl-C the workers are
    stopped and the caller gets the KeyboardInterrupt (the workers ignore SIGINT).
    """

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and workers < 1:
            raise InvalidArgumentError(f"workers {workers} must be >= 1")
        check_workers("workers", workers)
        self.workers = workers or available_cores()

    def run(self, tasks: Sequence[EpisodeTask]) -> Iterator[tuple[EpisodeTask, EpisodeRow | EpisodeFailure]]:
        if self.workers <= 1 or len(tasks) <= 1:
            yield from map(_work, tasks)
            return
        with _children_ignore_sigint():
            pool = mp.get_context("spawn").Pool(min(self.workers, len(tasks)), initializer=_ignore_sigint)
        with pool:
            yield from pool.imap_unordered(_work, tasks)

    def close(self) -> None:
        _WORKER.close()

    def __enter__(self) -> LocalBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_backend(name: str, workers: int | None = None, address: str | None = None) -> Backend:
    """A backend by name.

    Args:
        workers: Worker processes or actors (None: all cores of the machine or cluster).
        address: Ray only: a cluster (``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``); None starts
            a Ray instance on this machine (or uses the one this process already started).
    """
    if name == "local":
        if address is not None:
            raise InvalidArgumentError(f"address {address!r} is only used by the ray backend, not local")
        return LocalBackend(workers)
    if name == "ray":
        try:
            from pilepick.bench.ray_backend import RayBackend
        except ImportError as exc:
            raise InvalidArgumentError(f"the ray backend needs the ray package ({exc}); "
                                       "install it with pip install -e \".[ray]\"") from exc
        return RayBackend(workers=workers, address=address)
    raise UnknownNameError(f"unknown backend {name!r}; expected one of {list(BACKENDS)}")
