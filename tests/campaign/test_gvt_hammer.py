"""The demo GVT impact runs against their truth (issue 10): the time-domain
refinement for overlapping hits must not replace a consistent
frequency-domain estimate."""

import numpy as np
import pytest

import sysid
from sysid.estimate.hammer import TIME_REFINE_MIN_GAIN, hammer_test


@pytest.mark.parametrize("run, zeta_tol", [
    ("hammer-nofoam-tip", 0.01),     # hits ring at ~48 %: was +4.2 % with the refinement
    ("hammer-nofoam-notip", 0.01),
    ("hammer-foam-notip", 0.01),
    ("hammer-foam-tip", 0.01),
])
def test_gvt_damping_within_1_percent(demo_folder, truth, run, zeta_tol):
    t = truth["runs"][run]
    res = hammer_test(sysid.read(demo_folder / t["file"]), "force", "acc_tip")
    for m in t["modes"]:
        k = int(np.argmin(np.abs(res.modes.freq_hz - m["freq_hz"])))
        assert res.modes.freq_hz[k] == pytest.approx(m["freq_hz"], rel=1e-4), m["name"]
        assert res.modes.zeta[k] == pytest.approx(m["zeta"], rel=zeta_tol), m["name"]
    info = res.params.get("time_refinement")
    if info is not None and not info["applied"]:
        # consistent frequency-domain poles: the time fit gains almost nothing
        assert info["residual_reduction"] < TIME_REFINE_MIN_GAIN
        assert "kept the frequency-domain poles" in info["reason"]
