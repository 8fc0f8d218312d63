"""PSD plots of Spectrum results, with detected peaks marked."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["plot_spectrum", "plot_peaks", "plot_peak_stats"]


def plot_spectrum(spectrum, channels: str | Sequence[str] | None = None, ax: Any = None, *,
                  peaks: Any = None, xscale: str = "log", **line_kw: Any) -> dict:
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
    dict
        ``fig``, ``ax``, ``lines`` ({channel: Line2D}), ``markers`` (Line2D or None).
    """
    import matplotlib.pyplot as plt

    names = spectrum.channels if channels is None else (
        [channels] if isinstance(channels, str) else list(channels))
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4))
    else:
        fig = ax.figure
    f = spectrum.freq
    pos = f > 0 if xscale == "log" else slice(None)
    lines = {}
    for name in names:
        unit = spectrum.units[spectrum.channels.index(name)]
        label = f"{name} [{unit}\u00b2/Hz]" if unit else name
        lines[name] = ax.plot(f[pos], spectrum.of(name)[pos], label=label, **line_kw)[0]
    markers = None
    if peaks is not None:
        markers = plot_peaks(peaks, ax=ax)["markers"]
    ax.set_xscale(xscale)
    ax.set_yscale("log")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    return {"fig": fig, "ax": ax, "lines": lines, "markers": markers}


def plot_peaks(peaks, ax: Any = None, **marker_kw: Any) -> dict:
    """Mark peaks of a :class:`~sysid.estimate.peaks.PeakResult` on PSD axes.

    Returns
    -------
    dict
        ``fig``, ``ax``, ``markers`` (Line2D), ``labels`` (list of Text).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.set_yscale("log")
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
    return {"fig": fig, "ax": ax, "markers": markers, "labels": labels}


def plot_peak_stats(stats, ax: Any = None, **kw: Any) -> dict:
    """Peak frequency of each run per matched peak, with mean +- std bars.

    Parameters
    ----------
    stats : sysid.estimate.peaks.PeakStats
    ax : matplotlib Axes, optional

    Returns
    -------
    dict
        ``fig``, ``ax``, ``points`` (Line2D per peak), ``bars`` (ErrorbarContainer per peak).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4))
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
    ax.set_ylabel(f"{stats.which} frequency [Hz]")
    ax.set_title(f"PSD peaks of {stats.channel} across {stats.n_runs} runs")
    ax.grid(True, alpha=0.3)
    return {"fig": fig, "ax": ax, "points": points, "bars": bars}
