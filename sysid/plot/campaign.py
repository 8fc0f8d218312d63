"""Figures of the analyses that combine runs: configuration comparison, linearity."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import label as _label
from . import log_ticks

__all__ = ["plot_compare", "plot_linearity"]


def plot_compare(result: Any, ax: Any = None, **kw: Any):
    """Group means with +-1 std bars and the values of each group (a CompareResult)."""
    import matplotlib.pyplot as plt

    from . import Plot

    fig, ax = (plt.subplots(figsize=(6, 4)) if ax is None else (ax.figure, ax))
    names = list(result.groups)
    bars, points = [], []
    for k, name in enumerate(names):
        g = result.groups[name]
        bars.append(ax.errorbar([k], [g["mean"]], yerr=[g["std"]], fmt="o", capsize=6,
                                markersize=8, label=f"{_label(name)} (n = {g['n']})", **kw))
        if g["method"] == "runs":
            points.append(ax.plot(np.full(len(g["values"]), k + 0.08), g["values"], "k.",
                                  alpha=0.6)[0])
    ax.set_xticks(range(len(names)), [_label(n) for n in names])
    ax.set_xlim(-0.6, len(names) - 0.4)
    word = {"zeta": "damping ratio", "freq_hz": "frequency (Hz)"}.get(result.quantity,
                                                                     result.quantity)
    ax.set_ylabel(_label(word))
    ax.set_title(_label(f"{result.quantity}: p = {result.p_value:.2g}"
                        f" ({'significant' if result.significant else 'not significant'})"),
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return Plot(fig, (ax,), {"bars": bars, "points": points})


def plot_linearity(result: Any, ax: Any = None, **kw: Any):
    """|H| of each amplitude overlaid (log frequency), peaks marked (a LinearityResult)."""
    import matplotlib.pyplot as plt

    from . import Plot

    fig, ax = (plt.subplots(figsize=(7, 4)) if ax is None else (ax.figure, ax))
    lines, markers = [], []
    for h, p in zip(result.frfs, result.points):
        mag = np.abs(h.pair(result.output, result.input))
        keep = h.freq > 0
        lines.append(ax.loglog(h.freq[keep], mag[keep],
                               label=_label(f"{p['run']} ({result.against} = {p['x']:g})"),
                               **kw)[0])
        markers.append(ax.plot(p["peak_freq_hz"], p["peak_mag"], "kv")[0])
    unit = h.units_of(result.output, result.input) if hasattr(h, "units_of") else ""
    log_ticks(ax)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(_label(f"|H| {result.output}/{result.input}" + (f" ({unit})" if unit else "")))
    ax.set_title(_label(f"peak {result.freq_mean_hz:.4g} Hz, std {result.freq_std_hz:.2g} Hz"),
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return Plot(fig, (ax,), {"lines": lines, "markers": markers})
