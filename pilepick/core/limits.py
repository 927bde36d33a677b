"""Bounds on the resources a command may ask for: threads, workers, episodes, scenes, batch size.

Every bound lives here, with the reason it has, so that each layer refuses the same values with
the same words. A refused value raises :class:`~pilepick.core.errors.InvalidArgumentError`
whose message names the value, the bound and why.

* **Threads and workers** are bounded by the cores this process may run on
  (:func:`available_cores`): more threads than cores only slow torch down, and a few thousand
  make it hang or crash (``torch.set_num_threads(100000)`` segfaults). A Ray cluster's own CPUs
  bound the actors of a run that joins one (``--address``), so there the machine's cores do not.
* **Episodes** (:data:`MAX_EPISODES`), **sim images** (:data:`MAX_SIM_IMAGES`) and the **batch
  size** (:data:`MAX_BATCH_SIZE`) are caps where the work cannot be made lazy: every episode's
  row is kept for ``results.json``, every image's annotation for its split's
  ``annotations.json``, every image of a batch for its step.
"""

from __future__ import annotations

import os
from typing import Any

from pilepick.core.errors import InvalidArgumentError

__all__ = ["MAX_BATCH_SIZE", "MAX_EPISODES", "MAX_SIM_IMAGES", "available_cores", "check_at_most",
           "check_threads", "check_workers"]

#: Episodes one benchmark run (``pilepick bench``: all policies; ``pilepick sweep``: all cells)
#: may hold. Each episode's row (about 1 KB of JSON with its picks) stays in memory until
#: ``results.json`` is written at the end, and at about 1 s an episode a core 100 000 episodes
#: are a day of one core; more is run as several runs with other ``--seed`` values.
MAX_EPISODES = 100_000

#: Images (scenes x frames per scene) one ``pilepick dataset sim`` build may hold. A split's
#: annotations (about 11 KB of JSON an image, several times that in memory) are kept until its
#: ``annotations.json`` is written, and the images take about 90 KB each on disk: 100 000 images
#: are ~1 GB of annotations, ~9 GB of PNG files and half a day of one core.
MAX_SIM_IMAGES = 100_000

#: Images one training step may hold. A step keeps every image of its batch and its
#: activations at once: about 90 MB an image for the CPU preset at 320 x 240 (several times that
#: for the paper preset), so 64 images are ~6 GB.
MAX_BATCH_SIZE = 64


def available_cores() -> int:
    """Cores this process may run on: its CPU affinity where the OS reports one, else ``os.cpu_count()``."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def check_at_most(name: str, value: Any, cap: int, reason: str) -> None:
    """Raise InvalidArgumentError naming ``name``, ``value``, ``cap`` and ``reason`` when ``value > cap``."""
    if value is not None and value > cap:
        raise InvalidArgumentError(f"{name} {value} must be at most {cap:,}: {reason}")


def check_threads(name: str, value: int | None) -> None:
    """Raise InvalidArgumentError when ``value`` threads exceed :func:`available_cores`."""
    cores = available_cores()
    check_at_most(name, value, cores, f"this machine gives this process {cores} core(s), and more threads than "
                                      "cores only slow torch down")


def check_workers(name: str, value: int | None, *, cluster: bool = False) -> None:
    """Raise InvalidArgumentError when ``value`` workers exceed :func:`available_cores`.

    Args:
        cluster: the workers are actors of a Ray cluster joined by address: its CPUs bound them
            (the backend takes at most that many), so nothing is checked here.
    """
    if cluster:
        return
    cores = available_cores()
    check_at_most(name, value, cores, f"this machine gives this process {cores} core(s), one a worker (a Ray "
                                      "cluster joined with --address may have more)")
