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
import os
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

    def get_command(self, ctx: click.Context, name: str):
        """Analysis types registered after start-up get their command too."""
        _add_analysis_commands()
        return super().get_command(ctx, name)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except BrokenPipeError:  # `sysid info F | head -1`: the reader has what it wanted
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
    """``obj`` as JSON types, NaN/inf replaced by None (``NaN`` is not JSON).

    One pass: numpy scalars and arrays and dataclasses go through ``json_default``; a
    list of finite numbers (the bulk of an FRF's JSON) is checked in one ``all`` call.
    """
    t = type(obj)
    if t is float:
        return obj if math.isfinite(obj) else None
    if t is str or t is int or t is bool or obj is None:
        return obj
    if t is list or t is tuple:
        try:
            if all(map(math.isfinite, obj)):
                return obj if t is list else list(obj)
        except TypeError:       # strings, None, nested lists: element by element
            pass
        return [_finite(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, float):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return _finite(json_default(obj))


def emit_json(obj: dict) -> None:
    """Print one JSON object on stdout."""
    click.echo(json.dumps(_finite(obj), allow_nan=False, default=json_default))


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
        if out.get("warnings"):
            click.echo(f"{out['warnings']} warning(s): listed in the report beside their "
                       "analyses, and in each result's \"warnings\"")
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
              help="With --watch: seconds the manifest and each file it names must have "
                   "kept their size before they are read (a run file still being written "
                   "is waited for). A writer pausing longer than S can still be caught "
                   "mid-write: the files are looked at again after the read, and a cycle "
                   "that read a file which changed meanwhile is redone  [default: 1.0]")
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
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="Worker processes on this machine (default: the cores this process may "
                   "use, at most 4).")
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

    if jobs is None:    # the whole pipeline on every core: 50 -> 37 s on 2 cores
        try:
            jobs = min(4, len(os.sched_getaffinity(0)))
        except (AttributeError, OSError):
            jobs = min(4, os.cpu_count() or 1)
    result = run_demo(root, jobs=jobs, force=force, progress=_StageProgress(as_json))
    ctx.exit(_print_run(result, as_json))

# == analyses: one command per analysis type (sysid.analyses), built from its key table ==
_PATH = click.Path(dir_okay=False, path_type=Path)


def _key_option(k) -> click.Option:
    """The ``--flag`` of an analysis key."""
    kw: dict[str, Any] = {"help": k.doc or None}
    if bool in k.types:
        kw.update(is_flag=True, default=False)
    else:
        if k.choices:
            kw["type"] = click.Choice([str(c) for c in k.choices])
        elif k.types == (int,):
            kw["type"] = int
        elif all(t in (int, float) for t in k.types):
            kw["type"] = float
        if k.many:
            kw["multiple"] = True
        elif k.default is not None:
            kw.update(default=k.default, show_default=True)
        kw["required"] = bool(k.required or k.cli_required)
        if k.metavar:
            kw["metavar"] = k.metavar
    return click.Option([k.option, k.name], **kw)


def _extra_option(o) -> click.Option:
    """A command's own option (not an analysis key)."""
    types = {"str": None, "int": int, "float": float, "path": _PATH, "rate": FS}
    kw: dict[str, Any] = {"help": o.doc or None, "multiple": o.multiple}
    if o.type == "flag":
        kw.update(is_flag=True, default=False)
    elif isinstance(o.type, tuple):
        kw["type"] = click.Choice(list(o.type))
    elif types[o.type] is not None:
        kw["type"] = types[o.type]
    if o.default is not None:
        kw.update(default=o.default, show_default=o.show_default)
    if o.metavar:
        kw["metavar"] = o.metavar
    return click.Option([o.flag, o.name], **kw)


def _analysis_command(atype) -> click.Command:
    """``sysid NAME ...`` for an analysis type with a command."""
    spec = atype.command
    params: list[click.Parameter] = [
        click.Argument([name], metavar=metavar, nargs=nargs, required=True, type=_PATH)
        for name, metavar, nargs in spec.arguments]
    params += [_key_option(k) for k in atype.keys if k.cli]
    params += [_extra_option(o) for o in spec.options]
    if spec.out:
        params.append(click.Option(["--out", "out"], type=_PATH, help=spec.out_help))
    params.append(click.Option(["--plot", "plot_path"], type=_PATH,
                               help="Save the command's figure (PNG), written atomically."))
    params.append(click.Option(["--json", "as_json"], is_flag=True,
                               help="Print one JSON object."))
    return click.Command(spec.name, params=params, help=spec.help,
                         callback=lambda **values: _run_analysis(atype, values))


def _run_analysis(atype, values: dict) -> None:
    """The one path of every analysis command: check the outputs, read, analyse, write,
    plot, emit."""
    from .analyses import analyse
    from .core import warning_sentences
    from .files import check_output
    from .io import write

    spec = atype.command
    paths = {name: values.pop(name) for name, _, _ in spec.arguments}
    out, plot_path, as_json = values.pop("out", None), values.pop("plot_path"), values.pop("as_json")
    atype = atype.dispatch(paths)
    # every output is checked before anything is computed: all are written or none
    if out is not None:
        check_output(out, spec.out_what, spec.out)
    if plot_path is not None:
        check_output(plot_path, "--plot figure", (".png",))
    atype.check_extra(values)
    params = atype.cli_params(values, paths)
    inputs = atype.read_inputs(paths, values)
    try:
        result = analyse(atype.name, inputs, params, context=atype.context(paths, values))
    except SysidError as exc:
        # the files given by option (--validate) count as named too
        given = {k: v for k, v in values.items() if k.endswith("_file") and v is not None}
        atype.name_error(exc, {**given, **paths}, inputs)
        raise
    summary = atype.cli_summary(result, paths, values)
    if out is not None:
        write(atype.out_object(result), out)
        summary["out"] = str(out)
    atype.write_extra(result, values, summary)
    summary.setdefault("warnings", [])
    lines = list(atype.notices(result, paths))
    for w in warning_sentences(summary):
        line = f"warning: {w}"
        if not any(w in old for old in lines):
            lines.append(line)
    for line in lines:
        click.echo(line, err=True)
    _save_plot(result, plot_path, summary)
    if as_json:
        emit_json(summary)
        return
    for line in atype.text(result, summary, paths, values):
        click.echo(line)


def _save_plot(result, plot_path: Path | None, out: dict) -> None:
    """Draw ``result.plot()`` into ``plot_path`` (checked beforehand)."""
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


def _add_analysis_commands() -> None:
    from .analyses import registry

    for atype in registry().values():
        if atype.command is not None and atype.command.name not in cli.commands:
            cli.add_command(_analysis_command(atype))


_add_analysis_commands()
