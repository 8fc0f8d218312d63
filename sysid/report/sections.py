"""A report section: a title, text, tables (DataFrames) and figures, laid out as given.

Sections are built by whoever holds the results (the campaign asks each analysis
type for its rows and its section); the report lays them out and computes
nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

__all__ = ["Section", "table"]


@dataclass
class Section:
    """One report section: a title, text, tables (DataFrames) and figures.

    ``figures`` are matplotlib figures or PNG bytes; ``vectors`` the same figures
    as SVG bytes where a task wrote one (None where not; the PDF prefers them);
    ``captions`` one per figure; ``paragraphs`` further text (statements); ``error`` a failure
    to show; ``level`` 2 for a section, 3 for a subsection.
    """

    title: str
    text: str = ""
    tables: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    paragraphs: list = field(default_factory=list)
    captions: list = field(default_factory=list)
    vectors: list = field(default_factory=list)
    error: str = ""
    level: int = 2
    #: "verdict" for the box the report opens with; "" for an ordinary section
    kind: str = ""


def table(rows: Sequence[dict], caption: str = ""):
    """A section table from rows (one dict per row), with its caption."""
    import pandas as pd

    df = pd.DataFrame(list(rows))
    df.attrs["caption"] = caption
    return df
