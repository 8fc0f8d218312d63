"""The layering rules of DESIGN.md, checked on the source: every import of every module of
``sysid/`` (lazy ones inside functions too) walked with ``ast``.

- no import goes against the flow (core -> io, io -> estimate, estimate -> io, fit -> io,
  report -> io, campaign -> demo, anything -> cli, ...: see ``FORBIDDEN``);
- no import circle among modules;
- nothing imports a private name (``_x``) of another module.

The one exception is a result's ``plot()``, ``explore()`` or ``_repr_html_()`` delegating to
:mod:`sysid.plot` (python-control's habit): those imports are left out.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "sysid"
#: Methods whose imports of sysid.plot are the documented delegation.
DELEGATING = {"plot", "explore", "_repr_html_"}
#: Ground floor: the core objects and the plumbing every layer needs.
GROUND = {"core", "errors", "files", "models", "goodness", "__init__", "__main__"}

#: (importer layer, imported layer) pairs that break the flow of DESIGN.md. A layer is the
#: first package below ``sysid`` (``io``, ``estimate``, ...), or ``ground``.
FORBIDDEN = {
    ("ground", "io"), ("ground", "estimate"), ("ground", "fit"), ("ground", "envelope"),
    ("ground", "store"), ("ground", "campaign"), ("ground", "report"), ("ground", "analyses"),
    ("ground", "demo"), ("ground", "plot"),
    ("io", "estimate"), ("io", "fit"), ("io", "envelope"), ("io", "plot"), ("io", "report"),
    ("io", "campaign"), ("io", "analyses"), ("io", "demo"),
    ("estimate", "io"), ("estimate", "store"), ("estimate", "fit"), ("estimate", "plot"),
    ("estimate", "report"), ("estimate", "campaign"), ("estimate", "analyses"),
    ("estimate", "demo"), ("estimate", "envelope"),
    ("fit", "io"), ("fit", "store"), ("fit", "plot"), ("fit", "report"), ("fit", "campaign"),
    ("fit", "analyses"), ("fit", "demo"), ("fit", "envelope"),
    ("envelope", "io"), ("envelope", "store"), ("envelope", "plot"), ("envelope", "report"),
    ("envelope", "campaign"), ("envelope", "analyses"), ("envelope", "demo"),
    ("plot", "io"), ("plot", "store"), ("plot", "report"), ("plot", "campaign"),
    ("plot", "analyses"), ("plot", "demo"),
    ("report", "io"), ("report", "store"), ("report", "campaign"), ("report", "analyses"),
    ("report", "estimate"), ("report", "fit"), ("report", "envelope"), ("report", "demo"),
    ("analyses", "campaign"), ("analyses", "demo"),
    ("campaign", "demo"),
    ("store", "campaign"), ("store", "analyses"), ("store", "demo"),
}


def _modules() -> dict[str, tuple[Path, bool]]:
    mods = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        mods[".".join(parts[:-1] if is_pkg else parts)] = (p, is_pkg)
    return mods


def _layer(mod: str) -> str:
    parts = mod.split(".")
    if len(parts) == 1:
        return "package"     # ``import sysid``: the public face, above everything but the CLI
    name = parts[1]
    return "ground" if name in GROUND else name


class _Imports(ast.NodeVisitor):
    """Every sysid import of a module: (target module, names, line, in a delegating method)."""

    def __init__(self, mod: str, is_pkg: bool, mods: dict) -> None:
        self.mod, self.is_pkg, self.mods = mod, is_pkg, mods
        self.found: list[tuple[str, list[str], int, bool]] = []
        self._in: list[str] = []

    def visit_FunctionDef(self, node):  # noqa: N802 - ast's spelling
        self._in.append(node.name)
        self.generic_visit(node)
        self._in.pop()

    visit_AsyncFunctionDef = visit_FunctionDef

    def _add(self, target: str, names: list[str], line: int) -> None:
        while target not in self.mods and "." in target:
            target = target.rsplit(".", 1)[0]
        if target in self.mods and target != self.mod:
            self.found.append((target, names, line, bool(set(self._in) & DELEGATING)))

    def visit_Import(self, node):  # noqa: N802
        for a in node.names:
            if a.name.split(".")[0] == "sysid":
                self._add(a.name, [], node.lineno)

    def visit_ImportFrom(self, node):  # noqa: N802
        if node.level:
            base = self.mod.split(".") if self.is_pkg else self.mod.split(".")[:-1]
            base = base[:len(base) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
        else:
            target = node.module or ""
        if target.split(".")[0] != "sysid":
            return
        plain = []
        for a in node.names:
            sub = f"{target}.{a.name}"
            if sub in self.mods:          # ``from . import peaks``: the module itself
                self._add(sub, [], node.lineno)
            else:
                plain.append(a.name)
        if plain:
            self._add(target, plain, node.lineno)


def _graph():
    mods = _modules()
    edges: dict[str, dict[str, tuple]] = defaultdict(dict)
    for mod, (path, is_pkg) in mods.items():
        v = _Imports(mod, is_pkg, mods)
        v.visit(ast.parse(path.read_text(encoding="utf-8"), str(path)))
        for target, names, line, delegating in v.found:
            if delegating and _layer(target) == "plot":
                continue
            edges[mod].setdefault(target, (path.relative_to(ROOT), line, names))
    return mods, edges


MODS, EDGES = _graph()


def test_the_walk_sees_the_package():
    assert {"sysid.core", "sysid.cli", "sysid.analyses", "sysid.campaign.manifest"} <= set(MODS)
    assert sum(len(v) for v in EDGES.values()) > 100


def test_no_import_goes_against_the_flow():
    bad = []
    for mod, targets in EDGES.items():
        for target, (path, line, _) in targets.items():
            pair = (_layer(mod), _layer(target))
            if pair in FORBIDDEN or (_layer(target) == "cli" and _layer(mod) != "ground"
                                     and mod != "sysid.__main__"):
                bad.append(f"{path}:{line}: {mod} imports {target} ({pair[0]} -> {pair[1]})")
    assert not bad, "imports against DESIGN.md's flow:\n" + "\n".join(sorted(bad))


def test_nothing_but_the_entry_point_imports_the_cli():
    users = sorted(m for m, t in EDGES.items() if "sysid.cli" in t)
    assert users in ([], ["sysid.__main__"]), users


def test_no_import_circle():
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    circles: list[list[str]] = []

    def connect(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in EDGES.get(v, {}):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in sorted(MODS):
        if v not in index:
            connect(v)
    assert not circles, "import circles: " + "; ".join(" <-> ".join(c) for c in circles)


def test_no_private_name_of_another_module():
    bad = [f"{path}:{line}: {mod} imports {', '.join(n for n in names if n.startswith('_'))} "
           f"from {target}"
           for mod, targets in EDGES.items() for target, (path, line, names) in targets.items()
           if any(n.startswith("_") and not n.startswith("__") for n in names)]
    assert not bad, "\n".join(sorted(bad))


@pytest.mark.parametrize("layer", ["estimate", "fit"])
def test_estimators_never_open_files(layer):
    """Estimation and fitting never read or write files (sysid.io does)."""
    calls = {"open", "read_text", "write_text", "read_bytes", "write_bytes", "to_parquet",
             "read_parquet", "savefig", "to_csv", "read_csv"}
    bad = []
    for path in sorted((PKG / layer).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
                if name in calls:
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: {name}()")
    assert not bad, "\n".join(bad)
