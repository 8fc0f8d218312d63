"""A campaign's results folder read back: every result as its object, and one tidy
table of every mode across the runs (for a notebook, or a script after ``sysid run``)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["CampaignResults", "load_results"]


@dataclass
class CampaignResults:
    """Stored results of a campaign.

    Attributes
    ----------
    results : dict
        ``(analysis id, run id or None) -> result`` (loaded by its type).
    modes : pandas.DataFrame
        One row per mode of every modal result: ``analysis``, ``type``, ``run``,
        the run's tags, then the mode row (``freq_hz``, ``freq_std_hz``, ``zeta``,
        ``zeta_std``, ...).
    """

    results: dict
    modes: Any

    def __iter__(self):  # ``results, modes = load_results(...)``
        return iter((self.results, self.modes))


def load_results(path: str | os.PathLike) -> CampaignResults:
    """The results of the campaign at ``path`` (its folder or manifest), as ``sysid run``
    last stored them: analyses or runs not run yet are absent."""
    import pandas as pd

    from .. import analyses
    from ..core import modes_frame
    from .cache import read_summary, result_folder
    from .manifest import load

    camp = load(path)
    results: dict = {}
    frames = []
    for a in camp.analyses:
        atype = analyses.get(a.type)
        for run in (a.runs if atype.per_run and atype.uses == "runs" else (None,)):
            folder = Path(result_folder(camp.results_dir, a.id, run))
            doc = read_summary(folder)
            if doc is None or "result" not in doc:
                continue
            res = atype.load(doc["result"])
            results[(a.id, run)] = res
            modes = atype.modes(res)
            if modes:
                df = modes_frame(modes)
                tags = camp.run(run).tags if run else {}
                front = pd.DataFrame({"analysis": a.id, "type": a.type, "run": run or "all",
                                      **{k: [v] * len(df) for k, v in tags.items()
                                         if not isinstance(v, list)}}, index=df.index)
                frames.append(pd.concat([front, df], axis=1))
    modes = pd.concat(frames, ignore_index=True) if frames else modes_frame([])
    return CampaignResults(results, modes)
