"""pilepick: a physics-simulated benchmark for finding and picking a target from a pile.

Importing pilepick sets ``MUJOCO_GL=egl`` when the user has not chosen a backend,
so that rendering works without a display, and registers the Gymnasium environment
``PilePick-v0``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402

__version__ = "0.1.0"

# gymnasium 1.x loads no entry-point plugins: register at import, so that both
# gymnasium.make("PilePick-v0") after `import pilepick` and gymnasium.make("pilepick:PilePick-v0") work.
if "PilePick-v0" not in gymnasium.registry:
    gymnasium.register(id="PilePick-v0", entry_point="pilepick.env.pilepick_env:PilePickEnv")

__all__ = ["__version__"]
