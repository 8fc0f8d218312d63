"""Impact-hammer processing: hits, windows, averaged FRF and modal parameters.

The pipeline a modal-test engineer expects, in one call
(:func:`hammer_test` for one continuous record with several hits,
:func:`hammer_test_from_hits` for one record per hit):

1. **Hit detection** on the force channel. The noise level is the median
   absolute deviation of the force (the signal is quiet almost everywhere);
   a pulse is a local maximum of the force (polarity taken from its largest
   excursion) standing ``trigger_sigma`` noise levels above the baseline.
   Pulses closer to an event's first pulse than the double-hit window
   (default 0.2 x the median hit spacing, within 0.05..0.5 s) belong to
   that *impact event*; each event is one hit, in time order.
2. **Double hits**: an event with a second pulse of at least
   ``double_hit_level`` of its main pulse, with the force dropping between
   the two by at least half that (so a bounce riding on the tail of the
   first pulse counts too, a quantised flat top does not), is rejected.
   The verdict depends on the events only, never on the record length;
   a clean single pulse of any width has no second local maximum. A bounce
   that merges into the first pulse without any dip cannot be told from a
   single longer pulse and is not flagged.
3. **Overloads**: a channel whose largest absolute value is a flat top
   (several samples at exactly the same extreme) is rejected.
4. **Records**: the same length for all hits, from the spacing of the hits
   (never reaching into the next one) and the decay of the response, with
   a pre-trigger before the pulse.
5. **Windows**: a force window (1 over the pre-trigger and the pulse, a
   short cosine taper, 0 after) removes the noise of the rest of the force
   record; an exponential window ``exp(-t/tau)`` from the record start is
   applied to *both* channels when the response has not decayed to
   ``end_level`` by the record end, so the windowed FRF is exactly the FRF
   with every pole moved left by ``1/tau`` and unchanged residues. No
   ``N / sum(w)`` amplitude factor is applied (it would scale the FRF).
   ``tau`` is removed from every damping estimate. The envelope sees the
   modes that dominate the response; a weak, lightly damped one (a low mode
   in acceleration) can outlast it. Its pole survives the cut, but its FRF
   peak and residue are off by up to its remaining amplitude, so each
   mode's end level is computed from its measured pole
   (``window["mode_end_level"]``) and, with the default record length and
   window, one above ``MODE_END_LIMIT`` makes the records as long as the
   hits allow with ``tau`` from that mode (``MODE_END_TARGET``). With one
   record per hit (:func:`hammer_test_from_hits`) the records cannot be
   made longer: only that window applies.
6. **Averaging** of the accepted hits into H1 (or H2/Hv) with coherence,
   and modal parameters by :func:`sysid.estimate.modal.lscf`. Their
   standard deviation is that of the estimate from all hits (not the
   spread of one hit's): the formal σ of the averaged FRF's local fit
   (lines correlated by the window, scaled by the fit's residual) and,
   with 3 or more hits, the delete-one-hit jackknife; the larger of the two
   (``modes.params["std_source"]``). One hit has no coherence (it is 1 by
   construction): ``frf.coherence`` is None.
7. **Hits too close for the decay**: a record that starts while the
   previous hit still rings (some mode of it above ``RINGING_LIMIT`` at the
   record start, from the poles and the hit spacing; or a response above
   ``PRETRIGGER_LIMIT`` of its peak in the pre-trigger) is not a free decay
   from rest. Such a hit is still used, with a warning
   (``Hit.warning``, ``HammerResult.warnings``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..core import check_option, FRF, Provenance, Record, Result, summary_html
from ..errors import DataError, EstimationError, ParameterError
from .modal import FRF_TYPES, ModalResult, lscf
from .options import OptionSet

__all__ = ["Hit", "HammerResult", "HammerOptions", "MultiHammerResult", "hammer_test",
           "hammer_test_from_hits", "hammer_test_multi", "detect_hits"]

#: Relative height of the pulse edges (start and end of contact).
_EDGE_LEVEL = 0.02
#: With the default record length and window, a mode still ringing at more
#: than this fraction of its start at the record end (from its measured
#: pole) makes :func:`hammer_test` redo the records: as long as the hits
#: allow, with an exponential window bringing that mode to MODE_END_TARGET
#: (adding at most MAX_ADDED_DAMPING x that mode's own damping).
MODE_END_LIMIT = 0.1
MODE_END_TARGET = 0.05
MAX_ADDED_DAMPING = 3.0
#: A mode whose per-hit damping scatters by more than this fraction of
#: itself (3 hits or more) is not a structural mode (see _drop_unrepeatable).
MAX_ZETA_CV = 0.5
#: A hit whose record starts while the previous hit still rings is reported
#: (a warning, not a rejection): some mode of the previous hit above
#: RINGING_LIMIT of its start at this record's first sample (continuous
#: records: from the measured poles and the hit spacing), or a response in
#: the pre-trigger above PRETRIGGER_LIMIT of the record's peak response.
RINGING_LIMIT = 0.1
PRETRIGGER_LIMIT = 0.05
#: The time-domain refinement of hits that ring into each other replaces
#: the frequency-domain poles only when it cuts the RMS time residual by at
#: least this fraction (see _refine_in_time).
TIME_REFINE_MIN_GAIN = 0.05
#: The time-domain fit's own damping bias (relative), a floor of its zeta_std.
TIME_REFINE_ZETA_BIAS = 0.006
#: Default record length (continuous record): at least RESOLVE_LINES lines
#: per RESOLVE_SPACING of the lowest mode found, so two modes that close
#: are separated by the line spacing (as far as the spacing of the hits allows).
RESOLVE_SPACING = 0.04
RESOLVE_LINES = 4


@dataclass
class Hit:
    """One impact event.

    Attributes
    ----------
    hit : int
        0-based index in time order.
    time_s : float
        Time of the force peak (seconds, on the record's time axis).
    peak_force : float
        Peak of the main pulse above the force baseline.
    pulse_width_s : float
        Full width at half maximum of the main pulse (2/3 of the contact
        time for a half-sine).
    contact_s : float
        Time the force stays above 2 % of its peak.
    n_pulses : int
        Pulses in the event (1 for a clean hit).
    accepted : bool
    reason : str
        Why it was rejected ("" if accepted).
    ringing_level : float or None
        Largest remaining amplitude, relative to its start, of a mode of the
        previous hit at this hit's record start (from the measured poles and
        the hit spacing; None where the spacing is unknown: first hit,
        separate records, no modes).
    pretrigger_level : float or None
        Response amplitude in the pre-trigger (sqrt(2) x its RMS about its
        mean) relative to the record's peak response (None without a pre-trigger
        of at least 4 samples).
    warning : str
        Why the record may not be a free decay from rest ("" if none); the
        hit is still used.
    """

    hit: int
    time_s: float
    peak_force: float
    pulse_width_s: float
    contact_s: float
    n_pulses: int = 1
    accepted: bool = True
    reason: str = ""
    ringing_level: float | None = None
    pretrigger_level: float | None = None
    warning: str = ""

    def summary(self) -> dict:
        """JSON-ready summary (one entry of ``hits`` in ``sysid hammer --json``)."""
        return {
            "hit": self.hit, "time_s": self.time_s, "peak_force": self.peak_force,
            "pulse_width_s": self.pulse_width_s, "contact_s": self.contact_s,
            "n_pulses": self.n_pulses, "accepted": self.accepted, "reason": self.reason,
            "ringing_level": self.ringing_level, "pretrigger_level": self.pretrigger_level,
            "warning": self.warning,
        }

    def to_pandas(self):
        """One-row table of :meth:`summary`, indexed by ``hit``."""
        import pandas as pd

        return pd.DataFrame([self.summary()]).set_index("hit")

    def plot(self, ax: Any = None, **kwargs: Any):
        """The hit on a time axis: its peak force and verdict; see :func:`sysid.plot.modal.plot_hit`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.modal import plot_hit

        return plot_hit(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html(f"Hit {self.hit}", {
            "time (s)": self.time_s, "peak force": self.peak_force,
            "pulse width (ms)": 1e3 * self.pulse_width_s, "pulses": self.n_pulses,
            "verdict": "used" if self.accepted else self.reason,
            "warning": self.warning or None,
        })


@dataclass(eq=False)
class HammerResult(Result):
    """Result of an impact-hammer test.

    Attributes
    ----------
    hits : list of Hit
        Every detected impact event, in time order, with accept/reject.
    frf : FRF
        Average of the accepted hits (H1 by default) with coherence; the
        windows are applied (poles moved by ``1/tau``, amplitudes exact).
    modes : ModalResult or None
        Modal parameters with the window damping removed; ``zeta_std`` and
        ``freq_std_hz`` are the standard deviations of the estimate from all
        accepted hits (see ``modes.params["std_source"]``).
    window : dict
        ``force_window_s`` (end of the force window after the record start),
        ``taper_s``, ``exponential`` (bool), ``tau_s`` (None if not applied),
        ``end_level`` (response envelope at the record end relative to its
        peak, before and after the window), ``mode_end_level`` (each mode's
        remaining amplitude at the record end relative to its start, windows
        applied, from its measured pole; its FRF peak and residue are
        uncertain by up to that fraction; None without modes),
        ``damping_correction``.
    record_length_s, pretrigger_s : float
    warnings : list of str
        (property) Plain sentences: each hit whose record starts while the
        previous hit still rings (``hit k: ...``), a σ that could not be computed.
    hit_warnings : list of dict
        (property) ``{hit, warning}`` of those hits (see ``Hit.warning``).
    per_hit : list of dict
        Modal estimates of each accepted hit (``hit``, ``mode``,
        ``freq_hz``, ``zeta``), from which the standard deviations come.
    pulses : ndarray, shape (n_hits, n)
        The force around each main pulse (baseline removed, sign as
        measured) for plotting.
    pulse_time_s : ndarray, shape (n,)
        Time axis of ``pulses``, 0 at the force peak.
    params : dict
        Every parameter used, for traceability.
    spectra : tuple or None
        ``(used, X, Y)``: the accepted hits' indices and their windowed
        force ``(h, F)`` and response ``(h, o, F)`` spectra on ``frf.freq``
        (what :func:`hammer_test_multi` refits per hit).
    """

    hits: list
    frf: FRF
    modes: ModalResult | None
    window: dict
    record_length_s: float
    pretrigger_s: float
    per_hit: list = field(default_factory=list)
    pulses: np.ndarray | None = None
    pulse_time_s: np.ndarray | None = None
    params: dict = field(default_factory=dict)
    spectra: tuple | None = field(default=None, repr=False)

    @property
    def hits_detected(self) -> int:
        return len(self.hits)

    @property
    def hits_used(self) -> int:
        return sum(h.accepted for h in self.hits)

    @property
    def rejected(self) -> list[dict]:
        return [{"hit": h.hit, "reason": h.reason} for h in self.hits if not h.accepted]

    @property
    def hit_warnings(self) -> list[dict]:
        """``{hit, warning}`` for every hit whose record may not start from
        rest (the previous hit still ringing); such hits are still used."""
        return [{"hit": h.hit, "warning": h.warning} for h in self.hits if h.warning]

    @property
    def warnings(self) -> list[str]:
        """Plain sentences: hits whose records may not start from rest, and
        what the uncertainty could not be computed for (``params["warnings"]``)."""
        out = [f"hit {w['hit']}: {w['warning']}" for w in self.hit_warnings]
        out += [str(w) for w in self.params.get("warnings", [])]
        if self.modes is not None:
            out += [str(w) for w in self.modes.warnings if str(w) not in out]
        return out

    @property
    def notes(self) -> list[str]:
        """Plain sentences on the choices the defaults made (``params["notes"]``,
        then the modal fit's own notes)."""
        out = [str(n) for n in self.params.get("notes", [])]
        if self.modes is not None:
            out += [str(n) for n in self.modes.params.get("notes", []) if str(n) not in out]
        return out

    @property
    def checks(self) -> list[dict]:
        """The modal fit's cross-checks (circle fit, half-power) per mode."""
        return [] if self.modes is None else [dict(c) for c in self.modes.checks]

    def summary(self) -> dict:
        """JSON-ready summary (the ``sysid hammer --json`` object)."""
        modes = self.modes.modes() if self.modes is not None else []
        return {
            "hits_detected": self.hits_detected,
            "hits_used": self.hits_used,
            "rejected": self.rejected,
            "warnings": self.warnings,
            "hit_warnings": self.hit_warnings,
            "notes": self.notes,
            "checks": self.checks,
            "modes": modes,
            "hits": [h.summary() for h in self.hits],
            "window": dict(self.window),
            "record_length_s": self.record_length_s,
            "pretrigger_s": self.pretrigger_s,
            "estimator": self.frf.estimator,
            "fmin_hz": self.params.get("fmin_hz"),
            "fmax_hz": self.params.get("fmax_hz"),
            "force": self.frf.inputs[0],
            "responses": list(self.frf.outputs),
        }

    def to_pandas(self, table: str | None = None):
        """``"modes"`` (default): the modes table (the hits when no modal
        parameters were estimated); ``"hits"``: one row per hit;
        ``"per_hit"``: the per-hit modal estimates; ``"frf"``: the FRF."""
        import pandas as pd

        if table is None:
            table = "hits" if self.modes is None else "modes"
        check_option("table", table, ("hits", "modes", "per_hit", "frf"))
        if table == "hits":
            return pd.DataFrame([h.summary() for h in self.hits]).set_index("hit")
        if table == "modes":
            if self.modes is None:
                raise EstimationError("no modal parameters were estimated for this hammer test")
            return self.modes.to_pandas()
        if table == "per_hit":
            return pd.DataFrame(self.per_hit, columns=["hit", "mode", "freq_hz", "zeta"])
        return self.frf.to_pandas()

    @property
    def band_lines(self) -> np.ndarray:
        """Boolean mask of the FRF lines in the modal band (``fmin_hz..fmax_hz``)."""
        f = self.frf.freq
        lo, hi = self.params.get("fmin_hz", f[0]), self.params.get("fmax_hz", f[-1])
        return (f >= lo) & (f <= hi)

    def plot(self, ax: Any = None, **kwargs: Any):
        """Hits overview; see :func:`sysid.plot.modal.plot_hammer`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.modal import plot_hammer

        return plot_hammer(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {
            "hits used": f"{self.hits_used} of {self.hits_detected}",
            "rejected": "; ".join(f"hit {r['hit']}: {r['reason']}" for r in self.rejected) or None,
            "record (s)": self.record_length_s,
            "exponential window tau (s)": self.window.get("tau_s"),
            "band (Hz)": [self.params.get("fmin_hz"), self.params.get("fmax_hz")],
        }
        for k, m in enumerate(self.modes.modes() if self.modes is not None else []):
            rows[f"mode {k}"] = f"{m['freq_hz']:.5g} Hz, zeta {m['zeta']:.4g}"
        return summary_html(f"Hammer test: {self.frf.inputs[0]} -> {', '.join(self.frf.outputs)}",
                            rows)

    def __repr__(self) -> str:
        return (
            f"<HammerResult {self.hits_used}/{self.hits_detected} hits used, "
            f"{0 if self.modes is None else self.modes.n_modes} modes, tau="
            f"{self.window.get('tau_s')}>"
        )


# ---------------------------------------------------------------------------
# pulses and events
# ---------------------------------------------------------------------------
def _noise_level(x: np.ndarray) -> float:
    """Robust standard deviation of the quiet parts (1.4826 x MAD).

    A coarsely quantised quiet signal can have a MAD of 0; then the
    quantisation noise ``q / sqrt(12)`` of its smallest step ``q`` is used.
    """
    mad = float(1.4826 * np.median(np.abs(x - np.median(x))))
    if mad > 0:
        return mad
    steps = np.diff(np.unique(x))
    return float(steps.min() / math.sqrt(12)) if steps.size else 0.0


@dataclass
class _Pulse:
    peak: int
    height: float
    prominence: float


@dataclass
class _Event:
    pulses: list  # of _Pulse, time order
    main: _Pulse
    start: int = 0  # first sample above the edge level
    end: int = 0  # last sample above the edge level
    fwhm: float = 0.0  # samples


def _find_pulses(f: np.ndarray, threshold: float) -> list[_Pulse]:
    from scipy.signal import find_peaks

    idx, props = find_peaks(f, height=threshold, prominence=threshold)
    return [_Pulse(int(i), float(h), float(p))
            for i, h, p in zip(idx, props["peak_heights"], props["prominences"])]


def _pulse_shape(f: np.ndarray, p: _Pulse, noise: float) -> tuple[int, int, float]:
    """Contact start/end (samples above the edge level) and FWHM (samples)."""
    edge = max(_EDGE_LEVEL * p.height, 3 * noise)
    below = np.flatnonzero(f[: p.peak] < edge)
    start = int(below[-1] + 1) if below.size else 0
    after = np.flatnonzero(f[p.peak:] < edge)
    end = int(p.peak + after[0] - 1) if after.size else f.size - 1
    half = 0.5 * p.height
    lo = np.flatnonzero(f[: p.peak] < half)
    hi = np.flatnonzero(f[p.peak:] < half)
    if lo.size:
        i = lo[-1]
        t1 = i + (half - f[i]) / (f[i + 1] - f[i])
    else:
        t1 = 0.0
    if hi.size:
        j = p.peak + hi[0]
        t2 = j - 1 + (f[j - 1] - half) / (f[j - 1] - f[j])
    else:
        t2 = float(f.size - 1)
    return start, end, float(t2 - t1)


def _secondary(ev: _Event, f: np.ndarray, level: float) -> list[_Pulse]:
    """Pulses of an event that count as a second impact.

    At least ``level`` of the main pulse high, with the force dropping
    between the two by at least half that (so two samples of one flat or
    quantised top, or a ripple on the tail, are not a second impact).
    """
    m = ev.main
    out = []
    for p in ev.pulses:
        if p is m or p.height < level * m.height:
            continue
        lo, hi = sorted((p.peak, m.peak))
        dip = float(f[lo: hi + 1].min())
        if p.height - dip >= 0.5 * level * m.height:
            out.append(p)
    return out


def _flat_top(x: np.ndarray, min_run: int) -> tuple[float, int] | None:
    """(value, samples) if the largest |x| is a flat top (clipping), else None.

    Clipped: at least ``min_run`` samples at exactly the extreme value, and
    either one run of them covering a fifth of its lobe (the part above 90 %
    of the extreme: a smooth top, even quantised, is a small part of its
    lobe) or the extreme reached in three or more separate lobes (an
    oscillation cut at the rail in every cycle).
    """
    a = np.abs(x)
    ext = float(a.max()) if a.size else 0.0
    if ext <= 0:
        return None
    at = a >= ext * (1 - 1e-9)
    n_at = int(at.sum())
    if n_at < min_run:
        return None
    d = np.diff(np.r_[0, at.astype(np.int8), 0])
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    runs = stops - starts
    hi = np.r_[0, (a >= 0.9 * ext).astype(np.int8), 0]
    lobe_id = np.cumsum(np.diff(hi) == 1)  # lobe number of each sample
    lobe_len = np.bincount(lobe_id[np.flatnonzero(hi[1:-1])])
    lobes = lobe_id[starts]
    k = int(np.argmax(runs))
    if runs[k] >= max(min_run, 0.2 * lobe_len[lobes[k]]) or np.unique(lobes).size >= 3:
        return float(x[starts[k]]), n_at
    return None


# ---------------------------------------------------------------------------
# detection
# ---------------------------------------------------------------------------
def _prepare_force(force: np.ndarray, name: str, where: str, trigger_sigma: float):
    x = np.asarray(force, dtype=float)
    if x.size < 8:
        raise DataError(f"force channel {name!r}{where}: {x.size} samples, need at least 8")
    if not np.all(np.isfinite(x)):
        k = int(np.flatnonzero(~np.isfinite(x))[0])
        raise DataError(f"force channel {name!r}{where}: non-finite sample at row {k}")
    base = float(np.median(x))
    f = x - base
    k = int(np.argmax(np.abs(f)))
    polarity = 1.0 if f[k] >= 0 else -1.0
    f = polarity * f
    noise = _noise_level(f)
    peak = float(f.max())
    threshold = max(trigger_sigma * noise, 1e-6 * peak)
    if peak <= 0 or peak < threshold or noise == 0 and peak == 0:
        raise EstimationError(
            f"force channel {name!r}{where}: no hit above the noise (largest excursion "
            f"{peak:.3g} is {peak / noise if noise else 0:.1f} x the noise level {noise:.3g}; "
            f"a hit needs {trigger_sigma:g} x)"
        )
    return f, base, polarity, noise, threshold


def _group_events(pulses: list[_Pulse], fs: float, min_hit_fraction: float,
                  window_s: float | None) -> tuple[list[_Event], float]:
    top = max(p.height for p in pulses)
    strong = [p for p in pulses if p.height >= min_hit_fraction * top]
    if window_s is None:
        gaps = np.diff([p.peak for p in strong]) / fs
        window_s = float(np.clip(0.2 * np.median(gaps), 0.05, 0.5)) if gaps.size else 0.5
    win = window_s * fs
    events: list[_Event] = []
    for p in pulses:
        if events and p.peak - events[-1].pulses[0].peak < win:
            events[-1].pulses.append(p)
        elif p.height >= min_hit_fraction * top:
            events.append(_Event(pulses=[p], main=p))
        # else: a small isolated pulse (noise spike, light touch): not a hit
    for ev in events:
        ev.main = max(ev.pulses, key=lambda q: q.height)
    return events, window_s


def detect_hits(
    record: Record,
    force: str,
    *,
    trigger_sigma: float = 20.0,
    min_hit_fraction: float = 0.1,
    double_hit_level: float = 0.1,
    double_hit_window: float | None = None,
) -> list[Hit]:
    """Impact events on the force channel of a continuous record.

    Parameters
    ----------
    record : Record
    force : str
        Force channel name.
    trigger_sigma : float
        A pulse must stand this many noise levels (1.4826 x MAD) above the
        force baseline.
    min_hit_fraction : float
        Pulses smaller than this fraction of the largest are not hits of
        their own (they can still make a hit a double hit).
    double_hit_level : float
        A second pulse at least this fraction of the main pulse high, with
        the force dipping by half that between them, makes the event a
        double hit.
    double_hit_window : float, optional
        Pulses within this many seconds of an event's first pulse belong to
        it. Default: 0.2 x the median spacing of the hits, within 0.05..0.5 s.

    Returns
    -------
    list of Hit
        In time order; double hits have ``accepted=False`` and a reason
        (overloads are checked by :func:`hammer_test`, on the cut records).
    """
    where = _where(record)
    f, _, _, noise, thr = _prepare_force(record[force], force, where, trigger_sigma)
    events, _ = _group_events(_find_pulses(f, thr), record.fs, min_hit_fraction,
                              double_hit_window)
    return [_hit_of(ev, f, noise, k, record.fs, record.t0, double_hit_level)
            for k, ev in enumerate(events)]


def _hit_of(ev: _Event, f: np.ndarray, noise: float, k: int, fs: float, t0: float,
            level: float) -> Hit:
    ev.start, ev.end, ev.fwhm = _pulse_shape(f, ev.main, noise)
    hit = Hit(hit=k, time_s=t0 + ev.main.peak / fs, peak_force=ev.main.height,
              pulse_width_s=ev.fwhm / fs, contact_s=(ev.end - ev.start + 1) / fs,
              n_pulses=len(ev.pulses))
    sec = _secondary(ev, f, level)
    if sec:
        p = sec[0]
        dt_ms = (p.peak - ev.main.peak) / fs * 1e3
        rel = "after" if dt_ms > 0 else "before"
        hit.accepted = False
        hit.reason = (
            f"double hit: a second pulse {abs(dt_ms):.1f} ms {rel} the main one "
            f"({p.height / ev.main.height:.0%} of its peak)"
        )
    return hit


# ---------------------------------------------------------------------------
# processing
# ---------------------------------------------------------------------------
def _where(record: Record) -> str:
    """' in <source file>' (or the run id) for error messages."""
    if record.provenance.source:
        return f" in {record.provenance.source}"
    return f" in run {record.id!r}" if record.id else ""


def _channels(record: Record, force: str, responses: str | Sequence[str]) -> list[str]:
    resp = [responses] if isinstance(responses, str) else list(responses)
    if not resp:
        raise ParameterError("hammer test needs at least one response channel")
    for n in [force, *resp]:
        record.index(n)  # ChannelError lists the available channels
    if force in resp:
        raise ParameterError(f"channel {force!r} is both the force and a response")
    return resp


def _check_responses(y: np.ndarray, names: Sequence[str], where: str) -> None:
    bad = ~np.isfinite(y)
    if bad.any():
        c, r = np.argwhere(bad)[0]
        raise DataError(f"response channel {names[c]!r}{where}: non-finite sample at row {r}")


def _exp_tau(y_cut: np.ndarray, t_peak: float, length: float, end_level: float):
    """Worst end-of-record envelope ratio and the tau that brings it to end_level."""
    n = y_cut.shape[-1]
    tail = max(int(0.05 * n), 1)
    peak = np.max(np.abs(y_cut), axis=-1)
    end = np.max(np.abs(y_cut[..., -tail:]), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = float(np.nanmax(np.where(peak > 0, end / peak, 0.0)))
    t_end = length * (1 - 0.025)
    if ratio <= end_level:
        return ratio, None
    return ratio, (t_end - t_peak) / math.log(ratio / end_level)


def _force_window(n: int, fs: float, end: int, contact: int) -> tuple[np.ndarray, int, int]:
    margin = max(contact, 4)
    stop = min(end + margin, n)
    taper = min(margin, n - stop)
    w = np.zeros(n)
    w[:stop] = 1.0
    if taper > 0:
        w[stop: stop + taper] = 0.5 * (1 + np.cos(np.pi * (np.arange(taper) + 1) / (taper + 1)))
    return w, stop, taper


def _process(
    force_cuts: np.ndarray,
    resp_cuts: np.ndarray,
    events: list[_Event],
    hits: list[Hit],
    *,
    fs: float,
    force: str,
    responses: list[str],
    units: tuple[str, list[str]],
    pretrigger: int,
    exp_window: Any,
    end_level: float,
    estimator: str,
    fmin: float | None,
    fmax: float | None,
    n_modes: int | None,
    max_order: int,
    frf_type: str,
    modal: bool,
    clip_samples: int,
    provenance: Provenance,
    params: dict,
    polarity: np.ndarray,
    prev_gap_s: np.ndarray | None = None,
    std: bool = True,
) -> HammerResult:
    n_hits, n = force_cuts.shape
    if n < 16 or resp_cuts.size == 0:
        raise EstimationError(
            f"the {n_hits} pulses found on channel {force!r} leave records of {n} samples: "
            "this does not look like hammer hits (a smooth or periodic force signal?)")
    used = _reject_overloads(hits, force_cuts, resp_cuts, force, responses, clip_samples)
    resp_cuts = _remove_offsets(resp_cuts, hits, pretrigger)
    length = n / fs
    t = np.arange(n) / fs
    # exponential window: one tau for all hits, from the worst decaying one
    t_peak = float(np.median([events[k].main.peak for k in used])) / fs
    ratio, tau_auto = _exp_tau(resp_cuts[used], t_peak, length, end_level)
    tau = _window_tau(exp_window, tau_auto)
    X, Y, Gxx, H, coh, f_end, taper = _hit_spectra(force_cuts, resp_cuts, events, used,
                                                   polarity, tau, t, fs, estimator)
    freq = np.fft.rfftfreq(n, 1 / fs)

    # band: where the hammer puts energy (force spectrum within 20 dB), and
    # no wider than the resonances need
    # a band the user gave may cut through a mode's skirt: LSCF fits the
    # neighbours just outside it too (the default band ends where the force
    # no longer excites, so there is nothing beyond it to fit)
    band_given = fmin is not None or fmax is not None
    if fmax is None:
        fmax, rule = _default_fmax(freq, Gxx[0, 0], H[:, 0], coh[:, 0], fs)
        params["fmax_rule"] = rule
    if fmin is None:
        fmin = float(freq[1]) if freq.size > 1 else 0.0
    if not (0 <= fmin < fmax <= fs / 2):
        raise ParameterError(f"band {fmin:g}..{fmax:g} Hz must lie inside 0..{fs / 2:g} Hz (fs/2)")
    params.update(fmin_hz=fmin, fmax_hz=fmax)

    frf = FRF(
        # one hit's coherence is 1 by construction (it says nothing): none is given
        freq=freq, data=H, inputs=[force], outputs=list(responses),
        coherence=coh if len(used) > 1 else None,
        estimator=estimator, input_units=[units[0]], output_units=list(units[1]),
        params={
            "method": "impact hammer", "n_averages": len(used), "hits_used": used,
            "record_length_s": length, "resolution_hz": fs / n, "tau_s": tau,
            "force_window_s": f_end / fs,
            "amplitude_scaling": "none (H = Y/X of windowed records)",
            **params,
        },
        provenance=provenance,
    )
    modes = None
    per_hit: list[dict] = []
    mode_end = None
    if modal:
        order = min(max_order, _lines_in_band(freq, fmin, fmax) - 2)
        params["lscf_max_order"] = order
        modes, per_hit, mode_end, std_warnings = _hammer_modes(
            frf, freq, X, Y, used, fmin, fmax, tau, frf_type, n_modes, order, band_given,
            length, t_peak, n, fs, std)
        params["warnings"] = std_warnings
    _ringing_warnings(hits, modes, prev_gap_s, pretrigger / fs)

    env_after = ratio * math.exp(-(length * 0.975 - t_peak) / tau) if tau else ratio
    window = {
        "force_window_s": f_end / fs,
        "taper_s": taper / fs,
        "exponential": tau is not None,
        "tau_s": tau,
        "end_level_before": ratio,
        "end_level_after": env_after,
        "target_end_level": end_level,
        # each mode's remaining amplitude at the record end (windows applied),
        # relative to its start; its FRF peak and residue are uncertain by up
        # to this fraction (from the measured poles; None without modes)
        "mode_end_level": None if mode_end is None else [float(v) for v in mode_end],
        "damping_correction": (
            "pole shift by 1/tau: sigma_true = sigma_measured - 1/tau "
            "(zeta_true ~ zeta_measured - 1/(tau*omega))" if tau else None
        ),
        "added_damping_at_fmax": (1.0 / (tau * 2 * np.pi * fmax)) if tau else 0.0,
    }
    pulses, pt = _pulses(events, polarity, force_cuts)
    return HammerResult(
        hits=hits, frf=frf, modes=modes, window=window, record_length_s=length,
        pretrigger_s=pretrigger / fs, per_hit=per_hit, pulses=pulses, pulse_time_s=pt / fs,
        spectra=(list(used), X, Y),
        params={**params, "estimator": estimator, "exp_window": exp_window,
                "end_level": end_level, "n_modes": n_modes, "max_order": max_order,
                "frf_type": frf_type, "clip_samples": clip_samples},
    )


def _reject_overloads(hits: list[Hit], force_cuts: np.ndarray, resp_cuts: np.ndarray,
                      force: str, responses: list[str], clip_samples: int) -> list[int]:
    """Reject the hits with a clipped channel; the indices of the hits still accepted."""
    for k, hit in enumerate(hits):
        if not hit.accepted:
            continue
        for name, x in [(force, force_cuts[k]), *zip(responses, resp_cuts[k])]:
            ft = _flat_top(x, clip_samples)
            if ft is not None:
                hit.accepted = False
                hit.reason = (
                    f"overload: channel {name!r} is clipped ({ft[1]} samples at its extreme "
                    f"{ft[0]:.6g})"
                )
                break
    used = [k for k, h in enumerate(hits) if h.accepted]
    if not used:
        why = "; ".join(f"hit {h.hit}: {h.reason}" for h in hits)
        raise EstimationError(f"all {len(hits)} hits rejected ({why})")
    return used


def _remove_offsets(resp_cuts: np.ndarray, hits: list[Hit], pretrigger: int) -> np.ndarray:
    """Responses without their sensor offsets; each hit's pre-trigger level recorded."""
    # sensor offsets of the responses: the pre-trigger mean (the median of
    # the record where there is no usable pre-trigger)
    if pretrigger >= 4:
        resp_cuts = resp_cuts - np.mean(resp_cuts[:, :, :pretrigger], axis=2, keepdims=True)
    else:
        resp_cuts = resp_cuts - np.median(resp_cuts, axis=2, keepdims=True)
    # the previous hit still ringing shows in the pre-trigger (modes with a
    # period shorter than the pre-trigger; slower ones look like an offset
    # there and are found from the poles below)
    for k, hit in enumerate(hits):
        hit.warning, hit.ringing_level, hit.pretrigger_level = "", None, None
        if pretrigger >= 4:
            peak = np.max(np.abs(resp_cuts[k]), axis=-1)
            # amplitude of a sine with the pre-trigger's RMS: noise alone
            # reaches PRETRIGGER_LIMIT only below ~29 dB SNR (the largest
            # sample would at ~3x the noise, twice as often)
            seg = resp_cuts[k, :, :pretrigger]
            pre = math.sqrt(2) * np.sqrt(np.mean((seg - seg.mean(axis=-1, keepdims=True)) ** 2,
                                                 axis=-1))
            with np.errstate(divide="ignore", invalid="ignore"):
                hit.pretrigger_level = float(np.max(np.where(peak > 0, pre / peak, 0.0)))
    return resp_cuts


def _window_tau(exp_window: Any, tau_auto: float | None) -> float | None:
    """The exponential window's time constant: the automatic one, a given one, or none."""
    if isinstance(exp_window, str):
        check_option("exp_window", exp_window, ("auto", "none"))
        tau = tau_auto if exp_window == "auto" else None
    elif exp_window is None:
        tau = None
    else:
        tau = float(exp_window)
        if not tau > 0:
            raise ParameterError(f"exponential window time constant must be > 0 s, got {exp_window!r}")
    return tau


def _hit_spectra(force_cuts: np.ndarray, resp_cuts: np.ndarray, events: list[_Event],
                 used: list[int], polarity: np.ndarray, tau: float | None, t: np.ndarray,
                 fs: float, estimator: str):
    """The windowed hits' spectra averaged into the FRF (X, Y, Gxx, H, coh, force end, taper)."""
    from .spectral import frf_from_spectra

    n = force_cuts.shape[1]
    w_exp = np.exp(-t / tau) if tau else np.ones(n)
    X, Y = [], []
    f_end = taper = 0
    for k in used:
        ev = events[k]
        wf, stop, taper = _force_window(n, fs, ev.end, ev.end - ev.start + 1)
        f_end = max(f_end, stop)
        # detection works on the pulse-positive force; the FRF on the force
        # as measured (a sensor giving negative pulses keeps its sign)
        X.append(np.fft.rfft(polarity[k] * force_cuts[k] * wf * w_exp))
        Y.append(np.fft.rfft(resp_cuts[k] * w_exp, axis=-1))
    X = np.array(X)  # (h, F)
    Y = np.array(Y)  # (h, o, F)
    Gxx = np.mean(np.abs(X) ** 2, axis=0)[None, None]
    Gyy = np.mean(np.abs(Y) ** 2, axis=0)
    Gyx = np.mean(Y * np.conj(X)[:, None, :], axis=0)[:, None, :]
    H, coh = frf_from_spectra(Gxx, Gyy, Gyx, estimator)
    return X, Y, Gxx, H, coh, f_end, taper


def _hammer_modes(frf: FRF, freq, X, Y, used, fmin, fmax, tau, frf_type, n_modes, order,
                  band_given, length, t_peak, n_rec, fs, std=True):
    """LSCF modes of the averaged FRF with their spread over hits; each mode's end level."""
    modes = lscf(frf, fmin, fmax, n_modes=n_modes, max_order=order, tau=tau,
                 neighbours=0.2 if band_given else 0.0,
                 frf_type=frf_type)
    # The envelope test above sees the modes that dominate the response;
    # a weak, lightly damped mode (a low mode in acceleration) can still
    # ring at the record end. Its pole is unaffected (the DFT of a cut
    # free decay is rational with the same poles), but its FRF peak and
    # residue are off by the cut factor |1 - exp(lambda T)|, up to its
    # remaining amplitude: reported per mode from its measured pole.
    decay_t = max(0.975 * length - t_peak, 0.0)
    sig = (2 * np.pi * np.asarray(modes.params["freq_measured_hz"])
           * np.asarray(modes.params["zeta_measured"]))
    mode_end = np.exp(-sig * decay_t)
    per_hit = _per_hit_modes(freq, X, Y, used, modes, fmin, fmax, tau, frf_type)
    _fill_std(modes, per_hit)
    modes, per_hit, mode_end = _drop_unrepeatable(modes, per_hit, mode_end, len(used))
    std_warnings = (_estimate_std(modes, freq, X, Y, used, n_rec, fs, tau, fmin, fmax, frf_type)
                    if std else [])
    return modes, per_hit, mode_end, std_warnings


def _finish_std(res: HammerResult, fs: float) -> None:
    """The σ of the final records' modes (skipped on records that were cut again)."""
    if res.modes is None or res.spectra is None:
        return
    used, X, Y = res.spectra
    n_rec = int(round(res.record_length_s * fs))
    res.params["warnings"] = _estimate_std(
        res.modes, res.frf.freq, X, Y, used, n_rec, fs, res.window["tau_s"],
        res.params["fmin_hz"], res.params["fmax_hz"], res.params["frf_type"])


def _estimate_std(modes: ModalResult, freq, X, Y, used, n_rec, fs, tau, fmin, fmax,
                  frf_type) -> list[str]:
    """σ of each mode's frequency and damping estimated from the averaged FRF.

    The per-hit spread (``_fill_std``) is the scatter of *one* hit's estimate:
    about sqrt(n) too large for the average of n hits. Here:

    - the formal σ of the averaged FRF's local output-error fit (the pole
      fitted on the lines around it, the other modes subtracted), with the
      noise of H1 correlated between lines as the exponential window makes
      it (``cov = J+ C J+^T``, C from the window and the hits' force spectra),
      scaled by the residual (reduced chi^2) of that fit;
    - with 3 or more hits, the delete-one-hit jackknife (the poles refined
      on the average of the other hits), widened by the Student-t quantile
      of its n - 1 degrees of freedom; the σ is the larger of the two.

    Returns the sentences for ``warnings`` (a σ that could not be computed).
    """
    n = len(used)
    m_all = modes.n_modes
    formal = _formal_std(modes, freq, X, n_rec, fs, tau, fmin, fmax, frf_type)
    jk = np.full((2, m_all), np.nan)
    if n >= 3:
        sxy = np.einsum("hof,hf->hof", Y, np.conj(X))
        sxx = np.abs(X) ** 2
        tot_xy, tot_xx = sxy.sum(axis=0), sxx.sum(axis=0)

        def leave_one_out():
            for j, k in enumerate(used):
                with np.errstate(divide="ignore", invalid="ignore"):
                    yield int(k), (tot_xy - sxy[j]) / (tot_xx - sxx[j])[None, :]
        est = _refined_estimates(freq, leave_one_out(), modes, fmin, fmax, tau, frf_type, "hit")
        from scipy.stats import t as student_t
        widen = float(student_t.ppf(0.95, n - 1) / 1.6448536)
        for m in range(m_all):
            fz = np.array([(d["freq_hz"], d["zeta"]) for d in est if d["mode"] == m])
            if fz.shape[0] >= 3:
                k = fz.shape[0]
                jk[:, m] = widen * np.sqrt((k - 1) / k * np.sum((fz - fz.mean(axis=0)) ** 2,
                                                                 axis=0))
    sd = np.fmax(formal, np.nan_to_num(jk, nan=0.0))
    sd[:, ~np.isfinite(formal).all(axis=0) & ~np.isfinite(jk).all(axis=0)] = np.nan
    modes.freq_std_hz = sd[0].copy()
    modes.zeta_std = sd[1].copy()
    modes.params["std_source"] = (
        "σ of the estimate over all hits: the larger of the formal σ of the averaged FRF's "
        "local fit (lines correlated by the window, scaled by its reduced chi^2) and, with 3 "
        "or more hits, the delete-one-hit jackknife widened by the Student-t quantile"
        if n >= 3 else
        f"formal σ of the averaged FRF's local fit ({n} hit{'s' if n > 1 else ''}: too few for "
        "a jackknife), lines correlated by the window, scaled by its reduced chi^2")
    modes.params["std_formal"] = {"freq_hz": formal[0].tolist(), "zeta": formal[1].tolist()}
    modes.params["std_jackknife"] = {"freq_hz": jk[0].tolist(), "zeta": jk[1].tolist()}
    out = []
    for m in np.flatnonzero(~np.isfinite(sd).all(axis=0)):
        out.append(f"the σ of the {modes.freq_hz[m]:.4g} Hz mode could not be computed (too "
                   "few lines around it for its local fit): its freq_std_hz and zeta_std are null")
    return out


def _formal_std(modes: ModalResult, freq, X, n_rec, fs, tau, fmin, fmax, frf_type):
    """(2, n_modes) formal σ of (freq, zeta) of the local fits on the averaged H1."""
    from .modal import FRF_TYPES, _pole, _pole_params, lsfd

    out = np.full((2, modes.n_modes), np.nan)
    if modes.freq is None or modes.frf is None or modes.n_modes == 0:
        return out
    f = np.asarray(modes.freq, dtype=float)
    h = np.atleast_2d(np.asarray(modes.frf))
    idx_band = np.clip(np.searchsorted(freq, f), 0, freq.size - 1)
    if h.shape[-1] != f.size or not np.allclose(freq[idx_band], f):
        return out
    lam = np.array([_pole(a, b) for a, b in zip(modes.params["freq_measured_hz"],
                                                modes.params["zeta_measured"])])
    order = np.argsort(lam.imag)
    lam_s = lam[order]
    fn0, z0 = _pole_params(lam_s)
    p = FRF_TYPES[frf_type]
    s_all = 2j * np.pi * f
    res_all, *_ = lsfd(f, h, lam_s, frf_type=frf_type)
    terms = np.array([(res_all[:, [m]] / (s_all - l) + np.conj(res_all[:, [m]])
                       / (s_all - np.conj(l))) * s_all**p for m, l in enumerate(lam_s)])
    total = terms.sum(axis=0)
    # the noise of H1 between lines k, l: sum_j X_j*(k) X_j(l) W2(k - l) / (S_k S_l)
    t = np.arange(n_rec) / fs
    w2 = np.exp(-2 * t / tau) if tau else np.ones(n_rec)
    W2 = np.fft.fft(w2)
    Xb = X[:, idx_band]
    S = np.sum(np.abs(Xb) ** 2, axis=0)
    mids = np.r_[-np.inf, 0.5 * (fn0[1:] + fn0[:-1]), np.inf]
    df = float(np.median(np.diff(f))) if f.size > 1 else 0.0
    for mi in range(lam_s.size):
        bw = max(2 * z0[mi] * fn0[mi], 2 * df)
        sel = (f >= max(mids[mi], fn0[mi] - 5 * bw)) & (f <= min(mids[mi + 1], fn0[mi] + 5 * bw))
        L = int(sel.sum())
        if L < 8:
            continue
        s = s_all[sel]
        hb = (h - (total - terms[mi]))[:, sel]
        B = np.r_[hb.real.T, hb.imag.T]

        def design(x):
            lm = _pole(math.exp(x[0]), math.exp(x[1]))
            a, b = 1 / (s - lm), 1 / (s - np.conj(lm))
            cols = np.array([(a + b) * s**p, 1j * (a - b) * s**p, np.ones_like(s),
                             1j * np.ones_like(s), s, 1j * s]).T
            A = np.r_[cols.real, cols.imag]
            return A / np.linalg.norm(A, axis=0)

        def resid(x):
            A = design(x)
            return (B - A @ np.linalg.lstsq(A, B, rcond=None)[0]).ravel()

        x0 = np.array([math.log(fn0[mi]), math.log(z0[mi])])
        r0 = resid(x0)
        J = np.empty((r0.size, 2))
        for c, step in enumerate((1e-7, 1e-5)):
            dx = np.zeros(2)
            dx[c] = step
            J[:, c] = (resid(x0 + dx) - resid(x0 - dx)) / (2 * step)
        k_idx = np.flatnonzero(sel)
        d = k_idx[:, None] - k_idx[None, :]
        Xs = Xb[:, k_idx]
        C = (W2[d % n_rec] * (np.conj(Xs).T @ Xs)) / np.outer(S[k_idx], S[k_idx])
        Cr = 0.5 * np.block([[C.real, -C.imag], [C.imag, C.real]])
        n_out = hb.shape[0]
        Sig = np.kron(np.eye(n_out), Cr) if n_out > 1 else Cr
        # stack order of resid: B is (2L, n_out) raveled row-major -> (line, out)
        if n_out > 1:
            perm = np.arange(2 * L * n_out).reshape(n_out, 2 * L).T.ravel()
            Sig = Sig[np.ix_(perm, perm)]
        A = design(x0)
        Afull = np.kron(A, np.eye(n_out)) if n_out > 1 else A
        Q, _ = np.linalg.qr(np.c_[Afull, J])
        dof = float(np.trace(Sig) - np.trace(Q.T @ Sig @ Q))
        if not dof > 0:
            continue
        s2 = float(r0 @ r0) / dof
        try:
            Jp = np.linalg.pinv(J)
        except np.linalg.LinAlgError:
            continue
        cov = s2 * Jp @ Sig @ Jp.T
        sd = np.sqrt(np.clip(np.diag(cov), 0, None))
        m = order[mi]
        out[0, m] = fn0[mi] * sd[0]
        out[1, m] = z0[mi] * sd[1]
    return out


def _pulses(events: list[_Event], polarity: np.ndarray, force_cuts: np.ndarray):
    """Each hit's force pulse for the overview plot, +-3 contact times around its peak."""
    n_hits, n = force_cuts.shape
    half = int(max(3 * max(events[k].end - events[k].start + 1 for k in range(n_hits)), 8))
    pt = np.arange(-half, half + 1)
    pulses = np.zeros((n_hits, pt.size))
    for k, ev in enumerate(events):
        idx = ev.main.peak + pt
        ok = (idx >= 0) & (idx < n)
        pulses[k, ok] = polarity[k] * force_cuts[k, idx[ok]]
    return pulses, pt




def _lines_in_band(freq: np.ndarray, fmin: float, fmax: float) -> int:
    """Lines of ``freq`` in the modal band; at least 8 are needed for modal parameters."""
    n_lines = int(np.sum((freq >= fmin) & (freq <= fmax) & (freq > 0)))
    if n_lines < 8:
        raise EstimationError(
            f"band {fmin:g}..{fmax:g} Hz holds {n_lines} lines at {freq[1] - freq[0]:g} Hz "
            "resolution; need at least 8 for modal parameters")
    return n_lines


def _ringing_warnings(hits: list[Hit], modes: ModalResult | None,
                      prev_gap_s: np.ndarray | None, pre_s: float) -> None:
    """Warn on hits whose record starts while the previous hit still rings.

    From the poles (window removed) and the time from the previous event's
    main pulse to this record's first sample: each mode's remaining
    amplitude exp(-zeta w gap). A weak, slow mode is found this way even
    where it is invisible in the pre-trigger. The pre-trigger level covers
    what the poles miss (separate records, whose spacing is unknown).
    """
    sig = None
    if modes is not None and modes.n_modes:
        sig = 2 * np.pi * modes.freq_hz * np.clip(modes.zeta, 0.0, None)
    for k, hit in enumerate(hits):
        why = []
        gap = None if prev_gap_s is None else prev_gap_s[k]
        if sig is not None and gap is not None and np.isfinite(gap):
            lvl = np.exp(-sig * max(gap, 0.0))
            m = int(np.argmax(lvl))
            hit.ringing_level = float(lvl[m])
            if lvl[m] > RINGING_LIMIT:
                why.append(f"the previous hit still rings at its start: the {modes.freq_hz[m]:.4g} Hz "
                           f"mode at {lvl[m]:.0%} of its start after {gap:.4g} s")
        if hit.pretrigger_level is not None and hit.pretrigger_level > PRETRIGGER_LIMIT:
            why.append(f"response in the {pre_s * 1e3:.3g} ms pre-trigger at "
                       f"{hit.pretrigger_level:.0%} of its peak")
        if why:
            hit.warning = ("record may not start from rest (" + "; ".join(why)
                           + "): its FRF and residues carry the previous response")


def _slow_mode_tau(modes: ModalResult, decay_t: float, tau_first: float | None):
    """Exponential window from the slowest mode's own pole.

    ``1/tau`` brings that mode to MODE_END_TARGET at ``decay_t`` after the
    pulse, adding at most MAX_ADDED_DAMPING x its own decay rate (anything
    in the records that is not a free decay from rest is shaped by the
    window too), and never less than ``1/tau_first`` (the envelope rule
    the dominant modes need). Returns (tau or None, index of that mode).
    """
    sig = 2 * np.pi * modes.freq_hz * modes.zeta
    k = int(np.argmin(sig))
    slow = float(sig[k])
    inv_tau = min(math.log(1.0 / MODE_END_TARGET) / decay_t - slow, MAX_ADDED_DAMPING * slow)
    if tau_first:
        inv_tau = max(inv_tau, 1.0 / tau_first)
    return (1.0 / inv_tau if inv_tau > 0 else None), k


def _default_fmax(freq, gxx, H, coh, fs) -> tuple[float, str]:
    """Top of the modal band when none is given.

    The hammer excites up to where its force autospectrum has fallen 20 dB
    below the low-frequency level (and at most 0.4 fs); within that, the
    band ends 25 % above the highest resonance peak (a local maximum of
    ``|H|`` standing 10 dB above its surroundings and above the median level
    of the band, with coherence > 0.95), so a few low modes are not fitted
    over a wide empty band.
    """
    from scipy.signal import find_peaks

    ref = gxx[1] if gxx.size > 1 else gxx[0]
    low = np.flatnonzero((gxx < ref * 10 ** (-20 / 10)) & (freq > 0))
    f_force = min(float(freq[low[0]]) if low.size else float(freq[-1]), 0.4 * fs)
    k = freq <= f_force
    mag = np.sqrt(np.sum(np.abs(H[:, k]) ** 2, axis=0))
    with np.errstate(divide="ignore"):
        logm = np.log(np.where(mag > 0, mag, np.nan))
    logm = np.nan_to_num(logm, nan=np.nanmin(logm) if np.any(np.isfinite(logm)) else 0.0)
    pk, _ = find_peaks(logm, prominence=math.log(10 ** 0.5))
    pk = pk[np.max(coh[:, k][:, pk], axis=0) > 0.95] if pk.size else pk
    # with few hits and long records (tens of thousands of lines) noise
    # spikes reach 10 dB prominence and 0.95 coherence by chance
    # (P = 0.05^(hits-1) per line); a resonance is coherent on the lines
    # either side too. (A level test against the band's median, used
    # before, hid weak modes above a strong one in accelerance, whose
    # mass line lifts the median: the tool-holder's 2610/2729 Hz pair.)
    if pk.size:
        c = np.max(coh[:, k], axis=0)
        side = np.minimum(c[np.clip(pk - 1, 0, c.size - 1)], c[np.clip(pk + 1, 0, c.size - 1)])
        pk = pk[side > 0.95]
    if pk.size == 0:
        return f_force, "force autospectrum 20 dB below its low-frequency level (max 0.4 fs)"
    top = 1.25 * float(freq[k][pk[-1]])
    if top >= f_force:
        return f_force, "force autospectrum 20 dB below its low-frequency level (max 0.4 fs)"
    return top, (f"1.25 x the highest resonance peak ({freq[k][pk[-1]]:g} Hz), inside the "
                 f"force band (20 dB, {f_force:g} Hz)")


def _per_hit_modes(freq, X, Y, used, modes, fmin, fmax, tau, frf_type) -> list[dict]:
    """Modal estimates of each accepted hit: the averaged poles refined on
    each hit's own FRF (same local output-error fit), window removed."""
    if len(used) < 2:
        return []

    def each():
        for j, k in enumerate(used):
            with np.errstate(divide="ignore", invalid="ignore"):
                yield int(k), Y[j] / X[j][None, :]
    return _refined_estimates(freq, each(), modes, fmin, fmax, tau, frf_type, "hit")


def _refined_estimates(freq, frfs, modes, fmin, fmax, tau, frf_type, label) -> list[dict]:
    """The poles of ``modes`` refined on each of ``frfs`` (``(index, H (rows, F))``,
    rows sharing the poles), window removed: one ``{label, mode, freq_hz, zeta}``
    per mode and FRF."""
    from .modal import _pole, _pole_params, refine_poles, remove_window_damping

    # the neighbours LSCF fitted just outside the band are fitted here too
    fmin, fmax = modes.params.get("fit_band_hz", (fmin, fmax))
    sel = (freq >= fmin) & (freq <= fmax) & (freq > 0)
    nb = modes.params.get("neighbours_fitted", [])
    start = np.array([_pole(f, z) for f, z in zip(modes.params["freq_measured_hz"],
                                                   modes.params["zeta_measured"])])
    n_rep = start.size
    start = np.r_[start, [_pole(d["freq_hz"], d["zeta"]) for d in nb]]
    order = np.argsort(start.imag)
    back = np.argsort(order)
    out = []
    for k, h_all in frfs:
        h = h_all[:, sel]
        if not np.all(np.isfinite(h)):
            continue
        fitted = refine_poles(freq[sel], h, start[order], frf_type=frf_type)[back]
        fk, zk = _pole_params(fitted[:n_rep])
        fk, zk = remove_window_damping(fk, zk, tau)
        out += [{label: k, "mode": m, "freq_hz": float(fk[m]), "zeta": float(zk[m])}
                for m in range(fk.size)]
    return out


def _drop_unrepeatable(modes: ModalResult, per_hit: list[dict], mode_end, n_used: int):
    """Drop modes whose damping is not repeatable over the hits.

    A structural mode is the same in every hit: its per-hit damping scatters
    by a few percent (0.1..3 % on the real pyfrf hits). A pole of the noise
    or of what is not a free decay in the records (another hit still
    ringing) can pass the stabilization diagram of the average, but its
    per-hit damping scatters by more than itself (65..110 % seen). With at
    least 3 hits, a mode with ``zeta_std > MAX_ZETA_CV * |zeta|`` is dropped
    (listed in ``modes.params["modes_dropped"]``).
    """
    if n_used < 3 or modes.n_modes < 2:
        return modes, per_hit, mode_end
    cv = np.abs(modes.zeta_std) / np.maximum(np.abs(modes.zeta), 1e-12)
    keep = [m for m in range(modes.n_modes) if not (np.isfinite(cv[m]) and cv[m] > MAX_ZETA_CV)]
    if len(keep) == modes.n_modes or not keep:
        return modes, per_hit, mode_end
    why = (f"damping not repeatable over the {n_used} hits (std > {MAX_ZETA_CV:g} x zeta)")
    new = modes.select(keep, why)
    per_hit = [{**d, "mode": keep.index(d["mode"])} for d in per_hit if d["mode"] in keep]
    return new, per_hit, (None if mode_end is None else mode_end[np.array(keep)])


def _fill_std(modes: ModalResult, per_hit: list[dict]) -> None:
    for m in range(modes.n_modes):
        fz = np.array([(d["freq_hz"], d["zeta"]) for d in per_hit if d["mode"] == m])
        if fz.shape[0] >= 2:
            modes.freq_std_hz[m] = float(np.std(fz[:, 0], ddof=1))
            modes.zeta_std[m] = float(np.std(fz[:, 1], ddof=1))
    modes.params["std_source"] = (
        "sample standard deviation over the accepted hits of each hit's own estimate "
        "(the averaged poles refined on that hit's FRF)"
    )


def _pretrigger_samples(fs, pretrigger):
    if pretrigger is None:
        return max(int(round(0.005 * fs)), 8)
    p = int(round(float(pretrigger) * fs))
    if p < 0:
        raise ParameterError(f"pretrigger must be >= 0 s, got {pretrigger!r}")
    return p


#: Older keyword spellings of :class:`HammerOptions` fields, still accepted.
OPTION_ALIASES = {"n_modes": "modes", "exp_window": "tau"}
#: Options that only a continuous record (:func:`hammer_test`) uses.
_CONTINUOUS_ONLY = ("pretrigger", "min_hit_fraction", "double_hit_window")


@dataclass(frozen=True)
class HammerOptions(OptionSet):
    """Every option of an impact-hammer test, with its default (the CLI's names).

    One set for :func:`hammer_test` and :func:`hammer_test_from_hits`; both
    also take these fields as keyword arguments (and the older spellings
    ``n_modes`` for ``modes``, ``exp_window`` for ``tau``).

    Attributes
    ----------
    record_length : float, optional
        Seconds per hit record. Continuous record, default: the shortest
        spacing of the hits minus the pre-trigger, shortened to 1.5 x the
        time the responses need to decay to 1 %; back to the spacing, with
        ``tau`` from the slowest mode, when a mode still rings above
        ``MODE_END_LIMIT`` at the end of that record. Separate records,
        default: the shortest hit record.
    pretrigger : float, optional
        Seconds kept before the pulse (default 5 ms, at least 8 samples;
        continuous record only).
    tau : "auto", "none", None or float
        Exponential window on force and response: ``"auto"`` picks ``tau``
        so the response envelope is ``end_level`` of its peak at the record
        end (no window if it already is); a number is ``tau`` in seconds;
        ``"none"`` or None: no window.
    end_level : float
        Target response envelope at the record end for ``"auto"``.
    estimator : {"H1", "H2", "Hv"}
    fmin, fmax : float, optional
        Modal band (default: from the first line to where the force
        autospectrum is 20 dB below its low-frequency level).
    modes : int, optional
        Number of modes to keep (default: every stable cluster).
    max_order : int
        Highest LSCF model order (lowered to the lines in the band - 2).
    frf_type : {"accelerance", "mobility", "receptance"}
        What the responses measure (acceleration, velocity, displacement).
    modal : bool
        Estimate modal parameters (LSCF) as well as the FRF.
    trigger_sigma, double_hit_level : float
        See :func:`detect_hits`.
    min_hit_fraction, double_hit_window : float
        See :func:`detect_hits` (continuous record only).
    clip_samples : int
        A channel with at least this many samples at exactly its extreme
        value (a flat top) is overloaded.
    """

    record_length: float | None = None
    pretrigger: float | None = None
    tau: Any = "auto"
    end_level: float = 0.01
    estimator: str = "H1"
    fmin: float | None = None
    fmax: float | None = None
    modes: int | None = None
    max_order: int = 80
    frf_type: str = "accelerance"
    modal: bool = True
    trigger_sigma: float = 20.0
    min_hit_fraction: float = 0.1
    double_hit_level: float = 0.1
    double_hit_window: float | None = None
    clip_samples: int = 3

    _aliases = OPTION_ALIASES
    _caller = "hammer_test"

    def __post_init__(self) -> None:
        check_option("estimator", self.estimator, ("H1", "H2", "Hv"))
        check_option("frf_type", self.frf_type, FRF_TYPES)


def hammer_test(
    record: Record,
    force: str,
    responses: str | Sequence[str],
    options: HammerOptions | None = None,
    **kwargs: Any,
) -> HammerResult:
    """Impact-hammer test from one continuous record holding several hits.

    Parameters
    ----------
    record : Record
    force : str
        Force (hammer) channel.
    responses : str or sequence of str
        Response channels (accelerometers by default, see ``frf_type``).
    options : HammerOptions, optional
        Every other option (record length, windows, band, modes, ...).
    **kwargs
        Fields of :class:`HammerOptions` by keyword (``n_modes`` and
        ``exp_window`` are accepted for ``modes`` and ``tau``); they
        override ``options``.

    Returns
    -------
    HammerResult

    Raises
    ------
    EstimationError
        No hit above the noise, or all hits rejected (the reasons listed).
    ParameterError
        A record length longer than the spacing of the hits, a bad band.
    """
    opt = HammerOptions.build(options, **kwargs)
    record_length, exp_window, fmax = opt.record_length, opt.tau, opt.fmax
    trigger_sigma, min_hit_fraction = opt.trigger_sigma, opt.min_hit_fraction
    double_hit_level = opt.double_hit_level
    resp = _channels(record, force, responses)
    where = _where(record)
    fs = record.fs
    f, base, polarity, noise, thr = _prepare_force(record[force], force, where, trigger_sigma)
    y_all = record.data[:, [record.index(r) for r in resp]].T
    _check_responses(y_all, resp, where)
    events, win_s = _group_events(_find_pulses(f, thr), fs, min_hit_fraction,
                                  opt.double_hit_window)
    hits = [_hit_of(ev, f, noise, k, fs, record.t0, double_hit_level)
            for k, ev in enumerate(events)]
    pre = _pretrigger_samples(fs, opt.pretrigger)
    pre = min(pre, events[0].start)
    starts = np.array([ev.start - pre for ev in events])
    n_total = record.n_samples
    limit = int(np.min(np.r_[np.diff(starts), n_total - starts[-1]]))
    rule = "spacing of the hits"
    if record_length is None:
        n = limit
        # responses that die out well before the next hit: stop at 1.5 x decay
        decay = 0
        y_base = np.median(y_all, axis=1, keepdims=True)  # DC offsets of the sensors
        for ev, s in zip(events, starts):
            seg = np.abs(y_all[:, s: s + limit] - y_base)
            if seg.shape[1] == 0:
                continue
            lvl = 0.01 * seg.max(axis=1, keepdims=True)
            above = np.flatnonzero(np.any(seg > lvl, axis=0))
            decay = max(decay, int(above[-1]) if above.size else 0)
        if 1.5 * decay < limit:
            n = int(1.5 * decay)
            rule = "1.5 x the decay of the response to 1 %"
    else:
        n = int(round(float(record_length) * fs))
        if n < 16:
            raise ParameterError(f"record_length {record_length!r} s is shorter than 16 samples")
        if n > limit:
            raise ParameterError(
                f"record_length {record_length:g} s{where} is longer than the hits allow "
                f"({limit / fs:g} s: spacing of the hits, or the end of the record after the last)"
            )
        rule = "given"
    # shift the pulse indices into each cut record
    for ev, s in zip(events, starts):
        for p in ev.pulses:
            p.peak -= s
        ev.start -= s
        ev.end -= s
    common = dict(
        fs=fs, force=force, responses=resp,
        units=(record.unit(force), [record.unit(r) for r in resp]), pretrigger=pre,
        end_level=opt.end_level, estimator=opt.estimator, fmin=opt.fmin,
        n_modes=opt.modes, max_order=opt.max_order, frf_type=opt.frf_type, modal=opt.modal,
        clip_samples=opt.clip_samples, provenance=record.provenance,
        polarity=np.full(len(events), polarity),
    )
    base_params = {"mode": "continuous",
                   "double_hit_window_s": win_s, "trigger_sigma": trigger_sigma,
                   "noise_level": noise, "trigger_level": thr, "force_polarity": polarity,
                   "force_baseline": base, "min_hit_fraction": min_hit_fraction,
                   "double_hit_level": double_hit_level, "source": record.provenance.source,
                   "sha256": record.provenance.sha256}

    # time from the previous event's main pulse to each record's start
    # (NaN for the first hit; the pulse indices are record-relative now)
    peaks_abs = np.array([ev.main.peak + s for ev, s in zip(events, starts)], dtype=float)
    prev_gap = np.r_[np.nan, (starts[1:] - peaks_abs[:-1]) / fs]

    def run(n_rec, window, rule_text, band_top):
        return _process(
            np.array([f[s: s + n_rec] for s in starts]),
            np.array([y_all[:, s: s + n_rec] for s in starts]),
            events, hits, exp_window=window, fmax=band_top, prev_gap_s=prev_gap, std=False,
            **common,
            params={**base_params, "record_length_rule": rule_text},
        )

    res = run(n, exp_window, rule, fmax)

    def reset_overloads():  # the overload check runs again on the new records
        for h in hits:
            if h.reason.startswith("overload"):
                h.accepted, h.reason = True, ""

    if record_length is None and res.modes is not None and res.modes.n_modes and n < limit:
        # The decay rule knows nothing of line spacing: a heavily damped
        # dominant mode makes short records whose lines merge close modes
        # (the tool-holder's 0.026 s, 38.6 Hz, took 2610/2729 Hz as one).
        # Lines RESOLVE_LINES per RESOLVE_SPACING of the lowest mode found
        # resolve two modes that close anywhere in the band. When the decay
        # rule's records are too short for that, they grow to the spacing
        # of the hits (between the two, a lightly damped mode would be cut
        # while still ringing: residue off by its remaining amplitude); the
        # exponential window, removed as a pole shift, handles the decay.
        f_low = float(np.min(res.modes.params["freq_measured_hz"]))
        n_res = int(math.ceil(fs * RESOLVE_LINES / (RESOLVE_SPACING * f_low)))
        if n_res > n:
            rule = (f"spacing of the hits: {RESOLVE_LINES} lines per {RESOLVE_SPACING:.0%} of the "
                    f"lowest mode ({f_low:.4g} Hz) need {fs / n_res:.3g} Hz lines; {rule} gave "
                    f"{n / fs:.3g} s ({fs / n:.3g} Hz)")
            n = limit
            reset_overloads()
            res = run(n, exp_window, rule, fmax)
    ends = res.window.get("mode_end_level") or []
    if (record_length is None and isinstance(exp_window, str) and exp_window == "auto"
            and ends and max(ends) > MODE_END_LIMIT):
        # A weak, lightly damped mode still rings at the record end (the
        # response envelope, dominated by other modes, missed it): its FRF
        # peak and residue are off by up to that fraction. Use the longest
        # record the hits allow and an exponential window that brings the
        # slowest mode (from the poles just found) to MODE_END_TARGET.
        m = res.modes
        decay_t = 0.975 * limit / fs - pre / fs
        tau2, k = _slow_mode_tau(m, decay_t, None)
        tau2 = "none" if tau2 is None else tau2
        rule2 = (f"spacing of the hits, with tau from the slowest mode ({m.freq_hz[k]:.4g} Hz): "
                 f"it still rang at {max(ends):.2g} of its start at the end of the "
                 f"{n / fs:g} s record ({rule})")
        reset_overloads()
        res = run(limit, tau2, rule2, fmax)
    _finish_std(res, fs)
    if (res.modes is not None and res.modes.n_modes and res.hit_warnings
            and not any(h.reason.startswith("overload") for h in hits)):
        # the force is the pulses, zero between them (the force window of the
        # whole record): sensor noise there would bias the fit (noise in the
        # regressor) and carries no excitation
        m = res.modes
        gaps = prev_gap[np.isfinite(prev_gap)]
        sig = 2 * np.pi * m.freq_hz * np.clip(m.zeta, 0.0, None)
        ring = (np.exp(-sig * max(float(gaps.min()), 0.0)) > RINGING_LIMIT if gaps.size
                else np.zeros(m.n_modes, bool))
        if ring.any():
            _refine_in_time(res, _pulse_force(f, events, starts, noise, fs) * polarity, y_all,
                            fs, ring, starts)
        else:
            # the warnings come from the pre-trigger only: no mode found rings
            # into the next hit, so the poles have nothing to gain from it
            res.params["time_refinement"] = {
                "applied": False, "reason": "no mode found rings into the next hit above "
                f"{RINGING_LIMIT:.0%} of its start (the warning is from the pre-trigger)"}
    return res


def _pulse_force(f: np.ndarray, events: list[_Event], starts: np.ndarray, noise: float,
                 fs: float) -> np.ndarray:
    """The force of the whole record, zero outside the impact events.

    Every pulse of an event counts (a double hit's second pulse excites the
    structure as much as the first, and the whole-record relation Y = H F
    only holds with it): from the main pulse's contact start to where the
    force is back below the edge level after the event's last pulse.
    """
    f_win = np.zeros_like(f)
    margin = max(2, int(round(0.002 * fs)))
    for ev, s in zip(events, starts):
        last = s + max(p.peak for p in ev.pulses)
        edge = max(_EDGE_LEVEL * ev.main.height, 3 * noise)
        after = np.flatnonzero(f[last:] < edge)
        end = last + (int(after[0]) if after.size else f.size - last)
        first = s + min(ev.start, min(p.peak for p in ev.pulses))
        a, b = max(first - margin, 0), min(max(end, s + ev.end) + margin + 1, f.size)
        f_win[a:b] = f[a:b]
    return f_win


def _refine_in_time(res: HammerResult, f: np.ndarray, y: np.ndarray, fs: float,
                    ring: np.ndarray, seg_starts: np.ndarray) -> None:
    """Refine the poles against the whole record when hits ring into each other.

    A record that starts while the previous hit still rings is not a free
    decay from rest, and its FRF (force windowed to the pulse) carries the
    previous response: the damping of a mode still at 18% of its start came
    out 6-14% low. Across the whole record ``Y = H F`` still holds, every hit
    and every overlap included. Force and responses are band-passed alike
    (zero phase, so the relation is kept), and the response is fitted in the
    time domain by the modes found (each a complex first-order filter of
    the force with its pole ``lambda`` discretised exactly, ``exp(lambda/fs)``),
    a direct term and an offset: residues linear (solved at each step),
    poles by least squares from the frequency-domain estimate. The refined
    frequency and damping replace the frequency-domain ones only when they
    reduce the RMS time residual by at least ``TIME_REFINE_MIN_GAIN``
    (``params["time_refinement"]``): poles that are wrong because the
    previous hit rang into the records leave a residual the refinement cuts
    by 11-80 % (simulated, 18-28 % ringing); poles already consistent with
    the record gain well under 1 % (the demo GVT "-Foam,+Tip", 48 % ringing
    on a 0.45 % mode: 0.4 %), and replacing them would only trade the
    frequency-domain fit for the time fit's own bias (there +4 % on zeta).
    """
    import scipy.signal as sig
    from scipy.linalg import lstsq
    from scipy.optimize import least_squares

    m = res.modes
    fn_all = np.asarray(m.freq_hz, dtype=float)
    z_all = np.clip(np.asarray(m.zeta, dtype=float), 1e-4, 0.5)
    free_idx = np.flatnonzero(ring)
    fn0, z0 = fn_all[free_idx], z_all[free_idx]
    lo = max(0.5 * fn_all.min(), 2.0 * fs / f.size)
    hi = min(2.0 * fn_all.max(), 0.45 * fs)
    if not lo < hi:
        return
    # causal filtering of both channels keeps Y = H F exactly from the first
    # sample (a zero-phase filter would not: its end padding is not H F)
    sos = sig.butter(4, [lo, hi], btype="bandpass", fs=fs, output="sos")
    ff = sig.sosfilt(sos, f)
    yf = sig.sosfilt(sos, y - np.median(y, axis=1, keepdims=True), axis=-1)
    # band-limited now: 10 samples per period of the band edge are plenty,
    # and each pole is discretised exactly at the lower rate
    q = max(1, int(fs // (10.0 * hi)))
    ff, yf, fs = ff[::q], yf[:, ::q], fs / q
    edge = int(min(ff.size // 10, 3 * fs / lo))    # the filters' start-up
    scale = np.linalg.norm(yf[:, edge:]) or 1.0
    n_idx = np.arange(ff.size)

    def columns(fn, z):
        w = 2 * np.pi * fn
        lam = -z * w + 1j * w * np.sqrt(np.clip(1 - z * z, 1e-12, None))
        cols = []
        for p in np.exp(lam / fs):
            x = sig.lfilter([1.0], [1.0, -p], ff.astype(complex))
            free = p ** n_idx            # a record that does not start at rest
            cols += [x.real, x.imag, free.real, free.imag]
        return cols

    # the modes that do not ring into the next hit keep their poles: their
    # columns are computed once
    fixed = np.array([ff, np.ones_like(ff)]
                     + columns(np.delete(fn_all, free_idx), np.delete(z_all, free_idx))).T

    def resid(theta, keep):
        A = np.c_[fixed, np.array(columns(theta[:fn0.size], theta[fn0.size:])).T][keep]
        # QR with pivoting: the SVD solver costs ~10x as much on these tall,
        # well-conditioned systems (hundreds of thousands of samples)
        coef = lstsq(A, yf[:, keep].T, lapack_driver="gelsy", check_finite=False)[0]
        return ((A @ coef).T - yf[:, keep]).ravel() / scale

    keep_all = np.zeros(ff.size, bool)
    keep_all[edge:] = True
    theta0 = np.r_[fn0, z0]
    bounds = (np.r_[fn0 * 0.9, np.full(fn0.size, 1e-5)], np.r_[fn0 * 1.1, np.full(fn0.size, 0.5)])
    x_scale = np.r_[fn0 * 1e-3, z0 * 0.1]
    r0 = resid(theta0, keep_all)
    try:
        sol = least_squares(resid, theta0, x_scale=x_scale, bounds=bounds,
                            max_nfev=60 * theta0.size, args=(keep_all,))
    except (ValueError, np.linalg.LinAlgError):
        return
    before, after = float(np.sqrt(np.mean(r0**2))), float(np.sqrt(np.mean(sol.fun**2)))
    gain = 1.0 - after / before if before > 0 else 0.0
    applied = bool(sol.success and gain >= TIME_REFINE_MIN_GAIN)
    info = {"band_hz": [float(lo), float(hi)], "decimation": q,
            "modes_refined": free_idx.tolist(),
            "freq_hz_frequency_domain": fn_all.tolist(),
            "zeta_frequency_domain": [float(v) for v in m.zeta],
            "rms_residual_before": before, "rms_residual_after": after,
            "residual_reduction": gain, "min_reduction": TIME_REFINE_MIN_GAIN,
            "nfev": int(sol.nfev), "applied": applied}
    if not applied:
        info["reason"] = (
            f"kept the frequency-domain poles: the refinement reduced the time residual by "
            f"{gain:.1%} (needs {TIME_REFINE_MIN_GAIN:.0%}), so they already explain the record")
    else:
        f_std, z_std, how = _time_refinement_std(
            sol, resid, keep_all, bounds, x_scale, seg_starts // q, fn0.size,
            fn_all[free_idx], np.asarray(m.zeta)[free_idx],
            np.asarray(m.freq_std_hz)[free_idx], np.asarray(m.zeta_std)[free_idx])
        # the fit's own bias (the force's discretisation at the decimated rate:
        # 0.2-0.8 % of zeta in simulation) is a floor under the scatter
        z_std = np.hypot(z_std, TIME_REFINE_ZETA_BIAS * sol.x[fn0.size:])
        info["std_source"] = how + (f", with {TIME_REFINE_ZETA_BIAS:.1%} of zeta added in "
                                    "quadrature for the fit's own bias")
        m.freq_hz = m.freq_hz.copy()
        m.zeta = m.zeta.copy()
        m.freq_hz[free_idx] = sol.x[:fn0.size]
        m.zeta[free_idx] = sol.x[fn0.size:]
        m.freq_std_hz[free_idx] = f_std
        m.zeta_std[free_idx] = z_std
    m.params["time_refinement"] = info
    res.params["time_refinement"] = info


def _time_refinement_std(sol, resid, keep_all, bounds, x_scale, seg_starts, n_free,
                         f_fd, z_fd, f_fd_std, z_fd_std):
    """σ of the time-domain poles: jackknife over the hits (3 or more), else a bound.

    Delete-one-hit jackknife: the residual of one hit's stretch of the record
    (its start to the next hit's start) is left out and the poles refitted from
    the whole-record solution; ``var = (n-1)/n sum (theta_i - mean)^2``. The
    time residual is band-passed, decimated noise (correlated over many
    samples), so its formal σ is far too small and is not used alone: with
    fewer than 3 hits the σ is the larger of the frequency-domain σ and the
    change the refinement made.
    """
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    n = len(seg_starts)
    if n >= 3:
        bounds_ = seg_starts.tolist() + [keep_all.size]
        thetas = []
        for i in range(n):
            keep = keep_all.copy()
            keep[bounds_[i]: bounds_[i + 1]] = False
            try:
                s_i = least_squares(resid, sol.x, x_scale=x_scale, bounds=bounds,
                                    max_nfev=20 * sol.x.size, args=(keep,))
                thetas.append(s_i.x)
            except (ValueError, np.linalg.LinAlgError):
                continue
        if len(thetas) >= 3:
            th = np.array(thetas)
            k = th.shape[0]
            sd = np.sqrt((k - 1) / k * np.sum((th - th.mean(axis=0)) ** 2, axis=0))
            # a jackknife over few hits has few degrees of freedom: widen it
            # by the Student-t quantile of its k - 1 degrees of freedom
            sd = sd * float(student_t.ppf(0.95, k - 1) / 1.6448536)
            return sd[:n_free], sd[n_free:], (
                f"delete-one-hit jackknife over the {k} hits of the whole-record time fit, "
                f"widened by the Student-t quantile of {k - 1} degrees of freedom")
    df = np.abs(sol.x[:n_free] - f_fd)
    dz = np.abs(sol.x[n_free:] - z_fd)
    return (np.fmax(np.nan_to_num(f_fd_std, nan=0.0), df),
            np.fmax(np.nan_to_num(z_fd_std, nan=0.0), dz),
            "fewer than 3 hits: the larger of the frequency-domain σ and the change the "
            "time-domain refinement made")


def hammer_test_from_hits(
    records: Sequence[Record],
    force: str,
    responses: str | Sequence[str],
    options: HammerOptions | None = None,
    **kwargs: Any,
) -> HammerResult:
    """Impact-hammer test from one triggered record per hit.

    Each record is one impact event, used from its first sample (the
    acquisition's own pre-trigger); every pulse in it besides the main one
    that reaches ``double_hit_level`` of it makes it a double hit. All
    records are cut to the same length (the shortest, or ``record_length``).
    The records cannot be made longer here, so with ``exp_window="auto"`` a
    mode still ringing above ``MODE_END_LIMIT`` at the record end (from its
    measured pole) gets the exponential window of :func:`hammer_test`'s
    slow-mode rule: ``tau`` from that mode's pole, bringing it to
    ``MODE_END_TARGET`` and adding at most ``MAX_ADDED_DAMPING`` x its
    damping (never less window than the envelope rule chose), removed again
    as an exact pole shift. A response above ``PRETRIGGER_LIMIT`` of its
    peak in a record's pre-trigger (the previous hit still ringing) is
    reported in ``Hit.warning`` and ``HammerResult.warnings``; the hit is
    still used. Parameters as in :func:`hammer_test`; the options of a
    continuous record only (``pretrigger``, ``min_hit_fraction``,
    ``double_hit_window``) are refused as keywords and unused in ``options``.
    """
    for key in _CONTINUOUS_ONLY:
        if key in kwargs:
            raise TypeError(f"hammer_test_from_hits() got an unexpected keyword argument {key!r} "
                            "(it applies to one continuous record: hammer_test)")
    opt = HammerOptions.build(options, caller="hammer_test_from_hits", **kwargs)
    record_length, exp_window, trigger_sigma = opt.record_length, opt.tau, opt.trigger_sigma
    double_hit_level = opt.double_hit_level
    if not records:
        raise ParameterError("hammer_test_from_hits needs at least one hit record")
    fs = records[0].fs
    resp = _channels(records[0], force, responses)
    n_min = min(r.n_samples for r in records)
    for k, r in enumerate(records):
        _channels(r, force, resp)
        if r.fs != fs:
            raise DataError(
                f"hit record {k} ({r.provenance.source or r.id or 'no source'}) is sampled at "
                f"{r.fs:g} Hz, the first at {fs:g} Hz"
            )
    if record_length is None:
        n = n_min
    else:
        n = int(round(float(record_length) * fs))
        if n < 16 or n > n_min:
            raise ParameterError(
                f"record_length {record_length!r} s must be 16 samples..{n_min / fs:g} s "
                f"(the shortest hit record)"
            )
    events, hits, fcuts, ycuts, noises, signs = [], [], [], [], [], []
    for k, r in enumerate(records):
        where = _where(r) or f" of hit record {k}"
        # pulses are found in the whole record, so a shorter record_length
        # never hides a second impact (the verdict is the record's)
        f, _, sign, noise, thr = _prepare_force(r[force], force, where, trigger_sigma)
        signs.append(sign)
        y = r.data[:n, [r.index(c) for c in resp]].T
        _check_responses(y, resp, where)
        pulses = _find_pulses(f, thr)
        ev = _Event(pulses=pulses, main=max(pulses, key=lambda q: q.height))
        events.append(ev)
        hits.append(_hit_of(ev, f, noise, k, fs, r.t0, double_hit_level))
        if ev.end >= n:
            raise ParameterError(
                f"record_length {n / fs:g} s cuts the hit{where} (its pulse ends at "
                f"{(ev.end + 1) / fs:g} s)"
            )
        fcuts.append(f[:n])
        ycuts.append(y)
        noises.append(noise)
    pre = min(ev.start for ev in events)
    r0 = records[0]
    base_params = {"mode": "separate records", "record_length_rule":
                   "given" if record_length else "shortest hit record",
                   "trigger_sigma": trigger_sigma, "noise_level": float(np.median(noises)),
                   "double_hit_level": double_hit_level,
                   "sources": [r.provenance.source for r in records]}

    def run(window, extra):
        return _process(
            np.array(fcuts), np.array(ycuts), events, hits, fs=fs, force=force,
            responses=resp, units=(r0.unit(force), [r0.unit(c) for c in resp]),
            pretrigger=pre, exp_window=window, end_level=opt.end_level,
            estimator=opt.estimator, fmin=opt.fmin, fmax=opt.fmax, n_modes=opt.modes,
            max_order=opt.max_order, frf_type=opt.frf_type, modal=opt.modal,
            clip_samples=opt.clip_samples, provenance=r0.provenance,
            polarity=np.array(signs), params={**base_params, **extra},
        )

    res = run(exp_window, {})
    ends = res.window.get("mode_end_level") or []
    if (isinstance(exp_window, str) and exp_window == "auto" and res.modes is not None
            and ends and max(ends) > MODE_END_LIMIT):
        # A weak, lightly damped mode still rings at the record end (the
        # envelope rule, dominated by other modes, missed it): its FRF peak
        # and residue are leakage-biased by up to that fraction. The records
        # cannot be re-cut, so only the window from that mode's pole applies.
        used = [k for k, h in enumerate(hits) if h.accepted]
        t_peak = float(np.median([events[k].main.peak for k in used])) / fs
        decay_t = max(0.975 * n / fs - t_peak, 1.0 / fs)
        tau2, k = _slow_mode_tau(res.modes, decay_t, res.window["tau_s"])
        if tau2 is not None and tau2 != res.window["tau_s"]:
            m = res.modes
            rule = (f"tau from the slowest mode ({m.freq_hz[k]:.4g} Hz): it still rang at "
                    f"{max(ends):.2g} of its start at the end of the {n / fs:g} s records "
                    f"(envelope rule: tau = {res.window['tau_s']})")
            res = run(tau2, {"tau_rule": rule})
            res.params["exp_window"] = "auto"
    return res


# ---------------------------------------------------------------------------
# several references: one run per reference point
# ---------------------------------------------------------------------------
@dataclass(eq=False)
class MultiHammerResult(Result):
    """Result of a multi-reference (roving-hammer) test: one run per reference.

    Attributes
    ----------
    references : list of str
        The FRF's inputs, one per run: ``<run id>:<force>``.
    runs : list of HammerResult
        Each reference's own test at the common record length and window
        (hits, rejects, its single-input FRF; no modes).
    single : list of ModalResult or None
        Each reference's single-reference modes (its own record length and
        window), for comparison: a reference near a node of a mode misses it.
    frf : FRF
        The references' H1 FRFs on one frequency axis: responses x references.
    modes : ModalResult or None
        Poly-reference LSCF (PolyMAX) on ``frf``, window damping removed:
        participation per reference, ``zeta_std``/``freq_std_hz`` from the
        per-hit replicates (see ``params["std_source"]``).
    per_hit : list of dict
        ``{replicate, mode, freq_hz, zeta}``: replicate ``j`` is the FRF
        made of the ``j``-th accepted hit of every reference.
    params : dict
    """

    references: list
    runs: list
    single: list
    frf: FRF
    modes: ModalResult | None
    per_hit: list = field(default_factory=list)
    params: dict = field(default_factory=dict)

    @property
    def hits_detected(self) -> int:
        return sum(r.hits_detected for r in self.runs)

    @property
    def hits_used(self) -> int:
        return sum(r.hits_used for r in self.runs)

    def _each(self, key: str) -> list[dict]:
        return [{"run": self.params["run_ids"][k], "reference": ref, **d}
                for k, (ref, r) in enumerate(zip(self.references, self.runs))
                for d in getattr(r, key)]

    @property
    def rejected(self) -> list[dict]:
        """``{run, reference, hit, reason}``; ``hit`` counts within its run."""
        return self._each("rejected")

    @property
    def hit_warnings(self) -> list[dict]:
        """``{run, reference, hit, warning}``; ``hit`` counts within its run."""
        return self._each("hit_warnings")

    @property
    def warnings(self) -> list[str]:
        """Plain sentences, each naming its reference."""
        out = [f"{w['reference']} hit {w['hit']}: {w['warning']}" for w in self.hit_warnings]
        return out + [str(w) for w in self.params.get("warnings", [])]

    @property
    def participation(self) -> list[dict]:
        """Per mode, ``|participation|`` of each reference (1 at the strongest)."""
        if self.modes is None or self.modes.participation is None:
            return []
        p = np.abs(self.modes.participation)
        return [{ref: float(p[j, m]) for j, ref in enumerate(self.references)}
                for m in range(self.modes.n_modes)]

    def summary(self) -> dict:
        """JSON-ready summary (the ``sysid hammer A B ... --json`` object)."""
        refs = []
        for k, (ref, r, one) in enumerate(zip(self.references, self.runs, self.single)):
            refs.append({
                "reference": ref, "run": self.params["run_ids"][k],
                "source": self.params["sources"][k], "hits_detected": r.hits_detected,
                "hits_used": r.hits_used, "tau_s_alone": self.params["tau_s_alone"][k],
                "record_length_s_alone": self.params["record_length_s_alone"][k],
                "modes_alone": [] if one is None else
                [{"freq_hz": m["freq_hz"], "zeta": m["zeta"]} for m in one.modes()],
            })
        return {
            "hits_detected": self.hits_detected,
            "hits_used": self.hits_used,
            "rejected": self.rejected,
            "warnings": self.warnings,
            "hit_warnings": self.hit_warnings,
            "modes": self.modes.modes() if self.modes is not None else [],
            "references": refs,
            "participation": self.participation,
            "record_length_s": self.params["record_length_s"],
            "window": {"tau_s": self.params["tau_s"], "exponential": self.params["tau_s"] is not None},
            "estimator": self.frf.estimator,
            "fmin_hz": self.params.get("fmin_hz"),
            "fmax_hz": self.params.get("fmax_hz"),
            "force": self.params["force"],
            "responses": list(self.frf.outputs),
        }

    def to_pandas(self, table: str | None = None):
        """``"modes"`` (default), ``"rejected"``, ``"per_hit"`` or ``"frf"``."""
        import pandas as pd

        table = table or "modes"
        check_option("table", table, ("modes", "rejected", "per_hit", "frf"))
        if table == "modes":
            if self.modes is None:
                raise EstimationError("no modal parameters were estimated for this hammer test")
            return self.modes.to_pandas()
        if table == "rejected":
            return pd.DataFrame(self.rejected, columns=["run", "reference", "hit", "reason"])
        if table == "per_hit":
            return pd.DataFrame(self.per_hit, columns=["replicate", "mode", "freq_hz", "zeta"])
        return self.frf.to_pandas()

    def plot(self, ax: Any = None, **kwargs: Any):
        """The stacked FRF (every response to every reference); see :meth:`FRF.plot`."""
        return self.frf.plot(ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {
            "references": ", ".join(self.references),
            "hits used": f"{self.hits_used} of {self.hits_detected}",
            "record (s)": self.params["record_length_s"],
            "exponential window tau (s)": self.params["tau_s"],
        }
        for k, m in enumerate(self.modes.modes() if self.modes is not None else []):
            rows[f"mode {k}"] = f"{m['freq_hz']:.5g} Hz, zeta {m['zeta']:.4g}"
        return summary_html(f"Multi-reference hammer test -> {', '.join(self.frf.outputs)}", rows)

    def __repr__(self) -> str:
        return (f"<MultiHammerResult {len(self.references)} references, "
                f"{self.hits_used}/{self.hits_detected} hits used, "
                f"{0 if self.modes is None else self.modes.n_modes} modes>")


def _naming_source(record: Record, fn, *args, **kwargs):
    """``fn(*args)``, its error prefixed by the record's file (or run id) where it lacks it."""
    from ..errors import SysidError

    name = record.provenance.source or record.id
    try:
        return fn(*args, **kwargs)
    except SysidError as e:
        if name and e.args and name not in str(e):
            e.args = (f"{name}: {e}",) + e.args[1:]
        raise


def hammer_test_multi(
    records: Sequence[Record],
    force: str,
    responses: str | Sequence[str],
    options: HammerOptions | None = None,
    **kwargs: Any,
) -> MultiHammerResult:
    """Multi-reference impact test: one continuous record (run) per reference point.

    Each record is processed as by :func:`hammer_test` (hits, double hits,
    overloads, windows); its accepted hits give that reference's H1 column.
    The columns share one frequency axis: the same ``fs`` is required; the
    record length is the given one or the shortest each run chose alone,
    and the exponential window the strongest any run needs at that length
    (so one ``tau`` is removed from the poles). Poly-reference LSCF on the
    stacked FRF (responses x references) gives the modes, with participation
    per reference. Each mode's spread: replicate ``j`` stacks the ``j``-th
    accepted hit of every reference; the poles are refined on each
    replicate (as :func:`hammer_test` does per hit) and ``zeta_std``,
    ``freq_std_hz`` are their sample standard deviation (NaN with fewer
    than 2 replicates, i.e. a reference with a single accepted hit).

    Parameters
    ----------
    records : sequence of Record
        One per reference; ``record.id`` (else the file's stem, else
        ``ref<k>``) names the reference ``<id>:<force>``.
    force, responses, options, **kwargs
        As in :func:`hammer_test`; the force channel has the same name in
        every record.

    Returns
    -------
    MultiHammerResult

    Raises
    ------
    DataError
        A record sampled at another rate than the first (named).
    ChannelError, EstimationError, ParameterError
        As :func:`hammer_test`, prefixed by the file (or run) concerned.
    """
    from pathlib import PurePath

    opt = HammerOptions.build(options, caller="hammer_test_multi", **kwargs)
    records = list(records)
    if not records:
        raise ParameterError("hammer_test_multi needs at least one record (one per reference)")
    fs = records[0].fs
    resp: list[str] = []
    for k, r in enumerate(records):
        resp = _naming_source(r, _channels, r, force, responses)
        if r.fs != fs:
            raise DataError(
                f"{r.provenance.source or r.id or f'record {k}'}: sampled at {r.fs:g} Hz, the "
                f"first reference ({records[0].provenance.source or records[0].id or 'record 0'}) "
                f"at {fs:g} Hz: the references need one frequency axis")
    ids = [r.id or (PurePath(r.provenance.source).stem if r.provenance.source else f"ref{k}")
           for k, r in enumerate(records)]
    if len(set(ids)) != len(ids):
        ids = [f"{i}#{k + 1}" for k, i in enumerate(ids)]
    refs = [f"{i}:{force}" for i in ids]

    # each reference alone: its record length, window and modes
    alone = [_naming_source(r, hammer_test, r, force, resp, opt) for r in records]
    n = (int(round(opt.record_length * fs)) if opt.record_length is not None
         else min(int(round(a.record_length_s * fs)) for a in alone))
    length = n / fs

    def cut(tau):
        o = dataclasses.replace(opt, record_length=length, tau=tau, modal=False,
                                fmin=opt.fmin, fmax=opt.fmax)
        return [_naming_source(r, hammer_test, r, force, resp, o) for r in records]

    if isinstance(opt.tau, str) and opt.tau == "auto":
        taus = [r.window["tau_s"] for r in cut("auto")]
        taus = [t for t in taus if t]
        tau = min(taus) if taus else None
    elif opt.tau is None or isinstance(opt.tau, str):
        tau = None
    else:
        tau = float(opt.tau)
    runs = cut("none" if tau is None else tau)
    freq = runs[0].frf.freq
    data = np.concatenate([r.frf.data for r in runs], axis=1)
    coh = (None if any(r.frf.coherence is None for r in runs) else
           np.concatenate([r.frf.coherence for r in runs], axis=1))
    band_given = opt.fmin is not None or opt.fmax is not None
    fmin = opt.fmin if opt.fmin is not None else min(a.params["fmin_hz"] for a in alone)
    fmax = opt.fmax if opt.fmax is not None else max(a.params["fmax_hz"] for a in alone)
    sources = [r.provenance.source for r in records]
    params = {
        "method": "impact hammer, several references (one run each)", "run_ids": ids,
        "sources": sources, "force": force, "record_length_s": length,
        "record_length_rule": ("given" if opt.record_length is not None else
                               "the shortest of the runs' own record lengths"),
        "tau_s": tau, "tau_rule": ("the strongest window any run needs at that length"
                                   if opt.tau == "auto" else "given"),
        "tau_s_alone": [a.window["tau_s"] for a in alone],
        "record_length_s_alone": [a.record_length_s for a in alone],
        "fmin_hz": fmin, "fmax_hz": fmax, "estimator": opt.estimator,
        "hits_used": [r.spectra[0] for r in runs],
    }
    frf = FRF(freq=freq, data=data, inputs=refs, outputs=list(resp), coherence=coh,
              estimator=opt.estimator, input_units=[r.frf.input_units[0] for r in runs],
              output_units=list(runs[0].frf.output_units),
              params={**params, "resolution_hz": fs / n, "amplitude_scaling":
                      "none (H = Y/X of windowed records)"},
              provenance=records[0].provenance)
    modes, per_hit = None, []
    if opt.modal:
        n_lines = _lines_in_band(freq, fmin, fmax)
        # a matrix denominator of order p has p x n_refs poles: the same
        # highest number of poles as one reference needs (and an eig of the
        # same size, not n_refs times larger)
        order = min(-(-opt.max_order // len(records)), n_lines - 2)
        params["lscf_max_order"] = order
        modes = lscf(frf, fmin, fmax, n_modes=opt.modes, max_order=order, tau=tau,
                     neighbours=0.2 if band_given else 0.0, frf_type=opt.frf_type)
        n_rep = min(len(r.spectra[0]) for r in runs)

        def replicates():
            for j in range(n_rep):
                with np.errstate(divide="ignore", invalid="ignore"):
                    yield j, np.concatenate([r.spectra[2][j] / r.spectra[1][j][None, :]
                                             for r in runs], axis=0)
        per_hit = (_refined_estimates(freq, replicates(), modes, fmin, fmax, tau,
                                      opt.frf_type, "replicate") if n_rep >= 2 else [])
        _fill_std(modes, per_hit)
        modes, per_hit, _ = _drop_unrepeatable(modes, per_hit, None, n_rep)
        modes.params["std_source"] = (
            f"sample standard deviation over {n_rep} replicates, replicate j made of the j-th "
            "accepted hit of every reference (the poles refined on it)" if n_rep >= 2 else
            "none: a reference has a single accepted hit, so no replicates (NaN)")
    return MultiHammerResult(references=refs, runs=runs, single=[a.modes for a in alone],
                             frf=frf, modes=modes, per_hit=per_hit, params=params)
