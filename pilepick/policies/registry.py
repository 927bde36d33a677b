"""Policies by spec string (the grammar is :mod:`pilepick.core.spec`'s), beside the perception
registry (:mod:`pilepick.perception.registry`).

A spec's head is looked up in this order:

1. a ``module.path:ClassName`` head: the class is imported and must extend
   :class:`~pilepick.policies.base.Policy` (``"mypkg.policies:MyPolicy:surface=top"``);
2. a name of :data:`POLICIES`: the built-in ``random``, ``greedy``, ``height``, ``occlusion``, and
   those added with :func:`register_policy`;
3. a name of the ``pilepick.policies`` entry-point group of the installed distributions
   (:data:`ENTRY_POINT_GROUP`), read only when the name is none of the above.

Options are those of :data:`POLICY_OPTIONS` (``surface`` and ``filters`` for every policy, the
planner's own for ``occlusion``). A built-in policy refuses any other key; a registered, imported
or installed one receives other keys too, their values read by
:func:`~pilepick.core.spec.parse_literal` (``none``, ``true``/``false``, an int, a float, or the
text). Names added with :func:`register_policy` exist in this process only: worker processes
(``pilepick bench --workers``, Ray) see class paths and entry points, not those.
"""

from __future__ import annotations

import re
from collections.abc import Callable

from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.core.plugins import entry_point_names, resolve_head
from pilepick.core.spec import Spec, parse_bool, parse_literal, parse_optional_float, parse_options, parse_spec
from pilepick.policies.base import Policy
from pilepick.policies.baselines import GreedyPolicy, HeightPolicy, RandomPolicy
from pilepick.policies.planner import OcclusionPolicy

__all__ = ["ENTRY_POINT_GROUP", "POLICIES", "POLICY_OPTIONS", "PolicyFactory", "check_distinct_policies", "check_policy",
           "make_policy", "parse_policy_spec", "register_policy"]

#: Builds a policy from a spec's options, given as keywords (a :class:`Policy` subclass is one).
PolicyFactory = Callable[..., Policy]

#: The entry-point group an installed distribution adds policies to (name -> ``module:Class``).
ENTRY_POINT_GROUP = "pilepick.policies"

_BUILT_IN: tuple[type[Policy], ...] = (RandomPolicy, GreedyPolicy, HeightPolicy, OcclusionPolicy)

#: Policy name -> factory: the built-in policies and those added with :func:`register_policy`.
POLICIES: dict[str, PolicyFactory] = {p.name: p for p in _BUILT_IN}

#: Options a policy spec may set, with their parsers (see :func:`make_policy`).
POLICY_OPTIONS = {"surface": str, "filters": parse_bool, "max_depth": int, "target_gate": float, "dig": str,
                  "occluded_share": parse_optional_float, "doubt": parse_optional_float}

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*")


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Add (or replace) a policy under ``name``: ``factory(**options)`` builds it.

    Raises:
        InvalidArgumentError: a name a spec could not hold (``:``, ``,``, ``=``, spaces), or a
            factory that is not callable.
    """
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        raise InvalidArgumentError(f"a policy name must be letters, digits, '_', '.' or '-' (a spec holds it), "
                                   f"got {name!r}")
    if not callable(factory):
        raise InvalidArgumentError(f"policy {name!r}: the factory {factory!r} is not callable")
    POLICIES[name] = factory


def parse_policy_spec(spec: str) -> tuple[str, dict[str, object]]:
    """``"name"``, ``"name:key=value,key=value"`` or ``"module.path:Class[:key=value,...]"`` ->
    (head, options); raises UnknownNameError for an unknown policy or option and
    InvalidArgumentError for a value that does not parse or a class that is not a Policy."""
    parsed = parse_spec(spec, "policy", _is_name)
    return parsed.head, _options(parsed, _factory(parsed))


def make_policy(spec: str) -> Policy:
    """The policy a spec asks for, e.g. ``"occlusion:surface=top,filters=1,target_gate=0.3,max_depth=3,dig=largest"``
    or ``"mypkg.policies:MyPolicy"`` (see the module docstring); its ``spec`` is set to ``spec``."""
    parsed = parse_spec(spec, "policy", _is_name)
    factory = _factory(parsed)
    options = _options(parsed, factory)
    try:
        policy = factory(**options)
    except TypeError as err:
        raise InvalidArgumentError(f"policy {parsed.head!r} does not take the options of {spec!r}: {err}") from None
    if not isinstance(policy, Policy):
        raise InvalidArgumentError(f"policy {parsed.head!r} built a {type(policy).__name__}, not a Policy")
    policy.spec = str(spec)
    return policy


def check_policy(spec: str) -> None:
    """Raise UnknownNameError / InvalidArgumentError unless :func:`make_policy` accepts ``spec``."""
    make_policy(spec)


def _is_name(head: str) -> bool:
    return head in POLICIES or head in entry_point_names(ENTRY_POINT_GROUP)


def _factory(parsed: Spec) -> PolicyFactory:
    return resolve_head(parsed.head, parsed.is_class_path, POLICIES, ENTRY_POINT_GROUP, Policy, "policy")


def _options(parsed: Spec, factory: PolicyFactory) -> dict[str, object]:
    """Built-in policies take :data:`POLICY_OPTIONS` only; others any key (unknown ones as literals)."""
    return parse_options(parsed, POLICY_OPTIONS, "policy", None if factory in _BUILT_IN else parse_literal)


def check_distinct_policies(what: str, policies: tuple[str, ...]) -> None:
    """InvalidArgumentError when two of ``policies`` are the same policy with the same options
    (they would give identical rows), e.g. ``greedy,greedy``."""
    seen: dict[tuple, str] = {}
    for spec in policies:
        name, options = parse_policy_spec(spec)
        key = (name, tuple(sorted(options.items())))
        if key in seen:
            twice = f"{spec!r} twice" if seen[key] == spec else f"one policy twice ({seen[key]!r} and {spec!r})"
            raise InvalidArgumentError(f"{what} {list(policies)} hold {twice}: the same policy on the same piles "
                                       "gives the same rows; list each policy once")
        seen[key] = spec
