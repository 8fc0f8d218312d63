"""Time-domain simulation and excitation signals for the demo campaign.

:func:`simulate` is an exact discretisation of a continuous LTI system for
inputs that are linear between samples (first-order hold), evaluated mode by
mode with :func:`scipy.signal.lfilter`, so a minute of data at 2 kHz takes
milliseconds rather than a Python loop per sample. The signal generators
return callables of time so a servo transport delay is applied exactly
(``cmd(t - delay)``) at any sample rate.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy import signal

from ..errors import ParameterError

__all__ = [
    "simulate",
    "log_sweep",
    "dwell_then_stop",
    "steps",
    "dryden_gust",
    "sampled",
    "backlash",
    "hammer_force",
    "taper",
]

Signal = Callable[[np.ndarray], np.ndarray]


def simulate(sys, u: np.ndarray, fs: float) -> np.ndarray:
    """Response of a continuous state-space system from rest, first-order hold.

    Same convention as :func:`control.forced_response`: the state is zero at
    the first sample and the input is linear between samples.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous-time system with distinct eigenvalues (diagonalisable).
    u : ndarray, shape (n_inputs, n_samples)
        Input samples; the input is taken as linear between samples.
    fs : float
        Sample rate in Hz.

    Returns
    -------
    y : ndarray, shape (n_outputs, n_samples)

    Notes
    -----
    With ``A = V diag(lambda) V^-1`` each modal coordinate obeys
    ``z' = lambda z + b u``; for ``u`` linear over one step ``h`` the exact
    update is ``z[k] = e^(lambda h) z[k-1] + b (g0 u[k-1] + g1 u[k])`` with
    ``g1 = I0 - (e^(lambda h)(lambda h - 1) + 1) / (lambda^2 h)``,
    ``g0 = I0 - g1`` and ``I0 = (e^(lambda h) - 1) / lambda`` — one
    first-order complex IIR filter per mode.
    """
    A = np.asarray(sys.A, dtype=float)
    B = np.asarray(sys.B, dtype=float)
    C = np.asarray(sys.C, dtype=float)
    D = np.asarray(sys.D, dtype=float)
    u = np.atleast_2d(np.asarray(u, dtype=float))
    if u.shape[0] != B.shape[1]:
        raise ParameterError(
            f"simulate: system has {B.shape[1]} inputs but u has {u.shape[0]} rows"
        )
    h = 1.0 / float(fs)
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) > 1e8:
        raise ParameterError("simulate: state matrix is not diagonalisable (repeated eigenvalues)")
    Bm = np.linalg.solve(V, B)
    Cm = C @ V
    drive = Bm @ u  # (n_states, n_samples), complex
    y = D @ u
    for i, li in enumerate(lam):
        e = np.exp(li * h)
        if abs(li * h) < 1e-6:  # integrator-like mode: series avoids cancellation
            i0 = h * (1 + li * h / 2)
            g1 = h / 2 + li * h * h / 6
        else:
            i0 = (e - 1) / li
            g1 = i0 - (e * (li * h - 1) + 1) / (li * li * h)
        g0 = i0 - g1
        # zi makes z[0] = 0: the system is at rest at the first sample
        z, _ = signal.lfilter([g1, g0], [1.0, -e], drive[i], zi=[-g1 * drive[i, 0]])
        y = y + np.real(np.outer(Cm[:, i], z))
    return y


def taper(t: np.ndarray, t0: float, t1: float, ramp: float) -> np.ndarray:
    """Cosine fade-in/out window, 1 on [t0+ramp, t1-ramp], 0 outside [t0, t1]."""
    w = np.zeros_like(t)
    inside = (t >= t0) & (t <= t1)
    w[inside] = 1.0
    up = (t >= t0) & (t < t0 + ramp)
    w[up] = 0.5 * (1 - np.cos(np.pi * (t[up] - t0) / ramp))
    down = (t > t1 - ramp) & (t <= t1)
    w[down] = 0.5 * (1 - np.cos(np.pi * (t1 - t[down]) / ramp))
    return w


def log_sweep(f0: float, f1: float, t0: float, t1: float, amplitude: float,
              ramp: float = 0.5) -> Signal:
    """Exponential sine sweep from ``f0`` to ``f1`` Hz between ``t0`` and ``t1`` s.

    Starts at zero phase and fades in/out over ``ramp`` seconds so the
    surface does not see a step.
    """
    T = t1 - t0
    k = np.log(f1 / f0) / T

    def cmd(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        tau = np.clip(t - t0, 0.0, T)
        phase = 2 * np.pi * f0 * (np.expm1(k * tau)) / k
        return amplitude * taper(t, t0, t1, ramp) * np.sin(phase)

    return cmd


def dwell_then_stop(freq: float, t0: float, t_stop_target: float, amplitude: float,
                    ramp: float = 1.0) -> tuple[Signal, float]:
    """Sine dwell at ``freq`` that stops abruptly at a crest near ``t_stop_target``.

    Stopping at a crest (a step of the full amplitude back to neutral) is
    what excites the higher modes, as a real abrupt stop does.

    Returns
    -------
    cmd : callable
    t_stop : float
        The exact stop time in seconds.
    """
    n = np.floor((t_stop_target - t0) * freq)
    t_stop = t0 + (n + 0.25) / freq

    def cmd(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        on = (t >= t0) & (t < t_stop)
        ramp_w = np.clip((t - t0) / ramp, 0.0, 1.0)
        ramp_w = 0.5 * (1 - np.cos(np.pi * ramp_w))
        return np.where(on, amplitude * ramp_w * np.sin(2 * np.pi * freq * (t - t0)), 0.0)

    return cmd, float(t_stop)


def steps(times: list[float], levels: list[float]) -> Signal:
    """Piecewise-constant command: ``levels[i]`` from ``times[i]`` on, 0 before."""

    def cmd(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        for ti, li in zip(times, levels):
            out[t >= ti] = li
        return out

    return cmd


def dryden_gust(n: int, fs: float, tau_s: float, rms: float,
                rng: np.random.Generator) -> np.ndarray:
    """Random gust angle: white noise through a Dryden vertical-gust filter.

    ``H(s) = (1 + sqrt(3) tau s) / (1 + tau s)^2`` with ``tau = L / V``;
    the output is scaled to the requested RMS.
    """
    num = [np.sqrt(3) * tau_s, 1.0]
    den = [tau_s ** 2, 2 * tau_s, 1.0]
    bz, az = signal.bilinear(num, den, fs)
    w = rng.standard_normal(n + int(10 * tau_s * fs))
    g = signal.lfilter(bz, az, w)[-n:]
    g = g - g.mean()
    return rms * g / np.sqrt(np.mean(g ** 2))


def sampled(t_grid: np.ndarray, values: np.ndarray) -> Signal:
    """A sampled signal as a callable of time (linear between samples, 0 outside)."""
    return lambda t: np.interp(t, t_grid, values, left=0.0, right=0.0)


def backlash(x: np.ndarray, width: float) -> np.ndarray:
    """Gear-train backlash (play) of total ``width``: output follows at the edges."""
    if width <= 0:
        return np.array(x, dtype=float)
    half = width / 2
    y = np.empty_like(x)
    yk = 0.0
    for k, xk in enumerate(x.tolist()):
        if xk - yk > half:
            yk = xk - half
        elif xk - yk < -half:
            yk = xk + half
        y[k] = yk
    return y


def hammer_force(t: np.ndarray, hits: list[dict]) -> np.ndarray:
    """Impact force: one half-sine pulse per entry ``{t_s, peak_n, width_s}``."""
    f = np.zeros_like(t)
    for h in hits:
        tau = (t - h["t_s"]) / h["width_s"]
        on = (tau >= 0) & (tau <= 1)
        f[on] += h["peak_n"] * np.sin(np.pi * tau[on])
    return f
