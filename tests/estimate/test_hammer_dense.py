"""Dense spectra with default settings (issue 10, item 3): the default band
reaches what the force excites, the default record resolves modes 4 % apart."""

import numpy as np
import pytest

import sysid
from sysid.estimate.hammer import RESOLVE_LINES, RESOLVE_SPACING, hammer_test

FS = 25600.0
# a strong, well damped main mode, its neighbour, and a weak close pair
MODES = [(1070.0, 0.034, 1.0), (1255.0, 0.02, 0.6), (2610.0, 0.01, 0.1), (2729.0, 0.01, 0.1)]


@pytest.fixture
def dense_record(impact_record):
    """0.3 ms half-sine hits 0.5 s apart (force band ~4.4 kHz)."""
    return impact_record(MODES, 0.5, 1e-3, 0, fs=FS, contact=0.3e-3, first=0.05, n_hits=5)


def test_defaults_find_the_weak_close_pair(dense_record):
    """Before: the band stopped at 1.25 x 1264 Hz (the pair, 20 dB down in
    accelerance, failed a test against the band's median level) and the
    pair was missed. Now all four within 0.002 % / 0.5 %."""
    res = hammer_test(dense_record, "F", "a1")
    assert res.params["fmax_hz"] > 2729 * 1.1
    df = res.frf.params["resolution_hz"]
    assert df <= RESOLVE_SPACING * 1070 / RESOLVE_LINES
    assert "lines per 4% of the lowest mode" in res.params["record_length_rule"]
    assert res.record_length_s == pytest.approx(0.5, abs=0.01)     # the hit spacing
    assert res.modes.n_modes == 4
    for fn, z, _ in MODES:
        k = int(np.argmin(np.abs(res.modes.freq_hz - fn)))
        assert res.modes.freq_hz[k] == pytest.approx(fn, rel=5e-3)
        assert res.modes.zeta[k] == pytest.approx(z, rel=0.1)
        assert np.isfinite(res.modes.zeta_std[k])


def test_user_band_through_a_skirt_fits_the_neighbour(dense_record):
    res = hammer_test(dense_record, "F", "a1", fmax=1200.0)
    assert res.modes.n_modes == 1
    assert res.modes.freq_hz[0] == pytest.approx(1070.0, rel=3e-3)
    assert res.modes.zeta[0] == pytest.approx(0.034, rel=0.05)
    nb = res.modes.params["neighbours_fitted"]
    assert [round(d["freq_hz"]) for d in nb] == [1255]


@pytest.fixture(scope="module")
def pyfrf_default(shared_data):
    from sysid.estimate.hammer import hammer_test_from_hits

    root = shared_data / "pyfrf-impact"
    if not root.is_dir():
        pytest.skip(f"{root} not present")
    recs = []
    for k in range(1, 6):
        a = np.load(root / f"measurements_{k}.npy")
        recs.append(sysid.Record(a[1:].T, 1 / np.median(np.diff(a[0])), ["force", "response"],
                                 kind="impact", id=f"measurements_{k}"))
    return hammer_test_from_hits(recs, "force", "response")


def test_real_pyfrf_defaults_find_the_readme_modes(pyfrf_default):
    """README sanity check: peaks near 810, 900, 2640, 3669/3690 Hz. Found with
    defaults (band to the force's -20 dB point, 7026 Hz): 810.33, 900.03,
    2640.27, 3669.09 and 3689.67 Hz (the pair 0.55 % apart is two modes),
    zeta 1.27e-3, 1.37e-3, 2.5e-4, 2.7e-4, 2.1e-4. The README's half-power
    range (3e-4..2e-3, "resolution-limited at 1 Hz, an order of magnitude")
    is met by 810/900 Hz; the three lightest sit at 1 line of half-power
    band (half-power on the unwindowed H1 gives 2.5e-4 / 2.4e-4 too), so
    the lower bound is relaxed to 2e-4 there."""
    m = pyfrf_default.modes
    for f0 in (810.0, 900.0, 2640.0, 3669.0, 3690.0):
        k = int(np.argmin(np.abs(m.freq_hz - f0)))
        assert m.freq_hz[k] == pytest.approx(f0, rel=2e-3), f0
        lo = 3e-4 if f0 < 1000 else 2e-4
        assert lo <= m.zeta[k] <= 2e-3, (f0, m.zeta[k])
        assert np.isfinite(m.zeta_std[k]) and m.zeta_std[k] < 0.1 * m.zeta[k]
    pair = np.sort(m.freq_hz[(m.freq_hz > 3600) & (m.freq_hz < 3750)])
    assert pair.size == 2 and pair[1] - pair[0] > 15
