"""A new analysis type is one module: registered the documented way (``sysid.analyses.register``),
it is available in the manifest, ``sysid run --json``, the report and as its own command,
without any other file knowing its name."""

from __future__ import annotations

import importlib.util
import json
import sys

import numpy as np
import pytest
from click.testing import CliRunner

#: The whole toy type, as a plugin author would write it (one file).
TOY = '''
"""``rms``: the root-mean-square of one channel of a run (a toy analysis type)."""
import numpy as np

from sysid.analyses import register
from sysid.analyses.base import AnalysisType, Command, Key
from sysid.core import Result


class RmsResult(Result):
    def __init__(self, channel, rms, unit):
        self.channel, self.rms, self.unit = channel, rms, unit

    def summary(self):
        return {"channel": self.channel, "rms": self.rms, "unit": self.unit,
                "statement": f"rms of {self.channel} is {self.rms:.4g} {self.unit}"}

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame([self.summary()])

    def plot(self, ax=None, **kwargs):
        import matplotlib.pyplot as plt

        from sysid.plot import Plot

        fig, ax = plt.subplots()
        ax.bar([self.channel], [self.rms])
        return Plot(fig, ax)


class RmsAnalysis(AnalysisType):
    name = "rms"
    doc = "root-mean-square of a channel"
    keys = (Key("channel", (str,), required=True, kind="channel", doc="Channel to measure."),
            Key("scale", (float, int), 1.0, bounds=(0.0, None), doc="Factor applied first."))
    captions = {"figure": "the rms as a bar"}
    command = Command("rms", """The rms of a channel of FILE.

    Example: sysid rms run.csv --channel x --json
    """)

    def compute(self, rec, p, ctx):
        x = p["scale"] * rec[p["channel"]]
        return RmsResult(p["channel"], float(np.sqrt(np.mean(x ** 2))), rec.unit(p["channel"]))

    def rows(self, res, run, where):
        s = res.summary()
        return [{"run": run, "channel": s["channel"], "rms": f"{s['rms']:.6g}"}]

    def text(self, res, summary, paths, values):
        return [f"{paths['file']}: {summary['statement']}"]


register(RmsAnalysis())
'''


@pytest.fixture
def toy(tmp_path):
    """Import the plugin module (as ``import sysid_rms`` would), then forget it again."""
    from sysid import analyses

    path = tmp_path / "sysid_rms.py"
    path.write_text(TOY, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("sysid_rms", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["sysid_rms"] = mod
    spec.loader.exec_module(mod)
    yield mod
    sys.modules.pop("sysid_rms", None)
    analyses._REGISTRY.pop("rms", None)


def _campaign(root):
    (root / "raw").mkdir(parents=True)
    t = np.arange(1000) / 100
    x = 2.0 * np.sin(2 * np.pi * 3 * t)          # rms sqrt(2) exactly over whole periods
    (root / "raw" / "a.csv").write_text(
        "time,x [V]\n" + "".join(f"{a:.3f},{b:.12f}\n" for a, b in zip(t, x)), encoding="utf-8")
    (root / "campaign.toml").write_text(
        'name = "toy"\n[[runs]]\nid = "a"\nfile = "raw/a.csv"\nkind = "random"\n'
        '[[analyses]]\nid = "level"\ntype = "rms"\nruns = ["a"]\nchannel = "x"\nscale = 0.5\n',
        encoding="utf-8")
    return root


def test_toy_type_in_manifest_run_report_and_cli(toy, tmp_path):
    from sysid import campaign
    from sysid.cli import cli

    assert "rms" in campaign.types()
    root = _campaign(tmp_path / "experiments" / "toy")
    # the manifest checks its keys by its table
    camp = campaign.load(root)
    assert camp.analyses[0].params == {"channel": "x", "scale": 0.5}
    # sysid run --json: one entry with its result, computed
    r = CliRunner().invoke(cli, ["run", str(root), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    (entry,) = [a for a in out["analyses"] if a["type"] == "rms"]
    assert entry["id"] == "level" and entry["run"] == "a"
    assert entry["result"]["rms"] == pytest.approx(0.5 * 2.0 / np.sqrt(2), rel=1e-9)
    # the report: its section, its rows, its caption and its figure
    html = (tmp_path / "reports" / "toy" / "report.html").read_text(encoding="utf-8")
    assert "level (rms)" in html and "0.707107" in html
    assert "the rms as a bar" in html
    assert "rms of x is 0.7071 V" in html
    # its command
    r = CliRunner().invoke(cli, ["rms", str(root / "raw" / "a.csv"), "--channel", "x", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["rms"] == pytest.approx(np.sqrt(2), rel=1e-9)
    r = CliRunner().invoke(cli, ["rms", str(root / "raw" / "a.csv"), "--channel", "x"])
    assert r.exit_code == 0 and "rms of x is 1.414 V" in r.stdout
    r = CliRunner().invoke(cli, ["rms", "--help"])
    assert "Factor applied first." in r.stdout and "Example" in r.stdout


def test_toy_type_bad_input_is_one_error_line(toy, tmp_path):
    from sysid import campaign
    from sysid.cli import cli
    from sysid.errors import ManifestError

    root = _campaign(tmp_path / "experiments" / "toy")
    text = (root / "campaign.toml").read_text()
    (root / "campaign.toml").write_text(text.replace("scale = 0.5", "scale = -1"))
    with pytest.raises(ManifestError, match=r"analysis 'level': key 'scale' .* must not be "
                                            r"negative"):
        campaign.load(root)
    (root / "campaign.toml").write_text(text.replace("scale = 0.5", "offset = 1"))
    with pytest.raises(ManifestError, match="unknown key 'offset' for rms; allowed: .*scale"):
        campaign.load(root)
    r = CliRunner().invoke(cli, ["rms", str(root / "raw" / "a.csv"), "--channel", "nope"])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "nope" in r.stderr
    assert r.stderr.count("\n") == 1


def test_a_campaign_run_in_this_process_leaves_the_environment_alone(tmp_path, monkeypatch):
    """``--jobs 1`` (or a notebook) runs tasks here: the matplotlib backend they draw with must not
    leak into the environment the caller's child processes inherit (a notebook kernel started
    afterwards lost its inline figures)."""
    import os

    from sysid import campaign

    monkeypatch.delenv("MPLBACKEND", raising=False)
    root = _campaign(tmp_path / "experiments" / "toy")
    (root / "campaign.toml").write_text(
        (root / "campaign.toml").read_text().replace('type = "rms"', 'type = "psd"')
        .replace('channel = "x"\nscale = 0.5\n', 'channel = "x"\n'), encoding="utf-8")
    res = campaign.run(root, jobs=1, report=False)
    assert not res.failed and res.outcomes[0]["figures"] == ["figure.png"]
    assert "MPLBACKEND" not in os.environ
