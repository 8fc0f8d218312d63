"""Figures of output-only modal results: the SSI-cov stabilization diagram and the
singular-value spectrum of the output spectral matrix (FDD).

Everything drawn is in the :class:`~sysid.estimate.oma.OmaResult`; only the dB
conversion happens here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import Plot, fixed_margins
from .modal import stabilization_points

__all__ = ["plot_oma_stabilization", "plot_sv_spectrum"]

_STATUS = {"o": dict(marker=".", color="0.7", label="new"),
           "f": dict(marker="x", color="tab:blue", label="f stable"),
           "v": dict(marker="^", color="tab:purple", label="f + MAC"),
           "d": dict(marker="d", color="tab:orange", label="f + damping"),
           "s": dict(marker="o", color="tab:green", label="all stable")}


def _db(x: np.ndarray) -> np.ndarray:
    return 10 * np.log10(np.maximum(x, np.max(x) * 1e-15))


def _axes(ax, size):
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=size)
        fixed_margins(fig, right=0.85, top=0.7)  # the SV axis on the right; two-line titles
        return fig, ax
    return ax.figure, ax


def plot_oma_stabilization(result, ax: Any = None, *, sv: bool = True) -> Plot:
    """SSI-cov stabilization diagram: pole frequency against model order, the modes kept
    (vertical lines) and, on a twin axis, the first singular value of the spectral matrix.

    Returns
    -------
    Plot
        ``axes``: the poles' axes (then the twin); ``artists``: ``points`` (status ->
        artist), ``mode_lines``, ``sv_line``.
    """
    fig, ax = _axes(ax, (8, 4.5))
    stab = result.ssi.stabilization if result.ssi is not None else []
    points = stabilization_points(ax, stab, _STATUS)
    lines = [ax.axvline(m["freq_hz"], color="tab:red", alpha=0.5, lw=1) for m in result.modes]
    ax.set_xlim(*result.band)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("model order [-]")
    ax.set_title(f"SSI-cov stabilization ({len(result.modes)} modes kept, {result.method})")
    ax.grid(True, alpha=0.3)
    axes, sv_line = [ax], None
    fd = result.fdd_result
    if sv and fd is not None:
        tw = ax.twinx()
        sel = (fd.freq >= result.band[0]) & (fd.freq <= result.band[1])
        sv_line = tw.plot(fd.freq[sel], _db(fd.sv[sel, 0]), color="k", lw=0.7,
                          label="first singular value")[0]
        tw.set_ylabel("first singular value [dB]")
        axes.append(tw)
    if points:
        ax.legend(loc="upper left", fontsize="small", ncol=len(points))
    return Plot(fig, tuple(axes), {"points": points, "mode_lines": lines, "sv_line": sv_line})


def plot_sv_spectrum(result, ax: Any = None) -> Plot:
    """Singular values of the output spectral matrix (dB) with the band, the modes and
    each mode's EFDD bell.

    Returns
    -------
    Plot
        ``artists``: ``sv_lines`` (one per singular value), ``mode_lines``, ``bells``.
    """
    fig, ax = _axes(ax, (8, 4))
    fd = result.fdd_result
    sv_lines, bells = [], []
    if fd is not None:
        for k in range(fd.sv.shape[1]):
            sv_lines.append(ax.plot(fd.freq[1:], _db(fd.sv[1:, k]), lw=0.9 if k == 0 else 0.6,
                                    label=f"s{k + 1}")[0])
        for m in fd.modes:
            if m is not None and m.get("bell_hz"):
                bells.append(ax.axvspan(*m["bell_hz"], color="tab:orange", alpha=0.15))
    lines = [ax.axvline(m["freq_hz"], color="tab:red", alpha=0.6, lw=1, ls="--")
             for m in result.modes]
    ax.axvspan(0, result.band[0], color="0.85", alpha=0.5)
    if fd is not None:
        ax.axvspan(result.band[1], fd.freq[-1], color="0.85", alpha=0.5)
        ax.set_xlim(0, fd.freq[-1])
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("singular value [dB]")
    ax.set_title("FDD: singular values of the output spectral matrix\n"
                 "grey: outside the band; orange: EFDD bells", fontsize="medium")
    ax.grid(True, alpha=0.3)
    if sv_lines:
        ax.legend(loc="upper right", fontsize="small")
    return Plot(fig, (ax,), {"sv_lines": sv_lines, "mode_lines": lines, "bells": bells})
