"""Coverage draws, one module per estimator family (see ``bench_coverage.py``).

Each module here defines ``run(n_draws: int, seed: int) -> list[dict]``: for every
independent simulated draw (new noise *and* new true parameters), one row per
estimated parameter ``{"estimator", "parameter", "truth", "estimate", "std"}``
(``std`` None where the estimator gave none). ``bench_coverage.py`` turns the rows
into the coverage table.
"""
