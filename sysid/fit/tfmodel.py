"""Identified transfer functions on disk: a small TOML (or JSON) file.

Later analyses (simulation, the grey-box fit, reports) load a servo that
``tfest`` identified without refitting it. The file holds the coefficients
in descending powers of s, their standard deviations and covariance, the
delay, the band and fit, the channel names and units, and the provenance of
the data it was fitted to::

    kind = "transfer_function"
    version = 1
    input = "cmd"
    output = "pos"
    num = [1394.2]
    den = [1.0, 62.21, 1461.3]
    num_std = [2.1]
    den_std = [0.0, 0.12, 2.3]
    delay_s = 0.0
    band_hz = [0.5, 8.0]
    fit_percent = 99.2
    [source]
    path = "raw/servo_sweep.csv"
    sha256 = "..."

Floats are written with their shortest exact representation, so a
save/load round trip returns the very same numbers. Files are written
atomically (:func:`sysid.files.atomic_path`).
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError, ParameterError
from ..files import atomic_path

__all__ = ["TFModel", "save_model", "load_model", "MODEL_VERSION"]

MODEL_VERSION = 1
_KIND = "transfer_function"


@dataclass(eq=False)
class TFModel:
    """A saved transfer function ``num(s)/den(s) * exp(-s delay)``.

    Accepted wherever a model is (``simulate``, ``time_fit``,
    ``step_metrics``); ``num``/``den`` in descending powers of s.
    """

    num: np.ndarray
    den: np.ndarray
    num_std: np.ndarray
    den_std: np.ndarray
    delay: float = 0.0
    delay_std: float = 0.0
    band: tuple = (math.nan, math.nan)
    fit_percent: float = math.nan
    converged: bool = True
    input: str = ""
    output: str = ""
    input_unit: str = ""
    output_unit: str = ""
    cov: np.ndarray | None = None
    source: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)

    @property
    def sys(self):
        """Rational part as a python-control ``TransferFunction`` (delay kept apart)."""
        import control

        return control.tf(self.num, self.den)

    @property
    def poles(self) -> np.ndarray:
        return np.roots(self.den)

    @property
    def zeros(self) -> np.ndarray:
        return np.roots(self.num) if len(self.num) > 1 else np.zeros(0, complex)

    @property
    def dc_gain(self) -> float:
        return float(self.num[-1] / self.den[-1]) if self.den[-1] != 0 else math.inf

    def response(self, freq_hz) -> np.ndarray:
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        return np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-s * self.delay)

    def to_dict(self) -> dict:
        d = {
            "kind": _KIND, "version": MODEL_VERSION,
            "input": self.input, "output": self.output,
            "input_unit": self.input_unit, "output_unit": self.output_unit,
            "num": [float(v) for v in self.num], "den": [float(v) for v in self.den],
            "num_std": [float(v) for v in self.num_std],
            "den_std": [float(v) for v in self.den_std],
            "delay_s": float(self.delay), "delay_std_s": float(self.delay_std),
            "band_hz": [float(v) for v in self.band], "fit_percent": float(self.fit_percent),
            "converged": bool(self.converged),
            "source": dict(self.source), "fit": dict(self.params),
        }
        if self.cov is not None:
            d["covariance"] = [[float(v) for v in row] for row in np.asarray(self.cov)]
        return d


def _from_estimate(est: Any) -> TFModel:
    if isinstance(est, TFModel):
        return est
    if not all(hasattr(est, a) for a in ("num", "den", "num_std", "den_std", "delay")):
        raise ParameterError(
            f"save_model needs a TFEstimate or TFModel, got {type(est).__name__}"
        )
    prov = est.provenance.to_dict() if hasattr(est.provenance, "to_dict") else dict(est.provenance)
    source = {"path": prov.get("source", ""), "sha256": prov.get("sha256", ""),
              "reader": prov.get("reader", ""), "history": prov.get("history", [])}
    params = {k: v for k, v in est.params.items() if k not in ("fixed_mask",)}
    return TFModel(
        num=np.asarray(est.num, float), den=np.asarray(est.den, float),
        num_std=np.asarray(est.num_std, float), den_std=np.asarray(est.den_std, float),
        delay=float(est.delay), delay_std=float(est.delay_std), band=tuple(est.band),
        fit_percent=float(est.fit_percent), converged=bool(est.converged),
        input=est.input, output=est.output, input_unit=est.input_unit,
        output_unit=est.output_unit, cov=np.asarray(est.cov, float), source=source,
        params=params,
    )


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


def save_model(estimate: Any, path: str | os.PathLike) -> Path:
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
    >>> save_model(est, "models/servo.toml")          # doctest: +SKIP
    >>> load_model("models/servo.toml").den           # doctest: +SKIP
    array([   1.  ,   62.2 , 1461.  ])
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in (".toml", ".json"):
        raise ParameterError(f"{path}: model files end in .toml or .json, got {ext or 'none'!r}")
    model = _from_estimate(estimate)
    data = model.to_dict()
    if ext == ".toml":
        import tomli_w

        text = tomli_w.dumps(_plain(data))
    else:
        text = json.dumps(_plain(data, toml=False), indent=2, allow_nan=True)
    with atomic_path(p) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return p


def load_model(path: str | os.PathLike) -> TFModel:
    """Read a model written by :func:`save_model`.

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
    if not isinstance(d, dict) or d.get("kind") != _KIND:
        raise FormatError(f"{path}: expected kind = {_KIND!r}, found {d.get('kind')!r}"
                          if isinstance(d, dict) else f"{path}: not a model table")
    if d.get("version", MODEL_VERSION) > MODEL_VERSION:
        raise FormatError(f"{path}: model file version {d['version']} is newer than "
                          f"supported ({MODEL_VERSION})")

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
