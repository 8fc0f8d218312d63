"""Damping and frequency across runs: the one home of the cross-run statistics.

The runs of a campaign differ in one condition at a time (dynamic pressure
``q_frac``, excitation amplitude, configuration). This module answers the
questions asked of such a series, at two levels:

* on arrays and tables (a notebook's level): does damping (or frequency)
  change with a numeric tag? -- :func:`linear_trend` (weighted by
  ``1/sigma^2`` where the runs carry uncertainties; :func:`trend` on a table
  of runs), slope with its confidence interval and the p-value of
  "slope = 0" (:class:`TrendResult`); do two configurations differ? --
  :func:`welch_test`, Welch's unequal-variance two-sample t-test
  (:func:`compare_configurations` on a table; :class:`WelchResult`);
* on the per-run results of another analysis (the campaign's level: the JSON
  each single-file command prints, and the runs' tags): :func:`trends`
  (:class:`TrendAcrossRuns`), :func:`compare` (:class:`CompareResult`) and
  :func:`linearity` (:class:`LinearityResult`), each with a plain
  ``statement``; :func:`quantity_of` reads one quantity (and its std, always
  ``zeta_std`` / ``freq_std_hz``) from such a result. They use the
  statistics above and no other.

The test-against-reference analysis (``correlate``) lives with the mode
pairing it uses, in :mod:`sysid.estimate.correlate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..core import format_uncertain, Result, summary_html
from ..errors import DataError, ParameterError
from ..goodness import aicc

__all__ = [
    "TrendResult",
    "WelchResult",
    "runs_table",
    "linear_trend",
    "trend",
    "welch_test",
    "welch_dof",
    "compare_configurations",
    "tag_matches",
    "quantity_of",
    "trends",
    "curvature_test",
    "CurvatureTest",
    "compare",
    "linearity",
    "TrendAcrossRuns",
    "CompareResult",
    "LinearityResult",
]

#: Level of the chi-square test for scatter about a trend beyond the runs' own sigmas.
EXCESS_SCATTER_LEVEL = 0.05

_WORD = {"zeta": "damping ratio", "freq_hz": "frequency"}
_SIGMA_OF = {"zeta": "zeta_std", "freq_hz": "freq_std_hz", "freq_natural_hz": "freq_std_hz"}


def runs_table(results: Sequence[Any]):
    """One row per run: id, channel, every tag, zeta, zeta_std, freq_hz, freq_std_hz.

    Parameters
    ----------
    results : sequence of DecayResult
        (Anything with those attributes plus ``tags`` and ``run_id``.)

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    rows = []
    for r in results:
        row = {"run": getattr(r, "run_id", ""), "channel": getattr(r, "channel", "")}
        row.update(dict(getattr(r, "tags", {}) or {}))
        for k in ("zeta", "zeta_std", "freq_hz", "freq_std_hz", "freq_natural_hz", "n_peaks"):
            row[k] = getattr(r, k, np.nan)
        rows.append(row)
    return pd.DataFrame(rows)


@dataclass(eq=False)
class TrendResult(Result):
    """Straight-line trend ``y = intercept + slope * x`` with its uncertainty.

    Attributes
    ----------
    slope, intercept : float
    slope_std, intercept_std : float
        Standard deviations that cover: where the scale comes from the
        residuals (``student``), ``+-1.645 std`` is the 90% Student-t interval
        (the standard error times ``t(0.95, n-2) / 1.645``); else the
        standard error.
    slope_se, intercept_se : float
        Standard errors: ``sqrt`` of the covariance ``(X^T W X)^-1``, scaled
        by the reduced chi-square when the fit is unweighted, by
        ``max(1, chi2/dof)`` (the Birge ratio: sigmas are never taken as too
        large, only as too small) when weighted.
    reduced_chi2 : float
        ``chi2 / (n - 2)`` of the weighted residuals (nan unweighted).
    slope_ci, intercept_ci : tuple of float
        Confidence intervals at ``confidence`` (Student t, ``n - 2`` dof, where
        the scale comes from the residuals; normal where the sigmas are trusted).
    p_value : float
        Two-sided p-value of the hypothesis ``slope == 0``.
    significant : bool
        ``p_value < 1 - confidence``.
    n : int
    x, y, sigma : ndarray
        The points (``sigma`` nan where not given).
    x_name, y_name : str
    weighted : bool
    line_x, line_y, band_lower, band_upper : ndarray
        The fitted line and the confidence band of its mean on a grid (for
        plotting).
    """

    slope: float
    intercept: float
    slope_std: float
    intercept_std: float
    slope_ci: tuple
    intercept_ci: tuple
    p_value: float
    significant: bool
    n: int
    confidence: float
    x: np.ndarray
    y: np.ndarray
    sigma: np.ndarray
    x_name: str
    y_name: str
    weighted: bool
    line_x: np.ndarray = field(repr=False)
    line_y: np.ndarray = field(repr=False)
    band_lower: np.ndarray = field(repr=False)
    band_upper: np.ndarray = field(repr=False)
    labels: list = field(default_factory=list)
    slope_se: float = math.nan
    intercept_se: float = math.nan
    reduced_chi2: float = math.nan

    def summary(self) -> dict:
        """JSON-ready summary: the line, its uncertainty and significance, and ``points``."""
        return {
            "x": self.x_name, "y": self.y_name, "slope": self.slope, "intercept": self.intercept,
            "slope_std": self.slope_std, "intercept_std": self.intercept_std,
            "slope_se": self.slope_se, "intercept_se": self.intercept_se,
            "reduced_chi2": self.reduced_chi2,
            "slope_ci": list(self.slope_ci), "intercept_ci": list(self.intercept_ci),
            "p_value": self.p_value, "significant": self.significant, "n": self.n,
            "confidence": self.confidence, "weighted": self.weighted,
            "points": [{"x": float(a), "y": float(b), "sigma": float(s)}
                       for a, b, s in zip(self.x, self.y, self.sigma)],
        }

    def to_pandas(self):
        """The points: x, y, sigma, fitted value and residual."""
        import pandas as pd

        fitted = self.intercept + self.slope * self.x
        df = pd.DataFrame({self.x_name: self.x, self.y_name: self.y, "sigma": self.sigma,
                           "fitted": fitted, "residual": self.y - fitted})
        if self.labels:
            df.insert(0, "run", self.labels)
        df.attrs.update({k: v for k, v in self.summary().items() if k != "points"})
        return df

    def plot(self, ax: Any = None, **kwargs: Any):
        """Points with error bars, the line and its confidence band;
        see :func:`sysid.plot.trends.plot_trend`. Returns a :class:`sysid.plot.Plot`."""
        from ..plot.trends import plot_trend

        return plot_trend(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html(f"Trend of {self.y_name} against {self.x_name}", {
            "slope": f"{format_uncertain(self.slope, self.slope_std)}",
            f"slope {100 * self.confidence:g}% CI": list(self.slope_ci),
            "intercept": self.intercept, "p-value": self.p_value,
            "significant": "yes" if self.significant else "no", "points": self.n,
        })

    def __repr__(self) -> str:
        lo, hi = self.slope_ci
        return (f"<TrendResult {self.y_name} vs {self.x_name}: slope {self.slope:.4g} "
                f"[{lo:.4g}, {hi:.4g}] ({100 * self.confidence:g}%), p={self.p_value:.3g}, n={self.n}>")


def linear_trend(
    x: Any,
    y: Any,
    sigma: Any = None,
    *,
    confidence: float = 0.95,
    x_name: str = "x",
    y_name: str = "y",
    labels: Sequence[str] | None = None,
    student: bool | None = None,
) -> TrendResult:
    """Weighted least-squares straight line with confidence interval and p-value.

    Parameters
    ----------
    x, y : array_like
        Tag values and estimates (one per run).
    sigma : array_like, optional
        1-sigma uncertainty of each ``y``; weights ``1/sigma^2``. Without it
        (or if any is missing) the fit is unweighted.
    confidence : float
        Level of the intervals (default 0.95); the slope is ``significant``
        when its p-value is below ``1 - confidence``.
    x_name, y_name : str
    labels : sequence of str, optional
        Run ids, carried to the table.
    student : bool, optional
        Whether the scale of the errors was estimated from the residuals, so
        the intervals, p-value and std are Student-t ones (``n - 2`` dof);
        default: when unweighted. Weighted, the given sigmas are trusted
        (normal quantiles), and only scaled up (``max(1, chi2/dof)``) where
        the residuals scatter more than they say.

    Returns
    -------
    TrendResult

    Examples
    --------
    >>> r = linear_trend([0, 1, 2, 3], [1.0, 3.1, 4.9, 7.0])
    >>> round(r.slope, 2), r.significant
    (1.98, True)
    """
    from scipy import stats

    if not 0 < confidence < 1:
        raise ParameterError(f"confidence must be in (0, 1), got {confidence!r}")
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise DataError(f"{x_name} has {x.size} values but {y_name} has {y.size}")
    s = (np.full(x.shape, np.nan) if sigma is None
         else np.asarray(sigma, dtype=float).ravel() * np.ones_like(x))
    ok = np.isfinite(x) & np.isfinite(y)
    if np.count_nonzero(ok) < 3:
        raise DataError(
            f"a trend of {y_name} against {x_name} needs at least 3 runs with finite values, "
            f"got {np.count_nonzero(ok)}"
        )
    xs, ys, ss = x[ok], y[ok], s[ok]
    if np.ptp(xs) == 0:
        raise DataError(f"all runs have the same {x_name} = {xs[0]:g}; no trend to fit")
    weighted = bool(np.all(np.isfinite(ss)) and np.all(ss > 0))
    fit = _poly_wls(xs, ys, ss if weighted else None, 1)
    beta, cov, dof, red = fit["coef"], fit["cov"], fit["dof"], fit["reduced_chi2"]
    se = np.sqrt(np.diag(cov))
    if student is None:
        student = not weighted
    dist = stats.t(dof) if student else stats.norm()
    std = se * _t_factor(dof) if student else se
    tcrit = float(dist.ppf(0.5 + confidence / 2.0)) if dof > 0 else np.nan
    tstat = beta[1] / se[1] if se[1] > 0 else np.inf * np.sign(beta[1])
    p = float(2.0 * dist.sf(abs(tstat))) if dof > 0 else float("nan")
    grid = np.linspace(xs.min(), xs.max(), 50)
    G = np.column_stack([np.ones_like(grid), grid])
    line = G @ beta
    half = tcrit * np.sqrt(np.einsum("ij,jk,ik->i", G, cov, G))
    return TrendResult(
        slope=float(beta[1]), intercept=float(beta[0]), slope_std=float(std[1]),
        intercept_std=float(std[0]), slope_se=float(se[1]), intercept_se=float(se[0]),
        reduced_chi2=float(red) if weighted else math.nan,
        slope_ci=(float(beta[1] - tcrit * se[1]), float(beta[1] + tcrit * se[1])),
        intercept_ci=(float(beta[0] - tcrit * se[0]), float(beta[0] + tcrit * se[0])),
        p_value=p, significant=bool(p < 1.0 - confidence), n=int(xs.size),
        confidence=float(confidence), x=xs, y=ys, sigma=ss, x_name=x_name, y_name=y_name,
        weighted=weighted, line_x=grid, line_y=line, band_lower=line - half,
        band_upper=line + half,
        labels=[str(l) for l, k in zip(labels, ok) if k] if labels is not None else [],
    )


def _poly_wls(x: np.ndarray, y: np.ndarray, sigma: np.ndarray | None, degree: int) -> dict:
    """Weighted least-squares polynomial: the engine of the line and of the quadratic.

    Weights ``1/sigma^2`` (none: unweighted). Returns the coefficients in
    ascending powers of ``x`` (``coef``), their covariance (``cov``), ``chi2``,
    ``dof`` and ``reduced_chi2``. The covariance is scaled: weighted, by
    ``max(1, chi2/dof)`` (the sigmas are a floor: a scatter below them is
    chance, above them is error they miss); unweighted, by ``chi2/dof`` (the
    residuals are the only scale). ``x`` is divided by its largest magnitude
    for the solve, so its unit does not enter the conditioning.
    """
    w = np.ones_like(x) if sigma is None else 1.0 / sigma ** 2
    s = float(np.max(np.abs(x))) or 1.0
    X = np.vander(x / s, degree + 1, increasing=True)
    XtW = X.T * w
    cov_u = np.linalg.inv(XtW @ X)
    beta = cov_u @ (XtW @ y)
    dof = x.size - degree - 1
    chi2 = float(np.sum(w * (y - X @ beta) ** 2))
    red = chi2 / dof if dof > 0 else np.nan
    scale = red if sigma is None else max(1.0, red)
    D = np.diag(s ** -np.arange(degree + 1.0))
    return {"coef": D @ beta, "cov": D @ (cov_u * scale) @ D, "chi2": chi2, "dof": dof,
            "reduced_chi2": red}


def _t_factor(dof: float) -> float:
    """``t(0.95, dof) / z(0.95)``: the factor that turns a standard error whose scale
    was estimated from ``dof`` residuals into a std whose +-1.645 covers 90%."""
    from scipy import stats

    if not dof > 0 or not math.isfinite(dof):
        return math.nan
    return float(stats.t.ppf(0.95, dof) / stats.norm.ppf(0.95))


def _table(data: Any):
    import pandas as pd

    if isinstance(data, pd.DataFrame):
        return data
    return runs_table(list(data))


def trend(data: Any, tag: str, quantity: str = "zeta", *, confidence: float = 0.95) -> TrendResult:
    """Trend of ``quantity`` against a numeric run tag.

    Parameters
    ----------
    data : sequence of DecayResult, or DataFrame
        A DataFrame needs columns ``tag`` and ``quantity``; the column
        ``zeta_std`` (``freq_std_hz`` for frequencies), when present, gives
        the weights.
    tag : str
        E.g. ``"q_frac"`` or ``"amplitude"``.
    quantity : str
        ``"zeta"`` (default), ``"freq_hz"``, ``"freq_natural_hz"`` or any column.
    confidence : float

    Returns
    -------
    TrendResult
    """
    df = _table(data)
    for col in (tag, quantity):
        if col not in df.columns:
            raise DataError(f"no column {col!r} in the runs; available: {', '.join(map(str, df.columns))}")
    try:
        x = df[tag].astype(float).to_numpy()
    except (TypeError, ValueError) as e:
        raise DataError(f"tag {tag!r} is not numeric (values {list(df[tag])[:4]}); "
                        f"compare configurations with compare_configurations") from e
    sig_col = _SIGMA_OF.get(quantity, f"{quantity}_std")
    sigma = df[sig_col].to_numpy(dtype=float) if sig_col in df.columns else None
    labels = df["run"].astype(str).tolist() if "run" in df.columns else None
    return linear_trend(x, df[quantity].to_numpy(dtype=float), sigma, confidence=confidence,
                        x_name=tag, y_name=quantity, labels=labels)


@dataclass(eq=False)
class WelchResult(Result):
    """Welch's two-sample t-test of the means of two groups of runs.

    Attributes
    ----------
    labels : tuple of str
    mean_a, mean_b, std_a, std_b : float
        Group means and sample standard deviations.
    n_a, n_b : int
    difference : float
        ``mean_b - mean_a``.
    difference_ci : tuple of float
        Confidence interval of the difference (Welch-Satterthwaite dof).
    t, dof, p_value : float
    alpha : float
    significant : bool
        ``p_value < alpha``.
    a, b : ndarray
        The values.
    quantity : str
    warnings : list of str
        Sentences on what the test did not use (non-finite values dropped).
    """

    labels: tuple
    mean_a: float
    mean_b: float
    std_a: float
    std_b: float
    n_a: int
    n_b: int
    difference: float
    difference_ci: tuple
    t: float
    dof: float
    p_value: float
    alpha: float
    significant: bool
    a: np.ndarray = field(repr=False)
    b: np.ndarray = field(repr=False)
    quantity: str = "zeta"
    warnings: list = field(default_factory=list)

    @property
    def sem_a(self) -> float:
        """Standard error of ``mean_a``."""
        return self.std_a / math.sqrt(self.n_a)

    @property
    def sem_b(self) -> float:
        """Standard error of ``mean_b``."""
        return self.std_b / math.sqrt(self.n_b)

    def summary(self) -> dict:
        """JSON-ready summary: both groups, the difference, t, dof, p-value, significance."""
        return {
            "quantity": self.quantity, "labels": list(self.labels),
            "mean_a": self.mean_a, "mean_b": self.mean_b, "std_a": self.std_a,
            "std_b": self.std_b, "n_a": self.n_a, "n_b": self.n_b,
            "difference": self.difference, "difference_ci": list(self.difference_ci),
            "sem_a": self.sem_a, "sem_b": self.sem_b,
            "t": self.t, "dof": self.dof, "p_value": self.p_value, "alpha": self.alpha,
            "significant": self.significant, "warnings": list(self.warnings),
        }

    def to_pandas(self):
        """One row per group: label, n, mean, std, standard error."""
        import pandas as pd

        df = pd.DataFrame({
            "group": list(self.labels), "n": [self.n_a, self.n_b],
            "mean": [self.mean_a, self.mean_b], "std": [self.std_a, self.std_b],
            "sem": [self.sem_a, self.sem_b],
        })
        df.attrs.update(self.summary())
        return df

    def plot(self, ax: Any = None, **kwargs: Any):
        """Both groups with their means and error bars; see :func:`sysid.plot.trends.plot_welch`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.trends import plot_welch

        return plot_welch(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        a, b = self.labels
        return summary_html(f"Welch t-test of {self.quantity}: {b} - {a}", {
            f"mean {a}": f"{format_uncertain(self.mean_a, self.sem_a)} (n = {self.n_a})",
            f"mean {b}": f"{format_uncertain(self.mean_b, self.sem_b)} (n = {self.n_b})",
            "difference": self.difference, "difference CI": list(self.difference_ci),
            "p-value": self.p_value, "significant": "yes" if self.significant else "no",
        })

    def __repr__(self) -> str:
        return (f"<WelchResult {self.quantity} {self.labels[1]} - {self.labels[0]} = "
                f"{self.difference:.4g}, p={self.p_value:.3g}, "
                f"{'significant' if self.significant else 'not significant'} at {self.alpha:g}>")


def welch_test(a: Any, b: Any, *, alpha: float = 0.05, labels: Sequence[str] = ("A", "B"),
               quantity: str = "zeta") -> WelchResult:
    """Welch's unequal-variance t-test: is ``mean(b)`` different from ``mean(a)``?

    Parameters
    ----------
    a, b : array_like
        Repeat estimates in each configuration (at least 2 finite ones each);
        NaN and infinite values are left out, and ``warnings`` says how many.
    alpha : float
        Significance level (default 5%).
    labels : pair of str
    quantity : str

    Returns
    -------
    WelchResult

    Examples
    --------
    >>> r = welch_test([0.020, 0.021, 0.019], [0.030, 0.031, 0.029])
    >>> r.significant, round(r.difference, 4)
    (True, 0.01)
    """
    from scipy import stats

    if not 0 < alpha < 1:
        raise ParameterError(f"alpha must be in (0, 1), got {alpha!r}")
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    warnings = [f"group {lab!r}: {int(n)} of {v.size} {quantity} values are NaN or infinite "
                "and were left out of the test"
                for lab, v in zip(labels, (a, b)) if (n := np.count_nonzero(~np.isfinite(v)))]
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    for lab, v in zip(labels, (a, b)):
        if v.size < 2:
            raise DataError(f"group {lab!r} has {v.size} finite {quantity} values; "
                            f"Welch's t-test needs at least 2 per group")
    res = stats.ttest_ind(b, a, equal_var=False)
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    se = math.sqrt(va + vb)
    dof = welch_dof(va, vb, a.size, b.size)
    diff = float(b.mean() - a.mean())
    tcrit = float(stats.t.ppf(1 - alpha / 2, dof)) if np.isfinite(dof) else float("nan")
    p = float(res.pvalue)
    return WelchResult(
        labels=(str(labels[0]), str(labels[1])), mean_a=float(a.mean()), mean_b=float(b.mean()),
        std_a=float(a.std(ddof=1)), std_b=float(b.std(ddof=1)), n_a=int(a.size), n_b=int(b.size),
        difference=diff, difference_ci=(diff - tcrit * se, diff + tcrit * se),
        t=float(res.statistic), dof=float(dof), p_value=p, alpha=float(alpha),
        significant=bool(p < alpha), a=a, b=b, quantity=quantity, warnings=warnings,
    )


def welch_dof(va: float, vb: float, n_a: int, n_b: int) -> float:
    """Welch-Satterthwaite degrees of freedom of a difference of two means.

    ``va``, ``vb`` are the squared standard errors of the means (variance over
    count) and ``n_a``, ``n_b`` the counts; nan when both are zero.
    """
    return (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1)) if va + vb > 0 else float("nan")


def compare_configurations(data: Any, tag: str, group_a: Any, group_b: Any,
                           quantity: str = "zeta", *, alpha: float = 0.05) -> WelchResult:
    """Welch's t-test of ``quantity`` between runs with ``tag == group_a`` and ``tag == group_b``.

    Parameters
    ----------
    data : sequence of DecayResult, or DataFrame
    tag : str
        E.g. ``"config"``.
    group_a, group_b
        The two tag values, e.g. ``"-Foam"`` and ``"+Foam"``.
    quantity : str
    alpha : float

    Returns
    -------
    WelchResult
    """
    df = _table(data)
    for col in (tag, quantity):
        if col not in df.columns:
            raise DataError(f"no column {col!r} in the runs; available: {', '.join(map(str, df.columns))}")
    a = df.loc[df[tag] == group_a, quantity].to_numpy(dtype=float)
    b = df.loc[df[tag] == group_b, quantity].to_numpy(dtype=float)
    return welch_test(a, b, alpha=alpha, labels=(f"{tag}={group_a}", f"{tag}={group_b}"),
                      quantity=quantity)


# ---------------------------------------------------------------- reading per-run results

def tag_matches(value: Any, wanted: Any) -> bool:
    """Whether a run's tag ``value`` is ``wanted`` (or one of a list of them).

    The rule by which a manifest's ``select`` and a ``compare`` analysis's
    ``groups`` choose runs: equal values, and a boolean never equals a number.
    """
    if isinstance(wanted, list):
        return any(tag_matches(value, w) for w in wanted)
    return value == wanted and isinstance(value, bool) == isinstance(wanted, bool)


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
            std = m.get("freq_std_hz")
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


# ---------------------------------------------------------------- over per-run results: trends
@dataclass(eq=False)
class TrendAcrossRuns(Result):
    """The ``trends`` analysis: a quantity of other analyses' per-run results against a
    run tag, as a :class:`TrendResult` line (``trend``) with the run labels and a statement."""

    of: str
    quantity: str
    against: str
    points: list
    trend: TrendResult
    statement: str
    skipped: list = field(default_factory=list)
    extra_scatter: float = 0.0   # added in quadrature to each run's sigma (see trends)
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    checks: list = field(default_factory=list)
    params: dict = field(default_factory=dict)
    quadratic: CurvatureTest | None = None   # the curvature test (None: < 4 distinct tags)

    def summary(self) -> dict:
        t = self.trend
        c = self.quadratic.summary() if self.quadratic is not None else {
            "model": "linear", "aicc": {"linear": None, "quadratic": None}, "curvature": None,
            "curvature_std": None, "curvature_p_value": None, "curvature_significant": False,
            "turnover": None, "quadratic": None}
        freq = [p["freq_hz"] for p in self.points if math.isfinite(p.get("freq_hz", math.nan))]
        return {"of": self.of, "quantity": self.quantity, "against": self.against, **c,
                "freq_hz": float(np.mean(freq)) if freq else None,
                "points": [{"run": p["run"], "x": p["x"], "y": p["y"], "y_std": p["y_std"]}
                           for p in self.points],
                "slope": t.slope, "slope_std": t.slope_std, "slope_ci": list(t.slope_ci),
                "slope_se": t.slope_se,
                "intercept": t.intercept, "intercept_std": t.intercept_std,
                "p_value": t.p_value, "significant": t.significant,
                "confidence": t.confidence, "weighted": t.weighted, "n": t.n,
                "extra_scatter": self.extra_scatter, "reduced_chi2": t.reduced_chi2,
                "statement": self.statement, "skipped": list(self.skipped),
                "warnings": list(self.warnings), "notes": list(self.notes),
                "checks": list(self.checks), "params": dict(self.params)}

    def to_pandas(self):
        return self.trend.to_pandas()

    def plot(self, ax: Any = None, **kwargs: Any):
        """The line (see :meth:`TrendResult.plot`) and, where AICc chose it, the quadratic
        with its band and its turnover."""
        return self.trend.plot(ax=ax, quadratic=self.quadratic, **kwargs)

    def _repr_html_(self) -> str:
        s = self.summary()
        return summary_html(f"Trend of {self.quantity} against {self.against}", {
            "slope": s["slope"], "95% CI": s["slope_ci"], "p": s["p_value"],
            "model": s["model"], "statement": s["statement"]})


def trends(upstream: Sequence[Mapping], tags: Mapping, *, quantity: str = "zeta",
           against: str, near_hz: float | None = None, confidence: float = 0.95,
           of: str = "") -> TrendAcrossRuns:
    """Weighted straight line of ``quantity`` (per-run results) against tag ``against``."""
    pts, skipped = _points(upstream, tags, quantity, near_hz, of, against)
    x = np.array([p["x"] for p in pts])
    y = np.array([p["y"] for p in pts])
    sig = np.array([p["y_std"] for p in pts], dtype=float)
    weighted = bool(np.all(np.isfinite(sig) & (sig > 0)))
    tau = _extra_scatter(x, y, sig) if weighted else 0.0
    t = linear_trend(x, y, np.sqrt(sig ** 2 + tau ** 2) if weighted else None,
                     confidence=confidence, x_name=against, y_name=quantity,
                     labels=[p["run"] for p in pts],
                     student=None if not weighted else tau > 0)
    notes, warnings, checks = _trend_commentary(x, y, sig, t, tau, weighted)
    word = _WORD.get(quantity, quantity)
    lo, hi = t.slope_ci
    level = f"{100 * confidence:.0f}%"
    line = f"slope {t.slope:.3g} per unit ({level} CI {lo:.3g} to {hi:.3g}"
    if t.significant:
        way = "falls" if t.slope < 0 else "rises"
        statement = (f"the {word} {way} with {against}: {line}), significant "
                     f"(p = {t.p_value:.2g})")
    else:
        statement = (f"no significant trend of the {word} with {against}: {line}, "
                     f"p = {t.p_value:.2g})")
    curv = curvature_test(x, y, sig if weighted else None, confidence=confidence)
    if curv is not None:
        turn = curv.turnover
        if turn is not None:
            turn["precedes_flutter"] = _damping_turnover(quantity, turn, x)
        notes.append(_curvature_note(curv, against))
        if curv.model == "quadratic":
            statement = (_curved_statement(word, against, curv, x) + f"; the straight line's "
                         f"{line}) does not describe it")
            if turn is not None and turn["precedes_flutter"]:
                warnings.append(_turnover_warning(word, against, turn, x))
    else:
        notes.append(f"no curvature test: a quadratic beside the line needs "
                     f"{CURVATURE_MIN_DISTINCT} distinct {against} values, got "
                     f"{np.unique(x).size}")
    if tau > 0:
        statement += (f"; the runs scatter about the line more than their own uncertainties "
                      f"allow, so a scatter of {tau:.2g} was added to each before weighting")
        if curv is not None and curv.model == "quadratic" and curv.extra_scatter == 0:
            statement += " (about the quadratic they do not)"
    return TrendAcrossRuns(of, quantity, against, pts, t, statement, skipped, tau,
                           warnings, notes, checks,
                           {"extra_scatter": tau, "weighted": weighted,
                            "excess_scatter_test_level": EXCESS_SCATTER_LEVEL}, curv)


def _last_step(x: np.ndarray) -> float:
    top = np.unique(x)[-2:]
    return float(top[1] - top[0])


def _damping_turnover(quantity: str, turn: dict, x: np.ndarray) -> bool:
    """Whether a damping maximum lies inside the tested range or less than one step (the
    last one taken) beyond it: the damping levels off and falls, as it does before
    flutter, at the points tested or at the next step."""
    return bool(quantity == "zeta" and turn["kind"] == "maximum"
                and turn["x"] <= float(x.max()) + _last_step(x))


def _curvature_note(curv: CurvatureTest, against: str) -> str:
    ic = {k: ("undefined" if v is None else f"{v:.1f}") for k, v in curv.aicc.items()}
    how = (f"with a scatter {curv.extra_scatter:.3g} added in quadrature to each run's std "
           "(the quadratic's excess scatter)" if curv.extra_scatter > 0 else
           "weighted by the runs' own stds" if math.isfinite(curv.reduced_chi2) else
           "unweighted")
    return (f"curvature test: a quadratic in {against} fitted beside the line, both {how}; "
            f"AICc linear {ic['linear']}, quadratic {ic['quadratic']}: the {curv.model} is "
            f"chosen; curvature {format_uncertain(curv.curvature, curv.curvature_std)} per "
            f"unit squared (p = {curv.p_value:.2g}"
            f"{', significant' if curv.significant else ''})")


def _curved_statement(word: str, against: str, curv: CurvatureTest, x: np.ndarray) -> str:
    turn = curv.turnover
    how = (f"curvature {format_uncertain(curv.curvature, curv.curvature_std)} per unit "
           f"squared, p = {curv.p_value:.2g}; a quadratic preferred to the straight line by "
           f"AICc, {curv.aicc['quadratic']:.1f} against {curv.aicc['linear']:.1f}")
    if turn is None:
        return f"the {word} curves with {against} ({how})"
    at = f"{against} ≈ {format_uncertain(turn['x'], turn['x_std'])}"
    up = turn["kind"] == "maximum"
    if turn["within_data"]:
        return (f"the {word} {'rises' if up else 'falls'} with {against} to a {turn['kind']} "
                f"at {at} and {'falls' if up else 'rises'} beyond it ({how})")
    beyond = turn["x"] > x.max()
    way = "rises" if up == beyond else "falls"
    shape = ("levelling off towards" if beyond else "ever faster away from")
    where = "above" if beyond else "below"
    return (f"the {word} {way} with {against}, {shape} a {turn['kind']} at {at}, "
            f"{where} the tested range ({how})")


def _turnover_warning(word: str, against: str, turn: dict, x: np.ndarray) -> str:
    at = f"{against} ≈ {format_uncertain(turn['x'], turn['x_std'])}"
    tail = ("the trend that precedes flutter; the straight-line slope does not describe it")
    if turn["within_data"]:
        return f"the {word} turns over at {at} and falls at the highest tested points — {tail}"
    if turn["x"] > x.max():
        return (f"the {word} levels off towards a maximum at {at}, less than one step "
                f"({_last_step(x):.3g}) beyond the highest tested {against} {x.max():.4g}: the "
                f"next step may be past it — {tail}")
    return (f"the {word} falls ever faster with {against} (the maximum of its quadratic, "
            f"{at}, lies below the tested range) — {tail}")


def _trend_commentary(x, y, sig, t: TrendResult, tau: float, weighted: bool):
    """The notes on how the slope's std was made, and the weighted-vs-unweighted check."""
    notes, warnings = [], []
    dof = t.n - 2
    if not weighted:
        notes.append("the runs carry no uncertainty for every point: unweighted least "
                     f"squares, the slope's std from the scatter about the line "
                     f"(Student t, {dof} dof)")
    elif tau > 0:
        notes.append(f"the runs scatter about the line more than their own uncertainties "
                     f"allow (chi-square test at {100 * EXCESS_SCATTER_LEVEL:g}%): a scatter "
                     f"tau = {tau:.3g} was added in quadrature to each run's std so the "
                     f"reduced chi-square is 1, and the slope's std is a Student-t one "
                     f"({dof} dof)")
    elif t.reduced_chi2 > 1:
        notes.append(f"the reduced chi-square about the line is {t.reduced_chi2:.3g} (not "
                     "significantly above 1): the slope's std is scaled by its square root")
    checks = []
    if weighted and dof >= 1:
        u = linear_trend(x, y, None, confidence=t.confidence)
        diff = abs(t.slope - u.slope)
        comb = math.hypot(t.slope_std, u.slope_std)
        agrees = bool(not math.isfinite(comb) or diff <= 1.96 * comb)
        checks.append({"check": "weighted vs unweighted least squares", "quantity": "slope",
                       "value": t.slope, "std": t.slope_std, "other": u.slope,
                       "other_std": u.slope_std, "agrees": agrees})
        if not agrees:
            warnings.append(f"the weighted slope {format_uncertain(t.slope, t.slope_std)} disagrees "
                            f"with the unweighted one {format_uncertain(u.slope, u.slope_std)}: "
                            "the most precise runs pull the line away from the others")
    return notes, warnings, checks


def _extra_scatter(x: np.ndarray, y: np.ndarray, sigma: np.ndarray, degree: int = 1) -> float:
    """Scatter ``tau`` to add to each run's sigma when the line (or the polynomial of
    ``degree``) does not fit within them.

    Weighting by the runs' own sigmas alone lets the most precise run pin the
    line when the points scatter about it by more than those sigmas (a
    slightly curved trend, an unmodelled condition). As in a random-effects
    meta-analysis, ``tau`` is then chosen so the weighted residuals have their
    expected size (reduced chi-square 1); it is 0 when the chi-square test
    (5%) finds no excess scatter.
    """
    from scipy import stats

    n = x.size
    if n < degree + 2:
        return 0.0

    def chi2(tau: float) -> float:
        return _poly_wls(x, y, np.sqrt(sigma ** 2 + tau ** 2), degree)["chi2"]

    dof = n - degree - 1
    if dof < 1 or stats.chi2.sf(chi2(0.0), dof) > EXCESS_SCATTER_LEVEL:
        return 0.0
    lo, hi = 0.0, float(np.ptp(y)) + float(sigma.max())
    for _ in range(100):                     # chi2(tau) falls monotonically with tau
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if chi2(mid) > dof else (lo, mid)
    return 0.5 * (lo + hi)


#: A quadratic is fitted beside the line from this many distinct tag values on.
CURVATURE_MIN_DISTINCT = 4


@dataclass(eq=False)
class CurvatureTest:
    """The quadratic ``y = c0 + c1 x + c2 x^2`` fitted beside the straight line, and the
    choice between the two by AICc (:func:`curvature_test`).

    Attributes
    ----------
    model : str
        ``"linear"`` or ``"quadratic"``: the one of lower AICc.
    aicc : dict
        ``{"linear": ..., "quadratic": ...}`` (None where undefined: 4 points).
    coefficients, coefficients_std : ndarray
        Of the quadratic, ascending powers of ``x``; stds that cover as the line's
        do: Student t (``n - 3`` dof) where the scale comes from the residuals
        (unweighted, ``tau > 0``, or a reduced chi-square above 1 that scales the
        covariance), the standard errors where the runs' sigmas explain the scatter.
    covariance : ndarray
        Of the coefficients (standard errors squared).
    curvature, curvature_std : float
        ``c2`` and its std.
    p_value : float
        Two-sided, of ``c2 == 0``; ``significant`` when below ``1 - confidence``.
    extra_scatter : float
        ``tau`` added in quadrature to each run's sigma so that the quadratic fits
        (0 where it fits within them); both models are weighted with it.
    reduced_chi2 : float
        Of the quadratic with ``tau`` added (1 where ``tau > 0``; nan unweighted).
    turnover : dict or None
        Where the quadratic is chosen: its extremum ``{x, x_std, y, y_std, kind,
        within_data}`` (``kind`` ``"maximum"`` or ``"minimum"``; ``within_data``:
        between the lowest and highest tag value).
    line_x, line_y, band_lower, band_upper : ndarray
        The quadratic and the confidence band of its mean on a grid (the data's
        range, stretched to a turnover within half that range of it).
    """

    model: str
    aicc: dict
    coefficients: np.ndarray
    coefficients_std: np.ndarray
    covariance: np.ndarray
    curvature: float
    curvature_std: float
    p_value: float
    significant: bool
    confidence: float
    extra_scatter: float
    reduced_chi2: float
    student: bool
    dof: int
    turnover: dict | None
    line_x: np.ndarray = field(repr=False)
    line_y: np.ndarray = field(repr=False)
    band_lower: np.ndarray = field(repr=False)
    band_upper: np.ndarray = field(repr=False)

    def summary(self) -> dict:
        """JSON-ready: the choice, the curvature, the turnover and the quadratic."""
        return {"model": self.model, "aicc": dict(self.aicc),
                "curvature": self.curvature, "curvature_std": self.curvature_std,
                "curvature_p_value": self.p_value, "curvature_significant": self.significant,
                "turnover": dict(self.turnover) if self.turnover else None,
                "quadratic": {"coefficients": [float(c) for c in self.coefficients],
                              "coefficients_std": [float(c) for c in self.coefficients_std],
                              "extra_scatter": self.extra_scatter,
                              "reduced_chi2": (self.reduced_chi2
                                               if math.isfinite(self.reduced_chi2) else None),
                              "dof": self.dof}}


def curvature_test(x: Any, y: Any, sigma: Any = None, *,
                   confidence: float = 0.95) -> CurvatureTest | None:
    """Is the trend curved? A weighted quadratic beside the line, chosen between by AICc.

    Both are fitted with weights ``1/(sigma^2 + tau^2)``, ``tau`` the scatter
    the quadratic (the larger model) leaves beyond the runs' sigmas (as the
    line's extra scatter, :func:`_extra_scatter`), and ranked by
    :func:`sysid.goodness.aicc` with the quadratic's overdispersion as
    ``c_hat`` -- the model choice of the flutter damping extrapolation. With
    six points the quadratic wins when the curvature is about 3.2 of its
    standard errors from zero; with five, 4.5; with four its AICc is
    undefined and the line is kept.

    Parameters
    ----------
    x, y : array_like
        Tag values and estimates (finite).
    sigma : array_like, optional
        1-sigma uncertainty of each ``y``; without it (or with any missing)
        unweighted, the scale from the residuals.
    confidence : float
        Level of the band and of ``significant``.

    Returns
    -------
    CurvatureTest or None
        None with fewer than 4 distinct ``x`` values.

    Examples
    --------
    >>> x = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    >>> y = [0.010, 0.0172, 0.0208, 0.0208, 0.0172, 0.010]
    >>> c = curvature_test(x, y, [2e-4] * 6)
    >>> c.model, c.turnover["kind"], round(c.turnover["x"], 2)
    ('quadratic', 'maximum', 0.5)
    """
    from scipy import stats

    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if np.unique(x).size < CURVATURE_MIN_DISTINCT or x.size < 4:
        return None
    sig = None if sigma is None else np.asarray(sigma, dtype=float).ravel() * np.ones_like(x)
    weighted = sig is not None and bool(np.all(np.isfinite(sig) & (sig > 0)))
    tau = _extra_scatter(x, y, sig, degree=2) if weighted else 0.0
    s_tot = np.sqrt(sig ** 2 + tau ** 2) if weighted else None
    quad, line = _poly_wls(x, y, s_tot, 2), _poly_wls(x, y, s_tot, 1)
    red = quad["reduced_chi2"]
    c_hat = (max(1.0, red) if weighted else red) if red > 0 else 1.0
    ic = {"linear": aicc(line["chi2"], 2, x.size, c_hat),
          "quadratic": aicc(quad["chi2"], 3, x.size, c_hat)}
    quadratic = None not in ic.values() and ic["quadratic"] < ic["linear"]
    student = not weighted or tau > 0 or red > 1
    dof = quad["dof"]
    c, cov = quad["coef"], quad["cov"]
    se = np.sqrt(np.diag(cov))
    factor = _t_factor(dof) if student else 1.0
    dist = stats.t(dof) if student else stats.norm()
    p = float(2.0 * dist.sf(abs(c[2]) / se[2])) if se[2] > 0 else 0.0
    turnover = _extremum(c, cov, factor, x) if quadratic and c[2] != 0 else None
    lo, hi = float(x.min()), float(x.max())
    if turnover and lo - 0.5 * (hi - lo) <= turnover["x"] <= hi + 0.5 * (hi - lo):
        lo, hi = min(lo, turnover["x"]), max(hi, turnover["x"])
    G = np.vander(np.linspace(lo, hi, 60), 3, increasing=True)
    curve = G @ c
    half = float(dist.ppf(0.5 + confidence / 2.0)) * np.sqrt(
        np.maximum(np.einsum("ij,jk,ik->i", G, cov, G), 0.0))
    return CurvatureTest(
        model="quadratic" if quadratic else "linear", aicc=ic, coefficients=c,
        coefficients_std=se * factor, covariance=cov, curvature=float(c[2]),
        curvature_std=float(se[2] * factor), p_value=p,
        significant=bool(p < 1.0 - confidence), confidence=float(confidence),
        extra_scatter=float(tau), reduced_chi2=float(red) if weighted else math.nan,
        student=bool(student), dof=int(dof), turnover=turnover, line_x=G[:, 1],
        line_y=curve, band_lower=curve - half, band_upper=curve + half)


def _extremum(c: np.ndarray, cov: np.ndarray, factor: float, x: np.ndarray) -> dict:
    """Vertex of ``c0 + c1 x + c2 x^2`` with stds by first-order propagation."""
    xe = -c[1] / (2.0 * c[2])
    gx = np.array([0.0, -1.0 / (2.0 * c[2]), c[1] / (2.0 * c[2] ** 2)])
    gy = np.array([1.0, -c[1] / (2.0 * c[2]), c[1] ** 2 / (4.0 * c[2] ** 2)])
    return {"x": float(xe), "x_std": float(factor * math.sqrt(max(gx @ cov @ gx, 0.0))),
            "y": float(c[0] - c[1] ** 2 / (4.0 * c[2])),
            "y_std": float(factor * math.sqrt(max(gy @ cov @ gy, 0.0))),
            "kind": "maximum" if c[2] < 0 else "minimum",
            "within_data": bool(x.min() <= xe <= x.max())}


# ---------------------------------------------------------------- compare
@dataclass(eq=False)
class CompareResult(Result):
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
    difference_std: float = math.nan
    difference_se: float = math.nan
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    checks: list = field(default_factory=list)

    def summary(self) -> dict:
        std = self.difference_std
        return {"of": self.of, "quantity": self.quantity,
                "groups": {k: {"mean": g["mean"], "std": g["std"], "n": g["n"],
                               "runs": g["runs"]} for k, g in self.groups.items()},
                "difference": self.difference,
                "difference_std": std if math.isfinite(std) else None,
                "difference_se": self.difference_se,
                "difference_percent": self.difference_percent,
                "t": self.t, "dof": self.dof, "p_value": self.p_value, "alpha": self.alpha,
                "significant": self.significant, "method": self.method,
                "statement": self.statement, "warnings": list(self.warnings),
                "notes": list(self.notes), "checks": list(self.checks)}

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

    pts, _ = _points(upstream, tags, quantity, near_hz, of)
    (name_a, crit_a), (name_b, crit_b) = list(groups.items())
    g = {}
    for name, crit in ((name_a, crit_a), (name_b, crit_b)):
        sel = [p for p in pts if all(tag_matches(tags.get(p["run"], {}).get(k), v)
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
            # the result's std is that of its estimate over all n repeats (the
            # hammer's σ over hits), so one repeat's spread is std·√n
            n_rep = int(p["n"])
            g[name] = {"mean": p["y"], "std": p["y_std"] * math.sqrt(n_rep), "n": n_rep,
                       "runs": [p["run"]], "values": [p["y"]], "method": "repeats"}
    a, b = g[name_a], g[name_b]
    res = stats.ttest_ind_from_stats(b["mean"], b["std"], b["n"], a["mean"], a["std"], a["n"],
                                     equal_var=False)
    va, vb = a["std"] ** 2 / a["n"], b["std"] ** 2 / b["n"]
    dof = welch_dof(va, vb, a["n"], b["n"])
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
    se = math.sqrt(va + vb)
    # the scale of each group is its sample std: a Student-t std (Welch dof)
    std = se * _t_factor(dof)
    notes = [f"the difference's std is Welch's standard error {se:.3g} times "
             f"t(0.95, {dof:.3g} dof) / 1.645, so that +-1.645 std is the 90% interval"]
    warnings, checks = _compare_check(pts, tags, groups, diff, std, quantity)
    return CompareResult(of, quantity, g, float(diff), float(pct), float(res.statistic),
                         float(dof), p, float(alpha), sig, method, statement, float(std),
                         float(se), warnings, notes, checks)


def _weighted_mean(vals: np.ndarray, sig: np.ndarray) -> tuple[float, float]:
    """Inverse-variance mean and its std, scaled by the Birge ratio when it exceeds 1."""
    w = 1.0 / sig ** 2
    m = float(np.sum(w * vals) / np.sum(w))
    red = float(np.sum(w * (vals - m) ** 2)) / (vals.size - 1) if vals.size > 1 else 1.0
    return m, math.sqrt(max(1.0, red) / float(np.sum(w)))


def _compare_check(pts, tags, groups, diff, std, quantity):
    """Welch over runs vs the difference of the inverse-variance means of the runs."""
    sel = []
    for crit in groups.values():
        sel.append([p for p in pts if all(tag_matches(tags.get(p["run"], {}).get(k), v)
                                          for k, v in crit.items())])
    sig = [np.array([p["y_std"] for p in s], dtype=float) for s in sel]
    if any(len(s) < 2 or not np.all(np.isfinite(q) & (q > 0)) for s, q in zip(sel, sig)):
        return [], []
    (ma, sa), (mb, sb) = (_weighted_mean(np.array([p["y"] for p in s], float), q)
                          for s, q in zip(sel, sig))
    other, other_std = mb - ma, math.hypot(sa, sb)
    comb = math.hypot(std, other_std)
    agrees = bool(not math.isfinite(comb) or abs(diff - other) <= 1.96 * comb)
    checks = [{"check": "Welch over runs vs inverse-variance weighted means",
               "quantity": f"{quantity} difference", "value": float(diff), "std": float(std),
               "other": float(other), "other_std": float(other_std), "agrees": agrees}]
    warnings = [] if agrees else [
        f"the difference of the group means {format_uncertain(diff, std)} disagrees with that of "
        f"the inverse-variance weighted means {format_uncertain(other, other_std)}: the runs' own "
        "uncertainties differ widely or misstate their scatter"]
    return warnings, checks


# ---------------------------------------------------------------- linearity
@dataclass(eq=False)
class LinearityResult(Result):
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
    significant: bool | None = None
    modes: list = field(default_factory=list)      # every resonance followed
    notes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    def summary(self) -> dict:
        t = self.trend
        sig = self.significant if self.significant is not None else (
            bool(t.significant) if t else False)
        return {"input": self.input, "output": self.output, "against": self.against,
                "points": list(self.points), "freq_mean_hz": self.freq_mean_hz,
                "freq_std_hz": self.freq_std_hz, "slope": t.slope if t else None,
                "slope_ci": list(t.slope_ci) if t else None,
                "p_value": t.p_value if t else None,
                "significant": bool(sig), "statement": self.statement,
                "modes": list(self.modes), "notes": list(self.notes),
                "warnings": list(self.warnings), "checks": []}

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
    """Peak of ``|H(input -> output)|`` for runs at several amplitudes: does it move?

    With a band (``fmin``/``fmax``) the largest ``|H|`` in it is followed. With
    none, every resonance found in every run is followed (:func:`_run_modes`:
    significant ``|H|`` peaks, none on an edge of the band, matched across runs
    within 5 %); the result's ``modes`` holds each one's trend, and the top-level
    ``points``/``slope`` are the mode whose peak moves most significantly,
    judged at ``1 - confidence`` divided by the number of modes (Bonferroni);
    ``notes`` says which was chosen.
    """
    from .spectral import frf

    if len(records) < 2:
        raise DataError(f"linearity needs runs at 2 or more amplitudes, got {len(records)}")
    xs, frfs = [], []
    for rec in records:
        x = rec.tags.get(against)
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise DataError(f"run {rec.id!r}: tag {against!r} = {x!r} is not a number")
        xs.append(float(x))
        frfs.append(frf(rec, input, output, nperseg=nperseg, fmin=fmin, fmax=fmax))
    ids = [rec.id for rec in records]
    band_given = fmin is not None or fmax is not None
    notes, warns = [], []
    tracks = None if band_given else _run_modes(frfs, input, output)
    if not tracks:
        if not band_given:
            warns.append("no resonance found inside the band in every run: the largest |H| "
                         "of each run is followed (it may be a band edge)")
        tracks = [[_largest_peak(h, input, output) for h in frfs]]
    modes = [_mode_trend(tr, xs, ids, against, confidence) for tr in tracks]
    tested = [m for m in modes if m["trend"] is not None]
    level = (1.0 - confidence) / max(len(tested), 1)
    for m in tested:
        m["significant"] = bool(m["trend"].p_value < level)
    chosen = min(tested, key=lambda m: m["trend"].p_value) if tested else modes[0]
    if len(modes) > 1:
        notes.append(
            f"no band given: {len(modes)} resonances followed in every run (near "
            + ", ".join(f"{m['freq_mean_hz']:.4g}" for m in modes)
            + f" Hz); the one near {chosen['freq_mean_hz']:.4g} Hz, whose peak moves most "
            f"significantly, is reported (significance at {level:.3g} = "
            f"{1 - confidence:g} / {len(tested)} modes)")
    pts, t = chosen["points"], chosen["trend"]
    f = np.array([p["peak_freq_hz"] for p in pts])
    mean, std = float(f.mean()), float(f.std(ddof=1))
    significant = bool(chosen.get("significant", False))
    span = f"{min(xs):g} to {max(xs):g}"
    if t is not None and significant:
        statement = (f"the peak near {mean:.4g} Hz moves with {against} ({t.slope:.3g} Hz per "
                     f"unit, {f[np.argmin(xs)]:.4g} -> {f[np.argmax(xs)]:.4g} Hz, "
                     f"p = {t.p_value:.2g}): the response is amplitude dependent")
    elif t is not None:
        statement = (f"the peak stays at {mean:.4g} Hz (std {std:.2g} Hz) for {against} {span}: "
                     f"no significant amplitude dependence (p = {t.p_value:.2g})")
    else:
        statement = (f"the peak is at {mean:.4g} Hz (std {std:.2g} Hz) for {against} {span} "
                     "(too few amplitudes for a trend test)")
    edge = [p["run"] for p in pts if p.get("at_edge")]
    if edge:
        warns.append(f"the peak followed is on an edge of the band in run(s) {', '.join(edge)}: "
                     "not a resonance there; give band = [fmin, fmax] around the mode")
    res = LinearityResult(input, output, against, pts, frfs, mean, std, t, statement)
    res.significant = significant
    res.modes = [{"freq_mean_hz": m["freq_mean_hz"], "points": m["points"],
                  "slope": m["trend"].slope if m["trend"] else None,
                  "p_value": m["trend"].p_value if m["trend"] else None,
                  "significant": bool(m.get("significant", False))} for m in modes]
    res.notes, res.warnings = notes, warns
    return res


def _largest_peak(h: Any, input: str, output: str) -> dict:
    from .peaks import interpolate_peak
    from .spectral import frf_peak

    mag = np.abs(h.pair(output, input))
    k = int(np.argmax(mag[1:])) + 1 if mag.size > 2 else int(np.argmax(mag))
    fk, mk = interpolate_peak(h.freq, mag, k)
    return {"peak_freq_hz": fk, "peak_mag": mk,
            "at_edge": frf_peak(h.freq, mag)["at_edge"]}


def _run_modes(frfs: Sequence[Any], input: str, output: str, rel_tol: float = 0.05
               ) -> list[list[dict]]:
    """The resonances of ``|H|`` found in every run, one list of peaks per mode.

    Per run: the significant peaks of ``|H|^2`` (:func:`sysid.estimate.peaks.spectral_peaks`)
    whose half-power points lie inside the band (not an edge); a mode is a group
    of peaks within ``rel_tol`` of each other holding one peak of every run.
    """
    from .peaks import PEAK_ALPHA, spectral_peaks
    from .spectral import EDGE_FALL

    per_run = []
    for h in frfs:
        mag = np.abs(h.pair(output, input))
        found = spectral_peaks(h.freq, mag ** 2, count=12, alpha=PEAK_ALPHA, n_averages=1.0)
        keep = []
        for fk, v in zip(found["freq_hz"], found["value"]):
            k = int(np.argmin(np.abs(h.freq - fk)))
            low = mag < EDGE_FALL * np.sqrt(v)
            if low[:k].any() and low[k + 1:].any():
                keep.append({"peak_freq_hz": float(fk), "peak_mag": float(np.sqrt(v)),
                             "at_edge": False})
        per_run.append(keep)
    if not per_run[0]:
        return []
    tracks = []
    for ref in per_run[0]:
        tr = [ref]
        for pk in per_run[1:]:
            near = [p for p in pk if abs(p["peak_freq_hz"] / ref["peak_freq_hz"] - 1) <= rel_tol]
            if not near:
                break
            tr.append(max(near, key=lambda p: p["peak_mag"]))
        if len(tr) == len(per_run):
            tracks.append(tr)
    return tracks


def _mode_trend(track: list[dict], xs: list[float], ids: list[str], against: str,
                confidence: float) -> dict:
    pts = [{"run": r, "x": x, **p} for r, x, p in zip(ids, xs, track)]
    f = np.array([p["peak_freq_hz"] for p in pts])
    t = None
    if len(pts) >= 3 and np.ptp(xs) > 0:
        t = linear_trend(xs, f, None, confidence=confidence, x_name=against,
                         y_name="peak_freq_hz", labels=ids)
    return {"freq_mean_hz": float(f.mean()), "points": pts, "trend": t}
