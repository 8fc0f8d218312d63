"""Welch-averaged spectra, cross-spectra and FRFs from one shared engine.

Every public function here goes through one private engine
(:func:`_welch_engine`, the idea of scipy's ``_spectral_helper``): the
arguments are validated once, the channels are cut into overlapping
segments with stride tricks (no copy), each segment of each channel is
detrended, windowed and transformed with **one** real FFT, and the auto-
and cross-spectra are accumulated block of segments by block of segments
(bounded memory) with one matrix product per block. The scaling is
scipy's ``scaling="density"``: ``1 / (fs * sum(w**2))``, one-sided with
every bin doubled except DC and (for even ``nperseg``) Nyquist, averaged
with the mean over segments, so :func:`cross_spectral_matrix` equals
``scipy.signal.csd`` / ``welch`` for the same parameters.

Conventions
-----------
``cross_spectral_matrix`` returns ``G[i, j] = csd(x[i], x[j])``, i.e. the
average of ``conj(X_i) * X_j`` (scipy's order). The FRF functions use the
matrix convention of Bendat & Piersol, ``S_yx = E[Y X^H]``, so
``Gyx[o, i] = csd(x_i, y_o)`` and ``Gxx[i, k] = csd(x_k, x_i)``; in that
convention ``H1 = Gyx Gxx^-1`` for any number of references.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..core import FRF, Provenance, Record, Spectrum, check_option, check_type
from ..errors import DataError, EstimationError, ParameterError
from .options import OptionSet

__all__ = [
    "ESTIMATORS",
    "Spectrum",
    "WelchOptions",
    "choose_nperseg",
    "detect_sweep",
    "excited_band",
    "record_kind",
    "cross_spectral_matrix",
    "frf_from_spectra",
    "multiple_coherence",
    "frf",
    "frf_arrays",
    "local_rational",
    "psd",
    "Spectrogram",
    "spectrogram",
]

#: FRF estimators: H1 (noise on the output), H2 (noise on the input),
#: Hv (total least squares, noise on both).
ESTIMATORS = ("H1", "H2", "Hv")
DETRENDS = ("constant", "linear", False)

#: Fewest averages the default segment length aims for, per test kind.
#: Broadband random-type data need averages for a low random error
#: (Bendat & Piersol: error ~ 1/sqrt(n_d)); a sweep excites each frequency
#: deterministically, so resolution is worth more than averages there.
MIN_AVERAGES = {"sweep": 3}
DEFAULT_MIN_AVERAGES = 8
#: Shortest default segment, in samples, before a record counts as short.
MIN_DEFAULT_NPERSEG = 256


# --------------------------------------------------------------------------
# parameter checks shared by every public function
# --------------------------------------------------------------------------

#: Cosine-sum coefficients of the common windows, computed here (DFT-even,
#: identical to ``scipy.signal.get_window``) so the engine does not pay for
#: importing scipy.signal; any other window goes through get_window.
_COSINE_WINDOWS = {
    "hann": (0.5, 0.5), "hanning": (0.5, 0.5),
    "hamming": (0.54, 0.46),
    "blackman": (0.42, 0.5, 0.08),
    "boxcar": (1.0,), "rect": (1.0,), "rectangular": (1.0,), "ones": (1.0,),
}


def _cosine_window(coefs: tuple, n: int) -> np.ndarray:
    fac = np.linspace(-np.pi, np.pi, n + 1)[:-1]
    w = np.zeros(n)
    for k, a in enumerate(coefs):
        w += a * np.cos(k * fac)
    return w


def _window_array(window: Any, nperseg: int) -> tuple[np.ndarray, str]:
    """Window samples and a printable name (scipy's DFT-even windows)."""
    if isinstance(window, str) and window.lower() in _COSINE_WINDOWS:
        return _cosine_window(_COSINE_WINDOWS[window.lower()], nperseg), window.lower()
    from scipy.signal import get_window

    if isinstance(window, (str, tuple)):
        try:
            win = get_window(window, nperseg)
        except (ValueError, TypeError) as e:
            raise ParameterError(
                f"invalid window {window!r}: not a scipy.signal.get_window window ({e})"
            ) from e
        name = window if isinstance(window, str) else ",".join(str(w) for w in window)
        return np.asarray(win, dtype=float), name
    win = np.asarray(window, dtype=float)
    if win.ndim != 1 or win.size != nperseg:
        raise ParameterError(
            f"window array has shape {win.shape}; expected ({nperseg},) to match nperseg"
        )
    if not np.all(np.isfinite(win)) or not np.any(win):
        raise ParameterError("window array must be finite and not all zero")
    return win, "custom"


def _noverlap(nperseg: int, overlap: float) -> int:
    overlap = float(overlap)
    if not (0.0 <= overlap < 1.0):
        raise ParameterError(f"invalid overlap {overlap!r}: expected a fraction in [0, 1)")
    nover = int(math.floor(overlap * nperseg))
    return min(nover, nperseg - 1)


def _n_segments(n: int, nperseg: int, noverlap: int) -> int:
    return (n - nperseg) // (nperseg - noverlap) + 1


def _largest_pow2(n: int) -> int:
    return 1 << (int(n).bit_length() - 1)


@dataclass(frozen=True)
class WelchOptions(OptionSet):
    """How a record is cut into Welch segments: the defaults and their checks, once.

    Parameters
    ----------
    nperseg : int, optional
        Segment length; default from :func:`choose_nperseg`.
    window : str, tuple or array_like
        Any ``scipy.signal.get_window`` window (DFT-even), or its samples.
    overlap : float
        Overlap fraction of consecutive segments (``noverlap = floor(overlap * nperseg)``).
    detrend : {"constant", "linear", False}
        Detrending of each segment (None means False).
    resolution : float, optional
        Target bin spacing in Hz (used when ``nperseg`` is not given).

    Examples
    --------
    >>> WelchOptions(nperseg=256).overlap
    0.5
    """

    nperseg: int | None = None
    window: Any = "hann"
    overlap: float = 0.5
    detrend: Any = "constant"
    resolution: float | None = None

    _caller = "psd"

    def __post_init__(self) -> None:
        if self.detrend is None:
            object.__setattr__(self, "detrend", False)
        check_option("detrend", self.detrend, DETRENDS)
        if self.nperseg is not None:
            if self.resolution is not None:
                raise ParameterError(
                    f"nperseg {self.nperseg} and resolution {self.resolution} both given; "
                    "expected one of them"
                )
            if isinstance(self.nperseg, bool) or int(self.nperseg) != self.nperseg:
                raise ParameterError(f"invalid nperseg {self.nperseg!r}: expected an integer")


def choose_nperseg(n_samples: int, fs: float, kind: str = "other",
                   overlap: float = WelchOptions.overlap, *, resolution: float | None = None
                   ) -> tuple[int, str]:
    """Segment length for Welch averaging, and the rule that chose it.

    Rules, in order:

    1. ``resolution`` given: ``nperseg = ceil(fs / resolution)`` (the bin
       spacing is then at most the requested one).
    2. Otherwise the largest power of two that still gives at least
       ``MIN_AVERAGES`` averages at ``overlap``: 3 for a ``"sweep"`` (a
       sweep excites each frequency deterministically, so resolution wins;
       a 60 s sweep gets 0.033-0.067 Hz bins, enough to place a 1.4 Hz
       mode to about 0.01 Hz after sub-bin interpolation), 8 for every
       other kind (random, gust, ...: averages set the random error).
    3. Short records, where rule 2 gives fewer than 256 samples: the
       largest power of two up to 256 that fits in the record (fewer
       averages; reported as ``"short record"``).

    Parameters
    ----------
    n_samples : int
    fs : float
        Sample rate in Hz.
    kind : str
        Test kind of the record (:data:`sysid.core.KINDS`).
    overlap : float
        Segment overlap fraction.
    resolution : float, optional
        Target bin spacing in Hz.

    Returns
    -------
    nperseg : int
    rule : str
        Human-readable statement of the rule applied (recorded in ``params``).

    Examples
    --------
    >>> choose_nperseg(6000, 100.0, "sweep")
    (2048, 'sweep: largest power of two giving >= 3 averages at 50% overlap')
    """
    n = int(n_samples)
    if resolution is not None:
        resolution = float(resolution)
        if not (np.isfinite(resolution) and resolution > 0):
            raise ParameterError(f"invalid resolution {resolution!r}: expected a positive number of Hz")
        nperseg = int(math.ceil(fs / resolution - 1e-9))
        return nperseg, f"resolution target {resolution:g} Hz: nperseg = ceil(fs / resolution)"
    if n < 16:
        raise DataError(f"record has {n} samples; at least 16 are needed for a spectrum")
    min_avg = MIN_AVERAGES.get(kind, DEFAULT_MIN_AVERAGES)
    nperseg = _largest_pow2(n)
    while nperseg > 2 and _n_segments(n, nperseg, _noverlap(nperseg, overlap)) < min_avg:
        nperseg //= 2
    pct = f"{100 * overlap:g}%"
    if nperseg < MIN_DEFAULT_NPERSEG:
        nperseg = min(MIN_DEFAULT_NPERSEG, _largest_pow2(n))
        return nperseg, (f"short record: largest power of two <= {MIN_DEFAULT_NPERSEG} that "
                         f"fits ({n} samples); fewer than {min_avg} averages")
    label = kind if kind in MIN_AVERAGES else f"{kind} (broadband)"
    return nperseg, f"{label}: largest power of two giving >= {min_avg} averages at {pct} overlap"


def check_band(fmin: float | None, fmax: float | None, fs: float) -> tuple[float, float]:
    nyq = fs / 2.0
    lo = 0.0 if fmin is None else float(fmin)
    hi = nyq if fmax is None else float(fmax)
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo < 0 or hi > nyq * (1 + 1e-12) or lo >= hi:
        raise ParameterError(
            f"band {lo:g}..{hi:g} Hz is outside 0..{nyq:g} Hz (fs/2) or empty; "
            "expected 0 <= fmin < fmax <= fs/2"
        )
    return lo, hi


#: Smallest |Spearman rho| between time and the short-time peak frequency
#: that makes a channel a sweep (a random or multisine input gives ~0).
SWEEP_MIN_RHO = 0.8
#: An input line counts as excited within this many dB of the input's maximum.
EXCITED_DB = 40.0
#: Fewest lines the excited band of a full-record sweep FRF must hold.
MIN_SWEEP_LINES = 16


def detect_sweep(x: Any, fs: float) -> dict | None:
    """Whether a signal is a sweep: its frequency moves monotonically through a band.

    The peak frequency of each window of a short-time spectrum (about 64
    windows of the record, Hann, 50% overlap, interpolated between bins)
    is followed over the windows that carry power (within 20 dB of the
    strongest); the signal is a sweep when that frequency rises or falls
    with time (``|Spearman rho| >= SWEEP_MIN_RHO``) over at least one bin.

    Parameters
    ----------
    x : array_like (n,)
    fs : float

    Returns
    -------
    dict or None
        None when not a sweep, else ``f_start``, ``f_end`` (Hz, peak
        frequency of the first and last powered windows), ``fmin``,
        ``fmax``, ``rho`` and ``direction`` (``"up"``/``"down"``).
    """
    from scipy.signal import spectrogram
    from scipy.stats import spearmanr

    x = np.asarray(x, dtype=float)
    n = x.size
    if n < 512 or not np.all(np.isfinite(x)):
        return None
    nper = max(64, _largest_pow2(max(n // 32, 64)))
    f, t_win, S = spectrogram(x, fs, window="hann", nperseg=nper, noverlap=nper // 2,
                              detrend="constant")
    if f.size < 4 or not np.any(S > 0):
        return None
    p = S.max(axis=0)
    keep = np.flatnonzero(p >= p.max() * 1e-2)
    if keep.size < 8 or np.median(np.argmax(S[:, keep], axis=0)) < 3:
        # a short or slow sweep stays in the lowest bins of short windows:
        # follow the analytic signal's phase instead
        return _sweep_from_phase(x, fs)
    L = np.log(np.maximum(S[:, keep], S.max() * 1e-30))
    k = np.clip(np.argmax(L, axis=0), 1, f.size - 2)
    j = np.arange(keep.size)
    a, b, c = L[k - 1, j], L[k, j], L[k + 1, j]
    den = a - 2.0 * b + c
    d = np.where(den < 0, 0.5 * (a - c) / np.where(den < 0, den, -1.0), 0.0)
    fk = f[k] + np.clip(d, -0.5, 0.5) * (f[1] - f[0])
    if np.ptp(fk) < (f[1] - f[0]):
        return None
    rho = float(spearmanr(np.arange(fk.size), fk)[0])
    if not (np.isfinite(rho) and abs(rho) >= SWEEP_MIN_RHO):
        return None
    # each window's frequency is the one at its centre: the sweep went on for
    # half a window (one hop) beyond the first and last powered windows
    hop_s = (nper // 2) / fs
    # (plus one bin: a window's peak is known to its bin), where the analytic
    # signal's frequency at the ends of the record says how far
    pad = abs(_sweep_rate(keep * hop_s, fk)) * hop_s + (f[1] - f[0])
    lo, hi = float(fk.min()), float(fk.max())
    rate = abs(_sweep_rate(keep * hop_s, fk))
    lo_e, hi_e = _edge_frequencies(x, fs)
    # where three half periods cannot tell an edge (the sweep moves more than 5 %
    # over them), the sweep's law fitted to the windows' frequencies (above three
    # bins) is followed to where the signal starts and stops; failing that, the
    # window's frequency -+ pad
    amp = np.abs(x - x.mean())
    on = np.flatnonzero(amp >= 0.1 * amp.max())
    reliable = fk > 3 * (f[1] - f[0])
    law = (_sweep_law_ends(t_win[keep][reliable], fk[reliable],
                           np.array([on[0], on[-1]], dtype=float) / fs)
           if on.size else None)
    law_lo, law_hi = (lo - pad, hi + pad) if law is None else sorted(law)
    lo_e = lo_e if np.isfinite(lo_e) and rate * 1.5 < 0.05 * lo_e ** 2 else law_lo
    # (a noise crossing shortens a half period: it can only raise the estimate,
    # so at the top a slow sweep's edge stays the last window's frequency)
    hi_e = hi if np.isfinite(hi_e) and rate * 1.5 < 0.05 * hi_e ** 2 else law_hi
    return {"f_start": float(fk[0]), "f_end": float(fk[-1]), "fmin": lo,
            "fmax": hi, "rho": rho, "direction": "up" if rho > 0 else "down",
            "swept_fmin": float(np.clip(lo_e, max(lo - pad, 0.0), lo)),
            "swept_fmax": float(np.clip(hi_e, hi, hi + pad))}


def _edge_frequencies(x: np.ndarray, fs: float) -> tuple[float, float]:
    """Lowest and highest frequency of a sweep at its two ends: from the median of
    the first and of the last three half periods (zero crossings) of the span that carries the signal
    (the analytic signal's envelope above 10 % of its maximum); NaN where too short."""
    from scipy.signal import hilbert

    xc = x - x.mean()
    amp = np.abs(hilbert(xc))
    on = np.flatnonzero(amp >= 0.1 * amp.max())
    if on.size < 100:
        return float("nan"), float("nan")
    sgn = np.signbit(xc[on[0]:on[-1] + 1])
    z = np.flatnonzero(sgn[1:] != sgn[:-1])
    if z.size < 12:
        return float("nan"), float("nan")
    half = np.diff(z) / fs                       # half periods, in time order
    # the first and last few half periods (noise crossings only shorten them,
    # which the caller's clip to the short-time band makes harmless)
    a, b = 0.5 / np.median(half[:3]), 0.5 / np.median(half[-3:])
    return float(min(a, b)), float(max(a, b))

def _sweep_rate(t: np.ndarray, f: np.ndarray) -> float:
    """Least-squares slope of frequency against time (Hz/s)."""
    t = np.asarray(t, dtype=float)
    tc = t - t.mean()
    den = float(np.dot(tc, tc))
    return float(np.dot(tc, f - f.mean()) / den) if den > 0 else 0.0


def _sweep_from_phase(x: np.ndarray, fs: float) -> dict | None:
    """:func:`detect_sweep` from the analytic signal's instantaneous frequency."""
    from scipy.ndimage import median_filter
    from scipy.signal import hilbert
    from scipy.stats import spearmanr

    z = hilbert(x - x.mean())
    amp = np.abs(z)
    inst = np.diff(np.unwrap(np.angle(z))) * fs / (2 * np.pi)
    m = max(3, x.size // 32) | 1
    smooth = median_filter(inst, m, mode="nearest")
    idx = np.linspace(m, x.size - 2 - m, 64).astype(int)
    powered = idx[amp[idx] >= 0.1 * amp.max()]
    if powered.size < 16:
        return None
    fk = smooth[powered]
    rho = float(spearmanr(np.arange(fk.size), fk)[0])
    lo, hi = float(np.percentile(fk, 2)), float(np.percentile(fk, 98))
    if not (np.isfinite(rho) and abs(rho) >= SWEEP_MIN_RHO and lo > 0 and hi > 1.5 * lo):
        return None
    # the median filter and the percentiles trim the ends: follow the sweep's law
    # (linear or exponential in time, whichever fits the instantaneous frequency
    # better) to the first and last samples that carry the signal
    on = np.flatnonzero(amp >= 0.1 * amp.max())
    t_ends = np.array([on[0], on[-1]], dtype=float) / fs
    # where the smoothed instantaneous frequency is trustworthy: three periods in
    # the median window, and a window away from where the signal starts and stops
    dense = np.arange(on[0] + m, on[-1] - m, max(1, m // 8))
    fd = smooth[dense] if dense.size else np.zeros(0)
    good = fd > 3.0 * fs / m
    edges = _sweep_law_ends(dense[good] / fs, fd[good], t_ends)
    if edges is None:
        pad = abs(_sweep_rate(powered / fs, fk)) * (m + 0.02 * x.size) / fs
        f_a, f_b = max(0.0, lo - pad), min(fs / 2, hi + pad)
    else:
        f_a, f_b = sorted(edges)
        f_a, f_b = max(0.0, f_a), min(fs / 2, f_b)
    return {"f_start": float(fk[0]), "f_end": float(fk[-1]), "fmin": lo, "fmax": hi,
            "rho": rho, "direction": "up" if rho > 0 else "down",
            "swept_fmin": float(f_a), "swept_fmax": float(f_b)}


def _sweep_law_ends(t: np.ndarray, f: np.ndarray, t_ends: np.ndarray):
    """The frequencies at ``t_ends`` of the straight line fitted to ``f(t)`` or to
    ``log f(t)`` (a linear or an exponential sweep), whichever leaves the smaller
    relative residual; None when neither describes the sweep to 10 %."""
    ok = f > 0
    if ok.sum() < 8:
        return None
    t, f = t[ok], f[ok]
    best = None
    for law in ("linear", "exponential"):
        y = f if law == "linear" else np.log(f)
        c = np.polyfit(t, y, 1)
        fit = np.polyval(c, t)
        model = fit if law == "linear" else np.exp(fit)
        err = float(np.median(np.abs(model / f - 1.0)))
        ends = np.polyval(c, t_ends)
        ends = ends if law == "linear" else np.exp(ends)
        if best is None or err < best[0]:
            best = (err, ends)
    if best[0] > 0.1:
        return None
    return float(best[1][0]), float(best[1][1])


def record_kind(record: Record, channels: Sequence[str] = ()) -> tuple[str, dict | None]:
    """The test kind to use for defaults, and the sweep found in the data.

    A record of kind ``"other"`` (unknown) is checked with
    :func:`detect_sweep`: its input-role channels first, then
    ``channels``, then the others; the first that sweeps makes it a
    ``"sweep"`` (a lightly damped response rings at its mode, so the
    record's input is the surer witness). A record
    that says ``"sweep"`` is checked the same way, so a run labelled a
    sweep whose input is not one (random data called sweep) keeps the
    Welch defaults. Returns ``(kind, sweep)`` with ``sweep`` the
    :func:`detect_sweep` dict plus ``channel`` (None when none sweeps).
    """
    if record.kind not in ("other", "sweep"):
        return record.kind, None
    names = list(dict.fromkeys([*record.by_role("input"), *channels, *record.names]))
    for name in names:
        found = detect_sweep(record.data[:, record.index(name)], record.fs)
        if found is not None:
            return "sweep", {**found, "channel": name}
    return record.kind, None


def _sweep_label(given: str, kind: str) -> str | None:
    """How a sweep's default segment rule is labelled (None: not a sweep)."""
    if kind != "sweep":
        return None
    return "sweep" if given == "sweep" else f"{given}, detected as a sweep"


def excited_band(freq: np.ndarray, gxx: np.ndarray, db: float = EXCITED_DB) -> tuple[float, float]:
    """The band where an input auto-spectrum is within ``db`` of its maximum.

    The spectrum is smoothed over about 0.2% of its lines first, so the
    ripple of a sweep's spectrum does not cut the band short; returns the
    edges of the contiguous run of lines above the threshold that holds
    the maximum.
    """
    from scipy.ndimage import uniform_filter1d

    g = np.asarray(gxx, dtype=float)
    m = max(1, g.size // 500) | 1
    gs = uniform_filter1d(g, m, mode="nearest") if m > 1 else g
    # the contiguous band around the maximum: mains lines and harmonics far
    # outside it do not stretch it
    above = gs >= gs.max() * 10.0 ** (-db / 10.0)
    k = int(np.argmax(gs))
    lo = k - int(np.argmin(above[k::-1])) + 1 if not above[:k + 1].all() else 0
    hi = k + int(np.argmin(above[k:])) - 1 if not above[k:].all() else g.size - 1
    return float(freq[lo]), float(freq[hi])


def _channel_rows(record: Record, idx: Sequence[int]) -> np.ndarray:
    """Channels ``idx`` as rows of a C-contiguous array, copying at most once."""
    if list(idx) == list(range(record.n_channels)) and record.data.flags.f_contiguous:
        return record.data.T  # Record stores channels column-major: a free view
    x = np.empty((len(idx), record.n_samples))
    for r, k in enumerate(idx):
        x[r] = record.data[:, k]
    return x


#: Largest sample magnitude the spectra take: squares, window sums and cross
#: products of larger values overflow float64 (about 1e308).
_MAX_SAMPLE = 1e100


def _check_finite(x: np.ndarray, names: Sequence[str], source: str = "") -> None:
    with np.errstate(over="ignore", invalid="ignore"):
        energy = np.einsum("...i,...i->...", x, x)
        if np.all(np.isfinite(energy)) and np.all(energy < _MAX_SAMPLE ** 2):
            return  # cheap pass (every |x| < MAX); anything else gets the exact check
    bad = ~np.isfinite(x)
    where = f" in {source}" if source else ""
    if bad.any():
        ch, row = np.argwhere(bad)[0]
        raise DataError(
            f"channel {names[ch]!r}{where}: sample {row + 1} is {x[ch, row]} "
            f"({int(bad.sum())} non-finite samples in all); expected finite samples "
            "(clean or cut the record first)"
        )
    big = np.abs(x) > _MAX_SAMPLE
    if big.any():  # finite, but its squares and products overflow in the spectra
        ch, row = np.argwhere(big)[0]
        raise DataError(
            f"channel {names[ch]!r}{where}: sample {row + 1} is {x[ch, row]:.3g}, beyond "
            f"{_MAX_SAMPLE:.0e}: spectra of it would overflow; rescale the channel "
            "(another unit) first")


@dataclass(frozen=True)
class _Setup:
    """Validated engine parameters."""

    fs: float
    nperseg: int
    noverlap: int
    win: np.ndarray
    window_name: str
    detrend: Any
    n_segments: int
    rule: str

    def params(self) -> dict:
        return {
            "fs": self.fs,
            "nperseg": self.nperseg,
            "noverlap": self.noverlap,
            "overlap": self.noverlap / self.nperseg,
            "window": self.window_name,
            "detrend": self.detrend,
            "n_averages": self.n_segments,
            "n_averages_effective": _effective_averages(self.win, self.nperseg - self.noverlap,
                                                        self.n_segments),
            "resolution_hz": self.fs / self.nperseg,
            # the window's equivalent noise bandwidth: what a line averages over
            "enbw_hz": float(self.fs * np.sum(self.win ** 2) / np.sum(self.win) ** 2),
            # correlation of neighbouring lines' errors (1, 2, 3 lines apart): the
            # window's shared lobe, |sum w^2 exp(-2j pi k t / N)|^2 / (sum w^2)^2
            "line_correlation": _line_correlation(self.win),
            "nperseg_rule": self.rule,
        }


def _line_correlation(win: np.ndarray, n: int = 3) -> list[float]:
    """Correlation of a windowed spectrum's line errors with its 1..n-th neighbour."""
    w2 = np.asarray(win, dtype=float) ** 2
    t = np.arange(w2.size)
    lobes = [abs(np.sum(w2 * np.exp(-2j * np.pi * k * t / w2.size))) for k in range(n + 1)]
    return [round(float((v / lobes[0]) ** 2), 6) for v in lobes[1:]]


def _setup(n: int, fs: float, opts: WelchOptions, kind: str = "other",
           sweep_psd: str | None = None) -> _Setup:
    """The segment length, overlap and window for ``n`` samples at ``fs`` (``opts`` is checked)."""
    fs = float(fs)
    if not (np.isfinite(fs) and fs > 0):
        raise ParameterError(f"invalid sample rate {fs!r}: expected a positive number of Hz")
    window, nperseg, overlap = opts.window, opts.nperseg, opts.overlap
    detrend, resolution = opts.detrend, opts.resolution
    if (sweep_psd is not None and nperseg is None and resolution is None and n >= 512
            and isinstance(window, str) and window.lower() in ("hann", "hanning")
            and overlap is not None and float(overlap) == 0.5):
        # A sweep's PSD maps time to frequency: Hann segments at 50% overlap
        # weigh the sweep by sum(w^2), which ripples, and tilt a broad peak
        # by up to 1.4% at 6% damping. The sine window's square (a Hann)
        # sums flat at 50% overlap, and 3 segments of n/2 cover the record.
        nperseg = (n // 2) & ~1
        window = "cosine"
        rule = (f"{sweep_psd}: 3 sine-window segments of n/2 at 50% overlap covering the "
                "whole record (the squared window sums flat, so every part of the sweep "
                "weighs alike)")
    elif nperseg is None:
        if not isinstance(window, (str, tuple)):
            nperseg, rule = int(np.asarray(window).size), "length of the window array"
        else:
            nperseg, rule = choose_nperseg(
                n, fs, kind, overlap if overlap is not None else WelchOptions.overlap,
                resolution=resolution)
    else:
        nperseg, rule = int(nperseg), "given"
    if nperseg < 2:
        raise ParameterError(f"invalid nperseg {nperseg}: expected at least 2 samples")
    if nperseg > n:
        raise ParameterError(
            f"nperseg {nperseg} ({nperseg / fs:g} s) is longer than the record "
            f"({n} samples, {n / fs:g} s); expected nperseg <= {n}"
        )
    noverlap = _noverlap(nperseg, overlap)
    win, name = _window_array(window, nperseg)
    return _Setup(fs, nperseg, noverlap, win, name, detrend,
                  _n_segments(n, nperseg, noverlap), rule)


def _effective_averages(win: np.ndarray, step: int, nseg: int) -> float:
    """Equivalent number of independent averages of overlapped segments.

    Welch (1967): ``n / (1 + 2 sum_k (1 - k/n) rho_k**2)`` with ``rho_k``
    the window's overlap correlation at a shift of ``k`` steps.
    """
    w2 = float(np.dot(win, win))
    acc = 0.0
    k = 1
    while k < nseg and k * step < win.size:
        rho = float(np.dot(win[k * step:], win[:win.size - k * step])) / w2
        acc += (1.0 - k / nseg) * rho * rho
        k += 1
    return nseg / (1.0 + 2.0 * acc)


# --------------------------------------------------------------------------
# the engine
# --------------------------------------------------------------------------

def _welch_engine(x: np.ndarray, s: _Setup, cols: Sequence[int] | None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Scaled, averaged auto- and cross-spectra of validated channels.

    Parameters
    ----------
    x : ndarray, shape (n_channels, n_samples), float64, finite
    s : _Setup
    cols : sequence of int or None
        Channels to cross with every channel; None for auto-spectra only.

    Returns
    -------
    freq : ndarray (F,)
    auto : ndarray (n_channels, F), real
    cross : ndarray (n_channels, len(cols), F), complex, ``cross[c, r] =
        csd(x[c], x[cols[r]])``; None when ``cols`` is None.

    With a few references (the first channels) and more than ``_MAX_GROUP`` other
    channels, or ``_GROUP_CHANNELS`` per core, the others are split into groups, each
    run with the references, in threads (numpy's FFT and einsum release the GIL):
    every number is the same sum in the same order as on one thread, so the result
    does not depend on the core count.
    """
    n_ch = x.shape[0]
    refs = list(cols) if cols is not None else []
    if refs != list(range(len(refs))) or len(refs) > _FEW_REFERENCES:
        return _welch_block_loop(x, s, cols)
    others = n_ch - len(refs)
    threads = min(_engine_threads(), others // _GROUP_CHANNELS)
    # groups of at most _MAX_GROUP channels keep a block in cache (64 channels at once
    # cost 1.3x per sample what 16 do)
    n_groups = max(threads, -(-others // _MAX_GROUP))
    if n_groups < 2:
        return _welch_block_loop(x, s, cols)
    from concurrent.futures import ThreadPoolExecutor

    edges = [len(refs) + others * k // n_groups for k in range(n_groups + 1)]
    groups = [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]
    with ThreadPoolExecutor(max_workers=max(threads, 1)) as pool:
        parts = list(pool.map(lambda g: _welch_block_loop(x, s, cols, group=g), groups))
    freq = parts[0][0]
    auto = np.empty((n_ch, freq.size))
    cross = None if cols is None else np.empty((n_ch, len(refs), freq.size), dtype=complex)
    for g, (_, a, c) in zip(groups, parts):
        auto[:len(refs)], auto[g] = a[:len(refs)], a[len(refs):]
        if cross is not None:
            cross[:len(refs)], cross[g] = c[:len(refs)], c[len(refs):]
    return freq, auto, cross


#: More references than this: one matmul per block over all channels (no groups).
_FEW_REFERENCES = 4
#: Channels (besides the references) per thread below which threads do not pay.
_GROUP_CHANNELS = 4
#: Channels per group at most (a block of them stays in cache).
_MAX_GROUP = 8
#: FFT output per channel and block of segments: the segments per block follow from the
#: segment length alone (not the channel count), so the sums over segments are the same
#: whatever the channel grouping; at least ``_MIN_BLOCK_SEGMENTS``, and no block over
#: ``_MAX_BLOCK_BYTES`` (only an ungrouped block of very many channels reaches it).
_BLOCK_BYTES_PER_CHANNEL = 2**19
_MIN_BLOCK_SEGMENTS = 8
_MAX_BLOCK_BYTES = 64 * 2**20


def _segments_per_block(nfreq: int, n_ch: int) -> int:
    per = max(_MIN_BLOCK_SEGMENTS, _BLOCK_BYTES_PER_CHANNEL // (16 * nfreq))
    return max(1, min(per, _MAX_BLOCK_BYTES // (16 * nfreq * n_ch)))


def _engine_threads() -> int:
    """Cores this process may use (``SYSID_THREADS`` caps it; 1 turns threads off)."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    cap = os.environ.get("SYSID_THREADS", "").strip()
    if cap.isdigit() and int(cap) > 0:
        n = min(n, int(cap))
    return max(1, n)


def _welch_block_loop(x: np.ndarray, s: _Setup, cols: Sequence[int] | None,
                      group: slice | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """:func:`_welch_engine` on one thread: segments in blocks, one FFT per channel.

    ``group``: only the references (then ``cols`` is ``range(n_ref)``, the first
    channels) and the channels of this slice, in that order; no copy of ``x``.
    """
    from numpy.lib.stride_tricks import sliding_window_view

    nperseg, step, nseg = s.nperseg, s.nperseg - s.noverlap, s.n_segments
    nfreq = nperseg // 2 + 1
    segs = sliding_window_view(x, nperseg, axis=-1)[:, ::step][:, :nseg]
    cols = None if cols is None else list(cols)
    if group is None:
        views = [segs]
    else:
        views = ([segs[:len(cols)]] if cols else []) + [segs[group]]
    n_ch = sum(v.shape[0] for v in views)
    auto = np.zeros((n_ch, nfreq))
    cross = None if cols is None else np.zeros((nfreq, n_ch, len(cols)), dtype=complex)
    per_block = _segments_per_block(nfreq, n_ch)
    wf = support = None
    if s.detrend == "constant":
        # (x - mean) w in one pass: FFT(x w) - mean FFT(w), on the lines where FFT(w) is not 0
        wf = np.fft.rfft(s.win)
        support = np.flatnonzero(np.abs(wf) > 1e-13 * np.abs(wf).max())
        wf = wf[support]
    for b0 in range(0, nseg, per_block):
        Xs = [_segment_spectra(v[:, b0:b0 + per_block], s, wf, support) for v in views]
        row = 0
        for X in Xs:
            rows = slice(row, row + X.shape[0])
            row = rows.stop
            Xr, Xi = X.real, X.imag
            auto[rows] += np.einsum("csf,csf->cf", Xr, Xr) + np.einsum("csf,csf->cf", Xi, Xi)
            if cross is None:
                continue
            if len(cols) <= _FEW_REFERENCES:
                # few references: real sums over segments per reference, no
                # conjugated or transposed copy of the block
                for r, c in enumerate(cols):
                    xr, xi = Xs[0].real[c], Xs[0].imag[c]
                    cross[:, rows, r] += (np.einsum("csf,sf->fc", Xr, xr)
                                          + np.einsum("csf,sf->fc", Xi, xi)
                                          + 1j * (np.einsum("csf,sf->fc", Xr, xi)
                                                  - np.einsum("csf,sf->fc", Xi, xr)))
            else:
                Xf = np.ascontiguousarray(X.transpose(2, 0, 1))  # (F, n_ch, b)
                cross += np.matmul(Xf.conj(), Xf[:, cols, :].transpose(0, 2, 1))
    scale = 1.0 / (s.fs * float(np.dot(s.win, s.win)) * nseg)
    dbl = np.full(nfreq, 2.0)
    dbl[0] = 1.0
    if nperseg % 2 == 0:
        dbl[-1] = 1.0
    auto *= scale * dbl
    freq = np.fft.rfftfreq(nperseg, 1.0 / s.fs)
    if cross is not None:
        cross = cross.transpose(1, 2, 0) * (scale * dbl)
    return freq, auto, cross


def _segment_spectra(blk: np.ndarray, s: _Setup, wf: np.ndarray | None,
                     support: np.ndarray | None) -> np.ndarray:
    """FFT of each detrended, windowed segment of a block (n_ch, b, nperseg)."""
    if s.detrend == "constant":
        mean = blk.mean(axis=-1)
        X = np.fft.rfft(blk * s.win, axis=-1)
        X[..., support] -= mean[..., None] * wf
        return X
    if s.detrend == "linear":
        return np.fft.rfft(_detrend_linear(blk) * s.win, axis=-1)
    return np.fft.rfft(blk * s.win, axis=-1)


def _detrend_linear(seg: np.ndarray) -> np.ndarray:
    """Remove the least-squares line from each segment (last axis)."""
    n = seg.shape[-1]
    t = np.arange(n, dtype=float) - (n - 1) / 2.0
    tt = float(np.dot(t, t))
    slope = (seg @ t) / tt if tt > 0 else np.zeros(seg.shape[:-1])
    return seg - seg.mean(axis=-1, keepdims=True) - slope[..., None] * t


def _as_channels(x: Any, axis: int) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    else:
        arr = np.moveaxis(arr, axis, -1)
    if arr.ndim != 2:
        raise DataError(f"expected an array of shape (n_channels, n_samples), got {arr.ndim}-D")
    return np.ascontiguousarray(arr)


def cross_spectral_matrix(x: Any, fs: float, *, axis: int = -1,
                          options: WelchOptions | None = None, **welch: Any
                          ) -> tuple[np.ndarray, np.ndarray, int]:
    """All auto- and cross-spectral densities of a set of channels.

    Parameters
    ----------
    x : array_like, shape (n_channels, n_samples)
        Samples along ``axis``.
    fs : float
        Sample rate in Hz.
    axis : int
        Time axis of ``x``.
    options : WelchOptions, optional
        Segmenting; the keywords ``nperseg``, ``window``, ``overlap``,
        ``detrend`` and ``resolution`` (see :class:`WelchOptions`) override it.

    Returns
    -------
    freq : ndarray (F,)
    G : ndarray, complex, shape (n_channels, n_channels, F)
        One-sided densities, ``G[i, j] == scipy.signal.csd(x[i], x[j])``;
        the diagonal is ``scipy.signal.welch(x[i])``.
    n_averages : int

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = rng.standard_normal((2, 4096))
    >>> f, G, n = cross_spectral_matrix(x, 100.0, nperseg=256)
    >>> G.shape, n
    ((2, 2, 129), 31)
    >>> round(float(G[0, 0, 1:-1].real.mean()) * 50, 1)   # white: variance / (fs/2)
    1.0
    """
    opts = WelchOptions.build(options, caller="cross_spectral_matrix", **welch)
    arr = _as_channels(x, axis)
    _check_finite(arr, [f"#{k}" for k in range(arr.shape[0])])
    s = _setup(arr.shape[1], fs, opts)
    freq, auto, cross = _welch_engine(arr, s, range(arr.shape[0]))
    idx = np.arange(arr.shape[0])
    cross[idx, idx] = auto  # exactly real on the diagonal
    return freq, cross, s.n_segments


# --------------------------------------------------------------------------
# FRF estimators
# --------------------------------------------------------------------------

def _diag_auto(Gyy: np.ndarray) -> np.ndarray:
    Gyy = np.asarray(Gyy)
    if Gyy.ndim == 3:
        Gyy = np.einsum("ooF->oF", Gyy)
    return np.real(Gyy)


def frf_from_spectra(Gxx: Any, Gyy: Any, Gyx: Any, estimator: str = "H1"
                     ) -> tuple[np.ndarray, np.ndarray]:
    """FRF and ordinary coherence from averaged spectra.

    Parameters
    ----------
    Gxx : array_like, shape (n_in, n_in, F)
        Input spectral matrix, ``Gxx[i, k] = E[X_i conj(X_k)]`` (Hermitian).
    Gyy : array_like, shape (n_out, F) or (n_out, n_out, F)
        Output auto-spectra (only the diagonal is used).
    Gyx : array_like, shape (n_out, n_in, F)
        ``Gyx[o, i] = E[Y_o conj(X_i)] = scipy.signal.csd(x_i, y_o)``.
    estimator : {"H1", "H2", "Hv"}
        ``H1 = Gyx Gxx^-1`` (unbiased by output noise; for several
        references the matrix form), ``H2 = Gyy / Gxy`` (unbiased by input
        noise; one reference only), ``Hv``: the total-least-squares
        solution per frequency, ``[-H, 1]^H`` the eigenvector of the
        smallest eigenvalue of ``[[Gxx, Gxy], [Gyx, Gyy]]`` (unbiased
        when input and output noise have equal spectra; lies between H1
        and H2).

    Returns
    -------
    H : ndarray, complex, shape (n_out, n_in, F)
    coherence : ndarray, shape (n_out, n_in, F)
        Ordinary coherence ``|Gyx|^2 / (Gxx Gyy)`` of each pair.
    """
    check_option("estimator", estimator, ESTIMATORS)
    Gxx = np.asarray(Gxx, dtype=complex)
    Gyx = np.asarray(Gyx, dtype=complex)
    gyy = _diag_auto(Gyy)
    if Gxx.ndim == 1:
        Gxx = Gxx[None, None]
    if Gyx.ndim == 1:
        Gyx = Gyx[None, None]
    if gyy.ndim == 1:
        gyy = gyy[None]
    n_out, n_in, nf = Gyx.shape
    if Gxx.shape != (n_in, n_in, nf) or gyy.shape != (n_out, nf):
        raise ParameterError(
            f"spectra shapes do not match: Gxx {Gxx.shape}, Gyy {gyy.shape}, Gyx {Gyx.shape}; "
            f"expected ({n_in}, {n_in}, {nf}), ({n_out}, {nf}), ({n_out}, {n_in}, {nf})"
        )
    gxx = np.real(np.einsum("iiF->iF", Gxx))
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.abs(Gyx) ** 2 / (gxx[None, :, :] * gyy[:, None, :])
        if estimator == "H1":
            if n_in == 1:
                H = Gyx / gxx[None]
            else:
                # H Gxx = Gyx  ->  Gxx^T H^T = Gyx^T, solved per frequency
                A = Gxx.transpose(2, 0, 1)              # (F, i, k)
                B = Gyx.transpose(2, 1, 0)              # (F, i, o)
                H = np.linalg.solve(A.transpose(0, 2, 1), B).transpose(2, 1, 0)
        elif estimator == "H2":
            if n_in != 1:
                raise ParameterError(
                    f"estimator 'H2' needs exactly one reference, got {n_in}; use 'H1' or 'Hv'"
                )
            H = gyy[:, None, :] / np.conj(Gyx)
        else:
            H = _hv(Gxx, gyy, Gyx)
    return H, coh


def _hv(Gxx: np.ndarray, gyy: np.ndarray, Gyx: np.ndarray) -> np.ndarray:
    """Total-least-squares FRF, one eigenproblem per output and frequency."""
    n_out, n_in, nf = Gyx.shape
    C = np.zeros((n_out, nf, n_in + 1, n_in + 1), dtype=complex)
    C[:, :, :n_in, :n_in] = Gxx.transpose(2, 0, 1)[None]
    C[:, :, n_in, :n_in] = Gyx.transpose(0, 2, 1)           # E[Y conj X]
    C[:, :, :n_in, n_in] = np.conj(Gyx).transpose(0, 2, 1)  # E[X conj Y]
    C[:, :, n_in, n_in] = gyy
    # Hv is defined on the unscaled matrix: it assumes equal input and
    # output noise spectra (scale the channels first if they differ).
    _, vec = np.linalg.eigh(C)
    a = vec[..., 0]                                        # smallest eigenvalue
    h = -np.conj(a[..., :n_in] / a[..., n_in:n_in + 1])    # (n_out, F, n_in)
    return h.transpose(0, 2, 1)


def multiple_coherence(Gxx: Any, Gyy: Any, Gyx: Any) -> np.ndarray:
    """Multiple coherence of each output with all references together.

    ``gamma^2_{y:x} = Gyx Gxx^-1 Gxy / Gyy``; equals the ordinary coherence
    for one reference.

    Returns
    -------
    ndarray, shape (n_out, F)
    """
    Gxx = np.asarray(Gxx, dtype=complex)
    Gyx = np.asarray(Gyx, dtype=complex)
    gyy = _diag_auto(Gyy)
    H1, _ = frf_from_spectra(Gxx, gyy, Gyx, "H1")
    with np.errstate(divide="ignore", invalid="ignore"):
        num = np.real(np.einsum("oiF,oiF->oF", H1, np.conj(Gyx)))
        return num / gyy


_RECORD_HINT = ("wrap arrays in sysid.Record(data, fs, channels) (one column per channel), "
                "or call frf_arrays(x, y, fs) / cross_spectral_matrix(x, fs)")


def _channel_list(names: str | Sequence[str], what: str) -> list[str]:
    if isinstance(names, str):
        names = [names]
    names = list(names)
    if not names:
        raise ParameterError(f"no {what} channel given; expected at least one")
    return names


def _band_slice(freq: np.ndarray, lo: float, hi: float, drop_dc: bool) -> np.ndarray:
    keep = (freq >= lo - 1e-9 * freq[-1]) & (freq <= hi + 1e-9 * freq[-1])
    if drop_dc:
        keep &= freq > 0
    if not keep.any():
        raise ParameterError(
            f"band {lo:g}..{hi:g} Hz holds no frequency line (resolution {freq[1]:g} Hz); "
            "widen the band or use a longer nperseg"
        )
    return keep


def _check_valid(H: np.ndarray, coh: np.ndarray, freq: np.ndarray,
                 inputs: Sequence[str], outputs: Sequence[str], estimator: str) -> None:
    bad = ~(np.isfinite(H) & np.isfinite(coh))
    if bad.any():
        o, i, k = np.argwhere(bad)[0]
        raise EstimationError(
            f"{estimator} FRF {inputs[i]!r} -> {outputs[o]!r} is undefined at {freq[k]:g} Hz "
            "(a channel has no power there); expected excitation and response in the band — "
            "restrict it with fmin/fmax or check the channels"
        )


def _estimate_frf(x: np.ndarray, fs: float, inputs: list[str], outputs: list[str], *,
                  estimator: str, opts: WelchOptions, fmin: float | None,
                  fmax: float | None, kind: str, source: str = "",
                  input_units: Sequence[str] = (), output_units: Sequence[str] = (),
                  provenance: Provenance | None = None, kind_given: str | None = None,
                  sweep: dict | None = None) -> FRF:
    check_option("estimator", estimator, ESTIMATORS)
    n_in = len(inputs)
    _check_finite(x, inputs + outputs, source)
    lo, hi = check_band(fmin, fmax, fs)
    kind_given = kind if kind_given is None else kind_given
    if (sweep is not None and kind == "sweep" and opts.nperseg is None
            and opts.resolution is None and n_in == 1):
        return _full_record_frf(x, fs, inputs, outputs, estimator=estimator,
                                detrend=opts.detrend,
                                fmin=fmin, fmax=fmax, kind_given=kind_given, sweep=sweep,
                                source=source, input_units=input_units,
                                output_units=output_units, provenance=provenance)
    s = _setup(x.shape[1], fs, opts, kind=kind)
    if estimator == "H2" and n_in != 1:
        raise ParameterError(
            f"estimator 'H2' needs exactly one input, got {n_in} ({', '.join(inputs)}); use 'H1' or 'Hv'"
        )
    freq, auto, cross = _welch_engine(x, s, range(n_in))
    keep = _band_slice(freq, lo, hi, drop_dc=s.detrend is not False)
    # cross[c, r] = csd(x_c, x_r) = E[conj(X_c) X_r]
    Gxx = cross[:n_in, :, :].transpose(1, 0, 2)[..., keep]           # E[X_i conj X_k]
    Gyx = np.conj(cross[n_in:, :, :])[..., keep]                     # E[Y_o conj X_i]
    gyy = auto[n_in:][:, keep]
    Gxx[np.arange(n_in), np.arange(n_in)] = auto[:n_in][:, keep]
    H, coh = frf_from_spectra(Gxx, gyy, Gyx, estimator)
    f = freq[keep]
    _check_valid(H, coh, f, inputs, outputs, estimator)
    mcoh = None
    if n_in > 1:
        mcoh = multiple_coherence(Gxx, gyy, Gyx)
    params = s.params()
    params.update({"estimator": estimator, "fmin": float(f[0]), "fmax": float(f[-1]),
                   "n_samples": int(x.shape[1]), "kind": kind, "kind_given": kind_given,
                   "kind_detected": "sweep" if sweep is not None else None})
    if s.n_segments == 1:
        # one segment: |Gyx|^2 = Gxx Gyy exactly, a coherence of 1 that says nothing
        coh = np.full_like(coh, np.nan)
        params["notes"] = ["one segment: coherence is undefined (reported as None); "
                           "use a shorter nperseg for averages"]
    prov = provenance or Provenance()
    prov = dataclasses.replace(prov, history=prov.history + (
        {"step": "frf", "inputs": list(inputs), "outputs": list(outputs), **params},))
    return FRF(freq=f, data=H, inputs=list(inputs), outputs=list(outputs), coherence=coh,
               estimator=estimator, input_units=list(input_units),
               output_units=list(output_units), params=params, provenance=prov,
               multiple_coherence=mcoh)


#: Local rational method: half-width of the window of lines and the floor (dB
#: below the input's in-band median |U|) under which a window cannot tell the
#: FRF from the transient, so the line keeps ``Y / U``.
LRM_HALF_WIDTH = 7
LRM_FLOOR_DB = 20.0


def local_rational(U: np.ndarray, Y: np.ndarray, band: np.ndarray, *,
                   half_width: int = LRM_HALF_WIDTH,
                   floor_db: float = LRM_FLOOR_DB) -> tuple[np.ndarray, np.ndarray]:
    """FRF from full-record spectra with the transient removed (local rational method).

    A record that does not start or end at rest (a sweep stopped while the
    structure still rings, a run started in turbulence) adds to ``Y`` a
    transient ``T(f)`` that is smooth in frequency and shares the system's
    poles: ``Y = H U + T``, so ``Y / U`` is wrong wherever ``|T|`` is not
    small against ``|H U|`` (by tens of percent across the whole band for a
    lightly damped mode cut at half its amplitude). Around each line ``k``
    the local model ``Y(k+r) = N(r)/D(r) U(k+r) + M(r)/D(r)``, ``r = -R..R``,
    with first-order ``N``, ``M``, ``D`` and ``D(0) = 1`` is fitted by
    linear least squares, and ``H(k) = N(0)`` (McKelvey & Guerin 2012; the
    rational form keeps a resonance narrower than the window unbiased,
    which the local polynomial method does not).

    Parameters
    ----------
    U : ndarray, shape (F,)
        Input DFT.
    Y : ndarray, shape (n_out, F)
        Output DFTs.
    band : ndarray of bool, shape (F,)
        The lines of interest (the input's median |U| is taken over them).
    half_width : int
        ``R``: 2R + 1 lines per window.
    floor_db : float
        A window holding a line whose |U| is this far below the band's
        median keeps ``Y / U`` at its centre.

    Returns
    -------
    H : ndarray, shape (n_out, F)
    used : ndarray of bool, shape (F,)
        Where the local rational estimate replaced ``Y / U``.
    """
    F = U.size
    R = int(half_width)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Y / U[None, :]
    used = np.zeros(F, bool)
    if F < 2 * R + 1 or not band.any():
        return H, used
    floor = np.median(np.abs(U[band])) * 10 ** (-floor_db / 20)
    low = np.abs(U) < floor
    # a window with a weak line anywhere in it cannot separate H from T there
    win = np.lib.stride_tricks.sliding_window_view(low, 2 * R + 1).any(axis=1)
    centre = np.arange(R, F - R)
    ok = band[centre] & ~win
    k = centre[ok]
    used[k] = True
    if not k.size:
        return H, used
    r = np.arange(-R, R + 1)
    rs = r / R
    idx = k[:, None] + r[None, :]
    Uk = U[idx]                                                  # (K, W)
    ones = np.ones_like(Uk)
    for o in range(Y.shape[0]):
        Yk = Y[o][idx]
        A = np.stack([Uk, Uk * rs, ones, ones * rs, -Yk * rs], axis=-1)    # (K, W, 5)
        Q, Rm = np.linalg.qr(A)
        rhs = np.einsum("kwi,kw->ki", Q.conj(), Yk)[..., None]
        x = np.linalg.solve(Rm, rhs)[..., 0]
        H[o, k] = x[:, 0]
    return H, used


def _full_record_frf(x: np.ndarray, fs: float, inputs: list[str], outputs: list[str], *,
                     estimator: str, detrend: Any, fmin: float | None, fmax: float | None,
                     kind_given: str, sweep: dict, source: str, input_units: Sequence[str],
                     output_units: Sequence[str], provenance: Provenance | None) -> FRF:
    """FRF of a sweep from full-record spectra, the transient removed
    (:func:`local_rational`; ``Y / U`` where the input is too weak for it).

    Every sample is used (Welch segments of a power of two leave the tail
    out, and each segment sees the sweep cut at full amplitude). The band
    defaults to the excited band (:func:`excited_band`); a sweep too short
    to resolve that band with ``MIN_SWEEP_LINES`` lines is an error.
    One segment carries no coherence: it is NaN (None in JSON), with a note.
    """
    import scipy.signal as sig

    n = x.shape[1]
    xd = sig.detrend(x, axis=-1, type=detrend) if detrend in ("constant", "linear") else x
    X = np.fft.rfft(xd, axis=-1)
    freq = np.fft.rfftfreq(n, 1.0 / fs)
    U, Y = X[0], X[1:]
    gxx = (np.abs(U) ** 2) / (fs * n)
    df = fs / n
    ex_lo, ex_hi = excited_band(freq[1:], gxx[1:])
    # the leakage of a sweep's start and end stretches the 40 dB band past the
    # frequencies the sweep visits, where |U| is a fraction of its in-band level
    # and Y / U is the transient's, not the FRF: keep inside the swept band
    sw_lo = float(sweep.get("swept_fmin", sweep["fmin"]))
    sw_hi = float(sweep.get("swept_fmax", sweep["fmax"]))
    if not (0 <= sw_lo < sw_hi and sw_hi > 0):
        sw_lo, sw_hi = ex_lo, ex_hi
    d_lo, d_hi = max(ex_lo, sw_lo), min(ex_hi, sw_hi)
    if d_lo >= d_hi:
        d_lo, d_hi = ex_lo, ex_hi
    lo = d_lo if fmin is None else float(fmin)
    hi = d_hi if fmax is None else float(fmax)
    band_rule = ("given" if fmin is not None and fmax is not None else
                 f"swept band {sw_lo:.4g}..{sw_hi:.4g} Hz (the input's sweep, followed "
                 f"to where it starts and stops) within the excited band (input within {EXCITED_DB:g} dB of its "
                 f"maximum, {ex_lo:.4g}..{ex_hi:.4g} Hz): {d_lo:.4g}..{d_hi:.4g} Hz")
    keep = _band_slice(freq, lo, hi, drop_dc=detrend is not False)
    where = f" of {source}" if source else ""
    s_lo, s_hi = max(lo, sweep["fmin"]), min(hi, sweep["fmax"])
    n_swept = int(np.count_nonzero((freq[keep] >= s_lo) & (freq[keep] <= s_hi)))
    if n_swept < MIN_SWEEP_LINES:
        raise EstimationError(
            f"sweep{where} is too short to resolve its band: {n / fs:g} s gives a resolution "
            f"of {df:.4g} Hz, so the swept {s_lo:.4g}..{s_hi:.4g} Hz holds {n_swept} lines; "
            f"expected at least {MIN_SWEEP_LINES} — record a sweep of at least "
            f"{MIN_SWEEP_LINES / max(s_hi - s_lo, df):.3g} s"
        )
    band_mask = np.zeros(freq.size, bool)
    band_mask[keep] = True
    H_all, lrm_used = local_rational(U, Y, band_mask)
    H = H_all[:, keep][:, None, :]
    coh = np.full(H.shape, np.nan)
    f = freq[keep]
    bad = ~np.isfinite(H)
    if bad.any():
        o, _, k = np.argwhere(bad)[0]
        raise EstimationError(
            f"FRF {inputs[0]!r} -> {outputs[o]!r} is undefined at {f[k]:g} Hz (no input "
            "there); restrict the band with fmin/fmax")
    label = "sweep" if kind_given == "sweep" else f"{kind_given}, detected as a sweep"
    params = {
        "fs": float(fs), "nperseg": int(n), "noverlap": 0, "overlap": 0.0, "window": "boxcar",
        "detrend": detrend, "n_averages": 1, "n_averages_effective": 1.0,
        "resolution_hz": df,
        "nperseg_rule": f"{label}: the full record as one segment (every sample used), "
                        "transient removed by the local rational method",
        "transient": {"method": "local rational (McKelvey & Guerin 2012): Y = N/D U + M/D "
                                "over 2R+1 lines, first-order N, M, D",
                      "half_width_lines": LRM_HALF_WIDTH,
                      "lines_estimated": int(lrm_used[keep].sum()),
                      "lines_kept_as_Y_over_U": int((~lrm_used[keep]).sum()),
                      "floor_db": LRM_FLOOR_DB},
        "spectrum": "full record", "estimator": estimator, "fmin": float(f[0]),
        "fmax": float(f[-1]), "band_rule": band_rule, "n_samples": int(n), "kind": "sweep",
        "kind_given": kind_given, "kind_detected": "sweep", "sweep": sweep,
        "warnings": [f"no sigma of |H| for the full-record sweep FRF{where}: one segment has "
                     "no coherence and no averages, so mag_std is null; a Welch estimate "
                     "(nperseg) has coherence and mag_std where its segments are long "
                     "enough to resolve the resonances"],
        "notes": ["full-record spectrum of a sweep (one segment): coherence is undefined "
                  "(reported as None); give nperseg for a Welch estimate with coherence"],
    }
    prov = provenance or Provenance()
    prov = dataclasses.replace(prov, history=prov.history + (
        {"step": "frf", "inputs": list(inputs), "outputs": list(outputs), **params},))
    return FRF(freq=f, data=H, inputs=list(inputs), outputs=list(outputs), coherence=coh,
               estimator=estimator, input_units=list(input_units),
               output_units=list(output_units), params=params, provenance=prov)


def frf(record: Record, inputs: str | Sequence[str], outputs: str | Sequence[str], *,
        estimator: str = "H1", fmin: float | None = None, fmax: float | None = None,
        spectrum: str = "auto", options: WelchOptions | None = None, **welch: Any) -> FRF:
    """Welch-averaged FRFs from reference (input) to response (output) channels,
    or for a sweep the ratio of full-record spectra.

    Parameters
    ----------
    record : Record
    inputs, outputs : str or list of str
        Reference and response channel names.
    estimator : {"H1", "H2", "Hv"}
        See :func:`frf_from_spectra`.
    fmin, fmax : float, optional
        Band kept in the result (within 0..fs/2). The DC line is dropped
        when segments are detrended (the FRF is undefined there). For the
        full-record estimate of a sweep an open edge defaults to the edge
        of the excited band (:func:`excited_band`).
    spectrum : {"auto", "welch", "full"}
        ``"auto"``: for a sweep (its kind, or a record of kind ``"other"``
        whose reference sweeps, :func:`record_kind`) with one reference and
        neither ``nperseg`` nor ``resolution`` given, the full-record FRF
        with its transient removed (:func:`local_rational`; every sample
        used, finest resolution; no coherence, which one segment cannot
        give), else Welch. ``"welch"``/``"full"`` force one.
    options : WelchOptions, optional
        Segmenting (:class:`WelchOptions`); the keywords ``nperseg``,
        ``window``, ``overlap``, ``detrend`` and ``resolution`` override it.
        The default ``nperseg`` is chosen from the record's duration and kind
        by :func:`choose_nperseg` (rule recorded in ``params["nperseg_rule"]``).

    Returns
    -------
    FRF
        ``data[o, i]``, ordinary ``coherence[o, i]``, ``multiple_coherence``
        (n_out, F) for several references, ``params`` with nperseg,
        noverlap, window, n_averages, n_averages_effective, resolution_hz,
        nperseg_rule. :meth:`FRF.random_error` gives the 1-sigma
        normalised random error of the magnitude.

    Examples
    --------
    >>> import numpy as np, scipy.signal as ss, sysid
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(20000)
    >>> y = ss.lfilter([0.5], [1.0], u)               # a pure gain of 0.5
    >>> rec = sysid.Record(np.c_[u, y], fs=100.0, channels=["u", "y"])
    >>> h = frf(rec, "u", "y", nperseg=256)
    >>> bool(np.allclose(h.pair("y").real, 0.5))
    True
    """
    check_type(record, Record, "frf(record, ...): record", _RECORD_HINT)
    opts = WelchOptions.build(options, caller="frf", **welch)
    ins = _channel_list(inputs, "input")
    outs = _channel_list(outputs, "output")
    both = next((n for n in ins if n in outs), None)
    if both is not None:  # H = 1 by construction, as the manifest's check says
        raise ParameterError(f"channel {both!r} is both the input and an output")
    x = _channel_rows(record, [record.index(n) for n in ins + outs])
    check_option("spectrum", spectrum, ("auto", "welch", "full"))
    kind, sweep = record.kind, None
    user_welch = opts.nperseg is not None or opts.resolution is not None
    if spectrum == "auto" and not user_welch and len(ins) == 1 \
            and record.kind in ("other", "sweep"):
        # only a sweeping reference makes a sweep FRF: one detection, on it
        sweep = detect_sweep(record.data[:, record.index(ins[0])], record.fs)
        if sweep is not None:
            kind, sweep = "sweep", {**sweep, "channel": ins[0]}
    if spectrum == "welch":
        sweep = None
    elif spectrum == "full":
        if len(ins) != 1:
            raise ParameterError(f"spectrum 'full' needs one input, got {len(ins)} ({', '.join(ins)})")
        if opts.nperseg is not None or opts.resolution is not None:
            raise ParameterError("spectrum 'full' takes the whole record: give no nperseg or resolution")
        sweep = sweep or detect_sweep(record[ins[0]], record.fs) or {
            "fmin": 0.0, "fmax": record.fs / 2, "channel": ins[0]}
        kind = "sweep"
    h = _estimate_frf(
        x, record.fs, ins, outs, estimator=estimator, opts=opts, fmin=fmin, fmax=fmax,
        kind=kind, kind_given=record.kind, sweep=sweep, source=record.provenance.source,
        input_units=[record.unit(n) for n in ins], output_units=[record.unit(n) for n in outs],
        provenance=record.provenance)
    return _with_peak_checks(h, band_given=fmin is not None or fmax is not None)


#: A largest |H| is a resonance in the band when |H| falls below this
#: fraction of it (the half-power level) on both sides inside the band.
EDGE_FALL = 1.0 / math.sqrt(2.0)


def frf_peak(freq: np.ndarray, mag: np.ndarray) -> dict:
    """The largest ``|H|`` of one pair and whether it is a resonance inside the band.

    Returns ``freq_hz``, ``mag`` (at the largest line) and ``at_edge``: True
    when ``|H|`` does not fall to ``EDGE_FALL`` of the peak on both sides
    within the band (the peak is then the band's edge, or a resonance
    outside it, not a resonance in it).
    """
    mag = np.asarray(mag, dtype=float)
    k = int(np.argmax(mag))
    low = mag < EDGE_FALL * mag[k]
    at_edge = not (low[:k].any() and low[k + 1:].any())
    return {"freq_hz": float(freq[k]), "mag": float(mag[k]), "at_edge": bool(at_edge)}


#: A resonance is resolved when the estimate's half-power width is at least this many
#: times the window's equivalent noise bandwidth (Bendat & Piersol's B_e <= B_r / 4):
#: narrower, the estimate's own width is mostly the window's and leakage's (a resonance
#: of 1 line still shows 2.5 B_e), its peak |H| is 5-60 % low, many random errors.
RESOLVED_BANDWIDTHS = 4.0
#: Resonances whose peak is this far below the pair's largest |H| (-40 dB) are not
#: examined: zeros and hold effects near Nyquist make such bumps.
PEAK_FLOOR = 0.01
#: A peak this many times the pair's median |H| (12 dB; pure noise reaches it about once
#: in 60,000 lines) with a coherence of 0.3 is a resonance, however leakage lowered its
#: coherence; lower ones must stand 2 random errors over their half-power points.
RESONANCE_OVER_MEDIAN = 4.0


def resolution_bias(h: FRF) -> tuple[np.ndarray | None, list[dict]]:
    """Normalised bias of a Welch FRF's ``|H|`` from the window's resolution.

    Each line is the true FRF smoothed over the window's equivalent noise bandwidth
    ``B_e`` (``params["enbw_hz"]``). To second order that moves ``|H|`` by
    ``B_e^2 / 24 * d2|H|/df2`` (Bendat & Piersol), here from the estimate's own second
    difference; at a resonance of half-power bandwidth ``B_r`` it is ``(B_e/B_r)^2 / 6``
    of the peak, low. ``B_r`` comes from the estimate's half-power crossings with the
    window's own width taken out (``B_r^2 = B_est^2 - B_e^2``). Where ``B_est`` is under
    ``RESOLVED_BANDWIDTHS`` x ``B_e`` the peak is not resolved: its half-power lines and
    the window's main lobe beyond them get NaN (no σ there, rather than a small one).
    Lines of zero |H| and the band's two end lines get no bias term; a resonance whose
    half-power fall lies outside the band is not examined.

    Returns the bias (n_outputs, n_inputs, n_freq) — None without ``enbw_hz`` or a finite
    random error (no coherence, one segment), when there is no ``mag_std`` to widen — and
    the unresolved resonances (output, input, freq_hz, half_power_hz).
    """
    be = h.params.get("enbw_hz")
    if (not be or h.freq.size < 5 or h.coherence is None
            or not (h.params.get("n_averages_effective") or h.params.get("n_averages"))):
        return None, []
    rnd = h.random_error()
    if not np.isfinite(rnd).any():
        return None, []      # one segment: no coherence, no mag_std to widen
    coh = h.coherence
    df = float(h.freq[1] - h.freq[0])
    mag = np.abs(h.data)
    d2 = np.zeros_like(mag)
    d2[..., 1:-1] = mag[..., 2:] - 2 * mag[..., 1:-1] + mag[..., :-2]
    with np.errstate(divide="ignore", invalid="ignore"):
        bias = np.where(mag > 0, (float(be) / df) ** 2 / 24.0 * np.abs(d2) / mag, 0.0)
    skirt = int(math.ceil(float(be) / df)) + 1     # the window's main lobe beyond half power
    unresolved = []
    for o in range(mag.shape[0]):
        for i in range(mag.shape[1]):
            m = mag[o, i]
            top, med = float(m.max()), float(np.median(m))
            r, c = rnd[o, i, 1:-1], coh[o, i, 1:-1]
            # a peak whose half-power fall is not 2 random errors is noise (a resonance's
            # leakage lowers its coherence: one 12 dB over the pair's median |H| with some
            # coherence counts anyway)
            with np.errstate(invalid="ignore"):
                significant = np.isfinite(r) & ((r <= (1 - EDGE_FALL) / 2) | (
                    (m[1:-1] >= RESONANCE_OVER_MEDIAN * med) & (c >= 0.3)))
            for k in np.flatnonzero((m[1:-1] > m[:-2]) & (m[1:-1] >= m[2:])
                                    & (m[1:-1] >= PEAK_FLOOR * top) & significant) + 1:
                half = m[k] * EDGE_FALL
                lo = k - 1
                while lo >= 0 and half <= m[lo] <= m[k]:
                    lo -= 1
                hi = k + 1
                while hi < m.size and half <= m[hi] <= m[k]:
                    hi += 1
                if lo < 0 or hi >= m.size or m[lo] > m[k] or m[hi] > m[k]:
                    continue        # not a resonance standing on its own in the band
                f_lo = h.freq[lo] + (half - m[lo]) / (m[lo + 1] - m[lo]) * df
                f_hi = h.freq[hi] - (half - m[hi]) / (m[hi - 1] - m[hi]) * df
                b_est = f_hi - f_lo
                b_r = math.sqrt(max(b_est ** 2 - be ** 2, 0.0))
                lines = slice(lo + 1, hi)
                if b_est < RESOLVED_BANDWIDTHS * be:
                    # the skirts leak the flattened peak's power too (10-35 % high)
                    bias[o, i, max(lo + 1 - skirt, 0):hi + skirt] = np.nan
                    unresolved.append({"output": h.outputs[o], "input": h.inputs[i],
                                       "freq_hz": float(h.freq[k]),
                                       "half_power_hz": float(b_est)})
                else:
                    bias[o, i, lines] = np.maximum(bias[o, i, lines], (be / b_r) ** 2 / 6)
    return bias, unresolved


def _with_resolution_check(h: FRF) -> FRF:
    """Set ``mag_bias`` (:func:`resolution_bias`), warn of each pair's unresolved
    resonances and say how ``mag_std`` is made."""
    h.mag_bias, unresolved = resolution_bias(h)
    if h.mag_bias is None:
        return h
    warns = list(h.params.get("warnings", ()))
    by_pair: dict = {}
    for u in unresolved:
        by_pair.setdefault((u["input"], u["output"]), []).append(u)
    nperseg = int(h.params["nperseg"])
    need = 4 * nperseg
    n = h.params.get("n_samples")
    overlap = float(h.params.get("overlap") or 0.0)
    for (inp, out), us in by_pair.items():
        it = "it" if len(us) == 1 else "them"
        if not n or n >= need * (2 - overlap):        # two such segments fit
            fix = (f"at least nperseg {need} (4x; more if a resonance is narrower than a "
                   "line) resolves " + it)
        else:
            fix = (f"segments that could resolve {it} (nperseg {need} or more) do not fit "
                   f"twice in this {n}-sample record: a longer record is needed"
                   + (" (or, for a sweep, the full-record FRF: no nperseg)"
                      if len(h.inputs) == 1 and h.params.get("kind") != "random" else ""))
        where = ", ".join(f"{u['freq_hz']:.4g} Hz (half-power width {u['half_power_hz']:.3g} Hz)"
                          for u in us)
        warns.append(
            f"{'a resonance' if len(us) == 1 else f'{len(us)} resonances'} of {inp!r} -> "
            f"{out!r} not resolved, near {where}: under {RESOLVED_BANDWIDTHS:g}x the window's "
            f"bandwidth {h.params['enbw_hz']:.3g} Hz (resolution "
            f"{h.params['resolution_hz']:.3g} Hz), so |H| there is biased low and its mag_std "
            f"is null; {fix}")
    h.params["warnings"] = warns
    h.params["notes"] = list(h.params.get("notes", ())) + [
        "mag_std adds the window's resolution bias (B_e^2/24 |H|'', B_e the equivalent "
        f"noise bandwidth {h.params['enbw_hz']:.3g} Hz) to the coherence-based random error"]
    return h


def _with_peak_checks(h: FRF, band_given: bool) -> FRF:
    """Add to ``params`` each output's largest |H| (``peaks``) and a warning
    for each that sits on an edge of the band (not a resonance there)."""
    peaks, warns = {}, list(h.params.get("warnings", ()))
    for o, name in enumerate(h.outputs):
        pk = frf_peak(h.freq, np.abs(h.data[o, 0]))
        peaks[name] = pk
        if pk["at_edge"]:
            how = "the band given" if band_given else "the default band"
            warns.append(
                f"the largest |H| of {h.inputs[0]!r} -> {name!r} ({pk['mag']:.4g} at "
                f"{pk['freq_hz']:.4g} Hz) is on the edge of {how} {h.freq[0]:.4g}.."
                f"{h.freq[-1]:.4g} Hz (|H| does not fall to half power on both sides): "
                "not a resonance in the band")
    h.params["peaks"] = peaks
    h.params["warnings"] = warns
    _with_resolution_check(h)
    if not band_given and h.params.get("band_rule"):
        h.params.setdefault("notes", []).append(
            f"band {h.freq[0]:.4g}..{h.freq[-1]:.4g} Hz chosen by default: "
            f"{h.params['band_rule']}")
    return h


def frf_arrays(x: Any, y: Any, fs: float, *, fs_output: float | None = None,
               input_names: Sequence[str] | None = None,
               output_names: Sequence[str] | None = None, kind: str = "other",
               estimator: str = "H1", fmin: float | None = None, fmax: float | None = None,
               options: WelchOptions | None = None, **welch: Any) -> FRF:
    """FRFs from separate reference and response arrays.

    Parameters
    ----------
    x : array_like, shape (n_samples,) or (n_in, n_samples)
        Reference signal(s).
    y : array_like, shape (n_samples,) or (n_out, n_samples)
        Response signal(s); same length as ``x``.
    fs : float
        Sample rate of ``x`` in Hz.
    fs_output : float, optional
        Sample rate of ``y`` if it was logged separately; must equal ``fs``
        (resample first otherwise).
    input_names, output_names : list of str, optional
        Default ``x0, x1, ...`` and ``y0, y1, ...``.
    Other parameters as in :func:`frf`.

    Returns
    -------
    FRF
    """
    opts = WelchOptions.build(options, caller="frf_arrays", **welch)
    xa = _as_channels(x, -1)
    ya = _as_channels(y, -1)
    ins = list(input_names) if input_names is not None else [f"x{k}" for k in range(xa.shape[0])]
    outs = list(output_names) if output_names is not None else [f"y{k}" for k in range(ya.shape[0])]
    if len(ins) != xa.shape[0] or len(outs) != ya.shape[0]:
        raise ParameterError(
            f"{len(ins)} input names for {xa.shape[0]} input signals and {len(outs)} output "
            f"names for {ya.shape[0]} output signals; expected one name per signal"
        )
    if fs_output is not None and not math.isclose(float(fs_output), float(fs), rel_tol=1e-9):
        raise DataError(
            f"reference {ins[0]!r} is sampled at {float(fs):g} Hz but response {outs[0]!r} at "
            f"{float(fs_output):g} Hz; expected the same rate (resample one of them first)"
        )
    if xa.shape[1] != ya.shape[1]:
        raise DataError(
            f"reference {ins[0]!r} has {xa.shape[1]} samples but response {outs[0]!r} has "
            f"{ya.shape[1]}; expected the same length (cut both to the common time span)"
        )
    sweep = None
    if kind in ("other", "sweep"):
        sweep = detect_sweep(xa[0], fs) if xa.shape[0] == 1 else None
        if sweep is not None:
            sweep = {**sweep, "channel": ins[0]}
    return _with_resolution_check(_estimate_frf(
        np.vstack([xa, ya]), fs, ins, outs, estimator=estimator, opts=opts,
        fmin=fmin, fmax=fmax, kind="sweep" if sweep is not None else kind,
        kind_given=kind, sweep=sweep))


# --------------------------------------------------------------------------
# PSD
# --------------------------------------------------------------------------

def psd(record: Record, channels: str | Sequence[str] | None = None, *,
        fmin: float | None = None, fmax: float | None = None,
        options: WelchOptions | None = None, **welch: Any) -> Spectrum:
    """Welch power spectral density of channels of a record.

    Equal to ``scipy.signal.welch(..., scaling="density")`` for the same
    parameters; the default ``nperseg`` follows :func:`choose_nperseg`.

    Parameters
    ----------
    record : Record
    channels : str or list of str, optional
        Default: every channel.
    Other parameters as in :func:`frf`.

    Returns
    -------
    Spectrum

    Examples
    --------
    >>> import numpy as np, sysid
    >>> rng = np.random.default_rng(0)
    >>> rec = sysid.Record(rng.standard_normal((40000, 1)), fs=200.0, channels=["a"])
    >>> sp = psd(rec, nperseg=512)
    >>> round(sp.rms("a"), 2)
    1.0
    """
    check_type(record, Record, "psd(record, ...): record", _RECORD_HINT)
    opts = WelchOptions.build(options, caller="psd", **welch)
    names = record.names if channels is None else _channel_list(channels, "")
    x = _channel_rows(record, [record.index(n) for n in names])
    _check_finite(x, names, record.provenance.source)
    lo, hi = check_band(fmin, fmax, record.fs)
    kind, sweep = record_kind(record, names)
    s = _setup(x.shape[1], record.fs, opts, kind=kind,
               sweep_psd=_sweep_label(record.kind, kind))
    freq, auto, _ = _welch_engine(x, s, None)
    keep = _band_slice(freq, lo, hi, drop_dc=False)
    params = s.params()
    params.update({"fmin": float(freq[keep][0]), "fmax": float(freq[keep][-1]),
                   "n_samples": int(x.shape[1]), "kind": kind, "kind_given": record.kind,
                   "kind_detected": "sweep" if sweep is not None else None,
                   "sweep": sweep})
    prov = record.provenance
    prov = dataclasses.replace(prov, history=prov.history + (
        {"step": "psd", "channels": names, **params},))
    return Spectrum(freq=freq[keep], psd=auto[:, keep], channels=names,
                    units=[record.unit(n) for n in names], params=params, provenance=prov)


@dataclass
class Spectrogram:
    """A short-time power spectral density of one channel: ``psd[f, t]`` in unit²/Hz at
    ``freq`` (Hz) and segment centres ``time`` (s, on the record's clock).

    ``params`` holds ``nperseg``, ``noverlap``, ``window``, ``fs`` and the frequency
    resolution ``df``; each column integrates (``psd.sum(axis=0) * df``) to the mean
    square of its segment (a one-sided density, like :func:`psd`).
    """

    time: np.ndarray
    freq: np.ndarray
    psd: np.ndarray
    channel: str
    unit: str
    params: dict
    provenance: Provenance

    def to_pandas(self):
        """DataFrame: one row per frequency (``freq_hz`` index), one column per segment
        centre time."""
        import pandas as pd

        return pd.DataFrame(self.psd, index=pd.Index(self.freq, name="freq_hz"),
                            columns=pd.Index(self.time, name="time_s"))

    def plot(self, ax: Any = None, **kwargs: Any):
        """See :func:`sysid.plot.spectrum.plot_spectrogram`."""
        from ..plot.spectrum import plot_spectrogram

        return plot_spectrogram(self, ax=ax, **kwargs)

    def __repr__(self) -> str:
        return (f"<Spectrogram {self.channel}: {self.freq.size} lines to "
                f"{self.freq[-1]:g} Hz (df {self.params['df']:.3g} Hz) x {self.time.size} "
                f"segments of {self.params['nperseg'] / self.params['fs']:.3g} s>")


def spectrogram(record: Record, channel: str, *, nperseg: int | None = None,
                overlap: float = 0.5, window: str = "hann", fmax: float | None = None,
                ) -> Spectrogram:
    """Short-time PSD of one channel of a run: how its spectrum changes over the record
    (a sweep's ridge, a mode that appears as the tunnel speeds up, a hit's decay).

    Each segment of ``nperseg`` samples (default: about 1/64 of the record, a power of
    two from 64 to 8192) is detrended (mean), windowed and scaled to a one-sided
    density in unit²/Hz, as ``scipy.signal.spectrogram(..., scaling="density")``.

    Examples
    --------
    >>> import numpy as np, sysid
    >>> t = np.arange(20000) / 200.0
    >>> rec = sysid.Record(np.sin(2 * np.pi * 10 * t)[:, None], fs=200.0, channels=["y"])
    >>> sg = spectrogram(rec, "y", nperseg=400)
    >>> float(sg.freq[sg.psd[:, 3].argmax()])
    10.0
    """
    from scipy import signal

    check_type(record, Record, "spectrogram(record, ...): record", _RECORD_HINT)
    x = _channel_rows(record, [record.index(channel)])[0]
    _check_finite(x[None, :], [channel], record.provenance.source)
    n = x.size
    if nperseg is None:
        nperseg = int(min(8192, max(64, _largest_pow2(max(n // 64, 1)))))
    nperseg = int(nperseg)
    if not 8 <= nperseg <= n:
        raise ParameterError(f"spectrogram of {channel!r}: nperseg = {nperseg} must be "
                             f"8 to the record's {n} samples")
    if not 0.0 <= float(overlap) < 1.0:
        raise ParameterError(f"spectrogram of {channel!r}: overlap = {overlap} must be "
                             f"0 to below 1")
    noverlap = _noverlap(nperseg, float(overlap))
    freq, tt, sxx = signal.spectrogram(x, fs=record.fs, window=window, nperseg=nperseg,
                                       noverlap=noverlap, detrend="constant",
                                       scaling="density", mode="psd")
    lo, hi = check_band(None, fmax, record.fs)
    keep = (freq >= lo) & (freq <= hi)
    params = {"nperseg": nperseg, "noverlap": noverlap, "window": str(window),
              "fs": float(record.fs), "df": float(record.fs / nperseg),
              "fmax": float(freq[keep][-1])}
    prov = record.provenance
    prov = dataclasses.replace(prov, history=prov.history + (
        {"step": "spectrogram", "channel": channel, **params},))
    return Spectrogram(time=record.t0 + tt, freq=freq[keep], psd=sxx[keep],
                       channel=channel, unit=record.unit(channel), params=params,
                       provenance=prov)
