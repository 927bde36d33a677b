"""A user's classes: imported from a ``module.path:ClassName`` spec head, or found by name in an
entry-point group of the installed distributions (``pilepick.policies``, ``pilepick.perceptions``),
and checked against the base class they must extend.

An installed package makes a class known by name with an entry point, e.g. in its
``pyproject.toml``::

    [project.entry-points."pilepick.policies"]
    mine = "mypkg.policies:MyPolicy"

Entry points are read only when a name is not built in, and loaded only when asked for.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from importlib.metadata import EntryPoint, entry_points
from typing import TypeVar

from pilepick.core.errors import InvalidArgumentError, UnknownNameError

T = TypeVar("T")

__all__ = ["entry_point_class", "entry_point_names", "load_class", "resolve_head"]


def load_class(path: str, base: type, kind: str) -> type:
    """The class at ``path`` (``module.path:ClassName``), checked to be a subclass of ``base``.

    Args:
        path: where the class is; the module is imported (from ``sys.path``).
        base: the class it must extend (e.g. ``Policy``).
        kind: what is asked for, for messages (``policy``, ``perception``).

    Raises:
        UnknownNameError: the module cannot be imported or has no such attribute.
        InvalidArgumentError: the attribute is not a subclass of ``base``.
    """
    module_name, _, class_name = path.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise UnknownNameError(f"{kind} {path!r}: cannot import module {module_name!r} ({err}); is it on "
                               "sys.path / PYTHONPATH or installed?") from None
    if not hasattr(module, class_name):
        raise UnknownNameError(f"{kind} {path!r}: module {module_name!r} has no {class_name!r}")
    return _checked(getattr(module, class_name), base, kind, path)


def entry_point_names(group: str) -> list[str]:
    """Names of the entry points in ``group`` over the installed distributions, sorted."""
    return sorted({ep.name for ep in entry_points(group=group)})


def entry_point_class(group: str, name: str, base: type, kind: str) -> type | None:
    """The class the entry point ``name`` of ``group`` names, loaded and checked to be a subclass of
    ``base``; None when no installed distribution has that entry point.

    Raises:
        UnknownNameError: the entry point's module or attribute cannot be loaded.
        InvalidArgumentError: what it names is not a subclass of ``base``.
    """
    found: list[EntryPoint] = [ep for ep in entry_points(group=group) if ep.name == name]
    if not found:
        return None
    point = found[0]
    try:
        loaded = point.load()
    except (ImportError, AttributeError) as err:
        raise UnknownNameError(f"{kind} {name!r} (entry point {point.value!r} of group {group!r}) cannot be "
                               f"loaded: {err}") from None
    return _checked(loaded, base, kind, f"{name} = {point.value}")


def _checked(value: object, base: type, kind: str, where: str) -> type:
    if not (isinstance(value, type) and issubclass(value, base)):
        raise InvalidArgumentError(f"{kind} {where!r} is {value!r}, not a subclass of "
                                   f"{base.__module__}.{base.__qualname__}")
    return value


def resolve_head(head: str, is_class_path: bool, builtins: Mapping[str, T], group: str, base: type,
                 kind: str) -> T | type:
    """What a spec's head names: a user's class for a ``module:Class`` path, else the built-in of
    that name, else the class an installed distribution gives the name in the entry-point
    ``group``. UnknownNameError lists all three kinds when none has it."""
    if is_class_path:
        return load_class(head, base, kind)
    if head in builtins:
        return builtins[head]
    found = entry_point_class(group, head, base, kind)
    if found is None:
        installed = entry_point_names(group)
        raise UnknownNameError(f"unknown {kind} {head!r}; expected one of {sorted(builtins)}, an installed one "
                               f"(entry points {group!r}: {installed or 'none'}) or module.path:ClassName")
    return found
