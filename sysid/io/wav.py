"""WAV files from sound-card data acquisition (low-cost rigs), via ``scipy.io.wavfile``.

PCM (8, 16, 24, 32 bit integers) and IEEE float (32, 64 bit) files with any
number of channels. The sample rate is the header's. Samples are kept as the
numbers the file holds: integer counts (8-bit files, which are unsigned,
are shifted to -128..127) or the floats as written, so a calibration in
the manifest (units) applies to what the sound card measured.

Channels are named ``ch_1..ch_n``, or ``NAME_1..NAME_n`` with ``name=``.
A file written by :func:`write` carries the channel names, units, start
time and run id in its ``LIST/INFO`` comment (``ICMT``), so it reads back
as it was written.

The RIFF chunks are walked before scipy reads the file: a file cut short
(a data chunk that declares more bytes than there are, or not a whole
number of frames), one with no ``fmt`` or ``data`` chunk, or no samples, is
refused with a :class:`~sysid.errors.FormatError` naming the file and the
byte offset.
"""

from __future__ import annotations

import json
import os
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import Channel, Provenance, Record
from ..errors import ChannelError, DataError, FormatError
from ..files import file_sha256
from .timebase import check_finite, check_fs

FORMAT = "wav"
EXTENSIONS = (".wav", ".wave")

__all__ = ["FORMAT", "EXTENSIONS", "is_format", "read", "write"]

_PCM, _FLOAT, _EXTENSIBLE = 1, 3, 0xFFFE
#: Prefix of the ``ICMT`` comment that holds sysid's channel metadata (JSON after it).
_META = b"sysid-record "
_DTYPES = ("float64", "float32", "int32", "int16")


@dataclass
class _Layout:
    fmt_tag: int
    n_channels: int
    rate: int
    block_align: int
    bits: int
    data_offset: int
    data_size: int
    meta: dict | None
    title: str


def is_format(path: str | os.PathLike) -> bool:
    """True when ``path`` starts with a RIFF header of type ``WAVE``."""
    try:
        with open(path, "rb") as f:
            head = f.read(12)
    except OSError:
        return False
    return len(head) == 12 and head[:4] == b"RIFF" and head[8:12] == b"WAVE"


def _info(blob: bytes) -> dict[bytes, bytes]:
    """Sub-chunks of a ``LIST`` chunk of type ``INFO`` (id -> value, NULs stripped)."""
    out: dict[bytes, bytes] = {}
    if blob[:4] != b"INFO":
        return out
    pos = 4
    while pos + 8 <= len(blob):
        cid = blob[pos:pos + 4]
        (size,) = struct.unpack("<I", blob[pos + 4:pos + 8])
        out[cid] = blob[pos + 8:pos + 8 + size].rstrip(b"\x00")
        pos += 8 + size + (size & 1)
    return out


#: Bytes of sysid's comment: found outside a parsed comment, the file was damaged (a file
#: whose names silently became ch_1..ch_n would be worse than an error).
_META_MARKS = (_META.strip(), b'{"channels"', b'"name": ', b'"unit": ')
_SCAN_BYTES = 1 << 22


def _has_lost_metadata(path: Path, body: int, dsize: int, size: int) -> bool:
    with open(path, "rb") as f:
        head = f.read(min(body, _SCAN_BYTES))
        f.seek(body + dsize)
        tail = f.read(_SCAN_BYTES)
    return any(m in head or m in tail for m in _META_MARKS)


def _walk(path: Path, source: str) -> _Layout:
    size = path.stat().st_size
    if size == 0:
        raise FormatError(f"{source}: file is empty")
    if not is_format(path):
        raise FormatError(f"{source}: not a WAV file (no RIFF/WAVE header)")
    fmt = None
    data = None
    info: dict[bytes, bytes] = {}
    with open(path, "rb") as f:
        head = f.read(12)
        (riff_size,) = struct.unpack("<I", head[4:8])
        if riff_size + 8 > size:
            raise FormatError(
                f"{source}: truncated WAV file: the RIFF header declares {riff_size + 8} bytes "
                f"but the file has {size}"
            )
        end = riff_size + 8
        pos = 12
        while pos + 8 <= end:
            f.seek(pos)
            cid = f.read(4)
            (csize,) = struct.unpack("<I", f.read(4))
            body = pos + 8
            if body + csize > end:
                raise FormatError(
                    f"{source}: truncated WAV file: the {cid.decode('latin-1')!r} chunk at byte "
                    f"{pos} declares {csize} bytes but only {end - body} follow"
                )
            if cid == b"fmt ":
                if csize < 16:
                    raise FormatError(f"{source}: corrupt WAV file: the 'fmt ' chunk at byte "
                                      f"{pos} has {csize} bytes, expected at least 16")
                fmt = struct.unpack("<HHIIHH", f.read(16))
                if fmt[0] == _EXTENSIBLE and csize >= 40:
                    f.seek(body + 24)
                    fmt = (struct.unpack("<H", f.read(2))[0],) + fmt[1:]
            elif cid == b"data":
                if fmt is None:
                    raise FormatError(f"{source}: corrupt WAV file: the data chunk at byte "
                                      f"{pos} comes before any 'fmt ' chunk")
                data = (body, csize, pos)
            elif cid == b"LIST" and csize <= 1 << 20:
                info.update(_info(f.read(csize)))
            pos = body + csize + (csize & 1)
    if fmt is None:
        raise FormatError(f"{source}: corrupt WAV file: no 'fmt ' chunk")
    if data is None:
        raise FormatError(f"{source}: no data: the WAV file has no data chunk")
    tag, n_ch, rate, _, block_align, bits = fmt
    kind = {_PCM: "i", _FLOAT: "f"}.get(tag)
    if kind is None:
        raise FormatError(f"{source}: WAV format tag {tag:#06x} is not PCM or IEEE float "
                          "(compressed audio cannot be read)")
    ok_bits = (8, 16, 24, 32) if kind == "i" else (32, 64)
    if n_ch < 1 or bits not in ok_bits or block_align != n_ch * bits // 8:
        raise FormatError(
            f"{source}: corrupt WAV 'fmt ' chunk: {n_ch} channels of {bits} bit "
            f"{'integers' if kind == 'i' else 'floats'} in frames of {block_align} bytes"
        )
    if rate < 1:
        raise FormatError(f"{source}: corrupt WAV 'fmt ' chunk: sample rate {rate}")
    body, dsize, dpos = data
    if dsize == 0:
        raise FormatError(f"{source}: no data: the data chunk at byte {dpos} holds no samples")
    if dsize % block_align:
        raise FormatError(
            f"{source}: truncated WAV file: the data chunk at byte {dpos} holds {dsize} bytes, "
            f"not a whole number of {block_align}-byte frames"
        )
    meta = None
    comment = info.get(b"ICMT", b"")
    if comment.startswith(_META):
        try:
            meta = json.loads(comment[len(_META):].decode("utf-8"))
            if not isinstance(meta, dict):
                raise ValueError("not an object")
        except (ValueError, UnicodeDecodeError) as e:
            raise FormatError(f"{source}: damaged sysid metadata in the WAV comment ({e})") from e
    if meta is None and _has_lost_metadata(path, body, dsize, size):
        raise FormatError(f"{source}: damaged WAV file: sysid metadata outside a readable "
                          "LIST/INFO comment chunk")
    title = info.get(b"INAM", b"").decode("utf-8", "replace")
    return _Layout(tag, n_ch, rate, block_align, bits, body, dsize, meta, title)


def _channels(lay: _Layout, name: str | None, source: str) -> tuple[list[Channel], float, str]:
    """Channels, start time and run id: sysid's metadata, else ``NAME_k``/``ch_k``."""
    meta = lay.meta
    if meta is None or name is not None:
        base = name or "ch"
        return [Channel(f"{base}_{k + 1}") for k in range(lay.n_channels)], 0.0, ""
    try:
        chans = [Channel(str(c["name"]), str(c.get("unit", ""))) for c in meta["channels"]]
        t0 = float(meta.get("t0", 0.0))
        run = str(meta.get("id", ""))
    except (KeyError, TypeError, ValueError) as e:
        raise FormatError(f"{source}: damaged sysid metadata in the WAV comment "
                          f"(channels: {e})") from e
    if len(chans) != lay.n_channels:
        raise FormatError(f"{source}: the WAV comment names {len(chans)} channels but the file "
                          f"holds {lay.n_channels}")
    if not np.isfinite(t0):
        raise FormatError(f"{source}: damaged sysid metadata in the WAV comment (t0 {t0})")
    return chans, t0, run


def read(path: str | os.PathLike, *, fs: float | None = None, allow_nan: bool = False,
         name: str | None = None) -> Record:
    """Read a WAV file into a Record.

    Parameters
    ----------
    path : path-like
    fs : float, optional
        Checked against the header's sample rate.
    allow_nan : bool
        Accept NaN samples of float files (refused by default).
    name : str, optional
        Name the channels ``NAME_1..NAME_n`` (default ``ch_1..ch_n``, or the
        names a file written by :func:`write` carries).

    Raises
    ------
    FormatError
        Not WAV, truncated, compressed, no data.
    DataError
        A contradicting ``fs``, NaN samples.
    """
    from scipy.io import wavfile

    p = Path(path)
    source = str(path)
    lay = _walk(p, source)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # unknown chunks: the walk above judged them
            rate, raw = wavfile.read(p, mmap=False)
    except Exception as e:  # scipy raises ValueError and struct.error on damage
        detail = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise FormatError(f"{source}: corrupt WAV file ({detail})") from e
    raw = raw.reshape(raw.shape[0], -1)
    n = lay.data_size // lay.block_align
    if raw.shape != (n, lay.n_channels):
        raise FormatError(f"{source}: corrupt WAV file: read {raw.shape[0]} frames of "
                          f"{raw.shape[1]} channels, the header declares {n} of {lay.n_channels}")
    data = raw.astype(np.float64)
    if raw.dtype == np.uint8:
        data -= 128.0
    chans, t0, run = _channels(lay, name, source)
    seen: set[str] = set()
    for c in chans:
        if c.name in seen:
            raise ChannelError(f"{source}: duplicate channel name {c.name!r}")
        seen.add(c.name)
    check_finite(data, [c.name for c in chans], source, allow_nan=allow_nan, what="sample")
    fs_used = check_fs(float(rate), fs, source)
    prov = Provenance(source=source, sha256=file_sha256(p), reader=FORMAT)
    return Record(data, fs_used, chans, provenance=prov, t0=t0, id=run or p.stem)


def write(record: Record, path: str | os.PathLike, *, dtype: str = "float64") -> None:
    """Write a Record as a WAV file, atomically.

    Parameters
    ----------
    record : Record
        Its sample rate must be a whole number of Hz (WAV stores an integer).
    path : path-like
    dtype : {"float64", "float32", "int32", "int16"}
        Sample type. ``float64`` keeps every sample exactly; ``float32`` is
        what most audio tools read; the integer types take integer counts
        only (the samples are not rescaled).

    Channel names, units, t0 and the run id go to the ``LIST/INFO`` comment.
    """
    from scipy.io import wavfile

    from ..core import check_option
    from ..files import atomic_path

    check_option("dtype", dtype, _DTYPES)
    fs = record.fs
    if fs != round(fs) or not 1 <= fs < 2 ** 32:
        raise DataError(f"{path}: sample rate {fs:g} Hz is not a whole number of Hz; WAV "
                        "stores an integer rate (resample first)")
    data = record.data
    if dtype.startswith("int"):
        info = np.iinfo(dtype)
        bad = (data != np.round(data)) | (data < info.min) | (data > info.max) | ~np.isfinite(data)
        if bad.any():
            k, c = map(int, np.argwhere(bad)[0])
            raise DataError(
                f"{path}: channel {record.names[c]!r}, sample {k + 1}: {float(data[k, c])!r} is not an "
                f"{dtype} count; write float32/float64, or scale the record to counts first"
            )
    samples = np.ascontiguousarray(data.astype(dtype))
    meta = {"channels": [{"name": c.name, "unit": c.unit} for c in record.channels],
            "t0": record.t0, "id": record.id}
    comment = _META + json.dumps(meta).encode("utf-8") + b"\x00"
    if len(comment) & 1:
        comment += b"\x00"
    sub = b"ICMT" + struct.pack("<I", len(comment)) + comment
    chunk = b"LIST" + struct.pack("<I", 4 + len(sub)) + b"INFO" + sub
    with atomic_path(path) as tmp:
        wavfile.write(tmp, int(fs), samples)
        with open(tmp, "r+b") as f:
            f.seek(0, os.SEEK_END)
            if f.tell() & 1:
                f.write(b"\x00")
            f.write(chunk)
            total = f.tell()
            f.seek(4)
            f.write(struct.pack("<I", total - 8))
