"""What a measured figure depends on: the CPU and its vector extensions, the library versions, the commit.

Rollouts and training differ in the last bits between CPUs (MuJoCo's SIMD paths, oneDNN's bf16
kernels), so every results file records the machine it came from: :func:`provenance`.
"""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["VECTOR_FLAGS", "cpu_model", "git_commit", "provenance"]

#: The CPU flags that change numerics or speed here (``/proc/cpuinfo`` names).
VECTOR_FLAGS = ("avx2", "fma", "avx512f", "avx512_bf16", "amx_bf16", "amx_tile")
_PACKAGES = ("mujoco", "torch", "torchvision", "numpy", "gymnasium", "mink")


def _cpuinfo() -> tuple[str, set[str]]:
    """``(model name, flags)`` from ``/proc/cpuinfo`` (Linux); the platform's processor name elsewhere."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return model, flags
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name" and value.strip():
            model = value.strip()
        elif key.strip() == "flags":
            flags = set(value.split())
            break
    return model, flags


def cpu_model() -> str:
    """The CPU's model name, e.g. ``"AMD EPYC"`` or ``"Intel(R) Xeon(R) ..."``."""
    return _cpuinfo()[0]


def git_commit(root: Path | None = None) -> str | None:
    """The checkout's commit (with ``-dirty`` when it has changes), None outside a git checkout."""
    root = root or Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}-dirty" if dirty else head


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def provenance() -> dict[str, Any]:
    """JSON-ready record: CPU model, its :data:`VECTOR_FLAGS` present, core count, Python and the
    versions of the libraries that shape the numbers, and the git commit."""
    model, flags = _cpuinfo()
    return {"cpu": model, "cpu_flags": [f for f in VECTOR_FLAGS if f in flags], "cores": os.cpu_count(),
            "python": platform.python_version(), "versions": {p: _version(p) for p in _PACKAGES},
            "commit": git_commit()}
