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


class _Group(click.Group):
    """Turns library errors into one-line messages with exit code 2."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except (SysidError, OSError, MemoryError) as exc:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            msg = str(exc).replace("\n", " ").strip() or type(exc).__name__
            click.echo(f"error: {msg}", err=True)
            ctx.exit(EXIT_BAD_INPUT)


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

# == spectral: frf, psd, peaks ==

# == hammer ==

# == logdec ==

# == tfest ==

# == greybox ==
