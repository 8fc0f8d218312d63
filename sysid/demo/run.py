"""``sysid demo``: write the embedded campaign, then run it like any other."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["run_demo"]


def run_demo(root: str | os.PathLike = ".", *, seed: int = 2026, jobs: int = 1,
             progress=None, force: bool = False):
    """Write the embedded demo campaign under ``root`` and run the whole pipeline.

    Writes ``root/experiments/demo/`` (raw files, ``campaign.toml``,
    ``truth.json``, then ``store/`` and ``results/``) and
    ``root/reports/demo/report.{html,pdf}`` through :func:`sysid.campaign.run`.

    Returns
    -------
    sysid.campaign.runner.CampaignResult
    """
    from ..campaign.runner import run
    from .scenario import write_demo

    folder = write_demo(root, seed=seed, force=force)
    return run(folder, jobs=jobs, progress=progress,
               reports_dir=Path(root) / "reports" / folder.name)
