"""Column names of tabular logs: units in headers and the time column.

Loggers write ``pos [deg]``, ``pos (deg)``, ``Time (s)``, ``time_ms``...
This module turns such headers into (name, unit) and finds the time column,
for the CSV and foreign-Parquet readers alike.
"""

from __future__ import annotations

import re

__all__ = ["split_unit", "time_scale", "find_time_column", "is_number", "TIME_NAMES"]

_UNIT_RE = re.compile(r"^\s*(?P<name>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")

#: Header names (lower case, unit removed) recognised as the time column.
TIME_NAMES = ("time", "t", "time_s", "times", "timestamp", "time_ms", "time_us",
              "t_s", "t_ms", "seconds", "sec", "elapsed", "elapsed_s")

_TIME_UNITS = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
               "ms": 1e-3, "msec": 1e-3, "us": 1e-6, "µs": 1e-6, "usec": 1e-6,
               "ns": 1e-9, "min": 60.0}


def split_unit(header: str) -> tuple[str, str]:
    """Split ``"pos [deg]"`` or ``"pos (deg)"`` into ``("pos", "deg")``.

    >>> split_unit("Time (s)")
    ('Time', 's')
    >>> split_unit("strain")
    ('strain', '')
    """
    header = header.strip().strip('"').strip()
    m = _UNIT_RE.match(header)
    if m and m.group("name"):
        return m.group("name").strip(), m.group("unit").strip()
    return header, ""


def time_scale(name: str, unit: str) -> float | None:
    """Seconds per unit if (name, unit) is a time column, else None."""
    low = name.lower().replace(" ", "_")
    if low not in TIME_NAMES:
        return None
    if unit:
        return _TIME_UNITS.get(unit.lower())
    if low.endswith("_ms"):
        return 1e-3
    if low.endswith("_us"):
        return 1e-6
    return 1.0


def find_time_column(names: list[str], units: list[str]) -> tuple[int, float] | None:
    """Index and seconds-per-unit of the time column, or None if there is none."""
    for k, (n, u) in enumerate(zip(names, units)):
        scale = time_scale(n, u)
        if scale is not None:
            return k, scale
    return None


def is_number(tok: str) -> bool:
    """True when a header or cell token parses as a number (so it is data, not a name)."""
    try:
        float(tok)
    except ValueError:
        return False
    return True
