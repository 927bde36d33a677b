"""Benchmark of scanned objects against the default catalog: pile build time, env reset time, memory.

Usage:
    python benchmarks/objects.py [--piles 7] [--resets 3] [--rounds 3] [--caps none,2048,1024,512]
                                 [--objects 10] [--faces 16384] [--texture 4096] [--seed 0]

There are no real scans here, so the benchmark writes a scanned-like set deterministically into a
temporary folder, in the README's layout (one folder per object with ``<name>.obj``,
``material.mtl``, ``texture.png`` and ``metadata.json`` with the mass): the first ``--objects``
catalog shapes, each subdivided to ``--faces`` faces with 0.3 mm of scan noise, textured with a
``--texture`` x ``--texture`` image from a seeded generator (smooth colour fields with pixel
noise, like a photo), without collision parts (the convex hull is used, as in most scans).

Every configuration runs in a fresh process (so that memory is its own) with a fresh cache
folder warmed by one load first (the one-time cost of capping textures and caching hulls is
printed apart): it times ``--piles`` 8-object piles (build + settle, ``Pile.wall_time``), the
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
from pathlib import Path

import numpy as np

NUM_OBJECTS = 8  # per pile, the measurement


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
def measure(source: str, cap: int | None, piles: int, resets: int, seed: int) -> dict:
    """One configuration's figures, in this process (run by ``--worker``)."""
    import warnings

    import pilepick  # noqa: F401  (headless default)
    from pilepick.assets import load_catalog, load_external
    from pilepick.env import PilePickEnv
    from pilepick.sim.pile import make_pile
    from pilepick.sim.scene import build_scene

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the scans have no collision parts
        catalog = load_catalog() if source == "catalog" else load_external(source, max_texture_size=cap)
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


def _run_worker(source: str, cap: int | None, cache: Path, args: argparse.Namespace, piles: int,
                resets: int) -> dict:
    env = {**os.environ, "PILEPICK_CACHE": str(cache)}
    job = json.dumps({"source": source, "cap": cap, "piles": piles, "resets": resets, "seed": args.seed})
    out = subprocess.run([sys.executable, __file__, "--worker", job], env=env, capture_output=True, text=True,
                         check=False, timeout=1800)
    if out.returncode != 0:
        raise SystemExit(f"worker {source} (cap {cap}) failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _values(rows: list[dict], key: str) -> list[float]:
    """Every value of ``key`` over the rounds (lists of times are pooled)."""
    out: list[float] = []
    for row in rows:
        out += row[key] if isinstance(row[key], list) else [row[key]]
    return out


def _cap_label(cap: int | None) -> str:
    return "uncapped" if cap is None else f"capped at {cap}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--piles", type=int, default=7, help="piles per configuration and round (default 7)")
    parser.add_argument("--resets", type=int, default=3, help="env resets per configuration and round (default 3)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds over the configurations (default 3)")
    parser.add_argument("--caps", default="none,2048,1024,512", help="max_texture_size values (none: uncapped)")
    parser.add_argument("--objects", type=int, default=10, help="objects of the scanned set (default 10)")
    parser.add_argument("--faces", type=int, default=16384, help="faces per scanned mesh (default 16384)")
    parser.add_argument("--texture", type=int, default=4096, help="texture side, pixels (default 4096)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        job = json.loads(args.worker)
        print(json.dumps(measure(job["source"], job["cap"], job["piles"], job["resets"], job["seed"])))
        return
    if args.objects < NUM_OBJECTS:
        parser.error(f"--objects must be at least {NUM_OBJECTS} (the objects of a pile, without duplicates)")
    caps = [None if c.strip().lower() == "none" else int(c) for c in args.caps.split(",")]
    with tempfile.TemporaryDirectory(prefix="pilepick-scans-") as tmp:
        t0 = time.perf_counter()
        folder = write_scanned_set(Path(tmp) / "scans", args.objects, args.faces, args.texture, args.seed)
        print(f"wrote {args.objects} scanned-like objects ({args.faces} faces, {args.texture} x {args.texture} "
              f"textures) in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        configs = [("default catalog", "catalog", None)] + [(f"scans, {_cap_label(c)}", str(folder), c) for c in caps]
        first_load = {}
        for label, source, cap in configs:  # a fresh cache per configuration, warmed by one load
            cache = Path(tmp) / f"cache-{len(first_load)}"
            first_load[label] = (_run_worker(source, cap, cache, args, 1, 1)["load"], cache)
        results: dict[str, list[dict]] = {label: [] for label, _, _ in configs}
        for round_ in range(args.rounds):
            for label, source, cap in configs:
                results[label].append(_run_worker(source, cap, first_load[label][1], args, args.piles, args.resets))
                print(f"round {round_ + 1}: {label}: {results[label][-1]}", file=sys.stderr)
    med = {label: {k: statistics.median(_values(rows, k)) for k in rows[0]} for label, rows in results.items()}
    base = med["default catalog"]
    print(f"{NUM_OBJECTS}-object piles: medians of {args.rounds} rounds x {args.piles} piles and {args.resets} env "
          f"resets (floating robot), each configuration in a fresh process; {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f} at the end\n")
    print("| objects | first load (cold cache) | load | scene compile | pile build | vs catalog | env reset | "
          "vs catalog | peak RSS | vs catalog |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, m in med.items():
        print(f"| {label} | {first_load[label][0]:.2f} s | {m['load']:.2f} s | {m['compile'] * 1e3:.0f} ms | "
              f"{m['pile'] * 1e3:.0f} ms | {m['pile'] / base['pile']:.2f}x | {m['reset'] * 1e3:.0f} ms | "
              f"{m['reset'] / base['reset']:.2f}x | {m['rss_mb']:.0f} MB | {m['rss_mb'] / base['rss_mb']:.2f}x |")


if __name__ == "__main__":
    main()
