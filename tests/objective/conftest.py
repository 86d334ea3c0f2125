from __future__ import annotations

import pytest

from vpopt.objective.budget import get_budget
from vpopt.scene import SceneConfig, Viewpoint


@pytest.fixture(scope="session")
def runs_dir(tmp_path_factory):
    """One cache for the session, so the references are computed once."""
    return tmp_path_factory.mktemp("runs")


@pytest.fixture(scope="session")
def smoke():
    return get_budget("smoke")


@pytest.fixture(scope="session")
def view():
    return Viewpoint(90, 30)


@pytest.fixture(scope="session")
def scene():
    return SceneConfig()


@pytest.fixture(scope="session")
def smoke_result(runs_dir, smoke, view, scene):
    from vpopt.objective import evaluate

    return evaluate(view, 0, smoke, runs_dir, scene)
