"""Where episodes run: ``local`` (this machine's cores, worker processes) or ``ray`` (a Ray cluster,
see :mod:`pilepick.bench.ray_backend`). Both run :class:`~pilepick.bench.episode.EpisodeTask` s on
workers that each keep one env (:class:`~pilepick.bench.episode.EpisodeWorker`) and yield each
task with its row, or its failure after one retry, as it finishes (in no particular order).

Local workers are started with "spawn"; start them before the calling process renders anything
(a process holding an OpenGL context can hang its children on start).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Iterator, Sequence
from typing import Protocol

from pilepick.bench.episode import EpisodeFailure, EpisodeRow, EpisodeTask, EpisodeWorker
from pilepick.core.errors import InvalidArgumentError, UnknownNameError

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


def _work(task: EpisodeTask) -> tuple[EpisodeTask, EpisodeRow | EpisodeFailure]:
    return task, _WORKER.run(task)


class LocalBackend:
    """Worker processes on this machine (``workers`` of them, default: all cores; 1: in this process)."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and workers < 1:
            raise InvalidArgumentError(f"workers {workers} must be >= 1")
        self.workers = workers or os.cpu_count() or 1

    def run(self, tasks: Sequence[EpisodeTask]) -> Iterator[tuple[EpisodeTask, EpisodeRow | EpisodeFailure]]:
        if self.workers <= 1 or len(tasks) <= 1:
            yield from map(_work, tasks)
            return
        with mp.get_context("spawn").Pool(min(self.workers, len(tasks))) as pool:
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
