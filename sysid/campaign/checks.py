"""Cross-checks between the analyses of one campaign: one mode measured two ways.

A dwell's free decay (``logdec``) and a modal fit (``tfest``, ``hammer``, ``oma``)
of a run at the same condition measure the same mode's damping independently.
Where both exist the campaign compares them; a disagreement beyond their combined
uncertainty (1.96 σ) is a warning in the run's summary and in the report.

Two runs are at the same condition when their tags are equal once the tags that
describe the excitation rather than the article are left out (names holding
``amplitude``, ``surface``, ``dwell``, ``purpose``, ``level``, ``force`` or
``input``): a dwell at q_frac 0.4 and a sweep at q_frac 0.4 match; an impact
run tagged ``config = "+Foam,-Tip"`` matches only runs with that config.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

from ..core import format_uncertain

__all__ = ["EXCITATION_TAGS", "condition", "campaign_checks"]

#: Tag-name fragments that describe how a run was excited, not the article's state.
EXCITATION_TAGS = ("amplitude", "surface", "dwell", "purpose", "level", "force", "input")
#: Per-run result types whose modes a free decay is checked against.
MODAL_TYPES = ("tfest", "hammer", "hammer-multi", "oma")
#: How far (relative) a modal frequency may lie from the decay's to be its mode.
FREQ_MATCH = 0.05


def condition(tags: Mapping[str, Any]) -> dict:
    """The tags that describe the article's state (see the module's note)."""
    return {k: v for k, v in tags.items()
            if not any(p in str(k).lower() for p in EXCITATION_TAGS)}


def _num(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _nearest_mode(modes: Sequence[Mapping], f_damped: float) -> Mapping | None:
    best, err = None, FREQ_MATCH
    for m in modes:
        fn, z = _num(m.get("freq_hz")), _num(m.get("zeta"))
        if fn is None or z is None or not 0 <= z < 1:
            continue
        e = abs(fn * math.sqrt(1 - z * z) - f_damped) / f_damped
        if e < err:
            best, err = m, e
    return best


def campaign_checks(runs_tags: Mapping[str, Mapping], outcomes: Sequence[Mapping]) -> list[dict]:
    """Free-decay damping against the modal fits at the same condition.

    ``runs_tags`` maps run id → tags; ``outcomes`` are the campaign's task outcomes.
    Each entry follows the ``checks`` layout of a result (``check``, ``quantity``,
    ``value``, ``std``, ``other``, ``other_std``, ``agrees``) plus the analyses and
    runs compared and, where they disagree, ``warning``.
    """
    done = [o for o in outcomes if o.get("error") is None and o.get("run")
            and isinstance(o.get("result"), Mapping)]
    decays = [o for o in done if o["type"] == "logdec"]
    modal = [o for o in done if o["type"] in MODAL_TYPES]
    out = []
    for d in decays:
        r = d["result"]
        z, zs, f = _num(r.get("zeta")), _num(r.get("zeta_std")), _num(r.get("freq_hz"))
        cond = condition(runs_tags.get(d["run"], {}))
        if z is None or f is None or not cond:
            continue
        for m in modal:
            if m["run"] == d["run"] or condition(runs_tags.get(m["run"], {})) != cond:
                continue
            mode = _nearest_mode(m["result"].get("modes") or [], f)
            if mode is None:
                continue
            oz, ozs = _num(mode.get("zeta")), _num(mode.get("zeta_std"))
            entry = {"check": f"free decay ({d['analysis']}, {d['run']}) vs modal fit "
                              f"({m['analysis']}, {m['run']})",
                     "quantity": "zeta", "value": z, "std": zs, "other": oz, "other_std": ozs,
                     "analyses": [d["analysis"], m["analysis"]], "runs": [d["run"], m["run"]],
                     "condition": cond, "agrees": None}
            if zs is not None and ozs is not None:
                lim = 1.96 * math.hypot(zs, ozs)
                entry["agrees"] = bool(abs(z - oz) <= lim)
                if not entry["agrees"]:
                    where = ", ".join(f"{k} {v}" for k, v in cond.items())
                    entry["warning"] = (
                        f"at {where} the free decay of {d['run']} gives zeta {format_uncertain(z, zs)} "
                        f"and the modal fit of {m['run']} gives {format_uncertain(oz, ozs)} for the "
                        f"{float(mode['freq_hz']):.4g} Hz mode: they differ by more than their "
                        "combined uncertainty")
            out.append(entry)
    return out
