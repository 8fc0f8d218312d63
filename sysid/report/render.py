"""Rendering report sections: one self-contained HTML file and an A4 PDF.

Both take the same :class:`~sysid.report.Section` list. The HTML inlines every
figure as base64 PNG (MNE-Python's Report idea) and loads nothing from the
network; it reads on a phone (tables scroll sideways, images shrink) and in
print. The PDF is A4 portrait throughout: text and tables flow down the
page, long tables continue on the next page with their header repeated,
cells wrap instead of being cut, and every page carries its section heading.
"""

from __future__ import annotations

import base64
import io
import os
import textwrap
from pathlib import Path
from typing import Any, Sequence

__all__ = ["render_html", "render_pdf", "png_bytes", "A4"]

#: A4 portrait in inches.
A4 = (8.27, 11.69)
#: width of bold (header) text against regular, DejaVu Sans
BOLD = 1.12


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
# PDF: a small flow layout on A4 pages drawn with matplotlib
# --------------------------------------------------------------------------
class _Pages:
    """Places headings, paragraphs, tables and images down A4 pages."""

    MARGIN = 0.6          # inches
    LINE = 0.165          # inches per 8.5 pt text line

    def __init__(self, pdf, meta: dict) -> None:
        self.pdf, self.meta = pdf, meta
        self.fig = None
        self.y = 0.0
        self.page = 0
        self.heading = ""

    # geometry helpers (inches from the top-left corner)
    def _xy(self, x: float, y: float) -> tuple[float, float]:
        return x / A4[0], 1.0 - y / A4[1]

    def _text(self, x: float, y: float, text: str, **kw):
        # names and descriptions are text, never matplotlib mathtext ("$" is a dollar);
        # bidi controls are shown, not obeyed
        return self.fig.text(x, y, bidi_escaped(text), parse_math=False, **kw)

    @property
    def width(self) -> float:
        return A4[0] - 2 * self.MARGIN

    def new_page(self) -> None:
        import matplotlib.pyplot as plt

        self.flush()
        self.fig = plt.figure(figsize=A4)
        self.page += 1
        self._text(*self._xy(self.MARGIN, 0.35), f"sysid report: {self.meta['name']}",
                      fontsize=7, color="#555", va="top")
        self._text(*self._xy(A4[0] - self.MARGIN, A4[1] - 0.3), f"page {self.page}",
                      fontsize=7, color="#555", ha="right")
        self.y = self.MARGIN + 0.1
        if self.heading:
            self._text(*self._xy(self.MARGIN, self.y), self.heading, fontsize=13,
                          weight="bold", va="top", color="#1d3557")
            self.y += 0.35

    def flush(self) -> None:
        import matplotlib.pyplot as plt

        if self.fig is not None:
            self.pdf.savefig(self.fig)
            plt.close(self.fig)
            self.fig = None

    def room(self, need: float) -> None:
        if self.fig is None or self.y + need > A4[1] - self.MARGIN:
            self.new_page()

    def section(self, title: str) -> None:
        self.heading = title
        if self.fig is None or self.y > A4[1] * 0.75:
            self.new_page()
            return
        self.y += 0.15
        self._text(*self._xy(self.MARGIN, self.y), title, fontsize=13, weight="bold",
                      va="top", color="#1d3557")
        self.y += 0.35

    def text(self, text: str, size: float = 8.5, style: str = "normal") -> None:
        chars = int(self.width / (size * 0.0078))
        for para in str(text).split("\n"):
            for line in textwrap.wrap(para, chars) or [""]:
                self.room(self.LINE * size / 8.5)
                self._text(*self._xy(self.MARGIN, self.y), line, fontsize=size,
                              va="top", style=style)
                self.y += self.LINE * size / 8.5
        self.y += 0.06

    def table(self, df, caption: str = "") -> None:
        cols = [str(c) for c in df.columns]
        rows = [[_cell(v) for v in r] for r in df.itertuples(index=False)]
        size = 6.5 if len(cols) > 6 else 7.5
        pad = 0.08
        # the longest word of each column (a bold header word ~12 % wider; up to 14
        # characters): no column is narrower, so no word is broken ("quadrati/c")
        longest = [min(max(max((len(w) for w in h.split()), default=0) * BOLD,
                           max((len(w) for r in rows for w in r[j].split()), default=0)), 14)
                   for j, h in enumerate(cols)]
        # a table too wide for that at its size is set smaller (down to 5 pt)
        need = sum(longest) * 0.0088 + pad * len(cols)
        if need > self.width:
            size = max(5.0, size * (self.width - pad * len(cols)) / (need - pad * len(cols)))
        char_w = size * 0.0088                        # inches per character (DejaVu Sans)
        natural = [min(max([len(c) for c in str(h).split()] + [len(r[j]) for r in rows]), 48)
                   for j, h in enumerate(cols)]
        widths = [n * char_w + pad for n in natural]
        if sum(widths) > self.width:                  # water-fill: narrow the widest first
            lo, hi = pad + 4 * char_w, max(widths)
            for _ in range(40):
                cap = (lo + hi) / 2
                if sum(min(w, cap) for w in widths) > self.width:
                    hi = cap
                else:
                    lo = cap
            floor = [n * char_w + pad for n in longest]
            widths = [max(min(w, lo), f) for w, f in zip(widths, floor)]
            if sum(widths) > self.width:      # take the excess from what is above the floors
                slack = [w - f for w, f in zip(widths, floor)]
                over = sum(widths) - self.width
                widths = ([w - over * sl / sum(slack) for w, sl in zip(widths, slack)]
                          if sum(slack) > over else
                          [w * self.width / sum(widths) for w in widths])
        wrap_at = [max(int((w - pad) / char_w), 3) for w in widths]
        line_h = size / 72 * 1.25

        def wrapped(cells, head=False):
            out = [textwrap.wrap(c, int(wrap_at[j] / BOLD) if head else wrap_at[j],
                                 break_long_words=not head) or [""]
                   for j, c in enumerate(cells)]
            return out, max(len(c) for c in out) * line_h + 0.04

        head, head_h = wrapped(cols, head=True)
        if caption:
            self.room(self.LINE + head_h + line_h)
            self.text(caption, size=8, style="italic")

        def draw_row(cells, h, bold=False):
            x = self.MARGIN
            for j, lines in enumerate(cells):
                for i, line in enumerate(lines):
                    self._text(*self._xy(x + 0.03, self.y + 0.02 + i * line_h), line,
                                  fontsize=size, va="top", weight="bold" if bold else "normal",
                                  family="DejaVu Sans")
                x += widths[j]
            self.y += h
            self.fig.add_artist(_hline(self.fig, self._xy, self.MARGIN,
                                       self.MARGIN + sum(widths), self.y))

        self.room(head_h + line_h)
        draw_row(head, head_h, bold=True)
        for r in rows:
            cells, h = wrapped(r)
            if self.y + h > A4[1] - self.MARGIN:
                self.new_page()
                self.text("(table continued)", size=7, style="italic")
                draw_row(head, head_h, bold=True)
            draw_row(cells, h)
        self.y += 0.15

    def image(self, png: bytes, caption: str = "") -> None:
        import matplotlib.image as mpimg

        img = mpimg.imread(io.BytesIO(png), format="png")
        h_px, w_px = img.shape[:2]
        w = min(self.width, w_px / 96.0)
        h = w * h_px / w_px
        max_h = (A4[1] - 2 * self.MARGIN - 1.2) / 2      # two figures to a page
        if h > max_h:
            h, w = max_h, max_h * w_px / h_px
        self.room(h + 0.3)
        left = self.MARGIN + (self.width - w) / 2
        ax = self.fig.add_axes([left / A4[0], 1.0 - (self.y + h) / A4[1], w / A4[0], h / A4[1]])
        ax.imshow(img)
        ax.axis("off")
        self.y += h + 0.05
        if caption:
            self.text(caption, size=7, style="italic")


def _hline(fig, xy, x0: float, x1: float, y: float):
    from matplotlib.lines import Line2D

    (a, b), (c, d) = xy(x0, y), xy(x1, y)
    return Line2D([a, c], [b, d], transform=fig.transFigure, lw=0.4, color="#bbb")


def render_pdf(sections: Sequence, path: str | os.PathLike, meta: dict) -> Path:
    """Render the same sections into an A4 PDF (atomically)."""
    from matplotlib.backends.backend_pdf import PdfPages

    from ..files import atomic_path

    with atomic_path(path) as tmp:
        with PdfPages(tmp, metadata={"Title": bidi_escaped(f"sysid report: {meta['name']}"),
                                     "Creator": f"sysid {meta['version']}"}) as pdf:
            pages = _Pages(pdf, meta)
            pages.heading = f"Test campaign: {meta['name']}"
            pages.new_page()
            if meta.get("description"):
                pages.text(meta["description"], size=10)
            pages.text(f"generated {meta['generated']} by sysid {meta['version']}", size=8)
            pages.text(f"manifest {meta['manifest']}", size=7)
            for s in sections:
                pages.section(s.title)
                if s.text:
                    pages.text(s.text)
                for ptext in getattr(s, "paragraphs", []) or []:
                    pages.text(ptext)
                if getattr(s, "error", ""):
                    pages.text(f"FAILED: {s.error}", style="italic")
                for t in s.tables:
                    pages.table(t, getattr(t, "attrs", {}).get("caption", ""))
                for f, cap in zip(s.figures, _captions(s)):
                    pages.image(png_bytes(f), cap)
            pages.flush()
    return Path(path)
