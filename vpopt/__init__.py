"""vpopt: choose a teleoperation camera viewpoint by how well a World-Models agent learns to reach.

Layers, each its own sub-package:

- ``vpopt.scene``      the PyBullet reaching scene and the camera ``Viewpoint``
- ``vpopt.worldmodel`` VAE, MDN-RNN, linear controller and their training
- ``vpopt.objective``  ``evaluate(viewpoint, seed, budget, runs_dir) -> RunResult``: f(theta, phi)
- ``vpopt.stats``      intervals, tests and power for comparing viewpoints
- ``vpopt.search``     ``vpopt study``: Optuna search over the viewpoint sphere
- ``vpopt.report``     ``vpopt grid`` (the paper's Table III) and ``vpopt report``
"""

from __future__ import annotations

__version__ = "0.1.0"
