"""Grey-box adjustment of a structured state-space model to measured sweeps.

A prior linear model (typically from a finite-element model: frequencies a
few percent off, damping far too low, control effectiveness too high) has its
free entries moved until it reproduces every measured run, with zeros kept
zero and the order and structure unchanged.

The fit runs in stages on one stacked residual (every run, every output):

1. ``"logmag"``: log-magnitude error of the FRFs, weighted by coherence.
   Insensitive to phase wrapping and to the sharp, misplaced peaks of a
   lightly damped prior, so it pulls modes into place from far away.
2. ``"log"``: complex log error ``log(H_model / H_measured)`` (log-magnitude
   and wrapped phase together), weighted by coherence.
3. ``"time"``: output error on the measured time histories, simulating the
   model exactly discretised at each run's sample rate (``hold="foh"``: the
   input varies linearly between samples, right for measured surface
   deflections; ``"zoh"``: held digital commands). This removes the
   leakage/bias of the spectral estimate and gives the parameter covariance.

Model FRFs are evaluated for all frequencies at once, as the sampled-data
response ``C (zI - Phi)^-1 Gamma(z) + D`` with ``z = exp(j w T)``, so they
compare exactly with FRFs estimated from sampled data; Jacobians are
analytic (``dH = C R dPhi R Gamma + ...`` with ``dPhi`` the Frechet
derivative of the matrix exponential from one block exponential per
parameter); the time-domain sensitivities of all parameters come from
filtering a handful of basis signals (the modal states, their conjugates,
the inputs) through each mode once, then one matrix product. The time stage
uses Levenberg-Marquardt on the normal equations (the residual is ~10^5
rows by a few tens of columns), the frequency stages scipy's trust-region
solver. The parameter covariance is that of the time stage, robust to
coloured output noise (a sandwich estimate with the residual spectra, see
``_covariance``), propagated to the modes to first order.

Assumptions stated: each run starts at rest (inputs are taken relative to
their first samples, outputs relative to a fitted offset); model inputs
that do not move in a run are not simulated; no decimation is applied.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal

from ..core import check_option, FRF, format_uncertain, mode_row, Record, Result, summary_html
from ..errors import ChannelError, DataError, EstimationError, ParameterError
from ..goodness import fit_percent
from ..models import StateSpaceModel

__all__ = [
    "GreyboxResult",
    "InputColumnResult",
    "fit_greybox",
    "fit_input_column",
    "modal_table",
    "fit_percent",
    "sampled_frf",
    "continuous_frf",
]

STAGES = ("logmag", "log", "time")
_MAX_NFEV = {"logmag": 40, "log": 60, "time": 20}
_TIME_FTOL = 1e-4
#: Lines whose input autospectrum is more than this below its peak are not excited.
EXCITED_DB = 30.0
#: A run excites its input only where the input's autospectrum stands this
#: far above its own noise floor (see ``_above_noise_floor``).
FLOOR_DB = 20.0
#: A model input whose std is below this fraction of the excited input's is
#: taken as at rest (its channel is sensor noise) and not simulated.
QUIET_INPUT = 0.1
HOLDS = ("foh", "zoh")
#: Coherence above which a line's weight stops growing (weight sqrt(g/(1-g))).
_COHERENCE_CAP = 0.99


# ---------------------------------------------------------------------------
# discretisation and its derivatives
# ---------------------------------------------------------------------------
def _discretise(A, B, T, hold, GA=None, GB=None):
    """Exact discretisation ``x[k+1] = Phi x + G1 u[k] + G2 (u[k+1] - u[k])``.

    With ``GA``/``GB`` (K, n, n)/(K, n, m) also returns the directional
    derivatives dPhi, dG1, dG2 (K, ...), from the block exponential of the
    model augmented with its sensitivity (Van Loan's construction).
    """
    n, m = B.shape
    foh = hold == "foh"

    def block(Aa, Ba):
        na = Aa.shape[-1]
        size = na + (2 * m if foh else m)
        M = np.zeros(Aa.shape[:-2] + (size, size))
        M[..., :na, :na] = Aa * T
        M[..., :na, na:na + m] = Ba * T
        if foh:
            M[..., na:na + m, na + m:] = np.eye(m)
        E = scipy.linalg.expm(M)
        Phi = E[..., :na, :na]
        G1 = E[..., :na, na:na + m]
        G2 = E[..., :na, na + m:] if foh else np.zeros_like(G1)
        return Phi, G1, G2

    Phi, G1, G2 = block(A, B)
    if GA is None:
        return Phi, G1, G2
    K = GA.shape[0]
    Aa = np.zeros((K, 2 * n, 2 * n))
    Aa[:, :n, :n] = A
    Aa[:, n:, n:] = A
    Aa[:, n:, :n] = GA
    Ba = np.zeros((K, 2 * n, m))
    Ba[:, :n] = B
    Ba[:, n:] = GB
    Pa, G1a, G2a = block(Aa, Ba)
    dPhi = Pa[:, n:, :n]
    dG1 = G1a[:, n:]
    dG2 = G2a[:, n:]
    return Phi, G1, G2, dPhi, dG1, dG2


def sampled_frf(A, B, C, D, freq, fs, hold="foh"):
    """FRF of the sampled-data model, ``H[f, out, in]``, at ``freq`` (Hz).

    This is what an FRF estimated from data sampled at ``fs`` measures for a
    continuous system whose input holds (``"zoh"``) or varies linearly
    (``"foh"``) between samples.
    """
    check_option("hold", hold, HOLDS)
    Phi, G1, G2 = _discretise(np.asarray(A, float), np.asarray(B, float), 1.0 / fs, hold)
    z = np.exp(2j * np.pi * np.asarray(freq, float) / fs)
    n = Phi.shape[0]
    R = np.linalg.inv(z[:, None, None] * np.eye(n) - Phi)
    Gam = G1 + (z[:, None, None] - 1.0) * G2
    return C @ R @ Gam + D


def continuous_frf(A, B, C, D, freq):
    """FRF ``C (j w I - A)^-1 B + D`` of the continuous model, ``H[f, out, in]``."""
    A, B, C, D = (np.asarray(M, float) for M in (A, B, C, D))
    s = 2j * np.pi * np.asarray(freq, float)
    n = A.shape[0]
    rhs = np.broadcast_to(B, (s.size,) + B.shape)
    return C @ np.linalg.solve(s[:, None, None] * np.eye(n) - A, rhs) + D


# ---------------------------------------------------------------------------
# modes
# ---------------------------------------------------------------------------
def modal_table(A: np.ndarray, states: Sequence[str], cov: np.ndarray | None = None,
                GA: np.ndarray | None = None) -> list[dict]:
    """Modes of ``A``: frequency (Hz), damping ratio and participation per state.

    One entry per complex-conjugate pair (and per real eigenvalue), sorted by
    frequency. ``participation`` maps each state to the magnitude of its
    eigenvector component, normalised so the largest is 1. With a parameter
    covariance ``cov`` and the A-direction of each parameter ``GA`` (K, n, n),
    ``freq_std_hz`` and ``zeta_std`` are propagated to first order
    (``d lambda = w^H dA v / w^H v``).
    """
    lam, W, V = scipy.linalg.eig(A, left=True, right=True)
    out = []
    for k in np.argsort(np.abs(lam)):
        lk = lam[k]
        if lk.imag < 0 and np.any(np.isclose(lam, np.conj(lk), rtol=1e-9, atol=1e-12)):
            continue
        wn = abs(lk)
        v = np.abs(V[:, k])
        v = v / v.max() if v.max() > 0 else v
        row = mode_row(float(wn / (2 * np.pi)), float(-lk.real / wn) if wn > 0 else math.nan,
                       eigenvalue_re=float(lk.real), eigenvalue_im=float(abs(lk.imag)),
                       participation={s: float(p) for s, p in zip(states, v)})
        if cov is not None and GA is not None and wn > 0:
            w = W[:, k]
            dlam = np.einsum("i,kij,j->k", w.conj(), GA, V[:, k]) / (w.conj() @ V[:, k])
            # d|l| = Re(conj(l) dl)/|l|; zeta = -Re(l)/|l|
            dwn = (np.conj(lk) * dlam).real / wn
            dzeta = -dlam.real / wn + lk.real * dwn / wn**2
            row["freq_std_hz"] = _propagate(dwn, cov) / (2 * np.pi)
            row["zeta_std"] = _propagate(dzeta, cov)
        out.append(row)
    return out


def _propagate(grad: np.ndarray, cov: np.ndarray) -> float:
    """First-order std ``sqrt(g^T C g)``; NaN where a touched parameter has no finite variance."""
    used = np.abs(grad) > 0
    sub = cov[np.ix_(used, used)]
    if not np.all(np.isfinite(sub)):
        return math.nan
    return float(np.sqrt(max(grad[used] @ sub @ grad[used], 0.0)))


# ---------------------------------------------------------------------------
# the data of one run
# ---------------------------------------------------------------------------
@dataclass
class _Run:
    id: str
    fs: float
    excited: str                 # the model input this run excites
    in_idx: list[int]            # model inputs that move in the run (simulated)
    U: np.ndarray                # (m, N) all model inputs (absent ones zero)
    Y: np.ndarray                # (p, N)
    y_scale: np.ndarray          # (p,) std of each measured output
    frf: FRF | None = None       # measured FRF of outputs w.r.t. the excited input
    lines: np.ndarray | None = None   # indices into frf.freq used in the fit
    weight: np.ndarray | None = None  # (p, n_lines) residual weights


def _run_name(rec: Record, k: int) -> str:
    return rec.id or rec.provenance.source or f"run {k}"


def _excited_input(model: StateSpaceModel, rec: Record, name: str) -> tuple[str, list[str]]:
    present = [u for u in model.inputs if u in rec.names]
    if not present:
        raise ChannelError(
            f"{name}: has none of the model's inputs ({', '.join(model.inputs)}); "
            f"the run has: {', '.join(rec.names)}")
    rms = {u: float(np.std(rec[u])) for u in present}
    if not np.all(np.isfinite(list(rms.values()))):
        bad = [u for u, v in rms.items() if not np.isfinite(v)]
        raise DataError(f"{name}: input channel(s) {', '.join(bad)} contain NaN or inf")
    best = max(rms, key=rms.get)
    if rms[best] <= 1e-12 * max(1.0, float(np.max(np.abs(rec[best])))):
        raise DataError(
            f"{name}: excites none of the model's inputs (channels "
            f"{', '.join(present)} are constant)")
    return best, present


def prepare_runs(model: StateSpaceModel, runs: Sequence[Record], excitation) -> list[_Run]:
    if isinstance(runs, Record):
        runs = [runs]
    if not runs:
        raise ParameterError("no runs given: need at least one sweep per input to fit")
    out = []
    for k, rec in enumerate(runs):
        if not isinstance(rec, Record):
            raise ParameterError(f"run {k} is a {type(rec).__name__}, expected a sysid.Record")
        name = _run_name(rec, k)
        missing = [y for y in model.outputs if y not in rec.names]
        if missing:
            raise ChannelError(
                f"{name}: model output(s) {', '.join(missing)} not in the run; "
                f"the run has: {', '.join(rec.names)}")
        excited, present = _excited_input(model, rec, name)
        if excitation is not None and k < len(excitation) and excitation[k] is not None:
            excited = excitation[k]
            if excited not in present:
                raise ChannelError(
                    f"{name}: excitation {excited!r} is not a model input in the run; "
                    f"the run has: {', '.join(rec.names)}")
        m = len(model.inputs)
        U = np.zeros((m, rec.n_samples))
        ref = float(np.std(rec[excited]))
        # Surfaces at rest still log sensor noise; fed to the model it would
        # be an errors-in-variables bias, so only inputs that really move
        # (above QUIET_INPUT of the excited one) are simulated.
        moving = [u for u in present if u == excited or np.std(rec[u]) >= QUIET_INPUT * ref]
        n0 = min(rec.n_samples, 10)
        for u in moving:
            x = rec[u]
            U[model.inputs.index(u)] = x - x[:n0].mean()   # trim at the start of the run
        Y = np.vstack([rec[y] for y in model.outputs])
        if not np.all(np.isfinite(Y)):
            bad = [y for y in model.outputs if not np.all(np.isfinite(rec[y]))]
            raise DataError(f"{name}: output channel(s) {', '.join(bad)} contain NaN or inf")
        scale = Y.std(axis=1)
        if np.any(scale == 0):
            flat = [y for y, s in zip(model.outputs, scale) if s == 0]
            raise DataError(f"{name}: output channel(s) {', '.join(flat)} are constant")
        out.append(_Run(name, rec.fs, excited, [model.inputs.index(u) for u in moving],
                        U, Y, scale))
    return out


# ---------------------------------------------------------------------------
# simulation in modal coordinates
# ---------------------------------------------------------------------------
def _modal_filter(mu: np.ndarray, drive: np.ndarray) -> np.ndarray:
    """z_i[k+1] = mu_i z_i[k] + drive_i[k], z[0] = 0, for drive (..., h, N) complex."""
    z = np.empty(drive.shape, dtype=complex)
    for i, m_i in enumerate(mu):
        z[..., i, :] = scipy.signal.lfilter([0.0, 1.0], [1.0, -m_i], drive[..., i, :], axis=-1)
    return z


def _modal_filter_rows(mu: np.ndarray, drive: np.ndarray) -> np.ndarray:
    """As :func:`_modal_filter` for drive (h, ..., N): mode first, contiguous."""
    z = np.empty(drive.shape, dtype=complex)
    for i, m_i in enumerate(mu):
        z[i] = scipy.signal.lfilter([0.0, 1.0], [1.0, -m_i], drive[i], axis=-1)
    return z


def _half_modes(Phi: np.ndarray):
    """Eigen-decomposition of Phi keeping one eigenvalue per conjugate pair.

    Returns (mu, V, Vinv_half, weight): the real state is
    ``x = sum_i weight_i Re(V_i z_i)`` with weight 2 for a complex pair and
    1 for a real eigenvalue, so only half the modal recursions are run.
    """
    mu, V = np.linalg.eig(Phi)
    if np.any(np.abs(mu) >= 1.0) or np.linalg.cond(V) > 1e10:
        return None
    Vinv = np.linalg.inv(V)
    sel = mu.imag >= 0
    weight = np.where(mu[sel].imag > 0, 2.0, 1.0)
    return mu[sel], V[:, sel], Vinv[sel], weight


class _Simulator:
    """Exact discrete-time simulation of (A, B, C, D) and its parameter sensitivities."""

    def __init__(self, par, hold: str) -> None:
        self.par = par
        self.hold = hold
        self._cache: dict = {}

    def discretise(self, theta, fs: float, jac: bool):
        """Discretisation at ``theta`` for sample rate ``fs``, cached across runs."""
        key = (theta.tobytes(), fs, jac)
        if key not in self._cache:
            A, B, C, D = self.par.matrices(theta)
            G = self.par.G
            if jac:
                d = _discretise(A, B, 1.0 / fs, self.hold, G["A"], G["B"])
            else:
                d = _discretise(A, B, 1.0 / fs, self.hold)
            self._cache = {key: ((A, B, C, D), d)}
        return self._cache[key]

    def simulate(self, theta, run: _Run, jac: bool):
        (A, B, C, D), d = self.discretise(theta, run.fs, jac)
        Phi, G1, G2 = d[:3]
        modes = _half_modes(Phi)
        if modes is None:
            return None
        mu, Vh, Vinv_h, wgt = modes
        act = [i for i in range(run.U.shape[0]) if np.any(run.U[i])]
        U = run.U[act]                                          # inputs that move
        dU = np.zeros_like(U)
        dU[:, :-1] = np.diff(U, axis=1)
        S = np.vstack([U, dU])                                  # (2m', N)
        z = _modal_filter(mu, (Vinv_h @ np.hstack([G1[:, act], G2[:, act]])) @ S)
        X = ((Vh * wgt) @ z).real                               # (n, N)
        Yhat = C @ X + D[:, act] @ U
        if not jac:
            return Yhat, None
        dPhi, dG1, dG2 = d[3:]
        K, n, p, h = dPhi.shape[0], A.shape[0], C.shape[0], mu.size
        # The sensitivity s_k obeys s_k[t+1] = Phi s_k + dPhi_k x + dG1_k u + dG2_k du.
        # In modal coordinates its drive is a combination, different for each
        # parameter, of a few basis signals (the modal states z_j, their
        # conjugates, u and du), so filtering the basis through each mode once
        # gives every parameter's sensitivity from one matrix product.
        basis = np.vstack([z, z.conj(), S])                     # (nb, N)
        Q = _modal_filter_rows(mu, np.broadcast_to(basis, (h,) + basis.shape))  # (h, nb, N)
        half = 0.5 * wgt
        coef = np.concatenate([
            (Vinv_h @ dPhi @ Vh) * half,                        # on z_j
            (Vinv_h @ dPhi @ Vh.conj()) * half,                 # on conj(z_j)
            Vinv_h @ dG1[:, :, act], Vinv_h @ dG2[:, :, act],   # on u, du
        ], axis=2)                                              # (K, h, nb)
        CV = C @ (Vh * wgt)                                     # (p, h)
        W = CV[None, :, :, None] * coef[:, None, :, :]           # (K, p, h, nb)
        dY = (W.reshape(K * p, -1) @ Q.reshape(-1, Q.shape[-1])).real.reshape(K, p, -1)
        if np.any(self.par.G["C"]):
            dY += (self.par.G["C"].reshape(K * p, n) @ X).reshape(K, p, -1)
        if np.any(self.par.G["D"][:, :, act]):
            dY += (self.par.G["D"][:, :, act].reshape(K * p, -1) @ U).reshape(K, p, -1)
        return Yhat, dY


# ---------------------------------------------------------------------------
# residuals
# ---------------------------------------------------------------------------
class _Problem:
    def __init__(self, model, par, runs, hold, skip_s):
        self.model, self.par, self.runs, self.hold = model, par, runs, hold
        self.sim = _Simulator(par, hold)
        self.skip = [int(round(skip_s * r.fs)) for r in runs]
        #: per run, (outputs, samples) of its block of the time residual
        self.time_layout = [(r.Y.shape[0], r.Y.shape[1] - k) for r, k in zip(runs, self.skip)]

    def freq_layout(self, kind: str) -> list[tuple[int, int, int]]:
        """Per run, (parts, lines, outputs) of its block of the frequency residual: the
        rows are line-major within each part (log-magnitude; and phase for ``"log"``)."""
        parts = 1 if kind == "logmag" else 2
        return [(parts, int(r.lines.size), r.Y.shape[0]) for r in self.runs]

    # -- frequency domain -------------------------------------------------
    def _frf_and_jac(self, theta, run: _Run, jac: bool):
        (A, B, C, D), d = self.sim.discretise(theta, run.fs, jac)
        G = self.par.G
        f = run.frf.freq[run.lines]
        z = np.exp(2j * np.pi * f / run.fs)[:, None, None]
        i = self.model.inputs.index(run.excited)
        n = A.shape[0]
        Phi, G1, G2 = d[:3]
        if np.max(np.abs(np.linalg.eigvals(Phi))) >= 1.0:
            return None, None          # an unstable model: its FRF means nothing here
        if jac:
            dPhi, dG1, dG2 = d[3:]
        R = np.linalg.inv(z * np.eye(n) - Phi)             # (F, n, n)
        gam = (G1 + (z - 1.0) * G2)[:, :, i]                # (F, n)
        RG = (R @ gam[:, :, None])[:, :, 0]                 # (F, n)
        H = RG @ C.T + D[:, i]                              # (F, p)
        if not jac:
            return H, None
        CR = C @ R                                          # (F, p, n)
        zf = z[:, 0, 0]
        # dH_k = C R (dPhi_k R Gamma + dGamma_k) + dC_k R Gamma + dD_k
        inner = (dPhi @ RG.T).transpose(2, 1, 0)            # (F, n, K)
        inner = inner + (dG1[:, :, i].T[None] + (zf - 1.0)[:, None, None] * dG2[:, :, i].T[None])
        dH = (CR @ inner).transpose(2, 0, 1)                # (K, F, p)
        if np.any(G["C"]):
            dH = dH + (G["C"] @ RG.T).transpose(0, 2, 1)
        if np.any(G["D"][:, :, i]):
            dH = dH + G["D"][:, None, :, i]
        return H, dH

    def freq_residual(self, theta, kind: str, jac: bool):
        res, jacs = [], []
        for run in self.runs:
            try:
                H, dH = self._frf_and_jac(theta, run, jac)
            except np.linalg.LinAlgError:
                return None
            if H is None:
                return None
            Hm = run.frf.data[:, 0, run.lines].T                # (F, p)
            w = run.weight.T                                    # (F, p)
            if not np.all(np.isfinite(H)) or np.any(H == 0):
                return None
            ratio = H / Hm
            if kind == "logmag":
                r = w * np.log(np.abs(ratio))
                res.append(r.ravel())
                if jac:
                    g = (dH / H[None]).real * w[None]
                    jacs.append(g.reshape(g.shape[0], -1))
            else:
                lr = np.log(ratio)
                res.append(np.concatenate([(w * lr.real).ravel(), (w * lr.imag).ravel()]))
                if jac:
                    g = (dH / H[None]) * w[None]
                    jacs.append(np.concatenate([g.real.reshape(g.shape[0], -1),
                                                g.imag.reshape(g.shape[0], -1)], axis=1))
        r = np.concatenate(res)
        return (r, np.concatenate(jacs, axis=1).T) if jac else (r, None)

    # -- time domain -----------------------------------------------------
    def time_residual(self, theta, jac: bool):
        res, jacs = [], []
        for run, skip in zip(self.runs, self.skip):
            out = self.sim.simulate(theta, run, jac)
            if out is None:
                return None
            Yhat, dY = out
            E = (Yhat - run.Y)[:, skip:]
            # output offsets are nuisance parameters, eliminated in closed form
            E = E - E.mean(axis=1, keepdims=True)
            scale = run.y_scale[:, None] * math.sqrt(E.shape[1])
            res.append((E / scale).ravel())
            if jac:
                d = dY[:, :, skip:]
                d = d - d.mean(axis=2, keepdims=True)
                jacs.append((d / scale[None]).reshape(d.shape[0], -1))
        r = np.concatenate(res)
        if not np.all(np.isfinite(r)):
            return None
        return (r, np.concatenate(jacs, axis=1).T) if jac else (r, None)


@dataclass
class _StageResult:
    x: np.ndarray
    fun: np.ndarray
    jac: np.ndarray
    cost: float
    nfev: int
    njev: int
    status: int


def _levenberg_marquardt(evaluate, x0, lo, hi, max_nfev: int) -> _StageResult:
    """Levenberg-Marquardt on the normal equations, for tall residuals.

    The time-domain residual has ~10^5 rows and a few tens of columns: the
    K x K normal matrix is all a step needs, where a trust-region solver
    would factor the whole Jacobian at every iteration. Trial points cost a
    simulation only; the sensitivities are simulated at accepted points.
    Damping follows Nielsen's gain-ratio rule; steps are clipped to the
    bounds. Stops when an accepted step lowers chi^2 by less than 1 (the
    residual variance estimated from the cost: what is left is below one
    standard deviation of the parameters), or the cost by less than
    ``_TIME_FTOL`` relative: the slow creep along weakly identified
    directions that barely changes the model's response.
    """
    x = np.clip(x0, lo, hi)
    out = evaluate(x, True)
    if out is None:
        raise EstimationError("time stage: the starting model cannot be simulated")
    r, J = out
    cost = 0.5 * float(r @ r)
    dof = max(r.size - J.shape[1], 1)
    lam, nu = 1e-8, 2.0
    nfev, njev, status = 1, 1, 0
    while nfev < max_nfev:
        g = J.T @ r
        N = J.T @ J
        d = np.maximum(np.diag(N), 1e-12 * max(float(np.max(np.diag(N))), 1e-300))
        try:
            step = np.linalg.solve(N + lam * np.diag(d), -g)
        except np.linalg.LinAlgError:
            lam *= nu
            nu *= 2.0
            continue
        xn = np.clip(x + step, lo, hi)
        step = xn - x
        predicted = -(g @ step + 0.5 * step @ N @ step)
        trial = evaluate(xn, False)
        nfev += 1
        cn = 0.5 * float(trial[0] @ trial[0]) if trial is not None else math.inf
        rho = (cost - cn) / predicted if predicted > 0 else -1.0
        if not rho > 0:
            lam *= nu
            nu *= 2.0
            if lam > 1e12:
                status = 2      # no step lowers the cost: a minimum to working precision
                break
            continue
        lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
        nu = 2.0
        sigma2 = 2.0 * cn / dof
        gain = cost - cn
        out = evaluate(xn, True)
        njev += 1
        if out is None:
            raise EstimationError("time stage: the model became unevaluable at an accepted step")
        (r, J), x, cost = out, xn, cn
        if gain < max(0.5 * sigma2, _TIME_FTOL * cn):
            status = 1
            break
    return _StageResult(x, r, J, cost, nfev, njev, status)


def _solve_stage(problem: _Problem, stage: str, theta0: np.ndarray, max_nfev: int,
                 active: np.ndarray | None = None):
    """One stage over the ``active`` parameters; the others keep their values.

    A parameter the stage's data cannot see (the B entry of an input no run
    moves) has a Jacobian column of rounding noise: a trust-region step
    would send it anywhere at no cost, so it is left out.
    """
    par = problem.par
    if active is None:
        active = np.ones(len(par), bool)
    s = par.scales[active]
    base = np.asarray(theta0, float).copy()

    def full(x):
        theta = base.copy()
        theta[active] = x * s
        return theta

    def evaluate(x, jac):
        theta = full(x)
        if stage == "time":
            out = problem.time_residual(theta, jac)
        else:
            out = problem.freq_residual(theta, stage, jac)
        if out is None or not jac:
            return out
        return out[0], out[1][:, active] * s[None, :]

    x0 = base[active] / s
    lo, hi = par.lower[active] / s, par.upper[active] / s
    if stage == "time":
        sol = _levenberg_marquardt(evaluate, x0, lo, hi, max_nfev)
        return full(sol.x), sol
    size = {}

    def fun(x):
        # residual only: rejected trust-region steps never pay for a Jacobian
        out = evaluate(x, False)
        if out is None:
            return np.full(size["n"], np.inf)
        return out[0]

    def jacobian(x):
        out = evaluate(x, True)
        if out is None:
            raise EstimationError(f"stage {stage!r}: the model became unevaluable at an "
                                  "accepted step")
        return out[1]

    r0 = evaluate(x0, False)
    if r0 is None:
        raise EstimationError(f"stage {stage!r}: the starting model cannot be evaluated "
                              "(unstable or singular)")
    size["n"] = r0[0].size
    sol = scipy.optimize.least_squares(
        fun, x0, jac=jacobian, bounds=(lo, hi), method="trf", x_scale=1.0,
        max_nfev=max_nfev, xtol=1e-6, ftol=1e-5, gtol=1e-8)
    return full(sol.x), sol


# ---------------------------------------------------------------------------
# measured FRFs
# ---------------------------------------------------------------------------
def measured_frf(rec: Record, run: _Run, outputs, nperseg, estimator) -> tuple[FRF, np.ndarray]:
    """FRF of the outputs w.r.t. the excited input, and where the input is excited.

    A line counts as excited where the input autospectrum is within
    ``EXCITED_DB`` of its peak: elsewhere H1 divides noise by almost nothing
    and a chance coherence can pass any threshold.
    """
    from ..estimate import spectral

    fr = spectral.frf(rec, run.excited, list(outputs), estimator=estimator, nperseg=nperseg)
    sp = spectral.psd(rec, [run.excited], nperseg=nperseg)
    gxx = np.interp(fr.freq, sp.freq, sp.psd[0])
    return fr, gxx >= gxx.max() * 10 ** (-EXCITED_DB / 10)


def _above_noise_floor(rec: Record, name: str, nperseg: int, freq: np.ndarray) -> np.ndarray:
    """Lines of ``freq`` where channel ``name`` rises ``FLOOR_DB`` above its noise floor.

    The floor is the 10th percentile of the channel's autospectrum below
    0.45 fs: a surface at rest logs sensor noise, flat, with no line far
    above that, whereas a sweep or a random excitation stands tens of dB
    over it in its band.
    """
    from ..estimate import spectral

    sp = spectral.psd(rec, [name], nperseg=nperseg)
    g = sp.psd[0]
    inband = (sp.freq > 0) & (sp.freq < 0.45 * rec.fs)
    floor = float(np.percentile(g[inband], 10)) if inband.any() else 0.0
    return np.interp(freq, sp.freq, g) >= floor * 10 ** (FLOOR_DB / 10)


def _check_excites(rec: Record, run: _Run, nperseg: int, fmin, fmax, min_coherence) -> None:
    """Refuse a run whose inputs only log sensor noise (a gust or ambient run, surfaces at rest).

    Its most-moving input would otherwise pass for an excitation: chance
    coherence over a few averages lets scattered lines through, and the
    fit would follow noise.
    """
    fr = run.frf
    f = fr.freq
    band = (f > 0) & (f < 0.45 * run.fs)
    if fmin is not None:
        band &= f >= fmin
    if fmax is not None:
        band &= f <= fmax
    coherent = (np.ones(f.size, bool) if fr.coherence is None
                else np.any(fr.coherence[:, 0] >= min_coherence, axis=0))
    n_real = int(np.sum(band & coherent & _above_noise_floor(rec, run.excited, nperseg, f)))
    if n_real < 3:
        raise DataError(
            f"{run.id}: excites none of the model's inputs: {run.excited}, the one that moves "
            f"most (std {float(np.std(rec[run.excited])):.3g}), rises {FLOOR_DB:g} dB above its "
            f"noise floor with coherent outputs at only {n_real} FRF lines (at least 3 needed); "
            "a run with the surfaces at rest (gust, ambient) cannot adjust the model")


def default_nperseg(rec: Record) -> int:
    """Segment length whose 50%-overlapped segments tile the whole run.

    A sweep excites its top frequencies only in the last seconds; the usual
    power-of-two segments drop the tail of the run (and with it those
    frequencies). Up to 9 segments, each at least 20 s where the run allows.
    """
    n = rec.n_samples
    k = int(np.clip(2 * n // max(int(20 * rec.fs), 1) - 1, 1, 9))
    nps = (2 * n) // (k + 1)
    return int(nps - nps % 2) if k > 1 else n


def select_lines(frf: FRF, excited, fmin, fmax, fs, min_coherence):
    f = frf.freq
    keep = (f > 0) & (f < 0.45 * fs)
    if excited is not None:
        keep &= excited
    if fmin is not None:
        keep &= f >= fmin
    if fmax is not None:
        keep &= f <= fmax
    H = frf.data[:, 0]
    keep &= np.all(np.isfinite(H), axis=0) & np.all(H != 0, axis=0)
    if frf.coherence is not None:
        # a line counts for each output where that output is coherent
        coh = frf.coherence[:, 0]
        keep &= np.any(coh >= min_coherence, axis=0)
        g = np.clip(coh[:, keep], 0.0, _COHERENCE_CAP)
        w = np.where(coh[:, keep] >= min_coherence, np.sqrt(g / (1.0 - g)), 0.0)
    else:
        w = np.ones((H.shape[0], int(keep.sum())))
    lines = np.nonzero(keep)[0]
    if lines.size:
        w = w / np.sqrt(lines.size)
    return lines, w


# ---------------------------------------------------------------------------
# the result
# ---------------------------------------------------------------------------
@dataclass(eq=False)
class GreyboxResult(Result):
    """An adjusted grey-box model and everything needed to judge it.

    Attributes
    ----------
    model, prior : StateSpaceModel
        Fitted and prior models (same names, masks, bounds and ties).
    parameters : list of dict
        One per free parameter: ``entry``, ``prior``, ``fitted``,
        ``change_pct`` (``100 (fitted / prior - 1)``: -30 means 30% less
        effective or stiff, whatever the sign convention), ``std`` (from the
        Jacobian of the last stage).
    covariance : ndarray
        Parameter covariance (parameter units), in ``parameters`` order.
    fit_percent, fit_percent_prior : dict
        ``"output/input"`` -> fit (%) of the sampled-data model FRF to the
        measured FRF, over the band's lines where that pair's coherence is
        at least ``min_coherence``.
    modes, modes_prior : list of dict
        :func:`modal_table` of fitted and prior models.
    fit_percent_time, fit_percent_time_prior : dict
        ``"output/input"`` -> fit (%) of the simulated to the measured time
        histories of the runs exciting that input (offsets removed).
    frf_measured, frf_prior, frf_fitted : list of FRF
        Per run: measured FRF (outputs w.r.t. the excited input) and the
        prior and fitted models' FRFs on the same lines.
    stages : list of dict
        Per stage: name, cost before/after, function evaluations, seconds.
    params : dict
        Settings used (band, nperseg, hold, stages, ...), for traceability.
    """

    model: StateSpaceModel
    prior: StateSpaceModel
    parameters: list[dict]
    covariance: np.ndarray
    fit_percent: dict[str, float]
    fit_percent_prior: dict[str, float]
    modes: list[dict]
    modes_prior: list[dict]
    frf_measured: list[FRF]
    frf_prior: list[FRF]
    frf_fitted: list[FRF]
    fit_percent_time: dict[str, float] = field(default_factory=dict)
    fit_percent_time_prior: dict[str, float] = field(default_factory=dict)
    stages: list[dict] = field(default_factory=list)
    params: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def sys(self):
        """Fitted model as a python-control ``StateSpace`` (named states, inputs, outputs)."""
        return self.model.to_control()

    def summary(self) -> dict:
        """JSON-ready summary: ``A``, ``B``, ``C``, ``D``, ``fit_percent``, ``modes``, ..."""
        return {
            "states": self.model.states, "inputs": self.model.inputs,
            "outputs": self.model.outputs,
            "A": self.model.A.tolist(), "B": self.model.B.tolist(),
            "C": self.model.C.tolist(), "D": self.model.D.tolist(),
            "fit_percent": self.fit_percent, "fit_percent_prior": self.fit_percent_prior,
            "fit_percent_time": self.fit_percent_time,
            "fit_percent_time_prior": self.fit_percent_time_prior,
            "modes": self.modes, "modes_prior": self.modes_prior,
            "parameters": self.parameters, "stages": self.stages, "params": self.params,
            # in ``parameters`` order: what a fit that keeps this model fixed propagates
            "covariance": np.asarray(self.covariance, dtype=float).tolist(),
            "warnings": list(self.warnings), "notes": list(self.notes), "checks": [],
        }

    def to_pandas(self, table: str = "parameters"):
        """A table: ``"parameters"`` (default), ``"modes"`` (prior and fitted) or ``"fit"``."""
        import pandas as pd

        check_option("table", table, ("parameters", "modes", "fit"))
        if table == "parameters":
            return (pd.DataFrame(self.parameters).drop(columns="entries", errors="ignore")
                    .set_index("entry"))
        if table == "fit":
            rows = [{"pair": k, "fit_percent_prior": self.fit_percent_prior.get(k),
                     "fit_percent": v,
                     "fit_percent_time_prior": self.fit_percent_time_prior.get(k),
                     "fit_percent_time": self.fit_percent_time.get(k)}
                    for k, v in self.fit_percent.items()]
            return pd.DataFrame(rows).set_index("pair")
        rows = []
        for label, modes in (("prior", self.modes_prior), ("fitted", self.modes)):
            for k, m in enumerate(modes):
                row = {"model": label, "mode": k, "freq_hz": m["freq_hz"], "zeta": m["zeta"],
                       "freq_std_hz": m.get("freq_std_hz", math.nan),
                       "zeta_std": m.get("zeta_std", math.nan)}
                row.update({f"participation_{s}": v for s, v in m["participation"].items()})
                rows.append(row)
        return pd.DataFrame(rows)

    def plot(self, ax: Any = None, **kwargs: Any):
        """FRF overlays of measured, prior and fitted models.

        See :func:`sysid.plot.greybox.plot_greybox`; returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.greybox import plot_greybox

        return plot_greybox(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {"free parameters": len(self.parameters),
                                "runs": len(self.frf_measured)}
        for pair, v in self.fit_percent.items():
            rows[f"fit {pair} (%)"] = f"{v:.2f} (prior {self.fit_percent_prior.get(pair, math.nan):.2f})"
        for k, m in enumerate(self.modes):
            rows[f"mode {k}"] = f"{m['freq_hz']:.5g} Hz, zeta {m['zeta']:.4g}"
        return summary_html("Grey-box fit", rows)

    def __repr__(self) -> str:
        worst = min(self.fit_percent.values()) if self.fit_percent else math.nan
        return (f"<GreyboxResult: {len(self.parameters)} parameters, "
                f"{len(self.frf_measured)} runs, "
                f"worst fit {worst:.1f}%>")


def _model_frfs(model: StateSpaceModel, runs: Sequence[_Run], hold: str) -> list[FRF]:
    out = []
    for run in runs:
        f = run.frf.freq[run.lines]
        i = model.inputs.index(run.excited)
        H = sampled_frf(model.A, model.B[:, [i]], model.C, model.D[:, [i]], f, run.fs, hold)
        out.append(FRF(f, np.moveaxis(H, 0, -1), [run.excited], list(model.outputs),
                       estimator="model", params={"run": run.id, "hold": hold}))
    return out


def _fit_table(model_frfs: Sequence[FRF], measured: Sequence[FRF],
               min_coherence: float) -> dict[str, float]:
    """FRF fit per pair over the lines where that pair's coherence is high enough."""
    acc: dict[str, list] = {}
    for mf, me in zip(model_frfs, measured):
        for o, y in enumerate(mf.outputs):
            key = f"{y}/{mf.inputs[0]}"
            use = (np.ones(me.freq.size, bool) if me.coherence is None
                   else me.coherence[o, 0] >= min_coherence)
            a, b = acc.setdefault(key, ([], []))
            a.append(mf.data[o, 0, use])
            b.append(me.data[o, 0, use])
    return {k: round(fit_percent(np.concatenate(a), np.concatenate(b)), 3)
            for k, (a, b) in acc.items()}


def _time_fit_table(model: StateSpaceModel, runs: Sequence[_Run], hold: str,
                    skip_s: float) -> dict[str, float]:
    """Time-domain fit (%) per output/excited-input pair, output offsets removed."""
    acc: dict[str, tuple[list, list]] = {}
    for run in runs:
        skip = int(round(skip_s * run.fs))
        Yhat = _simulate_model(model, run, hold)[:, skip:]
        Ym = run.Y[:, skip:]
        for o, y in enumerate(model.outputs):
            a, b = acc.setdefault(f"{y}/{run.excited}", ([], []))
            a.append(Yhat[o] - Yhat[o].mean())
            b.append(Ym[o] - Ym[o].mean())
    return {k: round(fit_percent(np.concatenate(a), np.concatenate(b)), 3)
            for k, (a, b) in acc.items()}


def _check_stable(model: StateSpaceModel, what: str) -> None:
    lam = model.eigenvalues()
    bad = lam[lam.real >= 0]
    if bad.size:
        where = f"{model.source}: " if model.source else ""
        l0 = bad[np.argmax(bad.real)]
        raise ParameterError(
            f"{where}{what} model is unstable: eigenvalue {l0.real:.4g}{l0.imag:+.4g}j of A "
            f"(at {abs(l0) / 2 / np.pi:.4g} Hz) has a non-negative real part; "
            "a grey-box prior must be stable")


def fit_greybox(
    model: StateSpaceModel,
    runs: Sequence[Record],
    *,
    frfs: Sequence[FRF] | None = None,
    excitation: Sequence[str | None] | None = None,
    fmin: float | None = None,
    fmax: float | None = None,
    nperseg: int | None = None,
    estimator: str = "H1",
    min_coherence: float = 0.6,
    hold: str = "foh",
    stages: Sequence[str] = STAGES,
    skip_s: float = 0.0,
    max_nfev: int | Mapping[str, int] | None = None,
) -> GreyboxResult:
    """Adjust the free entries of a grey-box model to measured sweeps.

    Parameters
    ----------
    model : StateSpaceModel
        Prior model with its free-entry masks, bounds and ties (see
        :mod:`sysid.models`). Must be stable.
    runs : sequence of Record
        One or more runs, each exciting one model input; each must carry
        every model output. Other model inputs that move in a run (std at
        least ``QUIET_INPUT`` = 10% of the excited input's) are simulated
        too; quieter ones are surfaces at rest whose channel is sensor noise,
        and are left out. Inputs are taken relative to their first samples
        (the trim), outputs relative to a fitted offset.
    frfs : sequence of FRF, optional
        Measured FRFs (outputs w.r.t. the excited input), one per run; by
        default estimated with :func:`sysid.estimate.spectral.frf`.
    excitation : sequence of str, optional
        The excited input of each run; by default the model input with the
        largest standard deviation in the run.
    fmin, fmax : float, optional
        Band (Hz) of the frequency-domain stages and of the fit percentages.
    nperseg : int, optional
        Segment length of the FRF estimate; default about 20 s (at least a
        quarter of the run), rounded to a power of two.
    estimator : {"H1", "H2", "Hv"}
    min_coherence : float
        An output's FRF line counts (in the fit and in ``fit_percent``) only
        where its coherence is at least this.
    hold : {"foh", "zoh"}
        Inter-sample behaviour of the inputs for the exact discretisation.
    stages : sequence of {"logmag", "log", "time"}
        Stages to run, in order (see the module docstring).
    skip_s : float
        Seconds at the start of each run left out of the time-domain
        residual (initial transient when the run does not start at rest).
    max_nfev : int or dict, optional
        Function evaluations allowed per stage (one number, or per stage
        name); default 40 for ``"logmag"`` (it only has to bring the modes
        into place), 60 for ``"log"``, 20 for ``"time"``.

    Returns
    -------
    GreyboxResult

    Raises
    ------
    ParameterError
        Unstable prior, all parameters fixed, bad options.
    ChannelError
        A run lacks a model output or has none of the model's inputs.
    DataError
        A run excites none of the model's inputs, or has NaN samples.
    EstimationError
        The fit cannot be evaluated or diverges.

    Examples
    --------
    >>> from sysid.io import read_model as load_model     # doctest: +SKIP
    >>> res = fit_greybox(load_model("wing.toml"), [rec_elev, rec_ail])  # doctest: +SKIP
    >>> res.fit_percent["pitch/elevator"] > 97             # doctest: +SKIP
    True
    """
    stages = _checked_stages(model, stages, hold, estimator, min_coherence, fmin, fmax, skip_s)
    par = model.parametrisation()
    if isinstance(runs, Record):
        runs = [runs]
    prepared = prepare_runs(model, runs, excitation)
    for run in prepared:
        if skip_s * run.fs >= run.U.shape[1] - 10:
            raise ParameterError(f"{run.id}: skip_s {skip_s} s leaves nothing of the run "
                                 f"({run.U.shape[1] / run.fs:g} s long)")
    if frfs is not None and len(frfs) != len(prepared):
        raise ParameterError(f"got {len(frfs)} FRFs for {len(prepared)} runs; give one per run")
    nps = _attach_frfs(model, runs, prepared, frfs, nperseg, estimator, fmin, fmax,
                       min_coherence, stages)
    problem = _Problem(model, par, prepared, hold, skip_s)
    active = _active_parameters(model, par, prepared)
    theta, history, last = _run_stages(problem, par.prior.copy(), stages, active, max_nfev)
    fitted = par.to_model(theta)
    try:
        _check_stable(fitted, "fitted")
    except ParameterError as e:
        raise EstimationError(str(e)) from e
    if last is None:
        raise ParameterError(
            f"stages {', '.join(stages)} see none of the free parameters (B entries of inputs "
            "that no run excites); add the time stage or a run exciting those inputs")
    stage_last, sol_last, act = last
    cov = np.full((len(par), len(par)), np.inf)     # not identified by these runs
    if stage_last == "time":
        cov_act, line_factor = _covariance(sol_last, par.scales[act],
                                           problem.time_layout), 1.0
    else:
        # neighbouring FRF lines share leakage and Welch segments: their residuals are
        # correlated, and s^2 (J^T J)^-1 counts them as independent
        line_factor = _line_correlation_factor(np.asarray(sol_last.fun),
                                               problem.freq_layout(stage_last))
        cov_act = _covariance(sol_last, par.scales[act]) * line_factor
    cov[np.ix_(act, act)] = cov_act
    parameters = _parameter_table(par, theta, cov)
    measured = [FRF(r.frf.freq[r.lines], r.frf.data[:, :, r.lines], r.frf.inputs, r.frf.outputs,
                    coherence=None if r.frf.coherence is None else r.frf.coherence[:, :, r.lines],
                    estimator=r.frf.estimator, params=r.frf.params,
                    mag_bias=None if r.frf.mag_bias is None else r.frf.mag_bias[:, :, r.lines])
                for r in prepared]
    frf_prior = _model_frfs(model, prepared, hold)
    frf_fitted = _model_frfs(fitted, prepared, hold)
    used = np.concatenate([m.freq for m in measured])
    band = [float(used.min()), float(used.max())] if used.size else [None, None]
    not_identified = [q for q, a in zip(par.names, act) if not a]
    notes, warnings = _greybox_commentary(stage_last, line_factor, history, not_identified)
    return GreyboxResult(
        model=fitted, prior=model, parameters=parameters, covariance=cov,
        fit_percent_time=_time_fit_table(fitted, prepared, hold, skip_s),
        fit_percent_time_prior=_time_fit_table(model, prepared, hold, skip_s),
        fit_percent=_fit_table(frf_fitted, measured, min_coherence),
        fit_percent_prior=_fit_table(frf_prior, measured, min_coherence),
        modes=modal_table(fitted.A, fitted.states, cov, par.G["A"]),
        modes_prior=modal_table(model.A, model.states),
        frf_measured=measured, frf_prior=frf_prior, frf_fitted=frf_fitted,
        stages=history,
        params={"stages": stages, "hold": hold, "fmin": fmin, "fmax": fmax,
                "band_hz": band, "nperseg": nps, "estimator": estimator,
                "min_coherence": min_coherence, "skip_s": skip_s, "max_nfev": max_nfev,
                "runs": [{"id": r.id, "excited": r.excited, "fs": r.fs,
                          "simulated_inputs": [model.inputs[i] for i in r.in_idx],
                          "n_samples": int(r.U.shape[1]), "n_lines": int(r.lines.size),
                          "source": rec.provenance.source, "sha256": rec.provenance.sha256}
                         for r, rec in zip(prepared, runs)],
                "model_source": model.source,
                "n_parameters": len(par), "uncertainty_from": stage_last,
                "line_correlation_factor": line_factor,
                "not_identified": not_identified},
        warnings=warnings, notes=notes,
    )


def _greybox_commentary(stage_last: str, line_factor: float, history, not_identified):
    """How the parameters' std were made (notes), and what could not be (warnings)."""
    if stage_last == "time":
        notes = ["the parameters' std come from the time-domain output error as a sandwich "
                 "over the residual spectra of each run: coloured residuals (unmeasured "
                 "turbulence, model error) widen them where they stand at the modes"]
    else:
        notes = [f"the parameters' std come from the {stage_last!r} FRF residuals, scaled "
                 "by their scatter (model error included) and by "
                 f"{line_factor:.3g} for the correlation of neighbouring lines"]
    warnings = []
    if not_identified:
        warnings.append(f"no std for {', '.join(not_identified)}: no run moves their input, "
                        "so they stay at the prior")
    for st in history[-1:]:          # the stage the std come from
        if not st["converged"]:
            warnings.append(f"stage {st['stage']!r} stopped at its evaluation limit "
                            f"({st['nfev']}): the std assume the minimum was reached")
    return notes, warnings


def _checked_stages(model, stages, hold, estimator, min_coherence, fmin, fmax,
                    skip_s) -> list[str]:
    """The options of :func:`fit_greybox` checked; the stages to run, in order."""
    check_option("hold", hold, HOLDS)
    check_option("estimator", estimator, ("H1", "H2", "Hv"))
    stages = list(stages)
    for s in stages:
        check_option("stage", s, STAGES)
    if not stages:
        raise ParameterError("stages is empty: expected some of " + ", ".join(STAGES))
    if not 0.0 <= min_coherence < 1.0:
        raise ParameterError(f"min_coherence must be in [0, 1), got {min_coherence}")
    if fmin is not None and fmax is not None and not fmin < fmax:
        raise ParameterError(f"band: fmin {fmin} must be below fmax {fmax}")
    if not (math.isfinite(skip_s) and skip_s >= 0):
        raise ParameterError(f"skip_s must be a non-negative number of seconds, got {skip_s}")
    if not isinstance(model, StateSpaceModel):
        raise ParameterError(f"model is a {type(model).__name__}, expected a StateSpaceModel")
    _check_stable(model, "prior")
    return stages


def _attach_frfs(model, runs, prepared, frfs, nperseg, estimator, fmin, fmax,
                 min_coherence, stages) -> list:
    """Each run's measured FRF (given or estimated), its lines and weights; the nperseg used."""
    nps = []
    for k, (rec, run) in enumerate(zip(runs, prepared)):
        excited = None        # lines where the input is excited (known when we estimate)
        if frfs is not None:
            fr = frfs[k]
            try:
                sel = [fr._out(y) for y in model.outputs]
                i = fr._in(run.excited)
            except (ChannelError, ParameterError) as e:
                raise ChannelError(f"{run.id}: FRF given does not fit the run: {e}") from e
            coh = None if fr.coherence is None else fr.coherence[sel][:, [i]]
            bias = None if fr.mag_bias is None else fr.mag_bias[sel][:, [i]]
            fr = FRF(fr.freq, fr.data[sel][:, [i]], [run.excited], list(model.outputs),
                     coherence=coh, estimator=fr.estimator, params=fr.params, mag_bias=bias)
            nps.append(fr.params.get("nperseg"))
        else:
            n_seg = nperseg or default_nperseg(rec)
            fr, excited = measured_frf(rec, run, model.outputs, n_seg, estimator)
            nps.append(n_seg)
        run.frf = fr
        run.lines, run.weight = select_lines(fr, excited, fmin, fmax, run.fs, min_coherence)
        if frfs is None:
            _check_excites(rec, run, nps[-1], fmin, fmax, min_coherence)
        if run.lines.size < 3 and any(s != "time" for s in stages):
            raise EstimationError(
                f"{run.id}: only {run.lines.size} FRF lines in the band with coherence >= "
                f"{min_coherence}; widen the band or lower min_coherence")
    return nps


def _active_parameters(model, par, prepared) -> dict[str, np.ndarray]:
    """Which parameters the frequency stages and the time stage can see."""
    # the frequency stages see the excited input of each run, the time stage
    # every input a run moves: parameters of other inputs stay at the prior
    seen = {"freq": {model.inputs.index(r.excited) for r in prepared},
            "time": set().union(*(set(r.in_idx) for r in prepared))}
    active = {k: np.array([_seen_by(q, v) for q in par.parameters]) for k, v in seen.items()}
    if not active["time"].any():
        raise ParameterError(
            "no run moves an input with free entries: free parameters "
            f"{', '.join(par.names)}; the runs move "
            + ", ".join(sorted({model.inputs[i] for i in seen['time']})))
    return active


def _run_stages(problem: _Problem, theta: np.ndarray, stages: list[str],
                active: dict[str, np.ndarray], max_nfev):
    """Run the stages in order; the parameters, each stage's record, and the last stage run."""
    history = []
    last = None
    nfev = dict(_MAX_NFEV)
    if isinstance(max_nfev, Mapping):
        nfev.update(max_nfev)
    elif max_nfev is not None:
        nfev = {k: int(max_nfev) for k in STAGES}
    for stage in stages:
        t0 = time.perf_counter()
        act = active["time" if stage == "time" else "freq"]
        if not act.any():
            continue
        theta_new, sol = _solve_stage(problem, stage, theta, nfev[stage], act)
        if not np.all(np.isfinite(theta_new)):
            raise EstimationError(f"stage {stage!r} diverged (non-finite parameters)")
        history.append({"stage": stage, "cost": float(sol.cost), "nfev": int(sol.nfev),
                        "njev": int(sol.njev or 0), "converged": bool(sol.status > 0),
                        "seconds": round(time.perf_counter() - t0, 3)})
        theta, last = theta_new, (stage, sol, act)
    return theta, history, last


def _parameter_table(par, theta: np.ndarray, cov: np.ndarray) -> list[dict]:
    """One row per free parameter: prior, fitted, change and std."""
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    parameters = []
    for q, v, sd in zip(par.parameters, theta, std):
        parameters.append({
            "entry": q.name, "prior": q.prior, "fitted": float(v),
            "change_pct": float(100 * (v / q.prior - 1)) if q.prior else math.nan,
            "std": float(sd) if np.isfinite(sd) else math.nan,
            # (matrix, row, col, coef): the parameter adds coef * value to each entry
            "entries": [[m, int(r), int(c), float(k)] for m, r, c, k in q.entries],
        })
    return parameters




#: Half-width (bins) of the Daniell smoother of the residual spectra in the
#: coloured-noise covariance: narrow, so a lightly damped mode's peak in the
#: residual (turbulence response) is not smeared away.
_SPECTRUM_HALF_WIDTH = 3


def _seen_by(q, inputs: set) -> bool:
    """Whether a parameter acts on the data: an A or C entry always, a B or D
    entry only through an input in ``inputs``."""
    return any(key in ("A", "C") or j in inputs for key, _, j, _ in q.entries)


def _covariance(sol, scales, layout=None) -> np.ndarray:
    """Parameter covariance in parameter units.

    Without ``layout``: Gauss-Newton ``s^2 (J^T J)^-1`` (independent
    residuals, right for FRF lines). With ``layout`` (the time stage: per
    run, the number of outputs and samples of its residual block) the
    output noise may be coloured (turbulence response, input sensor noise
    through the model), and white-noise formulas would be overconfident by
    the ratio of the noise spectrum at the modes to its mean. The sandwich
    ``N^-1 M N^-1`` with ``N = J^T J`` and ``M = J^T Cov(e) J`` evaluated in
    the frequency domain, ``M = 1/T sum_f J(f)^H S_e(f) J(f)``, with
    ``S_e`` the smoothed cross-periodogram of the residuals of each run
    (Ljung's asymptotic covariance of output-error estimates under coloured
    noise); for white noise it reduces to the Gauss-Newton one.

    From the eigen-decomposition of the normal matrix of the column-
    equilibrated Jacobian: a weakly identified combination (a velocity
    coupling the sweeps barely feel) then keeps its digits and gets a large,
    finite variance. Directions with an eigenvalue below 1e-12 of the
    largest (a parameter no run excites, or a combination the data cannot
    separate) give infinite variance to the parameters they involve.
    """
    J = np.asarray(sol.jac)
    r = np.asarray(sol.fun)
    dof = max(r.size - J.shape[1], 1)
    s2 = float(r @ r) / dof
    # columns equilibrated first: the normal matrix of the raw Jacobian can
    # have eigenvalues 1e-14 of its largest, where it has lost its digits
    d = np.linalg.norm(J, axis=0)
    d[d == 0] = 1.0
    Js = J / d
    lam, V = np.linalg.eigh(Js.T @ Js)
    ok = lam > max(float(lam.max()), 1e-300) * 1e-12
    Ninv = ((V[:, ok] / lam[ok]) @ V[:, ok].T) / np.outer(d, d)
    if layout is None:
        cov_x = Ninv * s2
    else:
        M = _coloured_noise_information(J, r, layout, Ninv)
        cov_x = Ninv @ M @ Ninv
    if not np.all(ok):
        touched = np.any(np.abs(V[:, ~ok]) > 1e-6, axis=1)
        cov_x[touched, :] = np.inf
        cov_x[:, touched] = np.inf
    return cov_x * np.outer(scales, scales)


#: Largest variance inflation from the correlation of neighbouring FRF lines.
_MAX_LINE_FACTOR = 20.0


def _line_correlation_factor(r: np.ndarray, layout) -> float:
    """Variance inflation ``(1 + rho) / (1 - rho)`` from the lag-1 correlation ``rho`` of
    the residuals of neighbouring FRF lines (pooled over runs, parts and outputs): the
    number of independent residuals is that of the lines divided by it (an AR(1)
    effective sample size). 1 where they are uncorrelated or anti-correlated."""
    num = den = 0.0
    start = 0
    for parts, lines, p in layout:
        for _ in range(parts):
            stop = start + lines * p
            block = r[start:stop].reshape(lines, p)
            num += float(np.sum(block[1:] * block[:-1]))
            den += float(np.sum(block ** 2))
            start = stop
    if den <= 0 or start != r.size:
        return 1.0
    rho = float(np.clip(num / den, 0.0, 0.99))
    return float(min((1 + rho) / (1 - rho), _MAX_LINE_FACTOR))


def _coloured_noise_information(J: np.ndarray, r: np.ndarray, layout,
                                Ninv: np.ndarray | None = None) -> np.ndarray:
    """``J^T Cov(e) J`` for residuals ``r`` stationary within each run's block.

    ``layout`` lists (outputs, samples) per block of rows (output-major, as
    the residuals are stacked). One-sided DFTs: half the memory of the
    Jacobian's full transform; the negative frequencies are the conjugates.
    """
    K = J.shape[1]
    M = np.zeros((K, K))
    start = 0
    h = _SPECTRUM_HALF_WIDTH
    kernel = np.ones(2 * h + 1) / (2 * h + 1)
    for p, n in layout:
        stop = start + p * n
        E = np.fft.rfft(r[start:stop].reshape(p, n), axis=1)            # (p, F)
        X = np.fft.rfft(J[start:stop].reshape(p, n, K).transpose(0, 2, 1), axis=2)  # (p, K, F)
        if Ninv is not None:
            # the fit absorbs part of the noise at the lines that inform it
            # most (a light mode's few lines): E|E(f)|^2 = (1 - h(f)) n S(f),
            # h the leverage of line f; undo it (HC2) or the std comes out low
            lev = np.stack([np.sum((Ninv @ X[a]) * X[a].conj(), axis=0).real
                            for a in range(p)]) / n
            E = E / np.sqrt(1.0 - np.clip(lev, 0.0, 0.9))
        S = E[:, None, :] * E[None, :, :].conj() / n                    # (p, p, F)
        F = S.shape[-1]
        if h and F > 2 * h + 2:
            # Daniell smoothing; beyond both ends the spectrum continues as
            # its mirror image (S(-f) = conj(S(f)))
            lo = S[..., 1:h + 1][..., ::-1].conj()
            hi = S[..., F - h - 1:F - 1][..., ::-1].conj()
            S = scipy.signal.fftconvolve(np.concatenate([lo, S, hi], axis=-1),
                                         kernel[None, None], mode="valid", axes=-1)
        wf = np.full(F, 2.0)          # each positive frequency stands for +-f
        wf[0] = 1.0
        if n % 2 == 0:
            wf[-1] = 1.0
        # M_kl = 1/n sum_f sum_ab conj(X_a,k(f)) S_ab(f) X_b,l(f)
        for a in range(p):
            Xa = X[a].conj()
            for b in range(p):
                M += ((Xa * (S[a, b] * wf)) @ X[b].T).real / n
        start = stop
    return M


# ---------------------------------------------------------------------------
# new input column (gust vane)
# ---------------------------------------------------------------------------
@dataclass(eq=False)
class InputColumnResult(Result):
    """B column of a new input estimated with A (and the rest) fixed.

    Attributes
    ----------
    model : StateSpaceModel
        The model with the new input appended (its column fixed).
    input : str
    column, std : ndarray (n_states,)
        Estimated column and its standard deviation (NaN for rows not free),
        robust to coloured residuals (the unmeasured turbulence's response).
    fit_percent : dict
        ``"output/input"`` -> time-domain fit (%) over the gust runs.
    time, measured, simulated : list of ndarray
        Per run: time (s), measured and simulated outputs (p, N), offsets removed.
    params : dict
    fit_percent_frf : dict
        ``"output/input"`` -> fit (%) of the fitted model's sampled-data FRF to
        the measured (Welch H1) FRF of the gust runs, over the lines whose
        coherence is at least 0.6 (nan where none is).
    frf_measured, frf_fitted : list of FRF
        Per run: measured and model FRFs of the outputs w.r.t. the new input.
    warnings, notes : list of str
    """

    model: StateSpaceModel
    input: str
    column: np.ndarray
    std: np.ndarray
    fit_percent: dict[str, float]
    time: list[np.ndarray]
    measured: list[np.ndarray]
    simulated: list[np.ndarray]
    params: dict = field(default_factory=dict)
    fit_percent_frf: dict = field(default_factory=dict)
    frf_measured: list = field(default_factory=list, repr=False)
    frf_fitted: list = field(default_factory=list, repr=False)
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    def summary(self) -> dict:
        """JSON-ready summary: ``input``, ``column`` and ``column_std`` (``{state: value}``,
        std None where the row is not free), ``std`` (the same as a list), ``fit_percent``
        (time domain), ``fit_percent_frf``, ``B`` (the new model's), ``params``,
        ``warnings``, ``notes``, ``checks``."""
        def num(v):
            return None if not np.isfinite(v) else float(v)

        states = list(self.model.states)
        return {"input": self.input, "states": states,
                "column": {st: float(v) for st, v in zip(states, self.column)},
                "column_std": {st: num(v) for st, v in zip(states, self.std)},
                "std": [num(v) for v in self.std],
                "fit_percent": dict(self.fit_percent),
                "fit_percent_frf": {k: num(v) for k, v in self.fit_percent_frf.items()},
                "B": self.model.B.tolist(), "params": self.params,
                "validation": self.params.get("validation"),
                "warnings": list(self.warnings), "notes": list(self.notes), "checks": []}

    def validate(self, runs: Sequence[Record], skip_s: float | None = None) -> dict[str, float]:
        """Time-domain fit (%) per ``"output/input"`` of the model with the fitted column
        on other runs (not used for the fit) that carry the new input and every output."""
        if isinstance(runs, Record):
            runs = [runs]
        skip = self.params.get("skip_s", 0.0) if skip_s is None else skip_s
        for k, rec in enumerate(runs):
            missing = [c for c in [self.input] + list(self.model.outputs) if c not in rec.names]
            if missing:
                raise ChannelError(f"{_run_name(rec, k)}: channel(s) {', '.join(missing)} not "
                                   f"in the run; the run has: {', '.join(rec.names)}")
        _, fits = _column_fits(self.model, self.model, list(runs), self.input,
                               self.params.get("hold", "foh"), skip, [None] * len(runs))
        return fits

    def to_pandas(self):
        """One row per state: ``B[state,input]`` estimate and std."""
        import pandas as pd

        return pd.DataFrame({"state": self.model.states, "value": self.column,
                             "std": self.std}).set_index("state")

    def plot(self, ax: Any = None, **kwargs: Any):
        """Measured vs simulated outputs of the gust runs.

        See :func:`sysid.plot.greybox.plot_input_column`; returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.greybox import plot_input_column

        return plot_input_column(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        rows: dict[str, Any] = {
            f"B[{s}]": f"{format_uncertain(v, e)}" for s, v, e in zip(self.model.states, self.column,
                                                               self.std) if np.isfinite(e)}
        rows.update({f"fit {k} (%)": v for k, v in self.fit_percent.items()})
        return summary_html(f"Input column {self.input}", rows)


def fit_input_column(
    model: StateSpaceModel,
    runs: Sequence[Record],
    input: str,
    *,
    rows: Sequence[str] | None = None,
    hold: str = "foh",
    skip_s: float = 0.0,
    fixed_uncertainty: Mapping[str, Any] | None = None,
) -> InputColumnResult:
    """Estimate the B column of an extra input (e.g. a gust vane) with A fixed.

    The outputs are linear in the column, so this is one linear least
    squares on the time histories: each free row contributes the simulated
    response to the input entering that state equation. Known model inputs
    present in the runs are simulated with the model and subtracted.

    Parameters
    ----------
    model : StateSpaceModel
        Model without ``input``; its A, B, C, D are kept.
    runs : sequence of Record
        Gust runs carrying ``input`` and every model output.
    input : str
        Channel name of the new input.
    rows : sequence of str, optional
        States whose equation the input enters; default: every state that is
        not a kinematic relation (``d theta/dt = q``).
    hold : {"foh", "zoh"}
    skip_s : float
        Seconds at the start of each run left out of the residual.
    fixed_uncertainty : mapping, optional
        The uncertainty of the fixed part, as a model adjustment gives it:
        ``{"entries": [[(matrix, row, col, coef), ...] per parameter], "covariance":
        (K, K)}``. The column's σ then adds what that uncertainty moves it by
        (first order: the column refitted with each parameter moved by its σ,
        combined through the covariance), not only the noise of the gust runs.

    Returns
    -------
    InputColumnResult
    """
    check_option("hold", hold, HOLDS)
    if input in model.inputs:
        raise ParameterError(f"input {input!r} is already in the model; inputs: "
                             f"{', '.join(model.inputs)}")
    _check_stable(model, "given")
    if isinstance(runs, Record):
        runs = [runs]
    if not runs:
        raise ParameterError(f"no gust runs given to estimate the B column of {input!r}")
    ext, free_rows = _with_free_column(model, input, rows)
    n = model.n_states
    par = ext.parametrisation()
    M, y, layout, times, meas, runs_info = _column_regressors(ext, par, runs, input, hold,
                                                              skip_s)
    b, *_ = np.linalg.lstsq(M, y, rcond=None)
    resid = y - M @ b
    dof = max(y.size - b.size, 1)
    s2 = float(resid @ resid) / dof
    try:
        Ninv = np.linalg.inv(M.T @ M)
    except np.linalg.LinAlgError as e:
        raise EstimationError(
            f"B column of {input!r} is not identifiable from these runs "
            "(singular normal matrix)") from e
    # what the column does not explain is mostly the unmeasured turbulence's
    # response: coloured, so the white-noise s^2 (M^T M)^-1 would be overconfident
    cov = Ninv @ _coloured_noise_information(M, resid, layout, Ninv) @ Ninv
    notes_fixed = []
    if fixed_uncertainty is not None:
        extra = _fixed_part_covariance(model, runs, input, rows, hold, skip_s, b,
                                       fixed_uncertainty)
        if extra is not None:
            noise_std = np.sqrt(np.clip(np.diag(cov), 0, None))
            cov = cov + extra
            share = float(np.max(np.sqrt(np.clip(np.diag(extra), 0, None))
                                 / np.maximum(np.sqrt(np.diag(cov)), 1e-300)))
            notes_fixed.append(
                "the column's std adds the uncertainty of the fixed model (its parameter "
                "covariance, propagated to first order) to the gust runs' noise "
                f"(noise alone: {', '.join(f'{v:.3g}' for v in noise_std)}); the fixed "
                f"model's uncertainty makes up to {100 * share ** 2:.0f}% of an entry's "
                "variance")
    col = np.zeros(n)
    std = np.full(n, np.nan)
    for k, q in enumerate(par.parameters):
        row = q.entries[0][1]
        col[row] = b[k]
        std[row] = math.sqrt(max(cov[k, k], 0.0))
    fitted = model.with_input(input, col)
    sims, fits = _column_fits(model, fitted, runs, input, hold, skip_s, meas)
    frf_meas, frf_fit, fits_frf = _column_frf_fits(fitted, runs, input, hold)
    rows_used = [model.states[r] for r in free_rows]
    notes = [f"the rest of the model is fixed; {input} enters the equations of "
             f"{', '.join(rows_used)}" + (" (every state that is not a kinematic relation)"
                                          if rows is None else "")] + notes_fixed
    warnings = [f"the fitted model's {pair} FRF fits the measured one only {v:.0f}% over "
                "the coherent lines: the fixed part of the model may not hold at the gust "
                "runs' condition" for pair, v in fits_frf.items() if math.isfinite(v) and v < 50]
    return InputColumnResult(
        model=fitted, input=input, column=col, std=std, fit_percent=fits, time=times,
        measured=meas, simulated=sims,
        params={"hold": hold, "skip_s": skip_s, "rows": rows_used,
                "runs": runs_info, "residual_std": math.sqrt(s2),
                "output_units": {o: runs[0].unit(o) for o in model.outputs},
                "input_unit": runs[0].unit(input)},
        fit_percent_frf=fits_frf, frf_measured=frf_meas, frf_fitted=frf_fit,
        warnings=warnings, notes=notes,
    )


def _fixed_part_covariance(model, runs, input, rows, hold, skip_s, b0, fixed):
    """Covariance the fixed part's uncertainty adds to the column's parameters: the
    column refitted with each fixed parameter moved by its std (J), then J Σ J^T."""
    entries = fixed.get("entries") or []
    cov = np.asarray(fixed.get("covariance") or [], dtype=float)
    if not entries or cov.shape != (len(entries), len(entries)):
        return None
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    J = np.zeros((b0.size, len(entries)))
    mats = {"A": model.A, "B": model.B, "C": model.C, "D": model.D}
    for i, (ents, sd) in enumerate(zip(entries, std)):
        if not np.isfinite(sd) or sd == 0:
            continue
        moved = {k: v.copy() for k, v in mats.items()}
        for m, r, c, k in ents:
            moved[m][int(r), int(c)] += float(k) * sd
        pert = model.replace(**moved)
        try:
            ext, _ = _with_free_column(pert, input, rows)
            M, y, *_ = _column_regressors(ext, ext.parametrisation(), runs, input, hold,
                                          skip_s)
            bi = np.linalg.lstsq(M, y, rcond=None)[0]
        except (EstimationError, np.linalg.LinAlgError):
            continue                          # a move that leaves the model unstable
        J[:, i] = (bi - b0) / sd
    return J @ cov @ J.T


def _column_frf_fits(fitted: StateSpaceModel, runs: Sequence[Record], input: str, hold: str,
                     min_coherence: float = 0.6):
    """Measured (Welch H1) and model FRFs of every output w.r.t. the new input, and the
    fit (%) per output over the lines whose coherence reaches ``min_coherence``."""
    from ..estimate.spectral import frf as welch_frf, psd

    j = fitted.inputs.index(input)
    A, B, C, D = fitted.matrices()
    meas, model, acc = [], [], {}
    for rec in runs:
        # segments of about 20 s: a lightly damped mode's peak needs the resolution
        nps = default_nperseg(rec)
        h = welch_frf(rec, input, list(fitted.outputs), nperseg=nps)
        sp = psd(rec, [input], nperseg=nps)
        g = np.interp(h.freq, sp.freq, sp.psd[0])
        # the lines the vane excites: within EXCITED_DB of its autospectrum's peak
        keep = ((h.freq > 0) & (h.freq < 0.45 * rec.fs)
                & (g >= g.max() * 10 ** (-EXCITED_DB / 10)))
        f = h.freq[keep]
        Hm = sampled_frf(A, B[:, [j]], C, D[:, [j]], f, rec.fs, hold)
        mf = FRF(f, np.moveaxis(Hm, 0, -1), [input], list(fitted.outputs), estimator="model")
        meas.append(h)
        model.append(mf)
        for o, y in enumerate(fitted.outputs):
            use = (np.ones(f.size, bool) if h.coherence is None
                   else h.coherence[o, 0, keep] >= min_coherence)
            a, b = acc.setdefault(f"{y}/{input}", ([], []))
            a.append(mf.data[o, 0, use])
            b.append(h.data[o, 0, keep][use])
    fits = {k: (round(fit_percent(np.concatenate(a), np.concatenate(b)), 3)
                if sum(x.size for x in a) else math.nan) for k, (a, b) in acc.items()}
    return meas, model, fits


def _with_free_column(model: StateSpaceModel, input: str, rows):
    """The model with ``input`` added, only its B column free (in ``rows``); the free rows."""
    from ..models import kinematic_rows

    if rows is None:
        free_rows = [k for k, kin in enumerate(kinematic_rows(model.A)) if not kin]
    else:
        bad = [r for r in rows if r not in model.states]
        if bad:
            raise ParameterError(f"rows {', '.join(bad)} are not states; states: "
                                 f"{', '.join(model.states)}")
        free_rows = [model.states.index(r) for r in rows]
    if not free_rows:
        raise ParameterError("no free rows for the new B column")
    n, p = model.n_states, len(model.outputs)
    ext = model.replace(inputs=model.inputs + [input], B=np.c_[model.B, np.zeros(n)],
                        D=np.c_[model.D, np.zeros(p)],
                        free={"A": np.zeros((n, n), bool),
                              "B": np.c_[np.zeros_like(model.B, bool), np.zeros(n, bool)],
                              "C": np.zeros_like(model.C, bool),
                              "D": np.zeros((p, len(model.inputs) + 1), bool)},
                        free_spec={}, bounds={}, ties={})
    for row in free_rows:
        ext.free["B"][row, -1] = True
    return ext, free_rows


def _column_regressors(ext: StateSpaceModel, par, runs: Sequence[Record], input: str,
                       hold: str, skip_s: float):
    """The weighted linear least-squares problem of the column over every run."""
    model_outputs = ext.outputs
    sim = _Simulator(par, hold)
    theta0 = np.zeros(len(par))
    rows_all, rhs_all = [], []
    times, meas = [], []
    runs_info = []
    layout = []
    for k, rec in enumerate(runs):
        name = _run_name(rec, k)
        missing = [c for c in [input] + list(model_outputs) if c not in rec.names]
        if missing:
            raise ChannelError(f"{name}: channel(s) {', '.join(missing)} not in the run; "
                               f"the run has: {', '.join(rec.names)}")
        prepared = prepare_runs(ext, [rec], [input])[0]
        skip = int(round(skip_s * rec.fs))
        # With theta = 0 the new input contributes nothing: Yhat is the known
        # inputs' response; the sensitivities are the regressors (linear model).
        Y0, dY = sim.simulate(theta0, prepared, True)
        E = (prepared.Y - Y0)[:, skip:]
        E = E - E.mean(axis=1, keepdims=True)
        R = dY[:, :, skip:]
        R = R - R.mean(axis=2, keepdims=True)
        w = 1.0 / (prepared.y_scale[:, None] * math.sqrt(E.shape[1]))
        rows_all.append((R * w[None]).reshape(len(par), -1).T)
        layout.append(E.shape)
        rhs_all.append((E * w).ravel())
        times.append(rec.time[skip:])
        meas.append(E)
        runs_info.append({"id": name, "n_samples": rec.n_samples, "fs": rec.fs})
    M = np.vstack(rows_all)
    y = np.concatenate(rhs_all)
    return M, y, layout, times, meas, runs_info


def _column_fits(model: StateSpaceModel, fitted: StateSpaceModel, runs: Sequence[Record],
                 input: str, hold: str, skip_s: float, meas: list):
    """The fitted model's responses and fit per output (``meas`` gets the measured ones)."""
    p = len(model.outputs)
    fit_par = fitted.replace(free={k: np.zeros_like(v) for k, v in fitted.free.items()})
    sims, fits = [], {}
    acc: dict[int, tuple[list, list]] = {}
    for k, rec in enumerate(runs):
        prepared = prepare_runs(fitted, [rec], [input])[0]
        skip = int(round(skip_s * rec.fs))
        Yhat = _simulate_model(fit_par, prepared, hold)[:, skip:]
        Yhat = Yhat - Yhat.mean(axis=1, keepdims=True)
        Ym = prepared.Y[:, skip:] - prepared.Y[:, skip:].mean(axis=1, keepdims=True)
        meas[k] = Ym
        sims.append(Yhat)
        for o in range(p):
            a, c = acc.setdefault(o, ([], []))
            a.append(Yhat[o])
            c.append(Ym[o])
    for o, (a, c) in acc.items():
        fits[f"{model.outputs[o]}/{input}"] = round(
            fit_percent(np.concatenate(a), np.concatenate(c)), 3)
    return sims, fits




def _simulate_model(model: StateSpaceModel, run: _Run, hold: str) -> np.ndarray:
    """Outputs of ``model`` for one prepared run (no parameters free needed)."""
    A, B, C, D = model.matrices()
    Phi, G1, G2 = _discretise(A, B, 1.0 / run.fs, hold)
    x = np.zeros(A.shape[0])
    dU = np.zeros_like(run.U)
    dU[:, :-1] = np.diff(run.U, axis=1)
    W = G1 @ run.U + G2 @ dU
    mu, V = np.linalg.eig(Phi)
    if np.linalg.cond(V) < 1e10:
        z = _modal_filter(mu, (np.linalg.inv(V) @ W).astype(complex))
        X = (V @ z).real
    else:  # defective: plain recursion
        X = np.empty((A.shape[0], run.U.shape[1]))
        for k in range(run.U.shape[1]):
            X[:, k] = x
            x = Phi @ x + W[:, k]
    return C @ X + D @ run.U
