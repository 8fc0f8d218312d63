"""Grey-box model file: load/save round trip, free masks, ties, bounds, bad files."""

from __future__ import annotations

import numpy as np
import pytest

from sysid.errors import FormatError, ParameterError
from sysid.io.model import read_ss_model as load_model, write_ss_model as save_model
from sysid.models import StateSpaceModel, model_from_dict

MODEL_TOML = """
states  = ["theta", "q", "eta1", "eta1_dot"]
inputs  = ["elevator", "aileron"]
outputs = ["pitch", "strain"]
A = [[0, 1, 0, 0],
     [-25.0, -1.5, 3.0, 0],
     [0, 0, 0, 1],
     [12.0, 0, -80.0, -0.4]]
B = [[0, 0], [4.0, -1.0], [0, 0], [-6.0, 15.0]]
C = [[1, 0, 0, 0], [0, 0, 1, 0]]
D = [[0, 0], [0, 0]]
[free]
A = "nonzero"
B = "nonzero"
C = "fixed"
D = "fixed"
[bounds]
"A[q,theta]" = [-40.0, -10.0]
[ties]
B = ["aileron"]
"""


@pytest.fixture
def model_file(tmp_path):
    p = tmp_path / "wing.toml"
    p.write_text(MODEL_TOML)
    return p


def test_load_reads_names_matrices_and_masks(model_file):
    m = load_model(model_file)
    assert m.states == ["theta", "q", "eta1", "eta1_dot"]
    assert m.A[1, 0] == -25.0 and m.B[3, 1] == 15.0
    # kinematic rows (d theta/dt = q, d eta1/dt = eta1_dot) are structure, not free
    assert not m.free["A"][0].any() and not m.free["A"][2].any()
    assert m.free["A"].sum() == 6          # the non-zero entries of the two dynamic rows
    assert m.free["B"].sum() == 4
    assert not m.free["C"].any() and not m.free["D"].any()


def test_parametrisation_ties_and_bounds(model_file):
    par = load_model(model_file).parametrisation()
    # 6 A entries + 2 elevator B entries + 1 scale factor for the tied aileron column
    assert len(par) == 9
    assert "scale[B:aileron]" in par.names and "B[q,aileron]" not in par.names
    k = par.names.index("A[q,theta]")
    assert (par.lower[k], par.upper[k]) == (-40.0, -10.0)
    A, B, C, D = par.matrices(par.prior)
    m = load_model(model_file)
    np.testing.assert_array_equal(A, m.A)
    np.testing.assert_array_equal(B, m.B)
    theta = par.prior.copy()
    theta[par.names.index("scale[B:aileron]")] = 0.5
    _, B2, _, _ = par.matrices(theta)
    np.testing.assert_allclose(B2[:, 1], 0.5 * m.B[:, 1])   # whole column scaled
    np.testing.assert_array_equal(B2[:, 0], m.B[:, 0])


def test_save_load_round_trip(model_file, tmp_path):
    m = load_model(model_file)
    A = m.A.copy()
    A[[1, 3]] *= 1.1          # a fitted model: dynamic rows moved, kinematic rows kept
    m2 = m.replace(A=A)
    out = tmp_path / "fitted.toml"
    save_model(m2, out)
    back = load_model(out)
    np.testing.assert_array_equal(back.A, m2.A)
    np.testing.assert_array_equal(back.B, m2.B)
    for key in "ABCD":
        np.testing.assert_array_equal(back.free[key], m2.free[key])
    assert back.bounds == m2.bounds and back.ties == m2.ties
    assert "[free]" in out.read_text() and 'A = "nonzero"' in out.read_text()
    # a kinematic entry that is no longer exactly 1 changes what "nonzero" means:
    # the mask is then written explicitly so the file keeps the same free set
    A[0, 1] = 1.1
    save_model(m2.replace(A=A), out)
    back = load_model(out)
    np.testing.assert_array_equal(back.free["A"], m2.free["A"])


def test_free_all_fixed_and_matrix_masks():
    base = dict(states=["x", "v"], inputs=["u"], outputs=["y"], A=[[0, 1], [-4, -0.2]],
                B=[[0], [1]], C=[[1, 0]], D=[[0]])
    m = model_from_dict({**base, "free": {"A": "all", "B": "fixed"}})
    assert m.free["A"].all() and not m.free["B"].any()
    m = model_from_dict({**base, "free": {"A": [[0, 0], [1, 0]], "B": "fixed"}})
    assert m.parametrisation().names == ["A[v,x]"]


def test_with_input_appends_a_fixed_column(model_file):
    m = load_model(model_file).with_input("gust", [0, 2.0, 0, -3.0])
    assert m.inputs[-1] == "gust" and m.B.shape == (4, 3) and m.D.shape == (2, 3)
    assert not m.free["B"][:, 2].any()


@pytest.mark.parametrize("key, value, match", [
    ("A", [[0, 1], [-4, -0.2]], r"matrix A has shape 2x2, expected 4x4 \(states x states\)"),
    ("B", [[0, 0, 1]] * 4, r"matrix B has shape 4x3, expected 4x2 \(states x inputs\)"),
    ("C", [[1, 0, 0, 0]], r"matrix C has shape 1x4, expected 2x4 \(outputs x states\)"),
    ("D", [[0], [0]], r"matrix D has shape 2x1, expected 2x2"),
])
def test_inconsistent_sizes_name_the_matrix(model_file, tmp_path, key, value, match):
    import tomllib

    import tomli_w

    doc = tomllib.loads(MODEL_TOML)
    doc[key] = value
    p = tmp_path / "bad.toml"
    p.write_text(tomli_w.dumps(doc))
    with pytest.raises(ParameterError, match=match):
        load_model(p)
    with pytest.raises(ParameterError, match="bad.toml"):
        load_model(p)


def test_all_parameters_fixed_is_refused(tmp_path):
    p = tmp_path / "fixed.toml"
    p.write_text(MODEL_TOML.replace('A = "nonzero"', 'A = "fixed"')
                 .replace('B = "nonzero"', 'B = "fixed"').replace('B = ["aileron"]', "B = []")
                 .replace('"A[q,theta]" = [-40.0, -10.0]', ""))
    m = load_model(p)
    with pytest.raises(ParameterError, match=r"fixed.toml: all parameters are fixed \(free: A=fixed"):
        m.parametrisation()


@pytest.mark.parametrize("edit, exc, match", [
    (('A = "nonzero"', 'A = "some"'), ParameterError, r"free.A = 'some': expected one of"),
    (('A = "nonzero"', "A = [[1, 0], [0, 1]]"), ParameterError, r"free.A mask has shape \(2, 2\)"),
    (('"A[q,theta]"', '"A[q,eta2]"'), ParameterError, r"bounds: 'A\[q,eta2\]' is not a free"),
    (('[-40.0, -10.0]', '[-20.0, -10.0]'), ParameterError, r"prior value is -25.0"),
    (('B = ["aileron"]', 'B = ["rudder"]'), ParameterError, r"ties: B column 'rudder' is not an input"),
    (("outputs = ", "sensors = "), FormatError, r"unknown key\(s\) sensors"),
    (("[free]", "[free"), FormatError, r"not a valid TOML model file"),
])
def test_bad_model_files(tmp_path, edit, exc, match):
    p = tmp_path / "bad.toml"
    p.write_text(MODEL_TOML.replace(*edit))
    with pytest.raises(exc, match=match):
        load_model(p).parametrisation()


def test_missing_file_and_duplicate_names(tmp_path):
    with pytest.raises(FormatError, match="nope.toml: no such model file"):
        load_model(tmp_path / "nope.toml")
    with pytest.raises(ParameterError, match="duplicate states names: x"):
        StateSpaceModel(["x", "x"], ["u"], ["y"], np.eye(2), [[1], [0]], [[1, 0]], [[0]])


@pytest.mark.parametrize("doc, exc, match", [
    ({"ties": {"B": ["u", "u"]}}, ParameterError, r"ties.B lists u more than once"),
    ({"ties": {"B": "aileron"}}, ParameterError, r"ties.B must be a list of input names"),
    ({"ties": ["u"]}, FormatError, r"\[ties\] must be a table"),
    ({"bounds": [1.0, 2.0]}, FormatError, r"\[bounds\] must be a table"),
    ({"states": "x"}, FormatError, r"states must be a list of names"),
    ({"inputs": ["u", 3]}, FormatError, r"inputs must be a list of names"),
])
def test_bad_table_types_are_refused_cleanly(doc, exc, match):
    """Review of issue 6: these were accepted wrongly (a duplicated tie doubled the
    prior column; a string of states was split into letters) or raised a bare
    ValueError/TypeError (exit 1 "internal error" in the CLI)."""
    base = dict(states=["x", "v"], inputs=["u", "w"], outputs=["y"], A=[[0, 1], [-4, -0.2]],
                B=[[0, 0], [1, 2]], C=[[1, 0]], D=[[0, 0]])
    with pytest.raises(exc, match=match):
        model_from_dict({**base, **doc}, source="wing.toml")


def test_flat_mask_for_a_one_row_matrix():
    m = model_from_dict(dict(states=["x", "v"], inputs=["u"], outputs=["y"],
                             A=[[0, 1], [-4, -0.2]], B=[[0], [1]], C=[1, 0], D=[0],
                             free={"C": [0, 1]}))
    assert m.free["C"].tolist() == [[False, True]]
    assert "C[y,v]" in m.parametrisation().names
