"""A campaign's greybox analysis with ``new_input``: the manifest reaches
``fit_input_column`` and its result has ``column``, ``column_std``, ``fit_percent``."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import tomli_w

from sysid.campaign.runner import run
from sysid.io import parquet
from sysid.io.model import write_ss_model


def _column_module():
    path = Path(__file__).parents[1] / "fit" / "test_greybox_column.py"
    spec = importlib.util.spec_from_file_location("greybox_column_campaign", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_manifest_new_input_fits_the_vane_column(tmp_path):
    col = _column_module()
    true, _ = col.ART.make_article(4)
    folder = tmp_path / "vane"
    (folder / "raw").mkdir(parents=True)
    (folder / "models").mkdir()
    write_ss_model(col.ART.model_of(true), folder / "models" / "fitted.toml")
    runs = []
    for seed in (11, 12):
        parquet.write(col.gust_run(true, seed), folder / "raw" / f"gust{seed}.parquet")
        runs.append({"id": f"gust-{seed}", "file": f"raw/gust{seed}.parquet", "kind": "gust"})
    manifest = {"name": "vane", "runs": runs, "analyses": [
        {"id": "vane-column", "type": "greybox", "select": {"kind": "gust"},
         "model": "models/fitted.toml", "new_input": "gust_vane"}]}
    (folder / "campaign.toml").write_text(tomli_w.dumps(manifest), encoding="utf-8")
    res = run(folder, report=False)
    (entry,) = [a for a in res.summary()["analyses"] if a["id"] == "vane-column"]
    assert "error" not in entry, entry.get("error")
    out = entry["result"]
    assert out["column"]["eta2_dot"] == pytest.approx(400.0, rel=0.02)
    assert out["column_std"]["eta2_dot"] > 0 and out["column_std"]["theta"] is None
    assert min(out["fit_percent"].values()) > 90
    assert sorted(entry["runs"]) == ["gust-11", "gust-12"]
