"""CSV/TSV logs with a header row.

The header names the channels, with units in brackets (``pos [deg]`` or
``pos (deg)``); a time column (``time``, ``t``, ``time_s``, ``Time (s)``,
``time_ms`` ...) gives the sample rate, else ``fs`` must be given. Leading
lines starting with ``#`` are skipped (logger preambles).

Files are parsed by pyarrow's streaming CSV reader in blocks, so memory
stays bounded however large the file: :func:`scan` yields record batches and
checks the samples and the time base on the way; :func:`read` collects them
into a :class:`~sysid.core.Record`; the store streams them straight into
Parquet. Parse and conversion errors are located again in the text so the
message names the row and the channel.
"""

from __future__ import annotations

import csv as _pycsv
import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from ..core import Channel, Provenance, Record
from ..errors import ChannelError, DataError, FormatError
from .columns import find_time_column, is_number, split_unit
from .timebase import JITTER_TOL, check_fs, tidy_rate

FORMAT = "csv"
EXTENSIONS = (".csv", ".tsv", ".txt", ".dat")

__all__ = ["FORMAT", "EXTENSIONS", "is_format", "read", "write", "scan", "CsvScan"]

_PROBE_BYTES = 1 << 16
#: Longest preamble plus header row the sniffer reads before giving up (bytes).
MAX_HEADER_BYTES = 1 << 20
# Bytes per pyarrow block. pyarrow's streaming reader parses many blocks ahead of
# the consumer, so peak memory grows with the block size (about 120 MiB at 1 MiB,
# 450 MiB at 8 MiB on a 16-channel log) while throughput stays flat above ~1 MiB.
BLOCK_SIZE = 2 << 20


@dataclass
class _Layout:
    delimiter: str
    encoding: str
    skip: int                  # lines before the header
    headers: list[str]
    names: list[str]           # channel names (time column excluded)
    units: list[str]
    time_index: int | None     # index of the time column among all columns
    time_scale: float = 1.0
    columns: list[str] = field(default_factory=list)  # unique pyarrow column names
    unnamed_last: bool = False  # a trailing delimiter on every line: an empty last column


def _decode_probe(raw: bytes, path) -> tuple[str, str]:
    if b"\x00" in raw:
        raise FormatError(f"{path}: not a text file (contains NUL bytes)")
    for enc in ("utf-8-sig", "latin-1"):
        try:
            text = raw.decode(enc)
        except UnicodeDecodeError:
            # the probe may cut a multi-byte character: retry without the tail
            try:
                text = raw[:-3].decode(enc)
            except UnicodeDecodeError:
                continue
        # control characters other than tab/CR/LF mean binary content
        bad = sum(1 for ch in text[:4096] if ord(ch) < 32 and ch not in "\t\r\n")
        if bad:
            raise FormatError(f"{path}: not a text file (binary content)")
        # pyarrow transcodes through Python codecs unless the name is exactly "utf8"
        return text, ("utf8" if enc == "utf-8-sig" else enc)
    raise FormatError(f"{path}: not a text file (undecodable bytes)")


def _header_complete(raw: bytes) -> bool:
    """True when ``raw`` holds a whole line that is neither blank nor a ``#`` comment."""
    lines = raw.removeprefix(b"\xef\xbb\xbf").splitlines(keepends=True)
    return any(ln.strip() and not ln.lstrip().startswith(b"#") and ln.endswith((b"\n", b"\r"))
               for ln in lines)


def _read_head(path: str | os.PathLike) -> bytes:
    """The first bytes of ``path``: the probe, extended until it holds the whole header row
    (a long logger preamble or thousands of columns), up to :data:`MAX_HEADER_BYTES`."""
    with open(path, "rb") as f:
        raw = f.read(_PROBE_BYTES)
        while not _header_complete(raw):
            if len(raw) >= MAX_HEADER_BYTES:
                raise FormatError(
                    f"{path}: no complete header row in the first {MAX_HEADER_BYTES} bytes "
                    "(the preamble or the header line is longer than that)"
                )
            more = f.read(min(len(raw), MAX_HEADER_BYTES - len(raw)))
            if not more:
                break
            raw += more
    return raw


def _delimiter(*lines: str) -> str:
    """Tab, semicolon or comma, whichever the first line holds most; a single space when the
    lines (a header and a data row) hold none of them but split on single spaces into the
    same number (> 1) of fields, as ``numpy.savetxt`` writes by default."""
    counts = {d: lines[0].count(d) for d in ("\t", ";", ",")}
    if max(counts.values()):
        return max(counts, key=counts.get)
    if len(lines) > 1 and all(ln == ln.strip() for ln in lines):
        widths = {len(ln.split(" ")) for ln in lines}
        if len(widths) == 1 and min(widths) > 1:
            return " "
    return ","


def _sniff(path: str | os.PathLike) -> _Layout:
    raw = _read_head(path)
    if not raw.strip():
        raise FormatError(f"{path}: file is empty")
    text, enc = _decode_probe(raw, path)
    lines = text.splitlines()
    skip = 0
    last_comment = None
    while skip < len(lines) and (not lines[skip].strip() or lines[skip].lstrip().startswith("#")):
        if lines[skip].strip():
            last_comment = skip
        skip += 1
    if skip >= len(lines):
        raise FormatError(f"{path}: no header row (only comments or blank lines)")
    header = lines[skip]
    hline = skip + 1           # 1-based line of the header, for messages
    first_row = next((ln for ln in lines[skip + 1:] if ln.strip()), None)
    delim = _delimiter(header, *([first_row] if first_row is not None else []))
    headers = [h.strip() for h in next(_pycsv.reader([header], delimiter=delim))]
    if all(is_number(h) for h in headers if h) and last_comment is not None:
        # numpy.savetxt(header=...) and many loggers write the header as the last comment
        # line ("# t u y"): it names the columns when it has as many fields as the data
        comment_header = lines[last_comment].lstrip().lstrip("#").strip()
        delim = _delimiter(header, comment_header)
        fields = [h.strip() for h in next(_pycsv.reader([comment_header], delimiter=delim))]
        data = next(_pycsv.reader([header], delimiter=delim))
        if len(fields) == len(data) and not all(is_number(h) for h in fields if h):
            headers, hline, skip = fields, last_comment + 1, skip - 1
    if all(is_number(h) for h in headers if h):
        raise FormatError(
            f"{path}: line {hline}: expected a header row of channel names, found numbers"
        )
    # loggers that print "value," per field end every line with the delimiter: the
    # unnamed last column is allowed, and checked to be empty on every row
    unnamed_last = len(headers) > 1 and not headers[-1]
    named = headers[:-1] if unnamed_last else headers
    if any(not h for h in named):
        k = next(i for i, h in enumerate(named) if not h)
        raise FormatError(f"{path}: line {hline}: column {k + 1} has an empty header")
    split = [split_unit(h) for h in named]
    all_names = [n for n, _ in split]
    all_units = [u for _, u in split]
    t = find_time_column(all_names, all_units)
    time_index, scale = (t if t else (None, 1.0))
    names = [n for k, n in enumerate(all_names) if k != time_index]
    units = [u for k, u in enumerate(all_units) if k != time_index]
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise ChannelError(f"{path}: line {hline}: duplicate channel name {n!r}")
        seen.add(n)
    if not names:
        raise FormatError(f"{path}: no data channels besides the time column")
    return _Layout(delim, enc, skip, headers, names, units, time_index, scale,
                   columns=[f"c{k}" for k in range(len(headers))], unnamed_last=unnamed_last)


def is_format(path: str | os.PathLike) -> bool:
    """True if ``path`` is a non-empty text file (the header is checked by :func:`read`,
    so a CSV with a bad header gets a message about the header, not about its format)."""
    try:
        with open(path, "rb") as f:
            raw = f.read(_PROBE_BYTES)
        if not raw.strip():
            return False
        _decode_probe(raw, path)
    except (OSError, FormatError):
        return False
    return True


class _HashingFile:
    """File-like wrapper that feeds every byte read to sha256 (one pass over the file)."""

    def __init__(self, path):
        self._f = open(path, "rb")
        self.sha = hashlib.sha256()
        self.closed = False

    def read(self, n: int = -1) -> bytes:
        b = self._f.read(n)
        self.sha.update(b)
        return b

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def finish(self) -> str:
        while b := self._f.read(1 << 22):  # anything the parser did not need
            self.sha.update(b)
        return self.sha.hexdigest()

    def close(self) -> None:
        self._f.close()
        self.closed = True


class CsvScan:
    """Streaming pass over a CSV file: batches out, checks and time base on the way.

    Iterate to get :class:`pyarrow.RecordBatch` objects holding the data
    channels (float64, named as in :attr:`names`); after the iteration
    :attr:`fs`, :attr:`t0`, :attr:`n_samples`, :attr:`sha256` and (with
    ``allow_nan``) :attr:`nan_counts` are set.
    Any defect raises a SysidError naming the row and channel.
    """

    def __init__(self, path, *, fs: float | None = None, allow_nan: bool = False,
                 block_size: int | None = None):
        self.path = str(path)
        self.layout = _sniff(path)
        self.fs_given = fs
        self.allow_nan = allow_nan
        self.block_size = block_size or BLOCK_SIZE
        self.fs: float | None = None
        self.t0 = 0.0
        self.n_samples = 0
        self.sha256 = ""
        #: Missing or non-finite samples per channel (counted only with allow_nan).
        self.nan_counts = [0] * len(self.layout.names)
        if self.layout.time_index is None and fs is None:
            raise DataError(
                f"{self.path}: no time column (looked for time, t, time_s, 'Time (s)', "
                "time_ms ...) and no sample rate given; pass --fs"
            )

    @property
    def names(self) -> list[str]:
        return self.layout.names

    @property
    def channels(self) -> list[Channel]:
        return [Channel(n, u) for n, u in zip(self.layout.names, self.layout.units)]

    def _row(self, k: int, line: int | None = None) -> str:
        """Message text for 0-based data row k (blank lines are not rows, but are lines)."""
        if line is None:
            line = self._line_of_row(k)
        return f"row {k + 1} (line {line})"

    def _line_of_row(self, k: int) -> int:
        """1-based line number of 0-based data row ``k``, skipping blank lines as pyarrow
        does; only called on the error path, so the rescan costs nothing when all is well."""
        first = self.layout.skip + 2
        try:
            with open(self.path, "rb") as f:
                for _ in range(first - 1):
                    f.readline()
                row = -1
                for n, raw in enumerate(f):
                    if raw.strip(b"\r\n"):
                        row += 1
                        if row == k:
                            return first + n
        except OSError:
            pass
        return first + k

    def __iter__(self) -> Iterator[pa.RecordBatch]:
        lay = self.layout
        hf = _HashingFile(self.path)
        try:
            reader = pacsv.open_csv(
                hf,
                read_options=pacsv.ReadOptions(
                    skip_rows=lay.skip + 1, column_names=lay.columns,
                    block_size=self.block_size, encoding=lay.encoding,
                ),
                parse_options=pacsv.ParseOptions(delimiter=lay.delimiter),
                convert_options=pacsv.ConvertOptions(
                    column_types={c: pa.float64() for c in lay.columns},
                    strings_can_be_null=False, quoted_strings_can_be_null=False,
                ),
            )
        except pa.ArrowInvalid as exc:
            hf.close()
            self._raise_located(exc)
        data_cols = [c for k, c in enumerate(lay.columns[:len(lay.columns) - lay.unnamed_last])
                     if k != lay.time_index]
        row = 0
        t_prev = None
        t_first = None
        dt_min = (np.inf, 0)
        dt_max = (-np.inf, 0)
        try:
            while True:
                try:
                    batch = reader.read_next_batch()
                except StopIteration:
                    break
                except pa.ArrowInvalid as exc:
                    self._raise_located(exc)
                n = batch.num_rows
                if n == 0:
                    continue
                if lay.unnamed_last:
                    extra = batch.column(lay.columns[-1])
                    if extra.null_count != n:
                        k = int(np.argmin(np.asarray(extra.is_null())))
                        raise FormatError(
                            f"{self.path}: {self._row(row + k)}: value {extra[k].as_py()!r} in "
                            f"column {len(lay.columns)}, which has no header"
                        )
                for c, (name, col) in enumerate(zip(lay.names, data_cols)):
                    arr = batch.column(col)
                    if self.allow_nan:
                        v = arr.to_numpy(zero_copy_only=False)  # nulls become NaN
                        self.nan_counts[c] += int(np.count_nonzero(~np.isfinite(v)))
                        continue
                    if arr.null_count:
                        k = int(np.argmax(np.asarray(arr.is_null())))
                        raise DataError(
                            f"{self.path}: channel {name!r}, {self._row(row + k)}: empty cell or "
                            "NaN/NA marker; pass --allow-nan to ingest missing samples as NaN"
                        )
                    v = arr.to_numpy(zero_copy_only=False)
                    bad = ~np.isfinite(v)
                    if bad.any():
                        k = int(np.argmax(bad))
                        raise DataError(
                            f"{self.path}: channel {name!r}, {self._row(row + k)}: sample "
                            f"is {v[k]}; pass --allow-nan to ingest non-finite samples"
                        )
                if lay.time_index is not None:
                    t = batch.column(lay.columns[lay.time_index]).to_numpy(zero_copy_only=False)
                    t = t * lay.time_scale if lay.time_scale != 1.0 else t
                    bad = ~np.isfinite(t)
                    if bad.any():
                        k = int(np.argmax(bad))
                        raise DataError(f"{self.path}: {self._row(row + k)}: time is {t[k]}")
                    tt = t if t_prev is None else np.concatenate(([t_prev], t))
                    base = row if t_prev is None else row - 1
                    if t_first is None:
                        t_first = float(t[0])
                    if tt.size > 1:
                        dt = np.diff(tt)
                        nonpos = dt <= 0
                        if nonpos.any():
                            k = int(np.argmax(nonpos))
                            verb = "repeats" if dt[k] == 0 else "goes backwards"
                            raise DataError(
                                f"{self.path}: {self._row(base + k + 1)}: time {verb} "
                                f"({tt[k]:.9g} -> {tt[k + 1]:.9g} s)"
                            )
                        i, j = int(np.argmin(dt)), int(np.argmax(dt))
                        if dt[i] < dt_min[0]:
                            dt_min = (float(dt[i]), base + i + 1)
                        if dt[j] > dt_max[0]:
                            dt_max = (float(dt[j]), base + j + 1)
                    t_prev = float(t[-1])
                row += n
                yield pa.RecordBatch.from_arrays(
                    [batch.column(c) for c in data_cols], names=lay.names
                )
            self.sha256 = hf.finish()
        finally:
            hf.close()
        if row == 0:
            raise DataError(f"{self.path}: header only, no data rows")
        self.n_samples = row
        if lay.time_index is None:
            self.fs = float(self.fs_given)
            if not np.isfinite(self.fs) or self.fs <= 0:
                raise DataError(f"{self.path}: --fs must be a positive number, got {self.fs_given}")
            return
        if row < 2:
            raise DataError(f"{self.path}: need at least 2 rows to find the sample rate, got 1")
        nominal = (t_prev - t_first) / (row - 1)
        for (dt, k) in (dt_min, dt_max):
            if abs(dt - nominal) > JITTER_TOL * nominal:
                raise DataError(
                    f"{self.path}: {self._row(k)}: sample interval {dt:.6g} s differs from the "
                    f"nominal {nominal:.6g} s by more than {JITTER_TOL:.0%}; the record is not "
                    "uniformly sampled"
                )
        self.fs = check_fs(tidy_rate(1.0 / nominal), self.fs_given, self.path)
        self.t0 = t_first

    def _raise_located(self, exc: Exception):
        """Find the offending row in the text and raise a message that names it."""
        lay = self.layout
        ncol = len(lay.headers)
        try:
            with open(self.path, newline="", encoding=lay.encoding, errors="replace") as f:
                for _ in range(lay.skip + 1):
                    f.readline()
                reader = _pycsv.reader(f, delimiter=lay.delimiter)
                k = -1
                for fields in reader:
                    if not fields:
                        continue  # a blank line: pyarrow skips it, so it is not a row
                    k += 1
                    line = lay.skip + 1 + reader.line_num
                    if len(fields) != ncol:
                        what = "truncated row" if len(fields) < ncol else "extra fields"
                        raise FormatError(
                            f"{self.path}: {self._row(k, line)}: expected {ncol} fields, found "
                            f"{len(fields)} ({what})"
                        ) from exc
                    for c, v in enumerate(fields):
                        v = v.strip()
                        if v and c == ncol - 1 and lay.unnamed_last:
                            raise FormatError(
                                f"{self.path}: {self._row(k, line)}: value {v[:40]!r} in "
                                f"column {ncol}, which has no header"
                            ) from exc
                        if v and not is_number(v):
                            name = lay.headers[c]
                            raise DataError(
                                f"{self.path}: channel {split_unit(name)[0]!r}, "
                                f"{self._row(k, line)}: non-numeric value {v[:40]!r}"
                            ) from exc
        except (_pycsv.Error, UnicodeError) as e2:
            raise FormatError(f"{self.path}: malformed CSV ({e2})") from exc
        msg = str(exc).splitlines()[0]
        raise FormatError(f"{self.path}: malformed CSV ({msg})") from exc


def scan(path, *, fs: float | None = None, allow_nan: bool = False,
         block_size: int | None = None) -> CsvScan:
    """Prepare a streaming pass over ``path``; see :class:`CsvScan`."""
    return CsvScan(path, fs=fs, allow_nan=allow_nan, block_size=block_size)


def read(path, *, fs: float | None = None, allow_nan: bool = False) -> Record:
    """Read a CSV/TSV log into a Record.

    Parameters
    ----------
    path : path-like
    fs : float, optional
        Sample rate when the file has no time column; checked against the
        time column when it has one.
    allow_nan : bool
        Ingest empty cells and NaN samples as NaN instead of refusing them.
    """
    s = scan(path, fs=fs, allow_nan=allow_nan)
    cols: list[list[np.ndarray]] = [[] for _ in s.names]
    for batch in s:
        for k in range(batch.num_columns):
            cols[k].append(batch.column(k).to_numpy(zero_copy_only=False))
    data = np.empty((s.n_samples, len(s.names)), order="F")
    for k, parts in enumerate(cols):
        data[:, k] = np.concatenate(parts) if len(parts) > 1 else parts[0]
    return Record(
        data, s.fs, s.channels, t0=s.t0, id=Path(path).stem,
        provenance=Provenance(source=str(path), sha256=s.sha256, reader=FORMAT),
    )


def write(record: Record, path, *, time: bool = True) -> None:
    """Write a Record as CSV with a ``time_s`` column and ``name [unit]`` headers.

    Values are written with full float64 precision, atomically.
    """
    from ..files import atomic_path

    def head(c: Channel) -> str:
        return f"{c.name} [{c.unit}]" if c.unit else c.name

    arrays = [pa.array(record.data[:, k]) for k in range(record.n_channels)]
    names = [head(c) for c in record.channels]
    if time:
        arrays.insert(0, pa.array(record.time))
        names.insert(0, "time_s")
    table = pa.Table.from_arrays(arrays, names=names)
    with atomic_path(path) as tmp:
        pacsv.write_csv(table, tmp, write_options=pacsv.WriteOptions(quoting_style="none"))

