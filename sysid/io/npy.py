"""NumPy ``.npy`` arrays (``numpy.save``): one channel per row or per column.

A 1-D array is one channel; a 2-D array is channels by samples, the shorter
axis the channels (a ``(3, 25600)`` array of the pyFRF impact hits is three
rows: time, force, response). A first channel that is a uniformly increasing
time vector (seconds) is the time base: the sample rate and start time come
from it and it is not a channel; otherwise ``fs=`` must be given. Channels
are named ``ch_1..ch_n`` (after the time base), or ``NAME_1..NAME_n`` with
``name=``.

Nothing but plain numbers is read: the header is parsed before any sample
(``allow_pickle=False``: an object array is refused, never unpickled), the
declared shape must match the file's size (a truncated file is an error
naming the bytes), complex, structured and string arrays are refused, and an
array over :data:`MAX_ARRAY_BYTES` is refused before it is read.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..core import Channel, Provenance, Record
from ..errors import DataError, FormatError
from ..files import file_sha256
from .timebase import check_finite, check_fs, fs_from_time

FORMAT = "npy"
EXTENSIONS = (".npy",)
MAGIC = b"\x93NUMPY"
#: Largest array read (bytes of samples).
MAX_ARRAY_BYTES = 1 << 34

__all__ = ["FORMAT", "EXTENSIONS", "MAX_ARRAY_BYTES", "is_format", "read"]


def is_format(path: str | os.PathLike) -> bool:
    """True when ``path`` starts with the ``.npy`` magic string."""
    try:
        with open(path, "rb") as f:
            return f.read(len(MAGIC)) == MAGIC
    except OSError:
        return False


def _header(path: Path, source: str) -> tuple[tuple, np.dtype, bool, int]:
    """Shape, dtype, Fortran order and data offset from the header, checked."""
    from numpy.lib import format as npf

    size = path.stat().st_size
    with open(path, "rb") as f:
        try:
            version = npf.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = npf.read_array_header_1_0(f)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = npf.read_array_header_2_0(f)
            else:
                raise ValueError(f"unsupported version {version}")
        except (ValueError, SyntaxError, OSError) as e:
            raise FormatError(f"{source}: not a valid .npy file: {e}") from e
        offset = f.tell()
    if dtype.hasobject or dtype.fields is not None or dtype.kind not in "biuf":
        raise FormatError(
            f"{source}: array of dtype {dtype} is not plain real numbers (object, structured, "
            "string and complex arrays are refused; expected int or float samples)")
    if len(shape) not in (1, 2) or 0 in shape:
        raise DataError(f"{source}: array of shape {shape}; expected 1-D or 2-D "
                        "(channels by samples), not empty")
    nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if nbytes > MAX_ARRAY_BYTES:
        raise FormatError(f"{source}: array of {nbytes} bytes is over the {MAX_ARRAY_BYTES}-"
                          "byte limit of the reader")
    if offset + nbytes != size:
        raise FormatError(
            f"{source}: truncated or padded .npy file: the header declares shape {shape} of "
            f"{dtype} ({nbytes} bytes from byte {offset}) but the file has {size} bytes")
    return shape, dtype, fortran, offset


def read(path: str | os.PathLike, *, fs: float | None = None, allow_nan: bool = False,
         name: str | None = None) -> Record:
    """Read a ``.npy`` array into a Record (see the module docstring).

    Parameters
    ----------
    path : path-like
    fs : float, optional
        Sample rate; needed when the array has no time row/column, checked
        against it when it has one.
    allow_nan : bool
        Accept NaN samples.
    name : str, optional
        Channels ``NAME_1..NAME_n`` instead of ``ch_1..ch_n``.
    """
    p = Path(path)
    source = str(path)
    shape, _, _, _ = _header(p, source)
    arr = np.load(p, allow_pickle=False)
    data = np.asarray(arr, dtype=float)
    data = data[None, :] if data.ndim == 1 else (data if shape[0] <= shape[1] else data.T)
    fs_file, t0 = None, 0.0
    if data.shape[0] > 1 and data.shape[1] > 2 and _is_time(data[0]):
        fs_file, t0 = fs_from_time(data[0], source, what="sample")
        data = data[1:]
    if fs_file is None:
        if fs is None:
            raise DataError(f"{source}: no time row or column (a uniformly increasing first "
                            "channel); give fs (the sample rate in Hz)")
        rate = float(fs)
    else:
        rate = check_fs(fs_file, fs, source)
    stem = name or "ch"
    names = [f"{stem}_{k + 1}" for k in range(data.shape[0])]
    check_finite(data.T, names, source, allow_nan=allow_nan, what="sample")
    prov = Provenance(source=source, sha256=file_sha256(p), reader=FORMAT)
    return Record(np.asfortranarray(data.T), rate, [Channel(n) for n in names], t0=t0,
                  provenance=prov, id=p.stem)


def _is_time(t: np.ndarray) -> bool:
    """A uniformly increasing vector (a time base), to 1e-6 of its step."""
    d = np.diff(t)
    if not np.all(np.isfinite(d)) or d[0] <= 0:
        return False
    return bool(np.all(np.abs(d - d.mean()) <= 1e-6 * abs(d.mean()) + 1e-12 * np.abs(t[1:]).max()))
