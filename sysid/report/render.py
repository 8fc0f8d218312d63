"""Rendering report sections: one self-contained HTML file and an A4 PDF.

Both take the same :class:`~sysid.report.Section` list. The HTML inlines every
figure as base64 PNG (MNE-Python's Report idea) and loads nothing from the
network; it reads on a phone (tables scroll sideways, images shrink) and in
print. The PDF is typeset by Typst from the same content (its template,
``templates/report.typ``, reads every word as a string, never as markup): A4
portrait, long tables continue on the next page with their header repeated,
cells wrap between words, figures are vector (the SVG each task wrote), and
every page carries its section heading.
"""

from __future__ import annotations

import base64
import io
import os
import re
from pathlib import Path
from typing import Any, Sequence

__all__ = ["render_html", "render_pdf", "png_bytes"]


def png_bytes(fig: Any, dpi: int = 96) -> bytes:
    """PNG bytes of a figure (a matplotlib Figure, or already bytes)."""
    if isinstance(fig, (bytes, bytearray)):
        return bytes(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return buf.getvalue()


#: Unicode's explicit directional formatting characters (embeddings, overrides, isolates)
#: and marks: in a run id or label they can make a table read other than it is (U+202E
#: writes the rest of a cell backwards).
BIDI_CONTROLS = frozenset("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e"
                          "\u2066\u2067\u2068\u2069")
_ISOLATE_OPEN, _ISOLATE_CLOSE = frozenset("\u2066\u2067\u2068"), "\u2069"


def bidi_escaped(text: Any) -> str:
    """``text`` with each bidirectional control shown as ``<U+202E>``: for the PDF and for
    places that cannot hold markup (the HTML title, an ``alt`` text)."""
    return "".join(f"<U+{ord(c):04X}>" if c in BIDI_CONTROLS else c for c in str(text))


#: Bidirectional classes that can reorder the text around them: right-to-left letters,
#: Arabic digits and the explicit controls.
_BIDI_ACTIVE = frozenset(("R", "AL", "AN", "LRE", "LRO", "RLE", "RLO", "PDF", "LRI", "RLI",
                          "FSI", "PDI"))


def _bdi(text: Any):
    """User text (ids, labels, cells, captions) escaped, and isolated in a ``<bdi>`` element
    when it holds right-to-left letters or bidi controls, so its direction cannot spill into
    the text around it (left-to-right text cannot, and stays plain). A PDI that closes no
    isolate of its own is dropped: it would end the ``<bdi>``'s isolation early."""
    import unicodedata

    from markupsafe import Markup, escape

    s = str(text)
    if s.isascii() or not any(unicodedata.bidirectional(c) in _BIDI_ACTIVE for c in s):
        return escape(s)
    depth, kept = 0, []
    for c in s:
        if c in _ISOLATE_OPEN:
            depth += 1
        elif c == _ISOLATE_CLOSE:
            if not depth:
                continue
            depth -= 1
        kept.append(c)
    return Markup("<bdi>%s</bdi>") % escape("".join(kept))


def _cell(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return "n/a" if v != v else f"{v:.6g}"
    return str(v)


def render_html(sections: Sequence, path: str | os.PathLike, meta: dict) -> Path:
    """Render sections into one self-contained HTML file (atomically)."""
    import jinja2

    from ..files import atomic_path

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("sysid.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
    )
    env.filters["bdi"] = _bdi
    env.filters["bidi_escaped"] = bidi_escaped
    tpl = env.get_template("report.html.j2")
    rendered = []
    for k, s in enumerate(sections):
        rendered.append({
            "anchor": f"s{k + 1}", "title": s.title, "text": s.text,
            "paragraphs": list(getattr(s, "paragraphs", []) or []),
            "level": getattr(s, "level", 2), "kind": getattr(s, "kind", ""),
            "tables": [{"caption": getattr(t, "attrs", {}).get("caption", ""),
                        "columns": [str(c) for c in t.columns],
                        "rows": [[_cell(v) for v in row] for row in t.itertuples(index=False)]}
                       for t in s.tables],
            "figures": [{"src": base64.b64encode(png_bytes(f)).decode("ascii"),
                         "caption": cap}
                        for f, cap in zip(s.figures, _captions(s))],
            "error": getattr(s, "error", ""),
        })
    html = tpl.render(sections=rendered, meta=meta)
    with atomic_path(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return Path(path)


def _captions(s) -> list[str]:
    caps = list(getattr(s, "captions", []) or [])
    return caps + [f"{s.title}, figure {k + 1}" for k in range(len(caps), len(s.figures))]


# --------------------------------------------------------------------------
# PDF: the same sections laid out by Typst (a real typesetting engine)
# --------------------------------------------------------------------------
#: the PDF's text width (A4 less 2 x 14 mm) and the tallest figure (two to a page), pt
_TEXT_W, _FIG_H = 515.9, 330.0


def _png_size(png: bytes) -> tuple[float, float]:
    """Width and height in pt of a PNG drawn at 96 dpi (its IHDR)."""
    import struct

    w, h = struct.unpack(">II", png[16:24])
    return w * 0.75, h * 0.75


def _svg_size(svg: bytes) -> tuple[float, float]:
    """Width and height in pt of a matplotlib SVG (its root element's attributes)."""
    m = re.search(rb'<svg[^>]*?width="([\d.]+)pt"[^>]*?height="([\d.]+)pt"', svg[:2000])
    if not m:
        raise ValueError("an SVG without its size in pt")
    return float(m[1]), float(m[2])


def _figure_files(fig: Any, vector: bytes | None) -> tuple[str, bytes, float, float]:
    """(suffix, bytes, width pt, height pt) of a figure for the PDF: the SVG a task wrote
    beside its PNG, a live figure drawn as SVG, else (PNG bytes alone) the PNG."""
    if vector is None and not isinstance(fig, (bytes, bytearray)):
        from ..plot import svg_bytes

        vector = svg_bytes(fig)
    if vector is not None:
        return ("svg", vector, *_svg_size(vector))
    return ("png", bytes(fig), *_png_size(bytes(fig)))


#: a word the PDF may have to break: in a table cell over 20 characters with no space,
#: in running text over 40 (a path, a hash; "bending-damping-trend" stays whole there)
_LONG_WORD = {True: re.compile(r"\S{21,}"), False: re.compile(r"\S{41,}")}


def _breakable(text: Any, cell: bool = False) -> str:
    """``bidi_escaped`` text whose long unbroken words (hashes, paths, file names: over 20
    characters in a table ``cell``, over 40 elsewhere) may break: a zero-width space after
    each ``/ _ - . ,`` in them, and every 16 characters where there is none; the PDF then
    wraps them in their cell instead of writing over the next one (or past the margin)."""
    def cut(m):
        pieces = re.split(r"(?<=[/_\-.,])", m[0])
        return "\u200b".join("\u200b".join(p[k:k + 16] for k in range(0, len(p), 16))
                              for p in pieces if p)

    return _LONG_WORD[cell].sub(cut, bidi_escaped(text))


def pdf_content(sections: Sequence, meta: dict, folder: Path) -> dict:
    """The report as the Typst template reads it (``content.json``): every string with
    its bidi controls shown as code points; each figure written into ``folder``."""
    title = bidi_escaped(f"sysid report: {meta['name']}")
    out = {"meta": {"title": title, "header": title,
                    "heading": _breakable(f"Test campaign: {meta['name']}"),
                    "description": _breakable(meta.get("description") or ""),
                    "generated": f"generated {meta['generated']} by sysid {meta['version']}",
                    "manifest": _breakable(f"manifest {meta['manifest']}")},
           "sections": []}
    n = 0
    for s in sections:
        vectors = list(getattr(s, "vectors", []) or [])
        figures = []
        for k, (f, cap) in enumerate(zip(s.figures, _captions(s))):
            suffix, data, w, h = _figure_files(f, vectors[k] if k < len(vectors) else None)
            n += 1
            name = f"figure{n}.{suffix}"
            (folder / name).write_bytes(data)
            width = min(w, _TEXT_W, _FIG_H * w / h if h > 0 else _TEXT_W)
            figures.append({"file": name, "caption": _breakable(cap), "width": width})
        kind = getattr(s, "kind", "") or ""
        out["sections"].append({
            "title": _breakable(s.title), "level": getattr(s, "level", 2),
            "verdict": kind.startswith("verdict"), "stop": "stop" in kind.split(),
            "text": _breakable(s.text or ""),
            "paragraphs": [_breakable(p) for p in getattr(s, "paragraphs", []) or []],
            "error": _breakable(getattr(s, "error", "") or ""),
            "tables": [{"caption": _breakable(getattr(t, "attrs", {}).get("caption", "")),
                        "columns": [_breakable(c, cell=True) for c in t.columns],
                        "rows": [[_breakable(_cell(v), cell=True) for v in r]
                                 for r in t.itertuples(index=False)]}
                       for t in s.tables],
            "figures": figures})
    return out


def render_pdf(sections: Sequence, path: str | os.PathLike, meta: dict) -> Path:
    """Render the same sections into an A4 PDF (atomically), typeset by Typst: tables
    break across pages with their header repeated, words are never cut, figures are
    vector (the SVG each task wrote; dense artists in it at 150 dpi). The fonts are
    matplotlib's DejaVu, the same on every machine."""
    import json
    import tempfile

    import typst

    from ..files import atomic_path
    from ..plot import font_dir

    with tempfile.TemporaryDirectory(prefix="sysid-pdf-") as work:
        folder = Path(work)
        content = pdf_content(sections, meta, folder)
        (folder / "content.json").write_text(json.dumps(content), encoding="utf-8")
        template = folder / "report.typ"
        template.write_bytes((Path(__file__).parent / "templates" / "report.typ").read_bytes())
        with atomic_path(path) as tmp:
            Path(tmp).write_bytes(typst.compile(str(template), root=str(folder),
                                                font_paths=[font_dir()],
                                                ignore_system_fonts=True))
    return Path(path)
