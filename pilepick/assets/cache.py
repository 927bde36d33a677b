"""The cache of files pilepick derives from an object set's files (never written into the set's folder).

Location: ``$PILEPICK_CACHE`` if set, else ``$XDG_CACHE_HOME/pilepick``, else
``~/.cache/pilepick``. Entries live in one subfolder per kind (``textures/``, ``hulls/``, ``geometry/``) and are
named by the SHA-256 of the source file's bytes and the settings that made them, so an edited
source gets a new entry and a moved or copied one reuses the old. Entries are written through
:func:`~pilepick.core.io.atomic_write_bytes`: processes that race on one entry each write a
complete file and the last rename wins (the contents are identical). Deleting the folder is
always safe: entries are made again when needed.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path

from pilepick.core.errors import AssetFileError, InvalidArgumentError
from pilepick.core.io import atomic_write_bytes

__all__ = ["CACHE_ENV_VAR", "cache_dir", "cached_file", "content_hash"]

#: Environment variable naming the cache folder (wins over ``XDG_CACHE_HOME``).
CACHE_ENV_VAR = "PILEPICK_CACHE"

_CHUNK = 1 << 20
# (path, size, mtime_ns) -> hash: a set loaded again in one process is not read again.
_hashes: dict[tuple[str, int, int], str] = {}


def cache_dir() -> Path:
    """The cache folder (not created here): ``$PILEPICK_CACHE``, else ``$XDG_CACHE_HOME/pilepick``,
    else ``~/.cache/pilepick``."""
    explicit = os.environ.get(CACHE_ENV_VAR)
    if explicit:
        return Path(explicit).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base / "pilepick"


def content_hash(path: Path) -> str:
    """Hex SHA-256 of the bytes of ``path`` (remembered per process while its size and mtime hold).

    Raises AssetFileError naming the file when it cannot be read.
    """
    try:
        stat = path.stat()
        key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns)
        if key not in _hashes:
            digest = hashlib.sha256()
            with path.open("rb") as handle:
                for chunk in iter(lambda: handle.read(_CHUNK), b""):
                    digest.update(chunk)
            _hashes[key] = digest.hexdigest()
    except OSError as exc:
        raise AssetFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    return _hashes[key]


def cached_file(kind: str, name: str, make: Callable[[], bytes]) -> Path:
    """``<cache>/<kind>/<name>``, written from ``make()`` first when it is not there yet.

    ``name`` must hold the content hash of every input and the settings (see the module's text).

    Raises InvalidArgumentError naming the folder (and :data:`CACHE_ENV_VAR`) when it cannot be
    written.
    """
    path = cache_dir() / kind / name
    if path.is_file():
        return path
    data = make()
    try:
        atomic_write_bytes(path, data)
    except OSError as exc:
        raise InvalidArgumentError(f"cannot write the pilepick cache folder {path.parent} ({exc.strerror or exc}); "
                                   f"set {CACHE_ENV_VAR} to a writable folder") from None
    return path
