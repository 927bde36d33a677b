"""Paired comparison of two benchmark runs (pilepick.bench.compare), on hand-made results."""

from __future__ import annotations

import json

import pytest

from pilepick.bench.compare import compare_runs, machines_differ, read_results
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError


def _run(policy: str, outcomes: list[tuple[bool, bool, int]], first_seed: int = 0) -> dict:
    """A results dict: one episode per (success, order_correct, picks), seeds from ``first_seed``."""
    episodes = [{"policy": policy, "seed": first_seed + k,
                 "scores": {"success": s, "order_correct": o, "num_picks": n, "unnecessary_picks": n - 1,
                            "premature_target_picks": 0, "failed_picks": 0}}
                for k, (s, o, n) in enumerate(outcomes)]
    return {"config": {}, "episodes": episodes}


def test_counts_the_differing_episodes_and_tests_them():
    a = _run("greedy", [(True, False, 2)] * 8 + [(True, True, 3)] * 2)
    b = _run("occlusion", [(True, True, 3)] * 6 + [(False, False, 5)] * 2 + [(True, True, 3)] * 2)
    c = compare_runs(a, b)
    success, order = c.rates
    assert (success.a, success.b, success.only_a, success.only_b) == (1.0, 0.8, 2, 0)
    assert (order.a, order.b, order.only_a, order.only_b) == (0.2, 0.8, 0, 6)
    assert order.p_value == pytest.approx(2 * 0.5 ** 6)  # all 6 differing episodes favour B
    assert success.p_value == pytest.approx(0.5)
    picks = c.means[0]
    assert (picks.a, picks.b) == (pytest.approx(2.2), pytest.approx(3.4))
    assert picks.diff == pytest.approx(1.2) and picks.ci[0] < 1.2 < picks.ci[1]
    assert c.episodes == 10 and "(greedy)" in c.label_a and "| order_correct | 20% | 80% | 0 | 6 | 0.03 |" in c.table()


def test_identical_runs_differ_nowhere():
    a = _run("occlusion", [(True, True, 3), (False, False, 4)])
    c = compare_runs(a, a)
    assert all(r.only_a == r.only_b == 0 and r.p_value == 1.0 for r in c.rates)
    assert all(m.diff == 0.0 for m in c.means)


def test_only_shared_seeds_are_paired_and_unjudged_orders_are_left_out():
    a = _run("occlusion", [(True, True, 3)] * 4)
    b = _run("occlusion", [(True, False, 3)] * 4, first_seed=2)
    b["episodes"][0]["scores"]["order_correct"] = None  # privileged=False: not judged
    c = compare_runs(a, b)
    assert c.episodes == 2
    order = c.rates[1]
    assert (order.only_a, order.only_b, order.a) == (1, 0, 1.0)  # seed 2 left out of the order rate


def test_policies_must_be_named_in_a_run_of_several_and_exist():
    both = _run("greedy", [(True, False, 2)] * 3)
    both["episodes"] += _run("occlusion", [(True, True, 3)] * 3)["episodes"]
    with pytest.raises(InvalidArgumentError, match=r"\['greedy', 'occlusion'\]"):
        compare_runs(both, both)
    assert compare_runs(both, both, "greedy", "occlusion").rates[1].only_b == 3
    with pytest.raises(InvalidArgumentError, match="'height'"):
        compare_runs(both, both, "greedy", "height")
    with pytest.raises(InvalidArgumentError, match="share no episode seed"):
        compare_runs(_run("greedy", [(True, True, 1)]), _run("greedy", [(True, True, 1)], first_seed=5))


def test_read_results_names_a_missing_or_corrupt_file(tmp_path):
    good = tmp_path / "results.json"
    good.write_text(json.dumps(_run("greedy", [(True, False, 2)])))
    assert read_results(good)["episodes"][0]["policy"] == "greedy"
    with pytest.raises(AssetFileError, match="nope.json"):
        read_results(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(CorruptFileError, match="bad.json.*not valid JSON"):
        read_results(bad)
    bad.write_text(json.dumps({"episodes": [{"policy": "greedy"}]}))
    with pytest.raises(CorruptFileError, match="policy, seed and scores"):
        read_results(bad)


def _machine(cpu: str = "AMD EPYC 7B13", mujoco: str = "4.0.1") -> dict:
    return {"cpu": cpu, "cpu_flags": ["avx2", "fma"], "cores": 2, "commit": "abc",
            "versions": {"mujoco": mujoco, "torch": "2.9.0", "numpy": "2.3.0"}}


def test_a_note_names_what_differs_between_the_runs_machines():
    a, b = _run("greedy", [(True, True, 1)]), _run("greedy", [(True, True, 1)])
    assert machines_differ(a, b) is None  # neither records its machine (runs from before provenance)
    a["provenance"], b["provenance"] = _machine(), {**_machine(), "commit": "def", "cores": 16}
    assert machines_differ(a, b) is None  # the commit and the core count do not change a rollout
    b["provenance"] = _machine("Intel(R) Xeon(R) Platinum", mujoco="4.2.0")
    note = machines_differ(a, b)
    assert "'AMD EPYC 7B13' / 'Intel(R) Xeon(R) Platinum'" in note and "mujoco 4.0.1 / 4.2.0" in note
    assert "torch" not in note and "\n" not in note
