"""Time-domain validation of identified transfer functions.

* :func:`simulate` plays a record's measured input through a model by an
  exact discretisation at the record's sample rate (first-order hold by
  default, zero-order hold on request), delay included.
* :func:`time_fit` compares the simulated with the measured output
  (MATLAB's fit percentage) and keeps the residual.
* :func:`step_metrics` gives overshoot, 10-90 % rise time and 2 % settling
  time of a model's step response or of a measured step run.
* :func:`validate_model` does both for one model on one run (what
  ``sysid tfest --validate RUN`` prints).
* :func:`compare_models` fits several candidate structures to one sweep and
  states which one to prefer, and why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..core import check_option, FRF, Record, Result, summary_html
from ..errors import DataError, EstimationError, ParameterError, SysidError
from ..goodness import fit_percent

__all__ = [
    "TimeFit", "StepMetrics", "Validation", "ModelComparison",
    "simulate", "time_fit", "step_metrics", "validate_model", "compare_models",
    "DEFAULT_PREFER_THRESHOLD",
]

#: A richer candidate must beat the simpler one by more than this many fit points.
DEFAULT_PREFER_THRESHOLD = 1.0
_SETTLING_BAND = 0.02
_RISE_LIMITS = (0.1, 0.9)
_LIGHT_SMOOTH_S = 0.002


# ---------------------------------------------------------------------------
# models: accept estimates, saved models, python-control objects, (num, den[, delay])
# ---------------------------------------------------------------------------
def _as_num_den_delay(model: Any) -> tuple[np.ndarray, np.ndarray, float]:
    if hasattr(model, "num") and hasattr(model, "den") and hasattr(model, "delay"):
        num, den, delay = model.num, model.den, model.delay
    elif isinstance(model, (tuple, list)) and len(model) in (2, 3):
        num, den = model[0], model[1]
        delay = model[2] if len(model) == 3 else 0.0
    else:
        try:
            import control

            if isinstance(model, control.TransferFunction):
                if model.ninputs != 1 or model.noutputs != 1:
                    raise ParameterError("only single-input single-output models can be simulated")
                if model.isdtime(strict=True):
                    raise ParameterError(
                        "expected a continuous-time model, got a discrete-time one")
                num, den = model.num[0][0], model.den[0][0]
                delay = 0.0
            else:
                raise TypeError
        except TypeError:
            raise ParameterError(
                f"expected a TFEstimate, a saved model, a python-control TransferFunction or "
                f"(num, den[, delay]); got {type(model).__name__}"
            ) from None
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    if den.size == 0 or den[0] == 0:
        raise ParameterError("model denominator must have a non-zero leading coefficient")
    num, den = num / den[0], den / den[0]
    if num.size > den.size:
        raise ParameterError(
            f"improper model: numerator degree {num.size - 1} > denominator degree {den.size - 1}"
        )
    delay = float(delay)
    if not np.isfinite(delay) or delay < 0:
        raise ParameterError(f"model delay must be >= 0 seconds, got {delay!r}")
    return num, den, delay


def _channel(record: Record, name: str, what: str) -> np.ndarray:
    x = record[name]
    if not np.all(np.isfinite(x)):
        row = int(np.flatnonzero(~np.isfinite(x))[0])
        src = f" of {record.provenance.source}" if record.provenance.source else ""
        raise DataError(f"{what} channel {name!r}{src} has a non-finite sample at row {row}")
    return x


def _default_channel(record: Record, name: str | None, role: str) -> str:
    if name is not None:
        return name
    names = record.by_role(role)
    if len(names) != 1:
        raise ParameterError(
            f"name the {role} channel: {len(names)} channels of {record.id or 'the record'} "
            f"have role {role!r}; available: {', '.join(record.names)}"
        )
    return names[0]


# ---------------------------------------------------------------------------
# simulation
# ---------------------------------------------------------------------------
def simulate(
    model: Any,
    record: Record,
    input: str | None = None,
    *,
    method: str = "foh",
    initial: str = "steady",
) -> np.ndarray:
    """Response of ``model`` to the record's measured ``input`` channel.

    Parameters
    ----------
    model : TFEstimate, TFModel, control.TransferFunction or (num, den[, delay])
        Continuous-time SISO model; its delay (seconds) is applied.
    record : Record
    input : str, optional
        Input channel (default: the one channel with role ``"input"``).
    method : {"foh", "zoh"}
        Exact discretisation at the record's sample time assuming the input
        is linear between samples (``"foh"``: right for a measured, smoothly
        varying command) or held (``"zoh"``: right for a command written by a
        DAC). With ``"zoh"`` a fractional-sample delay is exact too; with
        ``"foh"`` the delayed input is linearly interpolated.
    initial : {"steady", "zero"}
        Start at rest in equilibrium with the first input sample, or with a
        zero state.

    Returns
    -------
    ndarray
        Simulated output at the record's samples.

    Examples
    --------
    >>> import numpy as np, sysid
    >>> rec = sysid.Record(np.ones(2000), fs=1000.0, channels=["u"])
    >>> y = simulate(([2.0], [1.0, 2.0]), rec, "u", method="zoh", initial="zero")
    >>> bool(abs(y[1000] - (1 - np.exp(-2.0))) < 1e-12)     # 1/(s/2+1) step at t = 1 s
    True
    """
    import scipy.signal as sig

    check_option("method", method, ("foh", "zoh"))
    check_option("initial", initial, ("steady", "zero"))
    num, den, delay = _as_num_den_delay(model)
    input = _default_channel(record, input, "input")
    u = _channel(record, input, "input").astype(float)
    T = 1.0 / record.fs
    u0 = 0.0
    dc = 0.0
    if initial == "steady":
        if den[-1] == 0:
            raise ParameterError(
                "initial='steady' needs a model without an integrator; use 'zero'")
        u0 = float(u[0])
        dc = float(num[-1] / den[-1])
    du = u - u0
    n = u.size
    if method == "foh":
        if delay > 0:
            t = np.arange(n) * T
            du = np.interp(t - delay, t, du, left=0.0)
        dn, dd, _ = sig.cont2discrete((num, den), T, method="foh")
        y = sig.lfilter(np.ravel(dn), np.ravel(dd), du)
    else:
        y = _zoh_with_delay(num, den, du, T, delay)
    return y + dc * u0


def _zoh_with_delay(num, den, u, T, delay):
    """Exact ZOH response with a delay ``d T + f T`` (modified z-transform)."""
    import scipy.linalg as la
    import scipy.signal as sig

    A, B, C, D = sig.tf2ss(num, den)
    d, f = divmod(delay / T, 1.0)
    d = int(round(d))
    if abs(f - 1.0) < 1e-12 or f < 1e-12:
        d, f = (d + 1, 0.0) if f > 0.5 else (d, 0.0)
    nx = A.shape[0]

    def held(h):
        """Phi(h) and integral_0^h e^{A eta} d eta B."""
        M = np.zeros((nx + 1, nx + 1))
        M[:nx, :nx], M[:nx, nx:] = A * h, B * h
        E = la.expm(M)
        return E[:nx, :nx], E[:nx, nx:]

    Phi, _ = held(T)
    Phi_b, Gam_b = held(T - f * T)          # u[k-d] acts on the last T - fT
    _, Gam_a0 = held(f * T)
    Gam_a = Phi_b @ Gam_a0                  # u[k-d-1] acts on the first fT
    shift = lambda x, k: np.r_[np.zeros(k), x[:x.size - k]] if k else x  # noqa: E731
    ua, ub = shift(u, d + 1), shift(u, d)
    y = np.zeros(u.size)
    for Gam, uu in ((Gam_a, ua), (Gam_b, ub)):
        if not np.any(Gam):
            continue
        bn, an = sig.ss2tf(Phi, Gam, C, np.zeros((1, 1)))
        # x[k+1] = Phi x[k] + Gam u[k]  ->  y[k] = C x[k]
        y += sig.lfilter(np.ravel(bn), an, uu)
    y += float(np.ravel(D)[0]) * (ua if f > 0 else ub)
    return y


@dataclass(eq=False)
class TimeFit(Result):
    """Measured vs simulated output of one run.

    Attributes
    ----------
    fit_percent : float
        ``100 (1 - ||y - y_sim|| / ||y - mean(y)||)``.
    time, measured, simulated, residual : ndarray
    input, output, output_unit, run : str
    params : dict
    """

    fit_percent: float
    time: np.ndarray
    measured: np.ndarray
    simulated: np.ndarray
    residual: np.ndarray
    input: str
    output: str
    output_unit: str = ""
    run: str = ""
    params: dict = field(default_factory=dict)

    @property
    def residual_rms(self) -> float:
        return float(np.sqrt(np.mean(self.residual**2)))

    def summary(self) -> dict:
        """JSON-ready summary: ``fit_percent``, ``residual_rms``, ``run``, ``input``, ``output``."""
        return {"fit_percent": self.fit_percent, "residual_rms": self.residual_rms,
                "run": self.run, "input": self.input, "output": self.output}

    def to_pandas(self):
        import pandas as pd

        df = pd.DataFrame({"measured": self.measured, "simulated": self.simulated,
                           "residual": self.residual},
                          index=pd.Index(self.time, name="time_s"))
        df.attrs.update(self.summary())
        return df

    def plot(self, ax: Any = None, **kwargs: Any):
        """Measured vs simulated and residual; see :func:`sysid.plot.tfest.plot_time_fit`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.tfest import plot_time_fit

        return plot_time_fit(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        unit = f" {self.output_unit}" if self.output_unit else ""
        return summary_html(f"Time fit of {self.output}" + (f" on {self.run}" if self.run else ""),
                            {"fit (%)": self.fit_percent,
                             "residual rms": f"{self.residual_rms:.4g}{unit}",
                             "samples": int(self.time.size)})


def time_fit(
    model: Any,
    record: Record,
    input: str | None = None,
    output: str | None = None,
    *,
    method: str = "foh",
    initial: str = "steady",
) -> TimeFit:
    """Play the measured input through ``model`` and compare with the measured output.

    Returns
    -------
    TimeFit
        Fit percentage (MATLAB ``compare``) and residual.
    """
    check_option("initial", initial, ("steady", "zero", "estimate"))
    input = _default_channel(record, input, "input")
    output = _default_channel(record, output, "output")
    y = _channel(record, output, "output")
    denom = np.linalg.norm(y - y.mean())
    if denom == 0:
        src = record.provenance.source or record.id or "record"
        raise DataError(f"{src}: output channel {output!r} is constant; no fit can be computed")
    params = {"method": method, "initial": initial, "fs": record.fs}
    if initial == "estimate":
        ysim, start = _simulate_estimated_start(model, record, input, y, method)
        params.update(start)
    else:
        ysim = simulate(model, record, input, method=method, initial=initial)
    fit = fit_percent(ysim, y)
    return TimeFit(fit, record.time, y.copy(), ysim, y - ysim, input, output,
                   record.unit(output), record.id, params)


def _simulate_estimated_start(model, record: Record, input: str, y: np.ndarray, method: str):
    """The response with the initial state and an output offset estimated by least squares.

    What an output-error fit (MATLAB ``compare`` with estimated initial conditions) does:
    the forced response from a steady start plus the free response of each state and a
    constant, their amplitudes fitted to the measured output. A step that does not start
    from rest, or a sensor with an offset, no longer costs the model fit points.
    """
    import scipy.signal as sig

    num, den, _ = _as_num_den_delay(model)
    steady = den[-1] != 0
    forced = simulate(model, record, input, method=method,
                      initial="steady" if steady else "zero")
    n = den.size - 1
    cols = [np.ones(y.size)]
    if n:
        A, _, C, _ = sig.tf2ss(num, den)
        Ad = _expm(A / record.fs)
        imp = np.zeros(y.size + 1)
        imp[0] = 1.0
        free = np.empty((y.size, n))
        for j in range(n):                 # C Ad^k e_j: the impulse response of (Ad, e_j)
            b, a = sig.ss2tf(Ad, np.eye(n)[:, [j]], C, np.zeros((1, 1)))
            free[:, j] = sig.lfilter(np.ravel(b), a, imp)[1:]
        scale = np.max(np.abs(free), axis=0)
        cols += [free[:, j] / scale[j] for j in range(n) if scale[j] > 0]
    B = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(B, y - forced, rcond=None)
    ysim = forced + B @ coef
    return ysim, {"offset": float(coef[0]),
                  "initial_response": float(np.max(np.abs(B[:, 1:] @ coef[1:])))
                  if B.shape[1] > 1 else 0.0}


def _expm(M):
    import scipy.linalg as la

    return la.expm(M)


# ---------------------------------------------------------------------------
# step metrics
# ---------------------------------------------------------------------------
@dataclass
class StepMetrics(Result):
    """Step-response figures (``None`` where the response never gets there).

    Attributes
    ----------
    overshoot_percent : float
        Peak beyond the final value, in percent of the step in the output.
    rise_time_s : float
        10 % to 90 % of the output step.
    settling_time_s : float
        From the input step until the output stays within 2 % of its final value.
    step_time_s, initial, final : float
        When the input stepped, output level before and after.
    source : str
        ``"model"`` or the run id.
    """

    overshoot_percent: float
    rise_time_s: float | None
    settling_time_s: float | None
    step_time_s: float
    initial: float
    final: float
    source: str = ""
    params: dict = field(default_factory=dict)

    @property
    def settled_at_s(self) -> float | None:
        """Time the output settles (``step_time_s + settling_time_s``; None if it never does)."""
        return None if self.settling_time_s is None else self.step_time_s + self.settling_time_s

    def summary(self) -> dict:
        """JSON-ready summary (``measured``/``model`` of ``step`` in ``sysid tfest --json``)."""
        return {"overshoot_percent": self.overshoot_percent, "rise_time_s": self.rise_time_s,
                "settling_time_s": self.settling_time_s, "step_time_s": self.step_time_s,
                "initial": self.initial, "final": self.final, "source": self.source}

    def to_pandas(self):
        """One-row table of :meth:`summary`, indexed by ``source``."""
        import pandas as pd

        return pd.DataFrame([self.summary()]).set_index("source")

    def plot(self, ax: Any = None, **kwargs: Any):
        """Initial and final level, the step and the settling time; see
        :func:`sysid.plot.tfest.plot_step_metrics`. Returns a :class:`sysid.plot.Plot`."""
        from ..plot.tfest import plot_step_metrics

        return plot_step_metrics(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html(f"Step metrics ({self.source or 'step'})", {
            "overshoot (%)": self.overshoot_percent, "rise time (s)": self.rise_time_s,
            "settling time (s)": self.settling_time_s, "step at (s)": self.step_time_s,
            "initial": self.initial, "final": self.final})


def _crossing(t, y, level):
    """First time y reaches ``level`` (y rising), linearly interpolated."""
    idx = np.flatnonzero(y >= level)
    if idx.size == 0:
        return None
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    y0, y1 = y[k - 1], y[k]
    return float(t[k - 1] + (level - y0) / (y1 - y0) * (t[k] - t[k - 1]))


def _metrics(t, y, t_step, y0, yf, source, params, y_rise=None) -> StepMetrics:
    """Figures of a step response; ``y_rise`` (less smoothed) for the rise time."""
    amp = yf - y0
    if amp == 0 or not np.isfinite(amp):
        raise DataError(f"{source}: the output does not move after the step (no response)")
    z = (y - y0) / amp                       # normalised: 0 before, 1 at the end
    after = t >= t_step
    ta, za = t[after], z[after]
    zr = za if y_rise is None else ((y_rise - y0) / amp)[after]
    overshoot = float(max(0.0, (np.max(za) - 1.0) * 100.0))
    r10 = _crossing(ta, zr, _RISE_LIMITS[0])
    r90 = _crossing(ta, zr, _RISE_LIMITS[1])
    rise = (r90 - r10) if (r10 is not None and r90 is not None) else None
    outside = np.flatnonzero(np.abs(za - 1.0) > _SETTLING_BAND)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == za.size - 1:
        settling = None
    else:
        k = int(outside[-1])
        # interpolate the last exit from the band
        e0, e1 = abs(za[k] - 1) - _SETTLING_BAND, abs(za[k + 1] - 1) - _SETTLING_BAND
        frac = e0 / (e0 - e1) if e0 != e1 else 0.0
        settling = float(ta[k] + frac * (ta[k + 1] - ta[k]) - t_step)
    return StepMetrics(overshoot, rise, settling, float(t_step), float(y0), float(yf),
                       source, params)


def _smooth(y, n):
    if n <= 1:
        return y
    k = np.ones(n) / n
    pad = np.r_[np.full(n, y[0]), y, np.full(n, y[-1])]
    return np.convolve(pad, k, mode="same")[n:-n]


def _detect_step(t, u, where):
    """First step of the input: its time, sample index, and the end of the
    window in which the input stays at the new level (the next step or the
    end of the run)."""
    n = u.size
    head = u[: max(n // 20, 2)]
    u0 = float(np.median(head))
    spread = max(float(np.std(head)), 1e-12 * max(abs(u0), 1.0))
    # A step inside the first 5% would be taken into that baseline: the
    # head then holds a jump (within 3 samples) of most of its range, far
    # above the noise of the sample differences (a sweep or noise does not).
    d = np.diff(u)
    noise = 1.4826 * float(np.median(np.abs(d - np.median(d)))) / np.sqrt(2.0) if d.size else 0.0
    if head.size > 4 and np.ptp(head) > max(10.0 * noise, 1e-12 * max(abs(u0), 1.0)):
        jump = np.abs(head[3:] - head[:-3])
        j = int(np.argmax(jump))
        if jump[j] >= 0.5 * float(np.ptp(head)):
            before = u[: j + 1]
            u0 = float(np.median(before))
            spread = max(noise, float(np.std(before)) if before.size > 2 else 0.0,
                         1e-12 * max(abs(u0), 1.0))
    dev = np.abs(u - u0)
    big = float(np.max(dev))
    if big < 10 * spread or big == 0:
        raise DataError(
            f"{where}: no step found in the input: it stays within {big:.3g} of its "
            f"initial level {u0:.4g} (expected a step well above the noise {spread:.3g})"
        )
    k = int(np.flatnonzero(dev >= 0.5 * big)[0])
    settle = u[k: k + max(5, n // 200)]
    u1 = float(np.median(settle))
    if abs(u1 - u0) < 10 * spread:
        raise DataError(f"{where}: no step found in the input: it does not hold a new level")
    moved = np.flatnonzero(np.abs(u[k:] - u1) > 0.5 * abs(u1 - u0))
    end = n if moved.size == 0 else k + int(moved[0])
    if end - k < 10:
        raise DataError(f"{where}: the input step at {t[k]:.4g} s holds for only {end - k} "
                        f"samples; too short to read a response")
    return float(t[k]), k, end


def step_metrics(
    source: Any,
    input: str | None = None,
    output: str | None = None,
    *,
    model: Any = None,
    smooth_s: float | None = None,
    duration: float | None = None,
) -> StepMetrics:
    """Overshoot, 10-90 % rise time and 2 % settling time.

    Parameters
    ----------
    source : model or Record
        A model (TFEstimate, TFModel, TransferFunction, (num, den[, delay])):
        its unit step response. A Record of a step run: the measured output
        (or, with ``model``, the model's response to the measured input)
        after the first step of the input, up to the input's next change.
    input, output : str, optional
        Channels of the step run (default: by role).
    model : optional
        With a Record: simulate this model on the measured input and give
        its figures, so measured and model see the very same step.
    smooth_s : float, optional
        Centred moving average (seconds) applied to the output before the
        overshoot and settling time are read, so noise is not read as
        overshoot (the rise time uses a 2 ms window). Default: half
        the 10-90 % rise time of the lightly smoothed (2 ms) output, which
        leaves the broad overshoot peak of a servo intact while averaging
        the noise. The same window is applied to the model's simulated
        response for a like-for-like comparison. Noise still biases the
        overshoot upwards by about 2-3 noise sigma over the window.
    duration : float, optional
        Length of the computed model step response (default: 10 settling
        time constants of the slowest pole).

    Returns
    -------
    StepMetrics

    Examples
    --------
    >>> m = step_metrics(([1394.0], [1.0, 62.2, 1461.0]))
    >>> round(m.overshoot_percent, 2)   # zeta = 0.814: 100 exp(-zeta pi / sqrt(1 - zeta^2))
    1.23
    """
    if not isinstance(source, Record):
        return _model_step(source, duration)
    rec = source
    input = _default_channel(rec, input, "input")
    output = _default_channel(rec, output, "output")
    where = f"{rec.provenance.source or rec.id or 'record'} ({input} -> {output})"
    t = rec.time
    u = _channel(rec, input, "input")
    t_step, k, end = _detect_step(t, u, where)
    if model is not None:
        y = simulate(model, rec, input)
        label = "model"
    else:
        y = _channel(rec, output, "output")
        label = rec.id or "measured"
    # only the first step, up to the next change of the input
    t, y = t[:end], np.asarray(y, float)[:end]
    n_light = max(1, int(round(_LIGHT_SMOOTH_S * rec.fs)))
    if smooth_s is None:
        meas = _channel(rec, output, "output")[:end] if model is not None else y
        first = _levels_and_metrics(t, meas, t_step, k, n_light, n_light, label)
        smooth_s = 0.5 * first.rise_time_s if first.rise_time_s else 0.0
    n_s = max(1, int(round(smooth_s * rec.fs)))
    m = _levels_and_metrics(t, y, t_step, k, n_s, n_light, label)
    m.params = {"smooth_s": smooth_s, "rise_smooth_s": n_light / rec.fs,
                "input": input, "output": output, "window_s": [float(t[0]), float(t[-1])]}
    return m


def _levels_and_metrics(t, y, t_step, k, n_s, n_light, label):
    """Overshoot and settling from the smoothed output, rise from the lightly
    smoothed one (a wide window would bend the 10 % and 90 % crossings)."""
    ys = _smooth(y, n_s)
    y0 = float(np.mean(ys[: max(k - n_s, 1)]))
    yf = float(np.mean(ys[-max(ys.size // 10, 1):]))
    return _metrics(t, ys, t_step, y0, yf, label, {}, y_rise=_smooth(y, min(n_light, n_s)))


def _model_step(model, duration):
    import scipy.signal as sig

    num, den, delay = _as_num_den_delay(model)
    p = np.roots(den)
    if np.any(p.real >= 0):
        raise EstimationError(
            "step metrics need a stable model (all poles in the left half plane)")
    slow = float(np.min(-p.real))
    fast = float(np.max(np.abs(p)))
    dur = duration or (10.0 / slow)
    dt = min(dur / 20000, 0.02 / fast)
    t = np.arange(int(dur / dt) + 1) * dt
    _, y = sig.step((num, den), T=t)
    y0, yf = 0.0, float(num[-1] / den[-1])
    return _metrics(t + delay, y, 0.0, y0, yf, "model", {"delay_s": delay, "dt": dt})


# ---------------------------------------------------------------------------
# one model on one run
# ---------------------------------------------------------------------------
@dataclass(eq=False)
class Validation(Result):
    """Time-domain check of one model on one run (``sysid tfest --validate``)."""

    time_fit: TimeFit
    measured_step: StepMetrics | None
    model_step: StepMetrics | None
    step_note: str = ""
    notes: list = field(default_factory=list)

    def summary(self) -> dict:
        """JSON-ready summary (``validation`` in ``sysid tfest --validate --json``)."""
        return {
            "run": self.time_fit.run,
            "time_fit_percent": self.time_fit.fit_percent,
            "residual_rms": self.time_fit.residual_rms,
            "initial": self.time_fit.params.get("initial"),
            "offset": self.time_fit.params.get("offset"),
            "notes": list(self.notes),
            "step": None if self.measured_step is None else {
                "measured": self.measured_step.summary(), "model": self.model_step.summary()},
            "step_note": self.step_note,
        }

    def to_pandas(self):
        """The time fit's table: measured, simulated and residual against time."""
        return self.time_fit.to_pandas()

    def plot(self, ax: Any = None, **kwargs: Any):
        """The time fit; see :func:`sysid.plot.tfest.plot_time_fit`. Returns a :class:`sysid.plot.Plot`."""
        return self.time_fit.plot(ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {"time fit (%)": self.time_fit.fit_percent,
                                "residual rms": self.time_fit.residual_rms}
        for label, m in (("measured", self.measured_step), ("model", self.model_step)):
            if m is not None:
                rows[f"{label} step"] = (f"overshoot {m.overshoot_percent:.3g} %, rise "
                                         f"{m.rise_time_s if m.rise_time_s is not None else '-'} s")
        if self.step_note:
            rows["note"] = self.step_note
        return summary_html(f"Validation on {self.time_fit.run or 'a run'}", rows)


def validate_model(model: Any, record: Record, input: str | None = None,
                   output: str | None = None, *, method: str = "foh",
                   smooth_s: float | None = None, initial: str = "estimate") -> Validation:
    """Time fit of ``model`` on ``record`` and, if the run is a step, step metrics.

    The step figures of the model are taken from its response to the
    measured input, so both see the same (non-ideal) step. By default
    (``initial="estimate"``) the initial state and an output offset are
    estimated by least squares, as an output-error fit would: a run that
    does not start at rest or an output sensor with an offset is not held
    against the model.
    """
    tf = time_fit(model, record, input, output, method=method, initial=initial)
    try:
        meas = step_metrics(record, tf.input, tf.output, smooth_s=smooth_s)
        mod = step_metrics(record, tf.input, tf.output, model=model, smooth_s=smooth_s)
        note = ""
    except DataError as exc:
        meas = mod = None
        note = f"no step metrics: {exc}"
    val = Validation(tf, meas, mod, note)
    if initial == "estimate":
        unit = f" {tf.output_unit}" if tf.output_unit else ""
        val.notes.append(
            f"validation on {tf.run or 'the run'}: initial state and output offset estimated "
            f"by least squares, as an output-error fit would (offset "
            f"{tf.params['offset']:.4g}{unit}, initial free response up to "
            f"{tf.params['initial_response']:.3g}{unit})")
    return val


# ---------------------------------------------------------------------------
# model comparison
# ---------------------------------------------------------------------------
@dataclass(eq=False)
class ModelComparison(Result):
    """Several candidate structures fitted to one sweep, and the preferred one.

    Attributes
    ----------
    candidates : list of dict
        Per candidate: ``name``, ``poles``, ``zeros``, ``estimate``
        (TFEstimate or None), ``sweep`` (TimeFit), ``validation``
        (Validation or None), ``error`` (str or None).
    preferred : str
        Name of the preferred candidate.
    reason : str
        The rule applied and the numbers behind it.
    measured_step : StepMetrics or None
    params : dict
    """

    candidates: list
    preferred: str
    reason: str
    measured_step: StepMetrics | None
    params: dict = field(default_factory=dict)

    def to_pandas(self):
        """One row per candidate (and one for the measured step, if any)."""
        import pandas as pd

        rows = []
        for c in self.candidates:
            est, val = c["estimate"], c["validation"]
            row = {"name": c["name"], "poles": c["poles"], "zeros": c["zeros"],
                   "num": None, "den": None, "num_std": None, "den_std": None,
                   "frf_fit_percent": math.nan, "sweep_time_fit_percent": math.nan,
                   "validation_time_fit_percent": math.nan, "overshoot_percent": math.nan,
                   "rise_time_s": math.nan, "settling_time_s": math.nan,
                   "aicc": math.nan, "converged": False, "diverged": False,
                   "preferred": c["name"] == self.preferred, "error": c["error"]}
            if est is not None:
                row.update(num=list(est.num), den=list(est.den), num_std=list(est.num_std),
                           den_std=list(est.den_std), frf_fit_percent=est.fit_percent,
                           sweep_time_fit_percent=c["sweep"].fit_percent,
                           aicc=est.aicc, converged=est.converged, diverged=est.diverged)
            if val is not None:
                row["validation_time_fit_percent"] = val.time_fit.fit_percent
                if val.model_step is not None:
                    row.update(overshoot_percent=val.model_step.overshoot_percent,
                               rise_time_s=_nan(val.model_step.rise_time_s),
                               settling_time_s=_nan(val.model_step.settling_time_s))
            rows.append(row)
        if self.measured_step is not None:
            m = self.measured_step
            rows.append({"name": "measured (validation run)", "overshoot_percent":
                         m.overshoot_percent, "rise_time_s": _nan(m.rise_time_s),
                         "settling_time_s": _nan(m.settling_time_s), "preferred": False})
        df = pd.DataFrame(rows)
        df.attrs.update({"preferred": self.preferred, "reason": self.reason})
        return df

    def summary(self) -> dict:
        """JSON-ready summary (``comparison`` in ``sysid tfest --compare --json``):
        ``models``, ``preferred``, ``reason``, ``measured_step``, ``table``."""
        models = []
        for c in self.candidates:
            est = c["estimate"]
            d = {"name": c["name"], "poles": c["poles"], "zeros": c["zeros"],
                 "error": c["error"], "preferred": c["name"] == self.preferred}
            if est is not None:
                d.update(est.summary())
                d["sweep_time_fit_percent"] = c["sweep"].fit_percent
            if c["validation"] is not None:
                d["validation"] = c["validation"].summary()
            models.append(d)
        table = [{k: (None if isinstance(v, float) and not math.isfinite(v) else
                      [float(x) for x in v] if isinstance(v, list) else
                      v.item() if isinstance(v, np.generic) else v)
                  for k, v in row.items() if k not in ("num_std", "den_std")}
                 for row in self.to_pandas().to_dict(orient="records")]
        for row in table:
            for k in ("poles", "zeros"):
                if row.get(k) is not None:
                    row[k] = int(row[k])
        return {"models": models, "preferred": self.preferred, "reason": self.reason,
                "preferred_by": self.params.get("preferred_by"),
                "measured_step": None if self.measured_step is None
                else self.measured_step.summary(), "table": table,
                "notes": self.notes, "warnings": self.warnings}

    @property
    def notes(self) -> list[str]:
        """Why the preferred candidate was preferred (one sentence)."""
        by = self.params.get("preferred_by")
        if by is None:
            return []
        e = self.estimate()
        how = ("its time-domain fit on the validation run" if by == "validation time fit"
               else "the lowest AICc of the weighted complex FRF residual (no validation run)")
        return [f"candidate structure {self.preferred} ({e.n_poles} poles, {e.n_zeros} zeros) "
                f"preferred by {how}; see 'reason' for every candidate's numbers"]

    @property
    def warnings(self) -> list[str]:
        """Candidates whose fit diverged or failed (the preferred one's own warnings are
        the estimate's)."""
        out = []
        for c in self.candidates:
            e = c["estimate"]
            if e is None:
                out.append(f"candidate {c['name']} could not be fitted: {c['error']}")
            elif c["name"] != self.preferred:
                out += [w for w in e.warnings if "diverged" in w or "did not converge" in w]
        return out

    def estimate(self, name: str | None = None):
        """The TFEstimate of candidate ``name`` (default: the preferred one)."""
        name = name or self.preferred
        for c in self.candidates:
            if c["name"] == name:
                return c["estimate"]
        raise ParameterError(f"no candidate {name!r}; available: "
                             f"{', '.join(c['name'] for c in self.candidates)}")

    def plot(self, ax: Any = None, **kwargs: Any):
        """Bode overlay of the candidates; see :func:`sysid.plot.tfest.plot_comparison`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.tfest import plot_comparison

        return plot_comparison(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {}
        for c in self.candidates:
            est, val = c["estimate"], c["validation"]
            if est is None:
                rows[c["name"]] = f"failed: {c['error']}"
                continue
            text = f"fit {est.fit_percent:.2f} %"
            if val is not None:
                text += f", validation {val.time_fit.fit_percent:.2f} %"
            rows[c["name"] + (" (preferred)" if c["name"] == self.preferred else "")] = text
        rows["reason"] = self.reason
        return summary_html("Model comparison", rows)


def _nan(x):
    return math.nan if x is None else x


def compare_models(
    record: Record,
    candidates: Sequence[Mapping[str, Any]],
    *,
    input: str | None = None,
    output: str | None = None,
    validation: Record | None = None,
    frf: FRF | None = None,
    fmin: float | None = None,
    fmax: float | None = None,
    threshold: float = DEFAULT_PREFER_THRESHOLD,
    frf_options: Mapping[str, Any] | None = None,
    require: str | None = None,
    **tfest_options: Any,
) -> ModelComparison:
    """Fit candidate structures to one sweep, validate them, pick one.

    Parameters
    ----------
    record : Record
        The sweep (used for the FRF and the sweep time fit).
    candidates : sequence of mapping
        ``{"name": ..., "poles": N, "zeros": M}`` (optionally ``delay``,
        ``fixed``), as in the manifest's ``models = [...]``.
    input, output : str, optional
    validation : Record, optional
        A run not used in the fit (e.g. a step test): time fit and step
        metrics, measured vs each model.
    frf : FRF, optional
        A precomputed FRF of ``record`` to fit; otherwise each candidate is
        fitted to ``record`` itself (see ``spectrum`` in
        :func:`~sysid.fit.tfest.tfest`).
    fmin, fmax : float, optional
        Fitting band in Hz.
    threshold : float
        Fit points a richer model must gain to be preferred.
    require : str, optional
        Name of a candidate that must be fitted: its error is raised
        instead of being recorded in the table (``sysid tfest --compare``
        uses it for the model given by ``--poles``/``--zeros``).
    **tfest_options
        Passed to :func:`~sysid.fit.tfest.tfest` (weight, stable, max_iter, ...).

    Returns
    -------
    ModelComparison

    Notes
    -----
    Rule: candidates are ranked by number of coefficients. With a validation
    run the simplest is preferred unless a richer one improves the time-domain
    fit on it by more than ``threshold`` points: a fit on data not used for
    estimation shows whether an extra zero describes the servo or only the
    sweep's noise. Without one, the lowest AICc of the weighted complex FRF
    residual decides (the simpler unless a richer one lowers it by more than
    ``DEFAULT_AICC_MARGIN``): a rule that suits structures too, where a
    second mode in a narrow band changes the sweep's time fit by less than a
    point. A diverged fit is never preferred.
    """
    from .tfest import tfest

    if not candidates:
        raise ParameterError("compare_models needs at least one candidate model")
    if require is not None and require not in [
            str(c.get("name") or f"{c.get('poles')}p{c.get('zeros')}z") for c in candidates]:
        raise ParameterError(f"require={require!r} is not the name of a candidate")
    input = _default_channel(record, input, "input")
    output = _default_channel(record, output, "output")
    data = record if frf is None else frf
    if frf is None and frf_options is not None:
        tfest_options = {**tfest_options, "frf_options": frf_options}
    names = []
    out = []
    for i, spec in enumerate(candidates):
        spec = dict(spec)
        unknown = set(spec) - {"name", "poles", "zeros", "delay", "fixed"}
        if unknown or "poles" not in spec or "zeros" not in spec:
            raise ParameterError(
                f"candidate {i}: expected keys name, poles, zeros (optional delay, fixed); "
                f"got {sorted(spec)}"
            )
        name = str(spec.get("name") or f"{spec['poles']}p{spec['zeros']}z")
        if name in names:
            raise ParameterError(f"candidate name {name!r} used twice")
        names.append(name)
        entry = {"name": name, "poles": int(spec["poles"]), "zeros": int(spec["zeros"]),
                 "estimate": None, "sweep": None, "validation": None, "error": None}
        opts = dict(tfest_options)
        for k in ("delay", "fixed"):
            if k in spec:
                opts[k] = spec[k]
        try:
            est = tfest(data, entry["poles"], entry["zeros"], input=input, output=output,
                        fmin=fmin, fmax=fmax, **opts)
        except ParameterError:
            raise
        except SysidError as exc:
            if name == require:
                raise
            entry["error"] = str(exc)
            out.append(entry)
            continue
        entry["estimate"] = est
        entry["sweep"] = time_fit(est, record, input, output)
        if validation is not None:
            entry["validation"] = validate_model(est, validation, input, output)
        out.append(entry)

    measured_step = None
    if validation is not None:
        for c in out:
            if c["validation"] is not None and c["validation"].measured_step is not None:
                measured_step = c["validation"].measured_step
                break
    preferred, reason, preferred_by = _prefer(out, validation is not None, threshold)
    params = {"input": input, "output": output, "fmin": fmin, "fmax": fmax,
              "threshold": threshold, "validation_run": validation.id if validation else None,
              "preferred_by": preferred_by, "aicc_margin": DEFAULT_AICC_MARGIN,
              "tfest_options": {k: v for k, v in tfest_options.items()
                                if not isinstance(v, np.ndarray)}}
    return ModelComparison(out, preferred, reason, measured_step, params)


#: Without a validation run a richer candidate must lower the AICc by more than this.
DEFAULT_AICC_MARGIN = 2.0


def _prefer(cands, have_validation, threshold):
    """The preferred candidate, the reason (one paragraph) and the rule's key."""
    ok = [c for c in cands if c["estimate"] is not None]
    if not ok:
        errs = "; ".join(f"{c['name']}: {c['error']}" for c in cands)
        raise EstimationError(f"no candidate model could be fitted ({errs})")
    sound = [c for c in ok if not c["estimate"].diverged] or ok
    where = "validation run" if have_validation else "sweep"

    def size(c):
        e = c["estimate"]
        return (e.n_poles + e.n_zeros + 1 + (e.params.get("delay") == "auto"), e.n_poles)

    ranked = sorted(sound, key=size)
    if have_validation:
        def score(c):
            return c["validation"].time_fit.fit_percent

        best = ranked[0]
        for c in ranked[1:]:
            if score(c) > score(best) + threshold:
                best = c
        by = "validation time fit"
        rule = (f"rule: prefer the simpler model unless a richer one improves the time-domain "
                f"fit on the {where} by more than {threshold:g} percentage points")
    else:
        aic = {c["name"]: c["estimate"].aicc for c in ranked}
        finite = [v for v in aic.values() if math.isfinite(v)]
        low = min(finite) if finite else math.nan
        best = next((c for c in ranked if math.isfinite(aic[c["name"]])
                     and aic[c["name"]] <= low + DEFAULT_AICC_MARGIN), ranked[0])
        by = "FRF AICc"
        rule = (f"rule: the lowest AICc of the weighted complex FRF residual (fit with a "
                f"penalty per coefficient); the simpler model unless a richer one lowers it by "
                f"more than {DEFAULT_AICC_MARGIN:g}")

    def describe(c):
        e = c["estimate"]
        txt = f"{c['name']}: "
        if have_validation:
            txt += f"validation fit {c['validation'].time_fit.fit_percent:.2f}%, "
        txt += f"FRF fit {e.fit_percent:.2f}%, AICc {e.aicc:.6g}"
        cm = [m for m in e.modes if not m["real"]]
        if cm:
            txt += ", modes " + ", ".join(f"{m['freq_hz']:.4g} Hz" for m in cm)
        if e.diverged:
            txt += " (diverged: never preferred)"
        return txt

    others = [c for c in ok if c is not best]
    parts = [describe(best)] + [describe(c) for c in others]
    shape = ""
    if have_validation and best["validation"].measured_step is not None:
        m = best["validation"].measured_step
        b = best["validation"].model_step
        shape = (f"; step overshoot measured {m.overshoot_percent:.2f}%, "
                 f"{best['name']} {b.overshoot_percent:.2f}%")
        for c in others:
            ms = c["validation"].model_step
            if ms is not None:
                shape += f", {c['name']} {ms.overshoot_percent:.2f}%"
    for c in ok:
        e = c["estimate"]
        weak = [f"num[{k}]" for k, (v, sd) in enumerate(zip(e.num, e.num_std))
                if sd > 0 and abs(v) < 2 * sd]
        weak += [f"den[{k}]" for k, (v, sd) in enumerate(zip(e.den, e.den_std))
                 if sd > 0 and abs(v) < 2 * sd]
        if weak:
            shape += f"; {c['name']}: {', '.join(weak)} not significant (|value| < 2 sigma)"
    unconv = [c["name"] for c in ok if not c["estimate"].converged]
    warn = f"; did not converge: {', '.join(unconv)}" if unconv else ""
    reason = f"{best['name']} preferred ({rule}). " + "; ".join(parts) + shape + warn
    return best["name"], reason, by
