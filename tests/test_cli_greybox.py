"""`sysid greybox`: JSON contract, fitted model file, clean errors."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from sysid.cli import cli
from sysid.fit.greybox import modal_table
from sysid.io.model import read_ss_model as load_model, write_ss_model as save_model
from sysid.io import parquet


def _articles():
    # the simulated articles live with the fit tests (test modules are not a package)
    path = Path(__file__).parent / "fit" / "test_greybox.py"
    spec = importlib.util.spec_from_file_location("greybox_articles", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    art = _articles()
    true, prior = art.make_article(3)
    recs = art.sweeps(true, 3, duration=90.0)
    root = tmp_path_factory.mktemp("greybox")
    runs = []
    for rec in recs:
        p = root / f"{rec.id}.parquet"
        parquet.write(rec, p)
        runs.append(str(p))
    model = root / "wing.toml"
    save_model(art.model_of(prior), model)
    return {"art": art, "true": true, "prior": prior, "recs": recs, "runs": runs,
            "model": str(model), "root": root}


def test_greybox_json_and_fitted_file(campaign):
    out = campaign["root"] / "wing_fitted.toml"
    res = CliRunner().invoke(cli, ["greybox", campaign["model"], *campaign["runs"],
                                   "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    for key in ("A", "B", "C", "D", "fit_percent", "modes", "fit_percent_prior", "parameters"):
        assert key in d
    assert np.asarray(d["A"]).shape == (6, 6) and np.asarray(d["B"]).shape == (6, 3)
    pairs = {f"{y}/{u}" for y in ("pitch", "strain")
             for u in ("elevator", "aileron_in", "aileron_out")}
    assert set(d["fit_percent"]) == pairs == set(d["fit_percent_prior"])
    assert all(d["fit_percent"][k] > d["fit_percent_prior"][k] for k in pairs)
    assert len(d["modes"]) == 3
    assert set(d["modes"][0]) >= {"freq_hz", "zeta", "participation"}
    truth = modal_table(campaign["true"][0], campaign["art"].STATES)
    for m, t in zip(d["modes"], truth):
        assert m["freq_hz"] == pytest.approx(t["freq_hz"], rel=0.01)
        assert m["zeta"] == pytest.approx(t["zeta"], rel=0.10)
    fitted = load_model(out)
    np.testing.assert_allclose(fitted.A, d["A"], rtol=1e-12)
    assert {p["entry"] for p in d["parameters"]} >= {"A[q,theta]", "B[q,elevator]"}


def test_greybox_table_output(campaign):
    # one run is enough for the table (and keeps the test short)
    res = CliRunner().invoke(cli, ["greybox", campaign["model"], campaign["runs"][0],
                                   "--fmin", "0.2", "--fmax", "14"])
    assert res.exit_code == 0, res.output
    assert "pitch/elevator" in res.output and "A[q,theta]" in res.output
    assert "pitch/aileron_in" not in res.output
    assert "fitted Hz" in res.output
    # the aileron columns are not seen by an elevator sweep: said, not fitted
    assert "kept at the prior (no run moves their input): B[q,aileron_in]" in res.output


def test_greybox_run_missing_output(campaign):
    rec = campaign["recs"][0]
    bad = campaign["root"] / "no_strain.parquet"
    parquet.write(rec.select(["elevator", "aileron_in", "aileron_out", "pitch"])
                  .replace(id="no_strain"), bad)
    out = campaign["root"] / "never.toml"
    res = CliRunner().invoke(cli, ["greybox", campaign["model"], str(bad), "--out", str(out)])
    assert res.exit_code == 2
    assert f"error: {bad}: model output(s) strain not in the run; the run has: " \
           "elevator, aileron_in, aileron_out, pitch" in res.stderr
    assert "Traceback" not in res.output and not out.exists()


def test_greybox_unstable_prior_and_bad_model(campaign, tmp_path):
    art = campaign["art"]
    A = campaign["prior"][0].copy()
    A[3, 3] = 1.0
    model = tmp_path / "unstable.toml"
    save_model(art.model_of((A,) + tuple(campaign["prior"][1:])), model)
    res = CliRunner().invoke(cli, ["greybox", str(model), *campaign["runs"]])
    assert res.exit_code == 2
    assert res.stderr.startswith(f"error: {model}: prior model is unstable: eigenvalue")
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(campaign["model"]).read_text().replace('outputs = ["pitch", "strain"]',
                                                               'outputs = ["pitch"]'))
    res = CliRunner().invoke(cli, ["greybox", str(bad), *campaign["runs"]])
    assert res.exit_code == 2
    assert "matrix C has shape 2x6, expected 1x6 (outputs x states)" in res.stderr


def test_greybox_bad_model_tables_and_run_at_rest(campaign, tmp_path):
    """Exit 2 with one error: line naming the file (was exit 1, "internal error")."""
    bad = tmp_path / "ties.toml"
    bad.write_text(Path(campaign["model"]).read_text().replace("[free]",
                                                               'ties = ["elevator"]\n[free]'))
    res = CliRunner().invoke(cli, ["greybox", str(bad), *campaign["runs"]])
    assert res.exit_code == 2
    assert res.stderr.startswith(f"error: {bad}: [ties] must be a table")
    rec = campaign["recs"][0]
    rng = np.random.default_rng(0)
    data = rec.data.copy()
    data[:, :3] = 0.04 * rng.standard_normal((rec.n_samples, 3))   # pots of resting surfaces
    rest = campaign["root"] / "gust.parquet"
    parquet.write(rec.replace(data=data, id="gust"), rest)
    out = tmp_path / "never.toml"
    res = CliRunner().invoke(cli, ["greybox", campaign["model"], campaign["runs"][0], str(rest),
                                   "--out", str(out)])
    assert res.exit_code == 2 and not out.exists()
    assert res.stderr.startswith(f"error: {rest}: excites none of the model's inputs")
    assert len(res.stderr.strip().splitlines()) == 1


def test_greybox_new_input_fits_the_vane_column(tmp_path):
    """`--new-input NAME`: the B column of NAME with the rest of MODEL.toml fixed."""
    path = Path(__file__).parent / "fit" / "test_greybox_column.py"
    spec = importlib.util.spec_from_file_location("greybox_column_runs", path)
    col = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(col)
    true, _ = col.ART.make_article(4)
    model = tmp_path / "fitted.toml"
    save_model(col.ART.model_of(true), model)
    runs = []
    for seed in (11, 12):
        p = tmp_path / f"gust{seed}.parquet"
        parquet.write(col.gust_run(true, seed), p)
        runs.append(str(p))
    out = tmp_path / "with_vane.toml"
    res = CliRunner().invoke(cli, ["greybox", str(model), *runs, "--new-input", "gust_vane",
                                   "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    for key in ("column", "column_std", "fit_percent", "fit_percent_frf", "warnings"):
        assert key in d
    assert d["column"]["eta2_dot"] == pytest.approx(400.0, rel=0.02)
    assert d["column"]["eta1_dot"] == pytest.approx(-30.0, rel=0.02)
    assert d["column_std"]["theta"] is None and d["column_std"]["q"] > 0
    assert min(d["fit_percent"].values()) > 90
    saved = load_model(out)
    assert saved.inputs[-1] == "gust_vane"
    assert saved.B[5, -1] == pytest.approx(400.0, rel=0.02)
    text = CliRunner().invoke(cli, ["greybox", str(model), *runs, "--new-input", "gust_vane"])
    assert text.exit_code == 0, text.output
    assert "B column of gust_vane" in text.stdout and "eta2_dot" in text.stdout
    bad = CliRunner().invoke(cli, ["greybox", str(model), runs[0], "--new-input", "wind"])
    assert bad.exit_code == 2 and "wind" in bad.output and "error:" in bad.output
