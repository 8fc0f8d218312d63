"""Estimators: pure functions on Records and arrays (no plotting, no files, no printing).

- :mod:`~sysid.estimate.spectral`: Welch PSD/CSD, FRF (H1/H2/Hv), coherence, spectrogram
- :mod:`~sysid.estimate.peaks`: PSD peaks per run and across runs
- :mod:`~sysid.estimate.hammer`: impact-hammer hit detection, windows, averaged FRFs
- :mod:`~sysid.estimate.modal`: LSCF poles with stabilization, LSFD shapes, half-power, circle fit
- :mod:`~sysid.estimate.decay`: free-decay segment, log decrement, damped-sine fit
- :mod:`~sysid.estimate.trends`: damping/frequency across runs: trends against test conditions,
  Welch's t-test, on arrays and on per-run results
- :mod:`~sysid.estimate.correlate`: test-vs-model tables (handbook values: :mod:`sysid.reference`)
"""

from .correlate import correlate, mac
from .decay import DecayOptions, compare_damping, damped_sine_fit, decay_segment, log_decrement
from .hammer import HammerOptions, detect_hits, hammer_test, hammer_test_from_hits
from .modal import circle_fit, half_power_bandwidth, lscf
from .peaks import peaks_across, psd_peaks
from .spectral import (WelchOptions, cross_spectral_matrix, frf, frf_from_spectra, psd,
                       spectrogram)
from .trends import linear_trend, trend, welch_test

__all__ = [
    "frf", "psd", "spectrogram", "cross_spectral_matrix", "frf_from_spectra", "WelchOptions",
    "psd_peaks", "peaks_across",
    "detect_hits", "hammer_test", "hammer_test_from_hits", "HammerOptions",
    "lscf", "half_power_bandwidth", "circle_fit",
    "log_decrement", "decay_segment", "damped_sine_fit", "compare_damping", "DecayOptions",
    "linear_trend", "trend", "welch_test", "correlate", "mac",
]
