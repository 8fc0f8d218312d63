"""The campaign's ``flutter`` analysis: is the next dynamic pressure safe?

From a clearance series (runs at increasing dynamic pressure, each with its
modal estimates from other analyses, and sweeps for a grey-box model), three
predictions of the flutter onset with their 90% intervals, side by side:

* **damping extrapolation** per mode of the pair
  (:func:`sysid.envelope.extrapolation.damping_extrapolation`);
* **flutter margin** of the pair (Zimmerman-Weissenburger,
  :func:`sysid.envelope.extrapolation.flutter_margin`);
* **model-based**: the model file's structure fitted jointly as
  ``A(q) = A0 + q A1 + q^2 A2`` (:func:`sysid.envelope.parametric.fit_parametric`),
  its eigenvalues followed to the first zero crossing, the interval by Monte
  Carlo over the coefficients' covariance.

The pair is followed across the runs by :func:`sysid.envelope.tracking.follow_pair`.
The statement compares the next step with the lowest lower bound of the
predictions that found an onset (the most cautious): a step at or beyond it
is inside a 90% interval: stop. Onsets are written to three significant
digits (:func:`format_g3`, also the report's).

Every onset is in the unit of the ``against`` tag and does not depend on it: the
model's onset is searched on a grid of :data:`SEARCH_POINTS` between the highest run
and ``q_max`` (3x the highest ``q`` by default) and refined by bisection. The summary's
``checks`` compare the model-based onset with the flutter margin's and the damping
extrapolation's (std: half the 90% interval over 1.645; agreement within 1.96
combined stds), ``warnings`` name an open interval or a disagreement, and ``notes``
say where a fit's reduced chi-square above 1 widened its interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..core import format_uncertain, Result, summary_html
from ..errors import DataError, ParameterError
from .extrapolation import damping_extrapolation, flutter_margin
from .parametric import coupling_entries, fit_parametric, onset_draws
from .tracking import follow_pair, q_of_run

__all__ = ["FlutterResult", "flutter", "format_g3", "draw_interval"]


class _Quantiles(dict):
    """Two-sided normal quantile of a confidence level (1.645 at 90%)."""

    def __missing__(self, c: float) -> float:
        from scipy import stats

        return float(stats.norm.ppf(0.5 + c / 2))


_Z = _Quantiles()

#: points of the coarse onset search between the highest run and ``q_max`` (the
#: crossings are then refined by bisection)
SEARCH_POINTS = 101


def draw_interval(draws: np.ndarray, confidence: float) -> tuple[float, float]:
    """The two-sided interval of Monte Carlo onsets: their ``(1 - c)/2`` and ``(1 + c)/2``
    quantiles, draws without an onset counting as beyond every bound (inf)."""
    draws = np.asarray(draws, float)
    if not draws.size:
        return math.nan, math.nan
    alpha = (1 - confidence) / 2
    finite = np.isfinite(draws)
    top = float(draws[finite].max()) if finite.any() else 0.0
    # a stand-in beyond every onset (inf would give inf - inf in the interpolation)
    big = 1e300
    qs = np.quantile(np.where(finite, draws, big), [alpha, 1 - alpha])
    lo, hi = (float(v) if v <= top else math.inf for v in qs)
    return lo, hi

@dataclass(eq=False)
class FlutterResult(Result):
    """The three onset predictions, the margin points and the go/stop statement."""

    against: str
    pair: dict
    tracks: dict                       # mode -> points
    damping: dict                      # mode -> OnsetPrediction
    margin: Any                        # OnsetPrediction or None
    model: dict | None                 # {q, q_low, q_high, ..., locus}
    next_q: float
    statement: str
    stop: bool
    notes: list = field(default_factory=list)
    confidence: float = 0.9
    q_max: float = math.nan

    def onset(self) -> dict:
        out = {}
        found = [p for p in self.damping.values() if p.found]
        if self.damping:
            # none found: the mode whose damping is lowest at the top of the series
            best = (min(found, key=lambda p: p.q) if found else
                    min(self.damping.values(), key=lambda p: p.points[-1]["y"]
                        if p.points else math.inf))
            out["damping"] = _onset_dict(best)
        if self.margin is not None:
            out["margin"] = _onset_dict(self.margin)
        if self.model is not None:
            out["model"] = {k: self.model[k] for k in ("q", "q_low", "q_high", "method", "found",
                                                       "note")}
        return out

    def summary(self) -> dict:
        return {
            "against": self.against, "pair": self.pair, "onset": self.onset(),
            "margin_points": list(self.margin.points) if self.margin is not None else [],
            "damping": {k: v.summary() for k, v in self.damping.items()},
            "margin": self.margin.summary() if self.margin is not None else None,
            "model": self.model, "tracks": self.tracks,
            "next_q": self.next_q, "stop": self.stop, "statement": self.statement,
            "notes": list(self.notes) + self._scaling_notes(),
            "checks": self.checks(), "warnings": self.warnings(),
        }

    def _scaling_notes(self) -> list[str]:
        """Where a fit's reduced chi-square exceeds 1, its interval was widened by it."""
        out = []
        for name, p in [*((f"damping extrapolation ({k})", v) for k, v in self.damping.items()),
                        ("flutter margin", self.margin)]:
            if p is not None and p.scaled and math.isfinite(p.chi2_red) and p.chi2_red > 1:
                out.append(f"{name}: reduced chi-square {p.chi2_red:.3g} > 1 (scatter beyond "
                           f"the runs' stds), so its covariance and interval are scaled by it "
                           f"(Student t, {p.dof} dof)")
        if self.model is not None and self.model.get("chi2_red") is not None:
            out.append(f"model-based: reduced chi-square of the joint fit "
                       f"{self.model['chi2_red']:.3g}; the coefficient covariance is the sandwich "
                       "of the residuals themselves, so it carries that scatter")
        return out

    def checks(self) -> list[dict]:
        """The model-based onset against each classical one: std = half the 90% interval
        over 1.645; they agree when they differ by at most 1.96 combined stds."""
        onset = self.onset()
        m = onset.get("model")
        out = []
        if m is None or not m["found"] or m["q_high"] is None or m["q_low"] is None:
            return out
        z = _Z[self.confidence]
        sm = (m["q_high"] - m["q_low"]) / (2 * z)
        for k, label in (("margin", "flutter margin"), ("damping", "damping extrapolation")):
            v = onset.get(k)
            if v is None or not v["found"] or v["q_high"] is None or v["q_low"] is None:
                continue
            sv = (v["q_high"] - v["q_low"]) / (2 * z)
            agrees = bool(abs(m["q"] - v["q"]) <= 1.96 * math.hypot(sm, sv))
            out.append({"check": f"model-based vs {label}", "quantity": "onset_q",
                        "value": m["q"], "std": sm, "other": v["q"], "other_std": sv,
                        "agrees": agrees})
        return out

    def warnings(self) -> list[str]:
        """Open intervals of the reported onsets and disagreeing cross-checks."""
        out = []
        for k, v in self.onset().items():
            if v["found"] and v["q_high"] is None:
                out.append(f"the {v['method']} onset's {100 * self.confidence:g}% interval has "
                           f"no upper bound below {self.against} = {self.q_max:g}")
        for c in self.checks():
            if not c["agrees"]:
                a, b = c["check"].split(" vs ")
                out.append(f"the {a} and {b} onsets disagree: "
                           f"{format_uncertain(c['value'], c['std'])} against "
                           f"{format_uncertain(c['other'], c['other_std'])} ({self.against})")
        return out

    def to_pandas(self):
        import pandas as pd

        rows = [{"predictor": k, **v} for k, v in self.onset().items()]
        return pd.DataFrame(rows)

    def plot(self, ax: Any = None, **kwargs: Any):
        from ..plot.flutter import plot_flutter

        return plot_flutter(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        g3 = format_g3
        rows = {k: f"{g3(v['q'])} ({g3(v['q_low'])}–{g3(v['q_high'])})"
                for k, v in self.onset().items()}
        return summary_html("Flutter onset (90% intervals)", {**rows,
                                                               "statement": self.statement})


def _num(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def _onset_dict(p) -> dict:
    return {"q": _num(p.q), "q_low": _num(p.q_low),
            "q_high": _num(p.q_high) if math.isfinite(p.q_high) else None,
            "method": p.method + (f" ({p.mode})" if p.mode else ""), "found": bool(p.found),
            "note": p.note}


def _model_prediction(records, q_of, model, p, q_max, confidence) -> dict:
    _check_structure(model)
    fit = fit_parametric(model, records, q_of, order=p["order"], fmin=p["fmin"],
                         fmax=p["fmax"])
    qs = fit.q_measured
    unstable = [q for q, g in zip(qs, fit.growth(qs)) if g >= 0]
    # the onset is searched above the runs (below, they were flown stable), on a grid of
    # steps relative to the span searched and refined by bisection: no step in the tag's unit
    grid = np.linspace(qs[-1], q_max, SEARCH_POINTS)
    best, draws = onset_draws(fit, grid, p["draws"], seed=0)
    alpha = (1 - confidence) / 2
    finite = np.isfinite(draws)
    lo, hi = draw_interval(draws, confidence)
    locus_q = np.linspace(qs[0], min(max(best if math.isfinite(best) else q_max,
                                         qs[-1]) * 1.1, q_max), 41)
    tracks = fit.eigen_tracks(locus_q)
    found = math.isfinite(best) and not unstable
    crossing = ""
    flutter_hz = math.nan
    if found:
        lam = np.linalg.eigvals(fit.state_matrices([best])[0])
        flutter_hz = float(abs(lam[np.argmax(lam.real)].imag) / (2 * np.pi))
        crossing = f"{flutter_hz:.3g} Hz"
    note = (f"A(q) of degree {p['order']} in q, {fit.fit['n_parameters']} coefficients fitted "
            f"jointly to {len(fit.q_runs)} runs at {len(qs)} dynamic pressures; interval from "
            f"{p['draws']} Monte Carlo draws over the coefficient covariance")
    if unstable:
        best = lo = hi = math.nan
        note = (f"the fitted A(q) is unstable at {', '.join(f'{q:g}' for q in unstable)}, where "
                f"the runs were stable: the joint fit did not follow the runs there, no "
                f"model-based prediction; " + note)
    elif found:
        note += f"; the flutter frequency at the onset is {crossing}"
    else:
        note = "no eigenvalue of A(q) crosses zero up to q = " + f"{q_max:g}; " + note
    if not math.isfinite(hi):
        note += (f"; over {100 * alpha:.0f}% of the draws do not cross below q = {q_max:g}: "
                 "no upper bound")
    return {
        "q": _num(best), "q_low": _num(lo), "q_high": _num(hi), "method": "model-based",
        "found": found, "note": note, "confidence": confidence,
        "flutter_hz": _num(flutter_hz),
        "chi2_red": _num(2 * fit.fit["cost"] / max(fit.fit["n_observations"]
                                                   - fit.fit["n_parameters"], 1)),
        "draws_without_onset": int(np.sum(~finite)), "n_draws": int(draws.size),
        "coupling_entries": coupling_entries(model),
        "fit": fit.fit, "entries": fit.summary()["entries"], "per_q": fit.per_q,
        "locus": [{"q": float(q), "eigenvalues": [{"re": float(l.real), "im": float(l.imag)}
                                                 for l in row if np.isfinite(l)]}
                  for q, row in zip(locus_q, tracks)],
    }


def _check_structure(model) -> None:
    if not coupling_entries(model):
        free = [f"A[{model.states[i]},{model.states[j]}]"
                for i, j in zip(*np.nonzero(model.free["A"]))]
        raise ParameterError(
            f"{model.source or 'model'}: no free entry of A couples two modes (free: "
            f"{', '.join(free) or 'none'}); A(q) built on it keeps the modes apart and cannot "
            "flutter: free an aerodynamic coupling entry between the pair's states")


def format_g3(v: float | None) -> str:
    """Three significant digits, trailing zeros kept (1.30, 0.950, 585); ∞ for an
    unbounded interval end, — for a missing value (None or nan).

    Examples
    --------
    >>> [format_g3(v) for v in (1.3, 0.95, 585.2, math.inf, None)]
    ['1.30', '0.950', '585', '∞', '—']
    """
    if v is None or math.isnan(v):
        return "—"
    if math.isinf(v):
        return "∞" if v > 0 else "-∞"
    return format(v, "#.3g").rstrip(".")


def _statement(next_q: float, preds: list[tuple[str, float, float, float]], against: str,
               last_q: float, confidence: float = 0.9) -> tuple[str, bool]:
    if not preds:
        return (f"no predictor finds an onset from runs up to {against} = {last_q:g}: the "
                f"next step to {next_q:g} is not cleared by a prediction; proceed only with "
                "other evidence", False)
    name, q, lo, hi = min(preds, key=lambda x: x[2])
    span = (f"{format_g3(q)} ({format_g3(lo)}–{format_g3(hi)})" if math.isfinite(q) else
            f"none for the best estimate, but {100 * (1 - confidence) / 2:.0f}% of the models "
            f"its uncertainty allows flutter below {format_g3(lo)}")
    if next_q >= lo:
        return (f"the next step to {against} = {next_q:g} is inside the "
                f"{100 * confidence:.0f}% interval of the "
                f"{name} prediction, onset {span}: stop", True)
    return (f"{name} prediction: onset {span}; the next step to {next_q:g} keeps a margin of "
            f"{100 * (lo / next_q - 1):.0f}% to its lower bound", False)


def flutter(upstream: Sequence[Mapping], tags: Mapping, *, against: str, pair: Mapping,
            records: Sequence = (), model=None, params: Mapping | None = None) -> FlutterResult:
    """The ``flutter`` campaign analysis (see the module docstring)."""
    p = dict(params or {})
    confidence = float(p.get("confidence", 0.9))
    if len(pair) != 2:
        raise ParameterError(f"pair must name two modes with their frequencies, got "
                             f"{dict(pair)!r}")
    tracks = follow_pair(upstream, tags, against, pair)
    q_of = [q_of_run(tags, r.id, against) for r in records]
    qs_all = sorted({x["q"] for pts in tracks.values() for x in pts} | set(q_of))
    if len(qs_all) < 3:
        raise DataError(f"the runs span {len(qs_all)} values of {against} "
                        f"({', '.join(f'{q:g}' for q in qs_all) or 'none'}); an onset "
                        "prediction needs at least 3 (4 for a quadratic damping or margin)")
    last_q = max(qs_all)
    steps = np.diff(qs_all)
    next_q = float(p["next"]) if p.get("next") is not None else float(last_q + steps[-1])
    q_max = float(p.get("q_max") or 3 * last_q)
    notes = []
    damping = {}
    for name, pts in tracks.items():
        if len({x["q"] for x in pts}) < 3:
            notes.append(f"mode {name!r}: estimates at only {len(pts)} values of {against}; "
                         "no damping extrapolation")
            continue
        std = [x["zeta_std"] if x["zeta_std"] else math.nan for x in pts]
        if not all(s > 0 for s in std):
            miss = [x["run"] for x, s in zip(pts, std) if not s > 0]
            raise DataError(f"mode {name!r}: runs {', '.join(miss)} give no damping std")
        damping[name] = damping_extrapolation(
            [x["q"] for x in pts], [x["zeta"] for x in pts], std,
            [x["freq_hz"] for x in pts], mode=name, confidence=confidence, q_max=q_max)
    names = list(pair)
    a = {x["q"]: x for x in tracks[names[0]]}
    b = {x["q"]: x for x in tracks[names[1]]}
    common = sorted(set(a) & set(b))
    # F(q) is quadratic in q only for the quasi-steady binary of the theory: like
    # the flight-test practice, the margin is extrapolated from the last points
    n_margin = int(p.get("margin_points") or 3)
    margin = None
    if len(common) >= 3:
        common = common[-n_margin:]

        def col(d, k):
            return [float(d[q][k]) if d[q][k] is not None else 0.0 for q in common]
        margin = flutter_margin(common, col(a, "freq_hz"), col(a, "zeta"), col(b, "freq_hz"),
                                col(b, "zeta"), freq1_std_hz=col(a, "freq_std_hz"),
                                zeta1_std=col(a, "zeta_std"),
                                freq2_std_hz=col(b, "freq_std_hz"),
                                zeta2_std=col(b, "zeta_std"), confidence=confidence,
                                q_max=q_max)
        for pt, q in zip(margin.points, common):
            pt["runs"] = [a[q]["run"], b[q]["run"]]
        margin.note = (f"from the last {len(common)} values of {against} "
                       f"({', '.join(f'{q:g}' for q in common)}); " + margin.note)
    else:
        notes.append(f"both modes at only {len(common)} values of {against}: no flutter margin")
    model_pred = None
    if model is not None and records:
        model_pred = _model_prediction(records, q_of, model, p, q_max, confidence)
    preds = []
    for pr in [*damping.values(), margin]:
        if pr is not None and pr.found:
            preds.append((pr.method + (f" ({pr.mode})" if pr.mode else ""), pr.q, pr.q_low,
                          pr.q_high))
    # the model's draws bound the onset even when its best estimate does not cross
    # within the search range: 5% of equally likely models flutter below q_low
    if model_pred is not None and model_pred["q_low"] is not None:
        preds.append(("model-based", model_pred["q"] if model_pred["found"] else math.nan,
                      model_pred["q_low"],
                      model_pred["q_high"] if model_pred["q_high"] is not None else math.inf))
    statement, stop = _statement(next_q, preds, against, last_q, confidence)
    return FlutterResult(against, dict(pair), tracks, damping, margin, model_pred, next_q,
                         statement, stop, notes, confidence=confidence, q_max=q_max)
