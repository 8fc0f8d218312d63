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
  var first = d.querySelector('section');
  var yes = first ? first.querySelectorAll('td') : [], decides = '';
  for (var j = 0; j < yes.length; j++)
    if (yes[j].textContent == 'yes') decides = yes[j].parentNode.cells[0].textContent;
  p.textContent = 'IMAGES ' + imgs.length + ' LOADED ' + ok + ' FIRST '
    + (first ? first.className.replace(/ /g, '_') : 'none') + ' DECIDES ' + decides + ' END';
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
    # the first section on screen is the verdict box, and it names the deciding predictor
    first = re.search(r"FIRST (\S+) DECIDES (.*?) END", proc.stdout)
    assert first and first[1].startswith("verdict"), proc.stdout[-300:]
    env = next(a for a in demo["out"]["analyses"] if a["type"] == "flutter")["result"]
    found = {k: v for k, v in env["onset"].items() if v["found"] and v["q_low"] is not None}
    names = {"model": "model-based", "margin": "flutter margin", "damping": "damping"}
    assert first[2].startswith(names[min(found, key=lambda k: found[k]["q_low"])])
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
    assert all(abs(float(w) - 595.28) < 1 and abs(float(h) - 841.89) < 1 for w, h in sizes)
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
    # parameters as the manifest spells them, never a JSON object (issue 20, item 4)
    assert "parameters: {" not in text and '{"' not in text
    assert "channel = [acc_fwd" in text
    # every figure a task drew is also an SVG, which the PDF draws as vector: its lettering
    # is text, and every raster in the PDF (a dense artist) is at 150 dpi or more
    results = demo["root"] / "experiments" / "demo" / "results"
    pngs = sorted(results.rglob("*.png"))
    assert pngs and sorted(p.with_suffix(".png") for p in results.rglob("*.svg")) == pngs
    listing = subprocess.run(["pdfimages", "-list", str(pdf)], capture_output=True,
                             text=True).stdout.splitlines()[2:]
    ppi = [min(int(ln.split()[12]), int(ln.split()[13])) for ln in listing if ln.strip()]
    assert ppi and min(ppi) >= 149, sorted(ppi)[:5]
    assert text.count("frequency [Hz]") >= 20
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
    # issue 20, item 6: the explore extra (in the test extra) gives the zoomable view of a
    # 1200 s run light enough to send; the FRF follows the sweep's band, not fmax = 20
    m = re.search(r"explore: 5 channels, 60000 samples each, first view ([\d.]+) MB", text)
    assert m and float(m[1]) < 2.0, text[:600]
    assert "0.117 to 10.2 Hz" in text
    tables = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert any("bending-modes" in t or "q_frac" in t for t in tables)


# --------------------------------------------------------------------------
# every ±σ of the demo against the truth it was simulated from (issue 18)
# --------------------------------------------------------------------------
MODAL_TYPES = ("tfest", "hammer", "logdec", "oma")


def _demo_rows(root: Path) -> list[tuple]:
    """(analysis, run, mode, quantity, truth, estimate, std) for every estimated mode
    of a per-run modal analysis matched to the run's true mode (nearest frequency,
    within 10 %); a free decay is compared with the damped frequency it measures."""
    camp = root / "experiments" / "demo"
    truth = json.loads((camp / "truth.json").read_text())
    rows = []
    for p in sorted((camp / "results").glob("*/*/summary.json")):
        doc = json.loads(p.read_text())
        res, run = doc["result"], doc["run"]
        if doc["type"] not in MODAL_TYPES or run not in truth["runs"]:
            continue
        true_modes = truth["runs"][run].get("modes") or []
        modes = list(res.get("modes") or [])
        if doc["type"] == "logdec":
            modes = [{k: res.get(k) for k in ("freq_hz", "freq_std_hz", "zeta", "zeta_std")}]
        for m in modes:
            f = m.get("freq_hz")
            if f is None or not true_modes:
                continue
            t = min(true_modes, key=lambda t: abs(t["freq_hz"] - f))
            if abs(t["freq_hz"] - f) > 0.1 * t["freq_hz"]:
                continue
            f_true = t.get("freq_damped_hz", t["freq_hz"]) if doc["type"] == "logdec" \
                else t["freq_hz"]
            rows.append((doc["analysis"], run, t.get("name"), "freq_hz", f_true, f,
                         m.get("freq_std_hz")))
            rows.append((doc["analysis"], run, t.get("name"), "zeta", t["zeta"], m.get("zeta"),
                         m.get("zeta_std")))
    return rows


def test_every_demo_truth_within_three_sigma(demo):
    rows = _demo_rows(demo["root"])
    assert len(rows) >= 60                       # the GVT, dwells, servo and sweep fits
    far = [(a, r, m, q, t, e, s) for a, r, m, q, t, e, s in rows
           if s is not None and abs(e - t) > 3 * s]
    assert not far, "\n".join(f"{a} {r} {m} {q}: truth {t:.6g}, {e:.6g} ± {s:.2g} "
                              f"({(e - t) / s:+.1f} sigma)" for a, r, m, q, t, e, s in far)
    # a missing sigma is a warning of its own result, never a silent gap
    for a, r, m, q, t, e, s in rows:
        if s is None:
            doc = json.loads((demo["root"] / "experiments" / "demo" / "results" / a / r /
                              "summary.json").read_text())
            assert doc["result"]["warnings"], (a, r, q)


def test_demo_flutter_onsets_cover_the_truth(demo):
    camp = demo["root"] / "experiments" / "demo"
    onset = json.loads((camp / "truth.json").read_text())["flutter"]["onset_q_frac"]
    env = json.loads((camp / "results" / "envelope" / "all" / "summary.json").read_text())
    for name, o in env["result"]["onset"].items():
        if not o.get("found") or o.get("q_low") is None or o.get("q_high") is None:
            continue
        # a 90 % interval is ±1.645 sigma: three sigma is the interval widened 3/1.645 times
        half = (o["q_high"] - o["q_low"]) / 2 * 3 / 1.645
        mid = (o["q_high"] + o["q_low"]) / 2
        assert abs(onset - mid) <= half, (name, onset, o)


def test_report_opens_with_the_verdict_box(demo):
    html = (demo["root"] / "reports" / "demo" / "report.html").read_text(encoding="utf-8")
    first = re.search(r"<section id=\"s1\"([^>]*)>(.*?)</section>", html, re.S)
    assert first and "verdict" in first.group(1)
    box = first.group(2)
    out = demo["out"]
    env = next(a for a in out["analyses"] if a["type"] == "flutter")["result"]
    assert ("STOP" if env["stop"] else "GO") in box
    assert f"q_frac = {env['next_q']:g}" in box
    # the deciding predictor is the one with the lowest 90 % lower bound, and it is named
    found = {k: v for k, v in env["onset"].items() if v["found"] and v["q_low"] is not None}
    decided = min(found, key=lambda k: found[k]["q_low"])
    names = {"model": "model-based", "margin": "flutter margin", "damping": "damping"}
    row = re.search(r"<tr><td>([^<]*)</td>(?:<td>[^<]*</td>){3}<td>yes</td></tr>", box)
    assert row and row.group(1).startswith(names[decided])
    assert f"{out['warnings']} warning(s)" in box
    # every damping trend, actuator-driven and output-only, with its reading
    for name in ("damping-trend", "bending2-damping-trend"):
        trend = next(a for a in out["analyses"] if a["id"] == name)["result"]
        reading = ("rises" if trend["slope"] > 0 else "FALLS") if trend["significant"] \
            else "no significant trend"
        assert re.search(rf"<tr><td>{name}</td>.*?<td>{reading}</td>", box), name
    # the first bending's damping (sweeps up to q 1.0) turns over before flutter, as in
    # truth (its maximum at q_frac 0.75): the box says so
    assert re.search(r"<tr><td>bending-damping-trend</td>.*?<td>TURNS OVER at q_frac", box)


def test_demo_bending_damping_turnover_where_the_truth_has_it(demo):
    camp = demo["root"] / "experiments" / "demo"
    truth = json.loads((camp / "truth.json").read_text())["flutter"]["modes_vs_q"]
    z = {r["q_frac"]: next(m["zeta"] for m in r["modes"] if m["name"] == "bending1")
         for r in truth if r["q_frac"] <= 1.0 + 1e-9}
    q_max = max(z, key=z.get)                                   # 0.75 on a 0.05 grid
    res = json.loads((camp / "results" / "bending-damping-trend" / "all" /
                      "summary.json").read_text())["result"]
    assert res["model"] == "quadratic" and res["turnover"]["kind"] == "maximum"
    t = res["turnover"]
    assert abs(t["x"] - q_max) <= 2 * t["x_std"] + 0.05, (t, q_max)
    assert any("turns over" in w for w in res["warnings"])


def test_demo_second_bending_damping_from_turbulence_runs(demo):
    """Issue 22: the second bending (~10.3 Hz, beyond the servos) from output-only
    modal analysis of the turbulence runs: frequency and damping within 2σ of truth
    at every q, and the damping trend against q rising, as in truth, with the true
    slope inside its 90 % interval."""
    camp = demo["root"] / "experiments" / "demo"
    truth = json.loads((camp / "truth.json").read_text())
    qs, true_z = [], []
    for k in range(1, 6):
        run = f"turb-q{2 * k:02d}"
        res = json.loads((camp / "results" / "turbulence-modes" / run /
                          "summary.json").read_text())["result"]
        t = next(m for m in truth["runs"][run]["modes"] if m["name"] == "bending2")
        found = [m for m in res["modes"] if abs(m["freq_hz"] / t["freq_hz"] - 1) < 0.03]
        assert len(found) == 1, (run, res["modes"])
        m = found[0]
        assert abs(m["freq_hz"] - t["freq_hz"]) <= 2 * m["freq_std_hz"], (run, m, t)
        assert abs(m["zeta"] - t["zeta"]) <= 2 * m["zeta_std"], (run, m, t)
        qs.append(truth["runs"][run]["tags"]["q_frac"])
        true_z.append(t["zeta"])
    import numpy as np

    true_slope = float(np.polyfit(qs, true_z, 1)[0])
    trend = json.loads((camp / "results" / "bending2-damping-trend" / "all" /
                        "summary.json").read_text())["result"]
    assert true_slope > 0 and trend["slope"] > 0
    assert abs(trend["slope"] - true_slope) <= 1.645 * trend["slope_std"]


def test_demo_vane_column_with_the_adjusted_model_fixed(demo):
    """Issue 22, item 4: the gust vane's B column fitted to one gust run with the model
    adjustment's fitted model fixed (manifest 'of'), its σ including that model's own
    uncertainty: every entry within 2σ of truth, the bending entry (what drives the
    strain) within 2 %, and the time-domain fit on the other gust run above 90 %."""
    camp = demo["root"] / "experiments" / "demo"
    truth = json.loads((camp / "truth.json").read_text())["greybox"]["vane_column"]
    folder = camp / "results" / "vane-column" / "all"
    res = json.loads((folder / "summary.json").read_text())["result"]
    free = {k: v for k, v in res["column_std"].items() if v is not None}
    assert set(free) == {"q", "eta1_dot", "eta2_dot"}
    for st, sd in free.items():
        assert abs(res["column"][st] - truth[st]) <= 2 * sd, (st, res["column"][st], sd)
    assert res["column"]["eta1_dot"] == pytest.approx(truth["eta1_dot"], rel=0.02)
    assert any("uncertainty of the fixed model" in n for n in res["notes"])
    assert res["validation"]["run"] == "gust-q06b"
    assert min(res["validation"]["fit_percent"].values()) > 90
    assert (folder / "column_frf.png").is_file() and (folder / "time_history.png").is_file()
