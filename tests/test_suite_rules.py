"""Rules the test suite keeps (issue 19): reproducible Hypothesis runs in CI, no skipped
sysid module, no timings in tests (they are benchmark figures, ``tests/benchmarks/``)."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

from hypothesis import settings

TESTS = Path(__file__).resolve().parent
#: The only modules a test may skip without: optional extras of the package.
OPTIONAL = {"distributed", "dask"}


def _sources():
    for p in sorted(TESTS.rglob("*.py")):
        if "benchmarks" not in p.relative_to(TESTS).parts:
            yield p, ast.parse(p.read_text(encoding="utf-8"), filename=str(p))


def _calls(tree, name: str):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            if (isinstance(f, ast.Attribute) and f.attr == name) or \
                    (isinstance(f, ast.Name) and f.id == name):
                yield node


def test_importorskip_is_only_for_optional_extras():
    # a sysid module (a reader, the demo) that fails to import is a failure, not a skip
    bad = []
    for path, tree in _sources():
        for call in _calls(tree, "importorskip"):
            arg = call.args[0] if call.args else None
            mod = arg.value if isinstance(arg, ast.Constant) else None
            if mod is None or mod.split(".")[0] not in OPTIONAL:
                bad.append(f"{path.relative_to(TESTS)}:{call.lineno}: importorskip({mod!r})")
    assert not bad, bad


def test_no_test_times_itself():
    # a time limit fails on a loaded machine; time it in tests/benchmarks/ instead
    bad = [f"{path.relative_to(TESTS)}:{call.lineno}"
           for path, tree in _sources() for call in _calls(tree, "perf_counter")]
    assert not bad, bad


def test_hypothesis_in_ci_is_derandomized():
    code = ("import importlib.util, sys; "
            "spec = importlib.util.spec_from_file_location('conftest', sys.argv[1]); "
            "spec.loader.exec_module(importlib.util.module_from_spec(spec)); "
            "from hypothesis import settings; s = settings.default; "
            "print(s.derandomize, s.database is None, s.deadline)")
    local = {k: v for k, v in os.environ.items() if k not in ("HYPOTHESIS_PROFILE", "CI")}
    out = {}
    for name, env in (("ci", dict(local, CI="true")), ("local", local),
                      ("as in ci", dict(local, HYPOTHESIS_PROFILE="ci"))):
        r = subprocess.run([sys.executable, "-c", code, str(TESTS / "conftest.py")],
                           capture_output=True, text=True, cwd=TESTS, env=env)
        assert r.returncode == 0, r.stderr
        out[name] = r.stdout.split()
    assert out["ci"] == ["True", "True", "None"]                 # the same examples each run
    assert out["local"][0] == "False"                            # locally: a random search
    assert out["as in ci"] == out["ci"]                          # ... or CI's, to reproduce
    if os.environ.get("CI") == "true":
        assert settings.default.derandomize
