"""The named exceptions pilepick raises, each imported from here (`pilepick.core.errors`).

Each subclasses the builtin a caller would expect (``ValueError`` for bad values,
``FileNotFoundError`` for missing files), so ``except ValueError`` keeps working.
Messages state the bad value and what was expected.
"""

from __future__ import annotations


class PilepickError(Exception):
    """Base class of every pilepick-specific error."""


class InvalidArgumentError(PilepickError, ValueError):
    """An argument is out of range, of the wrong shape or dtype, or inconsistent."""


class UnknownNameError(PilepickError, KeyError, ValueError):
    """A name (object class, policy, camera, ...) that is not known.

    Subclasses ``KeyError`` for lookups and ``ValueError`` for argument checks.
    """

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class AssetFileError(PilepickError, FileNotFoundError):
    """A required file (mesh, texture, image, weights) is missing."""


class CorruptFileError(PilepickError, ValueError):
    """A file exists but cannot be parsed or fails validation."""


class PileGenerationError(PilepickError, RuntimeError):
    """No valid pile could be produced within the allowed attempts."""


class ClusterUnreachableError(PilepickError, ConnectionError):
    """A compute cluster (e.g. a Ray head node) does not answer at the given address."""


class EpisodeFailedError(PilepickError, RuntimeError):
    """Benchmark episodes raised on every attempt (each is named with its policy and seed)."""


class RenderContextError(PilepickError, RuntimeError):
    """No OpenGL context can be made here, e.g. in a process forked from one that had rendered."""


class EpisodeEndedError(PilepickError, RuntimeError):
    """An environment was stepped after its episode terminated or was truncated (call reset())."""


class NotCopyableError(PilepickError, TypeError):
    """An object that holds native resources (an OpenGL context, a MuJoCo model) cannot be copied."""


class CatalogMismatchError(PilepickError, ValueError):
    """A model's classes are not the object set's (the ids would name other objects)."""
