"""Mutation testing of the modules the benchmark's figures rest on, with mutmut 3.

For each module, a scratch copy of the project (``pilepick/`` and the module's fast test files)
is made under ``--out``; mutmut plants one bug at a time in the module's code (flipped
comparisons, changed constants, dropped arguments, ...) and runs only those test files against
it. A mutant is *killed* when a test fails (or the tests time out), *survived* when they all
pass, *no tests* when no selected test runs the mutated function (counted as survived).

    pip install -e ".[test,mutation]"
    python benchmarks/mutation.py                         # every module (slow: about an hour on 2 cores)
    python benchmarks/mutation.py scoring occlusion       # some of them
    python benchmarks/mutation.py --list                  # the modules, their files and tests

Prints a table of killed / survived per module and writes ``<out>/mutation.json`` (atomically);
``<out>/<module>/`` keeps mutmut's state: ``cd`` there and ``mutmut results`` /
``mutmut show NAME`` show the survivors. Too slow for CI: the figures are in the README.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pilepick.core.io import atomic_write_bytes  # noqa: E402  (the project's one atomic writer)
from common import run_script  # (beside this script)


@dataclass(frozen=True)
class Target:
    """One module under mutation.

    Attributes:
        sources: Files to mutate, relative to the repository root.
        tests: The fast test files that guard them (``tests/conftest.py`` and helpers always come).
        functions: mutmut mutant-name globs restricting the run to some functions (empty: all).
    """

    sources: tuple[str, ...]
    tests: tuple[str, ...]
    functions: tuple[str, ...] = ()


TARGETS: dict[str, Target] = {
    "scoring": Target(("pilepick/env/scoring.py",), ("tests/test_env_scoring.py",)),
    "policies": Target(("pilepick/policies/base.py", "pilepick/policies/pixels.py"),
                       ("tests/test_policies_base.py", "tests/test_policies_pixels.py",
                        "tests/test_policies_planner.py", "tests/test_policies_filters.py",
                        "tests/test_policies_pixels_by_hand.py")),
    "occlusion": Target(("pilepick/sim/occlusion.py",),
                        ("tests/test_sim_occlusion.py", "tests/test_sim_occlusion_properties.py")),
    "metrics": Target(("pilepick/segment/metrics.py",),
                      ("tests/test_segment_metrics.py", "tests/test_segment_metrics_paper_terms.py",
                       "tests/test_segment_metrics_ap_and_groups.py")),
    "synthesis": Target(("pilepick/data/synthesis.py",),
                        ("tests/test_data_synthesis.py", "tests/test_data_synthesis_augmentation.py",
                         "tests/test_data_synthesis_rules.py")),
    "ik": Target(("pilepick/robot/ik.py",), ("tests/test_robot_ik.py", "tests/test_robot_ik_counts_and_errors.py")),
    "checkpointing": Target(("pilepick/segment/trainer.py",), ("tests/test_segment_checkpointing.py",),
                            ("pilepick.segment.trainer.x__validate__mutmut_*",
                             "pilepick.segment.trainer.x__save_checkpoint__mutmut_*",
                             "pilepick.segment.trainer.x__load_checkpoint__mutmut_*",
                             "pilepick.segment.trainer.x__with_config_defaults__mutmut_*")),
}

KILLED = {"killed", "timeout", "segfault", "caught by type check"}
HELPERS = ("tests/conftest.py", "tests/segment_helpers.py")


@dataclass
class Figures:
    """Mutants of one module by outcome; ``score`` = killed / (killed + survived + no tests)."""

    module: str
    killed: int = 0
    survived: int = 0
    no_tests: int = 0
    other: int = 0  # not checked, skipped, suspicious, interrupted
    seconds: float = 0.0
    survivors: tuple[str, ...] = ()

    @property
    def score(self) -> float:
        judged = self.killed + self.survived + self.no_tests
        return self.killed / judged if judged else 0.0


def prepare(name: str, target: Target, out: Path) -> Path:
    """A fresh scratch project for ``name``: the package, the selected tests, a mutmut config."""
    work = out / name
    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(ROOT / "pilepick", work / "pilepick", ignore=shutil.ignore_patterns("__pycache__"))
    (work / "tests").mkdir()
    for test in (*HELPERS, *target.tests):
        if (ROOT / test).exists():
            shutil.copy2(ROOT / test, work / test)
    tests = [t for t in target.tests if (ROOT / t).exists()]
    lines = ["[tool.mutmut]", 'source_paths = ["pilepick"]',
             f"only_mutate = {json.dumps(list(target.sources))}",
             f"pytest_add_cli_args_test_selection = {json.dumps(tests)}",
             'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]',
             "use_git_change_detection = false", "track_dependencies = false", "",
             "[tool.pytest.ini_options]", 'testpaths = ["tests"]', "timeout = 600", ""]
    (work / "pyproject.toml").write_text("\n".join(lines), encoding="utf-8")
    return work


def run_mutmut(name: str, target: Target, work: Path, children: int, timeout: float) -> Figures:
    """Run mutmut in ``work`` and count the outcomes from its state files."""
    env = {**os.environ, "PILEPICK_ASSETS": str(ROOT / "assets"), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    env.pop("PYTHONPATH", None)
    cmd = [sys.executable, "-m", "mutmut", "run", "--max-children", str(children), *target.functions]
    start = time.perf_counter()
    log = (work / "mutmut.log").open("w", encoding="utf-8")
    try:
        subprocess.run(cmd, cwd=work, env=env, stdout=log, stderr=subprocess.STDOUT, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        print(f"{name}: mutmut stopped after {timeout:.0f} s; counting what it finished", file=sys.stderr)
    finally:
        log.close()
    return count(name, target, work, time.perf_counter() - start)


def count(name: str, target: Target, work: Path, seconds: float) -> Figures:
    """Outcome counts of ``name``'s mutants from ``mutants/**/*.py.meta`` (mutmut's own status names)."""
    import fnmatch

    from mutmut.stats import status_by_exit_code

    figures = Figures(name, seconds=round(seconds, 1))
    survivors: list[str] = []
    for source in target.sources:
        meta = work / "mutants" / (source + ".meta")
        if not meta.exists():
            continue
        exit_codes = json.loads(meta.read_text(encoding="utf-8")).get("exit_code_by_key", {})
        for key, code in sorted(exit_codes.items()):
            if target.functions and not any(fnmatch.fnmatch(key, f) for f in target.functions):
                continue
            status = status_by_exit_code[code]
            if status in KILLED:
                figures.killed += 1
            elif status == "survived":
                figures.survived += 1
                survivors.append(key)
            elif status == "no tests":
                figures.no_tests += 1
                survivors.append(key)
            else:
                figures.other += 1
    figures.survivors = tuple(survivors)
    return figures


def table(rows: list[Figures]) -> str:
    """Markdown table of the figures."""
    lines = ["| module | mutants | killed | survived | no tests | killed % | minutes |",
             "|---|---|---|---|---|---|---|"]
    for f in rows:
        total = f.killed + f.survived + f.no_tests
        lines.append(f"| {f.module} | {total} | {f.killed} | {f.survived} | {f.no_tests} | "
                     f"{100 * f.score:.0f} % | {f.seconds / 60:.1f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", help=f"some of {', '.join(TARGETS)} (default: all)")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "mutation")
    parser.add_argument("--children", type=int, default=os.cpu_count() or 2, help="parallel mutants")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds per module")
    parser.add_argument("--list", action="store_true", help="list the modules and exit")
    args = parser.parse_args(argv)
    if args.list:
        for name, target in TARGETS.items():
            print(f"{name}: {', '.join(target.sources)} <- {', '.join(target.tests)}")
        return 0
    unknown = sorted(set(args.modules) - set(TARGETS))
    if unknown:
        parser.error(f"unknown modules {unknown}; expected some of {sorted(TARGETS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.modules or list(TARGETS):
        target = TARGETS[name]
        work = prepare(name, target, args.out.resolve())
        rows.append(run_mutmut(name, target, work, args.children, args.timeout))
        print(table(rows[-1:]).splitlines()[-1], flush=True)
    print(table(rows))
    data = [{**asdict(f), "score": f.score} for f in rows]
    atomic_write_bytes(args.out / "mutation.json", json.dumps(data, indent=1).encode("utf-8"))
    return 0


if __name__ == "__main__":
    run_script(main)
