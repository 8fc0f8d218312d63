"""Issue 17 item 4: hits that still ring, in a UFF 58 file, through ``sysid hammer``.

Five hits 8 s apart in one continuous record, one of them a double hit; a 1.35 Hz
mode at zeta 0.0254 still rings at ~20 % of its start when the next hit comes and
at the record's end. The time fit against the whole record (Y = H F) must see the
double hit's second pulse too: without it zeta came out 0.0235 (-7 %)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import signal

import sysid
from sysid.cli import cli
from sysid.io import uff

LOW, HIGH = (1.35, 0.0254, 1.0), (6.1, 0.015, 0.8)
FS = 512.0


def ringing_record(modes=(LOW, HIGH), spacing=8.0, n_hits=5, double=2, noise=1e-3, seed=0,
                   contact=5e-3, first=1.0):
    rng = np.random.default_rng(seed)
    hits = [first + spacing * k for k in range(n_hits)]
    t = np.arange(int((hits[-1] + spacing) * FS)) / FS
    f = np.zeros_like(t)
    for k, th in enumerate(hits):
        for t0, a in [(th, 1.0)] + ([(th + 0.012, 0.4)] if k == double else []):
            m = (t >= t0) & (t <= t0 + contact)
            f[m] += a * 100 * (1 + 0.1 * rng.standard_normal()) * np.sin(np.pi * (t[m] - t0)
                                                                         / contact)
    y = np.zeros_like(t)
    for fn, z, a in modes:
        w = 2 * np.pi * fn
        b, den, _ = signal.cont2discrete(([a, 0, 0], [1, 2 * z * w, w * w]), 1 / FS,
                                         method="foh")
        y += signal.lfilter(np.ravel(b), np.ravel(den), f)
    f = f + noise * 100 * rng.standard_normal(t.size)
    y = y + noise * np.abs(y).max() * rng.standard_normal(t.size)
    return sysid.Record(np.c_[f, y], FS, ["F", "a1"], kind="impact")


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    path = tmp_path_factory.mktemp("ring") / "ringing.uff"
    uff.write(ringing_record(), path, binary=True)
    r = CliRunner().invoke(cli, ["hammer", str(path), "--force", "F", "--response", "a1",
                                 "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def test_ringing_hits_zeta_within_5_percent(out):
    assert out["hits_detected"] == 5 and out["hits_used"] == 4
    assert [r["hit"] for r in out["rejected"]] == [2]
    assert "double hit" in out["rejected"][0]["reason"]
    low = min(out["modes"], key=lambda m: abs(m["freq_hz"] - LOW[0]))
    high = min(out["modes"], key=lambda m: abs(m["freq_hz"] - HIGH[0]))
    assert low["freq_hz"] == pytest.approx(LOW[0], rel=5e-3)
    assert low["zeta"] == pytest.approx(LOW[1], rel=0.05)
    assert high["zeta"] == pytest.approx(HIGH[1], rel=0.05)
    # the σ of the refined pole is the jackknife over the hits, not one hit's spread
    # or a formal number: the truth lies within 3 σ, and σ is not below 0.3 % of zeta
    assert abs(low["zeta"] - LOW[1]) < 3 * low["zeta_std"]
    assert low["zeta_std"] > 3e-3 * low["zeta"]


def test_ringing_hits_warn_in_sentences(out):
    assert out["warnings"] and all(isinstance(w, str) for w in out["warnings"])
    assert [w["hit"] for w in out["hit_warnings"]] == [1, 2, 3, 4]
    assert all("still rings" in w["warning"] for w in out["hit_warnings"])


def test_one_hit_has_no_coherence():
    """One hit's coherence is 1 by construction: none is given or plotted."""
    from sysid.estimate.hammer import hammer_test

    rec = ringing_record(modes=(HIGH,), n_hits=1, double=None)
    res = hammer_test(rec, "F", "a1")
    assert res.hits_used == 1 and res.frf.coherence is None
    p = res.plot()
    assert p.artists["coherence_lines"] == []
    two = hammer_test(ringing_record(modes=(HIGH,), n_hits=2, double=None), "F", "a1")
    assert two.frf.coherence is not None
