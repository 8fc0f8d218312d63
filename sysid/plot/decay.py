"""Figures of free-decay damping results (no computation: numbers come from the result)."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import Plot, fixed_margins, label
from ..core import format_uncertain

__all__ = ["plot_decay", "plot_damping_comparison"]


def plot_decay(result: Any, ax=None, *, show_unfiltered: bool = True) -> Plot:
    """Decay segment with the peaks used, and ln|peak| against time.

    Parameters
    ----------
    result : sysid.estimate.decay.DecayResult
    ax : pair of matplotlib Axes, optional
        Where to draw (time history, log amplitude); a new figure otherwise.
    show_unfiltered : bool
        Also draw the unfiltered signal and its peaks.

    Returns
    -------
    Plot
        ``axes``: time history, ln|peak|; ``artists``: ``signal``, ``peaks``,
        ``ln_peaks``, and where drawn ``unfiltered``, ``regression``, ``ln_unfiltered``.
    """
    import matplotlib.pyplot as plt

    axes = ax
    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(8, 6))
        fixed_margins(fig, hspace=0.35)
    else:
        fig = axes[0].figure
    ax_t, ax_l = axes
    unit = f" [{result.unit}]" if result.unit else ""
    lines: dict = {}
    if show_unfiltered and result.band is not None:
        (lines["unfiltered"],) = ax_t.plot(result.segment_time, result.segment_signal,
                                           lw=0.6, color="0.6", label="unfiltered")
    (lines["signal"],) = ax_t.plot(result.segment_time, result.segment_filtered, lw=0.9,
                                   label="filtered" if result.band is not None else "signal")
    (lines["peaks"],) = ax_t.plot(result.peak_times, result.peak_amplitudes, "o", ms=3,
                                  label=f"peaks used ({result.n_peaks})")
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel(label(f"{result.channel}{unit}"))
    ax_t.set_title(label(
        f"{result.channel}: zeta = {format_uncertain(result.zeta, result.zeta_std)}, "
        f"f = {result.freq_hz:.4g} Hz"
    ))
    ax_t.legend(loc="upper right", fontsize="small")
    (lines["ln_peaks"],) = ax_l.plot(result.peak_times, result.peak_ln_amplitudes,
                                     "o", ms=3, label="ln|peak|")
    if result.peak_ln_fit.size:
        (lines["regression"],) = ax_l.plot(result.peak_times, result.peak_ln_fit, "-", lw=1,
                                           label=f"regression (delta = {result.delta:.4g})")
    if show_unfiltered and result.band is not None and result.unfiltered_peak_times.size:
        (lines["ln_unfiltered"],) = ax_l.plot(
            result.unfiltered_peak_times, result.unfiltered_peak_ln_amplitudes,
            "x", ms=3, color="0.5", label=f"unfiltered (zeta = {result.zeta_unfiltered:.4g})")
    ax_l.set_xlabel("time [s]")
    ax_l.set_ylabel(label(f"ln|peak / 1 {result.unit}|" if result.unit else "ln|peak|"))
    ax_l.legend(loc="upper right", fontsize="small")
    return Plot(fig, (ax_t, ax_l), lines)


def plot_damping_comparison(comparison: Any, ax=None) -> Plot:
    """Damping ratio per method with 1-sigma error bars.

    Parameters
    ----------
    comparison : sysid.estimate.decay.DampingComparison
    ax : matplotlib Axes, optional

    Returns
    -------
    Plot
        ``artists["errorbars"]``: the ErrorbarContainer.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        fixed_margins(fig, left=1.9, top=0.3)    # method names as tick labels
    else:
        fig = ax.figure
    rows = comparison.rows
    y = np.arange(len(rows))
    z = [r["zeta"] for r in rows]
    e = [r["zeta_std"] if r["zeta_std"] is not None and np.isfinite(r["zeta_std"]) else 0.0
         for r in rows]  # no bar where unknown
    cont = ax.errorbar(z, y, xerr=e, fmt="o", capsize=3)
    ax.set_yticks(y, [label(r["method"]) for r in rows])
    ax.set_xlabel("damping ratio zeta [-]")
    ax.invert_yaxis()
    return Plot(fig, (ax,), {"errorbars": cont})
