"""Model files: grey-box state space (TOML) and identified transfer functions (TOML or JSON).

The grey-box layout is fixed in DESIGN.md ("Grey-box model file"), one
matrix row per line. A transfer-function file holds the coefficients in
descending powers of s, their standard deviations and covariance, the delay,
the band and fit, the channel names and units, and the provenance of the
data it was fitted to::

    kind = "transfer_function"
    version = 1
    input = "cmd"
    output = "pos"
    num = [1394.2]
    den = [1.0, 62.21, 1461.3]
    ...
    [source]
    path = "raw/servo_sweep.csv"
    sha256 = "..."

Floats are written with their shortest exact representation, so a
write/read round trip returns the very same numbers. Every file is written
atomically (:func:`sysid.files.atomic_path`) through the one TOML writer
(:func:`sysid.io.toml.dumps`).
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError, ParameterError
from ..files import atomic_path
from ..models import (TF_MODEL_KIND, TF_MODEL_VERSION, StateSpaceModel, TFModel,
                      model_from_dict)
from .toml import dumps

__all__ = ["MODEL_EXTENSIONS", "read_model", "write_model", "read_ss_model", "write_ss_model",
           "dumps_ss_model", "read_tf_model", "write_tf_model"]

#: File name endings of model files.
MODEL_EXTENSIONS = (".toml", ".json")
_SS_ALIGNED = ("states", "inputs", "outputs")


# -- any model ---------------------------------------------------------------
def read_model(path: str | os.PathLike) -> StateSpaceModel | TFModel:
    """A model file: a :class:`~sysid.models.TFModel` if it says ``kind = "transfer_function"``
    (or is JSON), else a grey-box :class:`~sysid.models.StateSpaceModel`."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        return read_tf_model(p)
    try:
        kind = tomllib.loads(p.read_text(encoding="utf-8")).get("kind")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        kind = None  # the grey-box reader gives the precise message
    return read_tf_model(p) if kind == TF_MODEL_KIND else read_ss_model(p)


def write_model(model: Any, path: str | os.PathLike) -> Path:
    """Write a grey-box model (``.toml``) or a transfer function (a TFModel or a
    TFEstimate; ``.toml`` or ``.json``), atomically; return the path."""
    if isinstance(model, StateSpaceModel):
        ext = Path(path).suffix.lower()
        if ext != ".toml":
            raise ParameterError(f"{path}: grey-box model files end in .toml, got "
                                 f"{ext or 'none'!r}")
        write_ss_model(model, path)
        return Path(path)
    return write_tf_model(model, path)


# -- grey-box state space ----------------------------------------------------
def read_ss_model(path: str | os.PathLike) -> StateSpaceModel:
    """Read a grey-box model file (TOML).

    Raises
    ------
    FormatError
        The file is not valid TOML or lacks a required key.
    ParameterError
        Matrix sizes disagree with the names, or a mask/bound/tie is invalid.
    """
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except FileNotFoundError as e:
        raise FormatError(f"{path}: no such model file") from e
    except tomllib.TOMLDecodeError as e:
        raise FormatError(f"{path}: not a valid TOML model file: {e}") from e
    except RecursionError:  # tomllib recurses once per nesting level
        raise FormatError(f"{path}: not a valid TOML model file (arrays or tables nested too "
                          "deep)") from None
    except UnicodeDecodeError as e:
        raise FormatError(f"{path}: not a TOML model file (not UTF-8 text at byte "
                          f"{e.start})") from e
    except (IsADirectoryError, PermissionError) as e:
        raise FormatError(f"{path}: cannot read the model file ({e.strerror})") from e
    return model_from_dict(doc, source=str(path))


def write_ss_model(model: StateSpaceModel, path: str | os.PathLike) -> None:
    """Write ``model`` as a TOML model file, atomically (the layout :func:`read_ss_model` reads)."""
    text = dumps_ss_model(model)
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def dumps_ss_model(model: StateSpaceModel, comments: tuple[str, ...] = ()) -> str:
    """The model file's text: one matrix row per line, as in DESIGN.md."""
    return dumps(model.to_dict(), comments=comments, indent=2, inline_arrays=True,
                 align=_SS_ALIGNED)


# -- transfer functions ------------------------------------------------------
def _plain(obj: Any, toml: bool = True) -> Any:
    """Serialisable copy: numpy -> Python; for TOML (which has no null) None is
    dropped from tables and written 'none' in arrays, JSON keeps null."""
    if isinstance(obj, dict):
        return {str(k): _plain(v, toml) for k, v in obj.items() if v is not None or not toml}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [("none" if toml else None) if v is None else _plain(v, toml) for v in list(obj)]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def write_tf_model(estimate: Any, path: str | os.PathLike) -> Path:
    """Write an identified model to ``path`` (``.toml`` or ``.json``), atomically.

    Parameters
    ----------
    estimate : TFEstimate or TFModel
    path : path-like
        The extension chooses the format.

    Returns
    -------
    Path
        The file written.

    Examples
    --------
    >>> write_tf_model(est, "models/servo.toml")          # doctest: +SKIP
    >>> read_tf_model("models/servo.toml").den           # doctest: +SKIP
    array([   1.  ,   62.2 , 1461.  ])
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in MODEL_EXTENSIONS:
        raise ParameterError(f"{path}: model files end in .toml or .json, got {ext or 'none'!r}")
    data = TFModel.from_estimate(estimate).to_dict()
    if ext == ".toml":
        text = dumps(_plain(data))
    else:
        text = json.dumps(_plain(data, toml=False), indent=2, allow_nan=True)
    with atomic_path(p) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return p


def read_tf_model(path: str | os.PathLike) -> TFModel:
    """Read a model written by :func:`write_tf_model`.

    Raises
    ------
    FormatError
        Missing file, not TOML/JSON, or a key missing or of the wrong shape
        (the message names the file and the key).
    """
    p = Path(path)
    if not p.is_file():
        raise FormatError(f"{path}: no such model file")
    try:
        text = p.read_text(encoding="utf-8")
        if p.suffix.lower() == ".json":
            d = json.loads(text)
        else:
            d = tomllib.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise FormatError(f"{path}: not a valid model file ({exc})") from exc
    except RecursionError:
        raise FormatError(f"{path}: not a valid model file (nested too deep)") from None
    if not isinstance(d, dict) or d.get("kind") != TF_MODEL_KIND:
        raise FormatError(f"{path}: expected kind = {TF_MODEL_KIND!r}, found {d.get('kind')!r}"
                          if isinstance(d, dict) else f"{path}: not a model table")
    if d.get("version", TF_MODEL_VERSION) > TF_MODEL_VERSION:
        raise FormatError(f"{path}: model file version {d['version']} is newer than "
                          f"supported ({TF_MODEL_VERSION})")

    def vec(key, size=None, required=True):
        if key not in d:
            if required:
                raise FormatError(f"{path}: missing key {key!r}")
            return None
        try:
            v = np.asarray(d[key], dtype=float)
        except (TypeError, ValueError):
            raise FormatError(f"{path}: {key!r} must be a list of numbers") from None
        if v.ndim != 1 or v.size == 0 or (size is not None and v.size != size):
            want = f"{size} numbers" if size is not None else "a non-empty list"
            raise FormatError(f"{path}: {key!r} must be {want}, found {d[key]!r}")
        if not np.all(np.isfinite(v)):
            raise FormatError(f"{path}: {key!r} has a non-finite value")
        return v

    num = vec("num")
    den = vec("den")
    if den[0] != 1.0:
        raise FormatError(f"{path}: 'den' must be monic (den[0] == 1), found {den[0]!r}")
    if num.size > den.size:
        raise FormatError(f"{path}: more numerator ({num.size}) than denominator "
                          f"({den.size}) coefficients")
    num_std = vec("num_std", num.size, required=False)
    den_std = vec("den_std", den.size, required=False)
    cov = d.get("covariance")
    k = num.size + den.size
    if cov is not None:
        cov = np.asarray(cov, dtype=float)
        if cov.shape != (k, k):
            raise FormatError(f"{path}: 'covariance' must be {k}x{k}, found {cov.shape}")
    band = d.get("band_hz", [math.nan, math.nan])
    return TFModel(
        num=num, den=den,
        num_std=num_std if num_std is not None else np.zeros(num.size),
        den_std=den_std if den_std is not None else np.zeros(den.size),
        delay=float(d.get("delay_s", 0.0)), delay_std=float(d.get("delay_std_s", 0.0)),
        band=(float(band[0]), float(band[1])), fit_percent=float(d.get("fit_percent", math.nan)),
        converged=bool(d.get("converged", True)), input=str(d.get("input", "")),
        output=str(d.get("output", "")), input_unit=str(d.get("input_unit", "")),
        output_unit=str(d.get("output_unit", "")), cov=cov,
        source=dict(d.get("source", {})), params=dict(d.get("fit", {})),
    )
