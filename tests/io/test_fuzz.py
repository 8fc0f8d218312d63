"""Mutation fuzzing of every reader: damaged files fail cleanly or read the same channels.

A small valid file of each format is mutated (bit flips, byte changes,
truncations, duplicated, deleted and zeroed chunks; seeded) and each mutant is
read by ``sysid.read`` in a child process limited to 1 GiB (and 120 s: a hang guard). Every
mutant must either raise a :class:`~sysid.errors.SysidError` with a one-line
message naming the file, or read the same channels and, where the format
declares its length, the same number of samples. A channel name may change only
when the mutation touched the bytes of a channel name; a file cut exactly at a
record, segment or line boundary is a shorter valid file and may read fewer.

``SYSID_FUZZ_N`` sets the mutants per file (default 30), ``SYSID_FUZZ_SEED``
the seed; ``pytest -s`` prints the tally per format.
"""

from __future__ import annotations

import json
import os
import re
import resource
import selectors
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import sysid

N_MUTANTS = int(os.environ.get("SYSID_FUZZ_N", "30"))
SEED = int(os.environ.get("SYSID_FUZZ_SEED", "0"))
#: No answer in this time is a hang. Far above any read of these small files even on a loaded
#: machine: how long a read takes is a benchmark figure, not a verdict.
TIMEOUT_S = 120.0
MEMORY_BYTES = 1 << 30
WORKER = Path(__file__).with_name("fuzz_worker.py")
#: Formats that declare how many samples they hold (a CSV cut at a line end is still valid).
DECLARED_LENGTH = {"mat", "uff", "tdms", "parquet", "lvm", "wav"}


# -- the valid files ----------------------------------------------------------------


def _small_record() -> sysid.Record:
    t = np.arange(64) / 128.0
    data = np.c_[np.sin(2 * np.pi * 4 * t), 0.5 * np.cos(2 * np.pi * 9 * t), 0.25 + t]
    return sysid.Record(data, fs=128.0, channels=[sysid.Channel("cmd", "deg"),
                                                  sysid.Channel("pos", "mm"),
                                                  sysid.Channel("strain", "ue")], id="fuzz")


def _mat_v5_compressed(path: Path) -> None:
    from scipy.io import savemat

    rec = _small_record()
    savemat(path, {"t": rec.time[:, None], "u": rec.data[:, :1], "m": rec.data[:, 1:].T},
            do_compression=True)


def _mat_structs(version: str):
    """Nested structs (``Fe.Out.acc`` beside ``Fe.Out.Time``), as scipy's savemat of nested
    dicts (v5, with a second struct ``Al``) or MATLAB's HDF5 groups (v7.3) hold them."""
    def make(path: Path) -> None:
        rec = _small_record()
        t, d = rec.time[None, :], rec.data.T
        if version == "5":
            tree = {"Fe": {"Out": {"acc": d[:1], "Time": t}, "Mass": np.array([[2.0]])},
                    "Al": {"Out": {"vel": d[1:2], "Time": t}}}
        else:
            # one top-level struct: HDF5 keeps no list of a file's variables, so a zeroed
            # root entry drops a variable unseen (as in any v7.3 file); MATLAB_fields lists
            # a struct's fields, so a field that vanishes is seen
            tree = {"Fe": {"Out": {"acc": d[:1], "vel": d[1:2], "Time": t},
                           "Mass": np.array([[2.0]])}}
        if version == "5":
            from scipy.io import savemat

            savemat(path, tree)
            return
        import h5py

        def put(parent, name, v):
            if isinstance(v, dict):
                g = parent.create_group(name)
                g.attrs["MATLAB_class"] = np.bytes_("struct")
                fields = np.empty(len(v), dtype=object)
                for j, k in enumerate(v):
                    fields[j] = np.array([c.encode() for c in k], dtype="S1")
                g.attrs.create("MATLAB_fields", fields, dtype=h5py.vlen_dtype(np.dtype("S1")))
                for k, x in v.items():
                    put(g, k, x)
            else:
                parent.create_dataset(name, data=v.T).attrs["MATLAB_class"] = np.bytes_("double")

        with h5py.File(path, "w", userblock_size=512) as f:
            for k, v in tree.items():
                put(f, k, v)
    return make


def _wav_int16(path: Path) -> None:
    """A sound card's file: int16 counts, no channel names (scipy, not sysid, writes it)."""
    from scipy.io import wavfile

    wavfile.write(path, 128, np.round(_small_record().data * 10000).astype(np.int16))


def _own_writer(fmt: str, **opts):
    def make(path: Path) -> None:
        from sysid.io import reader

        reader(fmt).write(_small_record(), path, **opts)
    return make


def _copy(rel: str):
    def make(path: Path) -> None:
        path.write_bytes((Path(__file__).resolve().parents[1] / "data" / rel).read_bytes())
    return make


# (id, extension, maker): files from tests/data (not written by sysid) where there are some
BASES = [
    ("csv", ".csv", _own_writer("csv")),
    ("mat-v5", ".mat", _copy("mat/gvt_like.mat")),
    ("mat-v5-compressed", ".mat", _mat_v5_compressed),
    ("mat-v7.3", ".mat", _own_writer("mat", version="7.3")),
    ("mat-v7.3-plain", ".mat", _copy("mat/v73_plain.mat")),
    ("mat-v5-structs", ".mat", _mat_structs("5")),
    ("mat-v7.3-structs", ".mat", _mat_structs("7.3")),
    ("uff-ascii", ".uff", _copy("uff/time_ascii.uff")),
    ("uff-binary", ".uff", _copy("uff/time_binary.uff")),
    ("tdms", ".tdms", _copy("tdms/waveform.tdms")),
    ("tdms-groups", ".tdms", _copy("tdms/two_groups.tdms")),
    ("parquet", ".parquet", _own_writer("parquet")),
    ("lvm", ".lvm", _own_writer("lvm")),
    ("wav-float32", ".wav", _own_writer("wav", dtype="float32")),
    ("wav-int16", ".wav", _wav_int16),
]


# -- mutations ----------------------------------------------------------------------


@dataclass
class Mutant:
    kind: str
    lo: int          # first byte of the original the mutation touched
    hi: int          # one past the last
    data: bytes

    def __str__(self) -> str:
        return f"{self.kind} at bytes {self.lo}..{self.hi}"


#: Bytes that mark bookkeeping (HDF5 attributes and heaps, TDMS lead-ins and properties,
#: UFF delimiters and dataset numbers, Parquet magic and metadata, MAT v5 matrix tags):
#: a share of the mutations lands near them, where readers trust what they are told.
MARKERS = (b"MATLAB_", b"GCOL", b"TREE", b"HEAP", b"SNOD", b"TDSm", b"wf_", b"    -1",
           b"    58", b"PAR1", b"sysid", b"\x0e\x00\x00\x00", b"\x0f\x00\x00\x00")


def marker_offsets(raw: bytes) -> list[int]:
    out = []
    for pat in MARKERS:
        i = raw.find(pat)
        while i != -1:
            out.append(i)
            i = raw.find(pat, i + 1)
    return out


def _offset(rng: np.random.Generator, n: int, markers: list[int]) -> int:
    """Anywhere, near a marker, or (where headers and footers live) in the first or last KiB."""
    r = rng.random()
    if r < 0.3 and markers:
        return int(np.clip(markers[int(rng.integers(0, len(markers)))]
                           + int(rng.integers(-32, 128)), 0, n - 1))
    if r < 0.6 or n <= 1024:
        return int(rng.integers(0, n))
    if r < 0.8:
        return int(rng.integers(0, 1024))
    return int(rng.integers(n - 1024, n))


def mutate(raw: bytes, rng: np.random.Generator, markers: list[int] = ()) -> Mutant:
    n = len(raw)
    b = bytearray(raw)
    kind = rng.choice(["bitflip", "byte", "truncate", "duplicate", "delete", "zero"],
                      p=[0.3, 0.3, 0.1, 0.1, 0.1, 0.1])
    at = _offset(rng, n, list(markers))
    if kind == "bitflip":
        b[at] ^= 1 << int(rng.integers(0, 8))
        return Mutant(kind, at, at + 1, bytes(b))
    if kind == "byte":
        b[at] = (b[at] + int(rng.integers(1, 256))) % 256   # always a different value
        return Mutant(kind, at, at + 1, bytes(b))
    if kind == "truncate":
        at = max(1, at)
        return Mutant(kind, at, n, bytes(b[:at]))
    size = int(rng.integers(1, max(2, min(512, n // 4))))
    end = min(n, at + size)
    if kind == "duplicate":
        return Mutant(kind, end, end, bytes(b[:end] + b[at:end] + b[end:]))
    if kind == "delete":
        return Mutant(kind, at, end, bytes(b[:at] + b[end:]))
    b[at:end] = bytes(end - at)
    return Mutant(kind, at, end, bytes(b))


# -- the child process --------------------------------------------------------------


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


class Reader:
    """A worker process reading files one at a time; restarted after a hang or crash."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen | None = None

    def _start(self) -> None:
        root = Path(sysid.__file__).resolve().parents[1]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(root)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
        self.proc = subprocess.Popen([sys.executable, str(WORKER)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                     env=env, preexec_fn=_limit)
        assert json.loads(self._line(600.0) or "{}").get("ready"), "fuzz worker did not start"

    def _line(self, timeout: float) -> str | None:
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        try:
            return self.proc.stdout.readline() if sel.select(timeout) else None
        finally:
            sel.close()

    def read(self, path: Path) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        self.proc.stdin.write(f"{path}\n")
        self.proc.stdin.flush()
        line = self._line(TIMEOUT_S)
        if line:
            return json.loads(line)
        self.close()
        if line is None:
            return {"ok": False, "sysid": False, "type": "hang",
                    "msg": f"no answer within {TIMEOUT_S:g} s"}
        return {"ok": False, "sysid": False, "type": "crash",
                "msg": "the reading process died (segfault or out of memory)"}

    def close(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None


@pytest.fixture(scope="module")
def child_reader():
    r = Reader()
    yield r
    r.close()


# -- the test -----------------------------------------------------------------------


def _name_spans(raw: bytes, names: list[str]) -> list[tuple[int, int]]:
    """Byte ranges that hold a channel name: the name, its length prefix (binary formats)
    and the rest of its fixed-width text field (UFF's 80-character ID line)."""
    spans = []
    for name in {part for n in names for part in re.split(r"[/.]", n) if part}:
        for enc in ("utf-8", "utf-16-le"):
            pat = name.encode(enc)
            i = raw.find(pat)
            while i != -1:
                eol = raw.find(b"\n", i, i + 81)
                spans.append((max(0, i - 4), max(i + len(pat), eol)))
                i = raw.find(pat, i + 1)
    return spans


def verdict(fmt: str, raw: bytes, m: Mutant, want: dict, got: dict, path: Path) -> str | None:
    """None when the reader held on this mutant, else what went wrong."""
    if not got["ok"]:
        if not got["sysid"]:
            return f"{got['type']}: {got['msg']}"
        if "\n" in got["msg"] or str(path) not in got["msg"]:
            return f"message not one line naming the file: {got['msg']!r}"
        return None
    if m.kind == "truncate" and got["names"] == want["names"][:len(got["names"])] \
            and got["n"] <= want["n"]:
        return None  # cut at a record, segment or line boundary: a shorter valid file
    if len(got["names"]) != len(want["names"]):
        return f"read with channels {got['names']} instead of {want['names']}"
    if got["names"] != want["names"]:
        touched = any(lo < max(m.hi, m.lo + 1) and m.lo < hi
                      for lo, hi in _name_spans(raw, want["names"]))
        if not touched:
            return f"channel names {got['names']} instead of {want['names']}"
    if got["n"] != want["n"] and (fmt in DECLARED_LENGTH or m.kind in ("bitflip", "byte", "zero")):
        return f"read {got['n']} samples instead of {want['n']}"
    return None


@pytest.mark.slow
@pytest.mark.parametrize("base_id, ext, make", BASES, ids=[b[0] for b in BASES])
def test_mutants_fail_cleanly_or_read_the_same_channels(base_id, ext, make, tmp_path,
                                                        child_reader):
    original = tmp_path / f"original{ext}"
    make(original)
    raw = original.read_bytes()
    want = child_reader.read(original)
    assert want["ok"], f"the valid {base_id} file does not read: {want}"
    rng = np.random.default_rng([SEED, BASES.index((base_id, ext, make))])
    markers = marker_offsets(raw)
    failures = []
    for k in range(N_MUTANTS):
        m = mutate(raw, rng, markers)
        path = tmp_path / f"mutant_{k:03d}{ext}"
        path.write_bytes(m.data)
        got = child_reader.read(path)
        why = verdict(ext.lstrip("."), raw, m, want, got, path)
        if why:
            failures.append(f"mutant {k} ({m}): {why}")
        else:
            path.unlink()
    held = N_MUTANTS - len(failures)
    print(f"\nfuzz {base_id}: {N_MUTANTS} tried, {held} held, {len(failures)} failed")
    assert not failures, f"{len(failures)} of {N_MUTANTS} {base_id} mutants:\n" + "\n".join(failures)
