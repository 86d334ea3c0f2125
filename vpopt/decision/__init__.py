"""Concluding a study: confirm the search's best guesses with more seeds, and decide.

Search proposes, decision concludes, study runs both; search never imports decision.
This package may use :mod:`vpopt.search` (its GP, space and storage) and never imports
:mod:`vpopt.study`, which runs it: what it reads of the study file is
:class:`~vpopt.decision.config.StudySettings` (``tests/test_import_arrows.py`` checks both).

Modules, in the order a study's end uses them (:func:`vpopt.decision.confirm.conclude`):

- :mod:`~vpopt.decision.config`: the ``[confirm]`` table and ``StudySettings``.
- :mod:`~vpopt.decision.confirm`: the confirm stage (the candidates and the baseline on
  more seeds, stored so that it resumes), and ``conclude``.
- :mod:`~vpopt.decision.race`: the select rule's race, which adds seeds only where it is
  undecided.
- :mod:`~vpopt.decision.decide`: the answer after the evidence, and its wording.
- :mod:`~vpopt.decision.worse_region` and :mod:`~vpopt.decision.map_checks`: the map of
  where the GP is sure a viewpoint is worse by delta, and the runs that check it.

Import the modules themselves (this package imports nothing, so ``vpopt study --help``
loads neither Optuna nor scikit-learn).
"""
