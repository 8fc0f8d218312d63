"""Figures of modal and impact-hammer results: stabilization diagram, hits overview.

Everything drawn is already in the result objects; nothing is computed here
except unit conversions for display (dB).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from . import Plot, label

__all__ = ["plot_stabilization", "plot_hammer", "plot_hit", "stabilization_points"]

#: Marker per stability status: new, frequency, + damping, + vector, all stable.
_STATUS_STYLE = {
    "o": dict(marker=".", color="0.7", label="new"),
    "f": dict(marker="x", color="tab:blue", label="f stable"),
    "d": dict(marker="d", color="tab:orange", label="f + damping"),
    "v": dict(marker="^", color="tab:purple", label="f + vector"),
    "s": dict(marker="o", color="tab:green", label="all stable"),
}


def plot_stabilization(result, ax: Any = None, *, frf: bool = True, modes: bool = True) -> Plot:
    """Stabilization diagram: pole frequency vs model order over the FRF.

    Parameters
    ----------
    result : sysid.estimate.modal.ModalResult
    ax : matplotlib Axes, optional
        Axes for the poles; a new figure is made when None.
    frf : bool
        Draw ``sum |H|`` (dB, on a twin y-axis) of the fitted FRFs and the
        LSFD synthesis.
    modes : bool
        Vertical lines at the selected modes (the measured, windowed pole
        frequencies; the table reports the window-corrected ones).

    Returns
    -------
    Plot
        ``axes``: the poles' axes, then the twin FRF axes when drawn;
        ``artists``: ``points`` (status -> artist), ``frf_lines``, ``mode_lines``.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    else:
        fig = ax.figure
    points = stabilization_points(ax, result.stabilization, _STATUS_STYLE)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("model order [-]")
    ax.set_title(f"Stabilization diagram ({result.params.get('method', 'LSCF')})")
    ax.grid(True, alpha=0.3)
    ax_frf, frf_lines, mode_lines = None, [], []
    if frf and result.frf is not None and result.freq is not None:
        ax_frf = ax.twinx()
        frf_lines.append(ax_frf.plot(result.freq, result.sum_magnitude_db("measured"),
                                     color="k", lw=0.8, label="measured")[0])
        if result.synthesis is not None:
            frf_lines.append(ax_frf.plot(result.freq, result.sum_magnitude_db("synthesis"),
                                         color="tab:red", lw=0.8, ls="--",
                                         label="LSFD synthesis")[0])
        unit = result.unit
        ax_frf.set_ylabel(label(f"sum |H| [dB re 1 {unit}]" if unit else "sum |H| [dB]"))
    if modes:
        for f in result.params.get("freq_measured_hz", []):
            mode_lines.append(ax.axvline(f, color="tab:green", alpha=0.4, lw=1))
    if points:
        ax.legend(loc="upper left", fontsize="small", ncol=len(points))
    return Plot(fig, (ax,) if ax_frf is None else (ax, ax_frf),
                {"points": points, "frf_lines": frf_lines, "mode_lines": mode_lines})


def plot_hammer(result, ax: Any = None) -> Plot:
    """Hits overview: the force pulses, the averaged FRF with coherence.

    Parameters
    ----------
    result : sysid.estimate.hammer.HammerResult
    ax : sequence of 3 matplotlib Axes, optional
        ``(pulses, magnitude, coherence)``; a new figure is made when None.

    Returns
    -------
    Plot
        ``axes``: pulses, magnitude, coherence; ``artists``: ``pulse_lines``
        (one per hit), ``frf_lines``, ``coherence_lines``, ``mode_lines``.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, axes = plt.subplots(3, 1, figsize=(7, 8), layout="constrained",
                                 gridspec_kw={"height_ratios": [1.3, 2, 1]})
        axes = list(axes)
    else:
        axes = list(ax)
        if len(axes) < 3:
            raise ValueError(f"plot_hammer needs 3 axes (pulses, magnitude, coherence); got {len(axes)}")
        fig = axes[0].figure
    pulse_lines = []
    t_ms = result.pulse_time_s * 1e3
    for h, pulse in zip(result.hits, result.pulses):
        style = dict(lw=1) if h.accepted else dict(lw=1, ls="--", color="tab:red")
        name = f"hit {h.hit}" + ("" if h.accepted else " (rejected)")
        pulse_lines.append(axes[0].plot(t_ms, pulse, label=name, **style)[0])
    axes[0].set_xlabel("time from peak [ms]")
    axes[0].set_ylabel(label(f"force [{result.frf.input_units[0] or '-'}]"))
    axes[0].set_title(f"{result.hits_used} of {result.hits_detected} hits used")
    axes[0].legend(fontsize="x-small", ncol=2)
    axes[0].grid(True, alpha=0.3)
    frf = result.frf
    sel = result.band_lines
    frf_lines, coh_lines = [], []
    for k, out in enumerate(frf.outputs):
        mag = frf.magnitude_db(out, frf.inputs[0])[sel]
        frf_lines.append(axes[1].plot(frf.freq[sel], mag, lw=0.8, label=label(out))[0])
        if frf.coherence is not None:
            coh_lines.append(axes[2].plot(frf.freq[sel], frf.coherence[k, 0, sel], lw=0.8)[0])
    mode_lines = []
    if result.modes is not None:
        for f in result.modes.params.get("freq_measured_hz", []):
            mode_lines.append(axes[1].axvline(f, color="tab:green", alpha=0.4, lw=1))
    tau = result.window.get("tau_s")
    axes[1].set_title(f"FRF {frf.estimator}, " + (f"exponential window tau = {tau:.3g} s"
                                                   if tau else "no exponential window"))
    units = {frf.units_of(o, frf.inputs[0]) for o in frf.outputs}
    unit = units.pop() if len(units) == 1 else ""
    axes[1].set_ylabel(label(f"|H| [dB re 1 {unit}]" if unit else "|H| [dB]"))
    axes[1].grid(True, alpha=0.3)
    if len(frf.outputs) > 1:
        axes[1].legend(fontsize="small")
    axes[2].set_ylabel("coherence [-]")
    axes[2].set_ylim(0, 1.05)
    axes[2].set_xlabel("frequency [Hz]")
    axes[2].grid(True, alpha=0.3)
    return Plot(fig, tuple(axes[:3]), {"pulse_lines": pulse_lines, "frf_lines": frf_lines,
                                       "coherence_lines": coh_lines, "mode_lines": mode_lines})


def plot_hit(hit, ax: Any = None, *, unit: str = "") -> Plot:
    """One hit on the time axis: a stem at its peak force, labelled with its verdict.

    Parameters
    ----------
    hit : sysid.estimate.hammer.Hit
    ax : matplotlib Axes, optional
    unit : str
        Unit of the force channel, for the axis label.

    Returns
    -------
    Plot
        ``artists``: ``stem`` (StemContainer), ``label`` (Text).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
    else:
        fig = ax.figure
    color = "tab:blue" if hit.accepted else "tab:red"
    stem = ax.stem([hit.time_s], [hit.peak_force], linefmt=color, markerfmt="o", basefmt=" ")
    verdict = "used" if hit.accepted else hit.reason
    text = ax.annotate(label(f"hit {hit.hit}: {verdict}"), (hit.time_s, hit.peak_force),
                       textcoords="offset points", xytext=(4, 4), fontsize="small")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(label(f"peak force [{unit}]" if unit else "peak force"))
    ax.grid(True, alpha=0.3)
    return Plot(fig, (ax,), {"stem": stem, "label": text})


def stabilization_points(ax: Any, stab: Sequence[Mapping], styles: Mapping) -> dict:
    """Scatter the poles of a stabilization diagram (``{freq_hz, order, status}`` rows),
    one marker style per status (``{status: {marker, color, label}}``); the artists by
    status. Shared by the LSCF and SSI-cov diagrams."""
    points = {}
    for status, style in styles.items():
        pts = [(p["freq_hz"], p["order"]) for p in stab if p["status"] == status]
        if pts:
            x, y = np.array(pts).T
            points[status] = ax.scatter(x, y, s=14, marker=style["marker"],
                                        color=style["color"], label=style["label"],
                                        linewidths=0.8)
    return points
