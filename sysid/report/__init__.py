"""Reports: one self-contained HTML file and an A4 PDF from sections, no computation.

:func:`write_report` lays out :class:`Section` objects handed to it (the campaign
builds them from its results: :mod:`sysid.campaign.report`); figures are inlined
as base64 PNG (MNE-Python's Report idea), so the HTML is one file that can be
mailed; the PDF has the same content, page by page. Nothing here reads a file
or computes a number.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from .render import render_html, render_pdf
from .sections import Section, table

__all__ = ["Section", "table", "write_report", "render_html", "render_pdf"]


def write_report(sections: Sequence[Section], out_dir: str | os.PathLike,
                 meta: Mapping[str, Any], *, progress: Any = None) -> dict[str, Path]:
    """Write ``out_dir/report.html`` and ``out_dir/report.pdf`` (each atomically).

    ``meta`` holds ``name``, ``description``, ``generated``, ``version`` and
    ``manifest`` for the title block; ``progress`` (optional) is ticked per file.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    out = Path(out_dir)
    html = render_html(sections, out / "report.html", dict(meta))
    if progress is not None:
        progress.tick("report.html")
    pdf = render_pdf(sections, out / "report.pdf", dict(meta))
    if progress is not None:
        progress.tick("report.pdf")
    return {"html": html, "pdf": pdf}
