"""Batch decomposition on Dask: a cohort of case folders, or a parameter sweep, on a laptop or a cluster.

:func:`run` sends one task per case folder and parameter set to a
``distributed`` cluster (a LocalCluster of processes by default). Workers
read the folders themselves, so a cluster needs a filesystem every worker
sees at the same paths. The console script is ``musclegui-batch``
(:mod:`musclegui.batch.cli`). Needs the ``batch`` extra (dask, distributed).
"""

from .jobs import Job, make_jobs, parse_sweep
from .runner import BatchResult, Progress, local_client, run

__all__ = ["BatchResult", "Job", "Progress", "local_client", "make_jobs", "parse_sweep", "run"]
