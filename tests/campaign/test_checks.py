"""Cross-checks between analyses: a free decay against the modal fit at the same condition."""

from __future__ import annotations

import math

import pytest

from sysid.campaign.checks import campaign_checks, condition


def _out(analysis, type_, run, result):
    return {"analysis": analysis, "type": type_, "run": run, "result": result, "error": None}


TAGS = {"dwell-q4": {"q_frac": 0.4, "amplitude_deg": 4.0, "surface": "aileron", "dwell_freq_hz": 1.39},
        "sweep-q4": {"q_frac": 0.4, "amplitude_deg": 5.0, "surface": "aileron"},
        "sweep-q8": {"q_frac": 0.8, "amplitude_deg": 5.0, "surface": "aileron"},
        "hit": {"q_frac": 0.4, "config": "+Foam"}}


def test_condition_leaves_out_the_excitation_tags():
    assert condition(TAGS["dwell-q4"]) == {"q_frac": 0.4} == condition(TAGS["sweep-q4"])
    assert condition(TAGS["hit"]) == {"q_frac": 0.4, "config": "+Foam"}


@pytest.mark.parametrize("other_zeta, agrees", [(0.0187, True), (0.0160, False)])
def test_decay_against_the_modal_fit_at_the_same_condition(other_zeta, agrees):
    fn, z = 1.3918, 0.0185
    fd = fn * math.sqrt(1 - z * z)           # a free decay rings at the damped frequency
    decay = _out("dwell", "logdec", "dwell-q4", {"zeta": z, "zeta_std": 4e-4, "freq_hz": fd})
    mode = {"freq_hz": fn, "freq_std_hz": 1e-3, "zeta": other_zeta, "zeta_std": 5e-4}
    outcomes = [decay,
                _out("modes", "tfest", "sweep-q4", {"modes": [{"freq_hz": 0.72, "zeta": 0.16,
                                                               "zeta_std": 1e-3}, mode]}),
                _out("modes", "tfest", "sweep-q8", {"modes": [dict(mode, zeta=0.05)]}),
                _out("gvt", "hammer", "hit", {"modes": [dict(mode, zeta=0.05)]})]
    checks = campaign_checks(TAGS, outcomes)
    # only the sweep at the same q (not q 0.8, not the hit of another config), its 1.39 Hz mode
    assert [c["runs"] for c in checks] == [["dwell-q4", "sweep-q4"]]
    c = checks[0]
    assert c["value"] == z and c["other"] == other_zeta and c["agrees"] is agrees
    # 1.96 combined sigma: |0.0185 - 0.0187| = 2e-4 < 1.96 * 6.4e-4; 2.5e-3 is beyond it
    assert ("warning" in c) is (not agrees)
    if not agrees:
        assert "0.0185" in c["warning"] and "0.016" in c["warning"]


def test_no_sigma_no_verdict():
    decay = _out("dwell", "logdec", "dwell-q4", {"zeta": 0.0185, "zeta_std": None,
                                                 "freq_hz": 1.39})
    fit = _out("modes", "tfest", "sweep-q4", {"modes": [{"freq_hz": 1.39, "zeta": 0.03,
                                                         "zeta_std": 1e-4}]})
    (c,) = campaign_checks(TAGS, [decay, fit])
    assert c["agrees"] is None and "warning" not in c
