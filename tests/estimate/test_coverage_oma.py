"""Fast coverage of the ``oma`` family (the full table: ``bench_coverage.py --only oma``):
40 simulated turbulence runs with new truth and noise each, shorter records than the
benchmark's; the 90 % interval of SSI-cov's frequency and damping must cover."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "oma.py"


@pytest.fixture(scope="module")
def rows():
    spec = importlib.util.spec_from_file_location("coverage_oma", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.run(40, 7, cycles=(300, 500))


@pytest.mark.parametrize("parameter", ["freq_hz", "zeta"])
def test_ssi_cov_90_percent_intervals_cover(rows, parameter):
    sel = [r for r in rows if r["estimator"] == "ssi-cov" and r["parameter"] == parameter]
    assert len(sel) == 120
    found = [r for r in sel if r["std"] is not None]
    assert len(found) >= 0.9 * len(sel)          # modes found
    z = np.array([abs(r["estimate"] - r["truth"]) / r["std"] for r in found])
    # on these short records (300-500 cycles, 6-8 blocks) each σ is estimated from few
    # replicates and widened for it (Student's t): 0.86 (f) and 0.87 (ζ) with seed 7; a
    # regression to a formal-only σ falls far below 0.75, the median over orders' σ
    # (what it was) covered ζ 0.99
    assert 0.75 <= np.mean(z <= 1.645) <= 0.97
    assert np.median(z) > 0.1                        # not an absurdly wide σ either


def test_efdd_cross_check_has_a_sigma_that_is_not_formal_only(rows):
    sel = [r for r in rows if r["estimator"] == "efdd" and r["parameter"] == "zeta"
           and r["std"] is not None]
    z = np.array([abs(r["estimate"] - r["truth"]) / r["std"] for r in sel])
    # EFDD declines bells with fewer than 3 lines at half power (short records): ~70 %
    assert len(sel) >= 70 and 0.6 <= np.mean(z <= 1.645) <= 0.99


def test_noise_poles_whose_damping_is_not_significant_are_not_modes():
    """Seed 1010 of bench_oma: a noise pole at 11.8 Hz, stable over 13 orders, with its
    damping 1.0σ from zero was reported as a fourth mode; it is now a note."""
    spec = importlib.util.spec_from_file_location("bench_oma", PATH.parents[1] / "bench_oma.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from sysid.core import Record
    from sysid.estimate.oma import oma

    y, fs, freqs, zetas = mod.draw(np.random.default_rng(1010))
    res = oma(Record(y, fs, [f"a{k}" for k in range(y.shape[1])], id="b"))
    got = sorted(m["freq_hz"] for m in res.modes)
    assert len(got) == 3
    assert np.allclose(got, np.sort(freqs), rtol=0.005)
    for m, z in zip(sorted(res.modes, key=lambda m: m["freq_hz"]), zetas[np.argsort(freqs)]):
        assert abs(m["zeta"] - z) <= 3 * m["zeta_std"]
    assert any("was not kept" in n and "11.8" in n for n in res.notes)


def test_a_noise_pole_between_one_and_1645_sigma_is_not_a_mode():
    """Coverage draw 502: a pole at 9.97 Hz, stable across orders, has ζ 1.2σ from zero;
    a 1σ gate would report it as a fourth mode beside the true three."""
    spec = importlib.util.spec_from_file_location("coverage_oma", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from sysid.estimate.oma import Z_GATE, oma

    rec, freqs, zetas = mod.draw(np.random.default_rng(502))
    res = oma(rec)
    assert len(res.modes) == 3
    assert np.allclose(sorted(m["freq_hz"] for m in res.modes), np.sort(freqs), rtol=0.005)
    (pole,) = [c for c in res.ssi.params["rejected"] if abs(c["freq_hz"] - 9.97) < 0.05]
    assert 1.0 < pole["zeta"] / pole["zeta_std"] < Z_GATE


def test_student_widening_of_a_sigma_from_few_replicates():
    from sysid.estimate.oma import _student

    assert _student(6) == pytest.approx(2.015 / 1.645, rel=1e-3)    # t(0.95, 5)
    assert _student(20) == pytest.approx(1.729 / 1.645, rel=1e-3)
    assert _student(1000) == pytest.approx(1.0, abs=0.002)
