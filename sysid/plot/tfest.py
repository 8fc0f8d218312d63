"""Figures for transfer-function estimates and model comparisons (no computation).

Everything drawn is already in the result: the measured FRF and the model
response at the band lines (:class:`~sysid.fit.tfest.TFEstimate`), the
simulated and measured time histories (:class:`~sysid.fit.validate.TimeFit`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import Plot, fixed_margins, plain_log_ticks
from . import label as _label

__all__ = ["plot_tfest", "plot_time_fit", "plot_comparison", "plot_step_metrics"]


def plot_tfest(est, ax=None, *, label: str | None = None, show_coherence: bool = True) -> Plot:
    """Bode plot of the measured FRF against the identified model.

    Parameters
    ----------
    est : TFEstimate
    ax : sequence of 2 or 3 matplotlib Axes, optional
        Magnitude, phase (and coherence) axes; created when omitted.
    label : str, optional
        Legend label of the model line (default: its structure and fit).
    show_coherence : bool
        Add a coherence panel when the estimate carries coherence.

    Returns
    -------
    Plot
        ``artists``: ``measured_mag``, ``model_mag``, ``measured_phase``,
        ``model_phase`` and ``coherence`` (Line2D) so callers can restyle.
    """
    import matplotlib.pyplot as plt

    with_coh = show_coherence and est.coherence is not None
    axes = ax
    if axes is None:
        n = 3 if with_coh else 2
        fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7, 2.2 * n + 1),
                                 gridspec_kw={"height_ratios": [2, 2, 1][:n]})
    else:
        fig = axes[0].figure
    name = label or (f"model {est.n_poles}p/{est.n_zeros}z, fit {est.fit_percent:.1f}%")
    unit = f" [{est.unit}]" if est.unit else ""
    lines = {}
    corrected = bool(getattr(est, "params", {}).get("transient"))
    lines["measured_mag"], = axes[0].loglog(
        est.freq, np.abs(est.measured), ".", ms=3, color="0.5",
        label="measured (leakage-corrected)" if corrected else "measured")
    lines["model_mag"], = axes[0].loglog(est.freq, np.abs(est.model_response), "-", lw=1.5,
                                         label=_label(name))
    axes[0].set_ylabel(_label(f"|{est.output}/{est.input}|{unit}"))
    axes[0].legend(loc="best", fontsize="small")
    lines["measured_phase"], = axes[1].semilogx(est.freq, est.measured_phase_deg, ".", ms=3,
                                                color="0.5")
    lines["model_phase"], = axes[1].semilogx(est.freq, est.model_phase_deg, "-", lw=1.5)
    axes[1].set_ylabel("phase [deg]")
    if with_coh and len(axes) > 2:
        lines["coherence"], = axes[2].semilogx(est.freq, est.coherence, "-", color="0.3")
        axes[2].set_ylim(0, 1.05)
        axes[2].set_ylabel("coherence [-]")
    axes[-1].set_xlabel("frequency [Hz]")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    plain_log_ticks(axes[-1], "x")
    plain_log_ticks(axes[0], "y")
    return Plot(fig, tuple(axes), lines)


def plot_time_fit(fit, ax=None, *, label: str | None = None) -> Plot:
    """Measured vs simulated output and the residual of a time-domain fit.

    Parameters
    ----------
    fit : TimeFit
    ax : sequence of 2 Axes, optional
    label : str, optional
        Legend label of the simulated line.

    Returns
    -------
    Plot
        ``artists``: ``measured``, ``simulated``, ``residual`` (Line2D).
    """
    import matplotlib.pyplot as plt

    axes = ax
    if axes is None:
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5),
                                 gridspec_kw={"height_ratios": [3, 1]})
    else:
        fig = axes[0].figure
    unit = f" [{fit.output_unit}]" if fit.output_unit else ""
    lines: dict[str, Any] = {}
    lines["measured"], = axes[0].plot(fit.time, fit.measured, "-", color="0.5", lw=1,
                                      label="measured")
    lines["simulated"], = axes[0].plot(fit.time, fit.simulated, "-", lw=1,
                                       label=_label(label or f"model, fit {fit.fit_percent:.1f}%"))
    axes[0].set_ylabel(_label(f"{fit.output}{unit}"))
    axes[0].legend(loc="best", fontsize="small")
    lines["residual"], = axes[1].plot(fit.time, fit.residual, "-", lw=0.8, color="C3")
    axes[1].set_ylabel(_label(f"residual{unit}"))
    axes[1].set_xlabel("time [s]")
    for a in axes:
        a.grid(True, alpha=0.3)
    return Plot(fig, tuple(axes), lines)


def plot_comparison(comparison, ax=None) -> Plot:
    """Bode overlay of every fitted candidate of a ModelComparison, and,
    when there is a validation run, its measured vs simulated outputs.

    Returns
    -------
    Plot
        ``artists["lines"]`` maps candidate names to their magnitude lines.
    """
    import matplotlib.pyplot as plt

    fitted = [c for c in comparison.candidates if c["estimate"] is not None]
    val = [c for c in fitted if c["validation"] is not None]
    n = 3 if val else 2
    axes = ax
    if axes is None:
        fig, axes = plt.subplots(n, 1, figsize=(7, 2.4 * n + 0.6))
        fixed_margins(fig, top=0.3, hspace=0.45)
    else:
        fig = axes[0].figure
    lines: dict[str, Any] = {}
    first = fitted[0]["estimate"]
    axes[0].loglog(first.freq, np.abs(first.measured), ".", ms=3, color="0.5", label="measured")
    axes[1].semilogx(first.freq, first.measured_phase_deg, ".", ms=3, color="0.5")
    for c in fitted:
        est = c["estimate"]
        tag = " (preferred)" if c["name"] == comparison.preferred else ""
        lines[c["name"]], = axes[0].loglog(
            est.freq, np.abs(est.model_response), "-",
            label=_label(f"{c['name']}{tag}, fit {est.fit_percent:.1f}%"))
        axes[1].semilogx(est.freq, est.model_phase_deg, "-")
    axes[0].set_ylabel(_label(f"|{first.output}/{first.input}|"
                             + (f" [{first.unit}]" if first.unit else "")))
    axes[1].set_ylabel("phase [deg]")
    axes[1].set_xlabel("frequency [Hz]")
    axes[0].legend(loc="best", fontsize="small")
    if val:
        tf0 = val[0]["validation"].time_fit
        axes[2].plot(tf0.time, tf0.measured, "-", color="0.5", lw=1, label="measured")
        for c in val:
            tf = c["validation"].time_fit
            axes[2].plot(tf.time, tf.simulated, "-", lw=1,
                         label=_label(f"{c['name']}, fit {tf.fit_percent:.1f}%"))
        axes[2].set_xlabel("time [s]")
        axes[2].set_ylabel(_label(tf0.output + (f" [{tf0.output_unit}]" if tf0.output_unit
                                               else "")))
        axes[2].legend(loc="best", fontsize="small")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    for a in axes[:2]:
        plain_log_ticks(a, "x")
    plain_log_ticks(axes[0], "y")
    return Plot(fig, tuple(axes), {"lines": lines})


def plot_step_metrics(metrics, ax=None) -> Plot:
    """Step figures of a :class:`~sysid.fit.validate.StepMetrics`: the levels before and
    after, the step and the time the output settles.

    Returns
    -------
    Plot
        ``artists``: ``initial``, ``final``, ``step`` and (when it settles) ``settled``.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3))
        fixed_margins(fig)
    else:
        fig = ax.figure
    art = {"initial": ax.axhline(metrics.initial, color="0.5", ls="--", label="initial"),
           "final": ax.axhline(metrics.final, color="k", ls="--", label="final"),
           "step": ax.axvline(metrics.step_time_s, color="C0", label="step")}
    if metrics.settled_at_s is not None:
        art["settled"] = ax.axvline(metrics.settled_at_s, color="C2",
                                    label=f"settled ({metrics.settling_time_s:.3g} s)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("output")
    ax.set_title(_label(f"{metrics.source or 'step'}: overshoot {metrics.overshoot_percent:.3g} %"),
                 fontsize="medium")
    ax.legend(fontsize="small")
    return Plot(fig, (ax,), art)
