"""Tests for pilepick.bench.backends: the local backend's bound on workers and its Ctrl-C handling."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from pilepick.bench import backends
from pilepick.bench.backends import LocalBackend, make_backend
from pilepick.core.errors import InvalidArgumentError
from pilepick.core.limits import available_cores


def test_local_workers_are_at_most_the_cores() -> None:
    assert LocalBackend().workers == available_cores()
    assert LocalBackend(available_cores()).workers == available_cores()
    with pytest.raises(InvalidArgumentError, match=f"workers 5000 must be at most {available_cores()}"):
        make_backend("local", workers=5000)


def test_workers_start_with_ctrl_c_ignored_and_the_caller_keeps_its_handler() -> None:
    before = signal.getsignal(signal.SIGINT)
    with backends._children_ignore_sigint():
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        child = subprocess.run([sys.executable, "-c", "import signal; print(signal.getsignal(signal.SIGINT) is "
                                "signal.SIG_IGN)"], capture_output=True, text=True, check=True)
    assert child.stdout.strip() == "True"  # a process started meanwhile never sees Ctrl-C
    assert signal.getsignal(signal.SIGINT) is before
    backends._ignore_sigint()  # what each worker runs first, whatever it inherited
    try:
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)
