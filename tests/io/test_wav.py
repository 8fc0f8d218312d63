"""WAV files of sound-card acquisition: scipy's sample types, channel names, bad input."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from scipy.io import wavfile

import sysid
from sysid.errors import DataError, FormatError
from sysid.io import detect_format, wav

RATE = 48000


def _counts(n=480, ch=2, dtype=np.int16):
    k = np.arange(n)[:, None]
    amp = np.iinfo(dtype).max // 2 if np.dtype(dtype).kind in "iu" else 0.5
    x = amp * np.sin(2 * np.pi * 1000.0 * k / RATE + np.arange(ch))
    return x.astype(dtype)


@pytest.mark.parametrize("dtype", [np.int16, np.int32, np.float32, np.float64])
def test_scipy_files_of_each_sample_type(tmp_path, dtype):
    x = _counts(dtype=dtype)
    p = tmp_path / "rig.wav"
    wavfile.write(p, RATE, x)
    assert detect_format(p) == "wav"
    rec = sysid.read(p)
    assert rec.fs == 48000.0 and rec.t0 == 0.0 and rec.n_samples == 480
    assert rec.names == ["ch_1", "ch_2"] and rec.provenance.reader == "wav"
    np.testing.assert_array_equal(rec.data, x.astype(np.float64))   # counts, not rescaled
    assert rec.id == "rig"


def test_mono_8_bit_is_signed_and_names_from_name(tmp_path):
    x = np.array([0, 128, 255, 127], dtype=np.uint8)
    wavfile.write(tmp_path / "mono.wav", 8000, x)
    rec = wav.read(tmp_path / "mono.wav")
    assert rec.names == ["ch_1"]
    np.testing.assert_array_equal(rec["ch_1"], [-128, 0, 127, -1])
    wavfile.write(tmp_path / "four.wav", RATE, _counts(ch=4))
    assert wav.read(tmp_path / "four.wav", name="mic").names == ["mic_1", "mic_2", "mic_3",
                                                                 "mic_4"]


def test_own_writer_keeps_names_units_t0(tmp_path):
    t = 0.125 + np.arange(256) / 1024.0
    rec = sysid.Record(np.c_[np.sin(t), 1e-3 * t], fs=1024.0, t0=0.125, id="run 7",
                       channels=[sysid.Channel("force", "N"), sysid.Channel("acc", "m/s^2")])
    wav.write(rec, tmp_path / "w64.wav")
    back = sysid.read(tmp_path / "w64.wav")
    assert back.names == ["force", "acc"] and [c.unit for c in back.channels] == ["N", "m/s^2"]
    assert back.fs == 1024.0 and back.t0 == 0.125 and back.id == "run 7"
    np.testing.assert_array_equal(back.data, rec.data)
    # float32: what audio tools read; still named
    wav.write(rec, tmp_path / "w32.wav", dtype="float32")
    rate, raw = wavfile.read(tmp_path / "w32.wav")
    assert rate == 1024 and raw.dtype == np.float32 and raw.shape == (256, 2)
    np.testing.assert_allclose(sysid.read(tmp_path / "w32.wav").data, rec.data, rtol=1e-7)


def test_integer_writer_takes_counts_only(tmp_path):
    counts = sysid.Record(_counts().astype(float), fs=RATE, channels=["a", "b"])
    wav.write(counts, tmp_path / "c.wav", dtype="int16")
    assert wavfile.read(tmp_path / "c.wav")[1].dtype == np.int16
    np.testing.assert_array_equal(sysid.read(tmp_path / "c.wav").data, counts.data)
    volts = sysid.Record(np.full((4, 1), 0.5), fs=RATE, channels=["v"])
    with pytest.raises(DataError, match=r"v\.wav: channel 'v', sample 1: 0\.5 is not an int16 "
                                        r"count"):
        wav.write(volts, tmp_path / "v.wav", dtype="int16")
    assert not (tmp_path / "v.wav").exists()
    with pytest.raises(DataError, match=r"r\.wav: sample rate 100\.5 Hz is not a whole number"):
        wav.write(sysid.Record(np.zeros((4, 1)), fs=100.5, channels=["v"]), tmp_path / "r.wav")


def test_fs_is_checked_against_the_header(tmp_path):
    wavfile.write(tmp_path / "a.wav", RATE, _counts())
    assert wav.read(tmp_path / "a.wav", fs=48000).fs == 48000.0
    with pytest.raises(DataError, match=r"a\.wav: --fs 44100 Hz contradicts"):
        wav.read(tmp_path / "a.wav", fs=44100)


# -- bad input -------------------------------------------------------------------------


def test_truncated(tmp_path):
    wavfile.write(tmp_path / "full.wav", RATE, _counts())
    raw = (tmp_path / "full.wav").read_bytes()
    (tmp_path / "cut.wav").write_bytes(raw[:600])
    with pytest.raises(FormatError, match=r"cut\.wav: truncated WAV file: the RIFF header "
                                          r"declares 1964 bytes but the file has 600"):
        sysid.read(tmp_path / "cut.wav")
    # a recorder that died: sizes patched to the bytes there are, half a frame at the end
    odd = bytearray(raw[:601])
    odd[4:8] = struct.pack("<I", 601 - 8)
    odd[40:44] = struct.pack("<I", 601 - 44)
    (tmp_path / "odd.wav").write_bytes(bytes(odd))
    with pytest.raises(FormatError, match=r"odd\.wav: truncated WAV file: the data chunk at "
                                          r"byte 36 holds 557 bytes, not a whole number of "
                                          r"4-byte frames"):
        sysid.read(tmp_path / "odd.wav")


def test_no_data(tmp_path):
    wavfile.write(tmp_path / "empty.wav", RATE, np.zeros((0, 2), dtype=np.int16))
    with pytest.raises(FormatError, match=r"empty\.wav: no data: the data chunk at byte 36 "
                                          r"holds no samples"):
        sysid.read(tmp_path / "empty.wav")
    raw = (tmp_path / "empty.wav").read_bytes()[:36]
    (tmp_path / "fmt_only.wav").write_bytes(raw[:4] + struct.pack("<I", 28) + raw[8:])
    with pytest.raises(FormatError, match=r"fmt_only\.wav: no data: the WAV file has no data "
                                          r"chunk"):
        sysid.read(tmp_path / "fmt_only.wav")


def test_damaged_metadata_is_an_error_not_renamed_channels(tmp_path):
    rec = sysid.Record(np.zeros((8, 2)), fs=100.0, channels=["force", "acc"])
    wav.write(rec, tmp_path / "m.wav")
    raw = (tmp_path / "m.wav").read_bytes()
    bad = raw.replace(b"LIST", b"LIXT")
    (tmp_path / "bad.wav").write_bytes(bad)
    with pytest.raises(FormatError, match=r"bad\.wav: damaged WAV file: sysid metadata"):
        sysid.read(tmp_path / "bad.wav")
