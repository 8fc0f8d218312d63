"""The Zimmerman-Weissenburger flutter margin of two coupled modes.

``F`` (:func:`margin`) is the Routh stability parameter of the quartic whose
roots are the two modes' eigenvalues: positive while both are damped, zero at
the flutter point (Zimmerman & Weissenburger 1964), and quadratic in the
dynamic pressure for quasi-steady aerodynamics (Price & Lee 1993).
:func:`margin_std` propagates the modes' standard deviations to it. The onset
predicted from ``F`` against ``q`` is :func:`sysid.envelope.extrapolation.flutter_margin`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ParameterError

__all__ = ["margin", "margin_std", "FREQ_KINDS"]

TWO_PI = 2.0 * math.pi
#: what a mode's frequency is: natural (``|lambda| / 2 pi``) or damped (``Im lambda / 2 pi``)
FREQ_KINDS = ("natural", "damped")


def _beta_omega(freq_hz: Any, zeta: Any, freq_kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Decay rate beta and damped frequency omega (rad/s) of the eigenvalue -beta +/- j omega."""
    f = np.asarray(freq_hz, dtype=float)
    z = np.asarray(zeta, dtype=float)
    if freq_kind == "natural":
        wn = TWO_PI * f
        return z * wn, wn * np.sqrt(np.maximum(1.0 - z * z, 0.0))
    wd = TWO_PI * f
    return z * wd / np.sqrt(np.maximum(1.0 - z * z, 1e-300)), wd


def margin(freq1_hz: Any, zeta1: Any, freq2_hz: Any, zeta2: Any, *,
           freq_kind: str = "natural") -> Any:
    """Zimmerman & Weissenburger flutter margin ``F`` of two modes (vectorised).

    With the modes' eigenvalues ``-beta_i +/- j omega_i`` (``beta = zeta
    omega_n``, ``omega = omega_n sqrt(1 - zeta^2)``)::

        F = [(w2^2 - w1^2)/2 + (b2^2 - b1^2)/2]^2
            + 4 b1 b2 [(w2^2 + w1^2)/2 + 2 ((b2 + b1)/2)^2]
            - [((b2 - b1)/(b2 + b1)) (w2^2 - w1^2)/2 + 2 ((b2 + b1)/2)^2]^2

    which is the Routh stability parameter of the quartic
    ``s^4 + A3 s^3 + A2 s^2 + A1 s + A0`` with those roots,
    ``F = -(A1/A3)^2 + A2 (A1/A3) - A0``: positive while both modes are damped,
    zero when a pair of roots sits on the imaginary axis (flutter).

    Parameters
    ----------
    freq1_hz, zeta1, freq2_hz, zeta2 : array_like
        Frequency (Hz) and damping ratio of the two modes.
    freq_kind : {"natural", "damped"}
        Whether the frequencies are natural (``|lambda| / 2 pi``, as pole
        estimators give) or damped (``Im lambda / 2 pi``, as a decay fit gives).

    Returns
    -------
    float or ndarray
        ``F`` in (rad/s)^4; nan where ``beta1 + beta2 == 0``.

    Examples
    --------
    >>> round(float(margin(2.0, 0.0, 3.0, 0.02)), 9)    # an undamped mode: on the boundary
    0.0
    >>> bool(margin(2.0, 0.03, 3.0, 0.02) > 0)
    True
    """
    if freq_kind not in FREQ_KINDS:
        raise ParameterError(f"freq_kind must be one of {FREQ_KINDS}, got {freq_kind!r}")
    b1, w1 = _beta_omega(freq1_hz, zeta1, freq_kind)
    b2, w2 = _beta_omega(freq2_hz, zeta2, freq_kind)
    s = b1 + b2
    with np.errstate(divide="ignore", invalid="ignore"):
        half_diff = (w2 * w2 - w1 * w1) / 2.0
        mean_b2 = 2.0 * (s / 2.0) ** 2
        F = ((half_diff + (b2 * b2 - b1 * b1) / 2.0) ** 2
             + 4.0 * b1 * b2 * ((w2 * w2 + w1 * w1) / 2.0 + mean_b2)
             - ((b2 - b1) / s * half_diff + mean_b2) ** 2)
        F = np.where(s == 0, np.nan, F)
    return F if F.ndim else float(F)


def margin_std(f1: Any, z1: Any, f2: Any, z2: Any, sf1: Any, sz1: Any, sf2: Any, sz2: Any,
               freq_kind: str = "natural") -> np.ndarray:
    """Delta-method std of :func:`margin` (central differences), per run.

    Parameters
    ----------
    f1, z1, f2, z2 : ndarray
        Frequency (Hz) and damping ratio of the two modes.
    sf1, sz1, sf2, sz2 : ndarray
        Their standard deviations (``freq_std_hz``, ``zeta_std``); zeros count as exact.
    freq_kind : {"natural", "damped"}
    """
    args = [f1, z1, f2, z2]
    stds = [sf1, sz1, sf2, sz2]
    var = np.zeros_like(f1)
    for i, (x, sx) in enumerate(zip(args, stds)):
        if not np.any(sx > 0):
            continue
        h = 1e-6 * np.maximum(np.abs(x), 1e-3 if i % 2 else 1e-2)
        up = list(args)
        dn = list(args)
        up[i] = x + h
        dn[i] = x - h
        g = (margin(*up, freq_kind=freq_kind) - margin(*dn, freq_kind=freq_kind)) / (2 * h)
        var = var + (g * sx) ** 2
    return np.sqrt(var)
