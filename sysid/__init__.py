"""sysid: system identification and experiment analysis workbench.

Read a log, estimate, fit, report::

    import sysid
    rec = sysid.read("run.parquet")
"""

from .core import FRF, KINDS, ROLES, Channel, Provenance, Record, Spectrum
from .errors import SysidError
from .io import read

__version__ = "0.1.0"

__all__ = ["read", "Record", "Channel", "Provenance", "FRF", "Spectrum", "KINDS", "ROLES",
           "SysidError", "__version__"]
