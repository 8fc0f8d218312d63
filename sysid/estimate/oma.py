"""Output-only (operational) modal analysis: modes from responses to unmeasured excitation.

Two independent estimators on the same record (turbulence, gust, ambient):

- :func:`ssi_cov`: covariance-driven stochastic subspace identification. The output
  correlations with reference channels fill a block Toeplitz matrix; its SVD gives an
  observability matrix per model order, whose shift gives the poles. Poles stable across
  orders (frequency, damping, MAC) with physical damping and a consistent mode shape
  (MPC) are clustered into modes. The uncertainty per mode is the first-order
  perturbation covariance: the record is cut into blocks whose Toeplitz matrices are
  replicates; each block's deviation from the mean is propagated through the SVD and the
  eigenvalue problem (by a small finite step, so the propagation is exactly first order),
  and the covariance of the mean follows (Reynders, Pintelon & De Roeck 2008).
- :func:`fdd`: frequency-domain decomposition of the output spectral matrix (its singular
  values and first singular vector), with the enhanced variant's damping (EFDD: the SDOF
  bell around a peak, back to a correlation function, log decrement of its envelope).
  Its σ is the spread over groups of Welch segments.

:func:`oma` runs both (one is the other's cross-check, ``checks``), picks the band where
the spectra rise above the noise floor when none is given, and returns an :class:`OmaResult`.
:func:`mac_track` follows a mode from one run (one dynamic pressure) to the next by MAC.
:func:`simulate_modes` simulates output-only records with known modes (tests, benchmarks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.fft
import scipy.linalg
import scipy.ndimage
import scipy.signal
import scipy.stats

from ..core import format_uncertain, Record, Result, mode_row
from ..errors import DataError, ParameterError
from .correlate import mac

__all__ = ["ssi_cov", "fdd", "oma", "OmaResult", "SsiResult", "FddResult", "OmaOptions",
           "mac_track", "simulate_modes", "noise_floor_band"]

#: A mode's damping must be this many σ above zero (positive at 95 %, one-sided): the
#: poles of noise stable across orders have ζ about 1σ from zero, real modes 2σ and more
#: (bench_oma, the coverage draws).
Z_GATE = 1.645

#: Cycles of the band's lowest frequency a record needs at all, and what practice asks for.
MIN_CYCLES = 100
GOOD_CYCLES = 1000


@dataclass(frozen=True)
class OmaOptions:
    """Settings of :func:`oma` (defaults are what a specialist would start with).

    ``orders``: the largest model order of the stabilization diagram (even orders from 2);
    ``lags``: block rows of the Toeplitz matrix (default: two periods of the band's lower
    edge, at least enough for the largest order); ``blocks``: replicate blocks of the record
    for the σ; ``zeta_max``: the physical damping range (0, zeta_max); ``df``, ``dzeta``,
    ``mac_min``: stability between consecutive orders; ``mpc_min``: the least modal phase
    collinearity of a mode kept; ``min_stable``: the least fraction of the orders in which a
    mode must be stable.
    """

    orders: int = 40
    lags: int | None = None
    blocks: int = 20
    zeta_max: float = 0.15
    df: float = 0.01
    dzeta: float = 0.05
    mac_min: float = 0.98
    mpc_min: float = 0.7
    min_stable: float = 0.3
    fdd_groups: int = 6
    bell_mac: float = 0.8
    #: EFDD damping's known bias (leakage, bell truncation) as a fraction of ζ, in its σ
    efdd_bias: float = 0.2
    #: relative floor of the SSI/EFDD agreement beyond the combined σ
    check_floor_zeta: float = 0.1
    check_floor_freq: float = 0.002


# ------------------------------------------------------------------ simulation
def simulate_modes(freqs_hz: Sequence[float], zetas: Sequence[float], shapes: Any, *,
                   fs: float, duration: float, amplitudes: Sequence[float] | None = None,
                   snr_db: float = 35.0, seed: Any = None) -> np.ndarray:
    """Responses of uncorrelated modes driven by white noise, with sensor noise.

    Each mode is the exact discrete-time image of a continuous mode (poles
    ``exp(s dt)``, ``s = -zeta w +- i w sqrt(1 - zeta^2)``), so frequency and damping
    are known exactly. ``shapes`` is (n_channels, n_modes), ``amplitudes`` the rms of
    each modal coordinate (default 1), ``snr_db`` the signal-to-noise ratio per channel.

    Returns
    -------
    ndarray, shape (n_samples, n_channels)
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * fs))
    phi = np.asarray(shapes, dtype=float).reshape(-1, len(freqs_hz))
    amp = np.ones(len(freqs_hz)) if amplitudes is None else np.asarray(amplitudes, float)
    q = np.empty((n, len(freqs_hz)))
    warm = int(fs / min(freqs_hz) / max(min(zetas), 1e-3)) * 3
    for k, (f, z) in enumerate(zip(freqs_hz, zetas)):
        w = 2 * np.pi * f
        lam = np.exp((-z * w + 1j * w * math.sqrt(1 - z * z)) / fs)
        a = [1.0, -2 * lam.real, abs(lam) ** 2]
        x = scipy.signal.lfilter([1.0], a, rng.standard_normal(n + warm))[warm:]
        q[:, k] = amp[k] * x / x.std()
    y = q @ phi.T
    noise = rng.standard_normal(y.shape) * y.std(axis=0) * 10 ** (-snr_db / 20)
    return y + noise


# ------------------------------------------------------------------ SSI-cov
def _correlations(y: np.ndarray, refs: np.ndarray, n_lags: int, n_blocks: int) -> np.ndarray:
    """Unbiased output correlations ``R[b, k] = E[y(t+k) y_ref(t)^T]`` per block.

    Returns (n_blocks, n_lags, n_channels, n_refs); by FFT, all blocks at once.
    """
    n, m = y.shape
    lb = n // n_blocks
    blocks = y[:lb * n_blocks].reshape(n_blocks, lb, m)
    nfft = scipy.fft.next_fast_len(lb + n_lags)
    spec = scipy.fft.rfft(blocks, nfft, axis=1)                    # (nb, nf, m)
    cross = spec[:, :, :, None] * spec[:, :, None, refs].conj()    # (nb, nf, m, r)
    r = scipy.fft.irfft(cross, nfft, axis=1)[:, :n_lags]
    return r / (lb - np.arange(n_lags))[None, :, None, None]


def _toeplitz(r: np.ndarray, i: int) -> np.ndarray:
    """Block Toeplitz matrices ``T[a, b] = R[i + a - b]`` (lags 1..2i-1), vectorised.

    ``r``: (..., n_lags, m, n_ref) -> (..., m i, n_ref i).
    """
    a = np.arange(i)
    idx = i + a[:, None] - a[None, :]
    t = r[..., idx, :, :]                                          # (..., i, i, m, r)
    nd = t.ndim
    t = np.moveaxis(t, nd - 2, nd - 3)                             # (..., i, m, i, r)
    sh = t.shape
    return t.reshape(sh[:-4] + (sh[-4] * sh[-3], sh[-2] * sh[-1]))


def _poles(u: np.ndarray, s: np.ndarray, order: int, m: int, fs: float):
    """Continuous poles (upper half plane), shapes (m, k) of one model order."""
    o = u[:, :order] * np.sqrt(s[:order])
    a = scipy.linalg.lstsq(o[:-m], o[m:], lapack_driver="gelsy", check_finite=False)[0]
    lam, psi = scipy.linalg.eig(a, check_finite=False)
    keep = lam.imag > 0
    lam, psi = lam[keep], psi[:, keep]
    with np.errstate(divide="ignore"):
        sp = np.log(lam) * fs
    return sp, o[:m] @ psi


def _modal(sp: np.ndarray):
    wn = np.abs(sp)
    return wn / (2 * np.pi), -sp.real / np.where(wn > 0, wn, 1.0)


def _normalise(phi: np.ndarray) -> np.ndarray:
    """Each column scaled so its largest component is 1 + 0j."""
    phi = np.atleast_2d(phi)
    k = np.argmax(np.abs(phi), axis=0)
    ref = phi[k, np.arange(phi.shape[1])]
    return phi / np.where(ref == 0, 1.0, ref)


def _mpc(phi: np.ndarray) -> np.ndarray:
    """Modal phase collinearity of each column (1: a real, normal mode)."""
    re, im = phi.real, phi.imag
    sxx = np.sum(re * re, axis=0)
    syy = np.sum(im * im, axis=0)
    sxy = np.sum(re * im, axis=0)
    # eigenvalues of the 2x2 covariance of (Re, Im): one dominant = collinear (Pappa)
    half = np.sqrt(((sxx - syy) / 2) ** 2 + sxy ** 2)
    tot = sxx + syy
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (2 * half / tot) ** 2
    return np.where(np.isfinite(out), out, 1.0)


@dataclass
class SsiResult:
    """SSI-cov: the stabilization diagram and the modes kept (with their σ)."""

    modes: list
    stabilization: list
    singular_values: np.ndarray
    params: dict
    clusters: list = field(default_factory=list)


def _stabilization(u, s, orders, m, fs, band, opt: OmaOptions):
    """Poles per order with their stability status against the previous order."""
    rows, prev = [], None
    for n in orders:
        sp, phi = _poles(u, s, n, m, fs)
        f, z = _modal(sp)
        phi = _normalise(phi) if phi.size else phi
        mpc = _mpc(phi) if phi.size else np.zeros(0)
        for j in range(f.size):
            if not (band[0] <= f[j] <= band[1]):
                continue
            st = "o"
            if prev is not None and prev["f"].size:
                k = int(np.argmin(np.abs(prev["f"] - f[j])))
                okf = abs(prev["f"][k] - f[j]) <= opt.df * f[j]
                okz = abs(prev["z"][k] - z[j]) <= opt.dzeta * max(abs(z[j]), 1e-12)
                okv = mac(prev["phi"][:, k], phi[:, j])[0, 0] >= opt.mac_min
                st = ("s" if okz and okv else "d" if okz else "v" if okv else "f") if okf \
                    else "o"
            rows.append({"order": n, "freq_hz": float(f[j]), "zeta": float(z[j]),
                         "mpc": float(mpc[j]), "status": st, "pole": sp[j],
                         "shape": phi[:, j]})
        prev = {"f": f, "z": z, "phi": phi}
    return rows


def _cluster(rows: list, n_orders: int, opt: OmaOptions) -> list[list[dict]]:
    """Stable (frequency and MAC), physical poles grouped into modes (frequency distance +
    1 - MAC), kept where stable in at least ``min_stable`` of the orders."""
    # frequency and shape stable (damping, the noisiest, may wander between orders)
    cand = [r for r in rows if r["status"] in "sv" and 0 < r["zeta"] < opt.zeta_max
            and r["mpc"] >= opt.mpc_min]
    if not cand:
        return []
    if len(cand) == 1:
        groups = [cand]
    else:
        from scipy.cluster.hierarchy import fcluster, linkage

        f = np.array([r["freq_hz"] for r in cand])
        shapes = np.array([r["shape"] for r in cand]).T
        dist = (np.abs(f[:, None] - f[None, :]) / np.maximum(f[:, None], f[None, :])
                + (1 - np.nan_to_num(mac(shapes, shapes))))
        iu = np.triu_indices(len(cand), 1)
        lab = fcluster(linkage(dist[iu], "average"), 0.02, "distance")
        groups = [[cand[k] for k in np.flatnonzero(lab == c)] for c in np.unique(lab)]
    need = max(3, int(math.ceil(opt.min_stable * n_orders)))
    keep = [g for g in groups if len({r["order"] for r in g}) >= need]
    return sorted(keep, key=lambda g: np.median([r["freq_hz"] for r in g]))


def _representative(group: list[dict]) -> dict:
    """The member nearest the cluster's median frequency and damping."""
    f = np.array([r["freq_hz"] for r in group])
    z = np.array([r["zeta"] for r in group])
    d = np.abs(f - np.median(f)) / np.median(f) + np.abs(z - np.median(z)) / np.median(z) * 0.1
    return group[int(np.argmin(d))]


def _pick(group: list[dict], svds, m: int, fs: float, n_try: int = 7):
    """The cluster's estimate from up to ``n_try`` members spread over its orders (each the
    member nearest its order's median frequency and damping): the frequency of the member
    whose frequency σ is least, the damping (and shape) of the one whose damping σ is
    least, each with its own σ. Orders above what the modes need fit noise subspace too;
    their poles scatter more and their σ says so, while the median over orders of the σ
    stands for no member's error (it covered 0.98 at 1.645σ on the coverage benchmark,
    the least-σ member 0.90)."""
    by_order = {}
    for r in sorted(group, key=lambda r: r["order"]):
        by_order.setdefault(r["order"], []).append(r)
    orders = sorted(by_order)
    take = [orders[k] for k in np.unique(np.linspace(0, len(orders) - 1, n_try).round()
                                         .astype(int))]
    members = [_representative(by_order[o]) for o in take]
    sig = np.array([_perturbation_std(svds, 0.02, r, m, fs) for r in members])
    sig[~np.isfinite(sig) | (sig <= 0)] = np.inf
    kf, kz = int(np.argmin(sig[:, 0])), int(np.argmin(sig[:, 1]))
    return members[kz], members[kf]["freq_hz"], float(sig[kf, 0]), float(sig[kz, 1])


def _student(n: int) -> float:
    """σ of a mean over ``n`` replicates, estimated from their own scatter, widened so that
    ±1.645σ is the 90 % interval of Student's t with n - 1 degrees of freedom (1.22x at 6
    replicates, 1.05x at 20): with few blocks the scatter itself is uncertain."""
    return float(scipy.stats.t.ppf(0.95, n - 1) / scipy.stats.norm.ppf(0.95))


def _perturbed_svds(t_blocks, t_mean, eps: float):
    """SVDs of the mean Toeplitz matrix moved by ``eps`` x each block's deviation."""
    return [scipy.linalg.svd(t_mean + eps * (tb - t_mean), full_matrices=False,
                             check_finite=False)[:2] for tb in t_blocks]


def _perturbation_std(svds, eps: float, rep: dict, m: int, fs: float):
    """First-order σ of (f, ζ) of one pole: each block's deviation from the mean Toeplitz
    matrix, scaled by ``eps``, through SVD and eigenvalues; covariance of the mean."""
    n_b = len(svds)
    sp0 = rep["pole"]
    df, dz = np.empty(n_b), np.empty(n_b)
    f0, z0 = _modal(np.array([sp0]))
    for j, (u, s) in enumerate(svds):
        sp, _ = _poles(u, s, rep["order"], m, fs)
        k = int(np.argmin(np.abs(sp - sp0)))
        f, z = _modal(sp[k:k + 1])
        df[j], dz[j] = (f[0] - f0[0]) / eps, (z[0] - z0[0]) / eps
    scale = _student(n_b) / math.sqrt(n_b * (n_b - 1))
    return (float(np.sqrt(np.sum((df - df.mean()) ** 2)) * scale),
            float(np.sqrt(np.sum((dz - dz.mean()) ** 2)) * scale))


def ssi_cov(y: Any, fs: float, *, band: Sequence[float] | None = None,
            refs: Sequence[int] | None = None, options: OmaOptions | None = None) -> SsiResult:
    """Covariance-driven SSI with a stabilization diagram and automatic mode selection.

    Parameters
    ----------
    y : array_like, shape (n_samples, n_channels)
    fs : float
        Sample rate in Hz.
    band : (fmin, fmax), optional
        Modes are kept inside it (default 0..Nyquist).
    refs : sequence of int, optional
        Reference channels (default: all).
    options : OmaOptions

    Returns
    -------
    SsiResult
        ``modes``: mode rows with ``shape`` (complex ndarray), ``mpc``, ``order``,
        ``n_stable``.

    Examples
    --------
    >>> import numpy as np
    >>> y = simulate_modes([2.0], [0.02], [[1.0], [0.5]], fs=20, duration=600, seed=1)
    >>> r = ssi_cov(y, 20.0, band=(1, 4))
    >>> abs(r.modes[0]["freq_hz"] - 2.0) < 0.01
    True
    """
    opt = options or OmaOptions()
    y = np.asarray(y, dtype=float)
    y = y[:, None] if y.ndim == 1 else y
    n, m = y.shape
    band = (0.0, fs / 2) if band is None else (float(band[0]), float(band[1]))
    refs = np.arange(m) if refs is None else np.asarray(refs, dtype=int)
    r = refs.size
    f_low = max(band[0], 10 * fs / n)
    i = opt.lags or max(int(math.ceil(opt.orders / r)) + 2,
                        min(120, int(math.ceil(fs / f_low))))
    n_blocks = int(max(6, min(opt.blocks, n // (40 * i))))
    rb = _correlations(y - y.mean(axis=0), refs, 2 * i + 1, n_blocks)
    t_blocks = _toeplitz(rb, i)
    t_mean = t_blocks.mean(axis=0)
    u, s, _ = scipy.linalg.svd(t_mean, full_matrices=False, check_finite=False)
    max_order = min(opt.orders, m * (i - 1), r * i)
    orders = list(range(2, max_order + 1, 2))
    rows = _stabilization(u, s, orders, m, fs, band, opt)
    groups = _cluster(rows, len(orders), opt)
    modes, rejected = [], []
    svds = _perturbed_svds(t_blocks, t_mean, 0.02) if groups else []
    for g in groups:
        rep, f_hz, fsd, zsd = _pick(g, svds, m, fs)
        if not (Z_GATE * zsd <= rep["zeta"] and fsd <= 0.05 * f_hz):
            rejected.append({"freq_hz": f_hz, "zeta": rep["zeta"],
                             "freq_std_hz": fsd if math.isfinite(fsd) else None,
                             "zeta_std": zsd if math.isfinite(zsd) else None})
            continue     # damping not significantly positive, or frequency loose
        modes.append(mode_row(f_hz, rep["zeta"], fsd, zsd, shape=rep["shape"],
                              mpc=rep["mpc"], order=rep["order"],
                              n_stable=len({x["order"] for x in g})))
    return SsiResult(modes, rows, s, {"lags": i, "blocks": n_blocks, "orders": orders,
                                      "refs": refs.tolist(), "rejected": rejected}, groups)


# ------------------------------------------------------------------ FDD / EFDD
@dataclass
class FddResult:
    """FDD: singular values of the spectral matrix; EFDD modes."""

    freq: np.ndarray
    sv: np.ndarray            # (n_freq, n_channels), descending
    u1: np.ndarray            # (n_freq, n_channels): first singular vector
    modes: list
    params: dict


def _welch_segments(y: np.ndarray, nperseg: int):
    """Hann-windowed segment spectra (n_seg, n_freq, m), 50 % overlap."""
    step = nperseg // 2
    n_seg = (y.shape[0] - nperseg) // step + 1
    idx = np.arange(nperseg)[None, :] + step * np.arange(n_seg)[:, None]
    win = scipy.signal.get_window("hann", nperseg)
    seg = y[idx] * win[None, :, None]
    return scipy.fft.rfft(seg, axis=1), win


def _svd_spectra(spec: np.ndarray):
    """Singular values and first vectors of the spectral matrices of segment spectra."""
    g = np.einsum("sfi,sfj->fij", spec, spec.conj()) / spec.shape[0]
    w, v = np.linalg.eigh(g)                     # Hermitian: eigenvalues = singular values
    return np.maximum(w[:, ::-1], 0.0), v[:, :, -1]


def _lag_window(win: np.ndarray) -> np.ndarray:
    """The lag window Welch's estimate multiplies the correlation by (w(0) = 1)."""
    n = win.size
    c = np.correlate(win, win, "full")[n - 1:]
    return c / c[0]


def _efdd_one(freq, s1, u1, f0, fs, lagwin, opt: OmaOptions):
    """EFDD of the peak nearest ``f0``: (freq_hz, zeta, bell (lo, hi) Hz) or None."""
    df = freq[1] - freq[0]
    k0 = int(np.argmin(np.abs(freq - f0)))
    lo_k, hi_k = max(1, k0 - 3), min(freq.size - 2, k0 + 3)
    # the bell ends at its MAC edge, 20 dB down, or where the spectrum (smoothed over 3 %
    # of the frequency) rises again towards a neighbour
    width = max(5, int(0.03 * f0 / df) | 1)
    sm = scipy.ndimage.uniform_filter1d(s1, width)
    k0 = lo_k + int(np.argmax(sm[lo_k:hi_k + 1]))
    macs = mac(u1.T, u1[k0])[:, 0]
    lo = k0
    low = sm[k0] * 1e-2
    while (lo > 1 and macs[lo - 1] >= opt.bell_mac and sm[lo - 1] > low
           and (k0 - lo < width or sm[lo - 1] <= sm[lo])):
        lo -= 1
    hi = k0
    while (hi < freq.size - 2 and macs[hi + 1] >= opt.bell_mac and sm[hi + 1] > low
           and (hi - k0 < width or sm[hi + 1] <= sm[hi])):
        hi += 1
    if hi - lo < 2 or np.count_nonzero(s1[lo:hi + 1] >= s1[k0] / 2) < 3:
        return None        # resolution-limited: fewer than 3 lines in the half-power band
    bell = np.zeros_like(s1)
    bell[lo:hi + 1] = s1[lo:hi + 1]
    nseg = lagwin.size
    rc = scipy.fft.irfft(bell, n=nseg)[:nseg // 2]
    rc = rc / lagwin[:nseg // 2]
    rc = rc / rc[0]
    t = np.arange(rc.size) / fs
    # zero crossings (linear interpolation) and extrema between them
    sgn = np.signbit(rc)
    zc = np.flatnonzero(sgn[1:] != sgn[:-1])
    if zc.size < 6:
        return None
    tz = t[zc] - rc[zc] / (rc[zc + 1] - rc[zc]) / fs
    ext_t, ext_a = [], []
    for a, b in zip(zc[:-1], zc[1:]):
        j = a + 1 + int(np.argmax(np.abs(rc[a + 1:b + 1])))
        ext_t.append(t[j])
        ext_a.append(abs(rc[j]))
    ext_t, ext_a = np.array(ext_t), np.array(ext_a)
    use = (ext_a <= 0.9) & (ext_a >= 0.2)
    first_low = np.flatnonzero(ext_a < 0.2)
    if first_low.size:
        use &= np.arange(ext_a.size) < first_low[0]
    if use.sum() < 3:
        return None
    sigma = -np.polyfit(ext_t[use], np.log(ext_a[use]), 1)[0]
    span = (tz >= ext_t[use][0] - 1 / f0) & (tz <= ext_t[use][-1] + 1 / f0)
    if span.sum() < 3:
        span = slice(None)
    half_period = np.polyfit(np.arange(tz[span].size), tz[span], 1)[0]
    wd = np.pi / half_period
    wn = math.hypot(wd, sigma)
    return wn / (2 * np.pi), sigma / wn, (freq[lo], freq[hi])


def fdd(y: Any, fs: float, *, nperseg: int | None = None, near_hz: Sequence[float] = (),
        band: Sequence[float] | None = None, options: OmaOptions | None = None) -> FddResult:
    """Frequency-domain decomposition with EFDD damping.

    The modes are the EFDD estimates at the first-singular-value peaks nearest
    ``near_hz`` (the cross-check of SSI), or, with none given, at the peaks of the
    first singular value that stand 10 dB above their surroundings in ``band``.
    σ: the spread of the estimate over ``fdd_groups`` groups of Welch segments,
    divided by √groups and widened for their few degrees of freedom (Student's t), with
    EFDD's known bias added in quadrature (a quarter of the
    frequency line; ``efdd_bias`` x ζ).
    """
    opt = options or OmaOptions()
    y = np.asarray(y, dtype=float)
    y = y[:, None] if y.ndim == 1 else y
    y = y - y.mean(axis=0)
    n = y.shape[0]
    nperseg = int(nperseg or max(64, 2 * n // 33))
    spec, win = _welch_segments(y, nperseg)
    freq = np.fft.rfftfreq(nperseg, 1 / fs)
    sv, u1 = _svd_spectra(spec)
    lagwin = _lag_window(win)
    band = (freq[1], fs / 2) if band is None else band
    if len(near_hz) == 0:
        near_hz = _sv_peaks(freq, sv, band)
    groups = np.array_split(np.arange(spec.shape[0]), max(2, min(opt.fdd_groups,
                                                                  spec.shape[0] // 3)))
    per_group = [_svd_spectra(spec[g]) for g in groups]
    modes = []
    for f0 in near_hz:
        est = _efdd_one(freq, sv[:, 0], u1, f0, fs, lagwin, opt)
        if est is None:
            modes.append(None)
            continue
        reps = [_efdd_one(freq, g_sv[:, 0], g_u, est[0], fs, lagwin, opt)
                for g_sv, g_u in per_group]
        reps = np.array([x[:2] for x in reps if x is not None])
        fsd = zsd = None
        if len(reps) >= 3:
            fsd, zsd = (float(v) for v in reps.std(axis=0, ddof=1) / math.sqrt(len(reps))
                        * _student(len(reps)))
            # EFDD's known bias (leakage, bell truncation): a quarter line in frequency and
            # opt.efdd_bias of the damping, added in quadrature to the spread
            fsd = math.hypot(fsd, 0.25 * freq[1])
            zsd = math.hypot(zsd, opt.efdd_bias * est[1])
        k = int(np.argmin(np.abs(freq - est[0])))
        modes.append(mode_row(float(est[0]), float(est[1]), fsd, zsd,
                              shape=_normalise(u1[k][:, None])[:, 0],
                              bell_hz=[float(est[2][0]), float(est[2][1])]))
    return FddResult(freq, sv, u1, modes, {"nperseg": nperseg, "n_averages": spec.shape[0],
                                           "resolution_hz": float(freq[1]),
                                           "groups": len(groups)})


def _sv_peaks(freq, sv, band) -> list[float]:
    """Peaks of the first singular value 10 dB above their surroundings, in ``band``."""
    db = 10 * np.log10(np.maximum(sv[:, 0], 1e-300))
    inb = (freq >= band[0]) & (freq <= band[1])
    pk, _ = scipy.signal.find_peaks(np.where(inb, db, db.min()), prominence=10.0)
    return [float(freq[k]) for k in pk]


# ------------------------------------------------------------------ band and checks
def noise_floor_band(y: np.ndarray, fs: float, *, rise_db: float = 6.0):
    """The band where the channels' spectra rise ``rise_db`` above their noise floor.

    The floor is the 20th percentile of the summed, variance-normalised PSDs (most
    of a response spectrum is floor); the band runs from 0.7 x the first to 1.4 x
    the last spectral peak above it (clipped to 0.9 x Nyquist). Returns
    ``((fmin, fmax) or None, note)``.
    """
    nper = min(y.shape[0], max(256, int(2 ** math.ceil(math.log2(y.shape[0] / 64)))))
    f, p = scipy.signal.welch(y, fs, nperseg=nper, axis=0)
    p = (p / np.maximum(p.sum(axis=0), 1e-300)).sum(axis=1)
    p = scipy.ndimage.uniform_filter1d(p, 5) if p.size > 20 else p
    floor = np.percentile(p[1:], 20)
    thr = floor * 10 ** (rise_db / 10)
    pk, _ = scipy.signal.find_peaks(p, prominence=p * 0.25)
    above = [k for k in pk if p[k] > thr and f[k] > 2 * f[1]]
    if not above:
        return None, (f"no peak of the outputs' spectra rises {rise_db:g} dB above their "
                      "noise floor")
    lo = 0.7 * f[above[0]]
    hi = min(1.4 * f[above[-1]], 0.9 * fs / 2)
    return (float(lo), float(hi)), (
        f"band {lo:.4g}..{hi:.4g} Hz: where the outputs' spectra rise {rise_db:g} dB above "
        f"their noise floor (0.7 x the first peak above it to 1.4 x the last)")


def _check(what: str, quantity: str, x, sx, yv, sy, floor: float) -> dict:
    ok = None
    if x is not None and yv is not None:
        tol = 1.96 * math.hypot(sx or 0.0, sy or 0.0) + floor * abs(yv)
        ok = bool(abs(x - yv) <= tol)
    return {"check": what, "quantity": quantity, "value": x, "std": sx, "other": yv,
            "other_std": sy, "agrees": ok, "floor_relative": floor}


# ------------------------------------------------------------------ the analysis
@dataclass(eq=False)
class OmaResult(Result):
    """Output-only modal analysis of one run: ``modes`` (mode rows with ``shape``), the
    stabilization diagram, the singular-value spectrum, ``checks``, ``warnings``, ``notes``."""

    method: str
    channels: list
    modes: list
    band: tuple
    ssi: SsiResult | None
    fdd_result: FddResult | None
    checks: list
    warnings: list
    notes: list
    params: dict

    def summary(self) -> dict:
        return {"method": self.method, "channels": list(self.channels),
                "modes": [_json_mode(m) for m in self.modes],
                "band": [float(self.band[0]), float(self.band[1])],
                "n_modes": len(self.modes), "checks": self.checks,
                "warnings": list(self.warnings), "notes": list(self.notes),
                "params": dict(self.params)}

    def plot(self, ax: Any = None, kind: str = "stabilization", **kwargs: Any):
        from ..plot.oma import plot_oma_stabilization, plot_sv_spectrum

        if kind == "sv":
            return plot_sv_spectrum(self, ax=ax, **kwargs)
        return plot_oma_stabilization(self, ax=ax, **kwargs)


def _json_mode(m: Mapping) -> dict:
    out = {k: v for k, v in m.items() if k != "shape"}
    for k, v in list(out.items()):
        if isinstance(v, (np.floating, np.integer)):
            out[k] = v.item()
    out["shape"] = [[float(c.real), float(c.imag)] for c in np.asarray(m["shape"])]
    return out


def _prepare(rec: Record, channels: Sequence[str] | None):
    if channels is None or len(channels) == 0:
        channels = [c.name for c in rec.channels
                    if c.role in ("output", "response", "other")]
        if not channels:
            raise DataError(f"{rec.id or 'record'}: no channel with role output (or none) to "
                            "analyse; name them with --channel")
    y = np.column_stack([rec[c] for c in channels]).astype(float)
    for k, c in enumerate(channels):
        col = y[:, k]
        if not np.all(np.isfinite(col)):
            raise DataError(f"{rec.id or 'record'}: channel {c!r} has NaN or infinite "
                            "samples; output-only analysis needs a complete record")
        if np.ptp(col) <= 1e-12 * max(1.0, np.max(np.abs(col))):
            raise DataError(f"{rec.id or 'record'}: channel {c!r} is constant "
                            f"({col[0]:g} throughout): it carries no response")
    return list(channels), y


def _decimate(y: np.ndarray, fs: float, fmax: float):
    """Resample (polyphase, anti-aliased) so the band's top sits at 1/2 of the new Nyquist:
    the Toeplitz matrix then spans the modes with the fewest lags."""
    from fractions import Fraction

    ratio = Fraction(4 * fmax / fs).limit_denominator(20)
    if ratio >= Fraction(4, 5) or ratio <= 0:
        return y, fs, 1.0
    y = scipy.signal.resample_poly(y, ratio.numerator, ratio.denominator, axis=0)
    return y, fs * ratio.numerator / ratio.denominator, float(1 / ratio)


def oma(rec: Record, channels: Sequence[str] | None = None, *, fmin: float | None = None,
        fmax: float | None = None, method: str = "ssi-cov",
        options: OmaOptions | None = None) -> OmaResult:
    """Output-only modal analysis of one run (SSI-cov, cross-checked by EFDD, or the reverse).

    Parameters
    ----------
    rec : Record
        A run with no measured input (turbulence, gust, ambient).
    channels : list of str, optional
        Response channels (default: every channel whose role is output, response or
        other).
    fmin, fmax : float, optional
        The band of the modes (default: where the spectra rise above their noise floor).
    method : {"ssi-cov", "fdd"}
        The primary estimator; the other is its cross-check.

    Returns
    -------
    OmaResult
    """
    opt = options or OmaOptions()
    if method not in ("ssi-cov", "fdd"):
        raise ParameterError(f"method {method!r} is not one of ssi-cov, fdd")
    channels, y = _prepare(rec, channels)
    name = rec.id or "record"
    if method == "fdd" and y.shape[1] < 2:
        raise ParameterError(f"{name}: method 'fdd' decomposes the spectral matrix of "
                             f"several channels; channel {channels[0]!r} alone gives no "
                             "singular vectors: give two or more --channel, or use "
                             "--method ssi-cov")
    notes, warnings = [], []
    band = (fmin, fmax)
    if fmin is None or fmax is None:
        auto, note = noise_floor_band(y, rec.fs)
        if auto is None:
            auto = (MIN_CYCLES * rec.fs / rec.n_samples, 0.9 * rec.fs / 2)
            warnings.append(f"{note}: no mode can be identified; the band "
                            f"{auto[0]:.4g}..{auto[1]:.4g} Hz was searched")
        else:
            notes.append(note)
        band = (auto[0] if fmin is None else fmin, auto[1] if fmax is None else fmax)
    if not band[0] < band[1]:
        raise ParameterError(f"{name}: band {band[0]:g}..{band[1]:g} Hz is empty; give "
                             "fmin < fmax")
    f_low = max(band[0], 0.0)
    dur = rec.n_samples / rec.fs
    if f_low > 0 and dur * f_low < MIN_CYCLES:
        raise DataError(
            f"{name}: the record is {dur:.4g} s, {dur * f_low:.3g} cycles of the band's lower "
            f"edge {f_low:.4g} Hz; output-only modal analysis needs at least {MIN_CYCLES} "
            f"cycles ({MIN_CYCLES / f_low:.4g} s), and {GOOD_CYCLES}-2000 "
            f"({GOOD_CYCLES / f_low:.4g}-{2000 / f_low:.4g} s) for damping within ~15 %")
    if f_low == 0:
        f_low = 10 * rec.fs / rec.n_samples
    yd, fsd, q = _decimate(y, rec.fs, band[1])
    params = {"fs_used": fsd, "decimation": q, "band_given": [fmin, fmax],
              "channels": channels}
    ssi = ssi_cov(yd, fsd, band=(f_low, band[1]), options=opt)
    for c in ssi.params["rejected"]:
        notes.append(f"a pole stable across orders at {c['freq_hz']:.4g} Hz (zeta "
                     f"{format_uncertain(c['zeta'], c['zeta_std'])}) was not kept: its damping is not "
                     f"{Z_GATE}σ from zero or its frequency is loose by 5 %")
    params.update({"lags": ssi.params["lags"], "blocks": ssi.params["blocks"],
                   "max_order": ssi.params["orders"][-1] if ssi.params["orders"] else 0})
    if method == "ssi-cov":
        modes = ssi.modes
        fd = fdd(yd, fsd, near_hz=[m["freq_hz"] for m in modes], band=(f_low, band[1]),
                 options=opt)
        pairs = list(zip(modes, fd.modes))
        what = "ssi-cov vs efdd"
    else:
        fd = fdd(yd, fsd, band=(f_low, band[1]), options=opt)
        modes = [m for m in fd.modes if m is not None]
        others = []
        for m in modes:
            near = [s for s in ssi.modes if abs(s["freq_hz"] / m["freq_hz"] - 1) < 0.05]
            others.append(min(near, key=lambda s: abs(s["freq_hz"] - m["freq_hz"]))
                          if near else None)
        pairs = list(zip(modes, others))
        what = "efdd vs ssi-cov"
    params.update({"nperseg": fd.params["nperseg"], "fdd_resolution_hz":
                   fd.params["resolution_hz"]})
    checks = _cross_checks(pairs, what, opt, warnings, notes)
    _record_notes(modes, dur, band, notes, warnings, params, method)
    return OmaResult(method, channels, modes, (float(band[0]), float(band[1])), ssi, fd,
                     checks, warnings, notes, params)


def _cross_checks(pairs, what, opt, warnings, notes) -> list:
    checks = []
    a, b = what.split(" vs ")
    for k, (m, o) in enumerate(pairs):
        if o is None:
            notes.append(f"mode {k + 1} at {m['freq_hz']:.4g} Hz: {b} found no mode there "
                         f"(or its frequency lines are too coarse for the bell) to "
                         f"cross-check the {a} estimate")
            continue
        cf = _check(what, "freq_hz", m["freq_hz"], m["freq_std_hz"], o["freq_hz"],
                    o["freq_std_hz"], opt.check_floor_freq)
        cz = _check(what, "zeta", m["zeta"], m["zeta_std"], o["zeta"], o["zeta_std"],
                    opt.check_floor_zeta)
        for c in (cf, cz):
            c["mode"] = k + 1
            checks.append(c)
            if c["agrees"] is False:
                q = "frequency" if c["quantity"] == "freq_hz" else "damping ratio"
                fmt = ".5g" if c["quantity"] == "freq_hz" else ".4g"
                warnings.append(
                    f"mode {k + 1}: the {a} {q} {c['value']:{fmt}} and the {b} "
                    f"{c['other']:{fmt}} disagree by more than 1.96 combined σ "
                    f"(+{c['floor_relative']:.1%} of the {b} value for its known bias)")
    return checks


def _record_notes(modes, dur, band, notes, warnings, params, method) -> None:
    if not modes:
        warnings.append(f"no mode found in {band[0]:.4g}..{band[1]:.4g} Hz: no pole stable "
                        "across model orders with physical damping stands above the noise")
        return
    notes.append(f"{method}: {len(modes)} mode(s) kept in {band[0]:.4g}..{band[1]:.4g} Hz"
                 + (f" (poles stable over orders 2..{params['max_order']}, damping "
                    f"0..15 %, MPC >= 0.7, ζ at least {Z_GATE}σ from zero, σ_f within 5 %; "
                    f"frequency and damping each from the order where its σ is least, σ by "
                    f"first-order perturbation over {params['blocks']} blocks of the record)"
                    if method == "ssi-cov" else ""))
    for k, m in enumerate(modes):
        zs = m.get("zeta_std")
        if zs is None:
            warnings.append(f"mode {k + 1} at {m['freq_hz']:.4g} Hz: the damping σ could not "
                            "be computed")
            continue
        rel = zs / max(m["zeta"], 1e-12)
        if rel > 0.15:
            need = dur * (rel / 0.10) ** 2
            notes.append(f"mode {k + 1} at {m['freq_hz']:.4g} Hz: damping σ is {rel:.0%} of "
                         f"its value; a record of about {need:.3g} s ({need / 60:.3g} min) "
                         "would give 10 %")


# ------------------------------------------------------------------ following modes
def mac_track(runs_modes: Sequence[Sequence[Mapping]], start: int = 0, *,
              mac_min: float = 0.8, max_shift: float = 0.2) -> list[int | None]:
    """Follow one mode through a sequence of runs (one dynamic pressure after another).

    ``runs_modes``: per run, its mode rows, each with ``shape`` (complex, or per channel
    ``[re, im]`` as in JSON) and ``freq_hz``. Starting from mode ``start`` of the first
    run, each next run's mode is the one of highest MAC with the last one found (MAC at
    least ``mac_min``, frequency within ``max_shift`` relative), ties broken by frequency.
    Returns the index of the mode in each run (None where none qualifies).
    """
    out: list[int | None] = [start]
    last = runs_modes[0][start]
    for modes in runs_modes[1:]:
        best, score = None, -1.0
        for j, m in enumerate(modes):
            if abs(m["freq_hz"] / last["freq_hz"] - 1) > max_shift:
                continue
            v = float(mac(_shape(last), _shape(m))[0, 0])
            s = v - abs(m["freq_hz"] / last["freq_hz"] - 1)
            if v >= mac_min and s > score:
                best, score = j, s
        out.append(best)
        if best is not None:
            last = modes[best]
    return out


def _shape(m: Mapping) -> np.ndarray:
    s = np.asarray(m["shape"])
    if s.ndim == 2 and s.shape[1] == 2 and not np.iscomplexobj(s):
        return s[:, 0] + 1j * s[:, 1]
    return s.astype(complex)
