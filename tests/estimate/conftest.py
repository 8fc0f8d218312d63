"""Simulated impact records shared by the hammer tests."""

import numpy as np
import pytest
from scipy import signal

import sysid


def _impact_record(modes, spacing, noise=1e-3, seed=0, *, fs=512.0, contact=5e-3, first=1.0,
                 n_hits=4):
    """Accelerance response (FOH) of the modes to ``n_hits`` half-sine hits
    (``contact`` s long, 10 % scatter in height) ``spacing`` s apart."""
    rng = np.random.default_rng(seed)
    hits = [first + spacing * k for k in range(n_hits)]
    t = np.arange(int((hits[-1] + spacing) * fs)) / fs
    f = np.zeros_like(t)
    for th in hits:
        m = (t >= th) & (t <= th + contact)
        f[m] += 100 * (1 + 0.1 * rng.standard_normal()) * np.sin(np.pi * (t[m] - th) / contact)
    y = np.zeros_like(t)
    for fn, z, a in modes:
        w = 2 * np.pi * fn
        b, den, _ = signal.cont2discrete(([a, 0, 0], [1, 2 * z * w, w * w]), 1 / fs, method="foh")
        y += signal.lfilter(np.ravel(b), np.ravel(den), f)
    fm = f + noise * 100 * rng.standard_normal(t.size)
    y = y + noise * np.abs(y).max() * rng.standard_normal(t.size)
    return sysid.Record(np.c_[fm, y], fs, ["F", "a1"], kind="impact")


@pytest.fixture
def impact_record():
    """``impact_record(modes, spacing, noise, seed, *, fs, contact, first, n_hits)``:
    a Record with channels F and a1 (accelerance of ``modes`` = (f, zeta, a))."""
    return _impact_record
