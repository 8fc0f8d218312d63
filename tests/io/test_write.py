"""sysid.io's format table: io.write by type and extension; read_frf, read_spectrum, read_model."""

from __future__ import annotations

import ast
import pathlib

import numpy as np
import pandas as pd
import pytest

import sysid
import sysid.estimate
from sysid.core import FRF, Spectrum
from sysid.errors import FormatError, ParameterError
from sysid.models import StateSpaceModel, TFModel

ROOT = pathlib.Path(sysid.__file__).resolve().parent


@pytest.fixture()
def frf():
    f = np.linspace(0.5, 20.0, 40)
    h = np.stack([1.0 / (1.0 + 1j * f / 5.0), 2.0 / (1.0 + 1j * f / 8.0)])[:, None, :]
    return FRF(f, h, inputs=["cmd"], outputs=["pos", "acc"], coherence=np.full((2, 1, 40), 0.9),
               estimator="H2", input_units=["deg"], output_units=["deg", "m/s^2"],
               params={"nperseg": 512, "n_averages": 8},
               provenance=sysid.Provenance("run.csv", "ab" * 32, "csv", ({"step": "frf"},)))


@pytest.fixture()
def spectrum():
    f = np.linspace(0.0, 50.0, 101)
    return Spectrum(f, np.vstack([1.0 / (1 + f), np.exp(-f / 10)]), ["a", "b"], ["N", "m"],
                    params={"n_averages": 12, "window": "hann"},
                    provenance=sysid.Provenance("gust.csv", "cd" * 32, "csv"))


def _model():
    return StateSpaceModel(["x", "v"], ["u"], ["y"], A=[[0.0, 1.0], [-4.0, -0.4]],
                           B=[[0.0], [1.0]], C=[[1.0, 0.0]], D=[[0.0]], name="sdof")


@pytest.mark.parametrize("ext", [".parquet", ".csv", ".uff"])
def test_frf_round_trips_through_write_and_read_frf(frf, tmp_path, ext):
    path = sysid.io.write(frf, tmp_path / f"h{ext}")
    back = sysid.io.read_frf(path)
    assert back.inputs == ["cmd"] and back.outputs == ["pos", "acc"]
    np.testing.assert_allclose(back.freq, frf.freq, rtol=1e-6)
    np.testing.assert_allclose(back.data, frf.data, rtol=1e-6)
    if ext == ".parquet":   # the table carries everything, exactly
        np.testing.assert_array_equal(back.data, frf.data)
        assert back.estimator == "H2" and back.output_units == ["deg", "m/s^2"]
        assert back.params["nperseg"] == 512 and back.provenance.history == ({"step": "frf"},)
    if ext == ".csv":
        np.testing.assert_array_equal(back.coherence, frf.coherence)


@pytest.mark.parametrize("ext", [".parquet", ".csv"])
def test_spectrum_round_trips_through_write_and_read_spectrum(spectrum, tmp_path, ext):
    back = sysid.io.read_spectrum(sysid.io.write(spectrum, tmp_path / f"p{ext}"))
    assert back.channels == ["a", "b"]
    np.testing.assert_array_equal(back.freq, spectrum.freq)
    np.testing.assert_array_equal(back.psd, spectrum.psd)
    if ext == ".parquet":
        assert back.units == ["N", "m"] and back.params["n_averages"] == 12
        assert back.provenance.sha256 == "cd" * 32


def test_models_are_written_by_type_and_read_back_by_kind(tmp_path):
    m = _model()
    sysid.io.write(m, tmp_path / "m.toml")
    back = sysid.io.read_model(tmp_path / "m.toml")
    assert isinstance(back, StateSpaceModel) and back.name == "sdof"
    np.testing.assert_array_equal(back.A, m.A)
    tf = TFModel(num=np.array([4.0]), den=np.array([1.0, 0.4, 4.0]), num_std=np.zeros(1),
                 den_std=np.zeros(3), input="u", output="y")
    for ext in (".toml", ".json"):
        sysid.io.write(tf, tmp_path / f"tf{ext}")
        got = sysid.io.read_model(tmp_path / f"tf{ext}")
        assert isinstance(got, TFModel)
        np.testing.assert_array_equal(got.den, tf.den)
    with pytest.raises(ParameterError, match=r"m\.json: grey-box model files end in \.toml"):
        sysid.io.write(m, tmp_path / "m.json")


def test_a_result_is_written_as_its_table(tmp_path):
    rec = sysid.Record(np.random.default_rng(0).standard_normal((4096, 1)), 100.0, ["y"])
    res = sysid.estimate.psd_peaks(rec, "y", count=2)
    sysid.io.write(res, tmp_path / "peaks.csv")
    assert len(pd.read_csv(tmp_path / "peaks.csv")) == len(res.to_pandas())


def test_what_io_cannot_write_is_refused_by_name(frf, spectrum, tmp_path):
    with pytest.raises(ParameterError, match="invalid FRF file extension '.xlsx'"):
        sysid.io.write(frf, tmp_path / "h.xlsx")
    with pytest.raises(ParameterError, match="invalid spectrum file extension '.uff'"):
        sysid.io.write(spectrum, tmp_path / "p.uff")
    with pytest.raises(ParameterError, match=r"x\.parquet: cannot write 'object'"):
        sysid.io.write(object(), tmp_path / "x.parquet")
    with pytest.raises(ParameterError, match="model needs a TFEstimate or TFModel, got dict"):
        sysid.io.write({}, tmp_path / "m.toml")
    assert not list(tmp_path.iterdir())        # nothing partial left behind


def test_readers_refuse_files_of_another_kind(frf, spectrum, tmp_path):
    sysid.io.write(spectrum, tmp_path / "p.parquet")
    with pytest.raises(FormatError, match=r"p\.parquet: no sysid FRF metadata"):
        sysid.io.read_frf(tmp_path / "p.parquet")
    sysid.io.write(frf, tmp_path / "h.parquet")
    with pytest.raises(FormatError, match=r"h\.parquet: no sysid spectrum metadata"):
        sysid.io.read_spectrum(tmp_path / "h.parquet")
    sysid.io.write(spectrum, tmp_path / "p.csv")
    with pytest.raises(FormatError, match=r"p\.csv: not an FRF table \(no column output"):
        sysid.io.read_frf(tmp_path / "p.csv")


def test_core_objects_estimators_and_fits_open_no_files():
    """DESIGN.md: core objects, estimation and fitting hand their data to sysid.io."""
    calls = {"open", "read_text", "write_text", "read_bytes", "write_bytes", "to_parquet",
             "to_csv", "savefig", "write_table", "atomic_path"}
    paths = [ROOT / "core.py", ROOT / "models.py", ROOT / "goodness.py",
             *sorted((ROOT / "estimate").glob("*.py")), *sorted((ROOT / "fit").glob("*.py"))]
    found = []
    for p in paths:
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
                if name in calls:
                    found.append(f"{p.relative_to(ROOT)}:{node.lineno} {name}")
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                mods = ([a.name for a in node.names] if isinstance(node, ast.Import)
                        else [node.module or ""])
                found += [f"{p.relative_to(ROOT)}:{node.lineno} import {m}" for m in mods
                          if m in ("tomllib", "tomli_w", "pyarrow.parquet") or m.startswith("io")
                          and node.level]
    assert found == []
