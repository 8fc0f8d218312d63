"""Safeguards that once were broken on purpose without a test noticing (issue 10)."""

import numpy as np
import pytest

import sysid
from sysid.fit.tfest import tfest

# two modes, 4 poles, over three decades
W1, Z1, W2, Z2 = 2 * np.pi * 2.0, 0.05, 2 * np.pi * 40.0, 0.03


def two_mode_frf(noise=0.03, seed=0):
    f = np.logspace(-1, 2.3, 600)
    s = 2j * np.pi * f
    G = (W1**2 / (s**2 + 2 * Z1 * W1 * s + W1**2)
         + 0.3 * W2**2 / (s**2 + 2 * Z2 * W2 * s + W2**2))
    rng = np.random.default_rng(seed)
    G = G * (1 + noise * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)))
    return sysid.FRF(f, G, ["u"], ["y"])


def pole_errors(est):
    true = np.sort_complex(np.roots(np.polymul([1, 2 * Z1 * W1, W1**2], [1, 2 * Z2 * W2, W2**2])))
    got = np.sort_complex(est.poles)
    return np.abs(got - true) / np.abs(true)


def test_sanathanan_koerner_reweighting_sets_the_start():
    """With a 3-evaluation refinement the result is the SK start (3% line noise): 0.14% with the
    1/|D| reweighting, 9.5% for a plain Levy fit (whose |D|^2 weighting favours
    the high band)."""
    est = tfest(two_mode_frf(), poles=4, zeros=2, max_iter=3, weight="uniform")
    assert est.params["sk_iterations"] > 1
    assert np.max(pole_errors(est)) < 0.01


def test_saved_model_history_names_the_frf_the_fit_used(tmp_path):
    """A sweep is fitted on its full-record FRF: the saved model's history says so (it
    listed the Welch FRF that only lends its coherence)."""
    import tomllib

    from sysid.fit.identify import identify_tf

    fs, n = 200.0, 12000
    t = np.arange(n) / fs
    u = np.sin(2 * np.pi * (0.2 * t + (5.0 - 0.2) / (2 * t[-1]) * t ** 2))
    wn, z = 2 * np.pi * 2.0, 0.1
    import scipy.signal

    _, y, _ = scipy.signal.lsim(([wn ** 2], [1, 2 * z * wn, wn ** 2]), u, t)
    rec = sysid.Record(np.column_stack([u, y]), fs, channels=["u", "y"], kind="sweep")
    res = identify_tf(rec, input="u", output="y", poles=2, zeros=0)
    path = tmp_path / "m.toml"
    sysid.io.write(res.estimate, path)
    doc = tomllib.loads(path.read_text())
    frf_steps = [h for h in doc["source"]["history"] if h["step"] == "frf"]
    assert [h["spectrum"] for h in frf_steps] == ["full record"]
    assert frf_steps[0]["nperseg"] == n and frf_steps[0]["window"] == "boxcar"
    assert frf_steps[0]["coherence_from"]["window"] == "hann"
    assert doc["fit"]["frf_params"]["spectrum"] == "full record"
