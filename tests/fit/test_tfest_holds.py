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
