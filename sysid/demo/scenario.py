"""Writes the demo test campaign: raw lab files, ``campaign.toml`` and ``truth.json``.

The campaign is what a small aeroelastic wind-tunnel test produces: a servo
bench test, a ground vibration test with an impact hammer in four
foam/tip-mass configurations, and wind-tunnel runs (sweeps, dwell-then-stop
runs, gust runs) at several dynamic pressures. Each run is simulated from
the article in :mod:`sysid.demo.article` with sensor noise, quantisation,
servo delays and wind-tunnel turbulence, and written in the layout a lab
logger would use (CSV with a time column, CSV without one, TSV, MAT v5 with
``Fs`` or a time vector, UFF 58 ASCII and binary, TDMS). Nothing is
ingested here.

Everything is deterministic for a seed: the same seed gives the same bytes.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import scipy.io
import scipy.signal

from ..core import json_default
from ..errors import ParameterError
from ..io.toml import InlineTable, dumps
from ..store import atomic_path
from . import simulation as sim
from .notebook import notebook_json
from .article import (
    BENCH_SERVO,
    CONFIGS,
    SENSORS,
    SERVOS,
    AeroelasticArticle,
    WingStructure,
)

__all__ = ["write_demo", "demo_article", "ONSET_RANGE", "CAMPAIGN_NAME", "TUNNEL_FS", "BENCH_FS", "HAMMER_FS"]

CAMPAIGN_NAME = "demo"
TUNNEL_FS = 200.0
BENCH_FS = 1000.0
HAMMER_FS = 2000.0
#: Unmeasured wind-tunnel turbulence, as a gust angle entering like the vane.
TURBULENCE = {"rms_deg": 0.05, "dryden_tau_s": 0.05,
              "description": "unmeasured free-stream turbulence (deg of gust angle) through "
                             "the gust-vane column of B; zero effect wind-off"}
#: The turbulence runs: the tunnel's turbulence grid installed (a gust angle of
#: 0.5 deg rms, small eddies: Dryden time scale 0.02 s, so its spectrum reaches the
#: second bending at ~10 Hz), every surface held; the logger records the responses
#: at OMA_FS for OMA_DURATION_S (some 12000 cycles of the second bending, 20 minutes).
GRID_TURBULENCE = {"rms_deg": 0.5, "dryden_tau_s": 0.02,
                   "description": "turbulence grid installed: free-stream turbulence (deg of "
                                  "gust angle) through the gust-vane column of B, surfaces "
                                  "held; the only excitation of the turbulence runs"}
OMA_FS = 50.0
OMA_DURATION_S = 1200.0
SURFACES = AeroelasticArticle.INPUTS


@dataclass
class _Run:
    """One run: its manifest entry, its channels and its truth."""

    id: str
    file: str
    kind: str
    fmt: str
    fs: float
    channels: dict            # name -> ndarray (file order)
    units: dict               # name -> unit
    roles: dict               # name -> role
    tags: dict
    truth: dict
    manifest_fs: float | None = None
    description: str = ""


@contextlib.contextmanager
def _output(path: Path) -> Iterator[Path]:
    """``atomic_path`` whose file ends up world-readable like any raw log."""
    with atomic_path(path) as tmp:
        yield tmp
        tmp.chmod(0o644)


def _rng(seed: int, run_id: str) -> np.random.Generator:
    # keyed by the run id so adding a run never changes the others
    return np.random.default_rng([seed, zlib.crc32(run_id.encode())])


# -- simulation of one wind-tunnel run ------------------------------------

def _surfaces(t: np.ndarray, fs: float, commands: dict[str, Callable]) -> tuple[dict, dict]:
    """Logged commands and true surface deflections of the four servos."""
    cmd_sensor = SENSORS["cmd"]
    logged, surf = {}, {}
    for name in SURFACES:
        servo = SERVOS[name]
        if name in commands:
            f = commands[name]
            logged[name] = cmd_sensor.quantize(f(t))
            delayed = cmd_sensor.quantize(f(t - servo.delay_s))
            x = sim.simulate(servo.ss(), delayed[None, :], fs)[0]
            surf[name] = sim.backlash(x, servo.backlash_deg)
        else:
            surf[name] = np.zeros_like(t)
    return logged, surf


def _tunnel_run(article: AeroelasticArticle, q_frac: float, duration: float,
                commands: dict[str, Callable], rng: np.random.Generator,
                acc_matrix: bool = False,
                turbulence: dict | None = None) -> tuple[dict, dict, dict]:
    fs = TUNNEL_FS
    t = np.arange(int(round(duration * fs))) / fs
    logged, surf = _surfaces(t, fs, commands)
    turb = np.zeros_like(t)
    tb = turbulence or TURBULENCE
    if q_frac > 0:
        turb = sim.dryden_gust(t.size, fs, tb["dryden_tau_s"], tb["rms_deg"], rng)
    u = np.vstack([surf[n] + (turb if n == "gust_vane" else 0.0) for n in SURFACES])
    y = sim.simulate(article.plant(q_frac), u, fs)
    ch, units, roles = {}, {}, {}
    for name in commands:
        ch[f"{name}_cmd"] = logged[name]
        units[f"{name}_cmd"] = "deg"
        roles[f"{name}_cmd"] = "reference"
    for name in SURFACES:
        ch[name] = SENSORS[name].measure(surf[name], rng)
        units[name] = "deg"
        roles[name] = "input"
    for k, name in enumerate(article.OUTPUTS):
        ch[name] = SENSORS[name].measure(y[k], rng)
        units[name] = SENSORS[name].unit
        roles[name] = "output"
    if acc_matrix:  # the logger stores the two tip accelerometers as one 2xN matrix
        for k, name in enumerate(("acc_fwd", "acc_aft"), start=1):
            ch[f"acc_{k}"] = ch.pop(name)
            units[f"acc_{k}"] = units.pop(name)
            roles[f"acc_{k}"] = roles.pop(name)
    return ch, units, roles


def _plant_truth(article: AeroelasticArticle, q_frac: float) -> dict:
    return {"q_frac": q_frac, "modes": [m.to_dict() for m in article.modes(q_frac)]}


# -- the runs -------------------------------------------------------------

def _bench_runs(seed: int) -> list[_Run]:
    runs = []
    servo = BENCH_SERVO
    specs = [
        ("servo-sweep", "raw/servo_sweep.csv", "sweep", 60.0,
         sim.log_sweep(0.1, 10.0, 0.5, 59.5, 15.0), {"f0_hz": 0.1, "f1_hz": 10.0,
                                                      "type": "exponential sine sweep"}),
        ("servo-step", "raw/servo_step.csv", "step", 10.0,
         sim.steps([1.0, 4.0, 7.0], [10.0, -10.0, 0.0]),
         {"step_times_s": [1.0, 4.0, 7.0], "levels_deg": [10.0, -10.0, 0.0]}),
    ]
    for run_id, file, kind, duration, cmd, excitation in specs:
        rng = _rng(seed, run_id)
        t = np.arange(int(round(duration * BENCH_FS))) / BENCH_FS
        cmd_sensor = SENSORS["cmd"]
        logged = cmd_sensor.quantize(cmd(t))
        delayed = cmd_sensor.quantize(cmd(t - servo.delay_s))
        pos = sim.simulate(servo.ss(), delayed[None, :], BENCH_FS)[0]
        pos = SENSORS["pos"].measure(pos, rng)
        amp = 15.0 if kind == "sweep" else 10.0
        runs.append(_Run(
            id=run_id, file=file, kind=kind, fmt="csv" if kind == "sweep" else "csv-no-time",
            fs=BENCH_FS, channels={"cmd": logged, "pos": pos},
            units={"cmd": "deg", "pos": "deg"}, roles={"cmd": "input", "pos": "output"},
            tags={"config": "bench", "amplitude_deg": amp},
            truth={"servo": "bench", "input": "cmd", "output": "pos",
                   "delay_s": servo.delay_s, "modes": [servo.mode.to_dict()],
                   "excitation": excitation},
            manifest_fs=None if kind == "sweep" else BENCH_FS,
            description=("Servo bench: exponential sweep 0.1-10 Hz at 15 deg, command and "
                         "potentiometer" if kind == "sweep" else
                         "Servo bench: steps 0/+10/-10/0 deg; logger writes no time column"),
        ))
    return runs


def _sweep_run(article, seed, run_id, file, fmt, surface, amplitude, q_frac,
               acc_matrix=False, tags_extra=None, purpose="") -> _Run:
    rng = _rng(seed, run_id)
    cmd = sim.log_sweep(0.2, 12.0, 0.5, 59.5, amplitude)
    ch, units, roles = _tunnel_run(article, q_frac, 60.0, {surface: cmd}, rng, acc_matrix)
    extra = {"channel_map": {"acc_1": "acc_fwd", "acc_2": "acc_aft"}} if acc_matrix else {}
    return _Run(
        id=run_id, file=file, kind="sweep", fmt=fmt, fs=TUNNEL_FS, channels=ch,
        units=units, roles=roles,
        tags={"q_frac": q_frac, "amplitude_deg": amplitude, "surface": surface,
              **(tags_extra or {})},
        truth={**_plant_truth(article, q_frac), "input": surface,
               "delay_s": SERVOS[surface].delay_s,
               "excitation": {"type": "exponential sine sweep", "f0_hz": 0.2, "f1_hz": 12.0,
                              "t0_s": 0.5, "t1_s": 59.5, "amplitude_deg": amplitude},
               **extra},
        description=f"{surface} sweep 0.2-12 Hz at {amplitude:g} deg, q_frac {q_frac:g}"
                    + (f" ({purpose})" if purpose else ""),
    )


def _tunnel_runs(article: AeroelasticArticle, seed: int) -> list[_Run]:
    runs: list[_Run] = []
    for amp in (2.0, 5.0, 10.0):
        runs.append(_sweep_run(article, seed, f"ail-sweep-a{int(amp):02d}",
                               f"raw/aileron_sweep_{int(amp):02d}deg.mat", "mat-fs",
                               "aileron_out", amp, 0.6, acc_matrix=True,
                               purpose="amplitude series; tip accelerometers as matrix acc"))
    for k in range(5):
        q = round(0.2 * k, 1)
        run_id = f"dwell-q{int(round(q * 10)):02d}"
        rng = _rng(seed, run_id)
        b1 = article.modes(q)[1]
        freq = round(b1.freq_damped_hz, 2)
        cmd, t_stop = sim.dwell_then_stop(freq, 0.5, 15.0, 4.0)
        ch, units, roles = _tunnel_run(article, q, 35.0, {"aileron_out": cmd}, rng)
        runs.append(_Run(
            id=run_id, file=f"raw/dwell_q{int(round(q * 10)):02d}.csv", kind="dwell",
            fmt="csv", fs=TUNNEL_FS, channels=ch, units=units, roles=roles,
            tags={"q_frac": q, "amplitude_deg": 4.0, "surface": "aileron_out",
                  "dwell_freq_hz": freq},
            truth={**_plant_truth(article, q), "input": "aileron_out",
                   "delay_s": SERVOS["aileron_out"].delay_s,
                   "excitation": {"type": "sine dwell then abrupt stop at a crest",
                                  "dwell_freq_hz": freq, "amplitude_deg": 4.0,
                                  "t_stop_s": t_stop,
                                  "surface_stop_s": t_stop + SERVOS["aileron_out"].delay_s},
                   "free_decay": {"mode": "bending1", "from_s": t_stop,
                                  "duration_s": 35.0 - t_stop,
                                  "also_ringing": "bending2"}},
            description=f"aileron_out dwell at {freq:g} Hz (first bending), 4 deg, stopped at "
                        f"{t_stop:.2f} s, free decay; q_frac {q:g}",
        ))
    for k in range(6):
        q = round(0.2 * k, 1)
        runs.append(_sweep_run(article, seed, f"elev-sweep-q{int(round(q * 10)):02d}",
                               f"raw/elevator_sweep_q{int(round(q * 10)):02d}.mat", "mat-t",
                               "elevator", 3.0, q))
    # the flutter-clearance series: at each dynamic pressure an aileron sweep
    # (first bending) beside the elevator sweep (pitch)
    for k in range(6):
        q = round(0.2 * k, 1)
        runs.append(_sweep_run(article, seed, f"ail-sweep-q{int(round(q * 10)):02d}",
                               f"raw/aileron_sweep_q{int(round(q * 10)):02d}.mat", "mat-t",
                               "aileron_out", 5.0, q, purpose="flutter clearance"))
    for surface, fmt, ext, amp in (("elevator", "csv", "csv", 3.0),
                                   ("aileron_in", "tdms", "tdms", 5.0),
                                   ("aileron_out", "mat-fs", "mat", 5.0)):
        runs.append(_sweep_run(article, seed, f"adjust-{surface.replace('_', '-')}",
                               f"raw/adjust_{surface}.{ext}", fmt, surface, amp, 0.6,
                               tags_extra={"purpose": "model adjustment"},
                               purpose="model adjustment"))
    # gust runs: at q 0.4 and 0.8, and two at the model adjustment's q 0.6 (the vane
    # column is fitted to one, the other is left for validation)
    for q, run_id in ((0.4, "gust-q04"), (0.8, "gust-q08"), (0.6, "gust-q06"),
                      (0.6, "gust-q06b")):
        rng = _rng(seed, run_id)
        n = int(60.0 * TUNNEL_FS)
        t = np.arange(n) / TUNNEL_FS
        vane = sim.dryden_gust(n, TUNNEL_FS, 0.15, 3.0, rng) * sim.taper(t, 0.5, 59.5, 1.0)
        ch, units, roles = _tunnel_run(article, q, 60.0,
                                       {"gust_vane": sim.sampled(t, vane)}, rng)
        runs.append(_Run(
            id=run_id, file=f"raw/{run_id.replace('-', '_')}.tsv", kind="gust",
            fmt="tsv", fs=TUNNEL_FS, channels=ch, units=units, roles=roles,
            tags={"q_frac": q, "amplitude_deg": 3.0, "surface": "gust_vane"},
            truth={**_plant_truth(article, q), "input": "gust_vane",
                   "delay_s": SERVOS["gust_vane"].delay_s,
                   "excitation": {"type": "Dryden-filtered random vane command",
                                  "dryden_tau_s": 0.15, "rms_deg": 3.0}},
            description=f"gust vane driven by Dryden-filtered noise (3 deg rms), q_frac {q:g}",
        ))
    runs += _turbulence_runs(article, seed)
    return runs


def _turbulence_runs(article: AeroelasticArticle, seed: int) -> list[_Run]:
    """Turbulence runs at each wind-on dynamic pressure: no surface moves, the grid's
    turbulence is the only excitation (output-only modal analysis of the second
    bending, which the servos cannot drive). Simulated at the tunnel rate, logged
    at OMA_FS through the logger's anti-alias filter (polyphase, zero phase)."""
    runs = []
    step = int(round(TUNNEL_FS / OMA_FS))
    for k in range(1, 6):
        q = round(0.2 * k, 1)
        run_id = f"turb-q{int(round(q * 10)):02d}"
        ch, units, roles = _tunnel_run(article, q, OMA_DURATION_S, {}, _rng(seed, run_id),
                                       turbulence=GRID_TURBULENCE)
        keep = list(article.OUTPUTS)
        # a 24-bit logger's samples: single precision holds them
        ch = {n: scipy.signal.resample_poly(ch[n], 1, step).astype(np.float32) for n in keep}
        runs.append(_Run(
            id=run_id, file=f"raw/turbulence_q{int(round(q * 10)):02d}.mat", kind="gust",
            fmt="mat-fs", fs=OMA_FS, channels=ch, units={n: units[n] for n in keep},
            roles={n: roles[n] for n in keep},
            tags={"q_frac": q, "excitation": "turbulence", "surface": "none"},
            truth={**_plant_truth(article, q),
                   "excitation": {"type": "tunnel turbulence with the grid installed, no "
                                  "surface moving", **{k: v for k, v in GRID_TURBULENCE.items()
                                                        if k != "description"}},
                   "logged_fs_hz": OMA_FS},
            description=f"turbulence grid, surfaces held, {OMA_DURATION_S:g} s of responses "
                        f"at {OMA_FS:g} Hz; q_frac {q:g}",
        ))
    return runs


def _hammer_runs(structure: WingStructure, seed: int) -> tuple[list[_Run], dict]:
    runs = []
    double = {"run": "hammer-nofoam-tip", "hit": 1, "delay_s": 0.025, "ratio": 0.35}
    for config in CONFIGS:
        foam = config.startswith("+Foam")
        tip = config.endswith("+Tip")
        run_id = f"hammer-{'foam' if foam else 'nofoam'}-{'tip' if tip else 'notip'}"
        rng = _rng(seed, run_id)
        spacing, duration = (11.0, 36.0) if foam else (20.0, 62.0)
        hits = []
        for k in range(3):
            hits.append({"t_s": round(2.0 + k * spacing + rng.uniform(-0.3, 0.3), 4),
                         "peak_n": round(rng.uniform(20.0, 40.0), 2),
                         "width_s": round(rng.uniform(0.0025, 0.0035), 5), "double": False})
        pulses = [dict(h) for h in hits]
        if run_id == double["run"]:
            h = hits[double["hit"]]
            h["double"] = True
            h["second_pulse"] = {"t_s": round(h["t_s"] + double["delay_s"], 4),
                                 "peak_n": round(double["ratio"] * h["peak_n"], 2),
                                 "width_s": h["width_s"]}
            pulses.append(h["second_pulse"])
        t = np.arange(int(round(duration * HAMMER_FS))) / HAMMER_FS
        force = sim.hammer_force(t, pulses)
        acc = sim.simulate(structure.system(config), force[None, :], HAMMER_FS)[0]
        runs.append(_Run(
            id=run_id, file=f"raw/hammer_{'foam' if foam else 'nofoam'}_"
                            f"{'tip' if tip else 'notip'}.uff",
            kind="impact", fmt="uff-binary" if not foam else "uff-ascii", fs=HAMMER_FS,
            channels={"force": SENSORS["force"].measure(force, rng),
                      "acc_tip": SENSORS["acc_tip"].measure(acc, rng)},
            units={"force": "N", "acc_tip": "m/s^2"},
            roles={"force": "force", "acc_tip": "response"},
            tags={"config": config, "q_frac": 0.0},
            truth={"config": config, "modes": [m.to_dict() for m in structure.modes(config)],
                   "hits": hits, "n_hits": len(hits),
                   "delay_s": 0.0,
                   "note": "pitch pivot locked; force and response sampled simultaneously; "
                           "hits are impact events, a double hit is one event with a "
                           "second pulse"},
            description=f"impact hammer at mid-span, tip accelerometer, 3 hits, {config}"
                        + (" (one double hit)" if run_id == double["run"] else ""),
        ))
    return runs, double


# -- writers --------------------------------------------------------------

_MAT_HEADER = b"MATLAB 5.0 MAT-file, Platform: sysid demo logger, Created by: sysid.demo"


def _write_table(path: Path, run: _Run, *, sep: str, time_header: str | None,
                 unit_style: str) -> None:
    names = list(run.channels)
    if unit_style == "brackets":
        head = [f"{n} [{run.units[n]}]" for n in names]
    else:
        head = [f"{n} ({run.units[n]})" for n in names]
    cols = [run.channels[n] for n in names]
    fmts = ["%.7g"] * len(cols)
    if time_header is not None:
        n = cols[0].size
        head.insert(0, time_header)
        cols.insert(0, np.arange(n) / run.fs)
        fmts.insert(0, "%.3f")
    buf = io.StringIO()
    buf.write(sep.join(head) + "\n")
    # what np.savetxt writes, three times faster: rows of Python floats, not numpy scalars
    row = sep.join(fmts)
    buf.writelines(row % r + "\n" for r in map(tuple, np.column_stack(cols).tolist()))
    with _output(path) as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8", newline="")


def _write_mat(path: Path, run: _Run, *, time_vector: bool) -> None:
    variables: dict[str, Any] = {}
    if time_vector:
        n = next(iter(run.channels.values())).size
        variables["t"] = np.arange(n) / run.fs
    else:
        variables["Fs"] = np.float64(run.fs)
    acc = [n for n in run.channels if n.startswith("acc_") and n[4:].isdigit()]
    for name, x in run.channels.items():
        if name not in acc:
            variables[name] = x
    if acc:
        variables["acc"] = np.vstack([run.channels[n] for n in sorted(acc)])
    buf = io.BytesIO()
    scipy.io.savemat(buf, variables, do_compression=False, oned_as="row")
    raw = bytearray(buf.getvalue())
    # scipy stamps the creation time into the 116-byte header text; a fixed
    # text keeps the bytes deterministic
    raw[:116] = _MAT_HEADER.ljust(116, b" ")
    with _output(path) as tmp:
        tmp.write_bytes(bytes(raw))


def _write_tdms(path: Path, run: _Run) -> None:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    objs = [RootObject({"name": run.id, "description": "sysid demo wind-tunnel logger"}),
            GroupObject("WindTunnel", {"q_frac": float(run.tags["q_frac"])})]
    for name, x in run.channels.items():
        objs.append(ChannelObject("WindTunnel", name, np.asarray(x, dtype=np.float64),
                                  properties={"wf_increment": 1.0 / run.fs,
                                              "wf_start_offset": 0.0,
                                              "wf_samples": int(x.size),
                                              "unit_string": run.units[name]}))
    with _output(path) as tmp:
        with TdmsWriter(str(tmp)) as w:
            w.write_segment(objs)


def _write_uff(path: Path, run: _Run, *, binary: bool) -> None:
    import pyuff

    nodes = {"force": (101, 3), "acc_tip": (201, 3)}
    dsets = []
    for name, x in run.channels.items():
        node, direction = nodes[name]
        dsets.append({
            "type": 58, "binary": int(binary), "func_type": 1,
            "id1": name, "id2": f"{run.id} {run.tags['config']}", "id3": "sysid demo GVT",
            "id4": "pitch pivot locked", "id5": "",
            "rsp_ent_name": name, "rsp_node": node, "rsp_dir": direction,
            "ref_ent_name": "hammer", "ref_node": 101, "ref_dir": 3,
            "ord_data_type": 4, "num_pts": int(x.size),
            "abscissa_spacing": 1, "abscissa_min": 0.0, "abscissa_inc": 1.0 / run.fs,
            "abscissa_spec_data_type": 17, "abscissa_axis_lab": "Time",
            "abscissa_axis_units_lab": "s",
            "ordinate_spec_data_type": 13 if name == "force" else 12,
            "ordinate_axis_lab": name, "ordinate_axis_units_lab": run.units[name],
            "orddenom_spec_data_type": 0, "z_axis_spec_data_type": 0,
            "x": np.arange(x.size) / run.fs, "data": np.asarray(x, dtype=np.float64),
        })
    with _output(path) as tmp:
        # pyuff reopens the file by name for binary data; 'add' on an empty
        # file is the mode that keeps the text header it wrote first
        tmp.write_bytes(b"")
        pyuff.UFF(str(tmp)).write_sets(dsets, mode="add")


def _write_run(folder: Path, run: _Run) -> None:
    path = folder / run.file
    if run.fmt == "csv":
        _write_table(path, run, sep=",", time_header="time_s", unit_style="brackets")
    elif run.fmt == "csv-no-time":
        _write_table(path, run, sep=",", time_header=None, unit_style="brackets")
    elif run.fmt == "tsv":
        _write_table(path, run, sep="\t", time_header="Time (s)", unit_style="parens")
    elif run.fmt == "mat-fs":
        _write_mat(path, run, time_vector=False)
    elif run.fmt == "mat-t":
        _write_mat(path, run, time_vector=True)
    elif run.fmt == "tdms":
        _write_tdms(path, run)
    elif run.fmt in ("uff-ascii", "uff-binary"):
        _write_uff(path, run, binary=run.fmt == "uff-binary")
    else:  # pragma: no cover - every run above has one of these
        raise ParameterError(f"run {run.id}: unknown file layout {run.fmt!r}")


# -- manifest, grey-box starting model, truth ------------------------------

ANALYSES = [
    {"id": "servo-tf", "type": "tfest", "runs": ["servo-sweep"], "input": "cmd",
     "output": "pos",
     "models": [{"name": "with zero", "poles": 2, "zeros": 1},
                {"name": "no zero", "poles": 2, "zeros": 0}],
     "band": [0.5, 8.0], "delay": "auto", "validate": "servo-step"},
    {"id": "gust-peaks", "type": "peaks", "select": {"kind": "gust"}, "channel": "strain",
     "count": 3, "band": [0.2, 15.0]},
    {"id": "aileron-frf", "type": "frf",
     "runs": ["ail-sweep-a02", "ail-sweep-a05", "ail-sweep-a10"],
     "input": "aileron_out", "output": ["strain", "pitch"], "band": [0.2, 12.0]},
    {"id": "dwell-damping", "type": "logdec", "select": {"kind": "dwell"},
     "channel": "strain", "start": 16.0, "band": [0.8, 2.5]},
    {"id": "gvt", "type": "hammer", "select": {"kind": "impact"}, "force": "force",
     "response": ["acc_tip"]},
    {"id": "model-adjustment", "type": "greybox",
     "runs": ["adjust-elevator", "adjust-aileron-in", "adjust-aileron-out"],
     "model": "models/aeroelastic_initial.toml"},
    {"id": "damping-trend", "type": "trends", "of": "dwell-damping", "quantity": "zeta",
     "against": "q_frac"},
    {"id": "frequency-trend", "type": "trends", "of": "dwell-damping", "quantity": "freq_hz",
     "against": "q_frac"},
    {"id": "foam-effect", "type": "compare", "of": "gvt", "quantity": "zeta", "near_hz": 1.4,
     "groups": {"no foam": {"config": "-Foam,-Tip"}, "foam": {"config": "+Foam,-Tip"}}},
    {"id": "aileron-amplitude", "type": "linearity",
     "runs": ["ail-sweep-a02", "ail-sweep-a05", "ail-sweep-a10"], "input": "aileron_out",
     "output": "strain", "against": "amplitude_deg", "band": [0.8, 3.0], "nperseg": 4096},
    {"id": "model-vs-test", "type": "correlate", "of": "model-adjustment",
     "model": "models/aeroelastic_initial.toml", "reference_name": "the prior model"},
    {"id": "pitch-modes", "type": "tfest",
     "runs": [f"elev-sweep-q{k:02d}" for k in (0, 2, 4, 6, 8, 10)],
     "input": "elevator", "output": "pitch", "poles": 4, "zeros": 2, "band": [0.2, 4.0]},
    {"id": "bending-modes", "type": "tfest",
     "runs": [f"ail-sweep-q{k:02d}" for k in (0, 2, 4, 6, 8, 10)],
     "input": "aileron_out", "output": "strain", "poles": 4, "zeros": 2, "band": [0.2, 4.0]},
    {"id": "bending-damping-trend", "type": "trends", "of": "bending-modes",
     "quantity": "zeta", "near_hz": 1.42, "against": "q_frac"},
    {"id": "vane-column", "type": "greybox", "runs": ["gust-q06"], "new_input": "gust_vane",
     "model": "models/aeroelastic_initial.toml", "of": "model-adjustment",
     "validate": "gust-q06b"},
    {"id": "turbulence-modes", "type": "oma", "select": {"excitation": "turbulence"},
     "channel": ["acc_fwd", "acc_aft", "strain"], "band": [6.0, 15.0]},
    {"id": "bending2-damping-trend", "type": "trends", "of": "turbulence-modes",
     "quantity": "zeta", "near_hz": 10.3, "against": "q_frac"},
    {"id": "envelope", "type": "flutter", "of": ["pitch-modes", "bending-modes"],
     "against": "q_frac", "pair": {"pitch": 0.3, "bending1": 1.42},
     "runs": [f"{s}-sweep-q{k:02d}" for k in (0, 2, 4, 6, 8, 10) for s in ("elev", "ail")],
     "model": "models/aeroelastic_initial.toml", "band": [0.2, 12.0]},
]


def _manifest(runs: list[_Run]) -> str:
    doc: dict[str, Any] = {
        "name": CAMPAIGN_NAME,
        "description": "Simulated low-cost aeroelastic wind-tunnel model: servo bench, GVT "
                       "with an impact hammer, sweeps, dwells, gust and turbulence runs at "
                       "several dynamic pressures",
        "runs": [], "analyses": [],
    }
    for r in runs:
        run: dict[str, Any] = {"id": r.id, "file": r.file, "kind": r.kind,
                               "description": r.description}
        if r.manifest_fs is not None:
            run["fs"] = float(r.manifest_fs)
        run["channels"] = {name: {"unit": r.units[name], "role": r.roles[name]}
                           for name in r.channels}
        run["tags"] = dict(r.tags)
        doc["runs"].append(run)
    for a in ANALYSES:  # an analysis's tables (select, groups, models) stay on its lines
        doc["analyses"].append({k: _inline(v) for k, v in a.items()})
    return dumps(doc, comments=(
        "Demo campaign: simulated aeroelastic wind-tunnel model (see truth.json).",
        "Written by sysid.demo.write_demo; raw files are never modified."),
        inline_arrays=True, nested_blank_lines=False)


def _inline(v: Any) -> Any:
    if isinstance(v, dict):
        return InlineTable({k: _inline(x) for k, x in v.items()})
    return [_inline(x) for x in v] if isinstance(v, list) else v


def _greybox_models(article: AeroelasticArticle) -> tuple[dict, dict]:
    """True and starting grey-box models at q_frac 0.6 (3 surfaces -> pitch, strain)."""
    q = 0.6
    inputs = ["elevator", "aileron_in", "aileron_out"]
    outputs = ["pitch", "strain"]

    def reduce(a: AeroelasticArticle) -> dict:
        s = a.plant(q)
        iu = [a.INPUTS.index(n) for n in inputs]
        iy = [a.OUTPUTS.index(n) for n in outputs]
        return {"A": np.asarray(s.A), "B": np.asarray(s.B)[:, iu],
                "C": np.asarray(s.C)[iy], "D": np.asarray(s.D)[np.ix_(iy, iu)]}

    truth = reduce(article)
    # the engineer's prior, as a finite-element model gives it: frequencies 12-14%
    # off, damping an order of magnitude too low, control effectiveness 35% too high
    guess = AeroelasticArticle(
        pitch_freq06_hz=0.75, pitch_zeta06=0.02, bend1_freq0_hz=1.58, bend1_dfreq_hz=0.0,
        bend1_zeta0=0.0026, bend1_dzeta=0.0, bend2_freq0_hz=9.0, bend2_dfreq_hz=0.0,
        bend2_zeta0=0.0013, bend2_dzeta=0.0,
        static_gain06=tuple(tuple(1.35 * g for g in row) for row in article.static_gain06),
        coupling=0.7 * article.coupling, coupling_ratio=article.coupling_ratio,
    )
    start = reduce(guess)
    free_a = np.zeros((6, 6), dtype=int)
    free_a[[1, 1, 3, 3, 5, 5], [0, 1, 2, 3, 4, 5]] = 1
    # the aerodynamic pitch/bending coupling (body-freedom flutter) is free too
    free_a[1, 2] = free_a[3, 0] = 1
    start["free_A"] = free_a
    return truth, {"inputs": inputs, "outputs": outputs, "q_frac": q, **start}


def _greybox_toml(model: dict) -> str:
    doc = {
        "states": ["theta", "q", "eta1", "eta1_dot", "eta2", "eta2_dot"],
        "inputs": model["inputs"], "outputs": model["outputs"],
        **{k: np.asarray(model[k]).tolist() for k in ("A", "B", "C", "D")},
        "free": {"A": np.asarray(model["free_A"]).tolist(), "B": "nonzero", "C": "fixed",
                 "D": "fixed"},
    }
    return dumps(doc, comments=(
        "Starting grey-box model for the model-adjustment sweeps (q_frac 0.6).",
        "Modal form: one [[0, 1], [-w^2, -2 zeta w]] block per mode (pitch, bending 1, 2)",
        "plus the aerodynamic pitch/bending coupling A[q, eta1], A[eta1_dot, theta];",
        "only those physical entries of A and the forcing rows of B are free."),
        inline_arrays=True, align=("states", "inputs", "outputs"))


def _truth(seed: int, article: AeroelasticArticle, structure: WingStructure,
           runs: list[_Run], double: dict, greybox_truth: dict, greybox_start: dict) -> dict:
    conditions = []
    for k in range(6):
        q = round(0.2 * k, 1)
        s = article.plant(q)
        conditions.append({
            "q_frac": q, "modes": [m.to_dict() for m in article.modes(q)],
            "A": np.asarray(s.A), "B": np.asarray(s.B), "C": np.asarray(s.C),
            "D": np.asarray(s.D),
        })
    configs = {}
    for config in CONFIGS:
        s = structure.system(config)
        configs[config] = {"modes": [m.to_dict() for m in structure.modes(config)],
                           "A": np.asarray(s.A), "B": np.asarray(s.B),
                           "C": np.asarray(s.C), "D": np.asarray(s.D)}
    return {
        "campaign": CAMPAIGN_NAME,
        "generator": "sysid.demo.write_demo",
        "seed": seed,
        "run_seeds": "numpy default_rng([seed, zlib.crc32(run_id)]) per run",
        "conventions": {
            "freq_hz": "undamped natural frequency |lambda| / (2 pi), Hz",
            "freq_damped_hz": "damped natural frequency freq_hz * sqrt(1 - zeta^2), Hz",
            "zeta": "damping ratio (not percent), -Re(lambda) / |lambda|",
            "tf": "num/den in descending powers of s, den[0] == 1",
            "delay_s": "transport delay from the logged command to the surface, s",
            "state_space": "continuous time; x' = A x + B u, y = C x + D u, plus sensor offsets",
            "hit": "0-based index of an impact event in time order",
        },
        "servos": {"bench": BENCH_SERVO.to_dict(),
                   **{n: s.to_dict() for n, s in SERVOS.items()}},
        "plant": {
            "description": "aeroelastic plant: surface deflections (deg, as the pots read) "
                           "to sensors; modal coordinates",
            "states": list(article.STATES), "inputs": list(article.INPUTS),
            "outputs": list(article.OUTPUTS),
            "state_units": ["deg", "deg/s", "mm", "mm/s", "mm", "mm/s"],
            "output_units": [SENSORS[n].unit for n in article.OUTPUTS],
            "sensor_offsets": {n: SENSORS[n].offset for n in article.OUTPUTS},
            "parameters": article.to_dict(),
            "conditions": conditions,
        },
        "structure": {
            "description": "ground vibration test, pitch pivot locked: hammer force (N) "
                           "at mid-span to tip acceleration (m/s^2)",
            "parameters": structure.to_dict(),
            "configs": configs,
        },
        "sensors": {n: s.to_dict() for n, s in SENSORS.items()},
        "turbulence": TURBULENCE,
        "turbulence_grid": GRID_TURBULENCE,
        "greybox": {
            "q_frac": greybox_start["q_frac"], "inputs": greybox_start["inputs"],
            "outputs": greybox_start["outputs"], "model_file": "models/aeroelastic_initial.toml",
            "true": greybox_truth,
            "start": {k: greybox_start[k] for k in ("A", "B", "C", "D")},
            # the gust vane's column of B at the same q (fitted with the rest fixed)
            "vane_column": dict(zip(article.STATES, np.asarray(
                article.plant(greybox_start["q_frac"]).B)[:, article.INPUTS.index(
                    "gust_vane")].tolist())),
        },
        "double_hit": double,
        "runs": {r.id: {"file": r.file, "kind": r.kind, "fs": r.fs,
                        "n_samples": int(next(iter(r.channels.values())).size),
                        "channels": list(r.channels), "tags": r.tags, **r.truth}
                 for r in runs},
    }


#: Range of the true flutter onset (q_frac) the seed draws from: above the
#: tunnel's maximum (1), never reached by a run.
ONSET_RANGE = (1.25, 1.55)


def demo_article(seed: int) -> AeroelasticArticle:
    """The article of the demo for ``seed``: its flutter onset is drawn
    uniformly from :data:`ONSET_RANGE` and the coupling solved for it."""
    u = _rng(seed, "article").uniform()
    lo, hi = ONSET_RANGE
    return AeroelasticArticle.with_onset(round(lo + (hi - lo) * u, 4))


def _flutter_truth(article: AeroelasticArticle) -> dict:
    onset, mode = article.flutter_onset()
    qs = np.round(np.arange(0.0, min(onset * 1.15, article.Q_LIMIT) + 1e-9, 0.05), 2)
    return {
        "onset_q_frac": onset, "mode": mode, "pair": ["pitch", "bending1"],
        "mechanism": "body-freedom flutter: the pitch frequency rises with q_frac towards "
                     "the first bending frequency; the aerodynamic stiffness coupling "
                     "A[q, eta1] = coupling q_frac, A[eta1_dot, theta] = -coupling "
                     "coupling_ratio q_frac drives the bending mode unstable",
        "coupling": article.coupling, "coupling_ratio": article.coupling_ratio,
        "a_of_q": "every A and B entry is a polynomial of degree <= 2 in q_frac",
        "modes_vs_q": [{"q_frac": float(q), "modes": [m.to_dict() for m in article.modes(q)]}
                       for q in qs],
    }


def _write_campaign(folder: Path, seed: int) -> None:
    article = demo_article(seed)
    structure = WingStructure()
    hammer, double = _hammer_runs(structure, seed)
    runs = _bench_runs(seed) + _tunnel_runs(article, seed) + hammer
    for run in runs:
        _write_run(folder, run)
    gb_truth, gb_start = _greybox_models(article)
    with _output(folder / "models" / "aeroelastic_initial.toml") as tmp:
        tmp.write_text(_greybox_toml(gb_start), encoding="utf-8")
    truth = _truth(seed, article, structure, runs, double, gb_truth, gb_start)
    truth["flutter"] = _flutter_truth(article)
    with _output(folder / "truth.json") as tmp:
        tmp.write_text(json.dumps(truth, indent=1, default=json_default) + "\n",
                       encoding="utf-8")
    with _output(folder / "campaign.toml") as tmp:
        tmp.write_text(_manifest(runs), encoding="utf-8")
    with _output(folder / "explore.ipynb") as tmp:
        tmp.write_text(notebook_json(), encoding="utf-8")


def write_demo(root: str | Path, *, seed: int = 2026, force: bool = False) -> Path:
    """Write the demo campaign to ``root/experiments/demo/`` and return that folder.

    Writes the raw files under ``raw/``, ``campaign.toml`` (runs and
    analyses, as DESIGN.md's manifest), ``models/aeroelastic_initial.toml``
    (starting grey-box model) and ``truth.json`` (every true parameter:
    servo transfer functions and delays, state-space matrices and modes
    per dynamic pressure, GVT modes per configuration, sensor noise and
    quantisation, hit times and the double hit). Each file is written
    atomically; the same ``seed`` gives the same bytes. Nothing is ingested.

    Parameters
    ----------
    root : path-like
        Project root; the campaign goes to ``root/experiments/demo``.
    seed : int
        Seed of all random noise, gusts and hit timings.
    force : bool
        Overwrite files of an existing demo folder that differ from what this
        seed writes (edited raw files, an edited ``campaign.toml``). Without it
        such a folder is refused and nothing is written.

    Returns
    -------
    Path
        The campaign folder.

    Examples
    --------
    >>> import json, tempfile, sysid.demo
    >>> folder = sysid.demo.write_demo(tempfile.mkdtemp())           # doctest: +SKIP
    >>> truth = json.loads((folder / "truth.json").read_text())      # doctest: +SKIP
    >>> truth["servos"]["bench"]["den"]                               # doctest: +SKIP
    [1.0, 62.2, 1461.0]
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    folder = Path(root) / "experiments" / CAMPAIGN_NAME
    folder.parent.mkdir(parents=True, exist_ok=True)
    # everything is written to a hidden folder first, then compared with what is there:
    # edited files are refused (unless force), so nothing is lost or half-written
    stage = Path(tempfile.mkdtemp(prefix=f".{CAMPAIGN_NAME}.", suffix=".tmp", dir=folder.parent))
    try:
        _write_campaign(stage, seed)
        files = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file())
        changed = [rel for rel in files if (folder / rel).exists()
                   and (folder / rel).read_bytes() != (stage / rel).read_bytes()]
        if changed and not force:
            more = ", ".join(str(r) for r in changed[1:4]) + (", ..." if len(changed) > 4 else "")
            raise ParameterError(
                f"{folder / changed[0]}: exists and differs from the demo's own file"
                + (f" (and {len(changed) - 1} more: {more})" if len(changed) > 1 else "")
                + "; it may hold your edits: use another --root, or --force to overwrite")
        for rel in files:
            target = folder / rel
            if target.exists() and rel not in changed:
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / rel, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return folder
