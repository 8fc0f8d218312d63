"""Test campaigns: the manifest, the analyses it names, and ``sysid run``.

- :mod:`~sysid.campaign.manifest`: ``experiments/<name>/campaign.toml``, checked whole
  before anything runs;
- :mod:`~sysid.campaign.analyses`: the closed registry of analysis types, one key
  table each, shared with the single-file commands (the analyses that combine runs
  are computed in :mod:`sysid.estimate.trends`, :mod:`sysid.estimate.correlate` and
  :mod:`sysid.envelope`);
- :mod:`~sysid.campaign.planner`: tasks and their dependencies, with cache keys;
- :mod:`~sysid.campaign.cache`: the results folder, written atomically;
- :mod:`~sysid.campaign.executors`: local process pools and Dask;
- :mod:`~sysid.campaign.runner`: :func:`run`, the whole pipeline;
- :mod:`~sysid.campaign.watch`: :func:`watch`, the pipeline again on every change
  (``sysid run --watch``).
"""

from .analyses import ANALYSES, ANALYSIS_TYPES, analyse, options
from .manifest import MANIFEST, AnalysisSpec, Campaign, RunSpec, ingest, load

__all__ = ["Campaign", "RunSpec", "AnalysisSpec", "load", "ingest", "run", "watch", "run_demo",
           "analyse", "options", "MANIFEST", "ANALYSES", "ANALYSIS_TYPES"]


def run(*args, **kwargs):
    """Run a campaign; see :func:`sysid.campaign.runner.run`."""
    from .runner import run as _run

    return _run(*args, **kwargs)


def watch(*args, **kwargs):
    """Run a campaign, then again on every change; see :func:`sysid.campaign.watch.watch`."""
    from .watch import watch as _watch

    return _watch(*args, **kwargs)


def run_demo(*args, **kwargs):
    """Write and run the demo campaign; see :func:`sysid.demo.run_demo`."""
    from ..demo.run import run_demo as _run_demo

    return _run_demo(*args, **kwargs)
