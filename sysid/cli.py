"""The ``sysid`` command line: a thin layer over the library.

Each command parses its options, calls one library function and formats the
result. Library errors (:class:`~sysid.errors.SysidError`) become a one-line
``error: ...`` on stderr and exit code 2; ``--debug`` shows the traceback.
``--json`` prints exactly one JSON object on stdout.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import click

from .core import KINDS, json_default
from .errors import SysidError

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 1


class _Group(click.Group):
    """Turns library errors into one-line messages with exit code 2."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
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
                       "(rerun with --debug for the traceback)", err=True)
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
@click.option("--fs", type=float, help="Sample rate in Hz for files with no time base.")
@click.option("--allow-nan", is_flag=True, help="Accept NaN/empty samples.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def info(file: Path, fs: float | None, allow_nan: bool, as_json: bool) -> None:
    """Show the format, sample rate, length and channels of a log FILE.

    Example: sysid info ../shared/data/f16-gvt/F16Data_SineSw_Level1.mat --json
    """
    from .io import detect_format, read

    fmt = detect_format(file)
    rec = read(file, format=fmt, fs=fs, allow_nan=allow_nan)
    out = {
        "format": fmt, "fs": rec.fs, "n_samples": rec.n_samples,
        "duration_s": rec.duration, "t0": rec.t0, "kind": rec.kind, "tags": rec.tags,
        "channels": [{"name": c.name, "unit": c.unit, "role": c.role} for c in rec.channels],
        "sha256": rec.provenance.sha256, "source": str(file),
    }
    if as_json:
        emit_json(out)
        return
    click.echo(f"{file}: {fmt}, {rec.n_samples} samples at {rec.fs:g} Hz "
               f"({rec.duration:g} s), {rec.n_channels} channels")
    width = max(len(c.name) for c in rec.channels)
    for c in rec.channels:
        click.echo(f"  {c.name:<{width}}  {c.unit or '-':<8} {c.role}")


@cli.command()
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path),
              help="Store folder for the Parquet runs (required unless PATH is a campaign).")
@click.option("--fs", type=float, help="Sample rate in Hz for files with no time base.")
@click.option("--kind", type=click.Choice(KINDS), help="Test kind of the runs.")
@click.option("--allow-nan", is_flag=True, help="Accept NaN/empty samples.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def ingest(paths: tuple[Path, ...], out: Path | None, fs: float | None, kind: str | None,
           allow_nan: bool, as_json: bool) -> None:
    """Ingest raw logs into Parquet runs, or a whole campaign folder.

    Examples: sysid ingest raw/*.csv --out store/ --kind sweep;
    sysid ingest experiments/demo  (reads experiments/demo/campaign.toml)
    """
    from . import campaign, store

    if len(paths) == 1 and paths[0].is_dir():
        if out or fs or kind or allow_nan:
            raise click.UsageError("--out/--fs/--kind/--allow-nan do not apply to a campaign "
                                   "folder; set them in its campaign.toml")
        entries = campaign.ingest(paths[0], progress=_progress(as_json, "ingesting"))
    else:
        if out is None:
            raise click.UsageError("--out DIR is required when ingesting files")
        for p in paths:
            if p.is_dir():
                raise click.UsageError(f"{p} is a folder; ingest one campaign folder on its own")
        entries = store.ingest_files(paths, out, fs=fs, kind=kind, allow_nan=allow_nan,
                                     progress=_progress(as_json, "ingesting"))
    runs = [{"id": e.id, "path": str(e.path), "fs": e.fs, "n_samples": e.n_samples,
             "kind": e.kind, "sha256": e.sha256, "cached": e.cached} for e in entries]
    if as_json:
        emit_json({"runs": runs})
        return
    for e in entries:
        state = "unchanged" if e.cached else "ingested"
        click.echo(f"{state:9}  {e.id}: {e.n_samples} samples at {e.fs:g} Hz -> {e.path}")


@cli.command()
@click.option("--root", type=click.Path(file_okay=False, path_type=Path), default=Path("."),
              show_default=True, help="Folder that receives experiments/demo and reports/demo.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def demo(root: Path, as_json: bool) -> None:
    """Write, ingest and report the embedded demo campaign (a simulated aeroelastic model).

    Example: sysid demo --root /tmp/sysid-demo
    """
    from .campaign import run_demo

    result = run_demo(root, progress=_progress(as_json, "demo"))
    if as_json:
        emit_json(result)
        return
    click.echo(f"campaign: {result['campaign']}")
    click.echo(f"runs ingested: {len(result['runs'])}")
    click.echo(f"report: {result['report']['html']}")
    click.echo(f"        {result['report']['pdf']}")

# == spectral: frf, psd, peaks ==

# == hammer ==

# == logdec ==

# == tfest ==

# == greybox ==
