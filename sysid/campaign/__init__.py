"""Test campaigns: the manifest, the analyses it names, and ``sysid run``.

- :mod:`~sysid.campaign.manifest`: ``experiments/<name>/campaign.toml``, checked whole
  before anything runs (each analysis entry by its type in :mod:`sysid.analyses`);
- :mod:`~sysid.campaign.planner`: tasks and their dependencies, with cache keys;
- :mod:`~sysid.campaign.cache`: the results folder, written atomically;
- :mod:`~sysid.campaign.executors`: local process pools and Dask;
- :mod:`~sysid.campaign.runner`: :func:`run`, the whole pipeline;
- :mod:`~sysid.campaign.report`: the report's sections from the results;
- :mod:`~sysid.campaign.results`: :func:`load_results`, a results folder back as objects;
- :mod:`~sysid.campaign.watch`: :func:`watch`, the pipeline again on every change
  (``sysid run --watch``).
"""

from ..analyses import analyse, options, types
from .manifest import MANIFEST, AnalysisSpec, Campaign, RunSpec, ingest, load

__all__ = ["Campaign", "RunSpec", "AnalysisSpec", "load", "ingest", "run", "watch",
           "load_results", "analyse", "options", "types", "MANIFEST"]


def run(*args, **kwargs):
    """Run a campaign; see :func:`sysid.campaign.runner.run`."""
    from .runner import run as _run

    return _run(*args, **kwargs)


def watch(*args, **kwargs):
    """Run a campaign, then again on every change; see :func:`sysid.campaign.watch.watch`."""
    from .watch import watch as _watch

    return _watch(*args, **kwargs)


def load_results(*args, **kwargs):
    """A campaign's stored results as objects and one table of modes; see
    :func:`sysid.campaign.results.load_results`."""
    from .results import load_results as _load

    return _load(*args, **kwargs)
