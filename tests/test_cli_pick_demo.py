from __future__ import annotations

import json

import imageio.v3 as iio

from pilepick.cli import main


def test_pick_demo_writes_results_and_a_gif(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["pick-demo", "--seed", "0", "--picks", "2", "--num-objects", "6", "--robot", "floating",
                 "--out", str(out)]) == 0
    data = json.loads((out / "picks.json").read_text())
    assert data["seed"] == 0 and len(data["picks"]) == 2
    for pick in data["picks"]:
        assert {"success", "picked", "failure", "placed_in", "sim_time", "wall_time", "ik_iterations"} <= set(pick)
    assert sum(p["success"] for p in data["picks"]) >= 1
    frames = iio.imread(out / "pick.gif", index=None)
    assert frames.shape[0] > 10 and frames.shape[1:3] == (240, 320)
    assert "pick 2:" in capsys.readouterr().out


def test_pick_demo_rejects_zero_picks(tmp_path, capsys):
    assert main(["pick-demo", "--picks", "0", "--out", str(tmp_path)]) == 2
    assert "--picks 0" in capsys.readouterr().err


def test_pick_demo_on_a_small_set_names_both_fixes_before_building_anything(tmp_path, capsys, monkeypatch, small_set):
    import pilepick.sim.pile

    def never(*args, **kwargs):
        raise AssertionError("the pile was built before the check")

    monkeypatch.setattr(pilepick.sim.pile, "make_pile", never)
    assert main(["pick-demo", "--objects", str(small_set), "--out", str(tmp_path / "demo")]) == 2
    err = capsys.readouterr().err
    assert "--num-objects 12 exceeds the 3 classes of the object set" in err
    assert "--num-objects 3 or fewer, or --allow-duplicates" in err and "Traceback" not in err
    assert not (tmp_path / "demo").exists()
