"""Names that moved out of ``vpopt.search`` keep working from their old paths until the next
version: the old import warns (``DeprecationWarning``, naming the new place) and gives
the very object of the new one, and the new import does not warn."""

from __future__ import annotations

import importlib
import warnings

import pytest

#: (old module, name, new module): a name of every module that moved, and every name
#: that left a module which stays
MOVED = [
    ("vpopt.search.confirm", "confirm_runs", "vpopt.decision.confirm"),
    ("vpopt.search.confirm", "store_batch", "vpopt.decision.confirm"),
    ("vpopt.search.confirm", "finalize", "vpopt.study.run"),
    ("vpopt.search.confirm", "provenance", "vpopt.study.run"),
    ("vpopt.search.race", "run_race", "vpopt.decision.race"),
    ("vpopt.search.decide", "decide", "vpopt.decision.decide"),
    ("vpopt.search.decide", "as_good_as_best", "vpopt.decision.decide"),
    ("vpopt.search.worse_region", "worse_region_record", "vpopt.decision.worse_region"),
    ("vpopt.search.worse_region", "N_GRID", "vpopt.decision.worse_region"),
    ("vpopt.search.map_checks", "map_stage", "vpopt.decision.map_checks"),
    ("vpopt.search.study", "run_study", "vpopt.study.run"),
    ("vpopt.search.study", "StudyResult", "vpopt.study.run"),
    ("vpopt.search.trials", "StudyError", "vpopt.study.trials"),
    ("vpopt.search.concurrent", "trials_at_once", "vpopt.study.concurrent"),
    ("vpopt.search.cli", "add_arguments", "vpopt.study.cli"),
    ("vpopt.search.status", "read_only_url", "vpopt.study.status"),
    ("vpopt.search.screen", "ScreenTable", "vpopt.study.screen"),
    ("vpopt.search.fidelity_checks", "screen_minimum", "vpopt.study.fidelity_checks"),
    ("vpopt.search.tables", "write_tables", "vpopt.study.tables"),
    ("vpopt.search.tables", "iter_runs", "vpopt.study.tables"),
    ("vpopt.search.tables", "confirm_key", "vpopt.decision.confirm"),
    ("vpopt.search.tables", "CONFIRM_PREFIX", "vpopt.decision.confirm"),
    ("vpopt.search.tables", "CHECK_PREFIX", "vpopt.decision.map_checks"),
    ("vpopt.search.config", "StudyConfig", "vpopt.study.config"),
    ("vpopt.search.config", "FidelityConfig", "vpopt.study.config"),
    ("vpopt.search.config", "load_study", "vpopt.study.config"),
    ("vpopt.search.config", "from_dict", "vpopt.study.config"),
    ("vpopt.search.config", "apply_overrides", "vpopt.study.config"),
    ("vpopt.search.config", "AFTER_THE_DECISION", "vpopt.study.config"),
    ("vpopt.search.config", "ConfirmConfig", "vpopt.decision.config"),
    ("vpopt.search.config", "CONFIRM_RULES", "vpopt.decision.config"),
    ("vpopt.search.config", "BASELINES", "vpopt.decision.config"),
    ("vpopt.search.gp", "candidate_points", "vpopt.search.space"),
    ("vpopt.search", "StudyConfig", "vpopt.study"),
    ("vpopt.search", "load_study", "vpopt.study"),
    ("vpopt.search", "run_study", "vpopt.study"),
    ("vpopt.search", "StudyResult", "vpopt.study"),
]


@pytest.mark.parametrize(("old", "name", "new"), MOVED)
def test_the_old_path_warns_and_gives_the_same_object(old, name, new):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        moved = getattr(importlib.import_module(new), name)  # the new path: no warning
    with pytest.warns(DeprecationWarning, match=rf"{old}\.{name} has moved to {new}\.{name}"):
        old_object = getattr(importlib.import_module(old), name)
    assert old_object is moved


def test_from_import_of_an_old_path_warns_too():
    from vpopt.decision.race import run_race

    with pytest.warns(DeprecationWarning, match="vpopt.decision.race"):
        from vpopt.search.race import run_race as old
    assert old is run_race


def test_what_stayed_does_not_warn_and_what_never_was_is_an_attribute_error():
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        from vpopt.search import SphereGP, recommend  # noqa: F401
        from vpopt.search.config import SamplerConfig, StorageConfig  # noqa: F401
        from vpopt.search.gp import SphereGP as direct  # noqa: F401
        for old in ("vpopt.search", "vpopt.search.config", "vpopt.search.race"):
            with pytest.raises(AttributeError, match="no_such_name"):
                _ = importlib.import_module(old).no_such_name
