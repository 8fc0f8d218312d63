"""PSD plots of Spectrum results, with detected peaks marked."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from . import Plot, label, log_ticks

__all__ = ["plot_spectrum", "plot_peaks", "plot_peak_stats", "plot_spectrogram"]


def plot_spectrum(spectrum, channels: str | Sequence[str] | None = None, ax: Any = None, *,
                  peaks: Any = None, xscale: str = "log", **line_kw: Any) -> Plot:
    """PSD of channels on log axes.

    Parameters
    ----------
    spectrum : sysid.estimate.spectral.Spectrum
    channels : str or list of str, optional
        Default: all.
    ax : matplotlib Axes, optional
    peaks : sysid.estimate.peaks.PeakResult, optional
        Peaks to mark (their stored frequency and PSD; nothing is recomputed).
    xscale : {"log", "linear"}

    Returns
    -------
    Plot
        ``artists``: ``lines`` ({channel: Line2D}), ``markers`` (Line2D or None),
        ``labels`` (peak annotations).
    """
    import matplotlib.pyplot as plt

    names = spectrum.channels if channels is None else (
        [channels] if isinstance(channels, str) else list(channels))
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4))
        # a fixed layout (cheap, and room for the axis labels and peak labels)
        fig.subplots_adjust(left=0.12, right=0.97, bottom=0.14, top=0.88)
    else:
        fig = ax.figure
    f = spectrum.freq
    pos = f > 0 if xscale == "log" else slice(None)
    lines = {}
    units = {spectrum.unit_of(name) for name in names}
    for name in names:
        text = name if len(units) == 1 else f"{name} [{spectrum.unit_of(name)}]"
        lines[name] = ax.plot(f[pos], spectrum.of(name)[pos], label=label(text), **line_kw)[0]
    markers, texts = None, []
    ax.set_xscale(xscale)
    ax.set_yscale("log")
    log_ticks(ax)
    if peaks is not None:
        marked = plot_peaks(peaks, ax=ax)
        markers, texts = marked.artists["markers"], marked.artists["labels"]
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(label(f"PSD [{units.pop()}]" if len(units) == 1 else "PSD"))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    return Plot(fig, (ax,), {"lines": lines, "markers": markers, "labels": texts})


def plot_peaks(peaks, ax: Any = None, **marker_kw: Any) -> Plot:
    """Mark peaks of a :class:`~sysid.estimate.peaks.PeakResult` on PSD axes.

    Returns
    -------
    Plot
        ``artists``: ``markers`` (Line2D), ``labels`` (list of Text).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4))
        # a fixed layout (cheap, and room for the axis labels and peak labels)
        fig.subplots_adjust(left=0.12, right=0.97, bottom=0.14, top=0.88)
        ax.set_yscale("log")
        log_ticks(ax)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(label(f"PSD [{peaks.psd_unit}]"))
        ax.set_title(label(f"PSD peaks of {peaks.channel}"))
    else:
        fig = ax.figure
    kw = {"marker": "v", "linestyle": "none", "color": "C3"}
    kw.update(marker_kw)
    freq = np.asarray(peaks.freq_hz)
    val = np.asarray(peaks.psd)
    markers = ax.plot(freq, val, **kw)[0]
    labels = [ax.annotate(f"{fr:.4g} Hz", (fr, v), textcoords="offset points",
                          xytext=(0, 6), ha="center", fontsize="small")
              for fr, v in zip(freq, val)]
    if val.size and ax.get_yscale() == "log" and np.all(val > 0):
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, max(hi, float(val.max()) * 8.0))   # room for the labels
    return Plot(fig, (ax,), {"markers": markers, "labels": labels})


def plot_peak_stats(stats, ax: Any = None, **kw: Any) -> Plot:
    """Peak frequency of each run per matched peak, with mean +- std bars.

    Parameters
    ----------
    stats : sysid.estimate.peaks.PeakStats
    ax : matplotlib Axes, optional

    Returns
    -------
    Plot
        ``artists``: ``points`` (Line2D per peak), ``bars`` (ErrorbarContainer per peak).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4))
        # a fixed layout (cheap, and room for the axis labels and peak labels)
        fig.subplots_adjust(left=0.12, right=0.97, bottom=0.14, top=0.88)
    else:
        fig = ax.figure
    points, bars = [], []
    for k, row in enumerate(stats.rows):
        each = row["freq_each"]
        points.append(ax.plot([k] * len(each), each, "o", alpha=0.6, color=f"C{k % 10}", **kw)[0])
        std = row["freq_std_hz"]
        bars.append(ax.errorbar([k + 0.15], [row["freq_hz"]],
                                yerr=[[std], [std]] if np.isfinite(std) else None,
                                fmt="s", color="k", capsize=4))
    ax.set_xticks(range(len(stats.rows)))
    ax.set_xticklabels([f"{r['freq_hz']:.4g} Hz\n(n={r['count']})" for r in stats.rows])
    ax.set_ylabel(label(f"{stats.which} frequency [Hz]"))
    ax.set_title(label(f"PSD peaks of {stats.channel} across {stats.n_runs} runs"))
    ax.grid(True, alpha=0.3)
    return Plot(fig, (ax,), {"points": points, "bars": bars})


def plot_spectrogram(sg, ax: Any = None, *, db_range: float = 60.0, cmap: str = "viridis",
                     ) -> Plot:
    """A spectrogram's PSD in dB against time and frequency, the colour scale spanning
    ``db_range`` dB below its maximum.

    Returns
    -------
    Plot
        ``artists``: ``mesh`` (the QuadMesh), ``colorbar``.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 4))
    else:
        fig = ax.figure
    with np.errstate(divide="ignore"):
        db = 10 * np.log10(sg.psd)
    top = float(np.nanmax(db[np.isfinite(db)])) if np.isfinite(db).any() else 0.0
    mesh = ax.pcolormesh(sg.time, sg.freq, db, shading="nearest", cmap=cmap,
                         vmin=top - db_range, vmax=top, rasterized=True)
    unit = f"{sg.unit}²/Hz" if sg.unit else "1/Hz"
    cbar = fig.colorbar(mesh, ax=ax, pad=0.01)
    cbar.set_label(label(f"PSD [dB re 1 {unit}]"))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("frequency [Hz]")
    ax.set_title(label(f"{sg.channel}: spectrogram ({sg.params['nperseg']}-sample "
                       f"{sg.params['window']} segments, df {sg.params['df']:.3g} Hz)"),
                 fontsize=9)
    return Plot(fig, (ax,), {"mesh": mesh, "colorbar": cbar})
