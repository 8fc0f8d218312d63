"""MAT v5 zlib bombs: a compressed variable is weighed against what the file can hold (issue 19)."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import textwrap
import zlib

import numpy as np
import pytest

import sysid
from sysid.errors import FormatError
from sysid.io import mat

_ADLER_MOD = 65521


def _matrix(name: bytes, n: int) -> tuple[bytes, int]:
    """Head of a miMATRIX element of ``n`` x 1 doubles (its data follows) and its data bytes."""
    assert len(name) <= 4
    body = (struct.pack("<IIII", 6, 8, 6, 0)                    # array flags: double
            + struct.pack("<IIii", 5, 8, n, 1)                  # dimensions n x 1
            + struct.pack("<I", (len(name) << 16) | 1) + name.ljust(4, b"\0")
            + struct.pack("<II", 9, 8 * n))                     # miDOUBLE, then the data
    return struct.pack("<II", 14, len(body) + 8 * n) + body, 8 * n


def _zlib_of_zeros(prefix: bytes, n_zeros: int, suffix: bytes = b"") -> bytes:
    """zlib stream of ``prefix``, ``n_zeros`` zero bytes and ``suffix``, built without ever
    holding the zeros: one fully flushed deflate block of 1 MiB of zeros, repeated."""
    chunk = 1 << 20
    q, r = divmod(n_zeros, chunk)
    head = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = zlib.compressobj(9, zlib.DEFLATED, -15)
    tail = zlib.compressobj(9, zlib.DEFLATED, -15)
    parts = [b"\x78\xda", head.compress(prefix) + head.flush(zlib.Z_FULL_FLUSH),
             (block.compress(bytes(chunk)) + block.flush(zlib.Z_FULL_FLUSH)) * q,
             tail.compress(bytes(r) + suffix) + tail.flush()]
    adler = zlib.adler32(prefix)
    a, b = adler & 0xFFFF, adler >> 16
    b = (b + n_zeros * a) % _ADLER_MOD                          # zeros leave a as it is
    adler = zlib.adler32(suffix, (b << 16) | a)
    return b"".join(parts) + struct.pack(">I", adler)


def _mat_file(*variables: bytes) -> bytes:
    header = b"MATLAB 5.0 MAT-file, written by a sysid test".ljust(116, b" ")
    out = [header + b"\0" * 8 + struct.pack("<H", 0x0100) + b"IM"]
    for blob in variables:
        out.append(struct.pack("<II", 15, len(blob)) + blob)
    return b"".join(out)


def _zero_variable(name: bytes, n: int, trailing: bytes = b"") -> bytes:
    head, nbytes = _matrix(name, n)
    return _zlib_of_zeros(head, nbytes, trailing)


def _info_refused(path, what: str) -> tuple[dict, str]:
    """``sysid info PATH`` in a measured child: exit 2 with one ``error:`` line; its peak RSS."""
    run = subprocess.run([sys.executable, "-c", _MEASURE, sys.executable, "-c", _INFO,
                          str(path)], capture_output=True, text=True, check=True)
    out = json.loads(run.stdout)
    print(f"{what}; peak RSS {out['peak_rss'] / 2**20:.0f} MiB, {out['seconds']:.2f} s")
    assert out["rc"] == 2, out["stderr"]
    lines = out["stderr"].splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), out["stderr"]
    return out, lines[0]


def test_the_bomb_builder_makes_a_file_scipy_reads(tmp_path):
    fs = _zlib_of_zeros(_matrix(b"fs", 1)[0], 0, struct.pack("<d", 100.0))
    (tmp_path / "z.mat").write_bytes(_mat_file(_zero_variable(b"u", 1000), fs))
    rec = sysid.read(tmp_path / "z.mat")
    assert rec.fs == 100.0 and rec.names == ["u"] and rec.n_samples == 1000
    assert not np.any(rec["u"])


_MEASURE = textwrap.dedent("""
    import json, resource, subprocess, sys, time
    start = time.monotonic()
    p = subprocess.run(sys.argv[1:], capture_output=True, text=True)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    print(json.dumps({"rc": p.returncode, "stderr": p.stderr, "stdout": p.stdout,
                      "peak_rss": peak, "seconds": time.monotonic() - start}))
""")

# the command as a machine with 64 GiB free would run it; the address-space limit only keeps
# a regression from making this machine notice
_INFO = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
    from sysid.io import mat
    mat._memory_budget = lambda: 64 << 30
    from sysid.cli import main
    sys.argv = ["sysid", "info", sys.argv[1]]
    main()
""")


def test_a_3_gb_bomb_is_refused_from_its_tag_whatever_the_free_memory(tmp_path):
    n = 3_000_000_000 // 8
    path = tmp_path / "bomb.mat"
    path.write_bytes(_mat_file(_zero_variable(b"u", n)))
    size = path.stat().st_size
    assert size < 4_000_000                                     # ~3 MB declaring 3 GB
    out, line = _info_refused(path, f"bomb: {size} bytes declaring {8 * n} bytes")
    assert "bomb.mat: corrupt or truncated MAT v5 file: compressed variable declares " \
           f"{8 * n + 56} bytes" in line
    assert f"more than a file of {size} bytes plausibly holds" in line
    assert out["peak_rss"] < 1 << 30                            # memory is behaviour: < 1 GiB


def test_the_inflation_budget_is_cumulative_across_variables(tmp_path, monkeypatch):
    monkeypatch.setattr(mat, "INFLATION_FLOOR_BYTES", 16 << 20)
    ten_mib = (10 << 20) // 8
    path = tmp_path / "two.mat"
    path.write_bytes(_mat_file(_zero_variable(b"a", ten_mib), _zero_variable(b"b", ten_mib)))
    assert path.stat().st_size * mat.MAX_INFLATION_RATIO < 16 << 20
    one = tmp_path / "one.mat"
    one.write_bytes(_mat_file(_zero_variable(b"a", ten_mib)))
    with pytest.raises(sysid.errors.DataError, match="no sample rate"):
        sysid.read(one)                                         # one alone is within the budget
    with pytest.raises(FormatError, match=r"two\.mat: .*compressed variable declares 10485816 "
                                          r"bytes \(20971632 for the file's variables so far\), "
                                          r"more than a file of \d+ bytes plausibly holds"):
        sysid.read(path)


@pytest.mark.parametrize("trailing", [bytes(1000), b"\1" + bytes(7)])
def test_inflated_bytes_past_the_declared_end_are_refused(tmp_path, trailing):
    path = tmp_path / "tail.mat"
    path.write_bytes(_mat_file(_zero_variable(b"u", 100, trailing)))
    with pytest.raises(FormatError, match=r"tail\.mat: .*compressed variable holds more than "
                                          r"the 856 bytes it declares"):
        sysid.read(path)


def test_a_few_zero_bytes_of_padding_past_the_declared_end_are_accepted(tmp_path):
    fs = _zlib_of_zeros(_matrix(b"fs", 1)[0], 0, struct.pack("<d", 100.0))
    path = tmp_path / "pad.mat"
    path.write_bytes(_mat_file(_zero_variable(b"u", 100, bytes(8)), fs))
    assert sysid.read(path).n_samples == 100


def test_the_memory_budget_is_cumulative_across_variables(tmp_path, monkeypatch):
    monkeypatch.setattr(mat, "_memory_budget", lambda: 4 * (16 << 20))   # 16 MiB for variables
    ten_mib = (10 << 20) // 8
    path = tmp_path / "two.mat"
    path.write_bytes(_mat_file(_zero_variable(b"a", ten_mib), _zero_variable(b"b", ten_mib)))
    with pytest.raises(FormatError, match=r"two\.mat: .*compressed variable declares 10485816 "
                                          r"bytes, beyond the 16777216 this reader can hold"):
        sysid.read(path)


def test_a_v73_dataset_declaring_gigabytes_the_file_cannot_hold_is_refused(tmp_path):
    import h5py

    path = tmp_path / "sparse.mat"
    with h5py.File(path, "w") as f:   # chunked and never written: all fill value, a tiny file
        d = f.create_dataset("u", shape=(1, 400_000_000), dtype="f8", chunks=(1, 1 << 20),
                             compression="gzip")
        d.attrs["MATLAB_class"] = np.bytes_("double")
        f["fs"] = np.array([[100.0]])
        f["fs"].attrs["MATLAB_class"] = np.bytes_("double")
    size = path.stat().st_size
    assert size < 100_000
    out, line = _info_refused(path, f"v7.3: {size} bytes declaring 3.2e9 bytes")
    assert f"sparse.mat: corrupt MAT v7.3 file: variable 'u' declares 3200000000 bytes (shape " \
           f"(1, 400000000)), more than a file of {size} bytes plausibly holds" in line
    assert out["peak_rss"] < 1 << 30
