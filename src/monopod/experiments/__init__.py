"""Studies: parameter sweeps in parallel (dask.distributed), threshold searches by bisection,
and the reproduction of the paper's Table I and Figs. 3-5.

One module per concern: `space` (the parameters of a run, their ranges, grids, run ids),
`runner` (one run -> one row of summaries), `store` (durable rows, resume, runs.parquet),
`sweep` (the cluster and the sweep), `bisection` (threshold search of a survival rule),
`reproduce` (Table I, the figures' data, robustness thresholds). The study folder's format
is in docs/file-formats.md.
"""
