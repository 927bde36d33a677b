"""Perceptions by spec string (the grammar is :mod:`pilepick.core.spec`'s, as for the policies of
:mod:`pilepick.policies.registry`): ``"oracle"``, ``"relook:proposals=200,score_threshold=0.3"``,
``"mypkg.perception:MyPerception"``.

``make_perception(spec, **options)`` builds one; ``check_perception(spec, **options)`` validates
the spec and options (files exist, thresholds in range) without building anything, so a benchmark
or a sweep can reject a bad request before it starts. An option left out takes the perception's
own default (e.g. :data:`~pilepick.perception.learned.TARGET_SCORE_THRESHOLD`). Options a spec may
set are each entry's :attr:`~PerceptionEntry.settings`; the others (a learned perception's
``weights`` and ``threads``) are keyword arguments only (``pilepick bench --weights``).

A spec's head is looked up as a policy's is: a ``module.path:ClassName`` (a
:class:`~pilepick.perception.base.Perception` subclass, whose ``__init__`` keyword parameters are
its settings, values read by :func:`~pilepick.core.spec.parse_literal`), a name of
:data:`PERCEPTIONS` (the built-in ones and those added with :func:`register_perception`), then a
name of the ``pilepick.perceptions`` entry-point group of the installed distributions
(:data:`ENTRY_POINT_GROUP`). Names added with :func:`register_perception` exist in this process
only: worker processes see class paths and entry points, not those.
"""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from pilepick.core.checks import check_bool, check_finite, check_positive_int, check_threshold
from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.core.plugins import entry_point_names, resolve_head
from pilepick.core.spec import OptionParser, Spec, parse_bool, parse_literal, parse_optional_float, parse_options, \
    parse_spec
from pilepick.perception.base import Perception
from pilepick.perception.learned import LearnedPerception, check_weights_classes, default_weights_path
from pilepick.perception.oracle import OraclePerception

__all__ = ["ENTRY_POINT_GROUP", "LEARNED_SETTINGS", "PERCEPTIONS", "PerceptionEntry", "check_learned_settings",
           "check_perception", "make_perception", "parse_perception_spec", "perception_entry", "register_perception"]

#: The entry-point group an installed distribution adds perceptions to (name -> ``module:Class``).
ENTRY_POINT_GROUP = "pilepick.perceptions"


@dataclass(frozen=True)
class PerceptionEntry:
    """How to build and check one perception.

    Attributes:
        factory: Called with the options as keywords; returns the perception.
        options: Keyword options the factory accepts (anything else is rejected).
        check: Validates the options without building (None: the option names are all it checks).
        settings: The options a spec string may set (a subset of ``options``), each with the parser
            of its text (e.g. ``{"proposals": int}``); the others are keyword arguments only.
    """

    factory: Callable[..., Perception]
    options: tuple[str, ...] = ()
    check: Callable[..., None] | None = None
    settings: Mapping[str, OptionParser] = field(default_factory=dict)


def check_learned_settings(score_threshold: float | None = None, threads: int | None = None,
                           target_score_threshold: float | None = None, precision: str | None = None,
                           find_target: bool | None = None, proposals: int | None = None,
                           occluded_bias: float | None = None) -> None:
    """InvalidArgumentError naming the first of a learned perception's settings out of its range
    (None: not set, the perception's default); reads no file."""
    from pilepick.segment.precision import check_precision

    if precision is not None:
        check_precision(precision)
    for name, value in (("score_threshold", score_threshold), ("target_score_threshold", target_score_threshold)):
        if value is not None:
            check_threshold(name, value)
    if find_target is not None:
        check_bool("find_target", find_target)
    if proposals is not None:
        check_positive_int("proposals", proposals)
    if threads is not None:
        check_positive_int("threads", threads)
    if occluded_bias is not None:
        check_finite("occluded_bias", occluded_bias)


def _check_learned(weights: str | None = None, **settings: object) -> None:
    from pilepick.segment.weights import check_weights_exist

    check_learned_settings(**settings)  # type: ignore[arg-type]
    check_weights_exist(default_weights_path() if weights is None else weights)


def _check_maskrcnn(weights: str | None = None, **options: object) -> None:
    if weights is None:
        raise InvalidArgumentError("perception 'maskrcnn' needs weights: a file of `pilepick train --model maskrcnn` "
                                   "(OUT/best.pt); there are no shipped ones")
    _check_learned(weights, **options)  # type: ignore[arg-type]


def _make_maskrcnn(weights: str | None = None, **options: object) -> LearnedPerception:
    """The stock Mask R-CNN peer as a perception: visible masks only, so no occlusion edges."""
    _check_maskrcnn(weights)
    perception = LearnedPerception(weights, **options)  # type: ignore[arg-type]
    if perception.config.variant != "maskrcnn":
        raise InvalidArgumentError(f"perception 'maskrcnn' needs weights of `--model maskrcnn`; {weights!r} holds a "
                                   f"{perception.config.variant!r} model (use --perception relook for it)")
    return perception


#: Options of the learned perceptions (:class:`~pilepick.perception.learned.LearnedPerception`'s).
_LEARNED_OPTIONS = ("weights", "score_threshold", "threads", "target_score_threshold", "precision",
                    "find_target", "proposals", "occluded_bias")

#: The settings a learned perception's spec may set, with their parsers: ``relook:proposals=200,
#: score_threshold=0.3,target_score_threshold=0.1,precision=bf16,find_target=1,occluded_bias=0.5``
#: (``target_score_threshold=none``: the ``score_threshold`` for the target too).
LEARNED_SETTINGS: dict[str, OptionParser] = {
    "score_threshold": float, "target_score_threshold": parse_optional_float, "precision": str,
    "find_target": parse_bool, "proposals": int, "occluded_bias": float}

#: Perception name -> entry. ``oracle``: the ground truth; ``relook``: the learned segmenter
#: (``weights`` file, default the shipped one); ``maskrcnn``: the stock torchvision Mask R-CNN
#: peer (``weights`` of ``pilepick train --model maskrcnn``, required; visible masks only, so
#: occlusion-blind). Add one with :func:`register_perception`.
PERCEPTIONS: dict[str, PerceptionEntry] = {
    "oracle": PerceptionEntry(OraclePerception),
    "relook": PerceptionEntry(LearnedPerception, _LEARNED_OPTIONS, _check_learned, LEARNED_SETTINGS),
    "maskrcnn": PerceptionEntry(_make_maskrcnn, _LEARNED_OPTIONS, _check_maskrcnn, LEARNED_SETTINGS),
}

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*")


def register_perception(name: str, entry: PerceptionEntry) -> None:
    """Add (or replace) a perception under ``name``.

    Raises:
        InvalidArgumentError: a name a spec could not hold (``:``, ``,``, ``=``, spaces), or an
            entry that is not a :class:`PerceptionEntry`.
    """
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        raise InvalidArgumentError(f"a perception name must be letters, digits, '_', '.' or '-' (a spec holds it), "
                                   f"got {name!r}")
    if not isinstance(entry, PerceptionEntry):
        raise InvalidArgumentError(f"perception {name!r}: expected a PerceptionEntry, got {type(entry).__name__}")
    PERCEPTIONS[name] = entry


def perception_entry(spec: str) -> PerceptionEntry:
    """The entry a spec's head names (see the module docstring); UnknownNameError when none does."""
    return _resolve(parse_spec(spec, "perception", _is_name))


def parse_perception_spec(spec: str) -> tuple[str, dict[str, object]]:
    """``"relook:proposals=200,score_threshold=0.3"`` -> ``("relook", {"proposals": 200, "score_threshold": 0.3})``.

    Raises:
        UnknownNameError: an unknown perception or setting.
        InvalidArgumentError: a malformed spec, a value that does not parse, or an option that is
            a keyword argument only (``weights``, ``threads``).
    """
    parsed = parse_spec(spec, "perception", _is_name)
    return parsed.head, _settings(parsed, _resolve(parsed))


def _is_name(head: str) -> bool:
    return head in PERCEPTIONS or head in entry_point_names(ENTRY_POINT_GROUP)


def _resolve(parsed: Spec) -> PerceptionEntry:
    found = resolve_head(parsed.head, parsed.is_class_path, PERCEPTIONS, ENTRY_POINT_GROUP, Perception, "perception")
    return found if isinstance(found, PerceptionEntry) else _class_entry(found)


def _class_entry(cls: type[Perception]) -> PerceptionEntry:
    """A user's perception class as an entry: its ``__init__``'s keyword parameters are its options
    and settings (values read as literals)."""
    parameters = inspect.signature(cls).parameters.values()
    names = tuple(p.name for p in parameters if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))
    return PerceptionEntry(cls, names, settings={name: parse_literal for name in names})


def _settings(parsed: Spec, entry: PerceptionEntry) -> dict[str, object]:
    for key in parsed.options:
        if key in entry.options and key not in entry.settings:
            raise InvalidArgumentError(f"perception option {key!r} cannot be set in the spec {parsed.text!r}: "
                                       f"give it as its own argument (--{key.replace('_', '-')})")
    return parse_options(parsed, entry.settings, "perception")


def _entry(spec: str, options: Mapping[str, object]) -> tuple[PerceptionEntry, dict[str, object]]:
    """The spec's entry and every option (the spec's settings and ``options``), checked by name."""
    parsed = parse_spec(spec, "perception", _is_name)
    entry = _resolve(parsed)
    settings = _settings(parsed, entry)
    twice = sorted(set(settings) & set(options))
    if twice:
        raise InvalidArgumentError(f"perception {parsed.text!r}: {twice} given both in the spec and as arguments")
    merged = {**settings, **options}
    unknown = sorted(set(merged) - set(entry.options))
    if unknown:
        accepted = f"options {list(entry.options)}" if entry.options else "no options (learned perceptions do)"
        raise InvalidArgumentError(f"perception {parsed.head!r} takes {accepted}, got {unknown}")
    return entry, merged


def check_perception(spec: str, *, classes: Mapping[int, str] | None = None, source: str = "the object set",
                     **options: object) -> None:
    """Raise UnknownNameError / InvalidArgumentError / AssetFileError unless ``make_perception``
    with these arguments would build a perception; builds nothing.

    With ``classes`` (``{class id: name}`` of the env's objects, named ``source`` in messages), a
    learned perception's weights are read and CatalogMismatchError is raised when they name these
    ids differently (see :meth:`~pilepick.perception.learned.LearnedPerception.check_catalog`).
    """
    entry, options = _entry(spec, options)
    if entry.check is not None:
        entry.check(**options)
        if classes is not None and "weights" in entry.options:
            _check_weights_classes(options.get("weights"), classes, source)  # type: ignore[arg-type]


def _check_weights_classes(weights: str | None, classes: Mapping[int, str], source: str) -> None:
    from pilepick.segment.weights import read_weights_metadata, weights_classes

    path = default_weights_path() if weights is None else weights
    check_weights_classes(path, weights_classes(read_weights_metadata(path)), classes, source)


def make_perception(spec: str, **options: object) -> Perception:
    """The perception a spec asks for (see the module docstring), built with its settings and
    ``options`` (keyword options, e.g. ``weights``; a key may not be in both).

    Raises:
        UnknownNameError, InvalidArgumentError: as :func:`check_perception` (which it does not run:
            the perception checks its own arguments).
    """
    entry, options = _entry(spec, options)
    try:
        return entry.factory(**options)
    except TypeError as err:
        raise InvalidArgumentError(f"perception {spec!r} does not take these options: {err}") from None
