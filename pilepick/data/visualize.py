"""Draw instance masks over an image: visible regions filled, occluded regions hatched, class names.

Works the same on ground truth and on a model's predictions: it takes only masks and labels.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from pilepick.core.errors import InvalidArgumentError


def instance_colors(n: int) -> np.ndarray:
    """(n, 3) uint8 distinct RGB colours (evenly spaced hues, fixed order)."""
    hues = (np.arange(n) * 0.618034) % 1.0
    hsv = np.stack([hues * 179, np.full(n, 200), np.full(n, 255)], axis=-1).astype(np.uint8)
    return cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]


def _hatch(shape: tuple[int, int], spacing: int = 6) -> np.ndarray:
    """(H, W) bool diagonal stripes."""
    rows, cols = np.mgrid[0:shape[0], 0:shape[1]]
    return ((rows + cols) % spacing) < 2


def draw_overlay(rgb: np.ndarray, visible: np.ndarray, occluded: np.ndarray,
                 labels: Sequence[str], alpha: float = 0.5) -> np.ndarray:
    """An (H, W, 3) uint8 picture of the instances.

    Args:
        rgb: (H, W, 3) uint8 image.
        visible: (N, H, W) bool visible masks.
        occluded: (N, H, W) bool occluded masks.
        labels: N texts, drawn at each visible region's centre.
        alpha: Opacity of the visible fill.

    Visible regions are filled with the instance's colour and outlined; occluded regions are
    drawn as stripes of the same colour with a dashed-looking thin outline.
    """
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise InvalidArgumentError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    n = len(labels)
    expected = (n, *rgb.shape[:2])
    if visible.shape != expected or occluded.shape != expected:
        raise InvalidArgumentError(
            f"visible {visible.shape} and occluded {occluded.shape} must both be {expected} (N = len(labels))")
    out = rgb.astype(np.float32)
    colors = instance_colors(n).astype(np.float32)
    hatch = _hatch(rgb.shape[:2])
    for k in range(n):
        vis = visible[k]
        out[vis] = (1 - alpha) * out[vis] + alpha * colors[k]
        out[occluded[k] & hatch] = colors[k]
    out = out.clip(0, 255).astype(np.uint8)
    for k in range(n):
        color = tuple(int(c) for c in colors[k])
        for mask in (visible[k], occluded[k] | visible[k]):  # visible outline, then the silhouette's
            contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(out, contours, -1, color, 1)
    scale = max(0.3, rgb.shape[0] / 1200)
    for k in range(n):
        if not visible[k].any():
            continue
        dist = cv2.distanceTransform(np.pad(visible[k], 1).astype(np.uint8), cv2.DIST_L2, 3)[1:-1, 1:-1]
        r, c = np.unravel_index(int(np.argmax(dist)), dist.shape)
        (tw, th), base = cv2.getTextSize(labels[k], cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        x0 = int(np.clip(c - tw // 2, 0, max(rgb.shape[1] - tw, 0)))
        y0 = int(np.clip(r + th // 2, th + 1, rgb.shape[0] - base - 1))
        cv2.rectangle(out, (x0 - 1, y0 - th - 1), (x0 + tw + 1, y0 + base), (0, 0, 0), cv2.FILLED)
        cv2.putText(out, labels[k], (x0, y0), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return out
