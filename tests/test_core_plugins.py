"""Tests for pilepick.core.plugins: a user's class by ``module:Class`` or by an installed entry point."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.core.plugins import entry_point_class, entry_point_names, load_class


class Base:
    pass


@pytest.fixture()
def plugin_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``tmp_path`` on sys.path with a module ``plugmod`` and a distribution whose entry points name it."""
    (tmp_path / "plugmod.py").write_text(f"from {__name__} import Base\n\n\nclass Good(Base):\n    pass\n\n\n"
                                         "class Bad:\n    pass\n\n\nnot_a_class = 3\n")
    dist = tmp_path / "plugmod-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: plugmod\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[test.plugins]\ngood = plugmod:Good\nbad = plugmod:Bad\n"
                                           "broken = plugmod:Missing\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "plugmod", raising=False)
    return tmp_path


def test_load_class_checks_the_base(plugin_dir: Path):
    assert load_class("plugmod:Good", Base, "thing").__name__ == "Good"
    with pytest.raises(InvalidArgumentError, match=r"thing 'plugmod:Bad' is .*Bad.*not a subclass of .*\.Base"):
        load_class("plugmod:Bad", Base, "thing")
    with pytest.raises(InvalidArgumentError, match="is 3, not a subclass"):
        load_class("plugmod:not_a_class", Base, "thing")
    with pytest.raises(UnknownNameError, match="has no 'Nope'"):
        load_class("plugmod:Nope", Base, "thing")
    with pytest.raises(UnknownNameError, match="cannot import module 'nowhere_module'"):
        load_class("nowhere_module:Good", Base, "thing")


def test_entry_points_are_found_by_name_and_checked(plugin_dir: Path):
    assert entry_point_names("test.plugins") == ["bad", "broken", "good"]
    assert entry_point_class("test.plugins", "good", Base, "thing").__name__ == "Good"
    assert entry_point_class("test.plugins", "absent", Base, "thing") is None
    with pytest.raises(InvalidArgumentError, match="not a subclass"):
        entry_point_class("test.plugins", "bad", Base, "thing")
    with pytest.raises(UnknownNameError, match="'broken'.*cannot be loaded"):
        entry_point_class("test.plugins", "broken", Base, "thing")
    assert entry_point_names("test.no_such_group") == []
