"""Every file format: readers for the log formats labs really have (one module per format),
and the readers and writers of results, spectra, FRFs and model files.

Every format module exposes the same small interface (ObsPy's plugin idea):

``FORMAT``
    short name (``"csv"``, ``"mat"``, ``"uff"``, ``"tdms"``, ``"parquet"``)
``EXTENSIONS``
    lower-case file name endings it claims, e.g. ``(".csv", ".tsv", ".txt")``
``is_format(path) -> bool``
    cheap content probe (magic bytes, header); never raises
``read(path, *, fs=None, allow_nan=False) -> Record``
    the whole file as a :class:`~sysid.core.Record`, with provenance set
    (source, sha256, reader). ``fs`` is used where the file has no time
    base, and checked against it where it has one.

:func:`read` finds the reader by extension first, then by probing content,
and applies the run-level metadata (id, kind, tags, channel units/roles).

Core objects, estimators and fitters open no files; everything they produce
is written here, through one format table (:data:`WRITERS`):

:func:`write` ``(obj, path)``
    by the object's type, then the path's extension: an
    :class:`~sysid.core.FRF` to ``.parquet``/``.csv``/``.uff``/``.unv``, a
    :class:`~sysid.core.Spectrum` to ``.parquet``/``.csv``, a grey-box
    :class:`~sysid.models.StateSpaceModel` to ``.toml``, a
    :class:`~sysid.models.TFModel` (or a ``TFEstimate``) to ``.toml``/``.json``,
    any other result (``summary()`` and ``to_pandas()``) as its table to
    ``.parquet``/``.csv`` (:func:`sysid.io.results.write_table`).
:func:`read_frf`, :func:`read_spectrum`
    the FRF and spectrum files back as core objects (also UFF 58 FRFs and
    LabVIEW spectra).
:func:`read_model`, :func:`write_model`
    model files (:mod:`sysid.io.model`): a grey-box ``StateSpaceModel`` or a
    ``TFModel``, told apart by the file's ``kind``; :func:`read_ss_model`,
    :func:`read_tf_model` (and their ``write_``) when the kind is known.

Every writer is atomic: a failure never leaves a partial file.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from types import ModuleType
from typing import Any, Mapping

import numpy as np

from ..core import FRF, Record, Spectrum
from ..errors import FormatError, ParameterError, UnknownFormatError
from ..files import file_sha256
from ..models import StateSpaceModel, TFModel
from . import model, results
from .errors import FrfFileError, SpectrumFileError
from .model import read_ss_model, read_tf_model, write_ss_model, write_tf_model

__all__ = ["read", "describe", "detect_format", "reader", "file_sha256", "FORMATS",
           "FrfFileError", "SpectrumFileError", "write", "WRITERS", "read_frf",
           "read_spectrum", "read_model", "write_model", "read_ss_model", "write_ss_model",
           "read_tf_model", "write_tf_model"]

#: Format name -> module, in probing order.
FORMATS = ("parquet", "mat", "tdms", "uff", "lvm", "wav", "npy", "csv")


#: The format table of :func:`write`: ``(type, writer)`` pairs, the first whose type
#: the object has writes it; each writer checks the extension and says which it takes.
WRITERS = (
    (FRF, results.write_frf),
    (Spectrum, results.write_spectrum),
    (StateSpaceModel, model.write_model),
    (TFModel, model.write_tf_model),
)


def write(obj: Any, path: str | os.PathLike) -> Path:
    """Write a core object, a model or a result to ``path``, atomically; return the path.

    The object's type picks the writer (:data:`WRITERS`), the path's extension
    the format; an object of none of those types is written as a model file
    (``.toml``/``.json``: an estimate with ``num``/``den``) or as its result
    table (``.parquet``/``.csv``: anything with ``to_pandas()``).

    Examples
    --------
    >>> sysid.io.write(sysid.estimate.frf(rec, input="u", output="y"), "h.parquet")  # doctest: +SKIP
    >>> sysid.io.read_frf("h.parquet").estimator                                      # doctest: +SKIP
    'H1'
    """
    for cls, writer in WRITERS:
        if isinstance(obj, cls):
            writer(obj, path)
            return Path(path)
    ext = Path(path).suffix.lower()
    if ext in model.MODEL_EXTENSIONS:
        return model.write_tf_model(obj, path)
    if hasattr(obj, "to_pandas"):
        results.write_table(obj, path)
        return Path(path)
    raise ParameterError(
        f"{path}: cannot write {type(obj).__name__!r} (expected an FRF, a Spectrum, a model, "
        f"or a result with to_pandas() for a {'/'.join(results.TABLE_EXTENSIONS)} table)")


def read_frf(path: str | os.PathLike) -> FRF:
    """An FRF file (``.parquet``/``.csv`` written by :func:`write`, UFF 58) as an FRF."""
    return results.read_frf(path)


def read_spectrum(path: str | os.PathLike) -> Spectrum:
    """A spectrum file (``.parquet``/``.csv`` written by :func:`write`, LVM) as a Spectrum."""
    return results.read_spectrum(path)


def read_model(path: str | os.PathLike) -> StateSpaceModel | TFModel:
    """A model file; see :func:`sysid.io.model.read_model`."""
    return model.read_model(path)


def write_model(obj: Any, path: str | os.PathLike) -> Path:
    """Write a model file; see :func:`sysid.io.model.write_model`."""
    return model.write_model(obj, path)


def reader(fmt: str) -> ModuleType:
    """The reader module of format ``fmt``."""
    if fmt not in FORMATS:
        raise UnknownFormatError(
            f"unknown format {fmt!r}: expected one of {', '.join(FORMATS)}"
        )
    return importlib.import_module(f"{__name__}.{fmt}")


def _looks_like(p: Path) -> str:
    """What the first bytes of a file look like, for a message."""
    try:
        with open(p, "rb") as f:
            head = f.read(4096)
    except OSError as e:
        return f"unreadable ({e.strerror})"
    if reader("csv").is_format(p):
        first = next((ln.strip() for ln in head.decode("latin-1").splitlines() if ln.strip()), "")
        return f"it is text, starting {first[:40]!r}"
    return f"it starts with the bytes {head[:8]!r}"


def detect_format(path: str | os.PathLike) -> str:
    """Name of the format of ``path``: by extension, confirmed by content.

    A file whose extension claims a format but whose content does not match
    it (binary garbage named ``.csv``, text named ``.mat``) is refused rather than
    guessed; the message says what the content looks like. Only content with
    another format's signature (a MAT file named ``.tdms``) is read by that format.
    """
    p = Path(path)
    if not p.exists():
        raise FormatError(f"{path}: no such file")
    if p.is_dir():
        raise FormatError(f"{path}: is a directory, not a log file")
    if p.stat().st_size == 0:
        raise FormatError(f"{path}: file is empty")
    ext = "".join(p.suffixes[-1:]).lower()
    by_ext = [f for f in FORMATS if ext in reader(f).EXTENSIONS]
    for fmt in by_ext:
        if reader(fmt).is_format(p):
            return fmt
    # a misnamed file whose content carries another format's signature is read by that
    # format; but the CSV probe accepts any text, so text named .mat/.uff/.tdms is refused
    fallbacks = [f for f in FORMATS if f not in by_ext and not (f == "csv" and by_ext)]
    for fmt in fallbacks:
        if reader(fmt).is_format(p):
            return fmt
    if by_ext:
        raise FormatError(
            f"{path}: not a valid {by_ext[0].upper()} file (content does not match its "
            f"extension: {_looks_like(p)})"
        )
    raise UnknownFormatError(
        f"{path}: unknown format (extension {ext or 'none'!r}; expected one of "
        f"{', '.join(FORMATS)})"
    )


def read(
    path: str | os.PathLike,
    *,
    format: str | None = None,
    fs: float | None = None,
    kind: str | None = None,
    tags: Mapping[str, Any] | None = None,
    channels: Mapping[str, Mapping[str, Any]] | None = None,
    id: str | None = None,
    allow_nan: bool = False,
    **reader_options: Any,
) -> Record:
    """Read a raw log or a stored run into a :class:`~sysid.core.Record`.

    Parameters
    ----------
    path : path-like
    format : str, optional
        Skip detection and use this reader (one of :data:`FORMATS`).
    fs : float, optional
        Sample rate for files without a time base; checked against the
        file's own time base where there is one.
    kind : str, optional
        Test kind (sweep, step, impact, ...); overrides the stored one.
    tags : mapping, optional
        Test conditions, merged over the stored ones.
    channels : mapping, optional
        ``{name: {"unit": ..., "role": ..., "rename": ...}}``.
    id : str, optional
        Run id; defaults to the stored id or the file stem.
    allow_nan : bool
        Accept NaN samples (they are refused by default).
    **reader_options
        Options of the format's reader: ``variables=`` (MAT: variables or
        struct paths to read, e.g. ``"Fe.Out"``), ``segment=`` (LVM: one
        segment, 1-based), ``name=`` (WAV: channels ``NAME_1..NAME_n``).

    Examples
    --------
    >>> rec = sysid.read("../shared/data/f16-gvt/F16Data_SineSw_Level1.mat")  # doctest: +SKIP
    >>> rec.fs, rec.names[:2]                                                 # doctest: +SKIP
    (400.0, ['Force', 'Voltage'])
    """
    fmt = format or detect_format(path)
    rec = _read_with(fmt, path, fs=fs, allow_nan=allow_nan, **reader_options)
    return apply_run_metadata(rec, path=path, kind=kind, tags=tags, channels=channels, id=id)


def _read_with(fmt: str, path, **options: Any) -> Record:
    """``reader(fmt).read(path, **options)``; an option that reader lacks is a ParameterError."""
    import inspect

    from ..errors import ParameterError

    mod = reader(fmt)
    known = inspect.signature(mod.read).parameters
    extra = sorted(k for k in options if k not in known)
    if extra:
        allowed = [k for k in known if k not in ("path", "fs", "allow_nan")]
        raise ParameterError(
            f"{path}: the {fmt} reader has no option {', '.join(extra)} (its options: "
            f"{', '.join(allowed) or 'none'})"
        )
    return mod.read(path, **options)


def apply_run_metadata(
    rec: Record,
    *,
    path: str | os.PathLike,
    kind: str | None = None,
    tags: Mapping[str, Any] | None = None,
    channels: Mapping[str, Mapping[str, Any]] | None = None,
    id: str | None = None,
) -> Record:
    """Apply manifest/CLI metadata (kind, tags, channel units and roles) to a Record."""
    if channels:
        rec = rec.update_channels(channels)
    merged = {**rec.tags, **(tags or {})}
    return rec.replace(
        kind=kind or rec.kind,
        tags=merged,
        id=id or rec.id or Path(path).stem,
    )


def describe(path: str | os.PathLike, *, fs: float | None = None,
             allow_nan: bool = False, **reader_options: Any) -> dict:
    """What a log file holds, as the JSON-ready dict ``sysid info --json`` prints.

    Keys: ``format``, ``content`` (``"record"`` for time signals, ``"frf"``
    for a UFF file of measured FRFs or an FRF table written by
    :func:`write`), ``fs``, ``n_samples``, ``duration_s``,
    ``t0``, ``kind``, ``tags``, ``channels`` (``{name, unit, role}``),
    ``nan_samples`` (``{channel: count}`` of NaN samples let through by
    ``allow_nan``), ``sha256``, ``source``. An FRF file has no time base: ``fs``,
    ``n_samples``, ``duration_s`` and ``t0`` are None, its channels are the
    FRF inputs (role ``input``) then outputs (role ``output``), and ``frf``
    gives ``inputs``, ``outputs``, ``n_lines``, ``fmin_hz``, ``fmax_hz``,
    ``df_hz``, ``coherence`` (whether the file carries it) and ``estimator``
    (``"measured"`` for UFF, else ``"H1"``, ``"H2"``, ``"Hv"``).
    """
    fmt = detect_format(path)
    if fmt == "csv" and not reader_options:  # one streaming pass, memory bounded however large the log
        from . import csv

        s = csv.scan(path, fs=fs, allow_nan=allow_nan)
        for _ in s:
            pass
        return {
            "format": fmt, "content": "record", "fs": s.fs, "n_samples": s.n_samples,
            "duration_s": s.n_samples / s.fs, "t0": s.t0, "kind": "other", "tags": {},
            "channels": [c.to_dict() for c in s.channels],
            "nan_samples": {c.name: n for c, n in zip(s.channels, s.nan_counts) if n},
            "sha256": s.sha256, "source": str(path),
        }
    try:
        rec = read(path, format=fmt, fs=fs, allow_nan=allow_nan, **reader_options)
    except SpectrumFileError:
        return _describe_spectrum(path, fmt)
    except FrfFileError:
        if fmt == "parquet":
            h = results.read_frf_parquet(path)
        else:
            from .uff import read_frf

            h = read_frf(path)
        df = float(h.freq[1] - h.freq[0]) if h.freq.size > 1 else None
        return {
            "format": fmt, "content": "frf", "fs": None, "n_samples": None,
            "duration_s": None, "t0": None, "kind": "other", "tags": {},
            "channels": [{"name": n, "unit": u, "role": "input"}
                         for n, u in zip(h.inputs, h.input_units)]
                        + [{"name": n, "unit": u, "role": "output"}
                           for n, u in zip(h.outputs, h.output_units)],
            "frf": {"inputs": list(h.inputs), "outputs": list(h.outputs),
                    "n_lines": int(h.freq.size),
                    "fmin_hz": float(h.freq[0]) if h.freq.size else None,
                    "fmax_hz": float(h.freq[-1]) if h.freq.size else None,
                    "df_hz": df, "coherence": h.coherence is not None,
                    "estimator": h.estimator},
            "sha256": file_sha256(path), "source": str(path),
        }
    return {
        "format": fmt, "content": "record", "fs": rec.fs, "n_samples": rec.n_samples,
        "duration_s": rec.duration, "t0": rec.t0, "kind": rec.kind, "tags": rec.tags,
        "channels": [c.to_dict() for c in rec.channels],
        "nan_samples": {c.name: int(n) for c, n in
                        zip(rec.channels, (~np.isfinite(rec.data)).sum(axis=0)) if n},
        "sha256": rec.provenance.sha256, "source": str(path),
    }


def _describe_spectrum(path: str | os.PathLike, fmt: str) -> dict:
    """:func:`describe` of a spectrum file (LVM with a frequency axis)."""
    from .lvm import read_spectrum

    spec = read_spectrum(path)
    f = spec.freq
    return {
        "format": fmt, "content": "spectrum", "fs": None, "n_samples": None,
        "duration_s": None, "t0": None, "kind": "other", "tags": {},
        "channels": [{"name": n, "unit": u, "role": "output"}
                     for n, u in zip(spec.channels, spec.units)],
        "spectrum": {"n_lines": int(f.size), "fmin_hz": float(f[0]), "fmax_hz": float(f[-1]),
                     "df_hz": float(spec.params["df_hz"]), "scale": spec.params["scale"],
                     "peaks": {c: float(f[int(np.argmax(spec.psd[k]))])
                               for k, c in enumerate(spec.channels)}},
        "sha256": spec.provenance.sha256, "source": str(path),
    }
