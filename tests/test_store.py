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
