"""Figures of grey-box fits: FRF overlays and gust-column time histories.

Only draws what the result holds (measured FRFs and the prior and fitted
models' FRFs on the same lines); nothing is computed here.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from . import Plot, label, log_ticks

__all__ = ["plot_greybox", "plot_input_column", "plot_input_column_frf"]


def plot_greybox(result, ax=None, *, outputs: Sequence[str] | None = None,
                 phase: bool = True, **line_kw: Any) -> Plot:
    """Bode overlays of measured, prior and fitted FRFs, one column per run.

    Parameters
    ----------
    result : GreyboxResult
    outputs : sequence of str, optional
        Outputs to show (default: all).
    ax : matplotlib Figure, optional
        Figure (or SubFigure) to draw the grid of axes into (a new one by default).
    phase : bool
        Draw a phase row under each magnitude row.
    **line_kw
        Passed to every ``plot`` call.

    Returns
    -------
    Plot
        ``axes`` row by row (magnitude, phase per output; one column per
        run); ``artists["lines"]``: ``{(run, output, which): Line2D}``,
        which = ``"measured"``, ``"prior"``, ``"fitted"``.
    """
    import matplotlib.pyplot as plt

    fig = ax
    outs = list(outputs) if outputs is not None else list(result.model.outputs)
    ncol = len(result.frf_measured)
    nrow = len(outs) * (2 if phase else 1)
    if fig is None:
        fig = plt.figure(figsize=(3.6 * ncol + 1, 2.2 * nrow + 0.6))
    axes = np.asarray(fig.subplots(nrow, ncol, sharex="col", squeeze=False))
    styles = {"measured": dict(color="0.55", lw=1.0),
              "prior": dict(color="tab:red", ls="--", lw=1.0),
              "fitted": dict(color="tab:blue", lw=1.4)}
    lines = {}
    for c, (meas, pri, fit) in enumerate(zip(result.frf_measured, result.frf_prior,
                                             result.frf_fitted)):
        run = result.params.get("runs", [{}] * ncol)[c].get("id", f"run {c}")
        inp = meas.inputs[0]
        for r, out in enumerate(outs):
            o = meas.outputs.index(out)
            ax_m = axes[r * (2 if phase else 1), c]
            for which, frf in (("measured", meas), ("prior", pri), ("fitted", fit)):
                h = frf.data[o, 0]
                kw = {**styles[which], **line_kw}
                (ln,) = ax_m.semilogy(frf.freq, np.abs(h), label=which, **kw)
                lines[(run, out, which)] = ln
                if phase:
                    axes[r * 2 + 1, c].plot(frf.freq, np.degrees(np.angle(h)), **kw)
            unit = meas.units_of(out, inp)
            ax_m.set_title(label(f"{run}: {out} / {inp}"), fontsize=9)
            ax_m.set_ylabel(label(f"|H| [{unit}]" if unit else "|H|"))
            log_ticks(ax_m)
            if phase:
                axes[r * 2 + 1, c].set_ylabel("phase [deg]")
                axes[r * 2 + 1, c].set_ylim(-185, 185)
        axes[-1, c].set_xlabel("frequency [Hz]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return Plot(fig, axes, {"lines": lines})


def plot_input_column(result, ax=None, **line_kw: Any) -> Plot:
    """Measured and simulated outputs of the runs used for a new B column.

    Parameters
    ----------
    result : InputColumnResult
    ax : matplotlib Figure, optional
        Figure (or SubFigure) to draw the grid of axes into (a new one by default).

    Returns
    -------
    Plot
        ``axes`` row by row (one row per output, one column per run);
        ``artists["lines"]``: ``{(run, output, which): Line2D}``.
    """
    import matplotlib.pyplot as plt

    fig = ax
    outs = list(result.model.outputs)
    ncol = len(result.measured)
    if fig is None:
        fig = plt.figure(figsize=(4.5 * ncol + 1, 2.2 * len(outs) + 0.6))
    axes = np.asarray(fig.subplots(len(outs), ncol, sharex="col", squeeze=False))
    lines = {}
    for c, (t, ym, ys) in enumerate(zip(result.time, result.measured, result.simulated)):
        run = result.params.get("runs", [{}] * ncol)[c].get("id", f"run {c}")
        for r, out in enumerate(outs):
            a = axes[r, c]
            (lm,) = a.plot(t, ym[r], color="0.55", lw=0.8, label="measured", **line_kw)
            (ls,) = a.plot(t, ys[r], color="tab:blue", lw=1.0, label="simulated", **line_kw)
            lines[(run, out, "measured")] = lm
            lines[(run, out, "simulated")] = ls
            unit = result.params.get("output_units", {}).get(out, "")
            a.set_ylabel(label(f"{out} [{unit}]" if unit else out))
            if r == 0:
                a.set_title(label(f"{run}: {result.input}"), fontsize=9)
        axes[-1, c].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return Plot(fig, axes, {"lines": lines})


def plot_input_column_frf(result, ax=None) -> Plot:
    """FRFs from the new input to every output: measured (Welch H1, per gust run) and the
    model with the fitted column, magnitude over phase (wrapped to ±180°).

    Parameters
    ----------
    result : InputColumnResult
    ax : matplotlib Figure, optional

    Returns
    -------
    Plot
        ``axes``: (2, n_outputs); ``artists["lines"]``: ``{(run, output, which): Line2D}``.
    """
    import matplotlib.pyplot as plt

    outs = list(result.model.outputs)
    fig = ax if ax is not None else plt.figure(figsize=(4.2 * len(outs) + 0.8, 5.2))
    axes = np.asarray(fig.subplots(2, len(outs), sharex=True, squeeze=False))
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.11, top=0.9, wspace=0.3, hspace=0.12)
    lines = {}
    runs = result.params.get("runs", [])
    for c, (hm, hf) in enumerate(zip(result.frf_measured, result.frf_fitted)):
        run = runs[c].get("id", f"run {c}") if c < len(runs) else f"run {c}"
        for o, out in enumerate(outs):
            keep = (hm.freq >= hf.freq.min()) & (hm.freq <= hf.freq.max())
            f, g = hm.freq[keep], hm.data[hm.outputs.index(out), 0, keep]
            gm = hf.data[o, 0]
            (lm,) = axes[0, o].loglog(f, np.abs(g), color="0.55", lw=0.8,
                                      label=f"measured {run}")
            (ls,) = axes[0, o].loglog(hf.freq, np.abs(gm), color=f"C{c}", lw=1.2,
                                      label=f"model {run}")
            axes[1, o].semilogx(f, np.degrees(np.angle(g)), color="0.55", lw=0.8)
            axes[1, o].semilogx(hf.freq, np.degrees(np.angle(gm)), color=f"C{c}", lw=1.2)
            lines[(run, out, "measured")], lines[(run, out, "model")] = lm, ls
    for o, out in enumerate(outs):
        unit = result.params.get("output_units", {}).get(out, "")
        u_in = result.params.get("input_unit") or result.input
        axes[0, o].set_title(label(f"{result.input} → {out}"), fontsize=9)
        axes[0, o].set_ylabel(label(f"|H| [{unit}/{u_in}]" if unit else "|H|"))
        axes[1, o].set_ylabel("phase [deg]")
        axes[1, o].set_ylim(-180, 180)
        axes[1, o].set_yticks([-180, -90, 0, 90, 180])
        axes[1, o].set_xlabel("frequency [Hz]")
        for a in axes[:, o]:
            a.grid(True, which="both", alpha=0.3)
            log_ticks(a)
    axes[0, 0].legend(fontsize=7)
    return Plot(fig, axes, {"lines": lines})
