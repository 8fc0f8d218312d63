"""Analysis types: one module each, found in one registry.

Each module of this package holds what one analysis type is (an
:class:`~sysid.analyses.base.AnalysisType`): its manifest keys with types,
defaults and checks (the same table its command's options come from), the
library call, its figures, its report rows and captions, its summary line
and its command-line text. The manifest check, the planner, the executors,
the report and the CLI ask the registry; none of them branches on a type's
name.

Adding a type is adding one module that registers it::

    from sysid.analyses import register
    from sysid.analyses.base import AnalysisType, Key

    class Rms(AnalysisType):
        name = "rms"
        doc = "root-mean-square of a channel"
        keys = (Key("channel", (str,), required=True, kind="channel"),)
        ...

    register(Rms())

It is then available in campaign manifests (``type = "rms"``), in
``sysid run`` and its report, and as ``sysid rms FILE`` (when it has a
``command``). The built-in types are the modules named in ``BUILTIN``.
"""

from __future__ import annotations

import importlib
from typing import Any, Mapping

from ..errors import ManifestError
from .base import AnalysisType, Context, Key, options as _options

__all__ = ["register", "get", "types", "registry", "analyse", "options", "Context", "Key",
           "AnalysisType", "BUILTIN"]

#: The built-in analysis types, one module each (manifest order of DESIGN.md).
BUILTIN = ("frf", "psd", "peaks", "logdec", "hammer", "hammer_multi", "tfest", "greybox",
           "trends", "compare", "linearity", "correlate", "flutter", "oma")

_REGISTRY: dict[str, AnalysisType] = {}
_loaded = False


def register(atype: AnalysisType) -> AnalysisType:
    """Make ``atype`` available to the manifest, ``sysid run``, the report and the CLI.

    A type registered again under the same name replaces the earlier one.
    """
    if not isinstance(atype, AnalysisType) or not atype.name:
        raise TypeError(f"register() takes an AnalysisType with a name, got {atype!r}")
    _REGISTRY[atype.name] = atype
    return atype


def _load_builtin() -> None:
    global _loaded
    if not _loaded:
        _loaded = True
        for mod in BUILTIN:
            importlib.import_module(f"{__name__}.{mod}")


def registry() -> dict[str, AnalysisType]:
    """Every registered type by name (built-ins first)."""
    _load_builtin()
    return dict(_REGISTRY)


def types() -> tuple[str, ...]:
    """The names of the registered types (what a manifest's ``type`` may be)."""
    return tuple(registry())


def get(name: Any, where: str = "") -> AnalysisType:
    """The type called ``name``; ManifestError naming the known ones if there is none."""
    reg = registry()
    if not isinstance(name, str) or name not in reg:
        raise ManifestError(f"{where + ': ' if where else ''}type {name!r} is not one of "
                            f"{', '.join(reg)}")
    return reg[name]


def options(type_: str, given: Mapping[str, Any] | None = None, *, where: str = "") -> dict:
    """The full option set of ``type_``: defaults, overridden by ``given`` (checked)."""
    spec = get(type_)
    p = _options(spec, given, where=where)
    spec.check(p, where)
    return p


def analyse(type_: str, inputs: Any, params: Mapping[str, Any] | None = None, *,
            context: Context | None = None, where: str = ""):
    """Compute one analysis of type ``type_`` and return its result object.

    ``inputs`` is a Record (per-run types), a list of Records (``greybox``,
    ``linearity``) or a list of upstream results (``trends``, ``compare``,
    ``correlate``: dicts ``{run, result}``). ``params`` are checked by
    :func:`options` (defaults filled in), then against the data (band below
    Nyquist, a delay shorter than the run).
    """
    spec = get(type_)
    p = options(type_, params, where=where)      # the one place options are checked
    spec.check_data(inputs, p)
    return spec.compute(inputs, p, context or Context())
