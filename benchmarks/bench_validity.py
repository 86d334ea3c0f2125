"""The validity table (issue 41): does each rung order the views as each known truth says?

For each perception known truth (``scenes/perception-*.toml``: the ray cast sees every
target from both views, yet one view cannot convey where the target is) and for the
occlusion truth (``scenes/occluded-wall.toml``), each rung's paired difference
``good view - bad view`` (higher is better everywhere), its 95% interval, whether it
orders the views as the truth says, and its seconds a view:

- **ray cast**: the share of the region's extreme points each view sees
  (``vpopt.scene.visibility``), no interval: it is exact;
- **geometry**: minus the pixel-limited oracle's loss (``vpopt.scene.perception``,
  1 px), reward units, exact; a region scene's rung only;
- **pixel probe**: ``vpopt.objective.fidelity:pixel_probe`` (``-RMSE`` of ``target - tip``
  from the view's pixels, metres) on the grid's seeds;
- **latent probe**: ``-target_rmse`` of the run's own VAE latents (``RunResult.probe``);
- **reward model (G = 0)**: the reward model's start on the held-out targets
  (``controller.init.heldout_total``), reward units;
- **whole run**: the run's score at the grid's budget, with the difference also in the
  scene's normalised units against 2 delta (delta = 0.1 of blind-to-oracle, as the
  study's select rule takes it).

A rung "orders" the views when its interval excludes 0 on the truth's side; "wrong way"
when it excludes 0 on the other; otherwise it "cannot tell", with the smallest
difference its seeds would detect with 80% power (``stats.power``). The region scenes'
runs are read from their grids' committed run records (``studies/perception-*.toml``,
``reports/perception-runs``); a run not there yet is counted as missing, never guessed.
The occlusion rows are read from the committed decision records
(``benchmarks/fidelity-results``: the world-noise cells at G = 0 on the AMD EPYC, the
nested design's whole runs on the Intel Xeon, the pixel readings).

    python -P benchmarks/bench_validity.py   # about a minute; writes validity-results/
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats as sps

from vpopt.experiment.grid_config import load_grid
from vpopt.experiment.runner import cpu_model
from vpopt.objective.base import RunSpec
from vpopt.objective.fidelity import rung
from vpopt.objective.pipeline import WORLD_MODEL
from vpopt.scene.files import load_scene, load_truth
from vpopt.scene.perception import geometry_cost
from vpopt.scene.task import episode_targets
from vpopt.scene.viewpoint import DEFAULT_RADIUS, Viewpoint
from vpopt.scene.visibility import Occlusion
from vpopt.stats.power import min_detectable_difference

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(__file__).resolve().parent / "validity-results"
FIDELITY = Path(__file__).resolve().parent / "fidelity-results"
#: the perception truths; each one's (worse view, better view) is its scene file's
#: ``[known_truth]`` (``vpopt.scene.files.load_truth``), the statement written before its runs
SUITE = {name: load_truth(name).views(DEFAULT_RADIUS)
         for name in ("perception-depth", "perception-height", "perception-grazing")}
#: issue 23's truth (scenes/occluded-wall.toml's comment): the core against the paper's a
OCCLUSION = ("hidden", Viewpoint(270, 15), "a", Viewpoint(0, 30))


@dataclass
class Row:
    scene: str
    rung: str
    bad: float | None
    good: float | None
    diff: float | None
    low: float | None = None
    high: float | None = None
    n: int = 0
    seconds: float | None = None
    normalised: float | None = None
    note: str = ""

    def verdict(self) -> str:
        if self.diff is None:
            return "no data yet"
        low, high = (self.diff, self.diff) if self.low is None else (self.low, self.high)
        if low > 0:
            return "orders"
        if high < 0:
            return "wrong way"
        return "cannot tell"


def paired_row(scene: str, name: str, bad: list[float], good: list[float],
               seconds: float | None, note: str = "") -> Row:
    """The paired difference ``good - bad`` over seeds present in both, t interval."""
    pairs = [(b, g) for b, g in zip(bad, good, strict=True) if b is not None and g is not None]
    if not pairs:
        return Row(scene, name, None, None, None, note=note or "no finished pair")
    b, g = np.array(pairs).T
    d = g - b
    row = Row(scene, name, float(b.mean()), float(g.mean()), float(d.mean()), n=len(d),
              seconds=seconds, note=note)
    if len(d) >= 2:
        sd = float(d.std(ddof=1))
        half = sps.t.ppf(0.975, len(d) - 1) * sd / math.sqrt(len(d))
        row.low, row.high = row.diff - half, row.diff + half
        if row.verdict() == "cannot tell" and sd > 0:
            mdd = min_detectable_difference(len(d), sd, paired=True) * sd
            row.note = (row.note + "; " if row.note else "") + f"detects >= {mdd:.3g}"
    return row


def ray_cast_row(scene_name: str, scene, bad: Viewpoint, good: Viewpoint) -> Row:
    start = time.perf_counter()
    with Occlusion(scene) as occlusion:
        seen = occlusion.visible_many([bad, good]).mean(axis=1)
    seconds = (time.perf_counter() - start) / 2
    return Row(scene_name, "ray cast (share seen)", float(seen[0]), float(seen[1]),
               float(seen[1] - seen[0]), seconds=seconds, note="exact")


def geometry_row(scene_name: str, scene, bad: Viewpoint, good: Viewpoint) -> Row:
    held = np.array(episode_targets(scene, 0).evaluation)
    start = time.perf_counter()
    costs = [-geometry_cost(scene, v, held) for v in (bad, good)]
    return Row(scene_name, "geometry (pixel-limited oracle)", costs[0], costs[1],
               costs[1] - costs[0], seconds=(time.perf_counter() - start) / 2,
               note="exact; an upper bound on the agent's loss")


def _runs(grid, view: Viewpoint) -> list:
    spec = RunSpec(objective=grid.objective, budget=grid.budget, scene=grid.scene,
                   runs_dir=str(ROOT / grid.runs_dir))
    return [WORLD_MODEL.finished(spec, view, s) for s in grid.seed_list()]


def _pixel(grid, view: Viewpoint) -> tuple[list[float], float]:
    spec = RunSpec(objective="vpopt.objective.fidelity:pixel_probe", budget=grid.budget,
                   scene=grid.scene, runs_dir=str(ROOT / grid.runs_dir))
    results = [rung("pixel_probe").evaluate(spec, view, s) for s in grid.seed_list()]
    # each result's own recorded seconds (simulation, rendering, fit), cached or not
    seconds = [sum(r.timings.values()) for r in results]
    return [r.score for r in results], float(np.mean(seconds))


def region_rows(name: str) -> list[Row]:
    grid = load_grid(ROOT / "studies" / f"{name}.toml")
    scene, (bad, good) = grid.scene, SUITE[name]
    rows = [ray_cast_row(name, scene, bad, good), geometry_row(name, scene, bad, good)]
    (pb, tb), (pg, tg) = _pixel(grid, bad), _pixel(grid, good)
    rows.append(paired_row(name, "pixel probe (-RMSE, m)", pb, pg, (tb + tg) / 2))
    runs = {v: _runs(grid, v) for v in (bad, good)}
    missing = sum(r is None for rs in runs.values() for r in rs)
    note = f"{missing} of {2 * len(grid.seed_list())} runs not finished" if missing else ""

    def read(view, get):
        return [None if r is None else get(r) for r in runs[view]]

    def secs(get):
        vals = [get(r) for v in (bad, good) for r in runs[v] if r is not None]
        return float(np.mean(vals)) if vals else None
    rows.append(paired_row(name, "latent probe (-RMSE, m)",
                           read(bad, lambda r: -r.probe["target_rmse"]),
                           read(good, lambda r: -r.probe["target_rmse"]),
                           secs(lambda r: sum(r.timings[k] for k in ("data", "vae"))), note))
    rows.append(paired_row(name, "reward model, G = 0",
                           read(bad, lambda r: r.controller["init"]["heldout_total"]),
                           read(good, lambda r: r.controller["init"]["heldout_total"]),
                           secs(lambda r: sum(r.timings[k] for k in ("data", "vae", "mdrnn"))),
                           note))
    whole = paired_row(name, f"whole run ({grid.budget.name})", read(bad, lambda r: r.score),
                       read(good, lambda r: r.score), secs(lambda r: sum(r.timings.values())),
                       note)
    done = [r for rs in runs.values() for r in rs if r is not None]
    if done and whole.diff is not None:
        refs = done[0].references
        whole.normalised = whole.diff / (refs["oracle"] - refs["blind"])
    rows.append(whole)
    return rows


def _cells(folder: Path, view: str, keys: list[str]) -> list[float | None]:
    out = []
    for k in keys:
        path = folder / f"{view}_{k}.json"
        out.append(json.loads(path.read_text())["score"] if path.is_file() else None)
    return out


def occlusion_rows() -> list[Row]:
    """``occluded-wall``'s rows from the committed decision records (module doc)."""
    name, (hid, hidden, ref, a) = "occluded-wall", OCCLUSION
    scene = load_scene("occluded-wall")
    rows = [ray_cast_row(name, scene, hidden, a),
            Row(name, "geometry (pixel-limited oracle)", None, None, None,
                note="n/a: named targets (the ray cast's rung)"),
            Row(name, "pixel probe (corner accuracy)", 0.70, 1.00, 0.30, n=3,
                note="Xeon, pixel-readings.md: hidden 0.68-0.72, a 1.00 on s0-s2"),
            Row(name, "latent probe", None, None, None,
                note="not recorded at these views at decision")]
    wn = FIDELITY / "world-noise" / "amd-epyc" / "decision-probe6"
    rows.append(paired_row(name, "reward model, G = 0", _cells(wn, hid, ["s0", "s1", "s2"]),
                           _cells(wn, ref, ["s0", "s1", "s2"]), None,
                           "AMD EPYC, world-noise cells decision-probe6"))
    nested = FIDELITY / "nested-decision-probe6"
    rows.append(paired_row(name, "whole run (decision)", _cells(nested, hid, ["w0_c0", "w1_c0"]),
                           _cells(nested, ref, ["w0_c0", "w1_c0"]), None,
                           "Intel Xeon, nested-decision-probe6 (2 world models)"))
    return rows


def _fmt(v: float | None, digits: int = 3) -> str:
    return "–" if v is None else f"{v:.{digits}g}"


def table(rows: list[Row]) -> str:
    lines = ["| scene | rung | bad view | good view | good - bad [95% CI] | n | verdict "
             "| s a view | note |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ci = "" if r.low is None else f" [{_fmt(r.low)}, {_fmt(r.high)}]"
        norm = "" if r.normalised is None else f" ({r.normalised:+.2f} normalised)"
        lines.append(f"| {r.scene} | {r.rung} | {_fmt(r.bad)} | {_fmt(r.good)} | "
                     f"{_fmt(r.diff)}{ci}{norm} | {r.n or ''} | {r.verdict()} | "
                     f"{_fmt(r.seconds, 2)} | {r.note} |")
    return "\n".join(lines)


def main() -> int:
    start = time.perf_counter()
    rows = [row for name in SUITE for row in region_rows(name)] + occlusion_rows()
    text = (f"# The validity table ({cpu_model()}, {time.strftime('%Y-%m-%d')}, "
            f"{time.perf_counter() - start:.0f} s)\n\n`python -P benchmarks/bench_validity.py`"
            ": each rung's paired difference, good view minus bad view (higher is better "
            "in every rung), on each known truth. Region scenes: seeds of "
            "`studies/perception-*.toml` at `perception`; whole-run seconds are the runs' "
            "own (the CPU each ran on is in its run record).\n\n" + table(rows) + "\n")
    OUT.mkdir(exist_ok=True)
    (OUT / "validity.md").write_text(text)
    (OUT / "validity.json").write_text(json.dumps([r.__dict__ | {"verdict": r.verdict()}
                                                   for r in rows], indent=1))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
