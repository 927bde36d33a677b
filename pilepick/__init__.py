"""pilepick: a physics-simulated benchmark for finding and picking a target from a pile.

Importing pilepick sets ``MUJOCO_GL=egl`` when the user has not chosen a backend (unset or
empty: an empty value would make MuJoCo try GLFW, which needs a display),
so that rendering works without a display, loads triton's LLVM before any OpenGL context
exists (see :func:`_load_llvm_before_gl`), and registers the Gymnasium environments
(:data:`VARIANTS`, see :func:`_register_envs`).
"""

from __future__ import annotations

import os

if not os.environ.get("MUJOCO_GL"):
    os.environ["MUJOCO_GL"] = "egl"


def _load_llvm_before_gl() -> None:
    """The one guard against the torch-after-render segfault; runs once, at ``import pilepick``.

    Mesa's llvmpipe (the software OpenGL behind headless EGL) and triton (which ``torch.optim``
    and ``torch.compile`` load through ``torch._dynamo``) each bring an LLVM. When triton's is
    loaded after an EGL context exists, the process segfaults (e.g. SB3's ``check_env`` then
    ``PPO(...)``). Loading triton's library first (0.2 s, without torch) makes the order safe.
    Nothing happens where triton is not installed (CPU-only torch builds have no triton).
    """
    try:
        import triton  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the torch build
        pass


_load_llvm_before_gl()

__version__ = "0.1.0"

# id -> EnvConfig overrides of the registered variants (each also as ``pilepick/<id>``).
VARIANTS: dict[str, dict] = {
    "PilePick-v0": {},
    "PilePickOccluded-v0": {"difficulty": "occluded"},
    "PilePickFloating-v0": {"robot": "floating"},
    "PilePickFloatingOccluded-v0": {"robot": "floating", "difficulty": "occluded"},
}
MAX_EPISODE_STEPS = 10  # the default pick budget (= the default num_objects)


def _register_envs() -> None:
    """Register :data:`VARIANTS` with gymnasium, bare and in the ``pilepick`` namespace.

    gymnasium 1.x loads no entry-point plugins, so this runs at import: after ``import pilepick``
    ``gymnasium.make("PilePick-v0")`` and ``gymnasium.make("pilepick/PilePick-v0")`` work, and
    ``gymnasium.make("pilepick:PilePick-v0")`` imports pilepick itself. The spec's
    ``max_episode_steps`` is the default pick budget; the environment truncates at its own budget,
    so pass ``max_episode_steps=`` to ``gymnasium.make`` with more objects or a larger budget.
    """
    import gymnasium

    for name, kwargs in VARIANTS.items():
        for env_id in (name, f"pilepick/{name}"):
            if env_id not in gymnasium.registry:
                gymnasium.register(id=env_id, entry_point="pilepick.env.pilepick_env:PilePickEnv",
                                   kwargs=dict(kwargs), max_episode_steps=MAX_EPISODE_STEPS)


_register_envs()

__all__ = ["MAX_EPISODE_STEPS", "VARIANTS", "__version__"]
