"""The sweep engine: plans from --vary, runs on Dask or the pool, rows and resume, statistics, figures."""
