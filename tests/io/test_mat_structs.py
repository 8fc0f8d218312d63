"""MATLAB nested structs: channels named by the struct path, time base from the field beside,
``variables=`` to pick one struct (v5 from scipy's savemat of nested dicts, v7.3 as HDF5
groups laid out as MATLAB writes them)."""

from __future__ import annotations

import numpy as np
import pytest

import sysid
from sysid.errors import DataError, FormatError, ParameterError
from sysid.io import describe, mat

FS = 200.0
N_FE, N_AL = 500, 400


def _signals():
    t = 0.5 + np.arange(N_FE) / FS
    fe = np.vstack([np.sin(2 * np.pi * 3 * t), np.cos(2 * np.pi * 7 * t)])          # 2 x N
    al = np.vstack([0.5 * np.sin(2 * np.pi * 4 * t), 0.25 * t])
    return t, fe, al


def _v5(path, *, al_len=N_AL):
    from scipy.io import savemat

    t, fe, al = _signals()
    savemat(path, {
        "Fe": {"Out": {"Acc": fe, "Time": t[None, :]}, "Material": "steel", "Mass": 1.25},
        "Al": {"Out": {"Acc": al[:, :al_len], "Time": t[None, :al_len]}},
    })


def _v73(path):
    import h5py

    t, fe, al = _signals()

    def group(parent, name, fields):
        g = parent.create_group(name)
        g.attrs["MATLAB_class"] = np.bytes_("struct")
        for k, v in fields.items():
            if isinstance(v, dict):
                group(g, k, v)
            else:
                d = g.create_dataset(k, data=np.atleast_2d(v).T)  # HDF5 holds MATLAB's transpose
                d.attrs["MATLAB_class"] = np.bytes_("double")
        return g

    with h5py.File(path, "w", userblock_size=512) as f:
        group(f, "Fe", {"Out": {"Acc": fe, "Time": t[None, :]}, "Mass": np.array([[1.25]])})
        group(f, "Al", {"Out": {"Acc": al[:, :N_AL], "Time": t[None, :N_AL]}})


@pytest.fixture(params=["v5", "v7.3"])
def nested(request, tmp_path):
    path = tmp_path / "beams.mat"
    (_v5 if request.param == "v5" else _v73)(path)
    assert mat.mat_version(path) == ("5" if request.param == "v5" else "7.3")
    return path


def test_pick_a_struct_by_name_or_path(nested):
    t, fe, al = _signals()
    for pick in ("Fe", "Fe.Out", "Fe.Out.Acc"):
        rec = sysid.read(nested, variables=pick)
        assert rec.names == ["Fe.Out.Acc_1", "Fe.Out.Acc_2"], pick
        assert rec.fs == FS and rec.t0 == pytest.approx(0.5) and rec.n_samples == N_FE
        np.testing.assert_array_equal(rec.data, fe.T)
    rec = mat.read(nested, variables="Al.Out")
    assert rec.names == ["Al.Out.Acc_1", "Al.Out.Acc_2"] and rec.n_samples == N_AL
    np.testing.assert_array_equal(rec.data, al[:, :N_AL].T)
    assert [c["name"] for c in describe(nested, variables="Al")["channels"]] == \
        ["Al.Out.Acc_1", "Al.Out.Acc_2"]


def test_structs_of_different_lengths_ask_for_a_pick(nested):
    # (v7.3 lists variables in HDF5's name order: Al first)
    with pytest.raises(DataError, match=r"beams\.mat: variable '(Al|Fe)\.Out\.Acc' has "
                                        r"(400|500) samples but the time base '(Fe|Al)\.Out\."
                                        r"Time' has (500|400); the file holds structs "
                                        r"(Fe, Al|Al, Fe): read one with variables=NAME"):
        sysid.read(nested)


def test_structs_of_one_length_read_together(tmp_path):
    _v5(tmp_path / "same.mat", al_len=N_FE)
    rec = sysid.read(tmp_path / "same.mat")
    assert rec.names == ["Fe.Out.Acc_1", "Fe.Out.Acc_2", "Al.Out.Acc_1", "Al.Out.Acc_2"]
    assert rec.fs == FS


def test_a_path_that_does_not_exist_lists_what_there_is(nested):
    with pytest.raises(FormatError, match=r"beams\.mat: no variable or struct field 'Fe\.In'; "
                                          r"the file holds ") as e:
        sysid.read(nested, variables="Fe.In")
    held = str(e.value).split("the file holds ")[1].split(", ")
    assert {"Fe", "Fe.Out", "Fe.Out.Acc", "Fe.Out.Time", "Al", "Al.Out", "Al.Out.Acc",
            "Al.Out.Time"} <= set(held)
    with pytest.raises(FormatError, match=r"no variable or struct field 'Cu'"):
        mat.read(nested, variables=["Fe", "Cu"])


def test_reader_options_are_checked(nested):
    with pytest.raises(ParameterError, match=r"beams\.mat: the mat reader has no option "
                                             r"segment \(its options: variables\)"):
        sysid.read(nested, segment=1)


def test_flat_files_read_as_before(data_dir):
    rec = sysid.read(data_dir / "mat" / "gvt_like.mat")
    assert "u" in rec.names and not any("." in n for n in rec.names)
    sim = sysid.read(data_dir / "mat" / "simulink.mat")
    assert sim.names == sysid.read(data_dir / "mat" / "simulink.mat", variables="logsout").names
