"""Exception hierarchy.

Every error sysid raises on purpose derives from :class:`SysidError`, and
also from the builtin it refines, so ``except ValueError`` keeps working.
Messages name the file, the row or channel, what was expected and what was
found; the CLI prints them as one ``error:`` line.
"""

from __future__ import annotations

__all__ = [
    "SysidError",
    "FormatError",
    "UnknownFormatError",
    "DataError",
    "ChannelError",
    "ManifestError",
    "ParameterError",
    "EstimationError",
    "InputTypeError",
]


class SysidError(Exception):
    """Base class of every error raised by sysid."""


class FormatError(SysidError, ValueError):
    """A file is not valid in the format it claims (corrupt, truncated)."""


class UnknownFormatError(FormatError):
    """No reader recognises the file."""


class DataError(SysidError, ValueError):
    """The file parses but its samples are unusable (NaN, time going back)."""


class ChannelError(SysidError, KeyError):
    """A channel name that does not exist, or a duplicate channel name."""

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0]) if self.args else ""


class ManifestError(SysidError, ValueError):
    """A campaign manifest with an unknown key, a missing file or a bad value."""


class ParameterError(SysidError, ValueError):
    """An argument outside its allowed values (band, nperseg, estimator...)."""


class EstimationError(SysidError, ValueError):
    """An estimator cannot produce a valid result from this data."""


class InputTypeError(SysidError, TypeError):
    """An argument of the wrong kind of object (an ndarray where a Record is expected)."""
