from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.sim.pile import PileConfig, make_pile, objects_outside
from pilepick.sim.render import SceneRenderer


def test_same_seed_same_pile_and_identical_images(catalog):
    a, b = make_pile(3, 8, catalog=catalog), make_pile(3, 8, catalog=catalog)
    assert a.class_names == b.class_names
    np.testing.assert_array_equal(a.scene.data.qpos, b.scene.data.qpos)
    with SceneRenderer(a.scene) as ra, SceneRenderer(b.scene) as rb:
        assert ra.rgb().tobytes() == rb.rgb().tobytes()
        assert ra.depth().tobytes() == rb.depth().tobytes()


def test_different_seeds_differ(catalog):
    a, b = make_pile(1, 8, catalog=catalog), make_pile(2, 8, catalog=catalog)
    assert a.class_names != b.class_names or not np.allclose(a.scene.data.qpos, b.scene.data.qpos)


@pytest.mark.parametrize("seed", range(6))
def test_every_object_settles_inside_the_bin(catalog, seed):
    pile = make_pile(seed, 12, catalog=catalog)
    scene = pile.scene
    assert objects_outside(scene) == []
    box = scene.layout.source_bin
    for inst in scene.instances:
        com = scene.data.xipos[inst.body_id]
        assert com[2] > box.floor_z, f"{inst.name} went through the floor"


def test_a_settled_pile_stays_put(catalog):
    import mujoco

    pile = make_pile(2, 12, catalog=catalog)
    model, data = pile.scene.model, pile.scene.data
    before = data.xipos.copy()
    for _ in range(int(0.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    moved = np.linalg.norm(data.xipos - before, axis=1)
    assert moved.max() < 0.005, moved.round(4)


def test_classes_by_name_and_id_keep_order(catalog):
    names = [catalog[5].name, catalog[0].name, catalog[9].name]
    pile = make_pile(0, classes=names, catalog=catalog)
    assert pile.class_names == tuple(names)
    by_id = make_pile(0, classes=[catalog[5].class_id, catalog[0].class_id, catalog[9].class_id], catalog=catalog)
    assert by_id.class_names == tuple(names)


@pytest.mark.parametrize("num", [0, -3])
def test_too_few_objects(catalog, num):
    with pytest.raises(InvalidArgumentError, match=str(num)):
        make_pile(0, num, catalog=catalog)


def test_more_classes_than_catalog(catalog):
    with pytest.raises(InvalidArgumentError, match=str(len(catalog) + 1)):
        make_pile(0, len(catalog) + 1, catalog=catalog)


def test_more_than_the_bin_holds(catalog):
    biggest = max(catalog, key=lambda o: float(np.prod(o.size)))
    cfg = PileConfig(allow_duplicates=True)
    with pytest.raises(InvalidArgumentError, match="source bin"):
        make_pile(0, classes=[biggest.name] * 60, catalog=catalog, config=cfg)


def test_unknown_class_name(catalog):
    with pytest.raises(UnknownNameError, match="not_an_object"):
        make_pile(0, classes=["not_an_object"], catalog=catalog)


def test_unknown_class_id(catalog):
    with pytest.raises(UnknownNameError, match="999"):
        make_pile(0, classes=[999], catalog=catalog)


def test_duplicate_classes_rejected_unless_allowed(catalog):
    name = catalog[0].name
    with pytest.raises(InvalidArgumentError, match=name):
        make_pile(0, classes=[name, name], catalog=catalog)
    pile = make_pile(0, classes=[name, name], catalog=catalog, config=PileConfig(allow_duplicates=True))
    assert pile.class_names == (name, name)


def test_mismatched_count_and_classes(catalog):
    with pytest.raises(InvalidArgumentError, match="len"):
        make_pile(0, 3, classes=[catalog[0].name], catalog=catalog)


@pytest.mark.parametrize("seed", [-1, 1.5, "0"])
def test_bad_seed(catalog, seed):
    with pytest.raises(InvalidArgumentError, match="seed"):
        make_pile(seed, 3, catalog=catalog)


def test_parked_objects_leave_the_pile_and_are_ignored_by_settling(catalog):
    import mujoco

    from pilepick.sim.pile import settle

    pile = make_pile(4, 6, catalog=catalog)
    scene = pile.scene
    scene.park_object(2)
    mujoco.mj_forward(scene.model, scene.data)
    assert scene.is_parked(2) and not scene.is_parked(0)
    settled, _ = settle(scene, pile.config)
    assert settled and objects_outside(scene) == []
    assert scene.is_parked(2) and abs(scene.data.xipos[scene.instances[2].body_id][2]) < 0.3  # on the floor


def test_a_small_external_set_fills_a_pile_with_duplicates(small_set):
    with pytest.raises(InvalidArgumentError, match="exceeds the 3 classes"):
        make_pile(0, 6, objects=small_set)
    pile = make_pile(0, 6, objects=small_set, allow_duplicates=True)
    again = make_pile(0, 6, objects=str(small_set), allow_duplicates=True)
    assert len(pile.class_names) == 6 and set(pile.class_names) <= {"soup_can", "foam_ball", "iron_block"}
    assert len(set(pile.class_names)) < 6
    assert pile.class_names == again.class_names
    np.testing.assert_array_equal(pile.scene.data.qpos, again.scene.data.qpos)
    assert all(inst.model.max_hull_vertices is not None for inst in pile.scene.instances)


def test_objects_and_catalog_together_are_rejected(catalog, small_set):
    with pytest.raises(InvalidArgumentError, match="catalog or objects"):
        make_pile(0, 2, catalog=catalog, objects=small_set)
