"""PSD peaks: the most prominent spectral peaks of a channel, and their
statistics across a set of runs.

Which frequency a PSD peak is
-----------------------------
Under broadband excitation with a flat input spectrum (white noise, a
linear sweep) the response PSD is ``|H(f)|^2`` times a constant, so its
peak is the **resonant** frequency of the measured quantity, not the
natural frequency ``f_n``:

* displacement (receptance): ``f_r = f_n * sqrt(1 - 2 zeta^2)``
* velocity (mobility): ``f_r = f_n``
* acceleration (accelerance): ``f_r = f_n / sqrt(1 - 2 zeta^2)``

For light damping these differ by ``zeta^2`` (0.04% at 2% damping);
:func:`natural_frequency_from_peak` converts once the damping is known
(e.g. from half-power bandwidth or a modal fit). The damped frequency
``f_d = f_n sqrt(1 - zeta^2)`` is what a free decay shows, not a PSD.

Sub-bin interpolation
---------------------
Each peak's frequency and level come from a parabola through the log-PSD
at the peak bin and its two neighbours (exact for a Gaussian-shaped main
lobe, a close match to a Hann-windowed line; for a resonance spanning
many bins the error is a small fraction of a bin).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..core import power_unit, Provenance, Record, Result, summary_html
from ..errors import EstimationError, ParameterError
from .spectral import EXCITED_DB, Spectrum, check_band, psd

__all__ = [
    "PEAK_KIND",
    "PeakResult",
    "PeakStats",
    "interpolate_peak",
    "natural_frequency_from_peak",
    "psd_peaks",
    "peaks_across",
    "spectral_peaks",
]

#: What the reported peak frequency is (see the module docstring).
PEAK_KIND = "resonant (PSD peak)"
RESPONSES = ("displacement", "velocity", "acceleration")

#: Family-wise false-alarm rate of the default significance test of a peak.
PEAK_ALPHA = 0.01
#: A peak must rise this far above the lower of its bases (half power).
MIN_PEAK_PROMINENCE_DB = 3.0
#: The local floor: medians over blocks of 1/FLOOR_BLOCKS of the searched lines,
#: the higher of the lowest of the FLOOR_REACH blocks on each side (a broad
#: resonance does not raise its own floor, a slope does not lower it).
FLOOR_BLOCKS = 40
FLOOR_REACH = 4




def interpolate_peak(freq: np.ndarray, values: np.ndarray, k: int) -> tuple[float, float]:
    """Sub-bin frequency and level of a peak at bin ``k``.

    Parabola through ``log(values[k-1:k+2])``; returns ``(freq, value)``.
    At the first or last bin the bin itself is returned.
    """
    if k <= 0 or k >= values.size - 1:
        return float(freq[k]), float(values[k])
    a, b, c = np.log(np.maximum(values[k - 1:k + 2], np.finfo(float).tiny))
    den = a - 2.0 * b + c
    if den >= 0:  # not a strict maximum (flat top): keep the bin
        return float(freq[k]), float(values[k])
    delta = 0.5 * (a - c) / den
    df = float(freq[k + 1] - freq[k])
    return float(freq[k] + delta * df), float(np.exp(b - 0.25 * (a - c) * delta))


def natural_frequency_from_peak(freq_hz: Any, zeta: Any, response: str = "displacement"
                                ) -> np.ndarray | float:
    """Natural frequency from a PSD (resonant) peak frequency and the damping ratio.

    Parameters
    ----------
    freq_hz : float or array_like
        Peak frequency of the response PSD under flat broadband excitation.
    zeta : float or array_like
        Damping ratio (not percent), below ``1/sqrt(2)``.
    response : {"displacement", "velocity", "acceleration"}
        Quantity whose PSD was peaked.

    Examples
    --------
    >>> round(natural_frequency_from_peak(9.89949, 0.1, "displacement"), 3)
    10.0
    """
    from ..core import check_option

    check_option("response", response, RESPONSES)
    f = np.asarray(freq_hz, dtype=float)
    z = np.asarray(zeta, dtype=float)
    if np.any(z < 0) or np.any(z >= 1 / np.sqrt(2)):
        raise ParameterError(f"invalid zeta {zeta!r}: expected a ratio in [0, 0.707) (no resonant peak above)")
    s = np.sqrt(1.0 - 2.0 * z * z)
    fn = f / s if response == "displacement" else (f * s if response == "acceleration" else f)
    return float(fn) if fn.ndim == 0 else fn


@dataclass(eq=False)
class PeakResult(Result):
    """The most prominent PSD peaks of one channel, sorted by frequency.

    Attributes
    ----------
    channel : str
    freq_hz : ndarray
        Interpolated peak frequencies (resonant frequencies, see ``which``).
    psd : ndarray
        Interpolated PSD level at each peak (unit^2/Hz).
    prominence_db : ndarray
        Prominence of each peak in the log-PSD (dB, 10 log10).
    bin_hz : ndarray
        Frequency of the peak bin before interpolation.
    freq_std_hz : ndarray
        1-sigma uncertainty of each frequency from the PSD's random error
        (NaN where the PSD carries no averaging, e.g. an analytic spectrum).
    resolution_hz : float
        Bin spacing of the PSD.
    which : str
        ``"resonant (PSD peak)"``.
    unit : str
        Channel unit.
    params : dict
        count, fmin, fmax and the PSD parameters.
    spectrum : Spectrum or None
        The PSD the peaks were found in (for plotting).
    run : str
        Run id, where known.
    """

    channel: str
    freq_hz: np.ndarray
    psd: np.ndarray
    prominence_db: np.ndarray
    bin_hz: np.ndarray
    resolution_hz: float
    freq_std_hz: np.ndarray | None = None
    which: str = PEAK_KIND
    unit: str = ""
    params: dict = field(default_factory=dict)
    spectrum: Spectrum | None = None
    run: str = ""
    provenance: Provenance = field(default_factory=Provenance)
    floor_psd: np.ndarray | None = None
    excess_db: np.ndarray | None = None
    p_value: np.ndarray | None = None
    warnings: list = field(default_factory=list)
    checks: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.freq_hz = np.asarray(self.freq_hz, dtype=float)
        nan = np.full(self.freq_hz.shape, np.nan)
        if self.freq_std_hz is None:
            self.freq_std_hz = nan
        for name in ("floor_psd", "excess_db", "p_value"):
            v = getattr(self, name)
            setattr(self, name, nan.copy() if v is None else np.asarray(v, dtype=float))

    def __len__(self) -> int:
        return int(np.size(self.freq_hz))

    def natural_frequencies(self, zeta: Any, response: str = "displacement") -> np.ndarray:
        """Peak frequencies converted to natural frequencies; see :func:`natural_frequency_from_peak`."""
        return np.atleast_1d(natural_frequency_from_peak(self.freq_hz, zeta, response))

    def to_records(self) -> list[dict]:
        """One dict per peak: ``freq_hz``, ``psd``, ``prominence`` (dB),
        ``freq_std_hz`` (None where unknown), ``which``."""
        def num(v):
            return float(v) if np.isfinite(v) else None

        return [
            {"freq_hz": float(f), "psd": float(p), "prominence": float(pr),
             "freq_std_hz": num(sd), "which": self.which, "floor_psd": num(fl),
             "significance_db": num(ex), "p_value": num(pv)}
            for f, p, pr, sd, fl, ex, pv in zip(self.freq_hz, self.psd, self.prominence_db,
                                                self.freq_std_hz, self.floor_psd,
                                                self.excess_db, self.p_value)
        ]

    def summary(self) -> dict:
        """The JSON summary ``sysid peaks --json`` prints: ``channel``, ``peaks``
        (sorted by frequency, each ``{freq_hz, psd, prominence, which, floor_psd,
        significance_db, p_value}``), ``warnings``, ``notes``, ``checks``,
        ``which``, ``unit``, ``resolution_hz``, ``params``."""
        return {
            "channel": self.channel, "peaks": self.to_records(), "which": self.which,
            "unit": self.unit, "resolution_hz": self.resolution_hz,
            "kind_detected": self.params.get("kind_detected"), "params": self.params,
            "warnings": list(self.warnings), "notes": list(self.params.get("notes", ())),
            "checks": list(self.checks),
        }

    @property
    def psd_unit(self) -> str:
        """Unit of ``psd``: ``(m/s^2)^2/Hz`` for a channel in ``m/s^2``."""
        return power_unit(self.unit)

    def to_pandas(self):
        """One row per peak: freq_hz, psd, prominence_db, bin_hz."""
        import pandas as pd

        df = pd.DataFrame({"freq_hz": self.freq_hz, "freq_std_hz": self.freq_std_hz,
                           "psd": self.psd,
                           "prominence_db": self.prominence_db, "bin_hz": self.bin_hz})
        df.attrs.update({"channel": self.channel, "which": self.which, "unit": self.unit,
                         "resolution_hz": self.resolution_hz, "params": self.params})
        return df

    def plot(self, ax: Any = None, **kwargs: Any):
        """PSD with the peaks marked; see :func:`sysid.plot.spectrum.plot_spectrum`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.spectrum import plot_peaks, plot_spectrum

        if self.spectrum is not None:
            return plot_spectrum(self.spectrum, self.channel, ax=ax, peaks=self, **kwargs)
        return plot_peaks(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {"peaks": len(self), "which": self.which,
                                "resolution (Hz)": self.resolution_hz}
        for k, (f, p) in enumerate(zip(self.freq_hz, self.psd)):
            rows[f"peak {k}"] = f"{f:.5g} Hz, {p:.4g} {self.psd_unit}"
        return summary_html(f"PSD peaks of {self.channel}", rows)

    def __repr__(self) -> str:
        fs = ", ".join(f"{f:.4g}" for f in self.freq_hz)
        return f"<PeakResult {self.channel}: {len(self)} peaks at [{fs}] Hz ({self.which})>"


def psd_peaks(source: Record | Spectrum, channel: str | None = None, *, count: int = 5,
              fmin: float | None = None, fmax: float | None = None,
              min_prominence_db: float = 0.0, alpha: float | None = PEAK_ALPHA,
              **psd_kwargs: Any) -> PeakResult:
    """The PSD peaks of a channel in a band that stand out of its noise, at most ``count``.

    By default (``alpha``) only peaks significant against the local noise
    floor are kept, the ``count`` highest above it (see
    :func:`spectral_peaks`); ``alpha=None`` keeps the ``count`` most
    prominent, significant or not. Where the record has an input (a channel
    of role input, or the sweeping channel) each peak is checked against the
    FRF peak (``checks``; a warning where they differ).

    Peaks are found with ``scipy.signal.find_peaks`` on the log-PSD (so a
    weak mode 20 dB above its surroundings counts as much as a strong
    one), the ``count`` largest prominences are kept and returned sorted
    by frequency, each located to a fraction of a bin by
    :func:`interpolate_peak` (3-line parabola on the log-PSD) for sweeps
    and clean spectra, or by a least-squares parabola over the half-power
    top for random-type PSDs, whose 1/sqrt(n_d) line noise also gives
    each frequency's standard deviation (``freq_std_hz``); see
    :func:`spectral_peaks`. The frequency is the resonant frequency of
    the measured quantity (see the module docstring).

    Parameters
    ----------
    source : Record or Spectrum
        A Record is first turned into a PSD by :func:`sysid.estimate.spectral.psd`
        with ``psd_kwargs`` (nperseg, window, overlap, ...).
    channel : str, optional
        Needed when the source has several channels.
    count : int
        Number of peaks to return (fewer if fewer exist).
    fmin, fmax : float, optional
        Band searched (Hz, within 0..fs/2).
    min_prominence_db : float
        Ignore peaks less prominent than this.

    Returns
    -------
    PeakResult

    Examples
    --------
    >>> import numpy as np, scipy.signal as ss, sysid
    >>> rng = np.random.default_rng(0)
    >>> b, a = ss.iirpeak(12.5, Q=30, fs=100.0)
    >>> y = ss.lfilter(b, a, rng.standard_normal(60000))
    >>> rec = sysid.Record(y[:, None], fs=100.0, channels=["y"])
    >>> pk = psd_peaks(rec, "y", count=1, nperseg=2048)
    >>> bool(abs(pk.freq_hz[0] - 12.5) < 0.05)
    True
    """
    if isinstance(count, bool) or int(count) != count or count < 1:
        raise ParameterError(f"invalid count {count!r}: expected a positive integer")
    count = int(count)
    if isinstance(source, Record):
        if channel is None:
            if source.n_channels != 1:
                raise ParameterError(
                    f"record has {source.n_channels} channels ({', '.join(source.names)}); name one"
                )
            channel = source.names[0]
        source.index(channel)
        spec = psd(source, [channel], **psd_kwargs)
        run = source.id
    elif isinstance(source, Spectrum):
        if psd_kwargs:
            raise ParameterError(
                f"PSD options {sorted(psd_kwargs)} given with a ready Spectrum; pass a Record instead"
            )
        if channel is None:
            if len(source.channels) != 1:
                raise ParameterError(
                    f"spectrum has {len(source.channels)} channels "
                    f"({', '.join(source.channels)}); name one"
                )
            channel = source.channels[0]
        spec = source
        run = ""
    else:
        raise ParameterError(
            f"psd_peaks needs a Record or a Spectrum, got {type(source).__name__}"
        )
    p = spec.of(channel)
    f = spec.freq
    fs = float(spec.params.get("fs", 2 * f[-1]))
    band_rule = "given" if fmin is not None or fmax is not None else "0..fs/2"
    sweep_by = None
    if fmin is None and fmax is None and isinstance(source, Record) and spec.params.get("sweep"):
        # a sweep excites only its band: peaks outside it are noise or mains
        fmin, fmax, by = _sweep_band(source, spec.params["sweep"])
        sweep_by = by
        band_rule = (f"swept band of {by!r} (the widest sweep), within its excited band "
                     f"({EXCITED_DB:g} dB of its maximum)")
    lo, hi = check_band(fmin, fmax, fs)
    inband = np.flatnonzero((f >= lo) & (f <= hi))
    if spec.params.get("detrend", "constant") is not False:
        # Detrending empties the DC line, so the first lines would rise to
        # a spurious "peak": search from the second line above 0 Hz up (the
        # first searched line is an edge and cannot itself be a peak).
        inband = inband[f[inband] > 1.5 * (f[1] - f[0])]
    unit = spec.units[spec.channels.index(channel)]
    band = f"{lo:g}..{hi:g} Hz"
    if inband.size < 3:
        raise ParameterError(
            f"band {band} holds {inband.size} PSD lines of channel {channel!r} "
            f"(resolution {f[1] - f[0]:g} Hz); expected at least 3 — widen it"
        )
    if not np.any(p[inband] > 0):
        raise EstimationError(f"channel {channel!r} has no power in {band}; no peak to find")
    # Random error of a Welch PSD line: 1/sqrt(n_d), 4.34/sqrt(n_d) dB. A
    # sweep's PSD is deterministic (its ripple is not that random error),
    # so sweeps keep the 3-line parabola.
    n_d = spec.params.get("n_averages_effective") or spec.params.get("n_averages")
    random_psd = n_d and spec.params.get("kind") != "sweep"
    noise_db = 10.0 * np.log10(np.e) / np.sqrt(float(n_d)) if random_psd else 0.0
    n_avg = float(n_d) if n_d else 1.0
    found = spectral_peaks(f, p, inband, count=count, min_prominence_db=min_prominence_db,
                           noise_db=noise_db, alpha=alpha, n_averages=n_avg,
                           line_correlation=spec.params.get("line_correlation", ()))
    if found["n_found"] == 0:
        raise EstimationError(
            f"no PSD peak of channel {channel!r} in {band} (the PSD is monotonic there)"
        )
    notes, warns = [], []
    if band_rule != "given":
        notes.append(f"band {lo:.4g}..{hi:.4g} Hz chosen by default: {band_rule}")
    if alpha is not None:
        thr = significance_threshold_db(inband.size, n_avg, alpha)
        notes.append(
            f"peaks kept: {found['n_significant']} of {found['n_found']} local maxima rise "
            f"{thr:.1f} dB above the local floor (false-alarm rate {alpha:g} over "
            f"{inband.size} lines, {n_avg:.3g} averages) and {MIN_PEAK_PROMINENCE_DB:g} dB "
            f"over their bases; the {len(found['freq_hz'])} highest above the floor are "
            f"listed (count {count} is a maximum)")
        if found["freq_hz"].size == 0:
            warns.append(f"no PSD peak of channel {channel!r} in {band} stands out of the "
                         f"local noise floor (false-alarm rate {alpha:g})")
    params = {"count": count, "fmin": lo, "fmax": hi, "band_rule": band_rule,
              "min_prominence_db": min_prominence_db, "alpha": alpha,
              "n_found": found["n_found"], "n_significant": found["n_significant"],
              "psd": dict(spec.params), "kind_detected": spec.params.get("kind_detected"),
              "sweep_channel": sweep_by, "notes": notes}
    res = PeakResult(
        channel=channel, freq_hz=found["freq_hz"], psd=found["value"],
        prominence_db=found["prominence_db"], bin_hz=found["bin_hz"],
        freq_std_hz=found["freq_std_hz"],
        resolution_hz=float(f[1] - f[0]),
        unit=unit, params=params, spectrum=spec, run=run,
        provenance=spec.provenance, floor_psd=found["floor"],
        excess_db=found["excess_db"], p_value=found["p_value"], warnings=warns,
    )
    if isinstance(source, Record):
        _check_against_frf(res, source, psd_kwargs)
    return res


def _check_against_frf(res: "PeakResult", record: Record, welch: dict) -> None:
    """PSD peak <-> FRF peak where the record has an input: each PSD peak
    against the nearest local maximum of ``|H(input -> channel)|``."""
    from .spectral import frf

    inputs = [n for n in record.by_role("input") if n != res.channel]
    if not inputs and res.params.get("sweep_channel") not in (None, res.channel):
        inputs = [res.params["sweep_channel"]]
    if not inputs or not len(res):
        return
    if len(inputs) > 1:  # the input that moves: a logged surface held still is only its noise
        inputs.sort(key=lambda n: -float(np.nanstd(record[n])))
    try:
        h = frf(record, inputs[0], res.channel, fmin=res.params["fmin"],
                fmax=res.params["fmax"], **welch)
    except Exception:  # noqa: BLE001 - the check is optional: no FRF, no check
        return
    mag = np.abs(h.pair(res.channel, inputs[0]))
    from scipy.signal import find_peaks

    kk, _ = find_peaks(mag)
    if not kk.size:
        return
    bin_hz = res.resolution_hz
    moved = []
    for fp, sd in zip(res.freq_hz, res.freq_std_hz):
        near = kk[np.abs(h.freq[kk] - fp) <= 0.05 * fp]
        if not near.size:
            continue  # no FRF peak near it: nothing to compare
        j = near[np.argmax(mag[near])]             # the highest |H| within 5 %
        fh, _ = interpolate_peak(h.freq, mag ** 2, int(j))
        sx = float(sd) if np.isfinite(sd) else 0.0
        tol = max(1.96 * sx, 0.5 * bin_hz)
        ok = bool(abs(fp - fh) <= tol)
        res.checks.append({"check": "PSD peak vs FRF peak", "quantity": "freq_hz",
                           "value": float(fp), "std": sx if sx else None, "other": float(fh),
                           "other_std": None, "agrees": ok,
                           "threshold": f"1.96 sigma or half a PSD line ({0.5 * bin_hz:.3g} Hz)"})
        if not ok:
            moved.append(f"{fp:.4g} Hz (FRF peak {fh:.4g} Hz, {100 * (fp / fh - 1):+.2f} %)")
    if moved:
        res.warnings.append(
            f"PSD peaks of {res.channel!r} are response peaks, not resonances: "
            f"{', '.join(moved)} against |H| from {inputs[0]!r} (the input's spectrum is not "
            "flat there); use the FRF peaks for resonances")


def _sweep_band(record: Record, sweep: dict) -> tuple[float, float, str]:
    """The excited band of the record's widest sweep (the input sweeps the
    whole band; a response follows it mostly near its modes): where that
    channel's full-record spectrum is within ``EXCITED_DB`` of its maximum."""
    from .spectral import detect_sweep, excited_band

    best = (sweep["fmax"] - sweep["fmin"], sweep["channel"], sweep)
    for name in record.names:
        if name == sweep["channel"]:
            continue
        d = detect_sweep(record[name], record.fs)
        if d is not None and d["fmax"] - d["fmin"] > best[0]:
            best = (d["fmax"] - d["fmin"], name, d)
    u = record[best[1]]
    g = np.abs(np.fft.rfft(u - u.mean())) ** 2
    f = np.fft.rfftfreq(u.size, 1.0 / record.fs)
    lo, hi = excited_band(f[1:], g[1:])
    # the leakage of the sweep's ends reaches past the frequencies it visits
    sw = best[2]
    s_lo, s_hi = sw.get("swept_fmin", sw["fmin"]), sw.get("swept_fmax", sw["fmax"])
    if max(lo, s_lo) < min(hi, s_hi):
        lo, hi = max(lo, s_lo), min(hi, s_hi)
    return lo, hi, best[1]


def local_floor_db(logp: np.ndarray) -> np.ndarray:
    """The local noise floor of a log-spectrum (dB), one value per line.

    Medians over blocks of ``len / FLOOR_BLOCKS`` lines (at least 8); at each
    block the higher of the lowest block medians within ``FLOOR_REACH`` blocks
    on its left and on its right (a peak must stand over both sides, as a
    prominence, but measured on medians so a noisy line cannot deepen it),
    interpolated between block centres.
    """
    n = logp.size
    b = max(8, n // FLOOR_BLOCKS)
    nb = int(np.ceil(n / b))
    med = np.array([np.median(logp[i * b:(i + 1) * b]) for i in range(nb)])
    low = np.empty(nb)
    for i in range(nb):
        left = med[max(0, i - FLOOR_REACH):i]
        right = med[i + 1:i + 1 + FLOOR_REACH]
        sides = [v.min() for v in (left, right) if v.size]
        # the higher of the two sides' lowest blocks: a peak must stand over both
        # (a broad one does, a ripple on a skirt does not)
        low[i] = min(max(sides), med[i]) if sides else med[i]
    centre = np.minimum((np.arange(nb) + 0.5) * b, n - 1)
    return np.interp(np.arange(n), centre, low)


def significance_threshold_db(n_lines: int, n_averages: float, alpha: float = PEAK_ALPHA
                              ) -> float:
    """Level above the local median floor (dB) that a noise line of a Welch
    spectrum of ``n_averages`` exceeds with probability ``alpha / n_lines``
    (chi-square with ``2 n_averages`` degrees of freedom; Bonferroni over lines)."""
    from scipy.stats import chi2

    dof = 2.0 * max(float(n_averages), 1.0)
    return float(10.0 * np.log10(chi2.isf(alpha / max(n_lines, 1), dof) / chi2.median(dof)))


def _p_value(excess_db: np.ndarray, n_lines: int, n_averages: float) -> np.ndarray:
    from scipy.stats import chi2

    dof = 2.0 * max(float(n_averages), 1.0)
    ratio = 10.0 ** (np.asarray(excess_db) / 10.0) * chi2.median(dof)
    return np.minimum(1.0, n_lines * chi2.sf(ratio, dof))


def spectral_peaks(freq: np.ndarray, power: np.ndarray, lines: np.ndarray | None = None, *,
                   count: int = 5, min_prominence_db: float = 0.0,
                   noise_db: float = 0.0, alpha: float | None = None,
                   n_averages: float = 1.0, line_correlation: Sequence[float] = ()) -> dict:
    """The ``count`` most prominent peaks of a power-like spectrum (PSD, ``|H|**2``).

    Parameters
    ----------
    freq : ndarray (F,)
    power : ndarray (F,)
        Non-negative spectrum; prominence is measured on ``10 log10(power)``.
    lines : ndarray of int, optional
        Indices of the contiguous lines to search (default: all).
    count : int
    min_prominence_db : float
    alpha : float, optional
        Keep only the peaks significant at this family-wise false-alarm rate
        against the local floor (:func:`local_floor_db`,
        :func:`significance_threshold_db`) that also rise
        ``MIN_PEAK_PROMINENCE_DB`` over their bases, ranked by their level
        above the floor (``count`` is then a maximum). None: the ``count``
        most prominent, significant or not.
    n_averages : float
        Effective averages of the spectrum (1 for a single FFT or one of unknown making).
    noise_db : float
        Standard deviation of one line's level in dB (random error of a
        Welch PSD: ``4.34 / sqrt(n_d)``). Zero (a clean spectrum): the
        3-line parabola of :func:`interpolate_peak`. Otherwise the parabola
        is a least-squares fit over the peak's half-power (-3 dB) top
        (located on a smoothed log-PSD, at least 4 lines), so the random
        ripple of a finely resolved peak does not pull it off, and the
        fit's covariance gives the frequency's standard deviation.
    line_correlation : sequence of float
        Correlation of the line errors with the 1st, 2nd, ... neighbour (a window's
        lines share its spectral lobe: Hann 0.44, 0.03); the fit's covariance is then
        the sandwich over that correlation, not that of independent lines.

    Returns
    -------
    dict
        ``freq_hz``, ``value`` (interpolated), ``freq_std_hz`` (1-sigma from
        the line noise; NaN for the 3-line parabola), ``prominence_db``, ``bin_hz``
        (arrays sorted by frequency) and ``n_found`` (peaks before the cut).
    """
    from scipy.signal import find_peaks

    freq = np.asarray(freq, dtype=float)
    power = np.asarray(power, dtype=float)
    lines = np.arange(freq.size) if lines is None else np.asarray(lines)
    seg = power[lines]
    logp = 10.0 * np.log10(np.maximum(seg, max(float(np.max(seg)), 1e-300) * 1e-30))
    idx, props = find_peaks(logp, prominence=max(float(min_prominence_db), 0.0))
    floor = local_floor_db(logp)
    excess = logp[idx] - floor[idx]
    pval = _p_value(excess, seg.size, n_averages)
    if alpha is None:
        cand = np.arange(idx.size)
        best = cand[np.argsort(props["prominences"])[::-1][:count]]
    else:
        thr = significance_threshold_db(seg.size, n_averages, alpha)
        cand = np.flatnonzero((excess > thr)
                              & (props["prominences"] >= MIN_PEAK_PROMINENCE_DB))
        if noise_db > 0:
            cand = _tops_only(logp, idx, cand, excess, props, noise_db)
        best = cand[np.argsort(excess[cand])[::-1][:count]]
    order = best[np.argsort(idx[best])]
    kk = lines[idx[order]]
    interp = []
    for n, j, k in zip(order, idx[order], kk):
        bases = (int(props["left_bases"][n]), int(props["right_bases"][n]))
        fit = (_fit_peak_top(freq, logp, lines, int(j), float(noise_db), bases,
                             line_correlation)
               if noise_db > 0 else None)
        if fit is None:
            fit = (*interpolate_peak(freq, power, int(k)), float("nan"))
        interp.append(fit)
    return {
        "freq_hz": np.array([v[0] for v in interp], dtype=float),
        "value": np.array([v[1] for v in interp], dtype=float),
        "freq_std_hz": np.array([v[2] for v in interp], dtype=float),
        "prominence_db": np.asarray(props["prominences"][order], dtype=float),
        "bin_hz": freq[kk].astype(float),
        "n_found": int(idx.size),
        "n_significant": int(cand.size),
        "floor": 10.0 ** (floor[idx[order]] / 10.0),
        "excess_db": np.asarray(excess[order], dtype=float),
        "p_value": np.asarray(pval[order], dtype=float),
    }


def _tops_only(logp: np.ndarray, idx: np.ndarray, cand: np.ndarray, excess: np.ndarray,
               props: dict, noise_db: float) -> np.ndarray:
    """Of the candidate maxima of a noisy (Welch) log-PSD, those that are the top
    of a peak on the log-PSD smoothed below 0.5 dB of ripple, one per top."""
    from scipy.ndimage import uniform_filter1d

    m = int(np.ceil((noise_db / 0.5) ** 2)) | 1
    smooth = uniform_filter1d(logp, m, mode="nearest") if m > 1 else logp
    from scipy.signal import peak_prominences

    tops: dict[int, int] = {}
    for c in cand:
        bases = (int(props["left_bases"][c]), int(props["right_bases"][c]))
        # the candidate's peak on the smoothed spectrum: its highest point
        # between the candidate's bases (a ripple's bases are close, a peak's wide)
        top = bases[0] + int(np.argmax(smooth[bases[0]:bases[1] + 1]))
        if not 0 < top < smooth.size - 1 or max(smooth[top - 1], smooth[top + 1]) > smooth[top]:
            continue  # the smoothed spectrum only rises to an edge there: no top
        # a separate peak stands half power over the dips that part it from
        # higher ones on the smoothed spectrum too (a ripple on a skirt does not)
        if peak_prominences(smooth, [top])[0][0] < MIN_PEAK_PROMINENCE_DB:
            continue
        if top not in tops or excess[c] > excess[tops[top]]:
            tops[top] = int(c)
    return np.array(sorted(tops.values()), dtype=int)


def _fit_peak_top(freq: np.ndarray, logp: np.ndarray, lines: np.ndarray, j: int,
                  noise_db: float, bases: tuple[int, int], line_correlation: Sequence[float] = ()
                  ) -> tuple[float, float, float] | None:
    """Least-squares parabola over the half-power top of a noisy peak.

    The top is found on a moving average of the log-PSD (enough lines to
    bring the ripple below 0.5 dB) so one noisy line cannot narrow it; the
    parabola is fitted to the raw lines in it. Returns ``(freq, level,
    freq_std_hz)`` with ``freq_std_hz`` from the fit's covariance, ``noise_db``
    per line; None when the top has fewer than 4 lines.
    """
    from scipy.ndimage import uniform_filter1d

    m = int(np.ceil((noise_db / 0.5) ** 2)) | 1
    smooth = uniform_filter1d(logp, m, mode="nearest") if m > 1 else logp
    js = j
    while 0 < js < smooth.size - 1 and max(smooth[js - 1], smooth[js + 1]) > smooth[js]:
        js = js - 1 if smooth[js - 1] > smooth[js + 1] else js + 1
        if not (bases[0] <= js <= bases[1]):
            return None  # a ripple on a skirt, not the top of a peak
    floor = smooth[js] - 3.0
    lo = js
    while lo > 0 and smooth[lo - 1] >= floor:
        lo -= 1
    hi = js
    while hi < smooth.size - 1 and smooth[hi + 1] >= floor:
        hi += 1
    if hi - lo + 1 < 4:
        return None
    if m > 1 and hi - lo + 1 <= m + 2:
        # the smoothed top is no wider than the smoothing itself: the peak is
        # narrower than the averaging can follow (not resolved), and a parabola
        # over the smoothed skirts would be pulled off it; the caller then
        # interpolates the highest lines instead
        return None
    top = np.arange(lo, hi + 1)
    f0 = freq[lines[js]]
    x = freq[lines[top]] - f0
    X = np.vander(x, 3)                                   # columns x^2, x, 1
    coef, *_ = np.linalg.lstsq(X, logp[top], rcond=None)
    c2, c1, c0 = coef
    if c2 >= 0:
        return None
    xv = -c1 / (2.0 * c2)
    if not (x[0] <= xv <= x[-1]) or not (freq[lines[bases[0]]] < f0 + xv < freq[lines[bases[1]]]):
        return None
    xtx_inv = np.linalg.inv(X.T @ X)
    rho = np.zeros(top.size)
    rho[0] = 1.0
    r = np.asarray(line_correlation, dtype=float)[:top.size - 1]
    rho[1:1 + r.size] = r
    corr = rho[np.abs(np.subtract.outer(np.arange(top.size), np.arange(top.size)))]
    cov = noise_db ** 2 * xtx_inv @ X.T @ corr @ X @ xtx_inv
    g = np.array([c1 / (2.0 * c2 * c2), -1.0 / (2.0 * c2), 0.0])
    std = float(np.sqrt(max(g @ cov @ g, 0.0)))
    level_db = c0 - c1 * c1 / (4.0 * c2)
    return float(f0 + xv), float(10.0 ** (level_db / 10.0)), std


@dataclass(eq=False)
class PeakStats:
    """PSD peaks matched across runs: mean, standard deviation and count.

    Attributes
    ----------
    channel : str
    rows : list of dict
        One per matched peak, sorted by frequency: ``freq_hz`` (mean),
        ``freq_std_hz`` (sample std, ddof=1; NaN when seen in one run
        only), ``count`` (runs showing it), ``runs`` (their ids),
        ``freq_each`` (per run), ``psd_mean``.
    n_runs : int
    which : str
    params : dict
    results : list of PeakResult
    """

    channel: str
    rows: list[dict]
    n_runs: int
    which: str = PEAK_KIND
    params: dict = field(default_factory=dict)
    results: list = field(default_factory=list)

    @property
    def freq_hz(self) -> np.ndarray:
        return np.array([r["freq_hz"] for r in self.rows])

    @property
    def freq_std_hz(self) -> np.ndarray:
        return np.array([r["freq_std_hz"] for r in self.rows])

    @property
    def count(self) -> np.ndarray:
        return np.array([r["count"] for r in self.rows], dtype=int)

    def summary(self) -> dict:
        """JSON-ready summary: ``channel``, ``n_runs``, ``which``, ``peaks`` (one per
        matched peak: ``freq_hz``, ``freq_std_hz`` (None where unknown), ``count``,
        ``runs``, ``freq_each``, ``psd_mean``), ``params``."""
        def num(v):
            return None if isinstance(v, float) and not np.isfinite(v) else v

        return {"channel": self.channel, "n_runs": self.n_runs, "which": self.which,
                "peaks": [{k: (num(v) if k != "freq_each" else [float(x) for x in v])
                           for k, v in r.items()} for r in self.rows],
                "params": self.params}

    def to_pandas(self):
        """One row per matched peak: freq_hz, freq_std_hz, count, runs, psd_mean."""
        import pandas as pd

        df = pd.DataFrame([{k: (", ".join(v) if k == "runs" else v)
                            for k, v in r.items() if k != "freq_each"} for r in self.rows])
        df.attrs.update({"channel": self.channel, "n_runs": self.n_runs, "which": self.which,
                         "params": self.params})
        return df

    def plot(self, ax: Any = None, **kwargs: Any):
        """Per-run peak frequencies and their mean +- std; see :func:`sysid.plot.spectrum.plot_peak_stats`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.spectrum import plot_peak_stats

        return plot_peak_stats(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows = {f"{r['freq_hz']:.5g} Hz": f"± {r['freq_std_hz']:.2g} Hz, {r['count']} of "
                f"{self.n_runs} runs" for r in self.rows}
        return summary_html(f"PSD peaks of {self.channel} across {self.n_runs} runs", rows)


def peaks_across(items: Sequence[Record | Spectrum | PeakResult], channel: str | None = None, *,
                 count: int = 5, fmin: float | None = None, fmax: float | None = None,
                 rel_tol: float = 0.05, labels: Sequence[str] | None = None,
                 **psd_kwargs: Any) -> PeakStats:
    """Match PSD peaks across runs and give their statistics.

    Every run's peaks come from :func:`psd_peaks` (Records and Spectra) or
    are taken as given (PeakResult). All peaks are sorted by frequency and
    split into groups wherever two neighbours are more than ``rel_tol``
    apart (relative); a run with two peaks in one group keeps its more
    prominent one.

    Parameters
    ----------
    items : sequence of Record, Spectrum or PeakResult
    channel : str, optional
    count, fmin, fmax, psd_kwargs
        As in :func:`psd_peaks`.
    rel_tol : float
        Largest relative gap between peaks of one group (0.05 = 5%).
    labels : sequence of str, optional
        Run names (default: the Record ids, else ``run0, run1, ...``).

    Returns
    -------
    PeakStats
    """
    items = list(items)
    if not items:
        raise ParameterError("peaks_across needs at least one run; got none")
    if not (0 < float(rel_tol) < 1):
        raise ParameterError(f"invalid rel_tol {rel_tol!r}: expected a fraction in (0, 1)")
    if labels is not None and len(labels) != len(items):
        raise ParameterError(f"{len(labels)} labels for {len(items)} runs; expected one per run")
    results: list[PeakResult] = []
    for item in items:
        if isinstance(item, PeakResult):
            results.append(item)
        else:
            results.append(psd_peaks(item, channel, count=count, fmin=fmin, fmax=fmax,
                                     **psd_kwargs))
    names = list(labels) if labels is not None else [
        r.run or f"run{k}" for k, r in enumerate(results)]
    allp = sorted(
        (float(f), k, float(pr), float(p))
        for k, r in enumerate(results)
        for f, pr, p in zip(r.freq_hz, r.prominence_db, r.psd)
    )
    groups: list[list[tuple]] = []
    for pk in allp:
        if groups and pk[0] <= groups[-1][-1][0] * (1.0 + rel_tol):
            groups[-1].append(pk)
        else:
            groups.append([pk])
    rows = []
    for g in groups:
        per_run: dict[int, tuple] = {}
        for pk in g:
            if pk[1] not in per_run or pk[2] > per_run[pk[1]][2]:
                per_run[pk[1]] = pk
        runs = sorted(per_run)
        fr = np.array([per_run[k][0] for k in runs])
        rows.append({
            "freq_hz": float(fr.mean()),
            "freq_std_hz": float(fr.std(ddof=1)) if fr.size > 1 else float("nan"),
            "count": int(fr.size),
            "runs": [names[k] for k in runs],
            "freq_each": [float(v) for v in fr],
            "psd_mean": float(np.mean([per_run[k][3] for k in runs])),
        })
    ch = channel or (results[0].channel if results else "")
    return PeakStats(channel=ch, rows=rows, n_runs=len(results),
                     params={"count": count, "fmin": fmin, "fmax": fmax, "rel_tol": rel_tol},
                     results=results)
