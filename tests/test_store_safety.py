"""Store safety (issue 11): reserved and escaping ids, runs replaced by another file,
runs removed from a manifest, stale runs, temporaries left by a killed writer."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from click.testing import CliRunner

from sysid import campaign, store
from sysid.cli import cli
from sysid.errors import FormatError, ManifestError, ParameterError


def _csv(path, n=200, f=1.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    y = np.sin(2 * np.pi * f * t) + 0.01 * rng.standard_normal(n)
    path.write_text("time,y\n" + "".join(f"{a:.4f},{b:.6f}\n" for a, b in zip(t, y)))
    return path


def test_a_run_named_catalog_is_refused_and_the_catalog_survives(tmp_path):
    st = tmp_path / "store"
    store.ingest_files([_csv(tmp_path / "a.csv")], st)
    before = (st / store.CATALOG).read_bytes()
    with pytest.raises(ParameterError, match="run id 'catalog' is reserved"):
        store.ingest_files([_csv(tmp_path / "catalog.csv")], st)
    res = CliRunner().invoke(cli, ["ingest", str(tmp_path / "catalog.csv"), "--out", str(st)])
    assert res.exit_code == 2 and "reserved" in res.stderr
    assert (st / store.CATALOG).read_bytes() == before
    root = tmp_path / "camp"
    (root / "raw").mkdir(parents=True)
    _csv(root / "raw" / "x.csv")
    (root / "campaign.toml").write_text('[[runs]]\nid = "catalog"\nfile = "raw/x.csv"\n')
    with pytest.raises(ManifestError, match="id 'catalog' is reserved"):
        campaign.load(root)


@pytest.mark.parametrize("rid", ["../../escaped", "/tmp/abs", "a/b", ".hidden", " x",
                                 "nul\x00", "new\nline", ""])
def test_store_refuses_ids_that_leave_the_store(tmp_path, rid):
    src = _csv(tmp_path / "a.csv")
    with pytest.raises(ParameterError, match="plain name"):
        store.ingest_file(src, tmp_path / "store", id=rid)
    assert not list(tmp_path.rglob("*.parquet"))


def test_another_file_with_the_same_name_does_not_replace_a_run(tmp_path):
    st = tmp_path / "store"
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    [e1] = store.ingest_files([_csv(tmp_path / "a" / "run.csv", f=1.0)], st)
    before = (st / "run.parquet").read_bytes()
    with pytest.raises(FormatError, match="already holds run 'run' made from another file"):
        store.ingest_files([_csv(tmp_path / "b" / "run.csv", f=2.0)], st)
    assert (st / "run.parquet").read_bytes() == before
    [e2] = store.ingest_files([tmp_path / "b" / "run.csv"], st, replace=True)
    assert e2.sha256 != e1.sha256


def test_catalog_says_which_runs_are_stale(tmp_path):
    st = tmp_path / "store"
    a, b = _csv(tmp_path / "a.csv"), _csv(tmp_path / "b.csv", seed=1)
    store.ingest_files([a, b], st)
    assert list(store.catalog(st)["stale"]) == ["", ""]
    time.sleep(0.01)
    a.write_text(a.read_text().replace("time,y", "time,y ", 1))     # edited raw file
    b.unlink()                                                     # deleted raw file
    stale = dict(store.stale_runs(st))
    assert "changed" in stale["a"] and "gone" in stale["b"]
    res = CliRunner().invoke(cli, ["ingest", str(_csv(tmp_path / "c.csv")), "--out", str(st)])
    assert res.exit_code == 0
    assert "run 'a' is stale" in res.stderr and "run 'b' is stale" in res.stderr


def test_runs_removed_from_the_manifest_leave_the_store(tmp_path):
    root = tmp_path / "camp"
    (root / "raw").mkdir(parents=True)
    _csv(root / "raw" / "x.csv")
    _csv(root / "raw" / "y.csv", seed=2)
    both = ('[[runs]]\nid = "x"\nfile = "raw/x.csv"\n'
            '[[runs]]\nid = "y"\nfile = "raw/y.csv"\n')
    (root / "campaign.toml").write_text(both)
    campaign.ingest(root)
    (root / "campaign.toml").write_text(both.replace('id = "y"', 'id = "y2"'))
    campaign.ingest(root)
    assert sorted(p.stem for p in (root / "store").glob("*.parquet")) == ["catalog", "x", "y2"]
    assert sorted(store.catalog(root / "store")["id"]) == ["x", "y2"]


def test_manifest_paths_outside_the_campaign_need_an_opt_in(tmp_path):
    outside = _csv(tmp_path / "outside.csv")
    root = tmp_path / "camp"
    root.mkdir()
    (root / "link.csv").symlink_to(outside)
    for file in ("../outside.csv", str(outside), "link.csv"):
        (root / "campaign.toml").write_text(f'[[runs]]\nid = "r"\nfile = "{file}"\n')
        with pytest.raises(ManifestError, match="outside the campaign folder") as exc:
            campaign.load(root)
        assert "0.0000" not in str(exc.value)          # never quotes the file's contents
    (root / "campaign.toml").write_text(
        '[[runs]]\nid = "r"\nfile = "../outside.csv"\nallow_outside = true\n')
    assert campaign.load(root).runs[0].file == outside.resolve()


def test_kill_9_during_ingest_leaves_a_true_store_and_no_temporaries(tmp_path):
    """A large ingest is killed at several points; the next ingest cleans up."""
    st = tmp_path / "store"
    big = tmp_path / "big.csv"
    rng = np.random.default_rng(0)
    with big.open("w") as f:
        f.write("time," + ",".join(f"c{k}" for k in range(8)) + "\n")
        block = rng.standard_normal((50_000, 8))
        for j in range(12):
            t = (np.arange(50_000) + j * 50_000) / 1000.0
            np.savetxt(f, np.column_stack([t, block]), fmt="%.6f", delimiter=",")
    small = _csv(tmp_path / "small.csv")
    store.ingest_files([small], st)
    code = textwrap.dedent(f"""
        from sysid import store
        store.ingest_files([{str(big)!r}], {str(st)!r})
    """)
    left = []
    for delay in (0.0, 0.1, 0.3):
        proc = subprocess.Popen([sys.executable, "-c", code], cwd=os.getcwd())
        t_end = time.monotonic() + 60
        while not list(st.glob(".big.parquet.*.tmp")) and time.monotonic() < t_end:
            time.sleep(0.005)                 # kill it while it writes
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        left += list(st.glob(".big.parquet.*.tmp"))
        # whatever it left, the store reads and its catalog is true
        ids = sorted(store.catalog(st)["id"])
        assert "small" in ids
        for rid in ids:
            store_file = st / f"{rid}.parquet"
            assert store_file.is_file()
    assert left, "no kill landed while the run file was being written"
    store.ingest_files([big], st)      # the next write of the same target sweeps leftovers
    assert not list(st.glob(".*.tmp"))
    assert sorted(store.catalog(st)["id"]) == ["big", "small"]
    from sysid.io import read

    assert read(st / "big.parquet").n_samples == 600_000


def test_info_of_a_catalog_describes_the_store_and_its_leftovers(tmp_path):
    st = tmp_path / "store"
    store.ingest_files([_csv(tmp_path / "a.csv"), _csv(tmp_path / "b.csv", seed=3)], st)
    dead = st / ".a.parquet.999999999.x1y2.tmp"            # a writer that no longer runs
    dead.write_bytes(b"\0" * 100)
    (tmp_path / "b.csv").unlink()
    res = CliRunner().invoke(cli, ["info", str(st / store.CATALOG), "--json"])
    assert res.exit_code == 0, res.output
    import json

    out = json.loads(res.stdout)
    assert out["format"] == "sysid store" and out["n_runs"] == 2
    assert [s["id"] for s in out["stale"]] == ["b"]
    assert out["temporaries"] == [{"path": str(dead), "bytes": 100}]
    text = CliRunner().invoke(cli, ["info", str(st / store.CATALOG)]).stdout
    assert "STALE" in text and "leftover temporary" in text
    store.ingest_files([tmp_path / "a.csv"], st)             # no-op: the run is unchanged
    store.ingest_file(tmp_path / "a.csv", st, kind="dwell")  # a rewrite sweeps the leftover
    assert not dead.exists()


def test_huge_but_finite_samples_are_refused_not_overflowed(tmp_path):
    t = np.arange(2000) / 100
    u = 1e200 * np.sin(2 * np.pi * t * (0.5 + t / 10))
    (tmp_path / "h.csv").write_text("time,u,y\n" + "".join(
        f"{a},{float(b)!r},{float(b) / 3!r}\n" for a, b in zip(t, u)))
    for cmd in (["frf", "--input", "u", "--output", "y"], ["psd"], ["peaks", "--channel", "y"],
                ["tfest", "--input", "u", "--output", "y", "--poles", "2", "--zeros", "0"]):
        res = CliRunner().invoke(cli, [cmd[0], str(tmp_path / "h.csv"), *cmd[1:], "--json"])
        assert res.exit_code == 2 and res.stdout == "", (cmd, res.output)
        assert "would overflow" in res.stderr and "RuntimeWarning" not in res.stderr


def test_greybox_model_values_are_not_coerced(tmp_path):
    from sysid.io.model import read_ss_model as load_model
    from sysid.errors import FormatError

    base = ('states = ["x"]\ninputs = ["u"]\noutputs = ["y"]\nA = [[-1.0]]\nB = [[{b}]]\n'
            'C = [[1.0]]\nD = [[0.0]]\n')
    for bad, what in (('"1.0"', "str"), ("true", "bool")):
        (tmp_path / "m.toml").write_text(base.format(b=bad))
        with pytest.raises(ParameterError, match=rf"matrix B entry \[0, 0\] must be a number, "
                                                 rf"got {what}"):
            load_model(tmp_path / "m.toml")
    (tmp_path / "m.toml").write_bytes(base.format(b="1.0").encode() + b"# \xff\xfe\n")
    with pytest.raises(FormatError, match="not UTF-8"):
        load_model(tmp_path / "m.toml")
    (tmp_path / "m.toml").write_text(base.format(b="2.0"))
    assert load_model(tmp_path / "m.toml").B[0, 0] == 2.0
