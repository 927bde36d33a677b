"""The camera image's default size, and sizes in pixels chosen at it.

Both wings measure things in pixels of the top camera's image (the planner's retry radius and
borders, the pick's surface-normal patch). Those sizes were chosen at :data:`DEFAULT_SIZE`; on an
image of another width, :func:`at_width` gives the same size in the scene.
"""

from __future__ import annotations

__all__ = ["DEFAULT_SIZE", "at_width"]

#: (width, height) of the camera image by default, pixels: fast enough for rollouts and CPU training.
DEFAULT_SIZE = (320, 240)


def at_width(pixels: float, width: int, power: int = 1) -> int:
    """A size chosen at :data:`DEFAULT_SIZE`'s width, in pixels of an image ``width`` pixels wide
    (the same camera, so the same size in the scene): a length (``power=1``) scales with the
    width, an area (``power=2``) with its square; rounded, at least 1."""
    return max(1, round(pixels * (width / DEFAULT_SIZE[0]) ** power))
