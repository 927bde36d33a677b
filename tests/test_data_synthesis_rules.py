"""pilepick.data.synthesis by hand: the configs' bounds, the presets, the colour steps on known
pixels, resizing and padding of a cut-out, pastes on a bin of a few pixels (where each paste
lands is forced), the whole-image affine's pixel map, the records and the dataset files."""

from __future__ import annotations

import json
from dataclasses import asdict

import cv2
import numpy as np
import pytest

from pilepick.data.items import ItemObject, ItemSet, ItemView
from pilepick.data.synthesis import (AugmentConfig, BinView, SynthConfig, SynthImage, SynthInstance, Synthesizer,
                                     build_synth_dataset)
from pilepick.core.errors import InvalidArgumentError

pytestmark = pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")

H, W = 32, 40
BG = (40, 40, 40)


def _items(mask: np.ndarray, colour: tuple[int, int, int] = (200, 100, 50), name: str = "thing") -> ItemSet:
    rgb = np.where(mask[..., None], np.array(colour, np.uint8), 0).astype(np.uint8)
    return ItemSet(objects=[ItemObject(name=name, class_id=1, views=[ItemView(rgb=rgb, mask=mask, px_per_m=None)])],
                   info={"source": "hand"})


def _bin(pixels: list[tuple[int, int]]) -> BinView:
    """A flat grey bin whose region is exactly ``pixels`` (row, col)."""
    region = np.zeros((H, W), bool)
    for r, c in pixels:
        region[r, c] = True
    return BinView(rgb=np.full((H, W, 3), BG, np.uint8), region=region, px_per_m=400.0)


def _dot() -> np.ndarray:
    return np.ones((1, 1), bool)


# --- configs ---------------------------------------------------------------------------------


def test_synth_config_bounds_and_messages() -> None:
    SynthConfig(width=16, height=16)  # the smallest
    with pytest.raises(InvalidArgumentError, match=r"^image size 15x16 must be at least 16x16$"):
        SynthConfig(width=15, height=16)
    with pytest.raises(InvalidArgumentError, match=r"^image size 16x15 must be at least 16x16$"):
        SynthConfig(width=16, height=15)
    assert SynthConfig(coverage_limit=1.0).coverage_limit == 1.0
    for bad in (0.0, 1.5):
        with pytest.raises(InvalidArgumentError, match=rf"^coverage_limit {bad} must be in \(0, 1\]$"):
            SynthConfig(coverage_limit=bad)
    SynthConfig(object_area=0.5, fallback_area=0.5)  # any positive area
    with pytest.raises(InvalidArgumentError,
                       match=r"^object_area 0.0 and fallback_area 3000.0 must be positive pixel areas$"):
        SynthConfig(object_area=0.0)
    with pytest.raises(InvalidArgumentError, match=r"^object_area None and fallback_area 0.0 must be positive"):
        SynthConfig(fallback_area=0.0)
    SynthConfig(image_scale=(1.0, 1.0))
    for bad in ((0.0, 1.0), (2.0, 1.0)):
        with pytest.raises(InvalidArgumentError, match=r"^image_scale \(.*\) must be a positive range$"):
            SynthConfig(image_scale=bad)
    with pytest.raises(InvalidArgumentError, match=r"^need 1 <= min_objects \(0\) <= max_objects \(4\)$"):
        SynthConfig(min_objects=0, max_objects=4)
    with pytest.raises(InvalidArgumentError, match=r"^image_prob -0.1 must be a probability in \[0, 1\]$"):
        SynthConfig(image_prob=-0.1)


def test_augment_config_bounds_and_messages() -> None:
    AugmentConfig(sv_scale=(1.0, 1.0), scale=(0.001, 0.001), blur_sigma=(0.0, 0.0), rotate=0.0, shear=0.0,
                  translate=0.0)  # degenerate ranges and zero limits are allowed
    AugmentConfig(shear=89.9)
    with pytest.raises(InvalidArgumentError, match=r"^scale \(0.5, 0.4\) must be a range \(lo <= hi\) above 0.001$"):
        AugmentConfig(scale=(0.5, 0.4))
    with pytest.raises(InvalidArgumentError, match=r"^blur_sigma \(-0.1, 1.0\) must be a range \(lo <= hi\) above 0.0$"):
        AugmentConfig(blur_sigma=(-0.1, 1.0))
    message = r"^translate {}, rotate {} must be >= 0, shear {} in \[0, 90\) and rg_scales {} non-empty$"
    for kwargs, values in ((dict(translate=-1.0), ("-1.0", "180.0", "16.0", r"\(1.0, 1.5\)")),
                           (dict(rotate=-1.0), ("16.0", "-1.0", "16.0", r"\(1.0, 1.5\)")),
                           (dict(shear=90.0), ("16.0", "180.0", "90.0", r"\(1.0, 1.5\)")),
                           (dict(shear=-1.0), ("16.0", "180.0", "-1.0", r"\(1.0, 1.5\)")),
                           (dict(rg_scales=()), ("16.0", "180.0", "16.0", r"\(\)"))):
        with pytest.raises(InvalidArgumentError, match=message.format(*values)):
            AugmentConfig(**kwargs)
    with pytest.raises(InvalidArgumentError, match=r"^rg_prob -0.5 must be a probability in \[0, 1\]$"):
        AugmentConfig(rg_prob=-0.5)


def test_presets() -> None:
    a = AugmentConfig.authors_code()
    assert (a.hsv_prob, a.rg_prob, a.blur_prob, a.affine_prob, a.sv_choices) == (0.3, 0.3, 0.3, 0.8, (0.5, 2.0))
    n = AugmentConfig.none()
    assert (n.hsv_prob, n.affine_prob, n.blur_prob, n.rg_prob, n.translate) == (0.0, 0.0, 0.0, 0.0, 0.0)
    s = SynthConfig.authors_code(width=64)
    assert (s.image_affine, s.image_prob, s.image_color, s.stack_until_coverage, s.width) == (True, 0.8, True, True, 64)
    assert s.augment == a


# --- the background and the items ------------------------------------------------------------


def test_synthesizer_refuses_a_bad_background_or_no_mask() -> None:
    items = _items(_dot())
    config = SynthConfig(width=W, height=H, object_area=1.0)
    empty = BinView(rgb=np.zeros((H, W, 3), np.uint8), region=np.zeros((H, W), bool), px_per_m=400.0)
    with pytest.raises(InvalidArgumentError, match=r"^the background's bin region is empty$"):
        Synthesizer(items, config, background=empty)
    wrong_region = BinView(rgb=np.zeros((H, W, 3), np.uint8), region=np.ones((H, W + 1), bool), px_per_m=400.0)
    with pytest.raises(InvalidArgumentError, match=r"^background is 40x32, expected the config's 40x32$"):
        Synthesizer(items, config, background=wrong_region)
    with pytest.raises(InvalidArgumentError, match=r"^the item set has no view with a non-empty mask$"):
        Synthesizer(_items(np.zeros((3, 3), bool)), config, background=_bin([(5, 5)]))


# --- colour steps on known pixels ------------------------------------------------------------


def _synth(augment: AugmentConfig, **config: object) -> Synthesizer:
    return Synthesizer(_items(_dot()), SynthConfig(width=W, height=H, object_area=1.0, augment=augment, **config),
                       background=_bin([(5, 5)]))


def test_rg_scaling_multiplies_red_and_green_and_clips() -> None:
    s = _synth(AugmentConfig(rg_prob=1.0, rg_scales=(1.5,), hsv_prob=0.0))
    rgb = np.array([[[100, 200, 50], [0, 60, 255]]], np.uint8)
    out = s._colour(rgb, np.random.default_rng(0))
    np.testing.assert_array_equal(out, [[[150, 255, 50], [0, 90, 255]]])


def _hsv(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).astype(float)[0, 0]


def test_sv_scaling_by_a_fixed_factor() -> None:
    """RGB (100, 80, 60): S 102, V 100. A range (2, 2) doubles both (S 204, V 200); (0.5, 0.5)
    halves them. From V 200, doubling clips at 255 (and does not wrap around)."""
    rgb = np.full((1, 1, 3), (100, 80, 60), np.uint8)
    for factor in (2.0, 0.5):
        s = _synth(AugmentConfig(hsv_prob=1.0, sv_scale=(factor, factor)))
        hsv = _hsv(s._colour(rgb, np.random.default_rng(1)))
        assert hsv[1] == pytest.approx(102 * factor, abs=3) and hsv[2] == pytest.approx(100 * factor, abs=2)
        one = _synth(AugmentConfig(hsv_prob=1.0, sv_choices=(factor,)))
        hsv = _hsv(one._colour(rgb, np.random.default_rng(1)))
        assert hsv[1] == pytest.approx(102 * factor, abs=3) and hsv[2] == pytest.approx(100 * factor, abs=2)
    bright = np.full((1, 1, 3), (200, 160, 120), np.uint8)  # V 200, S 102
    hsv = _hsv(_synth(AugmentConfig(hsv_prob=1.0, sv_scale=(2.0, 2.0)))._colour(bright, np.random.default_rng(1)))
    assert hsv[2] == 255 and hsv[1] == pytest.approx(204, abs=3)


# --- one cut-out: resize, pad, blur, shear ---------------------------------------------------


def test_an_untransformed_cut_out_is_its_mask_padded_by_three_pixels() -> None:
    mask = np.zeros((6, 9), bool)
    mask[1:5, 2:8] = True  # cut to its 4 x 6 box
    mask[1, 2] = False
    s = Synthesizer(_items(mask), SynthConfig(width=W, height=H, object_area=23.0, augment=AugmentConfig.none()),
                    background=_bin([(5, 5)]))
    premult, alpha, hard, shift = s.augment(s._cutouts[0][0], np.random.default_rng(0))
    np.testing.assert_array_equal(hard, np.pad(mask[1:5, 2:8], 3))
    np.testing.assert_array_equal(alpha, np.pad(mask[1:5, 2:8], 3).astype(np.float32))
    np.testing.assert_array_equal(premult[3, 4], [200, 100, 50])
    np.testing.assert_array_equal(shift, [0.0, 0.0])


def test_a_cut_out_is_never_resized_below_one_pixel() -> None:
    s = Synthesizer(_items(_dot()), SynthConfig(width=W, height=H, object_area=0.25, augment=AugmentConfig.none()),
                    background=_bin([(5, 5)]))
    _, _, hard, _ = s.augment(s._cutouts[0][0], np.random.default_rng(0))
    assert hard.shape == (7, 7) and hard.sum() == 1 and hard[3, 3]
    line = np.ones((1, 10), bool)  # 1 x 10 to an area of 1: 1 x 3 (the height rounds to 0)
    s = Synthesizer(_items(line), SynthConfig(width=W, height=H, object_area=1.0, augment=AugmentConfig.none()),
                    background=_bin([(5, 5)]))
    _, _, hard, _ = s.augment(s._cutouts[0][0], np.random.default_rng(0))
    assert hard.shape == (7, 9) and hard.sum() == 3


def test_shrinking_averages_pixels_by_area() -> None:
    """An 8 x 8 cut-out whose columns are on, off, off, on (per block of 4) shrunk by 4 to 2 x 2:
    averaging by area gives alpha 1/2 (on the 0.5 threshold: in the hard mask) and half the colour;
    a bilinear sample between the two middle columns would give 0."""
    mask = np.zeros((8, 8), bool)
    mask[:, [0, 3, 4, 7]] = True  # 32 px
    s = Synthesizer(_items(mask, colour=(200, 200, 200)),
                    SynthConfig(width=W, height=H, object_area=2.0, augment=AugmentConfig.none()),
                    background=_bin([(5, 5)]))
    premult, alpha, hard, _ = s.augment(s._cutouts[0][0], np.random.default_rng(0))
    assert hard.shape == (8, 8)
    np.testing.assert_allclose(alpha[3:5, 3:5], 0.5, atol=1e-6)
    np.testing.assert_allclose(premult[3:5, 3:5], 100.0, atol=1e-3)
    assert hard[3:5, 3:5].all() and hard.sum() == 4


def test_blending_softens_every_edge_of_alpha_and_colour() -> None:
    mask = np.ones((6, 6), bool)
    s = Synthesizer(_items(mask), SynthConfig(width=W, height=H, object_area=36.0,
                                              augment=AugmentConfig(hsv_prob=0.0, affine_prob=0.0, blur_prob=1.0,
                                                                    blur_sigma=(0.5, 0.5))),
                    background=_bin([(5, 5)]))
    premult, alpha, hard, _ = s.augment(s._cutouts[0][0], np.random.default_rng(0))
    np.testing.assert_array_equal(hard, np.pad(mask, 3))  # the ground truth is the sharp mask
    for r, c in ((5, 2), (2, 5), (5, 9), (9, 5)):  # just outside the left, top, right, bottom edges
        assert 0.01 < alpha[r, c] < 0.5 and premult[r, c, 0] > 1.0
    assert 0.5 < alpha[5, 3] < 0.99  # just inside the left edge


def _affine_moments(mask: np.ndarray, area: float, rotate: float, shear: float) -> list[dict[str, float]]:
    """Image moments of ``mask``'s cut-out after 30 seeded affine-only augmentations."""
    s = Synthesizer(_items(mask), SynthConfig(width=W, height=H, object_area=area, augment=AugmentConfig(
        hsv_prob=0.0, blur_prob=0.0, affine_prob=1.0, scale=(1.0, 1.0), rotate=rotate, shear=shear, translate=0.0)),
        background=_bin([(5, 5)]))
    moments = []
    for seed in range(30):
        _, _, hard, _ = s.augment(s._cutouts[0][0], np.random.default_rng(seed))
        moments.append(cv2.moments(hard.astype(np.uint8), binaryImage=True))
    return moments


def test_shear_and_rotation_draw_both_signs() -> None:
    """A square sheared by s has mu11 / mu02 = tan(s): over 30 draws in +-30 deg, both signs
    beyond +-0.2. A bar rotated within +-45 deg: orientations on both sides beyond +-20 deg."""
    ratios = [m["mu11"] / m["mu02"] for m in _affine_moments(np.ones((20, 20), bool), 400.0, 0.0, 30.0)]
    assert max(ratios) > 0.2 and min(ratios) < -0.2 and max(np.abs(ratios)) < 0.65
    bar = np.zeros((6, 30), bool)
    bar[1:5, :] = True
    angles = [0.5 * np.degrees(np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"]))
              for m in _affine_moments(bar, 120.0, 45.0, 0.0)]
    assert max(angles) > 20 and min(angles) < -20 and max(np.abs(angles)) < 47


# --- pastes on a bin of a few pixels ---------------------------------------------------------


def test_each_paste_lands_on_a_still_free_bin_pixel() -> None:
    """One-pixel cut-outs on a bin of 12 pixels, 12 pastes: every paste's centre is drawn among
    the pixels not yet covered, so the 12 pastes cover the bin exactly, each visible at its own
    pixel."""
    pixels = [(r, c) for r in (4, 9, 20) for c in (3, 10, 17, 30)]
    s = Synthesizer(_items(_dot(), name="dot"), SynthConfig(width=W, height=H, object_area=1.0, max_objects=12,
                                                            min_objects=12, coverage_limit=1.0,
                                                            augment=AugmentConfig.none()),
                    background=_bin(pixels))
    for index in range(3):
        image = s.image(5, index)
        assert image.num_pasted == 12 and image.coverage == 1.0
        assert len(image.instances) == 12
        seen = {tuple(np.argwhere(inst.visible)[0]) for inst in image.instances}
        assert seen == set(pixels)
        assert all(inst.visible.sum() == 1 and not inst.occluded.any() for inst in image.instances)
        assert [inst.paste_index for inst in image.instances] == list(range(12))
        assert {inst.name for inst in image.instances} == {"dot"} and {inst.view for inst in image.instances} == {0}


def test_the_paste_shift_moves_rows_and_columns_independently() -> None:
    """A one-pixel bin at (16, 20): the paste's centre is always there, so where the dot lands is
    the drawn shift (up to 5 px each way, rounded)."""
    s = Synthesizer(_items(_dot()), SynthConfig(width=W, height=H, object_area=1.0, max_objects=1, augment=AugmentConfig(
        hsv_prob=0.0, blur_prob=0.0, affine_prob=1.0, scale=(1.0, 1.0), rotate=0.0, shear=0.0, translate=5.0)),
        background=_bin([(16, 20)]))
    offsets = []
    for index in range(30):
        (inst,) = s.image(0, index).instances
        r, c = np.argwhere(inst.visible)[0]
        offsets.append((int(r) - 16, int(c) - 20))
    dy, dx = np.array(offsets).T
    assert np.abs(dy).max() <= 5 and np.abs(dx).max() <= 5
    assert dy.min() <= -3 and dy.max() >= 3 and dx.min() <= -3 and dx.max() >= 3
    assert np.mean(dy == dx) < 0.5


def test_whole_image_scale_maps_pixels_about_the_centre() -> None:
    """Scale 0.5 about (W/2, H/2) = (20, 16): output pixel (y, x) shows source (2y - 16, 2x - 20).
    Dots pasted at (0, 0) and (0, 2) move to (8, 10) and (8, 11); pixels mapping outside the
    source are black. Without the affine they stay put."""
    kwargs = dict(width=W, height=H, object_area=1.0, max_objects=2, min_objects=2, coverage_limit=1.0,
                  augment=AugmentConfig.none())
    plain = Synthesizer(_items(_dot()), SynthConfig(**kwargs), background=_bin([(0, 0), (0, 2)]))
    scaled = Synthesizer(_items(_dot()), SynthConfig(**kwargs, image_affine=True, image_scale=(0.5, 0.5)),
                         background=_bin([(0, 0), (0, 2)]))
    for synth, where in ((plain, {(0, 0), (0, 2)}), (scaled, {(8, 10), (8, 11)})):
        image = synth.image(1, 0)
        assert image.num_pasted == 2 and len(image.instances) == 2
        assert {tuple(np.argwhere(i.visible)[0]) for i in image.instances} == where
        assert all(i.visible.sum() == 1 and i.amodal.sum() == 1 for i in image.instances)
    image = scaled.image(1, 0)
    np.testing.assert_array_equal(image.rgb[0, 0], [0, 0, 0])
    np.testing.assert_array_equal(image.rgb[31, 39], [0, 0, 0])
    np.testing.assert_array_equal(image.rgb[16, 20], BG)  # the centre maps onto itself
    np.testing.assert_array_equal(plain.image(1, 0).rgb[31, 39], BG)


def test_whole_image_steps_follow_their_probability_and_colour_switch() -> None:
    """The whole-image affine at probability 0.5: some images have a black border, some not. Its
    colour step (R, G x1.5) reaches the background only when the whole-image steps run."""
    kwargs: dict = dict(max_objects=1, image_scale=(0.5, 0.5))
    half = _synth(AugmentConfig.none(), **kwargs, image_affine=True, image_prob=0.5)
    black = sum(bool((half.image(0, i).rgb[0, 0] == 0).all()) for i in range(24))
    assert 4 <= black <= 20
    rg = AugmentConfig(hsv_prob=0.0, affine_prob=0.0, blur_prob=0.0, translate=0.0, rg_prob=1.0, rg_scales=(1.5,))
    kwargs["image_scale"] = (1.0, 1.0)
    off = _synth(rg, **kwargs, image_affine=False, image_color=True).image(0, 0)
    np.testing.assert_array_equal(off.rgb[20, 30], BG)
    on = _synth(rg, **kwargs, image_affine=True, image_color=True).image(0, 0)
    np.testing.assert_array_equal(on.rgb[20, 30], [60, 60, 40])


# --- records and dataset files ---------------------------------------------------------------


def _two_instance_image() -> SynthImage:
    """Instance 0 (bottom): rows 2-5 x cols 2-5, its right half under instance 1 (cols 4-7)."""
    a_vis, a_occ, b_vis = (np.zeros((H, W), bool) for _ in range(3))
    a_vis[2:6, 2:4] = True
    a_occ[2:6, 4:6] = True
    b_vis[2:6, 4:8] = True
    return SynthImage(rgb=np.zeros((H, W, 3), np.uint8), num_pasted=3, coverage=1 / 3, instances=[
        SynthInstance(1, a_vis, a_occ, name="a", view=1, paste_index=0),
        SynthInstance(2, b_vis, np.zeros((H, W), bool), name="b", view=0, paste_index=2)])


def test_to_record_ids_occluders_and_extras() -> None:
    s = _synth(AugmentConfig.none())
    record = s.to_record(_two_instance_image(), "images/x.png", image_id=7, first_id=10, extra={"seed": 3})
    assert (record.file_name, record.width, record.height, record.id, record.depth_file) == ("images/x.png", W, H, 7,
                                                                                            None)
    assert record.extra == {"num_pasted": 3, "coverage": 0.333333, "seed": 3}
    a, b = record.instances
    assert (a.id, b.id) == (10, 11) and (a.category_id, b.category_id) == (1, 2)
    assert a.occluded_by == [11] and b.occluded_by == []
    assert a.extra == {"item": "a", "view": 1, "paste_index": 0} and b.extra == {"item": "b", "view": 0, "paste_index": 2}
    assert a.occluded.sum() == 8 and a.visible.sum() == 8
    default = s.to_record(_two_instance_image())
    assert default.file_name == "" and default.id is None and [i.id for i in default.instances] == [1, 2]
    assert default.extra == {"num_pasted": 3, "coverage": 0.333333}
    empty = s.to_record(SynthImage(rgb=np.zeros((H, W, 3), np.uint8), instances=[], num_pasted=0, coverage=0.0))
    assert empty.instances == [] and (empty.width, empty.height) == (W, H)


def _dataset_synth() -> tuple[ItemSet, Synthesizer]:
    items = _items(_dot(), name="dot")
    config = SynthConfig(width=W, height=H, object_area=1.0, max_objects=3, min_objects=3, coverage_limit=1.0,
                         augment=AugmentConfig.none())
    return items, Synthesizer(items, config, background=_bin([(4, 4), (8, 8), (12, 12), (16, 16)]))


def test_dataset_files_record_the_run(tmp_path) -> None:
    items, s = _dataset_synth()
    summary = build_synth_dataset(tmp_path / "d", 2, items, seed=4, synthesizer=s, progress=False)
    assert (summary.out_dir, summary.num_images, summary.num_instances) == (tmp_path / "d", 2, 6)
    assert isinstance(summary.wall_time, float) and 0.0 <= summary.wall_time < 60.0
    meta = json.loads((tmp_path / "d" / "dataset.json").read_text())
    assert meta == {"kind": "synth", "version": 1, "seed": 4, "num_images": 2, "annotations": "annotations.json",
                    "config": json.loads(json.dumps(asdict(s.config))), "items": {"source": "hand"},
                    "categories": [{"id": 1, "name": "dot", "supercategory": "object"}]}
    assert (tmp_path / "d" / "dataset.json").read_text().startswith('{\n "kind"')  # indented by one
    ann = json.loads((tmp_path / "d" / "annotations.json").read_text())
    assert ann["info"] == {"description": "pilepick synthetic piles", "kind": "synth", "seed": 4,
                           "config": json.loads(json.dumps(asdict(s.config))), "items": {"source": "hand"}}
    assert [im["file_name"] for im in ann["images"]] == ["images/000000.png", "images/000001.png"]
    assert [im["id"] for im in ann["images"]] == [1, 2]
    assert [(im["seed"], im["index"]) for im in ann["images"]] == [(4, 0), (4, 1)]
    assert sorted(a["id"] for a in ann["annotations"]) == [1, 2, 3, 4, 5, 6]


def test_dataset_default_seed_is_zero_and_overwrite_replaces_the_images(tmp_path) -> None:
    items, s = _dataset_synth()
    build_synth_dataset(tmp_path, 2, items, synthesizer=s, progress=False)
    assert json.loads((tmp_path / "dataset.json").read_text())["seed"] == 0
    stale = tmp_path / "images" / "stale.png"
    stale.write_bytes(b"old")
    build_synth_dataset(tmp_path, 1, items, seed=1, synthesizer=s, progress=False, overwrite=True)
    assert not stale.exists() and sorted(p.name for p in (tmp_path / "images").iterdir()) == ["000000.png"]
    assert json.loads((tmp_path / "dataset.json").read_text())["num_images"] == 1
    only_meta = tmp_path / "meta_only"
    only_meta.mkdir()
    (only_meta / "dataset.json").write_text("{}")
    with pytest.raises(InvalidArgumentError, match=r"already holds a dataset; choose another folder or pass "
                                                   r"overwrite=True \(--overwrite\)$"):
        build_synth_dataset(only_meta, 1, items, synthesizer=s, progress=False)
    only_ann = tmp_path / "ann_only"
    only_ann.mkdir()
    (only_ann / "annotations.json").write_text("{}")
    with pytest.raises(InvalidArgumentError, match="already holds a dataset"):
        build_synth_dataset(only_ann, 1, items, synthesizer=s, progress=False)


def test_dataset_arguments_are_checked(tmp_path) -> None:
    items, s = _dataset_synth()
    for bad in (0, True, 1.5, "2"):
        with pytest.raises(InvalidArgumentError, match=rf"^num_images {bad!r} must be an int >= 1$"):
            build_synth_dataset(tmp_path, bad, items, synthesizer=s, progress=False)  # type: ignore[arg-type]
    for bad in (-1, True, 1.5):
        with pytest.raises(InvalidArgumentError, match=rf"^seed {bad!r} must be a non-negative int$"):
            build_synth_dataset(tmp_path, 1, items, seed=bad, synthesizer=s, progress=False)  # type: ignore[arg-type]
    assert not (tmp_path / "dataset.json").exists()
