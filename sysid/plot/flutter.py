"""Figures of the flutter analysis: damping against q with the extrapolations, the
flutter margin against q, and the root locus of the identified model A(q).

No computation here: points, curves (from the predictions' own ``curve``) and
eigenvalues are those of the result.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import Plot, label

__all__ = ["plot_flutter"]


def _onset_marks(ax, pred, color) -> None:
    if pred is None or not pred.found:
        return
    ax.axvline(pred.q, color=color, lw=1, ls="--")
    hi = pred.q_high if math.isfinite(pred.q_high) else ax.get_xlim()[1]
    ax.axvspan(pred.q_low, hi, color=color, alpha=0.08)


def plot_flutter(result: Any, ax=None) -> Plot:
    """Three panels: damping with extrapolations, flutter margin, root locus.

    Parameters
    ----------
    result : sysid.envelope.FlutterResult
    ax : sequence of three matplotlib Axes, optional

    Returns
    -------
    Plot
        ``artists``: ``damping`` (dict mode -> ErrorbarContainer), ``margin``,
        ``locus`` (list of lines), ``next`` (the next step's lines).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    else:
        axes = list(ax)
        fig = axes[0].figure
    a0, a1, a2 = axes
    art: dict = {"damping": {}, "locus": [], "next": []}
    x_name = result.against
    qs = [p["q"] for pts in result.tracks.values() for p in pts]
    q_top = max([result.next_q, *qs])
    onsets = [v["q"] for v in result.onset().values() if v.get("q") is not None]
    q_end = max([q_top * 1.15, *[min(o * 1.1, 3 * q_top) for o in onsets]])
    grid = np.linspace(0.0, q_end, 200)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (name, pts) in enumerate(result.tracks.items()):
        c = colors[k % len(colors)]
        q = [p["q"] for p in pts]
        z = [p["zeta"] for p in pts]
        e = [p["zeta_std"] or 0.0 for p in pts]
        art["damping"][name] = a0.errorbar(q, z, yerr=e, fmt="o", color=c, capsize=3,
                                           label=name)
        pred = result.damping.get(name)
        if pred is not None and pred.coefficients:
            fit, lo, hi = pred.curve(grid)
            a0.plot(grid, fit, color=c, lw=1)
            a0.fill_between(grid, lo, hi, color=c, alpha=0.15)
            _onset_marks(a0, pred, c)
    a0.axhline(0.0, color="k", lw=0.8)
    a0.set_xlabel(label(x_name))
    a0.set_ylabel("zeta")
    a0.set_title("damping, extrapolated (90% band)", fontsize="medium")
    a0.legend(fontsize="small")
    m = result.margin
    if m is not None:
        q = [p["q"] for p in m.points]
        y = [p["y"] for p in m.points]
        e = [p.get("y_std") or 0.0 for p in m.points]
        art["margin"] = a1.errorbar(q, y, yerr=e, fmt="s", color=colors[2], capsize=3,
                                    label="flutter margin F")
        if m.coefficients:
            fit, lo, hi = m.curve(grid)
            a1.plot(grid, fit, color=colors[2], lw=1, label=f"{m.form} in {x_name}")
            a1.fill_between(grid, lo, hi, color=colors[2], alpha=0.15)
        _onset_marks(a1, m, colors[2])
        a1.axhline(0.0, color="k", lw=0.8)
        a1.legend(fontsize="small")
    else:
        a1.text(0.5, 0.5, "no flutter margin\n(the pair at fewer than 3 q)",
                ha="center", va="center", transform=a1.transAxes)
    a1.set_xlabel(label(x_name))
    a1.set_ylabel("F (rad/s)^4")
    a1.set_title("Zimmerman-Weissenburger margin", fontsize="medium")
    mod = result.model
    if mod is not None and mod.get("locus"):
        locus = mod["locus"]
        qv = np.array([pt["q"] for pt in locus])
        n = min(len(pt["eigenvalues"]) for pt in locus)
        # the modes near the pair (a stiff higher mode would squash the plot)
        f_top = 2.5 * max(max(result.pair.values()),
                          max((p["freq_hz"] for pts in result.tracks.values() for p in pts),
                              default=0.0))
        for j in range(n):
            re = np.array([pt["eigenvalues"][j]["re"] for pt in locus])
            im = np.array([pt["eigenvalues"][j]["im"] for pt in locus]) / (2 * np.pi)
            keep = im < f_top
            if not keep.any():
                continue
            line = a2.scatter(re[keep], im[keep], c=qv[keep], cmap="viridis", s=12)
            art["locus"].append(line)
        if art["locus"]:
            fig.colorbar(art["locus"][0], ax=a2, label=label(x_name))
        a2.axvline(0.0, color="k", lw=0.8)
        a2.set_xlabel("Re(lambda) (1/s)")
        a2.set_ylabel("Im(lambda) / 2 pi (Hz)")
        a2.set_title("root locus of the identified A(q)", fontsize="medium")
    else:
        a2.text(0.5, 0.5, "no model-based prediction", ha="center", va="center",
                transform=a2.transAxes)
    for a in (a0, a1):
        art["next"].append(a.axvline(result.next_q, color="r", lw=1.2, ls=":",
                                     label="next step"))
    return Plot(fig, tuple(axes), art)
