"""Scenario sweeps: a TOML spec of points and modes, run on Dask, results as a table.

spec (the TOML format), plan (runs and their keys), shipping (the FMUs to the workers),
worker (one run on a worker), execution (Dask), table (runs.parquet), report and heatmaps
(summary.md and figures), runner (the ``semiactive-ftc sweep`` command).
"""
