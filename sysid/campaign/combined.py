"""Analyses that combine runs: ``trends``, ``compare``, ``linearity``, ``correlate``.

Each takes the per-run results of another analysis (``of = "..."``: the
same JSON the single-file command prints) or the runs themselves, and
returns a result with the DESIGN.md keys, a plain ``statement`` and the
protocol every result has (``summary``, ``to_pandas``, ``plot``,
``_repr_html_``). The statistics are those of :mod:`sysid.estimate.trends`
and :mod:`sysid.estimate.correlate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..core import summary_html
from ..errors import DataError

__all__ = ["quantity_of", "trends", "compare", "linearity", "correlate_modes",
           "TrendsResult", "CompareResult", "LinearityResult", "CorrelateResult"]

_WORD = {"zeta": "damping ratio", "freq_hz": "frequency"}


def _f(x: Any) -> float:
    return float("nan") if x is None else float(x)


def _mode(modes: Sequence[Mapping], near_hz: float | None, where: str) -> Mapping:
    modes = [m for m in modes if m.get("freq_hz") is not None]
    if not modes:
        raise DataError(f"{where}: no mode in the result")
    if near_hz is None:
        return min(modes, key=lambda m: m["freq_hz"])
    return min(modes, key=lambda m: abs(math.log(m["freq_hz"] / near_hz)))


def quantity_of(result: Mapping[str, Any], quantity: str, near_hz: float | None = None,
                where: str = "") -> dict:
    """``{value, std, freq_hz, n}`` of ``quantity`` in one per-run result.

    Reads the JSON of ``logdec`` (its ``zeta``/``freq_hz``), ``hammer``,
    ``tfest`` and ``greybox`` (the mode nearest ``near_hz``, else the
    lowest) and ``peaks`` (the peak nearest ``near_hz``, else the most
    prominent; frequency only). ``n`` is the number of repeat estimates the
    std comes from (hits used), where known.
    """
    if "zeta_each" in result:  # logdec
        std = result.get("zeta_std") if quantity == "zeta" else result.get("freq_std_hz")
        return {"value": _f(result.get(quantity)), "std": _f(std),
                "freq_hz": _f(result.get("freq_hz")), "n": None}
    if "peaks" in result and "modes" not in result:  # peaks
        if quantity != "freq_hz":
            raise DataError(f"{where}: a PSD peak has no {quantity}; use quantity = "
                            "\"freq_hz\" or an analysis that gives damping")
        peaks = result["peaks"]
        if not peaks:
            raise DataError(f"{where}: no peak in the result")
        pk = (max(peaks, key=lambda p: p.get("prominence") or 0.0) if near_hz is None
              else min(peaks, key=lambda p: abs(math.log(p["freq_hz"] / near_hz))))
        return {"value": _f(pk["freq_hz"]), "std": _f(pk.get("freq_std_hz")),
                "freq_hz": _f(pk["freq_hz"]), "n": None}
    if "modes" in result:  # hammer, tfest, greybox
        m = _mode(result["modes"], near_hz, where)
        if quantity == "zeta":
            std = m.get("zeta_std")
        else:
            std = m.get("freq_std_hz", m.get("freq_hz_std", m.get("freq_std")))
        n = result.get("hits_used")
        return {"value": _f(m.get(quantity)), "std": _f(std), "freq_hz": _f(m["freq_hz"]),
                "n": n}
    raise DataError(f"{where}: the result holds no {quantity}")


def _points(upstream: Sequence[Mapping], tags: Mapping, quantity: str, near_hz, of: str,
            against: str | None = None) -> tuple[list[dict], list[str]]:
    pts, skipped = [], []
    for u in upstream:
        run = u["run"]
        if u.get("result") is None:
            skipped.append(f"{run} ({of} failed)")
            continue
        q = quantity_of(u["result"], quantity, near_hz, where=f"{of}/{run}")
        row = {"run": run, "y": q["value"], "y_std": q["std"], "freq_hz": q["freq_hz"],
               "n": q["n"]}
        if against is not None:
            x = tags.get(run, {}).get(against)
            if x is None:
                raise DataError(f"run {run!r} has no tag {against!r}; its tags: "
                                f"{', '.join(tags.get(run, {})) or 'none'}")
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise DataError(f"run {run!r}: tag {against!r} = {x!r} is not a number; "
                                "compare configurations with a 'compare' analysis")
            row["x"] = float(x)
        pts.append(row)
    return pts, skipped


# --------------------------------------------------------------------------
# trends
# --------------------------------------------------------------------------
@dataclass(eq=False)
class TrendsResult:
    """A quantity of per-run results against a tag: weighted line, CI, statement."""

    of: str
    quantity: str
    against: str
    points: list
    trend: Any                   # sysid.estimate.trends.TrendResult
    statement: str
    skipped: list = field(default_factory=list)
    extra_scatter: float = 0.0   # added in quadrature to each run's sigma (see trends)

    def summary(self) -> dict:
        t = self.trend
        return {"of": self.of, "quantity": self.quantity, "against": self.against,
                "points": [{"run": p["run"], "x": p["x"], "y": p["y"], "y_std": p["y_std"]}
                           for p in self.points],
                "slope": t.slope, "slope_std": t.slope_std, "slope_ci": list(t.slope_ci),
                "intercept": t.intercept, "intercept_std": t.intercept_std,
                "p_value": t.p_value, "significant": t.significant,
                "confidence": t.confidence, "weighted": t.weighted, "n": t.n,
                "extra_scatter": self.extra_scatter,
                "statement": self.statement, "skipped": list(self.skipped)}

    def to_pandas(self):
        return self.trend.to_pandas()

    def plot(self, ax: Any = None, **kwargs: Any):
        return self.trend.plot(ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        s = self.summary()
        return summary_html(f"Trend of {self.quantity} against {self.against}", {
            "slope": s["slope"], "95% CI": s["slope_ci"], "p": s["p_value"],
            "statement": s["statement"]})


def trends(upstream: Sequence[Mapping], tags: Mapping, *, quantity: str = "zeta",
           against: str, near_hz: float | None = None, confidence: float = 0.95,
           of: str = "") -> TrendsResult:
    """Weighted straight line of ``quantity`` (per-run results) against tag ``against``."""
    from ..estimate.trends import linear_trend

    pts, skipped = _points(upstream, tags, quantity, near_hz, of, against)
    x = np.array([p["x"] for p in pts])
    y = np.array([p["y"] for p in pts])
    sig = np.array([p["y_std"] for p in pts], dtype=float)
    weighted = bool(np.all(np.isfinite(sig) & (sig > 0)))
    tau = _extra_scatter(x, y, sig) if weighted else 0.0
    t = linear_trend(x, y, np.sqrt(sig ** 2 + tau ** 2) if weighted else None,
                     confidence=confidence, x_name=against, y_name=quantity,
                     labels=[p["run"] for p in pts])
    word = _WORD.get(quantity, quantity)
    lo, hi = t.slope_ci
    level = f"{100 * confidence:.0f}%"
    if t.significant:
        way = "falls" if t.slope < 0 else "rises"
        statement = (f"the {word} {way} with {against}: slope {t.slope:.3g} per unit "
                     f"({level} CI {lo:.3g} to {hi:.3g}), significant (p = {t.p_value:.2g})")
    else:
        statement = (f"no significant trend of the {word} with {against}: slope "
                     f"{t.slope:.3g} per unit ({level} CI {lo:.3g} to {hi:.3g}, "
                     f"p = {t.p_value:.2g})")
    if tau > 0:
        statement += (f"; the runs scatter about the line more than their own uncertainties "
                      f"allow, so a scatter of {tau:.2g} was added to each before weighting")
    return TrendsResult(of, quantity, against, pts, t, statement, skipped, tau)


def _extra_scatter(x: np.ndarray, y: np.ndarray, sigma: np.ndarray) -> float:
    """Scatter ``tau`` to add to each run's sigma when the line does not fit within them.

    Weighting by the runs' own sigmas alone lets the most precise run pin the
    line when the points scatter about it by more than those sigmas (a
    slightly curved trend, an unmodelled condition). As in a random-effects
    meta-analysis, ``tau`` is then chosen so the weighted residuals have their
    expected size (reduced chi-square 1); it is 0 when the chi-square test
    (5%) finds no excess scatter.
    """
    from scipy import stats

    n = x.size
    if n < 3:
        return 0.0
    X = np.column_stack([np.ones_like(x), x])

    def chi2(tau: float) -> float:
        w = 1.0 / (sigma ** 2 + tau ** 2)
        beta = np.linalg.solve((X.T * w) @ X, (X.T * w) @ y)
        return float(np.sum(w * (y - X @ beta) ** 2))

    dof = n - 2
    if dof < 1 or stats.chi2.sf(chi2(0.0), dof) > 0.05:
        return 0.0
    lo, hi = 0.0, float(np.ptp(y)) + float(sigma.max())
    for _ in range(100):                     # chi2(tau) falls monotonically with tau
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if chi2(mid) > dof else (lo, mid)
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------
# compare
# --------------------------------------------------------------------------
@dataclass(eq=False)
class CompareResult:
    """One quantity in two groups of runs: Welch's t-test and a statement."""

    of: str
    quantity: str
    groups: dict                 # name -> {mean, std, n, runs, values, method}
    difference: float
    difference_percent: float
    t: float
    dof: float
    p_value: float
    alpha: float
    significant: bool
    method: str
    statement: str

    def summary(self) -> dict:
        return {"of": self.of, "quantity": self.quantity,
                "groups": {k: {"mean": g["mean"], "std": g["std"], "n": g["n"],
                               "runs": g["runs"]} for k, g in self.groups.items()},
                "difference": self.difference, "difference_percent": self.difference_percent,
                "t": self.t, "dof": self.dof, "p_value": self.p_value, "alpha": self.alpha,
                "significant": self.significant, "method": self.method,
                "statement": self.statement}

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame([{"group": k, "mean": g["mean"], "std": g["std"], "n": g["n"],
                              "runs": ", ".join(g["runs"])} for k, g in self.groups.items()])

    def plot(self, ax: Any = None, **kwargs: Any):
        from ..plot.campaign import plot_compare

        return plot_compare(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html(f"Comparison of {self.quantity}", {
            **{f"{k} mean": g["mean"] for k, g in self.groups.items()},
            "p": self.p_value, "statement": self.statement})


def compare(upstream: Sequence[Mapping], tags: Mapping, *, groups: Mapping[str, Mapping],
            quantity: str = "zeta", near_hz: float | None = None, alpha: float = 0.05,
            of: str = "") -> CompareResult:
    """Welch's t-test of ``quantity`` between two groups of runs chosen by tags.

    With at least two runs in each group the test is over the runs' values;
    with a single run per group it is over the repeat estimates inside each
    run (the hits of an impact test: their mean, sample std and count).
    """
    from scipy import stats

    from .manifest import _matches

    pts, _ = _points(upstream, tags, quantity, near_hz, of)
    (name_a, crit_a), (name_b, crit_b) = list(groups.items())
    g = {}
    for name, crit in ((name_a, crit_a), (name_b, crit_b)):
        sel = [p for p in pts if all(_matches(tags.get(p["run"], {}).get(k), v)
                                     for k, v in crit.items())]
        if not sel:
            raise DataError(f"group {name!r} ({crit!r}) matches no run with a result")
        vals = np.array([p["y"] for p in sel], dtype=float)
        if len(sel) >= 2:
            g[name] = {"mean": float(vals.mean()), "std": float(vals.std(ddof=1)),
                       "n": len(sel), "runs": [p["run"] for p in sel],
                       "values": vals.tolist(), "method": "runs"}
        else:
            p = sel[0]
            if not (p["n"] and p["n"] >= 2 and math.isfinite(p["y_std"])):
                raise DataError(f"group {name!r} has one run ({p['run']}) and no repeat "
                                f"estimates of {quantity}; a t-test needs 2 or more values "
                                "per group")
            g[name] = {"mean": p["y"], "std": p["y_std"], "n": int(p["n"]), "runs": [p["run"]],
                       "values": [p["y"]], "method": "repeats"}
    a, b = g[name_a], g[name_b]
    res = stats.ttest_ind_from_stats(b["mean"], b["std"], b["n"], a["mean"], a["std"], a["n"],
                                     equal_var=False)
    va, vb = a["std"] ** 2 / a["n"], b["std"] ** 2 / b["n"]
    dof = (va + vb) ** 2 / (va ** 2 / (a["n"] - 1) + vb ** 2 / (b["n"] - 1)) if va + vb > 0 \
        else float("nan")
    diff = b["mean"] - a["mean"]
    pct = 100.0 * diff / a["mean"] if a["mean"] else float("nan")
    p = float(res.pvalue)
    sig = bool(p < alpha)
    word = _WORD.get(quantity, quantity)
    if sig:
        statement = (f"{name_b} changed the {word} by {pct:+.1f}% against {name_a} "
                     f"({b['mean']:.4g} vs {a['mean']:.4g}; p = {p:.2g}, significant at "
                     f"{100 * alpha:g}%)")
    else:
        statement = (f"{name_b} did not change the {word} significantly against {name_a} "
                     f"({b['mean']:.4g} vs {a['mean']:.4g}, {pct:+.1f}%; p = {p:.2g})")
    method = ("Welch's t-test over runs" if a["method"] == b["method"] == "runs"
              else "Welch's t-test over repeat estimates (hits) within the runs")
    return CompareResult(of, quantity, g, float(diff), float(pct), float(res.statistic),
                         float(dof), p, float(alpha), sig, method, statement)


# --------------------------------------------------------------------------
# linearity
# --------------------------------------------------------------------------
@dataclass(eq=False)
class LinearityResult:
    """FRF peaks of one input/output pair at several amplitudes."""

    input: str
    output: str
    against: str
    points: list                 # {run, x, peak_freq_hz, peak_mag}
    frfs: list                   # FRF per run (for the figure)
    freq_mean_hz: float
    freq_std_hz: float
    trend: Any
    statement: str
    units: str = ""

    def summary(self) -> dict:
        t = self.trend
        return {"input": self.input, "output": self.output, "against": self.against,
                "points": list(self.points), "freq_mean_hz": self.freq_mean_hz,
                "freq_std_hz": self.freq_std_hz, "slope": t.slope if t else None,
                "slope_ci": list(t.slope_ci) if t else None,
                "p_value": t.p_value if t else None,
                "significant": bool(t.significant) if t else False,
                "statement": self.statement}

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(self.points)

    def plot(self, ax: Any = None, **kwargs: Any):
        from ..plot.campaign import plot_linearity

        return plot_linearity(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html(f"Linearity {self.input} -> {self.output}", {
            "peak mean Hz": self.freq_mean_hz, "peak std Hz": self.freq_std_hz,
            "statement": self.statement})


def linearity(records: Sequence[Any], *, input: str, output: str, against: str,
              fmin: float | None = None, fmax: float | None = None,
              nperseg: int | None = None, confidence: float = 0.95) -> LinearityResult:
    """Peak of ``|H(input -> output)|`` in the band for runs at several amplitudes."""
    from ..estimate.peaks import interpolate_peak
    from ..estimate.spectral import frf
    from ..estimate.trends import linear_trend

    if len(records) < 2:
        raise DataError(f"linearity needs runs at 2 or more amplitudes, got {len(records)}")
    pts, frfs = [], []
    for rec in records:
        x = rec.tags.get(against)
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise DataError(f"run {rec.id!r}: tag {against!r} = {x!r} is not a number")
        h = frf(rec, input, output, nperseg=nperseg, fmin=fmin, fmax=fmax)
        mag = np.abs(h.pair(output, input))
        k = int(np.argmax(mag[1:])) + 1 if mag.size > 2 else int(np.argmax(mag))
        fk, mk = interpolate_peak(h.freq, mag, k)
        pts.append({"run": rec.id, "x": float(x), "peak_freq_hz": fk, "peak_mag": mk})
        frfs.append(h)
    f = np.array([p["peak_freq_hz"] for p in pts])
    mean, std = float(f.mean()), float(f.std(ddof=1))
    xs = [p["x"] for p in pts]
    t = None
    if len(pts) >= 3 and np.ptp(xs) > 0:
        t = linear_trend(xs, f, None, confidence=confidence, x_name=against,
                         y_name="peak_freq_hz", labels=[p["run"] for p in pts])
    span = f"{min(xs):g} to {max(xs):g}"
    if t is not None and t.significant:
        statement = (f"the peak moves with {against} ({t.slope:.3g} Hz per unit, "
                     f"p = {t.p_value:.2g}): the response is amplitude dependent")
    elif t is not None:
        statement = (f"the peak stays at {mean:.4g} Hz (std {std:.2g} Hz) for {against} "
                     f"{span}: no significant amplitude dependence (p = {t.p_value:.2g})")
    else:
        statement = (f"the peak is at {mean:.4g} Hz (std {std:.2g} Hz) for {against} {span} "
                     "(too few amplitudes for a trend test)")
    return LinearityResult(input, output, against, pts, frfs, mean, std, t, statement)


# --------------------------------------------------------------------------
# correlate
# --------------------------------------------------------------------------
@dataclass(eq=False)
class CorrelateResult:
    """Test against model or handbook: one row per compared quantity."""

    of: str
    reference_name: str
    rows: list                   # {quantity, test, reference, difference_percent, statement}
    correlation: Any = None      # sysid.estimate.correlate.CorrelationResult

    def summary(self) -> dict:
        return {"of": self.of, "reference_name": self.reference_name, "rows": list(self.rows),
                "unmatched_measured": list(self.correlation.unmatched_measured)
                if self.correlation is not None else []}

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(self.rows)

    def plot(self, ax: Any = None, **kwargs: Any):
        return self.correlation.plot(ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html(f"Test against {self.reference_name}",
                            {r["quantity"]: r["statement"] for r in self.rows})


def _measured_modes(upstream: Sequence[Mapping], of: str) -> list[dict]:
    modes = []
    for u in upstream:
        res = u.get("result")
        if res is None:
            continue
        label = u["run"]
        if "modes" in res:
            for k, m in enumerate(res["modes"]):
                modes.append({"mode": f"{label} mode {k + 1}", "freq_hz": m["freq_hz"],
                              "zeta": m.get("zeta")})
        elif "zeta_each" in res:
            modes.append({"mode": f"{label}", "freq_hz": res["freq_natural_hz"],
                          "zeta": res["zeta"]})
        elif "peaks" in res:
            for k, p in enumerate(res["peaks"]):
                modes.append({"mode": f"{label} peak {k + 1}", "freq_hz": p["freq_hz"],
                              "zeta": None})
    if not modes:
        raise DataError(f"{of}: no measured mode to correlate")
    return modes


def correlate_modes(upstream: Sequence[Mapping], reference: Any, *,
                    reference_name: str = "model", of: str = "") -> CorrelateResult:
    """Pair the measured modes of ``of`` with reference modes; "model over-predicts by 4.3%".

    ``reference`` is a table ``{name: freq_hz}`` or a
    :class:`~sysid.models.StateSpaceModel` (its modes from ``A``).
    """
    import pandas as pd

    from ..estimate.correlate import correlate

    measured = pd.DataFrame(_measured_modes(upstream, of))
    if hasattr(reference, "A"):
        from ..fit.greybox import modal_table

        ref_modes = modal_table(np.asarray(reference.A), list(reference.states))
        ref = pd.DataFrame([{"mode": f"model mode {k + 1}", "freq_hz": m["freq_hz"],
                             "zeta": m["zeta"]} for k, m in enumerate(ref_modes)])
    else:
        ref = pd.DataFrame([{"mode": str(k), "freq_hz": float(v), "zeta": np.nan}
                            for k, v in reference.items()])
    c = correlate(measured, ref, reference_name=reference_name)
    rows = []
    for r in c.rows:
        rows.append({"quantity": f"{r['mode']} frequency (Hz)",
                     "test": r["freq_measured_hz"], "reference": r["freq_reference_hz"],
                     "difference_percent": r["diff_percent"], "statement": r["verdict"],
                     "measured_mode": r["measured_mode"]})
        if r.get("zeta_reference") is not None and r.get("zeta_measured") is not None:
            zd = r["zeta_diff_percent"]
            side = "over-predicts" if zd > 0 else "under-predicts"
            rows.append({"quantity": f"{r['mode']} damping ratio",
                         "test": r["zeta_measured"], "reference": r["zeta_reference"],
                         "difference_percent": zd,
                         "statement": f"{reference_name} {side} by {abs(zd):.1f}%",
                         "measured_mode": r["measured_mode"]})
    return CorrelateResult(of, reference_name, rows, c)
