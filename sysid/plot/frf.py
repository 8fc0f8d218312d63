"""Bode plots of FRF results: magnitude, phase and coherence underneath."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..core import check_option
from . import Plot, label, plain_log_ticks

__all__ = ["plot_frf"]


def _names(requested: str | Sequence[str] | None, available: Sequence[str]) -> list[str]:
    if requested is None:
        return list(available)
    if isinstance(requested, str):
        requested = [requested]
    return list(requested)


def plot_frf(frf, outputs: str | Sequence[str] | None = None,
             inputs: str | Sequence[str] | None = None, ax: Any = None, *,
             magnitude: str = "dB", coherence: bool = True, xscale: str = "log",
             phase: str = "unwrapped", **line_kw: Any) -> Plot:
    """Bode magnitude and phase of FRF pairs, with coherence underneath.

    Parameters
    ----------
    frf : sysid.core.FRF
    outputs, inputs : str or list of str, optional
        Pairs to draw (default: all).
    ax : sequence of matplotlib Axes, optional
        ``(magnitude, phase[, coherence])`` axes to draw into; a new figure
        is made when None.
    magnitude : {"dB", "log", "linear"}
        ``"dB"``: 20 log10 |H|; ``"log"``: |H| on a log axis.
    coherence : bool
        Draw the coherence panel (when the FRF carries coherence).
    xscale : {"log", "linear"}
        Frequency axis (default log; the 0 Hz line is left out of a log axis).
    phase : {"unwrapped", "wrapped"}
        Unwrapped phase (default) follows the lag through every resonance;
        wrapped stays in -180..180 degrees.
    **line_kw
        Passed to every ``Axes.plot`` call.

    Returns
    -------
    Plot
        ``axes``: magnitude, phase (, coherence); ``artists["lines"]``:
        ``{(output, input): [mag, phase, coh]}``.
    """
    import matplotlib.pyplot as plt

    check_option("magnitude", magnitude, ("dB", "log", "linear"))
    check_option("xscale", xscale, ("linear", "log"))
    check_option("phase", phase, ("unwrapped", "wrapped"))
    outs = _names(outputs, frf.outputs)
    ins = _names(inputs, frf.inputs)
    with_coh = coherence and frf.coherence is not None
    n_panels = 3 if with_coh else 2
    if ax is None:
        fig, axes = plt.subplots(n_panels, 1, sharex=True, figsize=(7, 2.2 * n_panels + 0.6),
                                 gridspec_kw={"height_ratios": [2, 1.2, 1][:n_panels]})
        axes = list(np.atleast_1d(axes))
    else:
        axes = list(ax)
        if len(axes) < n_panels:
            raise ValueError(f"plot_frf needs {n_panels} axes (magnitude, phase"
                             f"{', coherence' if with_coh else ''}); got {len(axes)}")
        fig = axes[0].figure
    keep = frf.freq > 0 if xscale == "log" else np.ones(frf.freq.size, bool)
    f = frf.freq[keep]
    lines: dict = {}
    for out in outs:
        for inp in ins:
            name = label(f"{inp} \u2192 {out}")
            mag = frf.magnitude_db(out, inp) if magnitude == "dB" else np.abs(frf.pair(out, inp))
            ph = frf.phase_deg(out, inp)[keep]
            if phase == "unwrapped":
                ph = np.rad2deg(np.unwrap(np.deg2rad(ph)))
            drawn = [axes[0].plot(f, mag[keep], label=name, **line_kw)[0],
                     axes[1].plot(f, ph, **line_kw)[0]]
            if with_coh:
                drawn.append(axes[2].plot(f, frf.coherence_of(out, inp)[keep], **line_kw)[0])
            lines[(out, inp)] = drawn
    if magnitude == "log":
        axes[0].set_yscale("log")
        plain_log_ticks(axes[0], "y")
    units = {frf.units_of(o, i) for o in outs for i in ins}
    unit = units.pop() if len(units) == 1 else ""
    if magnitude == "dB":
        ylabel = f"|H| [dB re 1 {unit}]" if unit else "|H| [dB]"
    else:
        ylabel = f"|H| [{unit}]" if unit else "|H|"
    axes[0].set_ylabel(label(ylabel))
    axes[1].set_ylabel("phase [deg]")
    if phase == "wrapped":
        axes[1].set_ylim(-185, 185)
        axes[1].set_yticks([-180, -90, 0, 90, 180])
    else:
        from matplotlib.ticker import MaxNLocator

        # multiples of 45, 90, 180, 450... degrees, however many turns the phase makes
        axes[1].yaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 1.8, 4.5, 9, 10]))
    if with_coh:
        axes[2].set_ylabel("coherence")
        axes[2].set_ylim(0, 1.05)
    for a in axes[:n_panels]:
        a.set_xscale(xscale)
        a.grid(True, which="both", alpha=0.3)
        if xscale == "log":
            plain_log_ticks(a, "x")
    axes[n_panels - 1].set_xlabel("frequency [Hz]")
    axes[0].set_title(f"FRF ({frf.estimator})")
    if len(lines) > 1:
        axes[0].legend(fontsize="small")
    return Plot(fig, tuple(axes[:n_panels]), {"lines": lines})
