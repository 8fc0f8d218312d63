"""Files of estimated results: FRF tables (Parquet, CSV, UFF 58), PSD tables (Parquet, CSV)
and the tables of result objects.

Core objects and estimators hand their data here; they never open files.
Every writer is atomic (:func:`sysid.files.atomic_path`), so a failure never
leaves a partial file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..core import FRF, METADATA_VERSION, Provenance, Spectrum, check_option, json_default
from ..errors import FormatError
from ..files import atomic_path

__all__ = ["FRF_KEY", "SPECTRUM_KEY", "RESULT_KEY", "write_frf", "write_frf_parquet",
           "read_frf", "read_frf_parquet", "read_frf_csv", "write_spectrum", "read_spectrum",
           "read_spectrum_parquet", "read_spectrum_csv", "result_table", "write_table",
           "FRF_EXTENSIONS", "SPECTRUM_EXTENSIONS", "TABLE_EXTENSIONS"]

#: Parquet schema-metadata key of an FRF table.
FRF_KEY = b"sysid.frf"
#: Parquet schema-metadata key of a PSD table.
SPECTRUM_KEY = b"sysid.spectrum"

#: Parquet schema-metadata key of a result table (its summary JSON).
RESULT_KEY = b"sysid.result"

FRF_EXTENSIONS = (".parquet", ".csv", ".uff", ".unv")
SPECTRUM_EXTENSIONS = (".parquet", ".csv")
TABLE_EXTENSIONS = (".parquet", ".csv")


def write_frf(frf: FRF, path: str | os.PathLike) -> None:
    """Write an FRF table atomically: ``.parquet``, ``.csv`` or ``.uff``/``.unv`` by extension."""
    ext = Path(path).suffix.lower()
    check_option("FRF file extension", ext, FRF_EXTENSIONS)
    if ext == ".parquet":
        write_frf_parquet(frf, path)
    elif ext == ".csv":
        df = frf.to_pandas()
        with atomic_path(path) as tmp:
            df.to_csv(tmp, index=False)
    else:
        from .uff import write_frf as write_uff

        write_uff(frf, path)


def write_frf_parquet(frf: FRF, path: str | os.PathLike) -> None:
    """The long table of :meth:`FRF.to_pandas` as Parquet; metadata as JSON in the schema."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = {
        "version": METADATA_VERSION, "estimator": frf.estimator,
        "inputs": frf.inputs, "outputs": frf.outputs,
        "input_units": frf.input_units, "output_units": frf.output_units,
        "params": frf.params, "provenance": frf.provenance.to_dict(),
    }
    if frf.multiple_coherence is not None:
        meta["multiple_coherence"] = frf.multiple_coherence
    # the same long table as to_pandas(), built without importing pandas
    n_o, n_i, n_f = frf.data.shape
    h = frf.data.reshape(-1)
    cols = {
        "output": pa.array(np.repeat(frf.outputs, n_i * n_f).tolist()),
        "input": pa.array(np.tile(np.repeat(frf.inputs, n_f), n_o).tolist()),
        "freq_hz": np.tile(frf.freq, n_o * n_i),
        "re": h.real.copy(), "im": h.imag.copy(), "mag": np.abs(h),
        "phase_deg": np.degrees(np.angle(h)),
    }
    if frf.coherence is not None:
        cols["coherence"] = frf.coherence.reshape(-1)
    if frf.mag_bias is not None:
        cols["mag_bias"] = frf.mag_bias.reshape(-1)
    table = pa.table(cols).replace_schema_metadata(
        {FRF_KEY: json.dumps(meta, default=json_default).encode()})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def read_frf(path: str | os.PathLike) -> FRF:
    """Read an FRF file: ``.parquet`` or ``.csv`` (as :func:`write_frf` writes them) or
    UFF 58 (``.uff``/``.unv``, measured FRFs)."""
    ext = Path(path).suffix.lower()
    check_option("FRF file extension", ext, FRF_EXTENSIONS)
    if ext == ".parquet":
        return read_frf_parquet(path)
    if ext == ".csv":
        return read_frf_csv(path)
    from .uff import read_frf as read_uff

    return read_uff(path)


def _sysid_parquet(path: str | os.PathLike, key: bytes, what: str):
    """``(DataFrame, metadata)`` of a Parquet table sysid wrote with its ``key`` metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as e:
        raise FormatError(f"{path}: not a readable Parquet file ({e})") from e
    raw = (table.schema.metadata or {}).get(key)
    if raw is None:
        raise FormatError(f"{path}: no sysid {what} metadata (not written by sysid.io.write)")
    return table.to_pandas(), json.loads(raw)


def read_frf_parquet(path: str | os.PathLike) -> FRF:
    """Read a file written by :func:`write_frf_parquet`."""
    df, meta = _sysid_parquet(path, FRF_KEY, "FRF")
    return _frf_from_table(df, meta, path)


def read_frf_csv(path: str | os.PathLike) -> FRF:
    """Read an FRF table written as CSV by :func:`write_frf` (no units, estimator unknown)."""
    import pandas as pd

    try:
        df = pd.read_csv(path)
    except (OSError, ValueError) as e:
        raise FormatError(f"{path}: not a readable CSV table ({e})") from e
    missing = [c for c in ("output", "input", "freq_hz", "re", "im") if c not in df]
    if missing:
        raise FormatError(f"{path}: not an FRF table (no column {', '.join(missing)})")
    df["output"], df["input"] = df["output"].astype(str), df["input"].astype(str)
    meta = {"inputs": list(dict.fromkeys(df["input"])),
            "outputs": list(dict.fromkeys(df["output"]))}
    return _frf_from_table(df, meta, path)


def _frf_from_table(df, meta: dict, path) -> FRF:
    """The FRF of a long table (one row per output, input, line) and its metadata."""
    ins, outs = meta["inputs"], meta["outputs"]
    first = df[(df["output"] == outs[0]) & (df["input"] == ins[0])]
    freq = first["freq_hz"].to_numpy()
    data = np.empty((len(outs), len(ins), freq.size), dtype=complex)
    coh = np.empty(data.shape) if "coherence" in df else None
    bias = np.empty(data.shape) if "mag_bias" in df else None
    for o, out in enumerate(outs):
        for i, inp in enumerate(ins):
            part = df[(df["output"] == out) & (df["input"] == inp)]
            if len(part) != freq.size:
                raise FormatError(
                    f"{path}: pair {inp!r} -> {out!r} has {len(part)} rows; expected {freq.size}"
                )
            data[o, i] = part["re"].to_numpy() + 1j * part["im"].to_numpy()
            if coh is not None:
                coh[o, i] = part["coherence"].to_numpy()
            if bias is not None:
                bias[o, i] = part["mag_bias"].to_numpy(dtype=float, na_value=np.nan)
    prov = meta.get("provenance") or {}
    mcoh = meta.get("multiple_coherence")
    return FRF(
        freq=freq, data=data, inputs=list(ins), outputs=list(outs), coherence=coh,
        estimator=meta.get("estimator", "measured"),
        input_units=meta.get("input_units") or [], output_units=meta.get("output_units") or [],
        params=meta.get("params") or {},
        provenance=Provenance(prov.get("source", ""), prov.get("sha256", ""),
                              prov.get("reader", ""),
                              tuple(prov.get("history", ()))),
        multiple_coherence=None if mcoh is None else np.asarray(mcoh, dtype=float),
        mag_bias=bias,
    )


def write_spectrum(spectrum: Spectrum, path: str | os.PathLike) -> None:
    """Write a PSD table atomically: ``.parquet`` or ``.csv`` by extension.

    One row per line (``freq_hz``), one column per channel; the Parquet file
    carries units, parameters and provenance as JSON in its schema.
    """
    ext = Path(path).suffix.lower()
    check_option("spectrum file extension", ext, SPECTRUM_EXTENSIONS)
    df = spectrum.to_pandas().reset_index()
    with atomic_path(path) as tmp:
        if ext == ".csv":
            df.to_csv(tmp, index=False)
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(df, preserve_index=False)
            meta = {"units": dict(zip(spectrum.channels, spectrum.units)),
                    "params": spectrum.params, "provenance": spectrum.provenance.to_dict()}
            table = table.replace_schema_metadata(
                {SPECTRUM_KEY: json.dumps(meta, default=json_default).encode()})
            pq.write_table(table, tmp)


def read_spectrum(path: str | os.PathLike) -> Spectrum:
    """Read a spectrum file: a PSD table (``.parquet``/``.csv``, as :func:`write_spectrum`
    writes them) or a LabVIEW spectrum (``.lvm`` with a frequency axis)."""
    ext = Path(path).suffix.lower()
    check_option("spectrum file extension", ext, SPECTRUM_EXTENSIONS + (".lvm",))
    if ext == ".parquet":
        return read_spectrum_parquet(path)
    if ext == ".csv":
        return read_spectrum_csv(path)
    from .lvm import read_spectrum as read_lvm

    return read_lvm(path)


def read_spectrum_parquet(path: str | os.PathLike) -> Spectrum:
    """Read a PSD table written by :func:`write_spectrum` as Parquet."""
    df, meta = _sysid_parquet(path, SPECTRUM_KEY, "spectrum")
    spec = _spectrum_from_table(df, path)
    prov = meta.get("provenance") or {}
    units = meta.get("units") or {}
    spec.units = [str(units.get(c, "")) for c in spec.channels]
    spec.params = meta.get("params") or {}
    spec.provenance = Provenance(prov.get("source", ""), prov.get("sha256", ""),
                                 prov.get("reader", ""), tuple(prov.get("history", ())))
    return spec


def read_spectrum_csv(path: str | os.PathLike) -> Spectrum:
    """Read a PSD table written as CSV by :func:`write_spectrum` (no units, no parameters)."""
    import pandas as pd

    try:
        df = pd.read_csv(path)
    except (OSError, ValueError) as e:
        raise FormatError(f"{path}: not a readable CSV table ({e})") from e
    return _spectrum_from_table(df, path)


def _spectrum_from_table(df, path) -> Spectrum:
    if "freq_hz" not in df or df.shape[1] < 2:
        raise FormatError(f"{path}: not a PSD table (a freq_hz column and one per channel)")
    chans = [str(c) for c in df.columns if c != "freq_hz"]
    return Spectrum(freq=df["freq_hz"].to_numpy(dtype=float),
                    psd=df[[c for c in df.columns if c != "freq_hz"]].to_numpy(dtype=float).T,
                    channels=chans)


def result_table(result: Any):
    """A result's natural table (``to_pandas()``) in a shape Parquet and CSV hold.

    Complex columns become ``NAME.re`` / ``NAME.im``, objects become text, an
    index becomes columns.
    """
    import pandas as pd

    df = result.to_pandas()
    if isinstance(df, pd.Series):
        df = df.to_frame()
    df = df.copy()
    df.attrs = {}
    if df.index.name is not None or not isinstance(df.index, pd.RangeIndex):
        df = df.reset_index()
    for c in list(df.columns):
        col = df[c].to_numpy()
        if np.iscomplexobj(col):
            pos = df.columns.get_loc(c)
            df.insert(pos + 1, f"{c}.im", np.imag(col))
            df[c] = np.real(col)
            df = df.rename(columns={c: f"{c}.re"})
        elif df[c].dtype == object:
            df[c] = df[c].map(lambda v: v if v is None or isinstance(v, str) else str(v))
    df.columns = [str(c) for c in df.columns]
    return df


def write_table(result: Any, path: str | os.PathLike) -> None:
    """Write a result's table atomically: ``.parquet`` (with the summary JSON) or ``.csv``."""
    ext = Path(path).suffix.lower()
    check_option("table file extension", ext, TABLE_EXTENSIONS)
    df = result_table(result)
    with atomic_path(path) as tmp:
        if ext == ".csv":
            df.to_csv(tmp, index=False)
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(df, preserve_index=False)
            meta = json.dumps(result.summary(), default=json_default)
            table = table.replace_schema_metadata({RESULT_KEY: meta.encode()})
            pq.write_table(table, tmp)
