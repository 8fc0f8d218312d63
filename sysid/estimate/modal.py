"""Modal parameters from frequency response functions.

Three estimators, from the most general to the simplest cross-check:

:func:`lscf` (and :func:`polymax`, the same on every reference)
    Least-squares complex-frequency (LSCF; with several references the
    poly-reference form, PolyMAX, a right matrix-fraction model with a
    matrix denominator): a common-denominator rational model in the z-domain basis
    ``Omega_k = exp(j omega_k dt)`` with real coefficients, fitted by the
    real-valued normal equations reduced to the denominator, for model
    orders 2..N. Poles are tracked across orders in a stabilization diagram
    (frequency, damping and mode-shape tolerances), the stable poles are
    clustered automatically, and residues (mode shapes) for every response
    follow from a least-squares frequency-domain (LSFD) fit with lower and
    upper residuals.
:func:`half_power_bandwidth`
    Peak frequency and ``zeta = (f2 - f1) / (2 f_peak)`` from the -3 dB
    points of ``|H|`` (or of a PSD with ``power=True``).
:func:`circle_fit`
    Kennedy-Pancu circle fit on the mobility near one resonance.

Band handling: the true angular frequencies are used in the basis, with
``dt = 1 / (2 fmax)`` so the band ``[fmin, fmax]`` lies on the upper half of
the unit circle and poles map back with ``s = ln(z) / dt``; a band starting
above zero therefore gives the same poles (a known peer bug re-maps the band
to start at 0 and shifts every frequency).

Exponential windows: an exponential window ``exp(-t / tau)`` applied to force
and response moves every pole left by ``1 / tau``. Pass ``tau`` and every
damping estimate is corrected by the exact pole shift
(``sigma_true = sigma_measured - 1 / tau``, to first order
``zeta_true = zeta_measured - 1 / (tau * omega)``); residues are unaffected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..core import check_option, check_type, FRF, mode_row, Result, summary_html
from ..errors import EstimationError, ParameterError
from .correlate import mac

__all__ = [
    "ModalResult",
    "lscf",
    "polymax",
    "lsfd",
    "refine_poles",
    "half_power_bandwidth",
    "circle_fit",
    "remove_window_damping",
    "FRF_TYPES",
]

#: What an FRF measures per unit force: the power of ``j omega`` it carries
#: relative to receptance (displacement / force).
FRF_TYPES = {"receptance": 0, "mobility": 1, "accelerance": 2}


# ---------------------------------------------------------------------------
# exponential-window correction
# ---------------------------------------------------------------------------
def remove_window_damping(freq_hz, zeta, tau):
    """Undo the damping an exponential window ``exp(-t/tau)`` added.

    The window multiplies each modal decay by ``exp(-t/tau)``: the pole
    ``-sigma + j omega_d`` becomes ``-(sigma + 1/tau) + j omega_d``. This
    removes that shift exactly (the damped frequency is unchanged), which to
    first order is ``zeta_true = zeta_measured - 1 / (tau * omega_n)``.

    Parameters
    ----------
    freq_hz, zeta : float or array_like
        Natural frequency (Hz) and damping ratio measured on windowed data.
    tau : float or None
        Window time constant in seconds; None or inf means no window.

    Returns
    -------
    freq_hz, zeta : ndarray
        Corrected natural frequency and damping ratio.

    Examples
    --------
    >>> f, z = remove_window_damping(10.0, 0.02 + 1 / (0.5 * 2 * np.pi * 10.0), 0.5)
    >>> round(float(z), 4)
    0.02
    """
    f = np.asarray(freq_hz, dtype=float)
    z = np.asarray(zeta, dtype=float)
    if tau is None or not np.isfinite(tau):
        return f.copy(), z.copy()
    if tau <= 0:
        raise ParameterError(f"exponential window time constant must be > 0 s, got {tau!r}")
    wn = 2 * np.pi * f
    sigma = z * wn - 1.0 / tau
    wd = wn * np.sqrt(np.clip(1 - z**2, 0.0, None))
    wn_true = np.hypot(sigma, wd)
    return wn_true / (2 * np.pi), sigma / wn_true


def _pole(freq_hz: float, zeta: float) -> complex:
    wn = 2 * np.pi * freq_hz
    return complex(-zeta * wn, wn * math.sqrt(max(1 - zeta**2, 0.0)))


def _pole_params(poles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    wn = np.abs(poles)
    with np.errstate(invalid="ignore", divide="ignore"):
        return wn / (2 * np.pi), -poles.real / wn


# ---------------------------------------------------------------------------
# half-power bandwidth
# ---------------------------------------------------------------------------
def _crossing(f, q, level, i, idx):
    """Where ``q`` crosses ``level`` between lines ``i`` and ``i+1``.

    A parabola through the three lines ``idx`` (``1/|H|**2`` is nearly
    quadratic near a resonance); linear interpolation as a fallback.
    """
    lin = f[i] + (level - q[i]) / (q[i + 1] - q[i]) * (f[i + 1] - f[i])
    if min(idx) < 0 or max(idx) >= f.size:
        return float(lin)
    x0 = f[i]
    c = np.polyfit(f[list(idx)] - x0, q[list(idx)], 2)
    roots = np.roots(c - np.r_[0.0, 0.0, level])
    roots = roots[np.isreal(roots)].real
    roots = roots[(roots >= -1e-12) & (roots <= f[i + 1] - x0 + 1e-12)]
    return float(x0 + roots[0]) if roots.size == 1 else float(lin)


def half_power_bandwidth(freq, H, fmin=None, fmax=None, power=False) -> dict:
    """Peak frequency and damping from the half-power (-3 dB) points.

    The peak is refined by a parabola through the three lines around the
    maximum, and each half-power frequency is interpolated between the lines
    that bracket half the peak power, both on ``1/|H|**2`` (nearly a
    parabola in frequency near a resonance). Then
    ``zeta = (f_upper - f_lower) / (2 * freq_hz)`` (exact for a mobility,
    within ``O(zeta**2)`` for receptance or accelerance).

    Parameters
    ----------
    freq : array_like, shape (n,)
        Frequencies in Hz, increasing.
    H : array_like, shape (n,)
        FRF (complex or magnitude), or a PSD if ``power=True``.
    fmin, fmax : float, optional
        Band searched for the peak; the half-power points must lie inside.
    power : bool
        ``H`` is already a power quantity (PSD): half power is ``peak / 2``.

    Returns
    -------
    dict
        ``freq_hz`` (peak), ``zeta``, ``f_lower_hz``, ``f_upper_hz``,
        ``peak`` (interpolated peak of ``|H|``, or of the PSD),
        ``n_lines`` (lines between the half-power points) and
        ``resolution_limited`` (True when fewer than 3 lines lie between
        them, so the estimate is only an order of magnitude).

    Raises
    ------
    EstimationError
        If the band holds fewer than 3 lines, the peak is at the band edge
        or a half-power point is not inside the band.

    Examples
    --------
    >>> f = np.linspace(5, 15, 2001); s = 2j * np.pi * f; wn = 2 * np.pi * 10
    >>> H = 1 / (s**2 + 2 * 0.02 * wn * s + wn**2)
    >>> r = half_power_bandwidth(f, H)
    >>> round(r["freq_hz"], 2), round(r["zeta"], 4)
    (10.0, 0.02)
    """
    f = np.asarray(freq, dtype=float)
    h = np.asarray(H)
    if f.ndim != 1 or h.shape != f.shape:
        raise ParameterError(
            f"half_power_bandwidth needs 1-D freq and H of equal length, got {f.shape} and {h.shape}"
        )
    p = h.real.astype(float) if power else np.abs(h) ** 2
    if power and np.iscomplexobj(h):
        p = np.abs(h)
    lo = -np.inf if fmin is None else float(fmin)
    hi = np.inf if fmax is None else float(fmax)
    sel = np.flatnonzero((f >= lo) & (f <= hi) & np.isfinite(p))
    if sel.size < 3:
        raise EstimationError(
            f"half-power bandwidth: band {lo:g}..{hi:g} Hz holds {sel.size} lines, need at least 3"
        )
    fb, pb = f[sel], p[sel]
    k = int(np.argmax(pb))
    if k == 0 or k == pb.size - 1:
        raise EstimationError(
            f"half-power bandwidth: the maximum in {fb[0]:g}..{fb[-1]:g} Hz is at the band edge "
            f"({fb[k]:g} Hz), not a resonance peak"
        )
    # Near a resonance 1/|H|^2 is close to a parabola in frequency, so the
    # peak and the half-power crossings are interpolated on 1/|H|^2, which
    # is far less resolution-limited than interpolating |H|^2 itself.
    q = 1.0 / np.maximum(pb, np.finfo(float).tiny)
    q0, q1, q2 = q[k - 1], q[k], q[k + 1]
    den = q0 - 2 * q1 + q2
    d = float(np.clip(0.5 * (q0 - q2) / den, -0.5, 0.5)) if den > 0 else 0.0
    df_line = 0.5 * (fb[k + 1] - fb[k - 1])
    f_peak = fb[k] + d * df_line
    p_peak = max(1.0 / (q1 - 0.25 * (q0 - q2) * d), pb[k])
    half = 0.5 * p_peak
    below = np.flatnonzero(pb[:k] < half)
    above = np.flatnonzero(pb[k + 1:] < half)
    if below.size == 0 or above.size == 0:
        raise EstimationError(
            f"half-power bandwidth: the -3 dB points of the peak at {f_peak:.6g} Hz are not "
            f"inside {fb[0]:g}..{fb[-1]:g} Hz"
        )
    qh = 1.0 / half
    i = int(below[-1])  # pb[i] < half <= pb[i+1]
    j = int(k + 1 + above[0])  # pb[j-1] >= half > pb[j]
    f1 = _crossing(fb, q, qh, i, (i, i + 1, i + 2))
    f2 = _crossing(fb, q, qh, j - 1, (j - 2, j - 1, j))
    n_lines = int(j - i - 1)
    return {
        "freq_hz": float(f_peak),
        "zeta": float((f2 - f1) / (2 * f_peak)),
        "f_lower_hz": float(f1),
        "f_upper_hz": float(f2),
        "peak": float(p_peak if power else math.sqrt(p_peak)),
        "n_lines": n_lines,
        "resolution_limited": n_lines < 3,
    }


# ---------------------------------------------------------------------------
# circle fit
# ---------------------------------------------------------------------------
def _to_mobility(freq: np.ndarray, h: np.ndarray, frf_type: str) -> np.ndarray:
    jw = 2j * np.pi * freq
    return h * jw ** (1 - FRF_TYPES[frf_type])


def circle_fit(freq, H, fmin, fmax, *, frf_type="accelerance") -> dict:
    """Kennedy-Pancu circle fit of one mode on the mobility.

    Near a mode the mobility of a viscously damped structure traces a
    circle. The circle is fitted algebraically (least squares) to the lines
    in ``[fmin, fmax]``; the natural frequency is where the angle swept per
    unit frequency is largest (parabola through the finite differences), and
    damping follows from pairs of points below (b) and above (a) it::

        zeta = (w_a**2 - w_b**2) / (2 w_n (w_a tan(theta_a/2) + w_b tan(theta_b/2)))

    with ``theta`` the angle at the circle's centre from the resonance point.

    Parameters
    ----------
    freq, H : array_like
        Frequencies (Hz) and complex FRF.
    fmin, fmax : float
        Lines used; at least 5 must lie inside, spanning the resonance.
    frf_type : {"accelerance", "mobility", "receptance"}
        What ``H`` is, so it can be converted to mobility.

    Returns
    -------
    dict
        ``freq_hz``, ``zeta`` (median over point pairs), ``zeta_spread``
        (their standard deviation), ``diameter`` (of the mobility circle),
        ``modal_constant`` (``|A| = diameter * 2 zeta omega_n``, receptance
        residue scale), ``n_points``.

    Raises
    ------
    EstimationError
        Fewer than 5 lines, or the points do not straddle a resonance.
    """
    check_option("frf_type", frf_type, FRF_TYPES)
    f = np.asarray(freq, dtype=float)
    h = np.asarray(H, dtype=complex)
    sel = (f >= fmin) & (f <= fmax) & (f > 0)
    if sel.sum() < 5:
        raise EstimationError(
            f"circle fit: {int(sel.sum())} lines in {fmin:g}..{fmax:g} Hz, need at least 5"
        )
    fb = f[sel]
    y = _to_mobility(fb, h[sel], frf_type)
    # Kasa fit: x^2 + y^2 + D x + E y + F = 0
    xr, xi = y.real, y.imag
    A = np.c_[xr, xi, np.ones_like(xr)]
    b = -(xr**2 + xi**2)
    (D, E, F0), *_ = np.linalg.lstsq(A, b, rcond=None)
    c = complex(-D / 2, -E / 2)
    radius = math.sqrt(max(abs(c) ** 2 - F0, 0.0))
    phi = np.unwrap(np.angle(y - c))
    w = 2 * np.pi * fb
    rate = np.abs(np.diff(phi) / np.diff(w))
    wm = 0.5 * (w[1:] + w[:-1])
    k = int(np.argmax(rate))
    if k == 0 or k == rate.size - 1:
        raise EstimationError(
            f"circle fit: no resonance inside {fmin:g}..{fmax:g} Hz (angle sweep peaks at the edge)"
        )
    r0, r1, r2 = rate[k - 1], rate[k], rate[k + 1]
    den = r0 - 2 * r1 + r2
    d = float(np.clip(0.5 * (r0 - r2) / den, -0.5, 0.5)) if den < 0 else 0.0
    wn = wm[k] + d * 0.5 * (wm[k + 1] - wm[k - 1])
    phin = float(np.interp(wn, w, phi))
    theta = np.abs(phi - phin)
    below = np.flatnonzero((w < wn) & (theta > 1e-3) & (theta < np.pi * 0.95))
    above = np.flatnonzero((w > wn) & (theta > 1e-3) & (theta < np.pi * 0.95))
    if below.size == 0 or above.size == 0:
        raise EstimationError(
            f"circle fit: the lines in {fmin:g}..{fmax:g} Hz do not straddle the resonance"
        )
    wa = w[above][:, None]
    wb = w[below][None, :]
    ta = np.tan(theta[above] / 2)[:, None]
    tb = np.tan(theta[below] / 2)[None, :]
    zetas = ((wa**2 - wb**2) / (2 * wn * (wa * ta + wb * tb))).ravel()
    zeta = float(np.median(zetas))
    return {
        "freq_hz": float(wn / (2 * np.pi)),
        "zeta": zeta,
        "zeta_spread": float(np.std(zetas)) if zetas.size > 1 else float("nan"),
        "diameter": 2 * radius,
        "modal_constant": 2 * radius * 2 * zeta * wn,
        "n_points": int(fb.size),
    }


# ---------------------------------------------------------------------------
# LSFD: residues for given poles
# ---------------------------------------------------------------------------
def _lstsq(A, B):
    from scipy.linalg import lstsq

    return lstsq(A, B, lapack_driver="gelsy", check_finite=False)[0]


def lsfd(freq, H, poles, *, frf_type="accelerance", residuals=True, _fast=False):
    """Residues of known poles for every response (least squares, frequency domain).

    Model, per response, with ``s = j omega`` and ``p`` the power of ``s`` of
    the FRF type (0 receptance, 1 mobility, 2 accelerance)::

        H(s) = s**p * ( sum_m R_m/(s - l_m) + conj(R_m)/(s - conj(l_m))
                        + LR / s**2 + UR )

    ``LR`` (lower residual: modes below the band, rigid body) and ``UR``
    (upper residual: modes above) are real. The fit is linear in
    ``Re R, Im R, LR, UR``; real and imaginary parts are stacked.

    Parameters
    ----------
    freq : array_like, shape (F,)
        Frequencies (Hz) of the lines to fit.
    H : array_like, shape (n_out, F)
        Complex FRFs.
    poles : array_like of complex, shape (M,)
        Continuous-time poles with positive imaginary part (rad/s).
    frf_type : {"accelerance", "mobility", "receptance"}
    residuals : bool
        Include ``LR`` and ``UR``.

    Returns
    -------
    residues : ndarray, complex, shape (n_out, M)
        Receptance residues ``R_m`` (mode shape times participation).
    lower, upper : ndarray, shape (n_out,)
        The residual terms (zeros if ``residuals`` is False).
    synthesis : ndarray, complex, shape (n_out, F)
        The fitted model at ``freq``.
    """
    check_option("frf_type", frf_type, FRF_TYPES)
    f = np.asarray(freq, dtype=float)
    h = np.atleast_2d(np.asarray(H, dtype=complex))
    lam = np.asarray(poles, dtype=complex).ravel()
    s = 2j * np.pi * f
    sp = s ** FRF_TYPES[frf_type]
    cols = []
    for l in lam:
        a = 1 / (s - l)
        b = 1 / (s - np.conj(l))
        cols += [a + b, 1j * (a - b)]
    n_modal = len(cols)
    if residuals:
        with np.errstate(divide="ignore", invalid="ignore"):
            cols += [1 / s**2, np.ones_like(s)]
    basis = np.array(cols).T * sp[:, None]  # (F, K)
    ok = np.all(np.isfinite(basis), axis=1)
    A = np.r_[basis[ok].real, basis[ok].imag]
    B = np.r_[h[:, ok].real.T, h[:, ok].imag.T]
    # column scaling keeps the least-squares problem well conditioned
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    if _fast:  # normal equations: enough for the stabilization's shape check
        As = A / scale
        G = As.T @ As
        G[np.diag_indices_from(G)] *= 1 + 1e-10
        try:
            coef = np.linalg.solve(G, As.T @ B)
        except np.linalg.LinAlgError:
            coef = _lstsq(As, B)
    else:
        coef = _lstsq(A / scale, B)
    coef = coef / scale[:, None]  # (K, n_out)
    res = (coef[0:n_modal:2] + 1j * coef[1:n_modal:2]).T
    if residuals:
        lower, upper = coef[n_modal], coef[n_modal + 1]
    else:
        lower = upper = np.zeros(h.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        synthesis = (np.array(cols).T @ coef).T * sp[None, :]
    return res, lower, upper, synthesis


def refine_poles(freq, H, poles, *, frf_type="accelerance", lines=5.0, max_shift=0.02):
    """Refine each pole by a local nonlinear least-squares fit (output error).

    LSCF linearises the fit (it minimises ``|N - H D|``, not ``|H - N/D|``),
    which biases damping when the FRF is noisy. Each pole is refitted on the
    lines within ``lines`` half-power bandwidths of it (never past half-way
    to a neighbouring mode) by minimising the true output error of the
    local model ``s**p (R/(s - l) + conj(R)/(s - conj(l))) + c0 + c1 s``
    (complex ``c0, c1`` stand for what a global LSFD fit of the other modes,
    subtracted first, leaves of them), the residues and
    ``c0, c1`` eliminated by linear least squares at each step (variable
    projection). All responses share the pole; each is scaled to unit RMS.

    Parameters
    ----------
    freq, H, poles, frf_type
        As in :func:`lsfd`; poles sorted by frequency.
    lines : float
        Half-width of the local band in half-power bandwidths.
    max_shift : float
        Bound on the relative change of a natural frequency; damping may
        move within 0.2x..5x of its start value.

    Returns
    -------
    ndarray of complex
        Refined poles; a pole keeps its start value where its local band
        holds fewer than 8 lines or the optimiser fails.
    """
    from scipy.optimize import least_squares

    lam0 = np.asarray(poles, dtype=complex).ravel()
    out = lam0.copy()
    for m, x0, resid, _ in _local_problems(freq, H, lam0, frf_type, lines):
        fn0, z0 = math.exp(x0[0]), math.exp(x0[1])
        lo = np.array([math.log(fn0 * (1 - max_shift)), math.log(z0 * 0.2)])
        hi = np.array([math.log(fn0 * (1 + max_shift)), math.log(min(z0 * 5, 0.9))])
        try:
            sol = least_squares(resid, x0, bounds=(lo, hi), x_scale=[1e-3, 0.05],
                                xtol=1e-12, ftol=1e-12, max_nfev=100)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if sol.success and np.all(np.isfinite(sol.x)):
            out[m] = _pole(math.exp(sol.x[0]), math.exp(sol.x[1]))
    return out


def _local_problems(freq, H, poles, frf_type, lines=5.0):
    """Per pole, the local output-error problem :func:`refine_poles` solves.

    Yields ``(m, x0, resid, n_lines)``: ``x = (ln f_n, ln zeta)`` at the
    pole, the residual function of ``x`` (residues and ``c0 + c1 s`` of
    every response eliminated by linear least squares, the other modes'
    global LSFD terms subtracted) and the lines used. Poles whose band holds
    fewer than 8 lines are skipped.
    """
    f = np.asarray(freq, dtype=float)
    h = np.atleast_2d(np.asarray(H, dtype=complex))
    lam0 = np.asarray(poles, dtype=complex).ravel()
    if lam0.size == 0:
        return
    fn0, z0 = _pole_params(lam0)
    order = np.argsort(fn0)
    fs = fn0[order]
    mids_s = np.r_[-np.inf, 0.5 * (fs[1:] + fs[:-1]), np.inf]
    p = FRF_TYPES[frf_type]
    df = float(np.median(np.diff(f))) if f.size > 1 else 0.0
    # the other modes' terms (from a global LSFD) are subtracted before each
    # local fit, so c0 + c1 s only has to absorb what is left of them
    s_all = 2j * np.pi * f
    res_all, *_ = lsfd(f, h, lam0, frf_type=frf_type)
    terms = np.array([(res_all[:, [m]] / (s_all - l) + np.conj(res_all[:, [m]]) / (s_all - np.conj(l)))
                      * s_all**p for m, l in enumerate(lam0)])  # (M, n_out, F)
    total = terms.sum(axis=0)
    for j, m in enumerate(order):
        bw = max(2 * z0[m] * fn0[m], 2 * df)
        sel = ((f >= max(mids_s[j], fn0[m] - lines * bw))
               & (f <= min(mids_s[j + 1], fn0[m] + lines * bw)))
        if sel.sum() < 8:
            continue
        s = 2j * np.pi * f[sel]
        hb = (h - (total - terms[m]))[:, sel]
        hb = hb / np.sqrt(np.mean(np.abs(hb) ** 2, axis=1, keepdims=True))
        yield int(m), np.array([math.log(fn0[m]), math.log(z0[m])]), _local_resid(s, hb, p), int(sel.sum())


def _local_resid(s, hb, p):
    """Residual of the one-pole local model on lines ``s`` for responses ``hb``."""
    B = np.r_[hb.real.T, hb.imag.T]
    one = np.ones_like(s)

    def resid(x):
        lam = _pole(math.exp(x[0]), math.exp(x[1]))
        a, b = 1 / (s - lam), 1 / (s - np.conj(lam))
        cols = np.array([(a + b) * s**p, 1j * (a - b) * s**p, one, 1j * one, s, 1j * s]).T
        A = np.r_[cols.real, cols.imag]
        nrm = np.linalg.norm(A, axis=0)
        coef = np.linalg.lstsq(A / nrm, B, rcond=None)[0]
        return (B - (A / nrm) @ coef).ravel()
    return resid


def _window_inflation(df: float, tau: float | None) -> float:
    """Variance inflation of a smooth fit to FRF lines from records windowed by ``exp(-t/tau)``.

    The window correlates neighbouring lines: noise white in time gives line
    covariances ``C(d)`` with ``sum_d C(d) / C(0) = N w(0)**2 / sum w**2``
    (``T / ((tau/2) (1 - exp(-2T/tau)))`` for a record ``T = 1/df``), the factor
    by which a fit over many lines, given the per-line variance, underrates
    its parameter variance.
    """
    if not tau or not np.isfinite(tau) or df <= 0:
        return 1.0
    T = 1.0 / df
    return float(max(1.0, T / (0.5 * tau * (1 - math.exp(-2 * T / tau)))))


def _pole_std(b: "_LscfBand", poles, sm: "_Selected", frf_type: str, tau, frf):
    """Standard deviations of each reported mode's frequency and damping (window removed).

    From the local output-error fit of each pole (as :func:`refine_poles`),
    the other fitted poles' terms subtracted: ``cov = s**2 (J^T J)^-1`` with
    ``J`` the Jacobian of the residual (linear terms projected out) in
    ``(ln f, ln zeta)`` and ``s**2`` its residual variance (noise and what
    the model misses, from the data themselves: with one hit the coherence
    says nothing), times the window's line-correlation inflation.
    """
    k = poles.size
    f_std, z_std = np.full(k, np.nan), np.full(k, np.nan)
    df = float(np.median(np.diff(b.freq))) if b.freq.size > 1 else 0.0
    kappa = _window_inflation(df, tau)
    allp = sm.all_poles
    for m, x0, resid, n_l in _local_problems(b.freq, b.h, allp, frf_type):
        if m >= k:
            continue
        r0 = resid(x0)
        n_par = 2 + 6 * b.h.shape[0]
        dof = r0.size - n_par
        if dof < 4:
            continue
        step = np.array([1e-6, 1e-4])
        J = np.array([(resid(x0 + e) - resid(x0 - e)) / (2 * e[i])
                      for i, e in enumerate(np.diag(step))]).T
        try:
            cov = np.linalg.inv(J.T @ J) * (r0 @ r0 / dof) * kappa
        except np.linalg.LinAlgError:
            continue
        if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) < 0):
            continue
        fn, zn = math.exp(x0[0]), math.exp(x0[1])
        f_std[m] = fn * math.sqrt(cov[0, 0])
        z_std[m] = zn * math.sqrt(cov[1, 1])  # the window shift is exact: same sigma
    return f_std, z_std


# ---------------------------------------------------------------------------
# LSCF
# ---------------------------------------------------------------------------
def _lscf_normal_equations(omega, h, dt, max_order, weights=None):
    """Reduced normal matrix blocks for the highest order.

    ``h`` is ``(n_out, n_in, F)``: per output the right matrix-fraction
    equations ``N_o(z) - H_o(z) D(z) = 0`` (``H_o`` the row of its FRFs to
    every input, ``D`` an ``n_in x n_in`` matrix polynomial; one input is
    the scalar common-denominator LSCF). Returns a list of per-output
    ``(R_o, S_o, T_o)`` with the denominator unknowns ordered by power,
    then input (``(j, i)``), so leading sub-blocks give lower orders.
    """
    # Every block is Toeplitz: X^H diag(c) X [a, b] = sum_k c_k z_k^(b - a),
    # so only the 2n+1 power sums are needed (O(F n) instead of O(F n^2)).
    n = max_order
    m = h.shape[1]
    n1 = n + 1
    Zd = np.exp(1j * np.outer(omega * dt, np.arange(-n, n + 1)))  # z_k^d, (F, 2n+1)
    lag = np.arange(n1)[None, :] - np.arange(n1)[:, None] + n  # b - a + n
    blocks = []
    for o, ho in enumerate(h):  # ho: (m, F)
        if weights is None:
            w2 = np.full(ho.shape[-1], 1.0 / max(np.mean(np.abs(ho) ** 2), 1e-300))
        else:
            w2 = weights[o] ** 2
        pR = w2.astype(complex) @ Zd
        pS = -(w2 * ho) @ Zd                                          # (m, 2n+1)
        pT = (w2 * np.conj(ho)[:, None, :] * ho[None, :, :]) @ Zd     # (m, m, 2n+1)
        S = pS.real[:, lag].transpose(1, 2, 0).reshape(n1, n1 * m)   # [a, (b, i)]
        T = pT.real[:, :, lag].transpose(2, 0, 3, 1).reshape(n1 * m, n1 * m)  # [(a,i),(b,j)]
        blocks.append((pR.real[lag], S, T))
    return blocks


def _lscf_poles(blocks, order, dt, m=1):
    """Poles and participation vectors of the order-``order`` model.

    The denominator ``D(z) = sum_j alpha_j z^j`` (``alpha_order = I``) is
    solved from the reduced normal equations; its poles are the eigenvalues
    of the block companion matrix of ``D(z)^T`` and the first block of each
    eigenvector is the mode's participation vector (left null vector of
    ``D``), one entry per input.
    """
    n1 = order + 1
    k = m * n1
    M = np.zeros((k, k))
    X = []  # R^-1 S per output: the numerator is beta_o = -X_o alpha
    for R, S, T in blocks:
        Sn = S[:n1, :k]
        X.append(np.linalg.solve(R[:n1, :n1], Sn))
        M += T[:k, :k] - Sn.T @ X[-1]
    mn = m * order
    try:
        alpha = np.linalg.solve(M[:mn, :mn], -M[:mn, mn:])
    except np.linalg.LinAlgError:
        alpha = np.linalg.lstsq(M[:mn, :mn], -M[:mn, mn:], rcond=None)[0]
    C = np.zeros((mn, mn))
    C[:-m, m:] = np.eye(mn - m)
    C[-m:, :] = -np.hstack([a.T for a in alpha.reshape(order, m, m)])  # -alpha_j^T
    zr, V = np.linalg.eig(C)
    ok = np.abs(zr) > 0
    zr = zr[ok].astype(complex)
    if m > 1:
        return np.log(zr) / dt, V[:m, ok]
    # one reference: the residue of output o at pole z_p is N_o(z_p) / D'(z_p),
    # D' common to every output, so N_o(z_p) over the outputs is the mode's
    # shape vector, from the numerators the reduced equations eliminated
    # (the stabilization's vector criterion without an LSFD fit per order)
    a_full = np.r_[alpha.ravel(), 1.0]
    beta = np.array([-x @ a_full for x in X])            # (n_out, n1)
    return np.log(zr) / dt, beta @ np.vander(zr, n1, increasing=True).T


def _physical_poles(poles, fmin, fmax, max_zeta):
    """Indices of the physical poles in ``fmin..fmax``, by frequency."""
    f, z = _pole_params(poles)
    keep = np.flatnonzero((poles.imag > 0) & (z > 0) & (z < max_zeta) & (f >= fmin) & (f <= fmax))
    return keep[np.argsort(poles[keep].imag)]


def _rank_one(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mode shape and participation of residue matrices ``(n_out, n_in, M)``.

    ``R_m ~ psi_m l_m^T`` (first singular pair), with ``l_m`` scaled to 1 at
    the reference that excites the mode most, so ``psi_m`` is that
    reference's residue column; one input gives ``psi = R[:, 0]``, ``l = 1``.
    """
    n_out, n_in, M = R.shape
    if n_in == 1:
        return R[:, 0, :].copy(), np.ones((1, M), dtype=complex)
    psi = np.zeros((n_out, M), dtype=complex)
    part = np.zeros((n_in, M), dtype=complex)
    for m in range(M):
        u, sv, vh = np.linalg.svd(R[:, :, m])
        l = vh[0]
        c = l[int(np.argmax(np.abs(l)))]
        part[:, m] = l / c
        psi[:, m] = sv[0] * u[:, 0] * c
    return psi, part


@dataclass(eq=False)
class ModalResult(Result):
    """Modal parameters identified from an FRF.

    Attributes
    ----------
    freq_hz, zeta : ndarray, shape (n_modes,)
        Natural frequencies (Hz) and damping ratios, corrected for the
        exponential window if one was applied.
    zeta_std, freq_std_hz : ndarray
        Standard deviation across repeated measurements (hits), NaN where
        not computed (a single FRF).
    zeta_spread, freq_spread_hz : ndarray
        Scatter of the stable poles of each cluster across model orders (a
        consistency measure of the fit, not a statistical uncertainty).
    n_stable : ndarray of int
        Number of model orders in which the mode was stable.
    residues : ndarray, complex, shape (n_outputs, n_modes)
        Receptance residues per response (mode shapes scaled by the
        driving-point participation); with several references, the mode
        shape of the rank-one factor ``R = psi l^T`` scaled to the
        reference that excites the mode most.
    participation : ndarray, complex, shape (n_inputs, n_modes) or None
        Modal participation of each reference (1 at the strongest).
    residues_by_input : ndarray, complex, shape (n_outputs, n_inputs, n_modes) or None
        The LSFD residues of every output/reference pair.
    half_power, circle : list of dict
        Cross-check estimates per mode (``freq_hz``, ``zeta`` corrected for
        the window, ``resolution_limited`` when fewer than 3 lines lie in the
        half-power band, plus method details), or ``{}`` where not possible
        or not physical (the reason in ``params["cross_checks_rejected"]``).
    stabilization : list of dict
        Every in-band pole of every order: ``order``, ``freq_hz``, ``zeta``
        (as measured), ``status`` (``"o"`` new, ``"f"`` frequency stable,
        ``"d"`` + damping, ``"v"`` + vector, ``"s"`` all stable).
    outputs, inputs : list of str
    freq, frf : ndarray
        The fitted lines and FRFs ``(n_outputs * n_inputs, F)`` (one row per
        output, output-major over the references when several).
    synthesis : ndarray, complex, shape (n_outputs * n_inputs, F)
        The LSFD model evaluated at ``freq`` (windowed poles, as fitted).
    params : dict
        Band, orders, tolerances, window tau, frf type.
    warnings : list of str
        Where a cross-check disagrees, a requested number of modes could not
        be given, or a standard deviation could not be computed.
    checks : list of dict
        Per mode and independent method, ``{check, quantity, mode, value,
        std, other, other_std, agrees}`` (LSCF damping against the circle
        fit and the half-power bandwidth on the same lines).
    unit : str
        Unit of the fitted FRFs (``unit_out/unit_in``; "" when unknown or mixed).
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    zeta_std: np.ndarray
    freq_std_hz: np.ndarray
    zeta_spread: np.ndarray
    freq_spread_hz: np.ndarray
    n_stable: np.ndarray
    residues: np.ndarray
    half_power: list = field(default_factory=list)
    circle: list = field(default_factory=list)
    stabilization: list = field(default_factory=list)
    outputs: list = field(default_factory=list)
    inputs: list = field(default_factory=list)
    freq: np.ndarray | None = None
    frf: np.ndarray | None = None
    synthesis: np.ndarray | None = None
    params: dict = field(default_factory=dict)
    unit: str = ""
    participation: np.ndarray | None = None
    residues_by_input: np.ndarray | None = None
    warnings: list = field(default_factory=list)
    checks: list = field(default_factory=list)

    @property
    def n_modes(self) -> int:
        return int(self.freq_hz.size)

    def sum_magnitude_db(self, which: str = "measured") -> np.ndarray | None:
        """Root-sum-square over responses of the measured FRFs (or of the LSFD synthesis), in dB.

        The curve a stabilization diagram is drawn over; None if absent.
        """
        h = self.frf if which == "measured" else self.synthesis
        if h is None:
            return None
        with np.errstate(divide="ignore"):
            return 20 * np.log10(np.sqrt(np.sum(np.abs(h) ** 2, axis=0)))

    def modes(self) -> list[dict]:
        """One JSON-ready dict per mode."""
        out = []
        for m in range(self.n_modes):
            hp = self.half_power[m] if m < len(self.half_power) else {}
            cf = self.circle[m] if m < len(self.circle) else {}
            out.append(mode_row(
                float(self.freq_hz[m]), float(self.zeta[m]),
                freq_std_hz=_finite_or_none(self.freq_std_hz[m]),
                zeta_std=_finite_or_none(self.zeta_std[m]), **{
                "zeta_spread": float(self.zeta_spread[m]),
                "freq_spread_hz": float(self.freq_spread_hz[m]),
                "n_stable": int(self.n_stable[m]),
                "half_power_freq_hz": hp.get("freq_hz", float("nan")),
                "half_power_zeta": hp.get("zeta", float("nan")),
                "half_power_resolution_limited": hp.get("resolution_limited"),
                "circle_freq_hz": cf.get("freq_hz", float("nan")),
                "circle_zeta": cf.get("zeta", float("nan")),
                "circle_resolution_limited": cf.get("resolution_limited"),
                "shape": {
                    o: {"re": float(self.residues[k, m].real), "im": float(self.residues[k, m].imag)}
                    for k, o in enumerate(self.outputs)
                },
            }))
            if self.participation is not None and len(self.inputs) > 1:
                out[-1]["participation"] = {
                    i: {"re": float(self.participation[j, m].real),
                        "im": float(self.participation[j, m].imag)}
                    for j, i in enumerate(self.inputs)}
        return out

    def to_pandas(self):
        """Modes table: one row per mode, residues as complex columns per response."""
        import pandas as pd

        rows = []
        for m, d in enumerate(self.modes()):
            row = {k: v for k, v in d.items() if k != "shape"}
            for k, o in enumerate(self.outputs):
                row[f"residue_{o}"] = self.residues[k, m]
            rows.append(row)
        df = pd.DataFrame(rows)
        df.index.name = "mode"
        df.attrs["params"] = self.params
        return df

    def select(self, keep, why: str = "") -> "ModalResult":
        """The modes ``keep`` (indices) only; the others are listed in
        ``params["modes_dropped"]`` with ``why``. The synthesis stays the
        model as fitted (all modes)."""
        import dataclasses

        keep = [int(k) for k in keep]
        drop = [m for m in range(self.n_modes) if m not in keep]
        params = dict(self.params)
        for key in ("freq_measured_hz", "zeta_measured", "contribution",
                    "freq_lscf_hz", "zeta_lscf"):
            if isinstance(params.get(key), list) and len(params[key]) == self.n_modes:
                params[key] = [params[key][k] for k in keep]
        params["cross_checks_rejected"] = [
            {**r, "mode": keep.index(r["mode"])}
            for r in params.get("cross_checks_rejected", []) if r["mode"] in keep]
        checks = [{**c, "mode": keep.index(c["mode"])} for c in self.checks if c["mode"] in keep]
        params["modes_dropped"] = list(params.get("modes_dropped", [])) + [
            {"freq_hz": float(self.freq_hz[m]), "zeta": float(self.zeta[m]),
             "zeta_std": float(self.zeta_std[m]), "reason": why} for m in drop]
        idx = np.array(keep, dtype=int)
        return dataclasses.replace(
            self, freq_hz=self.freq_hz[idx], zeta=self.zeta[idx], zeta_std=self.zeta_std[idx],
            freq_std_hz=self.freq_std_hz[idx], zeta_spread=self.zeta_spread[idx],
            freq_spread_hz=self.freq_spread_hz[idx], n_stable=self.n_stable[idx],
            residues=self.residues[:, idx],
            participation=None if self.participation is None else self.participation[:, idx],
            residues_by_input=(None if self.residues_by_input is None
                               else self.residues_by_input[:, :, idx]),
            half_power=[self.half_power[k] for k in keep if k < len(self.half_power)],
            circle=[self.circle[k] for k in keep if k < len(self.circle)],
            params=params, checks=checks,
        )

    def stabilization_table(self):
        """Every in-band pole of every model order, with its stability status."""
        import pandas as pd

        return pd.DataFrame(self.stabilization, columns=["order", "freq_hz", "zeta", "status"])

    def summary(self) -> dict:
        """JSON-ready summary: ``modes`` (as :meth:`modes`), ``n_modes``, ``outputs``,
        ``inputs``, ``unit``, ``params``, ``warnings``, ``notes``, ``checks``."""
        return {"modes": self.modes(), "n_modes": self.n_modes, "outputs": list(self.outputs),
                "inputs": list(self.inputs), "unit": self.unit, "params": self.params,
                "warnings": list(self.warnings), "notes": list(self.params.get("notes", [])),
                "checks": [dict(c) for c in self.checks]}

    def plot(self, ax: Any = None, **kwargs: Any):
        """Stabilization diagram over the FRF; see :func:`sysid.plot.modal.plot_stabilization`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.modal import plot_stabilization

        return plot_stabilization(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {"method": self.params.get("method", "LSCF"),
                                "band (Hz)": [self.params.get("fmin_hz"),
                                              self.params.get("fmax_hz")]}
        for m in range(self.n_modes):
            rows[f"mode {m}"] = (f"{self.freq_hz[m]:.5g} Hz, zeta {self.zeta[m]:.4g}"
                                 + (f" ± {self.zeta_std[m]:.2g}" if np.isfinite(self.zeta_std[m])
                                    else ""))
        return summary_html(f"Modes of {', '.join(self.outputs)}", rows)

    def __repr__(self) -> str:
        modes = ", ".join(f"{f:.4g} Hz/{z:.3%}" for f, z in zip(self.freq_hz, self.zeta))
        return f"<ModalResult {self.n_modes} modes: {modes}>"


def _finite_or_none(x) -> float | None:
    """A standard deviation for JSON: None (null) where it was not computed."""
    x = float(x)
    return x if math.isfinite(x) else None


def _common(units) -> str:
    """The one unit of several FRFs, or "" when they differ."""
    units = set(units)
    return units.pop() if len(units) == 1 else ""


def _contribution(freq, h, poles, residues, frf_type) -> np.ndarray:
    """Largest share, over the responses, of ``|H|`` that each mode explains
    at the line nearest its natural frequency."""
    s = 2j * np.pi * freq
    sp = s ** FRF_TYPES[frf_type]
    fn, _ = _pole_params(poles)
    out = np.zeros(poles.size)
    for m, lam in enumerate(poles):
        i = int(np.argmin(np.abs(freq - fn[m])))
        term = (residues[:, m] / (s[i] - lam) + np.conj(residues[:, m]) / (s[i] - np.conj(lam))) * sp[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            share = np.abs(term) / np.abs(h[:, i])
        out[m] = float(np.nanmax(share)) if np.any(np.isfinite(share)) else 0.0
    return out


def _checked_cross(est: dict, f_lscf: float, z_lscf: float, df_line: float,
                   max_zeta: float) -> tuple[dict, str]:
    """A cross-check estimate, flagged when the lines cannot support it.

    ``resolution_limited``: fewer than 3 lines inside the mode's half-power
    band (``2 zeta f`` wide, from the LSCF pole as measured), so the
    estimate is an order of magnitude at best. A damping ratio that is not
    physical after the window correction (``<= 0`` or above ``max_zeta``) or
    a frequency more than half the half-power band plus a line away from
    the LSCF mode is no estimate at all: ``({}, reason)`` is returned, so no
    number is reported for it.
    """
    if not est:
        return est, ""
    out = dict(est)
    n_hp = 2 * z_lscf * f_lscf / df_line if df_line > 0 else 0.0
    out["resolution_limited"] = bool(est.get("resolution_limited", False) or n_hp < 3)
    z, f = est.get("zeta", np.nan), est.get("freq_hz", np.nan)
    reason = ""
    if not (np.isfinite(z) and 0 < z <= max_zeta):
        reason = f"damping {z:.3g} is not physical (expected 0 < zeta <= {max_zeta:g})"
    elif not (np.isfinite(f) and abs(f - f_lscf) <= z_lscf * f_lscf + df_line):
        reason = (f"frequency {f:.6g} Hz is off the mode at {f_lscf:.6g} Hz by more than "
                  "half its half-power band plus a line")
    if reason:
        return {}, reason
    return out, ""


def _cluster(stable: list[dict], freq_tol: float, min_stable: int = 3) -> list[list[dict]]:
    """Stable poles grouped by frequency (within ``freq_tol`` of a cluster's median).

    A cluster in which at least ``min_stable`` model orders hold two poles
    is two modes however close (the real pyfrf pair 3669/3689 Hz is 0.55 %
    apart, inside a 1 % tolerance): it is split, the lower pole of each such
    order to one mode, the upper to the other, single poles to the nearer.
    """
    stable = sorted(stable, key=lambda p: p["freq_hz"])
    clusters: list[list[dict]] = []
    for p in stable:
        if clusters:
            c = clusters[-1]
            ref = float(np.median([q["freq_hz"] for q in c]))
            if abs(p["freq_hz"] - ref) <= freq_tol * ref:
                c.append(p)
                continue
        clusters.append([p])
    out: list[list[dict]] = []
    for c in clusters:
        by_order: dict[int, list[dict]] = {}
        for p in c:
            by_order.setdefault(p["order"], []).append(p)
        pairs = [ps for ps in by_order.values() if len(ps) >= 2]
        if len(pairs) < min_stable:
            out.append(c)
            continue
        lower = [ps[0] for ps in pairs]   # each list is sorted by frequency
        upper = [ps[-1] for ps in pairs]
        f_lo = float(np.median([p["freq_hz"] for p in lower]))
        f_hi = float(np.median([p["freq_hz"] for p in upper]))
        for ps in by_order.values():
            if len(ps) == 1:
                p = ps[0]
                (lower if abs(p["freq_hz"] - f_lo) <= abs(p["freq_hz"] - f_hi) else upper).append(p)
        out += [lower, upper]
    return out


def lscf(
    frf: FRF,
    fmin: float | None = None,
    fmax: float | None = None,
    *,
    max_order: int = 40,
    min_order: int = 2,
    n_modes: int | None = None,
    freq_tol: float = 0.01,
    zeta_tol: float = 0.05,
    mac_tol: float = 0.02,
    min_stable: int | None = None,
    max_zeta: float = 0.2,
    tau: float | None = None,
    frf_type: str = "accelerance",
    input: str | Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    weights: Any = None,
    refine: bool = True,
    min_contribution: float = 0.1,
    neighbours: float | None = 0.2,
) -> ModalResult:
    """Modal parameters by LSCF (PolyMAX-style poles) with a stabilization diagram.

    Parameters
    ----------
    frf : FRF
        Measured FRFs: all or the named outputs, to one input or to several
        (references). With several, the model is a right matrix fraction
        ``H = N D^-1`` with an ``n_in x n_in`` matrix denominator
        (poly-reference LSCF, PolyMAX): poles and participation vectors come
        from its block companion matrix, the stabilization's vector
        criterion compares participation vectors, and LSFD gives residues
        per reference (``residues_by_input``), factored into mode shapes
        (``residues``) and participation (``participation``).
    fmin, fmax : float, optional
        Band in Hz (default: the FRF's first non-zero line to its last line).
        Modes are reported inside it; poles are found and fitted in the band
        widened by ``neighbours`` (see there).
    max_order, min_order : int
        Denominator orders fitted (number of poles incl. conjugates).
    n_modes : int, optional
        Keep the ``n_modes`` clusters stable in most orders; default: every
        cluster stable in at least ``min_stable`` orders.
    freq_tol, zeta_tol, mac_tol : float
        Stability tolerances between consecutive orders: relative frequency,
        relative damping and ``1 - MAC`` of the residue vectors.
    min_stable : int, optional
        Orders a cluster must be stable in to count as a mode (default:
        a quarter of the orders fitted, at least 3).
    max_zeta : float
        Poles with more damping than this (as measured) are not physical.
    tau : float, optional
        Time constant (s) of an exponential window applied to force and
        response; removed from every damping estimate.
    frf_type : {"accelerance", "mobility", "receptance"}
        Used by the residual terms and the circle fit.
    input : str or sequence of str, optional
        The reference(s); default: the FRF's only input, or all its inputs.
    outputs : sequence of str, optional
    weights : array_like, shape (n_freq,) or (n_outputs, n_freq), optional
        Per-line weights on the FRF's lines, ideally ``1 / std(H)`` (the
        maximum-likelihood weighting); default: each response scaled to
        unit RMS over the band.
    refine : bool
        Refine the selected poles by nonlinear least squares on the modal
        model (:func:`refine_poles`), which removes the noise bias of the
        linearised LSCF fit.
    min_contribution : float
        A stable pole is kept as a mode only if its modal term explains at
        least this share of ``|H|`` at its natural frequency on some
        response (noise and computational poles explain almost nothing).
    neighbours : float or None
        A given band edge is moved out by this fraction of the band's width
        (within the FRF's lines) for finding and fitting poles, so a mode
        just outside, whose skirt reaches into the band, is fitted with the
        rest (listed in ``params["neighbours_fitted"]`` and a note, not
        reported as a mode). 0 or None: the band as given.

    Returns
    -------
    ModalResult

    Raises
    ------
    ParameterError
        Band outside the FRF's lines, bad orders.
    EstimationError
        Too few lines for the order, or no stable pole found.

    Examples
    --------
    >>> f = np.arange(1, 201) * 0.5; s = 2j * np.pi * f; wn = 2 * np.pi * 40
    >>> H = s**2 / (s**2 + 2 * 0.01 * wn * s + wn**2)
    >>> res = lscf(FRF(f, H, ["F"], ["a"]), max_order=12)
    >>> round(float(res.freq_hz[0]), 3), round(float(res.zeta[0]), 5)
    (40.0, 0.01)
    """
    check_type(frf, FRF, "lscf(frf, ...): frf", "estimate one with sysid.frf(record, input, "
               "output) or read one with sysid.io.read_frf(path)")
    check_option("frf_type", frf_type, FRF_TYPES)
    if min_order < 1 or max_order < min_order:
        raise ParameterError(
            f"model orders must satisfy 1 <= min_order <= max_order, got {min_order}..{max_order}"
        )
    if not (neighbours is None or 0 <= float(neighbours) <= 1):
        raise ParameterError(f"neighbours must be a fraction of the band in 0..1, got {neighbours!r}")
    b = _lscf_band(frf, fmin, fmax, input, outputs, weights, max_order, neighbours)
    freq, h = b.freq, b.h
    omega = 2 * np.pi * freq
    dt = 1.0 / (2.0 * b.whi)  # the band's top maps to the Nyquist point z = -1
    notes = []
    top, n_peaks = _orders_needed(b, min_order, max_order)
    if top < max_order:
        notes.append(f"model orders {min_order}..{top}: what the {n_peaks} resonance peak(s) "
                     f"of the band need (max_order {max_order} not used)")
    blocks = _lscf_normal_equations(omega, b.h3, dt, top, b.wts)
    orders = list(range(min_order, top + 1))
    if min_stable is None:
        min_stable = max(3, len(orders) // 4)
    stab, stable_pts, freq_pts = _stabilization(b, blocks, dt, orders, max_zeta, frf_type,
                                                freq_tol, zeta_tol, mac_tol)
    clusters = [c for c in _cluster(stable_pts, freq_tol, min_stable)
                if len({p["order"] for p in c}) >= min_stable]
    candidates = _representatives([c for c in _cluster(freq_pts, freq_tol, min_stable)
                                   if len({p["order"] for p in c}) >= min_stable])
    if not clusters and not candidates:
        raise EstimationError(
            f"LSCF: no pole stable in at least {min_stable} of orders {min_order}..{top} "
            f"in {b.wlo:g}..{b.whi:g} Hz (tolerances: frequency {freq_tol:.0%}, damping {zeta_tol:.0%})"
        )
    sm = _select_modes(b, _representatives(clusters), refine, frf_type, min_contribution,
                       n_modes, candidates)
    reps, poles, contrib, residues = sm.reps, sm.poles, sm.contrib, sm.residues
    n_in, outs, ins = b.n_in, b.outs, b.ins
    k_in = poles.size
    f_meas, z_meas = _pole_params(poles)
    f_true, z_true = remove_window_damping(f_meas, z_meas, tau)
    f_std, z_std = _pole_std(b, poles, sm, frf_type, tau, frf)
    shapes, participation = _rank_one(residues.reshape(len(outs), n_in, k_in))
    warnings = list(sm.warnings)
    notes += sm.notes
    if sm.neighbours_fitted:
        notes.append("fitted with the neighbouring mode(s) just outside the band at "
                     + ", ".join(f"{d['freq_hz']:.5g} Hz" for d in sm.neighbours_fitted)
                     + f" (poles from {b.wlo:.5g}..{b.whi:.5g} Hz; not reported)")
    hp_list, cf_list, rejected_checks = _cross_checks(b, f_meas, z_meas, residues,
                                                      sm.neighbours_fitted, tau, frf_type,
                                                      max_zeta)
    checks = _check_rows(f_true, z_true, z_std, hp_list, cf_list, f_meas, z_meas,
                         sm.neighbours_fitted, b)
    # a pole whose damping the data cannot fix to within half its value is
    # a pole of the noise (a real mode that weak is no estimate either)
    loose = [m for m in range(k_in) if np.isfinite(z_std[m]) and z_std[m] > 0.5 * abs(z_true[m])]
    if len(loose) == k_in:
        loose = []
        warnings.append("LSCF: the damping of every mode found is uncertain by more than half "
                        "its value: the FRF may hold no resonance above its noise")
    if loose:
        notes.append("dropped the pole(s) at " + ", ".join(
            f"{f_true[m]:.5g} Hz (zeta {z_true[m]:.3g} +- {z_std[m]:.2g})" for m in loose)
            + ": damping uncertain by more than half its value (noise)")
    warnings += [c.pop("warning") for c in checks if "warning" in c and c["mode"] not in loose]
    for c in checks:
        c.pop("warning", None)
    if any(not np.isfinite(z_std[m]) for m in range(k_in) if m not in loose):
        warnings.append("LSCF: the damping/frequency standard deviation could not be computed "
                        "for the mode(s) at " + ", ".join(
                            f"{f:.5g} Hz" for f, z in zip(f_true, z_std) if not np.isfinite(z))
                        + " (too few lines in the local fit)")

    method = "LSCF" if n_in == 1 else "PolyMAX"
    res = ModalResult(
        freq_hz=np.asarray(f_true), zeta=np.asarray(z_true),
        zeta_std=z_std, freq_std_hz=f_std,
        zeta_spread=np.array([r[3] for r in reps]),
        freq_spread_hz=np.array([r[2] for r in reps]),
        n_stable=np.array([r[4] for r in reps]),
        residues=shapes, half_power=hp_list, circle=cf_list, stabilization=stab,
        outputs=outs, inputs=ins, freq=freq, frf=h, synthesis=sm.synthesis,
        unit=_common(frf.units_of(o, i) for o in outs for i in ins),
        participation=participation,
        residues_by_input=residues.reshape(len(outs), n_in, k_in),
        warnings=warnings, checks=checks,
        params={
            "method": method, "fmin_hz": b.lo, "fmax_hz": b.hi, "min_order": min_order,
            "max_order": max_order, "max_order_used": top, "n_peaks": n_peaks,
            "freq_tol": freq_tol, "zeta_tol": zeta_tol,
            "mac_tol": mac_tol, "min_stable": min_stable, "max_zeta": max_zeta,
            "tau_s": tau, "window_correction": "pole shift 1/tau" if tau else None,
            "frf_type": frf_type, "dt_s": dt, "n_references": n_in,
            "fit_band_hz": [b.wlo, b.whi], "neighbours": neighbours,
            "neighbours_fitted": sm.neighbours_fitted, "notes": notes,
            "stability_vector": ("participation vectors" if n_in > 1 else
                                 "LSCF numerators" if h.shape[0] > 1 else None),
            "refined": bool(refine), "min_contribution": min_contribution,
            "contribution": contrib.tolist(), "dropped_poles": sm.dropped,
            "merged_poles": sm.merged, "added_poles": sm.added,
            "freq_lscf_hz": [r[0] for r in reps], "zeta_lscf": [r[1] for r in reps],
            "weighting": "given per line" if b.wts is not None else "unit RMS per response", "n_lines": int(freq.size),
            "freq_measured_hz": f_meas.tolist(), "zeta_measured": z_meas.tolist(),
            "cross_checks_rejected": rejected_checks,
            "std_source": ("local output-error fit of each pole: Jacobian with the residual "
                           "variance, inflated for the exponential window's line correlation"),
        },
    )
    if loose:
        res = res.select([m for m in range(k_in) if m not in loose],
                         "damping uncertain by more than half its value (noise)")
    return res


def _orders_needed(b: "_LscfBand", min_order: int, max_order: int) -> tuple[int, int]:
    """The highest model order the band needs, and the resonance peaks it counted.

    Each mode takes two poles (and a few more to settle once noise and the
    modes outside the band are modelled): ``8 * peaks + 12``, at least 20,
    at most ``max_order``. Peaks: local maxima of the responses' root-sum-
    square magnitude standing 10 dB above their surroundings (as the hammer's
    default band counts them), after a moving average of the power over 5
    lines (3 in bands under 400 lines, none under 100: where the FRF is low,
    noise alone makes 6 dB spikes from line to line). Two close modes may show as one peak; the floor and slack leave
    them room.
    """
    from scipy.signal import find_peaks

    power = np.sum(np.abs(b.h) ** 2, axis=0)
    k = 5 if power.size >= 400 else 3 if power.size >= 100 else 1
    power = np.convolve(power, np.ones(k) / k, mode="same")
    with np.errstate(divide="ignore"):
        logm = 0.5 * np.log(np.maximum(power, np.finfo(float).tiny))
    pk, _ = find_peaks(logm, prominence=math.log(10 ** 0.5))
    n_pk = int(pk.size)
    return int(min(max_order, max(min_order, 20, 8 * n_pk + 12))), n_pk


@dataclass
class _LscfBand:
    """The FRF rows and lines one LSCF fit works on."""

    ins: list[str]           # reference names
    outs: list[str]          # response names
    n_in: int
    lo: float                # band reported (Hz)
    hi: float
    wlo: float               # band fitted: widened by the neighbours fraction (Hz)
    whi: float
    freq: np.ndarray         # (F,) lines of the fitted band
    h3: np.ndarray           # (n_out, n_in, F)
    h: np.ndarray            # (n_out * n_in, F): one row per pair, output-major
    pairs: list[str]         # the name of each row of h
    wts: np.ndarray | None   # (n_out, F) per-line weights, or None


def _lscf_band(frf: FRF, fmin, fmax, input, outputs, weights, max_order: int,
               neighbours) -> _LscfBand:
    """Which references, responses and lines are fitted (the band widened for neighbours)."""
    if isinstance(input, str) or (input is None and len(frf.inputs) == 1):
        i_idx = [frf._in(input)]
    elif input is None:  # several references: poly-reference LSCF (PolyMAX)
        i_idx = list(range(len(frf.inputs)))
    else:
        i_idx = [frf._in(i) for i in input]
        if not i_idx or len(set(i_idx)) != len(i_idx):
            raise ParameterError(f"inputs must be distinct names of the FRF's inputs, got {input!r}")
    ins = [frf.inputs[i] for i in i_idx]
    n_in = len(i_idx)
    outs = list(outputs) if outputs is not None else list(frf.outputs)
    o_idx = [frf._out(o) for o in outs]
    f_all = frf.freq
    pos = f_all[f_all > 0]
    if pos.size == 0:
        raise EstimationError("LSCF: the FRF has no lines above 0 Hz")
    lo = float(pos[0]) if fmin is None else float(fmin)
    hi = float(f_all[-1]) if fmax is None else float(fmax)
    if not (0 <= lo < hi) or hi > f_all[-1] * (1 + 1e-9) or lo < 0:
        raise ParameterError(
            f"band {lo:g}..{hi:g} Hz is not inside the FRF's lines {f_all[0]:g}..{f_all[-1]:g} Hz"
        )
    # A band edge that cuts through the skirt of a mode just outside leaves
    # that mode's share in the band: fitted without its pole it biases the
    # modes inside (the residual terms are flat, a skirt is not). Poles are
    # found in the band widened by ``neighbours`` of its width each side
    # (within the FRF's lines), fitted together, and only those inside the
    # band are reported.
    pad = (hi - lo) * float(neighbours or 0.0)
    wlo = max(lo - pad, float(pos[0])) if fmin is not None else lo
    whi = min(hi + pad, float(f_all[-1])) if fmax is not None else hi
    sel = (f_all >= wlo) & (f_all <= whi) & (f_all > 0)
    freq = f_all[sel]
    h3 = frf.data[o_idx][:, i_idx][:, :, sel]  # (n_out, n_in, F)
    h = h3.reshape(len(outs) * n_in, freq.size)  # one row per pair, output-major
    pairs = outs if n_in == 1 else [f"{o}/{i}" for o in outs for i in ins]
    if not np.all(np.isfinite(h)):
        raise EstimationError("LSCF: the FRF holds NaN or inf lines in the band")
    if freq.size < max_order + 2:
        raise EstimationError(
            f"LSCF: {freq.size} lines in {wlo:g}..{whi:g} Hz are too few for model order {max_order}"
        )
    wts = None
    if weights is not None:
        wts = np.broadcast_to(np.asarray(weights, dtype=float), (frf.outputs.__len__(), f_all.size))
        wts = wts[o_idx][:, sel]
        if not np.all(np.isfinite(wts)) or np.any(wts < 0) or not np.any(wts > 0):
            raise ParameterError("LSCF weights must be finite, >= 0 and not all zero")
    return _LscfBand(ins, outs, n_in, lo, hi, wlo, whi, freq, h3, h, pairs, wts)


#: The stabilization statuses whose poles are clustered into modes.
_STABLE = ("s",)


def _stabilization(b: _LscfBand, blocks, dt: float, orders: list[int], max_zeta: float,
                   frf_type: str, freq_tol: float, zeta_tol: float, mac_tol: float):
    """Each order's physical poles, marked stable or not against the order below.

    Returns the stabilization diagram (rows ``{order, freq_hz, zeta, status}``)
    and the stable points with their poles and vectors.
    """
    freq, h, n_in = b.freq, b.h, b.n_in
    stab: list[dict] = []
    prev: list[dict] = []
    stable_pts: list[dict] = []
    freq_pts: list[dict] = []  # frequency-stable: candidates the fit may still need
    # the vector criterion: participation vectors with several references
    # (PolyMAX), LSFD residues with one reference and several responses
    multi = n_in > 1 or h.shape[0] > 1
    for n in orders:
        all_poles, part = _lscf_poles(blocks, n, dt, n_in)
        idx = _physical_poles(all_poles, b.wlo, b.whi, max_zeta)
        poles = all_poles[idx]
        # participation vectors (several references) or the numerators'
        # shape vectors (one reference): no LSFD per order
        res = part[:, idx] if multi else np.ones((h.shape[0], poles.size), dtype=complex)
        cur = []
        fz = _pole_params(poles)
        for m, p in enumerate(poles):
            fm, zm = float(fz[0][m]), float(fz[1][m])
            status = "o"
            if prev:
                q = min(prev, key=lambda q: abs(q["freq_hz"] - fm))
                if abs(q["freq_hz"] - fm) <= freq_tol * fm:
                    status = "f"
                    dz = abs(q["zeta"] - zm) <= zeta_tol * abs(zm)
                    finite = np.all(np.isfinite(q["shape"])) and np.all(np.isfinite(res[:, m]))
                    # mac refuses NaN shapes; a NaN (zero-shape) MAC is no match
                    dv = bool(finite) and 1 - mac(q["shape"], res[:, m])[0, 0] <= mac_tol
                    # one response, one reference: no vector, "v" would say nothing
                    status = ("s" if dz and dv else "d" if dz else "v" if dv and multi else "f")
            d = {"order": n, "freq_hz": fm, "zeta": zm, "status": status,
                 "pole": complex(p), "shape": res[:, m]}
            cur.append(d)
            if status in _STABLE:
                stable_pts.append(d)
            if status != "o":
                freq_pts.append(d)
        stab += [{k: d[k] for k in ("order", "freq_hz", "zeta", "status")} for d in cur]
        prev = cur
    return stab, stable_pts, freq_pts


def _representatives(clusters: list[list[dict]]) -> list[tuple]:
    """One ``(freq, zeta, freq spread, zeta spread, n orders)`` per cluster, by frequency."""
    reps = []
    for c in clusters:
        fc = np.array([p["freq_hz"] for p in c])
        zc = np.array([p["zeta"] for p in c])
        reps.append((float(np.median(fc)), float(np.median(zc)), float(np.std(fc)),
                     float(np.std(zc)), len({p["order"] for p in c})))
    reps.sort()
    return reps


@dataclass
class _Selected:
    """The modes an LSCF fit reports, and what it fitted or dropped beside them."""

    reps: list[tuple]            # cluster representatives of the reported modes
    poles: np.ndarray            # their (refined) poles
    contrib: np.ndarray          # their share of |H| at their frequency
    residues: np.ndarray         # (n_rows, n_modes) LSFD residues fitted with the neighbours
    synthesis: np.ndarray        # the LSFD synthesis of every fitted pole
    dropped: list[dict]          # stable poles explaining too little
    neighbours_fitted: list[dict]  # resonances just outside the band, fitted, not reported
    all_poles: np.ndarray        # every fitted pole (reported modes first, then neighbours)
    merged: list[dict] = field(default_factory=list)   # poles merged into a neighbour
    added: list[dict] = field(default_factory=list)    # frequency-stable poles added
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


#: A pole is a mode of its own only if removing it (and refitting the rest)
#: raises the RMS misfit of the LSFD model near it by more than this share:
#: a pole that splits one physical peak with its twin does not.
MERGE_TOL = 0.10


#: A candidate pole (frequency-stable, not stable in damping) is added as a
#: mode where it lowers the RMS misfit near it by more than this share.
ADD_TOL = 0.25


def _local_misfit(freq, h, synthesis, f0: float, bw: float) -> float:
    """RMS misfit (responses scaled to unit RMS) within ``2 bw`` (and 10 lines) of ``f0``.

    Ten lines at least, so a pole that fits a noise spike of a line or two
    gains little there (6 parameters per response against 40 numbers)."""
    df = float(np.median(np.diff(freq))) if freq.size > 1 else 0.0
    half = max(2 * bw, 10 * df)
    sel = (freq >= f0 - half) & (freq <= f0 + half)
    if sel.sum() < 3:
        return float("nan")
    scale = np.sqrt(np.mean(np.abs(h) ** 2, axis=1, keepdims=True))
    return float(np.sqrt(np.mean(np.abs((h - synthesis)[:, sel] / scale) ** 2)))


def _merge_split_poles(b: "_LscfBand", poles, reps, refine: bool, frf_type: str):
    """Drop the poles that only split a physical peak with a close neighbour.

    Every pole is removed in turn and the others refitted (LSFD; refined too
    where one lies within 4 half-bandwidths ``zeta f``, a twin that may take
    over the peak); where the misfit near it grows by less than
    :data:`MERGE_TOL` the pole is not a mode of its own (a split pole, or
    one that fits a noise spike). Repeated until no pole can go. Returns the
    poles, reps and what was merged (``into_hz`` None where no twin is near).
    """
    freq, h = b.freq, b.h
    df = float(np.median(np.diff(freq))) if freq.size > 1 else 0.0
    merged = []
    while poles.size > 1:
        fn, zn = _pole_params(poles)
        hb = np.maximum(zn * fn, df)
        syn = lsfd(freq, h, poles, frf_type=frf_type)[3]
        best = None
        for m in range(poles.size):
            near = np.abs(fn - fn[m]) < 4 * np.maximum(hb, hb[m])
            near[m] = False
            rest = np.delete(poles, m)
            if refine and near.any():
                rest = refine_poles(freq, h, rest, frf_type=frf_type)
            base = _local_misfit(freq, h, syn, fn[m], hb[m])
            without = _local_misfit(freq, h, lsfd(freq, h, rest, frf_type=frf_type)[3],
                                    fn[m], hb[m])
            ratio = without / base if base > 0 else np.inf
            if ratio < 1 + MERGE_TOL and (best is None or ratio < best[0]):
                best = (ratio, m, rest)
        if best is None:
            break
        ratio, m, rest = best
        others = np.delete(fn, m)
        twin = int(np.argmin(np.abs(others - fn[m])))
        is_twin = abs(others[twin] - fn[m]) < 4 * max(hb[m], np.delete(hb, m)[twin])
        merged.append({"freq_hz": float(fn[m]), "zeta": float(zn[m]),
                       "into_hz": float(_pole_params(rest[twin:twin + 1])[0][0]) if is_twin
                       else None, "misfit_ratio": float(ratio)})
        keep_rep = list(reps[:m]) + list(reps[m + 1:])
        if is_twin:
            r = keep_rep[twin]
            keep_rep[twin] = (r[0], r[1], r[2], r[3], max(r[4], reps[m][4]))
        poles, reps = rest, keep_rep
    return poles, reps, merged


def _add_missing(b: "_LscfBand", poles, reps, candidates, refine: bool, frf_type: str):
    """Add the frequency-stable poles the fit still needs (a weak mode beside a strong one).

    With one response and a noisy FRF, a real mode's damping can wander by
    more than the damping tolerance from order to order, so it never counts
    as stable. Each frequency-stable cluster away from the modes found (the
    six seen in most orders) is tried: added, every pole refitted, it stays
    where it lowers the misfit near it by more than :data:`ADD_TOL`.
    """
    freq, h = b.freq, b.h
    added = []
    cands = sorted(candidates, key=lambda r: -r[4])
    tried = 0
    for r in cands:
        if tried >= 6:
            break
        fn, zn = _pole_params(poles) if poles.size else (np.zeros(0), np.zeros(0))
        if np.any(np.abs(fn - r[0]) < np.maximum(zn * fn, r[1] * r[0]) * 2):
            continue
        tried += 1
        trial = np.r_[poles, _pole(r[0], r[1])]
        if refine:
            trial = refine_poles(freq, h, trial, frf_type=frf_type)
        hb = max(r[1] * r[0], float(np.median(np.diff(freq))))
        before = _local_misfit(freq, h, lsfd(freq, h, poles, frf_type=frf_type)[3], r[0], hb)
        after = _local_misfit(freq, h, lsfd(freq, h, trial, frf_type=frf_type)[3], r[0], hb)
        if after > 0 and before / after > 1 + ADD_TOL:
            order = np.argsort(trial.imag)
            reps = [(list(reps) + [r])[k] for k in order]
            poles = trial[order]
            added.append({"freq_hz": float(r[0]), "misfit_ratio": float(before / after)})
    return poles, reps, added


def _select_modes(b: _LscfBand, reps: list[tuple], refine: bool, frf_type: str,
                  min_contribution: float, n_modes: int | None,
                  candidates: list[tuple] = ()) -> _Selected:
    """Which stable poles are resonances of this data, and which of those lie in the band."""
    freq, h, lo, hi = b.freq, b.h, b.lo, b.hi
    poles = np.array([_pole(r[0], r[1]) for r in reps], dtype=complex)
    if refine:
        poles = refine_poles(freq, h, poles, frf_type=frf_type)
    # A stable pole whose mode explains less than min_contribution of the
    # measured FRF at its own frequency, on every response, is not a
    # resonance of this data (a noise or computational pole)
    residues, _, _, _ = lsfd(freq, h, poles, frf_type=frf_type)
    contrib = _contribution(freq, h, poles, residues, frf_type)
    keep = np.flatnonzero(contrib >= min_contribution)
    dropped = [{"freq_hz": float(_pole_params(poles[m:m + 1])[0][0]),
                "contribution": float(contrib[m])} for m in range(poles.size) if m not in keep]
    reps = [reps[m] for m in keep]
    poles = poles[keep]
    poles, reps, added = _add_missing(b, poles, reps, candidates, refine, frf_type)
    poles, reps, merged = _merge_split_poles(b, poles, reps, refine, frf_type)
    notes, warnings = [], []
    if added:
        notes.append("added the frequency-stable pole(s) at " + ", ".join(
            f"{d['freq_hz']:.5g} Hz" for d in added) + " (their damping not stable across "
            f"orders; each lowers the local misfit by more than {ADD_TOL:.0%})")
    if merged:
        notes.append("dropped pole(s) at " + ", ".join(
            f"{d['freq_hz']:.5g} Hz" + (f" (split from {d['into_hz']:.5g} Hz)" if d["into_hz"]
                                        else "") for d in merged)
            + f": removing them raised the local misfit by less than {MERGE_TOL:.0%}")
    res_now, _, _, _ = lsfd(freq, h, poles, frf_type=frf_type) if poles.size else (None,) * 4
    contrib = (_contribution(freq, h, poles, res_now, frf_type) if poles.size
               else np.zeros(0))
    # every resonance found is fitted; those outside the band are neighbours
    f_fit = _pole_params(poles)[0]
    inside = np.flatnonzero((f_fit >= lo) & (f_fit <= hi))
    if n_modes is not None:
        if inside.size > n_modes:
            # the strongest resonances: their share of the FRF at their frequency
            top = sorted(inside, key=lambda m: -contrib[m])[:n_modes]
            notes.append(f"{n_modes} mode(s) requested: kept the {n_modes} explaining most of "
                         f"the FRF of the {inside.size} found")
            inside = np.array(sorted(top), dtype=int)
        elif inside.size < n_modes:
            warnings.append(
                f"{n_modes} mode(s) requested, {inside.size} found in {lo:.5g}..{hi:.5g} Hz: "
                "no other pole is stable across model orders and explains at least "
                f"{min_contribution:.0%} of the FRF at its frequency"
                + (f" ({len(merged)} split pole(s) merged into their neighbour)" if merged
                   else ""))
    if inside.size == 0:
        raise EstimationError(
            f"LSCF: the stable poles in {lo:g}..{hi:g} Hz explain less than "
            f"{min_contribution:.0%} of the FRF at their frequencies (no resonance found)"
        )
    nb = [m for m in range(poles.size) if m not in inside and not lo <= f_fit[m] <= hi]
    neighbours_fitted = [{"freq_hz": float(f_fit[m]), "zeta": float(_pole_params(poles[m:m + 1])[1][0]),
                          "contribution": float(contrib[m])} for m in nb]
    fitted = np.r_[inside, nb].astype(int)  # reported modes first, then the neighbours
    res_all, _, _, synthesis = lsfd(freq, h, poles[fitted], frf_type=frf_type)
    k_in = inside.size
    return _Selected(reps=[reps[m] for m in inside], poles=poles[inside],
                     contrib=contrib[inside], residues=res_all[:, :k_in],
                     synthesis=synthesis, dropped=dropped,
                     neighbours_fitted=neighbours_fitted, all_poles=poles[fitted],
                     merged=merged, added=added, warnings=warnings, notes=notes)


def _cross_checks(b: _LscfBand, f_meas: np.ndarray, z_meas: np.ndarray, residues: np.ndarray,
                  neighbours_fitted: list[dict], tau, frf_type: str, max_zeta: float):
    """Half-power and circle-fit estimates of each mode, and those rejected as not credible.

    Each on the response with the mode's largest residue, in the band
    between the neighbouring modes.
    """
    freq, h, wlo, whi, pairs = b.freq, b.h, b.wlo, b.whi, b.pairs
    f_edges = np.sort(np.r_[f_meas, [d["freq_hz"] for d in neighbours_fitted]])
    hp_list, cf_list, rejected_checks = [], [], []
    df_line = float(np.median(np.diff(freq))) if freq.size > 1 else np.inf
    for m in range(f_meas.size):
        k = int(np.argmax(np.abs(residues[:, m])))
        below, above = f_edges[f_edges < f_meas[m]], f_edges[f_edges > f_meas[m]]
        e_lo = 0.5 * (below.max() + f_meas[m]) if below.size else wlo
        e_hi = 0.5 * (above.min() + f_meas[m]) if above.size else whi
        bw = max(2 * z_meas[m] * f_meas[m], 2 * (freq[1] - freq[0]) if freq.size > 1 else 0)
        a, b_ = max(e_lo, f_meas[m] - 6 * bw), min(e_hi, f_meas[m] + 6 * bw)
        try:
            hp = half_power_bandwidth(freq, h[k], a, b_)
            hf, hz = remove_window_damping(hp["freq_hz"], hp["zeta"], tau)
            hp.update(freq_hz=float(hf), zeta=float(hz), zeta_measured=hp["zeta"], output=pairs[k])
        except EstimationError:
            hp = {}
        try:
            a2, b2 = max(e_lo, f_meas[m] - 2 * bw), min(e_hi, f_meas[m] + 2 * bw)
            cf = circle_fit(freq, h[k], a2, b2, frf_type=frf_type)
            cfz, czz = remove_window_damping(cf["freq_hz"], cf["zeta"], tau)
            cf.update(freq_hz=float(cfz), zeta=float(czz), zeta_measured=cf["zeta"], output=pairs[k])
        except EstimationError:
            cf = {}
        for name, est, out in (("half-power", hp, hp_list), ("circle fit", cf, cf_list)):
            est, why = _checked_cross(est, f_meas[m], z_meas[m], df_line, max_zeta)
            out.append(est)
            if why:
                rejected_checks.append({"mode": m, "method": name, "reason": why})
    return hp_list, cf_list, rejected_checks


#: Relative standard deviation given to a circle-fit or half-power damping
#: in the checks: their known bias from a neighbouring mode's skirt, a few
#: lines across the peak, and (half-power) the O(zeta) error off mobility.
CROSS_CHECK_REL_STD = 0.15


def _check_rows(f_true, z_true, z_std, hp_list, cf_list, f_meas, z_meas, neighbours, b):
    """LSCF damping against the circle fit and the half-power bandwidth of each mode.

    A cross-check enters where it could be made and is not resolution-
    limited, and (half-power) where no other fitted mode lies within three
    half-power bands, whose skirt would move its -3 dB points. Disagreement:
    ``|x - y| > 1.96 sqrt(sx**2 + sy**2)`` with ``sy`` the cross-check's
    :data:`CROSS_CHECK_REL_STD` of its value; each one also carries a
    ``warning`` sentence (popped by the caller).
    """
    f_all = np.r_[f_meas, [d["freq_hz"] for d in neighbours]]
    rows = []
    for m in range(len(f_true)):
        others = np.delete(f_all, m)
        gap = float(np.min(np.abs(others - f_meas[m]))) if others.size else np.inf
        isolated = gap > 3 * 2 * z_meas[m] * f_meas[m]
        sx = float(z_std[m]) if np.isfinite(z_std[m]) else 0.0
        for name, est, ok in (("circle fit", cf_list[m], True),
                              ("half-power", hp_list[m], isolated)):
            if not est or est.get("resolution_limited") or not ok:
                continue
            y = float(est["zeta"])
            sy = CROSS_CHECK_REL_STD * abs(y)
            x = float(z_true[m])
            agrees = bool(abs(x - y) <= 1.96 * math.hypot(sx, sy))
            row = {"check": f"LSCF vs {name}", "quantity": "zeta", "mode": m,
                   "freq_hz": float(f_true[m]), "value": x, "std": sx if sx > 0 else None,
                   "other": y, "other_std": sy, "agrees": agrees}
            if not agrees:
                row["warning"] = (
                    f"mode at {f_true[m]:.5g} Hz: LSCF damping {x:.3g} disagrees with the "
                    f"{name} damping {y:.3g} on the same lines (more than 1.96 sigma apart, "
                    f"{CROSS_CHECK_REL_STD:.0%} allowed for the {name}): a split or "
                    "mis-fitted pole, or a neighbouring mode not fitted")
            rows.append(row)
    return rows


def polymax(frf: FRF, fmin: float | None = None, fmax: float | None = None,
            **kwargs: Any) -> ModalResult:
    """Poly-reference LSCF (PolyMAX) on every input of ``frf``: :func:`lscf`
    with ``input`` set to all of the FRF's references (the same estimator,
    stabilization and result; one input gives single-reference LSCF)."""
    kwargs.setdefault("input", list(frf.inputs))
    return lscf(frf, fmin, fmax, **kwargs)
