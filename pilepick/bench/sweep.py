"""Benchmark sweeps: every cell of a grid policies x num_objects x difficulty x perception x robot,
on either backend, resumable, with one table and one plot per sweep.

A *cell* is one policy on one setting (num_objects, difficulty, perception, robot): ``episodes``
episodes with seeds ``seed, seed + 1, ...``, the same piles for every policy of a setting. Each
finished cell is saved at once as ``OUT/cells/<cell>.json`` (its config, summary and episodes);
a rerun skips the cells whose file holds the same config, so an interrupted or partly failed sweep
resumes where it stopped. At the end ``OUT/sweep.md`` (one row per cell) and ``OUT/sweep.png``
(success and order-correct rates against num_objects, one line per policy / perception / robot /
difficulty) are written from all the cells' files.
"""

from __future__ import annotations

import io
import itertools
import json
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from pilepick.bench.backends import make_backend
from pilepick.bench.episode import BenchConfig, EpisodeRow, EpisodeTask, episode_tasks
from pilepick.bench.report import summarise
from pilepick.bench.benchmark import run_tasks
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.core.io import atomic_write_bytes
from pilepick.core.limits import MAX_EPISODES
from pilepick.policies.registry import check_distinct_policies

__all__ = ["SweepCell", "SweepGrid", "grid_from_mapping", "load_grid", "read_grid_mapping",
           "run_sweep", "sweep_table"]


@dataclass(frozen=True)
class SweepGrid:
    """The grid of a sweep: every combination of the listed values is a cell.

    Attributes:
        policies: Policy names.
        num_objects: Objects per pile.
        difficulty: ``any`` / ``occluded``.
        perception: Perception specs, each a name with its settings or not (``oracle``,
            ``relook:proposals=200,score_threshold=0.3``; a setting left out: its default).
        robot: ``arm`` / ``floating``.
        episodes: Episodes per cell.
        seed: Seed of episode 0 of every cell.

    Every value is checked when the grid is made (types, counts, unknown policy, perception, robot
    or difficulty, missing weights, at most :data:`~pilepick.core.limits.MAX_EPISODES` episodes in
    all), so a bad grid is rejected before anything runs.
    """

    policies: tuple[str, ...] = ("greedy", "occlusion")
    num_objects: tuple[int, ...] = (10,)
    difficulty: tuple[str, ...] = ("occluded",)
    perception: tuple[str, ...] = ("oracle",)
    robot: tuple[str, ...] = ("floating",)
    episodes: int = 20
    seed: int = 0

    def __post_init__(self) -> None:
        for name in _LISTS:
            _check_list(name, getattr(self, name))
        check_distinct_policies("the grid's policies", self.policies)
        _check_int("episodes", self.episodes, 1)
        _check_int("seed", self.seed, 0)
        total = len(self.policies) * len(self.num_objects) * len(self.difficulty) * len(self.perception) \
            * len(self.robot) * self.episodes
        if total > MAX_EPISODES:
            raise InvalidArgumentError(
                f"the grid's {total:,} episodes ({total // self.episodes:,} cells x {self.episodes:,}) exceed "
                f"{MAX_EPISODES:,} in one sweep: every episode's row is kept until its cell is saved; split the "
                "grid or use fewer episodes")
        list(self.configs())  # BenchConfig checks every name and value

    def configs(self) -> Iterable[BenchConfig]:
        """One config per setting (all policies), in grid order."""
        for n, difficulty, perception, robot in itertools.product(self.num_objects, self.difficulty,
                                                                  self.perception, self.robot):
            yield BenchConfig(episodes=self.episodes, policies=self.policies, perception=perception,
                              difficulty=difficulty, robot=robot, seed=self.seed, num_objects=n)

    def cells(self) -> list[SweepCell]:
        return [SweepCell(p, c.num_objects, c.difficulty, c.perception, c.robot)
                for c in self.configs() for p in self.policies]


@dataclass(frozen=True)
class SweepCell:
    """One policy on one setting."""

    policy: str
    num_objects: int
    difficulty: str
    perception: str
    robot: str

    @property
    def key(self) -> str:
        return f"{self.policy}_n{self.num_objects}_{self.difficulty}_{self.perception}_{self.robot}"

    def config(self, grid: SweepGrid) -> BenchConfig:
        return BenchConfig(episodes=grid.episodes, policies=(self.policy,), perception=self.perception,
                           difficulty=self.difficulty, robot=self.robot, seed=grid.seed,
                           num_objects=self.num_objects)


_LISTS = ("policies", "num_objects", "difficulty", "perception", "robot")
#: The element type of each list of a grid.
_ELEMENT = {"policies": str, "num_objects": int, "difficulty": str, "perception": str, "robot": str}


def _check_int(name: str, value: object, lowest: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < lowest:
        raise InvalidArgumentError(f"grid {name} must be a whole number >= {lowest}, got {value!r}")


def _check_list(name: str, values: tuple) -> None:
    """InvalidArgumentError unless ``values`` are one or more distinct values of the field's type
    (num_objects: whole numbers >= 1)."""
    kind = _ELEMENT[name]
    if not isinstance(values, tuple) or not values:
        raise InvalidArgumentError(f"grid {name} must list one or more values, got {values!r}")
    for value in values:
        if kind is int:
            _check_int(name, value, 1)
        elif not isinstance(value, str):
            raise InvalidArgumentError(f"grid {name} must be names (text), got {value!r} ({type(value).__name__})")
    if len(set(values)) != len(values):
        raise InvalidArgumentError(f"grid {name} {list(values)} must list distinct values")


def grid_from_mapping(data: dict) -> SweepGrid:
    """A grid from a mapping of the :class:`SweepGrid` fields (a list or a single value each)."""
    if not isinstance(data, dict):
        raise InvalidArgumentError(f"a sweep grid must be a mapping of {[f.name for f in fields(SweepGrid)]}, "
                                   f"got {type(data).__name__}")
    known = {f.name for f in fields(SweepGrid)}
    unknown = sorted(str(k) for k in set(data) - known)
    if unknown:
        raise InvalidArgumentError(f"unknown grid keys {unknown}; expected some of {sorted(known)}")
    values = {k: tuple(v) if isinstance(v, (list, tuple)) else (v,) if k in _LISTS else v for k, v in data.items()}
    return SweepGrid(**values)


def read_grid_mapping(path: Path | str) -> dict:
    """The mapping in a ``.json``, ``.yaml`` or ``.yml`` grid file, unchecked (see :func:`load_grid`).

    Raises:
        AssetFileError: no such file.
        InvalidArgumentError: another suffix.
        CorruptFileError: not valid JSON / YAML (a syntax error, a tag safe YAML does not load)
            or not a mapping; the message names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise AssetFileError(f"sweep grid file {path} does not exist")
    if path.suffix not in (".json", ".yaml", ".yml"):
        raise InvalidArgumentError(f"sweep grid file {path} must end in .json, .yaml or .yml")
    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text) if path.suffix == ".json" else _yaml_load(text)
    except ValueError as exc:  # JSON errors, bytes that are not UTF-8
        raise CorruptFileError(f"sweep grid file {path} cannot be read: {exc}") from None
    if not isinstance(data, dict):
        raise CorruptFileError(f"sweep grid file {path} must hold a mapping of {[f.name for f in fields(SweepGrid)]}, "
                               f"got {type(data).__name__}")
    return data


def _yaml_load(text: str) -> object:
    """Safe YAML; every YAML error (syntax, an unknown tag) becomes a ValueError with its one-line reason."""
    try:
        import yaml
    except ImportError as exc:
        raise ValueError(f"YAML needs the pyyaml package ({exc}); or write the grid as .json") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ValueError(f"{problem}{where}") from None


def load_grid(path: Path | str) -> SweepGrid:
    """A grid from a ``.json``, ``.yaml`` or ``.yml`` file holding a mapping of the grid's fields."""
    path = Path(path)
    try:
        return grid_from_mapping(read_grid_mapping(path))
    except InvalidArgumentError as exc:
        raise InvalidArgumentError(f"sweep grid file {path}: {exc}") from None


def _cell_file(out: Path, cell: SweepCell) -> Path:
    return out / "cells" / f"{cell.key}.json"


def _finished(out: Path, cell: SweepCell, config: BenchConfig) -> dict | None:
    """The saved cell if it exists and was run with ``config``."""
    path = _cell_file(out, cell)
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except ValueError:
        return None  # a damaged file: run the cell again
    return data if data.get("config") == json.loads(json.dumps(asdict(config))) else None


def _save_cell(out: Path, cell: SweepCell, config: BenchConfig, rows: list[EpisodeRow]) -> None:
    data = {"cell": asdict(cell), "config": asdict(config), "summary": asdict(summarise(rows, cell.policy)),
            "episodes": [r.to_dict() for r in rows]}
    atomic_write_bytes(_cell_file(out, cell), json.dumps(data, indent=1).encode("utf-8"))


@dataclass
class SweepResult:
    """What a sweep run did: cells in grid order with their summaries, and which ran now."""

    cells: list[SweepCell]
    summaries: list[dict]
    ran: list[str]
    skipped: list[str]


def run_sweep(grid: SweepGrid, out: Path | str, backend: str = "local", address: str | None = None,
              workers: int | None = None, progress: bool = True,
              on_cell: Callable[[SweepCell], None] | None = None) -> SweepResult:
    """Run the grid's unfinished cells on ``backend`` and write ``sweep.md`` and ``sweep.png``.

    Raises:
        EpisodeFailedError: some episodes failed twice; every finished cell is saved, and a rerun
            runs only the others.
    """
    out = Path(out)
    (out / "cells").mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / "grid.json", json.dumps(asdict(grid), indent=1).encode("utf-8"))
    cells = grid.cells()
    pending = [c for c in cells if _finished(out, c, c.config(grid)) is None]
    skipped = [c.key for c in cells if c not in pending]
    if pending:
        _run_cells(grid, pending, out, backend, address, workers, progress, on_cell)
    summaries = [_finished(out, c, c.config(grid))["summary"] for c in cells]  # type: ignore[index]
    atomic_write_bytes(out / "sweep.md", (f"# pilepick sweep\n\n{grid.episodes} episodes per cell, seed "
                                          f"{grid.seed}\n\n{sweep_table(cells, summaries)}\n").encode("utf-8"))
    sweep_plot(out / "sweep.png", cells, summaries, f"{grid.episodes} episodes per cell")
    return SweepResult(cells=cells, summaries=summaries, ran=[c.key for c in pending], skipped=skipped)


def _run_cells(grid: SweepGrid, pending: list[SweepCell], out: Path, backend: str, address: str | None,
               workers: int | None, progress: bool, on_cell: Callable[[SweepCell], None] | None) -> None:
    """All episodes of the pending cells in one run (one backend, its workers kept throughout);
    each cell is saved as soon as its last episode arrives."""
    configs = {cell: cell.config(grid) for cell in pending}
    cell_of = {config: cell for cell, config in configs.items()}
    tasks = [task for config in configs.values() for task in episode_tasks(config)]
    rows: dict[SweepCell, list[EpisodeRow]] = {cell: [] for cell in pending}

    def on_row(task: EpisodeTask, row: EpisodeRow) -> None:
        cell = cell_of[task.config]
        rows[cell].append(row)
        if len(rows[cell]) == grid.episodes:
            _save_cell(out, cell, task.config, sorted(rows[cell], key=lambda r: r.episode))
            if on_cell is not None:
                on_cell(cell)

    with make_backend(backend, workers=workers, address=address) as runner:
        run_tasks(tasks, runner, progress, on_row=on_row)


def sweep_table(cells: list[SweepCell], summaries: list[dict]) -> str:
    """A markdown table, one row per cell: its setting and its scores."""
    lines = ["| policy | objects | difficulty | perception | robot | episodes | success | order correct | picks | "
             "unnecessary | failed picks |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c, s in zip(cells, summaries):
        lines.append(
            f"| {c.policy} | {c.num_objects} | {c.difficulty} | {c.perception} | {c.robot} | {s['episodes']} | "
            f"{s['success']:.0%} [{s['success_ci'][0]:.0%}, {s['success_ci'][1]:.0%}] | "
            f"{s['order_correct']:.0%} [{s['order_correct_ci'][0]:.0%}, {s['order_correct_ci'][1]:.0%}] | "
            f"{s['mean_picks']:.2f} | {s['unnecessary_picks']:.2f} | {s['failed_picks']:.2f} |")
    return "\n".join(lines)


def sweep_plot(path: Path, cells: list[SweepCell], summaries: list[dict], title: str) -> None:
    """Success and order-correct rates (95 % Wilson intervals) against objects per pile, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines: dict[str, list[tuple[int, dict]]] = {}
    for c, s in zip(cells, summaries):
        lines.setdefault(f"{c.policy} / {c.perception} / {c.robot} / {c.difficulty}", []).append((c.num_objects, s))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110, sharey=True)
    for ax, key, label in ((axes[0], "success", "success"), (axes[1], "order_correct", "order correct")):
        for name, points in lines.items():
            points.sort(key=lambda p: p[0])
            x = np.array([p[0] for p in points])
            y = np.array([p[1][key] for p in points])
            ci = np.array([p[1][f"{key}_ci"] for p in points])
            ax.errorbar(x, y, yerr=np.abs(np.stack([y - ci[:, 0], ci[:, 1] - y])), marker="o", capsize=3,
                        label=name)
        ax.set_xlabel("objects per pile")
        ax.set_title(label, fontsize=9)
        ax.set_ylim(0, 1.05)
    axes[0].set_ylabel("rate (95 % CI)")
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())

