"""Benchmark of scanned objects against the default catalog: pile build time, env reset time, memory.

Usage:
    python benchmarks/objects.py [--piles 7] [--resets 3] [--rounds 3] [--configs CONFIGS]
                                 [--objects 10] [--faces 16384] [--texture 4096] [--seed 0]

``--configs`` lists the scanned set's loader settings, each ``TEXTURE/FACES`` (``max_texture_size``
/ ``max_visual_faces``, ``none``: uncapped), a ``+plain`` suffix building its scenes without the
compile's memory levers (MuJoCo's compile threads and ``malloc_trim`` after it, see
``pilepick.sim.scene``), as before they existed; default: none/none+plain, 1024/none+plain,
1024/none, 2048/5000, 1024/8000, 1024/5000, 1024/2500, 512/5000.

There are no real scans here, so the benchmark writes a scanned-like set deterministically into a
temporary folder, in the README's layout (one folder per object with ``<name>.obj``,
``material.mtl``, ``texture.png`` and ``metadata.json`` with the mass): the first ``--objects``
catalog shapes, each subdivided to ``--faces`` faces with 0.3 mm of scan noise, textured with a
``--texture`` x ``--texture`` image from a seeded generator (smooth colour fields with pixel
noise, like a photo), without collision parts (the convex hull is used, as in most scans).

Every configuration runs in a fresh process (so that memory is its own) with a fresh cache
folder warmed by one load first (the one-time cost of capping textures, simplifying meshes and
caching hulls is printed apart): it times ``--piles`` 8-object piles (build + settle, ``Pile.wall_time``), the
scene compile of 8 objects, and ``--resets`` resets of ``PilePick-v0`` (floating robot, 8
objects), then reports its peak resident memory (``VmHWM`` of ``/proc/self/status``: the peak
of this program, where ``ru_maxrss`` would keep the parent's from before the ``exec``). Rounds
alternate the configurations; each time is the median over all piles (resets, compiles) of all
rounds, memory the median over rounds. Ratios are to the default catalog measured in the same
run. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pilepick.assets.derived import DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES
from common import run_script  # (beside this script)

NUM_OBJECTS = 8  # per pile, the measurement
DEFAULT_CONFIGS = "none/none+plain,1024/none+plain,1024/none,2048/5000,1024/8000,1024/5000,1024/2500,512/5000"


def write_scanned_set(folder: Path, objects: int, faces: int, texture: int, seed: int) -> Path:
    """Write the scanned-like set (see the module's text) into ``folder``; returns it."""
    import cv2
    import trimesh

    from pilepick.assets import load_catalog

    rng = np.random.default_rng(seed)
    catalog = load_catalog()
    for model in list(catalog)[:objects]:
        out = folder / model.name
        out.mkdir(parents=True, exist_ok=True)
        mesh = _dense(trimesh.load(model.visual_mesh, force="mesh"), faces)
        mesh.vertices += rng.normal(scale=3e-4, size=mesh.vertices.shape)
        _write_obj(out / f"{model.name}.obj", mesh)
        (out / "material.mtl").write_text("newmtl skin\nKd 1 1 1\nmap_Kd texture.png\n")
        cv2.imwrite(str(out / "texture.png"), _photo_like(rng, texture), [cv2.IMWRITE_PNG_COMPRESSION, 1])
        (out / "metadata.json").write_text(json.dumps({"mass": model.mass}))
    return folder


def _dense(mesh, faces: int):  # noqa: ANN001, ANN202 - trimesh.Trimesh
    """``mesh`` subdivided to ``faces`` faces (whole passes, then the first faces once more)."""
    while len(mesh.faces) * 4 <= faces:
        mesh = mesh.subdivide()
    extra = (faces - len(mesh.faces)) // 3  # each subdivided face becomes 4
    return mesh.subdivide(face_index=np.arange(extra)) if extra > 0 else mesh


def _write_obj(path: Path, mesh) -> None:  # noqa: ANN001 - trimesh.Trimesh
    """An OBJ with cylindrical UVs, one per vertex, using ``material.mtl``."""
    v = mesh.vertices
    uv = np.column_stack([np.arctan2(v[:, 1], v[:, 0]) / (2 * np.pi) + 0.5,
                          (v[:, 2] - v[:, 2].min()) / (np.ptp(v[:, 2]) or 1.0)])
    lines = ["mtllib material.mtl", "usemtl skin"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in uv]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in mesh.faces + 1]
    path.write_text("\n".join(lines) + "\n")


def _photo_like(rng: np.random.Generator, size: int) -> np.ndarray:
    """(size, size, 3) uint8: a smooth random colour field with +-12 of pixel noise."""
    import cv2

    field = cv2.resize(rng.uniform(0, 255, (24, 24, 3)).astype(np.float32), (size, size),
                       interpolation=cv2.INTER_CUBIC)
    noise = rng.integers(-12, 13, size=(size, size, 3), dtype=np.int16)
    return np.clip(field.astype(np.int16) + noise, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- worker (fresh process)
@dataclass(frozen=True)
class Config:
    """One row: the scanned set's loader settings (or the default catalog)."""

    source: str  # "catalog" or the scanned set's folder
    texture: int | None = None  # max_texture_size
    faces: int | None = None  # max_visual_faces
    plain: bool = False  # without the compile's memory levers

    @property
    def label(self) -> str:
        if self.source == "catalog":
            return "default catalog"
        texture = "uncapped" if self.texture is None else f"<= {self.texture}"
        faces = "uncapped" if self.faces is None else f"<= {self.faces}"
        default = (self.texture, self.faces, self.plain) == (DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES, False)
        return (f"scans, textures {texture}, faces {faces}{', no compile levers' if self.plain else ''}"
                f"{' (default)' if default else ''}")


def parse_configs(text: str, folder: str) -> list[Config]:
    """The ``--configs`` rows (``TEXTURE/FACES[+plain]``, comma-separated) for the set in ``folder``."""
    def cap(value: str) -> int | None:
        return None if value.strip().lower() == "none" else int(value)

    rows = []
    for item in text.split(","):
        settings, _, flag = item.strip().partition("+")
        texture, _, faces = settings.partition("/")
        rows.append(Config(folder, cap(texture), cap(faces or "none"), flag == "plain"))
    return rows


def measure(config: Config, piles: int, resets: int, seed: int) -> dict:
    """One configuration's figures, in this process (run by ``--worker``)."""
    import warnings

    import pilepick  # noqa: F401  (headless default)
    import pilepick.sim.scene
    from pilepick.assets import load_catalog, load_external
    from pilepick.env import PilePickEnv
    from pilepick.sim.pile import make_pile
    from pilepick.sim.scene import build_scene

    if config.plain:  # the scenes of external objects built as catalogs' are (threads, no trim)
        pilepick.sim.scene._has_external = lambda objects: False
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the scans have no collision parts
        catalog = (load_catalog() if config.source == "catalog" else
                   load_external(config.source, max_texture_size=config.texture, max_visual_faces=config.faces))
    load = time.perf_counter() - t0
    objects = list(catalog)[:NUM_OBJECTS]
    compiles = []
    for _ in range(3):
        t0 = time.perf_counter()
        build_scene(objects)
        compiles.append(time.perf_counter() - t0)
    walls = [make_pile(s, NUM_OBJECTS, catalog=catalog).wall_time for s in range(seed, seed + piles)]
    env = PilePickEnv(catalog=catalog, robot="floating", num_objects=NUM_OBJECTS)
    reset_times = []
    for s in range(seed, seed + resets):
        t0 = time.perf_counter()
        env.reset(seed=s)
        reset_times.append(time.perf_counter() - t0)
    env.close()
    return {"load": load, "compile": compiles, "pile": walls, "reset": reset_times, "rss_mb": _peak_rss_mb()}


def _peak_rss_mb() -> float:
    """Peak resident memory of this process image, MB (Linux ``VmHWM``; elsewhere ``ru_maxrss``)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _run_worker(config: Config, cache: Path, args: argparse.Namespace, piles: int, resets: int) -> dict:
    env = {**os.environ, "PILEPICK_CACHE": str(cache)}
    job = json.dumps({"config": asdict(config), "piles": piles, "resets": resets, "seed": args.seed})
    out = subprocess.run([sys.executable, __file__, "--worker", job], env=env, capture_output=True, text=True,
                         check=False, timeout=1800)
    if out.returncode != 0:
        raise SystemExit(f"worker {config.label} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cpu_name() -> str:
    """The CPU's model name (Linux), else the platform's processor string."""
    import platform

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _values(rows: list[dict], key: str) -> list[float]:
    """Every value of ``key`` over the rounds (lists of times are pooled)."""
    out: list[float] = []
    for row in rows:
        out += row[key] if isinstance(row[key], list) else [row[key]]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--piles", type=int, default=7, help="piles per configuration and round (default 7)")
    parser.add_argument("--resets", type=int, default=3, help="env resets per configuration and round (default 3)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds over the configurations (default 3)")
    parser.add_argument("--configs", default=DEFAULT_CONFIGS,
                        help=f"the scanned set's TEXTURE/FACES[+plain] rows (default {DEFAULT_CONFIGS})")
    parser.add_argument("--objects", type=int, default=10, help="objects of the scanned set (default 10)")
    parser.add_argument("--faces", type=int, default=16384, help="faces per scanned mesh (default 16384)")
    parser.add_argument("--texture", type=int, default=4096, help="texture side, pixels (default 4096)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        job = json.loads(args.worker)
        print(json.dumps(measure(Config(**job["config"]), job["piles"], job["resets"], job["seed"])))
        return
    if args.objects < NUM_OBJECTS:
        parser.error(f"--objects must be at least {NUM_OBJECTS} (the objects of a pile, without duplicates)")
    load_at_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="pilepick-scans-") as tmp:
        t0 = time.perf_counter()
        folder = write_scanned_set(Path(tmp) / "scans", args.objects, args.faces, args.texture, args.seed)
        print(f"wrote {args.objects} scanned-like objects ({args.faces} faces, {args.texture} x {args.texture} "
              f"textures) in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        configs = [Config("catalog")] + parse_configs(args.configs, str(folder))
        first_load = {}
        for config in configs:  # a fresh cache per configuration, warmed by one load
            cache = Path(tmp) / f"cache-{len(first_load)}"
            first_load[config.label] = (_run_worker(config, cache, args, 1, 1)["load"], cache)
        results: dict[str, list[dict]] = {config.label: [] for config in configs}
        for round_ in range(args.rounds):
            for config in configs:
                label = config.label
                results[label].append(_run_worker(config, first_load[label][1], args, args.piles, args.resets))
                print(f"round {round_ + 1}: {label}: {results[label][-1]}", file=sys.stderr)
    med = {label: {k: statistics.median(_values(rows, k)) for k in rows[0]} for label, rows in results.items()}
    base = med["default catalog"]
    print(f"{NUM_OBJECTS}-object piles: medians of {args.rounds} rounds x {args.piles} piles and {args.resets} env "
          f"resets (floating robot), each configuration in a fresh process; {_cpu_name()}, {os.cpu_count()} cores, "
          f"load average {load_at_start:.1f} at the start and {os.getloadavg()[0]:.1f} at the end\n")
    print("| objects | first load (cold cache) | load | scene compile | pile build | vs catalog | env reset | "
          "vs catalog | peak RSS | vs catalog |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, m in med.items():
        print(f"| {label} | {first_load[label][0]:.2f} s | {m['load']:.2f} s | {m['compile'] * 1e3:.0f} ms | "
              f"{m['pile'] * 1e3:.0f} ms | {m['pile'] / base['pile']:.2f}x | {m['reset'] * 1e3:.0f} ms | "
              f"{m['reset'] / base['reset']:.2f}x | {m['rss_mb']:.0f} MB | {m['rss_mb'] / base['rss_mb']:.2f}x |")


if __name__ == "__main__":
    run_script(main)
