"""Run a benchmark: every episode of a :class:`~pilepick.bench.episode.BenchConfig` on a backend
(this machine's cores, ``local``, or a Ray cluster, ``ray``; see :mod:`pilepick.bench.backends`),
with a progress bar, the episodes that failed twice collected and reported together.

Episode ``i`` of every policy resets the environment with seed ``seed + i``, so all policies
face the same piles and targets, and every backend gives the same rows (all but the timings).
Local workers are started with "spawn"; start them before the calling process renders anything
(a process holding an OpenGL context can hang its children on start).
"""

from __future__ import annotations

from collections.abc import Callable

from tqdm import tqdm

from pilepick.bench.backends import Backend, make_backend
from pilepick.bench.episode import BenchConfig, EpisodeFailure, EpisodeRow, EpisodeTask, episode_tasks
from pilepick.core.errors import EpisodeFailedError

__all__ = ["FAILURES_NAMED", "run_benchmark", "run_tasks"]


def run_tasks(tasks: list[EpisodeTask], backend: Backend, progress: bool = True,
              on_row: Callable[[EpisodeTask, EpisodeRow], None] | None = None) -> list[EpisodeRow]:
    """Run ``tasks`` on ``backend`` with a progress bar; rows in the order of ``tasks``.

    Args:
        on_row: Called with each task and its row as they arrive (e.g. to save finished sweep cells).

    Raises:
        EpisodeFailedError: after every other task finished, naming each task that failed twice
            (policy, episode, seed and the last error).
    """
    rows: dict[EpisodeTask, EpisodeRow] = {}
    failures: list[EpisodeFailure] = []
    bar = tqdm(total=len(tasks), desc=f"episodes ({backend.name})", unit="ep", disable=not progress)
    try:
        for task, result in backend.run(tasks):
            bar.update()
            if isinstance(result, EpisodeFailure):
                failures.append(result)
                bar.set_postfix_str(f"{task.policy} seed {task.seed}: FAILED")
                continue
            rows[task] = result
            bar.set_postfix_str(f"{task.policy} ep {task.episode}: {'ok' if result.scores['success'] else 'fail'}")
            if on_row is not None:
                on_row(task, result)
    finally:
        bar.close()
    if failures:
        raise EpisodeFailedError(_failures_message(failures, len(tasks)))
    return [rows[t] for t in tasks]


#: Failed episodes :class:`EpisodeFailedError`'s message describes one by one; it counts the rest.
FAILURES_NAMED = 5


def _failures_message(failures: list[EpisodeFailure], total: int) -> str:
    """The first :data:`FAILURES_NAMED` failures in full, then how many more and with which errors
    (one broken setting fails every episode the same way: 80 copies of one message help nobody)."""
    named = "; ".join(f.describe() for f in failures[:FAILURES_NAMED])
    message = f"{len(failures)} of {total} episodes failed twice (first run and one retry): {named}"
    rest = failures[FAILURES_NAMED:]
    if rest:
        seeds = ", ".join(str(f.task.seed) for f in rest[:20]) + (" ..." if len(rest) > 20 else "")
        same = sum(f.error == failures[0].error for f in rest)
        message += (f"; and {len(rest)} more (seeds {seeds}), {same} of them with the first one's error")
    return message


def run_benchmark(config: BenchConfig, progress: bool = True, backend: str = "local",
                  address: str | None = None) -> list[EpisodeRow]:
    """All episodes of all policies, sorted by (policy order, episode).

    Args:
        backend: ``local`` (``config.workers`` processes, default all cores) or ``ray``.
        address: Ray cluster address (see :mod:`pilepick.bench.ray_backend`); None: a local instance.
    """
    with make_backend(backend, workers=config.workers, address=address) as runner:
        return run_tasks(episode_tasks(config), runner, progress)
