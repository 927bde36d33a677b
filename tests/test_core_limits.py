"""Tests for pilepick.core.limits: the bounds on threads, workers and counts, and their messages."""

from __future__ import annotations

import os

import pytest

from pilepick.core import limits
from pilepick.core.errors import InvalidArgumentError
from pilepick.core.limits import available_cores, check_at_most, check_threads, check_workers


def test_available_cores_are_this_process_affinity() -> None:
    cores = available_cores()
    assert 1 <= cores <= (os.cpu_count() or cores)
    if hasattr(os, "sched_getaffinity"):
        assert cores == len(os.sched_getaffinity(0))


def test_threads_and_workers_up_to_the_cores_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(limits, "available_cores", lambda: 4)
    for value in (None, 1, 4):
        check_threads("--threads", value)
        check_workers("--workers", value)


@pytest.mark.parametrize("check,flag", [(check_threads, "--threads"), (check_workers, "--workers")])
def test_more_threads_or_workers_than_cores_are_refused_with_the_count(monkeypatch: pytest.MonkeyPatch, check,
                                                                       flag: str) -> None:
    monkeypatch.setattr(limits, "available_cores", lambda: 4)
    with pytest.raises(InvalidArgumentError, match=rf"{flag} 100000 must be at most 4: .*4 core\(s\)"):
        check(flag, 100000)


def test_workers_of_a_cluster_are_bounded_by_the_cluster_not_this_machine(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(limits, "available_cores", lambda: 2)
    check_workers("--workers", 64, cluster=True)


def test_check_at_most_names_the_value_the_cap_and_the_reason() -> None:
    check_at_most("episodes", limits.MAX_EPISODES, limits.MAX_EPISODES, "why")
    check_at_most("episodes", None, 1, "why")
    with pytest.raises(InvalidArgumentError, match="episodes 100001 must be at most 100,000: rows are kept"):
        check_at_most("episodes", 100_001, 100_000, "rows are kept")
