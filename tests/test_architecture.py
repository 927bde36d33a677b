"""The house stays as drawn: read ``pilepick/`` with ``ast`` and check every import against the layers.

Layers (a package may import only the packages listed for it):

* ``core``: errors, atomic I/O and image files, argument checks, the instance type, the default
  image size. Imports no
  other pilepick package.
* physics wing, each above the one before: ``assets`` -> ``sim`` -> ``robot`` -> ``env``.
* vision wing, each above the one before: ``data`` -> ``segment`` -> ``perception`` -> ``policies``.
* on top: ``bench`` (may import anything but ``cli``) and ``cli`` (anything).

Where the vision wing stands on the physics wing (documented edges, not a whitelist of mistakes):

* ``data`` may import ``assets`` and ``sim``: it renders its training data (annotated piles,
  instance images, the empty tote for synthesis) with the simulator, and converts ground truth
  to the on-disk format.
* ``perception`` (and what is above it) may import ``pilepick.sim.occlusion`` only: the one
  occlusion-status function that runs on ground truth and predictions alike, so the oracle and
  the learned perception are judged by the same rule; and ``pilepick.assets.catalog`` only,
  for the assets folder that holds the shipped weights.

Every import counts: top-level, deferred (inside a function) and ``TYPE_CHECKING`` ones. No two
modules may import each other, directly or through others (importing a package's
``__init__`` counts as importing that module; a submodule does not implicitly import its parent).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "pilepick"

CORE = {"core"}
PHYSICS = ["assets", "sim", "robot", "env"]
VISION = ["data", "segment", "perception", "policies"]


def _allowed_packages() -> dict[str, set[str]]:
    allowed: dict[str, set[str]] = {name: set() for name in CORE}
    for wing in (PHYSICS, VISION):
        for k, name in enumerate(wing):
            allowed[name] = CORE | set(wing[:k])
    allowed["data"] |= {"assets", "sim"}
    everything = set(PHYSICS) | set(VISION) | CORE
    allowed["bench"] = everything
    allowed["cli"] = everything | {"bench", "(root)"}
    allowed["(root)"] = everything | {"bench", "cli"}
    return allowed


ALLOWED = _allowed_packages()
#: Narrow edges: (importing package, imported package) -> the only modules it may import there.
NARROW = {(pkg, "sim"): {"pilepick.sim.occlusion"} for pkg in ("perception", "policies")}
NARROW |= {(pkg, "assets"): {"pilepick.assets.catalog"} for pkg in ("perception", "policies")}


def module_name(path: Path, root: Path) -> str:
    """Dotted module name of ``path`` inside the package folder ``root`` (``__init__`` -> the package)."""
    parts = (root.name, *path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, root: Path) -> Iterator[tuple[str, int]]:
    """(imported module, line) for every import of ``root``'s package in ``path``, anywhere in it.

    ``from a.b import c`` yields ``a.b.c`` when ``c`` is a module of the package, else ``a.b``.
    """
    pkg = root.name
    here = module_name(path, root)
    is_init = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == pkg or alias.name.startswith(pkg + "."):
                    yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".") if is_init else here.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target != pkg and not target.startswith(pkg + "."):
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                yield (sub if _is_module(root, sub) else target), node.lineno


def _is_module(root: Path, dotted: str) -> bool:
    rel = Path(*dotted.split(".")[1:])
    return (root / rel).with_suffix(".py").is_file() or (root / rel / "__init__.py").is_file()


def import_graph(root: Path) -> dict[str, dict[str, int]]:
    """Module -> {imported module: first line} for every module of the package at ``root``."""
    graph: dict[str, dict[str, int]] = {}
    for path in sorted(root.rglob("*.py")):
        edges: dict[str, int] = {}
        for target, line in imports_of(path, root):
            if target != module_name(path, root):
                edges.setdefault(target, line)
        graph[module_name(path, root)] = edges
    return graph


def package_of(module: str) -> str:
    """The layer a module belongs to: its top-level subpackage (or ``(root)``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "(root)"


def layer_violations(graph: dict[str, dict[str, int]], allowed: dict[str, set[str]],
                     narrow: dict[tuple[str, str], set[str]]) -> list[str]:
    """One line per import that goes against the layers."""
    bad = []
    for module, edges in sorted(graph.items()):
        src = package_of(module)
        for target, line in sorted(edges.items()):
            dst = package_of(target)
            if dst == src:
                continue
            only = narrow.get((src, dst))
            if only is not None and target in only:
                continue
            if dst not in allowed.get(src, set()) or only is not None:
                bad.append(f"{module} (line {line}) imports {target}: {src} may not import {dst}")
    return bad


def import_cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (each an import cycle), Tarjan's algorithm."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, {}):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                cycles.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


# --- the real package ------------------------------------------------------------------------


def test_every_package_has_a_layer() -> None:
    packages = {package_of(m) for m in import_graph(ROOT)}
    assert packages <= set(ALLOWED), packages - set(ALLOWED)


def test_no_import_against_the_layers() -> None:
    bad = layer_violations(import_graph(ROOT), ALLOWED, NARROW)
    assert not bad, "\n".join(bad)


def test_no_import_cycles() -> None:
    cycles = import_cycles(import_graph(ROOT))
    assert not cycles, cycles


def test_core_imports_nothing_above_it() -> None:
    graph = import_graph(ROOT)
    core = {m: e for m, e in graph.items() if package_of(m) == "core"}
    assert core, "pilepick.core has no modules"
    assert all(package_of(t) == "core" for edges in core.values() for t in edges)


# --- the checker itself, on a small bad package ----------------------------------------------


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


@pytest.fixture()
def bad_package(tmp_path: Path) -> Path:
    root = tmp_path / "badpkg"
    _write(root, {
        "__init__.py": "",
        "core/__init__.py": "",
        "core/checks.py": "def helper():\n    from badpkg.sim import scene  # deferred, still counted\n",
        "sim/__init__.py": "",
        "sim/scene.py": "from . import pile\n",
        "sim/pile.py": "from badpkg.sim.scene import X\n",
        "sim/occlusion.py": "from badpkg.core.checks import helper\n",
        "perception/__init__.py": "",
        "perception/base.py": "from badpkg.sim import occlusion\nfrom badpkg.sim.scene import Y\n",
        "data/__init__.py": "",
        "data/coco.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from badpkg.segment import model\n",
        "segment/__init__.py": "",
        "segment/model.py": "import badpkg.data.coco\n",
    })
    return root


def test_checker_finds_imports_against_the_layers(bad_package: Path) -> None:
    graph = import_graph(bad_package)
    assert graph["badpkg.sim.scene"] == {"badpkg.sim.pile": 1}  # a relative import, resolved
    narrow = {("perception", "sim"): {"badpkg.sim.occlusion"}}
    bad = layer_violations(graph, ALLOWED, narrow)
    assert any(line.startswith("badpkg.core.checks (line 2) imports badpkg.sim.scene") for line in bad), bad
    assert any("badpkg.perception.base (line 2) imports badpkg.sim.scene" in line for line in bad), bad
    assert not any("imports badpkg.sim.occlusion" in line for line in bad), bad  # the narrow edge
    assert any("badpkg.data.coco (line 3) imports badpkg.segment.model" in line for line in bad), bad
    assert not any(line.startswith("badpkg.segment.model") for line in bad), bad  # segment may import data


def test_checker_finds_import_cycles(bad_package: Path) -> None:
    cycles = import_cycles(import_graph(bad_package))
    assert ["badpkg.sim.pile", "badpkg.sim.scene"] in cycles
    assert ["badpkg.data.coco", "badpkg.segment.model"] in cycles
    assert len(cycles) == 2, cycles


def test_checker_passes_a_clean_package(tmp_path: Path) -> None:
    root = tmp_path / "goodpkg"
    _write(root, {"__init__.py": "", "core/__init__.py": "", "core/io.py": "",
                  "sim/__init__.py": "from goodpkg.sim.scene import build\n",
                  "sim/scene.py": "from goodpkg.core import io\n"})
    graph = import_graph(root)
    assert graph["goodpkg.sim"] == {"goodpkg.sim.scene": 1}
    assert layer_violations(graph, ALLOWED, {}) == [] and import_cycles(graph) == []
