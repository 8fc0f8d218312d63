"""LabVIEW Measurement files (``.lvm``, text, LVM 1.0 and 2.0).

A file starts with ``LabVIEW Measurement`` and a file header of tagged lines
(``Separator``, ``Decimal_Separator``, ``X_Columns``, ...) closed by
``***End_of_Header***``; then come one or more segments, each with its own
header (``Channels``, ``Samples``, ``Y_Unit_Label``, ``X0``, ``Delta_X`` per
channel, closed by ``***End_of_Header***``), a row of column names
(``X_Value``, the channel names, ``Comment``) and the data rows.

How the file becomes a Record:

- the channels are the Y columns, named by the column-name row, units from
  ``Y_Unit_Label``; X columns (``X_Columns`` One or Multi) are the time base;
- the sample rate is ``1/Delta_X`` and the start time ``X0`` (the X column is
  checked against them); without ``Delta_X``, the X column gives the rate; with
  neither, ``fs`` must be given;
- several segments of the same channels are joined when each starts where the
  one before ended; ``segment=`` picks one segment (1-based) instead;
- a segment must hold the ``Samples`` it declares for every channel, so a
  file cut short, an empty segment and channels of different lengths are
  refused with a :class:`~sysid.errors.FormatError` naming the segment and
  the line.

A spectrum (the X axis is frequency: ``X_Dimension`` Frequency, or the
channel names say FFT, spectrum, PSD) is not a Record: :func:`read` raises
:class:`~sysid.io.SpectrumFileError` and :func:`read_spectrum` returns a
:class:`~sysid.core.Spectrum`.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from ..core import Channel, Provenance, Record, Spectrum
from ..errors import ChannelError, DataError, FormatError
from ..files import file_sha256
from .errors import SpectrumFileError
from .columns import is_number
from .timebase import FS_TOL, check_finite, check_fs, fs_from_time, rate_from_increment

FORMAT = "lvm"
EXTENSIONS = (".lvm",)

__all__ = ["FORMAT", "EXTENSIONS", "is_format", "read", "read_spectrum", "write"]

_MAGIC = b"LabVIEW Measurement"
_END = "***End_of_Header***"
_SEPARATORS = {"tab": "\t", "comma": ","}
_X_COLUMNS = ("no", "one", "multi")
#: What a header tag looks like (a non-numeric first field that is not a tag is a bad row).
_TAG = re.compile(r"[A-Za-z][A-Za-z0-9_]*|\*\*\*\w+\*\*\*")
_SPECTRUM_WORDS = re.compile(r"\b(fft|spectrum|spectra|psd|power spectrum|auto ?spectrum|"
                             r"amplitude spectrum)\b", re.IGNORECASE)


@dataclass
class _Segment:
    number: int                 # 1-based
    header_line: int            # 1-based line of its first header tag
    tags: dict = field(default_factory=dict)   # tag -> list of values
    names: list = field(default_factory=list)
    first_data_line: int = 0
    x: list = field(default_factory=list)      # per channel: X values (or None)
    y: np.ndarray | None = None                # (n_samples, n_channels)


@dataclass
class _Lvm:
    source: str
    header: dict
    x_columns: str
    segments: list


def is_format(path: str | os.PathLike) -> bool:
    """True when ``path`` starts with ``LabVIEW Measurement`` (after a UTF-8 BOM)."""
    try:
        with open(path, "rb") as f:
            head = f.read(64)
    except OSError:
        return False
    return head.removeprefix(b"\xef\xbb\xbf").lstrip(b" \t").startswith(_MAGIC)


def _values(line: str, sep: str) -> list[str]:
    """The values of a tag line (after the tag), trailing empty fields dropped."""
    parts = [p.strip() for p in line.split(sep)[1:]]
    while parts and not parts[-1]:
        parts.pop()
    return parts


def _parse(path: str | os.PathLike) -> _Lvm:
    source = str(path)
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise FormatError(f"{source}: cannot read ({e.strerror})") from e
    if not raw.strip():
        raise FormatError(f"{source}: file is empty")
    if not is_format(p):
        raise FormatError(f"{source}: not a LabVIEW measurement file (no 'LabVIEW "
                          "Measurement' first line)")
    if b"\x00" in raw:
        raise FormatError(f"{source}: not a text file (contains NUL bytes)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    lines = [ln.rstrip("\r") for ln in text.split("\n")]

    # -- file header -------------------------------------------------------
    header: dict[str, str] = {}
    k = 1
    while k < len(lines) and lines[k].split("\t")[0].split(",")[0].strip() != _END:
        ln = lines[k]
        if ln.strip():
            if "\t" in ln:
                tag, rest = ln.split("\t", 1)
                value = rest.split("\t")[0].strip()
            else:
                tag, _, rest = ln.partition(",")
                value = rest.strip() if tag.strip() == "Decimal_Separator" \
                    else rest.split(",")[0].strip()
            header[tag.strip()] = value
        k += 1
    if k >= len(lines):
        raise FormatError(f"{source}: truncated LVM file: the file header (line 1) has no "
                          f"{_END} line")
    _check_end(lines[k], k, "\t" if "\t" in lines[k] else ",", source)
    sep_name = header.get("Separator", "Tab")
    sep = _SEPARATORS.get(sep_name.lower())
    if sep is None:
        raise FormatError(f"{source}: line {_line_of(lines, 'Separator')}: Separator "
                          f"{sep_name!r}; expected Tab or Comma")
    decimal = header.get("Decimal_Separator", ".")
    if decimal not in (".", ","):
        raise FormatError(f"{source}: Decimal_Separator {decimal!r}; expected '.' or ','")
    if decimal == "," and sep == ",":
        raise FormatError(f"{source}: Separator and Decimal_Separator are both commas")
    x_columns = header.get("X_Columns", "One").lower()
    if x_columns not in _X_COLUMNS:
        raise FormatError(f"{source}: line {_line_of(lines, 'X_Columns')}: X_Columns "
                          f"{header.get('X_Columns')!r}; expected No, One or Multi")
    k += 1

    # -- segments ------------------------------------------------------------
    segments: list[_Segment] = []
    seg: _Segment | None = None
    rows: list[list[str]] = []
    row_lines: list[int] = []

    def close() -> None:
        if seg is not None:
            _finish(seg, rows, row_lines, sep, decimal, x_columns, source)
            segments.append(seg)

    while k < len(lines):
        ln = lines[k]
        first = ln.split(sep)[0].strip()
        if not ln.strip(" \t,"):
            k += 1
            continue
        if first == "***Start_Special***":   # special blocks carry no samples
            while k < len(lines) and lines[k].split(sep)[0].strip() != "***End_Special***":
                k += 1
            if k >= len(lines):
                raise FormatError(f"{source}: truncated LVM file: a special block has no "
                                  "***End_Special*** line")
            k += 1
            continue
        if seg is None or first == "Channels" or (
                not is_number(first.replace(",", ".") if decimal == "," else first)
                and seg.first_data_line and rows and _TAG.fullmatch(first)):
            # a new segment header (after the data of the one before)
            close()
            seg = _Segment(number=len(segments) + 1, header_line=k + 1)
            rows, row_lines = [], []
            while k < len(lines) and lines[k].split(sep)[0].strip() != _END:
                tln = lines[k]
                if tln.strip(" \t,"):
                    seg.tags[tln.split(sep)[0].strip()] = _values(tln, sep)
                k += 1
            if k >= len(lines):
                raise FormatError(f"{source}: truncated LVM file: the header of segment "
                                  f"{seg.number} (line {seg.header_line}) has no {_END} line")
            _check_end(lines[k], k, sep, source)
            k += 1
            continue
        num = first.replace(",", ".") if decimal == "," else first
        if not seg.first_data_line and not is_number(num):
            if seg.names:
                raise FormatError(f"{source}: line {k + 1}: segment {seg.number}: expected "
                                  f"a data row, found {ln[:40]!r}")
            seg.names = [c.strip() for c in ln.split(sep)]
            k += 1
            continue
        if not seg.first_data_line:
            seg.first_data_line = k + 1
        rows.append(ln.split(sep))
        row_lines.append(k + 1)
        k += 1
    close()
    if not segments:
        raise FormatError(f"{source}: no segments (only the file header)")
    return _Lvm(source, header, x_columns, segments)


def _check_end(line: str, k: int, sep: str, source: str) -> None:
    """An end-of-header line holds the tag and separators only (anything else is damage)."""
    rest = line.strip().removeprefix(_END)
    if rest.strip(sep + " "):
        raise FormatError(f"{source}: line {k + 1}: unexpected text {rest.strip()[:40]!r} after "
                          f"{_END}")


def _line_of(lines: list[str], tag: str) -> int:
    return next((i + 1 for i, ln in enumerate(lines) if ln.startswith(tag)), 1)


def _ints(seg: _Segment, tag: str, source: str) -> list[int] | None:
    vals = seg.tags.get(tag)
    if vals is None:
        return None
    try:
        out = [int(v) for v in vals]
    except ValueError:
        raise FormatError(f"{source}: segment {seg.number} (line {seg.header_line}): {tag} "
                          f"{' '.join(vals)!r} is not a list of whole numbers") from None
    return out


def _floats(seg: _Segment, tag: str, source: str, decimal: str) -> list[float] | None:
    vals = seg.tags.get(tag)
    if vals is None:
        return None
    try:
        out = [float(v.replace(",", ".") if decimal == "," else v) for v in vals]
    except ValueError:
        raise FormatError(f"{source}: segment {seg.number} (line {seg.header_line}): {tag} "
                          f"{' '.join(vals)!r} is not a list of numbers") from None
    return out


def _finish(seg: _Segment, rows: list[list[str]], row_lines: list[int], sep: str,
            decimal: str, x_columns: str, source: str) -> None:
    """Check a segment's rows against its header and turn them into arrays."""
    where = f"segment {seg.number} (line {seg.header_line})"
    if not rows:
        raise FormatError(f"{source}: {where}: no data rows")
    declared = _ints(seg, "Channels", source)
    # channels: from the column-name row, else from the Channels tag, else from the rows
    if seg.names:
        names = list(seg.names)
        while names and not names[-1]:
            names.pop()
        if names and names[-1].lower() == "comment":
            names.pop()
        if x_columns == "one":
            ys = names[1:]
        elif x_columns == "multi":
            ys = names[1::2]
        else:
            ys = names
        n_ch = len(ys)
    elif declared:
        n_ch, ys = declared[0], []
    else:
        width = len([f for f in rows[0] if f.strip()])
        n_ch = width - 1 if x_columns == "one" else (width // 2 if x_columns == "multi" else width)
        ys = []
    if n_ch < 1:
        raise FormatError(f"{source}: {where}: no channel columns")
    if declared and declared[0] != n_ch:
        raise FormatError(f"{source}: {where}: Channels says {declared[0]} but the column "
                          f"names give {n_ch}")
    ncols = n_ch + (1 if x_columns == "one" else n_ch if x_columns == "multi" else 0)
    samples = _ints(seg, "Samples", source)
    if samples is not None:
        if len(samples) != n_ch:
            raise FormatError(f"{source}: {where}: Samples gives {len(samples)} counts for "
                              f"{n_ch} channels")
        if len(set(samples)) > 1:
            raise FormatError(
                f"{source}: {where}: channels of different lengths (Samples "
                f"{', '.join(map(str, samples))}); a record needs channels of one length"
            )
    for r, line in zip(rows, row_lines):
        if len(r) < ncols or (len(r) > ncols and any(f.strip() for f in r[ncols + 1:])):
            what = "a short row (cut off, or a channel with fewer samples)" if len(r) < ncols \
                else "extra values"
            raise FormatError(f"{source}: line {line}: {where}: expected {ncols} values, found "
                              f"{len(r)}: {what}")
    if samples is not None and samples[0] != len(rows):
        more = "truncated file?" if len(rows) < samples[0] else "more rows than declared"
        raise FormatError(f"{source}: {where}: declares {samples[0]} samples but has "
                          f"{len(rows)} rows, the last at line {row_lines[-1]} ({more})")
    cells = [r[:ncols] for r in rows]
    if decimal == ",":
        cells = [[c.replace(",", ".") for c in r] for r in cells]
    try:
        arr = np.array(cells, dtype=np.float64)
    except ValueError:
        for r, line in zip(cells, row_lines):
            for c, v in enumerate(r):
                if not is_number(v):
                    raise FormatError(f"{source}: line {line}: {where}, column {c + 1}: "
                                      f"non-numeric value {v.strip()[:40]!r}") from None
        raise FormatError(f"{source}: {where}: malformed data rows") from None
    arr = arr.reshape(len(rows), ncols)
    if x_columns == "one":
        seg.x = [arr[:, 0]] * n_ch
        seg.y = arr[:, 1:]
    elif x_columns == "multi":
        seg.x = [arr[:, 2 * j] for j in range(n_ch)]
        seg.y = arr[:, 1::2]
    else:
        seg.x = [None] * n_ch
        seg.y = arr
    seg.names = ys or [f"ch_{j + 1}" for j in range(n_ch)]


def _increment(seg: _Segment, source: str, decimal: str) -> tuple[float, float] | None:
    """(Delta_X, relative precision of its printed digits) shared by the channels, or None."""
    vals = seg.tags.get("Delta_X")
    if not vals:
        return None
    dxs = _floats(seg, "Delta_X", source, decimal)
    dx = dxs[0]
    if not np.isfinite(dx) or dx <= 0:
        raise DataError(f"{source}: segment {seg.number} (line {seg.header_line}): Delta_X is "
                        f"{vals[0]}; expected a positive sample interval")
    for v, d in zip(vals[1:], dxs[1:]):
        if abs(d - dx) > FS_TOL * dx:
            raise DataError(f"{source}: segment {seg.number} (line {seg.header_line}): "
                            f"channels have different Delta_X ({vals[0]} and {v}); all "
                            "channels must share the sample rate")
    try:
        exp = Decimal(vals[0].replace(",", ".")).as_tuple().exponent
        rtol = max(0.5 * 10.0 ** int(exp) / dx, 1e-15)
    except (InvalidOperation, TypeError, ValueError):
        rtol = 1e-12
    return dx, rtol


def _x0(seg: _Segment, source: str, decimal: str) -> float | None:
    vals = _floats(seg, "X0", source, decimal)
    return vals[0] if vals else None


def _names_units(lvm: _Lvm) -> tuple[list[str], list[str]]:
    first = lvm.segments[0]
    units = list(first.tags.get("Y_Unit_Label", []))
    units = (units + [""] * len(first.names))[:len(first.names)]
    seen: set[str] = set()
    for n in first.names:
        if n in seen:
            raise ChannelError(f"{lvm.source}: segment 1: duplicate channel name {n!r}")
        seen.add(n)
    return first.names, units


def _is_spectrum(lvm: _Lvm) -> bool:
    seg = lvm.segments[0]
    dims = [d.lower() for d in seg.tags.get("X_Dimension", [])]
    if any(d.startswith("freq") for d in dims):
        return True
    return any(_SPECTRUM_WORDS.search(n) for n in seg.names)


def _check_x(seg: _Segment, dx: float, x0: float, source: str) -> None:
    """The X column must agree with X0 and Delta_X to the digits it is printed with."""
    for j, x in enumerate(seg.x):
        if x is None or x.size == 0:
            continue
        tol = 0.5 * dx + 1e-6 + 1e-9 * abs(x0)
        if abs(x[0] - x0) > tol:
            raise DataError(f"{source}: line {seg.first_data_line}: segment {seg.number}: "
                            f"X value {x[0]:g} contradicts X0 {x0:g}")
        span = (x.size - 1) * dx
        if abs((x[-1] - x[0]) - span) > FS_TOL * span + 2e-6 + 1e-9 * abs(x0):
            raise DataError(
                f"{source}: segment {seg.number}: the X column spans {x[-1] - x[0]:.9g} over "
                f"{x.size} samples, but Delta_X {dx:g} makes it {span:.9g}"
            )


def read(path: str | os.PathLike, *, fs: float | None = None, allow_nan: bool = False,
         segment: int | None = None) -> Record:
    """Read a LabVIEW measurement file into a Record.

    Parameters
    ----------
    path : path-like
    fs : float, optional
        Sample rate for files with neither ``Delta_X`` nor an X column;
        checked against the file's time base otherwise.
    allow_nan : bool
        Accept NaN samples (refused by default).
    segment : int, optional
        Read only this segment (1-based); by default all segments are joined.

    Raises
    ------
    SpectrumFileError
        The file holds a spectrum (read it with :func:`read_spectrum`).
    FormatError
        Not LVM, truncated, a segment with no rows, channels of different
        lengths, segments with different channels.
    DataError
        Segments that do not follow each other in time, NaN samples, no time
        base and no ``fs``, a contradicting ``fs``.
    """
    lvm = _parse(path)
    source = lvm.source
    if _is_spectrum(lvm):
        raise SpectrumFileError(f"{source}: holds a spectrum (its X axis is frequency), not "
                                "time signals; read it with sysid.io.lvm.read_spectrum")
    segs = lvm.segments
    if segment is not None:
        if isinstance(segment, bool) or int(segment) != segment or not 1 <= segment <= len(segs):
            raise FormatError(f"{source}: no segment {segment!r}; the file has segments "
                              f"1..{len(segs)}")
        segs = [segs[int(segment) - 1]]
    names, units = _names_units(lvm)
    decimal = lvm.header.get("Decimal_Separator", ".")
    fs_file = t0 = None
    end = None     # where the previous segment ended (s)
    for seg in segs:
        if seg.names != segs[0].names:
            raise FormatError(
                f"{source}: segment {seg.number} (line {seg.header_line}) has channels "
                f"{', '.join(seg.names)}, but segment {segs[0].number} has {', '.join(names)}"
            )
        inc = _increment(seg, source, decimal)
        x0 = _x0(seg, source, decimal)
        if inc is not None:
            dx, rtol = inc
            seg_fs = rate_from_increment(dx, rtol)
            if x0 is None:
                x0 = float(seg.x[0][0]) if seg.x[0] is not None else 0.0
            _check_x(seg, dx, x0, source)
        elif seg.x[0] is not None:
            seg_fs, x0 = fs_from_time(seg.x[0], source, row_offset=seg.first_data_line,
                                      what="line")
        else:
            seg_fs, x0 = None, (x0 or 0.0)
        if fs_file is None:
            fs_file, t0 = seg_fs, x0
        elif seg_fs is not None and abs(seg_fs - fs_file) > FS_TOL * fs_file:
            raise DataError(f"{source}: segment {seg.number} (line {seg.header_line}) is "
                            f"sampled at {seg_fs:.6g} Hz, segment {segs[0].number} at "
                            f"{fs_file:.6g} Hz")
        if end is not None and fs_file is not None and abs(x0 - end) > 0.5 / fs_file:
            raise DataError(
                f"{source}: segment {seg.number} (line {seg.header_line}) starts at {x0:.9g} s, "
                f"not where the segment before ends ({end:.9g} s); read one with segment=N"
            )
        if fs_file is not None:
            end = x0 + seg.y.shape[0] / fs_file
    if fs_file is None:
        if fs is None:
            raise DataError(f"{source}: no time base (no Delta_X and no X column); pass --fs "
                            "(fs=...)")
        fs_used = check_fs(float(fs), fs, source)
    else:
        fs_used = check_fs(fs_file, fs, source)
    data = segs[0].y if len(segs) == 1 else np.vstack([s.y for s in segs])
    check_finite(data, names, source, allow_nan=allow_nan, what="sample")
    channels = [Channel(n, u) for n, u in zip(names, units)]
    prov = Provenance(source=source, sha256=file_sha256(path), reader=FORMAT)
    return Record(data, fs_used, channels, provenance=prov, t0=t0 or 0.0, id=Path(path).stem)


def read_spectrum(path: str | os.PathLike):
    """Read a spectrum LVM file (X axis frequency) into a Spectrum.

    Values in dB (a ``dB`` unit label or name, or negative values of a
    magnitude) are taken as dB re 1 unit RMS; each line's power
    ``10**(dB/10)`` is divided by the line spacing to give a density in
    ``unit**2/Hz``, so peaks and band powers read as from any PSD. Only the
    first segment is read.

    Returns
    -------
    sysid.core.Spectrum
        ``params`` holds ``scale`` (``"dB"`` or ``"linear"``), ``df_hz``,
        ``quantity`` (the column names as written), ``detrend`` False.
    """
    lvm = _parse(path)
    source = lvm.source
    seg = lvm.segments[0]
    names, units = _names_units(lvm)
    decimal = lvm.header.get("Decimal_Separator", ".")
    n = seg.y.shape[0]
    inc = _increment(seg, source, decimal)
    if seg.x[0] is not None:
        freq = np.asarray(seg.x[0], dtype=float)
    elif inc is not None:
        freq = (_x0(seg, source, decimal) or 0.0) + inc[0] * np.arange(n)
    else:
        raise DataError(f"{source}: segment 1: no frequency axis (no X column, no Delta_X)")
    if n < 2 or np.any(np.diff(freq) <= 0) or not np.all(np.isfinite(freq)):
        raise DataError(f"{source}: segment 1: frequencies do not increase")
    df = inc[0] if inc is not None else float((freq[-1] - freq[0]) / (n - 1))
    y = seg.y.T.copy()
    check_finite(seg.y, names, source, what="line")
    scale = "dB" if (any("db" in u.lower() for u in units)
                     or any(re.search(r"\bdB\b", nm) for nm in names) or np.any(y < 0)) \
        else "linear"
    power = 10.0 ** (y / 10.0) if scale == "dB" else y ** 2
    clean_units = [re.sub(r"(?i)\s*\bdB\b\s*", "", u).strip() for u in units]
    prov = Provenance(source=source, sha256=file_sha256(path), reader=FORMAT)
    return Spectrum(freq, power / df, list(names), clean_units,
                    params={"scale": scale, "df_hz": df, "resolution_hz": df,
                            "quantity": list(names), "detrend": False},
                    provenance=prov)


def write(record: Record, path: str | os.PathLike) -> None:
    """Write a Record as an LVM file: one segment, one X column, atomically.

    Numbers are written with 17 significant digits (``repr``), so samples,
    ``X0`` and ``Delta_X`` read back exactly; units go to ``Y_Unit_Label``.
    """
    import datetime as _dt

    from ..files import atomic_path

    n = record.n_channels
    now = _dt.datetime.now()
    date, time = now.strftime("%Y/%m/%d"), now.strftime("%H:%M:%S.%f")

    def tag(name: str, values) -> str:
        return name + "\t" + "\t".join(str(v) for v in values) + "\t\n"

    for c in record.channels:
        if any(ch in c.name or ch in c.unit for ch in "\t\r\n"):
            raise ChannelError(f"{path}: channel {c.name!r}: a tab or line break in a name or "
                               "unit cannot be written to LVM")
    desc = re.sub(r"\s", " ", record.id)
    head = ("LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\n"
            "Decimal_Separator\t.\nMulti_Headings\tNo\nX_Columns\tOne\nTime_Pref\tRelative\n"
            f"Operator\tsysid\nDescription\t{desc}\nDate\t{date}\nTime\t{time}\n"
            f"{_END}\t\n\t\n")
    seg = (tag("Channels", [n]) + tag("Samples", [record.n_samples] * n)
           + tag("Date", [date] * n) + tag("Time", [time] * n)
           + tag("Y_Unit_Label", [c.unit for c in record.channels])
           + tag("X_Dimension", ["Time"] * n) + tag("X0", [repr(float(record.t0))] * n)
           + tag("Delta_X", [repr(1.0 / record.fs)] * n) + f"{_END}\t\t\n"
           + "X_Value\t" + "\t".join(c.name for c in record.channels) + "\tComment\n")
    t = record.time
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(head)
            f.write(seg)
            block = 4096
            for s in range(0, record.n_samples, block):
                xs = t[s:s + block].tolist()
                ys = record.data[s:s + block].tolist()
                f.write("".join(repr(x) + "\t" + "\t".join(map(repr, row)) + "\n"
                                for x, row in zip(xs, ys)))
