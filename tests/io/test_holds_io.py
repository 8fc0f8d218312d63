"""MAT v5 inflation checks that had no test to hold them (issue 19): the budget is
cumulative across a file's compressed variables, and a compressed element that
inflates to more than the variable it declares is refused (scipy would never see the
extra bytes, so the file would read as if they were not there)."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from scipy.io import savemat

import sysid
from sysid.errors import FormatError
from sysid.io import mat

N = 500_000          # 4 MB of float64 per variable, a few kB compressed


def _elements(raw: bytes) -> list[tuple[int, int]]:
    """(start, end) of each top-level element after the 128-byte header."""
    out, pos = [], 128
    while pos + 8 <= len(raw):
        n = struct.unpack("<I", raw[pos + 4:pos + 8])[0]
        out.append((pos, pos + 8 + n))
        pos += 8 + n
    return out


@pytest.fixture
def spy_inflated(monkeypatch):
    """Bytes zlib inflated while reading (appended per call)."""
    inflated: list[int] = []
    real = zlib.decompressobj

    class Spy:
        def __init__(self, *a, **k):
            self.d = real(*a, **k)

        def decompress(self, data, max_length=0):
            out = self.d.decompress(data, max_length)
            inflated.append(len(out))
            return out

        def __getattr__(self, name):
            return getattr(self.d, name)

    monkeypatch.setattr(zlib, "decompressobj", Spy)
    return inflated


def test_the_inflation_budget_is_cumulative_across_variables(tmp_path, monkeypatch,
                                                             spy_inflated):
    one = tmp_path / "one.mat"
    two = tmp_path / "two.mat"
    savemat(one, {"u": np.zeros((N, 1)), "fs": 100.0}, do_compression=True)
    savemat(two, {"u": np.zeros((N, 1)), "y": np.zeros((N, 1)), "fs": 100.0},
            do_compression=True)
    assert two.stat().st_size < 100_000
    # room for one variable and a half: each fits on its own, the two together do not
    monkeypatch.setattr(mat, "MAX_VARIABLE_BYTES", int(1.5 * 8 * N))
    assert sysid.read(one).n_samples == N
    spy_inflated.clear()
    with pytest.raises(FormatError, match=r"two\.mat: corrupt or truncated MAT v5 file: "
                                          r"compressed variable declares \d+ bytes, beyond the "
                                          rf"{int(1.5 * 8 * N)} this reader can hold for the "
                                          r"file's variables"):
        sysid.read(two)
    assert sum(spy_inflated) < 1.2 * 8 * N               # the second was refused from its tag


def test_a_compressed_variable_inflating_past_its_declared_size_is_refused(tmp_path):
    ok = tmp_path / "ok.mat"
    savemat(ok, {"u": np.arange(10.0), "fs": 100.0}, do_compression=True)
    raw = ok.read_bytes()
    assert sysid.read(ok).n_samples == 10
    start, end = _elements(raw)[0]
    assert struct.unpack("<I", raw[start:start + 4])[0] == 15     # miCOMPRESSED
    inner = zlib.decompress(raw[start + 8:end])
    hidden = struct.pack("<II", 9, 16) + np.array([1e300, -1e300]).tobytes()  # more data
    blob = zlib.compress(inner + hidden)
    (tmp_path / "tail.mat").write_bytes(raw[:start] + struct.pack("<II", 15, len(blob)) + blob
                                        + raw[end:])
    with pytest.raises(FormatError, match=r"tail\.mat: corrupt or truncated MAT v5 file: "
                                          r"compressed variable holds more than the \d+ bytes "
                                          r"it declares at byte \d+"):
        sysid.read(tmp_path / "tail.mat")
