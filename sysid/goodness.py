"""Goodness of fit: the one normalised-fit rule every estimator, fitter and validator reports."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["fit_percent"]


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
