"""Manifest checks that had no test to hold them (issue 19): a file beside the campaign
folder whose path merely starts with the folder's name, backslash and DEL in ids, the
reserved id in any case. Each is one ``error:`` line and exit 2, with nothing written."""

from __future__ import annotations

import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner

from sysid import campaign, store
from sysid.cli import cli
from sysid.errors import ManifestError, ParameterError


def _csv(path):
    t = np.arange(200) / 100.0
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("time,y\n" + "".join(f"{a:.4f},{np.sin(a):.6f}\n" for a in t))
    return path


def _camp(root, runs, analyses=()) -> None:
    root.mkdir(parents=True, exist_ok=True)
    (root / "campaign.toml").write_text(tomli_w.dumps({"name": "c", "runs": list(runs),
                                                       "analyses": list(analyses)}))


def _refused(root, match) -> None:
    """``campaign.load`` and ``sysid run`` refuse the manifest, and nothing is written."""
    with pytest.raises(ManifestError, match=match):
        campaign.load(root)
    before = sorted(p.relative_to(root.parent) for p in root.parent.rglob("*"))
    res = CliRunner().invoke(cli, ["run", str(root)])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1, res.stderr
    assert "Traceback" not in res.output
    assert sorted(p.relative_to(root.parent) for p in root.parent.rglob("*")) == before


# -- containment: by path components, not by string prefix -------------------------------


def test_a_run_file_in_a_sibling_folder_sharing_the_name_prefix_is_outside(tmp_path):
    _csv(tmp_path / "camp2" / "x.csv")               # "/.../camp2/x.csv".startswith("/.../camp")
    _csv(tmp_path / "camp" / "raw" / "ok.csv")
    _camp(tmp_path / "camp", [{"id": "ok", "file": "raw/ok.csv"},
                              {"id": "x", "file": "../camp2/x.csv"}])
    _refused(tmp_path / "camp", r"run 'x': file '\.\./camp2/x\.csv' resolves outside the "
                                r"campaign folder")


def test_a_model_file_in_a_sibling_folder_sharing_the_name_prefix_is_outside(tmp_path):
    _csv(tmp_path / "camp" / "raw" / "ok.csv")
    (tmp_path / "camp2").mkdir()
    (tmp_path / "camp2" / "model.toml").write_text("states = []\n")
    _camp(tmp_path / "camp", [{"id": "ok", "file": "raw/ok.csv", "kind": "impact"}],
          [{"id": "gvt", "type": "hammer", "runs": ["ok"], "force": "y", "response": "y"},
           {"id": "vs-model", "type": "correlate", "of": "gvt", "model": "../camp2/model.toml"}])
    _refused(tmp_path / "camp", r"analysis 'vs-model': key 'model': file "
                                r"'\.\./camp2/model\.toml' is outside the campaign folder")


# -- ids: backslash and DEL, the reserved id in any case ---------------------------------


@pytest.mark.parametrize("rid", ["a\\b", "..\\..\\up", "del\x7f", "\x7f"])
def test_backslash_and_del_in_a_run_id_are_refused(tmp_path, rid):
    _csv(tmp_path / "camp" / "raw" / "x.csv")
    _camp(tmp_path / "camp", [{"id": rid, "file": "raw/x.csv"}])
    _refused(tmp_path / "camp", "id .* must be a plain name")
    with pytest.raises(ParameterError, match="plain name"):
        store.ingest_file(tmp_path / "camp" / "raw" / "x.csv", tmp_path / "store", id=rid)
    assert not (tmp_path / "store").exists() or not list((tmp_path / "store").iterdir())


@pytest.mark.parametrize("aid", ["a\\b", "del\x7f"])
def test_backslash_and_del_in_an_analysis_id_are_refused(tmp_path, aid):
    _csv(tmp_path / "camp" / "raw" / "x.csv")
    _camp(tmp_path / "camp", [{"id": "x", "file": "raw/x.csv"}],
          [{"id": aid, "type": "psd", "runs": ["x"], "channel": "y"}])
    _refused(tmp_path / "camp", "id .* must be a plain name")


@pytest.mark.parametrize("rid", ["Catalog", "CATALOG", "cAtAlOg"])
def test_the_reserved_id_is_refused_in_any_case(tmp_path, rid):
    # on a case-insensitive file system (macOS, Windows) Catalog.parquet is the catalog
    _csv(tmp_path / "camp" / "raw" / "x.csv")
    _camp(tmp_path / "camp", [{"id": rid, "file": "raw/x.csv"}])
    _refused(tmp_path / "camp", f"id '{rid}' is reserved")
    with pytest.raises(ParameterError, match=f"run id '{rid}' is reserved"):
        store.ingest_file(tmp_path / "camp" / "raw" / "x.csv", tmp_path / "store", id=rid)
