"""``benchmarks/picking_table.py``: the median seeds it ships and the table it rebuilds from results files."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "picking_table.py"
SETTING = {"episodes": 10, "seed": 7000, "num_objects": 8, "classes": 10, "difficulty": "occluded", "robot": "arm"}


def _module():
    sys.path.insert(0, str(SCRIPT.parent))  # its sibling committed_results.py, as when run as a script
    spec = importlib.util.spec_from_file_location("picking_table", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["picking_table"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def _table_run(tmp: Path, variant: str, seed: int, mpq: float, sha256: str | None = None) -> None:
    data = {"run": f"{variant}-annotated-s{seed}", "variant": variant, "data": "annotated", "seed": seed,
            "paper": {"mpq": mpq}, "weights_sha256": sha256}
    (tmp / f"{data['run']}.json").write_text(json.dumps(data))


def test_median_runs_take_the_median_of_each_models_seeds(tmp_path: Path) -> None:
    for seed, mpq in enumerate((0.30, 0.25, 0.28)):
        for i, variant in enumerate(("softmax", "softmax_x2", "relook")):
            _table_run(tmp_path, variant, seed, mpq + i / 100)
    _table_run(tmp_path, "relook", 3, 0.99)  # relook's 5 seeds: 0.27 (s1), 0.30 (s2), 0.32 (s0), 0.98, 0.99
    _table_run(tmp_path, "relook", 4, 0.98)
    chosen = _module().median_runs(tmp_path)
    assert {m: r["run"] for m, r in chosen.items()} == {
        "softmax": "softmax-annotated-s2", "softmax_x2": "softmax_x2-annotated-s2", "relook": "relook-annotated-s0"}
    _table_run(tmp_path, "relook", 5, 0.10)  # an even count takes the lower median: s2
    assert _module().median_runs(tmp_path, ("relook",))["relook"]["run"] == "relook-annotated-s2"


def test_models_with_fewer_than_three_seeds_are_refused(tmp_path: Path) -> None:
    for seed in (0, 1):
        for variant in ("softmax", "softmax_x2", "relook"):
            _table_run(tmp_path, variant, seed, 0.3)
    _table_run(tmp_path, "relook", 2, 0.3)
    with pytest.raises(SystemExit, match=r"fewer than 3 seeds of softmax \(\[0, 1\]\), softmax_x2 \(\[0, 1\]\);"):
        _module().median_runs(tmp_path)
    assert _module().median_runs(tmp_path, ("relook",))["relook"]["run"] == "relook-annotated-s1"  # ties by seed


def test_ship_writes_each_model_whose_median_is_known_and_whose_weights_are_here(tmp_path: Path,
                                                                                 monkeypatch) -> None:
    from pilepick.segment.model import build_model
    from pilepick.segment.weights import read_weights_metadata, save_weights

    sys.path.insert(0, str(ROOT / "tests"))
    from segment_helpers import tiny_config

    results, work = tmp_path / "results", tmp_path / "work"
    results.mkdir()
    best = work / "runs" / "relook-annotated-s2" / "best.pt"
    best.parent.mkdir(parents=True)
    save_weights(best, build_model(tiny_config(), seed=0))
    digest = hashlib.sha256(best.read_bytes()).hexdigest()
    for seed, mpq in enumerate((0.30, 0.25, 0.28)):  # relook's median is seed 2, trained here
        _table_run(results, "relook", seed, mpq, digest if seed == 2 else "ff" * 32)
        _table_run(results, "softmax", seed, mpq, "ee" * 32)  # its median's weights are not here
    _table_run(results, "softmax_x2", 0, 0.3)  # one seed: its median waits
    module = _module()
    monkeypatch.setattr(module, "WEIGHTS", tmp_path / "shipped")
    written, missing = module.ship(results, work)
    assert written == [tmp_path / "shipped" / "relook-annotated-s2.pt"]
    assert read_weights_metadata(written[0])["half_of"]["sha256"] == digest
    assert missing == ["softmax (softmax-annotated-s2)", "softmax_x2 (Table 1 seeds)"]
    assert module.ship(results, work) == ([], missing)  # shipped once; not again
    later = work / "runs" / "relook-annotated-s3" / "best.pt"  # two more seeds move relook's median to s3
    later.parent.mkdir(parents=True)
    save_weights(later, build_model(tiny_config(), seed=1))
    _table_run(results, "relook", 3, 0.29, hashlib.sha256(later.read_bytes()).hexdigest())
    _table_run(results, "relook", 4, 0.31)
    written, _ = module.ship(results, work)
    assert written == [tmp_path / "shipped" / "relook-annotated-s3.pt", tmp_path / "shipped" / "relook-annotated-s2.pt"]
    assert sorted(p.name for p in (tmp_path / "shipped").iterdir()) == ["relook-annotated-s3.pt"]  # s2's removed
    later.unlink()
    _table_run(results, "relook", 3, 0.29)
    _table_run(results, "relook", 3, 0.29, "dd" * 32)  # the results name another file than the one here
    (tmp_path / "shipped" / "relook-annotated-s3.pt").unlink()
    later.parent.mkdir(parents=True, exist_ok=True)
    save_weights(later, build_model(tiny_config(), seed=1))
    with pytest.raises(SystemExit, match="is not the file relook-annotated-s3's results were scored on"):
        module.ship(results, work)


def _scores(order_correct: bool) -> dict:
    return {"success": True, "order_correct": order_correct, "num_picks": 3, "unnecessary_picks": int(not order_correct),
            "premature_target_picks": 0, "failed_picks": 0}


def _unit(tmp: Path, perception: str, policy: str, order: list[bool]) -> None:
    episodes = [{"policy": policy, "seed": 7000 + i, "target": "crayons", "initial_occlusion": 0.5,
                 "scores": _scores(ok)} for i, ok in enumerate(order)]
    model = None if perception == "oracle" else {"run": f"{perception}-annotated-s1", "test_mpq": 0.3,
                                                 "weights": "w.pt", "sha256": "00"}
    data = {"perception": perception, "policy": policy, "setting": SETTING, "model": model, "minutes": 6.0,
            "workers": 1, "episodes": episodes, "provenance": {"cpu": "Test CPU", "cpu_flags": ["avx2"]}}
    (tmp / f"{perception}-{policy}.json").write_text(json.dumps(data))


def test_a_unit_of_an_earlier_median_runs_again(tmp_path: Path, monkeypatch) -> None:
    from types import SimpleNamespace

    import pilepick.bench.benchmark as benchmark
    from pilepick.segment.model import build_model
    from pilepick.segment.weights import save_weights

    sys.path.insert(0, str(ROOT / "tests"))
    from segment_helpers import tiny_config

    module = _module()
    monkeypatch.setattr(module, "WEIGHTS", tmp_path / "shipped")
    save_weights(tmp_path / "shipped" / "relook-annotated-s2.pt", build_model(tiny_config(), seed=0))
    _unit(tmp_path, "relook", "occlusion", [False])  # ran relook-annotated-s1, the median before
    configs = []
    row = SimpleNamespace(policy="occlusion", seed=7000, target="crayons", initial_occlusion=0.5, scores=_scores(True))
    monkeypatch.setattr(benchmark, "run_benchmark", lambda config: configs.append(config) or [row])
    median = {"relook": {"run": "relook-annotated-s2", "paper": {"mpq": 0.3}}}
    for _ in range(2):  # the second finds the unit current: not run again
        module.run_unit("relook", "occlusion", module.Setting(episodes=1), tmp_path, 1, median, commit=False)
    assert [Path(c.weights).name for c in configs] == ["relook-annotated-s2.pt"]
    assert json.loads((tmp_path / "relook-occlusion.json").read_text())["model"]["run"] == "relook-annotated-s2"


def _report(results: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), "--report", "--results", str(results)], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)


def test_the_report_pairs_episodes_and_gives_the_sign_test(tmp_path: Path) -> None:
    assert _report(tmp_path).stdout == "no finished unit yet\n"
    _unit(tmp_path, "softmax", "occlusion", [True] * 2 + [False] * 8)
    _unit(tmp_path, "relook", "occlusion", [True] * 10)  # 8 episodes only relook kept the order in
    _unit(tmp_path, "oracle", "occlusion", [True] * 9 + [False])
    done = _report(tmp_path)
    assert done.returncode == 0, done.stderr
    text = done.stdout
    assert "3 units, 0.3 h of benching in all; machines: Test CPU (avx2): 3 units" in text
    assert "seeds 7000-7009 (never tuned on)" in text
    assert ("| relook | relook-annotated-s1 (30.0) | occlusion | 100% [72%, 100%] | 100% [72%, 100%] | 3.00 | 0.00 | "
            "0.00 | 10 |") in text
    # picks, unnecessary picks and premature target picks per episode: each order broken by one unnecessary pick
    assert ("| softmax | softmax-annotated-s1 (30.0) | occlusion | 100% [72%, 100%] | 20% [6%, 51%] | 3.00 | 0.80 | "
            "0.00 | 10 |") in text
    # sign test: 8 of 8 differing episodes favour relook, p = 2 / 2**8
    assert "| occlusion | relook - softmax: +80.0 points | 20% | 100% | 0 | 8 | 7.8e-03 | 10 |" in text
    assert "| occlusion | oracle - relook: -10.0 points | 100% | 90% | 1 | 0 | 1.00 | 10 |" in text
    assert "| greedy | relook - softmax: (not run yet) |" in text
    assert "| softmax_x2 | | occlusion | (not run yet) |" in text


def test_units_of_different_settings_are_refused(tmp_path: Path) -> None:
    _unit(tmp_path, "relook", "occlusion", [True])
    _unit(tmp_path, "softmax", "occlusion", [True])
    data = json.loads((tmp_path / "softmax-occlusion.json").read_text())
    data["setting"] = {**SETTING, "seed": 0}
    (tmp_path / "softmax-occlusion.json").write_text(json.dumps(data))
    done = _report(tmp_path)
    assert done.returncode == 1 and "different settings" in done.stderr and "Traceback" not in done.stderr


def test_the_readme_block_is_the_brief_report_of_the_committed_units() -> None:
    picking_table = _module()
    import committed_results  # (on the path _module() set)

    units = picking_table.load_units(picking_table.RESULTS)
    block = committed_results.readme_block(picking_table.README_BLOCK)
    assert block == picking_table.brief(units) + "\n", "run: python benchmarks/picking_table.py --readme"
    for (perception, policy), unit in units.items():
        success, order = picking_table.rate_cells(unit)
        assert f"| {perception} | " in block and f"| {policy} | {success} | {order} |" in block


def test_the_shipped_table_models_are_the_files_their_results_were_scored_on() -> None:
    from pilepick.segment.weights import load_weights

    module = _module()
    runs = {run["run"]: run for by_seed in module.table1_runs(module.TABLE_RESULTS).values()
            for run in by_seed.values()}
    for path in sorted(module.WEIGHTS.glob("*.pt")):
        assert path.stat().st_size < 25 * 2**20, path
        _, _, metadata = load_weights(path)  # whole, and checked against its tensors' sha256
        assert path.stem in runs, f"{path.name} has no Table 1 results"
        assert metadata["half_of"]["sha256"] == runs[path.stem]["weights_sha256"], path
