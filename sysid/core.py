"""The core objects every layer passes along: :class:`Record`, :class:`FRF` and :class:`Spectrum`.

A :class:`Record` is what every reader returns: uniformly sampled channels as
one 2-D float array (``data[:, k]`` is channel ``k``), the sample rate, one
:class:`Channel` (name, unit, role) per column, the test kind, free-form tags
and the :class:`Provenance` (source file, its sha256, the reader, and the
history of processing applied since).

Records are immutable in spirit: processing returns a new Record whose
provenance history has one more entry, so every derived number can be traced
back to the raw file and the parameters used.

Core objects open no files: :mod:`sysid.io` reads and writes them
(``sysid.io.write(obj, path)``, ``sysid.io.read_frf``, ``sysid.io.read_spectrum``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import html
import json
import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .errors import (ChannelError, DataError, EstimationError, InputTypeError,
                     ParameterError)

__all__ = [
    "KINDS",
    "ROLES",
    "Channel",
    "Provenance",
    "Record",
    "FRF",
    "Spectrum",
    "check_option",
    "json_default",
    "apply_channel_meta",
    "record_metadata",
    "power_unit",
    "ratio_unit",
    "summary_html",
    "format_uncertain",
    "warning_sentences",
    "MODE_KEYS",
    "mode_row",
    "modes_frame",
    "Result",
    "StoredResult",
]

#: Test kinds a run can have (the manifest's ``kind``).
KINDS = ("sweep", "step", "impact", "dwell", "gust", "random", "other")
#: Channel roles: what a channel measures in the test.
ROLES = ("input", "output", "force", "response", "reference", "time", "other")

#: Version of the metadata layout stored in Parquet files.
METADATA_VERSION = 1


def check_option(name: str, value: Any, allowed: Iterable[Any]) -> Any:
    """Return ``value`` if it is one of ``allowed``, else raise ParameterError.

    The message names the parameter, the allowed values and what was given.
    """
    allowed = tuple(allowed)
    if value not in allowed:
        choices = ", ".join(repr(a) for a in allowed)
        raise ParameterError(f"invalid {name} {value!r}: expected one of {choices}")
    return value


def check_type(value: Any, expected: type | tuple, what: str, hint: str = "") -> Any:
    """Return ``value`` if it is an ``expected`` instance, else raise InputTypeError.

    The message names the argument, what was expected and what was given, so a
    notebook passing an ndarray where a Record belongs reads what to do, not an
    AttributeError from deep inside.
    """
    if isinstance(value, expected):
        return value
    names = " or ".join(t.__name__ for t in (expected if isinstance(expected, tuple)
                                              else (expected,)))
    raise InputTypeError(f"{what} must be a {names}, got {type(value).__name__}"
                         + (f"; {hint}" if hint else ""))


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)`` hook for numpy scalars and arrays."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if dataclasses.is_dataclass(obj):
        return dataclasses.asdict(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def _grouped(unit: str) -> str:
    """``unit`` in parentheses when it is compound (``m/s^2`` -> ``(m/s^2)``)."""
    if any(c in unit for c in "/*^ ·") and not (unit.startswith("(") and unit.endswith(")")):
        return f"({unit})"
    return unit


def power_unit(unit: str, per: str = "Hz") -> str:
    """Unit of a density of ``unit`` squared: ``N`` -> ``N^2/Hz``, ``m/s^2`` -> ``(m/s^2)^2/Hz``.

    An empty unit gives ``1/Hz``; ``per=""`` gives the squared unit alone.
    """
    sq = f"{_grouped(unit)}^2" if unit else ("1" if per else "")
    return f"{sq}/{per}" if per else sq


def ratio_unit(num: str, den: str) -> str:
    """Unit of a ratio such as an FRF: ``m/s^2`` over ``N`` -> ``(m/s^2)/N``; ``""`` if both are unknown."""
    if not num and not den:
        return ""
    return f"{_grouped(num) or '1'}/{_grouped(den) or '1'}" if den else (num or "1")


@dataclass(frozen=True)
class Channel:
    """Name, unit and role of one channel."""

    name: str
    unit: str = ""
    role: str = "other"

    def to_dict(self) -> dict:
        return {"name": self.name, "unit": self.unit, "role": self.role}


@dataclass(frozen=True)
class Provenance:
    """Where a Record came from and what was done to it since.

    Parameters
    ----------
    source : str
        Path of the raw file as given to the reader.
    sha256 : str
        Hex digest of the raw file's bytes.
    reader : str
        Name of the reader (``"csv"``, ``"mat"``, ...).
    history : tuple of dict
        One entry per processing step: ``{"step": name, **parameters}``.
    """

    source: str = ""
    sha256: str = ""
    reader: str = ""
    history: tuple = ()

    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "sha256": self.sha256,
            "reader": self.reader,
            "history": [dict(h) for h in self.history],
        }


def apply_channel_meta(channels: Sequence[Channel], meta: Mapping[str, Mapping[str, Any]],
                       source: str = "") -> list[Channel]:
    """Channels with unit/role/name set from ``{name: {"unit", "role", "rename"}}``.

    Raises ChannelError for a name not among ``channels`` (listing them).
    """
    chans = list(channels)
    names = [c.name for c in chans]
    for name, m in (meta or {}).items():
        if name not in names:
            where = f" in {source}" if source else ""
            raise ChannelError(f"no channel {name!r}{where}; available: {', '.join(names)}")
        k = names.index(name)
        c = chans[k]
        role = m.get("role", c.role)
        check_option(f"role of channel {name!r}", role, ROLES)
        chans[k] = Channel(str(m.get("rename", c.name)), str(m.get("unit", c.unit)), role)
    seen: set[str] = set()
    for c in chans:
        if c.name in seen:
            raise ChannelError(f"duplicate channel name {c.name!r} after renaming")
        seen.add(c.name)
    return chans


def record_metadata(*, id: str, fs: float, t0: float, n_samples: int, kind: str,
                    tags: Mapping[str, Any], channels: Sequence[Channel],
                    provenance: Provenance) -> dict:
    """The JSON-ready metadata of a run (what the Parquet store keeps beside the samples)."""
    return {
        "version": METADATA_VERSION,
        "id": id,
        "fs": fs,
        "t0": t0,
        "n_samples": n_samples,
        "kind": kind,
        "tags": dict(tags),
        "channels": [c.to_dict() for c in channels],
        "provenance": provenance.to_dict(),
    }


def _finite_float(value: Any, what: str) -> float:
    """``value`` as a float, refused when it is not a finite number."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise DataError(f"{what} must be a finite number, got {value!r}") from None
    if not np.isfinite(out):
        raise DataError(f"{what} must be a finite number, got {out!r}")
    return out


class Record:
    """Uniformly sampled multi-channel measurement of one run.

    Parameters
    ----------
    data : array_like, shape (n_samples, n_channels)
        Samples, one column per channel; stored as float64 in column-major
        order so each channel is contiguous.
    fs : float
        Sample rate in Hz.
    channels : sequence of Channel or str
        One per column; plain names get an empty unit and role ``"other"``.
    kind : str
        Test kind, one of :data:`KINDS`.
    tags : mapping
        Free-form test conditions (configuration, dynamic pressure, ...).
    provenance : Provenance
    t0 : float
        Time of the first sample in seconds.
    id : str
        Run identifier (the manifest's run id, or the file stem).

    Examples
    --------
    >>> import numpy as np, sysid
    >>> t = np.arange(1000) / 100.0
    >>> rec = sysid.Record(np.c_[np.sin(t), np.cos(t)], fs=100.0,
    ...                    channels=["u", sysid.Channel("y", "deg", "output")])
    >>> rec["y"].shape, rec.duration
    ((1000,), 10.0)
    """

    def __init__(
        self,
        data: Any,
        fs: float,
        channels: Sequence[Channel | str],
        *,
        kind: str = "other",
        tags: Mapping[str, Any] | None = None,
        provenance: Provenance | None = None,
        t0: float = 0.0,
        id: str = "",
    ) -> None:
        arr = np.asarray(data, dtype=np.float64)
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2:
            raise DataError(f"record data must be 2-D (samples x channels), got {arr.ndim}-D")
        if arr.shape[0] == 0:
            raise DataError("record has no samples (0 rows of data); a run needs at least one")
        chans = tuple(c if isinstance(c, Channel) else Channel(str(c)) for c in channels)
        if len(chans) != arr.shape[1]:
            raise DataError(
                f"record has {arr.shape[1]} data columns but {len(chans)} channel names"
            )
        seen: set[str] = set()
        for c in chans:
            if c.name in seen:
                raise ChannelError(f"duplicate channel name {c.name!r}")
            seen.add(c.name)
        fs = _finite_float(fs, "sample rate (Hz)")
        if fs <= 0:
            raise DataError(f"sample rate must be a positive number, got {fs!r}")
        t0 = _finite_float(t0, "t0 (the time of the first sample, s)")
        check_option("kind", kind, KINDS)
        self.data = np.asfortranarray(arr)
        self.fs = fs
        self.channels = chans
        self.kind = kind
        self.tags = dict(tags or {})
        self.provenance = provenance or Provenance()
        self.t0 = t0
        self.id = id

    # -- shape and access -------------------------------------------------
    @property
    def n_samples(self) -> int:
        return self.data.shape[0]

    @property
    def n_channels(self) -> int:
        return self.data.shape[1]

    @property
    def duration(self) -> float:
        """Length in seconds, ``n_samples / fs``."""
        return self.n_samples / self.fs

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.channels]

    @property
    def time(self) -> np.ndarray:
        """Time of each sample in seconds."""
        return self.t0 + np.arange(self.n_samples) / self.fs

    def index(self, name: str) -> int:
        """Column index of channel ``name``; ChannelError lists the available ones."""
        for k, c in enumerate(self.channels):
            if c.name == name:
                return k
        where = f" in {self.provenance.source}" if self.provenance.source else ""
        raise ChannelError(
            f"no channel {name!r}{where}; available: {', '.join(self.names)}"
        )

    def channel(self, name: str) -> Channel:
        return self.channels[self.index(name)]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self.index(name)]

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def __len__(self) -> int:
        return self.n_samples

    def unit(self, name: str) -> str:
        return self.channel(name).unit

    def by_role(self, role: str) -> list[str]:
        """Names of the channels with the given role."""
        return [c.name for c in self.channels if c.role == role]

    # -- derivation -------------------------------------------------------
    def replace(self, **changes: Any) -> "Record":
        """A copy with some attributes replaced (data is shared, not copied)."""
        kw = dict(
            data=self.data, fs=self.fs, channels=self.channels, kind=self.kind,
            tags=self.tags, provenance=self.provenance, t0=self.t0, id=self.id,
        )
        kw.update(changes)
        data = kw.pop("data")
        fs = kw.pop("fs")
        channels = kw.pop("channels")
        return Record(data, fs, channels, **kw)

    def with_step(self, step: str, **params: Any) -> "Record":
        """A copy whose processing history records ``step`` and its parameters."""
        entry = {"step": step, **params}
        prov = dataclasses.replace(
            self.provenance, history=self.provenance.history + (entry,)
        )
        return self.replace(provenance=prov)

    def select(self, names: Sequence[str]) -> "Record":
        """A Record with only the named channels, in that order."""
        idx = [self.index(n) for n in names]
        return self.replace(
            data=self.data[:, idx], channels=[self.channels[i] for i in idx]
        ).with_step("select", channels=list(names))

    def between(self, t0: float, t1: float) -> "Record":
        """The samples with ``t0 <= time < t1`` (seconds on the record's own clock, so a
        record that starts at ``t0 = 12.5`` is cut at 12.5 + ...), as a Record whose ``t0``
        is its first kept sample; the cut is in its processing history.

        Examples
        --------
        >>> import numpy as np, sysid
        >>> rec = sysid.Record(np.zeros((1000, 1)), fs=100.0, channels=["y"])
        >>> part = rec.between(2.0, 3.5)
        >>> part.n_samples, part.t0
        (150, 2.0)
        """
        t0, t1 = float(t0), float(t1)
        if not (math.isfinite(t0) and math.isfinite(t1)) or t1 <= t0:
            raise ParameterError(f"{self.id or 'record'}: between({t0:g}, {t1:g}) needs "
                             f"t0 < t1, both finite")
        # sample k lies at self.t0 + k / fs; a rounding tolerance of a millionth of a sample
        k0 = max(0, int(math.ceil((t0 - self.t0) * self.fs - 1e-6)))
        k1 = min(self.n_samples, int(math.ceil((t1 - self.t0) * self.fs - 1e-6)))
        if k1 <= k0:
            raise ParameterError(f"{self.id or 'record'}: no sample between {t0:g} and {t1:g} s "
                             f"(the record spans {self.t0:g} to "
                             f"{self.t0 + self.duration:g} s)")
        return self.replace(data=self.data[k0:k1], t0=self.t0 + k0 / self.fs).with_step(
            "between", t0=t0, t1=t1)

    def explore(self, channels: Sequence[str] | None = None, *, shown: int = 2000):
        """An interactive, zoomable view of the record for a notebook: each channel in
        its own row on one time axis, drawn at ``shown`` points per trace (min-max
        decimation, so peaks stay) and redrawn at full resolution where you zoom (needs
        the ``explore`` extra, plotly-resampler); see :func:`sysid.plot.explore`.
        :meth:`plot` stays the static matplotlib figure."""
        from .plot.explore import explore_record

        return explore_record(self, channels=channels, shown=shown)

    def update_channels(self, meta: Mapping[str, Mapping[str, Any]]) -> "Record":
        """Set unit/role/name of channels from ``{name: {unit, role, rename}}``."""
        return self.replace(
            channels=apply_channel_meta(self.channels, meta, self.provenance.source)
        )

    # -- identity ---------------------------------------------------------
    def metadata(self) -> dict:
        """Everything but the samples, as a JSON-ready dict."""
        return record_metadata(
            id=self.id, fs=self.fs, t0=self.t0, n_samples=self.n_samples, kind=self.kind,
            tags=self.tags, channels=self.channels, provenance=self.provenance,
        )

    def content_hash(self) -> str:
        """sha256 over the samples and the metadata that changes results.

        Two Records with the same hash give the same result in every
        estimator; the campaign cache keys on it.
        """
        h = hashlib.sha256()
        meta = {
            "fs": self.fs, "t0": self.t0, "kind": self.kind, "tags": self.tags,
            "channels": [c.to_dict() for c in self.channels],
        }
        h.update(json.dumps(meta, sort_keys=True, default=json_default).encode())
        h.update(np.ascontiguousarray(self.data.T).tobytes())
        return h.hexdigest()

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Record):
            return NotImplemented
        return (
            self.fs == other.fs and self.channels == other.channels
            and self.kind == other.kind and self.tags == other.tags
            and self.t0 == other.t0 and self.data.shape == other.data.shape
            and bool(np.array_equal(self.data, other.data, equal_nan=True))
        )

    __hash__ = None  # type: ignore[assignment]  # mutable array inside

    # -- views ------------------------------------------------------------
    def to_pandas(self):
        """DataFrame with a ``time_s`` index and one column per channel."""
        import pandas as pd

        df = pd.DataFrame(self.data, columns=self.names,
                          index=pd.Index(self.time, name="time_s"))
        df.attrs.update(self.metadata())
        return df

    def summary(self) -> dict:
        """The JSON summary of the run (what ``sysid info --json`` prints but ``file``):
        ``format``, ``content``, ``fs``, ``n_samples``, ``duration_s``, ``t0``, ``kind``,
        ``tags``, ``channels`` (``{name, unit, role}``), ``nan_samples``, ``sha256``, ``source``."""
        nan = (~np.isfinite(self.data)).sum(axis=0)
        return {
            "format": self.provenance.reader, "content": "record", "fs": self.fs,
            "n_samples": self.n_samples, "duration_s": self.duration, "t0": self.t0,
            "kind": self.kind, "tags": dict(self.tags),
            "channels": [c.to_dict() for c in self.channels],
            "nan_samples": {c.name: int(n) for c, n in zip(self.channels, nan) if n},
            "sha256": self.provenance.sha256, "source": self.provenance.source,
        }

    def plot(self, ax: Any = None, channels: Sequence[str] | None = None, **kwargs: Any):
        """Plot channels against time; see :func:`sysid.plot.record.plot_record`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from .plot.record import plot_record

        return plot_record(self, channels=channels, ax=ax, **kwargs)

    def __repr__(self) -> str:
        chans = ", ".join(f"{c.name}[{c.unit}]" if c.unit else c.name for c in self.channels)
        src = f" from {self.provenance.source!r}" if self.provenance.source else ""
        return (
            f"<Record {self.id or '(no id)'}: {self.kind}, {self.n_channels} channels "
            f"({chans}), {self.n_samples} samples at {self.fs:g} Hz "
            f"({self.duration:g} s){src}>"
        )

    def _repr_html_(self) -> str:
        e = html.escape

        def span(k: int) -> str:
            v = self.data[:, k]
            v = v[np.isfinite(v)]
            return (f"<td>{v.min():.4g}</td><td>{v.max():.4g}</td>" if v.size
                    else "<td>-</td><td>-</td>")  # no samples, or none finite

        rows = "".join(
            f"<tr><td>{e(c.name)}</td><td>{e(c.unit)}</td><td>{e(c.role)}</td>{span(k)}</tr>"
            for k, c in enumerate(self.channels)
        )
        tags = ", ".join(f"{e(str(k))}={e(str(v))}" for k, v in self.tags.items()) or "none"
        return (
            f"<div><strong>Record {e(self.id or '(no id)')}</strong> &mdash; {e(self.kind)}, "
            f"{self.n_samples} samples at {self.fs:g} Hz ({self.duration:g} s)<br>"
            f"tags: {tags}<br>source: <code>{e(self.provenance.source or '-')}</code> "
            f"(reader {e(self.provenance.reader or '-')}, sha256 {e(self.provenance.sha256[:12] or '-')})"
            "<table><thead><tr><th>channel</th><th>unit</th><th>role</th><th>min</th>"
            f"<th>max</th></tr></thead><tbody>{rows}</tbody></table></div>"
        )


# --------------------------------------------------------------------------
# the one result schema: mode rows, and the protocol every result follows
# --------------------------------------------------------------------------
#: The keys of a mode row, in every estimator, result table, JSON and report
#: (DESIGN.md, "Uncertainty"); a method adds its own keys after these.
MODE_KEYS = ("freq_hz", "freq_std_hz", "zeta", "zeta_std")


def mode_row(freq_hz: float, zeta: float, freq_std_hz: float | None = None,
             zeta_std: float | None = None, **extra: Any) -> dict:
    """One mode as every result spells it: ``{freq_hz, freq_std_hz, zeta, zeta_std, ...}``."""
    return {"freq_hz": freq_hz, "freq_std_hz": freq_std_hz, "zeta": zeta, "zeta_std": zeta_std,
            **extra}


def modes_frame(modes: Sequence[Mapping[str, Any]]):
    """A tidy DataFrame of mode rows: the :data:`MODE_KEYS` first, then the method's own
    scalar keys (nested values such as shapes are left out)."""
    import pandas as pd

    rows = [{k: v for k, v in m.items() if not isinstance(v, (dict, list, tuple))}
            for m in modes]
    extra = [k for r in rows for k in r if k not in MODE_KEYS]
    cols = list(MODE_KEYS) + list(dict.fromkeys(extra))
    return pd.DataFrame(rows, columns=cols)


class Result:
    """The protocol every result follows (python-control's ``ControlPlot`` habit).

    ``summary()`` is the JSON its command prints and the campaign stores,
    ``to_pandas()`` its natural table, ``plot(ax=None)`` one
    :class:`sysid.plot.Plot`, ``_repr_html_()`` its notebook view, and
    :meth:`from_summary` brings a stored summary back as a result.
    """

    def summary(self) -> dict:
        raise NotImplementedError(f"{type(self).__name__} has no summary()")

    def to_pandas(self):
        """The mode rows of the summary (results without modes override this)."""
        return modes_frame(self.summary().get("modes") or [])

    def plot(self, ax: Any = None, **kwargs: Any):
        raise NotImplementedError(f"{type(self).__name__} has no plot()")

    def _repr_html_(self) -> str:
        s = self.summary()
        return summary_html(type(self).__name__, {k: v for k, v in s.items()
                                                   if isinstance(v, (str, int, float))})

    @classmethod
    def from_summary(cls, summary: Mapping[str, Any], table: Any = None) -> "Result":
        """A result loaded back from its stored summary (and table).

        What a summary holds in full comes back in full (its numbers, mode
        rows, statements, warnings); arrays a summary does not keep (time
        histories, spectra of every hit) do not, so such a result reads but
        does not plot: its figure is the PNG beside its summary.
        """
        return StoredResult(cls.__name__, summary, table)


class StoredResult(Result):
    """A result read back from a results folder: its summary, its table, its modes."""

    def __init__(self, kind: str, summary: Mapping[str, Any], table: Any = None) -> None:
        self.kind = kind
        self._summary = dict(summary)
        self.table = table

    def summary(self) -> dict:
        return dict(self._summary)

    def __getitem__(self, key: str) -> Any:
        return self._summary[key]

    def get(self, key: str, default: Any = None) -> Any:
        return self._summary.get(key, default)

    @property
    def modes(self) -> list[dict]:
        """Its mode rows (``[]`` for a result without modes)."""
        return list(self._summary.get("modes") or [])

    @property
    def warnings(self) -> list:
        return list(self._summary.get("warnings") or [])

    def to_pandas(self):
        """The stored table if there is one, else the mode rows."""
        if self.table is not None:
            return self.table
        return modes_frame(self.modes)

    def plot(self, ax: Any = None, **kwargs: Any):
        raise EstimationError(f"a {self.kind} loaded from its summary keeps no arrays to plot; "
                              "its figure is the PNG beside summary.json")

    def _repr_html_(self) -> str:
        rows = {k: v for k, v in self._summary.items() if isinstance(v, (str, int, float))}
        for k, m in enumerate(self.modes):
            rows[f"mode {k + 1}"] = (f"{m['freq_hz']:.5g} Hz, zeta {m['zeta']:.4g}"
                                     if m.get("zeta") is not None else f"{m['freq_hz']:.5g} Hz")
        return summary_html(self.kind, rows)

    def __repr__(self) -> str:
        return f"<StoredResult {self.kind}: {len(self.modes)} modes>"


@dataclass(eq=False)
class FRF(Result):
    """Frequency response functions between input and output channels.

    Parameters
    ----------
    freq : ndarray, shape (n_freq,)
        Frequencies in Hz.
    data : ndarray, complex, shape (n_outputs, n_inputs, n_freq)
        ``data[o, i]`` is the FRF from input ``i`` to output ``o``.
    inputs, outputs : list of str
        Channel names.
    coherence : ndarray, shape (n_outputs, n_inputs, n_freq), optional
        Ordinary coherence for each pair (None where unknown, e.g. read
        from a file that does not carry it).
    estimator : str
        ``"H1"``, ``"H2"``, ``"Hv"``, or ``"measured"`` for FRFs read from files.
    input_units, output_units : list of str
    params : dict
        Parameters used to compute it (window, nperseg, n_averages, ...).
    provenance : Provenance
    """

    freq: np.ndarray
    data: np.ndarray
    inputs: list[str]
    outputs: list[str]
    coherence: np.ndarray | None = None
    estimator: str = "H1"
    input_units: list[str] = field(default_factory=list)
    output_units: list[str] = field(default_factory=list)
    params: dict = field(default_factory=dict)
    provenance: Provenance = field(default_factory=Provenance)
    #: Multiple coherence (n_outputs, n_freq) of each output with all
    #: inputs together; set when there are several inputs.
    multiple_coherence: np.ndarray | None = None
    #: Normalised bias of ``|H|`` from the window's resolution (n_outputs, n_inputs,
    #: n_freq), NaN at the lines of a resonance the lines do not resolve; set by the
    #: Welch estimators (:func:`sysid.estimate.spectral.resolution_bias`).
    mag_bias: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.freq = np.asarray(self.freq, dtype=float)
        self.data = np.asarray(self.data, dtype=complex)
        if self.data.ndim == 1:
            self.data = self.data[None, None, :]
        if self.data.shape != (len(self.outputs), len(self.inputs), self.freq.size):
            raise DataError(
                f"FRF data shape {self.data.shape} does not match "
                f"({len(self.outputs)} outputs, {len(self.inputs)} inputs, {self.freq.size} freqs)"
            )
        if self.coherence is not None:
            self.coherence = np.broadcast_to(
                np.asarray(self.coherence, dtype=float), self.data.shape
            ).copy()
        if self.mag_bias is not None:
            bias = np.asarray(self.mag_bias, dtype=float)
            if bias.shape != self.data.shape:
                raise DataError(f"FRF mag_bias shape {bias.shape} does not match its data "
                                f"{self.data.shape}")
            self.mag_bias = bias
        if not self.input_units:
            self.input_units = [""] * len(self.inputs)
        if not self.output_units:
            self.output_units = [""] * len(self.outputs)

    def pair(self, output: str, input: str | None = None) -> np.ndarray:
        """FRF from ``input`` (default: the only input) to ``output``."""
        return self.data[self._out(output), self._in(input)]

    def units_of(self, output: str, input: str | None = None) -> str:
        """Unit of the FRF from ``input`` to ``output``: ``unit_out/unit_in`` (``""`` if unknown)."""
        return ratio_unit(self.output_units[self._out(output)], self.input_units[self._in(input)])

    def magnitude_db(self, output: str, input: str | None = None) -> np.ndarray:
        """``20 log10 |H|`` of one pair (``-inf`` where H is 0)."""
        with np.errstate(divide="ignore"):
            return 20 * np.log10(np.abs(self.pair(output, input)))

    def phase_deg(self, output: str, input: str | None = None) -> np.ndarray:
        """Phase of one pair in degrees, in (-180, 180]."""
        return np.degrees(np.angle(self.pair(output, input)))

    def coherence_of(self, output: str, input: str | None = None) -> np.ndarray | None:
        if self.coherence is None:
            return None
        return self.coherence[self._out(output), self._in(input)]

    def _out(self, name: str) -> int:
        if name not in self.outputs:
            raise ChannelError(f"no output {name!r} in FRF; available: {', '.join(self.outputs)}")
        return self.outputs.index(name)

    def _in(self, name: str | None) -> int:
        if name is None:
            if len(self.inputs) != 1:
                raise ParameterError(
                    f"FRF has {len(self.inputs)} inputs ({', '.join(self.inputs)}); name one"
                )
            return 0
        if name not in self.inputs:
            raise ChannelError(f"no input {name!r} in FRF; available: {', '.join(self.inputs)}")
        return self.inputs.index(name)

    def to_pandas(self):
        """Long-format DataFrame: one row per (output, input, frequency)."""
        import pandas as pd

        frames = []
        for o, out in enumerate(self.outputs):
            for i, inp in enumerate(self.inputs):
                h = self.data[o, i]
                d = {
                    "output": out, "input": inp, "freq_hz": self.freq,
                    "re": h.real, "im": h.imag, "mag": np.abs(h),
                    "phase_deg": np.degrees(np.angle(h)),
                }
                if self.coherence is not None:
                    d["coherence"] = self.coherence[o, i]
                frames.append(pd.DataFrame(d))
        df = pd.concat(frames, ignore_index=True)
        df.attrs.update({"estimator": self.estimator, "params": self.params})
        return df

    def random_error(self) -> np.ndarray:
        """Normalised 1-sigma random error of ``|H|`` (also the phase std in rad).

        Bendat & Piersol: ``sqrt(1 - g2) / (sqrt(g2) * sqrt(2 n_d))`` with
        ``g2`` the coherence and ``n_d`` the effective number of independent
        averages (``params["n_averages_effective"]``, else ``n_averages``).
        """
        if self.coherence is None:
            raise ParameterError("FRF has no coherence; its random error is unknown")
        n_d = self.params.get("n_averages_effective", self.params.get("n_averages"))
        if not n_d:
            raise ParameterError("FRF params carry no n_averages; its random error is unknown")
        g2 = np.clip(self.coherence, 1e-300, 1.0)
        return np.sqrt(1.0 - g2) / (np.sqrt(g2) * np.sqrt(2.0 * float(n_d)))

    def summary(self, input: str | None = None) -> dict:
        """The JSON summary ``sysid frf --json`` prints (and ``sysid run`` stores).

        Keys: ``estimator``, ``input``, ``freq``, ``outputs`` ({name: {re, im,
        coherence, mag_std}}; ``coherence`` and ``mag_std`` are None when
        unknown, and ``mag_std`` null at lines where ``mag_bias`` is NaN), ``units``,
        ``params``. ``mag_std`` combines the random error (:meth:`random_error`) and
        the window's resolution bias (``mag_bias``) in quadrature.
        """
        i = self._in(input)
        err = None
        if self.coherence is not None and (
                self.params.get("n_averages_effective") or self.params.get("n_averages")):
            err = self.random_error()
            if self.mag_bias is not None:
                # NaN where the lines do not resolve a resonance: no σ rather than a small one
                err = np.hypot(err, self.mag_bias)
        outs = {}
        for o, name in enumerate(self.outputs):
            h = self.data[o, i]
            outs[name] = {
                "re": h.real.tolist(), "im": h.imag.tolist(),
                "coherence": None if self.coherence is None else self.coherence[o, i].tolist(),
                "mag_std": None if err is None else [
                    None if not math.isfinite(v) else v for v in (err[o, i] * np.abs(h)).tolist()],
            }
        return {
            "estimator": self.estimator, "input": self.inputs[i],
            "freq": self.freq.tolist(), "outputs": outs,
            "units": {"input": self.input_units[i],
                      "outputs": dict(zip(self.outputs, self.output_units))},
            "params": self.params,
            "warnings": list(self.params.get("warnings", ())),
            "notes": list(self.params.get("notes", ())),
            "checks": list(self.params.get("checks", ())),
        }

    def plot(self, ax: Any = None, **kwargs: Any):
        """Bode magnitude/phase with coherence; see :func:`sysid.plot.frf.plot_frf`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from .plot.frf import plot_frf

        return plot_frf(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html(f"FRF {self.estimator}: {', '.join(self.inputs)} -> "
                            f"{', '.join(self.outputs)}", {
            "lines": int(self.freq.size),
            "band (Hz)": [float(self.freq[0]), float(self.freq[-1])] if self.freq.size else None,
            "units": ", ".join(self.units_of(o, i) or "-" for o in self.outputs
                               for i in self.inputs),
            "averages": self.params.get("n_averages"),
            "coherence": "yes" if self.coherence is not None else "no",
        })

    def __repr__(self) -> str:
        return (
            f"<FRF {self.estimator}: {', '.join(self.inputs)} -> {', '.join(self.outputs)}, "
            f"{self.freq.size} lines, {self.freq[0]:g}..{self.freq[-1]:g} Hz>"
            if self.freq.size else "<FRF (empty)>"
        )


@dataclass(eq=False)
class Spectrum(Result):
    """One-sided power spectral densities of channels.

    Parameters
    ----------
    freq : ndarray (F,)
        Hz.
    psd : ndarray (n_channels, F)
        Density in ``unit**2 / Hz``.
    channels : list of str
    units : list of str
        Unit of each channel (the PSD is in unit^2/Hz).
    params : dict
        nperseg, window, n_averages, resolution_hz, nperseg_rule, ...
    provenance : Provenance
    """

    freq: np.ndarray
    psd: np.ndarray
    channels: list[str]
    units: list[str] = field(default_factory=list)
    params: dict = field(default_factory=dict)
    provenance: Provenance = field(default_factory=Provenance)

    def __post_init__(self) -> None:
        self.freq = np.asarray(self.freq, dtype=float)
        self.psd = np.atleast_2d(np.asarray(self.psd, dtype=float))
        if self.psd.shape != (len(self.channels), self.freq.size):
            raise DataError(
                f"PSD shape {self.psd.shape} does not match ({len(self.channels)} channels, "
                f"{self.freq.size} freqs)"
            )
        if not self.units:
            self.units = [""] * len(self.channels)

    def of(self, channel: str) -> np.ndarray:
        """PSD of one channel."""
        if channel not in self.channels:
            raise ChannelError(
                f"no channel {channel!r} in spectrum; available: {', '.join(self.channels)}"
            )
        return self.psd[self.channels.index(channel)]

    def random_error(self) -> float:
        """Normalised 1-sigma random error of each PSD line, ``1 / sqrt(n_d)``.

        ``n_d`` is the effective number of independent averages of the
        overlapped segments (``params["n_averages_effective"]``).
        """
        n_d = self.params.get("n_averages_effective") or self.params.get("n_averages")
        if not n_d:
            raise ParameterError("spectrum params carry no n_averages; its random error is unknown")
        return 1.0 / math.sqrt(float(n_d))

    def rms(self, channel: str, fmin: float | None = None, fmax: float | None = None) -> float:
        """RMS in a band, from the integral of the PSD (Parseval)."""
        p = self.of(channel)
        lo = self.freq[0] if fmin is None else fmin
        hi = self.freq[-1] if fmax is None else fmax
        keep = (self.freq >= lo) & (self.freq <= hi)
        df = self.params.get("resolution_hz", float(self.freq[1] - self.freq[0]))
        return float(np.sqrt(np.sum(p[keep]) * df))

    def summary(self) -> dict:
        """The JSON summary ``sysid psd --json`` prints: ``channels``, ``freq``,
        ``psd`` ({channel: list}), ``units`` ({channel: unit^2/Hz}),
        ``random_error`` (normalised 1-sigma of a line, None if unknown), ``params``."""
        n_d = self.params.get("n_averages_effective") or self.params.get("n_averages")
        return {
            "channels": list(self.channels), "freq": self.freq.tolist(),
            "psd": {c: self.psd[k].tolist() for k, c in enumerate(self.channels)},
            "units": {c: power_unit(u) for c, u in zip(self.channels, self.units)},
            "random_error": self.random_error() if n_d else None,
            "params": self.params,
            "warnings": list(self.params.get("warnings", ())),
            "notes": list(self.params.get("notes", ())),
        }

    def to_pandas(self):
        """DataFrame indexed by ``freq_hz``, one column per channel (unit^2/Hz)."""
        import pandas as pd

        df = pd.DataFrame(self.psd.T, columns=self.channels,
                          index=pd.Index(self.freq, name="freq_hz"))
        df.attrs.update({"units": dict(zip(self.channels, self.units)), "params": self.params})
        return df

    def unit_of(self, channel: str) -> str:
        """Unit of the PSD of ``channel``: ``(m/s^2)^2/Hz`` for a channel in ``m/s^2``."""
        self.of(channel)  # a ChannelError naming the channels there are
        return power_unit(self.units[self.channels.index(channel)])

    def plot(self, ax: Any = None, **kwargs: Any):
        """Log-log PSD plot; see :func:`sysid.plot.spectrum.plot_spectrum`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from .plot.spectrum import plot_spectrum

        return plot_spectrum(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {
            "lines": int(self.freq.size),
            "band (Hz)": [float(self.freq[0]), float(self.freq[-1])] if self.freq.size else None,
            "averages": self.params.get("n_averages"),
        }
        for c in self.channels:
            rows[f"rms {c}"] = self.rms(c) if self.freq.size > 1 else None
        return summary_html(f"PSD of {', '.join(self.channels)}", rows)

    def __repr__(self) -> str:
        return (f"<Spectrum {', '.join(self.channels)}: {self.freq.size} lines, "
                f"{self.freq[0]:g}..{self.freq[-1]:g} Hz>")


def format_uncertain(value: Any, std: Any, unit: str = "") -> str:
    """``value ± std`` shown to the digits the σ supports.

    σ keeps two significant digits and the value is rounded to the same decimal
    place: ``1.2701 ± 0.0021``, ``11.4 ± 4.7``, ``120 ± 47``, ``10.29999990 ±
    0.00000025`` (up to nine decimals for a value of 1 or more); where that would
    need more decimals, or for a small value needing more than six, or a huge
    number, both share the value's power of ten: ``(7.906000 ± 0.000043)e-3``. A missing σ (None, NaN, zero) shows the value to
    four significant digits alone; a missing value shows ``n/a``. JSON keeps full
    precision: this is for text a person reads.
    """
    tail = f" {unit}" if unit else ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return "n/a"
    if not math.isfinite(v):
        return "n/a"
    try:
        s = abs(float(std))
    except (TypeError, ValueError):
        s = float("nan")
    if not math.isfinite(s) or s == 0.0:
        return f"{v:.4g}{tail}"
    s = float(f"{s:.2g}")                      # two significant digits, rounding first
    d = 1 - math.floor(math.log10(s))          # decimals of the σ's second digit
    if (-6 <= d <= 6 or (d <= 9 and abs(v) >= 1.0)) and abs(v) < 1e6:
        if d >= 0:
            return f"{v:.{d}f} ± {s:.{d}f}{tail}"
        q = 10.0 ** (-d)
        return f"{round(v / q) * q:.0f} ± {round(s / q) * q:.0f}{tail}"
    e = math.floor(math.log10(abs(v))) if v != 0.0 else -d
    dm = max(d + e, 0)
    body = f"{v / 10.0 ** e:.{dm}f} ± {s / 10.0 ** e:.{dm}f}"
    return f"{body}{tail}" if e == 0 else f"({body})e{e}{tail}"


def warning_sentences(summary: Mapping[str, Any] | None) -> list[str]:
    """The ``warnings`` of a result summary as plain sentences (DESIGN.md: a list of
    sentences in every result); a structured entry gives its ``message``/``reason``."""
    out = []
    for w in (summary or {}).get("warnings") or ():
        if isinstance(w, Mapping):
            text = str(w.get("message") or w.get("reason") or w.get("warning") or "")
            hit = w.get("hit")
            w = f"hit {hit}: {text}" if hit is not None and text else text or json.dumps(
                dict(w), default=str)
        w = " ".join(str(w).split())
        if w and w not in out:
            out.append(w)
    return out


def _std_key(key: str) -> str:
    """The σ's key of ``key`` (``zeta`` → ``zeta_std``, ``freq_hz`` → ``freq_std_hz``)."""
    return key[:-3] + "_std_hz" if key.endswith("_hz") else key + "_std"


def _pair_stds(rows: Mapping[str, Any]) -> dict:
    """Rows with each number and its σ in one ``v ± σ`` cell, rounded to the σ."""
    out = {}
    stds = set()
    for k, v in rows.items():
        sk = _std_key(str(k))
        s = rows.get(sk)
        if (isinstance(v, (int, float)) and not isinstance(v, bool)
                and isinstance(s, (int, float)) and not isinstance(s, bool)):
            out[k] = format_uncertain(v, s)
            stds.add(sk)
        else:
            out[k] = v
    return {k: v for k, v in out.items() if k not in stds}


def summary_html(title: str, rows: Mapping[str, Any]) -> str:
    """A small escaped HTML table of headline numbers, for ``_repr_html_`` in notebooks."""
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.6g}"
        if isinstance(v, (list, tuple)):
            return ", ".join(cell(x) for x in v)
        return "—" if v is None else str(v)

    rows = _pair_stds(rows)
    body = "".join(f"<tr><th style='text-align:left'>{html.escape(str(k))}</th>"
                   f"<td>{html.escape(cell(v))}</td></tr>" for k, v in rows.items())
    return f"<table><caption>{html.escape(title)}</caption>{body}</table>"
