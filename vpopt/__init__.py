"""vpopt: choose a teleoperation camera viewpoint by how well a World-Models agent learns to reach.

Layers, each its own sub-package, lowest first (a layer imports only those above it here):

- ``vpopt.scene``      the PyBullet scene (robot, task, renderer, scene files), ``Viewpoint``
- ``vpopt.worldmodel`` VAE, MDN-RNN, linear controller and their training
- ``vpopt.objective``  the ``Objective`` contract over a ``RunSpec``; f(theta, phi) itself
                       (``vpopt.objective:evaluate``) and synthetic objectives
- ``vpopt.stats``      intervals, tests, power, selection and equivalence (pure functions)
- ``vpopt.experiment`` the runner, run records, study/grid file core, ``vpopt grid``
- ``vpopt.search``     proposing viewpoints: the sphere GP, its samplers, the trials' storage
- ``vpopt.decision``   concluding: the confirm stage, its race, the decision, the worse region
- ``vpopt.study``      ``vpopt study``: the study file, run through the search, then the decision
- ``vpopt.report``     ``vpopt report``: tables, plots and HTML from what studies and grids wrote
"""

from __future__ import annotations

__version__ = "0.1.0"
