"""Damping from free decay: decay segment, logarithmic decrement, damped-sine fit.

A dwell test drives a structure at (or near) one of its modes, then stops the
excitation; the response rings down. This module finds that ring-down in a
:class:`~sysid.core.Record`, and estimates the damping ratio three ways:

* :func:`log_decrement` -- the logarithmic decrement of the peaks of the
  (by default filtered) decay, with every successive estimate, a
  regression of ln(amplitude) against cycle index and the same estimate on
  the unfiltered signal for comparison;
* :func:`damped_sine_fit` -- a least-squares fit of one exponentially
  decaying sinusoid plus offset to the same segment;
* :func:`compare_damping` -- those side by side with the half-power bandwidth
  of a sweep's FRF or PSD.

Pitfalls handled
----------------
* Offsets (laser, strain): subtracted before filtering -- the offset term of
  a damped-sine fit of the raw segment, robust to where the decay stops --
  and the peak regression carries a sign term, so what is left of an offset
  (lifting one sign of peaks, lowering the other) does not bias the slope.
* A second mode ringing in the decay: a zero-phase Butterworth filter
  (``sosfiltfilt``) around the decay's dominant frequency ``f0`` -- by default a
  low-pass at 2.5 f0, with an edge moved half-way towards any neighbouring
  mode seen in the decay's spectrum (a high-pass edge far below f0 would ring
  longer than a well-damped decay lasts). A linear filter
  maps a decaying exponential onto itself, so the decrement is preserved
  exactly once the filter's own transients have died out; those transients
  (at the stop of the input and at the end of the record) are trimmed by the
  measured settling time of the filter's impulse response.
* Noise lifting late peaks: the segment ends where the filtered envelope
  falls to ``noise_factor`` (20) times the in-band noise level. The noise is
  measured where the signal is not -- the spectrum of the decay away from the
  mode, through the filter -- or, where higher, the floor the envelope settles
  on at the end of the record (the turbulence response of the mode), taken only
  where the envelope really is flat there: a decay whose damping falls with its
  amplitude slows down like one reaching a floor, but goes on falling, and is
  followed as far as it stays above the noise.
* A higher mode with a larger initial acceleration that dies in a fraction of
  a second (a root accelerometer): the mode analysed is the spectral peak
  holding the most energy of the decay (``notes`` names the peaks passed over).
* Damping that changes with amplitude: ``amplitude_dependence`` regresses the
  damping of every amplitude window on the amplitude and says whether the
  trend is significant.
* Self-checks: the decrement against a damped-sine fit and a Hilbert-envelope
  fit of the same segment, always computed, in ``checks``; a disagreement
  beyond 1.96 combined sigma (and 5 %) is a warning.
* Turbulence still acting in the decay: the mode's random response is
  correlated over as many cycles as the decay lasts, so the scatter about the
  ln-amplitude line hides most of its effect, and a one-mode fit absorbs most
  of it too. ``zeta_std`` propagates a model of the disturbance (mode response
  plus filtered noise) whose levels are matched to the fit residual with that
  absorption accounted for (see :func:`_disturbance_model`). The same model
  gives ``freq_std_hz``: the disturbance moves each peak in time by its rate
  over the peak's curvature, and those shifts are correlated over cycles as
  the rate is, which a straight line through the peak times ignores.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core import format_uncertain, Provenance, Record, Result, summary_html
from ..errors import EstimationError, ParameterError
from ..goodness import fit_percent
from .options import OptionSet

__all__ = [
    "DecayOptions",
    "DecaySegment",
    "DecayResult",
    "DampedSineFit",
    "EnvelopeFit",
    "DampingComparison",
    "decay_segment",
    "log_decrement",
    "damped_sine_fit",
    "envelope_fit",
    "compare_damping",
    "zeta_from_decrement",
]

TWO_PI = 2.0 * math.pi


def zeta_from_decrement(delta: Any) -> Any:
    """Damping ratio from the logarithmic decrement per cycle.

    ``zeta = delta / sqrt(4 pi^2 + delta^2)`` (exact for viscous damping);
    a negative decrement (growing oscillation) gives a negative ratio.

    Examples
    --------
    >>> round(zeta_from_decrement(2 * np.pi * 0.05 / np.sqrt(1 - 0.05**2)), 12)
    0.05
    """
    d = np.asarray(delta, dtype=float)
    z = d / np.sqrt(4.0 * math.pi**2 + d**2)
    return float(z) if z.ndim == 0 else z


def _dzeta_ddelta(delta: float) -> float:
    return 4.0 * math.pi**2 / (4.0 * math.pi**2 + delta**2) ** 1.5


# ---------------------------------------------------------------------------
# signal helpers (private: one engine shared by the public functions)
# ---------------------------------------------------------------------------

def _where(record: Record, channel: str) -> str:
    src = record.provenance.source
    return f"channel {channel!r} of {src}" if src else f"channel {channel!r}"


def _dominant_frequency(x: np.ndarray, fs: float, fmin: float, fmax: float) -> float:
    """Frequency of the dominant mode of a decay in [fmin, fmax] (see :func:`_dominant_mode`)."""
    return _dominant_mode(x, fs, fmin, fmax)[0]


def _dominant_mode(x: np.ndarray, fs: float, fmin: float, fmax: float) -> tuple[float, list]:
    """Frequency of the mode that dominates a decay in [fmin, fmax], interpolated,
    and the frequencies of the other clear peaks passed over.

    The dominant mode is the one with the most energy in the decay, not the
    tallest periodogram peak nor the largest initial amplitude: a decaying
    sine of amplitude ``A`` and decay rate ``sigma`` peaks at ``A / (2 sigma)``
    with a half-power width ``sigma / pi``, so a weaker, lightly damped higher
    mode can stand taller, and a higher mode with a larger initial
    acceleration that dies in a few tenths of a second holds little of the
    decay. Each peak (10% of the tallest or more) is scored by its energy,
    height squared times half-power width (``A^2 / (4 sigma)``, the integral
    of its power; resolution-limited for a decay that outlasts the record).
    """
    from scipy.signal import find_peaks

    n = x.size
    nfft = 1 << int(math.ceil(math.log2(max(8 * n, 256))))
    spec = np.abs(np.fft.rfft(x - np.mean(x), nfft))
    freq = np.fft.rfftfreq(nfft, 1.0 / fs)
    sel = np.flatnonzero((freq >= fmin) & (freq <= fmax))
    if sel.size < 3:
        return float("nan"), []
    k = sel[np.argmax(spec[sel])]
    pk, _ = find_peaks(spec[sel], prominence=0.1 * spec[k])
    others: list = []
    if pk.size > 1:
        def energy(j):
            lvl = spec[j] / math.sqrt(2.0)
            lo = j
            while lo > 0 and spec[lo - 1] >= lvl:
                lo -= 1
            hi = j
            while hi < spec.size - 1 and spec[hi + 1] >= lvl:
                hi += 1
            return spec[j] ** 2 * (hi - lo + 1)

        # switch only to a clear winner standing well out of the noise
        floor = 6.0 * float(np.median(spec[sel]))
        ref = 1.5 * energy(k)
        clear = [j for j in sel[pk] if j != k and spec[j] > floor]
        cands = [(energy(j), j) for j in clear if energy(j) > ref]
        if cands:
            others.append(float(freq[k]))
            k = max(cands)[1]
        others += [float(freq[j]) for j in clear if j != k]
    if 0 < k < spec.size - 1:
        y0, y1, y2 = np.log(spec[k - 1 : k + 2] + 1e-300)
        den = y0 - 2 * y1 + y2
        p = 0.5 * (y0 - y2) / den if den != 0 else 0.0
        return float((k + np.clip(p, -0.5, 0.5)) * fs / nfft), sorted(others)
    return float(freq[k]), sorted(others)


def _neighbour_modes(x: np.ndarray, fs: float, f0: float, f_floor: float):
    """Nearest spectral peaks below ``f0 / 1.25`` and within ``1.25 f0 .. 6 f0``
    whose prominence exceeds 10% of the peak at ``f0`` and which stand 6x
    above the median of the spectrum (None where there is none)."""
    from scipy import signal

    n = x.size
    nfft = 1 << int(math.ceil(math.log2(max(4 * n, 256))))
    # Hann window: rectangular side lobes (21%) would pass for modes
    spec = np.abs(np.fft.rfft((x - np.mean(x)) * np.hanning(n), nfft))
    freq = np.fft.rfftfreq(nfft, 1.0 / fs)
    k0 = int(np.argmin(np.abs(freq - f0)))
    ref = spec[max(k0 - 2, 0): k0 + 3].max()
    # a noise peak of the (Rayleigh-distributed) amplitude spectrum exceeds
    # 6x its median with probability ~1e-11 per bin; at 10% of a well-resolved
    # decay's peak, thousands of noise bins would pass for modes
    floor = 6.0 * float(np.median(spec[freq > f_floor])) if np.any(freq > f_floor) else 0.0
    pk, _ = signal.find_peaks(spec, prominence=0.1 * ref, height=floor)
    fp = freq[pk]
    fp = fp[np.abs(fp - f0) > 4.0 * fs / n]    # resolved from the main lobe
    below = fp[(fp > f_floor) & (fp < f0 / 1.25)]
    # up to 6 f0: a mode just above the default low-pass edge (2.5 f0) passes it
    # half-attenuated
    above = fp[(fp > 1.25 * f0) & (fp < 6.0 * f0)]
    return (float(below.max()) if below.size else None,
            float(above.min()) if above.size else None)


def _filter_sos(band: tuple, fs: float, order: int):
    """Butterworth band-pass ``[fmin, fmax]``, or low-pass when fmin is None."""
    from scipy import signal

    fmin, fmax = band
    if fmin is None:
        return signal.butter(order, fmax, btype="lowpass", fs=fs, output="sos")
    return signal.butter(order, [fmin, fmax], btype="bandpass", fs=fs, output="sos")


def _settling_time(sos, fs: float, tol: float = 1e-3) -> float:
    """Time after which the zero-phase filter's impulse response stays below
    ``tol`` times its peak (same on both sides: the kernel is symmetric)."""
    from scipy import signal

    n = 1 << 16
    imp = np.zeros(n)
    imp[n // 2] = 1.0
    h = np.abs(signal.sosfiltfilt(sos, imp, padtype=None))
    above = np.flatnonzero(h > tol * h.max())
    return float((above[-1] - n // 2) / fs) if above.size else 0.0


def _envelope(x: np.ndarray, fs: float, f0: float) -> np.ndarray:
    """Hilbert envelope smoothed over one period of ``f0``."""
    from scipy import signal

    env = np.abs(signal.hilbert(x))
    w = max(1, int(round(fs / f0)))
    if w > 1 and env.size > w:
        env = np.convolve(env, np.ones(w) / w, mode="same")
    return env


def _noise_floor(t: np.ndarray, env: np.ndarray, f0: float) -> float:
    """In-band noise RMS under a decaying envelope, or nan if never reached.

    Fits ``env^2 = A^2 exp(-2 sigma t) + N^2`` (the expected squared envelope
    of a decaying sinusoid in Gaussian noise, ``N^2 = 2 noise_rms^2``) in
    the log domain, so the decaying part and the floor weigh alike.
    """
    from scipy.optimize import least_squares

    step = max(1, int(env.size / max((t[-1] - t[0]) * f0 * 4.0, 1.0)))
    tt, e2 = t[::step] - t[0], np.maximum(env[::step], 1e-300) ** 2
    le = np.log(e2)
    if tt.size < 8:
        return float("nan")
    half = tt <= tt[-1] / 2.0
    slope = np.polyfit(tt[half], le[half], 1)[0] if np.count_nonzero(half) > 2 else 0.0
    p0 = np.array([le[0], max(-slope / 2.0, 1e-6), np.min(le)])

    def resid(p):
        return np.logaddexp(p[0] - 2.0 * p[1] * tt, p[2]) - le

    sol = least_squares(resid, p0)
    ln_a2, sigma, ln_n2 = sol.x
    # the floor is reached only if the decay falls well under it in the record
    if sigma <= 0 or ln_a2 - 2.0 * sigma * tt[-1] > ln_n2 - math.log(4.0):
        return float("nan")
    if not _floor_is_flat(tt, le, ln_a2, sigma, ln_n2, f0):
        return float("nan")
    return float(math.exp(0.5 * ln_n2) / math.sqrt(2.0))


def _floor_is_flat(tt: np.ndarray, le: np.ndarray, ln_a2: float, sigma: float,
                   ln_n2: float, f0: float) -> bool:
    """Whether the envelope really lies on a floor at the end of the record: the
    part after the fitted decay has fallen an e-fold under the floor lasts ten
    cycles or a tenth of the record, and falls there by less than a third. A
    decay whose damping falls with its amplitude slows down and bends like a
    decay reaching a floor, but it goes on falling."""
    t_cross = (ln_a2 - ln_n2) / (2.0 * sigma)
    tail = tt > t_cross + 1.0 / sigma
    dur = tt[-1] - (t_cross + 1.0 / sigma)
    if np.count_nonzero(tail) < 8 or dur < max(10.0 / f0, 0.1 * tt[-1]):
        return False
    slope = np.polyfit(tt[tail], le[tail], 1)[0]
    return bool(-0.5 * slope * dur < math.log(1.5))


def _rough_decay_rate(t: np.ndarray, env: np.ndarray) -> float:
    """Decay rate (1/s) of an envelope from its maximum to where it first falls
    to a fifth of it (a straight line through ln env); 0 where it does not fall."""
    i0 = int(np.argmax(env))
    below = np.flatnonzero(env[i0:] < 0.2 * env[i0])
    i1 = i0 + (int(below[0]) if below.size else env.size - i0 - 1)
    if i1 - i0 < 4:
        return 0.0
    slope = np.polyfit(t[i0:i1 + 1], np.log(np.maximum(env[i0:i1 + 1], 1e-300)), 1)[0]
    return float(max(-slope, 0.0))


def _spectral_noise(x: np.ndarray, fs: float, f0: float, sos, sigma: float = 0.0) -> float:
    """In-band noise RMS from the spectrum away from the mode.

    The Welch PSD of the (offset-removed, unfiltered) decay, its median over
    the filter's pass band outside ``f0 +/- max(2.5 lines, 25%, 1.3 sigma)`` (the median
    ignores other narrow peaks; corrected for its bias under the chi-square
    scatter of the averaged periodogram) is the noise density; times the
    equivalent noise bandwidth of the zero-phase filter (``int |H|^4 df``)
    it is the noise variance after the filter. The Hann window tapers each
    segment, so the decay leaks no broadband tail into the lines far from f0.
    """
    from scipy import signal
    from scipy.stats import chi2

    n = x.size
    # about eight averages, the resolution between f0 / 16 and f0 / 4
    nper = int(min(max(n // 4, 4.0 * fs / f0, 32), 16.0 * fs / f0, max(n // 2, 8)))
    if n < 16 or nper < 8:
        return float("nan")
    f, pxx = signal.welch(x - np.mean(x), fs, window="hann", nperseg=nper,
                          noverlap=nper // 2, detrend="constant")
    if sos is not None:
        _, h = signal.sosfreqz(sos, worN=f, fs=fs)
        g = np.abs(h) ** 4                       # forward and backward
    else:
        g = np.ones_like(f)
    df = f[1] - f[0]
    # a Hann-tapered decay of rate sigma leaks (as 1/f^6 in power) out to a few
    # sigma / (2 pi) of f0, a heavily damped one over much of the band
    excl = max(2.5 * df, 0.25 * f0, 1.3 * sigma)
    away = (g >= 0.25) & (np.abs(f - f0) > excl) & (f >= min(f0 / 4, 4 * df))
    away &= f < 0.49 * fs
    if np.count_nonzero(away) < 3:
        return float("nan")
    k_avg = max(1, (n - nper) // (nper // 2) + 1)
    density = float(np.median(pxx[away])) / (chi2.median(2 * k_avg) / (2 * k_avg))
    enbw = float(np.sum(g) * df)
    return math.sqrt(density * enbw) if density > 0 else float("nan")


def _find_peaks(x: np.ndarray, fs: float, f0: float) -> tuple[np.ndarray, np.ndarray]:
    """Alternating positive/negative peaks, one per half period, with parabolic
    interpolation of time and amplitude. Returns (times from x[0], amplitudes)."""
    from scipy import signal

    dist = max(1, int(0.7 * fs / f0))
    idx = []
    for s in (1.0, -1.0):
        k, _ = signal.find_peaks(s * x, distance=dist)
        k = k[(k > 0) & (k < x.size - 1)]
        k = k[s * x[k] > 0]
        idx.append(k)
    k_all = np.concatenate(idx)
    order = np.argsort(k_all)
    k_all = k_all[order]
    # keep alternation: of two consecutive same-sign extrema keep the larger
    keep: list[int] = []
    for k in k_all:
        if keep and np.sign(x[k]) == np.sign(x[keep[-1]]):
            if abs(x[k]) > abs(x[keep[-1]]):
                keep[-1] = k
            continue
        keep.append(k)
    k = np.asarray(keep, dtype=int)
    if k.size == 0:
        return np.empty(0), np.empty(0)
    y0, y1, y2 = x[k - 1], x[k], x[k + 1]
    den = y0 - 2.0 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(den != 0, 0.5 * (y0 - y2) / den, 0.0)
    p = np.clip(p, -0.5, 0.5)
    amp = y1 - 0.25 * (y0 - y2) * p
    return (k + p) / fs, amp


@dataclass
class _PeakFit:
    delta: float
    delta_std: float
    zeta: float
    zeta_std: float
    zeta_each: np.ndarray
    freq_hz: float
    freq_std_hz: float
    cycles: np.ndarray
    delta_n: float
    n_cycles: float
    ln_fit: np.ndarray
    design: np.ndarray


def _peak_decrement(t: np.ndarray, a: np.ndarray, f0: float) -> _PeakFit:
    """Decrement statistics from alternating peaks (times t, signed amplitudes a)."""
    # half-cycle index from the gaps between peaks (local, so a slightly
    # wrong f0 cannot accumulate over a long decay); a missed peak shows as
    # a gap of about two half periods
    gaps = np.diff(t)
    step = float(np.median(gaps)) if gaps.size else 0.5 / f0
    half = np.concatenate([[0.0], np.cumsum(np.maximum(np.round(gaps / step), 1.0))])
    cycles = half / 2.0
    la = np.log(np.abs(a))
    # regression ln|a| = c0 + c1*parity - delta*cycles; parity absorbs a
    # residual offset that lifts one sign of peaks and lowers the other
    parity = np.where(a > 0, 0.5, -0.5)
    cols = [np.ones_like(cycles), -cycles]
    if np.unique(parity).size == 2 and a.size >= 4:
        cols.append(parity)
    X = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(X, la, rcond=None)
    resid = la - X @ coef
    dof = max(a.size - X.shape[1], 1)
    s2 = float(resid @ resid) / dof
    cov = s2 * np.linalg.pinv(X.T @ X)
    delta = float(coef[1])
    delta_std = float(math.sqrt(max(cov[1, 1], 0.0)))
    # successive one-cycle estimates: same-sign peaks one cycle apart
    each = []
    for i in range(a.size):
        for j in range(i + 1, a.size):
            dc = cycles[j] - cycles[i]
            if dc >= 1.0:
                if dc == 1.0:
                    each.append(math.log(abs(a[i]) / abs(a[j])))
                break
    zeta_each = zeta_from_decrement(np.asarray(each, dtype=float)) if each else np.empty(0)
    # damped period from the peak times (half a period between peaks)
    if half[-1] >= 2:
        pt, pcov = np.polyfit(half, t, 1, cov=True) if a.size > 3 else (np.polyfit(half, t, 1), None)
        period = 2.0 * pt[0]
        period_std = 2.0 * math.sqrt(pcov[0, 0]) if pcov is not None else float("nan")
        freq = 1.0 / period
        freq_sd = period_std / period**2
    else:
        freq, freq_sd = float("nan"), float("nan")
    # decrement over the n whole cycles between the first and last same-sign peaks
    same = np.flatnonzero(np.sign(a) == np.sign(a[0]))
    n_cyc = float(cycles[same[-1]] - cycles[same[0]])
    delta_n = math.log(abs(a[same[0]]) / abs(a[same[-1]])) / n_cyc if n_cyc > 0 else float("nan")
    return _PeakFit(
        delta=delta, delta_std=delta_std, zeta=zeta_from_decrement(delta),
        zeta_std=_dzeta_ddelta(delta) * delta_std, zeta_each=zeta_each,
        freq_hz=float(freq), freq_std_hz=float(freq_sd), cycles=cycles,
        delta_n=float(delta_n), n_cycles=n_cyc, ln_fit=X @ coef, design=X,
    )


def _propagated_delta_std(pk: _PeakFit, times: np.ndarray, amps: np.ndarray,
                          cov_of_lag) -> float:
    """Standard error of the decrement from a model of the disturbance.

    The regression's own standard error assumes independent peak errors.
    In-band disturbance -- filtered noise, and above all the random response
    of the same mode to turbulence -- is correlated over many cycles, so the
    errors of successive peaks are too, and that error barely shows in the
    residual about the line. Peak ``i`` carries the error
    ``sign(a_i) n(t_i) / A_i`` in ln|a|, so with ``R`` the autocovariance of
    the disturbance ``n`` (``cov_of_lag``, a function of the lag in s),
    ``Var(delta) = c' S c``, ``S_ij = s_i s_j R(t_i - t_j) / (A_i A_j)`` and
    ``c`` the slope row of the least-squares solution.
    """
    if pk.design.shape[0] < 3:
        return float("nan")
    c = (np.linalg.pinv(pk.design.T @ pk.design) @ pk.design.T)[1]
    R = cov_of_lag(np.abs(times[:, None] - times[None, :]))
    w = np.sign(amps) / np.exp(pk.ln_fit)
    var = float(c @ (R * np.outer(w, w)) @ c)
    return math.sqrt(var) if var > 0 else float("nan")


def _propagated_freq_std(pk: _PeakFit, times: np.ndarray, amps: np.ndarray,
                         dist: "_Disturbance") -> float:
    """Standard error of the damped frequency (from the peak times) under the disturbance.

    A disturbance ``n`` moves the peak of ``a_i cos(w t)`` by ``n'(t_i) / (a_i w^2)``;
    the errors of successive peak times are correlated as the derivative of the
    disturbance is (``-R''`` of its autocovariance), which the straight-line fit
    to the peak times ignores. ``Var(period) = c' S c`` with ``c`` the slope row
    of that fit and ``S_ij = Cov(n'(t_i), n'(t_j)) / (a_i a_j w^4)``.
    """
    if times.size < 4 or dist is None:
        return float("nan")
    half = 2.0 * pk.cycles
    X = np.column_stack([half, np.ones_like(half)])
    c = np.linalg.pinv(X)[0]
    lag = np.abs(times[:, None] - times[None, :])
    R = dist.derivative_cov(lag)
    w = 2.0 * math.pi * pk.freq_hz
    g = np.sign(amps) / (np.exp(pk.ln_fit) * w**2)
    var_half = float(c @ (R * np.outer(g, g)) @ c)
    if not var_half > 0:
        return float("nan")
    return 2.0 * math.sqrt(var_half) * pk.freq_hz**2


def _mode_acov(lag: np.ndarray, sigma: float, wd: float) -> np.ndarray:
    """Autocorrelation (1 at lag 0) of a mode's stationary response to white force."""
    lag = np.abs(lag)
    return np.exp(-sigma * lag) * (np.cos(wd * lag) + sigma / wd * np.sin(wd * lag))


def _kernel_acov(sos, fs: float, settle_s: float) -> np.ndarray:
    """Autocorrelation (1 at lag 0, per sample lag) of white noise through the
    zero-phase filter ``sos`` whose kernel settles in ``settle_s`` (``[1.]``
    when unfiltered)."""
    from scipy import signal

    if sos is None:
        return np.ones(1)
    n = min(1 << 16, 1 << int(math.ceil(math.log2(8.0 * settle_s * fs + 256))))
    imp = np.zeros(n)
    imp[n // 2] = 1.0
    h = signal.sosfiltfilt(sos, imp, padtype=None)
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    spec = np.fft.rfft(h, nfft)
    ac = np.fft.irfft(np.abs(spec) ** 2, nfft)[:n]
    ac = ac / ac[0]
    keep = np.flatnonzero(np.abs(ac) > 1e-6)
    return ac[: keep[-1] + 1] if keep.size else ac[:1]


def _lag_sums(A: np.ndarray, B: np.ndarray, nlag: int) -> np.ndarray:
    """``sum_l sum_i A[i, l] B[i + k, l]`` for k = 0 .. nlag - 1, by FFT."""
    n = A.shape[0]
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    acc = np.zeros(nfft // 2 + 1, dtype=complex)
    for col in range(A.shape[1]):      # a column at a time: long segments
        acc += np.fft.rfft(A[:, col], nfft).conj() * np.fft.rfft(B[:, col], nfft)
    return np.fft.irfft(acc, nfft)[:nlag]


def _toeplitz_times(R: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``T X`` with ``T`` the symmetric Toeplitz matrix of first column ``R``
    (circulant embedding, power-of-two FFT)."""
    n = R.size
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    c = np.zeros(nfft)
    c[:n] = R
    c[nfft - n + 1:] = R[:0:-1]
    Fc = np.fft.rfft(c)
    return np.column_stack([np.fft.irfft(Fc * np.fft.rfft(X[:, col], nfft), nfft)[:n]
                            for col in range(X.shape[1])])


@dataclass
class _Disturbance:
    # variance estimates, unbiased hence possibly negative (a variance
    # component near zero scatters to both signs; clipping it at zero would
    # bias the propagated error up)
    mode_var: float       # random response of the mode (turbulence), unit^2
    noise_var: float      # measurement noise after the filter, unit^2
    sigma: float
    wd: float
    noise_acov: np.ndarray
    fs: float

    @property
    def mode_rms(self) -> float:
        return math.sqrt(max(self.mode_var, 0.0))

    @property
    def noise_rms(self) -> float:
        return math.sqrt(max(self.noise_var, 0.0))

    def derivative_cov(self, lag_s: np.ndarray) -> np.ndarray:
        """Autocovariance of the disturbance's rate: the mode part exactly (the
        velocity of a mode under white force), the noise part as the central
        difference over one sample each side that a three-point peak
        interpolation sees."""
        lag = np.abs(np.asarray(lag_s, dtype=float))
        wn2 = self.sigma**2 + self.wd**2
        mode = wn2 * np.exp(-self.sigma * lag) * (np.cos(self.wd * lag)
                                                  - self.sigma / self.wd * np.sin(self.wd * lag))
        k = np.rint(lag * self.fs).astype(int)
        kv = self.noise_acov

        def r(j):
            j = np.abs(j)
            return np.where(j < kv.size, kv[np.minimum(j, kv.size - 1)], 0.0)

        noise = (2.0 * r(k) - r(k + 2) - r(k - 2)) * self.fs**2 / 4.0
        return self.mode_var * mode + self.noise_var * noise

    def cov(self, lag_s: np.ndarray) -> np.ndarray:
        k = np.rint(np.asarray(lag_s) * self.fs).astype(int)
        rv = np.where(k < self.noise_acov.size,
                      self.noise_acov[np.minimum(k, self.noise_acov.size - 1)], 0.0)
        return self.mode_var * _mode_acov(lag_s, self.sigma, self.wd) + self.noise_var * rv


def _disturbance_model(fit: DampedSineFit, ts: np.ndarray, resid: np.ndarray,
                       fs: float, sos, settle_s: float) -> _Disturbance | None:
    """Disturbance under the decay, corrected for what the one-mode fit absorbed.

    The disturbance is modelled as the random response of the same mode to a
    broadband force (turbulence: autocorrelation of the fitted mode) plus
    measurement noise through the filter. The one-mode fit absorbs part of
    the disturbance -- most of the narrow-band mode response, which looks like
    a small change of amplitude, phase and decay rate -- so its residual
    ``r = (I - P) n`` (``P`` the hat matrix of the linearised fit) understates
    it. The expected lag sums of ``r`` are linear in the two variances,
    ``E[sum_i r_i r_i+k] = q^2 S_mode(k) + v^2 S_noise(k)`` with
    ``S = lag sums of (I - P) Sigma (I - P)``; matching them to the measured
    ones over the lags of the first four periods (least squares) gives ``q^2``
    and ``v^2`` undepleted. They are left unconstrained: a variance near zero
    scatters to both signs, and clipping it would bias the error up.
    """
    n = resid.size
    if n < 16:
        return None
    wd = TWO_PI * fit.freq_hz
    if not (abs(fit.zeta) < 1 and wd > 0):
        return None
    sigma = fit.zeta * wd / math.sqrt(1.0 - fit.zeta**2)
    tau = ts - fit.t0
    e = np.exp(-sigma * tau)
    a = fit.amplitude * math.cos(fit.phase_rad)
    b = -fit.amplitude * math.sin(fit.phase_rad)
    osc = e * (a * np.cos(wd * tau) + b * np.sin(wd * tau))
    J = np.column_stack([e * np.cos(wd * tau), e * np.sin(wd * tau), np.ones_like(tau),
                         tau * osc, tau * e * (b * np.cos(wd * tau) - a * np.sin(wd * tau))])
    norm = np.linalg.norm(J, axis=0)
    if not (np.all(np.isfinite(J)) and np.all(norm > 0)):
        return None
    Q, _ = np.linalg.qr(J / norm)
    nlag = int(min(n, max(8, round(4.0 * fs / fit.freq_hz))))
    lag = np.arange(n) / fs
    kv = _kernel_acov(sos, fs, settle_s)
    rv = np.zeros(n)
    rv[: min(n, kv.size)] = kv[:n]
    cols = []
    for R in (_mode_acov(lag, abs(sigma), wd), rv):
        B = _toeplitz_times(R, Q)
        D = Q @ (Q.T @ B)
        S = ((n - np.arange(nlag)) * R[:nlag] - _lag_sums(Q, B, nlag) - _lag_sums(B, Q, nlag)
             + _lag_sums(D, Q, nlag))
        cols.append(S)
    r0 = resid - resid.mean()
    g = _lag_sums(r0[:, None], r0[:, None], nlag)
    M = np.column_stack(cols)
    scale = np.abs(M).max(axis=0)
    scale[scale == 0] = 1.0
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(g))):
        return None
    x, *_ = np.linalg.lstsq(M / scale, g, rcond=None)
    x = x / scale
    return _Disturbance(mode_var=float(x[0]), noise_var=float(x[1]),
                        sigma=abs(sigma), wd=wd, noise_acov=kv, fs=fs)


# ---------------------------------------------------------------------------
# decay segment
# ---------------------------------------------------------------------------

@dataclass
class DecaySegment:
    """Where the free decay is in a record and how it was found.

    Attributes
    ----------
    channel : str
        Response channel.
    t_stop : float
        Time (s) the excitation stopped (or the given ``start``).
    t_start, t_end : float
        Analysed part of the decay (s), after skipping the stop transient and
        the filter's settling, up to the noise floor.
    f0 : float
        Dominant frequency of the decay (Hz), used to centre the band.
    band : tuple or None
        ``(fmin, fmax)`` of the zero-phase filter in Hz (``fmin`` None for a
        low-pass), None when unfiltered.
    offset : float
        Offset of the response (its unit), from the tail of the record.
    noise_level : float
        In-band noise RMS after the filter: from the spectrum away from the
        mode, or the floor the envelope settles on where that is higher (nan
        when neither can be measured).
    noise_from : str
        ``"spectrum away from the mode"`` or ``"floor of the envelope"``.
    passed_over : list of float
        Other clear spectral peaks (Hz) of the decay, not chosen as its mode.
    noise_stop : bool
        Whether the segment ends where the envelope meets the noise rule
        (False: at the end of the record).
    stop_from : str
        ``"input:<name>"``, ``"envelope"`` or ``"start"``.
    settle_s : float
        Settling time of the zero-phase band-pass (s).
    """

    channel: str
    t_stop: float
    t_start: float
    t_end: float
    f0: float
    band: tuple[float, float] | None
    offset: float
    noise_level: float
    stop_from: str
    settle_s: float
    filtered_signal: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0))
    sos: Any = field(repr=False, default=None)
    noise_from: str = ""
    passed_over: list = field(default_factory=list)
    noise_stop: bool = False

    def filtered(self, y: np.ndarray, offset: float) -> np.ndarray:
        """``y - offset`` through the segment's zero-phase filter."""
        from scipy import signal

        x = np.asarray(y, dtype=float) - offset
        return signal.sosfiltfilt(self.sos, x) if self.sos is not None else x


def check_band(fmin: float, fmax: float, fs: float, where: str) -> None:
    nyq = fs / 2.0
    if not (np.isfinite(fmin) and np.isfinite(fmax)) or fmin <= 0 or fmax >= nyq or fmin >= fmax:
        raise ParameterError(
            f"band-pass band [{fmin:g}, {fmax:g}] Hz for {where} is outside the usable "
            f"range: expected 0 < fmin < fmax < Nyquist = {nyq:g} Hz"
        )


def _stop_from_input(record: Record, name: str, where_y: str) -> float:
    u = record[name]
    t = record.time
    n = u.size
    ref = float(np.median(u[-max(n // 10, 1):]))
    dev = np.abs(u - ref)
    # third-largest deviation: a single spike does not set the scale, and a
    # short pulse (hammer) still does
    amp = float(np.partition(dev, -3)[-3]) if dev.size >= 3 else float(dev.max())
    where_u = _where(record, name)
    if not np.isfinite(amp) or amp <= 0:
        raise EstimationError(
            f"input {where_u} never moves (constant {ref:g}); no dwell to stop, "
            f"so no free decay of {where_y}"
        )
    active = np.flatnonzero(dev > 0.1 * amp)
    last = int(active[-1])
    if last >= n - max(n // 100, 3):
        raise EstimationError(
            f"no decay in the record: input {where_u} is still active at the end "
            f"(above 10% of its amplitude until t={t[last]:.4g} s of {t[-1]:.4g} s)"
        )
    return float(t[min(last + 1, n - 1)])


def _stopping_input(record: Record, names: list, where_y: str) -> str | None:
    """Of several input channels, the one that moves most clearly and then
    stops: largest ratio of its motion to its residual motion in the last 10%
    of the record (at least 5); None when no input does that."""
    best, best_ratio = None, 5.0
    for name in names:
        u = np.asarray(record[name], dtype=float)
        if u.size < 3 or not np.all(np.isfinite(u)):
            continue
        tail = u[-max(u.size // 10, 1):]
        ref = float(np.median(tail))
        amp = float(np.partition(np.abs(u - ref), -3)[-3])
        quiet = float(np.percentile(np.abs(tail - ref), 99))
        ratio = amp / quiet if quiet > 0 else (math.inf if amp > 0 else 0.0)
        if ratio > best_ratio:
            try:
                _stop_from_input(record, name, where_y)
            except EstimationError:
                continue
            best, best_ratio = name, ratio
    return best


@dataclass(frozen=True)
class DecayOptions(OptionSet):
    """How the free decay is found and filtered (:func:`decay_segment`).

    Attributes
    ----------
    input : str, optional
        Excitation channel; default the record's only ``input``-role channel,
        or of several the one that clearly moves and then stops (a dwell on
        one of four surfaces). The decay starts where it stops. Without one
        the stop is taken from the response envelope (last time it is at 90%
        of its maximum).
    start : float, optional
        Time (s) the free decay starts; overrides the detection. No extra
        transient is skipped then.
    fmin, fmax : float, optional
        Band-pass edges (Hz). Default: a low-pass at ``2.5 f0`` (``f0`` the
        decay's dominant frequency) and no high-pass, the offset being
        subtracted instead; where another mode shows in the decay's spectrum
        below ``f0/1.25`` or in ``1.25 f0 .. 6 f0``, the edge on that side
        goes to the geometric mean of the two frequencies. Give both for a
        narrow band when two modes are closer than that.
    filter : bool
        Band-pass the response (default True).
    order : int
        Butterworth order of the band-pass (applied forward and backward).
    noise_factor : float
        The segment ends where the smoothed envelope falls to this many times
        the in-band noise level (measured from the spectrum away from the
        mode, or the floor the envelope settles on, where that is higher).
    """

    input: str | None = None
    start: float | None = None
    fmin: float | None = None
    fmax: float | None = None
    filter: bool = True
    order: int = 4
    noise_factor: float = 20.0

    _caller = "decay_segment"


def decay_segment(record: Record, channel: str, *, options: DecayOptions | None = None,
                  **kwargs: Any) -> DecaySegment:
    """Find the free decay of ``channel`` in a dwell-then-stop record.

    (A high-pass edge chosen automatically -- towards a spectral peak below
    the mode, which may be drift rather than a mode -- is dropped again when
    its settling leaves no usable decay.)

    Parameters
    ----------
    record : Record
    channel : str
        Response channel.
    options : DecayOptions, optional
        Excitation, start, band and filter (see :class:`DecayOptions`).
    **kwargs
        Fields of :class:`DecayOptions` by keyword (``input``, ``start``,
        ``fmin``, ``fmax``, ``filter``, ``order``, ``noise_factor``); they
        override ``options``.

    Returns
    -------
    DecaySegment
    """
    opts = DecayOptions.build(options, **kwargs)
    used: dict = {}
    try:
        return _decay_segment(record, channel, opts, used=used)
    except EstimationError as first:
        if not used.get("auto_highpass"):
            raise
        try:
            return _decay_segment(record, channel, opts, used=None)
        except EstimationError:
            raise first from None


def _decay_segment(record: Record, channel: str, opts: DecayOptions | None = None,
                   used: dict | None = None) -> DecaySegment:
    """Body of :func:`decay_segment` (``used`` reports the automatic choices made)."""
    from scipy import signal

    opts = DecayOptions() if opts is None else opts
    input, start, fmin, fmax = opts.input, opts.start, opts.fmin, opts.fmax
    filter, order, noise_factor = opts.filter, opts.order, opts.noise_factor
    where = _where(record, channel)
    y = record[channel]
    fs = record.fs
    t = record.time
    nyq = fs / 2.0
    if not np.all(np.isfinite(y)):
        bad = int(np.flatnonzero(~np.isfinite(y))[0])
        raise EstimationError(f"{where} has a non-finite sample at row {bad}")
    if y.size < 16:
        raise EstimationError(f"{where} has only {y.size} samples; a decay needs more")
    if np.ptp(y) == 0:
        raise EstimationError(f"{where} is constant ({y[0]:g}): no oscillation, no decay")
    for name, val in (("fmin", fmin), ("fmax", fmax)):
        if val is not None and not (np.isfinite(val) and 0 < val < nyq):
            raise ParameterError(
                f"band-pass {name} = {val:g} Hz for {where} is outside the usable range: "
                f"expected 0 < {name} < Nyquist = {nyq:g} Hz"
            )
    if fmin is not None and fmax is not None:
        check_band(fmin, fmax, fs, where)
    # excitation
    if input is None and start is None:
        ins = [c for c in record.by_role("input") if c != channel]
        # several inputs (a model with four surfaces, one dwelling): the one
        # that stops; none stopping clearly -> the response envelope
        input = ins[0] if len(ins) == 1 else _stopping_input(record, ins, where)
    if start is not None:
        if not (t[0] <= start < t[-1]):
            raise ParameterError(
                f"start {start:g} s is outside the record {where} ({t[0]:g}..{t[-1]:g} s)"
            )
        t_stop, stop_from = float(start), "start"
    elif input is not None:
        t_stop, stop_from = _stop_from_input(record, input, where), f"input:{input}"
    else:
        t_stop, stop_from = None, "envelope"
    # dominant frequency: of the decay when the stop is known, else of the whole record
    lo_search = max(4.0 / (t[-1] - t[0]), fs / y.size)
    lo = fmin if fmin is not None else lo_search
    hi = fmax if fmax is not None else 0.45 * fs
    if input is not None and start is None and fmin is None and fmax is None:
        fd = _dominant_frequency(record[input][t < t_stop], fs, lo_search, 0.45 * fs)
        if np.isfinite(fd):
            lo, hi = fd / 1.5, min(fd * 1.5, 0.45 * fs)
    seg0 = y[t >= t_stop] if t_stop is not None else y
    f0, passed_over = _dominant_mode(seg0, fs, lo, hi)
    if not np.isfinite(f0):
        raise EstimationError(f"{where}: no spectral peak between {lo:g} and {hi:g} Hz")
    # zero-phase Butterworth filter around the mode. The default is a
    # low-pass at 2.5 f0 only: a high-pass edge below f0 has poles that ring
    # longer than a well-damped decay, so the offset is subtracted instead
    # (the parity term of the peak regression absorbs what is left of it).
    # Where another mode rings nearby, an edge goes half-way (geometric) to it.
    offset = float(np.median(y[-max(y.size // 10, 1):]))
    if filter:
        f_lo, f_hi = _neighbour_modes(seg0, fs, f0, lo_search)
        # used=None: the retry without an automatic high-pass edge
        auto_lo = math.sqrt(f_lo * f0) if f_lo is not None and used is not None else None
        if used is not None:
            used["auto_highpass"] = auto_lo is not None and fmin is None
        auto_hi = min(math.sqrt(f_hi * f0), 2.5 * f0) if f_hi is not None else 2.5 * f0
        band = (fmin if fmin is not None else auto_lo,
                fmax if fmax is not None else min(auto_hi, 0.9 * nyq))
        if band[0] is not None:
            check_band(band[0], band[1], fs, where)
        sos = _filter_sos(band, fs, order)
        settle = _settling_time(sos, fs)
        yf = signal.sosfiltfilt(sos, y - offset)
    else:
        band, sos, settle = None, None, 0.0
        yf = y - offset
    env = _envelope(yf, fs, f0)
    if t_stop is None:
        core = (t >= t[0] + settle) & (t <= t[-1] - settle)
        if not np.any(core):
            core = np.ones_like(t, dtype=bool)
        emax = env[core].max()
        i_stop = int(np.flatnonzero(core & (env >= 0.9 * emax))[-1])
        after = env[i_stop:][t[i_stop:] <= t[-1] - settle]
        if after.size == 0 or after.min() > 0.5 * emax:
            raise EstimationError(
                f"no decay in the record: the response {where} never falls (its envelope "
                f"stays above half its maximum after t={t[i_stop]:.4g} s)"
            )
        t_stop = float(t[i_stop])
    # skip the stop transient: one period, and the filter's settling from the stop
    if stop_from == "start":
        t_start = max(t_stop, t[0] + settle)
    else:
        t_start = t_stop + max(1.0 / f0, settle)
    t_last = t[-1] - settle
    usable = (t >= t_start) & (t <= t_last)
    if np.count_nonzero(usable) < 4:
        raise EstimationError(
            f"decay of {where} too short: {t_start:.4g}..{t_last:.4g} s after skipping "
            f"the stop transient and the filter settling ({settle:.3g} s)"
        )
    # the noise where the signal is not (the spectrum away from the mode), or
    # the floor the envelope settles on where it really does (turbulence
    # response of the mode, which the spectrum attributes to the mode)
    rate = _rough_decay_rate(t[usable], env[usable])
    if used is not None and used.get("auto_highpass") and settle * rate > 1.0:
        raise EstimationError(
            f"decay of {where}: the settling ({settle:.3g} s) of the automatic high-pass at "
            f"{band[0]:.3g} Hz outlasts the decay's time constant ({1.0 / rate:.3g} s)"
        )
    noise_sp = _spectral_noise(y[usable] - offset, fs, f0, sos, rate)
    noise_env = _noise_floor(t[usable], env[usable], f0)
    noise, noise_from = noise_sp, "spectrum away from the mode"
    if np.isfinite(noise_env) and not noise_env <= noise_sp:
        noise, noise_from = noise_env, "floor of the envelope"
    t_end, noise_stop = t_last, False
    if np.isfinite(noise):
        below = np.flatnonzero(usable & (env < noise_factor * noise))
        if below.size:
            t_end = float(t[below[0]])
            noise_stop = True
        if t_end < t_start + 1.0 / f0:
            raise EstimationError(
                f"no decay above the noise floor in {where} after t={t_start:.4g} s: the "
                f"envelope is already under {noise_factor:g} x the noise level ({noise:.3g})"
            )
    if used is not None and used.get("auto_highpass") and t_end - t_start < 3.0 / f0:
        raise EstimationError(
            f"decay of {where} too short: {t_start:.4g}..{t_end:.4g} s, under 3 cycles after "
            f"the settling ({settle:.3g} s) of the automatic high-pass at {band[0]:.3g} Hz"
        )
    return DecaySegment(
        channel=channel, t_stop=float(t_stop), t_start=float(t_start), t_end=float(t_end),
        f0=float(f0), band=band, offset=offset, noise_level=noise, stop_from=stop_from,
        settle_s=float(settle), filtered_signal=yf, sos=sos, noise_from=noise_from,
        passed_over=passed_over, noise_stop=noise_stop,
    )


# ---------------------------------------------------------------------------
# damped-sine fit
# ---------------------------------------------------------------------------

@dataclass
class DampedSineFit(Result):
    """Least-squares fit ``y = A exp(-sigma t) cos(wd t + phi) + offset``.

    Attributes
    ----------
    zeta, zeta_std : float
        Damping ratio ``sigma / sqrt(sigma^2 + wd^2)`` and its 1-sigma
        uncertainty (from the Jacobian, with the residual's autocovariance in
        a sandwich estimate where that is larger than the white-residual
        value: filtered noise and turbulence response are coloured; still
        optimistic for disturbance the fit absorbs).
    freq_hz, freq_std_hz : float
        Damped frequency ``wd / 2 pi``.
    freq_natural_hz : float
    amplitude, phase_rad, offset, offset_std : float
        At the segment start ``t0``.
    t0 : float
    rms_residual : float
    fit_percent : float
        ``100 (1 - |resid| / |y - mean y|)``.
    """

    zeta: float
    zeta_std: float
    freq_hz: float
    freq_std_hz: float
    freq_natural_hz: float
    amplitude: float
    phase_rad: float
    offset: float
    offset_std: float
    t0: float
    rms_residual: float
    fit_percent: float

    def model(self, t: np.ndarray) -> np.ndarray:
        """The fitted curve at times ``t`` (s)."""
        wd = TWO_PI * self.freq_hz
        sigma = self.zeta * wd / math.sqrt(1.0 - self.zeta**2)
        tau = np.asarray(t, dtype=float) - self.t0
        return self.amplitude * np.exp(-sigma * tau) * np.cos(wd * tau + self.phase_rad) + self.offset


def _coloured_meat(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``J' Sigma J`` with ``Sigma`` the Toeplitz matrix of the residual's
    (biased, hence positive semi-definite) autocovariance, by FFT."""
    n, p = J.shape
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    R = np.abs(np.fft.rfft(r - r.mean(), nfft)) ** 2 / n      # spectrum of the autocovariance
    F = np.fft.rfft(J, nfft, axis=0)
    # sum_ij J_i R(i - j) J_j = (1/nfft) sum_f conj(F_a) R F_b (real parts, one-sided)
    w = np.full(R.size, 2.0)
    w[0] = 1.0
    if nfft % 2 == 0:
        w[-1] = 1.0
    M = (F.conj().T * (w * R)) @ F / nfft
    return M.real


def damped_sine_fit(
    t: np.ndarray, y: np.ndarray, *, freq_hz: float, zeta: float = 0.02,
) -> DampedSineFit:
    """Fit one exponentially decaying sinusoid plus offset to ``(t, y)``.

    Parameters
    ----------
    t, y : ndarray
        Times (s) and samples of the decay segment.
    freq_hz : float
        Starting value for the damped frequency (Hz).
    zeta : float
        Starting value for the damping ratio (may be negative).

    Returns
    -------
    DampedSineFit

    Examples
    --------
    >>> t = np.arange(2000) / 100.0
    >>> y = 3 * np.exp(-0.02 * 2 * np.pi * t) * np.cos(2 * np.pi * t) + 0.5
    >>> round(damped_sine_fit(t, y, freq_hz=1.05).zeta, 4)
    0.02
    """
    from scipy.optimize import least_squares

    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 8:
        raise EstimationError(f"damped-sine fit needs at least 8 samples, got {t.size}")
    t0 = float(t[0])
    tau = t - t0
    scale = float(np.std(y)) or 1.0
    yn = y / scale

    def basis(sigma, wd):
        e = np.exp(-sigma * tau)
        return np.column_stack([e * np.cos(wd * tau), e * np.sin(wd * tau), np.ones_like(tau)])

    wd0 = TWO_PI * freq_hz
    sigma0 = zeta * wd0 / math.sqrt(max(1.0 - zeta**2, 1e-6))
    lin, *_ = np.linalg.lstsq(basis(sigma0, wd0), yn, rcond=None)
    p0 = np.array([sigma0, wd0, *lin])

    def resid(p):
        with np.errstate(over="ignore", invalid="ignore"):
            r = basis(p[0], p[1]) @ p[2:] - yn
        return np.where(np.isfinite(r), r, 1e150)

    sol = least_squares(resid, p0, method="lm", x_scale="jac")
    if not sol.success or not np.all(np.isfinite(sol.x)):
        raise EstimationError(f"damped-sine fit did not converge: {sol.message}")
    sigma, wd, a, b, c = sol.x
    if wd < 0:
        wd, b = -wd, -b
    r = sol.fun
    dof = max(t.size - 5, 1)
    s2 = float(r @ r) / dof
    J = sol.jac
    try:
        JtJi = np.linalg.inv(J.T @ J)
        cov = JtJi * s2
        cov_c = JtJi @ _coloured_meat(J, r) @ JtJi * (t.size / dof)
    except np.linalg.LinAlgError:
        cov = cov_c = np.full((5, 5), np.nan)
    wn2 = sigma**2 + wd**2
    z = sigma / math.sqrt(wn2)
    # gradient of zeta with respect to (sigma, wd)
    g = np.array([wd**2 / wn2**1.5, -sigma * wd / wn2**1.5])
    z_var = max(float(g @ cov[:2, :2] @ g), float(g @ cov_c[:2, :2] @ g))
    cov = np.where(np.diag(cov_c) > np.diag(cov), np.diag(cov_c), np.diag(cov)) * np.eye(5)
    amp = math.hypot(a, b) * scale
    phase = math.atan2(-b, a)
    fitp = fit_percent(yn + r, yn)  # r = model - yn
    return DampedSineFit(
        zeta=float(z), zeta_std=math.sqrt(max(z_var, 0.0)),
        freq_hz=float(wd / TWO_PI), freq_std_hz=float(math.sqrt(max(cov[1, 1], 0.0)) / TWO_PI),
        freq_natural_hz=float(math.sqrt(wn2) / TWO_PI), amplitude=float(amp),
        phase_rad=float(phase), offset=float(c * scale),
        offset_std=float(math.sqrt(max(cov[4, 4], 0.0)) * scale), t0=t0,
        rms_residual=float(math.sqrt(float(r @ r) / r.size) * scale), fit_percent=float(fitp),
    )


# ---------------------------------------------------------------------------
# logarithmic decrement
# ---------------------------------------------------------------------------

@dataclass(eq=False)
class DecayResult(Result):
    """Damping of one free decay by logarithmic decrement.

    Attributes
    ----------
    zeta : float
        Damping ratio from the regression of ln|peak| against cycle index
        (negative for a growing oscillation; never clipped).
    zeta_std : float
        1-sigma uncertainty of ``zeta``: the regression standard error, or
        where larger the in-band disturbance propagated to the decrement --
        the random response to turbulence is correlated over many cycles,
        which the scatter about the regression line does not show
        (``params["zeta_std_from"]`` says which). The disturbance is the
        random response of the mode (its autocorrelation from the fitted
        mode) plus filtered measurement noise, their levels
        (``params["disturbance_mode_rms"]``, ``["disturbance_noise_rms"]``)
        taken from the residual of the damped-sine fit and corrected for the
        part of the disturbance that fit absorbs.
    zeta_each : ndarray
        One estimate per pair of same-sign peaks one cycle apart.
    zeta_each_mean, zeta_each_std : float
        Mean and sample standard deviation of ``zeta_each``.
    delta, delta_std : float
        Logarithmic decrement per cycle (regression) and its uncertainty.
    delta_n_cycles, n_cycles : float
        Decrement per cycle over the ``n_cycles`` whole cycles between the
        first and last same-sign peaks, ``ln(a_0 / a_n) / n``.
    n_peaks : int
        Peaks used (both signs).
    freq_hz, freq_std_hz : float
        Damped frequency from the peak spacing (Hz) -- the truth it estimates
        is ``omega_d / 2 pi`` -- and its std: the straight-line fit's, or
        where larger the disturbance model propagated to the peak times
        (:func:`_propagated_freq_std`; ``params["freq_std_from"]`` says which,
        ``params["freq_std_regression"]`` keeps the fit's).
    freq_natural_hz : float
        ``freq_hz / sqrt(1 - zeta^2)``.
    t_stop, t_start, t_end : float
        Stop of the excitation and the analysed segment (s).
    peak_times, peak_amplitudes : ndarray
        Peaks used (s; signed, in the channel's unit, offset removed).
    zeta_unfiltered, zeta_unfiltered_std : float
        The same regression on the unfiltered, offset-removed signal (nan if
        it finds fewer than three peaks).
    unfiltered_peak_times, unfiltered_peak_amplitudes : ndarray
    fit : DampedSineFit or None
        Damped-sinusoid least-squares fit (with offset) of the same segment,
        after the same filter when filtering (a second mode in the raw
        signal biases a one-mode fit); a cross-check of the peak method.
    band : tuple or None
        ``(fmin, fmax)`` of the filter in Hz (``fmin`` None: low-pass only);
        None when unfiltered.
    channel, unit, run_id : str
    tags : dict
        The record's tags (configuration, dynamic pressure...), for trends.
    stable : bool
        False when the oscillation grows (``zeta < 0``).
    segment_time, segment_signal, segment_filtered : ndarray
        The analysed segment (for plotting).
    offset : float
        Offset removed from the response (its unit).
    noise_level : float
        In-band noise RMS (nan if unknown).
    peak_ln_fit : ndarray
        The regression's fitted ln|peak| at each peak used.
    params : dict
        Everything that determines the result.
    provenance : Provenance
    """

    zeta: float
    zeta_std: float
    zeta_each: np.ndarray
    zeta_each_mean: float
    zeta_each_std: float
    delta: float
    delta_std: float
    delta_n_cycles: float
    n_cycles: float
    n_peaks: int
    freq_hz: float
    freq_std_hz: float
    freq_natural_hz: float
    t_stop: float
    t_start: float
    t_end: float
    peak_times: np.ndarray
    peak_amplitudes: np.ndarray
    zeta_unfiltered: float
    zeta_unfiltered_std: float
    unfiltered_peak_times: np.ndarray
    unfiltered_peak_amplitudes: np.ndarray
    fit: DampedSineFit | None
    band: tuple[float, float] | None
    channel: str
    unit: str
    run_id: str
    tags: dict
    stable: bool
    segment_time: np.ndarray = field(repr=False)
    segment_signal: np.ndarray = field(repr=False)
    segment_filtered: np.ndarray = field(repr=False)
    offset: float = 0.0
    noise_level: float = float("nan")
    peak_ln_fit: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0))
    params: dict = field(default_factory=dict)
    provenance: Provenance = field(default_factory=Provenance)
    #: ``{amplitude, zeta, freq_hz}`` (lists, one entry per amplitude window,
    #: largest amplitude first) and ``statement``; see :func:`amplitude_dependence`.
    amplitude_dependence: dict = field(default_factory=dict)
    #: What is doubtful about the estimate (negative damping, a cross-check
    #: disagreeing, damping that changes with amplitude, a span cut short).
    warnings: list = field(default_factory=list)
    #: The cross-checks, always computed: decrement vs damped-sine fit (zeta,
    #: frequency) and vs the envelope fit, ``{check, quantity, value, std, other,
    #: other_std, agrees}``.
    checks: list = field(default_factory=list)
    #: The choices the defaults made (mode, band, span, noise floor), in words.
    notes: list = field(default_factory=list)
    #: The Hilbert-envelope fit of the same segment (:func:`envelope_fit`).
    envelope: Any = None

    @property
    def peak_ln_amplitudes(self) -> np.ndarray:
        """ln|peak| of the peaks used (what the regression fits)."""
        return np.log(np.abs(self.peak_amplitudes))

    @property
    def unfiltered_peak_ln_amplitudes(self) -> np.ndarray:
        """ln|peak| of the unfiltered signal's peaks."""
        return np.log(np.abs(self.unfiltered_peak_amplitudes))

    @property
    def zeta_fit(self) -> float:
        """Damping ratio of the damped-sine fit (nan without a fit)."""
        return self.fit.zeta if self.fit is not None else float("nan")

    def summary(self) -> dict:
        """JSON-ready summary (the ``sysid logdec --json`` object)."""
        f = self.fit
        return {
            "channel": self.channel,
            "zeta": self.zeta,
            "zeta_std": self.zeta_std,
            "zeta_each": [float(z) for z in self.zeta_each],
            "zeta_each_mean": self.zeta_each_mean,
            "zeta_each_std": self.zeta_each_std,
            "n_each": int(self.zeta_each.size),
            "freq_hz": self.freq_hz,
            "freq_damped_hz": self.freq_hz,
            "freq_std_hz": self.freq_std_hz,
            "freq_natural_hz": self.freq_natural_hz,
            "n_peaks": self.n_peaks,
            "t_stop": self.t_stop,
            "t_start": self.t_start,
            "t_end": self.t_end,
            "delta": self.delta,
            "delta_std": self.delta_std,
            "delta_n_cycles": self.delta_n_cycles,
            "n_cycles": self.n_cycles,
            "stable": self.stable,
            "zeta_fit": f.zeta if f else None,
            "zeta_fit_std": f.zeta_std if f else None,
            "freq_fit_hz": f.freq_hz if f else None,
            "zeta_unfiltered": self.zeta_unfiltered,
            "zeta_unfiltered_std": self.zeta_unfiltered_std,
            "band": list(self.band) if self.band else None,
            "offset": self.offset,
            "noise_level": self.noise_level,
            "peaks": [{"t": float(a), "amplitude": float(b)}
                      for a, b in zip(self.peak_times, self.peak_amplitudes)],
            "amplitude_dependence": dict(self.amplitude_dependence),
            "zeta_envelope": self.envelope.zeta if self.envelope else None,
            "zeta_envelope_std": self.envelope.zeta_std if self.envelope else None,
            "warnings": list(self.warnings),
            "checks": [dict(c) for c in self.checks],
            "notes": list(self.notes),
            "params": {k: v for k, v in self.params.items() if k != "cycles"},
        }

    def to_pandas(self):
        """One row per peak used: time, signed amplitude, cycle index, ln|a|."""
        import pandas as pd

        cycles = self.params.get("cycles", [np.nan] * self.n_peaks)
        df = pd.DataFrame({
            "time_s": self.peak_times,
            "amplitude": self.peak_amplitudes,
            "cycle": np.asarray(cycles, dtype=float),
            "ln_amplitude": self.peak_ln_amplitudes,
        })
        df.attrs.update({k: v for k, v in self.summary().items() if k not in ("peaks",)})
        return df

    def plot(self, ax: Any = None, **kwargs: Any):
        """Decay, peaks and ln|peak| regression; see :func:`sysid.plot.decay.plot_decay`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.decay import plot_decay

        return plot_decay(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html(f"Log decrement of {self.channel}" + (f" ({self.run_id})"
                                                                  if self.run_id else ""), {
            "zeta": f"{format_uncertain(self.zeta, self.zeta_std)}",
            "damped frequency (Hz)": self.freq_hz,
            "peaks used": self.n_peaks,
            "segment (s)": [self.t_start, self.t_end],
            "damped-sine fit zeta": self.fit.zeta if self.fit is not None else None,
            "unfiltered zeta": self.zeta_unfiltered,
        })

    def __repr__(self) -> str:
        return (
            f"<DecayResult {self.channel}: zeta={format_uncertain(self.zeta, self.zeta_std)}, "
            f"f={self.freq_hz:.5g} Hz, {self.n_peaks} peaks, "
            f"{self.t_start:.4g}..{self.t_end:.4g} s>"
        )


def log_decrement(
    record: Record,
    channel: str,
    *,
    min_peaks: int = 3,
    options: DecayOptions | None = None,
    **kwargs: Any,
) -> DecayResult:
    """Damping ratio of a free decay by logarithmic decrement.

    Finds the decay (:func:`decay_segment`), band-passes it around the mode
    (zero-phase Butterworth), takes the alternating peaks of both signs with
    parabolic interpolation, and regresses ln|peak| on cycle index:
    ``delta`` is minus the slope and ``zeta = delta / sqrt(4 pi^2 + delta^2)``.
    The same is done on the unfiltered signal for comparison, and a
    damped-sinusoid fit of the segment is attached as a cross-check.

    Parameters
    ----------
    record : Record
    channel : str
        Response channel.
    min_peaks : int
        Fewest peaks accepted (default 3).
    options : DecayOptions, optional
        How the decay is found and filtered; the fields of
        :class:`DecayOptions` by keyword (``input``, ``start``, ``fmin``,
        ``fmax``, ``filter``, ``order``, ``noise_factor``) override it.

    Returns
    -------
    DecayResult

    Raises
    ------
    EstimationError
        No decay in the record, or fewer than ``min_peaks`` usable peaks.
    ParameterError
        Band outside (0, Nyquist), or ``start`` outside the record.

    Examples
    --------
    >>> import sysid
    >>> fs, z, f = 200.0, 0.03, 1.5
    >>> t = np.arange(int(30 * fs)) / fs
    >>> wd = 2 * np.pi * f * np.sqrt(1 - z**2)
    >>> y = np.exp(-z * 2 * np.pi * f * t) * np.cos(wd * t) + 0.2
    >>> rec = sysid.Record(y, fs, ["y"])
    >>> res = log_decrement(rec, "y", start=0.0)
    >>> round(res.zeta, 4), round(res.freq_natural_hz, 3)
    (0.03, 1.5)
    """
    opts = DecayOptions.build(options, caller="log_decrement", **kwargs)
    where = _where(record, channel)
    if min_peaks < 3:
        raise ParameterError(f"min_peaks must be at least 3, got {min_peaks}")
    seg = decay_segment(record, channel, options=opts)
    filter = opts.filter
    fs = record.fs
    t = record.time
    y = record[channel]
    sel = (t >= seg.t_start) & (t <= seg.t_end)
    ts, ys, yfs = t[sel], y[sel], seg.filtered_signal[sel]
    f0 = seg.f0
    fit, offset, yfs = _decay_fit(seg, y, sel, ts, ys, yfs, filter)
    pt, pa, noise, _ = _usable_peaks(seg, fit, ts, yfs if filter else ys - offset,
                                              fs, where, opts, min_peaks)
    pk = _peak_decrement(pt, pa, f0)
    delta_std, zeta_std, std_from, dist = _decrement_std(
        pk, pt, pa, fit, ts, yfs if filter else ys, fs, seg, filter)
    freq_std, freq_from = _freq_std(pk, pt, pa, dist)
    # unfiltered comparison on the same segment
    ut, ua = _peaks_from(ys - offset, ts, fs, f0)
    if filter and ut.size >= 3:
        upk = _peak_decrement(ut, ua, f0)
        z_unf, z_unf_std = upk.zeta, upk.zeta_std
    elif not filter:
        z_unf, z_unf_std = pk.zeta, zeta_std
    else:
        z_unf, z_unf_std = float("nan"), float("nan")
    each = pk.zeta_each
    zeta = pk.zeta
    fn = pk.freq_hz / math.sqrt(1.0 - zeta**2) if abs(zeta) < 1 else float("nan")
    ch = record.channel(channel)
    params = _decrement_params(opts, seg, pk, fs, min_peaks, std_from, dist)
    params.update(freq_std_from=freq_from, freq_std_regression=pk.freq_std_hz)
    amp_dep = amplitude_dependence(pt, pa, f0)
    env = envelope_fit(ts, yfs if filter else ys - offset, pk.freq_hz)
    checks = _cross_checks(zeta, zeta_std, pk.freq_hz, freq_std, fit, env)
    warns = _decay_warnings(zeta, zeta_std, fit, amp_dep, checks) + _span_warnings(seg, opts, ts)
    params.update(noise_from=seg.noise_from, mode_passed_over_hz=list(seg.passed_over))
    notes = _decay_notes(seg, opts, ts, noise)
    return DecayResult(
        amplitude_dependence=amp_dep, warnings=warns, checks=checks, notes=notes, envelope=env,
        zeta=zeta, zeta_std=zeta_std, zeta_each=each,
        zeta_each_mean=float(np.mean(each)) if each.size else float("nan"),
        zeta_each_std=float(np.std(each, ddof=1)) if each.size > 1 else float("nan"),
        delta=pk.delta, delta_std=delta_std, delta_n_cycles=pk.delta_n,
        n_cycles=pk.n_cycles, n_peaks=int(pt.size), freq_hz=pk.freq_hz,
        freq_std_hz=float(freq_std), freq_natural_hz=float(fn), t_stop=seg.t_stop,
        t_start=float(ts[0]), t_end=float(ts[-1]), peak_times=pt, peak_amplitudes=pa,
        zeta_unfiltered=float(z_unf), zeta_unfiltered_std=float(z_unf_std),
        unfiltered_peak_times=ut, unfiltered_peak_amplitudes=ua, fit=fit, band=seg.band,
        channel=channel, unit=ch.unit, run_id=record.id, tags=dict(record.tags),
        stable=bool(zeta >= 0), segment_time=ts, segment_signal=ys - offset,
        segment_filtered=yfs, offset=float(offset), noise_level=float(noise),
        peak_ln_fit=pk.ln_fit,
        params=params, provenance=record.provenance,
    )


def _span_warnings(seg: DecaySegment, opts: DecayOptions, ts: np.ndarray) -> list[str]:
    """A band whose settling skips much of the decay, said in words."""
    skipped = seg.t_start - seg.t_stop - 1.0 / seg.f0
    if seg.stop_from == "start" or seg.band is None or seg.band[0] is None or skipped <= 0:
        return []
    total = float(ts[-1]) - seg.t_stop
    if skipped < 0.1 * total:
        return []
    given = "given" if opts.fmin is not None else "automatic"
    return [f"the settling ({seg.settle_s:.3g} s) of the {given} band-pass "
            f"{seg.band[0]:.4g}..{seg.band[1]:.4g} Hz skips {seg.t_stop:.4g}..{seg.t_start:.4g} s, "
            f"{100 * skipped / total:.0f}% of the decay analysed: a wider band, or a low-pass "
            "only (no fmin), keeps the start of the decay"]


def _decay_notes(seg: DecaySegment, opts: DecayOptions, ts: np.ndarray, noise: float) -> list:
    """One sentence per choice the defaults made: the mode, the band, the span."""
    notes = []
    if seg.passed_over:
        others = ", ".join(f"{f:.4g}" for f in seg.passed_over)
        notes.append(f"mode {seg.f0:.4g} Hz: the spectral peak holding the most energy of "
                     f"the decay (passed over: {others} Hz)")
    if seg.band is not None and (opts.fmin is None or opts.fmax is None):
        band = (f"low-pass {seg.band[1]:.4g} Hz" if seg.band[0] is None
                else f"band-pass {seg.band[0]:.4g}..{seg.band[1]:.4g} Hz")
        notes.append(f"filter: {band} (zero phase) around the mode at {seg.f0:.4g} Hz")
    end = float(ts[-1])
    if np.isfinite(noise):
        level = f"{opts.noise_factor:g} x the in-band noise {noise:.3g} ({seg.noise_from})"
        reason = (f"where its envelope falls to {level}" if seg.noise_stop
                  else f"the end of the record, still above {level}")
        notes.append(f"decay followed from {float(ts[0]):.4g} to {end:.4g} s: {reason}")
    return notes


def _one_mode_fit(ts: np.ndarray, y: np.ndarray, f0: float, zeta: float) -> DampedSineFit | None:
    """The damped-sine fit of a segment, or None where it fails or finds another mode."""
    try:
        fit = damped_sine_fit(ts, y, freq_hz=f0, zeta=zeta)
        if not (np.isfinite(fit.zeta) and abs(fit.freq_hz - f0) < 0.5 * f0):
            fit = None
    except EstimationError:
        fit = None
    return fit


def _decay_fit(seg: DecaySegment, y: np.ndarray, sel: np.ndarray, ts: np.ndarray,
               ys: np.ndarray, yfs: np.ndarray, filter: bool):
    """The cross-check fit, the offset the unfiltered estimate removes, the filtered segment."""
    f0 = seg.f0
    # cross-check fit first: its offset serves the unfiltered estimate
    fit = _one_mode_fit(ts, ys, f0, 0.02)
    offset = fit.offset if fit is not None else seg.offset
    if filter and seg.band is not None and seg.band[0] is None:
        yfs = seg.filtered(y, offset)[sel]
    if filter:
        # a second mode ringing in the raw segment biases a one-mode fit;
        # fit the filtered segment (its offset term stays, near zero)
        fit = _one_mode_fit(ts, yfs, f0, fit.zeta if fit else 0.02)
    return fit, offset, yfs


def _peaks_from(x: np.ndarray, ts: np.ndarray, fs: float, f0: float):
    """Peak times (on the record's clock) and amplitudes of a segment starting at ``ts[0]``."""
    pt, pa = _find_peaks(x, fs, f0)
    return pt + ts[0], pa


def _usable_peaks(seg: DecaySegment, fit: DampedSineFit | None, ts: np.ndarray,
                  x: np.ndarray, fs: float, where: str, opts: DecayOptions, min_peaks: int):
    """The peaks above the noise floor, the noise level and what measured it."""
    filter, noise_factor = opts.filter, opts.noise_factor
    pt, pa = _peaks_from(x, ts, fs, seg.f0)
    if pt.size < min_peaks:
        raise EstimationError(
            f"only {pt.size} usable peaks in {where} between t={seg.t_start:.4g} and "
            f"{seg.t_end:.4g} s; need at least {min_peaks} (record too short, decay too "
            f"fast for the band-pass settling of {seg.settle_s:.3g} s, or no oscillation)"
        )
    # without a noise floor in the record, the fit residual measures the noise
    noise, noise_from = seg.noise_level, "noise level"
    if not np.isfinite(noise) and filter and fit is not None:
        # (two modes in the band also raise this residual)
        noise, noise_from = fit.rms_residual, "rms residual of a one-mode fit"
        big = np.flatnonzero(np.abs(pa) >= noise_factor * noise)
        if big.size:
            pt, pa = pt[: big[-1] + 1], pa[: big[-1] + 1]
    if np.isfinite(noise) and np.max(np.abs(pa[:3])) < noise_factor * noise:
        raise EstimationError(
            f"no decay above the noise floor in {where} after t={seg.t_start:.4g} s: "
            f"the largest of the first peaks ({np.max(np.abs(pa[:3])):.3g}) is under "
            f"{noise_factor:g} x the {noise_from} ({noise:.3g})"
        )
    if pt.size < min_peaks:
        raise EstimationError(
            f"only {pt.size} usable peaks in {where} above {noise_factor:g} x the "
            f"{noise_from} ({noise:.3g}) after t={seg.t_start:.4g} s; need at least {min_peaks}"
        )
    return pt, pa, noise, noise_from


def _decrement_std(pk: _PeakFit, pt: np.ndarray, pa: np.ndarray, fit: DampedSineFit | None,
                   ts: np.ndarray, x: np.ndarray, fs: float, seg: DecaySegment, filter: bool):
    """The decrement's std: the regression's, or the propagated disturbance where larger."""
    # the regression's standard error misses disturbance correlated over
    # cycles (turbulence); propagate the disturbance, measured from the fit
    # residual and corrected for what the fit absorbed, where larger
    k = _small_sample_factor(pk.design.shape[0] - pk.design.shape[1])
    delta_std, zeta_std, std_from = k * pk.delta_std, k * pk.zeta_std, "regression"
    dist = None
    if fit is not None:
        dist = _disturbance_model(fit, ts, x - fit.model(ts), fs,
                                  seg.sos if filter else None, seg.settle_s)
        d_prop = _propagated_delta_std(pk, pt, pa, dist.cov) if dist else float("nan")
        if np.isfinite(d_prop) and d_prop > delta_std:
            delta_std, std_from = d_prop, "disturbance propagation"
            zeta_std = _dzeta_ddelta(pk.delta) * d_prop
    return delta_std, zeta_std, std_from, dist


def _small_sample_factor(dof: int) -> float:
    """``t_0.95(dof) / z_0.95``: a regression std estimated from few residuals
    scaled so that ±1.645 of it is the 90 % interval (Student t)."""
    from scipy import stats

    if dof < 1:
        return float("nan")
    return float(stats.t.ppf(0.95, dof) / stats.norm.ppf(0.95))


def _freq_std(pk: _PeakFit, pt: np.ndarray, pa: np.ndarray, dist: Any) -> tuple[float, str]:
    """The damped frequency's std: the peak-time regression's (Student-t scaled
    for few peaks), or the propagated disturbance where larger (consecutive peak
    times share the disturbance)."""
    reg = pk.freq_std_hz * _small_sample_factor(pt.size - 2)
    f_prop = _propagated_freq_std(pk, pt, pa, dist) if dist is not None else float("nan")
    if np.isfinite(f_prop) and not f_prop <= reg:
        return f_prop, "disturbance propagation"
    return reg, "regression"


def _decrement_params(opts: DecayOptions, seg: DecaySegment, pk: _PeakFit, fs: float,
                      min_peaks: int, std_from: str, dist: Any) -> dict:
    """The ``params`` of a log-decrement result: options, choices made, the std's source."""
    filter, order = opts.filter, opts.order
    return {
        "input": opts.input if opts.input is not None else (
            seg.stop_from.split(":", 1)[1] if seg.stop_from.startswith("input:") else None),
        "start": opts.start, "fmin": opts.fmin, "fmax": opts.fmax, "filter": filter,
        "order": order, "noise_factor": opts.noise_factor, "min_peaks": min_peaks,
        "stop_from": seg.stop_from, "f0_hz": seg.f0, "settle_s": seg.settle_s, "fs": fs,
        "filter_design": (f"butterworth {'low-pass' if seg.band[0] is None else 'band-pass'} "
                          f"order {order}, sosfiltfilt (zero phase)" if filter else None),
        "zeta_std_from": std_from, "zeta_std_regression": pk.zeta_std,
        # the disturbance model behind the propagated zeta_std (unit of the channel)
        "disturbance_mode_rms": dist.mode_rms if dist else None,
        "disturbance_noise_rms": dist.noise_rms if dist else None,
        "cycles": pk.cycles.tolist(),
    }


#: Fewest peaks (both signs) in one amplitude window of amplitude_dependence.
AMPLITUDE_WINDOW_PEAKS = 8


def amplitude_dependence(peak_times: Any, peak_amplitudes: Any, f0: float) -> dict:
    """Damping and frequency of a decay by amplitude window, from its envelope.

    The alternating peaks (the envelope of the decay) are cut into windows
    over which the envelope halves (at least ``AMPLITUDE_WINDOW_PEAKS``
    peaks each); in each the decrement regression of :func:`log_decrement`
    gives ``zeta`` and the peak spacing ``freq_hz``, at the window's
    geometric-mean ``amplitude``. One exponential has the same ``zeta`` in
    every window; a damping that falls (friction, clearance) or rises with
    amplitude shows as a trend over all windows, stated in ``statement``.

    Returns
    -------
    dict
        ``amplitude``, ``zeta``, ``freq_hz``, ``zeta_std`` (lists, largest
        amplitude first), ``one_exponential`` (bool or None with fewer than
        two windows), ``statement``, and with two windows or more the trend
        over all of them (:func:`_amplitude_trend`): ``trend`` (``"falls"``,
        ``"rises"`` as the amplitude falls, or ``"none"``), ``regressor``,
        ``slope``, ``slope_std``, ``p_value``.
    """
    t = np.asarray(peak_times, dtype=float)
    a = np.asarray(peak_amplitudes, dtype=float)
    out = {"amplitude": [], "zeta": [], "freq_hz": [], "zeta_std": [],
           "one_exponential": None, "statement": ""}
    if a.size < AMPLITUDE_WINDOW_PEAKS:
        out["statement"] = (f"{a.size} peaks: too few for amplitude windows "
                            f"(at least {AMPLITUDE_WINDOW_PEAKS} per window)")
        return out
    env = np.maximum.accumulate(np.abs(a)[::-1])[::-1]   # monotone envelope
    start = 0
    while start < a.size:
        stop = start + AMPLITUDE_WINDOW_PEAKS
        while stop < a.size and env[stop] > 0.5 * env[start]:
            stop += 1
        if a.size - stop < AMPLITUDE_WINDOW_PEAKS:   # the rest joins this window
            stop = a.size
        pk = _peak_decrement(t[start:stop], a[start:stop], f0)
        out["amplitude"].append(float(np.exp(np.mean(np.log(np.abs(a[start:stop]))))))
        out["zeta"].append(float(pk.zeta))
        out["zeta_std"].append(float(pk.zeta_std))
        out["freq_hz"].append(float(pk.freq_hz))
        start = stop
    z = np.array(out["zeta"])
    zs = np.array(out["zeta_std"])
    amp = np.array(out["amplitude"])
    if z.size < 2:
        out["statement"] = "one amplitude window (the envelope halves less than twice)"
        return out
    out.update(_amplitude_trend(z, zs, amp))
    return out


def _weighted_line(x: np.ndarray, z: np.ndarray, w: np.ndarray, formal: bool):
    """Weighted straight line ``z = c0 + c1 (x - xbar)``: coefficients, the slope's
    std (scaled up by the reduced chi-square where larger than 1; by it alone
    without formal weights), the reduced chi-square."""
    xb = np.average(x, weights=w)
    X = np.column_stack([np.ones_like(x), x - xb])
    A = X.T @ (w[:, None] * X)
    coef = np.linalg.solve(A, X.T @ (w * z))
    dof = z.size - 2
    chi2_red = float(np.sum(w * (z - X @ coef) ** 2)) / dof if dof > 0 else 1.0
    scale = max(chi2_red, 1.0) if formal else chi2_red
    slope_std = float(math.sqrt(max(np.linalg.inv(A)[1, 1] * scale, 0.0)))
    return coef, xb, slope_std, chi2_red


def _amplitude_trend(z: np.ndarray, zs: np.ndarray, amp: np.ndarray) -> dict:
    """The trend of the window damping with amplitude, from all windows.

    Weighted least squares of ``zeta`` on the amplitude or on its logarithm
    (whichever fits the windows better: a damping linear in amplitude, or one
    changing by a factor per halving), weights ``1 / zeta_std^2``, the slope's
    std scaled up by the reduced chi-square where the windows scatter more than
    their std say; its two-sided p-value (Student t; normal with two windows).
    The damping depends on the amplitude where p < 0.005 (two candidate
    regressors) and the fitted change over the amplitude range exceeds 10% of
    the mean damping.
    """
    from scipy import stats

    formal = bool(np.all(np.isfinite(zs) & (zs > 0)))
    w = 1.0 / zs**2 if formal else np.ones_like(z)
    fits = []
    for name, x in (("ln(amplitude)", np.log(amp)), ("amplitude", amp)):
        coef, xb, sd, chi2_red = _weighted_line(x, z, w, formal)
        fits.append((chi2_red, name, x, coef, xb, sd))
    chi2_red, name, x, coef, xb, slope_std = min(fits, key=lambda f: f[0])
    slope = float(coef[1])
    dof = z.size - 2
    if slope_std > 0 and np.isfinite(slope_std):
        tval = slope / slope_std
        p = float(2 * (stats.t.sf(abs(tval), dof) if dof > 0 else stats.norm.sf(abs(tval))))
    else:
        p = 0.0 if slope_std == 0 and slope != 0 else float("nan")
    fit_hi = float(coef[0] + slope * (x[0] - xb))
    fit_lo = float(coef[0] + slope * (x[-1] - xb))
    varies = bool(p < 0.005 and abs(fit_hi - fit_lo) > 0.1 * float(np.mean(np.abs(z))))
    between = (f"over {z.size} amplitude windows ({amp[0]:.4g} to {amp[-1]:.4g}; regression "
               f"of zeta on {name}: slope {format_uncertain(slope, slope_std)}, p = {p:.2g})")
    if varies:
        trend = "falls" if fit_lo < fit_hi else "rises"
        statement = (f"the decay is not one exponential: damping {trend} as the amplitude "
                     f"falls, from zeta {fit_hi:.4g} to {fit_lo:.4g} {between} "
                     "(amplitude-dependent damping)")
    else:
        trend = "none"
        statement = (f"one exponential: zeta {np.min(z):.4g}..{np.max(z):.4g} {between}, no "
                     "significant trend with amplitude")
    return {"one_exponential": not varies, "statement": statement, "trend": trend,
            "regressor": name, "slope": slope, "slope_std": slope_std, "p_value": p}


@dataclass
class EnvelopeFit:
    """Damping from a straight line through the log of the Hilbert envelope.

    Attributes
    ----------
    zeta, zeta_std : float
        ``sigma / sqrt(sigma^2 + wd^2)`` and its std (delete-a-block jackknife
        over contiguous stretches of the decay: the envelope's errors are
        correlated over cycles).
    sigma : float
        Decay rate (1/s).
    t_start, t_end : float
        Span fitted (s): the segment less one period at each end (the
        Hilbert transform's end effects).
    """

    zeta: float
    zeta_std: float
    sigma: float
    t_start: float
    t_end: float


def envelope_fit(t: np.ndarray, x: np.ndarray, freq_hz: float) -> EnvelopeFit | None:
    """Damping of a decay ``x(t)`` (filtered, offset removed) from its Hilbert envelope.

    The independent cross-check of the decrement and of the damped-sine fit:
    it uses every sample, not the peaks, and assumes no waveform. None where
    the segment is shorter than four periods.

    Examples
    --------
    >>> t = np.arange(4000) / 200.0
    >>> x = np.exp(-0.03 * 2 * np.pi * 1.5 * t) * np.cos(2 * np.pi * 1.5 * t)
    >>> round(envelope_fit(t, x, 1.5).zeta, 3)
    0.03
    """
    from scipy import signal

    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    fs = 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 0.0
    per = int(round(fs / freq_hz)) if freq_hz > 0 and fs > 0 else 0
    if per < 2 or x.size < 4 * per:
        return None
    env = np.abs(signal.hilbert(x))
    keep = slice(per, x.size - per)
    step = max(1, per // 4)
    tt, le = t[keep][::step], np.log(np.maximum(env[keep][::step], 1e-300))
    if tt.size < 6:
        return None
    wd = TWO_PI * freq_hz

    def zeta_of(sel):
        sigma = -np.polyfit(tt[sel], le[sel], 1)[0]
        return sigma / math.hypot(sigma, wd), sigma

    z, sigma = zeta_of(np.ones(tt.size, dtype=bool))
    n_cyc = (tt[-1] - tt[0]) * freq_hz
    g = int(min(20, max(4, n_cyc // 2)))
    blocks = np.array_split(np.arange(tt.size), g)
    zj = []
    for b in blocks:
        sel = np.ones(tt.size, dtype=bool)
        sel[b] = False
        if np.count_nonzero(sel) >= 4:
            zj.append(zeta_of(sel)[0])
    zj = np.asarray(zj)
    z_std = float(math.sqrt((zj.size - 1) / zj.size * np.sum((zj - zj.mean()) ** 2))) \
        if zj.size >= 3 else float("nan")
    return EnvelopeFit(zeta=float(z), zeta_std=z_std, sigma=float(sigma),
                       t_start=float(tt[0]), t_end=float(tt[-1]))


#: Relative floors of the cross-checks (known small biases between the methods:
#: peak interpolation, filter transients), beside 1.96 combined sigma.
CHECK_FLOOR = {"zeta": 0.05, "freq_hz": 0.002}


def _check(name: str, quantity: str, x: float, sx: float, y: float, sy: float) -> dict | None:
    """One cross-check row (COMMON contract 3), None where either value is missing."""
    if not (np.isfinite(x) and np.isfinite(y)):
        return None
    sd = math.hypot(sx if np.isfinite(sx) else 0.0, sy if np.isfinite(sy) else 0.0)
    agrees = bool(abs(x - y) <= max(1.96 * sd, CHECK_FLOOR[quantity] * abs(x)))
    return {"check": name, "quantity": quantity, "value": float(x),
            "std": float(sx) if np.isfinite(sx) else None, "other": float(y),
            "other_std": float(sy) if np.isfinite(sy) else None, "agrees": agrees}


def _cross_checks(zeta: float, zeta_std: float, freq: float, freq_std: float, fit: Any,
                  env: Any) -> list[dict]:
    """Log decrement against the damped-sine fit and the envelope fit."""
    rows = []
    if fit is not None:
        rows.append(_check("log decrement vs damped-sine fit", "zeta", zeta, zeta_std,
                           fit.zeta, fit.zeta_std))
        if np.isfinite(freq) and hasattr(fit, "freq_hz"):
            rows.append(_check("log decrement vs damped-sine fit", "freq_hz", freq, freq_std,
                               fit.freq_hz, getattr(fit, "freq_std_hz", float("nan"))))
    if env is not None:
        rows.append(_check("log decrement vs envelope fit", "zeta", zeta, zeta_std,
                           env.zeta, env.zeta_std))
    return [r for r in rows if r is not None]


def _check_warning(c: dict) -> str:
    unit = " Hz" if c["quantity"] == "freq_hz" else ""
    name = "frequency" if c["quantity"] == "freq_hz" else "zeta"
    a, b = c["check"].split(" vs ")

    def pm(v, s):
        return f"{v:.5g}" + (f" ± {s:.2g}" if s is not None else "")

    return (f"{a} ({name} {pm(c['value'], c['std'])}{unit}) and {b} ({name} "
            f"{pm(c['other'], c['other_std'])}{unit}) disagree by more than 1.96 combined "
            f"sigma and {100 * CHECK_FLOOR[c['quantity']]:g}%: check the band, the start "
            "and the end of the decay (a second mode beating, a record too short, damping "
            "that changes with amplitude)")


def _decay_warnings(zeta: float, zeta_std: float, fit: Any, amp_dep: dict,
                    checks: list | None = None) -> list[str]:
    """Doubts about a decay estimate, in words (empty when there are none)."""
    out = []
    if not zeta > 0:
        out.append(f"negative damping (zeta {zeta:.4g}): the response grows, this is no "
                   "free decay (still excited, or unstable)")
    if checks is None:
        checks = _cross_checks(zeta, zeta_std, float("nan"), float("nan"), fit, None)
    out += [_check_warning(c) for c in checks if not c["agrees"]]
    if amp_dep.get("one_exponential") is False:
        out.append(amp_dep["statement"])
    return out


# ---------------------------------------------------------------------------
# cross-checks side by side
# ---------------------------------------------------------------------------

@dataclass(eq=False)
class DampingComparison(Result):
    """Damping estimates of one mode by several methods, side by side.

    Attributes
    ----------
    rows : list of dict
        ``{method, zeta, zeta_std, freq_hz, source}`` per method; the
        half-power row adds ``note`` (says when it is resolution-limited:
        fewer than 3 lines between the half-power points).
    """

    rows: list[dict]
    params: dict = field(default_factory=dict)

    def to_pandas(self):
        """One row per method."""
        import pandas as pd

        rows = [{"note": "", **r} for r in self.rows]
        return pd.DataFrame(rows, columns=["method", "zeta", "zeta_std", "freq_hz", "source",
                                           "note"])

    def summary(self) -> dict:
        """JSON-ready summary: ``methods`` (the rows), ``params``."""
        return {"methods": [dict(r) for r in self.rows], "params": self.params}

    def plot(self, ax: Any = None, **kwargs: Any):
        """Damping per method with error bars; see :func:`sysid.plot.decay.plot_damping_comparison`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.decay import plot_damping_comparison

        return plot_damping_comparison(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html("Damping by method", {
            r["method"]: (f"{r['zeta']:.4g}" + (f" ± {r['zeta_std']:.2g}"
                                                if r.get("zeta_std") is not None else ""))
            for r in self.rows})


def compare_damping(
    decay: DecayResult,
    spectrum: Any = None,
    *,
    output: str | None = None,
    input: str | None = None,
    fmin: float | None = None,
    fmax: float | None = None,
    power: bool | None = None,
) -> DampingComparison:
    """Log decrement, unfiltered log decrement, damped-sine fit and half-power
    bandwidth of the same mode in one table.

    Parameters
    ----------
    decay : DecayResult
    spectrum : FRF, Spectrum, or (freq, values) tuple, optional
        A sweep of the same configuration: an FRF (|H| is used), a PSD
        (``power=True`` is implied) or arrays. Half-power bandwidth is taken
        by :func:`sysid.estimate.modal.half_power_bandwidth`.
    output, input : str, optional
        FRF pair or PSD channel to use (default: the first).
    fmin, fmax : float, optional
        Band around the mode for the half-power search (default: the decay's
        natural frequency ±30%).
    power : bool, optional
        Whether ``spectrum`` values are power-like (PSD). Default: True for a
        Spectrum, False for an FRF or arrays.

    Returns
    -------
    DampingComparison
    """
    src = decay.run_id or decay.provenance.source or decay.channel
    rows = [
        {"method": "log decrement (filtered)" if decay.band else "log decrement",
         "zeta": decay.zeta, "zeta_std": decay.zeta_std, "freq_hz": decay.freq_natural_hz,
         "source": src},
    ]
    if decay.band:
        rows.append({"method": "log decrement (unfiltered)", "zeta": decay.zeta_unfiltered,
                     "zeta_std": decay.zeta_unfiltered_std, "freq_hz": decay.freq_natural_hz,
                     "source": src})
    if decay.fit is not None:
        rows.append({"method": "damped-sine fit", "zeta": decay.fit.zeta,
                     "zeta_std": decay.fit.zeta_std, "freq_hz": decay.fit.freq_natural_hz,
                     "source": src})
    params: dict = {"fmin": fmin, "fmax": fmax}
    if spectrum is not None:
        from .modal import half_power_bandwidth

        from ..core import FRF

        if isinstance(spectrum, FRF):
            freq = spectrum.freq
            vals = np.abs(spectrum.pair(output or spectrum.outputs[0], input))
            is_power = bool(power) if power is not None else False
            label = f"FRF {spectrum.estimator} {output or spectrum.outputs[0]}"
        elif hasattr(spectrum, "psd") and hasattr(spectrum, "freq"):
            freq = np.asarray(spectrum.freq)
            chans = list(getattr(spectrum, "channels", []))
            k = chans.index(output) if output in chans else 0
            vals = np.atleast_2d(np.asarray(spectrum.psd))[k]
            is_power = True if power is None else bool(power)
            label = f"PSD {chans[k] if chans else ''}".strip()
        else:
            freq, vals = (np.asarray(a) for a in spectrum)
            if np.iscomplexobj(vals):
                vals = np.abs(vals)
            is_power = bool(power)
            label = "spectrum"
        fn = decay.freq_natural_hz
        lo = fmin if fmin is not None else 0.7 * fn
        hi = fmax if fmax is not None else 1.3 * fn
        hp = half_power_bandwidth(freq, vals, fmin=lo, fmax=hi, power=is_power)
        limited = bool(hp.get("resolution_limited", False))
        n_lines = hp.get("n_lines")
        rows.append({"method": "half-power bandwidth", "zeta": float(hp["zeta"]),
                     "zeta_std": float(hp.get("zeta_std", float("nan"))),
                     "freq_hz": float(hp["freq_hz"]), "source": label,
                     "note": (f"resolution-limited: {n_lines} lines between the half-power "
                              f"points (an order of magnitude only)" if limited else "")})
        params.update({"half_power_band": [lo, hi], "power": is_power,
                       "half_power": {"n_lines": n_lines, "resolution_limited": limited,
                                      "f_lower_hz": hp.get("f_lower_hz"),
                                      "f_upper_hz": hp.get("f_upper_hz")}})
    return DampingComparison(rows=rows, params=params)
