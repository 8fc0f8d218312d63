"""Envelope expansion (issue 12): the demo's flutter mechanism, the ``flutter``
campaign analysis against the simulated truth, and its bad input.

The 20-seed acceptance figures are in ``tests/benchmarks/bench_flutter.py``;
here the default seed, once with the whole clearance series and once with
the runs up to q_frac 0.6 only.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from sysid.envelope import flutter, follow_pair
from sysid.campaign.runner import run
from sysid.demo.article import AeroelasticArticle
from sysid.demo.scenario import ONSET_RANGE, demo_article
from sysid.errors import DataError, ParameterError

from .conftest import make_campaign

QS = (0, 2, 4, 6, 8, 10)
MODEL = "models/aeroelastic_initial.toml"


def _analyses(keep_q, **envelope):
    return [
        {"id": "pitch-modes", "type": "tfest", "runs": [f"elev-sweep-q{k:02d}" for k in keep_q],
         "input": "elevator", "output": "pitch", "poles": 4, "zeros": 2, "band": [0.2, 4.0]},
        {"id": "bending-modes", "type": "tfest", "runs": [f"ail-sweep-q{k:02d}" for k in keep_q],
         "input": "aileron_out", "output": "strain", "poles": 4, "zeros": 2,
         "band": [0.2, 4.0]},
        {"id": "envelope", "type": "flutter", "of": ["pitch-modes", "bending-modes"],
         "against": "q_frac", "pair": {"pitch": 0.3, "bending1": 1.42},
         "runs": [f"{s}-sweep-q{k:02d}" for k in keep_q for s in ("elev", "ail")],
         "model": MODEL, "band": [0.2, 12.0], **envelope},
    ]


def _clearance(demo_folder: Path, root: Path, keep_q, **envelope) -> Path:
    runs = [f"{s}-sweep-q{k:02d}" for k in keep_q for s in ("elev", "ail")]
    folder = make_campaign(demo_folder, root, analyses=_analyses(keep_q, **envelope), runs=runs)
    (folder / "models").mkdir()
    shutil.copy2(demo_folder / MODEL, folder / MODEL)
    return folder


def _envelope(result) -> dict:
    return next(a for a in result.summary()["analyses"] if a["type"] == "flutter")


# -- the article ---------------------------------------------------------------

def test_article_flutters_above_the_tunnel_for_every_seed():
    onsets = []
    for seed in range(6):
        art = demo_article(seed)
        q, mode = art.flutter_onset()
        assert ONSET_RANGE[0] - 1e-3 <= q <= ONSET_RANGE[1] + 1e-3 and mode == "bending1"
        m = {x.name: x for x in art.modes(q)}
        assert abs(m["bending1"].zeta) < 1e-6                  # damping is zero at the onset
        below = {x.name: x for x in art.modes(0.98 * q)}
        above = {x.name: x for x in art.modes(1.02 * q)}
        assert below["bending1"].zeta > 0 > above["bending1"].zeta
        # every run stays stable; the bending damping falls over the upper runs
        z = [{x.name: x for x in art.modes(k / 10)}["bending1"].zeta for k in QS]
        assert min(z) > 0 and z[-1] < z[-2]
        onsets.append(q)
    assert len(set(np.round(onsets, 4))) == 6          # the seed moves the onset


def test_article_state_matrix_is_quadratic_in_q():
    """A(q) and B(q) are exactly the form the model-based predictor fits."""
    art = demo_article(2026)
    q = np.linspace(0, 1.5, 7)
    A = np.stack([art.state_matrix(x) for x in q]).reshape(len(q), -1)
    B = np.stack([np.asarray(art.plant(x).B) for x in q]).reshape(len(q), -1)
    for M, deg in ((A, 2), (B, 1)):
        coef = np.polynomial.polynomial.polyfit(q, M, deg)
        np.testing.assert_allclose(np.polynomial.polynomial.polyval(q, coef).T, M,
                                   rtol=1e-9, atol=1e-9 * np.abs(M).max())


def test_truth_json_carries_the_onset_and_the_modes_against_q(truth):
    fl = truth["flutter"]
    art = demo_article(truth["seed"])
    assert fl["onset_q_frac"] == pytest.approx(art.flutter_onset()[0], abs=1e-9)
    assert fl["mode"] == "bending1" and fl["pair"] == ["pitch", "bending1"]
    qs = [e["q_frac"] for e in fl["modes_vs_q"]]
    assert qs[0] == 0 and qs[-1] >= fl["onset_q_frac"]
    z = [{m["name"]: m for m in e["modes"]}["bending1"]["zeta"] for e in fl["modes_vs_q"]]
    assert z[0] > 0 and z[-1] < 0



def test_demo_model_file_frees_the_coupling(demo_folder):
    from sysid.envelope import coupling_entries
    from sysid.io.model import read_ss_model as load_model

    model = load_model(demo_folder / MODEL)
    assert coupling_entries(model) == ["A[q,eta1]", "A[eta1_dot,theta]"]


def test_article_refuses_a_condition_beyond_its_model():
    with pytest.raises(ParameterError, match=r"q_frac must be in \[0, 3\]"):
        AeroelasticArticle().state_matrix(3.2)
    with pytest.raises(ParameterError, match="no coupling gives a flutter onset at q_frac 0.1"):
        AeroelasticArticle.with_onset(0.1)


# -- the campaign analysis ---------------------------------------------------------

@pytest.fixture(scope="module")
def full_series(demo_folder, tmp_path_factory):
    folder = _clearance(demo_folder, tmp_path_factory.mktemp("clear"), QS)
    return folder, run(folder, jobs=2, report=True)


def test_flutter_analysis_predicts_the_onset(full_series, truth):
    folder, res = full_series
    assert not res.failed, res.failed
    env = _envelope(res)["result"]
    true_q = truth["flutter"]["onset_q_frac"]
    model = env["onset"]["model"]
    assert model["found"]
    assert model["q"] == pytest.approx(true_q, rel=0.05)
    assert model["q_low"] <= true_q <= (model["q_high"] or math.inf)
    assert model["q_low"] > 1.0                       # above the tunnel's maximum
    # the pair followed across the runs against the truth (tfest on each sweep)
    conds = {c["q_frac"]: {m["name"]: m for m in c["modes"]}
             for c in truth["plant"]["conditions"]}
    for name in ("pitch", "bending1"):
        pts = env["tracks"][name]
        assert [p["q"] for p in pts] == [k / 10 for k in QS]
        for p in pts:
            t = conds[p["q"]][name]
            assert p["freq_hz"] == pytest.approx(t["freq_hz"], rel=0.01), (name, p)
            assert p["zeta"] == pytest.approx(t["zeta"], rel=0.1, abs=0.002), (name, p)
    # damping extrapolation and the margin are reported beside it
    assert set(env["onset"]) == {"damping", "margin", "model"}
    for k in ("damping", "margin", "model"):
        assert {"q", "q_low", "q_high", "method"} <= set(env["onset"][k])
    assert env["next_q"] == pytest.approx(1.2)
    assert env["statement"].startswith(("model-based", "damping", "flutter margin", "the next"))
    assert isinstance(env["stop"], bool)
    # the report's Envelope section shows the three predictions and the statement
    html = (folder.parent.parent / "reports" / "small" / "report.html").read_text()
    assert "Envelope" in html and "model-based (A(q) fitted jointly)" in html
    assert "flutter margin (Z-W)" in html and "damping extrapolation" in html
    assert env["statement"].split(":")[0] in html
    assert (folder / "results" / "envelope" / "all" / "figure.png").stat().st_size > 10_000


def test_runs_up_to_06_say_stop_for_a_step_beyond_the_onset(demo_folder, tmp_path, truth):
    true_q = truth["flutter"]["onset_q_frac"]
    folder = _clearance(demo_folder, tmp_path, (0, 2, 4, 6), next=round(1.02 * true_q, 3))
    res = run(folder, jobs=2, report=False)
    env = _envelope(res)["result"]
    assert env["stop"] is True
    assert env["statement"].startswith(f"the next step to q_frac = {round(1.02 * true_q, 3):g} "
                                       "is inside the 90% interval")
    assert env["statement"].endswith(": stop")


def test_cli_json_of_the_flutter_entry(full_series):
    folder, res = full_series
    out = subprocess.run([sys.executable, "-m", "sysid", "run", str(folder), "--json",
                          "--no-report"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    e = next(a for a in doc["analyses"] if a["type"] == "flutter")
    assert e["cached"] is True and e["run"] is None
    assert set(e["result"]["onset"]["model"]) >= {"q", "q_low", "q_high", "method"}
    assert "margin_points" in e["result"] and "statement" in e["result"]


# -- bad input -----------------------------------------------------------------

def _up(run, freqs, zetas, std=1e-3):
    return {"run": run, "analysis": "m",
            "result": {"modes": [{"freq_hz": f, "zeta": z, "freq_std_hz": 1e-3, "zeta_std": std}
                                 for f, z in zip(freqs, zetas)]}}


PAIR = {"pitch": 0.3, "bending1": 1.4}


def test_fewer_than_three_dynamic_pressures_says_how_many():
    ups = [_up("a", [0.3, 1.4], [0.03, 0.005]), _up("b", [0.5, 1.39], [0.1, 0.01])]
    tags = {"a": {"q": 0.0}, "b": {"q": 0.2}}
    with pytest.raises(DataError, match=r"span 2 values of q \(0, 0.2\); an onset prediction "
                                        r"needs at least 3"):
        flutter(ups, tags, against="q", pair=PAIR)


def test_a_mode_that_jumps_names_its_runs():
    ups = [_up("a", [0.3, 1.4], [0.03, 0.005]), _up("b", [0.5, 1.39], [0.1, 0.01]),
           _up("c", [0.7, 1.38], [0.15, 0.015]), _up("d", [0.9, 2.6], [0.2, 0.02])]
    tags = {r: {"q": q} for r, q in zip("abcd", (0.0, 0.2, 0.4, 0.6))}
    with pytest.raises(DataError, match=r"mode 'bending1' cannot be followed to q = 0.6: "
                                        r"expected near 1.37 Hz \(from runs b, c\), the runs "
                                        r"there give 0.9 Hz \(d\), 2.6 Hz \(d\)"):
        follow_pair(ups, tags, "q", PAIR)


def test_damping_that_rises_predicts_no_onset():
    qs = (0.0, 0.2, 0.4, 0.6, 0.8)
    # the modes draw apart and both damp more: nothing to extrapolate to zero
    ups = [_up(f"r{k}", [0.3 - k * 0.02, 1.4 + 0.01 * k], [0.03 + 0.03 * k, 0.005 + 0.004 * k])
           for k in range(5)]
    tags = {f"r{k}": {"q": q} for k, q in enumerate(qs)}
    res = flutter(ups, tags, against="q", pair=PAIR)
    onset = res.summary()["onset"]
    d = onset["damping"]
    assert d["found"] is False and d["q"] is None and "rises with q" in d["note"]
    assert onset["margin"]["found"] is False and "rises with q" in onset["margin"]["note"]
    assert res.stop is False
    assert res.statement == ("no predictor finds an onset from runs up to q = 0.8: the next "
                             "step to 1 is not cleared by a prediction; proceed only with "
                             "other evidence")


def test_model_without_coupling_names_its_entries(demo_folder, tmp_path):
    from sysid.io.model import read_ss_model as load_model

    text = (demo_folder / MODEL).read_text()
    doc = tomllib.loads(text)
    free = np.array(doc["free"]["A"])
    free[1, 2] = free[3, 0] = 0
    doc["free"]["A"] = free.tolist()
    path = tmp_path / "uncoupled.toml"
    path.write_text(tomli_w.dumps(doc))
    from sysid.envelope.predict import _check_structure

    with pytest.raises(ParameterError, match=r"uncoupled.toml: no free entry of A couples two "
                                             r"modes \(free: A\[q,theta\], A\[q,q\], "
                                             r"A\[eta1_dot,eta1\]"):
        _check_structure(load_model(path))


def test_manifest_refuses_a_bad_pair(demo_folder, tmp_path):
    folder = _clearance(demo_folder, tmp_path, (0, 2, 4), pair={"pitch": 0.3})
    out = subprocess.run([sys.executable, "-m", "sysid", "run", str(folder), "--no-report"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.startswith("error: ") and "key 'pair' must name two modes" in out.stderr
    assert "Traceback" not in out.stderr and not (folder / "results").exists()


# -- the unit of the dynamic-pressure tag ------------------------------------------

def _library_inputs(folder: Path) -> dict:
    """What the campaign handed the ``envelope`` analysis: the per-run modes it read,
    the tags, the sweeps and the model file."""
    from sysid.campaign.cache import read_summary
    from sysid.campaign.manifest import load
    from sysid.io import read, read_model
    from sysid.store import run_path

    camp = load(folder)
    spec = next(a for a in camp.analyses if a.id == "envelope")
    ups = [{"run": r, "analysis": of,
            "result": read_summary(folder / "results" / of / r)["result"]}
           for of in spec.of for r in next(a for a in camp.analyses if a.id == of).runs]
    records = []
    for r in spec.runs:
        rec = read(run_path(camp.store_dir, r))
        rec.id = rec.id or r
        records.append(rec)
    return {"upstream": ups, "tags": {r.id: dict(r.tags) for r in camp.runs},
            "records": records, "model": read_model(folder / MODEL), "params": spec.params}


def test_onsets_are_the_same_with_q_in_kpa_and_in_pa(full_series):
    """q_frac read as kPa, then the same runs tagged in Pa: every onset and interval
    agrees to 0.1% (the search steps relative to the runs' q, the draws are unit-free)."""
    folder, res = full_series
    inp = _library_inputs(folder)
    out = {}
    for unit, scale in (("kPa", 1.0), ("Pa", 1000.0)):
        tags = {r: {**t, "q_frac": t["q_frac"] * scale} for r, t in inp["tags"].items()}
        out[unit] = flutter(inp["upstream"], tags, against="q_frac", pair=inp["params"]["pair"],
                            records=inp["records"], model=inp["model"],
                            params=inp["params"]).summary()
    # the library call is the campaign's: the same onsets as the campaign wrote
    camp = _envelope(res)["result"]["onset"]
    assert out["kPa"]["onset"]["model"]["q"] == pytest.approx(camp["model"]["q"], rel=1e-9)
    for k in ("damping", "margin", "model"):
        a, b = out["kPa"]["onset"][k], out["Pa"]["onset"][k]
        assert a["found"] and b["found"], k
        for f in ("q", "q_low", "q_high"):
            if a[f] is None:
                assert b[f] is None, (k, f)
                continue
            assert b[f] / 1000.0 == pytest.approx(a[f], rel=1e-3), (k, f, a[f], b[f])
    assert out["Pa"]["next_q"] == pytest.approx(1000.0 * out["kPa"]["next_q"], rel=1e-12)
    assert out["Pa"]["stop"] == out["kPa"]["stop"]
