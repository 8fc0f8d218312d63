"""The ``sysid`` command line: a thin layer over the library.

Each command parses its options, calls one library function and formats the
result. Library errors (:class:`~sysid.errors.SysidError`) become a one-line
``error: ...`` on stderr and exit code 2; ``--debug`` shows the traceback.
``--json`` prints exactly one JSON object on stdout.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import click

from .core import KINDS, json_default
from .errors import SysidError

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 1
#: ``--fs``: a sample rate in Hz, the same bounds for every command.
FS = click.FloatRange(min=1e-6, max=1e9)


class _Group(click.Group):
    """Turns library and usage errors into one-line ``error:`` messages with exit code 2."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.Abort:
            click.echo("error: aborted", err=True)
            sys.exit(1)
        except click.ClickException as exc:  # usage errors: click would print several lines
            where = f"{exc.ctx.command_path}: " if getattr(exc, "ctx", None) else ""
            click.echo(f"error: {where}{exc.format_message()}".replace("\n", " "), err=True)
            sys.exit(exc.exit_code)
        sys.exit(rv if isinstance(rv, int) else 0)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except BrokenPipeError:  # `sysid info F | head -1`: the reader has what it wanted
            import os

            with contextlib.suppress(OSError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            ctx.exit(0)
        except (SysidError, OSError) as exc:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            msg = str(exc).replace("\n", " ").strip() or type(exc).__name__
            click.echo(f"error: {msg}", err=True)
            ctx.exit(EXIT_BAD_INPUT)
        except Exception as exc:  # a bug, not bad input: still one line, unless --debug
            if ctx.obj and ctx.obj.get("debug"):
                raise
            msg = str(exc).replace("\n", " ").strip()
            click.echo(f"error: internal error {type(exc).__name__}: {msg} "
                       "(rerun as `sysid --debug COMMAND ...` for the traceback)", err=True)
            ctx.exit(EXIT_INTERNAL)


def _finite(obj: Any) -> Any:
    """Replace NaN/inf by None so the JSON stays valid (``NaN`` is not JSON)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def emit_json(obj: dict) -> None:
    """Print one JSON object on stdout."""
    obj = json.loads(json.dumps(obj, default=json_default))
    click.echo(json.dumps(_finite(obj), allow_nan=False))


def _show_progress(as_json: bool) -> bool:
    return not as_json and sys.stderr.isatty()


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show Python tracebacks for errors.")
@click.version_option(package_name="sysid")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """sysid: from raw test logs to identified models and reports."""
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


def main() -> None:
    """Console-script entry point."""
    import warnings

    # numpy's floating-point RuntimeWarnings are not messages for a user: every bad
    # input ends in one error: line, and results carry their own warnings
    warnings.simplefilter("ignore", RuntimeWarning)
    cli(prog_name="sysid")


# --------------------------------------------------------------------------
# commands (one block per command; keep each thin)
# --------------------------------------------------------------------------

# == core: info, ingest, demo ==
def _progress(as_json: bool, label: str):
    """A click progress bar on a terminal; nothing under --json or when piped."""
    if not _show_progress(as_json):
        return None

    def wrap(items):
        items = list(items)
        with click.progressbar(items, label=label, file=sys.stderr,
                               item_show_func=lambda r: getattr(r, "id", None) and str(r.id)
                               or (str(r) if r else None)) as bar:
            yield from bar
    return wrap


@cli.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--fs", type=FS, help="Sample rate in Hz for files with no time base.")
@click.option("--allow-nan", is_flag=True, help="Accept NaN/empty samples.")
@click.option("--var", "variables", multiple=True,
              help="MAT files: the variable or struct path to read (e.g. Fe.Out); repeatable.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def info(file: Path, fs: float | None, allow_nan: bool, variables: tuple[str, ...],
         as_json: bool) -> None:
    """Show the format, sample rate, length and channels of a log FILE.

    Example: sysid info ../shared/data/f16-gvt/F16Data_SineSw_Level1.mat --json
    """
    from .io import describe
    from .store import CATALOG

    if file.name == CATALOG and file.is_file():  # a store's catalog: describe the store
        from .store import describe as describe_store

        out = describe_store(file.parent)
        if as_json:
            emit_json(out)
            return
        click.echo(f"{file.parent}: sysid store, {out['n_runs']} runs")
        for r in out["runs"]:
            click.echo(f"  {r['id']:<24} {r['kind']:<7} {r['n_samples']:>9} samples at "
                       f"{r['fs']:g} Hz" + (f"  STALE: {r['stale']}" if r["stale"] else ""))
        for t in out["temporaries"]:
            click.echo(f"  leftover temporary {t['path']} ({t['bytes']} bytes, from a killed "
                       "write; the next ingest of that run removes it)")
        return
    opts = {"variables": list(variables)} if variables else {}
    out = describe(file, fs=fs, allow_nan=allow_nan, **opts)
    if as_json:
        emit_json(out)
        return
    chans = out["channels"]
    if out["content"] == "spectrum":
        sp = out["spectrum"]
        click.echo(f"{file}: {out['format']}, spectrum ({sp['scale']}), {sp['n_lines']} lines "
                   f"{sp['fmin_hz']:g}..{sp['fmax_hz']:g} Hz, df {sp['df_hz']:g} Hz")
    elif out["content"] == "frf":
        f = out["frf"]
        what = "measured" if f["estimator"] == "measured" else f"{f['estimator']}-estimated"
        click.echo(f"{file}: {out['format']}, {what} FRF, {f['n_lines']} lines "
                   f"{f['fmin_hz']:g}..{f['fmax_hz']:g} Hz, {', '.join(f['inputs'])} -> "
                   f"{', '.join(f['outputs'])}" + (", with coherence" if f["coherence"] else ""))
    else:
        click.echo(f"{file}: {out['format']}, {out['n_samples']} samples at {out['fs']:g} Hz "
                   f"({out['duration_s']:g} s), {len(chans)} channels")
    width = max(len(c["name"]) for c in chans)
    for c in chans:
        click.echo(f"  {c['name']:<{width}}  {c['unit'] or '-':<8} {c['role']}")
    if out.get("nan_samples"):
        click.echo("NaN/missing samples (--allow-nan): "
                   + ", ".join(f"{k} {v}" for k, v in out["nan_samples"].items()))


@cli.command()
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path),
              help="Store folder for the Parquet runs (required unless PATH is a campaign).")
@click.option("--fs", type=FS, help="Sample rate in Hz for files with no time base.")
@click.option("--kind", type=click.Choice(KINDS), help="Test kind of the runs.")
@click.option("--allow-nan", is_flag=True, help="Accept NaN/empty samples.")
@click.option("--replace", is_flag=True,
              help="Replace stored runs of the same id that were made from another file.")
@click.option("--var", "variables", multiple=True,
              help="MAT files: the variable or struct path to read (e.g. Fe.Out); repeatable.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def ingest(paths: tuple[Path, ...], out: Path | None, fs: float | None, kind: str | None,
           allow_nan: bool, replace: bool, variables: tuple[str, ...], as_json: bool) -> None:
    """Ingest raw logs into Parquet runs, or a whole campaign folder.

    Examples: sysid ingest raw/*.csv --out store/ --kind sweep;
    sysid ingest experiments/demo  (reads experiments/demo/campaign.toml)
    """
    from . import campaign, store

    if len(paths) == 1 and paths[0].is_dir():
        if out or fs or kind or allow_nan or replace or variables:
            raise click.UsageError("--out/--fs/--kind/--allow-nan/--replace/--var do not apply "
                                   "to a campaign folder; set them in its campaign.toml")
        camp = campaign.load(paths[0])
        entries = campaign.ingest(camp, progress=_progress(as_json, "ingesting"))
        out = camp.store_dir
    else:
        if out is None:
            raise click.UsageError("--out DIR is required when ingesting files")
        for p in paths:
            if p.is_dir():
                raise click.UsageError(f"{p} is a folder; ingest one campaign folder on its own")
        entries = store.ingest_files(paths, out, fs=fs, kind=kind, allow_nan=allow_nan,
                                     replace=replace, variables=list(variables) or None,
                                     progress=_progress(as_json, "ingesting"))
    stale = store.stale_runs(out)
    runs = [{"id": e.id, "path": str(e.path), "fs": e.fs, "n_samples": e.n_samples,
             "kind": e.kind, "sha256": e.sha256, "cached": e.cached,
             "nan_samples": e.nan_samples} for e in entries]
    if as_json:
        emit_json({"runs": runs, "stale": [{"id": i, "reason": r} for i, r in stale]})
        return
    for e in entries:
        state = "unchanged" if e.cached else "ingested"
        click.echo(f"{state:9}  {e.id}: {e.n_samples} samples at {e.fs:g} Hz -> {e.path}")
        if e.nan_samples:
            click.echo(f"note: {e.source}: NaN/missing samples ingested as NaN (--allow-nan): "
                       + ", ".join(f"{k} {v}" for k, v in e.nan_samples.items()), err=True)
    for rid, reason in stale:
        click.echo(f"note: {out}: run {rid!r} is stale: {reason}", err=True)


class _StageProgress:
    """Progress of ``sysid run``: a bar per stage on a terminal, else a line per stage
    on stderr; nothing under --json."""

    def __init__(self, as_json: bool) -> None:
        self.quiet = as_json
        self.tty = sys.stderr.isatty()
        self.bar = None

    def stage(self, name: str, total: int) -> None:
        if self.quiet:
            return
        if self.tty:
            self.bar = click.progressbar(length=max(total, 1), label=f"{name:9}",
                                         file=sys.stderr, show_pos=True,
                                         item_show_func=lambda x: x)
            self.bar.__enter__()
        else:
            click.echo(f"{name}: {total} {'tasks' if name == 'analyses' else 'items'}",
                       err=True)

    def tick(self, label: str = "") -> None:
        if self.bar is not None:
            self.bar.update(1, label)

    def done(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def _print_run(result, as_json: bool) -> int:
    """Print a campaign run; the exit code is 1 when an analysis failed."""
    out = result.summary()
    if as_json:
        emit_json(out)
    else:
        n_cached = sum(a["cached"] for a in out["analyses"])
        click.echo(f"campaign {out['name']}: {len(out['runs'])} runs "
                   f"({sum(not r['cached'] for r in out['runs'])} ingested), "
                   f"{len(out['analyses'])} analyses ({n_cached} cached) in "
                   f"{out['seconds']:.1f} s")
        for a in out["analyses"]:
            where = f"{a['id']}/{a['run'] or 'all'}"
            if "error" in a:
                click.echo(f"  FAILED  {where}: {a['error']}")
            else:
                state = "cached" if a["cached"] else "done"
                stmt = a["result"].get("statement") if isinstance(a["result"], dict) else None
                click.echo(f"  {state:6}  {where}" + (f": {stmt}" if stmt else ""))
        if out["report"]:
            click.echo(f"report: {out['report']['html']}")
            click.echo(f"        {out['report']['pdf']}"
                       + ("  (unchanged)" if out["report_cached"] else ""))
    if out["failed"]:
        click.echo(f"error: {out['failed']} of {len(out['analyses'])} analyses failed "
                   "(see the report)", err=True)
        return 1
    return 0


def _watch_line(cycle) -> str:
    """One status line of ``sysid run --watch`` for a finished cycle."""
    when = time.strftime("%H:%M:%S", time.localtime(cycle.started))
    what = ", ".join(cycle.changes) if cycle.changes else "first run"
    head = f"[{when}] #{cycle.number} {what}:"
    if cycle.result is None:
        return f"{head} error: {cycle.message}"
    out = cycle.result.summary()
    n_cached = sum(a["cached"] for a in out["analyses"])
    line = (f"{head} {len(out['runs'])} runs ({sum(not r['cached'] for r in out['runs'])} "
            f"ingested), {len(out['analyses'])} analyses "
            f"({len(out['analyses']) - n_cached} run, {n_cached} cached)")
    if out["report"]:
        line += (f", report {out['report']['html']}"
                 + (" (unchanged)" if out["report_cached"] else " (rebuilt)"))
    failed = [f"{a['id']}/{a['run'] or 'all'}" for a in out["analyses"] if "error" in a]
    line += f", {len(failed)} failed" + (f" ({', '.join(failed[:3])}"
                                         + (", ..." if len(failed) > 3 else "") + ")"
                                         if failed else "")
    return line + f" in {cycle.seconds:.1f} s"


def _watch_run(campaign_dir: Path, as_json: bool, **kwargs) -> int:
    """``sysid run --watch``: status lines on stderr (JSON Lines on stdout with --json)."""
    from .campaign.watch import watch

    def on_cycle(cycle) -> None:
        if as_json:
            emit_json(cycle.summary())
        else:
            click.echo(_watch_line(cycle), err=True)

    def on_wait(names: list) -> None:
        if not as_json:
            click.echo(f"waiting for {', '.join(names)} (being written)", err=True)

    click.echo(f"watching {campaign_dir} (Ctrl-C stops)", err=True)
    watch(campaign_dir, on_cycle=on_cycle, on_wait=on_wait, **kwargs)
    click.echo(f"stopped watching {campaign_dir}", err=True)
    return 0


@cli.command()
@click.argument("campaign_dir", metavar="CAMPAIGN_DIR",
                type=click.Path(file_okay=False, path_type=Path))
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Worker processes on this machine.")
@click.option("--scheduler", metavar="ADDRESS|local",
              help="Run the tasks on a Dask cluster (scheduler address, or 'local' for a "
                   "LocalCluster of --jobs workers); needs the 'dask' extra.")
@click.option("--no-report", is_flag=True, help="Run the analyses only.")
@click.option("--watch", "watch_", is_flag=True,
              help="Keep watching the manifest, the files it names and raw/: rerun what "
                   "changed and rebuild the report, until Ctrl-C (exit 0). One status line "
                   "per run on stderr; with --json, one JSON object per run on stdout, one "
                   "per line (JSON Lines).")
@click.option("--interval", type=click.FloatRange(min=0, min_open=True), metavar="S",
              help="With --watch: seconds between two looks at the files  [default: 0.5]")
@click.option("--settle", type=click.FloatRange(min=0), metavar="S",
              help="With --watch: seconds a file must stay unchanged before it is read "
                   "(a run file still being written is waited for)  [default: 1.0]")
@click.option("--json", "as_json", is_flag=True,
              help="Print one JSON object (with --watch: one per run, JSON Lines).")
@click.pass_context
def run(ctx: click.Context, campaign_dir: Path, jobs: int, scheduler: str | None,
        no_report: bool, watch_: bool, interval: float | None, settle: float | None,
        as_json: bool) -> None:
    """Run a campaign: ingest what changed, every analysis not cached, the report.

    Results go to CAMPAIGN_DIR/results/<analysis>/<run>/ and the report to
    reports/<name>/report.{html,pdf}; an unchanged rerun recomputes nothing.
    Exit 1 when an analysis failed (the others complete; the report lists it).

    With --watch, it runs again whenever campaign.toml, a file it names or a
    file under raw/ changes, so the report follows the test while it runs; a
    run file still being written is waited for; Ctrl-C stops it (exit 0).

    Example: sysid run experiments/demo --jobs 2 --json

    Example: sysid run experiments/demo --watch
    """
    from .campaign.runner import run as run_campaign

    if not watch_ and (interval is not None or settle is not None):
        raise click.UsageError("--interval and --settle need --watch")
    if watch_:
        timing = {k: v for k, v in (("interval", interval), ("settle", settle)) if v is not None}
        ctx.exit(_watch_run(campaign_dir, as_json, jobs=jobs, scheduler=scheduler,
                            report=not no_report, **timing))
    result = run_campaign(campaign_dir, jobs=jobs, scheduler=scheduler,
                          progress=_StageProgress(as_json), report=not no_report)
    ctx.exit(_print_run(result, as_json))


@cli.command()
@click.option("--root", type=click.Path(file_okay=False, path_type=Path), default=Path("."),
              show_default=True, help="Folder that receives experiments/demo and reports/demo.")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Worker processes on this machine.")
@click.option("--force", is_flag=True,
              help="Overwrite demo files that were edited (raw files, campaign.toml).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.pass_context
def demo(ctx: click.Context, root: Path, jobs: int, force: bool, as_json: bool) -> None:
    """Write the embedded demo campaign (a simulated aeroelastic model) and run it whole.

    Writes ROOT/experiments/demo (raw files, manifest, truth.json), ingests it,
    runs every analysis of its manifest and writes ROOT/reports/demo/report.{html,pdf}.

    Example: sysid demo --root /tmp/sysid-demo
    """
    from .demo.run import run_demo

    result = run_demo(root, jobs=jobs, force=force, progress=_StageProgress(as_json))
    ctx.exit(_print_run(result, as_json))

# == spectral: frf, psd, peaks ==
class _NamesFile:
    """Prefix ``FILE: `` to a library error that does not name the file."""

    def __init__(self, file: Path) -> None:
        self.file = str(file)

    def __enter__(self) -> None:
        return None

    def __exit__(self, typ, exc, tb) -> bool:
        if isinstance(exc, SysidError) and exc.args and self.file not in str(exc):
            exc.args = (f"{self.file}: {str(exc)}",) + exc.args[1:]
        return False


def _spectral_options(f):
    """Welch options shared by frf, psd and peaks."""
    for opt in reversed([
        click.option("--nperseg", type=int, help="Segment length in samples (default: chosen "
                     "from the record length and kind; the rule is reported)."),
        click.option("--resolution", type=float, help="Target frequency resolution in Hz "
                     "(instead of --nperseg)."),
        click.option("--window", default="hann", show_default=True,
                     help="Any scipy.signal.get_window name."),
        click.option("--overlap", type=float, default=0.5, show_default=True,
                     help="Segment overlap fraction."),
        click.option("--detrend", type=click.Choice(["constant", "linear", "none"]),
                     default="constant", show_default=True, help="Per-segment detrending."),
        click.option("--fmin", type=float, help="Lower band edge in Hz."),
        click.option("--fmax", type=float, help="Upper band edge in Hz."),
        click.option("--kind", type=click.Choice(KINDS),
                     help="Test kind (sets the default segment rule); default: the file's."),
    ]):
        f = opt(f)
    return f


def _welch_kwargs(nperseg, resolution, window, overlap, detrend, fmin, fmax) -> dict:
    return {"nperseg": nperseg, "resolution": resolution, "window": window,
            "overlap": overlap, "detrend": detrend, "fmin": fmin, "fmax": fmax}


def _check_table(out: Path | None) -> None:
    from .files import check_output
    from .io.results import TABLE_EXTENSIONS

    if out is not None:
        check_output(out, "--out table", TABLE_EXTENSIONS)


def _write_table(result, out: Path | None, summary: dict) -> None:
    if out is not None:
        from .io.results import write_table

        write_table(result, out)
        summary["out"] = str(out)


_PLOT = click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path),
                     help="Save the command's figure (PNG), written atomically.")


def _check_plot(plot_path: Path | None) -> None:
    from .files import check_output

    if plot_path is not None:
        check_output(plot_path, "--plot figure", (".png",))


def _save_plot(result, plot_path: Path | None, out: dict) -> None:
    """Draw ``result.plot()`` into ``plot_path`` (checked beforehand by _check_plot)."""
    if plot_path is None:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .files import atomic_path

    drawn = result.plot()
    try:
        with atomic_path(plot_path) as tmp:
            drawn.figure.savefig(tmp, format="png", dpi=120)
    finally:
        plt.close(drawn.figure)
    out["plot"] = str(plot_path)


def _params_line(p: dict) -> str:
    line = (f"nperseg {p['nperseg']} ({p['nperseg_rule']}), {p['window']} window, "
            f"overlap {p['overlap']:.2g}, {p['n_averages']} averages, "
            f"resolution {p['resolution_hz']:.4g} Hz")
    if p.get("kind_detected") and p.get("kind_detected") != p.get("kind_given"):
        line += f"; recognised as a {p['kind_detected']} from the data"
    if p.get("band_rule"):
        line += f"\n  band: {p['band_rule']}"
    for note in p.get("notes", ()) or ():
        line += f"\n  note: {note}"
    return line


@cli.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--input", "input_", required=True, help="Reference (input) channel.")
@click.option("--output", "outputs", required=True, multiple=True,
              help="Response channel; repeat for several.")
@click.option("--estimator", type=click.Choice(["H1", "H2", "Hv"]), default="H1",
              show_default=True, help="H1 (output noise), H2 (input noise), Hv (both).")
@_spectral_options
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the FRF table (.parquet, .csv, or .uff) atomically.")
@_PLOT
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def frf(file: Path, input_: str, outputs: tuple[str, ...], estimator: str, nperseg, resolution,
        window, overlap, detrend, fmin, fmax, kind, out: Path | None, plot_path: Path | None,
        as_json: bool) -> None:
    """Welch-averaged FRF (H1/H2/Hv) and coherence from --input to each --output.

    Example: sysid frf sweep.csv --input force --output acc1 --output acc2 --fmax 50 --json
    """
    import numpy as np

    from .campaign.analyses import analyse
    from .files import check_output
    from .io import read, write
    from .io.results import FRF_EXTENSIONS

    if out is not None:
        check_output(out, "--out table", FRF_EXTENSIONS)
    _check_plot(plot_path)
    rec = read(file, kind=kind)
    with _NamesFile(file):
        h = analyse("frf", rec, {"input": input_, "output": list(outputs), "estimator": estimator,
                                 **_welch_kwargs(nperseg, resolution, window, overlap, detrend,
                                                 fmin, fmax)})
        if out is not None:
            write(h, out)
    result = {"file": str(file), **h.summary()}
    if out is not None:
        result["out"] = str(out)
    _save_plot(h, plot_path, result)
    if as_json:
        emit_json(result)
        return
    click.echo(f"{file}: {estimator} FRF from {input_!r}, {h.freq.size} lines "
               f"{h.freq[0]:g}..{h.freq[-1]:g} Hz")
    click.echo("  " + _params_line(h.params))
    click.echo(f"  {'output':<16} {'peak |H|':>11} {'at Hz':>9} {'coh median':>11} {'coh min':>8}")
    for name in h.outputs:
        mag = np.abs(h.pair(name, input_))
        coh = h.coherence_of(name, input_)
        k = int(np.argmax(mag))
        known = coh is not None and np.isfinite(coh).any()
        click.echo(f"  {name:<16} {mag[k]:>11.4g} {h.freq[k]:>9.4g} "
                   + (f"{np.nanmedian(coh):>11.3f} {np.nanmin(coh):>8.3f}" if known
                      else f"{'n/a':>11} {'n/a':>8}"))
    if out is not None:
        click.echo(f"  table written to {out}")


@cli.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--channel", "channels", multiple=True,
              help="Channel to analyse; repeat for several (default: all).")
@_spectral_options
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the PSD table (.parquet or .csv) atomically.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Save a log-log PSD figure (PNG).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def psd(file: Path, channels: tuple[str, ...], nperseg, resolution, window, overlap, detrend,
        fmin, fmax, kind, out: Path | None, plot_path: Path | None, as_json: bool) -> None:
    """Welch power spectral density (unit^2/Hz) of channels of FILE.

    Example: sysid psd gust.parquet --channel acc_tip --fmax 40 --out psd.csv --plot psd.png
    """
    import numpy as np

    from .campaign.analyses import analyse
    from .files import check_output
    from .io import read, write
    from .io.results import SPECTRUM_EXTENSIONS

    # every output is checked before anything is computed: all are written or none
    if out is not None:
        check_output(out, "--out table", SPECTRUM_EXTENSIONS)
    _check_plot(plot_path)
    rec = read(file, kind=kind)
    with _NamesFile(file):
        sp = analyse("psd", rec, {"channel": list(channels) or None,
                                  **_welch_kwargs(nperseg, resolution, window, overlap, detrend,
                                                  fmin, fmax)})
    if out is not None:
        write(sp, out)
    result = {"file": str(file), **sp.summary()}
    if out is not None:
        result["out"] = str(out)
    _save_plot(sp, plot_path, result)
    if as_json:
        emit_json(result)
        return
    click.echo(f"{file}: PSD, {sp.freq.size} lines {sp.freq[0]:g}..{sp.freq[-1]:g} Hz")
    click.echo("  " + _params_line(sp.params))
    click.echo(f"  {'channel':<16} {'rms':>11} {'peak PSD':>11} {'at Hz':>9}")
    for name, unit in zip(sp.channels, sp.units):
        p = sp.of(name)
        k = int(np.argmax(p))
        click.echo(f"  {name:<16} {sp.rms(name):>11.4g} {p[k]:>11.4g} {sp.freq[k]:>9.4g}"
                   f"  {unit + '^2/Hz' if unit else ''}")
    for label, path in (("table", out), ("figure", plot_path)):
        if path is not None:
            click.echo(f"  {label} written to {path}")


@cli.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--channel", required=True, help="Channel whose PSD is searched.")
@click.option("--count", type=int, default=5, show_default=True,
              help="Number of most prominent peaks.")
@_spectral_options
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the peaks table (.parquet or .csv) atomically.")
@_PLOT
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def peaks(file: Path, channel: str, count: int, nperseg, resolution, window, overlap, detrend,
          fmin, fmax, kind, out: Path | None, plot_path: Path | None, as_json: bool) -> None:
    """The COUNT most prominent PSD peaks of a channel, sorted by frequency.

    Frequencies are resonant (PSD-peak) frequencies, interpolated between bins.

    Example: sysid peaks sweep.csv --channel acc_tip --count 3 --fmin 2 --fmax 15 --json
    """
    from .campaign.analyses import analyse
    from .io import read

    _check_table(out)
    _check_plot(plot_path)
    rec = read(file, kind=kind)
    with _NamesFile(file):  # the band limits the peak search, not the PSD
        pk = analyse("peaks", rec, {"channel": channel, "count": count,
                                    **_welch_kwargs(nperseg, resolution, window, overlap,
                                                    detrend, fmin, fmax)})
    result = {"file": str(file), **pk.summary()}
    _write_table(pk, out, result)
    _save_plot(pk, plot_path, result)
    if as_json:
        emit_json(result)
        return
    click.echo(f"{file}: {len(pk)} PSD peaks of {channel!r} ({pk.which})")
    click.echo("  " + _params_line(pk.params["psd"]))
    unit = f" [{pk.unit}^2/Hz]" if pk.unit else ""
    click.echo(f"  {'freq Hz':>10} {'PSD' + unit:>16} {'prominence dB':>14}")
    for row in pk.to_records():
        click.echo(f"  {row['freq_hz']:>10.4f} {row['psd']:>16.4g} {row['prominence']:>14.1f}")


# == hammer ==
def _fmt(x: Any, spec: str) -> str:
    """A number for the table, or 'n/a' where it was not computed (NaN/None)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return format(x, spec)


@cli.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--force", "force", required=True,
              help="Force (hammer) channel; with several files, its name in each.")
@click.option("--response", "responses", required=True, multiple=True,
              help="Response channel; repeat for several.")
@click.option("--fmin", type=float, help="Low end of the modal band in Hz.")
@click.option("--fmax", type=float,
              help="High end of the modal band in Hz (default: from the force spectrum "
                   "and the resonances).")
@click.option("--modes", "n_modes", type=click.IntRange(min=1),
              help="Number of modes to keep (default: every stable one).")
@click.option("--estimator", type=click.Choice(["H1", "H2", "Hv"]), default="H1",
              show_default=True, help="FRF estimator over the accepted hits.")
@click.option("--record-length", type=float,
              help="Seconds per hit record (default: from the hit spacing and the decay).")
@click.option("--tau", type=float,
              help="Exponential window time constant in s (default: automatic, so the "
                   "response ends at 1 %); its damping is removed from every estimate.")
@click.option("--frf-type", type=click.Choice(["accelerance", "mobility", "receptance"]),
              default="accelerance", show_default=True,
              help="What the responses measure: acceleration, velocity or displacement.")
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the averaged FRF (.parquet, .csv or .uff) atomically.")
@_PLOT
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def hammer(files: tuple[Path, ...], force: str, responses: tuple[str, ...], fmin, fmax, n_modes,
           estimator, record_length, tau, frf_type, out: Path | None, plot_path: Path | None,
           as_json: bool) -> None:
    """Impact-hammer test: hits, double-hit/overload rejection, averaged FRF, modes.

    Finds every hit on the --force channel, rejects double hits and clipped
    records (with the reason), averages the rest into an FRF with coherence
    and extracts modal frequencies, damping (window damping removed) and
    their spread over the hits. Several files are several references (one
    run per reference point, the same responses): their FRFs are stacked
    and the modes come from poly-reference LSCF, with participation.

    Example: sysid hammer impact.csv --force hammer --response acc1 --fmax 400 --json

    Example: sysid hammer ref1.uff ref2.uff --force F --response a1 --response a2 --json
    """
    from .campaign.analyses import analyse
    from .io import read, write

    if out is not None:
        from .files import check_output
        from .io.results import FRF_EXTENSIONS

        check_output(out, "--out FRF", FRF_EXTENSIONS)
    _check_plot(plot_path)
    params = {"force": force, "response": list(responses), "fmin": fmin, "fmax": fmax,
              "modes": n_modes, "estimator": estimator, "record_length": record_length,
              "tau": tau, "frf_type": frf_type}
    if len(files) > 1:
        _hammer_multi(files, params, out, plot_path, as_json)
        return
    file = files[0]
    rec = read(file, kind="impact")
    with _NamesFile(file):
        res = analyse("hammer", rec, params)
    summary = {"file": str(file), **res.summary()}
    if out is not None:
        write(res.frf, out)
        summary["out"] = str(out)
    _save_plot(res, plot_path, summary)
    out = summary
    if as_json:
        emit_json(out)
        return
    w = res.window
    click.echo(f"{file}: {res.hits_detected} hits detected, {res.hits_used} used; "
               f"records {res.record_length_s:g} s, {estimator}, "
               f"band {out['fmin_hz']:.4g}..{out['fmax_hz']:.4g} Hz")
    click.echo("  window: " + (f"exponential tau = {w['tau_s']:.4g} s (damping corrected)"
                               if w["exponential"] else "no exponential window needed")
               + f", force window {w['force_window_s'] * 1e3:.3g} ms")
    click.echo(f"  {'hit':>3} {'time s':>9} {'peak':>9} {'FWHM ms':>8}  verdict")
    for h in res.hits:
        click.echo(f"  {h.hit:>3} {h.time_s:>9.4f} {h.peak_force:>9.4g} "
                   f"{h.pulse_width_s * 1e3:>8.3f}  {'used' if h.accepted else h.reason}")
    for wn in res.warnings:
        click.echo(f"  warning: hit {wn['hit']}: {wn['warning']}")
    refined = res.params.get("time_refinement")
    if isinstance(refined, dict) and refined.get("applied"):
        click.echo("  poles refined in time against the whole record (Y = H F across hits "
                   "that overlap)")
    elif isinstance(refined, dict):
        click.echo(f"  time refinement (hits overlap) not applied: {refined.get('reason', '')}")
    click.echo(f"  {'mode':>4} {'freq Hz':>10} {'zeta':>9} {'zeta std':>9} "
               f"{'half-power':>10} {'circle':>9}")
    coarse = False
    for k, m in enumerate(out["modes"]):
        hp, cf = _fmt(m['half_power_zeta'], '.5f'), _fmt(m['circle_zeta'], '.5f')
        for key, txt in (("half_power_resolution_limited", "hp"), ("circle_resolution_limited", "cf")):
            if m.get(key) and (hp if txt == "hp" else cf) != "n/a":
                coarse = True
                if txt == "hp":
                    hp += "*"
                else:
                    cf += "*"
        click.echo(f"  {k:>4} {m['freq_hz']:>10.5g} {m['zeta']:>9.5f} "
                   f"{_fmt(m['zeta_std'], '9.2e'):>9} {hp:>10} {cf:>9}")
    if coarse:
        click.echo("  * fewer than 3 lines in the half-power band: an order of magnitude only")


def _hammer_multi(files: tuple[Path, ...], params: dict, out: Path | None,
                  plot_path: Path | None, as_json: bool) -> None:
    """``sysid hammer A B ...``: one reference per file (see :func:`hammer`)."""
    from .campaign.analyses import analyse
    from .io import read, write

    recs = []
    for file in files:
        with _NamesFile(file):
            recs.append(read(file, kind="impact"))
    res = analyse("hammer-multi", recs, params)
    summary = {"files": [str(f) for f in files], **res.summary()}
    if out is not None:
        write(res.frf, out)
        summary["out"] = str(out)
    _save_plot(res, plot_path, summary)
    if as_json:
        emit_json(summary)
        return
    click.echo(f"{len(res.references)} references: " + ", ".join(
        f"{ref} ({x['source']}, {x['hits_used']}/{x['hits_detected']} hits)"
        for ref, x in zip(res.references, summary["references"])))
    tau = summary["window"]["tau_s"]
    click.echo(f"  records {summary['record_length_s']:g} s, {summary['estimator']}, band "
               f"{summary['fmin_hz']:.4g}..{summary['fmax_hz']:.4g} Hz, "
               + (f"exponential tau = {tau:.4g} s (damping corrected)" if tau
                  else "no exponential window"))
    for r in summary["rejected"]:
        click.echo(f"  rejected: {r['reference']} hit {r['hit']}: {r['reason']}")
    for w in summary["warnings"]:
        click.echo(f"  warning: {w['reference']} hit {w['hit']}: {w['warning']}")
    click.echo(f"  {'mode':>4} {'freq Hz':>10} {'zeta':>9} {'zeta std':>9}  participation")
    for k, m in enumerate(summary["modes"]):
        part = summary["participation"][k] if k < len(summary["participation"]) else {}
        click.echo(f"  {k:>4} {m['freq_hz']:>10.5g} {m['zeta']:>9.5f} "
                   f"{_fmt(m['zeta_std'], '9.2e'):>9}  "
                   + ", ".join(f"{n} {v:.2f}" for n, v in part.items()))
    for x in summary["references"]:
        click.echo(f"  {x['reference']} alone: {len(x['modes_alone'])} modes ("
                   + ", ".join(f"{m['freq_hz']:.5g} Hz" for m in x["modes_alone"]) + ")")


# == logdec ==
@cli.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--channel", required=True, help="Response channel that rings down.")
@click.option("--start", type=float, help="Time (s) the free decay starts (default: detected).")
@click.option("--fmin", type=float, help="Band-pass lower edge in Hz (default: none, offset removed).")
@click.option("--fmax", type=float, help="Band-pass upper edge in Hz (default: 2.5 x the decay frequency).")
@click.option("--input", "input_", help="Excitation channel whose stop starts the decay "
              "(default: the file's input-role channel, of several the one that stops, "
              "else the response envelope).")
@click.option("--no-filter", "no_filter", is_flag=True, help="Use the raw signal (no band-pass).")
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the peaks-used table (.parquet or .csv) atomically.")
@_PLOT
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def logdec(file: Path, channel: str, start, fmin, fmax, input_, no_filter: bool,
           out: Path | None, plot_path: Path | None, as_json: bool) -> None:
    """Damping of a free decay by logarithmic decrement.

    Finds where the dwell stops, band-passes around the mode, and regresses
    ln|peak| on cycle index; a damped-sine fit and the unfiltered decrement
    are given alongside.

    Example: sysid logdec dwell.csv --channel strain --input cmd --json
    """
    from . import read
    from .campaign.analyses import analyse

    _check_table(out)
    _check_plot(plot_path)
    with _NamesFile(file):
        res = analyse("logdec", read(file), {"channel": channel, "input": input_,
                                             "start": start, "fmin": fmin, "fmax": fmax,
                                             "filter": not no_filter})
    summary = {"file": str(file), **res.summary()}
    _write_table(res, out, summary)
    _save_plot(res, plot_path, summary)
    if as_json:
        emit_json(summary)
        return
    band = ("none" if res.band is None else
            f"{res.band[0]:.4g}..{res.band[1]:.4g} Hz" if res.band[0] is not None
            else f"low-pass {res.band[1]:.4g} Hz")
    fit = res.fit
    rows = [
        ("zeta (log decrement)", f"{res.zeta:.5g} ± {res.zeta_std:.2g}"),
        ("zeta each (mean ± std)", f"{res.zeta_each_mean:.5g} ± {res.zeta_each_std:.2g} "
                                   f"({res.zeta_each.size} cycles)"
         if math.isfinite(res.zeta_each_std) else "n/a (fewer than 2 cycles)"),
        ("zeta damped-sine fit", f"{fit.zeta:.5g} ± {fit.zeta_std:.2g}" if fit else "n/a"),
        ("zeta unfiltered", f"{res.zeta_unfiltered:.5g}" if math.isfinite(res.zeta_unfiltered)
         else "n/a"),
        ("damped frequency", f"{res.freq_hz:.5g} Hz"),
        ("natural frequency", f"{res.freq_natural_hz:.5g} Hz"),
        ("peaks used", f"{res.n_peaks}"),
        ("segment", f"{res.t_start:.4g}..{res.t_end:.4g} s (stop at {res.t_stop:.4g} s, "
                    f"from {res.params['stop_from']})"),
        ("filter", band),
    ]
    click.echo(f"{file}  channel {channel}" + ("" if res.stable else
                                                "  GROWING OSCILLATION (negative damping)"))
    for k, v in rows:
        click.echo(f"  {k:<24} {v}")
    amp = summary.get("amplitude_dependence") or {}
    if amp.get("statement"):
        click.echo(f"  amplitude dependence: {amp['statement']}")
    for wn in summary.get("warnings") or ():
        click.echo(f"  warning: {wn if isinstance(wn, str) else wn.get('warning', wn)}")


# == tfest ==
@cli.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--input", "input_", required=True, help="Input (command) channel.")
@click.option("--output", "output", required=True, help="Output (response) channel.")
@click.option("--poles", type=int, required=True, help="Number of poles (denominator degree).")
@click.option("--zeros", type=int, required=True, help="Number of zeros (numerator degree).")
@click.option("--fmin", type=float, help="Lower edge of the fitting band in Hz.")
@click.option("--fmax", type=float, help="Upper edge of the fitting band in Hz.")
@click.option("--delay", default=None, metavar="auto|SECONDS",
              help="Input delay: 'auto' to estimate it, or a fixed value in seconds.")
@click.option("--spectrum", type=click.Choice(["auto", "full", "welch"]), default="auto",
              show_default=True, help="FRF estimate: full-record with a leakage (transient) term "
              "(sweeps, steps, cropped logs) or Welch H1 (random excitation); auto chooses by "
              "the run's kind.")
@click.option("--validate", "validate", type=click.Path(dir_okay=False, path_type=Path),
              help="A second run (e.g. a step) to check the model on: time fit and step metrics.")
@click.option("--compare", "compare", multiple=True, metavar="[NAME=]POLES/ZEROS",
              callback=lambda ctx, param, v: [_candidate(x) for x in v],
              help="Also fit this candidate structure (repeatable) and print a comparison "
              "table with the preferred model and why (judged on the --validate run, else on "
              "FILE).")
@click.option("--save", "save", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the model (--poles/--zeros) to MODEL.toml or MODEL.json (atomically).")
@click.option("--fs", type=FS, help="Sample rate in Hz for files with no time base (FILE "
              "and the --validate run); checked against a file's own time base.")
@_PLOT
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def tfest(file: Path, input_: str, output: str, poles: int, zeros: int, fmin: float | None,
          fmax: float | None, delay: str | None, spectrum: str, validate: Path | None,
          compare: list, save: Path | None, fs: float | None, plot_path: Path | None,
          as_json: bool) -> None:
    """Fit a continuous-time transfer function from INPUT to OUTPUT of a log FILE.

    The model is num(s)/den(s) exp(-s delay) with a monic denominator; the
    coefficients are printed in descending powers of s with their standard
    deviations, and the fit in MATLAB's sense over the band.

    Example: sysid tfest sweep.csv --input cmd --output pos --poles 2 --zeros 0
    --fmin 0.5 --fmax 8 --delay auto --validate step.csv --save servo.toml --json

    Model comparison: sysid tfest sweep.csv --input cmd --output pos --poles 2
    --zeros 0 --compare "with zero=2/1" --validate step.csv --json
    """
    from .campaign.analyses import Context, analyse
    from .files import check_output
    from .io import read, write_model

    if save:
        check_output(save, "--save model", (".toml", ".json"))
    _check_plot(plot_path)
    rec = read(file, fs=fs)
    val_rec = read(validate, fs=fs) if validate else None
    with _NamesFile(file):
        ident = analyse("tfest", rec, {
            "input": input_, "output": output, "poles": poles, "zeros": zeros,
            "models": list(compare) or None, "validate": str(validate) if validate else None,
            "fmin": fmin, "fmax": fmax, "delay": delay, "spectrum": spectrum,
        }, context=Context(records=lambda _run: val_rec))
    est, val, cmp_ = ident.estimate, ident.validation, ident.comparison
    if save:
        write_model(ident.estimate, save)
    if not est.converged:
        click.echo(f"warning: {file}: {est.message}", err=True)
    out = {**ident.summary(), "file": str(file), "model_file": str(save) if save else None}
    _save_plot(ident, plot_path, out)
    if as_json:
        emit_json(out)
        return
    click.echo(f"{file}: {input_} -> {output}, {poles} poles / {zeros} zeros, "
               f"band {est.band[0]:.4g}..{est.band[1]:.4g} Hz ({est.freq.size} lines)")
    for name, coef, std in (("num", est.num, est.num_std), ("den", est.den, est.den_std)):
        deg = len(coef) - 1
        for k, (c, s) in enumerate(zip(coef, std)):
            click.echo(f"  {name} s^{deg - k}: {c:14.6g} +- {s:.3g}")
    if delay is not None:
        click.echo(f"  delay: {est.delay:.6g} s +- {est.delay_std:.3g}")
    for m in est.modes:
        click.echo(f"  mode: {m['freq_hz']:.4g} Hz +- {m['freq_hz_std']:.2g}, "
                   f"zeta {m['zeta']:.4g} +- {m['zeta_std']:.2g}")
    click.echo(f"  DC gain: {est.dc_gain:.6g}")
    click.echo(f"  fit: {est.fit_percent:.2f} %  ({'converged' if est.converged else 'NOT CONVERGED'})")
    click.echo(f"  optimiser: {est.message}")
    if val is not None:
        click.echo(f"validation on {validate}: time fit {val.time_fit.fit_percent:.2f} %")
        if val.measured_step is not None:
            for label, m in (("measured", val.measured_step), ("model", val.model_step)):
                rise = "-" if m.rise_time_s is None else f"{m.rise_time_s:.4g} s"
                sett = "-" if m.settling_time_s is None else f"{m.settling_time_s:.4g} s"
                click.echo(f"  step {label:8}: overshoot {m.overshoot_percent:.2f} %, "
                           f"rise {rise}, settling {sett}")
        elif val.step_note:
            click.echo(f"  {val.step_note}")
    if cmp_ is not None:
        click.echo("model comparison:")
        for row in cmp_.summary()["table"]:
            click.echo("  " + "  ".join(
                f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                for k, v in row.items() if v is not None and k not in ("num", "den")))
        click.echo(f"  {cmp_.reason}")
    if save:
        click.echo(f"model written to {save}")


def _candidate(text: str) -> dict:
    """``[NAME=]POLES/ZEROS`` of ``--compare`` as a candidate mapping."""
    name, _, spec = text.rpartition("=")
    p, sep, z = spec.partition("/")
    if not sep or not p.strip().isdigit() or not z.strip().isdigit():
        from .errors import ParameterError

        raise ParameterError(f"invalid --compare {text!r}: expected [NAME=]POLES/ZEROS "
                             f"such as 2/1 or 'with zero=2/1'")
    return {"name": name.strip() or f"{int(p)}p{int(z)}z", "poles": int(p), "zeros": int(z)}


# == greybox ==
@cli.command()
@click.argument("model_file", metavar="MODEL.toml", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("runs", metavar="RUN...", nargs=-1, required=True,
                type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the fitted model to FITTED.toml (same format, atomically).")
@click.option("--fmin", type=float, help="Lower edge of the band in Hz.")
@click.option("--fmax", type=float, help="Upper edge of the band in Hz.")
@click.option("--hold", type=click.Choice(["foh", "zoh"]), default="foh", show_default=True,
              help="Input between samples: linear (measured deflections) or held (commands).")
@click.option("--fs", type=FS, help="Sample rate in Hz for runs with no time base.")
@_PLOT
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def greybox(model_file: Path, runs: tuple[Path, ...], out: Path | None, fmin: float | None,
            fmax: float | None, hold: str, fs: float | None, plot_path: Path | None,
            as_json: bool) -> None:
    """Adjust the free entries of a grey-box state-space MODEL.toml to sweep RUNs.

    Each run excites one model input; the FRFs of every output are fitted
    (log-magnitude, then log-magnitude and phase), then the time histories
    (output error, exact discretisation). Prints the fitted A, B, C, D, the
    fit per output/input pair before and after, the modes and the parameter
    table with standard deviations.

    Example: sysid greybox wing.toml elevator.parquet aileron_in.parquet
    aileron_out.parquet --out wing_fitted.toml --json
    """
    from .campaign.analyses import analyse
    from .files import check_output
    from .io import read, write_model

    if out:
        check_output(out, "--out model", (".toml",))
    _check_plot(plot_path)
    recs = [read(p, fs=fs) for p in runs]
    try:
        res = analyse("greybox", recs, {"model": str(model_file), "fmin": fmin, "fmax": fmax,
                                        "hold": hold})
    except SysidError as exc:  # the library names runs by id; the user gave files
        msg = str(exc)
        for p, r in zip(runs, recs):
            if msg.startswith(f"{r.id}: ") and str(p) not in msg:
                msg = f"{p}: {msg[len(r.id) + 2:]}"
                break
        exc.args = (msg,)
        raise
    if out:
        write_model(res.model, out)
    summary = res.summary()
    summary["model_file"] = str(model_file)
    summary["runs"] = [str(p) for p in runs]
    summary["out"] = str(out) if out else None
    _save_plot(res, plot_path, summary)
    if as_json:
        emit_json(summary)
        return
    click.echo(f"{model_file}: {len(res.parameters)} free parameters, {len(recs)} runs, "
               f"hold {hold}")
    click.echo(f"  {'pair':28} {'prior FRF %':>12} {'fitted FRF %':>13} {'fitted time %':>14}")
    for pair, v in res.fit_percent.items():
        click.echo(f"  {pair:28} {res.fit_percent_prior[pair]:12.2f} {v:13.2f} "
                   f"{res.fit_percent_time.get(pair, math.nan):14.2f}")
    click.echo(f"  {'mode':4} {'prior Hz':>9} {'zeta':>7} {'fitted Hz':>10} {'+-':>8} "
               f"{'zeta':>7} {'+-':>8}  states (participation > 0.2)")
    for k, m in enumerate(res.modes):
        pri = res.modes_prior[k] if k < len(res.modes_prior) else {}
        states = ", ".join(s for s, p in m["participation"].items() if p > 0.2)
        click.echo(f"  {k:4d} {pri.get('freq_hz', math.nan):9.4f} {pri.get('zeta', math.nan):7.4f} "
                   f"{m['freq_hz']:10.4f} {m.get('freq_std', math.nan):8.2g} {m['zeta']:7.4f} "
                   f"{m.get('zeta_std', math.nan):8.2g}  {states}")
    click.echo(f"  {'parameter':24} {'prior':>12} {'fitted':>12} {'change %':>9} {'std':>10}")
    for p in res.parameters:
        click.echo(f"  {p['entry']:24} {p['prior']:12.5g} {p['fitted']:12.5g} "
                   f"{p['change_pct']:9.1f} {p['std']:10.3g}")
    if res.params.get("not_identified"):
        click.echo("  kept at the prior (no run moves their input): "
                   + ", ".join(res.params["not_identified"]))
    for s in res.stages:
        if not s["converged"]:
            click.echo(f"  stage {s['stage']} stopped at its evaluation limit ({s['nfev']})")
    if out:
        click.echo(f"fitted model written to {out}")
