"""Continuous-time transfer-function estimation from a measured FRF (``tfest``).

The model is

    G(s) = (b_m s^m + ... + b_0) / (s^n + a_{n-1} s^{n-1} + ... + a_0) * exp(-s tau)

with a monic denominator (``den[0] == 1``) and coefficients in descending
powers of ``s``, as in MATLAB and python-control.

Algorithm (what a specialist would do, with the usual pitfalls handled):

1. **Frequency scaling.** ``s`` is replaced by ``sigma = s / w0`` with ``w0``
   the geometric mean of the band edges, so the Vandermonde columns
   ``sigma^k`` are of order one and the normal equations stay well
   conditioned for any order and any band.
2. **Levy, then Sanathanan-Koerner iterations.** The linearised equation
   error ``N(sigma) - G D(sigma)`` is minimised by linear least squares;
   SK divides each line by the previous ``|D(sigma)|`` so the iterations
   converge to (nearly) the output-error fit and Levy's high-frequency bias
   goes away.
3. **Output-error refinement** by Levenberg-Marquardt
   (:func:`scipy.optimize.least_squares`, analytic Jacobian) on the complex
   error ``sqrt(w) (G - G_hat)``, real and imaginary parts stacked. With a
   free delay (``delay="auto"``) the delay is an extra parameter, started
   from the phase slope of ``G / G_hat`` left by the rational fit.
4. **Stability** (``stable=True``): unstable initial poles are reflected into
   the left half plane; if the unconstrained optimum is still unstable the
   fit is redone with the denominator parametrised as a product of factors
   ``s^2 + e^u1 s + e^u0`` (and ``s + e^u`` for odd orders), which is
   Hurwitz for every parameter value, so an unstable result is impossible.
5. **Weights.** ``weight="coherence"`` uses the inverse variance of the H1
   estimate, ``var(G_k) = |G_k|^2 (1 - coh_k) / (n_avg coh_k)`` (Bendat &
   Piersol), i.e. ``w = coh / ((1 - coh) |G|^2)``. Plain ``coh/(1-coh)``
   would over-weight the low-frequency lines of a servo by ``|G|^2`` even
   though the noise there is no smaller. The variance estimate is smoothed
   over neighbouring lines because a coherence estimate from a few
   averages is itself noisy.
6. **Leakage.** With the full-record spectrum of a Record (sweeps), the
   output spectrum is modelled as ``Y = G U + I(s)/D(s)``: ``I``, of degree
   ``n - 1``, is the exact effect of the state at the start and end of the
   record (Pintelon & Schoukens' transient term), so a sweep cut off at
   full amplitude or a cropped log is fitted without leakage bias. Its
   coefficients are nuisance parameters, fitted with the model (linear in
   the SK step) and kept in the covariance, so the standard deviations
   account for them.
7. **Uncertainty.** The coefficient covariance is the sandwich (Newey-West)
   estimate ``(J'J)^-1 Omega (J'J)^-1`` from the Jacobian and the residuals
   at the optimum, each line's residual divided by ``1 - h`` (its leverage,
   HC3), because a lightly damped mode is carried by the few lines the fit
   itself pulls towards the data. Unlike ``s^2 (J'J)^-1`` it stays honest when the weights
   are only approximately the inverse variances and when neighbouring
   Welch lines are correlated (window and overlap); ``covariance="classic"``
   gives the textbook formula.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..core import check_option, format_uncertain, FRF, mode_row, Provenance, ratio_unit, Record, Result, summary_html
from ..errors import ChannelError, EstimationError, ParameterError
from ..goodness import fit_percent

__all__ = ["TFEstimate", "tfest"]

#: Lines whose coherence is below this are "not coherent" for the band check.
DEFAULT_MIN_COHERENCE = 0.5
_COH_CEIL = 1.0 - 1e-9
_SK_MAX_ITER = 30
_SK_TOL = 1e-10
# Smallest |Re(p)|/|p| a reflected pole keeps, so it is strictly stable.
_MIN_REFLECT_DAMPING = 1e-4
# Lower bound of the log-coefficients in the stable parametrisation (scaled units).
_U_MIN, _U_MAX = -30.0, 30.0
# A pole this many times beyond the band's top means the fit ran away.
_DIVERGED_FACTOR = 1e3
# The residual phase says "delay" when a line through the origin explains this much of it
# and the phase at the band's top reaches this many radians.
_DELAY_R2, _DELAY_MIN_PHASE = 0.7, 0.05
# Self-check against the FRF: lines per band part, the residual-to-noise limit of a part,
# a measured peak's prominence (decades) and the residual at it (times the noise).
_CHECK_MIN_LINES = 20
# Leverage cap of the HC3 correction (a line that alone fixes a parameter).
_MAX_LEVERAGE = 0.95
_PART_CHI2_LIMIT = 25.0
_PEAK_PROMINENCE_DEX = 0.15
_PEAK_RESID_LIMIT = 25.0


# ---------------------------------------------------------------------------
# result object
# ---------------------------------------------------------------------------
@dataclass(eq=False)
class TFEstimate(Result):
    """A continuous-time transfer function identified from a measured FRF.

    Attributes
    ----------
    num, den : ndarray
        Numerator and monic denominator in descending powers of s.
    num_std, den_std : ndarray
        One-sigma standard deviations (0 for fixed coefficients and den[0]).
    delay : float
        Input delay in seconds (0 without delay).
    delay_std : float
        Its standard deviation (0 if fixed or absent).
    cov : ndarray
        Covariance of ``[num..., den[1:]..., delay]`` (descending powers).
    fit_percent : float
        MATLAB's fit, ``100 (1 - ||G - G_hat|| / ||G - mean(G)||)`` over the band.
    band : tuple of float
        Frequencies (Hz) of the first and last line used.
    converged : bool
        True when the optimiser met its tolerances.
    iterations : int
        Jacobian evaluations of the output-error refinement.
    message : str
        How the optimiser stopped (and any stability action taken).
    freq, measured, coherence, model_response : ndarray
        The band lines: frequency (Hz), measured FRF (leakage-corrected when
        the transient term was fitted, see ``params["transient"]``),
        coherence (or None) and the model's response at the same lines.
    input, output : str
        Channel names; ``input_unit``/``output_unit`` their units.
    params : dict
        Every option used, for traceability.
    provenance : Provenance
        Of the FRF (and so of the raw record).
    """

    num: np.ndarray
    den: np.ndarray
    num_std: np.ndarray
    den_std: np.ndarray
    delay: float
    delay_std: float
    cov: np.ndarray
    fit_percent: float
    band: tuple
    converged: bool
    iterations: int
    message: str
    freq: np.ndarray
    measured: np.ndarray
    coherence: np.ndarray | None
    model_response: np.ndarray
    input: str = ""
    output: str = ""
    input_unit: str = ""
    output_unit: str = ""
    params: dict = field(default_factory=dict)
    provenance: Provenance = field(default_factory=Provenance)
    notes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    checks: list = field(default_factory=list)

    # -- derived quantities ------------------------------------------------
    @property
    def system(self) -> str:
        """``"structure"`` (force -> motion units, or as many zeros as poles) or ``"servo"``."""
        return self.params.get("system", {}).get("kind", "servo")

    @property
    def diverged(self) -> bool:
        """True when the fit ran away: a pole far outside the band (see ``warnings``)."""
        return bool(self.params.get("diverged"))

    @property
    def aicc(self) -> float:
        """Corrected Akaike criterion of the weighted complex FRF residual (lower is better)."""
        return float(self.params.get("aicc", math.nan))

    @property
    def sys(self):
        """The rational part as a python-control ``TransferFunction``.

        The delay is not part of it (python-control has no delay element);
        see :attr:`delay` and :func:`sysid.fit.validate.simulate`.
        """
        import control

        return control.tf(self.num, self.den)

    @property
    def n_poles(self) -> int:
        return len(self.den) - 1

    @property
    def n_zeros(self) -> int:
        return len(self.num) - 1

    @property
    def poles(self) -> np.ndarray:
        return _sorted_roots(self.den)

    @property
    def zeros(self) -> np.ndarray:
        return _sorted_roots(self.num) if len(self.num) > 1 else np.zeros(0, complex)

    @property
    def dc_gain(self) -> float:
        """``G(0) = b_0 / a_0`` (inf for a model with an integrator)."""
        a0 = self.den[-1]
        return float(self.num[-1] / a0) if a0 != 0 else math.inf

    @property
    def dc_gain_std(self) -> float:
        a0, b0 = self.den[-1], self.num[-1]
        if a0 == 0:
            return math.nan
        g = np.zeros(self.cov.shape[0])
        g[self.n_zeros] = 1.0 / a0
        g[self.n_zeros + self.n_poles] = -b0 / a0**2
        return float(np.sqrt(max(g @ self.cov @ g, 0.0)))

    @property
    def modes(self) -> list[dict]:
        """Natural frequency and damping of each pole pair (MATLAB ``damp``).

        A complex pair gives one entry; a real pole gives an entry with
        ``zeta == 1`` and ``real == True``. Standard deviations come from the
        coefficient covariance through the pole sensitivities
        ``dp/da_k = -p^k / D'(p)``.
        """
        return _modes_of(self.num, self.den, self.cov, self.n_zeros)

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        """Model frequency response (delay included) at ``freq_hz``."""
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        return np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-s * self.delay)

    # -- views ---------------------------------------------------------------
    def to_pandas(self):
        """Coefficient table: one row per coefficient (and the delay)."""
        import pandas as pd

        fixed = self.params.get("fixed_mask", {})
        rows = []
        for poly, coef, std in (("num", self.num, self.num_std), ("den", self.den, self.den_std)):
            mask = fixed.get(poly, [False] * len(coef))
            deg = len(coef) - 1
            for k, (c, sd) in enumerate(zip(coef, std)):
                rows.append({
                    "term": f"{poly}[{k}] (s^{deg - k})", "polynomial": poly,
                    "power": deg - k, "value": float(c), "std": float(sd),
                    "rel_std_percent": 100 * float(sd) / abs(c) if c != 0 else math.nan,
                    "fixed": bool(mask[k]) or (poly == "den" and k == 0),
                })
        if self.params.get("delay") is not None:
            rows.append({
                "term": "delay (s)", "polynomial": "delay", "power": -1,
                "value": self.delay, "std": self.delay_std,
                "rel_std_percent": 100 * self.delay_std / self.delay if self.delay else math.nan,
                "fixed": self.params.get("delay") != "auto",
            })
        df = pd.DataFrame(rows)
        df.attrs.update({"fit_percent": self.fit_percent, "band_hz": list(self.band),
                         "converged": self.converged})
        return df

    def summary(self) -> dict:
        """JSON-ready summary (the ``sysid tfest --json`` payload)."""
        return {
            "input": self.input,
            "output": self.output,
            "num": [float(v) for v in self.num],
            "den": [float(v) for v in self.den],
            "num_std": [float(v) for v in self.num_std],
            "den_std": [float(v) for v in self.den_std],
            "fit_percent": float(self.fit_percent),
            "poles": [{"re": float(p.real), "im": float(p.imag)} for p in self.poles],
            "zeros": [{"re": float(z.real), "im": float(z.imag)} for z in self.zeros],
            "modes": self.modes,
            "dc_gain": self.dc_gain,
            "dc_gain_std": self.dc_gain_std,
            "delay_s": float(self.delay),
            "delay_std_s": float(self.delay_std),
            "band": [float(self.band[0]), float(self.band[1])],
            "n_lines": int(self.freq.size),
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "message": self.message,
            "params": {k: v for k, v in self.params.items() if k != "fixed_mask"},
            "system": self.system,
            "diverged": self.diverged,
            "aicc": _finite_or_none(self.aicc),
            "bandwidth_hz": self.bandwidth_hz,
            "notes": list(self.notes),
            "warnings": list(self.warnings),
            "checks": list(self.checks),
        }

    @property
    def bandwidth_hz(self) -> float | None:
        """-3 dB bandwidth of a servo fit (first frequency where |G| falls 3 dB below
        its DC gain), None for a structure, an integrator or when not reached below
        100 times the band's top."""
        if self.system != "servo" or not math.isfinite(self.dc_gain) or self.dc_gain == 0:
            return None
        f = np.geomspace(max(self.band[0], 1e-6) * 1e-3, 100 * self.band[1], 4000)
        mag = np.abs(np.polyval(self.num, 2j * np.pi * f) / np.polyval(self.den, 2j * np.pi * f))
        below = np.flatnonzero(mag < abs(self.dc_gain) / math.sqrt(2))
        return float(f[below[0]]) if below.size else None

    @property
    def unit(self) -> str:
        """Unit of the FRF and model, ``output_unit/input_unit`` ("" when unknown)."""
        return ratio_unit(self.output_unit, self.input_unit)

    @property
    def measured_phase_deg(self) -> np.ndarray:
        """Unwrapped phase of ``measured`` over the band, in degrees."""
        return np.degrees(np.unwrap(np.angle(self.measured)))

    @property
    def model_phase_deg(self) -> np.ndarray:
        """Unwrapped phase of ``model_response`` over the band, in degrees."""
        return np.degrees(np.unwrap(np.angle(self.model_response)))

    def plot(self, ax: Any = None, **kwargs: Any):
        """Measured vs model Bode plot; see :func:`sysid.plot.tfest.plot_tfest`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.tfest import plot_tfest

        return plot_tfest(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {
            "structure": f"{self.n_poles} poles, {self.n_zeros} zeros",
            "fit (%)": self.fit_percent,
            "band (Hz)": [float(self.band[0]), float(self.band[1])],
            "system": f"{self.system} ({self.params.get('system', {}).get('reason', '')})",
            "converged": "yes" if self.converged else f"no ({self.message})",
        }
        if self.system == "servo":
            rows["DC gain"] = f"{self.dc_gain:.5g} {self.unit}".rstrip()
            rows["bandwidth (Hz)"] = self.bandwidth_hz
        if self.params.get("delay") is not None:
            rows["delay (s)"] = self.delay
        for k, w in enumerate(self.warnings):
            rows[f"warning {k + 1}"] = w
        for k, m in enumerate(self.modes):
            if not m["real"]:
                rows[f"mode {k}"] = f"{m['freq_hz']:.5g} Hz, zeta {m['zeta']:.4g}"
        return summary_html(f"Transfer function {self.input} -> {self.output}", rows)

    def __repr__(self) -> str:
        flag = "" if self.converged else ", NOT CONVERGED"
        return (f"<TFEstimate {self.input}->{self.output}: {self.n_poles} poles, "
                f"{self.n_zeros} zeros, fit {self.fit_percent:.2f}% over "
                f"{self.band[0]:g}..{self.band[1]:g} Hz{flag}>")


# ---------------------------------------------------------------------------
# public entry point
# ---------------------------------------------------------------------------
def tfest(
    data: FRF | Record,
    poles: int,
    zeros: int,
    *,
    input: str | None = None,
    output: str | None = None,
    fmin: float | None = None,
    fmax: float | None = None,
    weight: str | np.ndarray = "coherence",
    delay: str | float | None = None,
    stable: bool = True,
    fixed: Mapping[str, Any] | None = None,
    max_iter: int = 200,
    min_coherence: float = DEFAULT_MIN_COHERENCE,
    covariance: str = "hac",
    spectrum: str = "auto",
    frf_options: Mapping[str, Any] | None = None,
    transient: bool | None = None,
    system: str | None = None,
) -> TFEstimate:
    """Fit a continuous-time transfer function to a measured FRF.

    Parameters
    ----------
    data : FRF or Record
        A measured FRF, or a Record whose FRF ``input -> output`` is
        estimated first (see ``spectrum``).
    poles, zeros : int
        Denominator and numerator degree (``zeros <= poles``).
    input, output : str, optional
        Channel names (needed when the FRF/Record has more than one).
    fmin, fmax : float, optional
        Band to fit in Hz. An open edge defaults to the edge of the coherent
        band (the longest run of lines whose running-median coherence is at
        least ``min_coherence``), or to the FRF's lines above 0 Hz when it
        carries no coherence.
    weight : {"coherence", "uniform"} or array_like
        Per-line weights: the H1 inverse variance from the coherence (see
        the module notes), equal weights, or user weights, one per FRF line.
    delay : None, "auto" or float
        No delay, estimate it, or a fixed delay in seconds.
    stable : bool
        Guarantee a stable (Hurwitz) denominator.
    fixed : mapping, optional
        ``{"num": [...], "den": [...]}`` in descending powers, ``None`` for a
        free coefficient (or ``{index: value}``); ``den[0]`` is always 1.
    max_iter : int
        Maximum model evaluations of the output-error refinement.
    min_coherence : float
        A band in which no line reaches this coherence is refused.
    covariance : {"hac", "classic"}
        Sandwich (Newey-West) or ``s^2 (J'J)^-1`` coefficient covariance.
    spectrum : {"auto", "full", "welch"}
        How the FRF of a Record is estimated. ``"full"``: ratio of the
        full-record spectra (one rectangular segment), weighted by the input
        auto-spectrum (the inverse variance of ``Y/U`` for white output
        noise), with the transient term (see ``transient``) so a record
        that does not start or end at rest leaks nothing; the right
        estimate for a sweep, because Welch segments of a sweep each see a
        transient and the window edges bias the FRF by about the group
        delay over the segment length (1-10 % in the coefficients of a servo
        fitted from a 60 s sweep, far beyond their standard deviations).
        ``"welch"``: the H1 estimate of :func:`sysid.estimate.spectral.frf`,
        weighted by its coherence; right for stationary random excitation.
        ``"auto"``: ``"welch"`` for runs of kind ``random`` or ``gust``,
        else ``"full"``. In both cases the Welch coherence is kept for the
        coherent-band check.
    frf_options : mapping, optional
        Passed to :func:`sysid.estimate.spectral.frf` for Record input.
    transient : bool, optional
        Estimate a transient (leakage) term with the full-record spectrum:
        the model of the output spectrum is ``Y = G U + I(s)/D(s)`` with
        ``I`` a polynomial of degree ``poles - 1`` (Pintelon & Schoukens),
        exactly the effect of a record that does not start and end at
        rest (a sweep cut off at full amplitude, a cropped log). The
        nuisance coefficients of ``I`` are fitted with the model and
        removed from ``measured``, which then holds the leakage-corrected
        FRF; their uncertainty is propagated into the coefficient
        covariance. Default: on for full-record spectra of a Record, off
        otherwise (an FRF carries no input spectrum, a Welch average no
        single transient).

    system : {None, "structure", "servo"}
        What the fit describes, which decides how it is reported (modes, or
        gain, bandwidth and delay). None: from the units (force -> motion or
        strain is a structure) and the relative degree (as many zeros as poles
        is a structure), else a servo.

    Returns
    -------
    TFEstimate

    Examples
    --------
    >>> import numpy as np, sysid
    >>> from sysid.fit.tfest import tfest
    >>> f = np.linspace(0.1, 10, 500); s = 2j * np.pi * f
    >>> G = 1394 / (s**2 + 62.2 * s + 1461)
    >>> est = tfest(sysid.FRF(f, G, ["cmd"], ["pos"]), poles=2, zeros=0)
    >>> np.round(est.den, 3).tolist(), round(float(est.num[0]), 3)
    ([1.0, 62.2, 1461.0], 1394.0)
    """
    poles, zeros = _check_orders(poles, zeros)
    covariance = check_option("covariance", covariance, ("hac", "classic"))
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ParameterError(f"max_iter must be a positive integer, got {max_iter!r}")
    delay_mode, delay_fixed = _check_delay(delay)
    try:
        min_coherence = float(min_coherence)
    except (TypeError, ValueError):
        min_coherence = math.nan
    if not 0.0 <= min_coherence < 1.0:
        raise ParameterError(f"min_coherence must be in [0, 1), got {min_coherence!r}")

    spectrum = check_option("spectrum", spectrum, ("auto", "full", "welch"))
    given = None if system is None else check_option("system", system, ("structure", "servo"))
    d = _tf_data(data, input, output, spectrum, frf_options, transient, fmin, fmax,
                 min_coherence, weight)
    freq, G, transient = d.freq, d.G, d.transient
    num_fix, den_fix = _parse_fixed(fixed, poles, zeros)
    n_free = int(np.isnan(num_fix).sum() + np.isnan(den_fix[1:]).sum()) + (delay_mode == "auto")
    n_tr = poles if transient else 0
    n_used = int(np.count_nonzero(d.w > 0))
    if n_free == 0:
        raise ParameterError("every coefficient is fixed: nothing to estimate")
    if 2 * n_used <= n_free + n_tr:
        raise EstimationError(
            f"{d.where}: {n_used} usable lines in {freq[0]:g}..{freq[-1]:g} Hz cannot determine "
            f"{n_free + n_tr} parameters; widen the band or use a finer resolution"
        )

    sc = _scaled_problem(d, num_fix, den_fix, poles, zeros)
    num_s, den_s, tr_s, tau, sk_iter = _initial_fit(sc, G, d.w, delay_mode, delay_fixed)
    notes = []
    den_free = bool(np.isnan(sc.denf_s[:-1]).all())
    if stable and den_free and _unstable(den_s):
        den_s = _reflect(den_s)
        notes.append("unstable initial poles reflected into the left half plane")
    fit, parametrisation = _refine(sc, G, delay_mode, num_s, den_s, tr_s, tau, max_iter,
                                   stable, den_free, d.where, notes)
    num, den, taux, full_cov = _physical_coefficients(fit, sc, covariance, n_tr, delay_mode,
                                                      zeros, poles)
    std = np.sqrt(np.clip(np.diag(full_cov), 0, None))
    num_std = std[:zeros + 1]
    den_std = np.concatenate([[0.0], std[zeros + 1:zeros + 1 + poles]])
    delay_std = float(std[-1])

    omega = sc.omega
    Ghat = np.polyval(num, 1j * omega) / np.polyval(den, 1j * omega) * np.exp(-1j * omega * taux)
    G_raw = G
    transient_info = None
    if transient:
        # leakage-corrected FRF: the measured ratio minus the fitted transient I/(D U)
        tr_resp = sc.q * _pv(fit.transient, sc.sigma) / _pv(fit.den_s, sc.sigma)
        G = G - tr_resp
        transient_info = {
            "coefficients_scaled": [float(v) for v in fit.transient],
            "rms_relative": float(np.linalg.norm(tr_resp) / np.linalg.norm(G_raw)),
            "fit_percent_uncorrected": fit_percent(Ghat, G_raw),
        }
    fit_pct = fit_percent(Ghat, G)
    frf = d.frf
    system = _system_kind(frf.input_units[frf.inputs.index(d.inp)],
                          frf.output_units[frf.outputs.index(d.out)], poles, zeros, given)
    warn = []
    delay_hint = _fit_notes(data, d, num, zeros, fit_pct, delay_mode, G, Ghat,
                            system["kind"], notes)
    diverged = _divergence(den, omega, d.where)
    converged = bool(fit.converged) and not diverged
    if diverged:
        warn.append(diverged)
    elif not fit.converged:
        warn.append(f"{d.where}: {poles}/{zeros} fit: {fit.message}")
    if delay_hint:
        warn.append(delay_hint)
    n_par = n_free + n_tr
    rss = float(np.sum(d.w * np.abs(G - Ghat) ** 2))
    aicc = _aicc(rss, 2 * n_used, n_par)
    checks, check_warn = _frf_checks(freq, G, Ghat, d.w, num, den, full_cov, zeros, taux,
                                     f"{poles}/{zeros} model {d.inp}->{d.out}")
    warn += check_warn
    if not diverged:
        warn += _unsupported_modes(_modes_of(num, den, full_cov, zeros), freq[0], freq[-1],
                                   f"{poles}/{zeros} model {d.inp}->{d.out}")
    message = "; ".join([fit.message] + notes + ([diverged] if diverged else []))
    params = {
        "poles": poles, "zeros": zeros, "fmin": fmin, "fmax": fmax, "band_rule": d.band_rule,
        "weight": d.weight_desc,
        "delay": {"none": None, "auto": "auto", "fixed": delay_fixed}[delay_mode],
        "stable": bool(stable),
        "fixed": {k: [None if np.isnan(v) else float(v) for v in arr]
                  for k, arr in (("num", num_fix), ("den", den_fix))},
        "fixed_mask": {"num": list(~np.isnan(num_fix)), "den": list(~np.isnan(den_fix))},
        "max_iter": int(max_iter), "min_coherence": float(min_coherence),
        "covariance": covariance, "spectrum": spectrum, "scaling_rad_s": sc.w0,
        "sk_iterations": int(sk_iter),
        "transient": transient_info,
        "parametrisation": parametrisation, "n_lines": int(freq.size),
        "estimator": frf.estimator, "frf_params": dict(frf.params),
        "system": system, "diverged": bool(diverged), "aicc": aicc,
        "n_parameters": int(n_par), "weighted_rss": rss,
    }
    inp, out = d.inp, d.out
    return TFEstimate(
        num=num, den=den, num_std=num_std, den_std=den_std, delay=float(taux),
        delay_std=delay_std, cov=full_cov, fit_percent=fit_pct,
        band=(float(freq[0]), float(freq[-1])), converged=converged,
        iterations=int(fit.iterations), message=message, freq=freq, measured=G,
        coherence=d.coh, model_response=Ghat, input=inp, output=out,
        input_unit=frf.input_units[frf.inputs.index(inp)],
        output_unit=frf.output_units[frf.outputs.index(out)],
        params=params, provenance=frf.provenance, notes=notes, warnings=warn, checks=checks,
    )


# ---------------------------------------------------------------------------
# the stages of tfest
# ---------------------------------------------------------------------------
@dataclass
class _TfData:
    """The measured FRF in the band to fit, and how each line is weighted."""

    frf: FRF
    inp: str
    out: str
    input_psd: np.ndarray | None    # input auto-spectrum of a full-record FRF (all lines)
    input_dft: np.ndarray | None    # input DFT of a full-record FRF (all lines)
    transient: bool                 # a transient (leakage) term is fitted
    sel: np.ndarray                 # the FRF's lines in the band
    band_rule: str
    freq: np.ndarray
    G: np.ndarray
    coh: np.ndarray | None
    where: str                      # names the pair and file in messages
    w: np.ndarray                   # per-line weights
    weight_desc: Any


def _tf_data(data, input, output, spectrum, frf_options, transient, fmin, fmax,
             min_coherence, weight) -> _TfData:
    """The FRF to fit (estimated from a Record), its band and its weights."""
    frf, inp, out, input_psd, input_dft = _as_frf(data, input, output, spectrum, frf_options)
    if transient is None:
        transient = input_dft is not None
    elif transient and input_dft is None:
        raise ParameterError(
            "transient=True needs a Record fitted through its full-record spectrum "
            "(spectrum='full' or a sweep/step run); an FRF carries no input spectrum")
    transient = bool(transient)
    G_all = frf.pair(out, inp)
    coh_all = frf.coherence_of(out, inp)
    freq_all = frf.freq
    sel, band_rule = _band_mask(freq_all, fmin, fmax, frf, coh_all, min_coherence)
    freq, G = freq_all[sel], G_all[sel]
    coh = coh_all[sel] if coh_all is not None else None
    where = f"FRF {inp}->{out}" + (f" of {frf.provenance.source}" if frf.provenance.source else "")

    if not np.all(np.isfinite(G)):
        bad = freq[~np.isfinite(G)][0]
        raise EstimationError(f"{where}: non-finite FRF value at {bad:g} Hz in the band")
    w, weight_desc = _weights(weight, G, coh, freq_all, sel, min_coherence, where,
                              frf.params.get("n_averages"),
                              None if input_psd is None else input_psd[sel])
    return _TfData(frf, inp, out, input_psd, input_dft, transient, sel, band_rule, freq, G,
                   coh, where, w, weight_desc)


@dataclass
class _Scaled:
    """The fit in the scaled frequency ``sigma = j omega / w0`` (ascending powers)."""

    omega: np.ndarray
    w0: float
    sigma: np.ndarray
    scale_num: np.ndarray
    scale_den: np.ndarray
    numf_s: np.ndarray              # fixed numerator coefficients, scaled; nan = free
    denf_s: np.ndarray
    sw: np.ndarray                  # sqrt of the weights
    q: np.ndarray | None            # transient regressor, or None


def _scaled_problem(d: _TfData, num_fix, den_fix, poles: int, zeros: int) -> _Scaled:
    """The frequency scaling that keeps the normal equations well conditioned."""
    omega = 2 * np.pi * d.freq
    w0 = float(np.sqrt(omega[0] * omega[-1]))
    sigma = 1j * omega / w0
    scale_num = w0 ** (np.arange(zeros + 1) - poles)          # ascending powers
    scale_den = w0 ** (np.arange(poles + 1) - poles)
    numf_s = num_fix[::-1] * scale_num                          # ascending, scaled, nan = free
    denf_s = den_fix[::-1] * scale_den
    sw = np.sqrt(d.w)
    # transient regressor 1/U, scaled so that sqrt(w)/|U| is of order one
    q = None
    if d.transient:
        w = d.w
        U = d.input_dft[d.sel]
        q = np.where(w > 0, np.max(np.abs(U[w > 0])) / np.where(U == 0, 1.0, U), 0.0)
    return _Scaled(omega, w0, sigma, scale_num, scale_den, numf_s, denf_s, sw, q)


def _initial_fit(sc: _Scaled, G, w, delay_mode: str, delay_fixed: float):
    """Steps 1-2: the linear (Levy, SK) start and, when free, the delay from the phase slope."""
    sigma, omega, q = sc.sigma, sc.omega, sc.q
    numf_s, denf_s = sc.numf_s, sc.denf_s
    tau = delay_fixed
    num_s, den_s, tr_s, sk_iter = _sanathanan_koerner(
        sigma, G * np.exp(1j * omega * tau), w, numf_s, denf_s, _shift(q, omega, tau))
    if delay_mode == "auto":
        for _ in range(3):
            Gp = G - (0.0 if q is None else q * _pv(tr_s, sigma) / _pv(den_s, sigma))
            resid = Gp * np.exp(1j * omega * tau) / (_pv(num_s, sigma) / _pv(den_s, sigma))
            tau = max(tau + _phase_slope_delay(omega, resid, w), 0.0)
            num_s, den_s, tr_s, k = _sanathanan_koerner(
                sigma, G * np.exp(1j * omega * tau), w, numf_s, denf_s, _shift(q, omega, tau))
            sk_iter += k
    return num_s, den_s, tr_s, tau, sk_iter


def _refine(sc: _Scaled, G, delay_mode: str, num_s, den_s, tr_s, tau: float, max_iter: int,
            stable: bool, den_free: bool, where: str, notes: list[str]):
    """Steps 3-4: the output-error fit, redone in Hurwitz factors if its optimum is unstable."""
    problem = _OutputError(sc.sigma, G, sc.sw, sc.numf_s, sc.denf_s, delay_mode == "auto",
                           sc.w0, sc.q)
    fit = problem.solve_coefficients(num_s, den_s, tau * sc.w0, max_iter, tr_s)
    parametrisation = "coefficients"
    if stable and _unstable(fit.den_s):
        if not den_free:
            raise EstimationError(
                f"{where}: the best fit with the fixed denominator coefficients is unstable "
                f"(poles {_fmt_roots(fit.den_s / sc.scale_den)}); free them or pass stable=False"
            )
        fit = problem.solve_stable(fit.num_s, _reflect(fit.den_s), fit.taub, max_iter,
                                   fit.transient)
        parametrisation = "hurwitz factors"
        notes.append("unconstrained optimum unstable: refitted with a Hurwitz-parametrised "
                     "denominator")
    if stable and _unstable(fit.den_s):  # cannot happen: Hurwitz factors are stable
        raise EstimationError(f"{where}: stability could not be enforced")  # pragma: no cover
    if not np.all(np.isfinite(fit.resid)):
        raise EstimationError(f"{where}: the fit diverged (non-finite model response)")
    return fit, parametrisation


def _physical_coefficients(fit: _Fit, sc: _Scaled, covariance: str, n_tr: int,
                           delay_mode: str, zeros: int, poles: int):
    """Step 5: coefficients, delay and their covariance in physical units (num, den, tau, cov)."""
    w0, scale_num, scale_den = sc.w0, sc.scale_num, sc.scale_den
    numf_s, denf_s = sc.numf_s, sc.denf_s
    cov_s = _covariance(fit.jac, fit.resid, covariance, sc.omega.size)
    cov_s = fit.to_coefficient_cov(cov_s)             # over free [num_asc, den_asc, tau, I]
    k_coef = cov_s.shape[0] - n_tr
    cov_s = cov_s[:k_coef, :k_coef]                   # transient coefficients are nuisance
    num = (fit.num_s / scale_num)[::-1]
    den = (fit.den_s / scale_den)[::-1]
    taux = fit.taub / w0
    free_scale = np.concatenate([
        1 / scale_num[np.isnan(numf_s)], 1 / scale_den[:-1][np.isnan(denf_s[:-1])],
        [1 / w0] if delay_mode == "auto" else [],
    ])
    cov_free = cov_s * np.outer(free_scale, free_scale)
    full_cov = _embed_cov(cov_free, np.isnan(numf_s), np.isnan(denf_s[:-1]),
                          delay_mode == "auto", zeros, poles)
    return num, den, taux, full_cov


def _fit_notes(data, d: _TfData, num, zeros: int, fit_pct: float, delay_mode: str, G, Ghat,
               system: str, notes: list[str]) -> str:
    """Append what the user should know (weak excitation, Welch bias) to ``notes``;
    return the delay warning when the residual phase says a delay is missing, else ''."""
    input_psd, freq = d.input_psd, d.freq
    weak = _weakly_excited(freq, None if input_psd is None else input_psd[d.sel])
    if weak:
        notes.append(weak)
    if (isinstance(data, Record) and input_psd is None and data.kind in ("sweep", "step")):
        notes.append(f"Welch-averaged FRF of a {data.kind} run: each segment sees a transient, "
                     f"which biases the coefficients by up to several percent beyond their "
                     f"standard deviations; spectrum='full' is the estimate for this run")
    if delay_mode != "none":
        return ""
    omega = 2 * np.pi * freq
    tau, r2 = _residual_delay(omega, G, Ghat, d.w)
    rhp = [z for z in (np.roots(num) if zeros else []) if z.real > 0]
    if tau > 0 and r2 >= _DELAY_R2 and tau * omega[-1] >= _DELAY_MIN_PHASE:
        why = (f"the residual phase falls linearly with frequency "
               f"({np.degrees(tau * omega[-1]):.3g} deg at {freq[-1]:.4g} Hz, {tau:.3g} s)")
    elif rhp and system == "servo":
        why = f"right-half-plane zero at {rhp[0].real:.4g} rad/s"
    else:
        return ""
    return (f"{d.where}: {why}: an input delay would do this: estimate one "
            "(--delay auto; delay='auto' in Python)")


def _residual_delay(omega, G, Ghat, w) -> tuple[float, float]:
    """Delay (s) the residual phase of ``G / Ghat`` says, and how much of that phase
    (weighted R^2) a pure delay explains: a missing mode leaves a local bump, a delay
    a straight line through the origin."""
    ok = (w > 0) & (np.abs(Ghat) > 0)
    if ok.sum() < 3:
        return 0.0, 0.0
    ph = np.unwrap(np.angle(G[ok] / Ghat[ok]))
    ph -= 2 * np.pi * np.round(ph[0] / (2 * np.pi))
    ww, om = w[ok], omega[ok]
    tau = float(-np.sum(ww * om * ph) / np.sum(ww * om**2))
    tot = float(np.sum(ww * ph**2))
    r2 = 1.0 - float(np.sum(ww * (ph + om * tau) ** 2)) / tot if tot > 0 else 0.0
    return tau, r2


_FORCE_UNITS = {"n", "kn", "mn", "lbf", "kgf", "newton", "newtons"}
_STRAIN_UNITS = {"ustrain", "µstrain", "ue", "µe", "με", "microstrain", "strain", "m/m",
                 "um/m", "µm/m"}
_MOTION_UNITS = {"m", "mm", "um", "µm", "in", "m/s", "mm/s", "in/s", "m/s^2", "m/s2", "m/s**2",
                 "mm/s^2", "in/s^2", "g", "g0", "gn"}


def _system_kind(input_unit: str, output_unit: str, poles: int, zeros: int,
                 given: str | None = None) -> dict:
    """Whether a fit describes a structure (modes) or a servo (gain, bandwidth)."""
    if given is not None:
        return {"kind": given, "reason": "given"}
    iu, ou = (str(u or "").strip().lower() for u in (input_unit, output_unit))
    if ou in _STRAIN_UNITS:
        return {"kind": "structure", "reason": f"a strain output ({output_unit})"}
    if iu in _FORCE_UNITS and ou in _MOTION_UNITS:
        return {"kind": "structure", "reason": f"force -> motion units ({input_unit} -> "
                                               f"{output_unit})"}
    if zeros == poles:
        return {"kind": "structure", "reason": "as many zeros as poles (relative degree 0: "
                                               "an accelerance-like FRF)"}
    return {"kind": "servo", "reason": f"relative degree {poles - zeros}"
                                       + (f", units {input_unit} -> {output_unit}"
                                          if iu or ou else "")}


def _divergence(den, omega, where: str) -> str:
    """A sentence when the fit ran away (a pole far outside the band), else ''."""
    p = np.roots(den)
    if p.size == 0:
        return ""
    far = np.abs(p) > _DIVERGED_FACTOR * omega[-1]
    if not far.any() and np.all(np.isfinite(den)):
        return ""
    worst = p[np.argmax(np.abs(p))]
    return (f"{where}: the {len(den) - 1}-pole fit diverged: a pole at {worst.real:.3g}"
            f"{worst.imag:+.3g}j rad/s, {abs(worst) / omega[-1]:.3g} times the band's top "
            f"({omega[-1] / (2 * np.pi):.4g} Hz), coefficients up to "
            f"{np.max(np.abs(den)):.3g}; the structure does not suit the data")


def _aicc(rss: float, n_obs: int, k: int) -> float:
    """AICc of a Gaussian fit with weighted residual sum of squares ``rss``."""
    if rss <= 0 or n_obs - k - 1 <= 0:
        return math.nan
    return float(n_obs * math.log(rss / n_obs) + 2 * k + 2 * k * (k + 1) / (n_obs - k - 1))


def _finite_or_none(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _frf_checks(freq, G, Ghat, w, num, den, cov, zeros, delay, label):
    """The self-check of a fit against the nonparametric FRF it was fitted to.

    1. Per band part (up to 5 parts of equal line count): the weighted residual's mean
       square against the noise level of the measured FRF itself (model-free: from the
       second difference of neighbouring lines, see :func:`_frf_noise`). A part the model misses
       (a mode it does not hold) has far more residual than noise there.
    2. Per prominent peak of the measured |FRF| where the residual is far above the
       noise: the nearest model mode's frequency against the FRF peak.
    """
    checks, warn = [], []
    ok = w > 0
    r2 = np.where(ok, w * np.abs(G - Ghat) ** 2, 0.0)
    n = int(ok.sum())
    if n < 2 * _CHECK_MIN_LINES:
        return checks, warn
    noise = _frf_noise(G, w)
    if noise <= 0:
        return checks, warn
    idx = np.flatnonzero(ok)
    parts = np.array_split(idx, min(5, n // _CHECK_MIN_LINES))
    bad = []
    for part in parts:
        ratio = float(np.mean(r2[part]) / noise)
        fp = fit_percent(Ghat[part], G[part]) if part.size > 1 else math.nan
        agrees = ratio <= _PART_CHI2_LIMIT
        checks.append({"check": "tfest vs nonparametric FRF", "quantity":
                       "residual_to_noise_ratio", "band_hz": [float(freq[part[0]]),
                                                              float(freq[part[-1]])],
                       "value": ratio, "std": None, "other": 1.0, "other_std": None,
                       "fit_percent": fp, "agrees": bool(agrees)})
        if not agrees:
            bad.append((part, ratio, fp))
    if bad:
        txt = ", ".join(f"{freq[p[0]]:.4g}-{freq[p[-1]]:.4g} Hz ({ratio:.3g} times the noise, "
                        f"fit {fp:.1f}% there)" for p, ratio, fp in bad)
        warn.append(f"{label} misses the measured FRF in {txt}: the structure may lack a mode "
                    f"or zero there (limit {_PART_CHI2_LIMIT:g} times the band's noise level)")
    warn += _peak_checks(freq, G, Ghat, w, r2, noise, num, den, cov, zeros, label, checks)
    return checks, warn


def _frf_noise(G, w) -> float:
    """Weighted noise variance of the measured FRF, without a model.

    ``e_k = G_k - (G_{k-1} + G_{k+1}) / 2`` has variance 1.5 sigma^2 where the FRF is
    smooth over two lines; the median of ``w |e|^2`` (an exponential variable, median
    ``ln 2`` times its mean) ignores the few lines where a sharp peak is not smooth.
    """
    if G.size < 3:
        return 0.0
    e = G[1:-1] - 0.5 * (G[:-2] + G[2:])
    ww = w[1:-1]
    ok = ww > 0
    if not ok.any():
        return 0.0
    return float(np.median(ww[ok] * np.abs(e[ok]) ** 2)) / math.log(2) / 1.5


def _peak_checks(freq, G, Ghat, w, r2, noise, num, den, cov, zeros, label, checks):
    """Model mode vs measured FRF peak, where the residual at the peak is significant."""
    from scipy.signal import find_peaks

    mag = np.abs(G)
    if mag.size < 5 or not np.any(mag > 0):
        return []
    lm = np.log10(np.maximum(mag, 1e-300 + 1e-12 * mag.max()))
    pk, _ = find_peaks(lm, prominence=_PEAK_PROMINENCE_DEX)
    df = float(np.median(np.diff(freq))) if freq.size > 1 else 0.0
    modes = [m for m in _modes_of(num, den, cov, zeros) if not m["real"] and m["zeta"] < 0.5]
    warn = []
    for k in pk:
        if mag[k] < 0.03 * mag.max():
            continue
        lo, hi = max(k - 1, 0), min(k + 2, mag.size)
        if np.max(r2[lo:hi]) < _PEAK_RESID_LIMIT * noise:
            continue                                   # the model follows this peak
        fp = float(freq[k])
        if modes:
            m = min(modes, key=lambda m: abs(m["freq_hz"] - fp))
            fm, sm, zm = m["freq_hz"], m["freq_std_hz"], m["zeta"]
        else:
            fm, sm, zm = math.nan, None, 0.0
        s_peak = df / math.sqrt(12)
        tol = max(1.96 * math.hypot(sm or 0.0, s_peak), 2 * df, 2 * zm * fp)
        agrees = math.isfinite(fm) and abs(fm - fp) <= tol
        checks.append({"check": "tfest mode vs FRF peak", "quantity": "freq_hz", "value": fm,
                       "std": sm, "other": fp, "other_std": s_peak, "agrees": bool(agrees)})
        if not agrees:
            near = f"the nearest model mode is at {fm:.4g} Hz" if math.isfinite(fm) else \
                "the model has no lightly damped mode"
            warn.append(f"{label}: the measured FRF peaks at {fp:.4g} Hz where the residual is "
                        f"far above the noise, and {near} (tolerance {tol:.3g} Hz: the larger of "
                        f"1.96 combined sigma, two lines and the half-power width); a mode may "
                        f"be missing: try more poles")
    return warn


# ---------------------------------------------------------------------------
# input checks
# ---------------------------------------------------------------------------
def _check_orders(poles: Any, zeros: Any) -> tuple[int, int]:
    for name, v in (("poles", poles), ("zeros", zeros)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ParameterError(f"{name} must be a non-negative integer, got {v!r}")
    if poles < 1:
        raise ParameterError(f"poles must be at least 1, got {poles}")
    if zeros > poles:
        raise ParameterError(
            f"more zeros ({zeros}) than poles ({poles}): the model would be improper; "
            f"expected zeros <= poles"
        )
    return int(poles), int(zeros)


def _check_delay(delay: Any) -> tuple[str, float]:
    if delay is None:
        return "none", 0.0
    if isinstance(delay, str):
        if delay.strip().lower() == "auto":
            return "auto", 0.0
        try:
            delay = float(delay)
        except ValueError:
            raise ParameterError(
                f"invalid delay {delay!r}: expected 'auto', a number of seconds or None"
            ) from None
    try:
        d = float(delay)
    except (TypeError, ValueError):
        raise ParameterError(
            f"invalid delay {delay!r}: expected 'auto', a number of seconds or None"
        ) from None
    if not np.isfinite(d) or d < 0:
        raise ParameterError(f"delay must be a finite number of seconds >= 0, got {delay!r}")
    return "fixed", d


def _as_frf(data, input, output, spectrum, frf_options):
    """The FRF to fit, the channel names, and the input auto-spectrum of a
    full-record FRF (None for Welch FRFs and FRFs given directly)."""
    if isinstance(data, Record):
        inp = input or _only_role(data, "input")
        out = output or _only_role(data, "output")
        from ..estimate.spectral import cross_spectral_matrix
        from ..estimate.spectral import frf as _frf

        opts = dict(frf_options or {})
        src = data.provenance.source or data.id
        try:
            welch = _frf(data, inp, out, **{"spectrum": "welch", **opts})
        except EstimationError as exc:      # name the file, as every CLI message must
            if src and str(src) not in str(exc):
                raise EstimationError(f"{src}: {exc}") from exc
            raise
        mode = spectrum
        if mode == "auto":
            mode = "welch" if data.kind in ("random", "gust") else "full"
        if mode == "welch":
            return welch, inp, out, None, None
        x = np.vstack([data[inp], data[out]])
        detrend = opts.get("detrend", "constant")
        f, S, _ = cross_spectral_matrix(x, data.fs, window="boxcar", nperseg=data.n_samples,
                                        overlap=0.0, detrend=detrend)
        gxx = S[0, 0].real
        ok = gxx > 0
        H = np.where(ok, S[0, 1] / np.where(ok, gxx, 1.0), np.nan)
        coh = np.interp(f, welch.freq, welch.coherence_of(out, inp))
        params = {"spectrum": "full record", "window": "boxcar", "nperseg": data.n_samples,
                  "n_averages": 1, "detrend": detrend, "resolution_hz": data.fs / data.n_samples,
                  "coherence_from": {k: welch.params.get(k) for k in
                                     ("nperseg", "window", "overlap", "n_averages")}}
        # the history names the FRF the fit uses (the Welch one only lends its coherence)
        import dataclasses

        step = {"step": "frf", "inputs": [inp], "outputs": [out], "fs": float(data.fs),
                "estimator": "H1", **params, "kind": welch.params.get("kind", data.kind)}
        prov = dataclasses.replace(data.provenance,
                                   history=tuple(data.provenance.history) + (step,))
        frf = FRF(f, H, [inp], [out], coherence=coh, estimator="H1",
                  input_units=[data.unit(inp)], output_units=[data.unit(out)],
                  params=params, provenance=prov)
        return frf, inp, out, gxx, _input_dft(data[inp], detrend, f.size)
    if not isinstance(data, FRF):
        raise ParameterError(
            f"tfest needs an FRF or a Record, got {type(data).__name__}"
        )
    inp = input if input is not None else (data.inputs[0] if len(data.inputs) == 1 else None)
    out = output if output is not None else (data.outputs[0] if len(data.outputs) == 1 else None)
    if inp is None or out is None:
        which = "input" if inp is None else "output"
        names = data.inputs if inp is None else data.outputs
        raise ParameterError(f"FRF has several {which}s ({', '.join(names)}); name one")
    data._in(inp), data._out(out)   # ChannelError naming the available ones
    return data, inp, out, None, None


def _input_dft(u: np.ndarray, detrend: Any, n_lines: int) -> np.ndarray | None:
    """DFT of the (detrended) input on the full-record lines, for the transient term."""
    import scipy.signal as sig

    u = np.asarray(u, dtype=float)
    if detrend in ("constant", "linear"):
        u = sig.detrend(u, type=detrend)
    U = np.fft.rfft(u)
    return U if U.size == n_lines else None


def _only_role(rec: Record, role: str) -> str:
    names = rec.by_role(role)
    if len(names) == 1:
        return names[0]
    src = f" in {rec.provenance.source}" if rec.provenance.source else ""
    raise ChannelError(
        f"name the {role} channel{src}: {len(names)} channels have role {role!r}; "
        f"available: {', '.join(rec.names)}"
    )


def _band_mask(freq, fmin, fmax, frf: FRF, coh, min_coherence) -> tuple[np.ndarray, str]:
    """Lines to fit, and how the band was chosen.

    An open band edge defaults to the edge of the coherent band: the
    longest run of lines whose running-median coherence reaches
    ``min_coherence`` (the excited band: a sweep to 10 Hz logged at 1 kHz
    has nothing but noise above 10 Hz, where ``Y/U`` is huge and
    meaningless and single noisy lines reach any coherence), or to the
    FRF's lines above 0 Hz when there is no coherence.
    """
    pos = freq > 0
    if not pos.any():
        raise EstimationError("FRF has no lines above 0 Hz")
    run = _coherent_run(coh, pos, min_coherence) if coh is not None else None
    if (fmin is None or fmax is None) and run is not None:
        good = freq[run[0]:run[1]]
        rule = (f"open edges set to the coherent band (longest run of lines whose 9-line "
                f"running median coherence is >= {min_coherence:g})")
    else:
        good = freq[pos]
        rule = "open edges set to the FRF's lines above 0 Hz"
    if fmin is not None and fmax is not None:
        rule = "given"
    lo = good[0] if fmin is None else float(fmin)
    hi = good[-1] if fmax is None else float(fmax)
    if fmin is None and fmax is not None and lo >= hi:
        lo = freq[pos][0]
    if fmax is None and fmin is not None and hi <= lo:
        hi = freq[pos][-1]
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo < 0 or hi <= lo:
        raise ParameterError(
            f"invalid band fmin={fmin!r}, fmax={fmax!r}: expected 0 <= fmin < fmax")
    sel = pos & (freq >= lo) & (freq <= hi)
    if not sel.any():
        raise ParameterError(
            f"band {lo:g}..{hi:g} Hz contains no FRF line; the FRF {frf.inputs[0]}->"
            f"{frf.outputs[0]} spans {freq[0]:g}..{freq[-1]:g} Hz"
        )
    return sel, rule


def _coherent_run(coh, pos, threshold, half=4):
    """(start, stop) indices of the longest run of coherent lines, or None."""
    c = np.where(pos, coh, 0.0)
    if c.size > 2 * half + 1:
        from scipy.ndimage import median_filter

        c = median_filter(c, size=2 * half + 1, mode="nearest")
    ok = np.r_[False, c >= threshold, False].astype(int)
    edges = np.flatnonzero(np.diff(ok))
    if edges.size == 0:
        return None
    starts, stops = edges[::2], edges[1::2]
    k = int(np.argmax(stops - starts))
    return int(starts[k]), int(stops[k])


def _weights(weight, G, coh, freq_all, sel, min_coherence, where, n_avg, input_psd=None):
    """Per-line weights and a description for the params record."""
    if isinstance(weight, str):
        check_option("weight", weight, ("coherence", "uniform"))
        if coh is not None:
            _check_coherent(coh, min_coherence, where, freq_all[sel])
        if weight == "coherence" and input_psd is not None:
            if not np.any(input_psd > 0):
                raise EstimationError(f"{where}: the input has no power in the band")
            return input_psd / np.max(input_psd), (
                "input auto-spectrum (full-record FRF: var(Y/U) = Gnn/Gxx, white noise)")
        if weight == "uniform" or coh is None:
            desc = "uniform" if weight == "uniform" else "uniform (FRF carries no coherence)"
            return np.ones(G.size), desc
        c = np.clip(coh, 1e-12, _COH_CEIL)
        var = np.abs(G) ** 2 * (1 - c) / c / max(float(n_avg or 1), 1.0)
        var = _smooth(var, 4)
        floor = 1e-12 * np.max(var) if np.max(var) > 0 else 1e-300
        w = 1.0 / np.maximum(var, floor)
        return w / np.max(w), "coherence: 1/var(H1), var = |G|^2 (1-coh)/(n_avg coh)"
    arr = np.asarray(weight, dtype=float)
    if arr.shape == freq_all.shape:
        arr = arr[sel]
    if arr.shape != G.shape:
        raise ParameterError(
            f"weight array has {np.asarray(weight).size} values; expected one per FRF line "
            f"({freq_all.size}) or per band line ({G.size})"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or not np.any(arr > 0):
        raise ParameterError("weights must be finite, >= 0 and not all zero")
    return arr / arr.max(), "user"


def _check_coherent(coh, min_coherence, where, freq):
    if not np.any(coh >= min_coherence):
        raise EstimationError(
            f"{where}: no coherent data in {freq[0]:g}..{freq[-1]:g} Hz: coherence below "
            f"{min_coherence:g} everywhere (max {np.nanmax(coh):.3f}); the output does not "
            f"respond to the input in this band, refusing to fit noise"
        )


def _weakly_excited(freq: np.ndarray, input_psd: np.ndarray | None,
                    floor_db: float = 30.0) -> str:
    """A note when part of the band has (almost) no input power, else ''."""
    if input_psd is None or not np.any(input_psd > 0):
        return ""
    low = input_psd < 10 ** (-floor_db / 10) * np.max(input_psd)
    if np.mean(low) <= 0.1:
        return ""
    return (f"the input has almost no power ({floor_db:g} dB below its peak) on "
            f"{100 * np.mean(low):.0f}% of the band lines ({freq[low][0]:g}..{freq[low][-1]:g} "
            f"Hz): those lines are noise; fit the excited band only")


def _smooth(x: np.ndarray, half: int) -> np.ndarray:
    if x.size <= 2 * half + 1:
        return np.full_like(x, np.mean(x))
    k = np.ones(2 * half + 1)
    num = np.convolve(x, k, mode="same")
    cnt = np.convolve(np.ones_like(x), k, mode="same")
    return num / cnt


def _parse_fixed(fixed, poles, zeros) -> tuple[np.ndarray, np.ndarray]:
    """Descending-power arrays with the fixed values, NaN where free."""
    num = np.full(zeros + 1, np.nan)
    den = np.full(poles + 1, np.nan)
    den[0] = 1.0
    if not fixed:
        return num, den
    unknown = set(fixed) - {"num", "den"}
    if unknown:
        raise ParameterError(
            f"invalid fixed key(s) {sorted(unknown)}: expected 'num' and/or 'den'")
    for key, arr in (("num", num), ("den", den)):
        spec = fixed.get(key)
        if spec is None:
            continue
        items = spec.items() if isinstance(spec, Mapping) else enumerate(spec)
        if not isinstance(spec, Mapping) and len(spec) != arr.size:
            raise ParameterError(
                f"fixed[{key!r}] has {len(spec)} entries; expected {arr.size} "
                f"(descending powers, None for free)"
            )
        for i, v in items:
            if v is None:
                continue
            i = int(i)
            if not 0 <= i < arr.size:
                raise ParameterError(f"fixed[{key!r}] index {i} outside 0..{arr.size - 1}")
            v = float(v)
            if not np.isfinite(v):
                raise ParameterError(f"fixed[{key!r}][{i}] must be finite, got {v!r}")
            if key == "den" and i == 0 and v != 1.0:
                raise ParameterError(f"den[0] is always 1 (monic denominator), got {v!r}")
            arr[i] = v
    return num, den


# ---------------------------------------------------------------------------
# numerics
# ---------------------------------------------------------------------------
def _pv(c_asc: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Evaluate a polynomial given in ascending powers (Horner, elementwise:
    no BLAS call, which would start threads for a 3-term product)."""
    out = np.full(x.shape, c_asc[-1], dtype=complex)
    for c in c_asc[-2::-1]:
        out = out * x + c
    return out


def _unsupported_modes(modes: list, f_lo: float, f_hi: float, what: str) -> list[str]:
    """Sentences for the pole pairs the data do not support as modes: outside the band
    fitted (nothing measured there constrains them) or with a damping not 1σ from zero
    (a pair the fit spends on a residual ripple)."""
    out = []
    for m in modes:
        if m.get("real") or m.get("freq_hz") is None:
            continue
        f, z, zs = m["freq_hz"], m.get("zeta"), m.get("zeta_std")
        text = format_uncertain(f, m.get("freq_std_hz"), "Hz")
        if not f_lo <= f <= f_hi:
            out.append(f"{what}: the pole pair at {text} lies outside the band fitted "
                       f"({f_lo:.4g}..{f_hi:.4g} Hz): no measured line constrains it; do "
                       "not read it as a mode (fewer poles, or a wider band)")
        elif z is not None and zs is not None and math.isfinite(zs) and abs(z) < zs:
            out.append(f"{what}: the pole pair at {text} has a damping ratio "
                       f"{format_uncertain(z, zs)} not distinguishable from zero: the data "
                       "hardly determine this pair (a weakly excited mode, or a ripple of "
                       "the residual); do not read its damping")
    return out


def _modes_of(num, den, cov, zeros) -> list[dict]:
    """Mode rows of a fit from its denominator and coefficient covariance."""
    out = []
    n = len(den) - 1
    dden = np.polyder(den)
    a = slice(zeros + 1, zeros + 1 + n)
    cov_a = cov[a, a]
    powers = np.arange(n - 1, -1, -1)         # cov_a is over den[1:]: powers n-1..0
    for p in _sorted_roots(den):
        if p.imag < 0:
            continue
        wn = abs(p)
        zeta = -p.real / wn if wn > 0 else 1.0
        dp = -(p ** powers) / np.polyval(dden, p)
        if wn > 0:
            dwn = (np.conj(p) / wn * dp).real
            dzeta = -dp.real / wn + p.real / wn**2 * dwn
        else:
            dwn = dzeta = np.zeros(n)
        var_wn = float(dwn @ cov_a @ dwn)
        var_z = float(dzeta @ cov_a @ dzeta)
        is_real = abs(p.imag) <= 1e-12 * max(wn, 1.0)
        out.append(mode_row(
            wn / (2 * np.pi), 1.0 if is_real else zeta,
            freq_std_hz=math.sqrt(max(var_wn, 0.0)) / (2 * np.pi),
            zeta_std=0.0 if is_real else math.sqrt(max(var_z, 0.0)), real=bool(is_real)))
    return sorted(out, key=lambda m: m["freq_hz"])


def _sorted_roots(c_desc: np.ndarray) -> np.ndarray:
    r = np.roots(c_desc)
    return r[np.lexsort((r.imag, np.abs(r)))]


def _unstable(den_asc: np.ndarray) -> bool:
    return bool(np.any(np.roots(den_asc[::-1]).real >= 0))


def _reflect(den_asc: np.ndarray) -> np.ndarray:
    """Mirror right-half-plane poles into the left half plane (monic)."""
    p = np.roots(den_asc[::-1])
    mag = np.abs(p)
    re = -np.maximum(np.abs(p.real), _MIN_REFLECT_DAMPING * np.maximum(mag, 1e-6))
    return np.real(np.poly(re + 1j * p.imag))[::-1]


def _fmt_roots(den_asc: np.ndarray) -> str:
    return ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in np.roots(den_asc[::-1]))


def _phase_slope_delay(omega, ratio, w) -> float:
    """Delay (s) from the slope of the unwrapped phase of ``ratio`` (LS through 0)."""
    ph = np.unwrap(np.angle(ratio))
    ph -= 2 * np.pi * np.round(ph[0] / (2 * np.pi))
    return float(-np.sum(w * omega * ph) / np.sum(w * omega**2))


def _shift(q, omega, tau):
    return None if q is None else q * np.exp(1j * omega * tau)


def _sanathanan_koerner(sigma, G, w, numf, denf, q=None):
    """Levy fit then SK iterations; ascending scaled coefficients.

    With a transient regressor ``q`` (1/U) the equation error is
    ``N + q I - G D`` and the ``n`` coefficients of ``I`` are returned too
    (an empty array without ``q``).
    """
    m, n = numf.size - 1, denf.size - 1
    free_b = np.isnan(numf)
    free_a = np.isnan(denf[:-1])
    Vn = sigma[:, None] ** np.arange(m + 1)
    Vd = sigma[:, None] ** np.arange(n)
    # known part moved to the right-hand side
    den_known = sigma**n + _pv(np.where(free_a, 0.0, denf[:-1]), sigma)
    num_known = _pv(np.where(free_b, 0.0, numf), sigma)
    A_c = np.hstack([Vn[:, free_b], -G[:, None] * Vd[:, free_a]]
                    + ([q[:, None] * Vd] if q is not None else []))
    n_ab = int(free_b.sum() + free_a.sum())
    tr = np.zeros(n if q is not None else 0)
    rhs_c = G * den_known - num_known
    sw = np.sqrt(w)
    den = np.where(np.isnan(denf), 0.0, denf)
    num = np.where(np.isnan(numf), 0.0, numf)
    prev = None
    it = 0
    inv_d = np.ones(sigma.size)
    for it in range(1, _SK_MAX_ITER + 1):
        r = sw * inv_d
        A = A_c * r[:, None]
        b = rhs_c * r
        Ar = np.vstack([A.real, A.imag])
        br = np.concatenate([b.real, b.imag])
        cn = np.linalg.norm(Ar, axis=0)
        cn[cn == 0] = 1.0
        x = np.linalg.lstsq(Ar / cn, br, rcond=None)[0] / cn
        num[free_b] = x[:free_b.sum()]
        den[:-1][free_a] = x[free_b.sum():n_ab]
        tr = x[n_ab:].copy()
        den[-1] = 1.0
        D = _pv(den, sigma)
        if not np.all(np.isfinite(D)) or np.any(D == 0):
            break
        inv_d = 1.0 / np.abs(D)
        if prev is not None and np.max(np.abs(x - prev)) <= _SK_TOL * max(1.0, np.max(np.abs(x))):
            break
        prev = x
    return num.copy(), den.copy(), tr, it


def _covariance(J, r, kind, n_lines) -> np.ndarray:
    """Parameter covariance from the Jacobian and residuals at the optimum."""
    n_obs, p = J.shape
    dof = max(n_obs - p, 1)
    JtJ = J.T @ J
    d = np.sqrt(np.diag(JtJ))
    d[d == 0] = 1.0
    Binv = np.linalg.pinv(JtJ / np.outer(d, d)) / np.outer(d, d)
    if kind == "classic":
        return Binv * (r @ r) / dof
    F = n_lines
    # leverage of each line (Re and Im rows together): a lightly damped mode is carried
    # by a few lines whose residuals the fit itself shrinks, so the plain sandwich is too
    # small (1.645 sigma covered 0.77 of the frequencies); the jackknife (HC3) score
    # r / (1 - h) undoes that shrinkage
    h = np.einsum("ij,jk,ik->i", J, Binv, J)
    h_line = np.clip(h[:F] + h[F:], 0.0, _MAX_LEVERAGE)
    r = r / np.r_[1 - h_line, 1 - h_line]
    g = J[:F] * r[:F, None] + J[F:] * r[F:, None]     # score of each line (Re and Im together)
    lags = int(np.floor(4 * (F / 100.0) ** (2 / 9)))
    omega = g.T @ g
    for lag in range(1, min(lags, F - 1) + 1):
        gam = g[lag:].T @ g[:-lag]
        omega += (1 - lag / (lags + 1)) * (gam + gam.T)
    return Binv @ omega @ Binv * (n_obs / dof)


def _embed_cov(cov_free, free_b_asc, free_a_asc, has_tau, zeros, poles) -> np.ndarray:
    """Covariance over [num desc (m+1), den[1:] desc (n), delay] from the free part."""
    size = zeros + 1 + poles + 1
    full = np.zeros((size, size))
    # positions in the full (descending) vector
    pos_b = [zeros - k for k in range(zeros + 1) if free_b_asc[k]]
    pos_a = [zeros + 1 + (poles - 1 - k) for k in range(poles) if free_a_asc[k]]
    pos = pos_b + pos_a + ([size - 1] if has_tau else [])
    idx = np.array(pos, dtype=int)
    full[np.ix_(idx, idx)] = cov_free
    return full


@dataclass
class _Fit:
    num_s: np.ndarray
    den_s: np.ndarray
    taub: float
    resid: np.ndarray
    jac: np.ndarray
    converged: bool
    iterations: int
    message: str
    coef_map: np.ndarray | None = None   # d(free coefficients)/d(params), stable path
    transient: np.ndarray = field(default_factory=lambda: np.zeros(0))  # I, ascending, scaled

    def to_coefficient_cov(self, cov: np.ndarray) -> np.ndarray:
        if self.coef_map is None:
            return cov
        return self.coef_map @ cov @ self.coef_map.T


class _OutputError:
    """Weighted complex output error ``sqrt(w) (G - N/D e^{-sigma taub} - q I/D)``.

    The parameter vector is ``[free num, free den (or log factors), delay,
    I]``: the transient coefficients (only with a regressor ``q``) come last.
    """

    def __init__(self, sigma, G, sw, numf, denf, tau_free, w0, q=None):
        self.sigma, self.G, self.sw = sigma, G, sw
        self.numf, self.denf = numf, denf
        self.free_b = np.isnan(numf)
        self.free_a = np.isnan(denf[:-1])
        self.tau_free = tau_free
        self.m, self.n = numf.size - 1, denf.size - 1
        self.Vn = sigma[:, None] ** np.arange(self.m + 1)
        self.Vd = sigma[:, None] ** np.arange(self.n + 1)
        self.q = q
        self.nt = self.n if q is not None else 0
        self.Q = q[:, None] * self.Vd[:, :self.n] if q is not None else None

    def _tr(self, theta):
        return theta[theta.size - self.nt:] if self.nt else np.zeros(0)

    def _total(self, N, D, E, c):
        """Plant response and plant + transient response."""
        Gp = N / D * E
        return Gp, (Gp + self.Q @ c / D if self.nt else Gp)

    def _tr_cols(self, D):
        return [self.Q / D[:, None]] if self.nt else []

    # -- plain coefficients -------------------------------------------------
    def _unpack(self, theta, taub0):
        nb = self.free_b.sum()
        na = self.free_a.sum()
        num = np.where(self.free_b, 0.0, self.numf)
        num[self.free_b] = theta[:nb]
        den = np.where(np.isnan(self.denf), 0.0, self.denf)
        den[:-1][self.free_a] = theta[nb:nb + na]
        taub = theta[nb + na] if self.tau_free else taub0
        return num, den, taub

    def _stack(self, z):
        return np.concatenate([z.real, z.imag])

    def _model(self, num, den, taub):
        N = _pv(num, self.sigma)
        D = _pv(den, self.sigma)
        E = np.exp(-self.sigma * taub) if taub else 1.0
        return N, D, E

    def _resid(self, theta, taub0):
        num, den, taub = self._unpack(theta, taub0)
        N, D, E = self._model(num, den, taub)
        _, Gt = self._total(N, D, E, self._tr(theta))
        return self._stack(self.sw * (self.G - Gt))

    def _jac(self, theta, taub0):
        num, den, taub = self._unpack(theta, taub0)
        N, D, E = self._model(num, den, taub)
        Gh, Gt = self._total(N, D, E, self._tr(theta))
        cols = [self.Vn[:, self.free_b] * (E / D)[:, None],
                -self.Vd[:, :-1][:, self.free_a] * (Gt / D)[:, None]]
        if self.tau_free:
            cols.append((-self.sigma * Gh)[:, None])
        dG = np.hstack(cols + self._tr_cols(D))
        return self._stack(-self.sw[:, None] * dG)

    def solve_coefficients(self, num, den, taub, max_iter, tr0=None) -> _Fit:
        from scipy.optimize import least_squares

        theta0 = np.concatenate([num[self.free_b], den[:-1][self.free_a],
                                 [taub] if self.tau_free else [],
                                 _tr0(tr0, self.nt)])
        kw = dict(jac=lambda th: self._jac(th, taub), max_nfev=max_iter,
                  xtol=1e-12, ftol=1e-12, gtol=1e-12, x_scale="jac")
        if self.tau_free:
            lb = np.full(theta0.size, -np.inf)
            it = theta0.size - self.nt - 1
            lb[it] = 0.0
            theta0[it] = max(theta0[it], 0.0)
            res = least_squares(lambda th: self._resid(th, taub), theta0, method="trf",
                                bounds=(lb, np.inf), **kw)
        else:
            res = least_squares(lambda th: self._resid(th, taub), theta0, method="lm", **kw)
        num_f, den_f, taub_f = self._unpack(res.x, taub)
        return _Fit(num_f, den_f, float(taub_f), res.fun, res.jac, res.status > 0,
                    int(res.njev or res.nfev), _status_message(res, max_iter),
                    transient=self._tr(res.x).copy())

    # -- Hurwitz factors ------------------------------------------------------
    def _factors(self, u):
        """Ascending coefficient arrays of the stable factors."""
        e = np.exp(u)
        facs = [np.array([e[2 * i], e[2 * i + 1], 1.0]) for i in range(self.n // 2)]
        if self.n % 2:
            facs.append(np.array([e[-1], 1.0]))
        return facs

    def _den_from_u(self, u):
        out = np.array([1.0])
        for f in self._factors(u):
            out = np.polynomial.polynomial.polymul(out, f)
        return out

    def _unpack_u(self, theta, taub0):
        nb = self.free_b.sum()
        num = np.where(self.free_b, 0.0, self.numf)
        num[self.free_b] = theta[:nb]
        u = theta[nb:nb + self.n]
        taub = theta[nb + self.n] if self.tau_free else taub0
        return num, u, taub

    def _resid_u(self, theta, taub0):
        num, u, taub = self._unpack_u(theta, taub0)
        N, D, E = self._model(num, self._den_from_u(u), taub)
        _, Gt = self._total(N, D, E, self._tr(theta))
        return self._stack(self.sw * (self.G - Gt))

    def _jac_u(self, theta, taub0):
        num, u, taub = self._unpack_u(theta, taub0)
        den = self._den_from_u(u)
        N, D, E = self._model(num, den, taub)
        Gp, Gh = self._total(N, D, E, self._tr(theta))    # Gh: plant + transient
        e = np.exp(u)
        cols = [self.Vn[:, self.free_b] * (E / D)[:, None]]
        s = self.sigma
        for i, f in enumerate(self._factors(u)):
            Fi = _pv(f, s)
            if f.size == 3:
                cols.append((-Gh / Fi * e[2 * i])[:, None])
                cols.append((-Gh / Fi * e[2 * i + 1] * s)[:, None])
            else:
                cols.append((-Gh / Fi * e[-1])[:, None])
        if self.tau_free:
            cols.append((-s * Gp)[:, None])
        return self._stack(-self.sw[:, None] * np.hstack(cols + self._tr_cols(D)))

    def _coef_map(self, u):
        """d(den[:-1] ascending)/du by products of the other factors."""
        facs = self._factors(u)
        e = np.exp(u)
        P = np.polynomial.polynomial.polymul
        cols = []
        for i, f in enumerate(facs):
            other = np.array([1.0])
            for j, g in enumerate(facs):
                if j != i:
                    other = P(other, g)
            if f.size == 3:
                cols.append(P(other, [e[2 * i]]))
                cols.append(P(other, [0.0, e[2 * i + 1]]))
            else:
                cols.append(P(other, [e[-1]]))
        M = np.zeros((self.n, self.n))
        for k, c in enumerate(cols):
            c = np.asarray(c)[:self.n]
            M[:c.size, k] = c
        return M

    def solve_stable(self, num, den_stable, taub, max_iter, tr0=None) -> _Fit:
        from scipy.optimize import least_squares

        u0 = _hurwitz_params(den_stable)
        nb = self.free_b.sum()
        theta0 = np.concatenate([num[self.free_b], u0, [max(taub, 0.0)] if self.tau_free else [],
                                 _tr0(tr0, self.nt)])
        lb = np.concatenate([np.full(nb, -np.inf), np.full(self.n, _U_MIN),
                             [0.0] if self.tau_free else [], np.full(self.nt, -np.inf)])
        ub = np.concatenate([np.full(nb, np.inf), np.full(self.n, _U_MAX),
                             [np.inf] if self.tau_free else [], np.full(self.nt, np.inf)])
        theta0 = np.clip(theta0, lb + 1e-9 * (lb > -np.inf), ub - 1e-9 * (ub < np.inf))
        res = least_squares(lambda th: self._resid_u(th, taub), theta0, method="trf",
                            jac=lambda th: self._jac_u(th, taub), bounds=(lb, ub),
                            max_nfev=max_iter, xtol=1e-12, ftol=1e-12, gtol=1e-12,
                            x_scale="jac")
        num_f, u, taub_f = self._unpack_u(res.x, taub)
        den_f = self._den_from_u(u)
        p = res.x.size
        Mu = self._coef_map(u)
        cmap_full = np.zeros((p, p))
        cmap_full[:nb, :nb] = np.eye(nb)
        cmap_full[nb:nb + self.n, nb:nb + self.n] = Mu
        rest = nb + self.n
        cmap_full[rest:, rest:] = np.eye(p - rest)        # delay and transient unchanged
        return _Fit(num_f, den_f, float(taub_f), res.fun, res.jac, res.status > 0,
                    int(res.njev or res.nfev), _status_message(res, max_iter), cmap_full,
                    self._tr(res.x).copy())


def _tr0(tr0, nt):
    if not nt:
        return np.zeros(0)
    return np.zeros(nt) if tr0 is None or np.size(tr0) != nt else np.asarray(tr0, float)


def _hurwitz_params(den_asc: np.ndarray) -> np.ndarray:
    """Log-coefficients of quadratic (and one linear) factors of a stable den."""
    p = np.roots(den_asc[::-1])
    cplx = sorted([z for z in p if z.imag > 1e-12 * max(abs(z), 1.0)], key=abs)
    real = sorted([z.real for z in p if abs(z.imag) <= 1e-12 * max(abs(z), 1.0)])
    quads = [(abs(z) ** 2, -2 * z.real) for z in cplx]
    while len(real) >= 2:
        r1, r2 = real.pop(0), real.pop(0)
        quads.append((r1 * r2, -(r1 + r2)))
    u = []
    for c0, c1 in quads:
        u += [math.log(max(c0, 1e-300)), math.log(max(c1, 1e-300))]
    if real:
        u.append(math.log(max(-real[0], 1e-300)))
    return np.clip(np.array(u, dtype=float), _U_MIN, _U_MAX)


def _status_message(res, max_iter) -> str:
    if res.status > 0:
        return f"converged ({res.message.rstrip('.')})"
    if res.status == 0:
        return (f"did not converge: stopped after {res.nfev} model evaluations "
                f"(max_iter={max_iter}); the best model found is returned")
    return f"did not converge: {res.message}"
