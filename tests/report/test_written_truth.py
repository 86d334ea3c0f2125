"""A grid report's check of its scene's written truth (``vpopt.report.written_truth``)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from vpopt.report import written_truth as wt
from vpopt.report.data import ReportData

GRID_FILE = '[scene]\nfile = "scenes/perception-depth.toml"\n'


def _data(better, worse, grid_file=GRID_FILE):
    rows = [{"theta": t, "phi": 15.0, "seed_index": i, "score": s,
             "normalised_score": (s + 6.346) / 5.93}
            for t, scores in ((90.0, better), (0.0, worse)) for i, s in enumerate(scores)]
    return ReportData(directory=None, name="g", kind="grid", runs=pd.DataFrame(rows),
                      curves=pd.DataFrame(), grid_meta={"grid_file": grid_file}, best=None,
                      study_db=None, provenance=None)


def test_a_clear_difference_confirms_the_truth_with_scipys_paired_interval():
    better, worse = [-3.0, -3.4, -2.8, -3.1], [-5.9, -5.0, -6.1, -5.5]
    check = wt.check_truth(_data(better, worse))
    d = np.subtract(better, worse)
    low, high = stats.t.interval(0.95, 3, loc=d.mean(), scale=stats.sem(d))
    assert check.verdict == "confirmed" and check.n == 4
    assert np.isclose(check.low, low) and np.isclose(check.high, high)
    assert np.isclose(check.span, 5.93) and check.detectable is None
    text = " ".join(wt.truth_text(check))
    assert "wrote on 2026-12-25, before its runs" in text and "**confirmed**" in text


def test_the_wrong_sign_contradicts_and_noise_is_not_shown_with_what_it_could_detect():
    assert wt.check_truth(_data([-6.0, -5.5, -6.2], [-3.0, -2.9, -3.3])).verdict == \
        "contradicted"
    noisy = wt.check_truth(_data([-3.0, -6.0, -4.0], [-4.0, -4.5, -5.0]))
    assert noisy.verdict == "not shown" and noisy.detectable > abs(noisy.diff)
    assert "cannot tell" in " ".join(wt.truth_text(noisy))


def test_no_section_without_a_written_truth_or_a_pair():
    assert wt.check_truth(_data([-3.0, -3.1], [-5.0, -5.2], '[scene]\nfile = "paper"\n')) is None
    assert wt.check_truth(_data([-3.0], [-5.0])) is None
    assert wt.check_truth(_data([-3.0, -3.1], [-5.0, -5.2], "seeds = 2\n")) is None
