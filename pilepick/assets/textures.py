"""Deterministic texture images of the 40 ARC2017 objects.

Each class gets a base colour, an accent colour and a pattern, plus the
item's initials drawn with ``cv2.putText``, so that every class can be told
apart from above. Images are ``TEXTURE_SIZE`` x ``TEXTURE_SIZE`` uint8 arrays
in OpenCV's BGR channel order (ready for ``cv2.imwrite``); colours in the
tables below are RGB. Row 0 of an image is its top, which the UV mapping
puts at the object's +y side.

Randomised patterns use ``numpy.random.default_rng(class_id)``, so the same
class always gets the same image.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

TEXTURE_SIZE = 128  # pixels per side

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class Appearance:
    """Colours (RGB, 0-255) and pattern name of one object class."""

    base: RGB
    accent: RGB
    pattern: str


APPEARANCES: dict[str, Appearance] = {
    "avery_binder": Appearance((25, 45, 125), (235, 235, 240), "label"),
    "balloons": Appearance((235, 50, 130), (255, 220, 40), "scatter_dots"),
    "band_aid_tape": Appearance((235, 205, 185), (200, 40, 50), "stripes_h"),
    "bath_sponge": Appearance((250, 165, 60), (200, 110, 20), "speckle"),
    "black_fashion_gloves": Appearance((22, 22, 26), (85, 85, 95), "knit"),
    "burts_bees_baby_wipes": Appearance((250, 215, 80), (120, 80, 30), "label"),
    "colgate_toothbrush_4pk": Appearance((210, 25, 35), (255, 255, 255), "bars"),
    "composition_book": Appearance((30, 30, 30), (235, 235, 235), "speckle"),
    "crayons": Appearance((60, 150, 60), (250, 225, 40), "chevron"),
    "duct_tape": Appearance((160, 162, 168), (110, 112, 118), "gradient"),
    "epsom_salts": Appearance((130, 200, 235), (40, 90, 170), "waves"),
    "expo_eraser": Appearance((45, 70, 95), (230, 60, 40), "border"),
    "fiskars_scissors": Appearance((250, 120, 15), (40, 40, 40), "stripes_v"),
    "flashlight": Appearance((75, 75, 80), (160, 160, 165), "checker"),
    "glue_sticks": Appearance((145, 70, 200), (250, 250, 250), "stripes_h"),
    "hand_weight": Appearance((30, 180, 170), (15, 90, 85), "grid"),
    "hanes_socks": Appearance((130, 25, 50), (245, 245, 245), "border"),
    "hinged_ruled_index_cards": Appearance((250, 250, 215), (80, 140, 220), "ruled"),
    "ice_cube_tray": Appearance((175, 225, 250), (110, 170, 220), "grid"),
    "irish_spring_soap": Appearance((25, 115, 60), (240, 240, 240), "waves"),
    "laugh_out_loud_joke_book": Appearance((0, 170, 230), (255, 230, 0), "scatter_dots"),
    "marbles": Appearance((70, 40, 160), (120, 230, 255), "dots"),
    "measuring_spoons": Appearance((200, 205, 55), (90, 95, 20), "stripes_diag"),
    "mesh_cup": Appearance((40, 40, 40), (120, 120, 200), "grid"),
    "mouse_traps": Appearance((190, 150, 100), (120, 80, 40), "wood"),
    "pie_plates": Appearance((205, 205, 215), (150, 150, 165), "radial"),
    "plastic_wine_glass": Appearance((190, 245, 215), (120, 200, 160), "radial"),
    "poland_spring_water": Appearance((40, 130, 220), (30, 160, 70), "label"),
    "reynolds_wrap": Appearance((225, 110, 130), (30, 60, 150), "bars"),
    "robots_dvd": Appearance((160, 85, 35), (250, 200, 120), "border"),
    "robots_everywhere": Appearance((250, 250, 250), (230, 30, 30), "checker"),
    "scotch_sponges": Appearance((245, 225, 60), (20, 130, 60), "stripes_h"),
    "speed_stick": Appearance((0, 85, 165), (200, 210, 230), "gradient"),
    "table_cloth": Appearance((230, 40, 45), (250, 250, 250), "checker"),
    "tennis_ball_container": Appearance((215, 235, 50), (30, 30, 120), "label"),
    "ticonderoga_pencils": Appearance((255, 175, 0), (20, 110, 50), "stripes_v"),
    "tissue_box": Appearance((245, 160, 195), (255, 250, 235), "dots"),
    "toilet_brush": Appearance((235, 235, 235), (70, 70, 80), "stripes_diag"),
    "white_facecloth": Appearance((248, 248, 244), (215, 215, 210), "knit"),
    "windex": Appearance((30, 160, 230), (240, 240, 255), "chevron"),
}


def _bgr(rgb: RGB) -> tuple[int, int, int]:
    return (int(rgb[2]), int(rgb[1]), int(rgb[0]))


Pattern = Callable[[np.ndarray, RGB, RGB, int], None]


def _stripes(img: np.ndarray, accent: RGB, period: int, direction: str) -> None:
    n = img.shape[0]
    yy, xx = np.mgrid[0:n, 0:n]
    coord = {"h": yy, "v": xx, "diag": xx + yy}[direction]
    img[(coord % period) < period // 2] = _bgr(accent)


def _stripes_h(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    _stripes(img, accent, 12 + 2 * (cid % 5), "h")


def _stripes_v(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    _stripes(img, accent, 14 + 2 * (cid % 4), "v")


def _stripes_diag(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    _stripes(img, accent, 18 + 2 * (cid % 3), "diag")


def _knit(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    for y in range(2, img.shape[0], 6):
        cv2.line(img, (0, y), (img.shape[1] - 1, y), _bgr(accent), 1)


def _checker(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    n = img.shape[0]
    cell = 16 if cid % 2 else 32
    yy, xx = np.mgrid[0:n, 0:n]
    img[((yy // cell) + (xx // cell)) % 2 == 1] = _bgr(accent)


def _dots(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    step = 24 + 4 * (cid % 3)
    for y in range(step // 2, img.shape[0], step):
        for x in range(step // 2, img.shape[1], step):
            cv2.circle(img, (x, y), step // 4, _bgr(accent), -1, cv2.LINE_AA)


def _scatter_dots(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    rng = np.random.default_rng(cid)
    for _ in range(14):
        x, y = (int(v) for v in rng.integers(0, img.shape[0], size=2))
        r = int(rng.integers(5, 14))
        cv2.circle(img, (x, y), r, _bgr(accent), -1, cv2.LINE_AA)


def _speckle(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    rng = np.random.default_rng(cid)
    mask = rng.random(img.shape[:2]) < 0.35
    mask = cv2.dilate(mask.astype(np.uint8), np.ones((2, 2), np.uint8)) > 0
    img[mask] = _bgr(accent)


def _gradient(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    n = img.shape[1]
    t = np.linspace(0.0, 1.0, n)[None, :, None]
    ramp = (1.0 - t) * np.array(_bgr(base), float) + t * np.array(_bgr(accent), float)
    img[:] = np.round(np.broadcast_to(ramp, img.shape)).astype(np.uint8)


def _radial(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    n = img.shape[0]
    for r in range(n // 2, 4, -10):
        cv2.circle(img, (n // 2, n // 2), r, _bgr(accent), 2, cv2.LINE_AA)


def _grid(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    step = 8 if cid % 2 == 0 else 16
    for k in range(0, img.shape[0], step):
        cv2.line(img, (k, 0), (k, img.shape[0] - 1), _bgr(accent), 2)
        cv2.line(img, (0, k), (img.shape[1] - 1, k), _bgr(accent), 2)


def _ruled(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    n = img.shape[0]
    for y in range(20, n, 10):
        cv2.line(img, (0, y), (n - 1, y), _bgr(accent), 1)
    cv2.line(img, (0, 12), (n - 1, 12), (60, 60, 220), 2)


def _chevron(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    n = img.shape[0]
    yy, xx = np.mgrid[0:n, 0:n]
    zig = np.abs((xx % 32) - 16)
    img[((yy + zig) % 24) < 10] = _bgr(accent)


def _waves(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    n = img.shape[0]
    xs = np.arange(n)
    for y0 in range(8, n, 20):
        ys = y0 + 5.0 * np.sin(2.0 * np.pi * xs / 40.0 + cid)
        pts = np.column_stack([xs, np.round(ys)]).astype(np.int32)
        cv2.polylines(img, [pts], False, _bgr(accent), 3, cv2.LINE_AA)


def _wood(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    n = img.shape[0]
    xs = np.arange(n)
    for y0 in range(4, n, 9):
        ys = y0 + 2.5 * np.sin(2.0 * np.pi * xs / (60.0 + y0))
        pts = np.column_stack([xs, np.round(ys)]).astype(np.int32)
        cv2.polylines(img, [pts], False, _bgr(accent), 1, cv2.LINE_AA)


def _bars(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    rng = np.random.default_rng(cid)
    n = img.shape[0]
    x = 4
    while x < n - 4:
        w = int(rng.integers(2, 7))
        cv2.rectangle(img, (x, n // 8), (min(x + w, n - 1), n // 3), _bgr(accent), -1)
        x += w + int(rng.integers(2, 6))
    cv2.rectangle(img, (0, n - n // 5), (n - 1, n - 1), _bgr(accent), -1)


def _label(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    n = img.shape[0]
    cv2.rectangle(img, (0, n // 3), (n - 1, 2 * n // 3), _bgr(accent), -1)
    for k in range(3):
        y = n // 3 + 8 + 10 * k
        cv2.line(img, (10, y), (n // 3, y), _bgr(base), 2)


def _border(img: np.ndarray, base: RGB, accent: RGB, cid: int) -> None:
    n = img.shape[0]
    cv2.rectangle(img, (4, 4), (n - 5, n - 5), _bgr(accent), 8)
    cv2.rectangle(img, (20, 20), (44, 44), _bgr(accent), -1)


PATTERNS: dict[str, Pattern] = {
    "stripes_h": _stripes_h,
    "stripes_v": _stripes_v,
    "stripes_diag": _stripes_diag,
    "knit": _knit,
    "checker": _checker,
    "dots": _dots,
    "scatter_dots": _scatter_dots,
    "speckle": _speckle,
    "gradient": _gradient,
    "radial": _radial,
    "grid": _grid,
    "ruled": _ruled,
    "chevron": _chevron,
    "waves": _waves,
    "wood": _wood,
    "bars": _bars,
    "label": _label,
    "border": _border,
}


def initials(name: str) -> str:
    """Upper-case initials of a snake_case name, at most three letters."""
    return "".join(word[0] for word in name.split("_") if word)[:3].upper()


def _contrast(rgb: RGB) -> tuple[int, int, int]:
    luminance = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2]
    return (20, 20, 20) if luminance > 140 else (245, 245, 245)


def _draw_initials(img: np.ndarray, text: str, accent: RGB) -> None:
    """Initials on a badge in the accent colour at the centre of the image."""
    n = img.shape[0]
    font, scale, thick = cv2.FONT_HERSHEY_SIMPLEX, 0.9, 2
    (w, h), base = cv2.getTextSize(text, font, scale, thick)
    x0, y0 = (n - w) // 2, (n + h) // 2
    cv2.rectangle(img, (x0 - 5, y0 - h - 5), (x0 + w + 5, y0 + base + 3), _bgr(accent), -1)
    cv2.putText(img, text, (x0, y0), font, scale, _bgr(_contrast(accent)), thick, cv2.LINE_AA)


def make_texture(name: str, class_id: int) -> np.ndarray:
    """The BGR uint8 texture image of class ``name`` with id ``class_id``."""
    look = APPEARANCES[name]
    img = np.empty((TEXTURE_SIZE, TEXTURE_SIZE, 3), dtype=np.uint8)
    img[:] = _bgr(look.base)
    PATTERNS[look.pattern](img, look.base, look.accent, class_id)
    _draw_initials(img, initials(name), look.accent)
    return img


def dominant_rgba(name: str) -> tuple[float, float, float, float]:
    """Base colour of class ``name`` as RGBA in 0..1 (alpha 1)."""
    r, g, b = APPEARANCES[name].base
    return (round(r / 255.0, 4), round(g / 255.0, 4), round(b / 255.0, 4), 1.0)
