"""pilepick: a physics-simulated benchmark for finding and picking a target from a pile.

Importing pilepick sets ``MUJOCO_GL=egl`` when the user has not chosen a backend,
so that rendering works without a display.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

__all__ = ["__version__"]
