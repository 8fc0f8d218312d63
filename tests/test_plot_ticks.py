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


def test_a_psd_over_eight_decades_is_labelled_at_its_powers_of_ten_without_mathtext():
    """Wide log axes: decade labels as plain text (``10⁻²``, ``0.1``, ``100``), no minor
    ticks (72 of them were half a PSD figure's drawing time); a narrow one keeps 2..9."""
    import matplotlib.pyplot as plt

    from sysid.core import Spectrum

    f = np.linspace(0.0, 25.0, 2049)
    psd = 1e-3 + 1e5 / (1 + ((f - 1.4) / 0.01) ** 2)
    p = Spectrum(f, psd[None, :], ["strain"], ["ustrain"]).plot()
    fig = p.figure
    fig.canvas.draw()
    ax = p.axes[0]
    lo, hi = ax.get_ylim()
    shown = [t.get_text() for t, v in zip(ax.get_yticklabels(), ax.get_yticks()) if lo <= v <= hi]
    assert "10⁻²" in shown and "0.1" in shown and "1" in shown and "10⁴" in shown, shown
    assert not any("$" in s for s in shown)
    assert ax.yaxis.get_minorticklocs().size == 0
    plt.close(fig)
    # a narrow log axis: 1-2-5 labels and minor ticks at 2..9
    fig, ax = plt.subplots()
    ax.loglog([0.3, 3.0], [1.0, 2.0])
    from sysid.plot import log_ticks

    log_ticks(ax)
    fig.canvas.draw()
    assert ax.xaxis.get_minorticklocs().size >= 8
    lo, hi = ax.get_xlim()
    assert [t.get_text() for t, v in zip(ax.get_xticklabels(), ax.get_xticks())
            if lo <= v <= hi] == ["0.5", "1", "2"]
    plt.close(fig)
