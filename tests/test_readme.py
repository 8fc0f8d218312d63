"""The README's table of analysis types and keys is the analysis modules' key tables
(issue 20, item 7): a type or a key added to a module and not to the README fails."""

from __future__ import annotations

import re
from pathlib import Path

from sysid.analyses import get, types

README = Path(__file__).resolve().parents[1] / "README.md"
WELCH = ("nperseg", "resolution", "window", "overlap", "detrend")


def _rows() -> dict[str, str]:
    rows = {}
    for line in README.read_text(encoding="utf-8").splitlines():
        m = re.match(r"\| `([a-z-]+)` \| (.*?) \| ", line)
        if m:
            rows[m.group(1)] = m.group(2)
    return rows


def _listed(row: str, rows: dict[str, str]) -> set[str]:
    keys = set(re.findall(r"`([a-z_]+)(?: = [^`]*)?`", row))
    if "the Welch keys" in row:
        keys |= set(WELCH)
    m = re.search(r"as `([a-z-]+)`", row)
    if m and m.group(1) in rows:          # "as `hammer`": the other type's keys
        keys |= _listed(rows[m.group(1)], rows)
    if "band" in keys:                    # band = [fmin, fmax]
        keys |= {"fmin", "fmax"}
    return keys


def test_every_analysis_type_and_key_is_in_the_readme_table():
    rows = _rows()
    missing_types = [t for t in types() if t not in rows]
    assert not missing_types, f"README lacks a row for {missing_types}"
    missing = {t: sorted({k.name for k in get(t).keys} - _listed(rows[t], rows))
               for t in types()}
    missing = {t: ks for t, ks in missing.items() if ks}
    assert not missing, f"README rows lack these keys: {missing}"


def test_the_readme_names_no_type_that_does_not_exist():
    assert set(_rows()) <= set(types())
