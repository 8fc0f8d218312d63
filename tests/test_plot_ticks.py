"""Log frequency axes that span a decade or two are labelled readably (issue 20, item 3):
plain numbers at 1-2-5, no labelled minor ticks that overlap (``3×10⁻¹4×10⁻¹``)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from sysid.core import FRF  # noqa: E402


def test_frf_plot_over_a_short_band_has_plain_major_and_silent_minor_labels():
    f = np.linspace(0.2, 4.0, 400)
    h = 1.0 / (1 - (f / 1.4) ** 2 + 0.05j * f / 1.4)
    frf = FRF(f, h[None, None, :], ["u"], ["y"])
    p = frf.plot()
    fig = p.figure
    fig.canvas.draw()
    ax = p.axes[-1]
    lo, hi = ax.get_xlim()
    major = [t.get_text() for t, v in zip(ax.get_xticklabels(), ax.get_xticks())
             if lo <= v <= hi]
    assert major == ["0.2", "0.5", "1", "2"], major
    assert not any(t.get_text() for t in ax.get_xminorticklabels())
