"""What a notebook user reaches for is one import away."""

from __future__ import annotations

import importlib


def test_fit_face():
    from sysid.fit import tfest
    from sysid.io import read_ss_model as load_ss_model, read_tf_model as load_tf_model
    from sysid.io.model import read_ss_model as ss_load, read_tf_model as tf_load

    assert callable(tfest) and tfest.__name__ == "tfest"
    assert load_tf_model is tf_load and load_ss_model is ss_load and load_tf_model is not load_ss_model
    # the module is still imported by its path
    assert importlib.import_module("sysid.fit.tfest").TFEstimate.__name__ == "TFEstimate"
    import sysid.fit as fit

    for name in ("compare_models", "validate_model", "fit_greybox", "fit_percent"):
        assert callable(getattr(fit, name)), name


def test_estimate_face():
    import sysid.estimate as est

    for name in ("frf", "psd", "psd_peaks", "log_decrement", "hammer_test", "lscf", "trend",
                 "welch_test", "correlate", "mac", "HammerOptions"):
        assert callable(getattr(est, name)), name
        assert name in est.__all__
