"""Test-vs-model correlation: measured modes against a reference table.

The reference is an FEM or analytic prediction (see :mod:`sysid.reference.beam`)
given as a dict or a DataFrame; reading a CSV of it belongs to the caller
(``pandas.read_csv`` in the campaign or the CLI), not here. Modes are paired
by nearest frequency (one-to-one, on the log of the frequency ratio) or, when
mode shapes are given for both, by the modal assurance criterion (MAC):
:func:`correlate`, giving a :class:`CorrelationResult`.

Differences are stated relative to the measurement, the way a test report
reads: measured 1.39 Hz vs model 1.45 Hz is "model over-predicts by 4.3%".

:func:`correlate_modes` is the campaign's ``correlate`` analysis on top of it:
the modes of another analysis's per-run results against a table or a model's
``A``, restated as one row per quantity (:class:`ReferenceComparison`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..core import Result, summary_html
from ..errors import DataError, ParameterError

__all__ = ["CorrelationResult", "correlate", "mac", "modes_table", "correlate_modes",
           "ReferenceComparison"]


def mac(phi_a: Any, phi_b: Any) -> np.ndarray:
    """Modal assurance criterion matrix.

    ``MAC[i, j] = |phi_a_i^H phi_b_j|^2 / ((phi_a_i^H phi_a_i)(phi_b_j^H phi_b_j))``.

    Parameters
    ----------
    phi_a : array_like, shape (n_dof, n_a) or (n_dof,)
    phi_b : array_like, shape (n_dof, n_b) or (n_dof,)
        Mode shapes as columns (complex allowed), same degrees of freedom;
        a 1-D array is one shape.

    Returns
    -------
    ndarray, shape (n_a, n_b)
        NaN where a shape is all zeros (the MAC is undefined there, not 0).

    Raises
    ------
    DataError
        Shapes with NaN or infinite entries, or of different lengths.
    """
    a, b = (np.asarray(phi, dtype=complex) for phi in (phi_a, phi_b))
    a, b = (phi.reshape(-1, 1) if phi.ndim < 2 else phi for phi in (a, b))  # one shape: a column
    if a.shape[0] != b.shape[0]:
        raise DataError(
            f"mode shapes have {a.shape[0]} and {b.shape[0]} degrees of freedom; they must match"
        )
    for what, phi in (("phi_a", a), ("phi_b", b)):
        bad = np.flatnonzero(~np.all(np.isfinite(phi), axis=0))
        if bad.size:
            raise DataError(f"mode shape {bad[0] + 1} of {what} (1-based column) has NaN or "
                            "infinite entries; the MAC of such a shape is undefined")
    num = np.abs(a.conj().T @ b) ** 2
    den = np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan).real


def modes_table(modes: Any, what: str = "modes"):
    """Normalise a table of modes to a DataFrame with ``mode, freq_hz, zeta``.

    Accepts a DataFrame (columns ``freq_hz`` and optionally ``zeta``,
    ``mode``/``name``), a dict ``{name: freq_hz}`` or
    ``{name: {"freq_hz": ..., "zeta": ...}}``, a sequence of frequencies, a
    list of :class:`~sysid.estimate.decay.DecayResult` (natural frequency and
    damping of each), or any result with ``to_pandas()`` giving such a frame.
    """
    import pandas as pd

    if isinstance(modes, (list, tuple)) and modes and all(
            hasattr(m, "freq_natural_hz") and hasattr(m, "zeta") for m in modes):
        # decay results: one mode each, named by run and channel
        modes = pd.DataFrame({
            "mode": [f"{getattr(m, 'run_id', '') or k + 1}:{getattr(m, 'channel', '')}"
                     for k, m in enumerate(modes)],
            "freq_hz": [m.freq_natural_hz for m in modes], "zeta": [m.zeta for m in modes]})
    if hasattr(modes, "to_pandas") and not isinstance(modes, pd.DataFrame):
        modes = modes.to_pandas()
    if isinstance(modes, pd.DataFrame):
        df = modes.copy()
        if "freq_hz" not in df.columns:
            raise DataError(
                f"{what} table has no 'freq_hz' column; columns: {', '.join(map(str, df.columns))}"
            )
        name_col = "mode" if "mode" in df.columns else "name" if "name" in df.columns else None
        names = (df[name_col].astype(str).tolist() if name_col
                 else [f"mode {k + 1}" for k in range(len(df))])
        zeta = df["zeta"].to_numpy(dtype=float) if "zeta" in df.columns else np.full(len(df), np.nan)
        out = pd.DataFrame({"mode": names, "freq_hz": df["freq_hz"].to_numpy(dtype=float),
                            "zeta": zeta})
    elif isinstance(modes, Mapping):
        rows = []
        for name, v in modes.items():
            if isinstance(v, Mapping):
                if "freq_hz" not in v:
                    raise DataError(f"{what} entry {name!r} has no 'freq_hz'")
                rows.append({"mode": str(name), "freq_hz": float(v["freq_hz"]),
                             "zeta": float(v.get("zeta", np.nan))})
            else:
                rows.append({"mode": str(name), "freq_hz": float(v), "zeta": np.nan})
        out = pd.DataFrame(rows, columns=["mode", "freq_hz", "zeta"])
    else:
        f = np.atleast_1d(np.asarray(modes, dtype=float))
        out = pd.DataFrame({"mode": [f"mode {k + 1}" for k in range(f.size)], "freq_hz": f,
                            "zeta": np.full(f.size, np.nan)})
    bad = ~(np.isfinite(out["freq_hz"].to_numpy()) & (out["freq_hz"].to_numpy() > 0))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise DataError(
            f"{what} row {k} ({out['mode'].iloc[k]!r}): frequency must be a positive number, "
            f"got {out['freq_hz'].iloc[k]!r}"
        )
    if out.empty:
        raise DataError(f"{what} table is empty")
    return out.reset_index(drop=True)


def _verdict(diff_percent: float, what: str = "model") -> str:
    if not np.isfinite(diff_percent):
        return "no match"
    if abs(diff_percent) < 0.05:
        return f"{what} matches (within 0.05%)"
    side = "over-predicts" if diff_percent > 0 else "under-predicts"
    return f"{what} {side} by {abs(diff_percent):.1f}%"


@dataclass(eq=False)
class CorrelationResult(Result):
    """Measured modes paired with reference modes.

    Attributes
    ----------
    rows : list of dict
        Per reference mode: ``mode``, ``measured_mode``, ``freq_measured_hz``,
        ``freq_reference_hz``, ``diff_hz`` (reference - measured),
        ``diff_percent`` (of the measured value; > 0 when the model
        over-predicts), ``zeta_measured``, ``zeta_reference``,
        ``zeta_diff_percent``, ``mac`` (nan without shapes), ``verdict``.
    unmatched_measured : list of str
        Measured modes no reference mode was paired with.
    params : dict
    """

    rows: list[dict]
    unmatched_measured: list[str]
    params: dict = field(default_factory=dict)

    def to_pandas(self):
        """One row per reference mode (unmatched ones have NaN measured values)."""
        import pandas as pd

        return pd.DataFrame(self.rows)

    def summary(self) -> dict:
        """JSON-ready summary: ``modes`` (the rows), ``unmatched_measured``, ``params``."""
        return {"modes": [dict(r) for r in self.rows],
                "unmatched_measured": list(self.unmatched_measured), "params": self.params,
                "warnings": _unmatched_warnings(self), "notes": [], "checks": []}

    def plot(self, ax: Any = None, **kwargs: Any):
        """Measured vs reference frequency; see :func:`sysid.plot.trends.plot_correlation`.

        Returns a :class:`sysid.plot.Plot`.
        """
        from ..plot.trends import plot_correlation

        return plot_correlation(self, ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        def row(r):
            if r["freq_measured_hz"] is None:
                return r["verdict"]
            return (f"{r['freq_measured_hz']:.5g} Hz measured, {r['freq_reference_hz']:.5g} Hz "
                    f"reference ({r['diff_percent']:+.1f}%)")

        return summary_html("Test against reference", {r["mode"]: row(r) for r in self.rows})


def correlate(
    measured: Any,
    reference: Any,
    *,
    shapes_measured: Any = None,
    shapes_reference: Any = None,
    max_ratio: float = 1.5,
    mac_min: float = 0.5,
    reference_name: str = "model",
) -> CorrelationResult:
    """Pair measured modes with reference modes and tabulate the differences.

    Parameters
    ----------
    measured, reference : DataFrame, dict, sequence or result
        See :func:`modes_table`; frequencies in Hz, damping as a ratio.
    shapes_measured, shapes_reference : array_like, optional
        Mode shapes (n_dof, n_modes), in the same mode order as the tables.
        With both, modes are paired by maximum MAC (pairs under ``mac_min``
        are left unmatched); otherwise by nearest frequency.
    max_ratio : float
        Nearest-frequency pairs whose frequencies differ by more than this
        factor are left unmatched (default 1.5).
    mac_min : float
    reference_name : str
        How the verdict names the reference ("model", "FEM", "handbook").

    Returns
    -------
    CorrelationResult

    Examples
    --------
    >>> r = correlate({"bending": 1.39}, {"bending": 1.45})
    >>> r.rows[0]["verdict"]
    'model over-predicts by 4.3%'
    """
    from scipy.optimize import linear_sum_assignment

    if max_ratio <= 1:
        raise ParameterError(f"max_ratio must be > 1, got {max_ratio!r}")
    m = modes_table(measured, "measured")
    r = modes_table(reference, "reference")
    fm = m["freq_hz"].to_numpy()
    fr = r["freq_hz"].to_numpy()
    M = None
    if shapes_measured is not None and shapes_reference is not None:
        pm = np.atleast_2d(np.asarray(shapes_measured))
        pr = np.atleast_2d(np.asarray(shapes_reference))
        if pm.shape[1] != len(m) or pr.shape[1] != len(r):
            raise DataError(
                f"mode shapes have {pm.shape[1]} measured and {pr.shape[1]} reference columns "
                f"but the tables have {len(m)} and {len(r)} modes"
            )
        M = mac(pm, pr)
        zero = [f"{what} shape {k + 1}" for what, phi in (("measured", pm), ("reference", pr))
                for k in np.flatnonzero(~np.any(phi != 0, axis=0))]
        if zero:
            raise DataError(f"{zero[0]} is all zeros: it cannot be paired by MAC")
        ii, jj = linear_sum_assignment(-M)
        pairs = {j: i for i, j in zip(ii, jj) if M[i, j] >= mac_min}
        how = "mac"
    else:
        cost = np.abs(np.log(fm[:, None] / fr[None, :]))
        ii, jj = linear_sum_assignment(cost)
        pairs = {j: i for i, j in zip(ii, jj) if cost[i, j] <= math.log(max_ratio)}
        how = "nearest frequency"
    rows = []
    for j in range(len(r)):
        i = pairs.get(j)
        f_ref, z_ref = float(fr[j]), float(r["zeta"].iloc[j])
        if i is None:
            rows.append({"mode": r["mode"].iloc[j], "measured_mode": None,
                         "freq_measured_hz": None, "freq_reference_hz": f_ref, "diff_hz": None,
                         "diff_percent": None, "zeta_measured": None,
                         "zeta_reference": z_ref if np.isfinite(z_ref) else None,
                         "zeta_diff_percent": None, "mac": None, "verdict": "no measured mode"})
            continue
        f_m, z_m = float(fm[i]), float(m["zeta"].iloc[i])
        dp = 100.0 * (f_ref - f_m) / f_m
        zdp = 100.0 * (z_ref - z_m) / z_m if np.isfinite(z_ref) and np.isfinite(z_m) and z_m != 0 else None
        rows.append({
            "mode": r["mode"].iloc[j], "measured_mode": m["mode"].iloc[i],
            "freq_measured_hz": f_m, "freq_reference_hz": f_ref, "diff_hz": f_ref - f_m,
            "diff_percent": dp, "zeta_measured": z_m if np.isfinite(z_m) else None,
            "zeta_reference": z_ref if np.isfinite(z_ref) else None, "zeta_diff_percent": zdp,
            "mac": float(M[i, j]) if M is not None else None,
            "verdict": _verdict(dp, reference_name),
        })
    used = set(pairs.values())
    unmatched = [m["mode"].iloc[i] for i in range(len(m)) if i not in used]
    return CorrelationResult(rows=rows, unmatched_measured=unmatched,
                             params={"matching": how, "max_ratio": max_ratio,
                                     "mac_min": mac_min, "reference_name": reference_name})


def _unmatched_warnings(corr: CorrelationResult) -> list[str]:
    """A sentence per reference mode no measured mode was paired with."""
    out = []
    for r in corr.rows:
        f = r.get("freq_measured_hz")
        if f is None or (isinstance(f, float) and not math.isfinite(f)):
            out.append(f"reference mode {r.get('mode')!r} at "
                       f"{r.get('freq_reference_hz', float('nan')):.4g} Hz has no measured "
                       "mode paired with it: no comparison for it")
    return out


# ---------------------------------------------------------------- over per-run results

@dataclass(eq=False)
class ReferenceComparison(Result):
    """The ``correlate`` analysis: test against model or handbook, one row per compared
    quantity (``{quantity, test, reference, difference_percent, statement}``), from the
    :class:`CorrelationResult` pairing of the modes (``correlation``)."""

    of: str
    reference_name: str
    rows: list                   # {quantity, test, reference, difference_percent, statement}
    correlation: CorrelationResult | None = None

    def summary(self) -> dict:
        return {"of": self.of, "reference_name": self.reference_name, "rows": list(self.rows),
                "unmatched_measured": list(self.correlation.unmatched_measured)
                if self.correlation is not None else [],
                "warnings": _unmatched_warnings(self.correlation)
                if self.correlation is not None else [], "notes": [], "checks": []}

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(self.rows)

    def plot(self, ax: Any = None, **kwargs: Any):
        return self.correlation.plot(ax=ax, **kwargs)

    def _repr_html_(self) -> str:
        return summary_html(f"Test against {self.reference_name}",
                            {r["quantity"]: r["statement"] for r in self.rows})


def _measured_modes(upstream: Sequence[Mapping], of: str) -> list[dict]:
    modes = []
    for u in upstream:
        res = u.get("result")
        if res is None:
            continue
        label = u["run"]
        if "modes" in res:
            for k, m in enumerate(res["modes"]):
                modes.append({"mode": f"{label} mode {k + 1}", "freq_hz": m["freq_hz"],
                              "zeta": m.get("zeta")})
        elif "zeta_each" in res:
            modes.append({"mode": f"{label}", "freq_hz": res["freq_natural_hz"],
                          "zeta": res["zeta"]})
        elif "peaks" in res:
            for k, p in enumerate(res["peaks"]):
                modes.append({"mode": f"{label} peak {k + 1}", "freq_hz": p["freq_hz"],
                              "zeta": None})
    if not modes:
        raise DataError(f"{of}: no measured mode to correlate")
    return modes


def correlate_modes(upstream: Sequence[Mapping], reference: Any, *,
                    reference_name: str = "model", of: str = "") -> ReferenceComparison:
    """Pair the measured modes of ``of`` with reference modes; "model over-predicts by 4.3%".

    ``reference`` is a table ``{name: freq_hz}`` (handbook values) or a list of
    mode rows (a model's modes, e.g. :func:`sysid.fit.greybox.modal_table` of its ``A``),
    named ``model mode 1, 2, ...``.
    """
    import pandas as pd

    measured = pd.DataFrame(_measured_modes(upstream, of))
    if not isinstance(reference, Mapping):
        ref = pd.DataFrame([{"mode": f"model mode {k + 1}", "freq_hz": m["freq_hz"],
                             "zeta": m["zeta"]} for k, m in enumerate(reference)])
    else:
        ref = pd.DataFrame([{"mode": str(k), "freq_hz": float(v), "zeta": np.nan}
                            for k, v in reference.items()])
    c = correlate(measured, ref, reference_name=reference_name)
    rows = []
    for r in c.rows:
        rows.append({"quantity": f"{r['mode']} frequency (Hz)",
                     "test": r["freq_measured_hz"], "reference": r["freq_reference_hz"],
                     "difference_percent": r["diff_percent"], "statement": r["verdict"],
                     "measured_mode": r["measured_mode"]})
        if r.get("zeta_reference") is not None and r.get("zeta_measured") is not None:
            zd = r["zeta_diff_percent"]
            side = "over-predicts" if zd > 0 else "under-predicts"
            rows.append({"quantity": f"{r['mode']} damping ratio",
                         "test": r["zeta_measured"], "reference": r["zeta_reference"],
                         "difference_percent": zd,
                         "statement": f"{reference_name} {side} by {abs(zd):.1f}%",
                         "measured_mode": r["measured_mode"]})
    return ReferenceComparison(of, reference_name, rows, c)
