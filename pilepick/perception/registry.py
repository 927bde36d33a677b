"""Perceptions by name, beside the policy registry (:data:`pilepick.policies.POLICIES`).

``make_perception(name, **options)`` builds one; ``check_perception(name, **options)`` validates
the name and options (files exist, thresholds in range) without building anything, so a benchmark
or a sweep can reject a bad request before it starts. An option left out takes the perception's
own default (e.g. :data:`~pilepick.perception.learned.TARGET_SCORE_THRESHOLD`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from pilepick.core.checks import check_bool, check_finite, check_positive_int, check_threshold
from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.perception.base import Perception
from pilepick.perception.learned import LearnedPerception, check_weights_classes, default_weights_path
from pilepick.perception.oracle import OraclePerception

__all__ = ["PERCEPTIONS", "PerceptionEntry", "check_perception", "make_perception", "register_perception"]


@dataclass(frozen=True)
class PerceptionEntry:
    """How to build and check one perception.

    Attributes:
        factory: Called with the options as keywords; returns the perception.
        options: Keyword options the factory accepts (anything else is rejected).
        check: Validates the options without building (None: the option names are all it checks).
    """

    factory: Callable[..., Perception]
    options: tuple[str, ...] = ()
    check: Callable[..., None] | None = None


def _check_learned(weights: str | None = None, score_threshold: float | None = None, threads: int | None = None,
                   target_score_threshold: float | None = None, precision: str | None = None,
                   find_target: bool | None = None, proposals: int | None = None,
                   occluded_bias: float | None = None) -> None:
    from pilepick.segment.precision import check_precision
    from pilepick.segment.weights import check_weights_exist

    if precision is not None:
        check_precision(precision)
    check_weights_exist(default_weights_path() if weights is None else weights)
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

#: Perception name -> entry. ``oracle``: the ground truth; ``relook``: the learned segmenter
#: (``weights`` file, default the shipped one); ``maskrcnn``: the stock torchvision Mask R-CNN
#: peer (``weights`` of ``pilepick train --model maskrcnn``, required; visible masks only, so
#: occlusion-blind). Add one with :func:`register_perception`.
PERCEPTIONS: dict[str, PerceptionEntry] = {
    "oracle": PerceptionEntry(OraclePerception),
    "relook": PerceptionEntry(LearnedPerception,
                              _LEARNED_OPTIONS, _check_learned),
    "maskrcnn": PerceptionEntry(_make_maskrcnn,
                                _LEARNED_OPTIONS, _check_maskrcnn),
}


def register_perception(name: str, entry: PerceptionEntry) -> None:
    """Add (or replace) a perception under ``name``."""
    PERCEPTIONS[name] = entry


def _entry(name: str, options: dict) -> PerceptionEntry:
    try:
        entry = PERCEPTIONS[name]
    except (KeyError, TypeError):
        raise UnknownNameError(f"unknown perception {name!r}; expected one of {sorted(PERCEPTIONS)}") from None
    unknown = sorted(set(options) - set(entry.options))
    if unknown:
        accepted = f"options {list(entry.options)}" if entry.options else "no options (learned perceptions do)"
        raise InvalidArgumentError(f"perception {name!r} takes {accepted}, got {unknown}")
    return entry


def check_perception(name: str, *, classes: Mapping[int, str] | None = None, source: str = "the object set",
                     **options: object) -> None:
    """Raise UnknownNameError / InvalidArgumentError / AssetFileError unless ``make_perception``
    with these arguments would build a perception; builds nothing.

    With ``classes`` (``{class id: name}`` of the env's objects, named ``source`` in messages), a
    learned perception's weights are read and CatalogMismatchError is raised when they name these
    ids differently (see :meth:`~pilepick.perception.learned.LearnedPerception.check_catalog`).
    """
    entry = _entry(name, options)
    if entry.check is not None:
        entry.check(**options)
        if classes is not None and "weights" in entry.options:
            _check_weights_classes(options.get("weights"), classes, source)  # type: ignore[arg-type]


def _check_weights_classes(weights: str | None, classes: Mapping[int, str], source: str) -> None:
    from pilepick.segment.weights import read_weights_metadata, weights_classes

    path = default_weights_path() if weights is None else weights
    check_weights_classes(path, weights_classes(read_weights_metadata(path)), classes, source)


def make_perception(name: str, **options: object) -> Perception:
    """The perception registered as ``name``, built with ``options`` (see :data:`PERCEPTIONS`)."""
    return _entry(name, options).factory(**options)
