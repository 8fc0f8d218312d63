"""Damping and frequency across runs: tables against a tag, linear trends, Welch's t-test.

The runs of a campaign differ in one condition at a time (dynamic pressure
``q_frac``, excitation amplitude, configuration). These functions answer the
two questions asked of such a series:

* does damping (or frequency) change with a numeric tag? -- :func:`linear_trend`
  (weighted by ``1/sigma^2`` where the runs carry uncertainties), slope with
  its confidence interval and the p-value of "slope = 0";
* do two configurations differ? -- :func:`welch_test`, Welch's unequal-variance
  two-sample t-test (``scipy.stats.ttest_ind(equal_var=False)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..core import summary_html
from ..errors import DataError, ParameterError

__all__ = [
    "TrendResult",
    "WelchResult",
    "runs_table",
    "linear_trend",
    "trend",
    "welch_test",
    "compare_configurations",
]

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
class TrendResult:
    """Straight-line trend ``y = intercept + slope * x`` with its uncertainty.

    Attributes
    ----------
    slope, intercept : float
    slope_std, intercept_std : float
        Standard errors (scaled by the reduced chi-square, so they reflect the
        actual scatter even when the given sigmas are off by a factor).
    slope_ci, intercept_ci : tuple of float
        Confidence intervals at ``confidence`` (Student t, ``n - 2`` dof).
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

    def summary(self) -> dict:
        """JSON-ready summary: the line, its uncertainty and significance, and ``points``."""
        return {
            "x": self.x_name, "y": self.y_name, "slope": self.slope, "intercept": self.intercept,
            "slope_std": self.slope_std, "intercept_std": self.intercept_std,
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
            "slope": f"{self.slope:.4g} ± {self.slope_std:.2g}",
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
    w = 1.0 / ss**2 if weighted else np.ones_like(xs)
    X = np.column_stack([np.ones_like(xs), xs])
    XtW = X.T * w
    cov_u = np.linalg.inv(XtW @ X)
    beta = cov_u @ (XtW @ ys)
    resid = ys - X @ beta
    dof = xs.size - 2
    chi2 = float(np.sum(w * resid**2))
    cov = cov_u * (chi2 / dof if dof > 0 else np.nan)
    se = np.sqrt(np.diag(cov))
    tcrit = float(stats.t.ppf(0.5 + confidence / 2.0, dof)) if dof > 0 else np.nan
    tstat = beta[1] / se[1] if se[1] > 0 else np.inf * np.sign(beta[1])
    p = float(2.0 * stats.t.sf(abs(tstat), dof)) if dof > 0 else float("nan")
    grid = np.linspace(xs.min(), xs.max(), 50)
    G = np.column_stack([np.ones_like(grid), grid])
    line = G @ beta
    half = tcrit * np.sqrt(np.einsum("ij,jk,ik->i", G, cov, G))
    return TrendResult(
        slope=float(beta[1]), intercept=float(beta[0]), slope_std=float(se[1]),
        intercept_std=float(se[0]),
        slope_ci=(float(beta[1] - tcrit * se[1]), float(beta[1] + tcrit * se[1])),
        intercept_ci=(float(beta[0] - tcrit * se[0]), float(beta[0] + tcrit * se[0])),
        p_value=p, significant=bool(p < 1.0 - confidence), n=int(xs.size),
        confidence=float(confidence), x=xs, y=ys, sigma=ss, x_name=x_name, y_name=y_name,
        weighted=weighted, line_x=grid, line_y=line, band_lower=line - half,
        band_upper=line + half,
        labels=[str(l) for l, k in zip(labels, ok) if k] if labels is not None else [],
    )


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
class WelchResult:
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
            "significant": self.significant,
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
            f"mean {a}": f"{self.mean_a:.4g} ± {self.sem_a:.2g} (n = {self.n_a})",
            f"mean {b}": f"{self.mean_b:.4g} ± {self.sem_b:.2g} (n = {self.n_b})",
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
        Repeat estimates in each configuration (at least 2 each).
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
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    for lab, v in zip(labels, (a, b)):
        if v.size < 2:
            raise DataError(f"group {lab!r} has {v.size} finite {quantity} values; "
                            f"Welch's t-test needs at least 2 per group")
    res = stats.ttest_ind(b, a, equal_var=False)
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    se = math.sqrt(va + vb)
    dof = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1)) if se > 0 else float("nan")
    diff = float(b.mean() - a.mean())
    tcrit = float(stats.t.ppf(1 - alpha / 2, dof)) if np.isfinite(dof) else float("nan")
    p = float(res.pvalue)
    return WelchResult(
        labels=(str(labels[0]), str(labels[1])), mean_a=float(a.mean()), mean_b=float(b.mean()),
        std_a=float(a.std(ddof=1)), std_b=float(b.std(ddof=1)), n_a=int(a.size), n_b=int(b.size),
        difference=diff, difference_ci=(diff - tcrit * se, diff + tcrit * se),
        t=float(res.statistic), dof=float(dof), p_value=p, alpha=float(alpha),
        significant=bool(p < alpha), a=a, b=b, quantity=quantity,
    )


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
