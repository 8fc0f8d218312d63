"""Report text: user text with bidirectional controls is isolated, never obeyed (issue 19)."""

from __future__ import annotations

import json
from html.parser import HTMLParser

import pandas as pd
import pytest

from sysid.report import Section
from sysid.report.render import render_html

RLO = "\u202e"
EVIL = f"run-{RLO}cod.exe"          # reads "run-exe.doc" in an unisolated cell


class _Texts(HTMLParser):
    """Every text node with the tags open around it."""

    VOID = {"meta", "img", "br", "hr", "link", "input"}

    def __init__(self):
        super().__init__()
        self.open: list[str] = []
        self.texts: list[tuple[str, tuple[str, ...]]] = []

    def handle_starttag(self, tag, attrs):
        if tag not in self.VOID:
            self.open.append(tag)

    def handle_endtag(self, tag):
        while self.open and self.open.pop() != tag:
            pass

    def handle_data(self, data):
        self.texts.append((data, tuple(self.open)))


def _html(tmp_path, **meta):
    table = pd.DataFrame({"run": [EVIL, "plain"], "zeta": [0.012, 0.034]})
    table.attrs["caption"] = f"damping of {EVIL}"
    sec = Section(f"logdec ({EVIL})", f"text about {EVIL}", [table])
    sec.error = f"failed on {EVIL}"
    meta = {"name": f"camp{RLO}", "description": f"about {EVIL}", "generated": "now",
            "version": "0", "manifest": "campaign.toml"} | meta
    return render_html([sec], tmp_path / "r.html", meta).read_text(encoding="utf-8")


def test_text_with_a_bidi_override_is_emitted_inside_an_isolating_element(tmp_path):
    html = _html(tmp_path)
    p = _Texts()
    p.feed(html)
    holding = [(t, tags) for t, tags in p.texts if RLO in t]
    # the run id in its cell, caption, heading, nav link, paragraph, error, campaign name
    assert len(holding) >= 7, holding
    for text, tags in holding:
        assert tags[-1] == "bdi", (text, tags)
    assert "<td><bdi>run-\u202ecod.exe</bdi></td>" in html
    assert "<td>plain</td>" in html                        # left-to-right text stays plain
    # where markup cannot go (the page title), the control is shown, not obeyed
    assert "<title>sysid report: camp&lt;U+202E&gt;</title>" in html


def test_a_stray_pop_isolate_cannot_end_the_isolation_early(tmp_path):
    html = _html(tmp_path, name="a\u2069\u202eb")
    assert "<h1>Test campaign: <bdi>a\u202eb</bdi></h1>" in html


@pytest.mark.parametrize("text, shown", [(EVIL, "run-<U+202E>cod.exe"),
                                         ("a\u2066b\u2069\u200f", "a<U+2066>b<U+2069><U+200F>"),
                                         ("plain", "plain")])
def test_the_pdf_shows_bidi_controls_as_code_points(text, shown):
    from sysid.report.render import bidi_escaped

    assert bidi_escaped(text) == shown


def _pdf_text(path) -> str:
    import shutil
    import subprocess

    if shutil.which("pdftotext") is None:
        pytest.skip("poppler-utils (pdftotext) is not installed")
    return subprocess.run(["pdftotext", "-raw", str(path), "-"], capture_output=True,
                          text=True, check=True).stdout


def test_the_pdf_draws_no_bidi_control(tmp_path):
    from sysid.report.render import BIDI_CONTROLS, pdf_content, render_pdf

    table = pd.DataFrame({"run": [EVIL]})
    sections = [Section(f"logdec ({EVIL})", EVIL, [table], paragraphs=[EVIL])]
    meta = {"name": EVIL, "description": EVIL, "generated": "now", "version": "0",
            "manifest": "campaign.toml"}
    content = json.dumps(pdf_content(sections, meta, tmp_path), ensure_ascii=False)
    assert "run-<U+202E>cod.exe" in content and not set(content) & BIDI_CONTROLS
    render_pdf(sections, tmp_path / "r.pdf", meta)
    text = _pdf_text(tmp_path / "r.pdf")
    assert text.count("run-<U+202E>cod.exe") >= 6      # title, heading, text, cell, ...
    assert not set(text) & BIDI_CONTROLS


@pytest.mark.parametrize("word", ['#panic("x")', "*bold* _it_ $x^2$ `raw`",
                                  "] [ \\ // not a comment", "@label <ref> = heading",
                                  '#{ "code" }', "#import \"x.typ\""])
def test_the_pdf_prints_typst_markup_as_text(tmp_path, word):
    """Every word reaches the PDF's template as a string: a run id or a description that
    reads as Typst markup is printed as written, and cannot run code."""
    from sysid.report.render import render_pdf

    sections = [Section(f"logdec ({word})", word, [pd.DataFrame({"run": [word]})])]
    render_pdf(sections, tmp_path / "r.pdf", {"name": word, "description": word,
                                               "generated": "now", "version": "0",
                                               "manifest": word})
    text = _pdf_text(tmp_path / "r.pdf")
    assert text.count(word) >= 4, text[:400]      # heading, description, text, cell
