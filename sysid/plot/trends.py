"""Figures across runs and modes: trends, configuration comparisons, test-vs-model.

No computation here: every plotted number is an attribute of the result.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import Plot, fixed_margins, label

__all__ = ["plot_trend", "plot_welch", "plot_correlation"]


def _ax(ax, figsize=(6, 4)):
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=figsize)
        fixed_margins(fig)
        return fig, ax
    return ax.figure, ax


def plot_trend(result: Any, ax=None, quadratic: Any = None) -> Plot:
    """Points with 1-sigma error bars, the fitted line and its confidence band; where the
    curvature test chose the quadratic, it too with its band, and its turnover marked.

    Parameters
    ----------
    result : sysid.estimate.trends.TrendResult
    ax : matplotlib Axes, optional
    quadratic : sysid.estimate.trends.CurvatureTest, optional
        Drawn when its ``model`` is ``"quadratic"``.

    Returns
    -------
    Plot
        ``artists``: ``points`` (ErrorbarContainer), ``line``, ``band``; with the
        quadratic also ``quadratic``, ``quadratic_band`` and, where its extremum lies on
        the drawn curve, ``turnover`` (ErrorbarContainer: the extremum with its ±1σ in x
        and y).
    """
    fig, ax = _ax(ax)
    yerr = np.where(np.isfinite(result.sigma), result.sigma, 0.0)
    art = {
        "points": ax.errorbar(result.x, result.y, yerr=yerr, fmt="o", capsize=3, label="runs"),
        "line": ax.plot(result.line_x, result.line_y,
                        label=f"slope {result.slope:.3g} (p = {result.p_value:.2g})")[0],
        "band": ax.fill_between(result.line_x, result.band_lower, result.band_upper, alpha=0.2,
                                label=f"{100 * result.confidence:g}% confidence"),
    }
    if quadratic is not None and quadratic.model == "quadratic":
        art["quadratic"] = ax.plot(quadratic.line_x, quadratic.line_y, "--", color="C3",
                                   label=f"quadratic (AICc), curvature "
                                         f"{quadratic.curvature:.3g}")[0]
        art["quadratic_band"] = ax.fill_between(quadratic.line_x, quadratic.band_lower,
                                                quadratic.band_upper, color="C3", alpha=0.12)
        turn = quadratic.turnover
        # a vertex far off the drawn curve (beyond half the data's range) is not marked
        if turn is not None and quadratic.line_x[0] <= turn["x"] <= quadratic.line_x[-1]:
            art["turnover"] = ax.errorbar(
                [turn["x"]], [turn["y"]], xerr=[turn["x_std"]], yerr=[turn["y_std"]],
                fmt="*", ms=12, color="C3", capsize=3,
                label=label(f"{turn['kind']} at {result.x_name} = {turn['x']:.3g}"))
    ax.set_xlabel(label(result.x_name))
    ax.set_ylabel(label(result.y_name))
    ax.legend(fontsize="small")
    return Plot(fig, (ax,), art)


def plot_welch(result: Any, ax=None) -> Plot:
    """Both groups' values, their means and the standard error of each mean.

    Parameters
    ----------
    result : sysid.estimate.trends.WelchResult
    ax : matplotlib Axes, optional

    Returns
    -------
    Plot
        ``artists``: ``values_0``, ``values_1`` (Line2D), ``mean_0``, ``mean_1``
        (ErrorbarContainer).
    """
    fig, ax = _ax(ax, (5, 4))
    art = {}
    for k, (lab, vals, mean, sem) in enumerate(zip(
            result.labels, (result.a, result.b), (result.mean_a, result.mean_b),
            (result.sem_a, result.sem_b))):
        art[f"values_{k}"] = ax.plot(np.full(vals.size, k), vals, "o", alpha=0.5, ms=4)[0]
        art[f"mean_{k}"] = ax.errorbar([k + 0.15], [mean], yerr=[sem],
                                       fmt="s", capsize=4, color="k")
    ax.set_xticks([0, 1], [label(t) for t in result.labels])
    ax.set_ylabel(label(result.quantity))
    ax.set_title(f"Welch t-test: p = {result.p_value:.3g} "
                 f"({'significant' if result.significant else 'not significant'} at "
                 f"{100 * result.alpha:g}%)", fontsize="medium")
    return Plot(fig, (ax,), art)


def plot_correlation(result: Any, ax=None) -> Plot:
    """Measured against reference frequency per matched mode, with the 1:1 line.

    Parameters
    ----------
    result : sysid.estimate.correlate.CorrelationResult
    ax : matplotlib Axes, optional

    Returns
    -------
    Plot
        ``artists``: ``diagonal``, ``modes`` (Line2D).
    """
    fig, ax = _ax(ax, (5, 5))
    rows = [r for r in result.rows if r["freq_measured_hz"] is not None]
    fr = np.array([r["freq_reference_hz"] for r in rows], dtype=float)
    fm = np.array([r["freq_measured_hz"] for r in rows], dtype=float)
    lim = [0.0, 1.1 * max(fr.max(initial=0.0), fm.max(initial=0.0), 1e-9)]
    art = {"diagonal": ax.plot(lim, lim, "--", color="0.6", lw=1)[0],
           "modes": ax.plot(fr, fm, "o")[0]}
    for r, x, y in zip(rows, fr, fm):
        ax.annotate(label(f"{r['mode']} ({r['diff_percent']:+.1f}%)"), (x, y), fontsize="small",
                    xytext=(4, -10), textcoords="offset points")
    ax.set_xlabel("reference frequency [Hz]")
    ax.set_ylabel("measured frequency [Hz]")
    ax.set_xlim(lim)
    ax.set_ylim(lim)
    return Plot(fig, (ax,), art)
