"""Robustness studies at scale: study files, a Dask runner, Parquet results, reports."""
