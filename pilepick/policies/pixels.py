"""Where on an object to put the suction cup (an interior point of its top surface, flat in depth),
how high an object stands (from depth), and what in the bin no perceived instance explains."""

from __future__ import annotations

import cv2
import numpy as np

from pilepick.core.errors import InvalidArgumentError


def depth_image(observation: dict) -> np.ndarray:
    """(H, W) depth (metres) of an observation, whose ``"depth"`` is (H, W, 1); (H, W) is taken as is."""
    depth = np.asarray(observation["depth"])
    return depth[..., 0] if depth.ndim == 3 else depth


#: Where :func:`pick_pixel` looks for an object's surface: a depth band below the mask's highest
#: pixel (the default), around its median depth (robust to a predicted mask that spills onto a
#: higher neighbour, where the spill is a minority of the pixels; on exact masks it picked lower on
#: tilted objects and failed more picks, so it is an option), or below the highest pixel of the
#: mask's largest piece that no step in depth cuts (:func:`largest_piece`: a spill onto a
#: neighbour is cut off at the neighbour's edge).
SURFACES = ("top", "median", "piece")

#: Metres between neighbouring pixels that :func:`largest_piece` takes for an object's edge.
PIECE_STEP = 0.005


def pick_pixel(visible: np.ndarray, depth: np.ndarray, top_band: float = 0.03,
               flat_tol: float = 0.003, surface: str = "top") -> tuple[int, int]:
    """The (row, col) to pick an object at.

    Among the object's visible pixels within ``top_band`` metres of its surface depth (its
    highest pixel, or with ``surface="median"`` the mask's depth nearest its median; with
    ``surface="piece"`` the highest pixel of :func:`largest_piece`, in that piece), keep those whose
    depth changes by less than ``flat_tol`` metres to their neighbours (flat), and return the one
    farthest from the region's border (distance-transform maximum; of a ridge of maxima, the pixel
    nearest the ridge's middle).
    Falls back to the surface band, then the whole visible mask, when a set is empty.

    Args:
        visible: (H, W) bool visible mask; must have at least one pixel.
        depth: (H, W) float depth, metres.
        surface: ``"top"``, ``"median"`` or ``"piece"`` (see :data:`SURFACES`).
    """
    if surface not in SURFACES:
        raise InvalidArgumentError(f"surface must be one of {SURFACES}, got {surface!r}")
    visible = np.asarray(visible, bool)
    if visible.shape != depth.shape or visible.ndim != 2:
        raise InvalidArgumentError(f"visible {visible.shape} and depth {depth.shape} must be equal (H, W) shapes")
    if not visible.any():
        raise InvalidArgumentError("the visible mask is empty: nothing to pick")
    d = np.where(np.isfinite(depth), depth, np.inf).astype(np.float32)
    if surface == "piece":
        visible = largest_piece(visible, d)
    values = d[visible]
    if surface in ("top", "piece"):
        top = visible & (d <= values.min() + top_band)
    else:
        top = visible & (np.abs(d - _median_surface(values)) <= top_band)
    grad = np.maximum(np.abs(cv2.Sobel(d, cv2.CV_32F, 1, 0, ksize=3)), np.abs(cv2.Sobel(d, cv2.CV_32F, 0, 1, ksize=3)))
    flat = top & (grad / 4.0 < flat_tol)  # Sobel 3x3 sums 4 unit differences
    region = next(r for r in (flat, top, visible) if r.any())
    dist = cv2.distanceTransform(np.pad(region, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    # The maximum is often a ridge (an elongated region): take the ridge pixel nearest its middle.
    rows, cols = np.nonzero(dist >= dist.max() - 0.5)
    k = int(np.argmin((rows - rows.mean()) ** 2 + (cols - cols.mean()) ** 2))
    return int(rows[k]), int(cols[k])


def largest_piece(visible: np.ndarray, depth: np.ndarray, step: float = PIECE_STEP) -> np.ndarray:
    """(H, W) bool: the largest 4-connected piece of ``visible`` once every pixel with a depth step
    of more than ``step`` metres to a 4-neighbour (or a non-finite depth) is taken out; the whole
    mask when nothing is left.

    A predicted mask that spills onto a neighbour standing higher or lower is cut at the
    neighbour's edge, and the object itself is the larger piece. ``depth``: (H, W) float metres.
    """
    visible = np.asarray(visible, bool)
    d = np.where(np.isfinite(depth), depth, np.inf).astype(np.float32)
    with np.errstate(invalid="ignore"):  # inf - inf between two holes: both are taken out anyway
        down = np.abs(np.diff(d, axis=0)) > step   # (H - 1, W): between rows r and r + 1
        across = np.abs(np.diff(d, axis=1)) > step  # (H, W - 1): between columns c and c + 1
    jump = ~np.isfinite(d)
    jump[:-1] |= down
    jump[1:] |= down
    jump[:, :-1] |= across
    jump[:, 1:] |= across
    count, labels, stats, _ = cv2.connectedComponentsWithStats((visible & ~jump).astype(np.uint8), connectivity=4)
    if count < 2:
        return visible
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == largest


def _median_surface(values: np.ndarray) -> float:
    """The depth (m) among ``values`` nearest their median, the higher (smaller) of a tie: for a
    mask on two levels of equal area the median lies between them, and no pixel is there."""
    finite = values[np.isfinite(values)]
    if not finite.size:
        return float("inf")
    gap = np.abs(finite - np.median(finite))
    return float(finite[gap <= gap.min() + 1e-6].min())


def top_depth(visible: np.ndarray, depth: np.ndarray, quantile: float = 0.1) -> float:
    """Depth (m) of an object's top: a low quantile of the depth over its visible pixels.

    A smaller value means a higher object (the top camera looks down). A quantile rather than
    the minimum ignores single stray pixels. ``inf`` for an empty mask.
    """
    values = depth[np.asarray(visible, bool)]
    return float(np.quantile(values, quantile)) if values.size else float("inf")


def highest_mask(masks: list[np.ndarray] | np.ndarray, depth: np.ndarray, min_pixels: int = 1) -> int | None:
    """Index of the mask whose object stands highest (smallest :func:`top_depth`), among masks of
    at least ``min_pixels`` pixels; None when there is none."""
    candidates = [k for k, m in enumerate(masks) if int(np.count_nonzero(m)) >= min_pixels]
    if not candidates:
        return None
    return min(candidates, key=lambda k: top_depth(masks[k], depth))


#: Pixels around a mask that :func:`touching_higher` takes for its border with a neighbour.
BORDER_PX = 3


def touching_higher(mask: np.ndarray, others: list[np.ndarray], depth: np.ndarray,
                    rise: float = PIECE_STEP, border_px: int = BORDER_PX) -> list[int]:
    """Indices of the masks in ``others`` that touch ``mask`` and stand higher than it where they
    touch: some of their pixels lie within ``border_px`` pixels of ``mask``, and there their median
    depth is more than ``rise`` metres above (smaller than) the median depth of ``mask``'s own pixels
    along that border. An object lying on another one stands so along their shared edge.

    Pixels without a finite depth are left out; with none left along the border, nothing is found.

    Args:
        mask: (H, W) bool mask of the object.
        others: (H, W) bool masks of its possible neighbours.
        depth: (H, W) float depth, metres (the top camera: smaller is higher).
    """
    mask = np.asarray(mask, bool)
    if mask.shape != np.shape(depth) or mask.ndim != 2:
        raise InvalidArgumentError(f"mask {mask.shape} and depth {np.shape(depth)} must be equal (H, W) shapes")
    measured = np.isfinite(depth)
    kernel = np.ones((2 * border_px + 1, 2 * border_px + 1), np.uint8)
    ring = cv2.dilate(mask.astype(np.uint8), kernel).astype(bool) & ~mask & measured
    inner = cv2.dilate(ring.astype(np.uint8), kernel).astype(bool) & mask & measured
    if not inner.any():
        return []
    own = float(np.median(depth[inner]))
    found = []
    for k, other in enumerate(others):
        contact = ring & np.asarray(other, bool)
        if contact.any() and own - float(np.median(depth[contact])) > rise:
            found.append(k)
    return found


def unexplained_regions(depth: np.ndarray, bin_mask: np.ndarray, explained: np.ndarray,
                        min_height: float = 0.01, min_area: int = 80, open_px: int = 5) -> list[np.ndarray]:
    """Things in the bin that perception did not report: connected regions of pixels inside
    ``bin_mask`` standing at least ``min_height`` metres above the bin's floor and outside
    ``explained``, after an opening that removes slivers along the edges of perceived masks.

    The floor's depth is the deepest depth inside the bin (the camera looks straight down on it;
    when objects cover the whole floor, the lowest of them counts as floor).

    Args:
        depth: (H, W) float depth, metres.
        bin_mask: (H, W) bool or 0/1 pixels that see the bin's floor (``observation["bin_mask"]``).
        explained: (H, W) bool pixels of perceived instances.
        min_height: metres above the floor for a pixel to be part of something.
        min_area: pixels a region needs (after the opening) to be returned.
        open_px: side of the opening's elliptical kernel, pixels.

    Returns:
        (H, W) bool masks, largest first.
    """
    inside = np.asarray(bin_mask).astype(bool)
    if inside.shape != depth.shape or explained.shape != depth.shape:
        raise InvalidArgumentError(f"bin_mask {inside.shape}, explained {explained.shape} and depth "
                                   f"{depth.shape} must be equal (H, W) shapes")
    if not inside.any():
        return []
    d = np.where(np.isfinite(depth), depth, np.inf)
    floor = float(np.max(d[inside & np.isfinite(d)], initial=-np.inf))
    standing = inside & (d < floor - min_height) & ~np.asarray(explained, bool)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_px, open_px))
    standing = cv2.morphologyEx(standing.astype(np.uint8), cv2.MORPH_OPEN, kernel)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(standing, connectivity=8)
    keep = [k for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= min_area]
    keep.sort(key=lambda k: -stats[k, cv2.CC_STAT_AREA])
    return [labels == k for k in keep]
