"""Model fitting: transfer functions and grey-box state-space models (no plotting, no printing).

- :func:`tfest`: transfer function from an FRF or a Record (:class:`TFEstimate`)
- :func:`validate_model`, :func:`compare_models`, :func:`simulate`, :func:`time_fit`,
  :func:`step_metrics`: time-domain checks of identified models
- :func:`fit_greybox`, :func:`fit_input_column`: grey-box state space (:class:`GreyboxResult`)
- :func:`load_tf_model` / :func:`save_tf_model`: transfer-function model files
  (:mod:`sysid.fit.tfmodel`); :func:`load_ss_model` / :func:`save_ss_model`: grey-box
  model files (:mod:`sysid.fit.ssmodel`)
- :func:`fit_percent`: the normalised fit every fitter reports (:mod:`sysid.fit.goodness`)

``from sysid.fit import tfest`` is the function; the module's other names are
imported by path (``from sysid.fit.tfest import TFEstimate``).
"""

from .goodness import fit_percent
from .greybox import GreyboxResult, InputColumnResult, fit_greybox, fit_input_column
from .ssmodel import StateSpaceModel
from .ssmodel import load_model as load_ss_model
from .ssmodel import save_model as save_ss_model
from .tfest import TFEstimate, tfest
from .tfmodel import TFModel
from .tfmodel import load_model as load_tf_model
from .tfmodel import save_model as save_tf_model
from .validate import (ModelComparison, StepMetrics, TimeFit, Validation, compare_models,
                       simulate, step_metrics, time_fit, validate_model)

__all__ = [
    "tfest", "TFEstimate",
    "validate_model", "compare_models", "simulate", "time_fit", "step_metrics",
    "Validation", "ModelComparison", "TimeFit", "StepMetrics",
    "fit_greybox", "fit_input_column", "GreyboxResult", "InputColumnResult",
    "load_tf_model", "save_tf_model", "TFModel",
    "load_ss_model", "save_ss_model", "StateSpaceModel",
    "fit_percent",
]
