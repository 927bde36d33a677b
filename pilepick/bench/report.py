"""Summaries with 95 % confidence intervals, and the benchmark's files: results.json, results.md,
a bar chart and one GIF per policy.

results.json holds the config, the summaries, every episode's row and the machine the figures
came from (:func:`pilepick.core.provenance.provenance`: the CPU and its vector extensions, the
library versions, the commit); results.md names the machine in one line (:func:`machine_line`).
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pilepick.core.errors import InvalidArgumentError
from pilepick.bench.episode import BenchConfig, EpisodeRow, run_episode
from pilepick.bench.order_breaks import order_breaks_table, summarise_order_breaks
from pilepick.core.io import atomic_write_bytes
from pilepick.core.provenance import provenance
from pilepick.env.pilepick_env import PilePickEnv
from pilepick.perception.registry import make_perception
from pilepick.policies.registry import make_policy
from pilepick.robot.recording import FrameRecorder, write_gif

Z95 = 1.959964


def wilson_interval(successes: int, n: int) -> tuple[float, float]:
    """95 % Wilson score interval of a rate."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + Z95**2 / n
    centre = (p + Z95**2 / (2 * n)) / denom
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(values: list[float]) -> tuple[float, float, float]:
    """Mean and its 95 % normal-approximation interval."""
    x = np.asarray(values, float)
    mean = float(x.mean()) if len(x) else 0.0
    half = Z95 * float(x.std(ddof=1)) / math.sqrt(len(x)) if len(x) > 1 else 0.0
    return mean, mean - half, mean + half


@dataclass(frozen=True)
class PolicySummary:
    """Per-policy results: rates with Wilson intervals, means with normal intervals."""

    policy: str
    episodes: int
    success: float
    success_ci: tuple[float, float]
    order_correct: float
    order_correct_ci: tuple[float, float]
    mean_picks: float
    mean_picks_ci: tuple[float, float]
    unnecessary_picks: float
    premature_target_picks: float
    failed_picks: float
    collateral: float
    wall_time_per_episode: float


def summarise(rows: list[EpisodeRow], policy: str) -> PolicySummary:
    mine = [r for r in rows if r.policy == policy]
    n = len(mine)
    if not n:
        raise InvalidArgumentError(f"no episodes of policy {policy!r} among the rows (their policies: "
                                   f"{sorted({r.policy for r in rows})})")
    success = sum(r.scores["success"] for r in mine)
    order = sum(r.scores["order_correct"] for r in mine)
    picks = mean_interval([r.scores["num_picks"] for r in mine])

    def mean(key: str) -> float:
        return float(np.mean([r.scores[key] for r in mine])) if mine else 0.0

    return PolicySummary(
        policy=policy, episodes=n, success=success / n, success_ci=wilson_interval(success, n),
        order_correct=order / n, order_correct_ci=wilson_interval(order, n),
        mean_picks=picks[0], mean_picks_ci=(picks[1], picks[2]),
        unnecessary_picks=mean("unnecessary_picks"), premature_target_picks=mean("premature_target_picks"),
        failed_picks=mean("failed_picks"), collateral=mean("collateral"),
        wall_time_per_episode=float(np.mean([r.wall_time for r in mine])))


def markdown_table(summaries: list[PolicySummary]) -> str:
    lines = ["| policy | success | order correct | picks | unnecessary | premature target | failed picks | "
             "collateral | wall s / episode |", "|---|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        lines.append(
            f"| {s.policy} | {s.success:.0%} [{s.success_ci[0]:.0%}, {s.success_ci[1]:.0%}] | "
            f"{s.order_correct:.0%} [{s.order_correct_ci[0]:.0%}, {s.order_correct_ci[1]:.0%}] | "
            f"{s.mean_picks:.2f} [{s.mean_picks_ci[0]:.2f}, {s.mean_picks_ci[1]:.2f}] | {s.unnecessary_picks:.2f} | "
            f"{s.premature_target_picks:.2f} | {s.failed_picks:.2f} | {s.collateral:.2f} | "
            f"{s.wall_time_per_episode:.2f} |")
    return "\n".join(lines)


def _atomic_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def bar_chart(path: Path, summaries: list[PolicySummary], title: str) -> None:
    """Success and order-correct rates per policy with 95 % intervals, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(len(summaries))
    fig, ax = plt.subplots(figsize=(1.8 + 1.4 * len(summaries), 3.6), dpi=110)
    for offset, key, label in ((-0.2, "success", "success"), (0.2, "order_correct", "order correct")):
        values = np.array([getattr(s, key) for s in summaries])
        ci = np.array([getattr(s, f"{key}_ci") for s in summaries])
        ax.bar(x + offset, values, 0.38, label=label,
               yerr=np.abs(np.stack([values - ci[:, 0], ci[:, 1] - values])), capsize=3)
    ax.set_xticks(x, [s.policy for s in summaries])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("rate (95 % CI)")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())


class GifRecorder:
    """An :class:`~pilepick.bench.episode.EpisodeRecorder` that films the episode from a camera.

    Args:
        camera: Camera of the scene (default the oblique one).
        every: Robot control ticks between frames.

    After the episode, :attr:`frames` holds (H, W, 3) uint8 frames: the start, the robot's motion
    and the end.
    """

    def __init__(self, camera: str = "oblique", every: int = 6) -> None:
        self.camera, self.every = camera, every
        self.frames: list[np.ndarray] = []
        self._recorder: FrameRecorder | None = None

    def on_reset(self, env: PilePickEnv) -> None:
        self._recorder = FrameRecorder(env.renderer, self.camera, every=self.every)
        self._recorder.attach(env.robot)
        self._recorder.capture()
        self.frames = self._recorder.frames

    def on_step(self, env: PilePickEnv) -> None:
        pass  # frames come from the robot's ticks

    def on_end(self, env: PilePickEnv) -> None:
        if self._recorder is not None:
            self._recorder.capture()
            self._recorder.detach(env.robot)


def record_episode_gif(path: Path, config: BenchConfig, policy_name: str, episode: int = 0, every: int = 6) -> None:
    """Run one episode of a policy (the benchmark's loop, same seed) and write it, filmed from the
    oblique camera, as a GIF."""
    env = PilePickEnv(config.env_config())
    try:
        recorder = GifRecorder("oblique", every)
        run_episode(env, make_policy(policy_name), make_perception(config.perception, **config.perception_options()),
                    config.seed + episode, episode, recorder=recorder)
        write_gif(path, recorder.frames)
    finally:
        env.close()


def machine_line(record: dict) -> str:
    """One line naming a :func:`~pilepick.core.provenance.provenance` record's machine, e.g.
    ``AMD EPYC 7B13 (avx2, fma), 2 cores; mujoco 4.0.1, torch 2.9.0, numpy 2.3.0; commit 1a2b3c4d``."""
    flags = ", ".join(record.get("cpu_flags") or []) or "none of the vector extensions recorded"
    versions = record.get("versions") or {}
    libraries = ", ".join(f"{name} {versions.get(name)}" for name in ("mujoco", "torch", "numpy"))
    commit = record.get("commit")
    if commit is None:
        where = "no git checkout"
    else:
        where = f"commit {commit[:8]}" + (" with local changes" if commit.endswith("-dirty") else "")
    return f"{record.get('cpu')} ({flags}), {record.get('cores')} cores; {libraries}; {where}"


def write_report(out: Path, config: BenchConfig, rows: list[EpisodeRow], gifs: bool = True,
                 order_breaks: bool = False) -> list[PolicySummary]:
    """Write results.json, results.md, success.png and (optionally) one GIF per policy into ``out``.

    ``order_breaks``: also each policy's order-breaking picks by cause
    (:func:`~pilepick.bench.order_breaks.summarise_order_breaks`), in results.json's
    ``order_breaks`` and as a table in results.md.
    """
    out.mkdir(parents=True, exist_ok=True)
    summaries = [summarise(rows, p) for p in config.policies]
    machine = provenance()
    breaks = [summarise_order_breaks(rows, p) for p in config.policies] if order_breaks else []
    _atomic_text(out / "results.json", json.dumps(
        {"config": asdict(config), "provenance": machine, "summary": [asdict(s) for s in summaries],
         **({"order_breaks": [b.to_dict() for b in breaks]} if order_breaks else {}),
         "episodes": [r.to_dict() for r in rows]},
        indent=1))
    title = (f"{config.episodes} episodes per policy, {config.difficulty} targets, {config.num_objects} objects, "
             f"{config.perception} perception, {config.robot}, {config.width} x {config.height} images")
    text = f"# pilepick bench\n\n{title}\n\nMachine: {machine_line(machine)}\n\n{markdown_table(summaries)}\n"
    if order_breaks:
        text += f"\n## Where the order breaks\n\n{order_breaks_table(breaks)}\n"
    _atomic_text(out / "results.md", text)
    bar_chart(out / "success.png", summaries, title)
    if gifs:
        for policy in config.policies:
            record_episode_gif(out / f"episode_{policy}.gif", config, policy)
    return summaries
