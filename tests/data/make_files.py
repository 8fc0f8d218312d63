"""Rebuild the small MAT, UFF and TDMS test files under tests/data/.

Run from the project root::

    /work/venv/bin/python tests/data/make_files.py

Every file holds known signals so tests compare against analytic values:
``FS`` = 200 Hz, ``N`` = 200 samples from ``T0``; ``u = sin(2 pi 5 t)``,
``y = 0.5 cos(2 pi 12 t)``, ``k``-th column of a matrix ``m`` is ``k * t``.
The MAT and TDMS files are written with the format libraries directly, in
the layouts MATLAB, Simulink and LabVIEW produce, not with sysid's own
writers, so the readers are tested on files sysid did not make. The UFF
FRF file holds a known SDOF receptance with its coherence.

Not rebuilt here: ``mat/damaged_attribute_hang.mat`` and
``mat/damaged_attribute_crash.mat``, v7.3 files (``sysid.io.mat.write``) with
two or three bytes changed in a ``MATLAB_fields`` attribute, found by fuzzing:
reading that attribute makes libhdf5 loop forever or crash the interpreter.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FS = 200.0
N = 200
T0 = 0.0
#: SDOF receptance of the UFF FRF file: m, c, k and its frequency lines.
SDOF_M, SDOF_C, SDOF_K = 1.0, 2.0, 4.0e4          # fn = 31.83 Hz, zeta = 0.005
FRF_DF, FRF_N = 0.5, 161                           # 0 .. 80 Hz


def time_vector(n: int = N, fs: float = FS, t0: float = T0) -> np.ndarray:
    return t0 + np.arange(n) / fs


def signal_u(t):
    return np.sin(2 * np.pi * 5.0 * t)


def signal_y(t):
    return 0.5 * np.cos(2 * np.pi * 12.0 * t)


def sdof_receptance(f):
    w = 2 * np.pi * np.asarray(f, dtype=float)
    return 1.0 / (SDOF_K - SDOF_M * w**2 + 1j * SDOF_C * w)


def sdof_coherence(f):
    """A made-up but smooth coherence: 0.99 except a dip at the resonance."""
    fn = np.sqrt(SDOF_K / SDOF_M) / (2 * np.pi)
    return 0.99 - 0.3 * np.exp(-((np.asarray(f) - fn) / 2.0) ** 2)


# -- MAT ----------------------------------------------------------------------


def savemat(path: Path, variables: dict, **kwargs) -> None:
    """scipy's savemat with a fixed header text, so rebuilt files are byte-identical."""
    from scipy.io import savemat as _savemat

    _savemat(path, variables, **kwargs)
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 5.0 MAT-file, written by tests/data/make_files.py".ljust(116))


def make_mat(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    t = time_vector()
    u, y = signal_u(t), signal_y(t)
    m = np.vstack([t, 2 * t, 3 * t])            # 3 x N like the F-16 Acceleration
    # F-16 layout: row vectors, a 3 x N matrix, Fs as uint16, no time vector
    savemat(out / "gvt_like.mat", {"u": u[None, :], "y": y[None, :], "m": m,
                                   "Fs": np.array([[FS]], dtype=np.uint16)})
    # column vectors with a time vector, a unit-less scalar and a string to skip
    savemat(out / "with_time.mat", {"t": t[:, None], "u": u[:, None], "y": y[:, None],
                                    "gain": 3.0, "note": "run 4, +Foam"})
    # Simulink "structure with time": signals(k).values/label plus a unit field
    sig = np.zeros((1, 2), dtype=[("values", object), ("dimensions", object),
                                  ("label", object), ("unit", object)])
    sig[0, 0] = (u[:, None], 1.0, "cmd", "deg")
    sig[0, 1] = (np.c_[t, 2 * t], 2.0, "acc", "g")
    savemat(out / "simulink.mat", {"logsout": {"time": t[:, None], "signals": sig,
                                               "blockName": "model/Scope"}})
    # bad inputs
    savemat(out / "no_rate.mat", {"u": u, "y": y})
    bad = u.copy()
    bad[17] = np.nan
    savemat(out / "nan.mat", {"u": bad[None, :], "fs": FS})
    tb = t.copy()
    tb[50] = tb[48]
    savemat(out / "time_backwards.mat", {"t": tb, "u": u})
    savemat(out / "length_mismatch.mat", {"t": t, "u": u, "y": y[:150]})
    savemat(out / "duplicate.mat", {"a": np.c_[u, y], "a_1": u, "fs": FS})
    savemat(out / "rate_contradicts_time.mat", {"t": t, "u": u, "fs": 1000.0})
    write_v73_plain(out / "v73_plain.mat", t, u, m)
    data = (out / "gvt_like.mat").read_bytes()
    (out / "truncated.mat").write_bytes(data[: len(data) // 2])
    (out / "garbage.mat").write_bytes(np.random.default_rng(1).bytes(3000))


def write_v73_plain(path: Path, t, u, m) -> None:
    """A v7.3 file laid out as MATLAB's ``save -v7.3`` does (transposed datasets)."""
    import h5py

    with h5py.File(path, "w", userblock_size=512) as f:
        for name, value, cls in [("t", t[None, :], "double"), ("u", u[None, :], "double"),
                                 ("m", m, "double"),
                                 ("fs", np.array([[200]], dtype=np.uint16), "uint16")]:
            d = f.create_dataset(name, data=np.ascontiguousarray(np.asarray(value).T))
            d.attrs["MATLAB_class"] = np.bytes_(cls)
        d = f.create_dataset("label", data=np.array([[ord(c)] for c in "sweep"], dtype=np.uint16))
        d.attrs["MATLAB_class"] = np.bytes_("char")
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created by make_files.py HDF5 "
                 b"schema 1.00 .".ljust(116) + b"\x00" * 8 + b"\x00\x02IM")


# -- UFF ----------------------------------------------------------------------


def _uff58(func_type, data, x, *, binary, id1, rsp, ref=("NONE", 0, 0), units=("NONE", "NONE"),
           even=True, abscissa=17):
    return {
        "type": 58, "binary": binary, "func_type": func_type, "id1": id1, "id2": "make_files",
        "id3": "01-JAN-26 00:00:00", "id4": "NONE", "id5": "NONE",
        "func_id": 0, "ver_num": 0, "load_case_id": 0,
        "rsp_ent_name": rsp[0], "rsp_node": rsp[1], "rsp_dir": rsp[2],
        "ref_ent_name": ref[0], "ref_node": ref[1], "ref_dir": ref[2],
        "abscissa_spacing": int(even), "abscissa_spec_data_type": abscissa,
        "ordinate_spec_data_type": 12, "orddenom_spec_data_type": 13 if func_type == 4 else 0,
        "z_axis_spec_data_type": 0,
        "ordinate_axis_units_lab": units[0], "orddenom_axis_units_lab": units[1],
        "data": data, "x": x,
    }


def _write_uff(path: Path, dsets) -> None:
    import pyuff

    if path.exists():
        path.unlink()
    path.touch()
    pyuff.UFF(str(path)).write_sets(dsets, mode="add")


def make_uff(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    t = time_vector()
    u, y = signal_u(t), signal_y(t)
    for binary, name in [(0, "time_ascii.uff"), (1, "time_binary.uff")]:
        _write_uff(out / name, [
            _uff58(1, u, t, binary=binary, id1="force", rsp=("HAMMER", 1, 3), units=("N", "")),
            _uff58(1, y, t, binary=binary, id1="acc", rsp=("PT", 12, -3), units=("m/s^2", "")),
        ])
    # same ID line on two DOFs: names fall back to entity:node+dir
    _write_uff(out / "same_id.uff", [
        _uff58(1, u, t, binary=0, id1="Accel", rsp=("PT", 1, 3)),
        _uff58(1, y, t, binary=0, id1="Accel", rsp=("PT", 2, 3)),
    ])
    f = np.arange(FRF_N) * FRF_DF
    h = sdof_receptance(f)
    _write_uff(out / "frf_ascii.uff", [
        _uff58(4, h, f, binary=0, id1="H 2+Z/1+Z", rsp=("NONE", 2, 3), ref=("NONE", 1, 3),
               units=("m", "N"), abscissa=18),
        _uff58(6, sdof_coherence(f), f, binary=0, id1="COH 2+Z/1+Z", rsp=("NONE", 2, 3),
               ref=("NONE", 1, 3), abscissa=18),
    ])
    _write_uff(out / "frf_binary.uff", [
        _uff58(4, h, f, binary=1, id1="H", rsp=("tip", 2, 3), ref=("hammer", 1, 3),
               units=("m", "N"), abscissa=18),
        _uff58(4, 2 * h, f, binary=1, id1="H", rsp=("root", 3, 3), ref=("hammer", 1, 3),
               units=("m", "N"), abscissa=18),
    ])
    # bad inputs
    _write_uff(out / "mixed_abscissa.uff", [
        _uff58(1, u, t, binary=0, id1="a", rsp=("A", 1, 1)),
        _uff58(1, y[:100], t[:100] * 2, binary=0, id1="b", rsp=("B", 2, 1)),
    ])
    # pyuff writes NaN as 0.0 (nan_to_num), so put the NaN in the text afterwards
    bad = u.copy()
    bad[33] = 12345.0
    _write_uff(out / "nan.uff", [_uff58(1, bad, t, binary=0, id1="force", rsp=("F", 1, 3))])
    text = (out / "nan.uff").read_text()
    (out / "nan.uff").write_text(text.replace(f"{12345.0:20.11e}", f"{'NaN':>20}", 1))
    tb = t.copy()
    tb[10], tb[11] = tb[11], tb[10]
    _write_uff(out / "time_backwards.uff",
               [_uff58(1, u, tb, binary=1, id1="force", rsp=("F", 1, 3), even=False)])
    _write_uff(out / "duplicate.uff", [
        _uff58(1, u, t, binary=0, id1="a", rsp=("A", 1, 1)),
        _uff58(1, y, t, binary=0, id1="a", rsp=("A", 1, 1)),
    ])
    for src, dst in [("time_ascii.uff", "truncated_ascii.uff"),
                     ("time_binary.uff", "truncated_binary.uff")]:
        data = (out / src).read_bytes()
        (out / dst).write_bytes(data[: int(len(data) * 0.7)])
    (out / "garbage.uff").write_bytes(np.random.default_rng(2).bytes(3000))


# -- TDMS ---------------------------------------------------------------------


def make_tdms(out: Path) -> None:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    out.mkdir(parents=True, exist_ok=True)
    t = time_vector()
    u, y = signal_u(t), signal_y(t)

    def wf(group, name, data, unit="", inc=1 / FS, offset=T0):
        return ChannelObject(group, name, data, properties={
            "wf_increment": inc, "wf_start_offset": offset, "wf_samples": len(data),
            "unit_string": unit, "NI_ChannelName": name})

    def save(name, objs, segments=1):
        with TdmsWriter(str(out / name)) as w:
            if segments == 1:
                w.write_segment(objs)
            else:  # LabVIEW appends one segment per acquisition block
                half = len(t) // 2
                for part in (slice(0, half), slice(half, None)):
                    w.write_segment([o if not isinstance(o, ChannelObject) else
                                     ChannelObject(o.group, o.channel, o.data[part], o.properties)
                                     for o in objs])

    root = RootObject(properties={"name": "daq run"})
    save("waveform.tdms", [root, GroupObject("Analog"), wf("Analog", "force", u, "N"),
                           wf("Analog", "accel", y, "g")], segments=2)
    # the same channel name in two groups: named group/channel
    save("two_groups.tdms", [root, wf("Wing", "accel", u, "g"), wf("Tail", "accel", y, "g"),
                             wf("Tail", "strain", y, "ue")])
    # no waveform properties: a time channel gives the rate
    save("time_channel.tdms", [root, ChannelObject("Log", "time", t),
                               ChannelObject("Log", "pos", u, properties={"unit_string": "deg"})])
    save("no_rate.tdms", [root, ChannelObject("Log", "pos", u)])
    # bad inputs
    save("length_mismatch.tdms", [root, wf("A", "u", u), wf("A", "y", y[:150])])
    save("increment_mismatch.tdms", [root, wf("A", "u", u), wf("A", "y", y, inc=1 / 400)])
    bad = u.copy()
    bad[5] = np.nan
    save("nan.tdms", [root, wf("A", "u", bad)])
    tb = t.copy()
    tb[20] = tb[19] - 0.001
    save("time_backwards.tdms", [root, ChannelObject("Log", "time", tb),
                                 ChannelObject("Log", "pos", u)])
    data = (out / "waveform.tdms").read_bytes()
    (out / "truncated.tdms").write_bytes(data[: len(data) - 100])
    (out / "garbage.tdms").write_bytes(b"TDSm" + np.random.default_rng(3).bytes(3000))


def main() -> None:
    make_mat(HERE / "mat")
    make_uff(HERE / "uff")
    make_tdms(HERE / "tdms")


if __name__ == "__main__":
    main()
