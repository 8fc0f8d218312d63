"""Reference values a test is checked against: handbook formulas, not estimates from data.

- :mod:`~sysid.reference.beam`: Euler-Bernoulli cantilever frequencies (bending,
  torsion, tip mass) in SI and handbook weight form.

A reference table goes to :func:`sysid.estimate.correlate.correlate` (or a
``correlate`` analysis) as the prediction the measured modes are compared with.
"""
