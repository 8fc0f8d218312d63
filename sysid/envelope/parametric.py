"""A grey-box model against dynamic pressure, and the flutter onset it predicts.

An aeroelastic model's matrices depend on the dynamic pressure ``q``: with
quasi-steady aerodynamics the stiffness and damping terms grow with ``q``
and the modal frequencies and damping ratios move with it. Written as

``A(q) = A0 + q A1 + q^2 A2``,   ``B(q) = B0 + q B1``

with the structure (free entries) of a grey-box model file, the model of
every run of a clearance series is one parametric model, fitted jointly to
the FRFs of all runs (:func:`fit_parametric`). Its eigenvalues, followed
against ``q``, give the flutter onset: the first ``q`` above the runs where
an eigenvalue crosses into the right half-plane (:func:`onset_draws`). The
interval comes from the coefficients' covariance, by Monte Carlo over it
(the onset is a strongly non-linear function of the coefficients, so the
delta method would be symmetric where the truth is not).

The fit is a continuation in the data: first the runs at the ``q`` nearest
the model file's (log-magnitudes, then complex logarithms
``log(H_model / H_measured)``), then one more dynamic pressure at a time,
each stage starting from the last and each entry allowed the polynomial
degree the ``q`` seen so far support. The polynomial ties a weakly excited
run (wind-off, where a surface barely moves the pitch mode) to its
neighbours, where a model of that run alone would wander off.

Residuals are weighted by the inverse of the FRF's random error: the
standard deviation of ``log|H|`` (and of the phase, radians) of a Welch
estimate is ``sqrt((1 - g) / (2 n_d g))`` with ``g`` the coherence and
``n_d`` the effective number of averages (Bendat & Piersol). The
coefficient covariance is the sandwich ``N^-1 M N^-1`` whose middle term
sums the lines' scores with Newey-West weights within each run (neighbouring
Welch lines are correlated through the window), so it holds when the
weights are not exact.

Polynomial degrees: ``order`` (1 or 2) for the free entries of ``A``, 1 for
those of ``B`` (the forcing of a surface is inertial plus aerodynamic, affine
in ``q``), 0 for ``C`` and ``D``; never more than the number of distinct
``q`` that see the entry, minus one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.linalg
import scipy.optimize

from ..core import Record, Result
from ..errors import DataError, EstimationError, ParameterError
from ..fit.greybox import (
    default_nperseg,
    measured_frf,
    prepare_runs,
    select_lines,
)
from ..goodness import fit_percent
from ..models import StateSpaceModel

__all__ = ["ParametricFit", "fit_parametric", "coupling_entries", "onset_draws", "draw_vectors",
           "first_crossings"]

#: The joint fit's solver: Levenberg-Marquardt (MINPACK's QR of the Jacobian, not the
#: SVD per iteration of the trust-region reflective method: no bounds are needed)
_METHOD = "lm"

#: Coherence cap of the weights (a line with coherence 0.999 is not 100x better).
_COHERENCE_CAP = 0.99


@dataclass
class _QRun:
    id: str
    q: float
    fs: float
    excited: int                  # model input index
    freq: np.ndarray              # (L,)
    H: np.ndarray                 # (p, L) measured
    w: np.ndarray                 # (p, L) 1 / std of log H
    hold: Any = None              # (L,) the hold's factor on the sampled FRF
    s: Any = None                 # (L,) j omega


def _blocks(model: StateSpaceModel) -> list[int]:
    """Modal block of each state: a fixed kinematic row ``x_i' = x_j`` joins i and j."""
    n = model.n_states
    block = list(range(n))
    A = np.asarray(model.A)
    for i in range(n):
        nz = np.flatnonzero(A[i])
        if nz.size == 1 and A[i, nz[0]] == 1.0 and not model.free["A"][i].any():
            a, b = block[i], block[int(nz[0])]
            block = [a if x == b else x for x in block]
    return block


def coupling_entries(model: StateSpaceModel) -> list[str]:
    """Free entries of ``A`` that couple two modal blocks (``A[row,col]`` names):
    without one, ``A(q)`` keeps the modes apart and cannot flutter."""
    blk = _blocks(model)
    return [f"A[{model.states[i]},{model.states[j]}]"
            for i, j in zip(*np.nonzero(model.free["A"])) if blk[i] != blk[j]]


def _prepare(model, runs, q_values, fmin, fmax, nperseg, min_coherence) -> list[_QRun]:
    prepared = prepare_runs(model, runs, None)
    out = []
    for rec, run, q in zip(runs, prepared, q_values):
        nps = nperseg or default_nperseg(rec)
        fr, excited = measured_frf(rec, run, model.outputs, nps, "H1")
        lines, _ = select_lines(fr, excited, fmin, fmax, run.fs, min_coherence)
        if lines.size < 5:
            raise DataError(f"{run.id}: only {lines.size} FRF lines in the band with coherence "
                            f">= {min_coherence}; the run cannot inform the model")
        n_d = float(fr.params.get("n_averages_effective") or fr.params.get("n_averages") or 1)
        H = fr.data[:, 0][:, lines]
        g = np.clip(fr.coherence[:, 0][:, lines], 0.0, _COHERENCE_CAP)
        w = np.where(g >= min_coherence, np.sqrt(2 * n_d * g / (1 - g)), 0.0)
        out.append(_QRun(run.id, float(q), run.fs, model.inputs.index(run.excited),
                         fr.freq[lines], H, w))
    return out


@dataclass(eq=False)
class ParametricFit(Result):
    """A grey-box model whose free entries are polynomials in the dynamic pressure.

    Attributes
    ----------
    model : StateSpaceModel
        The prior (the model file), whose fixed entries hold at every ``q``.
    names : list of str
        The free entries (``A[row,col]``, ``B[row,input]``).
    degree : list of int
        Polynomial degree of each entry in ``q``.
    coefficients : list of list of float
        Per entry, the coefficients of ``1, q, q^2, ...`` (raw powers of q).
    covariance : ndarray
        Covariance of all coefficients, in the order of ``coefficients``
        flattened (entries with degree -1 are held at the prior).
    q_runs : dict
        ``run id -> q`` of the runs fitted.
    per_q : list of dict
        The fitted model at each measured ``q``: ``{q, runs, values}`` (entry -> value).
    fit : dict
        ``{cost, nfev, converged, n_lines, n_parameters, order, fit_percent (per run),
        stages, not_identified}``.
    """

    model: StateSpaceModel
    names: list[str]
    degree: list[int]
    coefficients: list[list[float]]
    covariance: np.ndarray
    q_runs: dict
    per_q: list[dict]
    fit: dict = field(default_factory=dict)
    _par: Any = None
    _basis: Any = None            # the fit's unit-free basis t = (q - qc) / qs
    _theta: Any = None            # the fitted vector in it
    _cov_t: Any = None            # its covariance

    @property
    def q_measured(self) -> list[float]:
        return sorted(set(self.q_runs.values()))

    def _values(self, q_grid, coef_flat=None) -> np.ndarray:
        """Entry values (G, K) over ``q_grid``: the polynomials, the prior elsewhere."""
        q_grid = np.atleast_1d(np.asarray(q_grid, float))
        flat = self._flat() if coef_flat is None else np.asarray(coef_flat, float)
        vals = np.repeat(self._par.prior[None, :], q_grid.size, axis=0)
        k = 0
        for e, d in enumerate(self.degree):
            if d < 0:
                continue
            vals[:, e] = np.vander(q_grid, d + 1, increasing=True) @ flat[k:k + d + 1]
            k += d + 1
        return vals

    def _flat(self) -> np.ndarray:
        return np.concatenate([np.asarray(c, float) for c, d in zip(self.coefficients, self.degree)
                               if d >= 0]) if self.coefficients else np.zeros(0)

    def matrices(self, q: float, coef_flat=None) -> tuple[np.ndarray, ...]:
        """(A, B, C, D) at dynamic pressure ``q``."""
        return self._par.matrices(self._values([float(q)], coef_flat)[0])

    def state_matrices(self, q_grid, coef_flat=None) -> np.ndarray:
        """``A(q)`` stacked over ``q_grid``: shape (len(q_grid), n, n)."""
        vals = self._values(q_grid, coef_flat)
        return self._par.fixed["A"][None] + np.einsum("gk,kij->gij", vals, self._par.G["A"])

    def growth(self, q_grid, coef_flat=None) -> np.ndarray:
        """Largest eigenvalue real part of ``A(q)`` over ``q_grid`` (1/s): >= 0 is unstable."""
        return np.linalg.eigvals(self.state_matrices(q_grid, coef_flat)).real.max(axis=1)

    def _growth_t(self, q: np.ndarray, thetas: np.ndarray) -> np.ndarray:
        """Largest eigenvalue real part at ``q`` (D, m) for the vectors ``thetas`` (D, P)
        of the fit's basis: every matrix in one stacked eigenvalue call."""
        b = self._basis
        t = (np.asarray(q, float) - b.qc) / b.qs                         # (D, m)
        powers = np.array([j for _, j in b.layout])
        onehot = np.zeros((len(b.layout), b.K))
        onehot[np.arange(len(b.layout)), [e for e, _ in b.layout]] = 1.0
        coef = t[..., None] ** powers * thetas[:, None, :]               # (D, m, P)
        vals = b.base + coef @ onehot                                     # (D, m, K)
        A = self._par.fixed["A"] + np.einsum("dmk,kij->dmij", vals, self._par.G["A"])
        return np.linalg.eigvals(A).real.max(axis=-1)

    def eigen_tracks(self, q_grid, coef_flat=None) -> np.ndarray:
        """Upper-half-plane eigenvalues of ``A(q)`` over ``q_grid`` (ascending),
        each column one mode followed by continuity: shape (len(q_grid), modes)."""
        return _tracks(self.state_matrices(q_grid, coef_flat))

    def summary(self) -> dict:
        return {
            "entries": [{"entry": n, "degree": d, "coefficients": c}
                        for n, d, c in zip(self.names, self.degree, self.coefficients)],
            "q_runs": self.q_runs, "per_q": self.per_q, "fit": self.fit,
        }


def _tracks(As: np.ndarray) -> np.ndarray:
    lam = np.linalg.eigvals(As)
    out = np.empty((As.shape[0], 0), complex)
    for g in range(As.shape[0]):
        up = lam[g][lam[g].imag > 1e-9]
        up = up[np.argsort(up.imag)]
        if g == 0:
            out = np.empty((As.shape[0], up.size), complex)
            out[0] = up
            continue
        prev = out[g - 1]
        if up.size != prev.size:     # a pair turned real (or back): keep the nearest
            up = np.concatenate([up, np.full(max(prev.size - up.size, 0), np.nan + 0j)])
        cost = np.abs(up[None, :] - prev[:, None])
        cost = np.where(np.isfinite(cost), cost, 1e9)
        rows, cols = scipy.optimize.linear_sum_assignment(cost)
        nxt = np.empty(prev.size, complex)
        nxt[rows] = up[cols]
        out[g] = nxt
    return out


def fit_parametric(
    model: StateSpaceModel,
    runs: Sequence[Record],
    q: Sequence[float],
    *,
    order: int = 2,
    fmin: float | None = None,
    fmax: float | None = None,
    nperseg: int | None = None,
    min_coherence: float = 0.6,
    hold: str = "foh",
    q_model: float | None = None,
    max_nfev: int = 200,
) -> ParametricFit:
    """Fit ``A(q) = A0 + q A1 (+ q^2 A2)``, ``B(q) = B0 + q B1`` jointly to sweeps at several ``q``.

    Parameters
    ----------
    model : StateSpaceModel
        The grey-box structure (free entries) and the prior values, as a
        model file gives them (for one dynamic pressure, ``q_model``).
    runs : sequence of Record
        Sweeps, each exciting one model input; every model output present.
    q : sequence of float
        The dynamic pressure of each run (any unit: the onset comes in it).
    order : {1, 2}
        Degree in ``q`` of the free entries of ``A``.
    fmin, fmax : float, optional
        Band of the FRF lines, Hz.
    nperseg : int, optional
        Welch segment length (default: about 20 s, tiling the run).
    min_coherence : float
        Lines below it get no weight.
    hold : {"foh", "zoh"}
        Inter-sample behaviour of the inputs in the sampled model.
    q_model : float, optional
        The dynamic pressure the prior describes (default: the median ``q``).
    max_nfev : int
        Evaluations of the joint fit.

    Returns
    -------
    ParametricFit

    Raises
    ------
    ParameterError
        ``order`` not 1 or 2, ``q`` not one per run, fewer than three distinct ``q``.
    DataError
        A run without coherent lines in the band.
    EstimationError
        The fit cannot be evaluated.
    """
    runs, qv, distinct = _check_series(order, runs, q)
    par = model.parametrisation()
    data = _prepare(model, runs, qv, fmin, fmax, nperseg, min_coherence)
    sees, degree = _degrees(par, data, order)
    basis = _Basis.of(par, degree, distinct)
    _set_hold(data, hold)
    problem = _Problem(par, data, basis, {r: basis.design(d.q) for r, d in enumerate(data)})
    theta, stages = _continuation(problem, degree, sees, qv, distinct, q_model, max_nfev)
    return _result(model, problem, degree, theta, stages, distinct, order)


def _check_series(order: int, runs: Sequence[Record],
                  q: Sequence[float]) -> tuple[list, list[float], list[float]]:
    """The runs, one finite ``q`` each, and at least three distinct ``q``."""
    if order not in (1, 2):
        raise ParameterError(f"order must be 1 or 2, got {order!r}")
    runs = list(runs)
    qv = [float(x) for x in q]
    if len(qv) != len(runs):
        raise ParameterError(f"got {len(qv)} dynamic pressures for {len(runs)} runs")
    if any(not math.isfinite(x) for x in qv):
        raise ParameterError("a dynamic pressure is not a finite number")
    distinct = sorted(set(qv))
    if len(distinct) < 3:
        raise DataError(f"the runs span {len(distinct)} dynamic pressure(s) "
                        f"({', '.join(f'{x:g}' for x in distinct)}); a model in q needs at "
                        "least 3")
    return runs, qv, distinct


def _degrees(par, data: list[_QRun], order: int) -> tuple[np.ndarray, np.ndarray]:
    """Which runs see each entry, and the degree in q it may have (-1: seen by none)."""
    K = len(par)
    # which runs see each entry: A/C/D always, a B entry through its input's runs
    sees = np.zeros((K, len(data)), bool)
    for k, p in enumerate(par.parameters):
        for r, d in enumerate(data):
            sees[k, r] = any(key in ("A", "C", "D") or j == d.excited
                             for key, _, j, _ in p.entries)
    degree = []
    for k, p in enumerate(par.parameters):
        nq = len({data[r].q for r in np.nonzero(sees[k])[0]})
        key = p.entries[0][0]
        want = order if key == "A" else (1 if key == "B" else 0)
        degree.append(min(want, nq - 1) if nq else -1)
    return sees, np.array(degree)


def _set_hold(data: list[_QRun], hold: str) -> None:
    """Each run's hold factor on the sampled FRF and its ``j omega``."""
    for d in data:
        x = np.pi * d.freq / d.fs
        sinc = np.sinc(x / np.pi)
        # the inputs' hold between samples, as the sampled FRF sees it (images
        # of the modes above fs/2 are left out: the band lies far below it)
        d.hold = sinc ** 2 if hold == "foh" else sinc * np.exp(-1j * x)
        d.s = 2j * np.pi * d.freq


@dataclass
class _Basis:
    """The fitted vector: per entry of degree d >= 0, d + 1 coefficients of
    t^0..t^d, t = (q - qc) / qs; entry values at a q are affine in it."""

    layout: list          # (entry, power) of each coefficient
    base: np.ndarray      # entry values not fitted (the prior), 0 where fitted
    qc: float
    qs: float
    K: int

    @classmethod
    def of(cls, par, degree: np.ndarray, distinct: list[float]) -> "_Basis":
        """The layout of ``degree``, centred and scaled on the distinct ``q``."""
        qc = float(np.mean(distinct))
        qs = float(max(distinct) - min(distinct)) / 2 or 1.0
        layout = [(e, j) for e, dg in enumerate(degree) if dg >= 0 for j in range(dg + 1)]
        base = par.prior.copy()
        base[[e for e, _ in layout]] = 0.0
        return cls(layout, base, qc, qs, len(par))

    def design(self, qq: float) -> np.ndarray:
        """d(entry values)/d(theta) at ``qq``, (K, P): values(q) = base + design(q) @ theta."""
        t = (qq - self.qc) / self.qs
        Dm = np.zeros((self.K, len(self.layout)))
        for col, (e, j) in enumerate(self.layout):
            Dm[e, col] = t ** j
        return Dm


@dataclass
class _Problem:
    """What every stage of the fit evaluates: the model, the runs and the basis."""

    par: Any
    data: list[_QRun]
    basis: _Basis
    dvals: dict           # run index -> design at its q

    def at(self, th: np.ndarray, r: int) -> np.ndarray:
        """Entry values at run ``r``'s dynamic pressure."""
        return self.basis.base + self.dvals[r] @ th

    def model_frf(self, vals, d: _QRun, jac: bool = False):
        """(p, L) model FRF of the run's excited input and, with ``jac``, its
        derivative w.r.t. every entry parameter, (K, p, L)."""
        GA, GB, GC, GD = (self.par.G[k] for k in ("A", "B", "C", "D"))
        A, B, C, D = self.par.matrices(vals)
        j = d.excited
        n = A.shape[0]
        R = np.linalg.inv(d.s[:, None, None] * np.eye(n) - A)        # (L, n, n)
        X = R @ B[:, j]                                               # (L, n)
        H = (np.einsum("pi,li->pl", C, X) + D[:, [j]]) * d.hold
        if not jac:
            return H, None
        # the derivatives as matrix products (not einsum): C R (G_A)_k R B is the
        # contraction of (C R)_pi (R B)_j with the entries (i, j) of every G_A slice
        L, p = d.s.size, C.shape[0]
        K = GA.shape[0]
        Y = np.matmul(C[None], R)                                     # (L, p, n) = C R
        Z = (Y[:, :, :, None] * X[:, None, None, :]).reshape(L * p, n * n)
        dH = ((Z @ GA.reshape(K, n * n).T) + Y.reshape(L * p, n) @ GB[:, :, j].T)  # (L p, K)
        dH = (dH.T.reshape(K, L, p).transpose(0, 2, 1)
              + (GC.reshape(K * p, n) @ X.T).reshape(K, p, L)
              + GD[:, :, j][:, :, None])
        return H, dH * d.hold

    def resid(self, vals_of_run, idx, stage, dvals_of_run=None):
        """Weighted residuals of the runs ``idx``; with ``dvals_of_run`` (run ->
        (K, P) derivative of the entry values w.r.t. the fitted vector) also
        the Jacobian."""
        parts, jparts = [], []
        for r in idx:
            d = self.data[r]
            Hm, dH = self.model_frf(vals_of_run(r), d, dvals_of_run is not None)
            with np.errstate(divide="ignore", invalid="ignore"):
                e = np.log(Hm / d.H)
            bad = ~np.isfinite(e)
            e = np.where(bad, 0.0, e)
            parts.append((d.w * e.real).ravel())
            if stage == "log":
                parts.append((d.w * e.imag).ravel())
            if dvals_of_run is not None:
                with np.errstate(divide="ignore", invalid="ignore"):
                    de = dH / Hm[None]                                # d log H, (K, p, L)
                de = np.where(bad[None] | ~np.isfinite(de), 0.0, de)
                dP = dvals_of_run(r)                                  # (K, P)
                K = dP.shape[0]
                jparts.append((de.real * d.w).reshape(K, -1).T @ dP)
                if stage == "log":
                    jparts.append((de.imag * d.w).reshape(K, -1).T @ dP)
        r_all = np.concatenate(parts)
        if dvals_of_run is None:
            return r_all
        return r_all, np.vstack(jparts)


def _continuation(problem: _Problem, degree: np.ndarray, sees: np.ndarray, qv: list[float],
                  distinct: list[float], q_model: float | None,
                  max_nfev: int) -> tuple[np.ndarray, list[dict]]:
    """The fitted vector after adding one dynamic pressure at a time, and each stage's record."""
    par, data, layout = problem.par, problem.data, problem.basis.layout
    theta = np.array([par.prior[e] if j == 0 else 0.0 for e, j in layout])
    scales = np.array([par.scales[e] for e, _ in layout])
    # continuation in the data: start with the runs at the q nearest the prior's,
    # then add one dynamic pressure at a time, each stage starting from the last
    # (the polynomial ties a weakly excited run, e.g. wind-off, to its neighbours);
    # an entry's polynomial is allowed the degree the q seen so far support
    q0 = float(np.median(qv)) if q_model is None else float(q_model)
    order_q = sorted(distinct, key=lambda x: (abs(x - q0), x))
    stages = []
    for n_in in range(1, len(order_q) + 1):
        qin = set(order_q[:n_in])
        idx = [r for r, d in enumerate(data) if d.q in qin]
        free = np.array([j <= min(degree[e], n_in - 1)
                         and any(sees[e, r] for r in idx) for e, j in layout])
        if not free.any():
            continue
        sub = np.flatnonzero(free)
        kinds = (("mag", 40), ("log", 80)) if n_in == 1 else (("log", 60),)
        last = n_in == len(order_q)
        for kind, nfev in kinds:
            if last:
                nfev = max_nfev
            theta, sol = _solve_stage(problem, theta, sub, scales, idx, kind, nfev, qin)
        stages.append({"q": sorted(qin), "cost": float(sol.cost), "nfev": int(sol.nfev),
                       "free": int(sub.size), "converged": bool(sol.status > 0)})
    return theta, stages


def _solve_stage(problem: _Problem, theta: np.ndarray, sub: np.ndarray, scales: np.ndarray,
                 idx: list[int], kind: str, nfev: int, qin: set):
    """One least-squares solve of the coefficients ``sub`` from ``theta`` on the runs ``idx``."""
    dvals = problem.dvals

    def full(x, th=theta, sub=sub):
        v = th.copy()
        v[sub] = x
        return v

    # residuals and Jacobian from one model evaluation: the solver asks for the
    # Jacobian at the point whose residuals it has just accepted
    last: dict = {}

    def evaluate(x):
        key = np.asarray(x, float).tobytes()
        if last.get("key") != key:
            r, J = problem.resid(lambda r: problem.at(full(x), r), idx, kind,
                                 lambda r: dvals[r][:, sub])
            last.update(key=key, r=r, J=J)
        return last

    try:
        sol = scipy.optimize.least_squares(lambda x: evaluate(x)["r"], theta[sub],
                                           jac=lambda x, *_: evaluate(x)["J"],
                                           x_scale=scales[sub], method=_METHOD, max_nfev=nfev,
                                           xtol=1e-10, ftol=1e-10)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise EstimationError(f"fit in q (runs at {', '.join(f'{x:g}' for x in sorted(qin))})"
                              f" cannot be evaluated ({exc})") from exc
    return full(sol.x), sol


def _result(model: StateSpaceModel, problem: _Problem, degree: np.ndarray, theta: np.ndarray,
            stages: list[dict], distinct: list[float], order: int) -> ParametricFit:
    """The fit in raw powers of q, with its sandwich covariance and per-run fit percent."""
    par, data, basis = problem.par, problem.data, problem.basis
    # the final Jacobian over every coefficient (entries of degree -1 stay out)
    idx_all = list(range(len(data)))
    r_fin, J_fin = problem.resid(lambda r: problem.at(theta, r), idx_all, "log",
                                 problem.dvals.get)
    per_q = []
    for qq in distinct:
        v = basis.base + basis.design(qq) @ theta
        per_q.append({"q": qq, "runs": [d.id for d in data if d.q == qq],
                      "values": {n: float(x) for n, x, dg in zip(par.names, v, degree)
                                 if dg >= 0}})
    cov_t = _sandwich(J_fin, r_fin, data)
    coefs, cov = _raw_powers(theta, degree, basis.qc, basis.qs, cov_t)
    fit_pct = {}
    for d in data:
        Hm, _ = problem.model_frf(problem.at(theta, data.index(d)), d)
        ok = d.w > 0
        fit_pct[d.id] = fit_percent(Hm[ok], d.H[ok], about="zero")
    return ParametricFit(
        model=model, names=list(par.names), degree=[int(d) for d in degree],
        coefficients=coefs, covariance=cov,
        q_runs={d.id: d.q for d in data}, per_q=per_q,
        fit={"cost": 0.5 * float(r_fin @ r_fin), "nfev": sum(st["nfev"] for st in stages),
             "converged": stages[-1]["converged"],
             "n_lines": int(sum(d.freq.size for d in data)), "n_parameters": int(theta.size),
             "n_observations": int(r_fin.size),
             "order": order, "fit_percent": fit_pct, "stages": stages,
             "not_identified": [n for n, d in zip(par.names, degree) if d < 0]},
        _par=par, _basis=basis, _theta=theta.copy(), _cov_t=cov_t,
    )


def _raw_powers(theta: np.ndarray, degree: np.ndarray, qc: float, qs: float,
                cov_t: np.ndarray) -> tuple[list[list[float]], np.ndarray]:
    """Coefficients and covariance from the basis t = (q - qc) / qs to raw powers of q."""
    T_blocks, coefs = [], []
    k = 0
    for e, d in enumerate(degree):
        if d < 0:
            coefs.append([])
            continue
        M = _basis_change(int(d), qc, qs)
        T_blocks.append(M)
        coefs.append([float(v) for v in M @ theta[k:k + d + 1]])
        k += d + 1
    T = scipy.linalg.block_diag(*T_blocks)
    cov = T @ cov_t @ T.T
    return coefs, cov


def _basis_change(d: int, qc: float, qs: float) -> np.ndarray:
    """Matrix M with raw coefficients (of q^i) = M @ coefficients of t^j, t = (q - qc)/qs."""
    M = np.zeros((d + 1, d + 1))
    for j in range(d + 1):
        # t^j = ((q - qc)/qs)^j = sum_i binom(j, i) q^i (-qc)^(j-i) / qs^j
        for i in range(j + 1):
            M[i, j] = math.comb(j, i) * (-qc) ** (j - i) / qs ** j
    return M


def _sandwich(J: np.ndarray, r: np.ndarray, data: list[_QRun]) -> np.ndarray:
    """``N^-1 M N^-1``: the lines' scores summed with Newey-West weights per run.

    The residual vector holds, per run, the real parts (outputs x lines) then
    the imaginary parts; a line's score adds all of its outputs' parts.
    """
    n_obs, P = J.shape
    N = J.T @ J
    d = np.sqrt(np.diag(N))
    d[d == 0] = 1.0
    Ninv = np.linalg.pinv(N / np.outer(d, d), rcond=1e-12) / np.outer(d, d)
    M = np.zeros((P, P))
    start = 0
    for run in data:
        p, L = run.H.shape
        size = 2 * p * L
        Jr = J[start:start + size].reshape(2, p, L, P)
        rr = r[start:start + size].reshape(2, p, L)
        g = np.einsum("aolk,aol->lk", Jr, rr)               # (L, P) score of each line
        lags = max(2, int(np.floor(4 * (L / 100.0) ** (2 / 9))))
        Mr = g.T @ g
        for lag in range(1, min(lags, L - 1) + 1):
            gam = g[lag:].T @ g[:-lag]
            Mr += (1 - lag / (lags + 1)) * (gam + gam.T)
        M += Mr
        start += size
    dof = max(n_obs - P, 1)
    return Ninv @ M @ Ninv * (n_obs / dof)


def onset_draws(fit: ParametricFit, q_grid: np.ndarray, n_draws: int,
                seed: int = 0) -> tuple[float, np.ndarray]:
    """The onset of the fitted model and of ``n_draws`` coefficient draws.

    The onset is the first ``q`` of the span of ``q_grid`` (ascending; its
    points are the coarse search, so choose them relative to the runs' own
    ``q``) where an eigenvalue of ``A(q)`` reaches the imaginary axis,
    bracketed on the grid and refined by bisection to 1e-9 of the span (the
    result does not depend on the unit of ``q``). The draws are of the fitted
    vector in the fit's own basis ``t = (q - q_c) / q_s`` (unit-free, so the
    same draws in any unit of ``q``), ``theta + S z`` with ``S S^T`` the
    covariance and ``z`` standard normal; every draw's eigenvalues are
    computed in one stacked call. Returns (onset, draws), ``inf`` where no
    crossing lies on the grid's span, NaN draws when the covariance is not finite.
    """
    q_grid = np.asarray(q_grid, float)
    best = float(_onsets(fit, fit._theta[None], q_grid)[0])
    cov = np.asarray(fit._cov_t, float)
    if not np.all(np.isfinite(cov)):
        return best, np.full(n_draws, np.nan)
    thetas = draw_vectors(fit._theta, cov, n_draws, np.random.default_rng(seed))
    return best, _onsets(fit, thetas, q_grid)


def draw_vectors(theta: np.ndarray, cov: np.ndarray, n_draws: int,
                 rng: np.random.Generator) -> np.ndarray:
    """``(n_draws, P)`` draws ``theta + S z`` of N(theta, cov): ``S`` the symmetric square
    root of ``cov`` (robust to a semi-definite one), so each draw's spread is the std."""
    lam, V = np.linalg.eigh(0.5 * (cov + cov.T))
    S = V * np.sqrt(np.clip(lam, 0, None))
    return np.asarray(theta, float)[None] + rng.standard_normal((n_draws, theta.size)) @ S.T


#: matrices per stacked eigenvalue call (bounds the memory of the batched sweeps)
_CHUNK = 100_000
#: bisection steps after the grid bracket (2^-32 of a grid step)
_BISECT = 32


def _onsets(fit: ParametricFit, thetas: np.ndarray, q_grid: np.ndarray) -> np.ndarray:
    """First crossing of each vector of ``thetas`` on the span of ``q_grid``."""
    return first_crossings(lambda q, rows: fit._growth_t(q, thetas[rows]), thetas.shape[0],
                           q_grid)


def first_crossings(growth, n: int, q_grid: np.ndarray) -> np.ndarray:
    """The first ``q`` where ``growth`` reaches zero, for ``n`` curves at once.

    ``growth(q, rows)`` gives the curves ``rows`` at ``q`` of shape (len(rows), m).
    Each curve is evaluated on ``q_grid``, its first grid point with growth >= 0
    brackets the crossing with the point before, and bisection on the bracket
    (all curves at once), then a linear interpolation in the last bracket, gives
    it. ``q_grid[0]`` where a curve starts at or above zero, ``inf`` where it
    stays below on the grid.
    """
    q_grid = np.asarray(q_grid, float)
    out = np.full(n, math.inf)
    if n == 0:
        return out
    step = max(1, _CHUNK // max(q_grid.size, 1))
    g = np.concatenate([growth(np.broadcast_to(q_grid, (len(r), q_grid.size)), r)
                        for r in np.array_split(np.arange(n), max(1, math.ceil(n / step)))])
    up = g >= 0
    any_up = up.any(axis=1)
    k = np.argmax(up, axis=1)
    out[any_up & (k == 0)] = q_grid[0]
    rows = np.flatnonzero(any_up & (k > 0))
    if not rows.size:
        return out
    a, b = q_grid[k[rows] - 1], q_grid[k[rows]]
    ga, gb = g[rows, k[rows] - 1], g[rows, k[rows]]
    for _ in range(_BISECT):
        m = 0.5 * (a + b)
        gm = growth(m[:, None], rows)[:, 0]
        hi = gm >= 0
        b, gb = np.where(hi, m, b), np.where(hi, gm, gb)
        a, ga = np.where(hi, a, m), np.where(hi, ga, gm)
    out[rows] = a + (b - a) * (-ga) / np.where(gb > ga, gb - ga, 1.0)
    return out

