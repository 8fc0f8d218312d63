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

__all__ = ["Plot", "label", "svg_bytes", "png_from_svg", "font_dir"]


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


def svg_bytes(fig: Any, dense: int = 600, dpi: int = 150) -> bytes:
    """The figure as SVG for print: text, axes and sparse curves as vector; an artist
    holding more than ``dense`` points (a long time history, a stabilization diagram's
    thousands of markers) rasterized at ``dpi``, so the file stays small; the lettering is
    text, not outlines. The figure is left as it was."""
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
            if n > dense and not art.get_rasterized():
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


def plain_log_ticks(ax: Any, axis: str = "x") -> None:
    """Readable ticks on a log axis that spans few decades: labels at 1, 2, 5 x 10^k
    written as plain numbers (``0.2``, ``0.5``, ``1``, ``2``), minor ticks unlabelled (no
    overlapping ``3×10⁻¹4×10⁻¹``)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    target = ax.xaxis if axis == "x" else ax.yaxis
    lo, hi = ax.get_xlim() if axis == "x" else ax.get_ylim()
    if lo > 0 and hi / lo > 1e3:      # three decades or more: the powers of ten suffice
        target.set_minor_formatter(NullFormatter())
        return
    target.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    target.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    target.set_minor_formatter(NullFormatter())
