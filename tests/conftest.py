"""Shared fixtures: the real data folder, synthetic records, Agg backend."""

from __future__ import annotations

import os
from pathlib import Path

# Small matrices everywhere: threaded BLAS only adds contention on a loaded
# 2-core machine (the grey-box tests take 55 s instead of 8 s with it).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import matplotlib  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

matplotlib.use("Agg")

# CI runs the same examples every time (a failure there can be rerun and bisected), no
# time limit per example on a loaded machine, and no example database carried between runs.
# Locally Hypothesis keeps its random search. HYPOTHESIS_PROFILE=ci reproduces CI anywhere.
settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE",
                                     "ci" if os.environ.get("CI") == "true" else "dev"))

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("SYSID_SHARED_DATA", ROOT.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` relative to the project root (real measured files)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data folder {SHARED_DATA} not present")
    return SHARED_DATA


@pytest.fixture
def sine_record():
    """A 10 s, 100 Hz Record with two channels of known content."""
    import sysid

    t = np.arange(1000) / 100.0
    data = np.c_[np.sin(2 * np.pi * 1.5 * t), 0.5 * np.cos(2 * np.pi * 3.0 * t) + 0.1]
    return sysid.Record(
        data, fs=100.0,
        channels=[sysid.Channel("cmd", "deg", "input"), sysid.Channel("pos", "deg", "output")],
        kind="sweep", tags={"q_frac": 0.6, "config": "+Foam,+Tip"}, id="sine",
    )


# -- two references of a roving-hammer test (one run each) -------------------
#: Two modes 2 % apart (one half-power bandwidth), a third well clear.
MULTIREF_MODES = [(100.0, 0.010), (102.0, 0.012), (150.0, 0.015)]
MULTIREF_SHAPES = np.array([[1.0, 0.8, 0.5], [0.6, -1.0, 1.0], [0.3, 0.9, -0.7]])  # (resp, mode)
#: Reference point 1 sits near a node of the 102 Hz mode.
MULTIREF_REFS = np.array([[1.0, 0.02, 0.8], [0.7, 1.0, 0.6]])                     # (ref, mode)


def multiref_run(ref: int, seed: int, *, fs: float = 1024.0, spacing: float = 4.0,
                 n_hits: int = 3, contact: float = 2e-3, noise: float = 1e-3, run_id: str = ""):
    """One run of hits at reference point ``ref`` (0 or 1): channels F, a1..a3,
    accelerance ``sum_m shape[i, m] ref[r, m] s^2 / (s^2 + 2 zeta w s + w^2)`` (FOH)."""
    import sysid
    from scipy import signal

    rng = np.random.default_rng(seed)
    hits = [1.0 + spacing * k for k in range(n_hits)]
    t = np.arange(int((hits[-1] + spacing) * fs)) / fs
    f = np.zeros_like(t)
    for th in hits:
        m = (t >= th) & (t <= th + contact)
        f[m] += 100 * (1 + 0.1 * rng.standard_normal()) * np.sin(np.pi * (t[m] - th) / contact)
    ys = []
    for shape in MULTIREF_SHAPES:
        y = np.zeros_like(t)
        for m, (fn, z) in enumerate(MULTIREF_MODES):
            w = 2 * np.pi * fn
            b, den, _ = signal.cont2discrete(([shape[m] * MULTIREF_REFS[ref, m], 0, 0],
                                              [1, 2 * z * w, w * w]), 1 / fs, method="foh")
            y += signal.lfilter(np.ravel(b), np.ravel(den), f)
        ys.append(y + noise * np.abs(y).max() * rng.standard_normal(t.size))
    fm = f + noise * 100 * rng.standard_normal(t.size)
    return sysid.Record(np.c_[fm, np.array(ys).T], fs, ["F", "a1", "a2", "a3"], kind="impact",
                        id=run_id)


@pytest.fixture(scope="session")
def multiref_runs():
    """The two runs (``ref1`` near the node, ``ref2``), 3 hits each."""
    return [multiref_run(0, 1, run_id="ref1"), multiref_run(1, 2, run_id="ref2")]
