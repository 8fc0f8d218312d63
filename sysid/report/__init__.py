"""Campaign reports: one self-contained HTML file and an A4 PDF, no computation.

:func:`build_campaign_report` lays out a campaign run (``sysid run``): a summary
up front, a section per analysis with its numbers and figures, the runs, and a
provenance appendix (:mod:`~sysid.report.sections`). :func:`build_report` lays out
a store alone: the run catalog, one time-history figure per run, and any
sections handed to it. Figures
are inlined as base64 PNG (MNE-Python's Report idea), so the HTML is one
file that can be mailed; the PDF has the same content, page by page.
"""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path
from typing import Sequence

from .render import render_html, render_pdf
from .sections import Section, build_campaign_report, campaign_sections

__all__ = ["Section", "build_report", "build_campaign_report", "campaign_sections",
           "render_html", "render_pdf"]


def _catalog_section(camp) -> Section:
    from .. import store

    cat = store.catalog(camp.store_dir)
    order = {r.id: k for k, r in enumerate(camp.runs)}  # manifest order, not file order
    cat = cat.assign(_o=cat["id"].map(order)).sort_values("_o", na_position="last")
    table = cat[["id", "kind", "fs", "duration_s", "channels", "tags", "sha256"]].copy()
    table["channels"] = table["channels"].map(lambda c: ", ".join(c))
    table["sha256"] = table["sha256"].str[:12]
    table = table.rename(columns={"fs": "fs [Hz]", "duration_s": "duration [s]",
                                  "sha256": "sha256 (raw)"})
    return Section("Runs", f"{len(cat)} runs ingested into {camp.store_dir}.", [table])


def _run_sections(camp) -> list[Section]:
    from ..io import read
    from ..plot.record import plot_record
    from ..store import run_path

    out = []
    for spec in camp.runs:
        # a run the manifest ingested with allow_nan holds NaN on purpose: draw it with its gaps
        rec = read(run_path(camp.store_dir, spec.id), allow_nan=spec.allow_nan)
        fig = plot_record(rec, title=f"{rec.id} ({rec.kind})").figure
        tags = ", ".join(f"{k} = {v}" for k, v in rec.tags.items()) or "none"
        out.append(Section(
            f"Run {rec.id}",
            f"{spec.description + ' ' if spec.description else ''}{rec.kind}, "
            f"{rec.n_samples} samples at {rec.fs:g} Hz; conditions: {tags}; "
            f"source {Path(rec.provenance.source).name} (reader {rec.provenance.reader}).",
            figures=[fig],
        ))
    return out


def build_report(camp, out_dir: str | os.PathLike, *,
                 sections: Sequence[Section] = ()) -> dict[str, Path]:
    """Write ``out_dir/report.html`` and ``out_dir/report.pdf`` for a loaded campaign.

    Parameters
    ----------
    camp : sysid.campaign.Campaign
        Its runs must be ingested.
    out_dir : path-like
    sections : sequence of Section
        Result sections (from analyses) placed after the run catalog.

    Returns
    -------
    dict with ``html`` and ``pdf`` paths.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    with plt.rc_context({"figure.max_open_warning": 0}):  # one open figure per run, closed below
        all_sections = [_catalog_section(camp), *sections, *_run_sections(camp)]
    out = Path(out_dir)
    meta = {
        "name": camp.name, "description": camp.description,
        "generated": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "version": _version(), "manifest": str(camp.root / "campaign.toml"),
    }
    try:
        html_path = render_html(all_sections, out / "report.html", meta)
        pdf_path = render_pdf(all_sections, out / "report.pdf", meta)
    finally:
        for s in all_sections:
            for f in s.figures:
                plt.close(f)
    return {"html": html_path, "pdf": pdf_path}


def _version() -> str:
    from .. import __version__

    return __version__


