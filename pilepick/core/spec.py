"""Spec strings: how a policy or a perception is asked for on the command line, in a grid file or
in code, with its options.

Grammar (``KIND`` names what is asked for in messages: ``policy``, ``perception``)::

    spec       := head [":" options]
    head       := name                   a registered name, e.g. "occlusion", "relook"
                | module ":" Class       a user's class, e.g. "mypkg.policies:MyPolicy"
    options    := option ("," option)*
    option     := key "=" value          e.g. "surface=top", "proposals=200"

``"occlusion:surface=top,filters=1"`` is the name ``occlusion`` with two options;
``"mypkg.mod:MyPolicy"`` is a class path; ``"mypkg.mod:MyPolicy:surface=top"`` a class path with
an option. A head is a class path when its second part is an identifier without ``=`` and its
first part is not a known name (``is_name``), so ``"occlusion:dig"`` stays the name
``occlusion`` with a malformed option and gets that message.

Values are text until an option parser turns them into numbers, flags or None
(:func:`parse_bool`, :func:`parse_optional_float`, :func:`parse_literal` for options nobody
declared). A list of specs is comma-separated like the options; :func:`split_spec_list` tells
them apart: an item ``key=value`` continues the spec before it, anything else starts a new one.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from pilepick.core.errors import InvalidArgumentError, UnknownNameError

__all__ = ["OptionParser", "Spec", "is_class_path", "parse_bool", "parse_literal", "parse_optional_float",
           "parse_options", "parse_settings", "parse_spec", "split_spec_list"]

#: Turns an option's text into its value; raises ValueError (or InvalidArgumentError) on bad text.
OptionParser = Callable[[str], object]

_IDENTIFIER = r"[A-Za-z_][A-Za-z0-9_]*"
_CLASS_PATH = re.compile(rf"{_IDENTIFIER}(?:\.{_IDENTIFIER})*:{_IDENTIFIER}")
_OPTION_ITEM = re.compile(rf"\s*{_IDENTIFIER}\s*=")

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")
_NONE = ("none", "null")


@dataclass(frozen=True)
class Spec:
    """A parsed spec string.

    Attributes:
        text: the spec as given (stripped).
        head: the registered name, or the class path ``module:Class``.
        options: ``{key: value text}`` in the order given, values not yet parsed.
    """

    text: str
    head: str
    options: dict[str, str] = field(default_factory=dict)

    @property
    def is_class_path(self) -> bool:
        """Whether :attr:`head` is a ``module:Class`` path rather than a name."""
        return is_class_path(self.head)


def is_class_path(head: str) -> bool:
    """Whether ``head`` has the form ``dotted.module:ClassName``."""
    return _CLASS_PATH.fullmatch(head) is not None


def parse_spec(text: str, kind: str = "policy", is_name: Callable[[str], bool] = lambda name: False) -> Spec:
    """Split ``text`` into its head and raw options (see the module docstring).

    Args:
        text: the spec string.
        kind: what is asked for, for messages (``policy``, ``perception``).
        is_name: whether a head is a known name; a known name followed by ``:word`` is read as the
            name with a malformed option, not as a class path.

    Raises:
        InvalidArgumentError: not a str, empty, or an option that is not ``key=value`` or repeats
            a key; the message quotes the spec.
    """
    if not isinstance(text, str) or not text.strip():
        raise InvalidArgumentError(f"a {kind} spec must be a non-empty str like 'name' or 'name:key=value', "
                                   f"got {text!r}")
    text = text.strip()
    first, colon, rest = text.partition(":")
    second, _, after = rest.partition(":")
    if colon and not is_name(first) and is_class_path(f"{first}:{second}"):
        head, rest = f"{first}:{second}", after
    else:
        head = first
    return Spec(text=text, head=head.strip(), options=_raw_options(rest, kind, text))


def _raw_options(rest: str, kind: str, text: str) -> dict[str, str]:
    options: dict[str, str] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, eq, value = (s.strip() for s in item.partition("="))
        if not eq or re.fullmatch(_IDENTIFIER, key) is None:
            raise InvalidArgumentError(f"{kind} option {item!r} in {text!r} is not KEY=VALUE")
        if key in options:
            raise InvalidArgumentError(f"{kind} option {key!r} is given twice in {text!r}")
        options[key] = value
    return options


def parse_options(spec: Spec, parsers: Mapping[str, OptionParser], kind: str = "policy",
                  default: OptionParser | None = None) -> dict[str, object]:
    """The spec's options as values: each through its parser in ``parsers``; a key without one
    through ``default``, or refused when ``default`` is None.

    Raises:
        UnknownNameError: a key with no parser (and no ``default``); the message lists the keys.
        InvalidArgumentError: a value its parser refuses; the message names key, value and spec.
    """
    values: dict[str, object] = {}
    for key, text in spec.options.items():
        parser = parsers.get(key, default)
        if parser is None:
            raise UnknownNameError(f"{kind} option {key!r} in {spec.text!r} is not one of "
                                   f"{sorted(parsers) or 'its options (it takes none)'}")
        try:
            values[key] = parser(text)
        except (ValueError, InvalidArgumentError) as err:
            reason = f": {err}" if isinstance(err, InvalidArgumentError) else ""
            raise InvalidArgumentError(f"{kind} option {key}={text!r} in {spec.text!r} does not parse{reason}") \
                from None
    return values


def parse_settings(text: str, parsers: Mapping[str, OptionParser], kind: str = "setting") -> dict[str, object]:
    """A bare option list ``key=value,...`` (a spec's part after its head, as ``pilepick eval
    --settings`` takes it) as values, through :func:`parse_options`.

    Raises:
        InvalidArgumentError, UnknownNameError: as :func:`parse_spec` and :func:`parse_options`.
    """
    text = str(text).strip()
    return parse_options(Spec(text=text, head="", options=_raw_options(text, kind, text)), parsers, kind)


def split_spec_list(text: str) -> tuple[str, ...]:
    """``"greedy,occlusion:surface=top,filters=1,mypkg:Mine"`` ->
    ``("greedy", "occlusion:surface=top,filters=1", "mypkg:Mine")``: a comma-separated item of the
    form ``key=value`` continues the spec before it; any other item starts a new spec."""
    specs: list[str] = []
    for item in str(text).split(","):
        if specs and _OPTION_ITEM.match(item):
            specs[-1] += "," + item.strip()
        elif item.strip():
            specs.append(item.strip())
    return tuple(specs)


def parse_bool(text: str) -> bool:
    """``1/true/yes/on`` -> True, ``0/false/no/off`` -> False (any case); ValueError otherwise."""
    lowered = text.strip().lower()
    if lowered in _TRUE:
        return True
    if lowered in _FALSE:
        return False
    raise ValueError(f"expected one of {_TRUE + _FALSE}")


def parse_optional_float(text: str) -> float | None:
    """``none`` or ``off`` -> None, else the float (ValueError when it is not one)."""
    return None if text.strip().lower() in (*_NONE, "off") else float(text)


def parse_literal(text: str) -> object:
    """A value of an option no parser was declared for (a user's class): ``none``/``null`` -> None,
    ``true``/``false`` -> bool, then an int, then a float, else the text itself."""
    lowered = text.strip().lower()
    if lowered in _NONE:
        return None
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text
