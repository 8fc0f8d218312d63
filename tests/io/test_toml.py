"""The one TOML writer: tomli_w's layout by default, the model-file layout on request."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
import tomli_w

from sysid.errors import ParameterError
from sysid.io.toml import InlineTable, dumps

DOCS = [
    {},
    {"a": 1, "b": 2.5, "c": True, "s": 'quote " back \\ tab\t new\nline é'},
    {"arr": [1, 2, 3], "empty": [], "nested": [[1.0, 2.0], [3.0]], "t": {"x": 1, "u": {"v": [1]}}},
    {"runs": [{"id": "a", "ch": {"u": {"unit": "V"}}}, {"id": "b", "tags": {}}],
     "short": [{"a": 1}, {"b": 2}], "key with space": {"k-1": "v"}},
    {"only_tables": {"one": {"x": 1}, "two": {"y": [True, False]}}},
]


@pytest.mark.parametrize("doc", DOCS)
def test_default_layout_is_tomli_w_s(doc):
    text = dumps(doc)
    assert text == tomli_w.dumps(doc)
    assert tomllib.loads(text) == doc


def test_model_layout_one_matrix_row_per_line_aligned_names():
    doc = {"states": ["x", "v"], "outputs": ["y"], "A": [[0.0, 1.0], [-4.0, -0.4]],
           "B": [], "free": {"A": [[0, 0], [1, 1]]},
           "bounds": {"A[v,x]": [-math.inf, 0.0]}}
    text = dumps(doc, indent=2, inline_arrays=True, align=("states", "outputs"),
                 comments=("prior",))
    assert text == ('# prior\nstates  = ["x", "v"]\noutputs = ["y"]\n'
                    "A = [\n  [0.0, 1.0],\n  [-4.0, -0.4],\n]\nB = []\n\n[free]\n"
                    'A = [\n  [0, 0],\n  [1, 1],\n]\n\n[bounds]\n"A[v,x]" = [-inf, 0.0]\n')
    assert tomllib.loads(text) == doc


def test_inline_tables_and_nested_blank_lines():
    doc = {"name": "demo", "runs": [{"id": "r", "channels": {"u": {"unit": "V"}}, "tags": {}}],
           "analyses": [{"id": "a", "select": InlineTable(kind="dwell"),
                         "models": [InlineTable(poles=2), InlineTable(poles=3)]}]}
    text = dumps(doc, inline_arrays=True, nested_blank_lines=False)
    assert text == ('name = "demo"\n\n[[runs]]\nid = "r"\n[runs.channels.u]\nunit = "V"\n'
                    '[runs.tags]\n\n[[analyses]]\nid = "a"\nselect = { kind = "dwell" }\n'
                    "models = [{ poles = 2 }, { poles = 3 }]\n")
    assert tomllib.loads(text) == doc


def test_numpy_values_and_what_toml_cannot_hold():
    assert dumps({"a": np.float64(0.1), "m": np.eye(2, dtype=int)}, inline_arrays=True) == \
        "a = 0.1\nm = [\n    [1, 0],\n    [0, 1],\n]\n"
    with pytest.raises(ParameterError, match="cannot write NoneType None to TOML"):
        dumps({"a": None})
