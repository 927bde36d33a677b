"""Connecting to a Ray cluster and an in-order map on Ray actors, shared by the benchmark and the
dataset builders (``ray`` is an
optional dependency, imported only here and only when a Ray backend is used).

Addresses: None starts a Ray instance on this machine, or uses the one this process already
started (``ray.init``); ``auto`` joins the cluster started on this machine with
``ray start --head``; ``HOST:PORT`` a head node's GCS port (default 6379); ``ray://HOST:PORT`` a
head node's Ray Client server (default 10001). A ``HOST:PORT`` where nothing answers raises
:class:`~pilepick.core.errors.ClusterUnreachableError` within :data:`CONNECT_TIMEOUT_S` seconds,
before Ray's own (much longer) retries.
"""

from __future__ import annotations

import logging
import socket
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from pilepick.core.errors import ClusterUnreachableError, InvalidArgumentError

__all__ = ["CONNECT_TIMEOUT_S", "OrderedActorMap", "check_reachable", "connect"]

#: Seconds to wait for a TCP answer from a cluster address.
CONNECT_TIMEOUT_S = 3.0


def _host_port(address: str) -> tuple[str, int]:
    """(host, port) of ``HOST[:PORT]`` or ``ray://HOST[:PORT]``."""
    client = address.startswith("ray://")
    rest = address[len("ray://"):] if client else address
    host, _, port = rest.rpartition(":") if ":" in rest else (rest, "", "")
    default = 10001 if client else 6379
    if not host or (port and not port.isdigit()):
        raise InvalidArgumentError(f"cluster address {address!r} must be 'auto', HOST:PORT or ray://HOST:PORT")
    return host.strip("[]"), int(port) if port else default


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise ClusterUnreachableError unless something accepts a TCP connection at ``address``."""
    host, port = _host_port(address)
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        raise ClusterUnreachableError(
            f"no Ray cluster answers at {address!r} ({host}:{port}: {exc}); start one with `ray start --head` "
            "and pass its address (or --address auto on the head node)") from exc


def connect(address: str | None, num_cpus: int | None = None) -> bool:
    """Connect this process to Ray; True when it started a local instance (to shut down later).

    Args:
        num_cpus: CPUs of a local instance (None: all); ignored when joining a cluster.
    """
    import ray

    if address not in (None, "auto"):
        check_reachable(address)
    if ray.is_initialized():
        return False
    if address is None:
        ray.init(num_cpus=num_cpus, include_dashboard=False, logging_level=logging.WARNING)
        return True
    try:
        ray.init(address=address, logging_level=logging.WARNING)
    except (ConnectionError, RuntimeError) as exc:
        raise ClusterUnreachableError(f"cannot join the Ray cluster at {address!r}: {exc}") from exc
    return False


class _Holder:
    """A Ray actor's state: the object ``factory()`` made, whose ``method`` each task calls."""

    def __init__(self, factory: Callable[[], Any], method: str) -> None:
        self._state = factory()
        self._method = method

    def call(self, item: Any) -> Any:
        return getattr(self._state, self._method)(item)


class ActorOwner:
    """Owns Ray actors (``_actors``) and, when it started Ray itself (``_started``), the Ray
    instance: :meth:`close` (or leaving a ``with`` block) kills the actors and stops that instance."""

    _actors: list[Any]
    _started: bool

    def close(self) -> None:
        import ray

        for actor in self._actors:
            ray.kill(actor)
        self._actors = []
        if self._started:
            ray.shutdown()
            self._started = False

    def __enter__(self):  # -> Self
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class OrderedActorMap(ActorOwner):
    """``factory().method(item)`` for many items on Ray actors, the results in the items' order.

    Each of ``workers`` actors (one CPU each; None: every CPU of the cluster) builds its state once
    with ``factory`` (pickled: a class or a ``functools.partial`` of one, importable on the
    workers) and reuses it for every item. Up to :attr:`in_flight` items per actor run ahead of
    the one being returned. A task that raises is retried once, on the next actor; a second
    failure raises (Ray's error wraps the original exception, and is an instance of its type).
    """

    in_flight = 2

    def __init__(self, factory: Callable[[], Any], method: str, workers: int | None = None,
                 address: str | None = None) -> None:
        import ray

        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise InvalidArgumentError(f"workers {workers!r} must be an int >= 1")
        self._actors: list = []
        self._started = connect(address, workers)
        cpus = int(ray.cluster_resources().get("CPU", 0))
        if cpus < 1:
            self.close()
            raise InvalidArgumentError(f"the Ray cluster at {address or 'local'} has no CPUs for actors")
        actor = ray.remote(num_cpus=1)(_Holder)
        self._actors = [actor.remote(factory, method) for _ in range(min(workers or cpus, cpus))]

    def map(self, items: Sequence[Any]) -> Iterator[Any]:
        """The results of ``items``, in order."""
        import ray
        from ray.exceptions import RayError

        todo = deque(enumerate(items))
        pending: deque = deque()

        def submit(k: int, item: Any, attempt: int = 0) -> None:
            actor = self._actors[(k + attempt) % len(self._actors)]
            pending.append((k, item, attempt, actor.call.remote(item)))

        while todo or pending:
            while todo and len(pending) < self.in_flight * len(self._actors):
                submit(*todo.popleft())
            k, item, attempt, ref = pending.popleft()
            try:
                result = ray.get(ref)
            except RayError:
                if attempt >= 1:
                    raise
                submit(k, item, attempt + 1)  # retried once, on the next actor ...
                pending.rotate(1)  # ... and still the next result to return
                continue
            yield result
