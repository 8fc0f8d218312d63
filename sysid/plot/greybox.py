"""Figures of grey-box fits: FRF overlays and gust-column time histories.

Only draws what the result holds (measured FRFs and the prior and fitted
models' FRFs on the same lines); nothing is computed here.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["plot_greybox", "plot_input_column"]


def plot_greybox(result, *, outputs: Sequence[str] | None = None, fig=None,
                 phase: bool = True, **line_kw: Any) -> dict:
    """Bode overlays of measured, prior and fitted FRFs, one column per run.

    Parameters
    ----------
    result : GreyboxResult
    outputs : sequence of str, optional
        Outputs to show (default: all).
    fig : matplotlib Figure, optional
        Figure to draw into (a new one by default).
    phase : bool
        Draw a phase row under each magnitude row.
    **line_kw
        Passed to every ``plot`` call.

    Returns
    -------
    dict
        ``fig``, ``axes`` (2-D array: rows magnitude/phase per output,
        columns runs) and ``lines`` (``{(run, output, which): Line2D}``,
        which = ``"measured"``, ``"prior"``, ``"fitted"``).
    """
    import matplotlib.pyplot as plt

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
            ax_m.set_title(f"{out} / {inp}", fontsize=9)
            ax_m.set_ylabel("|H|")
            if phase:
                axes[r * 2 + 1, c].set_ylabel("phase (deg)")
                axes[r * 2 + 1, c].set_ylim(-185, 185)
        axes[-1, c].set_xlabel("frequency (Hz)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return {"fig": fig, "axes": axes, "lines": lines}


def plot_input_column(result, *, fig=None, **line_kw: Any) -> dict:
    """Measured and simulated outputs of the runs used for a new B column.

    Returns
    -------
    dict
        ``fig``, ``axes`` (one row per output, one column per run) and
        ``lines`` (``{(run, output, which): Line2D}``).
    """
    import matplotlib.pyplot as plt

    outs = list(result.model.outputs)
    ncol = len(result.measured)
    if fig is None:
        fig = plt.figure(figsize=(4.5 * ncol + 1, 2.2 * len(outs) + 0.6))
    axes = np.asarray(fig.subplots(len(outs), ncol, sharex="col", squeeze=False))
    lines = {}
    for c, (t, ym, ys) in enumerate(zip(result.time, result.measured, result.simulated)):
        run = result.params.get("runs", [{}] * ncol)[c].get("id", f"run {c}")
        for r, out in enumerate(outs):
            ax = axes[r, c]
            (lm,) = ax.plot(t, ym[r], color="0.55", lw=0.8, label="measured", **line_kw)
            (ls,) = ax.plot(t, ys[r], color="tab:blue", lw=1.0, label="simulated", **line_kw)
            lines[(run, out, "measured")] = lm
            lines[(run, out, "simulated")] = ls
            ax.set_ylabel(out)
            if r == 0:
                ax.set_title(f"{run}: {result.input}", fontsize=9)
        axes[-1, c].set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return {"fig": fig, "axes": axes, "lines": lines}
