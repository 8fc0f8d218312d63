"""Campaign reports: one self-contained HTML file and a PDF, no computation.

The report lays out what is already in the store and in results: the run
catalog (id, kind, rate, length, channels, conditions, file hash), one
time-history figure per run, and any result sections handed to it. Figures
are inlined as base64 PNG (MNE-Python's Report idea), so the HTML is one
file that can be mailed; the PDF has the same content, page by page.
"""

from __future__ import annotations

import base64
import datetime as _dt
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

__all__ = ["Section", "build_report", "render_html", "render_pdf"]


@dataclass
class Section:
    """One report section: a title, an optional text, tables and figures.

    ``tables`` are pandas DataFrames; ``figures`` are matplotlib figures.
    """

    title: str
    text: str = ""
    tables: list = field(default_factory=list)
    figures: list = field(default_factory=list)


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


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
        fig, _, _ = plot_record(rec, title=f"{rec.id} ({rec.kind})")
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


def render_html(sections: Sequence[Section], path: str | os.PathLike, meta: dict) -> Path:
    """Render sections into one self-contained HTML file (atomically)."""
    import jinja2

    from ..files import atomic_path

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("sysid.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
    )
    tpl = env.get_template("report.html.j2")
    rendered = [
        {"title": s.title, "text": s.text,
         "tables": [t.to_html(index=False, float_format=lambda v: f"{v:.6g}", border=0,
                              classes="tbl") for t in s.tables],
         "figures": [_png(f) for f in s.figures]}
        for s in sections
    ]
    html = tpl.render(sections=rendered, meta=meta)
    with atomic_path(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return Path(path)


def render_pdf(sections: Sequence[Section], path: str | os.PathLike, meta: dict) -> Path:
    """Render the same sections into a PDF: text and tables as pages, then figures."""
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    from ..files import atomic_path

    with atomic_path(path) as tmp:
        with PdfPages(tmp, metadata={"Title": f"sysid report: {meta['name']}",
                                     "Creator": f"sysid {meta['version']}"}) as pdf:
            cover = plt.figure(figsize=(8.27, 11.69))
            cover.text(0.08, 0.92, f"Test campaign: {meta['name']}", fontsize=18,
                       weight="bold")
            cover.text(0.08, 0.88, meta["description"][:110], fontsize=9, wrap=True)
            cover.text(0.08, 0.85, f"generated {meta['generated']} by sysid {meta['version']}",
                       fontsize=8)
            cover.text(0.08, 0.83, f"manifest {meta['manifest']}", fontsize=7)
            pdf.savefig(cover)
            plt.close(cover)
            for s in sections:
                for t in s.tables:
                    _table_pages(pdf, s.title, s.text, t)
                for f in s.figures:
                    pdf.savefig(f)
    return Path(path)


def _table_pages(pdf, title: str, text: str, table, rows_per_page: int = 38) -> None:
    import matplotlib.pyplot as plt

    df = table.copy()
    for c in df.columns:
        df[c] = df[c].map(lambda v: f"{v:.6g}" if isinstance(v, float) else str(v)[:48])
    for start in range(0, max(len(df), 1), rows_per_page):
        fig = plt.figure(figsize=(11.69, 8.27))
        fig.text(0.04, 0.95, title, fontsize=14, weight="bold")
        fig.text(0.04, 0.92, text[:160], fontsize=8)
        ax = fig.add_axes([0.02, 0.02, 0.96, 0.88])
        ax.axis("off")
        chunk = df.iloc[start:start + rows_per_page]
        if len(chunk):
            tbl = ax.table(cellText=chunk.values, colLabels=list(chunk.columns),
                           loc="upper left", cellLoc="left")
            tbl.auto_set_font_size(False)
            tbl.set_fontsize(6)
            tbl.auto_set_column_width(list(range(len(chunk.columns))))
        pdf.savefig(fig)
        plt.close(fig)

