"""The ``[compute]`` table and ``n_jobs``: bad input is one line naming the field."""

from __future__ import annotations

import pytest
from search_helpers import ROOT, run_cli, write_study

from vpopt.experiment.compute import ComputeConfig
from vpopt.experiment.grid_config import load_grid
from vpopt.study.config import load_study


@pytest.mark.parametrize("changes, words", [
    ({"compute__backend": "ray"}, ["compute.backend", "'ray'", "loky, dask"]),
    ({"compute__backend": "dask"}, ["compute.scheduler", "needs the scheduler's address"]),
    ({"compute__backend": "dask", "compute__scheduler": "host:8786"},
     ["compute.scheduler must be an address", "host:8786"]),
    ({"compute__scheduler": "tcp://h:8786"}, ["compute.scheduler is only for backend 'dask'"]),
    ({"compute__threads": 2}, ["[compute]", "unknown ComputeConfig key 'threads'"]),
    ({"n_jobs": 0}, ["n_jobs must be >= 1 or -1", "0"]),
    ({"n_jobs": -3}, ["n_jobs must be >= 1 or -1", "-3"]),
])
def test_bad_compute_input_names_the_field(tmp_path, changes, words):
    with pytest.raises(ValueError) as info:
        load_study(write_study(tmp_path, **changes))
    assert all(w in str(info.value) for w in words), str(info.value)
    assert "\n" not in str(info.value)


def test_the_scheduler_flag_sets_the_dask_backend(tmp_path):
    config = load_study(write_study(tmp_path), {"scheduler": "tcp://10.0.0.5:8786"})
    assert config.compute == ComputeConfig("dask", "tcp://10.0.0.5:8786")
    assert load_study(write_study(tmp_path)).compute == ComputeConfig()  # loky by default
    grid = tmp_path / "g.toml"
    grid.write_text('[compute]\nbackend = "dask"\nscheduler = "tcp://h:8786"\n')
    assert load_grid(grid).compute.scheduler == "tcp://h:8786"
    assert load_grid(grid, {"scheduler": "tls://k:1"}).compute.scheduler == "tls://k:1"


def test_a_masked_scheduler_in_the_record():
    assert ComputeConfig("dask", "tcp://u:pw@h:8786").to_dict()["scheduler"] == \
        "tcp://u:***@h:8786"


@pytest.mark.parametrize("flags, words", [
    (["--n-jobs", "0"], ["n_jobs must be >= 1 or -1", "got 0"]),
    (["--scheduler", "nowhere"], ["compute.scheduler must be an address", "nowhere"]),
])
def test_the_command_line_says_it_in_one_line(tmp_path, flags, words):
    done = run_cli(str(write_study(tmp_path)), *flags, cwd=ROOT, timeout=60)
    lines = done.stderr.strip().splitlines()
    assert done.returncode != 0 and len(lines) == 1, done.stderr
    assert all(w in lines[0] for w in words), lines[0]
