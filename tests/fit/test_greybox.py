"""Grey-box fit: discretisation, Jacobians, accuracy on simulated 6-state articles.

The articles: pitch mode 0.75-0.95 Hz (zeta 0.17-0.23), first bending
1.28-1.52 Hz, second bending 9.5-11 Hz, three surface inputs, pitch and
strain outputs; 120 s log sweeps 0.1-15 Hz at 200 Hz with 2% output noise,
one per input. The prior is the finite-element kind: every modal frequency
8-15% off, damping ten times too low, control effectiveness 20-50% too high,
couplings +-30%.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

import sysid
from sysid.errors import ChannelError, DataError, ParameterError
from sysid.fit import greybox as gb
from sysid.fit.greybox import (continuous_frf, fit_greybox, fit_input_column, fit_percent,
                               modal_table, sampled_frf)
from sysid.io.model import read_ss_model as load_model
from sysid.models import StateSpaceModel

STATES = ["theta", "q", "eta1", "eta1_dot", "eta2", "eta2_dot"]
INPUTS = ["elevator", "aileron_in", "aileron_out"]
OUTPUTS = ["pitch", "strain"]
BAND = (0.2, 14.0)


def article_matrices(f, z, coup, Bdyn, Crow):
    """A with kinematic rows and one second-order dynamic row per mode."""
    A = np.zeros((6, 6))
    B = np.zeros((6, 3))
    for k in range(3):
        w = 2 * np.pi * f[k]
        A[2 * k, 2 * k + 1] = 1.0
        A[2 * k + 1, 2 * k] = -w**2
        A[2 * k + 1, 2 * k + 1] = -2 * z[k] * w
        B[2 * k + 1] = Bdyn[k]
    for (r, c), v in coup.items():
        A[2 * r + 1, c] += v
    return A, B, np.array(Crow, float), np.zeros((2, 3))


def make_article(seed):
    """(true, prior) matrices of one article; the prior is perturbed as an FE model."""
    rng = np.random.default_rng(seed)
    f = np.array([rng.uniform(0.75, 0.95), rng.uniform(1.28, 1.52), rng.uniform(9.5, 11.0)])
    z = np.array([rng.uniform(0.17, 0.23), rng.uniform(0.02, 0.04), rng.uniform(0.015, 0.03)])
    w = 2 * np.pi * f
    coup = {}
    for r in range(3):          # aerodynamic coupling of the bending modes through pitch
        for c in range(6):
            if c // 2 == r or (r > 0 and c // 2 > 0):
                continue
            scale = w[r] * w[c // 2] if c % 2 == 0 else w[r] * 0.05
            coup[(r, c)] = rng.uniform(-0.08, 0.08) * scale
    Bdyn = np.array([[rng.uniform(3, 5), rng.uniform(-1, -0.5), rng.uniform(-0.8, -0.3)],
                     [rng.uniform(-8, -4), rng.uniform(10, 16), rng.uniform(6, 10)],
                     [rng.uniform(-60, -30), rng.uniform(80, 150), rng.uniform(-150, -80)]])
    Bdyn *= np.array([[w[0]**2 / 10], [w[1]**2 / 10], [w[2]**2 / 100]])
    Crow = [[1, 0, 0, 0, 0, 0], [0, 0, 1.0, 0, rng.uniform(0.5, 1.0), 0]]
    true = article_matrices(f, z, coup, Bdyn, Crow)
    fp = f * (1 + rng.choice([-1, 1], 3) * rng.uniform(0.08, 0.15, 3))
    coup_p = {k: v * rng.uniform(0.7, 1.3) for k, v in coup.items()}
    prior = article_matrices(fp, z / 10, coup_p, Bdyn * rng.uniform(1.2, 1.5, Bdyn.shape), Crow)
    return true, prior


def extreme_prior(true, sign):
    """Worst prior of the issue: every mode 15% off, damping /10, effectiveness +50%."""
    A, B, C, D = (M.copy() for M in true)
    for k in range(3):
        A[2 * k + 1, 2 * k] *= (1 + sign * 0.15) ** 2
        A[2 * k + 1, 2 * k + 1] *= (1 + sign * 0.15) / 10
        B[2 * k + 1] *= 1.5
    return A, B, C, D


def model_of(mats, **kw):
    return StateSpaceModel(STATES, INPUTS, OUTPUTS, *mats, **kw)


def log_sweep(fs, duration):
    t = np.arange(int(duration * fs)) / fs
    u = scipy.signal.chirp(t, 0.1, t[-1], 15.0, method="logarithmic", phi=-90)
    return t, u * np.minimum(1, np.minimum(t, t[-1] - t) / 2.0)


def sweeps(true, seed, fs=200.0, duration=120.0, noise=0.02):
    """One sweep per surface; scipy's lsim (input linear between samples) is the truth."""
    rng = np.random.default_rng(seed + 1000)
    A, B, C, D = true
    t, u = log_sweep(fs, duration)
    recs = []
    for i, name in enumerate(INPUTS):
        _, y, _ = scipy.signal.lsim(scipy.signal.StateSpace(A, B[:, [i]], C, D[:, [i]]), u, t)
        y = y + noise * y.std(axis=0) * rng.standard_normal(y.shape)
        data = np.zeros((t.size, 5))
        data[:, i] = u
        data[:, 3:] = y
        recs.append(sysid.Record(data, fs, INPUTS + OUTPUTS, kind="sweep", id=f"sweep-{name}"))
    return recs


def true_fit(model, true):
    """Fit (%) of each output/input FRF of ``model`` to the true system's over BAND."""
    f = np.linspace(*BAND, 1000)
    Ht = continuous_frf(*true, f)
    Hm = continuous_frf(*model.matrices(), f)
    return {f"{y}/{u}": fit_percent(Hm[:, o, i], Ht[:, o, i])
            for o, y in enumerate(OUTPUTS) for i, u in enumerate(INPUTS)}


def mode_errors(fitted_A, true_A):
    mt = modal_table(true_A, STATES)
    mf = modal_table(fitted_A, STATES)
    assert len(mt) == len(mf) == 3
    return ([abs(b["freq_hz"] / a["freq_hz"] - 1) for a, b in zip(mt, mf)],
            [abs(b["zeta"] / a["zeta"] - 1) for a, b in zip(mt, mf)])


@pytest.fixture(scope="module")
def article():
    true, prior = make_article(0)
    return true, prior, sweeps(true, 0)


@pytest.fixture(scope="module")
def result(article):
    true, prior, recs = article
    return fit_greybox(model_of(prior), recs)


# -- building blocks ----------------------------------------------------------
@pytest.mark.parametrize("hold, method", [("zoh", "zoh"), ("foh", "foh")])
def test_sampled_frf_matches_scipy_discretisation(hold, method):
    true, _ = make_article(3)
    A, B, C, D = true
    fs = 200.0
    f = np.linspace(0.1, 40, 300)
    H = sampled_frf(A, B, C, D, f, fs, hold)
    for i in range(3):
        Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B[:, [i]], C, D[:, [i]]), 1 / fs,
                                                       method=method)
        z = np.exp(2j * np.pi * f / fs)
        ref = np.array([Cd @ np.linalg.solve(zk * np.eye(6) - Ad, Bd) + Dd for zk in z])[:, :, 0]
        np.testing.assert_allclose(H[:, :, i], ref, rtol=1e-9, atol=1e-12)
    # far below Nyquist the sampled-data FRF is the continuous one (with a
    # half-sample delay for a held input)
    Hc = continuous_frf(A, B, C, D, f)
    if hold == "zoh":
        Hc = Hc * np.exp(-1j * np.pi * f / fs)[:, None, None]
    assert fit_percent(H[f < 2], Hc[f < 2]) > 99.9


def test_simulation_matches_scipy_lsim():
    true, _ = make_article(1)
    A, B, C, D = true
    t, u = log_sweep(200.0, 20.0)
    rec = sysid.Record(np.c_[u, np.zeros((t.size, 2)), np.ones((t.size, 2)) * t[:, None]], 200.0,
                       INPUTS + OUTPUTS)
    m = model_of(true)
    run = gb.prepare_runs(m, [rec], None)[0]
    # inputs are taken relative to their trim (mean of the first 10 samples)
    _, y_ref, _ = scipy.signal.lsim(scipy.signal.StateSpace(A, B[:, [0]], C, D[:, [0]]),
                                    u - u[:10].mean(), t)
    y = gb._simulate_model(m, run, "foh")
    np.testing.assert_allclose(y, y_ref.T, rtol=0, atol=1e-9 * np.abs(y_ref).max())


def test_analytic_jacobians_match_finite_differences(article):
    true, prior, recs = article
    m = model_of(prior)
    par = m.parametrisation()
    runs = gb.prepare_runs(m, recs[:2], None)
    for rec, run in zip(recs, runs):
        run.frf, excited = gb.measured_frf(rec, run, OUTPUTS, gb.default_nperseg(rec), "H1")
        run.lines, run.weight = gb.select_lines(run.frf, excited, None, None, run.fs, 0.6)
    prob = gb._Problem(m, par, runs, "foh", 0.0)
    rng = np.random.default_rng(0)
    for kind in ("logmag", "log", "time"):
        def ev(th, jac=False):
            if kind == "time":
                return prob.time_residual(th, jac)
            return prob.freq_residual(th, kind, jac)

        r, J = ev(par.prior, True)
        for k in rng.choice(len(par), 3, replace=False):
            def central(h):
                tp, tm = par.prior.copy(), par.prior.copy()
                tp[k] += h
                tm[k] -= h
                return (ev(tp)[0] - ev(tm)[0]) / (2 * h)

            h = 1e-3 * par.scales[k]
            fd = (4 * central(h / 2) - central(h)) / 3          # Richardson: O(h^4)
            # (a B entry of an input no run here excites has a zero column)
            err = np.linalg.norm(fd - J[:, k]) / max(np.linalg.norm(J[:, k]),
                                                     1e-6 * np.linalg.norm(J))
            assert err < 1e-4, (kind, par.names[k], err)


def test_modal_table_participation():
    true, _ = make_article(0)
    modes = modal_table(true[0], STATES)
    # pitch mode lives in theta/q; second bending in eta2/eta2_dot (velocity largest)
    assert max(modes[0]["participation"], key=modes[0]["participation"].get) in ("theta", "q")
    p2 = modes[2]["participation"]
    assert max(p2, key=p2.get) == "eta2_dot" and p2["eta2_dot"] == 1.0
    assert p2["eta2"] == pytest.approx(1 / (2 * np.pi * modes[2]["freq_hz"]), rel=0.05)


# -- accuracy -----------------------------------------------------------------
def test_prior_is_far_off(article):
    true, prior, _ = article
    df, dz = mode_errors(prior[0], true[0])
    assert min(df) > 0.05 and all(abs(e - 0.9) < 0.05 for e in dz)   # 5-15% off, zeta /10
    assert min(true_fit(model_of(prior), true).values()) < 0


def test_fit_recovers_modes_and_frfs(article, result):
    true, prior, _ = article
    df, dz = mode_errors(result.model.A, true[0])
    assert max(df) < 0.01, df        # every mode within 1% in frequency
    assert max(dz) < 0.10, dz        # and 10% in damping
    fits = true_fit(result.model, true)
    assert min(fits.values()) >= 97.0, fits
    # measured numbers (seed 0): modes within 0.002% / 0.02%, FRFs 99.9% to the truth
    assert max(df) < 1e-3 and max(dz) < 1e-2 and min(fits.values()) > 99.5
    for pair, v in result.fit_percent.items():
        assert v > result.fit_percent_prior[pair] + 50, pair
        assert result.fit_percent_time[pair] > 97.0, pair   # 2% noise: ~99.98% possible
    assert all(s["converged"] for s in result.stages)


def test_converges_from_the_worst_prior():
    true, _ = make_article(3)
    prior = extreme_prior(true, -1)
    df0, _ = mode_errors(prior[0], true[0])
    assert min(df0) > 0.149
    res = fit_greybox(model_of(prior), sweeps(true, 3, duration=90.0))
    df, dz = mode_errors(res.model.A, true[0])
    assert max(df) < 0.01 and max(dz) < 0.10, (df, dz)
    assert min(true_fit(res.model, true).values()) >= 97.0


def test_uncertainties_are_consistent_with_the_errors(article, result):
    true, _, _ = article
    truth = dict(zip(result.model.parametrisation().names,
                     model_of(true).parametrisation().prior))
    z = [(p["fitted"] - truth[p["entry"]]) / p["std"] for p in result.parameters]
    assert np.all(np.isfinite(z))
    assert np.max(np.abs(z)) < 5.0, z
    mt = modal_table(true[0], STATES)
    for m, t in zip(result.modes, mt):
        assert 0 < m["freq_std_hz"] < 1e-3 * m["freq_hz"]
        assert abs(m["freq_hz"] - t["freq_hz"]) < 5 * m["freq_std_hz"]
        assert abs(m["zeta"] - t["zeta"]) < 5 * m["zeta_std"]


def test_result_tables_plot_and_save(result, tmp_path):
    pars = result.to_pandas()
    assert list(pars.columns) == ["prior", "fitted", "change_pct", "std"]
    assert len(pars) == 23      # 14 in the dynamic rows of A, 9 in B
    row = pars.loc["A[q,theta]"]
    assert row["change_pct"] == pytest.approx(100 * (row["fitted"] / row["prior"] - 1))
    modes = result.to_pandas("modes")
    assert set(modes["model"]) == {"prior", "fitted"} and len(modes) == 6
    assert "participation_eta1" in modes.columns
    assert set(result.to_pandas("fit").index) == {f"{y}/{u}" for y in OUTPUTS for u in INPUTS}
    sys = result.sys
    assert sys.nstates == 6 and sys.input_labels == INPUTS and sys.output_labels == OUTPUTS
    out = result.plot()
    assert len(out.axes) == 4 * 3       # rows magnitude/phase per output, a column per run
    line = out.artists["lines"][("sweep-elevator", "pitch", "fitted")]
    np.testing.assert_array_equal(line.get_ydata(), np.abs(result.frf_fitted[0].data[0, 0]))
    path = tmp_path / "fitted.toml"
    sysid.io.write(result.model, path)
    back = load_model(path)
    np.testing.assert_allclose(back.A, result.model.A, rtol=1e-15)
    np.testing.assert_array_equal(back.free["A"], result.prior.free["A"])
    s = result.summary()
    for key in ("A", "B", "C", "D", "fit_percent", "modes", "fit_percent_prior", "parameters"):
        assert key in s
    import matplotlib.pyplot as plt

    plt.close("all")


def test_tied_column_and_bounds(article):
    """A tied B column moves as one scale factor; a bound is respected."""
    true, prior, recs = article
    A, B, C, D = prior
    B = B.copy()
    B[:, 2] = 1.4 * true[1][:, 2]            # effectiveness 40% too high, right shape
    k = STATES.index("q")
    m = model_of((A, B, C, D), ties={"B": ["aileron_out"]},
                 bounds={"scale[B:aileron_out]": (0.2, 2.0),
                         "A[q,theta]": (0.98 * true[0][k, 0], 0.0)})
    res = fit_greybox(m, recs, stages=("logmag", "log"))
    p = {q["entry"]: q for q in res.parameters}
    assert p["scale[B:aileron_out]"]["fitted"] == pytest.approx(1 / 1.4, rel=0.02)
    np.testing.assert_allclose(res.model.B[:, 2], true[1][:, 2], rtol=0.02, atol=0)
    # the true pitch stiffness lies outside the bound: the fit stops on it
    assert p["A[q,theta]"]["fitted"] >= 0.98 * true[0][k, 0]
    assert p["A[q,theta]"]["fitted"] == pytest.approx(0.98 * true[0][k, 0], rel=1e-3)


def test_given_frfs_frequency_stages_only(article):
    """FRFs estimated elsewhere (here scipy's csd/welch) drive the frequency stages."""
    true, prior, recs = article
    frfs = []
    for i, rec in enumerate(recs):
        u = rec[INPUTS[i]]
        f, gxx = scipy.signal.welch(u, rec.fs, nperseg=4800)
        H, coh = [], []
        for y in OUTPUTS:
            _, gxy = scipy.signal.csd(u, rec[y], rec.fs, nperseg=4800)
            _, gyy = scipy.signal.welch(rec[y], rec.fs, nperseg=4800)
            H.append(gxy / gxx)
            coh.append(np.abs(gxy) ** 2 / (gxx * gyy))
        keep = (f >= 0.2) & (f <= 12.0)      # the excited band (no input PSD is given)
        frfs.append(sysid.FRF(f[keep], np.array(H)[:, None, keep], [INPUTS[i]], OUTPUTS,
                              coherence=np.array(coh)[:, None, keep]))
    res = fit_greybox(model_of(prior), recs, frfs=frfs, stages=("logmag", "log"))
    df, dz = mode_errors(res.model.A, true[0])
    assert max(df) < 0.01, df
    assert res.params["stages"] == ["logmag", "log"] and res.params["uncertainty_from"] == "log"
    assert min(true_fit(res.model, true).values()) > 90.0


# -- new input column ---------------------------------------------------------
def test_gust_vane_column_from_gust_run():
    true, _ = make_article(2)
    A, B, C, D = true
    b_gust = np.array([0, 2.5, 0, -30.0, 0, 400.0])
    fs, n = 200.0, 12000
    rng = np.random.default_rng(5)
    t = np.arange(n) / fs
    b, a = scipy.signal.butter(2, 4.0, fs=fs)
    g = scipy.signal.lfilter(b, a, rng.standard_normal(n)) * 3 * np.minimum(1.0, t)  # from rest
    _, y, _ = scipy.signal.lsim(scipy.signal.StateSpace(A, b_gust[:, None], C, np.zeros((2, 1))),
                                g, t)
    y = y + 0.02 * y.std(axis=0) * rng.standard_normal(y.shape)
    rec = sysid.Record(np.c_[g, y], fs, ["gust_vane"] + OUTPUTS, kind="gust", id="gust-1")
    res = fit_input_column(model_of(true), [rec], "gust_vane")
    rows = [1, 3, 5]
    np.testing.assert_allclose(res.column[rows], b_gust[rows], rtol=0.01)
    assert np.all(np.abs(res.column[rows] - b_gust[rows]) < 5 * res.std[rows])
    assert np.all(res.column[[0, 2, 4]] == 0) and np.all(np.isnan(res.std[[0, 2, 4]]))
    assert res.model.inputs[-1] == "gust_vane" and res.model.B.shape == (6, 4)
    assert min(res.fit_percent.values()) > 95
    assert res.to_pandas().loc["eta2_dot", "value"] == pytest.approx(400, rel=0.01)
    assert len(res.plot().axes) == 2 * 1
    with pytest.raises(ChannelError, match=r"gust-1: channel\(s\) gust_vane not in the run; "
                       r"the run has: wind, pitch, strain"):
        fit_input_column(model_of(true), [rec.replace(channels=["wind"] + OUTPUTS)
                                          .replace(id="gust-1")], "gust_vane")
    with pytest.raises(ParameterError, match="'elevator' is already in the model"):
        fit_input_column(model_of(true), [rec], "elevator")


# -- bad input ----------------------------------------------------------------
def test_run_missing_an_output_lists_its_channels(article):
    true, prior, recs = article
    bad = recs[0].select(["elevator", "pitch"]).replace(id="sweep-elevator")
    with pytest.raises(ChannelError, match=r"sweep-elevator: model output\(s\) strain not in "
                       r"the run; the run has: elevator, pitch"):
        fit_greybox(model_of(prior), [bad] + recs[1:])


def test_run_without_model_inputs(article):
    true, prior, recs = article
    bad = recs[0].select(["pitch", "strain"]).replace(id="hammer-3")
    with pytest.raises(ChannelError, match=r"hammer-3: has none of the model's inputs "
                       r"\(elevator, aileron_in, aileron_out\); the run has: pitch, strain"):
        fit_greybox(model_of(prior), [bad])
    flat = recs[0].replace(data=np.c_[np.zeros((recs[0].n_samples, 3)), recs[0].data[:, 3:]],
                           id="quiet")
    with pytest.raises(DataError, match=r"quiet: excites none of the model's inputs"):
        fit_greybox(model_of(prior), [flat])


def test_unstable_prior_and_all_fixed(article):
    true, prior, recs = article
    A = prior[0].copy()
    A[5, 5] = +0.5                            # negative damping on the second bending
    with pytest.raises(ParameterError, match=r"prior model is unstable: eigenvalue 0\.2\d*\+\d.* of A "
                       r"\(at [\d.]+ Hz\) has a non-negative real part"):
        fit_greybox(model_of((A,) + prior[1:]), recs)
    fixed = model_of(prior, free_spec={"A": "fixed", "B": "fixed"})
    with pytest.raises(ParameterError, match="all parameters are fixed"):
        fit_greybox(fixed, recs)
    with pytest.raises(ParameterError, match="invalid stage 'newton'"):
        fit_greybox(model_of(prior), recs, stages=["newton"])


# -- the demo campaign ----------------------------------------------------------
@pytest.fixture(scope="module")
def demo_fit(tmp_path_factory):
    """The demo's model-adjustment analysis: three surface sweeps at q_frac 0.6."""
    import json
    import tomllib

    from sysid import demo

    folder = demo.write_demo(tmp_path_factory.mktemp("demo"))
    truth = json.loads((folder / "truth.json").read_text())["greybox"]
    manifest = tomllib.loads((folder / "campaign.toml").read_text())
    analysis = next(a for a in manifest["analyses"] if a["type"] == "greybox")
    runs = {r["id"]: r for r in manifest["runs"]}
    recs = [sysid.read(folder / runs[i]["file"], fs=runs[i].get("fs"), kind=runs[i]["kind"],
                       channels=runs[i].get("channels"), id=i) for i in analysis["runs"]]
    model = load_model(folder / analysis["model"])
    true = tuple(np.asarray(truth["true"][k], float) for k in "ABCD")
    return true, model, fit_greybox(model, recs)


def test_demo_campaign_adjustment(demo_fit):
    true, prior, res = demo_fit
    mt = modal_table(true[0], prior.states)
    # the demo's starting model is as poor as the finite-element prior:
    # frequencies 10-15% off, damping an order of magnitude too low
    for p, t in zip(modal_table(prior.A, prior.states), mt):
        assert 0.10 <= abs(p["freq_hz"] / t["freq_hz"] - 1) <= 0.15
        assert p["zeta"] <= t["zeta"] / 8
    for m, t in zip(res.modes, mt):
        assert m["freq_hz"] == pytest.approx(t["freq_hz"], rel=0.01)
        assert m["zeta"] == pytest.approx(t["zeta"], rel=0.10)
    f = np.linspace(0.2, 12.0, 800)              # the demo sweeps cover 0.2-12 Hz
    Ht = continuous_frf(*true, f)
    Hf = continuous_frf(*res.model.matrices(), f)
    Hp = continuous_frf(*prior.matrices(), f)
    for o in range(2):
        for i in range(3):
            assert fit_percent(Hf[:, o, i], Ht[:, o, i]) >= 97.0, (o, i)
            assert fit_percent(Hp[:, o, i], Ht[:, o, i]) < 60.0
    # measured (seed 2026): modes within 0.05% / 1.5%, worst pair 98.6% to the truth
    # surfaces at rest in each sweep log pot noise only: not simulated
    assert all(r["simulated_inputs"] == [r["excited"]] for r in res.params["runs"])
    # the standard deviations are honest although the demo's residuals are
    # coloured (turbulence, pot noise through the model): before the review
    # the first bending mode was 7 std off in frequency and 10 in damping
    for m, t in zip(res.modes, mt):
        assert abs(m["freq_hz"] - t["freq_hz"]) < 3 * m["freq_std_hz"]      # measured <= 0.8
        assert abs(m["zeta"] - t["zeta"]) < 3 * m["zeta_std"]            # measured <= 1.0
    truth = dict(zip(prior.parametrisation().names,
                     prior.replace(A=true[0], B=true[1]).parametrisation().prior))
    z = np.array([(p["fitted"] - truth[p["entry"]]) / p["std"] for p in res.parameters])
    assert np.max(np.abs(z)) < 4.0 and np.sqrt(np.mean(z**2)) < 1.5, z   # 2.7 and 0.9


# -- honest uncertainties under coloured noise (review of issue 6) ---------------
def test_covariance_sandwich_matches_analytic_coloured_noise():
    """Linear LS with AR(1) noise: the time-stage covariance is the true one.

    The white-noise Gauss-Newton formula is off by sqrt((1+phi)/(1-phi)) for
    slow regressors; the sandwich with the residual spectra must not be.
    """
    import types

    import scipy.linalg

    rng = np.random.default_rng(7)
    n, phi = 3000, 0.9
    J = np.column_stack([scipy.signal.lfilter(*scipy.signal.butter(2, fc), rng.standard_normal(n))
                         for fc in (0.02, 0.05, 0.2)])
    Jt = np.vstack([J, J[::-1]])          # two outputs: the first AR(1), the second white
    Ninv = np.linalg.inv(Jt.T @ Jt)
    R = scipy.linalg.toeplitz(phi ** np.arange(n) / (1 - phi**2))
    cov_true = Ninv @ (J.T @ R @ J + J[::-1].T @ J[::-1] / (1 - phi**2)) @ Ninv
    e = np.r_[scipy.signal.lfilter([1], [1, -phi], rng.standard_normal(n + 500))[500:],
              rng.standard_normal(n) / np.sqrt(1 - phi**2)]
    r = e - Jt @ (Ninv @ (Jt.T @ e))
    sol = types.SimpleNamespace(jac=Jt, fun=r)
    ratio = np.sqrt(np.diag(gb._covariance(sol, np.ones(3), [(2, n)])) / np.diag(cov_true))
    np.testing.assert_allclose(ratio, 1.0, atol=0.15)           # measured 0.93-1.01
    white = np.sqrt(np.diag(gb._covariance(sol, np.ones(3))) / np.diag(cov_true))
    assert np.all(white < 0.7)                                  # 0.34-0.62: overconfident


def coloured_sweeps(true, seed, duration=60.0, level=0.1):
    """Sweeps whose outputs also carry an unmeasured turbulence response (coloured)."""
    rng = np.random.default_rng(seed)
    A, B, C, D = true
    b_gust = np.array([0, 2.5, 0, -30.0, 0, 400.0])
    fs = 200.0
    t, u = log_sweep(fs, duration)
    recs = []
    for i, name in enumerate(INPUTS):
        turb = scipy.signal.lfilter(*scipy.signal.butter(1, 3.0, fs=fs),
                                    rng.standard_normal(t.size))
        _, yc, _ = scipy.signal.lsim(scipy.signal.StateSpace(A, B[:, [i]], C, D[:, [i]]), u, t)
        _, yd, _ = scipy.signal.lsim(scipy.signal.StateSpace(A, b_gust[:, None], C,
                                                             np.zeros((2, 1))), turb, t)
        y = (yc + yd * level * yc.std(axis=0) / yd.std(axis=0)
             + 0.01 * yc.std(axis=0) * rng.standard_normal(yc.shape))
        data = np.zeros((t.size, 5))
        data[:, i] = u
        data[:, 3:] = y
        recs.append(sysid.Record(data, fs, INPUTS + OUTPUTS, kind="sweep", id=f"sweep-{name}"))
    return recs


def test_std_honest_under_turbulence_and_weak_directions():
    """Output disturbance 10% of the response, coloured like turbulence.

    Before the review: white-noise covariance, parameters' z-scores ~10 rms
    (modes up to 28); and on this article (seed 1, 60 s) a weakly identified
    velocity coupling made every std NaN (J^T J eigenvalue 5e-14 of the
    largest, cut as singular).
    """
    true, prior = make_article(1)
    res = fit_greybox(model_of(prior), coloured_sweeps(true, 507))
    std = np.array([p["std"] for p in res.parameters])
    assert np.all(np.isfinite(std)) and np.all(std > 0)
    truth = model_of(true).parametrisation().prior
    z = (np.array([p["fitted"] for p in res.parameters]) - truth) / std
    assert np.sqrt(np.mean(z**2)) < 2.0, z                       # measured 1.0
    assert np.max(np.abs(z)) < 4.0, z                            # measured 2.5
    for m, t in zip(res.modes, modal_table(true[0], STATES)):
        assert abs(m["freq_hz"] - t["freq_hz"]) < 3.5 * m["freq_std_hz"]
        assert abs(m["zeta"] - t["zeta"]) < 3.5 * m["zeta_std"]
    df, dz = mode_errors(res.model.A, true[0])
    assert max(df) < 0.01 and max(dz) < 0.10


def test_gust_column_std_honest_with_turbulence():
    """The unmeasured turbulence enters through the gust column: coloured residuals."""
    true, _ = make_article(2)
    A, B, C, D = true
    b_gust = np.array([0, 2.5, 0, -30.0, 0, 400.0])
    fs, n = 200.0, 12000
    t = np.arange(n) / fs
    gsys = scipy.signal.StateSpace(A, b_gust[:, None], C, np.zeros((2, 1)))
    z = []
    for d in range(12):
        rng = np.random.default_rng(100 + d)
        g = scipy.signal.lfilter(*scipy.signal.butter(2, 4.0, fs=fs), rng.standard_normal(n))
        g *= 3 * np.minimum(1.0, t)
        turb = 0.5 * scipy.signal.lfilter(*scipy.signal.butter(1, 3.0, fs=fs),
                                          rng.standard_normal(n))
        _, y, _ = scipy.signal.lsim(gsys, g + turb, t)
        y = y + 0.01 * y.std(axis=0) * rng.standard_normal(y.shape)
        rec = sysid.Record(np.c_[g, y], fs, ["gust_vane"] + OUTPUTS, kind="gust", id="gust")
        res = fit_input_column(model_of(true), [rec], "gust_vane")
        z.append((res.column[[1, 3, 5]] - b_gust[[1, 3, 5]]) / res.std[[1, 3, 5]])
    rms = np.sqrt(np.mean(np.square(z), axis=0))
    assert np.all((rms > 0.5) & (rms < 1.6)), rms               # measured 0.8-0.9


def test_run_with_surfaces_at_rest_is_refused(article):
    """A gust run: surfaces log pot noise only, the outputs move with the turbulence."""
    true, prior, recs = article
    rng = np.random.default_rng(3)
    n = recs[0].n_samples
    data = recs[0].data.copy()
    data[:, :3] = 0.04 * rng.standard_normal((n, 3))             # sensor noise of resting pots
    data[:, 3:] = scipy.signal.lfilter(*scipy.signal.butter(2, 3.0, fs=200.0),
                                       rng.standard_normal((n, 2)), axis=0)
    rest = recs[0].replace(data=data, id="gust-q04")
    with pytest.raises(DataError, match=r"gust-q04: excites none of the model's inputs: \w+, "
                       r"the one that moves most \(std 0.04\d*\), rises 20 dB above its noise "
                       r"floor with coherent outputs at only \d FRF lines"):
        fit_greybox(model_of(prior), [recs[0], rest])
    # a sweep measured by the same noisy pots (20 dB below it) is still an excitation
    noisy = recs[0].replace(data=np.c_[recs[0].data[:, :3] + 0.1 * recs[0].data[:, :1].std()
                                       * rng.standard_normal((n, 3)), recs[0].data[:, 3:]])
    run = gb.prepare_runs(model_of(prior), [noisy], None)[0]
    nps = gb.default_nperseg(noisy)
    run.frf, excited = gb.measured_frf(noisy, run, OUTPUTS, nps, "H1")
    gb._check_excites(noisy, run, nps, None, None, 0.6)


def test_entries_of_inputs_no_run_moves_stay_at_the_prior(article):
    """One elevator sweep: the aileron columns of B are not seen by the data.

    Before the review the trust-region steps sent them to -3e7 (their
    Jacobian columns are rounding noise, so any value costs nothing) and the
    fitted model file carried that garbage.
    """
    true, prior, recs = article
    res = fit_greybox(model_of(prior), recs[:1], stages=("logmag", "log"))
    np.testing.assert_array_equal(res.model.B[:, 1:], prior[1][:, 1:])
    p = {q["entry"]: q for q in res.parameters}
    for name in ("B[q,aileron_in]", "B[eta2_dot,aileron_out]"):
        assert p[name]["fitted"] == p[name]["prior"] and np.isnan(p[name]["std"])
    assert set(res.params["not_identified"]) == {
        f"B[{s},{u}]" for s in ("q", "eta1_dot", "eta2_dot") for u in ("aileron_in", "aileron_out")}
    assert p["B[q,elevator]"]["fitted"] != p["B[q,elevator]"]["prior"]
    only_ailerons = model_of(prior, free_spec={"A": "fixed",
                                               "B": [[0, 0, 0], [0, 1, 1]] + [[0] * 3] * 4})
    with pytest.raises(ParameterError, match=r"no run moves an input with free entries: free "
                       r"parameters B\[q,aileron_in\], B\[q,aileron_out\]; the runs move elevator"):
        fit_greybox(only_ailerons, recs[:1])
