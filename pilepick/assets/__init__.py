"""Object models for pilepick: the generated ARC2017 catalog and external mesh sets.

:func:`load_objects` takes either (a folder, or a :class:`Catalog` as it is);
:mod:`pilepick.assets.external` reads external sets in the obj2mjcf layout.

Meshes are in metres in each object's frame; masses in kg; inertia in kg m^2
about the centre of mass. See :mod:`pilepick.assets.catalog` for the frames
and :mod:`pilepick.assets.generate` for the on-disk layout.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pilepick.assets.catalog import (
    ARC2017_NAMES,
    Catalog,
    ObjectModel,
    default_assets_dir,
    load_catalog,
)
from pilepick.assets.external import ObjectMetadata, load_external
from pilepick.assets.sources import ObjectsSource, load_objects

if TYPE_CHECKING:
    from pilepick.assets.generate import generate_catalog

__all__ = [
    "ARC2017_NAMES",
    "Catalog",
    "ObjectModel",
    "default_assets_dir",
    "generate_catalog",
    "load_catalog",
    "load_external",
    "load_objects",
    "ObjectMetadata",
    "ObjectsSource",
]


def __getattr__(name: str) -> Any:
    # The generator pulls in OpenCV and trimesh; load it only when asked for.
    if name == "generate_catalog":
        from pilepick.assets.generate import generate_catalog

        return generate_catalog
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
