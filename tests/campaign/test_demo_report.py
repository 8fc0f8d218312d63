"""``sysid demo`` end to end: every manifest analysis in the report with its figure
and numbers, the summary table, the HTML in headless Chromium (every image loaded,
no console errors), the PDF all A4 with headings on every page."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

IN_CI = os.environ.get("CI") == "true"


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        if IN_CI:  # .ci/run installs it: missing there is a broken install step
            pytest.fail(f"{name} is not installed")
        pytest.skip(f"{name} is not installed (.ci/run installs it)")
    return path


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    root = tmp_path_factory.mktemp("demo-root")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    # how long it takes is a benchmark figure (tests/benchmarks/bench_demo.py), not a test
    proc = subprocess.run([sys.executable, "-m", "sysid", "demo", "--root", str(root),
                           "--json"], capture_output=True, text=True, env=env,
                          timeout=3600)                    # a hang guard only
    assert proc.returncode == 0, proc.stderr[-2000:]
    return {"root": root, "out": json.loads(proc.stdout), "stderr": proc.stderr}


def test_demo_runs_every_analysis(demo):
    out = demo["out"]
    manifest = tomllib.loads((demo["root"] / "experiments" / "demo" / "campaign.toml")
                             .read_text())
    assert out["failed"] == 0, [a for a in out["analyses"] if "error" in a]
    ids = {a["id"] for a in manifest["analyses"]}
    assert {a["id"] for a in out["analyses"]} == ids
    assert {a["type"] for a in manifest["analyses"]} >= {
        "tfest", "peaks", "frf", "logdec", "hammer", "greybox", "trends", "compare",
        "linearity", "correlate", "flutter"}
    assert "error" not in demo["stderr"]


def test_html_report_holds_every_analysis_with_figure_and_numbers(demo):
    html = (demo["root"] / "reports" / "demo" / "report.html").read_text()
    out = demo["out"]
    assert "<h2>Summary</h2>" in html and "Servo models" in html
    assert "Modal frequencies and damping" in html and "Test against model" in html
    assert "Provenance" in html and "Package versions" in html
    sections = re.split(r"<section id=", html)
    flutter = {a["id"] for a in out["analyses"] if a["type"] == "flutter"}
    assert flutter
    [env] = [s for s in sections if "<h2>Envelope</h2>" in s]
    for aid in flutter:   # the envelope analyses have the Envelope section
        res = next(a for a in out["analyses"] if a["id"] == aid)["result"]
        assert res["statement"].split(";")[0] in env
        for name in ("model-based (A(q) fitted jointly)", "flutter margin (Z-W)",
                     "damping extrapolation"):
            assert name in env
        assert "data:image/png;base64," in env and "The mode pair across the runs" in env
    for aid in {a["id"] for a in out["analyses"]} - flutter:
        [sec] = [s for s in sections if re.search(rf"<h2>{re.escape(aid)} \(", s)]
        assert "data:image/png;base64," in sec, aid       # its figure
        assert "<td>" in sec, aid                          # its numbers
    tf = next(a for a in out["analyses"] if a["id"] == "servo-tf")["result"]
    assert f"{tf['fit_percent']:.2f}" in html              # the same numbers as the JSON
    assert "http://" not in html and "https://" not in html  # self-contained


def test_html_report_in_headless_chromium(demo, tmp_path):
    chromium = _tool("chromium")
    report = demo["root"] / "reports" / "demo" / "report.html"
    probe = report.parent / "probe.html"
    probe.write_text("""<!DOCTYPE html><html><body><iframe id="f" src="report.html"
 style="width:1200px;height:800px"></iframe><script>
document.getElementById('f').onload = function () {
  var d = document.getElementById('f').contentDocument, imgs = d.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) if (imgs[i].complete && imgs[i].naturalWidth > 0) ok++;
  var p = document.createElement('pre'); p.id = 'result';
  p.textContent = 'IMAGES ' + imgs.length + ' LOADED ' + ok;
  document.body.appendChild(p);
};</script></body></html>""")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}", "--allow-file-access-from-files"]
    try:
        proc = subprocess.run([chromium, *flags, "--enable-logging=stderr", "--v=0",
                               "--virtual-time-budget=15000", "--dump-dom", probe.as_uri()],
                              capture_output=True, text=True, timeout=120)
        shot = tmp_path / "report.png"
        subprocess.run([chromium, *flags, "--window-size=1200,2400",
                        f"--screenshot={shot}", report.as_uri()],
                       capture_output=True, text=True, timeout=120)
    finally:
        probe.unlink()
    m = re.search(r"IMAGES (\d+) LOADED (\d+)", proc.stdout)
    assert m, proc.stdout[-500:] + proc.stderr[-2000:]
    n, ok = int(m[1]), int(m[2])
    assert n >= len({a["id"] for a in demo["out"]["analyses"]}) and ok == n
    console = [ln for ln in proc.stderr.splitlines() if "CONSOLE" in ln and "report.html" in ln]
    assert not console, console
    assert shot.stat().st_size > 20_000


def test_pdf_pages_are_a4_with_headings(demo, tmp_path):
    _tool("pdftoppm")
    pdftotext = _tool("pdftotext")
    pdf = demo["root"] / "reports" / "demo" / "report.pdf"
    info = subprocess.run(["pdfinfo", "-f", "1", "-l", "999", str(pdf)], capture_output=True,
                          text=True).stdout
    sizes = re.findall(r"Page\s+\d+ size:\s+([\d.]+) x ([\d.]+) pts", info)
    assert len(sizes) >= 10
    assert all(abs(float(w) - 595.44) < 1 and abs(float(h) - 841.68) < 1 for w, h in sizes)
    text = subprocess.run([pdftotext, "-layout", str(pdf), "-"], capture_output=True,
                          text=True).stdout
    pages = text.split("\f")[:len(sizes)]
    aids = {a["id"] for a in demo["out"]["analyses"]}
    for k, page in enumerate(pages):
        assert "sysid report: demo" in page and f"page {k + 1}" in page, k
        heads = {"Summary", "Envelope", "Runs", "Provenance", "Test campaign: demo"} | {
            f"{a} (" for a in aids}
        assert any(h in page for h in heads), (k, page[:300])
    flutter = {a["id"] for a in demo["out"]["analyses"] if a["type"] == "flutter"}
    for aid in aids - flutter:
        assert f"{aid} (" in text
    assert "Envelope" in text and all(f"{aid}: predicted onset" in text for aid in flutter)
    first = subprocess.run(["pdftoppm", "-png", "-r", "50", "-f", "1", "-l", "2", str(pdf),
                            str(tmp_path / "page")], capture_output=True)
    assert first.returncode == 0 and len(list(tmp_path.glob("page*.png"))) == 2


def test_explore_notebook_runs(demo):
    import nbclient  # the test extra
    import nbformat

    folder = demo["root"] / "experiments" / "demo"
    nb = nbformat.read(folder / "explore.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                                     resources={"metadata": {"path": str(folder)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = json.dumps([o.get("text", "") for o in outputs])
    assert "zeta = " in text
    assert any("image/png" in o.get("data", {}) for o in outputs)      # a re-plotted figure
