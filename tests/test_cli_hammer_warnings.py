"""`sysid hammer --json` reports hits that start while the previous one still rings."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import signal

import sysid
from sysid.cli import cli

FS = 1000.0


def ringing_record(spacing):
    """Three 3 ms hits on a 0.5 %-damped 1.42 Hz mode and a 1 % 10.3 Hz one."""
    rng = np.random.default_rng(3)
    hits = (1.0, 1.0 + spacing, 1.0 + 2 * spacing)
    t = np.arange(int((hits[-1] + spacing) * FS)) / FS
    f = np.zeros_like(t)
    for th in hits:
        m = (t >= th) & (t <= th + 3e-3)
        f[m] += 100.0 * np.sin(np.pi * (t[m] - th) / 3e-3)
    y = np.zeros_like(t)
    for fn, z in ((1.42, 0.005), (10.3, 0.01)):
        wn = 2 * np.pi * fn
        b, den, _ = signal.cont2discrete(([1.0, 0, 0], [1, 2 * z * wn, wn**2]), 1 / FS,
                                         method="foh")
        y += signal.lfilter(np.ravel(b), np.ravel(den), f)
    f = f + 0.1 * rng.standard_normal(t.size)
    y = y + 1e-3 * np.abs(y).max() * rng.standard_normal(t.size)
    return sysid.Record(np.c_[f, y], FS, [sysid.Channel("hammer", "N", "force"),
                                          sysid.Channel("acc", "m/s^2", "response")])


@pytest.mark.parametrize("spacing, warned", [(20.0, [1, 2]), (60.0, [])])
def test_hammer_json_warnings(tmp_path, spacing, warned):
    from sysid.io.parquet import write

    path = tmp_path / "impact.parquet"
    write(ringing_record(spacing), path)
    r = CliRunner().invoke(cli, ["hammer", str(path), "--force", "hammer", "--response", "acc",
                                 "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["hits_used"] == 3 and out["rejected"] == []
    assert [w["hit"] for w in out["hit_warnings"]] == warned
    # contract 1: warnings are plain sentences, each naming its hit
    assert all(isinstance(w, str) for w in out["warnings"])
    assert [w.split(":")[0] for w in out["warnings"]] == [f"hit {k}" for k in warned]
    level = np.exp(-2 * np.pi * 1.42 * 0.005 * (spacing - 0.0065))  # 41 % / 6.9 %
    for h in out["hits"][1:]:
        assert h["ringing_level"] == pytest.approx(level, rel=0.03, abs=2e-3)
        assert ("1.42 Hz" in h["warning"]) == bool(warned)
    text = CliRunner().invoke(cli, ["hammer", str(path), "--force", "hammer", "--response", "acc"])
    assert text.exit_code == 0
    # the CLI's generic code prints result warnings on stderr; the type's text
    # hook no longer prints them itself (they would be printed twice)
    assert "warning: hit" not in text.stdout
