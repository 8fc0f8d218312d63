"""TDMS reader: waveform channels, groups, time channels, segment checks, bad input."""

from __future__ import annotations

import struct

import numpy as np
import pytest

import sysid
from sysid.errors import ChannelError, DataError, FormatError
from sysid.io import tdms


def test_waveform_channels_over_two_segments(data_dir, truth):
    rec = sysid.read(data_dir / "tdms" / "waveform.tdms")
    t = truth.time_vector()
    assert rec.provenance.reader == "tdms"
    assert rec.names == ["force", "accel"]
    assert [c.unit for c in rec.channels] == ["N", "g"]
    assert rec.fs == 200.0 and rec.t0 == 0.0
    np.testing.assert_array_equal(rec["force"], truth.signal_u(t))
    np.testing.assert_array_equal(rec["accel"], truth.signal_y(t))


def test_group_prefix_only_where_names_collide(data_dir, truth):
    rec = tdms.read(data_dir / "tdms" / "two_groups.tdms")
    assert sorted(rec.names) == ["Tail/accel", "Wing/accel", "strain"]
    t = truth.time_vector()
    np.testing.assert_array_equal(rec["Wing/accel"], truth.signal_u(t))
    np.testing.assert_array_equal(rec["Tail/accel"], truth.signal_y(t))
    assert rec.unit("strain") == "ue"


def test_time_channel_when_no_waveform_properties(data_dir, truth):
    rec = tdms.read(data_dir / "tdms" / "time_channel.tdms")
    assert rec.names == ["pos"] and rec.unit("pos") == "deg"
    assert rec.fs == pytest.approx(200.0, rel=1e-12)
    np.testing.assert_array_equal(rec["pos"], truth.signal_u(truth.time_vector()))


def test_no_time_base_needs_fs(data_dir):
    with pytest.raises(DataError, match=r"no_rate\.tdms: no time base .* pass --fs"):
        tdms.read(data_dir / "tdms" / "no_rate.tdms")
    assert tdms.read(data_dir / "tdms" / "no_rate.tdms", fs=200.0).fs == 200.0


def test_fs_contradicting_wf_increment(data_dir):
    with pytest.raises(DataError, match=r"--fs 100 Hz contradicts the file's time base \(200 Hz\)"):
        tdms.read(data_dir / "tdms" / "waveform.tdms", fs=100.0)


@pytest.mark.parametrize("fs, t0", [(1000.0, 0.0), (2048.0, 1.5), (3.0, -2.0), (51200.0, 0.0)])
def test_write_read_round_trip(tmp_path, fs, t0):
    rng = np.random.default_rng(11)
    rec = sysid.Record(rng.normal(size=(123, 2)), fs=fs, t0=t0, id="r",
                       channels=[sysid.Channel("a b", "V"), sysid.Channel("c/d", "")])
    tdms.write(rec, tmp_path / "r.tdms")
    back = sysid.read(tmp_path / "r.tdms")
    assert back.names == ["a b", "c/d"] and [c.unit for c in back.channels] == ["V", ""]
    assert back.fs == fs and back.t0 == t0   # rate recovered exactly from 1/fs
    np.testing.assert_array_equal(back.data, rec.data)


# -- bad input -----------------------------------------------------------------


def test_channels_of_different_length(data_dir):
    with pytest.raises(DataError, match=r"channel 'A/y' has 150 samples but 'A/u' has 200"):
        tdms.read(data_dir / "tdms" / "length_mismatch.tdms")


def test_channels_of_different_increment(data_dir):
    with pytest.raises(DataError, match=r"channel 'A/y' has wf_increment 0\.0025 s but 'A/u' "
                                        r"has 0\.005 s"):
        tdms.read(data_dir / "tdms" / "increment_mismatch.tdms")


def test_nan_refused_unless_allowed(data_dir):
    with pytest.raises(DataError, match=r"nan\.tdms: channel 'u', sample 6: sample is nan"):
        tdms.read(data_dir / "tdms" / "nan.tdms")
    assert np.isnan(tdms.read(data_dir / "tdms" / "nan.tdms", allow_nan=True)["u"][5])


def test_time_channel_going_backwards(data_dir):
    with pytest.raises(DataError, match=r"time_backwards\.tdms: sample 21: time goes backwards"):
        tdms.read(data_dir / "tdms" / "time_backwards.tdms")


def test_duplicate_names_after_group_prefix(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    props = {"wf_increment": 0.01}
    with TdmsWriter(str(tmp_path / "dup.tdms")) as w:
        w.write_segment([ChannelObject("a", "b", np.ones(4), props),
                         ChannelObject("x", "b", np.ones(4), props),
                         ChannelObject("y", "a/b", np.ones(4), props)])
    with pytest.raises(ChannelError, match=r"dup\.tdms: duplicate channel name 'a/b'"):
        tdms.read(tmp_path / "dup.tdms")


def test_truncated_file_is_refused_not_shortened(data_dir):
    with pytest.raises(FormatError, match=r"truncated\.tdms: truncated TDMS file: the segment "
                                          r"at byte \d+ needs 100 more bytes"):
        tdms.read(data_dir / "tdms" / "truncated.tdms")


def test_segment_never_closed(data_dir, tmp_path):
    raw = bytearray((data_dir / "tdms" / "waveform.tdms").read_bytes())
    second = 28 + struct.unpack("<Q", raw[12:20])[0]
    raw[second + 12:second + 20] = b"\xff" * 8   # what LabVIEW leaves when it crashes
    (tmp_path / "open.tdms").write_bytes(bytes(raw))
    with pytest.raises(FormatError, match=rf"open\.tdms: truncated TDMS file: the segment at "
                                          rf"byte {second} was never closed"):
        tdms.read(tmp_path / "open.tdms")


def test_garbage_and_empty(data_dir, tmp_path):
    with pytest.raises(FormatError, match=r"garbage\.tdms: (corrupt|truncated)"):
        tdms.read(data_dir / "tdms" / "garbage.tdms")
    (tmp_path / "g.tdms").write_bytes(b"not a tdms file at all")
    with pytest.raises(FormatError, match=r"g\.tdms: not a TDMS file"):
        tdms.read(tmp_path / "g.tdms")
    (tmp_path / "e.tdms").write_bytes(b"")
    with pytest.raises(FormatError, match=r"e\.tdms: file is empty"):
        tdms.read(tmp_path / "e.tdms")


def test_is_format(data_dir, tmp_path):
    assert tdms.is_format(data_dir / "tdms" / "waveform.tdms")
    assert not tdms.is_format(data_dir / "mat" / "gvt_like.mat")
    assert not tdms.is_format(tmp_path)


@pytest.mark.parametrize("rate, ok", [(200.0, True), (250.0, False)])
def test_time_channel_beside_waveforms_must_agree(tmp_path, truth, rate, ok):
    from nptdms import ChannelObject, TdmsWriter

    t = np.arange(truth.N) / rate
    u = truth.signal_u(truth.time_vector())
    with TdmsWriter(str(tmp_path / "mix.tdms")) as w:
        w.write_segment([ChannelObject("Log", "time", t),
                         ChannelObject("Log", "u", u, properties={"wf_increment": 1 / 200})])
    if ok:
        rec = tdms.read(tmp_path / "mix.tdms")
        assert rec.names == ["u"] and rec.fs == 200.0
    else:
        with pytest.raises(DataError, match=r"time channel 'Log/time' \(250 Hz from 0 s\) "
                                            r"contradicts the wf_increment"):
            tdms.read(tmp_path / "mix.tdms")


# -- segment bookkeeping (issue 11) ----------------------------------------------------------


def _three_channels(path, n=300) -> bytes:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    with TdmsWriter(str(path)) as w:
        w.write_segment([RootObject(), GroupObject("g")] + [
            ChannelObject("g", name, np.arange(n, dtype=float) * k,
                          properties={"wf_increment": 0.01})
            for k, name in enumerate(["a", "b", "c"], start=1)])
    return path.read_bytes()


def test_damaged_value_count_does_not_merge_channels(tmp_path):
    raw = bytearray(_three_channels(tmp_path / "ok.tdms"))
    assert sysid.read(tmp_path / "ok.tdms").names == ["a", "b", "c"]
    # raw data index after the first channel's path: length, data type, dimension, count
    at = raw.index(b"/'g'/'a'") + len(b"/'g'/'a'") + 12
    assert struct.unpack("<Q", raw[at:at + 8]) == (300,)
    raw[at + 2] = 0x01                       # one byte: 300 values become 65836
    (tmp_path / "bad.tdms").write_bytes(bytes(raw))
    with pytest.raises(FormatError, match=r"bad\.tdms: corrupt TDMS file: the segment at byte 0 "
                                          r"holds 7200 bytes of data, not a whole number of the "
                                          r"chunks its channel metadata declares"):
        sysid.read(tmp_path / "bad.tdms")


def test_channel_left_without_samples_in_its_group_is_refused(tmp_path):
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    with TdmsWriter(str(tmp_path / "empty.tdms")) as w:
        w.write_segment([RootObject(), GroupObject("g"),
                         ChannelObject("g", "a", np.arange(10.0), properties={"wf_increment": 0.1}),
                         ChannelObject("g", "b", np.zeros(0), properties={"wf_increment": 0.1})])
    with pytest.raises(FormatError, match=r"empty\.tdms: corrupt TDMS file: channel g/b has no "
                                          r"samples but g/a in the same group has 10"):
        sysid.read(tmp_path / "empty.tdms")
