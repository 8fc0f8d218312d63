"""Campaign report: self-contained HTML and a PDF, from the store, written atomically."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from sysid import campaign
from sysid.campaign.report import store_report as build_report
from sysid.report import Section


def _campaign(tmp_path):
    root = tmp_path / "exp"
    (root / "raw").mkdir(parents=True)
    for name, f in (("a", 1.0), ("b", 2.5)):
        t = np.arange(500) / 50
        rows = "".join(f"{tt:.4f},{np.sin(2 * np.pi * f * tt):.6f}\n" for tt in t)
        (root / "raw" / f"{name}.csv").write_text("time,strain [ue]\n" + rows)
    (root / "campaign.toml").write_text(
        'name = "tiny"\ndescription = "two dwells"\n'
        '[[runs]]\nid = "dwell-a"\nfile = "raw/a.csv"\nkind = "dwell"\n[runs.tags]\nq_frac = 0.2\n'
        '[[runs]]\nid = "dwell-b"\nfile = "raw/b.csv"\nkind = "dwell"\n[runs.tags]\nq_frac = 0.4\n'
    )
    campaign.ingest(root)
    return campaign.load(root)


def test_report_html_and_pdf(tmp_path):
    import pandas as pd

    camp = _campaign(tmp_path)
    extra = Section("Damping", "from a result table", [pd.DataFrame({"zeta": [0.0123]})])
    out = build_report(camp, tmp_path / "reports" / "tiny", sections=[extra])
    html = out["html"].read_text()
    assert "Test campaign: tiny" in html and "dwell-a" in html and "dwell-b" in html
    assert "0.0123" in html  # numbers come from the tables handed in, unchanged
    assert len(re.findall(r'src="data:image/png;base64,', html)) == 2  # one figure per run
    assert "http" not in html.split("<body>")[1]  # self-contained: no external resources
    assert out["pdf"].read_bytes().startswith(b"%PDF")
    assert not list((tmp_path / "reports" / "tiny").glob(".*tmp"))
    if shutil.which("pdfinfo") is None:
        pytest.skip("poppler-utils (pdfinfo, pdftotext) is not installed")
    # the content flows onto A4 portrait pages: the catalog, the extra table, 2 run figures
    info = subprocess.run(["pdfinfo", "-f", "1", "-l", "99", str(out["pdf"])],
                          capture_output=True, text=True).stdout
    sizes = re.findall(r"Page\s+\d+ size:\s+([\d.]+) x ([\d.]+) pts", info)
    assert 1 <= len(sizes) <= 3
    assert all(abs(float(w) - 595.28) < 1 and abs(float(h) - 841.89) < 1 for w, h in sizes)
    text = subprocess.run(["pdftotext", "-layout", str(out["pdf"]), "-"], capture_output=True,
                          text=True).stdout
    for word in ("Test campaign: tiny", "two dwells", "dwell-a", "dwell-b", "0.0123",
                 "Run dwell-a", "strain"):
        assert word in text, word


def test_report_of_a_run_ingested_with_allow_nan(tmp_path):
    root = tmp_path / "gaps"
    (root / "raw").mkdir(parents=True)
    rows = "".join(f"{k / 50:.4f},{'' if 100 <= k < 110 else np.sin(k / 5):}\n"
                   for k in range(500))
    (root / "raw" / "g.csv").write_text("time,strain [ue]\n" + rows)
    (root / "campaign.toml").write_text(
        'name = "gaps"\n[[runs]]\nid = "gappy"\nfile = "raw/g.csv"\nallow_nan = true\n')
    [e] = campaign.ingest(root)
    assert e.nan_samples == {"strain": 10}
    out = build_report(campaign.load(root), tmp_path / "reports" / "gaps")
    html = out["html"].read_text()
    assert "gappy" in html and len(re.findall(r'src="data:image/png;base64,', html)) == 1


def test_thinned_plot_keeps_the_envelope_across_nan():
    import warnings

    from sysid.plot.record import _thin

    x = np.sin(np.arange(40_000) / 50.0)
    x[1000:1010] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tt, xx = _thin(np.arange(x.size) / 100.0, x, 2000)
    assert np.isfinite(xx).all()  # a partly missing bin still has its min and max
    assert xx.max() == np.nanmax(x) and xx.min() == np.nanmin(x)


def test_pdf_table_keeps_every_word_of_a_wide_table_whole(tmp_path):
    """Issue 20, item 4: a table wider than the page narrows its columns, but never
    below its longest word: no header or cell word is broken across lines ("agains/t",
    "quadrati/c", "duratio/ns" before)."""

    import pandas as pd

    if shutil.which("pdftotext") is None:
        pytest.skip("poppler-utils (pdftotext) is not installed")
    words = ["against", "quadratic", "durations", "preferred", "structure", "bandwidth"]
    df = pd.DataFrame([{f"{w} {k}": f"{w} and a long cell text number {k} that wraps"
                        for k, w in enumerate(words * 2)}])
    camp = _campaign(tmp_path)
    out = build_report(camp, tmp_path / "reports" / "tiny",
                       sections=[Section("Wide", "twelve columns", [df])])
    text = subprocess.run(["pdftotext", "-raw", str(out["pdf"]), "-"], capture_output=True,
                          text=True).stdout
    lines = [ln.strip() for ln in text.splitlines()]
    for w in words:
        assert len(re.findall(rf"\b{w}\b", text)) >= 4, w          # 2 headers, 2 cells
        broken = [(a, b) for a, b in zip(lines, lines[1:]) for cut in range(2, len(w) - 1)
                  if a.endswith(w[:cut]) and b.startswith(w[cut:])]
        assert not broken, (w, broken[:3])


def test_svg_for_print_rasterizes_dense_artists_only_and_keeps_lettering_as_text():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sysid.plot import svg_bytes

    fig, ax = plt.subplots()
    dense, = ax.plot(np.random.default_rng(0).normal(size=20000), label="long record")
    sparse, = ax.plot([0, 10000, 20000], [0, 1, 0], label="fit")
    ax.set_xlabel("frequency [Hz]")
    ax.legend()
    svg = svg_bytes(fig).decode()
    plt.close(fig)
    assert svg.count("<image") == 1                 # the 20000-point line, as pixels
    assert "frequency [Hz]" in svg and "long record" in svg    # text, not outlines
    assert len(svg) < 400_000                       # 20000 vector points would be more
    # a 3000-point line (a free decay) stays a vector path: cheaper than a figure-sized
    # raster and its PNG encoding
    fig, ax = plt.subplots()
    ax.plot(np.sin(np.arange(3000) / 5.0))
    svg = svg_bytes(fig).decode()
    plt.close(fig)
    assert "<image" not in svg
    assert not dense.get_rasterized() and not sparse.get_rasterized()   # left as it was
