"""The named exceptions pilepick raises: an alias of :mod:`pilepick.core.errors`, their home.

Each subclasses the builtin a caller would expect (``ValueError`` for bad values,
``FileNotFoundError`` for missing files), so ``except ValueError`` keeps working.
Messages state the bad value and what was expected.
"""

from __future__ import annotations

from pilepick.core.errors import (AssetFileError, ClusterUnreachableError, CorruptFileError, EpisodeFailedError,
                                  InvalidArgumentError, PileGenerationError,
                                  PilepickError, UnknownNameError)
from pilepick.core.errors import CatalogMismatchError, EpisodeEndedError, NotCopyableError, RenderContextError

__all__ = ["AssetFileError", "ClusterUnreachableError", "CorruptFileError", "EpisodeFailedError",
           "InvalidArgumentError", "PileGenerationError", "PilepickError",
           "UnknownNameError", "CatalogMismatchError", "EpisodeEndedError", "NotCopyableError", "RenderContextError"]
