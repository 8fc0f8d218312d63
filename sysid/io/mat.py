"""MATLAB ``.mat`` files: v5/v7 through scipy.io, v7.3 (HDF5) through h5py.

How variables become channels:

- a numeric vector ``x`` is one channel ``x``; a matrix ``A`` is one channel
  per signal, ``A_1 .. A_k``. The time axis of a matrix is the dimension
  matching the time base, else the longer one (the F-16 GVT file stores
  ``Acceleration`` as 3 x N);
- a scalar ``Fs``/``fs``/``sample_rate`` (any integer or float class) is the
  sample rate, ``Ts``/``dt`` the sample interval, ``t0`` the start time;
- a vector ``t``/``time`` is the time base (checked for uniform sampling);
- a Simulink "structure with time" (``S.time``, ``S.signals(k).values``, with
  optional ``label`` and ``unit`` fields) gives one channel per signal,
  named by its label (else ``S_k``);
- other structs are read field by field, named by the dotted path
  (``Fe.Out.Acc_1``); a ``Time``/``time``/``t`` field is their time base and
  ``Fs``/``dt`` fields their rate; ``read(..., variables="Fe")`` picks one;
- strings, cells, struct arrays and other scalars are not samples and are
  skipped; complex or N-D arrays are refused.

Channels keep the order of the variables in the file (v7.3: HDF5's name
order); sample numbers in messages are 1-based, as in MATLAB. Damaged v5
files are checked tag by tag before scipy parses them (scipy trusts the
tags and can crash the interpreter on a damaged one), and a compressed
variable is sized from its tag before it is inflated: all of a file's
variables together may declare at most :data:`MAX_INFLATION_RATIO` times the
file's size (at least :data:`INFLATION_FLOOR_BYTES`; a zlib bomb declares up
to 1032 times), and no more than the memory available. v7.3 files are read by
h5py in a child process under a time limit (libhdf5 can loop or crash on a
damaged attribute; the child dies with its parent and on its own alarm), their
datasets are weighed the same way before they are read, and they may not reach
outside the file (external links, virtual or externally stored datasets). v7.3 files store
arrays transposed (HDF5 is row-major, MATLAB column-major) and mark each
variable's class in a ``MATLAB_class`` attribute; both are undone here.
"""

from __future__ import annotations

import datetime as _dt
import io
import math
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core import Channel, Provenance, Record
from ..errors import ChannelError, DataError, FormatError, SysidError
from ..files import file_sha256
from .timebase import FS_TOL, check_finite, check_fs, fs_from_time, rate_from_increment

FORMAT = "mat"
EXTENSIONS = (".mat",)

__all__ = ["FORMAT", "EXTENSIONS", "is_format", "read", "write", "mat_version"]

_V5_TEXT = b"MATLAB 5.0 MAT-file"
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: MATLAB's v7.3 files carry a 512-byte MAT header before the HDF5 data.
_V73_USERBLOCK = 512

_FS_NAMES = ("Fs", "fs", "FS", "sample_rate", "SampleRate", "sampling_rate")
_TS_NAMES = ("Ts", "dt")
_T0_NAMES = ("t0",)
_TIME_NAMES = ("t", "time", "Time")


def mat_version(path: str | os.PathLike) -> str | None:
    """``"5"`` (v5/v7), ``"7.3"`` (HDF5) or None when ``path`` is neither; never raises."""
    try:
        with open(path, "rb") as f:
            head = f.read(_V73_USERBLOCK + len(_HDF5_SIGNATURE))
    except OSError:
        return None
    if head[:8] == _HDF5_SIGNATURE or head[_V73_USERBLOCK:] == _HDF5_SIGNATURE:
        return "7.3"
    if head.startswith(_V5_TEXT) and len(head) >= 128:
        return "5"
    return None


def is_format(path: str | os.PathLike) -> bool:
    """True when ``path`` starts like a MAT v5 file or holds HDF5 (v7.3)."""
    return mat_version(path) is not None


# -- loading: both versions into one tree of plain Python values ------------
#
# ndarray (numeric, MATLAB-shaped 2-D) | str | dict (scalar struct)
# | list of dict (struct array) | _Skipped (cells, objects, sparse)


class _Skipped:
    """A variable that cannot hold samples (cell, object, sparse, function)."""

    def __init__(self, what: str) -> None:
        self.what = what


def _from_v5(v: Any) -> Any:
    from scipy.io.matlab import mat_struct

    if isinstance(v, mat_struct):
        return {f: _from_v5(getattr(v, f)) for f in v._fieldnames}
    if isinstance(v, np.ndarray):
        if v.dtype.kind in "US":
            return "".join(str(s) for s in v.ravel())
        if v.dtype == object:
            items = [_from_v5(x) for x in v.ravel(order="F")]
            if items and all(isinstance(x, dict) for x in items):
                return items[0] if len(items) == 1 else items  # 1x1 struct is a scalar struct
            return _Skipped("cell array")
        if v.dtype.names is not None:
            return _Skipped("MATLAB object")
        return v
    if isinstance(v, str):
        return v
    return _Skipped(type(v).__name__)


_MI_TYPES = set(range(1, 19)) - {8, 10, 11}   # miINT8 .. miUTF32 (8, 10, 11 are reserved)
_MI_MATRIX, _MI_COMPRESSED = 14, 15
_MI_ITEMSIZE = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8, 16: 1, 17: 2, 18: 4}
#: Largest decompressed size accepted for one compressed variable (bytes).
MAX_VARIABLE_BYTES = 1 << 34
#: Time allowed to read a v7.3 (HDF5) file in its child process: seconds, plus per MiB.
V73_TIMEOUT_S = 30.0
V73_TIMEOUT_S_PER_MIB = 0.5
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


#: Copies of the decompressed bytes alive while a v5 file is read (the inflated variables,
#: the buffer scipy parses, its arrays, the Record): the budget is available memory / this.
_MEMORY_COPIES = 4
#: Deflate inflates at most 1032:1 (258-byte matches coded in 2 bits).
_ZLIB_MAX_RATIO = 1032
#: What a file of measurements plausibly holds: its compressed variables inflate to at most
#: this many times the file's size (sampled signals deflate far less; a constant channel more,
#: hence the floor), or :data:`INFLATION_FLOOR_BYTES`, whichever is larger. A zlib bomb
#: declares up to 1032 times its size and is refused from its tags, before it is inflated.
MAX_INFLATION_RATIO = 64
INFLATION_FLOOR_BYTES = 64 << 20
#: Bytes inflated per step of a compressed variable.
_INFLATE_CHUNK = 16 << 20
#: Zero bytes tolerated after a compressed variable's declared end (padding).
_TRAILING_PADDING = 64


def _memory_budget() -> int:
    """Bytes this process can still allocate: available RAM, capped by an address-space limit."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            avail = 1 << 33
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/statm") as f:
                used = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            avail = min(avail, soft - used)
    except (ImportError, OSError, ValueError):
        pass
    return max(int(avail), 0)


class _V5Walk:
    """Walk the element tree of a MAT v5 file and check every tag.

    scipy's reader trusts the tags: a damaged data type or length crashes
    the interpreter (segmentation fault) or reads past a truncated end.
    This walk checks types, lengths, array flags and dimensions first, so
    damage becomes a FormatError that names the byte offset.
    """

    def __init__(self, source: str, little: bool, file_size: int) -> None:
        self.source = source
        self.e = "<" if little else ">"
        self.within = ""  # where offsets count from, when inside a compressed variable
        self.file_size = file_size
        #: Bytes the file's compressed variables plausibly inflate to, all together.
        self.plausible = max(INFLATION_FLOOR_BYTES, MAX_INFLATION_RATIO * file_size)
        #: Bytes the decompressed variables may still take (their tags are checked first):
        #: what the file plausibly holds and what this process can afford, whichever is less.
        self.budget = min(MAX_VARIABLE_BYTES, _memory_budget() // _MEMORY_COPIES,
                          self.plausible)
        self.declared = 0  # bytes declared so far by the compressed variables

    def fail(self, pos: int, what: str) -> None:
        raise FormatError(
            f"{self.source}: corrupt or truncated MAT v5 file: {what} at byte {pos}{self.within}"
        )

    def tag(self, buf: bytes, pos: int, end: int) -> tuple[int, int, int, int]:
        """(type, nbytes, data start, next element) of the element at ``pos``."""
        import struct

        if pos + 8 > end:
            self.fail(pos, "element tag cut short")
        first, second = struct.unpack(self.e + "II", buf[pos:pos + 8])
        if first >> 16:  # small data element: type and length packed in 4 bytes
            mtype, n = first & 0xFFFF, first >> 16
            if n > 4:
                self.fail(pos, f"small data element of {n} bytes")
            return mtype, n, pos + 4, pos + 8
        mtype, n = first, second
        data_end = pos + 8 + n
        if data_end > end:
            self.fail(pos, f"element of {n} bytes runs past the end ({end - pos - 8} left)")
        nxt = data_end if mtype == _MI_COMPRESSED else pos + 8 + ((n + 7) // 8) * 8
        return mtype, n, pos + 8, min(nxt, end)

    def variables(self, buf: bytes, pos: int, end: int, out: list, top: bool = True) -> None:
        """Check the variables in ``buf[pos:end]``; append them, uncompressed, to ``out``."""
        while pos < end:
            if end - pos < 8 and not buf[pos:end].strip(b"\x00"):
                return  # padding
            mtype, n, start, nxt = self.tag(buf, pos, end)
            if mtype == _MI_COMPRESSED and top:
                inner = self.decompress(buf[start:start + n], start)
                self.within = f" of the compressed variable at byte {pos}"
                self.variables(inner, 0, len(inner), out, top=False)
                self.within = ""
            elif mtype == _MI_MATRIX:
                self.matrix(buf, start, start + n, 1)
                # a view, not a copy, of an inflated variable
                out.append(buf[pos:nxt] if top else memoryview(buf)[pos:start + n])
            else:
                self.fail(pos, f"data type {mtype} where a variable should start")
            pos = nxt

    def decompress(self, blob: bytes, pos: int) -> bytearray:
        """The variable inside a compressed element, refused before it is inflated when the
        size its tag declares exceeds what this process can afford."""
        import struct
        import zlib

        try:
            d = zlib.decompressobj()
            head = d.decompress(blob, 8)
            while len(head) < 8 and d.unconsumed_tail:
                head += d.decompress(d.unconsumed_tail, 8 - len(head))
            if len(head) < 8:
                self.fail(pos, "compressed variable shorter than an element tag")
            first, second = struct.unpack(self.e + "II", head)
            declared = 8 + (first >> 16 if first >> 16 else second)
            if declared > _ZLIB_MAX_RATIO * len(blob) + 64:
                self.fail(pos, f"compressed variable declares {declared} bytes, more than its "
                          f"{len(blob)} compressed bytes can hold")
            self.budget -= declared
            self.declared += declared
            if self.declared > self.plausible:
                # weighed before the memory: the answer must not depend on the machine
                self.fail(pos, f"compressed variable declares {declared} bytes ({self.declared} "
                          f"for the file's variables so far), more than a file of "
                          f"{self.file_size} bytes plausibly holds ({MAX_INFLATION_RATIO} times "
                          f"its size, {INFLATION_FLOOR_BYTES} bytes at least)")
            if self.budget < 0:
                limit = min(MAX_VARIABLE_BYTES, _memory_budget() // _MEMORY_COPIES)
                self.fail(pos, f"compressed variable declares {declared} bytes, beyond the "
                          f"{limit} this reader can hold for the file's variables (1/"
                          f"{_MEMORY_COPIES} of the available memory, MAX_VARIABLE_BYTES at most)")
            # inflated in bounded chunks into one buffer of the declared size: no growing
            # buffer, no second copy
            inner = bytearray(declared)
            inner[:8] = head
            got = 8
            while got < declared:
                chunk = d.decompress(d.unconsumed_tail, min(declared - got, _INFLATE_CHUNK))
                if not chunk:
                    break
                inner[got:got + len(chunk)] = chunk
                got += len(chunk)
            # a bounded look past the declared end: padding is a few zeros, anything more
            # is data the tags do not describe
            extra = b"" if d.eof else d.decompress(d.unconsumed_tail, _TRAILING_PADDING + 1)
        except zlib.error as e:
            self.fail(pos, f"compressed variable does not decompress ({e})")
        if got < declared:
            self.fail(pos, f"compressed variable inflates to {got} bytes, short of the "
                      f"{declared} it declares")
        if len(extra) > _TRAILING_PADDING or extra.strip(b"\x00"):
            self.fail(pos, f"compressed variable holds more than the {declared} bytes it declares")
        return inner

    def matrix(self, buf: bytes, pos: int, end: int, depth: int) -> None:
        import struct

        if depth > 64:
            self.fail(pos, "arrays nested more than 64 levels deep")
        if pos == end:
            return  # empty cell element
        mtype, n, start, nxt = self.tag(buf, pos, end)
        if mtype != 6 or n != 8:  # array flags: two miUINT32
            self.fail(pos, "array flags missing")
        flags = struct.unpack(self.e + "I", buf[start:start + 4])[0]
        klass, is_complex = flags & 0xFF, bool(flags & 0x0800)
        if not 1 <= klass <= 17:
            self.fail(pos, f"unknown array class {klass}")
        mtype, n, start, nxt = self.tag(buf, nxt, end)
        if mtype != 5 or n % 4 or n == 0:  # dimensions: miINT32
            self.fail(nxt, "array dimensions missing")
        dims = struct.unpack(self.e + f"{n // 4}i", buf[start:start + n])
        if min(dims) < 0:
            self.fail(start, f"negative array dimension {dims}")
        count = int(np.prod(dims, dtype=object))
        elems = []  # (type, nbytes, start, pos) of the remaining subelements
        pos = nxt
        while pos < end:
            mtype, n, start, nxt = self.tag(buf, pos, end)
            if mtype != _MI_MATRIX and mtype not in _MI_TYPES:
                self.fail(pos, f"unknown data type {mtype}")
            elems.append((mtype, n, start, pos))
            pos = nxt
        if not elems or elems[0][0] != 1:
            self.fail(pos, "array name missing")
        body = elems[1:]
        if klass in (1, 2, 3, 16, 17):  # cell, struct, object, function, opaque: nested arrays
            if klass == 2:
                if len(body) < 2 or body[0][0] != 5 or body[1][0] != 1:
                    self.fail(elems[0][3], "struct field names missing")
                width = struct.unpack(self.e + "i", buf[body[0][2]:body[0][2] + 4])[0]
                if width <= 0 or body[1][1] % width:
                    self.fail(body[0][3], f"struct field name length {width}")
                expected = count * (body[1][1] // width)
                body = body[2:]
            elif klass == 1:
                expected = count
            else:
                expected = None
            nested = [e for e in body if e[0] == _MI_MATRIX]
            if expected is not None and (len(nested) != expected or len(body) != expected):
                self.fail(elems[0][3], f"{'struct' if klass == 2 else 'cell'} array with "
                          f"{expected} elements holds {len(nested)}")
            for mtype, n, start, _ in nested:
                self.matrix(buf, start, start + n, depth + 1)
            return
        parts = (3, 4) if klass == 5 else ((2,) if is_complex else (1,))
        if len(body) not in parts:
            self.fail(elems[0][3], f"array with {len(body)} data parts (expected "
                      f"{' or '.join(map(str, parts))})")
        for mtype, n, start, at in body:
            if mtype == _MI_MATRIX:
                self.fail(at, "nested array inside a numeric or char array")
            size = _MI_ITEMSIZE.get(mtype)
            if klass != 5 and mtype != 16 and size and n != count * size:
                self.fail(at, f"array data of {n} bytes for {count} values of {size} bytes")


def _checked_v5(path: Path, source: str) -> io.BytesIO:
    """The file, checked and with its variables decompressed, ready for scipy."""
    raw = path.read_bytes()
    if len(raw) < 128:
        raise FormatError(f"{source}: truncated MAT v5 file: header cut short")
    if raw[126:128] not in (b"IM", b"MI"):
        raise FormatError(f"{source}: corrupt MAT v5 file: no endian indicator in the header")
    parts: list[bytes] = [raw[:128]]
    _V5Walk(source, little=raw[126:128] == b"IM", file_size=len(raw)).variables(
        raw, 128, len(raw), parts)
    return io.BytesIO(b"".join(parts))


def _load_v5(path: Path) -> dict[str, Any]:
    from scipy.io import loadmat

    raw = loadmat(_checked_v5(path, str(path)), squeeze_me=False, struct_as_record=False,
                  chars_as_strings=True, mat_dtype=False)
    return {k: _from_v5(v) for k, v in raw.items() if not k.startswith("__")}


def _attr_str(obj, name: str) -> str | None:
    v = obj.attrs.get(name)
    if v is None:
        return None
    if isinstance(v, bytes):
        return v.decode("ascii", "replace")
    if isinstance(v, np.ndarray):
        return b"".join(np.atleast_1d(v).astype(bytes)).decode("ascii", "replace")
    return str(v)


def _field_order(group) -> list[str]:
    """Field names in MATLAB's order (the ``MATLAB_fields`` attribute), if recorded."""
    raw = group.attrs.get("MATLAB_fields")
    if raw is None:
        return []
    try:
        return [b"".join(np.asarray(f).astype(bytes).ravel()).decode("ascii", "replace")
                for f in raw]
    except (TypeError, ValueError):
        return []


def _set_field_order(group, names: list[str]) -> None:
    import h5py

    vlen = h5py.vlen_dtype(np.dtype("S1"))
    value = np.empty(len(names), dtype=object)
    for k, n in enumerate(names):
        value[k] = np.array([c.encode("ascii", "replace") for c in n], dtype="S1")
    group.attrs.create("MATLAB_fields", value, dtype=vlen)


def _member(group, key: str):
    """``group[key]``, refusing links to other files: the recorded sha256 covers only this one."""
    import h5py

    link = group.get(key, getlink=True)
    if isinstance(link, h5py.ExternalLink):
        raise FormatError(f"variable {_h5_path(group, key)!r} is an HDF5 external link to "
                          f"{link.filename}:{link.path}; data outside the MAT file is refused")
    return group[key]


def _h5_path(group, key: str) -> str:
    return f"{group.name.rstrip('/')}/{key}".lstrip("/").replace("/", ".")


def _from_h5(obj, f, depth: int = 0, budget: list | None = None) -> Any:
    import h5py

    if depth > 32:
        raise FormatError("structs nested more than 32 levels deep")
    if isinstance(obj, h5py.Dataset) and (obj.is_virtual or obj.external):
        what = "a virtual dataset (it maps other files)" if obj.is_virtual else \
            "stored in external raw files"
        raise FormatError(f"variable {obj.name.lstrip('/').replace('/', '.')!r} is {what}; "
                          "data outside the MAT file is refused")
    cls = _attr_str(obj, "MATLAB_class")
    if isinstance(obj, h5py.Group):
        if cls not in (None, "struct"):
            return _Skipped(f"MATLAB {cls}")
        keys = [k for k in obj.keys() if not k.startswith("#")]
        order = _field_order(obj)
        lost = [k for k in order if k not in keys]
        if lost:
            # a damaged group that lost a field would otherwise read as a smaller struct
            raise FormatError(f"corrupt MAT v7.3 file: struct {obj.name.lstrip('/')!r} lists "
                              f"field {lost[0]!r} in MATLAB_fields but holds no such field")
        keys = [k for k in order if k in keys] + [k for k in keys if k not in order]
        fields = {k: _member(obj, k) for k in keys}
        ref_fields = [isinstance(d, h5py.Dataset) and d.dtype == h5py.ref_dtype
                      and "MATLAB_class" not in d.attrs for d in fields.values()]
        if fields and all(ref_fields):
            # struct array: each field is an array of references, one per element
            cols = {k: [_from_h5(f[r], f, depth + 1, budget) for r in d[()].ravel()]
                    for k, d in fields.items()}
            n = {len(c) for c in cols.values()}
            if len(n) != 1:
                raise FormatError(f"struct array {obj.name!r} has fields of different lengths")
            return [{k: c[i] for k, c in cols.items()} for i in range(n.pop())]
        return {k: _from_h5(d, f, depth + 1, budget) for k, d in fields.items()}
    if obj.attrs.get("MATLAB_empty", 0):
        return np.zeros((0, 0)) if cls != "char" else ""
    if cls in ("cell", "function_handle", "sparse") or obj.dtype == h5py.ref_dtype:
        return _Skipped(f"MATLAB {cls or 'reference'}")
    if budget is not None:
        _spend_h5(obj, budget)
    data = obj[()]
    if cls == "char":
        codes = np.atleast_2d(data).T
        return "\n".join("".join(chr(c) for c in row if c) for row in codes)
    if data.dtype.names and {"real", "imag"} <= set(data.dtype.names):
        data = data["real"] + 1j * data["imag"]
    elif data.dtype.names:
        return _Skipped("compound dataset")
    data = np.asarray(data)
    if data.dtype.kind not in "biufc":
        return _Skipped(f"{data.dtype} dataset")
    if cls is None:
        # plain HDF5 written by numpy-minded tools: already in row-major order
        return np.atleast_2d(data) if data.ndim < 2 else data
    return np.atleast_2d(data).T if data.ndim <= 2 else data.transpose()


def _spend_h5(obj, budget: list) -> None:
    """Count a dataset's declared bytes against what the file plausibly holds, before reading."""
    nbytes = int(np.prod(obj.shape or (1,), dtype=object)) * obj.dtype.itemsize
    budget[0] -= nbytes
    if budget[0] < 0:
        raise FormatError(
            f"corrupt MAT v7.3 file: variable {obj.name.lstrip('/').replace('/', '.')!r} "
            f"declares {nbytes} bytes (shape {tuple(obj.shape)}), more than a file of "
            f"{budget[1]} bytes plausibly holds with the variables before it "
            f"({MAX_INFLATION_RATIO} times its size, {INFLATION_FLOOR_BYTES} bytes at least)")


def _walk_v73(path: Path) -> dict[str, Any]:
    import h5py

    with h5py.File(path, "r") as f:
        for k in f.keys():
            if "#" in k[1:] and not k.startswith("#"):
                # MATLAB's own groups are #refs#, #subsystem#: one with a damaged first byte
                # would otherwise read as a variable of extra channels
                raise FormatError(f"corrupt MAT v7.3 file: variable name {k!r} is not a MATLAB "
                                  "name (a damaged '#refs#' group?)")
        size = path.stat().st_size
        # [bytes left, file size]: compressed chunks and unwritten (fill-value) datasets can
        # declare far more than the file holds, as a v5 zlib bomb does
        budget = [max(INFLATION_FLOOR_BYTES, MAX_INFLATION_RATIO * size), size]
        return {k: _from_h5(_member(f, k), f, 0, budget) for k in f.keys()
                if not k.startswith("#")}


def _die_with_parent(parent: int, timeout: float) -> None:
    """Make this child process end when its parent does, and after ``timeout`` s anyway.

    libhdf5 can spin forever on a damaged file, and a parent killed by a signal (a script's
    timeout, kill -9) cannot kill its child: Linux sends the child SIGKILL when the parent
    dies (``PR_SET_PDEATHSIG``), and SIGALRM, left at its default action, ends it anywhere
    once its own time is up, even inside a C loop.
    """
    import signal

    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(math.ceil(timeout) + 2)  # past the parent's limit: the parent reports first
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the alarm still bounds the child
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _v73_child(path: str, conn, parent: int, timeout: float) -> None:
    """Body of the child process of :func:`_load_v73`: the variables, or what went wrong."""
    import faulthandler

    _die_with_parent(parent, timeout)
    faulthandler.disable()  # a crash here is reported by the parent, in one line
    try:
        out = ("ok", _walk_v73(Path(path)))
    except SysidError as e:
        out = ("sysid", e)
    except MemoryError:
        out = ("error", "a variable claims more memory than is available")
    except Exception as e:  # h5py raises many types on corrupt input
        out = ("error", str(e).splitlines()[0] if str(e) else type(e).__name__)
    try:
        conn.send(out)
    except Exception as e:  # an exception object that does not pickle
        conn.send(("error", f"{type(e).__name__}: {e}"))
    conn.close()


class _V73Error(Exception):
    """Damage reported by the child process (turned into a FormatError by :func:`read`)."""


def _load_v73(path: Path) -> dict[str, Any]:
    """The variables of a v7.3 file, read by h5py in a child process under a time limit.

    libhdf5 trusts the file's structure: a damaged attribute message or heap makes
    it loop forever or crash the interpreter inside ``attrs.get`` (found by
    fuzzing). In a child, silence past :data:`V73_TIMEOUT_S` (plus
    :data:`V73_TIMEOUT_S_PER_MIB` per MiB) or death is a clean error here.
    """
    import multiprocessing
    import threading

    # fork is cheap and safe while this is the only thread; else a fresh interpreter
    method = "fork" if ("fork" in multiprocessing.get_all_start_methods()
                        and threading.active_count() == 1) else "spawn"
    ctx = multiprocessing.get_context(method)
    recv, send = ctx.Pipe(duplex=False)
    timeout = V73_TIMEOUT_S + V73_TIMEOUT_S_PER_MIB * path.stat().st_size / 2**20
    proc = ctx.Process(target=_v73_child, args=(str(path), send, os.getpid(), timeout),
                       daemon=True)
    try:
        proc.start()
    except (AssertionError, OSError):  # a daemonic worker may not start children
        recv.close()
        send.close()
        return _walk_v73(path)
    send.close()
    try:
        if not recv.poll(timeout):
            raise FormatError(f"corrupt MAT v7.3 file: reading its HDF5 structure did not finish "
                              f"within {timeout:.3g} s (damaged attribute or heap)")
        try:
            status, payload = recv.recv()
        except EOFError:
            proc.join(5)
            raise FormatError(f"corrupt MAT v7.3 file: the HDF5 library crashed reading it "
                              f"(child exit code {proc.exitcode})") from None
    finally:
        recv.close()
        if proc.is_alive():
            proc.kill()
        proc.join()
    if status == "ok":
        return payload
    if status == "sysid":
        raise payload
    raise _V73Error(payload)


# -- interpreting the variables ---------------------------------------------


@dataclass
class _Signal:
    name: str
    values: np.ndarray  # 1-D
    unit: str
    var: str            # variable it came from, for messages


@dataclass
class _TimeBase:
    values: np.ndarray
    var: str


def _is_numeric(v: Any) -> bool:
    return isinstance(v, np.ndarray) and v.dtype.kind in "biuf"


def _scalar(v: Any) -> float | None:
    if _is_numeric(v) and v.size == 1:
        return float(v.ravel()[0])
    return None


def _vector(v: np.ndarray) -> np.ndarray | None:
    if v.ndim == 2 and min(v.shape) == 1 and v.size > 1:
        return v.ravel()
    return None


def _split_matrix(v: np.ndarray, var: str, n_time: int | None, source: str) -> list[np.ndarray]:
    """Signals of a 2-D array as 1-D arrays; the time axis is found from the shape."""
    if v.ndim != 2:
        raise DataError(
            f"{source}: variable {var!r} is a {v.ndim}-D array {v.shape}; expected a vector "
            "or a 2-D matrix (samples x signals)"
        )
    rows, cols = v.shape
    if n_time is not None and rows != n_time and cols == n_time:
        time_axis = 1
    elif n_time is not None and rows == n_time:
        time_axis = 0
    else:
        time_axis = 0 if rows >= cols else 1
    m = v if time_axis == 0 else v.T
    return [m[:, k] for k in range(m.shape[1])]


def _text(v: Any) -> str:
    return v.strip() if isinstance(v, str) else ""


def _simulink_signals(var: str, s: dict, n_time: int | None, source: str) -> list[_Signal]:
    sigs = s["signals"]
    if isinstance(sigs, dict):
        sigs = [sigs]
    if not isinstance(sigs, list):
        raise DataError(f"{source}: variable {var!r}: field 'signals' is not a struct")
    out: list[_Signal] = []
    for k, sig in enumerate(sigs, start=1):
        vals = sig.get("values")
        where = f"{var}.signals({k}).values"
        if not _is_numeric(vals):
            raise DataError(f"{source}: {where} is missing or not a real numeric array")
        for key in ("label", "unit", "units"):
            v = sig.get(key)
            if v is not None and not isinstance(v, str) and getattr(v, "size", 1) != 0:
                # a damaged class attribute turns the text into numbers: never rename quietly
                raise DataError(f"{source}: {var}.signals({k}).{key} is not text "
                                f"({type(v).__name__}); expected a char array")
        label = _text(sig.get("label")) or (f"{var}_{k}" if len(sigs) > 1 else var)
        unit = _text(sig.get("unit")) or _text(sig.get("units"))
        cols = _split_matrix(vals, where, n_time, source) if _vector(vals) is None else [_vector(vals)]
        if len(cols) == 1:
            out.append(_Signal(label, cols[0], unit, where))
        else:
            out.extend(_Signal(f"{label}_{j}", c, unit, where) for j, c in enumerate(cols, 1))
    return out


def _interpret(variables: dict[str, Any], source: str):
    """Signals, time base, sample rate and start time found among the variables."""
    fs_vars: list[tuple[str, float]] = []
    t0: float | None = None
    times: list[_TimeBase] = []
    candidates: list[tuple[str, Any]] = []
    for name, v in variables.items():
        if isinstance(v, np.ndarray) and v.dtype.kind == "c":
            raise DataError(
                f"{source}: variable {name!r} is complex; a record holds real time signals"
            )
        if isinstance(v, dict) and "signals" in v:
            t = v.get("time")
            if _is_numeric(t) and t.size > 1:
                tv = _vector(t)
                if tv is None:
                    raise DataError(f"{source}: {name}.time is not a vector (shape {t.shape})")
                times.append(_TimeBase(tv, f"{name}.time"))
            candidates.append((name, v))
            continue
        if not _is_numeric(v):
            continue  # strings, cells, objects, plain structs: not samples
        leaf = name.rsplit(".", 1)[-1]   # struct fields: Fe.Out.Time is a time base
        sc = _scalar(v)
        if sc is not None:
            if leaf in _FS_NAMES:
                fs_vars.append((name, sc))
            elif leaf in _TS_NAMES:
                if not sc > 0:
                    raise DataError(f"{source}: variable {name!r} (sample interval) is {sc}")
                fs_vars.append((name, rate_from_increment(sc, 1e-12)))
            elif leaf in _T0_NAMES:
                t0 = sc
            continue
        if v.size == 0:
            continue
        if leaf in _TIME_NAMES:
            tv = _vector(v)
            if tv is None:
                raise DataError(
                    f"{source}: variable {name!r} is taken as the time base but is a "
                    f"{v.shape[0]}x{v.shape[1]} matrix, not a vector"
                )
            times.append(_TimeBase(tv, name))
            continue
        candidates.append((name, v))
    return fs_vars, t0, times, candidates


def _flatten(name: str, v: Any, out: dict[str, Any], depth: int = 0) -> None:
    """Plain structs become their fields, named by the dotted path (``Fe.Out.Acc``);
    Simulink structures with time and everything else stay as they are."""
    if isinstance(v, dict) and "signals" not in v and depth < 32:
        for k, f in v.items():
            _flatten(f"{name}.{k}", f, out, depth + 1)
    else:
        out[name] = v


def _paths(variables: dict[str, Any]) -> list[str]:
    """Every variable and struct field path of the file, for messages."""
    out: list[str] = []

    def walk(name: str, v: Any, depth: int) -> None:
        out.append(name)
        if isinstance(v, dict) and depth < 32:
            for k, f in v.items():
                walk(f"{name}.{k}", f, depth + 1)

    for k, v in variables.items():
        walk(k, v, 0)
    return out


def _select(variables: dict[str, Any], pick: str | list[str] | tuple[str, ...] | None,
            source: str) -> dict[str, Any]:
    """The variables the Record is made of, structs flattened; ``pick`` narrows them to
    some variables or struct paths (plus the file's top-level rate and start-time scalars,
    and its top-level time vector when the picked ones carry none)."""
    if pick is None:
        flat: dict[str, Any] = {}
        for k, v in variables.items():
            _flatten(k, v, flat)
        return flat
    picks = [pick] if isinstance(pick, str) else list(pick)
    if not picks or not all(isinstance(p, str) and p for p in picks):
        raise FormatError(f"{source}: variables= must name variables or struct paths "
                          f"(e.g. 'Fe.Out'), got {pick!r}")
    flat = {}
    for path in picks:
        node: Any = variables
        for part in path.split("."):
            if not isinstance(node, dict) or part not in node or (
                    node is not variables and "signals" in node):
                held = _paths(variables)
                shown = ", ".join(held[:40]) + (f", ... ({len(held)} in all)"
                                                if len(held) > 40 else "")
                raise FormatError(f"{source}: no variable or struct field {path!r}; the file "
                                  f"holds {shown or 'no variables'}")
            node = node[part]
        _flatten(path, node, flat)
        if not isinstance(node, dict) and "." in path:
            # a field picked alone keeps the time base beside it
            parent = path.rsplit(".", 1)[0]
            sib: Any = variables
            for part in parent.split("."):
                sib = sib[part]
            for t in _TIME_NAMES:
                if t in sib and f"{parent}.{t}" not in flat:
                    flat[f"{parent}.{t}"] = sib[t]
                    break
    has_time = any(k.rsplit(".", 1)[-1] in _TIME_NAMES for k in flat)
    for k, v in variables.items():
        keep = k in _FS_NAMES + _TS_NAMES + _T0_NAMES or (k in _TIME_NAMES and not has_time)
        if keep and k not in flat:
            flat[k] = v
    return flat


def _build(variables: dict[str, Any], source: str, fs_given: float | None,
           allow_nan: bool) -> tuple[np.ndarray, list[Channel], float, float]:
    fs_vars, t0, times, candidates = _interpret(variables, source)
    time = times[0] if times else None
    n_time = time.values.size if time else None

    signals: list[_Signal] = []
    for name, v in candidates:
        if isinstance(v, dict):
            signals.extend(_simulink_signals(name, v, n_time, source))
            continue
        vec = _vector(v)
        if vec is not None:
            signals.append(_Signal(name, vec, "", name))
        else:
            cols = _split_matrix(v, name, n_time, source)
            signals.extend(_Signal(f"{name}_{k}", c, "", name) for k, c in enumerate(cols, 1))
    if not signals:
        found = ", ".join(variables) or "none"
        raise FormatError(f"{source}: no numeric signal variables found (variables: {found})")

    # every signal must match the time base (or, without one, the first signal)
    ref_len, ref_what = (n_time, f"the time base {time.var!r}") if time else (
        signals[0].values.size, f"variable {signals[0].var!r}")
    for s in signals:
        if s.values.size != ref_len:
            raise DataError(
                f"{source}: variable {s.var!r} has {s.values.size} samples but "
                f"{ref_what} has {ref_len}"
            )
    for other in times[1:]:
        if other.values.size != ref_len:
            raise DataError(
                f"{source}: time base {other.var!r} has {other.values.size} samples but "
                f"{time.var!r} has {ref_len}"
            )

    fs_file: float | None = None
    fs_origin = ""
    if time is not None:
        fs_file, t_start = fs_from_time(time.values, source, row_offset=1, what="sample")
        fs_origin = f"time base {time.var!r}"
        for other in times[1:]:
            fs_o, _ = fs_from_time(other.values, source, row_offset=1, what="sample")
            if abs(fs_o - fs_file) > FS_TOL * fs_file:
                raise DataError(
                    f"{source}: time base {other.var!r} ({fs_o:.6g} Hz) contradicts "
                    f"{time.var!r} ({fs_file:.6g} Hz)"
                )
        t0 = t_start if t0 is None else t0
    for name, value in fs_vars:
        if not np.isfinite(value) or value <= 0:
            raise DataError(f"{source}: variable {name!r} (sample rate) is {value}; expected > 0")
        if fs_file is None:
            fs_file, fs_origin = value, f"variable {name!r}"
        elif abs(value - fs_file) > FS_TOL * fs_file:
            raise DataError(
                f"{source}: variable {name!r} = {value:g} Hz contradicts the {fs_origin} "
                f"({fs_file:.6g} Hz)"
            )
        elif time is not None:
            # the stated rate is exact; a rate from a time vector is rounded
            fs_file, fs_origin = value, f"variable {name!r}"
    if fs_file is None:
        if fs_given is None:
            raise DataError(
                f"{source}: no sample rate (no variable {'/'.join(_FS_NAMES[:2])} or "
                f"sample_rate) and no time vector (t/time); pass --fs (fs=...)"
            )
        fs = check_fs(float(fs_given), fs_given, source)
    else:
        fs = check_fs(fs_file, fs_given, source)

    names = [s.name for s in signals]
    seen: dict[str, str] = {}
    for s in signals:
        if s.name in seen:
            raise ChannelError(
                f"{source}: duplicate channel name {s.name!r} (from {seen[s.name]!r} and {s.var!r})"
            )
        seen[s.name] = s.var
    data = np.empty((ref_len, len(signals)), dtype=np.float64, order="F")
    for k, s in enumerate(signals):
        data[:, k] = s.values
    check_finite(data, names, source, allow_nan=allow_nan, row_offset=1, what="sample")
    channels = [Channel(s.name, s.unit) for s in signals]
    return data, channels, fs, float(t0 or 0.0)


def read(path: str | os.PathLike, *, fs: float | None = None,
         allow_nan: bool = False, variables: str | list[str] | None = None) -> Record:
    """Read a MATLAB v5/v7 or v7.3 file into a Record.

    Struct fields are channels named by their dotted path: ``Fe.Out.Acc``
    (2 x N) gives ``Fe.Out.Acc_1`` and ``Fe.Out.Acc_2``, with the time base
    from a ``Time``/``time``/``t`` field beside it.

    Parameters
    ----------
    path : path-like
    fs : float, optional
        Sample rate when the file has neither a rate variable nor a time
        vector; checked against them when it has.
    allow_nan : bool
        Accept NaN samples (refused by default).
    variables : str or list of str, optional
        Read only these variables or struct paths (``"Fe"``, ``"Fe.Out"``,
        ``"Fe.Out.Acc"``); a path the file does not hold is a FormatError
        listing what it holds.

    Returns
    -------
    Record

    Raises
    ------
    FormatError
        Not a MAT file, or corrupt/truncated.
    DataError
        Signals of different lengths, no time base, NaN samples, time
        going backwards, a rate that contradicts the time vector.
    ChannelError
        Two variables giving the same channel name.

    Examples
    --------
    >>> rec = read("../shared/data/f16-gvt/F16Data_SineSw_Level1.mat")  # doctest: +SKIP
    >>> rec.fs, rec.n_samples                                           # doctest: +SKIP
    (400.0, 108477)
    """
    p = Path(path)
    source = str(path)
    version = mat_version(p)
    if version is None:
        if p.exists() and p.stat().st_size == 0:
            raise FormatError(f"{source}: file is empty")
        raise FormatError(
            f"{source}: not a MAT file (no 'MATLAB 5.0 MAT-file' header and no HDF5 signature)"
        )
    try:
        loaded = _load_v73(p) if version == "7.3" else _load_v5(p)
    except SysidError as e:
        if str(e).startswith(source):
            raise
        raise type(e)(f"{source}: {e}") from e
    except MemoryError as e:
        raise FormatError(f"{source}: corrupt MAT v{version} file (a variable claims more "
                          "memory than is available)") from e
    except Exception as e:  # scipy/h5py raise many types on corrupt input
        detail = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise FormatError(f"{source}: corrupt or truncated MAT v{version} file ({detail})") from e
    structs = [k for k, v in loaded.items() if isinstance(v, dict) and "signals" not in v]
    try:
        data, channels, fs_used, t0 = _build(_select(loaded, variables, source), source, fs,
                                             allow_nan)
    except DataError as e:
        if variables is None and len(structs) > 1:
            raise DataError(f"{e}; the file holds structs {', '.join(structs)}: read one "
                            "with variables=NAME (--var)") from e
        raise
    prov = Provenance(source=source, sha256=file_sha256(p), reader=FORMAT)
    return Record(data, fs_used, channels, provenance=prov, t0=t0, id=p.stem)


# -- writing ------------------------------------------------------------------


def _struct_name(record: Record) -> str:
    name = re.sub(r"\W", "_", record.id or "run")
    if not name or not name[0].isalpha():
        name = "run_" + name
    name = name[:63]
    return "run" if name in _FS_NAMES + _T0_NAMES + _TIME_NAMES else name


def write(record: Record, path: str | os.PathLike, *, version: str = "5") -> None:
    """Write a Record as a MATLAB file, atomically.

    Layout: ``fs`` and ``t0`` scalars and one Simulink-style struct (named
    after the record id) whose ``signals(k)`` hold ``values`` (N x 1),
    ``label`` (the channel name, any characters) and ``unit``; ``time`` is
    left empty so the sample rate stays exact. In MATLAB:
    ``S = load(file); S.<id>.signals(2).values``.

    Parameters
    ----------
    record : Record
    path : path-like
    version : {"5", "7.3"}
        ``"5"`` via scipy.io (files up to 2 GB), ``"7.3"`` HDF5 via h5py.
    """
    from ..core import check_option
    from ..files import atomic_path

    check_option("MAT version", version, ("5", "7.3"))
    name = _struct_name(record)
    with atomic_path(path) as tmp:
        if version == "5":
            _write_v5(record, tmp, name)
        else:
            _write_v73(record, tmp, name)


def _write_v5(record: Record, tmp: Path, name: str) -> None:
    from scipy.io import savemat

    sig = np.zeros((1, record.n_channels),
                   dtype=[("values", object), ("label", object), ("unit", object)])
    for k, c in enumerate(record.channels):
        sig[0, k]["values"] = np.ascontiguousarray(record.data[:, k]).reshape(-1, 1)
        sig[0, k]["label"] = c.name
        sig[0, k]["unit"] = c.unit
    savemat(tmp, {"fs": float(record.fs), "t0": float(record.t0),
                  name: {"time": np.zeros((0, 0)), "signals": sig}},
            format="5", do_compression=False, oned_as="column")


def _h5_char(parent, key: str, text: str):
    codes = np.array([ord(c) for c in text], dtype=np.uint16)
    if codes.size == 0:
        d = parent.create_dataset(key, data=np.array([0, 0], dtype=np.uint64))
        d.attrs["MATLAB_empty"] = np.uint8(1)
    else:
        d = parent.create_dataset(key, data=codes.reshape(-1, 1))  # MATLAB 1xL
    d.attrs["MATLAB_class"] = np.bytes_("char")
    d.attrs["MATLAB_int_decode"] = np.int32(2)
    return d


def _h5_double(parent, key: str, values: np.ndarray):
    d = parent.create_dataset(key, data=np.asarray(values, dtype=np.float64))
    d.attrs["MATLAB_class"] = np.bytes_("double")
    return d


def _write_v73(record: Record, tmp: Path, name: str) -> None:
    import h5py

    with h5py.File(tmp, "w", userblock_size=_V73_USERBLOCK, libver="earliest") as f:
        _h5_double(f, "fs", np.array([[record.fs]]))
        _h5_double(f, "t0", np.array([[record.t0]]))
        g = f.create_group(name)
        g.attrs["MATLAB_class"] = np.bytes_("struct")
        _set_field_order(g, ["time", "signals"])
        empty = g.create_dataset("time", data=np.array([0, 0], dtype=np.uint64))
        empty.attrs["MATLAB_class"] = np.bytes_("double")
        empty.attrs["MATLAB_empty"] = np.uint8(1)
        sig = g.create_group("signals")
        sig.attrs["MATLAB_class"] = np.bytes_("struct")
        _set_field_order(sig, ["values", "label", "unit"])
        refs = f.create_group("#refs#")
        fields = {"values": [], "label": [], "unit": []}
        for k, c in enumerate(record.channels):
            # MATLAB N x 1 column is stored as HDF5 shape (1, N)
            fields["values"].append(_h5_double(refs, f"v{k}", record.data[:, k][None, :]).ref)
            fields["label"].append(_h5_char(refs, f"l{k}", c.name).ref)
            fields["unit"].append(_h5_char(refs, f"u{k}", c.unit).ref)
        for key, rs in fields.items():
            # 1 x K struct array -> HDF5 shape (K, 1) of references
            sig.create_dataset(key, data=np.array(rs, dtype=h5py.ref_dtype).reshape(-1, 1))
    header = (
        f"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: "
        f"{_dt.datetime.now(_dt.timezone.utc):%a %b %d %H:%M:%S %Y} HDF5 schema 1.00 ."
    ).encode("ascii")
    block = header.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02" + b"IM"
    with open(tmp, "r+b") as fh:
        fh.write(block.ljust(128, b"\x00"))
