"""Tests for pilepick.core.spec: the spec-string grammar shared by policies and perceptions."""

from __future__ import annotations

import pytest

from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.core.spec import (is_class_path, parse_bool, parse_literal, parse_optional_float, parse_options,
                                parse_spec, split_spec_list)


def test_a_name_with_options():
    spec = parse_spec(" relook:proposals=200, score_threshold=0.3 ", "perception")
    assert spec.head == "relook" and spec.options == {"proposals": "200", "score_threshold": "0.3"}
    assert spec.text == "relook:proposals=200, score_threshold=0.3" and not spec.is_class_path
    assert parse_spec("oracle").options == {} and parse_spec("oracle:").options == {}


def test_a_class_path_with_and_without_options():
    spec = parse_spec("mypkg.sub.mod:MyPolicy")
    assert spec.head == "mypkg.sub.mod:MyPolicy" and spec.is_class_path and spec.options == {}
    spec = parse_spec("mypkg.mod:MyPolicy:surface=top,depth=2")
    assert spec.head == "mypkg.mod:MyPolicy" and spec.options == {"surface": "top", "depth": "2"}
    assert is_class_path("a:B") and not is_class_path("a.b") and not is_class_path("a:b=c")


def test_a_known_name_followed_by_a_word_is_a_malformed_option_not_a_class_path():
    with pytest.raises(InvalidArgumentError, match="'dig' in 'occlusion:dig' is not KEY=VALUE"):
        parse_spec("occlusion:dig", is_name=lambda name: name == "occlusion")
    assert parse_spec("occlusion:dig").is_class_path  # unknown to the caller: a class path


@pytest.mark.parametrize("text,match", [
    ("", "non-empty"), ("   ", "non-empty"), (3, "non-empty"),
    ("relook:proposals", "not KEY=VALUE"), ("relook:=3", "not KEY=VALUE"), ("relook:a b=3", "not KEY=VALUE"),
    ("relook:proposals=1,proposals=2", "'proposals' is given twice"),
])
def test_malformed_specs_are_named(text, match):
    with pytest.raises(InvalidArgumentError, match=match):
        parse_spec(text, "perception", is_name=lambda name: name == "relook")  # type: ignore[arg-type]


def test_options_go_through_their_parsers():
    spec = parse_spec("relook:proposals=200,find_target=yes,doubt=none")
    parsers = {"proposals": int, "find_target": parse_bool, "doubt": parse_optional_float}
    assert parse_options(spec, parsers) == {"proposals": 200, "find_target": True, "doubt": None}
    with pytest.raises(UnknownNameError, match=r"'colour' in 'x:colour=red' is not one of \['proposals'\]"):
        parse_options(parse_spec("x:colour=red"), {"proposals": int}, "perception")
    with pytest.raises(UnknownNameError, match="it takes none"):
        parse_options(parse_spec("oracle:colour=red"), {}, "perception")
    with pytest.raises(InvalidArgumentError, match=r"proposals='many' in 'x:proposals=many' does not parse"):
        parse_options(parse_spec("x:proposals=many"), {"proposals": int})
    assert parse_options(parse_spec("x:colour=red,n=3"), {}, default=parse_literal) == {"colour": "red", "n": 3}


def test_value_parsers():
    assert [parse_bool(t) for t in ("1", "TRUE", "yes", "on", "0", "False", "no", "off")] == [True] * 4 + [False] * 4
    with pytest.raises(ValueError):
        parse_bool("maybe")
    assert parse_optional_float("0.5") == 0.5 and parse_optional_float("None") is None
    assert parse_optional_float("off") is None
    assert [parse_literal(t) for t in ("none", "true", "false", "3", "0.5", "top")] == [None, True, False, 3, 0.5,
                                                                                       "top"]


def test_a_list_splits_where_an_item_is_not_an_option():
    assert split_spec_list("random, greedy,height,occlusion") == ("random", "greedy", "height", "occlusion")
    assert split_spec_list("greedy,occlusion:surface=top,filters=1,occlusion") == (
        "greedy", "occlusion:surface=top,filters=1", "occlusion")
    assert split_spec_list("oracle,relook:proposals=200,score_threshold=0.3") == (
        "oracle", "relook:proposals=200,score_threshold=0.3")
    assert split_spec_list("greedy,mypkg.mod:Mine:depth=2,surface=top,tmp:Other") == (
        "greedy", "mypkg.mod:Mine:depth=2,surface=top", "tmp:Other")
    assert split_spec_list(" , greedy,,") == ("greedy",)
