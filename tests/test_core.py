"""Record and FRF: construction checks, access by name, history, hashing, views."""

from __future__ import annotations

import numpy as np
import pytest

import sysid
from sysid.core import FRF, Channel, Record
from sysid.errors import ChannelError, DataError, ParameterError


def test_access_by_name_and_shape(sine_record):
    r = sine_record
    assert r.n_samples == 1000 and r.n_channels == 2 and r.duration == 10.0
    assert r.data.flags.f_contiguous  # each channel contiguous for FFTs
    np.testing.assert_allclose(r["pos"].mean(), 0.1, atol=1e-12)
    assert r.unit("cmd") == "deg" and r.by_role("output") == ["pos"]
    with pytest.raises(ChannelError, match=r"no channel 'strain'; available: cmd, pos"):
        r["strain"]


def test_construction_errors():
    with pytest.raises(ChannelError, match="duplicate channel name 'a'"):
        Record(np.zeros((3, 2)), 10, ["a", "a"])
    with pytest.raises(DataError, match="2 data columns but 1 channel names"):
        Record(np.zeros((3, 2)), 10, ["a"])
    with pytest.raises(DataError, match="sample rate must be a positive number"):
        Record(np.zeros((3, 1)), 0, ["a"])
    with pytest.raises(ParameterError, match="invalid kind 'sweeep'.*'sweep'"):
        Record(np.zeros((3, 1)), 1, ["a"], kind="sweeep")


def test_history_and_select(sine_record):
    r2 = sine_record.select(["pos"])
    assert r2.names == ["pos"] and r2.provenance.history[-1] == {"step": "select",
                                                                "channels": ["pos"]}
    assert sine_record.provenance.history == ()  # the original is untouched


def test_content_hash_tracks_data_and_conditions(sine_record):
    h = sine_record.content_hash()
    assert h == sine_record.replace().content_hash()
    assert h != sine_record.replace(tags={"q_frac": 0.8}).content_hash()
    d = sine_record.data.copy()
    d[500, 1] += 1e-12
    assert h != sine_record.replace(data=d).content_hash()
    assert sine_record == sine_record.replace() and sine_record != sine_record.replace(data=d)


def test_update_channels_checks_roles_and_names(sine_record):
    r = sine_record.update_channels({"pos": {"unit": "rad", "rename": "theta"}})
    assert r.names == ["cmd", "theta"] and r.unit("theta") == "rad"
    with pytest.raises(ParameterError, match="role of channel 'cmd'"):
        sine_record.update_channels({"cmd": {"role": "actuator"}})
    with pytest.raises(ChannelError, match="duplicate channel name 'cmd' after renaming"):
        sine_record.update_channels({"pos": {"rename": "cmd"}})


def test_views(sine_record):
    df = sine_record.to_pandas()
    assert list(df.columns) == ["cmd", "pos"] and df.index.name == "time_s"
    assert df.index[-1] == pytest.approx(9.99) and df.attrs["tags"]["q_frac"] == 0.6
    html = sine_record._repr_html_()
    assert "<table>" in html and "pos" in html and "q_frac=0.6" in html
    assert "2 channels" in repr(sine_record)
    drawn = sine_record.plot()
    axes, lines = drawn.axes, drawn.artists
    assert len(axes) == 2 and len(lines) == 2


def test_frf_container():
    f = np.linspace(0, 10, 11)
    H = FRF(f, np.ones((2, 1, 11)) * (1 + 1j), ["u"], ["y1", "y2"], coherence=np.ones(11))
    assert H.coherence.shape == (2, 1, 11)
    np.testing.assert_array_equal(H.pair("y2"), np.full(11, 1 + 1j))
    df = H.to_pandas()
    assert len(df) == 22 and set(df.columns) >= {"freq_hz", "re", "im", "coherence"}
    with pytest.raises(DataError, match="does not match"):
        FRF(f, np.ones((1, 1, 5)), ["u"], ["y"])
    with pytest.raises(ChannelError, match="no output 'z'"):
        H.pair("z")


def test_top_level_api():
    assert sysid.read is sysid.io.read and isinstance(sysid.__version__, str)
    assert isinstance(Channel("a"), Channel)


def test_html_lists_every_channel_even_without_finite_samples():
    import warnings

    data = np.c_[np.full(5, np.nan), np.arange(5.0)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "All-NaN slice" RuntimeWarning in a notebook
        html = sysid.Record(data, 10.0, ["gap", "ramp"])._repr_html_()
    assert "<td>gap</td><td></td><td>other</td><td>-</td><td>-</td>" in html
    assert "<td>ramp</td><td></td><td>other</td><td>0</td><td>4</td>" in html
    # a Record of 0 samples is refused (issue 19): tests/test_library_input.py
