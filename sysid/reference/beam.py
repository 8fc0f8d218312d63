"""Handbook predictions for cantilever beams (reference values for correlation).

Two families of formulas, with units stated on each:

* SI mass form (N, m, kg, Pa, s): ``E`` [Pa], second moment of area ``I``
  [m^4], length ``L`` [m], mass per length ``m`` [kg/m], masses [kg].
* Handbook weight form (the classic inch-pound tables): ``E`` [psi = lbf/in^2],
  ``I`` [in^4], ``l`` [in], weight per length ``w`` [lbf/in], weights [lbf],
  ``g = 386.09 in/s^2``. Any consistent set works (SI with ``w`` in N/m and
  ``g = 9.80665 m/s^2`` gives the same frequency as the mass form).

Frequencies are in Hz. Euler-Bernoulli beam, clamped root: real clamps are
compliant, so measured frequencies usually come out a few to ~10% lower.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ParameterError

__all__ = [
    "G_IN_PER_S2",
    "G_M_PER_S2",
    "CANTILEVER_BETA_L",
    "rectangular_section",
    "cantilever_bending_frequency",
    "cantilever_f1_weight_form",
    "cantilever_tip_mass_frequency",
    "cantilever_tip_weight_frequency",
    "cantilever_torsion_frequency",
    "cantilever_predictions",
]

#: Standard gravity in inch-pound units (in/s^2), for the weight forms.
G_IN_PER_S2 = 386.088
#: Standard gravity in m/s^2.
G_M_PER_S2 = 9.80665
#: Roots of ``cos(bL) cosh(bL) = -1`` (clamped-free bending), modes 1..5.
CANTILEVER_BETA_L = (1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349, 14.1371683910)


def _positive(**kw: float) -> None:
    for k, v in kw.items():
        if not (np.isfinite(v) and v > 0):
            raise ParameterError(f"{k} must be a positive number, got {v!r}")


def _beta_l(mode: int) -> float:
    if mode < 1:
        raise ParameterError(f"mode must be >= 1, got {mode}")
    return CANTILEVER_BETA_L[mode - 1] if mode <= 5 else (2 * mode - 1) * math.pi / 2


def rectangular_section(b: float, h: float) -> dict:
    """Section properties of a solid ``b x h`` rectangle (bending about the axis along ``b``).

    Parameters
    ----------
    b, h : float
        Width and thickness (any length unit; results in that unit's powers).

    Returns
    -------
    dict
        ``area`` = b h; ``I`` = b h^3 / 12 (flatwise bending);
        ``J`` Saint-Venant torsion constant, ``a c^3 (1/3 - 0.21 (c/a)(1 - c^4/(12 a^4)))``
        with ``a = max(b, h)``, ``c = min(b, h)`` (within ~0.5%);
        ``Ip`` = b h (b^2 + h^2) / 12 (polar second moment; times density
        and length gives the beam's mass moment of inertia about its axis).
    """
    _positive(b=b, h=h)
    a, c = max(b, h), min(b, h)
    J = a * c**3 * (1.0 / 3.0 - 0.21 * (c / a) * (1.0 - c**4 / (12.0 * a**4)))
    return {"area": b * h, "I": b * h**3 / 12.0, "J": J, "Ip": b * h * (b**2 + h**2) / 12.0}


def cantilever_bending_frequency(E: float, I: float, L: float, m: float, mode: int = 1) -> float:
    """Bending natural frequency of a uniform cantilever, SI mass form.

    ``f_n = (beta_n L)^2 / (2 pi) sqrt(E I / (m L^4))``, ``(beta_1 L)^2 = 3.516``.

    Parameters
    ----------
    E : float
        Young's modulus [Pa].
    I : float
        Second moment of area [m^4].
    L : float
        Free length [m].
    m : float
        Mass per unit length [kg/m].
    mode : int
        Bending mode number (1 = first).

    Returns
    -------
    float
        Frequency [Hz].

    Examples
    --------
    >>> s = rectangular_section(0.05066, 0.00514)
    >>> round(cantilever_bending_frequency(200e9, s["I"], 0.759, 7850 * s["area"]), 2)
    7.28
    """
    _positive(E=E, I=I, L=L, m=m)
    return _beta_l(mode) ** 2 / (2 * math.pi) * math.sqrt(E * I / (m * L**4))


def cantilever_f1_weight_form(E: float, I: float, l: float, w: float,
                              g: float = G_IN_PER_S2) -> float:
    """First bending frequency, handbook weight form ``3.52/(2 pi) sqrt(E I g / (w l^4))``.

    Parameters
    ----------
    E : float
        Young's modulus [psi].
    I : float
        Second moment of area [in^4].
    l : float
        Length [in].
    w : float
        Weight per unit length [lbf/in].
    g : float
        Gravity [in/s^2] (default 386.088; use 9.80665 with SI N/m weights).

    Returns
    -------
    float
        Frequency [Hz].
    """
    _positive(E=E, I=I, l=l, w=w, g=g)
    return 3.52 / (2 * math.pi) * math.sqrt(E * I * g / (w * l**4))


def cantilever_tip_mass_frequency(E: float, I: float, L: float, m: float, M: float) -> float:
    """First bending frequency with a tip mass, SI (Rayleigh, 0.236 of the beam mass).

    ``f = 1/(2 pi) sqrt(3 E I / ((M + 0.236 m L) L^3))``.

    Parameters
    ----------
    E : float
        [Pa]
    I : float
        [m^4]
    L : float
        [m]
    m : float
        Beam mass per length [kg/m].
    M : float
        Tip mass [kg] (0 allowed: then 1.4% above the exact uniform value).

    Returns
    -------
    float
        Frequency [Hz].
    """
    _positive(E=E, I=I, L=L, m=m)
    if not (np.isfinite(M) and M >= 0):
        raise ParameterError(f"tip mass M must be >= 0, got {M!r}")
    return math.sqrt(3 * E * I / ((M + 0.236 * m * L) * L**3)) / (2 * math.pi)


def cantilever_tip_weight_frequency(E: float, I: float, L: float, w: float, W: float,
                                    g: float = G_IN_PER_S2) -> float:
    """First bending frequency with a tip weight, handbook weight form.

    ``f = 1/(2 pi) sqrt(3 E I g / (W L^3 + 0.236 w L^4))``.

    Parameters
    ----------
    E : float
        [psi]
    I : float
        [in^4]
    L : float
        [in]
    w : float
        Beam weight per length [lbf/in].
    W : float
        Tip weight [lbf].
    g : float
        [in/s^2]

    Returns
    -------
    float
        Frequency [Hz].
    """
    _positive(E=E, I=I, L=L, w=w, g=g)
    if not (np.isfinite(W) and W >= 0):
        raise ParameterError(f"tip weight W must be >= 0, got {W!r}")
    return math.sqrt(3 * E * I * g / (W * L**3 + 0.236 * w * L**4)) / (2 * math.pi)


def cantilever_torsion_frequency(G: float, J: float, L: float, I_tip: float,
                                 I_shaft: float) -> float:
    """First torsion frequency of a shaft clamped at the root with a tip inertia.

    ``f = 1/(2 pi) sqrt(G J / ((I_tip + I_shaft / 3) L))`` (Rayleigh: a third
    of the shaft's inertia acts at the tip).

    Parameters
    ----------
    G : float
        Shear modulus [Pa] (or [psi]).
    J : float
        Torsion constant [m^4] ([in^4]).
    L : float
        Length [m] ([in]).
    I_tip : float
        Mass moment of inertia of the tip body about the shaft axis [kg m^2]
        ([lbf in s^2], i.e. weight moment / g).
    I_shaft : float
        Mass moment of inertia of the whole shaft about its axis, same unit.

    Returns
    -------
    float
        Frequency [Hz]. Without a tip inertia this is 10% above the exact
        uniform-shaft value ``sqrt(G J / (I_shaft L)) / 4``.
    """
    _positive(G=G, J=J, L=L)
    if not (I_tip >= 0 and I_shaft >= 0 and I_tip + I_shaft > 0):
        raise ParameterError(
            f"inertias must be >= 0 and not both zero, got I_tip={I_tip!r}, I_shaft={I_shaft!r}"
        )
    return math.sqrt(G * J / ((I_tip + I_shaft / 3.0) * L)) / (2 * math.pi)


def cantilever_predictions(
    *, E: float, rho: float, b: float, h: float, L: float, n_bending: int = 3,
    tip_mass: float = 0.0, G: float | None = None, tip_inertia: float = 0.0,
) -> Any:
    """Reference table of a rectangular steel/aluminium cantilever, SI units.

    Parameters
    ----------
    E : float
        Young's modulus [Pa].
    rho : float
        Density [kg/m^3].
    b, h : float
        Width and thickness [m]; bending is flatwise (about the axis along ``b``).
    L : float
        Free length [m].
    n_bending : int
        Bending modes from the uniform-beam roots.
    tip_mass : float
        Tip mass [kg]; when > 0 the first bending row uses the tip-mass formula.
    G : float, optional
        Shear modulus [Pa]; adds a first-torsion row.
    tip_inertia : float
        Tip mass moment of inertia about the beam axis [kg m^2].

    Returns
    -------
    pandas.DataFrame
        Columns ``mode``, ``freq_hz``, ``formula`` -- ready for
        :func:`sysid.estimate.correlate.correlate`.
    """
    import pandas as pd

    _positive(rho=rho)
    s = rectangular_section(b, h)
    m = rho * s["area"]
    rows = []
    for k in range(1, n_bending + 1):
        if k == 1 and tip_mass > 0:
            f = cantilever_tip_mass_frequency(E, s["I"], L, m, tip_mass)
            formula = "1/(2 pi) sqrt(3 E I / ((M + 0.236 m L) L^3))"
        else:
            f = cantilever_bending_frequency(E, s["I"], L, m, k)
            formula = f"({_beta_l(k):.4f})^2/(2 pi) sqrt(E I / (m L^4))"
        rows.append({"mode": f"bending {k}", "freq_hz": f, "formula": formula})
    if G is not None:
        I_shaft = rho * s["Ip"] * L
        rows.append({"mode": "torsion 1",
                     "freq_hz": cantilever_torsion_frequency(G, s["J"], L, tip_inertia, I_shaft),
                     "formula": "1/(2 pi) sqrt(G J / ((I + I_s/3) L))"})
    df = pd.DataFrame(rows)
    df.attrs.update({"E_Pa": E, "rho_kg_m3": rho, "b_m": b, "h_m": h, "L_m": L,
                     "tip_mass_kg": tip_mass, "G_Pa": G, "units": "SI"})
    return df
