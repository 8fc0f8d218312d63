"""Figures of free-decay damping results (no computation: numbers come from the result)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["plot_decay", "plot_damping_comparison"]


def plot_decay(result: Any, *, axes=None, show_unfiltered: bool = True):
    """Decay segment with the peaks used, and ln|peak| against time.

    Parameters
    ----------
    result : sysid.estimate.decay.DecayResult
    axes : pair of matplotlib Axes, optional
        Where to draw (time history, log amplitude); a new figure otherwise.
    show_unfiltered : bool
        Also draw the unfiltered signal and its peaks.

    Returns
    -------
    fig, axes, lines : Figure, ndarray of Axes, dict of Line2D
    """
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), constrained_layout=True)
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
    ax_t.set_ylabel(f"{result.channel}{unit}")
    ax_t.set_title(
        f"{result.channel}: zeta = {result.zeta:.4g} ± {result.zeta_std:.2g}, "
        f"f = {result.freq_hz:.4g} Hz"
    )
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
    ax_l.set_ylabel("ln|peak|")
    ax_l.legend(loc="upper right", fontsize="small")
    return fig, np.asarray(axes), lines


def plot_damping_comparison(comparison: Any, *, ax=None):
    """Damping ratio per method with 1-sigma error bars.

    Parameters
    ----------
    comparison : sysid.estimate.decay.DampingComparison
    ax : matplotlib Axes, optional

    Returns
    -------
    fig, ax, container : Figure, Axes, ErrorbarContainer
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    else:
        fig = ax.figure
    rows = comparison.rows
    y = np.arange(len(rows))
    z = np.array([r["zeta"] for r in rows], dtype=float)
    e = np.array([r["zeta_std"] if r["zeta_std"] is not None else np.nan for r in rows],
                 dtype=float)
    cont = ax.errorbar(z, y, xerr=np.where(np.isfinite(e), e, 0.0), fmt="o", capsize=3)
    ax.set_yticks(y, [r["method"] for r in rows])
    ax.set_xlabel("damping ratio zeta")
    ax.invert_yaxis()
    return fig, ax, cont
