"""Linear models the fitters start from and return: grey-box state space and transfer functions.

:class:`StateSpaceModel` is the grey-box model of DESIGN.md ("Grey-box model
file"); :class:`TFModel` a transfer function ``tfest`` identified. Both are
plain data: :mod:`sysid.io.model` reads and writes their files.

The grey-box model file is TOML::

    states  = ["theta", "q", "eta1", "eta1_dot", "eta2", "eta2_dot"]
    inputs  = ["elevator", "aileron_in", "aileron_out"]
    outputs = ["pitch", "strain"]
    A = [[0, 1, 0, 0, 0, 0], ...]
    B = [...]
    C = [...]
    D = [...]
    [free]                 # which entries the optimiser may move
    A = "nonzero"          # "nonzero" (default), "fixed", "all" or a 0/1 matrix
    B = "nonzero"
    C = "fixed"
    D = "fixed"
    [bounds]               # optional, per parameter name
    "A[q,theta]" = [-60.0, -5.0]
    "scale[B:aileron_out]" = [0.2, 2.0]
    [ties]                 # optional: a whole B column moves as one scale factor
    B = ["aileron_out"]

``"nonzero"`` frees the entries that are not zero in the prior, except the
kinematic relations of A (rows whose only non-zero entry is a 1, such as
``d theta/dt = q``): those are structure, and freeing them would only make
the state scaling unidentifiable. Parameters are named ``A[row,col]`` with
state/input/output names (``A[q,theta]``, ``B[q,elevator]``); a tied column
is one parameter ``scale[B:input]`` multiplying the prior column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import FormatError, ParameterError

__all__ = [
    "MATRICES",
    "FREE_MODES",
    "StateSpaceModel",
    "Parameter",
    "Parametrisation",
    "model_from_dict",
    "kinematic_rows",
    "TFModel",
    "TF_MODEL_KIND",
    "TF_MODEL_VERSION",
]

MATRICES = ("A", "B", "C", "D")
FREE_MODES = ("nonzero", "fixed", "all")
_DEFAULT_FREE = {"A": "nonzero", "B": "nonzero", "C": "fixed", "D": "fixed"}
_KNOWN_KEYS = {"states", "inputs", "outputs", "A", "B", "C", "D", "free", "bounds", "ties", "name"}


@dataclass
class StateSpaceModel:
    """A named linear model ``dx/dt = A x + B u``, ``y = C x + D u`` with free-entry masks.

    Parameters
    ----------
    states, inputs, outputs : list of str
        Names; inputs and outputs are channel names in the runs.
    A, B, C, D : ndarray
        Shapes (n, n), (n, m), (p, n), (p, m).
    free : dict of str to ndarray of bool
        For each matrix, the entries the optimiser may move.
    bounds : dict of str to (float, float)
        Optional bounds per parameter name (see module docstring).
    ties : dict of str to list of str
        ``{"B": [input, ...]}``: those B columns move as one scale factor.
    free_spec : dict
        The free-entry specification as written in the file (kept for saving).
    name : str
    """

    states: list[str]
    inputs: list[str]
    outputs: list[str]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    free: dict[str, np.ndarray] = field(default_factory=dict)
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    ties: dict[str, list[str]] = field(default_factory=dict)
    free_spec: dict[str, Any] = field(default_factory=dict)
    name: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        self.states = [str(s) for s in self.states]
        self.inputs = [str(s) for s in self.inputs]
        self.outputs = [str(s) for s in self.outputs]
        where = f"{self.source}: " if self.source else ""
        for label, names in (("states", self.states), ("inputs", self.inputs),
                             ("outputs", self.outputs)):
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ParameterError(f"{where}duplicate {label} names: {', '.join(dup)}")
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        if n == 0:
            raise ParameterError(f"{where}model has no states")
        expected = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
        for key, shape in expected.items():
            mat = _as_matrix(getattr(self, key), key, shape, where)
            setattr(self, key, mat)
        spec = {**_DEFAULT_FREE, **(self.free_spec or {})}
        free = dict(self.free or {})
        for key in MATRICES:
            if key not in free:
                free[key] = _free_mask(key, spec.get(key, _DEFAULT_FREE[key]),
                                       getattr(self, key), where)
            else:
                free[key] = np.asarray(free[key], dtype=bool)
                if free[key].shape != expected[key]:
                    raise ParameterError(
                        f"{where}free mask of {key} has shape {free[key].shape}, "
                        f"expected {expected[key]}")
        self.free = free
        self.free_spec = spec
        ties = {}
        for key, cols in (self.ties or {}).items():
            if isinstance(cols, str) or not isinstance(cols, (list, tuple)):
                raise ParameterError(
                    f"{where}ties.{key} must be a list of input names, got {cols!r}")
            ties[str(key)] = [str(c) for c in cols]
        for key, cols in ties.items():
            dup = sorted({c for c in cols if cols.count(c) > 1})
            if dup:
                raise ParameterError(f"{where}ties.{key} lists {', '.join(dup)} more than once")
            if key != "B":
                raise ParameterError(
                    f"{where}ties: only B columns can be tied (scale factor per input), "
                    f"got {key!r}")
            for c in cols:
                if c not in self.inputs:
                    raise ParameterError(
                        f"{where}ties: B column {c!r} is not an input; inputs: "
                        f"{', '.join(self.inputs)}")
        self.ties = ties
        bounds = {}
        for pname, bd in (self.bounds or {}).items():
            try:
                lo, hi = (float(v) for v in bd)
            except (TypeError, ValueError) as e:
                raise ParameterError(
                    f"{where}bounds of {pname!r} must be [low, high], got {bd!r}") from e
            if not lo < hi:
                raise ParameterError(f"{where}bounds of {pname!r}: low {lo} is not below high {hi}")
            bounds[str(pname)] = (lo, hi)
        self.bounds = bounds

    # -- views -----------------------------------------------------------
    @property
    def n_states(self) -> int:
        return len(self.states)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.A, self.B, self.C, self.D

    def to_control(self):
        """The model as a python-control ``StateSpace`` with state/input/output names."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, states=list(self.states),
                          inputs=list(self.inputs), outputs=list(self.outputs),
                          name=self.name or None)

    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def replace(self, **changes: Any) -> "StateSpaceModel":
        """A copy with some fields replaced; masks are rebuilt only if given."""
        kw = dict(states=self.states, inputs=self.inputs, outputs=self.outputs,
                  A=self.A.copy(), B=self.B.copy(), C=self.C.copy(), D=self.D.copy(),
                  free={k: v.copy() for k, v in self.free.items()},
                  bounds=dict(self.bounds), ties={k: list(v) for k, v in self.ties.items()},
                  free_spec=dict(self.free_spec), name=self.name, source=self.source)
        kw.update(changes)
        return StateSpaceModel(**kw)

    def with_input(self, name: str, column: Sequence[float], *,
                   d_column: Sequence[float] | None = None) -> "StateSpaceModel":
        """A copy with one more input (B column, D column) appended; it is saved as fixed."""
        if name in self.inputs:
            raise ParameterError(f"input {name!r} is already in the model")
        col = np.asarray(column, dtype=float).reshape(-1)
        if col.size != self.n_states:
            raise ParameterError(
                f"B column of {name!r} has {col.size} entries, expected {self.n_states}")
        dcol = (np.zeros(len(self.outputs)) if d_column is None
                else np.asarray(d_column, dtype=float).reshape(-1))
        free = {k: v.copy() for k, v in self.free.items()}
        free["B"] = np.c_[free["B"], np.zeros(self.n_states, dtype=bool)]
        free["D"] = np.c_[free["D"], np.zeros(len(self.outputs), dtype=bool)]
        spec = dict(self.free_spec)
        for key in ("B", "D"):  # the file must say which entries are free explicitly now
            spec[key] = free[key].astype(int).tolist()
        return self.replace(inputs=self.inputs + [name], B=np.c_[self.B, col],
                            D=np.c_[self.D, dcol], free=free, free_spec=spec)

    def to_dict(self) -> dict:
        """The TOML document as a dict (same layout as the file)."""
        doc: dict[str, Any] = {}
        if self.name:
            doc["name"] = self.name
        doc.update(states=list(self.states), inputs=list(self.inputs),
                   outputs=list(self.outputs))
        for key in MATRICES:
            doc[key] = [[float(v) for v in row] for row in getattr(self, key)]
        free = {}
        for key in MATRICES:
            spec = self.free_spec.get(key, _DEFAULT_FREE[key])
            if isinstance(spec, str) and np.array_equal(
                    _free_mask(key, spec, getattr(self, key), ""), self.free[key]):
                free[key] = spec
            else:
                free[key] = self.free[key].astype(int).tolist()
        doc["free"] = free
        if self.bounds:
            doc["bounds"] = {k: [float(lo), float(hi)] for k, (lo, hi) in self.bounds.items()}
        if self.ties:
            doc["ties"] = {k: list(v) for k, v in self.ties.items()}
        return doc

    def parametrisation(self) -> "Parametrisation":
        """The free parameters of this model (see :class:`Parametrisation`)."""
        return Parametrisation(self)


@dataclass(frozen=True)
class Parameter:
    """One free parameter: a matrix entry, or a scale factor of a tied B column.

    ``entries`` lists ``(matrix, row, col, coef)``: the parameter value ``p``
    contributes ``coef * p`` to that entry.
    """

    name: str
    prior: float
    entries: tuple
    scale: float
    lower: float = -math.inf
    upper: float = math.inf


class Parametrisation:
    """Affine map from a parameter vector to (A, B, C, D).

    Every matrix is ``M(p) = M_fixed + sum_k p_k G_k``, with ``G_k`` one entry
    (coefficient 1) for a free entry, or the prior column for a tied scale
    factor. The ``G`` tensors are what the analytic Jacobians need.

    Raises
    ------
    ParameterError
        If no entry is free, or a bound names an unknown parameter or
        excludes the prior value.
    """

    def __init__(self, model: StateSpaceModel) -> None:
        self.model = model
        n, m, p = model.n_states, len(model.inputs), len(model.outputs)
        rows = {"A": model.states, "B": model.states, "C": model.outputs, "D": model.outputs}
        cols = {"A": model.states, "B": model.inputs, "C": model.states, "D": model.inputs}
        tied = set(model.ties.get("B", []))
        fixed = {k: getattr(model, k).copy() for k in MATRICES}
        params: list[Parameter] = []
        for key in MATRICES:
            mat = getattr(model, key)
            mask = model.free[key]
            for i, j in zip(*np.nonzero(mask)):
                if key == "B" and model.inputs[j] in tied:
                    continue
                fixed[key][i, j] = 0.0
                v = float(mat[i, j])
                params.append(Parameter(
                    f"{key}[{rows[key][i]},{cols[key][j]}]", v,
                    ((key, int(i), int(j), 1.0),), _typical_scale(mat, i, v)))
        for name in model.ties.get("B", []):
            j = model.inputs.index(name)
            col = model.B[:, j]
            if not np.any(col):
                raise ParameterError(
                    f"ties: B column {name!r} is all zero in the prior; "
                    "a scale factor cannot move it")
            fixed["B"][:, j] = 0.0
            ents = tuple(("B", int(i), j, float(col[i])) for i in np.nonzero(col)[0])
            params.append(Parameter(f"scale[B:{name}]", 1.0, ents, 1.0))
        if not params:
            where = f"{model.source}: " if model.source else ""
            raise ParameterError(
                f"{where}all parameters are fixed (free: "
                + ", ".join(f"{k}={_spec_label(model.free_spec.get(k))}" for k in MATRICES)
                + "); free at least one entry of A or B")
        names = [q.name for q in params]
        for bname, (lo, hi) in model.bounds.items():
            if bname not in names:
                raise ParameterError(
                    f"bounds: {bname!r} is not a free parameter; free parameters: "
                    f"{', '.join(names)}")
        out = []
        for q in params:
            lo, hi = model.bounds.get(q.name, (-math.inf, math.inf))
            if not lo <= q.prior <= hi:
                raise ParameterError(
                    f"bounds of {q.name!r} are [{lo}, {hi}] but its prior value is {q.prior}")
            out.append(Parameter(q.name, q.prior, q.entries, q.scale, lo, hi))
        self.parameters = out
        self.fixed = fixed
        K = len(out)
        self.G = {"A": np.zeros((K, n, n)), "B": np.zeros((K, n, m)),
                  "C": np.zeros((K, p, n)), "D": np.zeros((K, p, m))}
        for k, q in enumerate(out):
            for key, i, j, c in q.entries:
                self.G[key][k, i, j] += c
        self.prior = np.array([q.prior for q in out])
        self.scales = np.array([q.scale for q in out])
        self.lower = np.array([q.lower for q in out])
        self.upper = np.array([q.upper for q in out])
        self.names = names

    def __len__(self) -> int:
        return len(self.parameters)

    def matrices(self, theta: np.ndarray) -> tuple[np.ndarray, ...]:
        """(A, B, C, D) at parameter vector ``theta``."""
        theta = np.asarray(theta, dtype=float)
        return tuple(self.fixed[k] + np.tensordot(theta, self.G[k], axes=1) for k in MATRICES)

    def to_model(self, theta: np.ndarray) -> StateSpaceModel:
        """The model with the fitted parameters in place (masks, bounds, ties kept)."""
        A, B, C, D = self.matrices(theta)
        return self.model.replace(A=A, B=B, C=C, D=D)


def _typical_scale(mat: np.ndarray, i: int, v: float) -> float:
    if v != 0.0:
        return abs(v)
    row = np.abs(mat[i][mat[i] != 0])
    if row.size:
        return float(np.sqrt(np.mean(row**2)))
    nz = np.abs(mat[mat != 0])
    return float(np.sqrt(np.mean(nz**2))) if nz.size else 1.0


def _spec_label(spec: Any) -> str:
    return spec if isinstance(spec, str) else "matrix"


def _numbers_only(value: Any, key: str, where: str) -> None:
    """Entries must be TOML numbers: ``"1.0"`` and ``true`` are not (no silent coercion)."""
    rows = value if isinstance(value, list) else [value]
    for i, row in enumerate(rows):
        for j, v in enumerate(row if isinstance(row, list) else [row]):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(f"{where}matrix {key} entry [{i}, {j}] must be a number, "
                                     f"got {type(v).__name__} {str(v)[:20]!r}")


def _as_matrix(value: Any, key: str, shape: tuple[int, int], where: str) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        _numbers_only(value, key, where)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise ParameterError(
            f"{where}matrix {key} must be rows of numbers of equal length: {e}") from e
    if arr.size == 0 and 0 in shape:
        return np.zeros(shape)
    if arr.ndim == 1 and shape[0] == 1 and arr.size == shape[1]:
        arr = arr[None, :]
    if arr.shape != shape:
        raise ParameterError(
            f"{where}matrix {key} has shape {arr.shape[0] if arr.ndim else 0}x"
            f"{arr.shape[1] if arr.ndim > 1 else 1}, expected {shape[0]}x{shape[1]} "
            f"({_shape_reason(key)})")
    if not np.all(np.isfinite(arr)):
        i, j = np.argwhere(~np.isfinite(arr))[0]
        raise ParameterError(f"{where}matrix {key} has a non-finite entry at [{i}, {j}]")
    return arr


def _shape_reason(key: str) -> str:
    return {"A": "states x states", "B": "states x inputs", "C": "outputs x states",
            "D": "outputs x inputs"}[key]


def kinematic_rows(A: np.ndarray) -> np.ndarray:
    """Rows of A that only say ``dx_i/dt = x_j`` (one non-zero entry, equal to 1)."""
    nz = A != 0
    return (nz.sum(axis=1) == 1) & np.isclose(np.where(nz, A, 0).sum(axis=1), 1.0)


def _free_mask(key: str, spec: Any, mat: np.ndarray, where: str) -> np.ndarray:
    if isinstance(spec, str):
        check_free = spec if spec in FREE_MODES else None
        if check_free is None:
            raise ParameterError(
                f"{where}free.{key} = {spec!r}: expected one of "
                f"{', '.join(repr(f) for f in FREE_MODES)} or a 0/1 matrix")
        if spec == "fixed":
            return np.zeros(mat.shape, dtype=bool)
        if spec == "all":
            return np.ones(mat.shape, dtype=bool)
        mask = mat != 0
        if key == "A":
            mask[kinematic_rows(mat)] = False
        return mask
    try:
        arr = np.array(spec, dtype=float)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"{where}free.{key} must be a string or a 0/1 matrix: {e}") from e
    if arr.ndim == 1 and mat.shape[0] == 1 and arr.size == mat.shape[1]:
        arr = arr[None, :]          # one row may be written flat, as for the matrices
    if arr.shape != mat.shape:
        raise ParameterError(
            f"{where}free.{key} mask has shape {arr.shape}, expected {mat.shape} (same as {key})")
    if not np.all((arr == 0) | (arr == 1)):
        raise ParameterError(f"{where}free.{key} mask must contain only 0 and 1")
    return arr.astype(bool)


def model_from_dict(doc: Mapping[str, Any], *, source: str = "") -> StateSpaceModel:
    """Build a :class:`StateSpaceModel` from the TOML document's dict."""
    where = f"{source}: " if source else ""
    unknown = sorted(set(doc) - _KNOWN_KEYS)
    if unknown:
        raise FormatError(
            f"{where}unknown key(s) {', '.join(unknown)}; expected "
            f"{', '.join(sorted(_KNOWN_KEYS))}")
    missing = [k for k in ("states", "inputs", "outputs", "A", "B", "C") if k not in doc]
    if missing:
        raise FormatError(f"{where}missing key(s): {', '.join(missing)}")
    for key in ("states", "inputs", "outputs"):
        names = doc[key]
        # a bare string would otherwise be split into one-letter names
        if not isinstance(names, (list, tuple)) or not all(isinstance(v, str) for v in names):
            raise FormatError(f"{where}{key} must be a list of names (strings), "
                              f"got {names!r}")
    for key in ("free", "bounds", "ties"):
        if not isinstance(doc.get(key, {}), Mapping):
            raise FormatError(f"{where}[{key}] must be a table, got "
                              f"{type(doc[key]).__name__} {doc[key]!r}")
    free = doc.get("free", {})
    bad = sorted(set(free) - set(MATRICES))
    if bad:
        raise FormatError(f"{where}[free] has unknown key(s) {', '.join(bad)}; expected A, B, C, D")
    n_out, n_in = len(doc["outputs"]), len(doc["inputs"])
    D = doc.get("D", np.zeros((n_out, n_in)))
    return StateSpaceModel(
        states=list(doc["states"]), inputs=list(doc["inputs"]), outputs=list(doc["outputs"]),
        A=doc["A"], B=doc["B"], C=doc["C"], D=D, free_spec=dict(free),
        bounds=dict(doc.get("bounds", {})), ties=dict(doc.get("ties", {})),
        name=str(doc.get("name", "")), source=source,
    )


# -- transfer functions -------------------------------------------------------
#: ``kind`` and layout version of a transfer-function model file.
TF_MODEL_KIND = "transfer_function"
TF_MODEL_VERSION = 1


@dataclass(eq=False)
class TFModel:
    """A saved transfer function ``num(s)/den(s) * exp(-s delay)``.

    Accepted wherever a model is (``simulate``, ``time_fit``,
    ``step_metrics``); ``num``/``den`` in descending powers of s. The file
    layout is :meth:`to_dict`; :func:`sysid.io.model.write_tf_model` writes it.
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

    @classmethod
    def from_estimate(cls, est: Any) -> "TFModel":
        """The model of a ``TFEstimate`` (or anything with its attributes); a TFModel as is."""
        if isinstance(est, TFModel):
            return est
        if not all(hasattr(est, a) for a in ("num", "den", "num_std", "den_std", "delay")):
            raise ParameterError(
                f"a transfer-function model needs a TFEstimate or TFModel, got {type(est).__name__}"
            )
        prov = (est.provenance.to_dict() if hasattr(est.provenance, "to_dict")
                else dict(est.provenance))
        source = {"path": prov.get("source", ""), "sha256": prov.get("sha256", ""),
                  "reader": prov.get("reader", ""), "history": prov.get("history", [])}
        params = {k: v for k, v in est.params.items() if k not in ("fixed_mask",)}
        return cls(
            num=np.asarray(est.num, float), den=np.asarray(est.den, float),
            num_std=np.asarray(est.num_std, float), den_std=np.asarray(est.den_std, float),
            delay=float(est.delay), delay_std=float(est.delay_std), band=tuple(est.band),
            fit_percent=float(est.fit_percent), converged=bool(est.converged),
            input=est.input, output=est.output, input_unit=est.input_unit,
            output_unit=est.output_unit, cov=np.asarray(est.cov, float), source=source,
            params=params,
        )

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
        """The model file's document (the layout :func:`sysid.io.model.read_tf_model` reads)."""
        d = {
            "kind": TF_MODEL_KIND, "version": TF_MODEL_VERSION,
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
