"""Store: atomic Parquet runs, no-op re-ingest by content hash, catalog, campaign manifest."""

from __future__ import annotations

import json
import os

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import sysid
from sysid import campaign, store
from sysid.errors import ChannelError, ManifestError


def _csv(path, n=200, fs=100.0, bad_row=None):
    lines = ["time_s,cmd [deg],pos [deg]"]
    for k in range(n):
        v = "x" if k == bad_row else f"{np.sin(k / 7):.6f}"
        lines.append(f"{k / fs:.6f},{v},{np.cos(k / 7):.6f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_ingest_round_trip_keeps_metadata(tmp_path):
    src = _csv(tmp_path / "sweep.csv")
    raw_before = src.read_bytes()
    [e] = store.ingest_files([src], tmp_path / "store", kind="sweep")
    assert not e.cached and e.fs == pytest.approx(100.0) and e.n_samples == 200
    rec = sysid.read(e.path)
    assert rec.kind == "sweep" and rec.names == ["cmd", "pos"] and rec.unit("pos") == "deg"
    assert rec.provenance.sha256 == sysid.io.file_sha256(src)
    assert rec.provenance.history[0]["step"] == "ingest"
    np.testing.assert_allclose(rec["pos"], np.cos(np.arange(200) / 7), atol=5e-7)
    assert src.read_bytes() == raw_before  # raw files are never modified
    # the metadata is in the Parquet footer's key-value metadata, readable by anyone
    meta = json.loads(pq.ParquetFile(e.path).metadata.metadata[b"sysid"])
    assert meta["fs"] == pytest.approx(100.0) and meta["channels"][1]["unit"] == "deg"


def test_reingest_unchanged_is_noop_and_changed_is_redone(tmp_path):
    src = _csv(tmp_path / "run.csv")
    [e1] = store.ingest_files([src], tmp_path / "s")
    mtime = os.stat(e1.path).st_mtime_ns
    [e2] = store.ingest_files([src], tmp_path / "s")
    assert e2.cached and os.stat(e2.path).st_mtime_ns == mtime
    _csv(src, n=300)
    [e3] = store.ingest_files([src], tmp_path / "s")
    assert not e3.cached and e3.n_samples == 300
    [e4] = store.ingest_files([src], tmp_path / "s", kind="step")  # settings changed
    assert not e4.cached and sysid.read(e4.path).kind == "step"


def test_failed_ingest_leaves_nothing_behind(tmp_path):
    src = _csv(tmp_path / "bad.csv", n=50_000, bad_row=40_000)
    out = tmp_path / "s"
    with pytest.raises(sysid.SysidError, match=r"bad.csv: channel 'cmd', row 40001"):
        store.ingest_file(src, out)
    assert list(out.iterdir()) == []  # no partial file, no temp file


def test_failed_reingest_keeps_previous_version(tmp_path):
    src = _csv(tmp_path / "r.csv")
    [e] = store.ingest_files([src], tmp_path / "s")
    before = e.path.read_bytes()
    _csv(src, bad_row=10)
    with pytest.raises(sysid.SysidError):
        store.ingest_file(src, tmp_path / "s")
    assert e.path.read_bytes() == before


def test_catalog(tmp_path):
    out = tmp_path / "s"
    store.ingest_file(_csv(tmp_path / "a.csv"), out, kind="sweep", tags={"q_frac": 0.2})
    store.ingest_file(_csv(tmp_path / "b.csv", n=400), out, kind="dwell", tags={"q_frac": 0.4})
    store.write_catalog(out)
    cat = pd.read_parquet(out / store.CATALOG)
    assert list(cat["id"]) == ["a", "b"]
    assert list(cat["kind"]) == ["sweep", "dwell"]
    assert list(cat["tag.q_frac"]) == [0.2, 0.4]
    assert cat.loc[1, "duration_s"] == pytest.approx(4.0)
    assert list(cat.loc[0, "channels"]) == ["cmd", "pos"]


MANIFEST = """
name = "bench"
[[runs]]
id = "servo-sweep"
file = "raw/sweep.csv"
kind = "sweep"
[runs.channels.cmd]
unit = "deg"
role = "input"
[runs.channels.pos]
role = "output"
[runs.tags]
amplitude_deg = 15
config = "+Foam,+Tip"

[[runs]]
id = "no-time"
file = "raw/notime.csv"
kind = "step"
fs = 50

[[analyses]]
type = "tfest"
runs = ["servo-sweep"]
input = "cmd"
output = "pos"
poles = 2
zeros = 0
"""


def _campaign(tmp_path, manifest=MANIFEST):
    root = tmp_path / "exp"
    (root / "raw").mkdir(parents=True)
    _csv(root / "raw" / "sweep.csv")
    (root / "raw" / "notime.csv").write_text("u,y\n" + "1,2\n" * 20)
    (root / "campaign.toml").write_text(manifest)
    return root


def test_campaign_ingest(tmp_path):
    root = _campaign(tmp_path)
    entries = campaign.ingest(root)
    assert [e.id for e in entries] == ["servo-sweep", "no-time"]
    rec = sysid.read(root / "store" / "servo-sweep.parquet")
    assert rec.channel("cmd").role == "input" and rec.channel("pos").role == "output"
    assert rec.tags == {"amplitude_deg": 15, "config": "+Foam,+Tip"}
    assert sysid.read(root / "store" / "no-time.parquet").fs == 50
    assert (root / "store" / "catalog.parquet").exists()
    assert all(e.cached for e in campaign.ingest(root))


@pytest.mark.parametrize("edit,match", [
    (lambda m: m.replace('kind = "sweep"', 'kind = "sweep"\ncolour = "red"'),
     r"unknown key 'colour' in run 'servo-sweep'"),
    (lambda m: m.replace('name = "bench"', 'name = "bench"\nowner = "x"'),
     r"unknown key 'owner' in the manifest's top level"),
    (lambda m: m.replace("raw/sweep.csv", "raw/missing.csv"),
     r"run 'servo-sweep': file raw/missing.csv not found"),
    (lambda m: m.replace('role = "input"', 'role = "inptu"'), r"role 'inptu' is not one of"),
    (lambda m: m.replace('kind = "step"', 'kind = "steps"'), r"kind 'steps' is not one of"),
    (lambda m: m.replace('id = "no-time"', 'id = "servo-sweep"'), r"duplicate run id"),
    (lambda m: m.replace('runs = ["servo-sweep"]', 'runs = ["servo"]'), r"unknown run 'servo'"),
    (lambda m: m.replace("[runs.channels.cmd]", "[runs.channels.cmd]\ngain = 2"),
     r"unknown key 'gain' in run 'servo-sweep' channels.cmd"),
])
def test_manifest_errors_name_the_key_or_file(tmp_path, edit, match):
    root = _campaign(tmp_path, edit(MANIFEST))
    with pytest.raises(ManifestError, match=match):
        campaign.ingest(root)
    assert not (root / "store").exists()  # validated before anything is written


def test_manifest_channel_not_in_file(tmp_path):
    root = _campaign(tmp_path, MANIFEST.replace("[runs.channels.pos]", "[runs.channels.angle]"))
    with pytest.raises(ChannelError, match=r"no channel 'angle'.*available: cmd, pos"):
        campaign.ingest(root)


def test_catalog_lists_the_runs_written_before_a_bad_file(tmp_path):
    good = _csv(tmp_path / "good.csv")
    bad = _csv(tmp_path / "bad.csv", bad_row=5)
    out = tmp_path / "s"
    with pytest.raises(sysid.SysidError, match=r"bad.csv: channel 'cmd', row 6"):
        store.ingest_files([good, bad], out)
    assert sorted(p.name for p in out.iterdir()) == ["catalog.parquet", "good.parquet"]
    cat = pd.read_parquet(out / "catalog.parquet")
    assert cat["id"].tolist() == ["good"] and cat["n_samples"].tolist() == [200]


def test_nothing_at_all_when_the_first_file_is_bad(tmp_path):
    bad = _csv(tmp_path / "bad.csv", bad_row=5)
    good = _csv(tmp_path / "good.csv")
    out = tmp_path / "s"
    with pytest.raises(sysid.SysidError):
        store.ingest_files([bad, good], out)
    assert not out.exists() or not any(out.iterdir())


def test_campaign_catalog_lists_the_runs_before_a_bad_one(tmp_path):
    root = _campaign(tmp_path)
    (root / "raw" / "notime.csv").write_text("u,y\n1,2\n1,oops\n")
    with pytest.raises(sysid.SysidError, match=r"notime.csv: channel 'y', row 2 \(line 3\)"):
        campaign.ingest(root)
    cat = store.catalog(root / "store")
    assert cat["id"].tolist() == ["servo-sweep"]
    assert pd.read_parquet(root / "store" / "catalog.parquet")["id"].tolist() == ["servo-sweep"]


def test_allow_nan_ingest_counts_what_it_let_through(tmp_path):
    # CSV (streamed): 'a' has an empty cell and an NA marker, 'b' a nan and an inf
    src = tmp_path / "gappy.csv"
    src.write_text("time,a,b\n0,1,2\n0.01,NA,nan\n0.02,,3\n0.03,1,inf\n0.04,1,1\n")
    [e] = store.ingest_files([src], tmp_path / "s", allow_nan=True)
    assert e.nan_samples == {"a": 2, "b": 2} and not e.cached
    [again] = store.ingest_files([src], tmp_path / "s", allow_nan=True)
    assert again.cached and again.nan_samples == {"a": 2, "b": 2}  # kept in the footer
    rec = sysid.read(e.path, allow_nan=True)
    np.testing.assert_array_equal(np.isfinite(rec.data).sum(axis=0), [3, 3])
    # the Record path (any other format): a Parquet run with one NaN in 'y'
    from sysid.io import parquet

    data = np.c_[np.arange(10.0), np.arange(10.0)]
    data[4, 1] = np.nan
    parquet.write(sysid.Record(data, 10.0, ["x", "y"]), tmp_path / "p.parquet")
    e2 = store.ingest_file(tmp_path / "p.parquet", tmp_path / "s2", allow_nan=True)
    assert e2.nan_samples == {"y": 1}
    clean = store.ingest_file(_csv(tmp_path / "clean.csv"), tmp_path / "s", allow_nan=True)
    assert clean.nan_samples == {}


def test_reingesting_a_stored_run_is_a_noop_too(tmp_path):
    src = _csv(tmp_path / "run.csv")
    [first] = store.ingest_files([src], tmp_path / "a")
    # into another store: ingested once, then unchanged (its own hash, not the raw file's)
    [copy] = store.ingest_files([first.path], tmp_path / "b")
    assert not copy.cached
    mtime = os.stat(copy.path).st_mtime_ns
    [again] = store.ingest_files([first.path], tmp_path / "b")
    assert again.cached and os.stat(again.path).st_mtime_ns == mtime
    back = sysid.read(copy.path)
    assert back.provenance.sha256 == sysid.io.file_sha256(src)  # still traced to the raw file
    np.testing.assert_array_equal(back.data, sysid.read(first.path).data)
    # into its own store: nothing to do, and the file is never rewritten or its history grown
    before = first.path.read_bytes()
    [same] = store.ingest_files([first.path], tmp_path / "a")
    assert same.cached and first.path.read_bytes() == before
    with pytest.raises(sysid.SysidError, match=r"run.parquet: is already this store's run file"):
        store.ingest_file(first.path, tmp_path / "a", kind="step")
    assert first.path.read_bytes() == before


def test_catalog_file_paths_are_relative_to_the_store(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    store.ingest_files([_csv(tmp_path / "a.csv")], "s")  # a store named relative to the cwd
    cat = pd.read_parquet(tmp_path / "s" / store.CATALOG)
    assert cat["path"].tolist() == ["a.parquet"]
    assert (tmp_path / "s" / cat.loc[0, "path"]).exists()
