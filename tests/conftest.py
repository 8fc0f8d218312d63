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

matplotlib.use("Agg")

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
