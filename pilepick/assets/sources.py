"""One entry point for "which objects": the default catalog, a generated catalog, or an external set.

Every command's ``--objects DIR`` and the env's ``objects=`` go through :func:`load_objects`.
"""

from __future__ import annotations

from pathlib import Path

from pilepick.assets.catalog import CATALOG_FILE, OBJECTS_DIR, Catalog, load_catalog
from pilepick.assets.derived import DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES, check_caps
from pilepick.assets.external import load_external
from pilepick.core.errors import AssetFileError, InvalidArgumentError

#: What ``objects=`` accepts: a folder (str or Path), a loaded :class:`Catalog`, or None (the default catalog).
ObjectsSource = Path | str | Catalog | None


def is_generated_catalog(folder: Path) -> bool:
    """Whether ``folder`` holds a generated catalog (``catalog.json`` or ``objects/catalog.json``)."""
    return (folder / CATALOG_FILE).is_file() or (folder / OBJECTS_DIR / CATALOG_FILE).is_file()


def load_objects(objects: ObjectsSource = None, *, max_texture_size: int | None = DEFAULT_MAX_TEXTURE_SIZE,
                 max_visual_faces: int | None = DEFAULT_MAX_VISUAL_FACES) -> Catalog:
    """The object set ``objects`` names.

    Args:
        objects: None for the committed default catalog; a :class:`Catalog`, returned as it is;
            a folder holding a generated catalog (``catalog.json`` or ``objects/catalog.json``),
            loaded with :func:`~pilepick.assets.catalog.load_catalog`; any other folder is an
            external set (one subfolder per object, the obj2mjcf layout), loaded with
            :func:`~pilepick.assets.external.load_external` and its defaults.
        max_texture_size: for an external set, :func:`~pilepick.assets.external.load_external`'s
            cap on texture sides (pixels, or None); the generated catalogs' textures are 128 x 128.
        max_visual_faces: for an external set, its cap on each visual mesh's triangles (or None);
            the generated catalogs' meshes are used as they are.

    Raises:
        AssetFileError: a folder that does not exist, or that is neither kind of set.
        InvalidArgumentError: ``objects`` of another type; a bad ``max_texture_size`` or
            ``max_visual_faces`` (checked for every kind of set).
    """
    check_caps(max_texture_size, max_visual_faces)
    if objects is None:
        return load_catalog()
    if isinstance(objects, Catalog):
        return objects
    if not isinstance(objects, (str, Path)):
        raise InvalidArgumentError(f"objects must be a folder (str or Path), a Catalog or None, got {objects!r}")
    folder = Path(objects).expanduser()
    if not folder.is_dir():
        raise AssetFileError(f"objects folder {folder} does not exist; expected an external set (one subfolder per "
                             f"object) or a generated catalog (holding {CATALOG_FILE})")
    if is_generated_catalog(folder):
        return load_catalog(folder)
    return load_external(folder, max_texture_size=max_texture_size, max_visual_faces=max_visual_faces)
