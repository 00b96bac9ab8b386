"""Evaluation at scale: sweeps of plans and closed-loop runs on Dask, resumable, with a report.

* :mod:`arcnav.eval.spec` -- the sweep file (``format: arcnav.eval``) and the flags, expanded to tasks;
* :mod:`arcnav.eval.task` -- one task (one plan or one run, seeded, every input named), its key
  (a hash of its inputs and arcnav's version) and :func:`~arcnav.eval.task.run_task`, which runs it
  exactly as ``arcnav plan`` / ``arcnav run`` would and returns its result row;
* :mod:`arcnav.eval.table` -- the result table (Parquet, one row per task), written as rows arrive,
  with a journal so that nothing finished is lost;
* :mod:`arcnav.eval.engine` -- the sweep on ``dask.distributed`` (a ``LocalCluster`` or an existing
  scheduler): bounded retries of tasks whose worker died, progress, Ctrl-C;
* :mod:`arcnav.eval.report` -- per-group success with a Wilson interval, error and time quantiles,
  and the figures.

Importing this package imports neither dask nor pyarrow nor matplotlib: each module imports what it
needs when it runs.
"""
