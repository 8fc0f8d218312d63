"""Report text: user text with bidirectional controls is isolated, never obeyed (issue 19)."""

from __future__ import annotations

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


def test_the_pdf_draws_no_bidi_control(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from sysid.report.render import BIDI_CONTROLS, render_pdf

    drawn = []
    real = Figure.text

    def spy(self, x, y, s, *args, **kwargs):
        drawn.append(s)
        return real(self, x, y, s, *args, **kwargs)

    monkeypatch.setattr(Figure, "text", spy)
    table = pd.DataFrame({"run": [EVIL]})
    render_pdf([Section(f"logdec ({EVIL})", EVIL, [table])], tmp_path / "r.pdf",
               {"name": EVIL, "description": EVIL, "generated": "now", "version": "0",
                "manifest": "campaign.toml"})
    assert any("run-<U+202E>cod.exe" in s for s in drawn)
    assert not any(set(s) & BIDI_CONTROLS for s in drawn)
