"""Model fitting: transfer functions and grey-box state-space models (no plotting, no printing).

- :func:`tfest`: transfer function from an FRF or a Record (:class:`TFEstimate`)
- :func:`validate_model`, :func:`compare_models`, :func:`simulate`, :func:`time_fit`,
  :func:`step_metrics`: time-domain checks of identified models
- :func:`fit_greybox`, :func:`fit_input_column`: grey-box state space (:class:`GreyboxResult`)
- :class:`TFModel`, :class:`StateSpaceModel`: the models (:mod:`sysid.models`); their
  files are read and written by :mod:`sysid.io.model` (``sysid.io.read_model``,
  ``sysid.io.write_model``)
- :func:`fit_percent`: the normalised fit every fitter reports (:mod:`sysid.goodness`)

``from sysid.fit import tfest`` is the function; the module's other names are
imported by path (``from sysid.fit.tfest import TFEstimate``).
"""

from ..goodness import fit_percent
from ..models import StateSpaceModel, TFModel
from .greybox import GreyboxResult, InputColumnResult, fit_greybox, fit_input_column
from .tfest import TFEstimate, tfest
from .validate import (ModelComparison, StepMetrics, TimeFit, Validation, compare_models,
                       simulate, step_metrics, time_fit, validate_model)

__all__ = [
    "tfest", "TFEstimate",
    "validate_model", "compare_models", "simulate", "time_fit", "step_metrics",
    "Validation", "ModelComparison", "TimeFit", "StepMetrics",
    "fit_greybox", "fit_input_column", "GreyboxResult", "InputColumnResult",
    "TFModel", "StateSpaceModel",
    "fit_percent",
]
