"""Figures from results: every function takes a result and ``ax=None`` and returns a :class:`Plot`.

Plot functions draw only numbers already in the result (no estimation here)
and import matplotlib lazily, so ``import sysid`` never needs it.

- :mod:`~sysid.plot.record`: time histories of a Record
- :mod:`~sysid.plot.frf`: Bode magnitude/phase with coherence
- :mod:`~sysid.plot.spectrum`: PSDs, peaks, peaks across runs
- :mod:`~sysid.plot.modal`: stabilization diagram, impact-hammer overview
- :mod:`~sysid.plot.decay`: free decay, damping by method
- :mod:`~sysid.plot.trends`: trends, group comparisons, test against model
- :mod:`~sysid.plot.tfest`: transfer-function fits, time fits, model comparisons
- :mod:`~sysid.plot.greybox`: grey-box FRF overlays and gust-column fits
- :mod:`~sysid.plot.campaign`: the analyses that combine runs
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["Plot", "label", "svg_bytes", "png_from_svg", "font_dir", "fixed_margins",
           "plain_log_ticks", "log_ticks"]


@dataclass
class Plot:
    """What a plot function drew, so callers can restyle or save it.

    The one type every ``plot()`` returns (python-control's ``ControlPlot``).

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    axes : tuple of matplotlib.axes.Axes
        Every axes drawn into, top to bottom (row by row for grids).
    artists : dict
        Name -> artist, or list/dict of artists, as each function documents.
    """

    figure: Any
    axes: tuple
    artists: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.axes = tuple(_flat(self.axes))

    def savefig(self, *args: Any, **kwargs: Any) -> None:
        """``figure.savefig``."""
        self.figure.savefig(*args, **kwargs)


def _flat(axes: Any):
    if axes is None:
        return
    if hasattr(axes, "ravel"):  # a numpy grid of Axes
        axes = axes.ravel().tolist()
    if isinstance(axes, (list, tuple)):
        for a in axes:
            yield from _flat(a)
    else:
        yield axes


def svg_bytes(fig: Any, dense: int = 600, dpi: int = 150, dense_line: int = 5000) -> bytes:
    """The figure as SVG for print: text, axes and sparse curves as vector; a collection
    of more than ``dense`` points (a stabilization diagram's thousands of markers) or a
    line of more than ``dense_line`` (a long time history) rasterized at ``dpi``, so the
    file stays small; the lettering is text, not outlines. The figure is left as it was.
    (A line of a few thousand points is cheaper as a vector path of some 50 kB than as
    a raster: the figure-sized image and its PNG encoding cost 40 ms.)"""
    import io

    import matplotlib
    import numpy as np
    from matplotlib.collections import Collection
    from matplotlib.lines import Line2D

    changed = []
    for ax in fig.axes:
        for art in (*ax.lines, *ax.collections):
            if isinstance(art, Line2D):
                n = np.size(art.get_xdata(orig=False))
            elif isinstance(art, Collection):
                n = max(len(art.get_offsets()), sum(len(p.vertices) for p in art.get_paths()))
            else:
                continue
            if n > (dense_line if isinstance(art, Line2D) else dense) and not art.get_rasterized():
                art.set_rasterized(True)
                changed.append(art)
    try:
        buf = io.BytesIO()
        # lettering as text (DejaVu, matplotlib's own font, which the PDF embeds), so it
        # is sharp, searchable and copyable
        with matplotlib.rc_context({"svg.fonttype": "none"}):
            fig.savefig(buf, format="svg", dpi=dpi)
        return buf.getvalue()
    finally:
        for art in changed:
            art.set_rasterized(False)


def font_dir() -> str:
    """matplotlib's own font folder (DejaVu): what figures are lettered in, and the only
    fonts Typst is given for them and for the report's PDF, so both look the same on
    every machine."""
    from pathlib import Path

    import matplotlib

    return str(Path(matplotlib.get_data_path()) / "fonts" / "ttf")


_RASTER = {}
_RASTER_SOURCE = (b'#set page(width: auto, height: auto, margin: 0pt, fill: white)\n'
                  b'#image(bytes(sys.inputs.svg), format: "svg")\n')


def png_from_svg(svg: bytes, dpi: int = 96) -> bytes:
    """PNG of an SVG at ``dpi`` (its size in pt), rasterized by Typst's SVG renderer with
    matplotlib's DejaVu fonts: a figure is drawn once, as :func:`svg_bytes`, and its PNG
    made from that in some 20 ms instead of a second matplotlib pass (0.2-0.4 s)."""
    import typst

    if "compiler" not in _RASTER:
        _RASTER["compiler"] = typst.Compiler(font_paths=[font_dir()], ignore_system_fonts=True)
    return _RASTER["compiler"].compile(input=_RASTER_SOURCE, format="png", ppi=float(dpi),
                                       sys_inputs={"svg": svg.decode("utf-8")})


def label(text: Any) -> str:
    """Text for a label built from names: ``$`` would start matplotlib mathtext."""
    return str(text).replace("$", r"\$")


def fixed_margins(fig: Any, *, left: float = 0.9, right: float = 0.25, bottom: float = 0.6,
                  top: float = 0.45, hspace: float | None = None,
                  wspace: float | None = None) -> None:
    """A fixed layout with margins in inches (the same room for labels at any figure size);
    ``hspace``/``wspace`` as in ``subplots_adjust``. Where the layout is known this replaces
    constrained layout, which measured every label's extent before each draw (40 % of a
    two-panel figure's drawing time)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        hspace=hspace, wspace=wspace)


def plain_log_ticks(ax: Any, axis: str = "x") -> None:
    """Readable, cheap ticks on a log axis, chosen when it is drawn (its limits may still
    change). Under three decades: labels at 1, 2, 5 x 10^k written as plain numbers
    (``0.2``, ``0.5``, ``1``, ``2``), minor ticks at 2..9 unlabelled (no overlapping
    ``3×10⁻¹4×10⁻¹``). Three decades or more: labels at the powers of ten, as plain
    numbers from 0.1 to 100 and as ``10⁻³`` (Unicode superscripts: no mathtext to lay
    out) beyond, and no minor ticks (on a PSD of eight decades they were 72 unlabelled
    ticks, half the figure's drawing time)."""
    target = ax.xaxis if axis == "x" else ax.yaxis
    if target.get_scale() != "log":
        return
    major, minor, formatter = _log_tickers()
    target.set_major_locator(major())
    target.set_minor_locator(minor())
    target.set_major_formatter(formatter())
    from matplotlib.ticker import NullFormatter

    target.set_minor_formatter(NullFormatter())


def log_ticks(ax: Any) -> None:
    """:func:`plain_log_ticks` on each log axis of ``ax``."""
    plain_log_ticks(ax, "x")
    plain_log_ticks(ax, "y")


_TICKERS: dict = {}
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
#: Spans (hi/lo) from which a log axis is ticked at its powers of ten only.
WIDE_LOG_SPAN = 1e3


def _log_tickers():
    """The (major locator, minor locator, formatter) classes, made once (matplotlib is
    imported lazily)."""
    if _TICKERS:
        return _TICKERS["major"], _TICKERS["minor"], _TICKERS["formatter"]
    import math

    from matplotlib.ticker import Formatter, LogLocator

    def wide(axis) -> bool:
        lo, hi = sorted(axis.get_view_interval())
        return not (lo > 0) or hi / lo >= WIDE_LOG_SPAN

    class Major(LogLocator):
        """Decades on a wide axis, 1-2-5 on a narrow one."""

        def __init__(self):
            super().__init__(base=10)

        def tick_values(self, vmin, vmax):
            self.set_params(subs=(1.0,) if wide(self.axis) else (1.0, 2.0, 5.0))
            return super().tick_values(vmin, vmax)

    class Minor(LogLocator):
        """2..9 in each decade of a narrow axis; none on a wide one."""

        def __init__(self):
            super().__init__(base=10, subs=tuple(range(2, 10)))

        def __call__(self):
            return [] if wide(self.axis) else super().__call__()

    class Plain(Formatter):
        def __call__(self, v, pos=None):
            if not (v > 0):
                return ""
            e = math.log10(v)
            if abs(e - round(e)) < 1e-9 and not -1 <= round(e) <= 2:
                return "10" + str(int(round(e))).translate(_SUPERSCRIPT)
            return f"{v:g}"

    _TICKERS.update(major=Major, minor=Minor, formatter=Plain)
    return Major, Minor, Plain
