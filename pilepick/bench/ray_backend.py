"""The ``ray`` backend: episodes as Ray tasks on worker actors that each keep one env.

Each actor (one CPU) holds an :class:`~pilepick.bench.episode.EpisodeWorker`, so an actor builds
its env once and reuses it for every episode of the same config; the driver keeps two tasks in
flight per actor so an actor never waits for the next one. An episode that raises is retried once
inside the actor on a fresh env; an actor that dies (its process crashed) is replaced and its tasks
resubmitted once. What still fails comes back as an
:class:`~pilepick.bench.episode.EpisodeFailure` naming its seed. Ray workers are fresh processes
(not forks of the caller), so they never inherit an OpenGL context.

Addresses: None starts a Ray instance on this machine (with ``workers`` CPUs) for the run and
stops it afterwards, or uses the one this process already started (``ray.init``); ``auto`` joins
the cluster started on this machine with ``ray start --head``; ``HOST:PORT`` a head node's GCS
port (default 6379); ``ray://HOST:PORT`` a head node's Ray Client server (default 10001). A
``HOST:PORT`` where nothing answers raises :class:`~pilepick.core.errors.ClusterUnreachableError`
within :data:`~pilepick.core.cluster.CONNECT_TIMEOUT_S` seconds, before Ray's own (much longer) retries.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import ray
from ray.exceptions import RayActorError, RayError

from pilepick.bench.episode import EpisodeFailure, EpisodeRow, EpisodeTask, EpisodeWorker
from pilepick.core.cluster import CONNECT_TIMEOUT_S, ActorOwner, check_reachable, connect
from pilepick.core.errors import InvalidArgumentError

__all__ = ["RayBackend"]

#: Tasks in flight per actor (the next one waits in the actor's queue).
IN_FLIGHT = 2


@dataclass
class _Submitted:
    task: EpisodeTask
    slot: int
    actor: object
    attempts: int


class RayBackend(ActorOwner):
    """Episode tasks on Ray actors.

    Args:
        workers: Actors (one CPU each); None: every CPU of the cluster. At most the cluster's CPUs.
        address: See the module docstring.
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        if workers is not None and workers < 1:
            raise InvalidArgumentError(f"workers {workers} must be >= 1")
        self._started = connect(address, workers)
        cpus = int(ray.cluster_resources().get("CPU", 0))
        if cpus < 1:
            self.close()
            raise InvalidArgumentError(f"the Ray cluster at {address or 'local'} has no CPUs for episode actors")
        self.workers = min(workers or cpus, cpus)
        self._actor_class = ray.remote(num_cpus=1)(EpisodeWorker)
        self._actors: list = []

    def _actor(self, slot: int):  # -> ray.actor.ActorHandle
        while len(self._actors) <= slot:
            self._actors.append(self._actor_class.remote())
        return self._actors[slot]

    def _replace(self, slot: int, dead: object) -> None:
        if self._actors[slot] is dead:
            ray.kill(dead)
            self._actors[slot] = self._actor_class.remote()

    def run(self, tasks: Sequence[EpisodeTask]) -> Iterator[tuple[EpisodeTask, EpisodeRow | EpisodeFailure]]:
        queue = list(reversed(tasks))
        pending: dict = {}

        def submit(slot: int, task: EpisodeTask, attempts: int = 0) -> None:
            actor = self._actor(slot)
            pending[actor.run.remote(task)] = _Submitted(task, slot, actor, attempts)

        for slot in range(min(self.workers, len(tasks))):
            for _ in range(IN_FLIGHT):
                if queue:
                    submit(slot, queue.pop())
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            done = pending.pop(ref)
            try:
                result = ray.get(ref)
            except RayActorError as exc:  # the actor's process died: a fresh actor, one more try
                self._replace(done.slot, done.actor)
                if done.attempts + 1 < EpisodeWorker.ATTEMPTS:
                    submit(done.slot, done.task, done.attempts + 1)
                    continue
                result = EpisodeFailure(task=done.task, attempts=done.attempts + 1, error=str(exc))
            except RayError as exc:  # e.g. the task's arguments or result could not be moved
                result = EpisodeFailure(task=done.task, attempts=1, error=str(exc))
            if queue:
                submit(done.slot, queue.pop())
            yield done.task, result
