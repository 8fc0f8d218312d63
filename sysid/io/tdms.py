"""NI TDMS files (LabVIEW, DAQmx loggers), via npTDMS.

Every numeric channel of every group becomes a Record channel, named by
the channel name alone, or ``group/channel`` where the same name occurs in
several groups. The time base comes from the waveform properties
``wf_increment`` (sample interval) and ``wf_start_offset`` (start time),
which all channels must share; where there are none, a numeric channel
named ``time``/``t`` is the time base, else ``fs`` must be given. Units come
from ``unit_string``.

Segments are checked before npTDMS parses them: npTDMS reads a file cut
short (or whose last segment was never closed, next-segment offset
0xFFFFFFFFFFFFFFFF) with only a logged warning, which would silently shorten
the record.
"""

from __future__ import annotations

import logging
import os
import struct
from pathlib import Path

import numpy as np

from ..core import Channel, Provenance, Record
from ..errors import ChannelError, DataError, FormatError, SysidError
from ..files import file_sha256
from .timebase import FS_TOL, check_finite, check_fs, fs_from_time, rate_from_increment

FORMAT = "tdms"
EXTENSIONS = (".tdms",)

__all__ = ["FORMAT", "EXTENSIONS", "is_format", "read", "write"]

_LEAD_IN = b"TDSm"
_LEAD_IN_SIZE = 28
_TOC_BIG_ENDIAN = 1 << 6
_INCOMPLETE = 0xFFFFFFFFFFFFFFFF
_TIME_NAMES = ("time", "t", "time_s", "Time")
#: ``wf_increment`` is stored as float64: its reciprocal is the rate to a few ulp.
_INCREMENT_RTOL = 1e-12


def is_format(path: str | os.PathLike) -> bool:
    """True when ``path`` starts with the TDMS lead-in tag ``TDSm``."""
    try:
        with open(path, "rb") as f:
            return f.read(4) == _LEAD_IN
    except OSError:
        return False


def _check_segments(path: Path, source: str) -> None:
    """Walk the segment lead-ins; refuse a file cut short or never closed."""
    size = path.stat().st_size
    if size == 0:
        raise FormatError(f"{source}: file is empty")
    with open(path, "rb") as f:
        pos = 0
        while pos < size:
            f.seek(pos)
            lead = f.read(_LEAD_IN_SIZE)
            if len(lead) < _LEAD_IN_SIZE or lead[:4] != _LEAD_IN:
                what = "is cut short" if len(lead) < _LEAD_IN_SIZE else "has no 'TDSm' tag"
                raise FormatError(
                    f"{source}: corrupt or truncated TDMS file: the segment at byte {pos} {what}"
                )
            (toc,) = struct.unpack("<I", lead[4:8])
            endian = ">" if toc & _TOC_BIG_ENDIAN else "<"
            next_offset, raw_offset = struct.unpack(endian + "QQ", lead[12:28])
            if next_offset == _INCOMPLETE:
                raise FormatError(
                    f"{source}: truncated TDMS file: the segment at byte {pos} was never "
                    "closed (the logger stopped while writing)"
                )
            end = pos + _LEAD_IN_SIZE + next_offset
            if raw_offset > next_offset or end > 2 * size:
                raise FormatError(
                    f"{source}: corrupt TDMS file: the segment at byte {pos} claims "
                    f"{next_offset} bytes of data, far more than the file's {size}"
                )
            if end > size:
                raise FormatError(
                    f"{source}: truncated TDMS file: the segment at byte {pos} needs "
                    f"{end - size} more bytes than the file has"
                )
            pos = end


def _check_chunks(tdms, source: str) -> None:
    """Refuse a segment whose data is not a whole number of the chunks its metadata declares.

    npTDMS reads such a segment with only a logged warning, giving the first channel the
    other channels' bytes (one damaged value count merged three channels into one). The
    segment list is npTDMS's private state; without it the check is skipped.
    """
    for seg in getattr(getattr(tdms, "_reader", None), "_segments", None) or ():
        if getattr(seg, "final_chunk_lengths_override", None) is not None:
            size = seg.next_segment_pos - seg.data_position
            raise FormatError(
                f"{source}: corrupt TDMS file: the segment at byte {seg.position} holds "
                f"{size} bytes of data, not a whole number of the chunks its channel metadata "
                "declares (damaged value count or data type)"
            )


def _numeric(ch) -> bool:
    dt = getattr(ch, "dtype", None)
    return dt is not None and np.dtype(dt).kind in "biuf"


def read(path: str | os.PathLike, *, fs: float | None = None,
         allow_nan: bool = False) -> Record:
    """Read a TDMS file into a Record.

    Parameters
    ----------
    path : path-like
    fs : float, optional
        Sample rate for files without waveform properties or time channel;
        checked against them otherwise.
    allow_nan : bool
        Accept NaN samples (refused by default).

    Raises
    ------
    FormatError
        Not TDMS, truncated or corrupt, or no numeric channels.
    DataError
        Channels of different lengths or increments, NaN samples, a
        contradicting ``fs``, no time base and no ``fs``.
    ChannelError
        Channel names that cannot be made unique.
    """
    from nptdms import TdmsFile

    p = Path(path)
    source = str(path)
    if not is_format(p):
        if p.exists() and p.stat().st_size == 0:
            raise FormatError(f"{source}: file is empty")
        raise FormatError(f"{source}: not a TDMS file (no 'TDSm' lead-in)")
    _check_segments(p, source)
    from nptdms.log import log_manager

    level = log_manager.log_level
    # npTDMS logs damage (bad strings, unknown versions) as warnings on its own
    # stderr handler; the error raised here is the one line the user should see
    log_manager.set_level(logging.ERROR)
    try:
        tdms = TdmsFile.read(p)
        _check_chunks(tdms, source)
        found = []
        for g in tdms.groups():
            numeric = [ch for ch in g.channels() if _numeric(ch)]
            full = next((ch for ch in numeric if len(ch) > 0), None)
            for ch in numeric:
                if len(ch) == 0 and full is not None:
                    # a damaged value count starves the group's other channels: refuse
                    raise FormatError(
                        f"{source}: corrupt TDMS file: channel {g.name}/{ch.name} has no "
                        f"samples but {g.name}/{full.name} in the same group has {len(full)}"
                    )
                if len(ch) > 0:
                    found.append((g.name, ch.name, np.asarray(ch[:], dtype=np.float64),
                                  dict(ch.properties)))
    except SysidError:
        raise
    except Exception as e:  # npTDMS raises ValueError, KeyError, struct.error ...
        detail = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise FormatError(f"{source}: corrupt TDMS file ({detail})") from e
    finally:
        log_manager.set_level(level)
    if not found:
        raise FormatError(f"{source}: no numeric channels with data")

    # a time channel is one named like time that is not itself a waveform
    time_idx = next((k for k, (_, name, _, props) in enumerate(found)
                     if name in _TIME_NAMES and "wf_increment" not in props), None)
    names_all = [n for _, n, _, _ in found]
    paths = [f"{g}/{n}" for g, n, _, _ in found]
    signals = [k for k in range(len(found)) if k != time_idx]
    if not signals:
        raise FormatError(f"{source}: only a time channel, no signals")
    ref = signals[0]
    n = found[ref][2].size
    for k in signals[1:] + ([time_idx] if time_idx is not None else []):
        if found[k][2].size != n:
            raise DataError(
                f"{source}: channel {paths[k]!r} has {found[k][2].size} samples but "
                f"{paths[ref]!r} has {n}"
            )

    fs_file, t0 = None, 0.0
    if time_idx is not None:
        fs_file, t0 = fs_from_time(found[time_idx][2], source, what="sample")
    incs = [(k, found[k][3].get("wf_increment")) for k in signals]
    with_inc = [(k, float(v)) for k, v in incs if v is not None]
    if with_inc:
        fs_time, t0_time = fs_file, t0
        if len(with_inc) != len(signals):
            k = next(k for k, v in incs if v is None)
            raise DataError(f"{source}: channel {paths[k]!r} has no wf_increment but "
                            f"{paths[with_inc[0][0]]!r} has one")
        k0, inc0 = with_inc[0]
        for k, inc in with_inc[1:]:
            if abs(inc - inc0) > FS_TOL * abs(inc0):
                raise DataError(
                    f"{source}: channel {paths[k]!r} has wf_increment {inc:g} s but "
                    f"{paths[k0]!r} has {inc0:g} s; all channels must share the sample rate"
                )
        if not np.isfinite(inc0) or inc0 <= 0:
            raise DataError(f"{source}: channel {paths[k0]!r}: wf_increment is {inc0}; "
                            "expected a positive sample interval")
        fs_file = rate_from_increment(inc0, _INCREMENT_RTOL)
        offsets = {float(found[k][3].get("wf_start_offset", 0.0)) for k in signals}
        if max(offsets) - min(offsets) > 0.5 / fs_file:
            raise DataError(f"{source}: channels have different wf_start_offset values "
                            f"({min(offsets):g} .. {max(offsets):g} s)")
        t0 = min(offsets)
        if fs_time is not None and (abs(fs_time - fs_file) > FS_TOL * fs_file
                                    or abs(t0_time - t0) > 0.5 / fs_file):
            raise DataError(
                f"{source}: time channel {paths[time_idx]!r} ({fs_time:.6g} Hz from "
                f"{t0_time:g} s) contradicts the wf_increment/wf_start_offset of the "
                f"channels ({fs_file:.6g} Hz from {t0:g} s)"
            )
    if fs_file is None:
        if fs is None:
            raise DataError(
                f"{source}: no time base (no wf_increment property and no time channel); "
                "pass --fs (fs=...)"
            )
        fs_used = check_fs(float(fs), fs, source)
    else:
        fs_used = check_fs(fs_file, fs, source)

    sig_names = [names_all[k] for k in signals]
    names = [paths[k] if sig_names.count(names_all[k]) > 1 else names_all[k] for k in signals]
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise ChannelError(f"{source}: duplicate channel name {name!r}")
        seen.add(name)
    data = np.empty((n, len(signals)), dtype=np.float64, order="F")
    for j, k in enumerate(signals):
        data[:, j] = found[k][2]
    check_finite(data, names, source, allow_nan=allow_nan, what="sample")
    channels = [Channel(name, str(found[k][3].get("unit_string", "") or ""))
                for name, k in zip(names, signals)]
    prov = Provenance(source=source, sha256=file_sha256(p), reader=FORMAT)
    return Record(data, fs_used, channels, provenance=prov, t0=t0, id=p.stem)


def write(record: Record, path: str | os.PathLike, *, group: str = "data") -> None:
    """Write a Record as one TDMS group of waveform channels, atomically.

    Each channel gets ``wf_increment`` = 1/fs, ``wf_start_offset`` = t0,
    ``wf_samples`` and ``unit_string``; the file's ``name`` property is the
    run id.
    """
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    from ..files import atomic_path

    objs = [RootObject(properties={"name": record.id or "", "kind": record.kind}),
            GroupObject(group)]
    for k, c in enumerate(record.channels):
        objs.append(ChannelObject(group, c.name, np.ascontiguousarray(record.data[:, k]),
                                  properties={
                                      "wf_increment": 1.0 / record.fs,
                                      "wf_start_offset": float(record.t0),
                                      "wf_samples": int(record.n_samples),
                                      "unit_string": c.unit,
                                  }))
    with atomic_path(path) as tmp:
        with TdmsWriter(str(tmp)) as w:
            w.write_segment(objs)
