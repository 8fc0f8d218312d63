"""Fuzzing the manifest (issue 19): a few hundred mutants of the demo manifest
end in a loaded campaign or one clear error, never an internal error.

The mutants are deterministic (a fixed seed). Most are only loaded
(``sysid.campaign.load`` is fast); a small sample of mutants of a tiny
campaign goes through ``sysid run --no-report --json``, where exit 0, exit 2
with one ``error:`` line, or exit 1 for an analysis that failed on its data
are the only outcomes allowed.
"""

from __future__ import annotations

import copy
import json
import os
import random
import shutil
import tomllib
from pathlib import Path

import pytest
import tomli_w
from click.testing import CliRunner

from sysid import campaign
from sysid.campaign.planner import plan
from sysid.cli import cli
from sysid.errors import SysidError

from .conftest import make_campaign

SEED = 19
N_LOAD = 300
N_RUN = 12

#: Values a careless or hostile manifest may hold where something else was meant.
EDGE = ["", " ", ".", "..", "../../R", "/tmp/abs", "a/b", "a\x00b", "a\nb", "\u202eevil",
        "é" * 150, "x" * 300, "x" * 20_000, "bogus", "nan", "inf", "-1", "catalog",
        0, 1, -1, 2**31, 2**40, 2**63 - 1, -(2**63), 0.0, -0.0, 1e-12, 1e12, 1e308,
        float("nan"), float("inf"), float("-inf"), True, False,
        [], [0], ["x"], [[1, 2], [3]], [1.0, "a"], {}, {"a": 1}, {"a": {"b": {"c": []}}}]


def _nodes(doc, path=()):
    """Every (path, value) in a nested TOML document."""
    yield path, doc
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _nodes(v, path + (k,))
    elif isinstance(doc, list):
        for k, v in enumerate(doc):
            yield from _nodes(v, path + (k,))


def _parent(doc, path):
    for p in path[:-1]:
        doc = doc[p]
    return doc


def _retype(v, rng):
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int, float)):
        return rng.choice([str(v), [v], {"value": v}, bool(v)])
    if isinstance(v, str):
        return rng.choice([len(v), [v], {"name": v}, 1.5])
    if isinstance(v, list):
        return rng.choice([v[0] if v else "", {"items": v}, str(v)])
    if isinstance(v, dict):
        return rng.choice([list(v), str(v), list(v.values())])
    return v


def mutate(doc: dict, rng: random.Random) -> dict:
    """One to three random edits of a copy of ``doc``."""
    doc = copy.deepcopy(doc)
    for _ in range(rng.randint(1, 3)):
        nodes = [(p, v) for p, v in _nodes(doc) if p]
        # the analyses and the top level are where the interesting keys are
        focus = [n for n in nodes if n[0][0] != "runs" or rng.random() < 0.2]
        path, value = rng.choice(focus or nodes)
        parent, last = _parent(doc, path), path[-1]
        op = rng.choice(["drop", "duplicate", "retype", "edge", "edge", "edge", "shuffle",
                         "rename"])
        if op == "drop":
            del parent[last]
        elif op == "duplicate" and isinstance(parent, list):
            parent.insert(last, copy.deepcopy(value))
        elif op == "duplicate" and isinstance(parent, dict):
            parent[f"{last}_2"] = copy.deepcopy(value)
        elif op == "retype":
            parent[last] = _retype(value, rng)
        elif op == "shuffle" and isinstance(doc.get("analyses"), list):
            rng.shuffle(doc["analyses"])
        elif op == "rename" and isinstance(parent, dict):
            other = rng.choice(["of", "type", "id", "name", "window", "resolution", "nperseg",
                                "band", "runs", "select", "description", "file"])
            parent[other] = parent.pop(last)
        else:
            parent[last] = copy.deepcopy(rng.choice(EDGE))
    return doc


def _mutants(doc, n, seed):
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        m = mutate(doc, rng)
        try:
            out.append(tomli_w.dumps(m))
        except (TypeError, ValueError):  # not representable in TOML: not a manifest
            continue
    return out


def _linked_copy(src: Path, dst: Path) -> Path:
    """The demo campaign's folder without copying its raw data (hard links); the
    manifest is a copy, since the test rewrites it (through a link it would rewrite
    the shared demo's own manifest for every later test)."""
    def link(a, b):
        if Path(a).name == "campaign.toml":
            return shutil.copy2(a, b)
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    shutil.copytree(src, dst, copy_function=link)
    return dst


def load_outcome(manifest: Path) -> str:
    """``"ok"``, ``"error"`` (a one-line SysidError/OSError) or ``"internal ..."``."""
    try:
        camp = campaign.load(manifest)
        # what follows the load without reading data: the plan, the report folder
        plan(camp, {r.id: {"id": r.id} for r in camp.runs})
        report = (manifest.parent / "reports" / camp.name).resolve()
        if report.parent != (manifest.parent / "reports").resolve() or "\n" in camp.name:
            return f"internal report folder {str(report)[:80]!r} for name {camp.name[:40]!r}"
    except (SysidError, OSError) as exc:
        msg = str(exc).strip()
        return "error" if msg else f"internal {type(exc).__name__} with no message"
    except Exception as exc:  # noqa: BLE001 - what the test is looking for
        return f"internal {type(exc).__name__}: {str(exc)[:120]}"
    return "ok"


def test_mutated_demo_manifests_load_or_give_one_clear_error(demo_folder, tmp_path):
    folder = _linked_copy(demo_folder, tmp_path / "demo")
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    outcomes: dict[str, int] = {}
    internal = []
    for k, text in enumerate(_mutants(doc, N_LOAD, SEED)):
        manifest = folder / "campaign.toml"
        manifest.write_text(text, encoding="utf-8")
        out = load_outcome(manifest)
        kind = out.split()[0]
        outcomes[kind] = outcomes.get(kind, 0) + 1
        if kind == "internal":
            internal.append((k, out))
    assert outcomes.get("ok", 0) > 10 and outcomes.get("error", 0) > 100, outcomes
    assert not internal, f"{len(internal)} internal errors of {N_LOAD}: {internal[:10]}"


TINY = [
    {"id": "dwell-damping", "type": "logdec", "select": {"kind": "dwell"},
     "channel": "strain", "start": 16.0, "band": [0.8, 2.5]},
    {"id": "damping-trend", "type": "trends", "of": "dwell-damping", "quantity": "zeta",
     "against": "q_frac"},
    {"id": "strain-psd", "type": "psd", "runs": ["dwell-q00"], "channel": "strain",
     "resolution": 0.05, "window": "hann"},
]


def _failed(stdout: str) -> int:
    """The ``failed`` count of ``sysid run --json`` (0 when stdout is not its object)."""
    try:
        return int(json.loads(stdout)["failed"])
    except (ValueError, KeyError, TypeError):
        return 0


def test_mutated_tiny_campaigns_run_or_give_one_clear_error(demo_folder, tmp_path):
    folder = make_campaign(demo_folder, tmp_path, analyses=TINY,
                           runs=["dwell-q00", "dwell-q04"])
    doc = tomllib.loads((folder / "campaign.toml").read_text())
    bad = []
    for k, text in enumerate(_mutants(doc, N_RUN, SEED + 1)):
        (folder / "campaign.toml").write_text(text, encoding="utf-8")
        res = CliRunner().invoke(cli, ["run", str(folder), "--no-report", "--json"])
        err = res.stderr
        fine = (res.exit_code == 0
                or (res.exit_code == 2 and err.startswith("error: ") and err.count("\n") == 1)
                or (res.exit_code == 1 and _failed(res.stdout) > 0))
        if not fine or "internal error" in err or "Traceback" in err:
            bad.append((k, res.exit_code, err[:200]))
    assert not bad, bad
