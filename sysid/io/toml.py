"""The project's one TOML writer (model files, transfer-function files, the demo manifest).

Reading is :mod:`tomllib`'s job. Writing follows tomli_w's layout (plain values
first, then ``[table]`` and ``[[array of tables]]`` sections, a table holding
only tables gets no header of its own), with the few layout choices the
project's files need as options: arrays on one line (matrices one row per
line) or one item per line, the indent, aligned keys, leading comments and
blank lines between nested tables. Mappings wrapped in :class:`InlineTable`
are written ``{ k = v }`` where a plain mapping would become a section.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import ParameterError

__all__ = ["InlineTable", "dumps"]

#: Longest line an array of tables may take when written inline (tomli_w's limit).
MAX_LINE_LENGTH = 100
_BARE = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_")
_ESCAPES = {"\b": "\\b", "\n": "\\n", "\f": "\\f", "\r": "\\r", '"': '\\"', "\\": "\\\\"}
_ARRAYS = (list, tuple, np.ndarray)


class InlineTable(dict):
    """A mapping :func:`dumps` writes inline (``{ k = v }``), not as a section."""


def dumps(doc: Mapping[str, Any], *, comments: Sequence[str] = (), indent: int = 4,
          inline_arrays: bool = False, align: Sequence[str] = (),
          nested_blank_lines: bool = True) -> str:
    """TOML text of ``doc``.

    Parameters
    ----------
    doc : mapping
        Strings, numbers, booleans, arrays (lists, tuples, numpy arrays) and
        mappings; ``None`` has no TOML spelling and is refused.
    comments : sequence of str
        Lines written first, each as ``# line``.
    indent : int
        Spaces per nesting level of a multi-line array.
    inline_arrays : bool
        The hand layout: an array of plain values on one line, an array of
        arrays one item per line (a matrix: one row per line), an array of
        mappings always as ``[[sections]]`` (wrap them in :class:`InlineTable`
        to keep them on the line). Default: tomli_w's, every non-empty array one
        item per line and an array of short mappings inline.
    align : sequence of str
        Keys whose ``=`` line up within a table (``states  = [...]``).
    nested_blank_lines : bool
        A blank line before a nested section too, not only before top-level ones.

    Examples
    --------
    >>> print(dumps({"A": [[1.0, 0.0], [0.0, 1.0]], "free": {"A": "all"}},
    ...             inline_arrays=True, indent=2), end="")
    A = [
      [1.0, 0.0],
      [0.0, 1.0],
    ]
    <BLANKLINE>
    [free]
    A = "all"
    """
    w = _Writer(" " * indent, inline_arrays, tuple(align), nested_blank_lines)
    head = "".join(f"# {c}\n" if c else "#\n" for c in comments)
    return head + "".join(w.table(doc, "", aot=False, depth=0))


class _Writer:
    def __init__(self, indent: str, inline_arrays: bool, align: tuple, nested_blank: bool):
        self.indent, self.inline_arrays = indent, inline_arrays
        self.align, self.nested_blank = align, nested_blank

    def table(self, table: Mapping, name: str, *, aot: bool, depth: int):
        literals, tables = [], []
        for k, v in table.items():
            if isinstance(v, Mapping) and not isinstance(v, InlineTable):
                tables.append((k, v, False))
            elif _is_aot(v) and (self.inline_arrays or not all(map(self._fits_inline, v))):
                tables.extend((k, t, True) for t in v)
            else:
                literals.append((k, v))
        yielded = False
        if aot or (name and (literals or not tables)):
            yielded = True
            yield f"[[{name}]]\n" if aot else f"[{name}]\n"
        width = max((len(_key(k)) for k, _ in literals if k in self.align), default=0)
        for k, v in literals:
            yielded = True
            key = _key(k).ljust(width) if k in self.align else _key(k)
            yield f"{key} = {self.value(v)}\n"
        for k, v, in_aot in tables:
            if yielded and (depth == 0 or self.nested_blank):
                yield "\n"
            yielded = True
            sub = f"{name}.{_key(k)}" if name else _key(k)
            yield from self.table(v, sub, aot=in_aot, depth=depth + 1)

    def value(self, v: Any, level: int = 0) -> str:
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return str(v)
        if isinstance(v, str):
            return _string(v)
        if isinstance(v, Mapping):
            return self.inline_table(v)
        if isinstance(v, _ARRAYS):
            items = list(v)
            if not items:
                return "[]"
            if self.inline_arrays and not any(isinstance(x, _ARRAYS) for x in items):
                return "[" + ", ".join(self.value(x, level + 1) for x in items) + "]"
            inner = self.indent * (level + 1)
            return ("[\n" + ",\n".join(inner + self.value(x, level + 1) for x in items)
                    + f",\n{self.indent * level}]")
        raise ParameterError(f"cannot write {type(v).__name__} {v!r} to TOML")

    def inline_table(self, v: Mapping) -> str:
        if not v:
            return "{}"
        return "{ " + ", ".join(f"{_key(k)} = {self.value(x)}" for k, x in v.items()) + " }"

    def _fits_inline(self, t: Mapping) -> bool:
        line = f"{self.indent}{self.inline_table(t)},"
        return len(line) <= MAX_LINE_LENGTH and "\n" not in line


def _is_aot(v: Any) -> bool:
    return (isinstance(v, (list, tuple)) and bool(v)
            and all(isinstance(t, Mapping) and not isinstance(t, InlineTable) for t in v))


def _key(k: str) -> str:
    k = str(k)
    return k if k and _BARE.issuperset(k) else _string(k)


def _string(s: str) -> str:
    out = []
    for c in s:
        if c in _ESCAPES:
            out.append(_ESCAPES[c])
        elif (c < " " and c != "\t") or c == "\x7f":
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'
