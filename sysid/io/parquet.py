"""Parquet: the store's format, one file per run.

Each channel is a float64 column; everything else (sample rate, start
time, units, roles, kind, tags, provenance) is JSON under the schema's
key-value metadata key ``sysid`` (the Parquet footer's key_value_metadata,
readable from DuckDB's ``parquet_kv_metadata`` too). The time column is not stored: it is
``t0 + k / fs``. Parquet files from elsewhere (no ``sysid`` key) are read
like a CSV table: numeric columns are channels and a time column, if any,
gives the sample rate.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..core import Channel, Provenance, Record, json_default
from ..errors import DataError, FormatError, SysidError
from .columns import find_time_column, split_unit
from .timebase import check_finite, check_fs, fs_from_time

FORMAT = "parquet"
EXTENSIONS = (".parquet", ".pq")
META_KEY = b"sysid"
#: Key of the metadata :func:`sysid.io.results.write_frf_parquet` writes.
FRF_META_KEY = b"sysid.frf"
MAGIC = b"PAR1"

__all__ = ["FORMAT", "EXTENSIONS", "is_format", "read", "write", "read_metadata",
           "record_schema", "META_KEY"]


def is_format(path) -> bool:
    """True if the file starts and ends with Parquet's magic bytes."""
    try:
        with open(path, "rb") as f:
            head = f.read(4)
            f.seek(-4, 2)
            tail = f.read(4)
    except OSError:
        return False
    return head == MAGIC and tail == MAGIC


def record_schema(channels, meta: dict) -> pa.Schema:
    """Arrow schema of a run file: one float64 column per channel + metadata."""
    return pa.schema(
        [pa.field(c.name, pa.float64()) for c in channels],
        metadata={META_KEY: json.dumps(meta, default=json_default).encode()},
    )


def write(record: Record, path, *, compression: str = "snappy") -> None:
    """Write a Record to ``path`` atomically, metadata in the schema."""
    from ..files import atomic_path

    schema = record_schema(record.channels, record.metadata())
    table = pa.Table.from_arrays(
        [pa.array(record.data[:, k]) for k in range(record.n_channels)], schema=schema
    )
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression=compression)


def _open(path) -> pq.ParquetFile:
    try:
        return pq.ParquetFile(path)
    except (pa.ArrowException, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FormatError(f"{path}: not a readable Parquet file ({msg})") from exc


def read_metadata(path) -> dict | None:
    """The ``sysid`` metadata of a run file without reading its samples (None if foreign)."""
    md = _open(path).metadata.metadata or {}
    if META_KEY not in md:
        return None
    try:
        return json.loads(md[META_KEY])
    except ValueError as exc:  # includes UnicodeDecodeError
        raise FormatError(f"{path}: corrupt sysid metadata in Parquet schema") from exc


def read(path, *, fs: float | None = None, allow_nan: bool = False) -> Record:
    """Read a run file written by :func:`write` (or a foreign numeric Parquet table)."""
    pf = _open(path)
    # file-level key-value metadata: written by write_table from the schema,
    # or added at close by the store's streaming writer
    md = pf.metadata.metadata or {}
    if META_KEY in md:
        try:
            meta = json.loads(md[META_KEY])
            names = [c["name"] for c in meta["channels"]]
            channels = [Channel(c["name"], c.get("unit", ""), c.get("role", "other"))
                        for c in meta["channels"]]
            p = meta.get("provenance", {})
            prov = Provenance(p.get("source", ""), p.get("sha256", ""), p.get("reader", ""),
                              tuple(p.get("history", ())))
            rec_fs = check_fs(float(meta["fs"]), fs, str(path))
        except (ValueError, KeyError, TypeError) as exc:
            if isinstance(exc, SysidError):
                raise
            raise FormatError(f"{path}: corrupt sysid metadata in Parquet footer ({exc})") from exc
        columns = pf.schema_arrow.names
        if names != columns:
            # the metadata and the columns must agree, or a channel would vanish or be misnamed
            raise FormatError(f"{path}: corrupt Parquet run file: the sysid metadata lists "
                              f"channels {names} but the columns are {columns}")
        data = _columns_as_array(path, pf, names)
        check_finite(data, names, str(path), allow_nan=allow_nan, what="sample")
        try:
            return Record(data, rec_fs, channels, kind=meta.get("kind", "other"),
                          tags=meta.get("tags", {}), provenance=prov, t0=meta.get("t0", 0.0),
                          id=meta.get("id") or Path(path).stem)
        except (SysidError, TypeError, ValueError) as exc:  # a damaged kind, t0, tags ...
            raise FormatError(f"{path}: corrupt sysid metadata in Parquet footer ({exc})") from exc
    if FRF_META_KEY in md:
        from .errors import FrfFileError

        raise FrfFileError(f"{path}: holds an FRF table (written by sysid.io.write), not time "
                           "signals; read it with sysid.io.read_frf")
    return _read_foreign(path, pf, fs, allow_nan)


def _column(path, pf: pq.ParquetFile, name: str) -> np.ndarray:
    """One column as float64, read on its own (only one column's Arrow copy in memory)."""
    try:
        col = pf.read(columns=[name]).column(0)
    except (pa.ArrowException, OSError, KeyError, IndexError) as exc:
        raise FormatError(f"{path}: corrupt Parquet data in column {name!r} "
                          f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
                          ) from exc
    if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type)):
        raise DataError(f"{path}: column {name!r} is {col.type}, not numeric")
    # chunk by chunk, from the Arrow buffers: to_numpy() imports pandas (0.4 s)
    if col.num_chunks == 1:
        return _chunk_as_numpy(col.chunk(0)).astype(float, copy=False)
    return np.concatenate([_chunk_as_numpy(c) for c in col.chunks]).astype(float, copy=False)


def _chunk_as_numpy(chunk: pa.Array) -> np.ndarray:
    """A numeric Arrow array's values as a numpy view (nulls: Arrow's own conversion)."""
    dtype = _NUMPY_DTYPES.get(str(chunk.type))
    if dtype is None or chunk.null_count:
        return chunk.to_numpy(zero_copy_only=False)
    return np.frombuffer(chunk.buffers()[1], dtype=dtype, count=len(chunk), offset=chunk.offset
                         * dtype.itemsize)


#: Arrow's names of the numeric types (``str(pa.float64())`` is "double") -> numpy
_NUMPY_DTYPES = {**{n: np.dtype(n) for n in ("int8", "int16", "int32", "int64", "uint8",
                                             "uint16", "uint32", "uint64")},
                 "halffloat": np.dtype("float16"), "float": np.dtype("float32"),
                 "double": np.dtype("float64")}


def _columns_as_array(path, pf: pq.ParquetFile, names: list[str]) -> np.ndarray:
    data = np.empty((pf.metadata.num_rows, len(names)), order="F")
    for k, n in enumerate(names):
        v = _column(path, pf, n)
        if v.size != data.shape[0]:
            raise FormatError(f"{path}: column {n!r} has {v.size} rows, expected {data.shape[0]}")
        data[:, k] = v
    return data


def _read_foreign(path, pf: pq.ParquetFile, fs, allow_nan) -> Record:
    columns = pf.schema_arrow.names
    split = [split_unit(n) for n in columns]
    names, units = [n for n, _ in split], [u for _, u in split]
    t = find_time_column(names, units)
    keep = [k for k in range(len(names)) if t is None or k != t[0]]
    data = _columns_as_array(path, pf, [columns[k] for k in keep])
    chans = [Channel(names[k], units[k]) for k in keep]
    check_finite(data, [c.name for c in chans], str(path), allow_nan=allow_nan, what="row")
    if t is not None:
        tv = _column(path, pf, columns[t[0]]) * t[1]
        fs_file, t0 = fs_from_time(tv, str(path), what="row")
        rec_fs = check_fs(fs_file, fs, str(path))
    elif fs is not None:
        rec_fs, t0 = float(fs), 0.0
    else:
        raise DataError(f"{path}: no time column and no sample rate; pass --fs")
    from ..files import file_sha256

    return Record(data, rec_fs, chans, t0=t0, id=Path(path).stem,
                  provenance=Provenance(str(path), file_sha256(path), FORMAT))
