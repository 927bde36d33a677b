"""The named exceptions pilepick raises.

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
