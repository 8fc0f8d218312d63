"""Manifest values are type-checked, never coerced (issue 11, items 13 and 14)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from sysid import campaign
from sysid.cli import cli
from sysid.errors import ManifestError

RUN = '[[runs]]\nid = "r"\nfile = "raw/r.csv"\n'


@pytest.fixture
def root(tmp_path):
    r = tmp_path / "camp"
    (r / "raw").mkdir(parents=True)
    t = np.arange(200) / 100
    (r / "raw" / "r.csv").write_text("time,y\n" + "".join(f"{a:.2f},{np.sin(a):.5f}\n"
                                                          for a in t))
    return r


@pytest.mark.parametrize("manifest, match", [
    (RUN + "[runs.tags]\nwhen = 2026-01-02\n", r"tags.when must be a string, number"),
    (RUN + "[runs.tags]\nwhen = 2026-01-02T10:00:00\n", r"tags.when must be"),
    ('[[runs]]\nid = "r"\nfile = 42\n', r"file must be str, got int"),
    (RUN + "fs = true\n", r"fs must be int or float, got bool"),
    (RUN + 'allow_nan = "false"\n', r"allow_nan must be bool, got str"),
    ('[[runs]]\nid = { a = 1 }\nfile = "raw/r.csv"\n', r"id must be a string, got dict"),
    ('[[runs]]\nid = "a\\nb"\nfile = "raw/r.csv"\n', r"must be a plain name"),
    ('[[runs]]\nid = " "\nfile = "raw/r.csv"\n', r"must be a plain name"),
    ('[[runs]]\nid = "a\\u0000"\nfile = "raw/r.csv"\n', r"must be a plain name"),
    (RUN + "[runs.channels.y]\nunit = { si = \"m\" }\n", r"channels.y.unit must be str"),
    (RUN + '[runs.channels.y]\nrename = ""\n', r"channels.y.rename must not be empty"),
    (RUN + 'format = "bogus"\n', r"format 'bogus' is not one of"),
    (RUN + '[[analyses]]\ntype = "psd"\nruns = ["r"]\nwindow = 3\n',
     r"analysis 'psd': key 'window' \(--window\) must be str"),
])
def test_wrong_types_are_refused(root, manifest, match):
    (root / "campaign.toml").write_text(manifest)
    with pytest.raises(ManifestError, match=match):
        campaign.load(root)
    res = CliRunner().invoke(cli, ["run", str(root)])
    assert res.exit_code == 2 and res.stderr.startswith("error: ")
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr


def test_a_symlink_loop_as_a_run_file(root):
    (root / "raw" / "loop.csv").symlink_to(root / "raw" / "loop.csv")
    (root / "campaign.toml").write_text('[[runs]]\nid = "r"\nfile = "raw/loop.csv"\n')
    res = CliRunner().invoke(cli, ["run", str(root)])
    assert res.exit_code == 2 and res.stderr.startswith("error: ") and "loop.csv" in res.stderr


def test_nan_option_on_the_command_line(root):
    res = CliRunner().invoke(cli, ["hammer", str(root / "raw" / "r.csv"), "--force", "y",
                                   "--response", "y", "--record-length", "nan"])
    assert res.exit_code == 2 and "must be finite" in res.stderr
