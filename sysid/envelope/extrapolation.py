"""Flutter onset from per-run modal estimates: damping extrapolation and the flutter margin.

In a wind-tunnel or flight flutter test the runs climb in dynamic pressure
``q``; each gives the frequency and damping of the modes (with their standard
deviations). Before the next, higher ``q`` the question is where a mode's
damping will reach zero, with an interval. Two classical predictors:

* :func:`damping_extrapolation` -- a weighted polynomial fit of the damping
  ratio (or the decay rate ``zeta * omega_n``) of one mode against ``q``,
  extrapolated to its zero. Simple, but a "hump" mode whose damping first
  rises then drops suddenly defeats it.
* :func:`flutter_margin` -- the Zimmerman & Weissenburger (1964) margin ``F``
  of the two coupling modes (:func:`sysid.envelope.margin.margin`), which falls
  smoothly to zero at the flutter point and is quadratic in ``q`` for
  quasi-steady aerodynamics (Price & Lee 1993), so it warns well before the
  damping does.

Both fit a polynomial in ``q`` by weighted least squares (weights
``1/sigma^2``, the covariance scaled by the reduced chi-square when that
exceeds 1), choose its degree by AICc, and take the interval where the
two-sided confidence band of the mean curve crosses zero: with the Student t
quantile (the fit's degrees of freedom) when the covariance was scaled by the
scatter, the normal one when the runs' stds explain the scatter and are
trusted as known. Results are :class:`OnsetPrediction` objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..core import Result, summary_html
from ..errors import DataError, ParameterError
from ..goodness import aicc as quasi_aicc
from .margin import FREQ_KINDS, TWO_PI, margin, margin_std

__all__ = ["OnsetPrediction", "damping_extrapolation", "flutter_margin"]

_DEGREE = {"linear": 1, "quadratic": 2}
_QUANTITIES = ("zeta", "decay_rate")
#: a sigma below this fraction of the median sigma is raised to it, so that one
#: run reporting an implausibly small std cannot dominate the fit
SIGMA_FLOOR = 0.05


@dataclass(eq=False)
class OnsetPrediction(Result):
    """A predicted flutter onset: where a fitted damping-like quantity reaches zero.

    Attributes
    ----------
    method : str
        ``"damping extrapolation"``, ``"flutter margin"`` (or ``"model"``).
    q, q_low, q_high : float
        Predicted onset and its interval at ``confidence``: where the lower and
        the upper confidence band of the fitted curve cross zero. ``q`` is nan
        when no onset is predicted; ``q_high`` is inf when the upper band does
        not cross zero below ``q_max``.
    confidence : float
    found : bool
        False when no onset is predicted; ``note`` says why.
    note : str
        One sentence: the form chosen and why, the weighting, or why no onset.
    mode : str
        The mode concerned (``""`` for the pair of the flutter margin).
    form : str
        ``"linear"`` or ``"quadratic"``.
    points : list of dict
        The data fitted, ``{q, y, y_std}`` (plus ``y_normalised`` for the margin).
    coefficients : list of float
        Of the fitted polynomial in ``q``, ascending powers.
    covariance : list of list of float
        Their covariance (scaled by the reduced chi-square when that exceeds 1).
    quantity : str
        ``"zeta"``, ``"decay_rate"`` (1/s) or ``"flutter_margin"`` ((rad/s)^4).
    q_max : float
        Upper end of the search.
    dof : int
        Degrees of freedom of the fit (points minus coefficients).
    chi2_red : float
        Reduced chi-square of the fit with the given sigmas.
    scaled : bool
        Whether the covariance was scaled by ``chi2_red``.
    aicc : dict
        AICc of every form considered (None where it is undefined).
    band : str
        Which band the interval and :meth:`curve` use.
    normalised_by : float
        For the margin: ``F`` measured at the lowest ``q`` (``y_normalised = y / normalised_by``).
    """

    method: str
    q: float
    q_low: float
    q_high: float
    confidence: float
    found: bool
    note: str
    mode: str = ""
    form: str = "linear"
    points: list = field(default_factory=list)
    coefficients: list = field(default_factory=list)
    covariance: list = field(default_factory=list)
    quantity: str = "zeta"
    q_max: float = math.nan
    dof: int = 0
    chi2_red: float = math.nan
    scaled: bool = False
    aicc: dict = field(default_factory=dict)
    band: str = "confidence band of the mean curve"
    normalised_by: float = math.nan
    quantile: float = math.nan

    def curve(self, q_grid: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fitted curve and its lower and upper band (at ``confidence``) on ``q_grid``."""
        qg = np.asarray(q_grid, dtype=float)
        c = np.asarray(self.coefficients, dtype=float)
        cov = np.asarray(self.covariance, dtype=float)
        if c.size == 0:
            nan = np.full(qg.shape, np.nan)
            return nan, nan.copy(), nan.copy()
        fit, lo, hi = _band(c, cov, self.quantile, qg.ravel())
        return fit.reshape(qg.shape), lo.reshape(qg.shape), hi.reshape(qg.shape)

    def summary(self) -> dict:
        """JSON-ready: the onset and interval (None for nan/inf, with ``q_high_unbounded``),
        method, found, note, form and the fit behind them."""
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {
            "method": self.method, "mode": self.mode, "quantity": self.quantity,
            "found": self.found, "q": num(self.q), "q_low": num(self.q_low),
            "q_high": num(self.q_high), "q_high_unbounded": bool(math.isinf(self.q_high)),
            "confidence": self.confidence, "note": self.note, "form": self.form,
            "band": self.band, "q_max": num(self.q_max), "dof": self.dof,
            "chi2_red": num(self.chi2_red), "scaled": self.scaled,
            "aicc": {k: (num(v) if v is not None else None) for k, v in self.aicc.items()},
            "coefficients": [float(c) for c in self.coefficients],
            "covariance": [[float(v) for v in row] for row in self.covariance],
            "normalised_by": num(self.normalised_by),
            "points": [{k: (num(v) if isinstance(v, float) else v) for k, v in p.items()}
                       for p in self.points],
        }

    def to_pandas(self):
        """The points: q, y, y_std, fitted value and residual."""
        import pandas as pd

        df = pd.DataFrame(self.points)
        if len(df) and self.coefficients:
            df["fitted"] = self.curve(df["q"].to_numpy())[0]
            df["residual"] = df["y"] - df["fitted"]
        df.attrs.update({k: v for k, v in self.summary().items() if k != "points"})
        return df

    def _repr_html_(self) -> str:
        pct = f"{100 * self.confidence:g}%"
        return summary_html(f"Flutter onset ({self.method}{', ' + self.mode if self.mode else ''})", {
            "onset q": self.q if self.found else None, f"{pct} interval": [self.q_low, self.q_high],
            "form": self.form, "quantity": self.quantity, "note": self.note,
        })

    def __repr__(self) -> str:
        if not self.found:
            return f"<OnsetPrediction {self.method}: none ({self.note})>"
        return (f"<OnsetPrediction {self.method}{' ' + self.mode if self.mode else ''}: "
                f"q={self.q:.4g} [{self.q_low:.4g}, {self.q_high:.4g}] "
                f"({100 * self.confidence:g}%, {self.form})>")


# ---------------------------------------------------------------- shared engine

def _array(name: str, v: Any, n: int | None = None) -> np.ndarray:
    a = np.asarray(v, dtype=float).ravel()
    if n is not None and a.size == 1 and n != 1:
        a = np.full(n, float(a[0]))
    if n is not None and a.size != n:
        raise DataError(f"{name} has {a.size} values but q has {n}; one per run is needed")
    return a


def _check_finite(q: np.ndarray, named: Sequence[tuple[str, np.ndarray]]) -> None:
    for name, a in named:
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            i = int(bad[0])
            raise DataError(f"{name} is not finite at point {i} (q={q[i]:g}); "
                            "drop the runs without an estimate before predicting")


def _check_options(confidence: float, forms: Sequence[str], q_max: float | None,
                   q_top: float) -> tuple[tuple[str, ...], float]:
    if not (isinstance(confidence, (int, float)) and 0 < confidence < 1):
        raise ParameterError(f"confidence must be in (0, 1), got {confidence!r}")
    if isinstance(forms, str):
        forms = (forms,)
    forms = tuple(forms)
    if not forms or any(f not in _DEGREE for f in forms) or len(set(forms)) != len(forms):
        raise ParameterError(f"forms must be distinct names from {tuple(_DEGREE)}, got {forms!r}")
    qm = 3.0 * q_top if q_max is None else float(q_max)
    if not math.isfinite(qm) or qm <= q_top:
        raise ParameterError(f"q_max must be above the highest measured q ({q_top:g}), got {q_max!r}")
    return forms, qm


def _tolerance(v: Any) -> float:
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
        raise ParameterError(f"aicc_tolerance must be a number >= 0, got {v!r}")
    return float(v)


def _floor(sigma: np.ndarray) -> tuple[np.ndarray, int]:
    floor = SIGMA_FLOOR * float(np.median(sigma))
    return np.maximum(sigma, floor), int(np.count_nonzero(sigma < floor))


@dataclass
class _Fit:
    form: str
    coef: np.ndarray      # ascending powers of q (raw units)
    cov: np.ndarray
    chi2: float
    dof: int
    chi2_red: float
    scaled: bool


def _wls(q: np.ndarray, y: np.ndarray, sigma: np.ndarray, form: str, known_sigma: bool) -> _Fit:
    p = _DEGREE[form] + 1
    s = float(np.max(np.abs(q))) or 1.0        # fit in q/s for conditioning
    X = np.vander(q / s, p, increasing=True)
    w = 1.0 / sigma
    cs, *_ = np.linalg.lstsq(X * w[:, None], y * w, rcond=None)
    r = (y - X @ cs) * w
    chi2 = float(r @ r)
    dof = q.size - p
    A = (X * w[:, None])
    cov_s = np.linalg.pinv(A.T @ A)
    chi2_red = chi2 / dof if dof > 0 else math.nan
    scaled = bool((not known_sigma) or (dof > 0 and chi2_red > 1.0))
    if scaled and dof > 0:
        cov_s = cov_s * chi2_red
    D = np.diag(s ** -np.arange(p, dtype=float))
    return _Fit(form, D @ cs, D @ cov_s @ D, chi2, dof, chi2_red, scaled)


def _quantile(confidence: float, fit: _Fit) -> float:
    """Two-sided band quantile: Student t with the fit's dof where the scale
    comes from the residuals; the normal one where the given stds are trusted."""
    from scipy import stats

    if fit.scaled:
        return float(stats.t.ppf(0.5 + confidence / 2, max(fit.dof, 1)))
    return float(stats.norm.ppf(0.5 + confidence / 2))


def _choose(q: np.ndarray, y: np.ndarray, sigma: np.ndarray, forms: tuple[str, ...],
            n_distinct: int, known_sigma: bool, what: str,
            tolerance: float) -> tuple[_Fit, dict, str]:
    """Fit the forms allowed by the data and pick one by AICc; say which and why."""
    need = {"linear": 3, "quadratic": 4}
    allowed = [f for f in forms if n_distinct >= need[f]]
    if not allowed:
        f0 = min(forms, key=lambda f: need[f])
        raise DataError(f"{what} needs at least {need[f0]} distinct q values for the {f0} form "
                        f"(4 for the quadratic), got {n_distinct}")
    fits = {f: _wls(q, y, sigma, f, known_sigma) for f in allowed}
    if len(allowed) == 1:
        f = allowed[0]
        why = (f"{f} fit (the only form offered)" if len(forms) == 1 else
               f"{f} fit (the only form {n_distinct} distinct q allow)")
        return fits[f], {f: None}, why
    # overdispersion of the largest model (Burnham & Anderson's c-hat) tempers the chi2
    big = max(allowed, key=lambda f: _DEGREE[f])
    c_hat = max(1.0, fits[big].chi2_red) if known_sigma and fits[big].dof > 0 else 1.0
    if not known_sigma:
        c_hat = fits[big].chi2_red if fits[big].dof > 0 and fits[big].chi2_red > 0 else 1.0
    aicc = {f: quasi_aicc(fits[f].chi2, _DEGREE[f] + 1, q.size, c_hat) for f in allowed}
    defined = {f: a for f, a in aicc.items() if a is not None}
    if not defined:
        f = allowed[0]
        return fits[f], aicc, f"{f} fit (preferred; AICc undefined with {q.size} points)"
    best = min(defined, key=defined.get)
    first = allowed[0]
    if first not in defined and tolerance > 0:
        return fits[first], aicc, (f"{first} fit (the preferred form; its AICc is undefined with "
                                   f"{q.size} points, so nothing rejects it)")
    chosen = (first if first in defined and defined[first] <= defined[best] + tolerance
              else best)
    others = ", ".join(f"{f} {a:.1f}" if a is not None else f"{f} undefined ({q.size} points)"
                       for f, a in aicc.items() if f != chosen)
    if chosen == allowed[0] and chosen != best:
        why = (f"{chosen} fit (preferred form, kept as its AICc {defined[chosen]:.1f} is within "
               f"{tolerance:g} of the best; {others})")
    else:
        why = f"{chosen} fit (lowest AICc {defined[chosen]:.1f} against {others})"
        if chosen != first and tolerance > 0:
            why = why[:-1] + f", more than {tolerance:g} below the preferred {first})"
    return fits[chosen], aicc, why


def _poly_roots(c: np.ndarray) -> np.ndarray:
    c = np.trim_zeros(np.asarray(c, dtype=float), "b")
    if c.size < 2:
        return np.array([])
    r = np.roots(c[::-1])
    # real roots, the tolerance relative to the root (no unit of q enters)
    r = r[np.abs(r.imag) <= 1e-9 * np.abs(r)].real
    return np.sort(r)


def _band(c: np.ndarray, cov: np.ndarray, k: float, qg: np.ndarray):
    X = np.vander(qg, c.size, increasing=True)
    fit = X @ c
    half = k * np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", X, cov, X), 0.0))
    return fit, fit - half, fit + half


def _interval(c: np.ndarray, cov: np.ndarray, k: float, q_hat: float,
              q_max: float) -> tuple[float, float]:
    """Nearest zero of the lower band below ``q_hat`` and of the upper band above it."""
    from scipy.optimize import brentq

    def lower(x: float) -> float:
        return float(_band(c, cov, k, np.array([x]))[1][0])

    def upper(x: float) -> float:
        return float(_band(c, cov, k, np.array([x]))[2][0])

    g = np.linspace(0.0, q_hat, 2001)
    lo = _band(c, cov, k, g)[1]
    pos = np.flatnonzero(lo >= 0)
    if not pos.size:
        q_low = 0.0
    elif pos[-1] == g.size - 1:
        q_low = q_hat
    else:
        i = int(pos[-1])
        q_low = brentq(lower, g[i], g[i + 1], xtol=1e-12 * q_hat)
    g = np.linspace(q_hat, q_max, 4001)
    up = _band(c, cov, k, g)[2]
    neg = np.flatnonzero(up <= 0)
    if not neg.size:
        q_high = math.inf
    elif neg[0] == 0:
        q_high = q_hat
    else:
        i = int(neg[0])
        q_high = brentq(upper, g[i - 1], g[i], xtol=1e-12 * q_hat)
    return float(q_low), float(q_high)


def _predict(q: np.ndarray, y: np.ndarray, sigma: np.ndarray, *, method: str, mode: str,
             quantity: str, confidence: float, forms: tuple[str, ...], q_max: float,
             known_sigma: bool, what: str, note_weights: str, falling_word: str,
             points: list, tolerance: float, normalised_by: float = math.nan) -> OnsetPrediction:
    from scipy import stats

    n_distinct = int(np.unique(q).size)
    fit, aicc, why = _choose(q, y, sigma, forms, n_distinct, known_sigma, what, tolerance)
    if known_sigma:
        weight_note = (f"covariance scaled by the reduced chi-square {fit.chi2_red:.2f} "
                       "(scatter beyond the stds)" if fit.scaled else
                       f"stds explain the scatter (reduced chi-square {fit.chi2_red:.2f}), covariance not scaled")
    else:
        weight_note = "no stds given: unweighted, covariance from the residual scatter"
    if note_weights:
        weight_note = f"{note_weights}; {weight_note}"
    q_top = float(q.max())
    c = fit.coef
    dc = np.polynomial.polynomial.polyder(c)
    slope = float(np.polynomial.polynomial.polyval(q_top, dc)) if dc.size else 0.0
    base = dict(method=method, mode=mode, form=fit.form, points=points, quantity=quantity,
                coefficients=[float(v) for v in c], covariance=fit.cov.tolist(),
                confidence=confidence, q_max=q_max, dof=fit.dof, chi2_red=fit.chi2_red,
                scaled=fit.scaled, aicc=aicc, normalised_by=normalised_by,
                quantile=_quantile(confidence, fit))

    def none(note: str) -> OnsetPrediction:
        return OnsetPrediction(q=math.nan, q_low=math.nan, q_high=math.nan, found=False,
                               note=note, **base)

    if slope >= 0:
        return none(f"{falling_word} rises with q (slope {slope:.3g} at q={q_top:g}): "
                    f"no onset predicted; {why}")
    roots = _poly_roots(c)
    ahead = roots[(roots > q_top) & (roots <= q_max)]
    already = float(np.polynomial.polynomial.polyval(q_top, c)) <= 0
    if already and roots[roots <= q_top].size:
        ahead = roots[roots <= q_top][-1:]
    if not ahead.size:
        if fit.form == "quadratic" and c[2] > 0:
            q_turn = -c[1] / (2 * c[2])
            reason = (f"the fitted quadratic turns up at q={q_turn:.4g} before reaching zero")
        else:
            reason = f"the fitted curve does not reach zero by q_max={q_max:g}"
        return none(f"{falling_word} falls at q={q_top:g} (slope {slope:.3g}) but {reason}: "
                    f"no onset predicted; {why}")
    q_hat = float(ahead[0])
    q_low, q_high = _interval(c, fit.cov, base["quantile"], q_hat, q_max)
    dist = f"Student t, {fit.dof} dof" if fit.scaled else "normal: the stds are trusted"
    dof_note = (f"{100 * confidence:g}% interval where the confidence band of the mean curve "
                f"({dist}) crosses zero")
    note = f"{why}; {weight_note}; {dof_note}"
    if already:
        note += f"; the fit is already at or below zero at the highest measured q={q_top:g}"
    elif q_low < q_top:
        note += f"; the lower band already reaches zero at q={q_low:.4g}, within the measured range"
    return OnsetPrediction(q=q_hat, q_low=q_low, q_high=q_high, found=True, note=note, **base)


# ---------------------------------------------------------------- the predictors

def damping_extrapolation(
    q: Any,
    zeta: Any,
    zeta_std: Any,
    freq_hz: Any = None,
    *,
    mode: str = "",
    quantity: str = "zeta",
    confidence: float = 0.9,
    forms: Sequence[str] = ("linear", "quadratic"),
    q_max: float | None = None,
    freq_std_hz: Any = None,
    aicc_tolerance: float = 0.0,
) -> OnsetPrediction:
    """Flutter onset of one mode by extrapolating its damping to zero.

    A weighted least-squares polynomial in ``q`` (weights ``1/sigma^2``, each
    sigma floored at 5% of their median) is fitted to the damping ratio or the
    decay rate ``zeta * 2 pi f``. When the reduced chi-square exceeds 1 the
    covariance is scaled by it. Among ``forms`` the one of lowest AICc is
    taken (the chi-square divided by the overdispersion of the largest form,
    Burnham & Anderson's QAICc; the first form offered is kept while within
    ``aicc_tolerance`` of the best); the quadratic needs 4 distinct ``q`` and
    an AICc ``n > k + 1`` points. The onset is the first zero of the curve
    above the highest measured ``q``; the interval is where the two-sided
    confidence band of the mean curve crosses zero (Student t with the fit's
    degrees of freedom when the covariance was scaled, normal otherwise).

    Parameters
    ----------
    q : array_like
        Dynamic pressure of each run (any unit; the result is in the same).
    zeta, zeta_std : array_like
        Damping ratio of the mode and its standard deviation, per run.
    freq_hz : array_like, optional
        Natural frequency per run; needed for ``quantity="decay_rate"``.
    mode : str
        Name of the mode, carried to the result.
    quantity : {"zeta", "decay_rate"}
    confidence : float
        Level of the interval (default 0.9).
    forms : sequence of {"linear", "quadratic"}
        Candidate forms, preferred first.
    q_max : float, optional
        End of the search for a zero (default 3x the highest ``q``).
    freq_std_hz : array_like, optional
        Std of ``freq_hz``, folded into the decay rate's std.
    aicc_tolerance : float
        How far (in AICc) the first form may trail the best and still be
        kept; 0 (default) takes the lowest AICc.

    Returns
    -------
    OnsetPrediction
        ``found=False`` (with the reason in ``note``) when the fitted damping
        does not fall at the highest ``q`` or does not reach zero by ``q_max``.

    Raises
    ------
    DataError
        Fewer than 3 distinct ``q`` (4 for the quadratic), a NaN, or a std
        that is not positive.
    ParameterError
        A bad ``quantity``, ``forms``, ``confidence`` or ``q_max``.

    Examples
    --------
    >>> q = [1.0, 2.0, 3.0, 4.0, 5.0]
    >>> p = damping_extrapolation(q, [0.045, 0.040, 0.035, 0.030, 0.025], [0.001] * 5)
    >>> round(p.q, 3), p.form
    (10.0, 'linear')
    """
    if quantity not in _QUANTITIES:
        raise ParameterError(f"quantity must be one of {_QUANTITIES}, got {quantity!r}")
    qa = _array("q", q)
    n = qa.size
    z = _array("zeta", zeta, n)
    zs = _array("zeta_std", zeta_std, n)
    named = [("q", qa), ("zeta", z), ("zeta_std", zs)]
    if quantity == "decay_rate":
        if freq_hz is None:
            raise ParameterError('quantity="decay_rate" needs freq_hz (one per run)')
        f = _array("freq_hz", freq_hz, n)
        fs = np.zeros(n) if freq_std_hz is None else _array("freq_std_hz", freq_std_hz, n)
        named += [("freq_hz", f), ("freq_std_hz", fs)]
    _check_finite(qa, named)
    bad = np.flatnonzero(zs <= 0)
    if bad.size:
        i = int(bad[0])
        raise DataError(f"zeta_std must be positive, got {zs[i]:g} at point {i} (q={qa[i]:g})")
    if quantity == "decay_rate":
        bad = np.flatnonzero(f <= 0)
        if bad.size:
            i = int(bad[0])
            raise DataError(f"freq_hz must be positive, got {f[i]:g} at point {i} (q={qa[i]:g})")
        y = z * TWO_PI * f
        sig = TWO_PI * np.hypot(f * zs, z * fs)
    else:
        y, sig = z, zs
    forms_t, qm = _check_options(confidence, forms, q_max, float(qa.max()))
    sig, n_floored = _floor(sig)
    points = [{"q": float(a), "y": float(b), "y_std": float(s)} for a, b, s in zip(qa, y, sig)]
    floored = f"{n_floored} std(s) raised to 5% of the median" if n_floored else ""
    return _predict(qa, y, sig, method="damping extrapolation", mode=mode, quantity=quantity,
                    confidence=confidence, forms=forms_t, q_max=qm, known_sigma=True,
                    what="damping extrapolation", note_weights=floored,
                    falling_word="damping" if quantity == "zeta" else "decay rate",
                    points=points, tolerance=_tolerance(aicc_tolerance))


def flutter_margin(
    q: Any,
    freq1_hz: Any,
    zeta1: Any,
    freq2_hz: Any,
    zeta2: Any,
    *,
    freq1_std_hz: Any = None,
    zeta1_std: Any = None,
    freq2_std_hz: Any = None,
    zeta2_std: Any = None,
    confidence: float = 0.9,
    forms: Sequence[str] = ("quadratic", "linear"),
    q_max: float | None = None,
    freq_kind: str = "natural",
    aicc_tolerance: float = 10.0,
) -> OnsetPrediction:
    """Flutter onset of a mode pair from the Zimmerman-Weissenburger margin.

    ``F`` (:func:`margin`) is computed per run, its std by the delta method
    from the four stds, and a polynomial in ``q`` is fitted with weights
    ``1/sigma_F^2`` (the covariance scaled by the reduced chi-square when it
    exceeds 1). For quasi-steady aerodynamics ``F`` is quadratic in ``q``
    (Price & Lee 1993), so the first form (quadratic by default) is kept
    unless another's AICc is lower by more than ``aicc_tolerance`` (10:
    "essentially no support" for it, Burnham & Anderson), or its AICc is
    undefined with 4 points (nothing rejects it then). The onset is the first zero
    above the highest measured ``q``; the interval where the confidence band of
    the mean curve crosses zero.

    Parameters
    ----------
    q : array_like
        Dynamic pressure of each run.
    freq1_hz, zeta1, freq2_hz, zeta2 : array_like
        Frequency (Hz) and damping ratio of the two coupling modes, per run.
    freq1_std_hz, zeta1_std, freq2_std_hz, zeta2_std : array_like, optional
        Their standard deviations (missing ones count as exact). With none at
        all the fit is unweighted and its covariance comes from the scatter.
    confidence : float
        Level of the interval (default 0.9).
    forms : sequence of {"quadratic", "linear"}
        Candidate forms, preferred first.
    q_max : float, optional
        End of the search (default 3x the highest ``q``).
    freq_kind : {"natural", "damped"}
        What the frequencies are (see :func:`margin`).
    aicc_tolerance : float
        How far (in AICc) the first form may trail the best and still be kept.

    Returns
    -------
    OnsetPrediction
        ``quantity="flutter_margin"``; ``points`` carry ``y_normalised``,
        ``F`` over its value at the lowest ``q`` (``normalised_by``).

    Raises
    ------
    DataError
        Fewer than 3 distinct ``q`` (4 for the quadratic), a NaN, a negative
        std, or a margin that cannot be computed.
    ParameterError
        Bad ``forms``, ``confidence``, ``q_max`` or ``freq_kind``.
    """
    if freq_kind not in FREQ_KINDS:
        raise ParameterError(f"freq_kind must be one of {FREQ_KINDS}, got {freq_kind!r}")
    qa = _array("q", q)
    n = qa.size
    vals = {name: _array(name, v, n) for name, v in
            (("freq1_hz", freq1_hz), ("zeta1", zeta1), ("freq2_hz", freq2_hz), ("zeta2", zeta2))}
    given = {name: v for name, v in (("freq1_std_hz", freq1_std_hz), ("zeta1_std", zeta1_std),
                                     ("freq2_std_hz", freq2_std_hz), ("zeta2_std", zeta2_std))
             if v is not None}
    stds = {name: _array(name, v, n) for name, v in given.items()}
    _check_finite(qa, [("q", qa), *vals.items(), *stds.items()])
    for name, s in stds.items():
        bad = np.flatnonzero(s < 0)
        if bad.size:
            i = int(bad[0])
            raise DataError(f"{name} must not be negative, got {s[i]:g} at point {i} (q={qa[i]:g})")
    for name in ("freq1_hz", "freq2_hz"):
        bad = np.flatnonzero(vals[name] <= 0)
        if bad.size:
            i = int(bad[0])
            raise DataError(f"{name} must be positive, got {vals[name][i]:g} at point {i} (q={qa[i]:g})")
    forms_t, qm = _check_options(confidence, forms, q_max, float(qa.max()))
    f1, z1, f2, z2 = (vals[k] for k in ("freq1_hz", "zeta1", "freq2_hz", "zeta2"))
    F = np.asarray(margin(f1, z1, f2, z2, freq_kind=freq_kind), dtype=float)
    bad = np.flatnonzero(~np.isfinite(F))
    if bad.size:
        i = int(bad[0])
        raise DataError(f"the flutter margin is undefined at point {i} (q={qa[i]:g}): "
                        "zeta1 + zeta2 must not be zero")
    zero = np.zeros(n)
    known = bool(stds)
    if known:
        sF = margin_std(f1, z1, f2, z2, *(stds.get(k, zero) for k in
                                          ("freq1_std_hz", "zeta1_std", "freq2_std_hz",
                                           "zeta2_std")), freq_kind)
        if not np.any(sF > 0):
            raise DataError("the given stds are all zero; positive stds are needed to weight "
                            "the margin (or give none for an unweighted fit)")
        sF, n_floored = _floor(sF)
        floored = f"{n_floored} std(s) raised to 5% of the median" if n_floored else ""
    else:
        sF, floored = np.ones(n), ""
    order = np.argsort(qa, kind="stable")
    ref = float(F[order[0]])
    points = [{"q": float(a), "y": float(b), "y_std": float(s) if known else math.nan,
               "y_normalised": float(b / ref) if ref else math.nan}
              for a, b, s in zip(qa, F, sF)]
    return _predict(qa, F, sF, method="flutter margin", mode="", quantity="flutter_margin",
                    confidence=confidence, forms=forms_t, q_max=qm, known_sigma=known,
                    what="flutter margin", note_weights=floored, falling_word="the flutter margin",
                    points=points, tolerance=_tolerance(aicc_tolerance), normalised_by=ref)
