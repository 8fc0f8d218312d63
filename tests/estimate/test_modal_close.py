"""Close modes on a simulated impact test (issue 17 item 3), the cross-checks in
``checks`` and the orders a band needs (issue 20)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

import sysid
from sysid.core import FRF
from sysid.estimate.hammer import hammer_test
from sysid.estimate.modal import (_check_rows, _merge_split_poles, _lscf_band, _pole,
                                  _pole_params, lscf)

# the close pair of the issue, and modes above the hammer's force band
PAIR = [(1071.6, 0.033), (1245.9, 0.040)]
MODES = [(1071.6, 0.033, 1.0), (1245.9, 0.040, 0.5), (3300.0, 0.025, 1.5), (5200.0, 0.02, 1.0)]


def one_hit(seed=1, noise=1e-2, fs=51200.0, T=1.0, contact=6e-4, modes=MODES):
    """One half-sine hit at 10 ms in a 1 s record at 51.2 kHz; accelerance + noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(T * fs)) / fs
    f = np.zeros_like(t)
    m = (t >= 0.01) & (t <= 0.01 + contact)
    f[m] = 100 * np.sin(np.pi * (t[m] - 0.01) / contact)
    y = np.zeros_like(t)
    for fn, z, a in modes:
        w = 2 * np.pi * fn
        b, den, _ = signal.cont2discrete(([a, 0, 0], [1, 2 * z * w, w * w]), 1 / fs, method="foh")
        y += signal.lfilter(np.ravel(b), np.ravel(den), f)
    fm = f + noise * 100 * rng.standard_normal(t.size)
    y = y + noise * np.abs(y).max() * rng.standard_normal(t.size)
    return sysid.Record(np.c_[fm, y], fs, ["F", "a1"], kind="impact")


def assert_pair(modes):
    assert modes.n_modes == 2, modes
    for (fn, z), f_est, z_est in zip(PAIR, modes.freq_hz, modes.zeta):
        assert f_est == pytest.approx(fn, rel=5e-3)
        assert z_est == pytest.approx(z, rel=0.10)


@pytest.fixture(scope="module")
def hit():
    return one_hit()


@pytest.mark.parametrize("kw", [{}, {"modes": 2}, {"fmin": 850.0, "fmax": 1500.0}])
def test_close_pair_through_hammer_test(hit, kw):
    """Defaults, --modes 2 and --fmin 850 --fmax 1500 all give exactly the two modes
    (before: the main peak split in three poles, ζ -64 %, the 1246 Hz mode lost, one
    mode for --modes 2, "no pole stable" for the band)."""
    res = hammer_test(hit, "F", ["a1"], **kw)
    assert_pair(res.modes)
    s = res.modes.summary()
    assert s["warnings"] == []
    assert s["checks"] and all(c["agrees"] for c in s["checks"])
    for m in s["modes"]:
        assert m["zeta_std"] is not None and 0 < m["zeta_std"] < 0.2 * m["zeta"]


def test_close_pair_lscf_on_the_frf(hit):
    ham = hammer_test(hit, "F", ["a1"], modal=False)
    tau = ham.window["tau_s"]
    res = lscf(ham.frf, 850.0, 1500.0, tau=tau)
    assert_pair(res)
    # the band's peaks need orders to 20..28, not the 40 (or hammer's 80) asked for
    top = res.params["max_order_used"]
    assert 20 <= top <= 28 and max(r["order"] for r in res.stabilization) == top
    assert any(f"model orders 2..{top}" in n for n in res.summary()["notes"])
    # a requested number of modes that the band does not hold: a warning says why
    three = lscf(ham.frf, 850.0, 1500.0, tau=tau, n_modes=3)
    assert three.n_modes == 2
    assert any("3 mode(s) requested, 2 found" in w for w in three.summary()["warnings"])
    one = lscf(ham.frf, 850.0, 1500.0, tau=tau, n_modes=1)
    assert one.n_modes == 1 and one.freq_hz[0] == pytest.approx(PAIR[0][0], rel=5e-3)
    assert one.summary()["warnings"] == []


def _sdof_frf(df=1.0, noise=0.0, seed=0):
    f = np.arange(df, 2000.0, df)
    s = 2j * np.pi * f
    h = np.zeros(f.size, dtype=complex)
    for fn, z in PAIR:
        wn = 2 * np.pi * fn
        h += s**2 / (s**2 + 2 * z * wn * s + wn**2)
    rng = np.random.default_rng(seed)
    h += noise * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    return FRF(f, h[None, None], ["F"], ["a"])


def test_split_pole_is_merged():
    """Three poles under the two peaks (986/1059/1095 Hz as on the real test, plus the
    1246 Hz mode): removing 986 or the 1059/1095 twin does not worsen the fit, so they
    merge into one mode near the truth; the 1246 Hz mode, whose removal does, stays."""
    b = _lscf_band(_sdof_frf(noise=0.002), 850.0, 1500.0, None, None, None, 20, 0.2)
    poles = np.array([_pole(986.0, 0.02), _pole(1059.0, 0.0117), _pole(1095.0, 0.012),
                      _pole(1246.0, 0.04)])
    reps = [(986.0, 0.02, 0, 0, 5), (1059.0, 0.0117, 0, 0, 9), (1095.0, 0.012, 0, 0, 7),
            (1246.0, 0.04, 0, 0, 9)]
    out, reps2, merged = _merge_split_poles(b, poles, reps, True, "accelerance")
    f, z = _pole_params(out)
    assert len(merged) == 2 and f.size == 2
    assert f == pytest.approx([p[0] for p in PAIR], rel=5e-3)
    assert z == pytest.approx([p[1] for p in PAIR], rel=0.1)


def test_split_pole_damping_is_warned():
    """LSCF ζ 0.0117 where the circle fit on the same lines gives 0.038 (what the split
    main pole of the issue showed): the check disagrees and says so; a clean case not."""
    cf = [{"freq_hz": 1059.0, "zeta": 0.038, "resolution_limited": False}]
    rows = _check_rows(np.array([1059.0]), np.array([0.0117]), np.array([0.0008]), [{}], cf,
                       np.array([1059.0]), np.array([0.0117]), [], None)
    assert len(rows) == 1 and rows[0]["agrees"] is False
    assert rows[0]["check"] == "LSCF vs circle fit" and rows[0]["quantity"] == "zeta"
    assert "0.0117 disagrees with the circle fit damping 0.038" in rows[0]["warning"]
    ok = _check_rows(np.array([1059.0]), np.array([0.036]), np.array([0.0008]), [{}], cf,
                     np.array([1059.0]), np.array([0.036]), [], None)
    assert ok[0]["agrees"] is True and "warning" not in ok[0]


def test_clean_pair_has_checks_and_no_warnings():
    res = lscf(_sdof_frf(), 850.0, 1500.0)
    assert_pair(res)
    s = res.summary()
    assert s["warnings"] == [] and len(s["checks"]) >= 2
    assert all(c["agrees"] for c in s["checks"])
    assert {"check", "quantity", "value", "std", "other", "other_std", "agrees"} <= set(s["checks"][0])
