"""``sysid oma``: JSON keys and values against simulated truth, bad input as one error
line with exit 2, and an ``oma`` campaign whose modes feed a damping ``trends``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from sysid.cli import cli
from sysid.estimate.oma import simulate_modes

F = [1.4, 3.9]
PHI = np.array([[1.0, 0.8], [0.7, -0.4], [0.4, -0.9]])
FS = 25.0


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def write_run(path, zetas=(0.015, 0.03), duration=700.0, seed=0, const=None):
    y = simulate_modes(F, list(zetas), PHI, fs=FS, duration=duration, snr_db=35, seed=seed)
    if const is not None:
        y[:, const] = 2.0
    t = np.arange(y.shape[0]) / FS
    lines = ["time,acc1,acc2,acc3"] + [f"{a:.3f},{b:.6g},{c:.6g},{d:.6g}"
                                       for a, (b, c, d) in zip(t, y)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def gust(tmp_path_factory):
    return write_run(tmp_path_factory.mktemp("oma") / "gust.csv")


def test_json_keys_and_modes(gust):
    r = run("oma", gust, "--channel", "acc1", "--channel", "acc2", "--channel", "acc3",
            "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert {"method", "modes", "band", "warnings", "notes", "checks"} <= set(out)
    assert out["method"] == "ssi-cov" and len(out["modes"]) == 2
    for m, f, z in zip(out["modes"], F, (0.015, 0.03)):
        assert m["freq_hz"] == pytest.approx(f, rel=0.005)
        assert abs(m["zeta"] - z) < 3 * m["zeta_std"]
        assert len(m["shape"]) == 3
    assert out["warnings"] == []


def test_band_and_method_flags(gust):
    r = run("oma", gust, "--fmin", 3, "--fmax", 6, "--method", "fdd", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["band"] == [3.0, 6.0] and out["method"] == "fdd"
    assert [round(m["freq_hz"], 1) for m in out["modes"]] == [3.9]
    r = run("oma", gust)                       # the text face
    assert r.exit_code == 0 and "mode 2: 3.9" in r.output


@pytest.mark.parametrize("args, match", [
    (("--fmin", 1.4, "--fmax", 9), "needs at least 100 cycles (71.43 s)"),
    (("--channel", "acc1", "--method", "fdd"), "alone gives no singular vectors"),
    (("--channel", "nope",), "nope"),
])
def test_bad_input_is_one_error_line(tmp_path, args, match):
    short = write_run(tmp_path / "short.csv", duration=40)
    r = run("oma", short if "--fmin" in args else write_run(tmp_path / "ok.csv", duration=200),
            *args)
    assert r.exit_code == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and match in lines[0] and "Traceback" not in r.output


def test_constant_channel_is_an_error(tmp_path):
    r = run("oma", write_run(tmp_path / "c.csv", duration=200, const=1))
    assert r.exit_code == 2 and "channel 'acc2' is constant" in r.stderr


def test_campaign_oma_feeds_a_damping_trend(tmp_path):
    """Three gust runs at q = 1, 2, 3 whose first mode's damping falls with q: the
    ``trends`` over the ``oma`` results sees the fall, with each run's σ."""
    root = tmp_path / "experiments" / "gusts"
    (root / "raw").mkdir(parents=True)
    runs, zeta1 = [], {1: 0.03, 2: 0.02, 3: 0.01}
    for q, z in zeta1.items():
        write_run(root / "raw" / f"gust{q}.csv", zetas=(z, 0.03), duration=700, seed=q)
        runs.append(f'[[runs]]\nid = "gust{q}"\nfile = "raw/gust{q}.csv"\nkind = "gust"\n'
                    f"[runs.tags]\nq = {q}\n")
    (root / "campaign.toml").write_text(
        'name = "gusts"\n' + "".join(runs)
        + '[[analyses]]\nid = "modes"\ntype = "oma"\nselect = { kind = "gust" }\n'
          'band = [0.8, 6.0]\n'
          '[[analyses]]\nid = "bending"\ntype = "trends"\nof = "modes"\nquantity = "zeta"\n'
          'against = "q"\nnear_hz = 1.4\n')
    r = run("run", root, "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    per_run = [a for a in out["analyses"] if a["type"] == "oma"]
    assert len(per_run) == 3 and all("result" in a for a in per_run)
    (trend,) = [a for a in out["analyses"] if a["type"] == "trends"]
    pts = {p["run"]: p for p in trend["result"]["points"]}
    for q, z in zeta1.items():
        p = pts[f"gust{q}"]
        assert p["x"] == q and abs(p["y"] - z) < 3 * p["y_std"]
    lo, hi = trend["result"]["slope_ci"]
    assert trend["result"]["slope"] == pytest.approx(-0.01, abs=0.004) and lo < -0.01 < hi
    figs = sorted(p.name for p in (root / "results" / "modes" / "gust1").glob("*.png"))
    assert figs == ["stabilization.png", "sv_spectrum.png"]
