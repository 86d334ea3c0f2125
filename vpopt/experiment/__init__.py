"""Experiments: runs of the objective over chosen viewpoints, and the tables they write.

``vpopt study`` (:mod:`vpopt.study`, Bayesian search over the sphere) and ``vpopt grid``
(here, a fixed grid such as the paper's Table III) are two ways to choose viewpoints over
one runner, one seed list, one run-record type and one writer of ``runs.csv`` /
``curves.csv``; :mod:`vpopt.report` only reads what they wrote. Modules:

- :mod:`~vpopt.experiment.runner`: ``resolve_objective``, ``run_one``, ``run_many``,
  ``iter_runs`` (loky processes), ``machine_info``.
- :mod:`~vpopt.experiment.compute`: the ``[compute]`` table (``ComputeConfig``) and the
  Dask session that sends every run to a ``dask.distributed`` cluster.
- :mod:`~vpopt.experiment.records`: ``RUN_COLUMNS``/``CURVE_COLUMNS``, ``run_row``,
  ``write_run_tables``, ``paper_label``.
- :mod:`~vpopt.experiment.files`: the study/grid file loader core and ``seed_list``.
- :mod:`~vpopt.experiment.grid_config`: the grid file (``GridConfig``, ``load_grid``).
- :mod:`~vpopt.experiment.grid`: ``run_grid(config) -> GridResult``.

``vpopt grid`` itself is ``vpopt/grid_cli.py``: it runs a grid here and then builds its
report, so it sits above both layers, beside the command table in ``vpopt/cli.py``.

Import the modules themselves (this package imports nothing, so ``vpopt grid --help``
loads neither torch nor Optuna).
"""
