"""Goodness of fit: the one normalised-fit rule every estimator, fitter and validator reports."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["fit_percent"]


def fit_percent(model: np.ndarray, reference: np.ndarray) -> float:
    """``100 (1 - ||reference - model|| / ||reference - mean(reference)||)``.

    The normalised root-mean-square fit of MATLAB's ``compare`` / ``tfest``:
    100 is a perfect fit, 0 no better than the mean of ``reference``. Works
    on real time histories and on complex FRFs alike.

    Parameters
    ----------
    model : array_like
        Simulated output or model FRF.
    reference : array_like
        Measured output or FRF, same shape.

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
    den = np.linalg.norm(reference - reference.mean())
    if den == 0:
        return math.nan
    return float(100.0 * (1.0 - np.linalg.norm(reference - np.asarray(model)) / den))
