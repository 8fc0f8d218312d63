"""Transfer-function identification of one actuator, as ``sysid tfest`` does it.

One call fits the main structure, optionally the candidate structures of a
comparison and a time-domain check on a second run (typically a step), and
returns one result whose :meth:`TFIdentification.summary` is the JSON of
``sysid tfest --json`` and of a campaign's ``tfest`` analysis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ..core import Record, Result, summary_html
from ..errors import ParameterError

__all__ = ["TFIdentification", "identify_tf"]


@dataclass(eq=False)
class TFIdentification(Result):
    """The fitted model, its validation run check and the candidate comparison.

    Attributes
    ----------
    estimate : TFEstimate
        The main model (``poles``/``zeros``; without them the preferred candidate).
    validation : Validation or None
    comparison : ModelComparison or None
    """

    estimate: Any
    validation: Any = None
    comparison: Any = None

    def summary(self) -> dict:
        """``num``, ``den``, ``fit_percent``, ... plus ``validation`` and ``comparison``;
        ``warnings``, ``notes`` and ``checks`` gather the fit's, the comparison's and the
        validation check's."""
        out = self.estimate.summary()
        out["validation"] = self.validation.summary() if self.validation is not None else None
        out["comparison"] = self.comparison.summary() if self.comparison is not None else None
        notes, warns, checks = list(out["notes"]), list(out["warnings"]), list(out["checks"])
        if self.comparison is not None:
            notes += self.comparison.notes
            warns += self.comparison.warnings
            out["preferred_by"] = self.comparison.params.get("preferred_by")
        if self.validation is not None:
            notes += self.validation.notes
            check = validation_check(self.estimate, self.validation)
            checks.append(check)
            if not check["agrees"]:
                warns.append(
                    f"{self.estimate.input}->{self.estimate.output}: the model fits the FRF to "
                    f"{check['other']:.1f}% but the validation run {self.validation.time_fit.run}"
                    f" only to {check['value']:.1f}% (more than {VALIDATION_GAP:g} points "
                    f"less): the model may not describe that run")
        out.update(notes=notes, warnings=list(dict.fromkeys(warns)), checks=checks)
        return out

    def to_pandas(self):
        """The comparison table with several candidates, else the fitted FRF."""
        if self.comparison is not None:
            return self.comparison.to_pandas()
        return self.estimate.to_pandas()

    def plot(self, ax: Any = None, **kwargs: Any):
        """Bode plot of the measured FRF with the model(s) overlaid."""
        if self.comparison is not None:
            return self.comparison.plot(**kwargs)
        return self.estimate.plot(**kwargs)

    def _repr_html_(self) -> str:
        s = self.summary()
        return summary_html("Transfer-function identification", {
            "input -> output": f"{s['input']} -> {s['output']}", "num": s["num"],
            "den": s["den"], "fit %": s["fit_percent"], "delay s": s["delay_s"],
            "validation time fit %": (s["validation"] or {}).get("time_fit_percent"),
            "preferred": (s["comparison"] or {}).get("preferred"),
        })


#: The validation run's time fit may fall this many points below the FRF fit.
VALIDATION_GAP = 20.0


def validation_check(est, val) -> dict:
    """The FRF fit of ``est`` against its time fit on a validation run."""
    v, f = float(val.time_fit.fit_percent), float(est.fit_percent)
    return {"check": "tfest FRF fit vs validation time fit", "quantity": "fit_percent",
            "value": v, "std": None, "other": f, "other_std": None,
            "agrees": bool(v >= min(f, 100.0) - VALIDATION_GAP)}


def _candidates(models: Sequence[Mapping[str, Any]]) -> list[dict]:
    out = []
    for k, m in enumerate(models):
        if not isinstance(m, Mapping) or "poles" not in m or "zeros" not in m:
            raise ParameterError(f"models[{k}]: expected {{name, poles, zeros}}, got {m!r}")
        out.append({"name": str(m.get("name") or f"{m['poles']}p{m['zeros']}z"),
                    "poles": m["poles"], "zeros": m["zeros"]})
    names = [c["name"] for c in out]
    if len(set(names)) != len(names):
        raise ParameterError(f"models: two candidates share a name ({', '.join(names)})")
    return out


def identify_tf(record: Record, *, input: str, output: str, poles: int | None = None,
                zeros: int | None = None, models: Sequence[Mapping[str, Any]] = (),
                validation: Record | None = None, fmin: float | None = None,
                fmax: float | None = None, delay: Any = None,
                spectrum: str = "auto", system: str | None = None) -> TFIdentification:
    """Fit ``input -> output`` of ``record``; compare candidates; validate on a second run.

    Parameters
    ----------
    record : Record
        The identification run (a sweep).
    poles, zeros : int, optional
        The main structure. Without them the preferred one of ``models`` is the
        main model (judged on ``validation`` if given, else on ``record``).
    models : sequence of ``{name, poles, zeros}``
        Candidate structures (the manifest's ``models = [...]``, the CLI's
        ``--compare``); the main structure is added when it is not among them.
    validation : Record, optional
        A second run (e.g. a step) for the time fit and step metrics.
    fmin, fmax, delay, spectrum, system
        As :func:`sysid.fit.tfest.tfest`.

    Returns
    -------
    TFIdentification
    """
    from .tfest import tfest
    from .validate import compare_models, validate_model

    cands = _candidates(models)
    if (poles is None) != (zeros is None):
        raise ParameterError("give both poles and zeros, or neither (then models = [...])")
    if poles is None and not cands:
        raise ParameterError("no structure to fit: give poles and zeros, or models = [...]")
    main = None
    if poles is not None:
        main = next((c["name"] for c in cands
                     if c["poles"] == poles and c["zeros"] == zeros), None)
        if main is None and cands:
            main = f"{poles}p{zeros}z"
            cands.insert(0, {"name": main, "poles": poles, "zeros": zeros})
    if cands:
        cmp_ = compare_models(record, cands, input=input, output=output,
                              validation=validation, fmin=fmin, fmax=fmax, delay=delay,
                              spectrum=spectrum, require=main, system=system)
        name = main or cmp_.preferred
        est = cmp_.estimate(name)
        val = next(c["validation"] for c in cmp_.candidates if c["name"] == name)
        return TFIdentification(est, val, cmp_)
    est = tfest(record, poles, zeros, input=input, output=output, fmin=fmin, fmax=fmax,
                delay=delay, spectrum=spectrum, system=system)
    val = validate_model(est, validation, input, output) if validation is not None else None
    return TFIdentification(est, val, None)
