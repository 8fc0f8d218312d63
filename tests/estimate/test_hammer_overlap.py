"""Impact tests whose hits come before the previous one has died out
(issue 10): the whole-record relation Y = H F refines the poles."""

import numpy as np
import pytest
from sysid.estimate.hammer import RINGING_LIMIT, hammer_test

LOW = (1.35, 0.0254, 1.0)
HIGH = (6.1, 0.015, 0.8)
FS = 512.0


@pytest.fixture
def overlapping(impact_record):
    """Accelerance response of modes to half-sine hits (see tests/estimate/conftest.py)."""
    return lambda modes, spacing, noise=1e-3, seed=0: impact_record(modes, spacing, noise, seed,
                                                                    fs=FS)


def match(res, modes):
    out = []
    for m in modes:
        k = int(np.argmin(np.abs(res.modes.freq_hz - m[0])))
        out.append((res.modes.freq_hz[k], res.modes.zeta[k], k))
    return out


@pytest.mark.parametrize("spacing", [8.0, 6.0])     # the low mode at 18-20 % and 28 %
@pytest.mark.parametrize("modes", [[LOW], [LOW, HIGH]], ids=["1mode", "2modes"])
def test_damping_within_5_percent_when_hits_overlap(modes, spacing, overlapping):
    """Hits 8 s apart: the 1.35 Hz mode still rings at 18-20 % of its start when
    the next hit comes. The windowed-force FRF gave zeta -6.3 % (two modes,
    8 s), -0.8 % / -1.0 % (one mode, 8 s / 6 s); the time-domain refinement
    against the measured force gives 0.0-0.1 %."""
    rec = overlapping(modes, spacing)
    res = hammer_test(rec, "F", "a1")
    assert res.hits_used == 4
    lvl = max(h.ringing_level for h in res.hits[1:])
    assert RINGING_LIMIT < lvl < 0.3
    info = res.params["time_refinement"]
    assert info["applied"] and info["rms_residual_after"] < info["rms_residual_before"]
    for (f, z, k), m in zip(match(res, modes), modes):
        assert f == pytest.approx(m[0], rel=2e-3)
        assert z == pytest.approx(m[1], rel=0.05)
    assert res.summary()["modes"][0]["zeta"] == pytest.approx(res.modes.zeta[0])


def test_time_refinement_is_nearly_exact_without_noise(overlapping):
    """What is left is the decimation to 10 samples per period of the band edge."""
    rec = overlapping([LOW, HIGH], 8.0, noise=0.0)
    res = hammer_test(rec, "F", "a1")
    for (f, z, k), m in zip(match(res, [LOW, HIGH]), [LOW, HIGH]):
        assert f == pytest.approx(m[0], rel=1e-5)
        assert z == pytest.approx(m[1], rel=2e-3)


def test_well_spaced_hits_are_not_refined(overlapping):
    rec = overlapping([HIGH], 8.0)                  # 6.1 Hz at 1.5 %: gone in 8 s
    res = hammer_test(rec, "F", "a1")
    assert res.warnings == [] and "time_refinement" not in res.params
