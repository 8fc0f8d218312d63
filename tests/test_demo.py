"""The demo campaign: files, manifest, determinism and agreement with its truth.

The checks read the raw files with the format libraries themselves (pandas,
scipy.io, npTDMS, pyuff) and use plain FFTs, so they test the demo data
against its saved truth independently of sysid's readers and estimators.
"""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import control
import numpy as np
import pandas as pd
import pytest
import scipy.io
from scipy import signal

from sysid.core import KINDS
from sysid.demo import (
    CONFIGS,
    AeroelasticArticle,
    WingStructure,
    modes_from_eigenvalues,
    simulate,
    write_demo,
)
from sysid.demo.scenario import ONSET_RANGE, demo_article
from sysid.errors import ParameterError

SEED = 2026


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    return write_demo(tmp_path_factory.mktemp("demo_a"), seed=SEED)


@pytest.fixture(scope="module")
def manifest(campaign) -> dict:
    return tomllib.loads((campaign / "campaign.toml").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def truth(campaign) -> dict:
    return json.loads((campaign / "truth.json").read_text(encoding="utf-8"))


def _run(manifest: dict, run_id: str) -> dict:
    return next(r for r in manifest["runs"] if r["id"] == run_id)


# -- reading the raw files with the format libraries ----------------------

_HEADER = re.compile(r"^\s*(.*?)\s*(?:\[(.*)\]|\((.*)\))?\s*$")
_TIME_NAMES = {"time_s", "Time", "t", "time"}


def _read_table(path: Path) -> tuple[dict, dict, np.ndarray | None]:
    """Channels, units and time column of a CSV/TSV with ``name [unit]`` headers."""
    sep = "\t" if path.suffix == ".tsv" else ","
    df = pd.read_csv(path, sep=sep)
    chans, units, time = {}, {}, None
    for col in df.columns:
        name, u1, u2 = _HEADER.match(col).groups()
        if name in _TIME_NAMES:
            time = df[col].to_numpy()
            continue
        chans[name] = df[col].to_numpy()
        units[name] = u1 or u2 or ""
    return chans, units, time


def _read_mat(path: Path) -> tuple[dict, float | None, np.ndarray | None]:
    m = scipy.io.loadmat(path)
    chans, fs, time = {}, None, None
    for k, v in m.items():
        if k.startswith("__"):
            continue
        if k == "Fs":
            fs = float(v.squeeze())
        elif k == "t":
            time = v.ravel()
        elif v.shape[0] > 1:  # matrix variable: one channel per row, <var>_<k>
            for i, row in enumerate(v, start=1):
                chans[f"{k}_{i}"] = row
        else:
            chans[k] = v.ravel()
    return chans, fs, time


def _read_tdms(path: Path) -> tuple[dict, dict, float]:
    from nptdms import TdmsFile

    f = TdmsFile.read(path)
    (group,) = f.groups()
    chans = {c.name: c[:] for c in group.channels()}
    units = {c.name: c.properties["unit_string"] for c in group.channels()}
    fs = 1.0 / group.channels()[0].properties["wf_increment"]
    return chans, units, fs


def _read_uff(path: Path) -> tuple[dict, dict, float]:
    import pyuff

    sets = pyuff.UFF(str(path)).read_sets()
    sets = sets if isinstance(sets, list) else [sets]
    chans = {s["id1"].strip(): s["data"] for s in sets if s["type"] == 58}
    units = {s["id1"].strip(): s["ordinate_axis_units_lab"].strip() for s in sets}
    fs = 1.0 / sets[0]["abscissa_inc"]
    return chans, units, fs


def _read_raw(campaign: Path, run: dict) -> tuple[dict, float]:
    """Channels and sample rate of one run, from its raw file."""
    path = campaign / run["file"]
    if path.suffix in (".csv", ".tsv"):
        chans, _, time = _read_table(path)
        fs = run.get("fs") or 1.0 / np.median(np.diff(time))
    elif path.suffix == ".mat":
        chans, fs, time = _read_mat(path)
        fs = fs or 1.0 / np.median(np.diff(time))
    elif path.suffix == ".tdms":
        chans, _, fs = _read_tdms(path)
    else:
        chans, _, fs = _read_uff(path)
    return chans, float(fs)


# -- manifest and files ---------------------------------------------------

def test_manifest_parses_and_every_file_exists(campaign, manifest):
    assert manifest["name"] == "demo"
    ids = [r["id"] for r in manifest["runs"]]
    assert len(ids) == len(set(ids)) == 38
    for r in manifest["runs"]:
        assert re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)*", r["id"]), r["id"]
        assert set(r) <= {"id", "file", "kind", "fs", "channels", "tags", "description"}, r["id"]
        assert r["kind"] in KINDS
        assert (campaign / r["file"]).is_file(), r["file"]
        for ch in r["channels"].values():
            assert set(ch) == {"unit", "role"}
            assert ch["role"] in ("input", "output", "force", "response", "reference")
    kinds = {r["kind"] for r in manifest["runs"]}
    assert kinds == {"sweep", "step", "dwell", "impact", "gust"}
    formats = {Path(r["file"]).suffix for r in manifest["runs"]}
    assert formats == {".csv", ".tsv", ".mat", ".tdms", ".uff"}
    # fs only where the file has no time base: the CSV logged without a time column
    assert [r["id"] for r in manifest["runs"] if "fs" in r] == ["servo-step"]
    configs = sorted(r["tags"]["config"] for r in manifest["runs"] if r["kind"] == "impact")
    assert configs == sorted(CONFIGS)


def test_analyses_name_existing_runs_channels_and_model(campaign, manifest):
    runs = {r["id"]: r for r in manifest["runs"]}
    types = [a["type"] for a in manifest["analyses"]]
    assert {"tfest", "peaks", "logdec", "hammer", "greybox", "trends", "compare", "linearity",
            "correlate", "flutter"} <= set(types)
    ids = [a["id"] for a in manifest["analyses"]]
    for a in manifest["analyses"]:
        if "of" in a:  # analyses of other analyses' results
            assert set(a["of"] if isinstance(a["of"], list) else [a["of"]]) <= set(ids), a
            if "runs" not in a:
                continue
        if "runs" in a:
            chosen = [runs[i] for i in a["runs"]]
        else:
            chosen = [r for r in runs.values()
                      if all(r["tags"].get(k, r.get(k)) == v for k, v in a["select"].items())]
        assert chosen, a
        names = [a.get(k) for k in ("input", "force")]
        for key in ("output", "response", "channel"):
            v = a.get(key, [])
            names += v if isinstance(v, list) else [v]
        for r in chosen:
            for n in filter(None, names):
                assert n in r["channels"], (a["type"], r["id"], n)
    tf = next(a for a in manifest["analyses"] if a["type"] == "tfest")
    assert [(m["poles"], m["zeros"]) for m in tf["models"]] == [(2, 1), (2, 0)]
    gb = next(a for a in manifest["analyses"] if a["type"] == "greybox")
    model = tomllib.loads((campaign / gb["model"]).read_text())
    A = np.array(model["A"])
    assert A.shape == (6, 6) and np.array(model["B"]).shape == (6, 3)
    assert model["inputs"] == ["elevator", "aileron_in", "aileron_out"]
    assert all(runs[i]["tags"]["q_frac"] == 0.6 for i in gb["runs"])


def test_file_channels_match_manifest(campaign, manifest, truth):
    for r in manifest["runs"]:
        chans, fs = _read_raw(campaign, r)
        assert list(chans) == list(r["channels"]), r["id"]
        assert fs == pytest.approx(truth["runs"][r["id"]]["fs"], rel=1e-9), r["id"]
        n = {x.size for x in chans.values()}
        assert n == {truth["runs"][r["id"]]["n_samples"]}, r["id"]
        assert all(np.isfinite(x).all() for x in chans.values()), r["id"]
    # units carried by the files themselves agree with the manifest
    for r in manifest["runs"]:
        path = campaign / r["file"]
        if path.suffix in (".csv", ".tsv"):
            units = _read_table(path)[1]
        elif path.suffix == ".tdms":
            units = _read_tdms(path)[1]
        elif path.suffix == ".uff":
            units = _read_uff(path)[1]
        else:
            continue
        assert units == {k: v["unit"] for k, v in r["channels"].items()}, r["id"]


def test_project_readers_give_the_manifest_channels(campaign, manifest, truth):
    import sysid

    for r in manifest["runs"]:
        rec = sysid.read(campaign / r["file"], fs=r.get("fs"), channels=r["channels"],
                         kind=r["kind"], tags=r["tags"], id=r["id"])
        assert rec.names == list(r["channels"]), r["id"]
        assert rec.fs == pytest.approx(truth["runs"][r["id"]]["fs"], rel=1e-9), r["id"]
        assert rec.n_samples == truth["runs"][r["id"]]["n_samples"], r["id"]
        assert [c.unit for c in rec.channels] == [c["unit"] for c in r["channels"].values()]


def test_same_seed_same_bytes_other_seed_other_noise(campaign, tmp_path):
    again = write_demo(tmp_path / "b", seed=SEED)
    files = sorted(p.relative_to(campaign) for p in campaign.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    for rel in files:
        assert (campaign / rel).read_bytes() == (again / rel).read_bytes(), rel
    total = sum((campaign / rel).stat().st_size for rel in files)
    assert total < 44e6          # 20-minute turbulence runs and four gust runs included
    other = write_demo(tmp_path / "c", seed=SEED + 1)
    rel = Path("raw/servo_sweep.csv")
    assert (campaign / rel).read_bytes() != (other / rel).read_bytes()
    t_a = json.loads((campaign / "truth.json").read_text())
    t_c = json.loads((other / "truth.json").read_text())
    assert t_c["seed"] == SEED + 1
    # the seed draws the flutter onset (the aerodynamic coupling): wind-off is the same
    # article, every condition with wind differs
    ca, cc = t_a["plant"]["conditions"], t_c["plant"]["conditions"]
    assert ca[0]["A"] == cc[0]["A"] and ca[0]["modes"] == cc[0]["modes"]
    assert all(a["A"] != c["A"] for a, c in zip(ca[1:], cc[1:]))
    on_a, on_c = t_a["flutter"]["onset_q_frac"], t_c["flutter"]["onset_q_frac"]
    assert on_a != on_c and all(ONSET_RANGE[0] <= x <= ONSET_RANGE[1] for x in (on_a, on_c))


def test_write_demo_refuses_bad_seed(tmp_path):
    with pytest.raises(ParameterError, match="seed must be a non-negative integer, got -1"):
        write_demo(tmp_path, seed=-1)
    with pytest.raises(ParameterError, match="seed must be a non-negative integer"):
        write_demo(tmp_path, seed=1.5)
    assert not (tmp_path / "experiments").exists()


def test_article_refuses_bad_condition():
    with pytest.raises(ParameterError, match=r"q_frac must be in \[0, 3\], got 3.5"):
        AeroelasticArticle().plant(3.5)
    with pytest.raises(ParameterError, match=r"q_frac must be in \[0, 3\], got -0.1"):
        AeroelasticArticle().modes(-0.1)
    with pytest.raises(ParameterError, match="unknown configuration 'foam'"):
        WingStructure().modes("foam")


# -- truth is self-consistent ----------------------------------------------

def _check_modes(A, modes):
    lam = np.linalg.eigvals(np.array(A))
    lam = lam[lam.imag > 0]
    got = sorted((abs(l) / (2 * np.pi), -l.real / abs(l)) for l in lam)
    np.testing.assert_allclose(got, modes_from_eigenvalues(np.array(A)), rtol=1e-12)
    want = sorted((m["freq_hz"], m["zeta"]) for m in modes)
    assert len(got) == len(want)
    for (f, z), (ft, zt) in zip(got, want):
        assert f == pytest.approx(ft, rel=1e-9, abs=1e-9)
        assert z == pytest.approx(zt, rel=1e-9, abs=1e-9)


def test_modal_truth_equals_state_space_eigenvalues(truth):
    conds = truth["plant"]["conditions"]
    assert [c["q_frac"] for c in conds] == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    for c in conds:
        _check_modes(c["A"], c["modes"])
        for m in c["modes"]:
            assert m["freq_damped_hz"] == pytest.approx(
                m["freq_hz"] * np.sqrt(1 - m["zeta"] ** 2), rel=1e-12)
    for cfg in CONFIGS:
        _check_modes(truth["structure"]["configs"][cfg]["A"],
                     truth["structure"]["configs"][cfg]["modes"])
    for run_id, r in truth["runs"].items():
        if r["kind"] == "impact":
            assert r["modes"] == truth["structure"]["configs"][r["tags"]["config"]]["modes"]
        elif "q_frac" in r:
            cond = next(c for c in conds if c["q_frac"] == r["q_frac"])
            assert r["modes"] == cond["modes"], run_id


def test_servo_truth(truth):
    bench = truth["servos"]["bench"]
    assert bench["num"] == [1394.0] and bench["den"] == [1.0, 62.2, 1461.0]
    assert bench["dc_gain"] == pytest.approx(0.9541, abs=1e-4)
    assert bench["natural_freq_hz"] == pytest.approx(6.083, abs=1e-3)
    assert bench["zeta"] == pytest.approx(0.8137, abs=1e-4)
    for name, s in truth["servos"].items():
        poles = np.roots(s["den"])
        assert abs(poles[0]) / (2 * np.pi) == pytest.approx(s["natural_freq_hz"], rel=1e-9)
        assert 0.005 <= s["delay_s"] <= 0.020, name
    assert truth["servos"]["aileron_out"]["zeros"]  # the variant with a zero


def test_plant_static_gains_and_trends(truth):
    art = demo_article(SEED)
    conds = truth["plant"]["conditions"]
    c06 = next(c for c in conds if c["q_frac"] == 0.6)
    sys06 = control.ss(c06["A"], c06["B"], c06["C"], c06["D"])
    dc = np.asarray(sys06.dcgain())
    g = np.asarray(art.static_gain06)
    # pitch row reads theta; strain reads 4 eta1 - 25 eta2 (ustrain per mm)
    np.testing.assert_allclose(dc[0], g[0], rtol=1e-9)
    np.testing.assert_allclose(dc[1], 4.0 * g[1] - 25.0 * g[2], rtol=1e-9)
    np.testing.assert_allclose(dc[2:4], 0.0, atol=1e-9)  # accelerometers: no DC response
    modes = {c["q_frac"]: {m["name"]: m for m in c["modes"]} for c in conds}
    qs = sorted(modes)
    pitch_f = [modes[q]["pitch"]["freq_hz"] for q in qs]
    bend1_z = [modes[q]["bending1"]["zeta"] for q in qs]
    # the pitch frequency rises towards the first bending one; the coupled bending
    # ("hump") mode's damping rises with q, then falls towards the flutter onset
    assert np.all(np.diff(pitch_f) > 0) and np.all(np.diff(bend1_z)[:3] > 0)
    assert bend1_z[-1] < bend1_z[-2] and bend1_z[-1] > 0
    unc = {m.name: m for m in art.uncoupled_modes(0.6)}
    assert unc["pitch"].freq_hz == pytest.approx(0.85, abs=1e-12)
    assert unc["pitch"].zeta == pytest.approx(0.20, abs=1e-12)
    assert modes[0.6]["pitch"]["freq_hz"] == pytest.approx(0.85, rel=0.03)
    assert modes[0.6]["pitch"]["zeta"] == pytest.approx(0.20, rel=0.03)
    assert modes[0.0]["bending1"]["zeta"] == pytest.approx(0.005, abs=1e-12)
    assert 0.01 < modes[1.0]["bending1"]["zeta"] < modes[0.8]["bending1"]["zeta"]
    assert 1.3 < modes[0.6]["bending1"]["freq_hz"] < 1.45
    assert modes[0.6]["bending2"]["freq_hz"] == pytest.approx(10.3, abs=0.1)
    assert modes[0.6]["bending2"]["zeta"] < 0.02
    # GVT: the tip mass lowers both frequencies, the foam raises the damping
    cfg = {k: {m["name"]: m for m in v["modes"]} for k, v in truth["structure"]["configs"].items()}
    for mode in ("bending1", "bending2"):
        assert cfg["-Foam,+Tip"][mode]["freq_hz"] < cfg["-Foam,-Tip"][mode]["freq_hz"]
        assert cfg["+Foam,-Tip"][mode]["zeta"] > 2 * cfg["-Foam,-Tip"][mode]["zeta"]
    assert cfg["-Foam,-Tip"]["bending1"]["freq_hz"] == modes[0.0]["bending1"]["freq_hz"]


# -- the data agree with the truth -----------------------------------------

def test_servo_sweep_ratio_matches_servo_tf(campaign, manifest, truth):
    chans, fs = _read_raw(campaign, _run(manifest, "servo-sweep"))
    s = truth["servos"]["bench"]
    U, Y = np.fft.rfft(chans["cmd"]), np.fft.rfft(chans["pos"])
    freq = np.fft.rfftfreq(chans["cmd"].size, 1 / fs)
    # the tapered sweep starts and ends at rest, so one whole-record DFT ratio
    # (averaged over +-0.05 Hz) is the FRF; pot noise 0.04 deg and 0.066 deg
    # quantisation against a 15 deg sweep leave ~0.2 % / 0.2 deg scatter
    for f0 in (0.5, 1.0, 2.0, 4.0, 6.0, 8.0):
        band = np.abs(freq - f0) < 0.05
        H = np.sum(Y[band] * U[band].conj()) / np.sum(np.abs(U[band]) ** 2)
        s_ = 2j * np.pi * f0
        G = np.polyval(s["num"], s_) / np.polyval(s["den"], s_) * np.exp(-s_ * s["delay_s"])
        assert abs(H) / abs(G) == pytest.approx(1.0, abs=0.01), f0
        assert np.degrees(np.angle(H / G)) == pytest.approx(0.0, abs=1.0), f0


def test_servo_step_settles_to_dc_gain_after_delay(campaign, manifest, truth):
    chans, fs = _read_raw(campaign, _run(manifest, "servo-step"))
    s = truth["servos"]["bench"]
    t = np.arange(chans["pos"].size) / fs
    pos = chans["pos"]
    settled = (t > 3.0) & (t < 3.95)  # 10 deg since 1 s
    assert pos[settled].mean() == pytest.approx(10.0 * s["dc_gain"], abs=0.02)
    # nothing moves before the command plus the transport delay
    step_t = truth["runs"]["servo-step"]["excitation"]["step_times_s"][0]
    quiet = (t > step_t - 0.5) & (t < step_t + s["delay_s"])
    assert np.abs(pos[quiet]).max() < 0.25
    assert pos[(t > step_t + s["delay_s"] + 0.05) & (t < step_t + 0.1)].min() > 0.5


def test_laser_offset_and_accelerometer_gravity(campaign, manifest, truth):
    chans, fs = _read_raw(campaign, _run(manifest, "dwell-q00"))
    quiet = slice(0, int(0.4 * fs))  # before the dwell starts
    assert chans["laser"][quiet].mean() == pytest.approx(
        truth["sensors"]["laser"]["offset"], abs=0.01)
    assert chans["acc_fwd"][quiet].mean() == pytest.approx(
        truth["sensors"]["acc_fwd"]["offset"], abs=0.01)


@pytest.mark.parametrize("q", ["00", "04", "08"])
def test_dwell_free_decay_has_true_first_bending_damping(campaign, manifest, truth, q):
    run = _run(manifest, f"dwell-q{q}")
    chans, fs = _read_raw(campaign, run)
    tr = truth["runs"][run["id"]]
    t_stop = tr["excitation"]["t_stop_s"]
    t = np.arange(chans["strain"].size) / fs
    assert t[-1] - t_stop >= 15.0
    sos = signal.butter(4, [0.8, 2.5], "bandpass", fs=fs, output="sos")
    env = np.abs(signal.hilbert(signal.sosfiltfilt(sos, chans["strain"])))
    fit = (t > t_stop + 1) & (t < t_stop + 10)
    slope = np.polyfit(t[fit], np.log(env[fit]), 1)[0]
    bend1 = tr["modes"][1]
    assert bend1["name"] == "bending1"
    zeta = -slope / (2 * np.pi * bend1["freq_hz"])
    # turbulence and noise perturb the envelope: 6 % covers it at every q
    assert zeta == pytest.approx(bend1["zeta"], rel=0.06)
    # the abrupt stop leaves the second bending ringing in the accelerometer
    sos2 = signal.butter(4, [8.0, 13.0], "bandpass", fs=fs, output="sos")
    ring = signal.sosfiltfilt(sos2, chans["acc_fwd"])
    after = np.std(ring[(t > t_stop) & (t < t_stop + 1)])
    late = np.std(ring[(t > t_stop + 6) & (t < t_stop + 7)])
    assert after > 3 * late


def test_impact_fft_peak_at_first_mode(campaign, manifest, truth):
    for run in (r for r in manifest["runs"] if r["kind"] == "impact"):
        chans, fs = _read_raw(campaign, run)
        tr = truth["runs"][run["id"]]
        hits = tr["hits"]
        i0, i1 = (int((h["t_s"] - 0.05) * fs) for h in hits[:2])
        seg = chans["acc_tip"][i0:i1]  # first hit up to the second one
        resolution = fs / seg.size
        spec = np.abs(np.fft.rfft(seg, 8 * seg.size))
        freq = np.fft.rfftfreq(8 * seg.size, 1 / fs)
        for mode, (lo, hi) in zip(tr["modes"], ((0.5, 5.0), (5.0, 20.0))):
            band = (freq > lo) & (freq < hi)
            peak = freq[band][np.argmax(spec[band])]
            assert peak == pytest.approx(mode["freq_hz"], abs=resolution), (run["id"], mode)


def test_hits_and_the_double_hit(campaign, manifest, truth):
    double = truth["double_hit"]
    n_double = 0
    for run in (r for r in manifest["runs"] if r["kind"] == "impact"):
        chans, fs = _read_raw(campaign, run)
        force = chans["force"]
        on = force > 3.0
        starts = np.flatnonzero(on[1:] & ~on[:-1]) + 1
        hits = truth["runs"][run["id"]]["hits"]
        expected = [h["t_s"] for h in hits]
        expected += [h["second_pulse"]["t_s"] for h in hits if h["double"]]
        np.testing.assert_allclose(starts / fs, sorted(expected), atol=2 / fs)
        for k, h in enumerate(hits):
            if h["double"]:
                n_double += 1
                assert (run["id"], k) == (double["run"], double["hit"])
                gap = h["second_pulse"]["t_s"] - h["t_s"]
                assert gap == pytest.approx(0.025, abs=1e-9)
    assert n_double == 1


def test_gust_strain_psd_peaks_at_first_bending(campaign, manifest, truth):
    run = _run(manifest, "gust-q08")
    chans, fs = _read_raw(campaign, run)
    f, P = signal.welch(chans["strain"], fs=fs, nperseg=4096)
    band = (f > 1.0) & (f < 3.0)
    bend1 = truth["runs"]["gust-q08"]["modes"][1]
    assert f[band][np.argmax(P[band])] == pytest.approx(bend1["freq_hz"], abs=fs / 4096)


# -- the simulator -----------------------------------------------------------

def test_simulate_matches_python_control():
    art = AeroelasticArticle()
    sys = art.plant(0.6)
    fs = 200.0
    t = np.arange(2000) / fs
    rng = np.random.default_rng(1)
    u = np.vstack([np.sin(2 * np.pi * 1.3 * t) * t, rng.standard_normal(t.size),
                   np.cos(2 * np.pi * 10 * t) - 1, np.zeros_like(t)])
    y = simulate(sys, u, fs)
    ref = control.forced_response(sys, T=t, U=u).outputs
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-9 * np.abs(ref).max())


def test_simulate_sdof_ramp_step_analytic():
    """SDOF response to a step reached by a ramp over the first sample, exactly."""
    wn, z = 2 * np.pi * 2.0, 0.05
    sys = control.ss([[0, 1], [-wn ** 2, -2 * z * wn]], [[0], [wn ** 2]], [[1, 0]], [[0]])
    fs = 500.0
    h = 1 / fs
    t = np.arange(2000) / fs
    u = np.minimum(t * fs, 1.0)[None, :]
    y = simulate(sys, u, fs)[0]
    lam = complex(-z * wn, wn * np.sqrt(1 - z * z))
    c = z / np.sqrt(1 - z * z)

    def step_integral(tt):  # integral of the unit-step response from 0 to tt
        tt = np.maximum(tt, 0.0)
        e = (np.exp(lam * tt) - 1) / lam
        return tt - (e.real + c * e.imag)

    exact = (step_integral(t) - step_integral(t - h)) / h
    np.testing.assert_allclose(y, exact, atol=1e-10)
