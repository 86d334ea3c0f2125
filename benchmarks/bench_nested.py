"""Where ``standard``'s noise comes from: views x world-model seeds x controller seeds.

A ``standard`` score mixes the view, the **world model** (rollouts, VAE, MDN-RNN: the
run's seed) and the **controller** (CMA-ES's own random stream on that world model). This
trains ``--world-seeds`` world models for each of six views spanning the sphere, then
``--controller-seeds`` CMA-ES runs on each (``vpopt.objective.world_rungs.nested_run``:
controller 0 is ``standard``'s own run of that view and seed), and prints, for each
CMA-ES generation count ``G`` (a run's first ``G`` generations are exactly the run with
``generations = G``: ``fidelity_stats.truncated_score``):

- the variance components ``s2_view``, ``s2_world_model``, ``s2_controller``
  (``fidelity_stats.nested_components``) and the world model's share of a run's
  within-view variance with its exact 95% interval and the F test of ``s2_w = 0``
  (``nested_ratio_interval``);
- the best number of controllers per world model ``k*`` and the price of that design,
  noise variance x seconds against ``standard``'s (``controllers_per_world_model``;
  across ``G`` the price is a point estimate).

Resumable: one JSON per finished cell in ``fidelity-results/nested-<budget>/``; the
controller-0 layer runs first, so two processes never train the same world model. The
CMA-ES checkpoints live under ``--runs-dir`` (not committed); a cell written before the
record carried its curve gets it from there.

    python -P benchmarks/bench_nested.py --world-seeds 2 --controller-seeds 2   # ~1 h, 2 cores
    python -P benchmarks/bench_nested.py --report-only
    python -P benchmarks/bench_nested.py --budget decision --world-seeds 2 --controller-seeds 1 \\
        --against standard        # a budget's whole runs against standard's (confirm_table)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from vpopt.experiment.files import seed_list
from vpopt.experiment.runner import cpu_model
from vpopt.objective import fidelity_stats as fs
from vpopt.objective.base import RunSpec
from vpopt.objective.budget import get_budget
from vpopt.scene.config import SceneConfig
from vpopt.scene.files import load_scene
from vpopt.scene.viewpoint import Viewpoint

sys.path.insert(0, str(Path(__file__).resolve().parent))
from world_noise_tables import finished  # noqa: E402

OUT = Path(__file__).resolve().parent / "fidelity-results"
#: (label, scene, pan, tilt): the paper's a, c, f, a steep view, one behind the arm, and
#: the occluded scene's hidden region (bench_fidelity's SPAN labels)
VIEWS = [("a", "paper", 0, 30), ("c", "paper", 90, 30), ("f", "paper", 90, 45),
         ("steep", "paper", 0, 80), ("behind", "paper", 180, 15),
         ("hidden", "occluded", 270, 15)]
GENERATIONS = (0, 5, 10, 15, 20, 30, 40, 50, 60)


def cell_path(out: Path, label: str, w: int, c: int) -> Path:
    return out / f"{label}_w{w}_c{c}.json"


def run_cells(args: argparse.Namespace, out: Path) -> None:
    """Every missing cell, controller layer by layer, ``--n-jobs`` at a time."""
    from joblib import Parallel, delayed

    from vpopt.objective.world_rungs import nested_run

    budget, seeds = get_budget(args.budget), seed_list(0, args.world_seeds)
    cells = [(v, w, c) for c in range(args.controller_seeds)
             for w in range(args.world_seeds) for v in VIEWS]
    todo = [x for x in cells if not finished(cell_path(out, x[0][0], x[1], x[2]), budget)]
    tqdm.write(f"nested: {len(VIEWS)} views x {args.world_seeds} world seeds x "
               f"{args.controller_seeds} controller seeds at {budget.name}, {len(todo)} to run")

    def one(v, w, c):
        scene = SceneConfig() if v[1] == "paper" else load_scene(v[1])
        spec = RunSpec(scene=scene, budget=budget, runs_dir=args.runs_dir)
        rec = nested_run(spec, Viewpoint(v[2], v[3]), seeds[w], c, budget)
        rec.update(cpu=cpu_model(), when=time.strftime("%Y-%m-%d %H:%M"),
                   budget=budget.to_dict())
        cell_path(out, v[0], w, c).write_text(json.dumps(rec, indent=1))
    with tqdm(total=len(todo), desc="nested", unit="run") as bar:
        for _ in Parallel(n_jobs=args.n_jobs, return_as="generator")(
                delayed(one)(*x) for x in todo):
            bar.update(1)


def load_cells(out: Path, world_seeds: int, controller_seeds: int) -> dict:
    """``{(label, w, c): record}``, each with its curve (read back from the cell's CMA-ES
    checkpoint and saved into the cell's JSON if the record predates it)."""
    from vpopt.objective.cmaes import load_state
    from vpopt.objective.world_rungs import curve_record

    cells = {}
    for label, *_ in VIEWS:
        for w in range(world_seeds):
            for c in range(controller_seeds):
                path = cell_path(out, label, w, c)
                rec = json.loads(path.read_text())
                if "cpu" not in rec:  # a cell written before records named them: read
                    rec.update(cpu=cpu_model(), when=time.strftime(  # back on its machine
                        "%Y-%m-%d %H:%M", time.gmtime(path.stat().st_mtime)))
                    path.write_text(json.dumps(rec, indent=1))
                if "curve" not in rec and rec["status"] == "ok":
                    state = load_state(Path(rec["run_dir"]) / "cma.pkl")
                    if state is None:
                        raise SystemExit(f"{path}: no curve and no checkpoint at "
                                         f"{rec['run_dir']}; rerun that cell")
                    rec.update(curve_record(state))
                    path.write_text(json.dumps(rec, indent=1))
                cells[label, w, c] = rec
    return cells


def _run_variance(y: np.ndarray, k: int) -> float:
    """Within-view variance of a score that averages ``k`` controllers on one world
    model, from the components of ``y`` (each clipped at 0)."""
    comp = fs.nested_components(y)
    return max(comp["var_world_model"], 0.0) + max(comp["var_controller"], 0.0) / k


def price_intervals(ys: list[np.ndarray], seconds: list[float], ks: list[int],
                    n_boot: int = 2000, seed: int = 0) -> list[list[float]]:
    """95% percentile intervals of each row's price against the last row's, the views
    resampled with replacement (the same views for every row: the ratios are paired)."""
    rng = np.random.default_rng(seed)
    v = ys[0].shape[0]
    draws = []
    for _ in range(n_boot):
        pick = rng.integers(0, v, v)
        ref = _run_variance(ys[-1][pick], 1) * seconds[-1]
        draws.append([_run_variance(y[pick], k) * t / ref if ref > 0 else np.nan
                      for y, t, k in zip(ys, seconds, ks, strict=True)])
    d = np.array(draws)
    return [np.percentile(col[np.isfinite(col)], [2.5, 97.5], method="nearest").tolist()
            for col in d.T]


def analyse(cells: dict, world_seeds: int, controller_seeds: int, full: int) -> dict:
    """The per-generation table (module doc) from the cells."""
    for rec in cells.values():  # the truncation at the full budget is the score itself
        assert np.isclose(fs.truncated_score(rec["curve"], full), rec["score"])
    t_ctrl = float(np.mean([r["seconds"] for (_, _, c), r in cells.items() if c > 0]))
    t_world = float(np.mean([r["seconds"] for (_, _, c), r in cells.items() if c == 0])
                    ) - t_ctrl
    rows, ys = [], []
    for g in GENERATIONS:
        y = np.array([[[fs.truncated_score(cells[v[0], w, c]["curve"], g,
                                           cells[v[0], w, c]["start"])
                        for c in range(controller_seeds)] for w in range(world_seeds)]
                      for v in VIEWS])
        ys.append(y)
        row = {"generations": g, **fs.nested_components(y),
               **fs.nested_ratio_interval(y), "seconds": t_world + t_ctrl * g / full}
        if g > 0 and np.isfinite(row["lambda"]):
            design = fs.controllers_per_world_model(row["lambda"], t_world, t_ctrl * g / full)
            row.update(best_k=design["best_k"], best_k_ratio_same_g=design["best_ratio"],
                       floor_same_g=design["floor"])
            # lambda's exact interval maps to the same-G price's (module doc)
            row["best_k_ratio_same_g_ci"] = [fs.controllers_per_world_model(
                row[f"lambda_{e}"], t_world, t_ctrl * g / full)["best_ratio"]
                for e in ("low", "high")]
        rows.append(row)
    ks = [r.get("best_k", 1) for r in rows]
    seconds = [t_world + k * t_ctrl * r["generations"] / full for r, k in zip(rows, ks,
                                                                              strict=True)]
    for r, y, t, k, ci in zip(rows, ys, seconds, ks, price_intervals(ys, seconds, ks),
                              strict=True):
        r["price_vs_standard"] = _run_variance(y, k) * t / (_run_variance(ys[-1], 1)
                                                             * seconds[-1])
        r["price_vs_standard_ci"], r["seconds_at_best_k"] = ci, t
    # docs/fidelity.md's r: the start against each world model's mean final score, both
    # as deviations from the view's mean over its world models
    start = np.array([[cells[v[0], w, 0]["start"] for w in range(world_seeds)] for v in VIEWS])
    final = ys[-1].mean(axis=2)
    r_start = float(np.corrcoef((start - start.mean(1, keepdims=True)).ravel(),
                                (final - final.mean(1, keepdims=True)).ravel())[0, 1])
    return {"t_world_s": t_world, "t_controller_s": t_ctrl, "rows": rows,
            "start_vs_final_within_view_r": r_start,
            "views": [v[0] for v in VIEWS], "world_seeds": world_seeds,
            "controller_seeds": controller_seeds,
            "view_means": {v[0]: float(np.mean([cells[v[0], w, c]["score"]
                                                 for w in range(world_seeds)
                                                 for c in range(controller_seeds)]))
                           for v in VIEWS}}


def _finite(x):
    """JSON has no infinity: an unbounded ratio (no controller noise at all) is null."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    return None if isinstance(x, float) and not np.isfinite(x) else x


def markdown(result: dict) -> str:
    lines = ["| G | s2 view | s2 world model | s2 controller | world model's share of the "
             "within-view variance [95% CI] | p (s2_w = 0) | best k | its price vs k = 1 "
             "[exact 95% CI] | s/run at best k | price vs `standard` [95% CI, views "
             "resampled] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        share = (f"{r['share_within_world_model']:.2f} [{r['share_within_world_model_low']:.2f},"
                 f" {r['share_within_world_model_high']:.2f}]")
        price = "{:.2f} [{:.2f}, {:.2f}]".format(r["price_vs_standard"],
                                                  *r["price_vs_standard_ci"])
        same = ("{:.2f} [{:.2f}, {:.2f}]".format(r["best_k_ratio_same_g"],
                                                 *r["best_k_ratio_same_g_ci"])
                if "best_k_ratio_same_g" in r else "–")
        lines.append(f"| {r['generations']} | {r['var_view']:.2f} | {r['var_world_model']:.2f} "
                     f"| {r['var_controller']:.2f} | {share} | {r['p_world_model']:.2g} | "
                     f"{r.get('best_k', '–')} | {same} | {r['seconds_at_best_k']:.0f} | "
                     f"{price} |")
    return "\n".join(lines) + (
        f"\n\n{len(result['views'])} views x {result['world_seeds']} world models x "
        f"{result['controller_seeds']} controllers; t_world {result['t_world_s']:.0f} s, "
        f"t_controller {result['t_controller_s']:.0f} s a run (two processes on the cores); "
        f"within-view r of the start with the world model's final score "
        f"{result['start_vs_final_within_view_r']:.2f}; "
        f"{result['cpu']}, {result['when']}\n")


def confirm_table(budget: str, against: str, world_seeds: int, n_boot: int = 4000,
                  seed: int = 0) -> tuple[str, dict]:
    """``budget``'s whole runs (controller 0 of each world model) against ``against``'s at
    the same views and world seeds: each budget's within-view variance of the score at
    every ``GENERATIONS`` truncation (G = 0 is the reward-model start, 60 the score), and
    the ratio with a 95% interval, views resampled (the same views for both: the ratio
    is paired by view). The confirmation at 60 generations of a
    world-model budget priced at G = 0 (``bench_world_noise.py``), one controller a
    world model, as a study runs."""
    ys = {}
    for label in (budget, against):
        out = OUT / f"nested-{label}"
        missing = [cell_path(out, v[0], w, 0).name for v in VIEWS for w in range(world_seeds)
                   if not cell_path(out, v[0], w, 0).exists()]
        if missing:
            raise SystemExit(f"--against: {out} lacks {', '.join(missing)}; run "
                             f"--budget {label} --world-seeds {world_seeds} first")
        cells = {(v[0], w): json.loads(cell_path(out, v[0], w, 0).read_text())
                 for v in VIEWS for w in range(world_seeds)}
        ys[label] = np.array([[[fs.truncated_score(cells[v[0], w]["curve"], g,
                                                   cells[v[0], w]["start"])
                                for w in range(world_seeds)] for v in VIEWS]
                              for g in GENERATIONS])  # (G, V, W)
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(VIEWS), (n_boot, len(VIEWS)))

    def within(y):  # (..., V, W) -> (...): pooled within-view variance
        return np.var(y, axis=-1, ddof=1).mean(axis=-1)

    lines = [f"Whole runs, one controller a world model: `{budget}` against `{against}` at "
             f"{len(VIEWS)} views x {world_seeds} world models (variance ratio, 95% CI by "
             "resampling views)", "",
             f"| G | `{budget}` within-view s2 | `{against}` within-view s2 | ratio [95% CI] |",
             "|---|---|---|---|"]
    rows = []
    for i, g in enumerate(GENERATIONS):
        a, b = ys[budget][i], ys[against][i]
        boot = within(a[picks]) / within(b[picks])
        lo, hi = np.percentile(boot[np.isfinite(boot)], [2.5, 97.5])
        rows.append({"generations": g, "s2": float(within(a)), "s2_ref": float(within(b)),
                     "ratio": float(within(a) / within(b)), "ci": [float(lo), float(hi)]})
        lines.append(f"| {g} | {within(a):.2f} | {within(b):.2f} | "
                     f"{within(a) / within(b):.2f} [{lo:.2f}, {hi:.2f}] |")
    means = {lab: dict(zip([v[0] for v in VIEWS], y[-1].mean(axis=1).round(2).tolist(),
                           strict=True)) for lab, y in ys.items()}
    lines += ["", f"View means at {GENERATIONS[-1]} generations: " + "; ".join(
        f"`{lab}` " + ", ".join(f"{k} {v:.2f}" for k, v in m.items())
        for lab, m in means.items())]
    return "\n".join(lines) + "\n", {"rows": rows, "view_means": means,
                                     "world_seeds": world_seeds}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world-seeds", type=int, default=2)
    ap.add_argument("--controller-seeds", type=int, default=2)
    ap.add_argument("--budget", default="standard", help="budget preset")
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--runs-dir", default="runs")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--against", default="", metavar="BUDGET",
                    help="with --controller-seeds 1: the budget's whole runs against this "
                         "budget's at the same views and world seeds (confirm_table)")
    args = ap.parse_args(argv)
    out = OUT / f"nested-{args.budget}"
    out.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        run_cells(args, out)
    if args.against:
        text, result = confirm_table(args.budget, args.against, args.world_seeds)
        (out / f"confirm-vs-{args.against}.md").write_text(text)
        (out / f"confirm-vs-{args.against}.json").write_text(json.dumps(result, indent=1))
        print(text)
        return 0
    cells = load_cells(out, args.world_seeds, args.controller_seeds)
    result = analyse(cells, args.world_seeds, args.controller_seeds,
                     get_budget(args.budget).generations)
    result["cpu"] = "; ".join(sorted({r["cpu"] for r in cells.values()}))
    when = sorted(r["when"] for r in cells.values())
    result["when"] = f"{when[0]} to {when[-1]} UTC"
    (out / "design.json").write_text(json.dumps(_finite(result), indent=1, allow_nan=False))
    (out / "design.md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
