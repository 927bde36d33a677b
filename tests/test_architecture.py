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

One name for each thing: every public name has one home, the module that defines it (a ``def``,
``class`` or assignment there), and is imported from there. The rule, checked on every module:

* **no alias assignment**: no module-level ``X = Y`` (or ``X: T = Y``, ``X = mod.Y``) where ``Y`` was
  imported from a pilepick module; ``X`` would be a second name for the same thing;
* **no re-export**: a module's ``__all__`` names only what it defines. The one exception is a
  package's ``__init__.py``, which may present the package's public API by listing names it
  imports from the package's own submodules (never from another package);
* **no alias module**: no module other than a package ``__init__.py`` whose body is imports only
  (besides its docstring and ``__all__``);
* **import from the home**: ``from pilepick.m import X`` (anywhere in ``pilepick/``, ``tests/`` or
  ``benchmarks/``) needs ``X`` defined in ``m``, a submodule of ``m``, or re-exported by a package
  ``__init__`` ``m`` from one of its own submodules. A module with a module-level ``__getattr__``
  is taken at its word.

:data:`PENDING_ALIASES` lists the modules whose violations wait on files others are editing; each
entry must still be needed (a stale entry fails). An import from an alias module is that module's
violation, so an alias module's entry covers its importers too.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "pilepick"
#: Folders whose imports of pilepick are checked to come from each name's home (besides ``pilepick/``).
IMPORTERS = [ROOT.parent / "tests", ROOT.parent / "benchmarks"]

#: Modules whose "one home for each name" violations wait on files others are editing: module -> why.
#: An alias module's entry also covers the imports from it. Each entry must still be needed.
PENDING_ALIASES: dict[str, str] = {
    "pilepick.env.pilepick_env": "imports DEFAULT_SIZE from sim.render (the env engineer's file): import it "
                                 "from core.image_size",
}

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


# --- one home for each name ------------------------------------------------------------------


@dataclass
class ModuleNames:
    """What one module binds at its top level.

    Attributes:
        path: the file.
        is_package: whether it is a package's ``__init__.py``.
        defined: names bound by anything but an import (def, class, assignment, loop target ...).
        imported: name -> (absolute module it was imported from, the name there; None for ``import a.b``).
        exported: the names of a literal ``__all__`` (empty without one).
        lazy: whether it has a module-level ``__getattr__`` (names may come from anywhere).
        imports_only: whether its body is imports only (besides the docstring and ``__all__``).
        aliases: (line, X, what Y is) for each module-level ``X = Y`` re-binding an imported pilepick name.
    """

    path: Path
    is_package: bool
    defined: set[str] = field(default_factory=set)
    imported: dict[str, tuple[str, str | None]] = field(default_factory=dict)
    exported: list[str] = field(default_factory=list)
    lazy: bool = False
    imports_only: bool = True
    aliases: list[tuple[int, str, str]] = field(default_factory=list)


def _absolute(node: ast.ImportFrom, here: str, is_package: bool) -> str:
    """The absolute module of ``from ... import`` in module ``here``."""
    if not node.level:
        return node.module or ""
    base = here.split(".") if is_package else here.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _top_level(body: list[ast.stmt]) -> Iterator[ast.stmt]:
    """The statements run at import time: ``body`` with the bodies of ``if``/``try``/``with`` opened."""
    for node in body:
        if isinstance(node, (ast.If, ast.Try, ast.With)):
            yield node
            for block in ("body", "orelse", "finalbody"):
                yield from _top_level(getattr(node, block, []))
            for handler in getattr(node, "handlers", []):
                yield from _top_level(handler.body)
        else:
            yield node


def _bound_names(target: ast.expr) -> Iterator[str]:
    for node in ast.walk(target):
        if isinstance(node, ast.Name):
            yield node.id


def module_names(path: Path, root: Path) -> ModuleNames:
    """The top-level bindings of ``path``, a module of the package at ``root``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    here, pkg = module_name(path, root), root.name
    info = ModuleNames(path=path, is_package=path.name == "__init__.py")
    for k, node in enumerate(_top_level(tree.body)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                info.imported[alias.asname or alias.name.split(".")[0]] = (alias.name, None)
            continue
        if isinstance(node, ast.ImportFrom):
            source = _absolute(node, here, info.is_package)
            for alias in node.names:
                info.imported[alias.asname or alias.name] = (source, alias.name)
            continue
        is_docstring = k == 0 and isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
        targets = node.targets if isinstance(node, ast.Assign) else (
            [node.target] if isinstance(node, (ast.AnnAssign, ast.AugAssign, ast.For)) else [])
        names = [n for t in targets for n in _bound_names(t)]
        if names == ["__all__"] and isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            info.exported = [e.value for e in getattr(node.value, "elts", []) if isinstance(e, ast.Constant)]
            continue
        if not is_docstring and not isinstance(node, (ast.If, ast.Try, ast.With)):
            info.imports_only = False
        info.defined.update(names)
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            info.defined.add(node.name)
            info.lazy |= node.name == "__getattr__"
        elif isinstance(node, ast.With):
            info.defined.update(n for item in node.items if item.optional_vars is not None
                                for n in _bound_names(item.optional_vars))
        value = getattr(node, "value", None) if isinstance(node, (ast.Assign, ast.AnnAssign)) else None
        root_name = value
        while isinstance(root_name, ast.Attribute):
            root_name = root_name.value
        if isinstance(root_name, ast.Name) and root_name.id in info.imported:
            source, _ = info.imported[root_name.id]
            if source == pkg or source.startswith(pkg + "."):
                info.aliases.append((node.lineno, ", ".join(names), ast.unparse(value)))  # type: ignore[arg-type]
    return info


def package_names(root: Path) -> dict[str, ModuleNames]:
    """Module -> :class:`ModuleNames` for every module of the package at ``root``."""
    return {module_name(p, root): module_names(p, root) for p in sorted(root.rglob("*.py"))}


def _own_submodule(package: str, source: str) -> bool:
    return source.startswith(package + ".")


def alias_violations(names: dict[str, ModuleNames], root: Path,
                     importers: list[Path] | tuple[Path, ...] = ()) -> list[tuple[str, str]]:
    """(responsible module, message) for each alias assignment, re-export, alias module and import
    of a name from a module that is not its home; an import from an alias module is that module's.

    Args:
        names: :func:`package_names` of the package at ``root``.
        importers: further folders whose imports of the package are checked (``tests/``).
    """
    pkg = root.name
    bad = [(module, line) for module, info in sorted(names.items()) for line in _own_violations(module, info, pkg)]
    files = [info.path for info in names.values()] + sorted(p for d in importers if d.is_dir() for p in d.rglob("*.py"))
    for path in files:
        bad += _import_violations(path, root, names)
    return bad


def _own_violations(module: str, info: ModuleNames, pkg: str) -> Iterator[str]:
    for line, target, value in info.aliases:
        yield f"{module} (line {line}): {target} = {value} is a second name for an imported pilepick name"
    for name in info.exported:
        if name in info.defined or name not in info.imported:
            continue
        source, _ = info.imported[name]
        if info.is_package and _own_submodule(module, source):
            continue
        if source == pkg or source.startswith(pkg + "."):
            yield f"{module}: __all__ re-exports {name!r} from {source}; import it from there instead"
    if info.imports_only and not info.is_package and info.imported:
        yield f"{module} is an alias module (imports only); import its names from their homes"


def _import_violations(path: Path, root: Path, names: dict[str, ModuleNames]) -> Iterator[tuple[str, str]]:
    inside = path.is_relative_to(root)
    here = module_name(path, root) if inside else str(path.relative_to(root.parent))
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if not isinstance(node, ast.ImportFrom):
            continue
        source = _absolute(node, here, path.name == "__init__.py") if inside else (node.module or "")
        info = names.get(source)
        if info is None or info.lazy:
            continue
        alias_module = info.imports_only and not info.is_package
        for alias in node.names:
            name = alias.name
            if name == "*" or f"{source}.{name}" in names or name in info.defined:
                continue
            if info.is_package and name in info.imported and _own_submodule(source, info.imported[name][0]):
                continue
            home = info.imported.get(name, (None,))[0]
            where = path.relative_to(root.parent)
            yield (source if alias_module else here,
                   f"{where} (line {node.lineno}) imports {name!r} from {source}, which does not define it"
                   + (f" (its home: {home})" if home else ""))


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


def test_every_name_is_imported_from_its_home() -> None:
    """No alias assignments, re-exports or alias modules (see the module docstring), but the pending ones."""
    bad = [line for module, line in alias_violations(package_names(ROOT), ROOT, IMPORTERS)
           if module not in PENDING_ALIASES]
    assert not bad, "\n".join(bad)


def test_every_pending_alias_is_still_needed() -> None:
    responsible = {module for module, _ in alias_violations(package_names(ROOT), ROOT, IMPORTERS)}
    stale = sorted(module for module in PENDING_ALIASES if module not in responsible)
    assert not stale, f"fixed: remove these entries from PENDING_ALIASES: {stale}"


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


@pytest.fixture()
def alias_package(tmp_path: Path) -> Path:
    root = tmp_path / "aliaspkg"
    _write(root, {
        "__init__.py": "",
        "core/__init__.py": "",
        "core/instance.py": "class Instance:\n    pass\n\n\ndef helper():\n    pass\n",
        "core/old.py": '"""Old home."""\nfrom aliaspkg.core.instance import Instance\n\n__all__ = ["Instance"]\n',
        "sim/__init__.py": "from aliaspkg.sim.scene import build\nfrom aliaspkg.core.instance import Instance\n\n"
                           "__all__ = [\"build\", \"Instance\"]\n",
        "sim/scene.py": "from aliaspkg.core.instance import Instance, helper\n\nSceneInstance = Instance\n"
                        "tool = helper\n\n\ndef build():\n    return Instance()\n",
        "sim/render.py": "from aliaspkg.core import instance\nfrom aliaspkg.sim import build\n"
                         "from aliaspkg.sim.scene import Instance\nfrom aliaspkg.core.old import Instance as I2\n\n"
                         "Kind = instance.Instance\nx = build()\n",
    })
    return root


def test_checker_finds_alias_assignments_re_exports_and_alias_modules(alias_package: Path) -> None:
    found = alias_violations(package_names(alias_package), alias_package)
    lines = [line for _, line in found]
    assert any("aliaspkg.sim.scene (line 3): SceneInstance = Instance" in line for line in lines), lines
    assert any("aliaspkg.sim.scene (line 4): tool = helper" in line for line in lines), lines
    assert any("aliaspkg.sim.render (line 6): Kind = instance.Instance" in line for line in lines), lines
    assert "aliaspkg.core.old: __all__ re-exports 'Instance' from aliaspkg.core.instance; import it from there " \
           "instead" in lines
    assert "aliaspkg.core.old is an alias module (imports only); import its names from their homes" in lines
    # a package __init__ may re-export its own submodules' names, not another package's
    assert "aliaspkg.sim: __all__ re-exports 'Instance' from aliaspkg.core.instance; import it from there " \
           "instead" in lines
    assert not any("'build'" in line for line in lines), lines
    # importing a name from a module that only imported it; from an alias module: that module's fault
    assert ("aliaspkg.sim.render", "aliaspkg/sim/render.py (line 3) imports 'Instance' from aliaspkg.sim.scene, "
            "which does not define it (its home: aliaspkg.core.instance)") in found
    assert any(module == "aliaspkg.core.old" and "imports 'Instance' from aliaspkg.core.old" in line
               for module, line in found), found
    assert len(found) == 8, found


def test_checker_passes_one_home_for_each_name(tmp_path: Path) -> None:
    root = tmp_path / "homepkg"
    _write(root, {"__init__.py": '"""A package."""\n', "core/__init__.py": "",
                  "core/instance.py": "from dataclasses import dataclass\n\n\n@dataclass\nclass Instance:\n"
                                      "    x: int = 0\n\n\nDEFAULT = Instance()\n",
                  "sim/__init__.py": "from homepkg.sim.scene import build\n\n__all__ = [\"build\"]\n",
                  "sim/scene.py": "from homepkg.core.instance import DEFAULT, Instance\n\nKINDS = {\"a\": Instance}\n\n\n"
                                  "def build():\n    return DEFAULT\n",
                  "sim/use.py": "from homepkg.sim import build, scene\nfrom homepkg.core.instance import Instance\n\n"
                                "x = build()\n"})
    assert alias_violations(package_names(root), root) == []

