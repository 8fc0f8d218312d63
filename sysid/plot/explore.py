"""An interactive view of a long Record for a notebook (the ``explore`` extra).

A ten-minute, sixteen-channel record at 2 kHz holds 19 million samples: drawn as they
are, a browser stalls. :func:`explore_record` gives a plotly figure with each channel in
its own row on one shared time axis, each trace drawn at a few thousand points by
min-max decimation (every bin's minimum and maximum, so no peak is lost) and redrawn
from the full samples for the range the user zooms to (plotly-resampler's
``FigureResampler``: ``fig.show_dash(mode="inline")`` in Jupyter). Nothing is computed:
the samples are the record's own. The static figure stays :func:`sysid.plot.record.plot_record`.
"""

from __future__ import annotations

from typing import Sequence

__all__ = ["explore_record"]

_NEEDS = ("Record.explore() needs the explore extra (plotly-resampler): "
          "pip install 'sysid[explore]'")


def explore_record(record, channels: Sequence[str] | None = None, *, shown: int = 2000):
    """A zoomable figure of ``channels`` (default every channel) of ``record``.

    Parameters
    ----------
    record : Record
    channels : sequence of str, optional
    shown : int
        Points drawn per trace at any zoom (min-max decimated from the full samples).

    Returns
    -------
    plotly_resampler.FigureResampler
        Its ``hf_data`` holds the full-resolution samples; its JSON (what a notebook
        receives first) only the ``shown`` points per trace.
    """
    try:
        from plotly.subplots import make_subplots
        from plotly_resampler import FigureResampler
        from plotly_resampler.aggregation import MinMaxAggregator
    except ImportError as exc:
        raise ImportError(_NEEDS) from exc

    names = list(channels) if channels is not None else record.names
    idx = [record.index(n) for n in names]       # ChannelError names the missing one
    base = make_subplots(rows=len(names), cols=1, shared_xaxes=True,
                         vertical_spacing=min(0.02, 0.3 / max(len(names), 1)))
    fig = FigureResampler(base, default_n_shown_samples=int(shown),
                          default_downsampler=MinMaxAggregator(),
                          show_mean_aggregation_size=False)
    t = record.time
    for row, (name, k) in enumerate(zip(names, idx), start=1):
        unit = record.channels[k].unit
        fig.add_trace({"type": "scattergl", "name": name, "mode": "lines",
                       "line": {"width": 1}}, hf_x=t, hf_y=record.data[:, k], row=row, col=1)
        fig.update_yaxes(title_text=f"{name} [{unit}]" if unit else name, row=row, col=1)
    fig.update_xaxes(title_text="time [s]", row=len(names), col=1)
    fig.update_layout(title=f"{record.id or 'record'} ({record.kind})", showlegend=False,
                      height=max(300, 110 * len(names) + 120),
                      margin={"l": 70, "r": 20, "t": 50, "b": 40})
    return fig
