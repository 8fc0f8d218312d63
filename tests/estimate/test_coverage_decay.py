"""Issue 18, fast coverage of the free-decay family: over 40 independent simulated
dwell-then-stop draws (``tests/benchmarks/coverage/decay.py``: new noise and new true
parameters each draw, some in turbulence, some with a second mode, some ending still
ringing) the truth lies within ±1.645 σ of the log-decrement ζ and damped frequency
in 75-99 % of the draws. The peak-time regression's own σ of the frequency (what the
frequency used to carry) and the regression σ of ζ fall short on the same draws."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from sysid.errors import SysidError
from sysid.estimate.decay import log_decrement

DRAWS = Path(__file__).resolve().parents[1] / "benchmarks" / "coverage" / "decay.py"


def _draws_module():
    spec = importlib.util.spec_from_file_location("coverage_decay_draws", DRAWS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def draws():
    mod = _draws_module()
    rng = np.random.default_rng(7)
    out = []
    for _ in range(40):
        rec, z, fd = mod.draw(rng)
        try:
            r = log_decrement(rec, "y")
        except SysidError:
            continue
        out.append((r, z, fd))
    return out


def coverage(err, std):
    z = np.abs(np.asarray(err)) / np.asarray(std)
    z = z[np.isfinite(z)]
    return float(np.mean(z <= 1.645)), z.size


def test_most_draws_give_an_estimate(draws):
    assert len(draws) >= 36


def test_zeta_std_covers(draws):
    c, n = coverage([r.zeta - z for r, z, _ in draws], [r.zeta_std for r, _, _ in draws])
    assert n >= 36 and 0.75 <= c <= 0.99
    formal, _ = coverage([r.zeta - z for r, z, _ in draws],
                         [r.params["zeta_std_regression"] for r, _, _ in draws])
    assert formal < 0.75                         # the regression alone does not


def test_frequency_std_covers(draws):
    err = [r.freq_hz - fd for r, _, fd in draws]
    c, n = coverage(err, [r.freq_std_hz for r, _, _ in draws])
    assert n >= 36 and 0.75 <= c <= 0.99
    # the truth it is compared with is the damped frequency the result claims
    assert all(math.isclose(r.summary()["freq_damped_hz"], r.freq_hz) for r, _, _ in draws)
    # in turbulence the peak-time regression's own sigma is several times too small
    turb = [(r, fd) for r, _, fd in draws if r.params["freq_std_from"] == "disturbance propagation"
            and r.freq_std_hz > 2.0 * r.params["freq_std_regression"]]
    assert len(turb) >= 5
