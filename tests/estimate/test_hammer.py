"""Impact-hammer processing on simulated tests with known modes, and on real hits."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

import sysid
from sysid.errors import ChannelError, EstimationError, ParameterError
from sysid.estimate.hammer import detect_hits, hammer_test, hammer_test_from_hits

# (natural frequency Hz, damping ratio, modal constant at response 1, at response 2)
MODES = [(40.0, 0.01, 1.0, 0.6), (95.0, 0.02, -0.7, 0.5), (170.0, 0.005, 0.5, -0.4)]
HIT_TIMES = (0.5, 3.5, 6.5, 9.5, 12.5)


def half_sine(t, t0, width, amp):
    x = np.zeros_like(t)
    m = (t >= t0) & (t <= t0 + width)
    x[m] = amp * np.sin(np.pi * (t[m] - t0) / width)
    return x


def respond(f, fs, modes, col):
    """Accelerance response of the modal model to the sampled force (FOH)."""
    y = np.zeros_like(f)
    for m in modes:
        fn, z, A = m[0], m[1], m[col]
        wn = 2 * np.pi * fn
        b, a, _ = signal.cont2discrete(([A, 0, 0], [1, 2 * z * wn, wn**2]), 1 / fs, method="foh")
        y += signal.lfilter(np.ravel(b), np.ravel(a), f)
    return y


def impact_test(*, fs=4096.0, hits=HIT_TIMES, double=(2, 0.025, 0.4), width=1e-3,
                duration=15.5, modes=MODES, noise=2e-3, seed=0, responses=1, clip=None,
                tail=None):
    """Continuous record with several half-sine hits on a known modal model.

    ``double = (hit, delay_s, relative_amplitude)`` adds a second pulse to one
    hit; ``clip = (channel, hit)`` clips that channel at 70 % of its peak
    around that hit; ``tail = (amplitude, time constant)`` adds a decaying
    force tail after every pulse (a hammer that does not leave cleanly).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * fs)) / fs
    f = np.zeros_like(t)
    for k, th in enumerate(hits):
        amp = 100 * (1 + 0.1 * rng.standard_normal())
        f += half_sine(t, th, width, amp)
        if tail is not None:  # joins the pulse at its peak, decays monotonically
            m = t >= th + width / 2
            f[m] += tail[0] * amp * np.exp(-(t[m] - th - width / 2) / tail[1])
        if double and k == double[0]:
            f += half_sine(t, th + double[1], width, amp * double[2])
    ys = [respond(f, fs, modes, 2 + r) for r in range(responses)]
    fn = f + noise * 100 * rng.standard_normal(t.size)
    ys = [y + noise * np.abs(y).max() * rng.standard_normal(t.size) for y in ys]
    data = np.c_[fn, np.array(ys).T]
    if clip is not None:
        ch, k = clip
        lo, hi = int(hits[k] * fs), int((hits[k] + 0.5) * fs)
        rail = 0.7 * np.abs(data[lo:hi, ch]).max()
        data[lo:hi, ch] = np.clip(data[lo:hi, ch], -rail, rail)
    names = [sysid.Channel("F", "N", "force")] + [
        sysid.Channel(f"a{r + 1}", "m/s^2", "response") for r in range(responses)]
    return sysid.Record(data, fs, names, kind="impact", id="sim")


def delay_in(reason):
    """The delay (ms) of the second pulse quoted in a double-hit reason."""
    import re

    return float(re.search(r"([0-9.]+) ms after", reason).group(1))


def match(result, modes):
    """Estimated (freq, zeta) of the mode nearest each true one."""
    out = []
    for m in modes:
        k = int(np.argmin(np.abs(result.modes.freq_hz - m[0])))
        out.append((result.modes.freq_hz[k], result.modes.zeta[k], k))
    return out


# -- accuracy on simulated impact tests ----------------------------------------------
LIGHT = [(40.0, 0.005, 1.0, 0.6), (95.0, 0.01, -0.7, 0.5), (170.0, 0.03, 0.5, -0.4)]
HEAVY = [(25.0, 0.03, 1.0, 0.6), (60.0, 0.015, 0.6, -0.5)]


@pytest.mark.parametrize("modes", [MODES, LIGHT, HEAVY], ids=["mixed", "light", "2modes-heavy"])
def test_simulated_impact_test_accuracy(modes):
    rec = impact_test(modes=modes)
    res = hammer_test(rec, "F", "a1")
    assert res.hits_detected == 5
    assert res.hits_used == 4
    assert [r["hit"] for r in res.rejected] == [2]
    assert "double hit" in res.rejected[0]["reason"]
    assert delay_in(res.rejected[0]["reason"]) == pytest.approx(25.0, abs=0.3)
    assert res.modes.n_modes == len(modes)
    for (f, z, k), m in zip(match(res, modes), modes):
        assert f == pytest.approx(m[0], rel=1e-3)  # requirement 0.5 %
        assert z == pytest.approx(m[1], rel=0.02)  # requirement 5 %
        # uncertainty from the spread over the four hits, and it is honest:
        # the error is within a few standard deviations of the mean
        assert np.isfinite(res.modes.zeta_std[k]) and res.modes.zeta_std[k] > 0
        assert abs(z - m[1]) < 4 * res.modes.zeta_std[k] / np.sqrt(4) + 1e-3 * m[1]
        hp = res.modes.half_power[k]
        if hp and not hp["resolution_limited"]:
            assert hp["zeta"] == pytest.approx(m[1], rel=0.2)
    per = res.to_pandas("per_hit")
    assert sorted(per.hit.unique()) == [0, 1, 3, 4]


@pytest.mark.parametrize("length", [0.5, 1.0])
def test_window_damping_corrected(length):
    """Short records need an exponential window; its damping is removed."""
    rec = impact_test(modes=LIGHT)
    res = hammer_test(rec, "F", "a1", record_length=length)
    tau = res.window["tau_s"]
    assert res.window["exponential"] and tau is not None and 0 < tau < length
    assert res.window["end_level_after"] == pytest.approx(0.01, rel=0.05)
    measured = res.modes.params["zeta_measured"]
    for (f, z, k), m in zip(match(res, LIGHT), LIGHT):
        assert f == pytest.approx(m[0], rel=2e-3)
        assert z == pytest.approx(m[1], rel=0.03)
        # the uncorrected estimate carries the window's 1/(tau w): biased
        added = 1 / (tau * 2 * np.pi * m[0])
        assert measured[k] == pytest.approx(m[1] + added, rel=0.03)
        assert measured[k] > m[1] * 1.05


def test_frf_amplitude_is_not_rescaled():
    """|H| away from resonance equals the analytic accelerance (no N/sum(w))."""
    rec = impact_test(noise=5e-4)
    for length in (None, 0.5):
        res = hammer_test(rec, "F", "a1", record_length=length, modal=False)
        tau = res.window["tau_s"]
        shift = 1 / tau if tau else 0.0
        s = 2j * np.pi * res.frf.freq
        truth = np.zeros(s.shape, dtype=complex)
        for fn, z, a, _ in MODES:  # the windowed FRF: poles moved by 1/tau
            wn = 2 * np.pi * fn
            lam = complex(-z * wn - shift, wn * np.sqrt(1 - z**2))
            r = a / (2j * lam.imag)
            truth += s**2 * (r / (s - lam) + np.conj(r) / (s - np.conj(lam)))
        # an N/sum(w) factor would scale |H| by 2.5 for the 0.5 s window;
        # what is left is leakage of the resonances (largest far below them)
        for f0, tol in ((20.0, 0.015), (65.0, 0.015), (130.0, 0.015), (250.0, 0.01), (500.0, 0.015)):
            i = int(np.argmin(np.abs(res.frf.freq - f0)))
            assert abs(res.frf.data[0, 0, i]) == pytest.approx(abs(truth[i]), rel=tol if not tau else 0.03 if f0 > 60 else 0.1)
            assert res.frf.coherence[0, 0, i] > 0.99


def test_mode_shapes_for_every_response():
    rec = impact_test(responses=2)
    res = hammer_test(rec, "F", ["a1", "a2"])
    assert res.frf.outputs == ["a1", "a2"]
    for (f, z, k), m in zip(match(res, MODES), MODES):
        ratio = res.modes.residues[1, k] / res.modes.residues[0, k]
        assert ratio.real == pytest.approx(m[3] / m[2], rel=0.01)
        assert abs(ratio.imag) < 0.01 * abs(ratio.real)
        assert z == pytest.approx(m[1], rel=0.02)


# -- hit detection -------------------------------------------------------------------
@pytest.mark.parametrize("length", [None, 0.02, 0.3, 0.5, 1.0, 2.0])
def test_verdict_does_not_depend_on_record_length(length):
    rec = impact_test()
    res = hammer_test(rec, "F", "a1", record_length=length, modal=False)
    assert res.hits_detected == 5 and res.hits_used == 4
    assert [r["hit"] for r in res.rejected] == [2]
    assert [h.time_s for h in res.hits] == pytest.approx(np.array(HIT_TIMES) + 0.5e-3, abs=2e-3)
    if length is not None:
        assert res.record_length_s == pytest.approx(length, abs=1 / rec.fs)


@pytest.mark.parametrize("width_ms", [0.2, 0.5, 1.0, 3.0, 10.0])
@pytest.mark.parametrize("length", [None, 0.2, 0.5])
def test_clean_single_hits_of_any_width_pass(width_ms, length):
    rec = impact_test(fs=25600.0, hits=(0.1, 0.7, 1.3, 1.9, 2.5), duration=3.1, double=None,
                      width=width_ms * 1e-3, modes=HEAVY)
    res = hammer_test(rec, "F", "a1", record_length=length, modal=False)
    assert res.hits_detected == 5
    assert res.rejected == []
    # half-sine: FWHM is 2/3 of the contact time
    for h in res.hits:
        assert h.pulse_width_s == pytest.approx(2 / 3 * width_ms * 1e-3, rel=0.1, abs=2 / rec.fs)


@pytest.mark.parametrize("delay_ms", [3.0, 5.0, 12.0, 25.0, 30.0, 80.0])
@pytest.mark.parametrize("length", [None, 0.25, 0.5])
@pytest.mark.parametrize("width_ms", [0.5, 2.0])
def test_double_hits_are_rejected(delay_ms, length, width_ms):
    rec = impact_test(fs=20480.0, hits=(0.1, 0.7, 1.3, 1.9, 2.5), duration=3.1,
                      double=(3, delay_ms * 1e-3, 0.3), width=width_ms * 1e-3, modes=HEAVY)
    res = hammer_test(rec, "F", "a1", record_length=length, modal=False)
    assert res.hits_detected == 5
    assert [r["hit"] for r in res.rejected] == [3]
    assert delay_in(res.rejected[0]["reason"]) == pytest.approx(delay_ms, abs=0.2)


def test_double_hit_overlapping_the_first_pulse():
    """A bounce that starts before the first pulse has ended."""
    rec = impact_test(fs=20480.0, hits=(0.1, 0.7, 1.3, 1.9, 2.5), duration=3.1,
                      double=(1, 3e-3, 0.4), width=4e-3, modes=HEAVY)
    res = hammer_test(rec, "F", "a1", modal=False)
    assert [r["hit"] for r in res.rejected] == [1]
    assert "double hit" in res.rejected[0]["reason"]


def test_double_hit_on_a_force_tail():
    """The force has not returned to zero (a decaying tail) when the bounce comes."""
    rec = impact_test(fs=20480.0, hits=(0.1, 0.7, 1.3, 1.9, 2.5), duration=3.1,
                      double=(4, 6e-3, 0.3), width=1e-3, modes=HEAVY, tail=(0.15, 0.01))
    res = hammer_test(rec, "F", "a1", modal=False)
    assert res.hits_detected == 5
    assert [r["hit"] for r in res.rejected] == [4]


def test_negative_force_polarity_and_offsets():
    """A force sensor giving negative pulses, DC offsets: same hits, FRF sign kept."""
    rec = impact_test()
    ref = hammer_test(rec, "F", "a1")
    flipped = rec.replace(data=np.c_[3.0 - rec.data[:, 0], rec.data[:, 1] + 0.5])
    res = hammer_test(flipped, "F", "a1")
    assert [r["hit"] for r in res.rejected] == [2] and res.hits_detected == 5
    np.testing.assert_allclose(res.modes.freq_hz, ref.modes.freq_hz, rtol=1e-5)
    np.testing.assert_allclose(res.modes.zeta, ref.modes.zeta, rtol=5e-3)
    assert res.record_length_s == ref.record_length_s
    i = int(np.argmin(np.abs(res.frf.freq - 65.0)))
    assert res.frf.data[0, 0, i] == pytest.approx(-ref.frf.data[0, 0, i], rel=1e-3)
    assert res.modes.residues[0, 0] == pytest.approx(-ref.modes.residues[0, 0], rel=5e-3)


def test_detect_hits_alone():
    hits = detect_hits(impact_test(), "F")
    assert [h.accepted for h in hits] == [True, True, False, True, True]
    assert all(h.peak_force == pytest.approx(100, rel=0.35) for h in hits)
    assert hits[2].n_pulses == 2


@pytest.mark.parametrize("channel, name", [(0, "F"), (1, "a1")])
def test_overload_is_rejected(channel, name):
    rec = impact_test(double=None, clip=(channel, 3), width=3e-3)
    res = hammer_test(rec, "F", "a1", modal=False)
    assert [r["hit"] for r in res.rejected] == [3]
    assert "overload" in res.rejected[0]["reason"] and repr(name) in res.rejected[0]["reason"]


def test_quantised_wide_pulse_is_not_an_overload():
    """A 10 ms pulse sampled fast and quantised has equal samples at its top: not clipping."""
    rec = impact_test(fs=25600.0, hits=(0.1, 0.7, 1.3, 1.9, 2.5), duration=3.1, double=None,
                      width=10e-3, modes=HEAVY, noise=2e-4)
    q = rec.data.copy()
    q[:, 0] = np.round(q[:, 0] / 0.05) * 0.05  # 0.05 N steps on a ~100 N pulse
    res = hammer_test(rec.replace(data=q), "F", "a1", modal=False)
    assert res.rejected == []


# -- separate hit records, real data ------------------------------------------------------
def test_separate_records_equal_continuous():
    rec = impact_test(double=None)
    fs = rec.fs
    cuts = [rec.replace(data=rec.data[int((t - 0.01) * fs): int((t + 2.4) * fs)])
            for t in HIT_TIMES]
    res = hammer_test_from_hits(cuts, "F", "a1")
    assert res.hits_detected == 5 and res.hits_used == 5
    for (f, z, k), m in zip(match(res, MODES), MODES):
        assert f == pytest.approx(m[0], rel=1e-3)
        assert z == pytest.approx(m[1], rel=0.02)


def test_separate_records_double_hit():
    rec = impact_test()
    fs = rec.fs
    cuts = [rec.replace(data=rec.data[int((t - 0.01) * fs): int((t + 2.0) * fs)])
            for t in HIT_TIMES]
    for length in (None, 0.02, 0.5):  # 20 ms: the bounce (25 ms) is outside the record
        res = hammer_test_from_hits(cuts, "F", "a1", modal=False, record_length=length)
        assert [r["hit"] for r in res.rejected] == [2]


@pytest.fixture(scope="module")
def pyfrf_hits():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "pyfrf-impact"
    if not root.is_dir():
        pytest.skip(f"{root} not present")
    recs = []
    for k in range(1, 6):
        a = np.load(root / f"measurements_{k}.npy")
        fs = 1 / np.median(np.diff(a[0]))
        recs.append(sysid.Record(a[1:].T, fs, ["force", "response"], kind="impact",
                                 id=f"measurements_{k}"))
    return recs


def test_real_hits_pyfrf(pyfrf_hits):
    res = hammer_test_from_hits(pyfrf_hits, "force", "response")
    assert res.hits_detected == 5 and res.hits_used == 5 and res.rejected == []
    f = res.frf.freq
    coh = res.frf.coherence[0, 0]
    mag = np.abs(res.frf.data[0, 0])
    for f0 in (810.0, 900.0, 2640.0, 3670.0):
        band = np.flatnonzero(np.abs(f - f0) <= 25)
        peak = band[np.argmax(mag[band])]
        assert coh[peak] > 0.99, f"coherence {coh[peak]:.4f} at the {f0:g} Hz resonance"
        near = np.abs(res.modes.freq_hz - f0)
        assert near.min() < 0.005 * f0, f"no mode within 0.5 % of {f0:g} Hz"
        k = int(np.argmin(near))
        # the README's half-power range is 3e-4..2e-3 ("resolution-limited at
        # 1 Hz"); the lightest modes, one line of half-power band, read 2.1-2.7e-4
        assert (3e-4 if f0 < 1000 else 2e-4) <= res.modes.zeta[k] <= 2e-3
        assert np.isfinite(res.modes.zeta_std[k])
    assert all(h.pulse_width_s < 5e-4 for h in res.hits)
    # the 1518 Hz mode rings at 17 % at the end of the 1 s records: the
    # slow-mode window applies (adding at most 3x its damping); the hits are
    # well spaced (quiet pre-triggers), so no warning
    from sysid.estimate.hammer import MAX_ADDED_DAMPING, MODE_END_LIMIT

    assert res.warnings == [] and all(h.pretrigger_level < 0.01 for h in res.hits)
    assert "1518 Hz" in res.params["tau_rule"]
    assert max(res.window["mode_end_level"]) < MODE_END_LIMIT
    k = int(np.argmin(np.abs(res.modes.freq_hz - 1518)))
    added = 1 / (res.window["tau_s"] * 2 * np.pi * res.modes.freq_hz[k])
    assert 0 < added <= MAX_ADDED_DAMPING * res.modes.zeta[k] * 1.01


# -- views and bad input ----------------------------------------------------------
def test_result_views():
    res = hammer_test(impact_test(), "F", "a1")
    hits = res.to_pandas("hits")
    assert list(hits.index) == [0, 1, 2, 3, 4] and list(hits.accepted).count(False) == 1
    assert len(res.to_pandas("modes")) == res.modes.n_modes
    s = res.summary()
    assert s["hits_detected"] == 5 and s["rejected"][0]["hit"] == 2
    assert {"freq_hz", "zeta", "zeta_std", "half_power_zeta"} <= set(s["modes"][0])
    assert res.frf.params["n_averages"] == 4 and res.frf.estimator == "H1"
    drawn = res.plot()
    assert len(drawn.artists["pulse_lines"]) == 5 and len(drawn.artists["frf_lines"]) == 1
    import matplotlib.pyplot as plt

    plt.close(drawn.figure)
    h2 = hammer_test(impact_test(), "F", "a1", estimator="H2", modal=False)
    assert h2.frf.estimator == "H2"


def test_no_hit_above_noise():
    rng = np.random.default_rng(1)
    rec = sysid.Record(rng.standard_normal((8192, 2)), 4096.0, ["F", "a1"])
    with pytest.raises(EstimationError, match=r"force channel 'F'.*no hit above the noise"):
        hammer_test(rec, "F", "a1")


def test_all_hits_rejected():
    rec = impact_test(hits=(0.5, 3.5), duration=6.5, double=(0, 0.02, 0.5), clip=(1, 1))
    with pytest.raises(EstimationError, match=r"all 2 hits rejected.*hit 0: double hit.*hit 1: overload"):
        hammer_test(rec, "F", "a1")


def test_bad_channels_and_lengths():
    rec = impact_test()
    with pytest.raises(ChannelError, match="no channel 'acc'.*available: F, a1"):
        hammer_test(rec, "F", "acc")
    with pytest.raises(ParameterError, match="longer than the hits allow"):
        hammer_test(rec, "F", "a1", record_length=5.0)
    with pytest.raises(ParameterError, match="both the force and a response"):
        hammer_test(rec, "F", ["F"])
    with pytest.raises(ParameterError, match="band"):
        hammer_test(rec, "F", "a1", fmin=10, fmax=5000)
    bad = rec.replace(data=rec.data.copy())
    bad.data[100, 1] = np.nan
    with pytest.raises(sysid.SysidError, match="'a1'.*row 100"):
        hammer_test(bad, "F", "a1")


# -- a weak, lightly damped mode that outlasts the response envelope ----------------
def _weak_low_mode_test(zeta1, fs, spacing, width):
    """In acceleration a 1.42 Hz mode is 50x weaker than a 10.3 Hz one, so the
    response envelope decays long before it does."""
    modes = [(1.42, zeta1, 1.0, 0.0), (10.3, 0.01, 1.0, 0.0)]
    hits = (1.0, 1.0 + spacing, 1.0 + 2 * spacing)
    rec = impact_test(fs=fs, hits=hits, duration=hits[-1] + spacing, double=None,
                      modes=modes, width=width, noise=1e-3)
    return rec, modes


def _residue_errors(res, modes):
    out = []
    for (f, z, k), (fn, zn, a, _) in zip(match(res, modes), modes):
        wd = 2 * np.pi * fn * np.sqrt(1 - zn**2)
        out.append(abs(res.modes.residues[0, k] / (a / (2j * wd)) - 1))  # receptance residue
    return out


def test_slow_weak_mode_gets_full_records():
    """The '1.5 x decay of the envelope' record (9.8 s) cut the 2 %-damped low
    mode at 18 % of its start: its pole stays exact but its residue was 16 %
    off (the cut factor |1 - exp(lambda T)|; 0.5..1.5 on the demo campaign).
    With the records as long as the hit spacing it decays to 0.5 %."""
    from sysid.estimate.hammer import MODE_END_LIMIT

    rec, modes = _weak_low_mode_test(0.02, 500.0, 30.0, 6e-3)
    res = hammer_test(rec, "F", "a1")
    assert res.hits_detected == 3 and res.hits_used == 3
    assert res.record_length_s == pytest.approx(30.0, abs=0.02)   # the hit spacing
    # the records grow to the spacing for the line spacing now (4 lines per
    # 4 % of 0.5 Hz), before the slow-mode rule would
    assert "lines per 4% of the lowest mode" in res.params["record_length_rule"]
    assert res.window["tau_s"] is None                            # no window needed there
    assert max(res.window["mode_end_level"]) < 0.01 < MODE_END_LIMIT
    assert res.modes.n_modes == 2
    for (f, z, k), m in zip(match(res, modes), modes):
        assert f == pytest.approx(m[0], rel=1e-3)
        assert z == pytest.approx(m[1], rel=0.01)
    assert max(_residue_errors(res, modes)) < 0.02


def test_slow_weak_mode_gets_a_window_from_its_pole():
    """0.5 % damping: the low mode still rings at 41 % when the next hit comes,
    so the full record needs an exponential window chosen from that mode's
    pole (to MODE_END_TARGET), and its damping is removed again."""
    from sysid.estimate.hammer import MODE_END_LIMIT, MODE_END_TARGET

    rec, modes = _weak_low_mode_test(0.005, 1000.0, 20.0, 3e-3)
    res = hammer_test(rec, "F", "a1")
    assert res.record_length_s == pytest.approx(20.0, abs=0.02)
    tau = res.window["tau_s"]
    assert tau is not None and 5 < tau < 15
    ends = res.window["mode_end_level"]
    assert max(ends) == pytest.approx(MODE_END_TARGET, rel=0.1) and max(ends) < MODE_END_LIMIT
    assert res.modes.n_modes == 2
    for (f, z, k), m in zip(match(res, modes), modes):
        assert f == pytest.approx(m[0], rel=1e-3)
        assert z == pytest.approx(m[1], rel=0.03)          # 1/(tau w) = 0.012 removed
    k = match(res, modes)[0][2]
    added = 1 / (tau * 2 * np.pi * 1.42)
    assert res.modes.params["zeta_measured"][k] == pytest.approx(0.005 + added, rel=0.03)
    # what is left is the previous hit's ringing inside each record (41 %)
    errs = _residue_errors(res, modes)
    assert errs[0] < 0.2 and errs[1] < 0.01


def test_slow_mode_rule_keeps_a_given_record_length_and_window():
    rec, _ = _weak_low_mode_test(0.005, 1000.0, 20.0, 3e-3)
    res = hammer_test(rec, "F", "a1", record_length=8.0, exp_window="none")
    assert res.record_length_s == pytest.approx(8.0) and res.window["tau_s"] is None
    assert max(res.window["mode_end_level"]) > 0.5   # reported, not hidden


def test_unrepeatable_noise_pole_is_not_a_mode():
    """1 % noise, 1 s records: the stabilization diagram of the average keeps a
    pole near 106 Hz that no mode explains; its damping scatters over the hits
    by more than itself (a real mode's by 1-3 %), so it is dropped, with the reason."""
    hits = tuple(0.3 + k for k in range(5))
    modes = [(30.0, 0.03, 1.0, 0.5), (75.0, 0.03, -0.6, 0.5), (160.0, 0.03, 0.4, -0.4)]
    rec = impact_test(fs=2048.0, hits=hits, duration=hits[-1] + 1.0, modes=modes, noise=1e-2,
                      width=1e-3, seed=1)
    res = hammer_test(rec, "F", "a1")
    assert res.hits_used == 4 and [r["hit"] for r in res.rejected] == [2]
    assert res.modes.n_modes == 3
    for (f, z, k), m in zip(match(res, modes), modes):
        assert f == pytest.approx(m[0], rel=1e-3)
        assert z == pytest.approx(m[1], rel=0.03)
        assert res.modes.zeta_std[k] < 0.1 * z
    # LSCF's orders now stop at what the band needs (issue 20), and the noise
    # pole may not reach the average's diagram at all; where it does, it is dropped
    dropped = res.modes.params.get("modes_dropped", [])
    assert len(dropped) <= 1 and not np.any((res.modes.freq_hz > 100) & (res.modes.freq_hz < 115))
    for d in dropped:  # by the hits' scatter, or already by LSCF's own damping sigma
        assert 100 < d["freq_hz"] < 115
        assert "not repeatable" in d["reason"] or "damping uncertain" in d["reason"]
        assert d["zeta_std"] > 0.5 * abs(d["zeta"])
    assert sorted({d["mode"] for d in res.per_hit}) == [0, 1, 2]
    assert len(res.window["mode_end_level"]) == 3
    assert len(res.summary()["modes"]) == 3


# -- separate records: the slow-mode window; hits that start while the last one rings --
def _single_hit_records(modes, n_rec=5, fs=1000.0, length=20.1):
    """One record per hit, each a free decay from rest (its own noise)."""
    return [impact_test(fs=fs, hits=(0.1,), duration=length, double=None, modes=modes,
                        width=3e-3, noise=1e-3, seed=k) for k in range(n_rec)]


def test_separate_records_slow_mode_gets_a_window_from_its_pole():
    """A 0.5 %-damped 1.42 Hz mode, 50x weaker than the 10.3 Hz one, still
    rings at 42 % at the end of 20 s records (the envelope rule sees only
    the strong mode): its residue was 40 % off. The records cannot be longer,
    so the window from its pole (to MODE_END_TARGET, <= 3x its damping) is
    applied and its damping removed again."""
    from sysid.estimate.hammer import MAX_ADDED_DAMPING, MODE_END_LIMIT, MODE_END_TARGET

    modes = [(1.42, 0.005, 1.0, 0.0), (10.3, 0.01, 1.0, 0.0)]
    recs = _single_hit_records(modes)
    bare = hammer_test_from_hits(recs, "F", "a1", exp_window="none")
    assert max(bare.window["mode_end_level"]) > 0.4       # the case the rule is for
    assert _residue_errors(bare, modes)[0] > 0.3          # leakage-biased without it
    res = hammer_test_from_hits(recs, "F", "a1")
    assert res.hits_used == 5 and res.warnings == []
    tau = res.window["tau_s"]
    assert tau is not None and "slowest mode (1.42 Hz)" in res.params["tau_rule"]
    sig = 2 * np.pi * 1.42 * 0.005
    assert 1 / tau <= MAX_ADDED_DAMPING * sig * (1 + 0.02)
    assert 1 / tau == pytest.approx(np.log(1 / MODE_END_TARGET) / (0.975 * 20.1 - 0.1) - sig,
                                    rel=0.03)
    ends = res.window["mode_end_level"]
    assert max(ends) == pytest.approx(MODE_END_TARGET, rel=0.1) and max(ends) < MODE_END_LIMIT
    assert res.modes.n_modes == 2
    for (f, z, k), m in zip(match(res, modes), modes):
        assert f == pytest.approx(m[0], rel=1e-3)
        assert z == pytest.approx(m[1], rel=0.01)
    k = match(res, modes)[0][2]
    assert res.modes.params["zeta_measured"][k] == pytest.approx(
        0.005 + 1 / (tau * 2 * np.pi * 1.42), rel=0.01)
    # what remains is the cut factor at MODE_END_TARGET (about 5 %), not 40 %
    errs = _residue_errors(res, modes)
    assert errs[0] < MODE_END_TARGET + 0.01 and errs[1] < 0.01


def test_separate_records_window_rule_keeps_a_given_window():
    modes = [(1.42, 0.005, 1.0, 0.0), (10.3, 0.01, 1.0, 0.0)]
    res = hammer_test_from_hits(_single_hit_records(modes, n_rec=3), "F", "a1",
                                exp_window="none")
    assert res.window["tau_s"] is None and "tau_rule" not in res.params
    assert max(res.window["mode_end_level"]) > 0.4         # reported, not hidden


def test_hits_still_ringing_are_warned_continuous():
    """20 s spacing, 0.5 % at 1.42 Hz: exp(-zeta w 20 s) = 41 % of the previous
    hit's low mode is left when hits 1 and 2 come; a warning, not a rejection."""
    from sysid.estimate.hammer import RINGING_LIMIT

    rec, modes = _weak_low_mode_test(0.005, 1000.0, 20.0, 3e-3)
    res = hammer_test(rec, "F", "a1")
    assert res.hits_used == 3 and res.rejected == []
    assert [w["hit"] for w in res.hit_warnings] == [1, 2]
    # from the previous main pulse (1.5 ms into it) to the record start (5 ms pre-trigger)
    truth = np.exp(-2 * np.pi * 1.42 * 0.005 * (20.0 - 0.0065))
    for h in res.hits[1:]:
        assert h.ringing_level == pytest.approx(truth, rel=0.02)
        assert "1.42 Hz" in h.warning and f"{h.ringing_level:.0%}" in h.warning
    assert res.hits[0].warning == "" and res.hits[0].ringing_level is None
    s = res.summary()
    assert [w["hit"] for w in s["hit_warnings"]] == [1, 2]
    assert s["hits"][1]["warning"] == res.hits[1].warning
    # well spaced (3 s, slowest mode decays to 5e-4): no warning
    ok = hammer_test(impact_test(), "F", "a1")
    assert ok.warnings == [] and ok.summary()["warnings"] == []
    assert all(h.ringing_level < 1e-3 < RINGING_LIMIT for h in ok.hits[1:])


def test_hits_still_ringing_are_warned_separate_records():
    """Hits 0.3 s apart cut into separate records: the previous hit's 170 Hz
    mode (0.5 %) is at exp(-5.34 x 0.29) = 21 % in each pre-trigger."""
    from sysid.estimate.hammer import PRETRIGGER_LIMIT

    hits = (0.5, 0.8, 1.1, 1.4, 1.7)
    rec = impact_test(hits=hits, duration=2.5, double=None)
    fs = rec.fs
    cuts = [rec.replace(data=rec.data[int((t - 0.01) * fs): int((t + 0.29) * fs)])
            for t in hits]
    res = hammer_test_from_hits(cuts, "F", "a1", modal=False)
    assert res.hits_used == 5
    assert [w["hit"] for w in res.hit_warnings] == [1, 2, 3, 4]
    assert all("pre-trigger" in w["warning"] for w in res.hit_warnings)
    assert all(h.pretrigger_level > PRETRIGGER_LIMIT for h in res.hits[1:])
    assert res.hits[0].pretrigger_level < 0.01
    # the same hits 3 s apart: quiet pre-triggers
    rec = impact_test(double=None)
    cuts = [rec.replace(data=rec.data[int((t - 0.01) * fs): int((t + 2.4) * fs)])
            for t in HIT_TIMES]
    res = hammer_test_from_hits(cuts, "F", "a1", modal=False)
    assert res.warnings == [] and all(h.pretrigger_level < 0.01 for h in res.hits)
    # a noisy sensor (noise 2 % of the peak response) is not ringing
    rec = impact_test(double=None, noise=0.02)
    cuts = [rec.replace(data=rec.data[int((t - 0.01) * fs): int((t + 2.4) * fs)])
            for t in HIT_TIMES]
    res = hammer_test_from_hits(cuts, "F", "a1", modal=False)
    assert res.warnings == []
    assert all(0.01 < h.pretrigger_level < PRETRIGGER_LIMIT for h in res.hits)



def test_widely_spaced_hits_keep_the_modal_band():
    """120 s between 3 hits: the full records hold 120 000 lines, and with 3
    averages noise spikes reach 10 dB prominence and 0.95 coherence by chance
    near 0.4 fs; the default band went to 400 Hz and LSCF lost the 1.42 Hz
    mode. A resonance must also stand 10 dB above the band's median level."""
    rec, modes = _weak_low_mode_test(0.005, 1000.0, 120.0, 3e-3)
    res = hammer_test(rec, "F", "a1")
    assert res.params["fmax_hz"] == pytest.approx(1.25 * 10.3, rel=0.01)
    assert res.modes.n_modes == 2 and res.warnings == []
    for (f, z, k), m in zip(match(res, modes), modes):
        assert f == pytest.approx(m[0], rel=1e-3)
        assert z == pytest.approx(m[1], rel=0.02)
    assert max(_residue_errors(res, modes)) < 0.02


# -- one option set -----------------------------------------------------------------------
def test_hammer_options_one_set_keywords_and_old_names():
    from sysid.estimate.hammer import HammerOptions

    rec = impact_test(double=None)
    by_kw = hammer_test(rec, "F", "a1", modal=False, exp_window="none", record_length=2.0)
    opt = HammerOptions(modal=False, tau="none", record_length=2.0)
    by_opt = hammer_test(rec, "F", "a1", opt)
    assert np.array_equal(by_kw.frf.data, by_opt.frf.data)
    assert HammerOptions.build(n_modes=2) == HammerOptions(modes=2)
    assert HammerOptions.build(opt, tau=0.5) == HammerOptions(modal=False, tau=0.5,
                                                               record_length=2.0)
    with pytest.raises(TypeError, match="unexpected keyword argument 'n_mode'"):
        hammer_test(rec, "F", "a1", n_mode=2)
    with pytest.raises(TypeError, match="'modes' twice"):
        HammerOptions.build(modes=2, n_modes=3)
    with pytest.raises(ParameterError, match="invalid estimator 'H3'"):
        HammerOptions(estimator="H3")
    cuts = [rec.replace(data=rec.data[int((t - 0.01) * rec.fs): int((t + 2.4) * rec.fs)])
            for t in HIT_TIMES]
    with pytest.raises(TypeError, match="pretrigger"):
        hammer_test_from_hits(cuts, "F", "a1", pretrigger=0.01)
