"""Errors of files that hold something other than what the reader was asked for."""

from __future__ import annotations

from ..errors import FormatError

__all__ = ["FrfFileError", "SpectrumFileError"]


class FrfFileError(FormatError):
    """A file that holds measured or estimated FRFs, not time signals (not a Record).

    Raised by the readers of formats that can hold either (UFF 58, Parquet);
    read such files with :func:`sysid.io.read_frf`.
    """


class SpectrumFileError(FormatError):
    """A file that holds a spectrum (its X axis is frequency), not time signals.

    Raised by the LVM reader; read such files with :func:`sysid.io.read_spectrum`.
    """
