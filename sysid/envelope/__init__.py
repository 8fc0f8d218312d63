"""The flutter envelope: where will a clearance series reach flutter, and is the next step safe?

The runs of a clearance series climb in dynamic pressure ``q``; from their
modal estimates (and, for the model-based prediction, their sweeps) this
package predicts the flutter onset with an interval:

- :mod:`~sysid.envelope.margin`: the Zimmerman-Weissenburger flutter margin ``F``
  of two modes and its std;
- :mod:`~sysid.envelope.extrapolation`: damping extrapolation and the flutter-margin
  prediction, weighted polynomials in ``q`` extrapolated to zero (:class:`OnsetPrediction`);
- :mod:`~sysid.envelope.parametric`: the grey-box model as ``A(q) = A0 + q A1 + q^2 A2``
  fitted jointly to the sweeps, and its onset draws;
- :mod:`~sysid.envelope.tracking`: the mode pair followed across the runs;
- :mod:`~sysid.envelope.predict`: :func:`flutter`, the three predictions side by side
  and the go/stop statement (:class:`FlutterResult`), the campaign's ``flutter`` analysis.

It sits above :mod:`sysid.estimate` and :mod:`sysid.fit` (it uses both) and
below :mod:`sysid.campaign`.
"""

from .extrapolation import OnsetPrediction, damping_extrapolation, flutter_margin
from .margin import margin
from .parametric import ParametricFit, coupling_entries, fit_parametric, onset_draws
from .predict import FlutterResult, flutter, format_g3
from .tracking import follow_pair

__all__ = [
    "damping_extrapolation", "flutter_margin", "OnsetPrediction", "margin",
    "fit_parametric", "ParametricFit", "coupling_entries", "onset_draws",
    "follow_pair", "flutter", "FlutterResult", "format_g3",
]
