"""Checks every reader applies to the samples and the time base it found.

Shared so that a CSV, a MAT file and a TDMS file with the same defect get
the same message.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import DataError

__all__ = ["tidy_rate", "rate_from_increment", "fs_from_time", "check_fs", "check_finite", "JITTER_TOL", "FS_TOL"]

#: Largest allowed deviation of one sample interval from the nominal one,
#: as a fraction of the nominal interval. Loggers jitter; a record whose
#: intervals vary more than this is not uniformly sampled.
JITTER_TOL = 0.25
#: Relative tolerance between a given ``fs`` and the file's own time base.
FS_TOL = 1e-3


def tidy_rate(fs: float) -> float:
    """``fs`` rounded to 10 significant digits (1/mean(dt) gives 200.00000000000003)."""
    return float(f"{fs:.10g}")


def rate_from_increment(increment: float, rtol: float) -> float:
    """Sample rate from a sample interval known to relative precision ``rtol``.

    Returns the number with the fewest significant digits whose reciprocal
    matches ``increment`` within ``rtol`` (so a 6-digit ``3.33333e-01 s``
    gives exactly 3.0 Hz rather than 3.000003 Hz).

    Examples
    --------
    >>> rate_from_increment(3.33333e-01, 5e-6)
    3.0
    >>> rate_from_increment(1 / 25600, 1e-12)
    25600.0
    """
    increment = float(increment)
    raw = 1.0 / increment
    for digits in range(1, 16):
        cand = float(f"{raw:.{digits}g}")
        if abs(1.0 / cand - increment) <= rtol * abs(increment):
            return cand
    return raw


def fs_from_time(t: np.ndarray, source: str, *, row_offset: int = 1,
                 what: str = "row") -> tuple[float, float]:
    """Sample rate and start time of a uniformly sampled time vector.

    Parameters
    ----------
    t : ndarray
        Time stamps in seconds.
    source : str
        File name, for messages.
    row_offset : int
        Added to the 0-based index for messages; the default 1 numbers
        samples from 1, as MATLAB users count them, in every reader.
    what : str
        Word for a position in messages (``"row"``, ``"sample"``).

    Returns
    -------
    fs, t0 : float

    Raises
    ------
    DataError
        Fewer than two samples, non-finite times, time going backwards or
        repeating, or intervals varying by more than :data:`JITTER_TOL`.
    """
    t = np.asarray(t, dtype=float).ravel()
    if t.size < 2:
        raise DataError(f"{source}: need at least 2 samples to find the sample rate, got {t.size}")
    bad = ~np.isfinite(t)
    if bad.any():
        k = int(np.argmax(bad))
        raise DataError(f"{source}: {what} {k + row_offset}: time is not a finite number ({t[k]})")
    dt = np.diff(t)
    nonpos = dt <= 0
    if nonpos.any():
        k = int(np.argmax(nonpos)) + 1
        verb = "repeats" if dt[k - 1] == 0 else "goes backwards"
        raise DataError(
            f"{source}: {what} {k + row_offset}: time {verb} ({t[k - 1]:.9g} -> {t[k]:.9g} s)"
        )
    nominal = (t[-1] - t[0]) / (t.size - 1)
    dev = np.abs(dt - nominal) > JITTER_TOL * nominal
    if dev.any():
        k = int(np.argmax(dev)) + 1
        raise DataError(
            f"{source}: {what} {k + row_offset}: sample interval {dt[k - 1]:.6g} s differs from "
            f"the nominal {nominal:.6g} s by more than {JITTER_TOL:.0%}; the record is not "
            "uniformly sampled"
        )
    return tidy_rate(1.0 / nominal), float(t[0])


def check_fs(fs_file: float, fs_given: float | None, source: str) -> float:
    """The sample rate to use: the file's, unless ``fs_given`` contradicts it."""
    if fs_given is None:
        return fs_file
    fs_given = float(fs_given)
    if not np.isfinite(fs_given) or fs_given <= 0:
        raise DataError(f"{source}: --fs must be a positive number, got {fs_given}")
    if abs(fs_given - fs_file) > FS_TOL * fs_file:
        raise DataError(
            f"{source}: --fs {fs_given:g} Hz contradicts the file's time base ({fs_file:.6g} Hz)"
        )
    return fs_file


def check_finite(data: np.ndarray, names: Sequence[str], source: str, *,
                 allow_nan: bool = False, row_offset: int = 1, what: str = "row") -> None:
    """Refuse NaN/inf samples unless ``allow_nan``; name the first bad channel and row.

    ``data`` has shape (n_samples, n_channels).
    """
    if allow_nan:
        return
    bad = ~np.isfinite(data)
    if bad.any():
        cols = bad.any(axis=0)
        c = int(np.argmax(cols))
        k = int(np.argmax(bad[:, c]))
        n = int(bad.sum())
        raise DataError(
            f"{source}: channel {names[c]!r}, {what} {k + row_offset}: sample is "
            f"{data[k, c]} ({n} non-finite samples in all); pass allow_nan=True "
            "(--allow-nan) to ingest them anyway"
        )
