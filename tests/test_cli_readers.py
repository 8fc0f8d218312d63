"""The command line over the newer readers: --var for MAT structs (info, ingest, the
manifest's ``variables``), LabVIEW spectrum files described in text mode."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.io
from click.testing import CliRunner

from sysid import campaign
from sysid.cli import cli


@pytest.fixture
def structs(tmp_path):
    t = np.arange(500) / 100.0
    fe = {"Out": {"Time": t, "Acc": np.vstack([np.sin(t), np.cos(t)])}}
    al = {"Out": {"Time": t[:300], "Acc": np.vstack([np.sin(t[:300])])}}
    p = tmp_path / "gvt.mat"
    scipy.io.savemat(p, {"Fe": fe, "Al": al})
    return p


def test_var_picks_a_struct_in_info_and_ingest(structs, tmp_path):
    res = CliRunner().invoke(cli, ["info", str(structs), "--var", "Fe", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert [c["name"] for c in out["channels"]] == ["Fe.Out.Acc_1", "Fe.Out.Acc_2"]
    assert out["fs"] == pytest.approx(100.0)
    res = CliRunner().invoke(cli, ["info", str(structs), "--var", "Nope"])
    assert res.exit_code == 2 and "Fe" in res.stderr and res.stderr.count("\n") == 1
    res = CliRunner().invoke(cli, ["ingest", str(structs), "--out", str(tmp_path / "st"),
                                   "--var", "Al", "--json"])
    assert res.exit_code == 0, res.output
    [run] = json.loads(res.stdout)["runs"]
    assert run["n_samples"] == 300


def test_manifest_variables_key(structs, tmp_path):
    root = structs.parent
    (root / "campaign.toml").write_text(
        '[[runs]]\nid = "fe"\nfile = "gvt.mat"\nvariables = "Fe.Out"\n'
        '[[runs]]\nid = "al"\nfile = "gvt.mat"\nvariables = ["Al"]\n')
    entries = {e.id: e for e in campaign.ingest(root)}
    assert entries["fe"].n_samples == 500 and entries["al"].n_samples == 300
    (root / "campaign.toml").write_text('[[runs]]\nid = "fe"\nfile = "gvt.mat"\nvariables = 3\n')
    with pytest.raises(campaign.manifest.ManifestError, match="variables must be a name"):
        campaign.load(root)


def test_lvm_spectrum_in_text_mode(shared_data):
    f = shared_data / "cantilever-ds4-fft" / "FFT_data.lvm"
    if not f.exists():
        pytest.skip("cantilever data not present")
    res = CliRunner().invoke(cli, ["info", str(f)])
    assert res.exit_code == 0, res.output
    assert "spectrum (dB)" in res.stdout and "df 0.085333 Hz" in res.stdout
