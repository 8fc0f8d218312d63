"""Time-history figures of a Record."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from . import Plot, label

__all__ = ["plot_record"]

_MAX_POINTS = 20_000  # per line; more is invisible and slows PDF output


def plot_record(record, channels: Sequence[str] | None = None, *, ax=None,
                max_points: int = _MAX_POINTS, title: str | None = None) -> Plot:
    """Plot channels against time, one axis per channel, sharing the time axis.

    Long records are thinned by min/max decimation for drawing only, so peaks
    stay visible.

    Parameters
    ----------
    record : Record
    channels : sequence of str, optional
        Default: every channel.
    ax : sequence of matplotlib Axes, optional
        One per channel; a new figure is made when None.
    max_points : int
        Points drawn per line at most.
    title : str, optional
        Default: the run id (or source file).

    Returns
    -------
    Plot
        ``artists``: ``{channel: Line2D}``.
    """
    import matplotlib.pyplot as plt

    names = list(channels) if channels is not None else record.names
    axes = ax
    if axes is None:
        fig, axes = plt.subplots(len(names), 1, sharex=True, squeeze=False,
                                 figsize=(8, 1.2 + 1.1 * len(names)))
        axes = axes[:, 0]
    else:
        axes = np.atleast_1d(axes)
        fig = axes[0].figure
    t = record.time
    lines = {}
    for a, name in zip(axes, names):
        x = record[name]
        tt, xx = _thin(t, x, max_points)
        (lines[name],) = a.plot(tt, xx, lw=0.6)
        unit = record.unit(name)
        a.set_ylabel(label(f"{name}\n[{unit}]" if unit else name), fontsize=8)
        a.tick_params(labelsize=7)
        a.grid(True, lw=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(label(title if title is not None else (record.id or record.provenance.source)),
                 fontsize=9)
    return Plot(fig, tuple(axes[:len(names)]), lines)


def _thin(t: np.ndarray, x: np.ndarray, max_points: int):
    """Min/max decimation for drawing: keeps the envelope of long signals."""
    n = x.size
    if n <= max_points:
        return t, x
    step = int(np.ceil(n / (max_points // 2)))
    m = n // step
    xs = x[: m * step].reshape(m, step)
    ts = t[: m * step].reshape(m, step)[:, 0]
    # fmin/fmax skip NaN (a gap stays a gap only where a whole bin is missing), silently
    lo, hi = np.fmin.reduce(xs, axis=1), np.fmax.reduce(xs, axis=1)
    return np.repeat(ts, 2), np.column_stack([lo, hi]).ravel()
