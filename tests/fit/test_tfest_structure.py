"""tfest on structures (issue 17 item 5) and its self-check against the FRF it was
fitted to: the candidate rule, modal rows, the structure/servo distinction, diverged
fits, the delay hint only where the residual phase says a delay."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as sig

import sysid
from sysid.fit.identify import identify_tf
from sysid.fit.tfest import _divergence, tfest
from sysid.fit.validate import _prefer, compare_models

FS, UP = 256.0, 8
# two close modes in the band 6-8.5 Hz, and strong modes outside it that dominate the
# sweep's time history (as on the F-16): Hz, zeta, residue of s^2 / (s^2 + 2 zeta w s + w^2)
IN_BAND = [(6.66, 0.02, 1.0), (7.3, 0.015, 2.0)]
OUT_OF_BAND = [(3.1, 0.03, 8.0), (12.5, 0.02, 6.0)]
CANDIDATES = [{"name": "one mode", "poles": 2, "zeros": 2},
              {"name": "two modes", "poles": 4, "zeros": 4}]


def accelerance(modes):
    num, den = np.array([0.0]), np.array([1.0])
    for f, z, r in modes:
        w = 2 * np.pi * f
        d = np.array([1.0, 2 * z * w, w * w])
        num = np.polyadd(np.polymul(num, d), np.polymul([r, 0.0, 0.0], den))
        den = np.polymul(den, d)
    return np.trim_zeros(num, "f"), den


def force_sweep(modes, seed, T=90.0, snr_db=30.0):
    """Force -> acceleration sweep 2-15 Hz, simulated mode by mode on a finer grid."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(FS * UP * T)) / (FS * UP)
    u = sig.chirp(t, 2.0, T, 15.0)
    y = np.zeros(t.size)
    for m in modes:
        dn, dd, _ = sig.cont2discrete(accelerance([m]), 1 / (FS * UP), method="foh")
        y += sig.lfilter(np.ravel(dn), np.ravel(dd), u)
    y, u = y[::UP], u[::UP]
    y = y + rng.normal(0.0, np.std(y) * 10 ** (-snr_db / 20), y.size)
    return sysid.Record(np.c_[u, y], FS, [sysid.Channel("force", "N", "input"),
                                          sysid.Channel("acc", "m/s^2", "output")],
                        kind="sweep", id="sweep")


@pytest.fixture(scope="module")
def close_pair():
    rec = force_sweep(IN_BAND + OUT_OF_BAND, seed=2)
    return identify_tf(rec, input="force", output="acc", models=CANDIDATES, fmin=6.0,
                       fmax=8.5)


def test_close_modes_prefer_the_two_mode_structure(close_pair):
    s = close_pair.summary()
    c = s["comparison"]
    rows = {m["name"]: m for m in c["models"]}
    # the old rule's symptom: the sweep's time fit hardly tells the two structures apart
    assert abs(rows["two modes"]["sweep_time_fit_percent"]
               - rows["one mode"]["sweep_time_fit_percent"]) < 1.0
    assert c["preferred"] == "two modes" and c["preferred_by"] == "FRF AICc"
    assert s["preferred_by"] == "FRF AICc"
    assert rows["two modes"]["aicc"] < rows["one mode"]["aicc"] - 2
    assert any("two modes (4 poles, 4 zeros) preferred by the lowest AICc" in n
               for n in s["notes"])
    modes = [m for m in s["modes"] if not m["real"]]
    assert len(modes) == 2
    for m, (f, z, _) in zip(modes, IN_BAND):
        assert m["freq_hz"] == pytest.approx(f, rel=0.005)
        assert m["zeta"] == pytest.approx(z, rel=0.10)
        assert m["freq_std_hz"] > 0 and m["zeta_std"] > 0
    assert s["system"] == "structure"
    # the preferred model is clean: no warning, every self-check agrees
    assert s["warnings"] == [] and all(ch["agrees"] for ch in s["checks"])


def test_the_one_mode_candidate_is_told_it_misses_a_mode(close_pair):
    one = close_pair.comparison.estimate("one mode")
    text = " ".join(one.warnings)
    assert "misses the measured FRF" in text
    assert "peaks at 6.6" in text and "a mode may be missing" in text
    bad = [ch for ch in one.checks if not ch["agrees"]]
    assert any(ch["quantity"] == "freq_hz" and ch["other"] == pytest.approx(6.66, abs=0.05)
               for ch in bad)
    assert not any("delay" in w for w in one.warnings)      # the order is wrong, not a delay


def test_self_check_clean_single_mode_gets_no_warning():
    rec = force_sweep([(7.0, 0.02, 1.5)], seed=5, T=60.0)
    est = tfest(rec, 2, 2, input="force", output="acc", fmin=5.0, fmax=9.0)
    assert est.system == "structure" and not est.diverged and est.converged
    assert est.warnings == []
    assert est.checks and all(ch["agrees"] for ch in est.checks)
    m = [m for m in est.modes if not m["real"]][0]
    assert m["freq_hz"] == pytest.approx(7.0, rel=1e-3)


def test_report_rows_of_a_structure_are_modes_not_a_servo():
    from sysid.analyses import get

    rec = force_sweep([(7.0, 0.02, 1.5)], seed=6, T=40.0)
    ident = identify_tf(rec, input="force", output="acc", poles=2, zeros=2, fmin=5.0, fmax=9.0)
    atype = get("tfest")
    rows = atype.rows(ident, "sweep", "")
    assert len(rows) == 1 and rows[0]["mode"] == 1 and rows[0]["freq Hz"].startswith("7")
    assert not any(k in rows[0] for k in ("delay ms", "DC gain", "num", "den"))
    ((order, caption, srows),) = atype.summary_rows(ident, {"analysis": "a", "run": "sweep"}, "")
    assert "Modal" in caption and "Servo" not in caption and srows[0]["mode"] == 1


def test_report_rows_of_a_servo_show_gain_bandwidth_and_delay_only_when_estimated():
    from sysid.analyses import get

    f = np.linspace(0.2, 10, 300)
    s = 2j * np.pi * f
    num, den = [1394.0], [1.0, 62.2, 1461.0]
    G = np.polyval(num, s) / np.polyval(den, s)
    atype = get("tfest")
    est = tfest(sysid.FRF(f, G, ["cmd"], ["pos"], input_units=["deg"], output_units=["deg"]),
                2, 0)
    assert est.system == "servo"
    ident = sysid.fit.identify.TFIdentification(est)
    row = atype.rows(ident, "r", "")[0]
    assert "delay ms" not in row and {"DC gain", "bandwidth Hz", "ωn Hz", "ζ"} <= set(row)
    assert est.dc_gain == pytest.approx(1394 / 1461, rel=1e-6)
    wn = np.sqrt(1461.0) / (2 * np.pi)
    assert [m["freq_hz"] for m in est.modes] == [pytest.approx(wn, rel=1e-6)]
    # -3 dB bandwidth of the true servo, computed independently
    fb = np.geomspace(0.01, 100, 200001)
    mag = np.abs(1394 / ((2j * np.pi * fb) ** 2 + 62.2 * 2j * np.pi * fb + 1461))
    bw = fb[np.argmax(mag < 1394 / 1461 / np.sqrt(2))]
    assert est.bandwidth_hz == pytest.approx(bw, rel=2e-3)
    auto = tfest(sysid.FRF(f, G * np.exp(-s * 0.01), ["cmd"], ["pos"]), 2, 0, delay="auto")
    row = atype.rows(sysid.fit.identify.TFIdentification(auto), "r", "")[0]
    assert "delay ms" in row and auto.delay == pytest.approx(0.01, abs=1e-6)


def test_a_diverged_fit_is_warned_and_never_preferred(close_pair):
    omega = 2 * np.pi * np.linspace(6.0, 8.5, 50)
    den = np.real(np.poly([-2.7e11, -1 + 45j, -1 - 45j]))
    msg = _divergence(den, omega, "FRF force->acc")
    assert "diverged" in msg and "-2.7e+11" in msg
    assert _divergence(np.real(np.poly([-1 + 45j, -1 - 45j])), omega, "x") == ""
    # the rule skips a diverged candidate even when its AICc is the lowest
    cands = close_pair.comparison.candidates
    best = close_pair.comparison.estimate("two modes")
    best.params["diverged"] = True
    try:
        name, reason, by = _prefer(cands, False, 1.0)
    finally:
        best.params["diverged"] = False
    assert name == "one mode" and "diverged: never preferred" in reason


def test_compare_models_warns_for_a_candidate_that_failed():
    rec = force_sweep([(7.0, 0.02, 1.5)], seed=7, T=30.0)
    cmp_ = compare_models(rec, [{"name": "ok", "poles": 2, "zeros": 2},
                                {"name": "too many", "poles": 40, "zeros": 40}],
                          fmin=6.8, fmax=7.2)
    assert cmp_.preferred == "ok"
    assert any("too many could not be fitted" in w for w in cmp_.summary()["warnings"])


@pytest.mark.parametrize("units, zeros, given, kind", [
    (("N", "m/s^2"), 0, None, "structure"),        # force -> motion
    (("deg", "ustrain"), 2, None, "structure"),    # a strain response
    (("", ""), 2, None, "structure"),              # relative degree 0
    (("deg", "deg"), 0, None, "servo"),
    (("deg", "deg"), 0, "structure", "structure"),  # the user says so
])
def test_structure_or_servo(units, zeros, given, kind):
    f = np.linspace(0.5, 10, 200)
    s = 2j * np.pi * f
    w = 2 * np.pi * 4.0
    G = (s**2 if zeros == 2 else 1.0) * w**2 / (s**2 + 0.1 * w * s + w**2)
    frf = sysid.FRF(f, G, ["u"], ["y"], input_units=[units[0]], output_units=[units[1]])
    est = tfest(frf, 2, zeros, system=given)
    assert est.system == kind and est.summary()["system"] == kind
