"""The report's "Since the last report" section (issue 20, item 5): after a test day, the
runs added, the numbers that moved beyond their combined σ and the new warnings."""

from __future__ import annotations

import re
import shutil
import tomllib

import tomli_w

from sysid.campaign import runner

from .conftest import ANALYSES, make_campaign


def _section(html: str) -> str:
    m = re.search(r"<h2>Since the last report</h2>(.*?)</section>", html, re.S)
    assert m, "no 'Since the last report' section"
    return m.group(1)


def test_changes_since_the_last_report(demo_folder, tmp_path):
    analyses = [a for a in ANALYSES if a["id"] in ("dwell-damping", "damping-trend")]
    folder = make_campaign(demo_folder, tmp_path, analyses=analyses,
                           runs=["dwell-q00", "dwell-q04"])
    report = tmp_path / "reports" / "small" / "report.html"
    runner.run(folder)
    first = _section(report.read_text(encoding="utf-8"))
    assert "first report of this campaign" in first

    # the next test day: a run at a new q is added, and dwell-q04's log is replaced
    # by the one at q 0.8 (its damping is several σ away)
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    src = tomllib.loads((demo_folder / "campaign.toml").read_text())
    new = next(r for r in src["runs"] if r["id"] == "dwell-q02")
    shutil.copy2(demo_folder / new["file"], folder / new["file"])
    doc["runs"].append(new)
    (folder / "campaign.toml").write_text(tomli_w.dumps(doc))
    shutil.copy2(demo_folder / "raw" / "dwell_q08.csv", folder / "raw" / "dwell_q04.csv")
    runner.run(folder)
    sec = _section(report.read_text(encoding="utf-8"))
    assert "1 new run(s), 0 removed" in sec and "New runs: dwell-q02." in sec
    rows = re.findall(r"<tr><td>([^<]*)</td><td>([^<]*)</td><td>([^<]*)</td>"
                      r"<td>([^<]*)</td></tr>", sec)
    moved = {r[0]: float(r[3]) for r in rows}
    assert "dwell-damping dwell-q04 mode 1 zeta" in moved
    assert abs(moved["dwell-damping dwell-q04 mode 1 zeta"]) > 1.96
    assert "dwell-damping dwell-q00 mode 1 zeta" not in moved        # unchanged run

    # an unchanged rerun keeps the report (and what it compares with)
    again = runner.run(folder)
    assert _section(report.read_text(encoding="utf-8")) == sec
    assert again is not None
