"""The demo campaign: a simulated aeroelastic wind-tunnel article and its tests.

:func:`write_demo` (:mod:`sysid.demo.scenario`) writes ``experiments/demo/`` (raw
lab files, the manifest and the true parameters) so every analysis in sysid can
be run and checked against known answers; :mod:`sysid.demo.article` holds the article
(servos, modal aeroelastic plant, GVT structure, sensors) and
:mod:`sysid.demo.simulation` the exact LTI simulation and the excitation
signals.
"""

from .article import (
    BENCH_SERVO,
    CONFIGS,
    SENSORS,
    SERVOS,
    AeroelasticArticle,
    Mode,
    Sensor,
    Servo,
    WingStructure,
    modes_from_eigenvalues,
)
from .scenario import CAMPAIGN_NAME, write_demo
from .simulation import simulate

__all__ = [
    "write_demo",
    "CAMPAIGN_NAME",
    "AeroelasticArticle",
    "WingStructure",
    "Servo",
    "Sensor",
    "Mode",
    "SERVOS",
    "BENCH_SERVO",
    "SENSORS",
    "CONFIGS",
    "modes_from_eigenvalues",
    "simulate",
]
