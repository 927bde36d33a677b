"""Tests for pilepick.data.synthesis."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pycocotools.coco import COCO

from pilepick.core.io import read_rgb
from pilepick.data.annotations import read_annotations
from pilepick.data.items import ItemObject, ItemSet, ItemView
from pilepick.data.synthesis import (AugmentConfig, BinView, SynthConfig, Synthesizer, build_synth_dataset,
                                     render_empty_bin)
from pilepick.core.errors import InvalidArgumentError
from pilepick.sim.occlusion import occlusion_status

pytestmark = pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")

H, W = 120, 160
BG = (40, 40, 40)
COLOURS = [(250, 30, 30), (30, 250, 30), (30, 30, 250), (250, 250, 30), (250, 30, 250), (30, 250, 250)]


def solid_items(size: int = 40) -> ItemSet:
    """Six classes, each a solid-colour shape (rectangle, disc, ...) on black, two views."""
    objects = []
    for c, colour in enumerate(COLOURS):
        views = []
        for v in range(2):
            mask = np.zeros((size, size), bool)
            if (c + v) % 2:
                rr, cc = np.mgrid[0:size, 0:size]
                mask = (rr - size / 2) ** 2 + (cc - size / 2) ** 2 < (size / 2 - 4) ** 2
            else:
                mask[6:size - 6, 10:size - 10] = True
            rgb = np.where(mask[..., None], np.array(colour, np.uint8), 0).astype(np.uint8)
            views.append(ItemView(rgb=rgb, mask=mask, px_per_m=None))
        objects.append(ItemObject(name=f"obj{c}", class_id=c + 1, views=views))
    return ItemSet(objects=objects, info={"source": "test"})


def flat_bin() -> BinView:
    region = np.zeros((H, W), bool)
    region[20:100, 30:130] = True
    return BinView(rgb=np.full((H, W, 3), BG, np.uint8), region=region, px_per_m=400.0)


def synth(augment: AugmentConfig | None = None, **kwargs: object) -> Synthesizer:
    config = SynthConfig(width=W, height=H, fallback_area=900.0, augment=augment or AugmentConfig(), **kwargs)
    return Synthesizer(solid_items(), config, background=flat_bin())


def owner_share(rgb: np.ndarray, class_id: int) -> np.ndarray:
    """(P,) share ``a`` of class ``class_id``'s colour in pixels ``rgb`` (P, 3), fitting each as
    ``a * colour + (1 - a) * u`` with ``u`` the best of the other colours (background included)."""
    palette = np.array([BG, *COLOURS], np.float32)
    c, p = palette[class_id], rgb.astype(np.float32)
    best_a, best_res = np.zeros(len(p)), np.full(len(p), np.inf)
    for k, u in enumerate(palette):
        if k == class_id:
            continue
        d = c - u
        a = np.clip(((p - u) @ d) / (d @ d), 0.0, 1.0)
        res = np.linalg.norm(p - (u + a[:, None] * d), axis=1)
        better = res < best_res
        best_a[better], best_res[better] = a[better], res[better]
    return best_a


def test_pasted_pixels_lie_where_the_masks_say():
    s = synth(AugmentConfig(hsv_prob=0.0, blur_prob=0.0, affine_prob=1.0))
    checked = 0
    for i in range(8):
        image = s.image(0, i)
        union = np.zeros((H, W), bool)
        for inst in image.instances:
            # Inside (2 px from the edge), visible pixels show this object's colour; on the anti-aliased edge at
            # least a good part of it (a pixel under two soft edges can drop below one half), so
            # that a mask shifted by one pixel would fail...
            interior = _erode(inst.visible, 2)
            assert owner_share(image.rgb[interior], inst.class_id).min(initial=1.0) >= 0.98
            assert owner_share(image.rgb[inst.visible], inst.class_id).min() >= 0.25
            union |= inst.amodal
            checked += int(inst.visible.sum())
        # ... and away from every mask the background is untouched.
        far = ~_dilate(union, 2)  # soft edges reach at most 2 px past the hard mask
        assert (image.rgb[far] == BG).all()
    assert checked > 1000


def _dilate(mask: np.ndarray, r: int) -> np.ndarray:
    return cv2.dilate(mask.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0


def _erode(mask: np.ndarray, r: int) -> np.ndarray:
    """Erosion that counts the outside of the image as background."""
    kernel = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
    return cv2.erode(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0


def test_a_known_pattern_is_found_exactly_where_its_mask_is():
    rng = np.random.default_rng(1)
    pattern = rng.integers(60, 255, (30, 24, 3), dtype=np.uint8)
    mask = np.zeros((30, 24), bool)
    mask[2:28, 3:21] = True
    items = ItemSet(objects=[ItemObject("p", 1, [ItemView(np.where(mask[..., None], pattern, 0).astype(np.uint8),
                                                          mask)])])
    config = SynthConfig(width=W, height=H, min_objects=1, max_objects=1, object_area=float(mask.sum()),
                         augment=AugmentConfig.none())
    s = Synthesizer(items, config, background=flat_bin())
    for i in range(5):
        image = s.image(3, i)
        (inst,) = image.instances
        rows, cols = np.flatnonzero(inst.amodal.any(1)), np.flatnonzero(inst.amodal.any(0))
        assert (rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1) == (26, 18)
        crop = image.rgb[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
        np.testing.assert_array_equal(crop, pattern[2:28, 3:21])


def test_visible_and_occluded_invariants_and_paste_order():
    s = synth(AugmentConfig(), max_objects=16)
    saw_occlusion = False
    for i in range(10):
        image = s.image(7, i)
        assert 1 <= len(image.instances) <= image.num_pasted <= 16
        vis = np.stack([inst.visible for inst in image.instances])
        amo = np.stack([inst.amodal for inst in image.instances])
        occ = np.stack([inst.occluded for inst in image.instances])
        assert not (vis & ~amo).any()  # visible within amodal
        assert (vis.sum(0) <= 1).all()  # visible masks disjoint
        np.testing.assert_array_equal(occ, amo & ~vis)
        assert vis.reshape(len(vis), -1).any(1).all()  # fully hidden instances dropped
        order = [inst.paste_index for inst in image.instances]
        assert order == sorted(order)
        status = occlusion_status(vis, occ)
        for j, k, _ in status.on_top_of():  # j seen on top of k only if j was pasted later
            assert order[j] > order[k]
            saw_occlusion = True
        record = s.to_record(image, first_id=100)
        for pos, rec in enumerate(record.instances):
            assert all(order[oid - 100] > order[pos] for oid in rec.occluded_by)
    assert saw_occlusion


def test_stops_at_the_coverage_limit():
    s = synth(AugmentConfig.none(), max_objects=16, min_objects=16, coverage_limit=0.3)
    for i in range(5):
        image = s.image(0, i)
        assert image.coverage >= 0.3
        # the previous paste had not reached the limit yet (each cut-out covers < 15 % of the bin)
        assert image.num_pasted < 16


def test_deterministic_given_seed_and_index():
    s = synth()
    a, b, c = s.image(5, 2), s.image(5, 2), s.image(5, 3)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    assert [i.class_id for i in a.instances] == [i.class_id for i in b.instances]
    for x, y in zip(a.instances, b.instances):
        np.testing.assert_array_equal(x.amodal, y.amodal)
    assert not np.array_equal(a.rgb, c.rgb)


def test_authors_options_keep_the_invariants():
    s = synth(AugmentConfig.authors_code(), image_affine=True)
    for i in range(30):
        image = s.image(1, i)
        for inst in image.instances:
            assert inst.visible.any() and not (inst.visible & ~inst.amodal).any()
        vis = np.stack([inst.visible for inst in image.instances])
        assert (vis.sum(0) <= 1).all()


def test_metric_scale_matches_the_top_view():
    items = solid_items()
    for obj in items.objects:
        for view in obj.views:
            view.px_per_m = 800.0  # the views are twice as sharp as the bin's 400 px/m
    config = SynthConfig(width=W, height=H, min_objects=1, max_objects=1, augment=AugmentConfig.none())
    s = Synthesizer(items, config, background=flat_bin())
    image = s.image(0, 0)
    (inst,) = image.instances
    source = items.objects[inst.class_id - 1].views[inst.view].mask.sum()
    assert inst.amodal.sum() == pytest.approx(source / 4, rel=0.1)


def test_bad_configs_and_items_are_rejected():
    with pytest.raises(InvalidArgumentError, match="max_objects"):
        SynthConfig(min_objects=5, max_objects=2)
    with pytest.raises(InvalidArgumentError, match="hsv_prob"):
        AugmentConfig(hsv_prob=1.5)
    empty = ItemSet(objects=[ItemObject("e", 1, [ItemView(np.zeros((8, 8, 3), np.uint8), np.zeros((8, 8), bool))])])
    with pytest.raises(InvalidArgumentError, match="non-empty mask"):
        Synthesizer(empty, SynthConfig(width=W, height=H), background=flat_bin())
    with pytest.raises(InvalidArgumentError, match="160x120"):
        Synthesizer(solid_items(), SynthConfig(width=200, height=H), background=flat_bin())


def test_dataset_is_byte_identical_and_pycocotools_reads_it(tmp_path):
    items = solid_items()
    config = SynthConfig(width=W, height=H, fallback_area=900.0)
    paths = []
    for name in ("a", "b"):
        s = Synthesizer(items, config, background=flat_bin())
        build_synth_dataset(tmp_path / name, 4, items, seed=9, synthesizer=s, progress=False)
        paths.append(tmp_path / name)
    a, b = paths
    assert (a / "annotations.json").read_bytes() == (b / "annotations.json").read_bytes()
    for k in range(4):
        assert (a / f"images/{k:06d}.png").read_bytes() == (b / f"images/{k:06d}.png").read_bytes()
    ann = read_annotations(a / "annotations.json")
    assert len(ann.images) == 4 and all(im.depth_file is None for im in ann.images)
    ids = [inst.id for im in ann.images for inst in im.instances]
    assert len(ids) == len(set(ids))
    coco = COCO(str(a / "annotations.json"))
    for im in ann.images:
        assert read_rgb(ann.image_path(im)).shape == (H, W, 3)
        for inst in im.instances:
            np.testing.assert_array_equal(coco.annToMask(coco.anns[inst.id]).astype(bool), inst.amodal)
    with pytest.raises(InvalidArgumentError, match="already holds"):
        build_synth_dataset(a, 1, items, synthesizer=s, progress=False)


def test_empty_bin_background_from_the_sim():
    view = render_empty_bin(320, 240)
    assert view.rgb.shape == (240, 320, 3) and view.region.shape == (240, 320)
    rows, cols = np.flatnonzero(view.region.any(1)), np.flatnonzero(view.region.any(0))
    assert 0 < rows[0] < rows[-1] < 239 and 0 < cols[0] < cols[-1] < 319
    # the 0.48 m x 0.36 m floor at ~0.95 m under a 36 degree camera: ~180 x ~135 px
    assert cols[-1] - cols[0] == pytest.approx(180, abs=10) and rows[-1] - rows[0] == pytest.approx(135, abs=10)
    assert 300 < view.px_per_m < 450
    floor = view.rgb[view.region].astype(float).mean(0)
    assert floor[2] > floor[0] + 40  # the bin is blue


def test_stacking_until_coverage_pastes_until_the_limit_or_the_most_objects():
    drawn = synth(AugmentConfig.none(), max_objects=6, coverage_limit=0.99)
    stacked = synth(AugmentConfig.none(), max_objects=6, coverage_limit=0.99, stack_until_coverage=True)
    counts = [stacked.image(0, i).num_pasted for i in range(8)]
    assert counts == [6] * 8  # the bin is never 99 % covered by 6 small cut-outs
    assert min(drawn.image(0, i).num_pasted for i in range(8)) < 6  # a count drawn up front
    low = synth(AugmentConfig.none(), max_objects=16, coverage_limit=0.2, stack_until_coverage=True)
    for i in range(4):
        image = low.image(0, i)
        assert image.coverage >= 0.2 and image.num_pasted < 16


def test_authors_hsv_uses_one_factor_from_the_choices():
    s = synth(AugmentConfig(hsv_prob=1.0, sv_choices=(0.5, 2.0), affine_prob=0.0, blur_prob=0.0, translate=0.0))
    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[...] = (100, 80, 60)  # HSV S 102, V 100: both can halve or double without clipping
    base = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).astype(np.float32)[0, 0]
    seen = set()
    for seed in range(12):
        hsv = cv2.cvtColor(s._colour(rgb, np.random.default_rng(seed)), cv2.COLOR_RGB2HSV).astype(np.float32)[0, 0]
        s_ratio, v_ratio = hsv[1] / base[1], hsv[2] / base[2]
        assert s_ratio == pytest.approx(v_ratio, abs=0.03)  # one factor for S and V
        seen.add(round(float(v_ratio), 1))
    assert seen == {0.5, 2.0}
    with pytest.raises(InvalidArgumentError, match="sv_choices"):
        AugmentConfig(sv_choices=(0.0,))


def test_authors_preset_keeps_the_invariants_and_is_deterministic():
    config = SynthConfig.authors_code(width=W, height=H, fallback_area=900.0)
    assert config.stack_until_coverage and config.image_affine and config.image_prob == 0.8
    assert config.augment.sv_choices == (0.5, 2.0) and config.augment.hsv_prob == 0.3
    s = Synthesizer(solid_items(), config, background=flat_bin())
    for i in range(10):
        image = s.image(2, i)
        vis = np.stack([inst.visible for inst in image.instances])
        assert (vis.sum(0) <= 1).all()
        assert all(not (inst.visible & ~inst.amodal).any() for inst in image.instances)
    np.testing.assert_array_equal(s.image(2, 3).rgb, s.image(2, 3).rgb)
    with pytest.raises(InvalidArgumentError, match="image_prob"):
        SynthConfig(image_prob=1.5)
