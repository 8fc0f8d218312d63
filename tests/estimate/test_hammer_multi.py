"""Multi-reference (roving-hammer) tests: one run per reference (issue 10, item 3)."""

import numpy as np
import pytest

from sysid import Record
from sysid.errors import ChannelError, DataError
from sysid.estimate.hammer import hammer_test, hammer_test_multi

from ..conftest import MULTIREF_MODES, MULTIREF_REFS, multiref_run

RESP = ["a1", "a2", "a3"]


@pytest.fixture(scope="module")
def multi(multiref_runs):
    return hammer_test_multi(multiref_runs, "F", RESP)


def test_two_references_find_the_close_pair(multi):
    """Measured: 100.001 / 101.996 / 150.0005 Hz (|err| <= 0.004 %), zeta
    -0.08 % / -0.07 % / +0.05 %."""
    m = multi.modes
    assert m.params["method"] == "PolyMAX" and multi.references == ["ref1:F", "ref2:F"]
    assert m.n_modes == 3
    for k, (fn, z) in enumerate(MULTIREF_MODES):
        assert m.freq_hz[k] == pytest.approx(fn, rel=2e-3)
        assert m.zeta[k] == pytest.approx(z, rel=0.10)
        # participation, 1 at the strongest reference (the node: 0.02)
        want = MULTIREF_REFS[:, k] / MULTIREF_REFS[:, k].max()
        got = [multi.participation[k][r] for r in multi.references]
        np.testing.assert_allclose(got, want, atol=0.03)
    # spread over the 3 replicates (hit j of every reference)
    assert np.all(np.isfinite(m.zeta_std)) and np.all(m.zeta_std < 0.1 * m.zeta)
    assert "3 replicates" in m.params["std_source"]


def test_the_reference_near_the_node_alone_misses_a_mode(multiref_runs, multi):
    """Why several references: ref1 alone gives 2 modes (100, 150 Hz); the
    102 Hz mode (participation 2 %) is hidden under the 100 Hz one."""
    alone = hammer_test(multiref_runs[0], "F", RESP).modes
    assert alone.n_modes == 2 and np.min(np.abs(alone.freq_hz - 102.0)) > 1.0
    assert len(multi.summary()["references"][0]["modes_alone"]) == 2
    assert len(multi.summary()["references"][1]["modes_alone"]) == 3


def test_summary_keeps_the_hammer_keys(multi):
    s = multi.summary()
    assert {"hits_detected", "hits_used", "rejected", "modes", "references",
            "participation"} <= set(s)
    assert s["hits_detected"] == s["hits_used"] == 6 and s["rejected"] == []
    assert [r["run"] for r in s["references"]] == ["ref1", "ref2"]
    assert {"freq_hz", "zeta", "participation"} <= set(s["modes"][0])
    assert multi.frf.data.shape[:2] == (3, 2) and multi.frf.inputs == ["ref1:F", "ref2:F"]


def test_a_rejected_hit_names_its_run():
    """A clipped response in one run: that hit is rejected, with run and reference."""
    r1, r2 = multiref_run(0, 1, run_id="ref1"), multiref_run(1, 2, run_id="ref2")
    a = r2.index("a2")
    seg = r2.data[int(5.0 * r2.fs): int(5.2 * r2.fs), a]
    top = 0.5 * np.abs(seg).max()
    r2.data[int(5.0 * r2.fs): int(5.2 * r2.fs), a] = np.clip(seg, -top, top)
    res = hammer_test_multi([r1, r2], "F", RESP)
    [rej] = res.rejected
    assert rej["run"] == "ref2" and rej["reference"] == "ref2:F" and rej["hit"] == 1
    assert rej["reason"].startswith("overload")
    assert res.hits_used == 5 and res.modes.n_modes == 3


def test_bad_references_are_named():
    r1 = multiref_run(0, 1, run_id="ref1")
    r2 = multiref_run(1, 2, fs=2048.0, run_id="ref2")
    with pytest.raises(DataError, match=r"ref2: sampled at 2048 Hz, the first reference \(ref1\)"):
        hammer_test_multi([r1, r2], "F", RESP)
    r2 = multiref_run(1, 2, run_id="ref2")
    r3 = Record(r2.data, r2.fs, ["hammer", *RESP], kind="impact", id="ref3")
    with pytest.raises(ChannelError, match="ref3"):
        hammer_test_multi([r1, r3], "F", RESP)
