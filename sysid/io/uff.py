"""Universal File Format dataset 58 (ASCII ``58`` and binary ``58b``), via pyuff.

Dataset 58 ("function at nodal DOF") carries one function per record:
time responses (function type 1) become the channels of a
:class:`~sysid.core.Record` (:func:`read`); frequency response functions
(type 4), with their coherence (type 6) where present, become a measured
:class:`~sysid.core.FRF` (:func:`read_frf`).

Things the format makes easy to get wrong, handled here:

- the abscissa start and increment are printed as ``E13.5`` (six
  significant digits) even in binary files, so ``1/abscissa_inc`` is not the
  sample rate: :func:`~sysid.io.timebase.rate_from_increment` recovers the simplest rate
  consistent with the printed digits (3.33333e-01 s -> 3 Hz), and
  :func:`write` refuses rates the header cannot carry;
- pyuff pairs ``    -1`` delimiters and silently drops an unpaired last
  block, and cuts short binary data without a word; a truncated file is
  detected here instead (odd delimiter count, fewer values than declared);
- entity names are 10 characters; records are named by ID line 1 and fall
  back to ``entity:node+dir`` only where names collide.
"""

from __future__ import annotations

import datetime as _dt
import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..core import FRF, Channel, Provenance, Record
from ..errors import ChannelError, DataError, FormatError, ParameterError
from ..files import file_sha256
from .errors import FrfFileError
from .timebase import check_finite, check_fs, fs_from_time, rate_from_increment

FORMAT = "uff"
EXTENSIONS = (".uff", ".unv", ".58", ".58b")

__all__ = ["FORMAT", "EXTENSIONS", "is_format", "read", "write", "read_frf", "write_frf",
           "FrfOnlyError"]

_DELIM = b"    -1"
_PROBE_BYTES = 4096
#: Relative precision of a number printed as E13.5 (six significant digits).
E13_RTOL = 5e-6
_FUNC_TIME, _FUNC_FRF, _FUNC_COHERENCE = 1, 4, 6
_ABSCISSA_TIME, _ABSCISSA_FREQ = 17, 18
_SPEC_FORCE = 13
_DIRECTIONS = {0: "", 1: "+X", -1: "-X", 2: "+Y", -2: "-Y", 3: "+Z", -3: "-Z",
               4: "+RX", -4: "-RX", 5: "+RY", -5: "-RY", 6: "+RZ", -6: "-RZ"}
_DATASET_LINE = re.compile(rb"^ {0,5}\d{1,6}b?(\s|$)")
#: Function types of dataset 58 (0 general .. 28 phase compensation); others mean damage.
_FUNC_TYPES = range(0, 29)
#: Function types over frequency (spectra, FRF, transmissibility, coherence, PSD, ESD, MIF ...).
_FUNC_OF_FREQUENCY = frozenset({2, 3, 4, 5, 6, 9, 10, 12, 18, 20, 21, 26})
#: Datasets that share files with 58 records (pyuff reads them), skipped without a probe.
_OTHER_DATASETS = frozenset({15, 18, 55, 82, 151, 164, 1858, 2400, 2411, 2412, 2414, 2420,
                             2429, 2467})


class FrfOnlyError(FrfFileError):
    """A UFF file that holds measured FRFs but no time records (not a Record)."""


def is_format(path: str | os.PathLike) -> bool:
    """True when ``path`` starts with a UFF block (``    -1`` then a dataset number)."""
    try:
        with open(path, "rb") as f:
            head = f.read(_PROBE_BYTES)
    except OSError:
        return False
    lines = [ln.rstrip(b"\r") for ln in head.split(b"\n")]
    while lines and not lines[0].strip():
        lines.pop(0)
    if len(lines) < 2 or lines[0].rstrip(b" ") != _DELIM:
        return False
    return bool(_DATASET_LINE.match(lines[1][:80]))


# -- loading -----------------------------------------------------------------


def _delimiters(data: bytes) -> list[int]:
    """Offsets of ``    -1`` block delimiters, by the same rule pyuff uses."""
    out, i, n = [], -1, len(data)
    while (i := data.find(_DELIM, i + 1)) != -1:
        end = i + 6
        if end == n or data[end] in (10, 13) or (i + 80 < n and data[end:i + 80] == b" " * 74):
            out.append(i)
    return out


def _text(v: Any) -> str:
    s = str(v or "").strip()
    return "" if s.upper() == "NONE" else s


def _label(k: int, d: dict) -> str:
    """``record 3 ('acc')`` for messages."""
    name = _text(d.get("id1"))
    return f"record {k} ({name!r})" if name else f"record {k}"


def _load_58(path: Path, source: str, skip_bad_records: bool = False) -> list[tuple[int, dict]]:
    """All dataset-58 records as ``(1-based record number, pyuff dict)``.

    A record that cannot be read is a FormatError naming it, or with
    ``skip_bad_records`` left out with a warning that lists it.
    """
    import pyuff

    if path.stat().st_size == 0:
        raise FormatError(f"{source}: file is empty")
    if not is_format(path):
        raise FormatError(
            f"{source}: not a UFF file (expected a '    -1' line, then a dataset number)"
        )
    raw = path.read_bytes()
    delims = _delimiters(raw)
    if len(delims) % 2:
        raise FormatError(
            f"{source}: truncated UFF file: the block starting at byte {delims[-1]} has no "
            "closing '    -1' line"
        )
    tail = raw[delims[-1] + 6:] if delims else raw
    if tail.strip(b" \r\n\x1a"):
        raise FormatError(f"{source}: unexpected data after the last UFF block "
                          f"(byte {delims[-1] + 6})")
    try:
        uff = pyuff.UFF(str(path))
        uff.get_set_types()
    except Exception as e:  # pyuff raises bare Exception on anything malformed
        raise FormatError(f"{source}: corrupt UFF file ({e})") from e
    records, types, skipped = [], [], []
    for k, start in enumerate(delims[::2], start=1):
        try:
            d = _block_58(uff, raw[start:delims[2 * k - 1]], k, start, source, types)
        except FormatError as e:
            if not skip_bad_records:
                raise
            skipped.append(str(e).removeprefix(f"{source}: "))
            continue
        if d is not None:
            records.append((k, d))
    if skipped:
        warnings.warn(f"{source}: skipped {len(skipped)} unreadable record(s) "
                      f"(skip_bad_records=True): {'; '.join(skipped)}", UserWarning, stacklevel=3)
    if not records:
        found = ", ".join(str(t) for t in sorted(set(types))) or "none"
        raise FormatError(f"{source}: no dataset 58 (function) records; datasets found: {found}")
    return records


def _block_58(uff, block: bytes, k: int, start: int, source: str, types: list) -> dict | None:
    """Block ``k`` (1-based, at byte ``start``) as a checked dataset 58, or None for another
    dataset; appends its dataset number to ``types``."""
    # pyuff reads an unparsable dataset number as type 0 and skips the block, so a
    # damaged record would vanish with its channel: read and check every block here
    where = f"{source}: record {k} at byte {start}"
    line = (block.split(b"\n", 2) + [b""])[1].rstrip(b"\r")
    if not _DATASET_LINE.match(line[:80]):
        raise FormatError(f"{where}: unreadable dataset number line "
                          f"{line[:20].decode('latin-1').rstrip()!r}")
    t = int(line.split()[0].rstrip(b"b"))
    types.append(t)
    if t != 58:
        if t not in _OTHER_DATASETS and _reads_as_58(block):
            raise FormatError(f"{where}: dataset number {t} on a block laid out as dataset 58 "
                              "(damaged dataset number line?)")
        return None
    try:
        d = uff.read_sets(k - 1)
    except Exception as e:
        raise FormatError(f"{source}: corrupt UFF file: record {k} at byte {start} does not "
                          f"parse as dataset 58 ({e})") from e
    _check_58(d, f"{source}: {_label(k, d)} at byte {start}")
    return d


def _reads_as_58(block: bytes) -> bool:
    """True when a block with another dataset number parses as a complete dataset 58."""
    from pyuff.datasets.dataset_58 import _extract58

    lines = block.splitlines(True)
    if len(lines) < 14:
        return False
    lines[1] = b"    58" + lines[1][6:]
    try:
        d = _extract58(b"".join(lines))
    except Exception:
        return False
    return d.get("data") is not None and len(d["data"]) == int(d.get("num_pts", -1)) > 0


def _check_58(d: dict, where: str) -> None:
    """Refuse a dataset 58 record whose header fields are out of range or whose values
    do not match the declared count."""
    checks = [("function type", "func_type", _FUNC_TYPES),
              ("ordinate data type", "ord_data_type", (2, 4, 5, 6)),
              ("abscissa spacing", "abscissa_spacing", (0, 1))]
    for what, key, allowed in checks:
        v = d.get(key)
        if v is None or int(v) not in allowed:
            raise FormatError(f"{where}: {what} {v} is not one of "
                              f"{min(allowed)}..{max(allowed)} (corrupt header)")
    ft, abscissa = int(d["func_type"]), int(d.get("abscissa_spec_data_type", 0))
    if (ft in _FUNC_OF_FREQUENCY and abscissa == _ABSCISSA_TIME) or \
            (ft == _FUNC_TIME and abscissa == _ABSCISSA_FREQ):
        # a damaged function type would otherwise make a time record vanish quietly
        axis = "time" if abscissa == _ABSCISSA_TIME else "frequency"
        raise FormatError(f"{where}: function type {ft} does not go with its {axis} abscissa "
                          "(corrupt header)")
    n_decl = int(d.get("num_pts", -1))
    n_got = len(d["data"]) if d.get("data") is not None else 0
    if n_got != n_decl:
        raise FormatError(
            f"{where}: declares {n_decl} values but holds {n_got} (truncated or corrupt data)"
        )
    if d.get("x") is None or len(d["x"]) != n_got:
        raise FormatError(f"{where}: abscissa values do not match the {n_got} ordinate values")


def _dof(d: dict, side: str) -> tuple[str, str]:
    """(entity name, ``node+dir`` label) of the response (``rsp``) or reference side."""
    node = int(d.get(f"{side}_node", 0))
    direction = int(d.get(f"{side}_dir", 0))
    return _text(d.get(f"{side}_ent_name")), f"{node}{_DIRECTIONS.get(direction, f'{direction:+d}')}"


def _unique_names(preferred: list[str], fallback: list[str], source: str,
                  what: list[str]) -> list[str]:
    """Preferred names, replaced by the fallback where preferred names collide."""
    names = list(preferred)
    for name in set(preferred):
        idx = [i for i, n in enumerate(preferred) if n == name]
        if len(idx) > 1:
            for i in idx:
                names[i] = fallback[i]
    seen: dict[str, int] = {}
    for i, n in enumerate(names):
        if n in seen:
            raise ChannelError(
                f"{source}: duplicate channel name {n!r} ({what[seen[n]]} and {what[i]} "
                "have the same ID line and DOF)"
            )
        seen[n] = i
    return names


def _abscissa(d: dict, k: int, source: str) -> tuple[int, float, float]:
    """(n, fs, t0) of one time record."""
    n = len(d["data"])
    if int(d.get("abscissa_spacing", 1)) == 1:
        inc = float(d.get("abscissa_inc", 0.0))
        if not np.isfinite(inc) or inc <= 0:
            raise DataError(
                f"{source}: {_label(k, d)}: abscissa increment "
                f"is {inc}; expected a positive sample interval"
            )
        return n, rate_from_increment(inc, E13_RTOL), float(d.get("abscissa_min", 0.0))
    fs, t0 = fs_from_time(np.asarray(d["x"], dtype=float),
                          f"{source}: record {k}", what="sample")
    return n, fs, t0


def _is_time_record(d: dict) -> bool:
    ft = int(d.get("func_type", -1))
    return ft == _FUNC_TIME or (ft == 0 and int(d.get("abscissa_spec_data_type", 0)) == _ABSCISSA_TIME)


def read(path: str | os.PathLike, *, fs: float | None = None,
         allow_nan: bool = False, skip_bad_records: bool = False) -> Record:
    """Read the time records (function type 1) of a UFF 58/58b file into a Record.

    Every time record becomes one channel, named by its ID line 1 (or, where
    those collide or are ``NONE``, by response entity and ``node+dir``),
    with the unit from the ordinate units label.

    Parameters
    ----------
    path : path-like
    fs : float, optional
        Checked against the records' abscissa increment.
    allow_nan : bool
        Accept NaN samples (refused by default).
    skip_bad_records : bool
        Leave out records that cannot be read (a damaged dataset line, header or
        data), with a warning naming each, instead of refusing the file.

    Raises
    ------
    FormatError
        Not UFF, truncated or corrupt (naming the record and its byte offset), or
        holding only FRFs (use :func:`read_frf`).
    DataError
        Records with different abscissas, NaN samples, a contradicting ``fs``.
    """
    p = Path(path)
    source = str(path)
    records = _load_58(p, source, skip_bad_records)
    times = [(k, d) for k, d in records if _is_time_record(d)]
    if not times:
        if any(int(d.get("func_type", -1)) == _FUNC_FRF for _, d in records):
            raise FrfOnlyError(
                f"{source}: holds FRF records (function type 4) but no time records; "
                "read it with sysid.io.uff.read_frf"
            )
        found = ", ".join(sorted({str(int(d.get('func_type', -1))) for _, d in records}))
        raise FormatError(f"{source}: no time records (function type 1); function types found: {found}")
    what = [f"record {k}" for k, _ in times]
    axes = []
    for k, d in times:
        if np.iscomplexobj(d["data"]):
            raise DataError(f"{source}: {_label(k, d)}: time record holds complex values")
        axes.append(_abscissa(d, k, source))
    n0, fs0, t00 = axes[0]
    for (k, d), (n, fs_k, t0k) in zip(times[1:], axes[1:]):
        if n != n0 or abs(fs_k - fs0) > 1e-9 * fs0 or abs(t0k - t00) > 0.5 / fs0:
            raise DataError(
                f"{source}: record {k} has {n} samples at {fs_k:.6g} Hz from t = {t0k:g} s but "
                f"record {times[0][0]} has {n0} samples at {fs0:.6g} Hz from t = {t00:g} s; all "
                "time records of a file must share the abscissa"
            )
    fs_used = check_fs(fs0, fs, source)
    preferred, fallback = [], []
    for _, d in times:
        ent, dof = _dof(d, "rsp")
        full = f"{ent}:{dof}" if ent else dof
        preferred.append(_text(d.get("id1")) or ent or dof)
        fallback.append(full)
    names = _unique_names(preferred, fallback, source, what)
    data = np.empty((n0, len(times)), dtype=np.float64, order="F")
    channels = []
    for j, ((_, d), name) in enumerate(zip(times, names)):
        data[:, j] = np.asarray(d["data"], dtype=np.float64)
        role = "force" if int(d.get("ordinate_spec_data_type", 0)) == _SPEC_FORCE else "other"
        channels.append(Channel(name, _text(d.get("ordinate_axis_units_lab")), role))
    check_finite(data, names, source, allow_nan=allow_nan, what="sample")
    prov = Provenance(source=source, sha256=file_sha256(p), reader=FORMAT)
    return Record(data, fs_used, channels, provenance=prov, t0=t00, id=p.stem)


def read_frf(path: str | os.PathLike, *, skip_bad_records: bool = False) -> FRF:
    """Read the FRF records (function type 4) of a UFF 58/58b file as a measured FRF.

    Outputs are the response DOFs, inputs the reference DOFs, named by entity
    name (with ``:node+dir`` where entity names collide, or ``node+dir``
    alone where there is none). Coherence records (function type 6) with the
    same response and reference fill :attr:`FRF.coherence` (NaN for pairs
    without one); without any, coherence is None. ``skip_bad_records`` as in
    :func:`read`.

    Raises
    ------
    FormatError
        No FRF records, or a corrupt file.
    DataError
        Records on different frequency lines, a missing input/output pair.
    ChannelError
        Two FRF records for the same pair.
    """
    p = Path(path)
    source = str(path)
    records = _load_58(p, source, skip_bad_records)
    frfs = [(k, d) for k, d in records if int(d.get("func_type", -1)) == _FUNC_FRF]
    cohs = [(k, d) for k, d in records if int(d.get("func_type", -1)) == _FUNC_COHERENCE]
    if not frfs:
        raise FormatError(f"{source}: no FRF records (function type 4)"
                          + ("; read its time records with sysid.read"
                             if any(_is_time_record(d) for _, d in records) else ""))
    freq = np.asarray(frfs[0][1]["x"], dtype=float)

    def names_of(side: str, items) -> dict[tuple, str]:
        keys = []
        for _, d in items:
            key = _dof(d, side)
            if key not in keys:
                keys.append(key)
        preferred = [ent or dof for ent, dof in keys]
        fallback = [f"{ent}:{dof}" if ent else dof for ent, dof in keys]
        names = _unique_names(preferred, fallback, source, [f"DOF {f}" for f in fallback])
        return dict(zip(keys, names))

    out_names = names_of("rsp", frfs)
    in_names = names_of("ref", frfs)
    outs, ins = list(out_names), list(in_names)
    data = np.full((len(outs), len(ins), freq.size), np.nan + 0j)
    filled = np.zeros((len(outs), len(ins)), dtype=bool)
    units_out = [""] * len(outs)
    units_in = [""] * len(ins)
    for k, d in frfs:
        x = np.asarray(d["x"], dtype=float)
        if x.shape != freq.shape or not np.allclose(x, freq, rtol=E13_RTOL, atol=0):
            raise DataError(
                f"{source}: FRF record {k} has {x.size} lines from {x[0]:g} Hz but record "
                f"{frfs[0][0]} has {freq.size} from {freq[0]:g} Hz; all FRFs must share the "
                "frequency lines"
            )
        o, i = outs.index(_dof(d, "rsp")), ins.index(_dof(d, "ref"))
        if filled[o, i]:
            raise ChannelError(
                f"{source}: FRF record {k} repeats the pair {out_names[outs[o]]!r} / "
                f"{in_names[ins[i]]!r}"
            )
        data[o, i] = np.asarray(d["data"])
        filled[o, i] = True
        units_out[o] = units_out[o] or _text(d.get("ordinate_axis_units_lab"))
        units_in[i] = units_in[i] or _text(d.get("orddenom_axis_units_lab"))
    if not filled.all():
        o, i = map(int, np.argwhere(~filled)[0])
        raise DataError(
            f"{source}: no FRF record for output {out_names[outs[o]]!r} / input "
            f"{in_names[ins[i]]!r}; every output/input pair must be present"
        )
    if not np.isfinite(data).all():
        raise DataError(f"{source}: FRF records hold non-finite values")
    coherence = None
    if cohs:
        coherence = np.full(data.shape, np.nan)
        for k, d in cohs:
            key_o, key_i = _dof(d, "rsp"), _dof(d, "ref")
            if key_o not in outs or key_i not in ins:
                continue  # coherence of a pair that has no FRF here
            x = np.asarray(d["x"], dtype=float)
            if x.shape != freq.shape or not np.allclose(x, freq, rtol=E13_RTOL, atol=0):
                raise DataError(f"{source}: coherence record {k} is not on the FRF's frequency lines")
            coherence[outs.index(key_o), ins.index(key_i)] = np.real(np.asarray(d["data"]))
    return FRF(
        freq=freq, data=data,
        inputs=[in_names[k] for k in ins], outputs=[out_names[k] for k in outs],
        coherence=coherence, estimator="measured",
        input_units=units_in, output_units=units_out,
        params={"n_records": len(frfs), "n_coherence_records": len(cohs)},
        provenance=Provenance(source=source, sha256=file_sha256(p), reader=FORMAT),
    )


# -- writing -------------------------------------------------------------------


def _e13(v: float) -> float:
    return float(f"{v:13.5e}")


def _base_record(binary: bool) -> dict:
    now = _dt.datetime.now(_dt.timezone.utc)
    return {
        "type": 58, "binary": int(bool(binary)), "id3": now.strftime("%d-%b-%y %H:%M:%S").upper(),
        "func_id": 0, "ver_num": 0, "load_case_id": 0,
        "orddenom_spec_data_type": 0, "z_axis_spec_data_type": 0,
    }


def _write_sets(dsets: list[dict], path) -> None:
    import pyuff
    from ..files import atomic_path

    with atomic_path(path) as tmp:
        try:
            # "add" to the empty temporary file: pyuff's binary "overwrite" reopens the
            # file with "wb" after writing the header and so loses it
            pyuff.UFF(str(tmp)).write_sets(dsets, mode="add")
        except Exception as e:
            raise FormatError(f"{path}: could not write UFF 58 ({e})") from e


def _check_name(name: str, width: int, what: str) -> None:
    if len(name) > width or "\n" in name:
        raise ParameterError(f"{what} {name!r} does not fit the UFF field ({width} characters)")


def _check_writable(values: np.ndarray, names: list[str]) -> None:
    # pyuff's writer replaces NaN/inf by 0.0 (np.nan_to_num): refuse instead
    values = np.asarray(values)
    bad = ~np.isfinite(values.reshape(values.shape[0], -1) if values.ndim > 1 else values)
    if bad.any():
        col = int(np.argmax(bad.any(axis=0))) if bad.ndim > 1 else 0
        raise DataError(
            f"channel {names[col]!r} has {int(bad.sum())} non-finite samples; UFF 58 "
            "writers (pyuff) would store them as 0.0, so they are refused"
        )


def write(record: Record, path: str | os.PathLike, *, binary: bool = False) -> None:
    """Write a Record as UFF 58 time records (one per channel), atomically.

    ID line 1 holds the channel name, ID line 2 the run id, the response
    entity its first 10 characters with node = channel number; units go to
    the ordinate units label. ASCII keeps 12 significant digits
    (``E20.12``), binary (58b) is float64-exact.

    Raises
    ------
    ParameterError
        A sample rate or start time the ``E13.5`` header cannot carry to
        1e-9 relative precision, or a channel name longer than 80 characters.
    """
    inc = 1.0 / record.fs
    back = rate_from_increment(_e13(inc), E13_RTOL)
    if abs(back - record.fs) > 1e-9 * record.fs:
        raise ParameterError(
            f"sample rate {record.fs!r} Hz cannot be stored in a UFF header (6 digits of the "
            f"interval); it would read back as {back!r} Hz"
        )
    if abs(_e13(record.t0) - record.t0) > 1e-3 / record.fs:
        raise ParameterError(
            f"start time {record.t0!r} s cannot be stored in a UFF header (6 digits)"
        )
    if record.n_samples < 2:
        raise ParameterError("a UFF time record needs at least 2 samples")
    _check_writable(record.data, record.names)
    dsets = []
    for k, c in enumerate(record.channels):
        _check_name(c.name, 80, "channel name")
        d = _base_record(binary)
        d.update({
            "func_type": _FUNC_TIME, "id1": c.name or "NONE", "id2": (record.id or "NONE")[:80],
            "id4": f"kind {record.kind}", "id5": "NONE",
            "rsp_ent_name": (c.name.replace(" ", "_")[:10] or "NONE"), "rsp_node": k + 1,
            "rsp_dir": 0, "ref_ent_name": "NONE", "ref_node": 0, "ref_dir": 0,
            "abscissa_spacing": 1, "abscissa_spec_data_type": _ABSCISSA_TIME,
            "abscissa_axis_lab": "Time", "abscissa_axis_units_lab": "s",
            "ordinate_spec_data_type": _SPEC_FORCE if c.role == "force" else 1,
            "ordinate_axis_lab": c.name[:20] or "NONE",
            "ordinate_axis_units_lab": c.unit[:20] or "NONE",
            "data": np.ascontiguousarray(record.data[:, k], dtype=np.float64),
            "x": record.t0 + np.arange(record.n_samples) * inc,
        })
        dsets.append(d)
    _write_sets(dsets, path)


def write_frf(frf: FRF, path: str | os.PathLike, *, binary: bool = False) -> None:
    """Write an FRF as UFF 58 records (type 4 per pair, type 6 for coherence), atomically.

    Outputs are the response entities (node = output number), inputs the
    reference entities (node = input number); names are cut to the field's
    10 characters. Evenly spaced lines whose start and step print exactly
    in ``E13.5`` are written as even abscissa, others with explicit
    frequencies (exact in binary, 6 digits in ASCII).
    """
    freq = np.asarray(frf.freq, dtype=float)
    if freq.size < 2:
        raise ParameterError("a UFF FRF record needs at least 2 frequency lines")
    df = np.diff(freq)
    even = bool(np.allclose(df, df[0], rtol=1e-12, atol=0)) and _e13(df[0]) == df[0] \
        and _e13(freq[0]) == freq[0]
    for n in list(frf.outputs) + list(frf.inputs):
        _check_name(n, 10, "FRF channel name")
    if not np.isfinite(frf.data).all():
        raise DataError("FRF holds non-finite values; UFF 58 writers (pyuff) would store "
                        "them as 0.0, so they are refused")
    dsets = []

    def record(o: int, i: int, func: int, values: np.ndarray) -> dict:
        d = _base_record(binary)
        out, inp = frf.outputs[o], frf.inputs[i]
        d.update({
            "func_type": func, "id1": f"{'FRF' if func == _FUNC_FRF else 'COH'} {out} / {inp}",
            "id2": f"estimator {frf.estimator}", "id4": "NONE", "id5": "NONE",
            "rsp_ent_name": out or "NONE", "rsp_node": o + 1, "rsp_dir": 0,
            "ref_ent_name": inp or "NONE", "ref_node": i + 1, "ref_dir": 0,
            "abscissa_spacing": int(even), "abscissa_spec_data_type": _ABSCISSA_FREQ,
            "abscissa_axis_lab": "Frequency", "abscissa_axis_units_lab": "Hz",
            "ordinate_spec_data_type": 0,
            "ordinate_axis_lab": "NONE",
            "ordinate_axis_units_lab": (frf.output_units[o] if func == _FUNC_FRF else "")[:20] or "NONE",
            "orddenom_axis_lab": "NONE",
            "orddenom_axis_units_lab": (frf.input_units[i] if func == _FUNC_FRF else "")[:20] or "NONE",
            "data": values, "x": freq,
        })
        return d

    for o in range(len(frf.outputs)):
        for i in range(len(frf.inputs)):
            dsets.append(record(o, i, _FUNC_FRF, np.asarray(frf.data[o, i], dtype=complex)))
            if frf.coherence is not None:
                coh = np.asarray(frf.coherence[o, i], dtype=float)
                if np.isfinite(coh).all():
                    dsets.append(record(o, i, _FUNC_COHERENCE, coh))
    _write_sets(dsets, path)
