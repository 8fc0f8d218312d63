"""A mode pair followed across a clearance series, by frequency.

The runs climb in dynamic pressure (a numeric run tag, :func:`q_of_run`);
each gives modes from other analyses (per-run results: their ``modes``, or
the ``zeta``/``freq_hz`` of a free decay). :func:`follow_pair` follows each
mode of the pair: at the lowest ``q`` from the frequencies the manifest
gives, then from the line through the last two points; of the estimates
within the tolerance the most precise one (smallest damping std) is taken, so
a mode seen weakly in another run's FRF does not replace its own run's
estimate. A point is ``{run, analysis, q, freq_hz, zeta, freq_std_hz, zeta_std}``.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

from ..core import mode_row
from ..errors import DataError

__all__ = ["follow_pair", "q_of_run"]

#: Relative frequency tolerance when following a mode from one q to the next,
#: around the line through its last two points (before that, from the
#: manifest's frequency or the first point: a factor of 2 either way).
_FOLLOW_TOL = 0.2
_FIRST_RATIO = 2.0


def _modes_of(result: Mapping) -> list[dict]:
    """``{freq_hz, zeta, freq_std_hz, zeta_std}`` of a per-run result's modes."""
    if result is None:
        return []
    if "modes" in result and isinstance(result["modes"], list):
        out = []
        for m in result["modes"]:
            f = m.get("freq_hz")
            z = m.get("zeta")
            if f is None or z is None or m.get("real"):
                continue
            out.append(mode_row(float(f), float(z), m["freq_std_hz"], m["zeta_std"]))
        return out
    if "zeta" in result and ("freq_natural_hz" in result or "freq_hz" in result):
        return [mode_row(float(result.get("freq_natural_hz") or result["freq_hz"]),
                         float(result["zeta"]), result["freq_std_hz"], result["zeta_std"])]
    return []


def q_of_run(tags: Mapping, run: str, against: str) -> float:
    """The dynamic pressure of ``run`` (its numeric tag ``against``)."""
    q = (tags.get(run) or {}).get(against)
    if not isinstance(q, (int, float)) or isinstance(q, bool) or not math.isfinite(q):
        raise DataError(f"run {run!r} has no numeric tag {against!r} (tags: "
                        f"{', '.join(sorted(tags.get(run) or {})) or 'none'})")
    return float(q)


def follow_pair(upstream: Sequence[Mapping], tags: Mapping, against: str,
                pair: Mapping[str, float]) -> dict[str, list[dict]]:
    """Each mode of ``pair`` (name -> frequency at the lowest q, Hz) followed up in q.

    Returns name -> points ``{run, analysis, q, freq_hz, zeta, freq_std_hz, zeta_std}``.
    Raises DataError naming the runs where a mode jumps out of the tolerance.
    """
    by_q: dict[float, list[dict]] = {}
    for u in upstream:
        run = u["run"]
        q = q_of_run(tags, run, against)
        for m in _modes_of(u.get("result")):
            by_q.setdefault(q, []).append({"run": run, "analysis": u.get("analysis", ""),
                                           "q": q, **m})
    out: dict[str, list[dict]] = {name: [] for name in pair}

    def predicted(pts: list[dict], f0: float, q: float) -> tuple[float, float]:
        """Expected frequency at ``q`` and the relative tolerance around it."""
        if len(pts) >= 2:
            (qa, fa), (qb, fb) = [(x["q"], x["freq_hz"]) for x in pts[-2:]]
            pred = fb + (fb - fa) / (qb - qa) * (q - qb) if qb != qa else fb
            return max(pred, 1e-9), _FOLLOW_TOL
        return (pts[-1]["freq_hz"] if pts else float(f0)), _FIRST_RATIO - 1.0

    for q in sorted(by_q):
        preds = {name: predicted(out[name], f0, q) for name, f0 in pair.items()}
        for name in pair:
            pred, tol = preds[name]
            pts = out[name]
            # a candidate belongs to the mode whose expected frequency it is nearest
            cands = [c for c in by_q[q]
                     if abs(c["freq_hz"] - pred) <= tol * pred
                     and all(abs(math.log(c["freq_hz"] / pred))
                             <= abs(math.log(c["freq_hz"] / preds[o][0]))
                             for o in pair if o != name)]
            if not cands:
                if len(pts) >= 2 and by_q[q]:
                    seen = ", ".join(f"{c['freq_hz']:.3g} Hz ({c['run']})" for c in by_q[q])
                    raise DataError(
                        f"mode {name!r} cannot be followed to {against} = {q:g}: expected near "
                        f"{pred:.3g} Hz (from runs {', '.join(x['run'] for x in pts[-2:])}), "
                        f"the runs there give {seen}")
                continue
            near = min(cands, key=lambda c: abs(c["freq_hz"] - pred))
            close = [c for c in cands if abs(c["freq_hz"] - near["freq_hz"])
                     <= 0.03 * near["freq_hz"]]
            best = min(close, key=lambda c: (c["zeta_std"] if c["zeta_std"] else math.inf))
            pts.append(best)
    return out
