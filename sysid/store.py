"""Run store: one Parquet file per run, plus a catalog table per campaign.

Files are written atomically: to a temporary name in the same folder, then
renamed over the target, so a crash or a bad input never leaves a partial
file where a reader would find it.
"""

from __future__ import annotations

import dataclasses as _dc
import json
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .core import Provenance, apply_channel_meta, json_default, record_metadata
from .errors import FormatError
from .files import atomic_path

__all__ = ["atomic_path", "RunEntry", "run_path", "ingest_file", "ingest_files",
           "catalog", "write_catalog", "prune", "check_run_id", "stale_runs", "describe",
           "CATALOG",
           "RESERVED_IDS"]


# --------------------------------------------------------------------------
# runs
# --------------------------------------------------------------------------
CATALOG = "catalog.parquet"
#: Bytes of samples per Parquet row group when streaming a CSV into the store:
#: large enough for fast encoding, small enough that memory stays bounded
#: whatever the channel count (two row groups are held at a time).
ROW_GROUP_BYTES = 64 << 20


@_dc.dataclass(frozen=True)
class RunEntry:
    """One ingested run: where its Parquet file is and what it holds."""

    id: str
    path: Path
    fs: float
    n_samples: int
    kind: str
    channels: tuple
    tags: dict
    sha256: str
    source: str
    cached: bool = False
    #: Channel name -> number of NaN/missing samples ingested (only with allow_nan).
    nan_samples: dict = _dc.field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.fs

    def to_dict(self) -> dict:
        return {
            "id": self.id, "path": str(self.path), "fs": self.fs,
            "n_samples": self.n_samples, "duration_s": self.duration_s, "kind": self.kind,
            "channels": [dict(c) for c in self.channels], "tags": self.tags,
            "sha256": self.sha256, "source": self.source, "cached": self.cached,
            "nan_samples": dict(self.nan_samples),
        }

    @classmethod
    def from_metadata(cls, path: Path, meta: dict, cached: bool = False) -> "RunEntry":
        p = meta.get("provenance", {})
        nan = {}
        for h in p.get("history", ()):
            if isinstance(h, dict) and h.get("step") == NAN_STEP:
                nan = dict(h.get("nan_samples", {}))
        return cls(meta.get("id") or path.stem, path, float(meta["fs"]), int(meta["n_samples"]),
                   meta.get("kind", "other"), tuple(meta.get("channels", ())),
                   meta.get("tags", {}), p.get("sha256", ""), p.get("source", ""), cached, nan)


#: History step recording the NaN/missing samples an ``allow_nan`` ingest let through.
NAN_STEP = "accept_nan"


def _nan_step(names, counts) -> tuple:
    """``({"step": NAN_STEP, "nan_samples": {name: n}},)`` if any sample is NaN, else ``()``."""
    nan = {str(n): int(c) for n, c in zip(names, counts) if c}
    return ({"step": NAN_STEP, "nan_samples": nan},) if nan else ()


#: Run ids the store keeps for itself (its catalog is ``catalog.parquet``).
RESERVED_IDS = ("catalog",)
#: Longest id in UTF-8 bytes: ids name files and folders (``ID.parquet``,
#: ``results/ANALYSIS/RUN/``), and a file name must stay well under 255 bytes.
MAX_ID_BYTES = 100


def check_run_id(rid: Any, where: str = "") -> str:
    """``rid`` if it can name a run file in the store, else ParameterError.

    A plain name: a non-empty string with no path separator, no leading dot,
    no control character and no surrounding space, at most ``MAX_ID_BYTES``
    bytes in UTF-8, and not a reserved name, so a run can never be written outside the store or over its catalog.
    """
    from .errors import ParameterError

    pre = f"{where}: " if where else ""
    if not isinstance(rid, str):
        raise ParameterError(f"{pre}run id must be a string, got {type(rid).__name__} "
                             f"{str(rid)[:40]!r}")
    if (not rid or rid != rid.strip() or rid.startswith(".") or "/" in rid or "\\" in rid
            or any(ord(ch) < 32 or ord(ch) == 127 for ch in rid)):
        raise ParameterError(f"{pre}run id {rid[:40]!r} must be a plain name (no slashes, no "
                             "leading dot, no control characters, no surrounding spaces)")
    if len(rid.encode("utf-8")) > MAX_ID_BYTES:
        raise ParameterError(f"{pre}run id {rid[:40]!r}... is {len(rid.encode('utf-8'))} "
                             f"bytes in UTF-8; at most {MAX_ID_BYTES} (it names files)")
    if rid.lower() in RESERVED_IDS:
        raise ParameterError(f"{pre}run id {rid!r} is reserved (the store's catalog); "
                             "give the run another id")
    return rid


def run_path(store_dir: str | os.PathLike, run_id: str) -> Path:
    """Path of run ``run_id``'s Parquet file in ``store_dir`` (the id is checked)."""
    return Path(store_dir) / f"{check_run_id(run_id)}.parquet"


def _ingest_step(fmt: str, fs, kind, tags, channels, allow_nan, size: int) -> dict:
    """The history entry that describes an ingest; equal entries mean an equal output."""
    from . import __version__

    return json.loads(json.dumps({
        "step": "ingest", "format": fmt, "fs": fs, "kind": kind, "tags": dict(tags or {}),
        "channels": {k: dict(v) for k, v in (channels or {}).items()},
        "allow_nan": bool(allow_nan), "size": size, "sysid": __version__,
    }, default=json_default))


def _up_to_date(target: Path, src: Path, step: dict) -> dict | None:
    """The stored metadata if ``target`` was made from the same bytes with the same settings."""
    from .io import file_sha256
    from .io.parquet import read_metadata

    if not target.exists():
        return None
    try:
        meta = read_metadata(target)
    except FormatError:
        return None
    if not meta:
        return None
    hist = meta.get("provenance", {}).get("history", [])
    if not hist or hist[0] != step:
        return None
    # a stored run keeps the raw file's hash; a Parquet source's own hash is in the step
    if step["format"] != "parquet" and meta["provenance"].get("sha256") != file_sha256(src):
        return None
    return meta


def ingest_file(
    path: str | os.PathLike,
    store_dir: str | os.PathLike,
    *,
    id: str | None = None,
    fs: float | None = None,
    kind: str | None = None,
    tags: Mapping[str, Any] | None = None,
    channels: Mapping[str, Mapping[str, Any]] | None = None,
    allow_nan: bool = False,
    format: str | None = None,
    replace: bool = False,
    variables: str | list | None = None,
) -> RunEntry:
    """Ingest one raw log into ``store_dir/<id>.parquet``.

    A no-op (``cached=True``) when the target was made from a file with the
    same sha256 and the same settings. CSV files stream block by block into
    Parquet, so memory stays bounded; other formats go through a Record.
    The raw file is only read. A run made from another raw file (another
    path) is not replaced unless ``replace`` (a campaign manifest, which
    names each run's file, replaces; loose files do not).
    """
    from .core import KINDS, check_option
    from .io import apply_run_metadata, detect_format
    from .io import read as io_read

    src = Path(path)
    fmt = format or detect_format(src)
    if kind is not None:
        check_option("kind", kind, KINDS)
    rid = check_run_id(src.stem if id is None else id, str(src))
    target = run_path(store_dir, rid)
    if target.exists() and target.resolve() == src.resolve():
        # a store's own run file: there is nothing to ingest, and it must not be rewritten
        if fs is None and kind is None and not tags and not channels:
            from .io.parquet import read_metadata

            meta = read_metadata(target)
            if meta:
                return RunEntry.from_metadata(target, meta, cached=True)
        raise FormatError(f"{src}: is already this store's run file and would overwrite "
                          "itself; to change its fs, kind, tags or channels re-ingest its raw file")
    step = _ingest_step(fmt, fs, kind, tags, channels, allow_nan, src.stat().st_size)
    if variables is not None:  # which MAT variables or struct paths were read
        step["variables"] = variables
    if fmt == "parquet":  # a stored run's provenance hash is its raw file's, not its own
        from .io import file_sha256

        step["source_sha256"] = file_sha256(src)
    meta = _up_to_date(target, src, step)
    if meta is not None:
        return RunEntry.from_metadata(target, meta, cached=True)
    if not replace:
        _check_same_source(target, src, rid)
    if fmt == "csv":
        meta = _stream_csv(src, target, rid, step, fs=fs, kind=kind, tags=tags,
                           channels=channels, allow_nan=allow_nan)
    else:
        from .io.parquet import write

        opts = {} if variables is None else {"variables": variables}
        rec = io_read(src, format=fmt, fs=fs, allow_nan=allow_nan, **opts)
        rec = apply_run_metadata(rec, path=src, kind=kind, tags=tags, channels=channels, id=rid)
        nan = _nan_step(rec.names, (~np.isfinite(rec.data)).sum(axis=0)) if allow_nan else ()
        prov = _dc.replace(rec.provenance,
                           history=(step,) + tuple(rec.provenance.history) + nan)
        rec = rec.replace(provenance=prov)
        write(rec, target)
        meta = rec.metadata()
    return RunEntry.from_metadata(target, meta)


def _check_same_source(target: Path, src: Path, rid: str) -> None:
    """Refuse to overwrite a run that was made from a different raw file."""
    from .io.parquet import read_metadata

    if not target.exists():
        return
    try:
        meta = read_metadata(target) or {}
    except FormatError:
        return  # not a readable run: nothing of value to keep
    old = meta.get("provenance", {}).get("source", "")
    if old and Path(old).resolve() != src.resolve():
        raise FormatError(f"{src}: the store already holds run {rid!r} made from another "
                          f"file ({old}); give this one another id (or another store), or "
                          "re-ingest with --replace")


def _stream_csv(src: Path, target: Path, rid: str, step: dict, *, fs, kind, tags, channels,
                allow_nan) -> dict:
    from .io import csv as csv_io

    scan = csv_io.scan(src, fs=fs, allow_nan=allow_nan)
    chans = apply_channel_meta(scan.channels, channels or {}, str(src))
    schema = pa.schema([pa.field(c.name, pa.float64()) for c in chans])
    with atomic_path(target) as tmp:
        with pq.ParquetWriter(tmp, schema, compression="snappy") as writer, \
                ThreadPoolExecutor(max_workers=1) as pool:
            # Row groups are encoded on a second thread (pyarrow releases the GIL)
            # while the next blocks are parsed and checked; at most one row group
            # waits, so memory stays bounded.
            group_rows = max(65_536, ROW_GROUP_BYTES // (8 * len(chans)))
            in_flight = None
            pending: list[pa.RecordBatch] = []
            rows = 0
            for batch in scan:
                pending.append(pa.RecordBatch.from_arrays(batch.columns, schema=schema))
                rows += batch.num_rows
                if rows >= group_rows:  # CSV blocks are small; row groups should not be
                    if in_flight is not None:
                        in_flight.result()
                    in_flight = pool.submit(writer.write_table,
                                            pa.Table.from_batches(pending, schema=schema))
                    pending, rows = [], 0
            if in_flight is not None:
                in_flight.result()
            if pending:
                writer.write_table(pa.Table.from_batches(pending, schema=schema))
            meta = record_metadata(
                id=rid, fs=scan.fs, t0=scan.t0, n_samples=scan.n_samples,
                kind=kind or "other", tags=tags or {}, channels=chans,
                provenance=Provenance(str(src), scan.sha256, csv_io.FORMAT,
                                      (step,) + _nan_step([c.name for c in chans],
                                                          scan.nan_counts)),
            )
            writer.add_key_value_metadata(
                {"sysid": json.dumps(meta, default=json_default)}
            )
    return meta


def ingest_files(paths: Iterable[str | os.PathLike], store_dir: str | os.PathLike, *,
                 progress: Callable[[Iterable], Iterable] | None = None,
                 **options: Any) -> list[RunEntry]:
    """Ingest several files with the same options, then refresh the store's catalog."""
    paths = list(paths)
    ids = [check_run_id(Path(p).stem, str(p)) for p in paths]
    dup = {i for i in ids if ids.count(i) > 1}
    if dup:
        raise FormatError(
            f"two inputs would be stored under the same run id {sorted(dup)[0]!r}; "
            "rename one or ingest them into different folders"
        )
    it = progress(paths) if progress else paths
    entries: list[RunEntry] = []
    try:
        for p in it:
            try:
                entries.append(ingest_file(p, store_dir, **options))
            except (FormatError, ValueError, OSError) as exc:
                if entries and exc.args and isinstance(exc.args[0], str):
                    # say what did happen: the files before this one are in the store
                    exc.args = (f"{exc.args[0]} ({len(entries)} file"
                                f"{'s' if len(entries) > 1 else ''} before it were ingested "
                                f"and stay in {store_dir})",) + exc.args[1:]
                raise
    finally:
        # runs written before a bad file stay (each is complete); the catalog must list them
        if entries:
            write_catalog(store_dir)
    return entries


# --------------------------------------------------------------------------
# catalog
# --------------------------------------------------------------------------
def catalog(store_dir: str | os.PathLike):
    """DataFrame with one row per run in ``store_dir`` (read from the files' footers).

    Columns: id, kind, fs, n_samples, duration_s, channels, units, tags (JSON),
    sha256, source, path, ``stale`` (why the run no longer matches its raw
    file, or empty), and one ``tag.<name>`` column per tag.
    """
    import pandas as pd

    from .io.parquet import read_metadata

    rows = []
    for p in sorted(Path(store_dir).glob("*.parquet")):
        if p.name == CATALOG:
            continue
        meta = read_metadata(p)
        if not meta:
            continue
        e = RunEntry.from_metadata(p, meta)
        row = {
            "id": e.id, "kind": e.kind, "fs": e.fs, "n_samples": e.n_samples,
            "duration_s": e.duration_s,
            "channels": [c["name"] for c in e.channels],
            "units": [c.get("unit", "") for c in e.channels],
            "tags": json.dumps(e.tags, sort_keys=True, default=json_default),
            "sha256": e.sha256, "source": e.source, "path": str(p),
            "stale": _staleness(p, meta),
        }
        for k, v in e.tags.items():
            row[f"tag.{k}"] = v if isinstance(v, (int, float, str, bool)) else json.dumps(v)
        rows.append(row)
    cols = ["id", "kind", "fs", "n_samples", "duration_s", "channels", "units", "tags",
            "sha256", "source", "path", "stale"]
    return pd.DataFrame(rows, columns=cols + sorted({k for r in rows for k in r} - set(cols)))


def _staleness(run_file: Path, meta: dict) -> str:
    """Why a run no longer matches its raw file ("" when it does, or cannot be told).

    Cheap unless the raw file is newer than the run: size first, then the hash.
    """
    from .files import file_sha256

    prov = meta.get("provenance", {})
    hist = prov.get("history") or [{}]
    step = hist[0] if isinstance(hist[0], dict) else {}
    if step.get("step") != "ingest" or not prov.get("source"):
        return ""
    src = Path(prov["source"])
    if step.get("format") == "parquet":
        return ""
    try:
        st = src.stat()
    except OSError:
        return f"raw file {src} is gone"
    if step.get("size") is not None and st.st_size != step["size"]:
        return f"raw file {src} changed (size {st.st_size}, was {step['size']})"
    if st.st_mtime > run_file.stat().st_mtime and file_sha256(src) != prov.get("sha256"):
        return f"raw file {src} changed (sha256 differs)"
    return ""


def stale_runs(store_dir: str | os.PathLike) -> list[tuple[str, str]]:
    """``(id, reason)`` of each run whose raw file is gone or changed since its ingest."""
    df = catalog(store_dir)
    return [(r.id, r.stale) for r in df.itertuples() if r.stale]


def write_catalog(store_dir: str | os.PathLike) -> Path:
    """Rebuild ``store_dir/catalog.parquet`` from the run files (atomically).

    Its ``path`` column is relative to the store folder (the run file's name),
    so the table stays right when the campaign folder moves or is opened from
    another working directory.
    """
    df = catalog(store_dir)
    df["path"] = df["path"].map(lambda s: Path(s).name)
    for c in [c for c in df.columns if c.startswith("tag.")]:
        if df[c].map(type).nunique() > 1:  # mixed types: keep them readable as text
            df[c] = df[c].map(lambda v: None if v is None or v != v else str(v))
    target = Path(store_dir) / CATALOG
    with atomic_path(target) as tmp:
        pq.write_table(pa.Table.from_pandas(df, preserve_index=False), tmp)
    return target


def prune(store_dir: str | os.PathLike, keep: Iterable[str]) -> list[str]:
    """Remove run files whose id is not in ``keep`` (runs a manifest no longer lists).

    Returns the removed ids. Only files that are sysid runs (a ``sysid``
    footer) are removed; anything else in the folder is left alone.
    """
    from .io.parquet import read_metadata

    keep = set(keep)
    removed = []
    folder = Path(store_dir)
    if not folder.is_dir():
        return removed
    for p in sorted(folder.glob("*.parquet")):
        if p.name == CATALOG or p.stem in keep:
            continue
        try:
            meta = read_metadata(p)
        except FormatError:
            continue
        if meta:
            p.unlink()
            removed.append(p.stem)
    return removed


def describe(store_dir: str | os.PathLike) -> dict:
    """What ``sysid info`` says of a store: its runs, the stale ones, leftover temporaries.

    Temporaries are the hidden ``.NAME.*.tmp`` files a killed writer left
    (see :func:`sysid.files.stale_temporaries`); the next write of the same
    target removes them.
    """
    from .files import stale_temporaries

    folder = Path(store_dir)
    df = catalog(folder)
    targets = {p.name[1:].split(".")[0] + ".parquet" for p in folder.glob(".*.parquet.*.tmp")}
    temps = [str(p) for t in sorted(targets) for p in stale_temporaries(folder / t)]
    return {
        "format": "sysid store", "store": str(folder), "n_runs": int(len(df)),
        "runs": [{"id": r.id, "kind": r.kind, "fs": r.fs, "n_samples": int(r.n_samples),
                  "duration_s": r.duration_s, "channels": list(r.channels),
                  "stale": r.stale or None} for r in df.itertuples()],
        "stale": [{"id": r.id, "reason": r.stale} for r in df.itertuples() if r.stale],
        "temporaries": [{"path": t, "bytes": Path(t).stat().st_size} for t in temps
                        if Path(t).exists()],
    }
