"""Goodness of fit: the one normalised-fit rule every estimator, fitter and validator reports,
and the one model-choice criterion (AICc) of the fits that choose a polynomial degree."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["fit_percent", "aicc"]


def fit_percent(model: np.ndarray, reference: np.ndarray, about: str = "mean") -> float:
    """``100 (1 - ||reference - model|| / ||reference - mean(reference)||)``.

    The normalised root-mean-square fit of MATLAB's ``compare`` / ``tfest``:
    100 is a perfect fit, 0 no better than the mean of ``reference``. Works
    on real time histories and on complex FRFs alike. With ``about="zero"``
    the norm of ``reference`` itself is the scale (``1 - ||r - m|| / ||r||``): the
    relative error of FRFs pooled over runs whose mean means nothing.

    Parameters
    ----------
    model : array_like
        Simulated output or model FRF.
    reference : array_like
        Measured output or FRF, same shape.
    about : {"mean", "zero"}
        What the misfit is measured against (default: MATLAB's, the mean).

    Returns
    -------
    float
        Percent; NaN when ``reference`` is constant.

    Examples
    --------
    >>> fit_percent([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    100.0
    """
    reference = np.asarray(reference)
    if about not in ("mean", "zero"):
        from .errors import ParameterError

        raise ParameterError(f"invalid about {about!r}: expected 'mean' or 'zero'")
    den = np.linalg.norm(reference - reference.mean() if about == "mean" else reference)
    if den == 0:
        return math.nan
    return float(100.0 * (1.0 - np.linalg.norm(reference - np.asarray(model)) / den))


def aicc(chi2: float, k: int, n: int, c_hat: float = 1.0) -> float | None:
    """Small-sample corrected Akaike criterion of a weighted least-squares fit.

    ``chi2 / c_hat + 2k + 2k(k+1)/(n-k-1)``: with ``c_hat`` the overdispersion
    of the largest model considered (Burnham & Anderson's quasi-AICc; 1 where
    the weights are trusted), so that fits of one data set with ``k``
    coefficients each are ranked by it, the lowest preferred.

    Parameters
    ----------
    chi2 : float
        Weighted residual sum of squares.
    k : int
        Number of fitted coefficients.
    n : int
        Number of points.
    c_hat : float
        Variance inflation the chi-square is divided by.

    Returns
    -------
    float or None
        None where it is undefined (``n <= k + 1``).

    Examples
    --------
    >>> aicc(4.0, 2, 6)
    12.0
    """
    if n - k - 1 <= 0:
        return None
    return chi2 / c_hat + 2 * k + 2 * k * (k + 1) / (n - k - 1)
