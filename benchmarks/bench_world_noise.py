"""Where a world model's noise comes from, and what a world-model budget's noise costs.

Every cell is one world model read at G = 0: the reward-model start of
``vpopt.objective.world_rungs`` (data, VAE, MDN-RNN, then the controller the rollouts'
rewards imply, one real evaluation of each target), whose score predicts the 60-generation
score (within-view r = 0.84 over 12 world models, docs/fidelity.md). Two designs:

- ``--split``: ``standard``'s world models in ``noise_split``'s staggered nested design
  (five world models a view: seeds s0, s1, s2 and s0 with another MDN-RNN, and with
  another VAE) over ``noise_split.DESIGN_VIEWS``; prints each part's share of the
  within-view variance with its 95% interval (parametric bootstrap,
  ``noise_split.split_intervals``).
- ``--budgets a,b,...``: each budget's plain world models of seeds s0..s{W-1} at the same
  views; prints its within-view variance, ICC, CPU seconds a world model, and its price
  (variance x seconds) against ``standard``'s at G = 0, with a 95% interval (views
  resampled, the same views for both: the ratio is paired).

A budget is a preset's name or a candidate's (``CANDIDATES``). Resumable: one JSON per
finished cell in ``fidelity-results/world-noise/<cpu>/<budget>/``;
the stage files live under ``--runs-dir`` (not committed), so a killed cell resumes at its
last stage. Seconds are the cell's CPU seconds (one thread a process) and its wall
seconds. CPU seconds are not load-free here: the same cells took 150-250 CPU s as the
other core idled or worked, so a price compares seconds only in pairs run side by side
(the same view and seed, within an hour: ``seconds_ratio``); ``--retime N`` reruns the
reference's s0 world models at N views beside a new candidate for those pairs.

Cells live under their CPU (``<cpu>``: ``cpu_folder``) and every table reads one CPU's
cells: a world model's numbers are not portable across CPUs (the same seed's VAE trains
to other weights under another CPU's kernels), so the split's contrasts, which share a
world model's rollouts or VAE, and a price, whose seconds must be measured side by side,
are only valid within one CPU. Tables for another CPU's cells: ``--cpu <folder>``.

    python -P benchmarks/bench_world_noise.py --split                     # 40 world models
    python -P benchmarks/bench_world_noise.py --budgets standard,decision --seeds 3
    python -P benchmarks/bench_world_noise.py --split --budgets standard,decision --report-only
"""

from __future__ import annotations

import argparse
import json
import re
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from vpopt.experiment.files import seed_list
from vpopt.experiment.runner import cpu_model
from vpopt.objective import fidelity_stats as fs
from vpopt.objective import noise_split as ns
from vpopt.objective.budget import Budget, get_budget

ROOT = Path(__file__).resolve().parent / "fidelity-results" / "world-noise"
OUT = ROOT / "unset"  # main() points it at one CPU's folder


def cpu_folder(model: str) -> str:
    """A CPU model's folder name: ``AMD EPYC`` -> ``amd-epyc``."""
    return re.sub(r"[^a-z0-9]+", "-", re.sub(r"\((r|tm)\)", "", model.lower())).strip("-")


#: the sweep's candidate world models: ``standard`` with these fields changed (its
#: controller unchanged); a preset's name works too. ``decision-ramp`` is the ``decision``
#: preset's first definition (a batch ramp to 128 at lr 3e-3 from epoch 3), whose cells on
#: the Xeon keep their label; today's ``decision`` was the candidate ``vae8-b16``.
CANDIDATES: dict[str, dict] = {
    "decision-ramp": {"vae_epochs": 8, "vae_kernels": "fast", "vae_ramp_epoch": 3},
    # decision's world model, and a VAE whose latents miss the target retrained under the
    # recorded rule (vpopt.objective.vae_attempts): 0.6 sits in the gap of the committed
    # standard runs' probe accuracies (277 of 314 at 0.75 or more, 28 below 0.6)
    "decision-probe": {"vae_epochs": 8, "vae_kernels": "fast", "probe_min_accuracy": 0.6},
    # probes of decision's one failing world model (steep s2: 2 collapses and a miss in 3
    # attempts): more attempts, and decision's VAE on standard's reference kernels
    "decision-probe6": {"vae_epochs": 8, "vae_kernels": "fast", "probe_min_accuracy": 0.6,
                        "vae_attempts": 6},
    "decision-reference": {"vae_epochs": 8},
}
#: views beyond the split's eight, for a budget's ICC over twelve views: the paper's sixth
#: grid view (d) and three from the sphere's other quadrants
EXTRA_VIEWS: tuple[tuple[str, str, float, float], ...] = (
    ("d", "paper", 0, 45), ("g", "paper", 135, 60), ("h", "paper", 225, 30),
    ("k", "paper", 315, 45))
ALL_VIEWS = ns.DESIGN_VIEWS + EXTRA_VIEWS
#: a re-timed reference's label suffix: its world models rerun in this run, beside the
#: candidates, for side-by-side seconds (and a check that they reproduce the committed cells)
RETIMED = "-retimed"


def budget_for(label: str) -> Budget:
    """A preset by name, or a candidate of ``CANDIDATES``."""
    if label in CANDIDATES:
        return get_budget("standard", **CANDIDATES[label])
    try:
        return get_budget(label)
    except ValueError:
        raise SystemExit(f"unknown budget {label!r}; allowed: presets and the candidates "
                         f"{', '.join(CANDIDATES) or '(none)'}") from None


def cell_path(budget_label: str, view: str, node: str) -> Path:
    return OUT / budget_label / f"{view}_{node}.json"


def run_cell(budget: Budget, path: Path, view: tuple, node: tuple, seeds: list[int],
             runs_dir: str) -> None:
    from vpopt.objective import world_rungs
    from vpopt.objective.base import RunSpec
    from vpopt.objective.fidelity import RewardModelRung
    from vpopt.scene.config import SceneConfig
    from vpopt.scene.files import load_scene
    from vpopt.scene.viewpoint import Viewpoint

    scene = SceneConfig() if view[1] == "paper" else load_scene(view[1])
    spec = RunSpec(scene=scene, budget=budget, runs_dir=runs_dir)
    rung = RewardModelRung()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result = world_rungs.evaluate(spec, Viewpoint(view[2], view[3]), seeds[node[0]], budget,
                                  rung.short, rung.name, rung.version, variant=node[1])
    record = {"score": result.score, "status": result.status, "seed": seeds[node[0]],
              "variant": node[1], "timings": result.timings, "cached": result.cached,
              "cpu_seconds": time.process_time() - cpu0,
              "wall_seconds": time.perf_counter() - wall0, "budget": budget.to_dict(),
              "collapses": len(result.controller.get("vae_collapses", [])),
              "probe_misses": len(result.controller.get("vae_probe_misses", [])),
              "compute": result.compute, "cpu": cpu_model(),
              "when": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1))


def todo_cells(args: argparse.Namespace) -> list[tuple]:
    cells = []
    if args.split:
        cells += [("standard", get_budget("standard"), v, n) for n in ns.NODES
                  for v in ns.DESIGN_VIEWS]
    for text in args.budgets:
        plain = [(i, {}) for i in range(args.seeds)]
        views = [v for v in (ALL_VIEWS if args.extra_views else ns.DESIGN_VIEWS)
                 if not args.views or v[0] in args.views]
        cells += [(text, budget_for(text), v, n) for n in plain for v in views]
    if args.retime:
        ref = args.budgets[0]
        cells += [(ref + RETIMED, budget_for(ref), v, (0, {}))
                  for v in ns.DESIGN_VIEWS[:args.retime]]
    # seed by seed across the budgets, the split's variants straight after s0 (a variant
    # links s0's rollouts and VAE, and the nested contrasts are the split's first answer),
    # view by view across the budgets: a session that stops early leaves every budget with
    # the same views and seeds, and a re-timed reference runs beside the candidates
    order = {label: i for i, label in enumerate(dict.fromkeys(c[0] for c in cells))}
    views = {v[0]: i for i, v in enumerate(ALL_VIEWS)}
    cells.sort(key=lambda c: (c[3][0] > 0, c[3][0], bool(c[3][1]), views[c[2][0]],
                              order[c[0]]))
    seen, out = set(), []
    for label, budget, view, node in cells:
        key = (label, view[0], ns.node_label(node))
        if key not in seen and not finished(cell_path(*key), budget):
            seen.add(key)
            out.append((label, budget, view, node))
    return out


def finished(path: Path, budget: Budget) -> bool:
    """Whether ``path`` holds this budget's cell. A cell of another budget under the same
    name (a preset whose numbers changed) is refused, never silently reused; one of the
    same numbers under another name (a candidate since promoted) is this budget's."""
    if not path.exists():
        return False
    recorded = json.loads(path.read_text())["budget"]
    # the numbers, not the label: a candidate promoted to a preset keeps its cells
    if _numbers(recorded) != _numbers(budget.to_dict()):
        raise SystemExit(f"{path} was computed with another {budget.name!r} budget than "
                         f"today's; move it aside (a changed preset needs new cells)")
    return True


def _numbers(budget: dict) -> dict:
    return {k: v for k, v in budget.items() if k != "name"}


def run_cells(args: argparse.Namespace) -> None:
    from joblib import Parallel, delayed

    seeds = seed_list(0, max(args.seeds, 3))
    todo = todo_cells(args)
    tqdm.write(f"world-noise: {len(todo)} world models to train")
    with tqdm(total=len(todo), desc="world models", unit="wm") as bar:
        for _ in Parallel(n_jobs=args.n_jobs, return_as="generator_unordered")(
                delayed(run_cell)(b, cell_path(label, v[0], ns.node_label(n)), v, n, seeds,
                                  args.runs_dir)
                for label, b, v, n in todo):
            bar.update(1)


def load(label: str, nodes: list[tuple], views: tuple = ns.DESIGN_VIEWS
         ) -> tuple[np.ndarray, list[dict]]:
    """``(V, len(nodes))`` scores over ``views`` and the records; missing views out."""
    rows, recs = [], []
    for view in views:
        paths = [cell_path(label, view[0], ns.node_label(n)) for n in nodes]
        if all(p.exists() for p in paths):
            cells = [{**json.loads(p.read_text()), "view": view[0]} for p in paths]
            rows.append([c["score"] for c in cells])
            recs += cells
    return np.array(rows, dtype=float).reshape(-1, len(nodes)), recs


def split_table(rng: np.random.Generator) -> tuple[str, dict]:
    # the whole design, or the one before s2 where that covers more views
    full, early = load("standard", list(ns.NODES)), load("standard", list(ns.NODES[:-1]))
    y, recs = full if full[0].shape[0] >= early[0].shape[0] else early
    nodes = ns.NODES[:y.shape[1]]
    if y.shape[0] < 2:
        return "split: fewer than two views finished\n", {}
    comp, ci = ns.split_components(y), ns.split_intervals(y, rng)
    lines = [f"Where `standard`'s world-model noise comes from, at G = 0 (the reward-model "
             f"start): {y.shape[0]} views x {len(nodes)} world models (staggered nested "
             f"design{'' if len(nodes) == len(ns.NODES) else ', before s2'}, "
             "`vpopt.objective.noise_split`)", "",
             "| part | variance [95% CI] | share of the within-view variance [95% CI] |",
             "|---|---|---|"]
    names = {"data": "rollouts (which episodes were collected)",
             "vae": "VAE initialisation and minibatch order",
             "mdrnn": "MDN-RNN initialisation and order"}
    for p in ns.PARTS:
        v, s = ci[f"var_{p}"], ci[f"share_{p}"]
        lines.append(f"| {names[p]} | {comp[f'var_{p}']:.2f} [{v[0]:.2f}, {v[1]:.2f}] | "
                     f"{comp[f'share_{p}']:.2f} [{s[0]:.2f}, {s[1]:.2f}] |")
    w = ci["var_within"]
    plain = ", ".join(ns.node_label(n) for n in nodes if not n[1])
    lines.append(f"| all (plain world models {plain}) | {comp['var_within']:.2f} "
                 f"[{w[0]:.2f}, {w[1]:.2f}] | 1 |")
    lines += ["", "Per view (columns: " + ", ".join(ns.node_label(n) for n in nodes) + "):",
              ""] + [f"- {v[0]}: " + ", ".join(f"{x:.2f}" for x in row)
                     for v, row in zip([v for v in ns.DESIGN_VIEWS
                                        if all(cell_path("standard", v[0], ns.node_label(n))
                                               .exists() for n in nodes)], y,
                                       strict=False)]
    return "\n".join(lines) + "\n" + machines(recs), {"components": comp, "intervals": ci,
                                                      "views": int(y.shape[0]),
                                                      "world_models_a_view": len(nodes)}


def machines(recs: list[dict]) -> str:
    cpus = sorted({r["cpu"] for r in recs})
    when = sorted(r["when"] for r in recs)
    return (f"\n{len(recs)} world models; {'; '.join(cpus)}; {when[0]} to {when[-1]} UTC; "
            f"collapsed VAE attempts: {sum(r['collapses'] for r in recs)}\n") if recs else ""


def resumed(rec: dict) -> bool:
    """A cell found finished, or resumed after a kill: some of its stages were computed
    before the call its CPU seconds measure (their seconds exceed its wall time), so
    its CPU seconds are not a world model's cost."""
    return rec["cached"] or rec["wall_seconds"] + 1.0 < sum(rec["timings"].values())


def seconds_ratio(recs: list[dict], ref_recs: list[dict], hours: float = 1.0
                  ) -> tuple[float, int]:
    """``recs``' CPU seconds over the reference's, from pairs run side by side: the same
    view and seed, the reference's cell that finished closest in time, within ``hours``
    (the ratio of the two medians over the pairs; ``(nan, 0)`` without a pair). Measured
    here, a world model's CPU seconds are not load-free: the same cell took 150-250 CPU s
    as the other core idled or worked, so seconds are only compared in pairs."""
    def when(r: dict) -> float:
        return time.mktime(time.strptime(r["when"], "%Y-%m-%d %H:%M"))

    mine, theirs = [], []
    for r in recs:
        near = [x for x in ref_recs if (x["view"], x["seed"]) == (r["view"], r["seed"])
                and abs(when(x) - when(r)) <= 3600 * hours and not resumed(x)]
        if near and not resumed(r):
            mine.append(r["cpu_seconds"])
            theirs.append(min(near, key=lambda x: abs(when(x) - when(r)))["cpu_seconds"])
    if not mine:
        return float("nan"), 0
    return float(np.median(mine) / np.median(theirs)), len(mine)


def cpu_seconds(recs: list[dict]) -> tuple[float, float]:
    """Median and mean CPU seconds of the cells computed whole (``resumed`` ones out)."""
    fresh = [r["cpu_seconds"] for r in recs if not resumed(r)] or [np.nan]
    return float(np.median(fresh)), float(np.mean(fresh))


def budget_rows(labels: list[str], seeds: int, rng: np.random.Generator,
                n_boot: int = 4000) -> tuple[str, list[dict]]:
    nodes = [(i, {}) for i in range(seeds)]
    data = {lab: load(lab, nodes) for lab in labels}
    common = min(d[0].shape[0] for d in data.values())
    if common < 2:
        return "budgets: fewer than two views finished for every budget\n", []
    ref = labels[0]
    ref_timed = data[ref][1] + load(ref + RETIMED, [(0, {})])[1]
    rows = []
    for lab in labels:
        y, recs = data[lab][0][:common], data[lab][1][:common * seeds]
        t, t_mean = cpu_seconds(recs)
        ratio, pairs = (1.0, len(recs)) if lab == ref else seconds_ratio(recs, ref_timed)
        groups = {i: list(row) for i, row in enumerate(y)}
        rows.append({"budget": lab, "views": common, "world_models": int(y.size),
                     **fs.noise_cost(groups, t), "spread": fs.spread(groups),
                     "mean_seconds": t_mean, "seconds_ratio": ratio, "pairs": pairs,
                     "wall_seconds": float(np.median([r["wall_seconds"] for r in recs])),
                     "collapses": int(sum(r["collapses"] for r in recs)),
                     "probe_misses": int(sum(r.get("probe_misses", 0) for r in recs)),
                     "y": y})
    for r in rows:
        _price(r, rows[0], common, rng, n_boot)
    lines = [f"World-model budgets at G = 0 over the same {common} views x {seeds} seeds "
             f"(price = within-view variance x CPU seconds a world model, over `{ref}`'s; "
             f"seconds compared in pairs run side by side)",
             "", "| budget | s2 within view | seed sd | ICC [95% CI] | CPU s a world model "
             f"(mean) | CPU s over `{ref}`'s side by side (pairs) | wall s | price vs "
             f"`{ref}` [95% CI] | collapsed VAE attempts | probe misses |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        sp = r["spread"]
        lines.append(f"| `{r['budget']}` | {r['s2']:.2f} | {np.sqrt(r['s2']):.2f} | "
                     f"{sp['icc']:.2f} [{sp['icc_low']:.2f}, {sp['icc_high']:.2f}] | "
                     f"{r['seconds']:.0f} ({r['mean_seconds']:.0f}) | "
                     f"{r['seconds_ratio']:.2f} ({r['pairs']}) | {r['wall_seconds']:.0f} | "
                     f"{r['price']:.2f} "
                     f"[{r['price_ci'][0]:.2f}, {r['price_ci'][1]:.2f}] | {r['collapses']} | "
                     f"{r['probe_misses']} |")
    for r in rows:
        r["y"] = r["y"].tolist()
    recs = sum((data[lab][1] for lab in labels), []) + load(ref + RETIMED, [(0, {})])[1]
    return "\n".join(lines) + "\n" + machines(recs) + retimed_note(ref), rows


def _price(r: dict, base: dict, common: int, rng: np.random.Generator, n_boot: int) -> None:
    """``r``'s price against ``base``: its variance over ``base``'s times its CPU seconds
    over the reference's side by side (``seconds_ratio``), with a 95% interval: views
    resampled, the same views for both, so the variance ratio is paired."""
    ratio_t = r["seconds_ratio"]
    r["price"] = r["s2"] / base["s2"] * ratio_t
    draws = []
    for _ in range(n_boot):
        pick = rng.integers(0, common, common)
        s2 = np.mean(np.var(r["y"][pick], axis=1, ddof=1))
        s2_ref = np.mean(np.var(base["y"][pick], axis=1, ddof=1))
        draws.append(s2 / s2_ref * ratio_t if s2_ref > 0 else np.nan)
    r["price_ci"] = np.nanpercentile(draws, [2.5, 97.5]).tolist()


def retimed_note(ref: str) -> str:
    """Whether the reference's world models rerun in a later session reproduced their
    committed scores (the same CPU model: they should, bit for bit)."""
    again = [(view, cell_path(ref + RETIMED, view[0], "s0"), cell_path(ref, view[0], "s0"))
             for view in ns.DESIGN_VIEWS]
    pairs = [(json.loads(a.read_text()), json.loads(b.read_text()))
             for _, a, b in again if a.exists() and b.exists()]
    if not pairs:
        return ""
    same = sum(a["score"] == b["score"] for a, b in pairs)
    return (f"`{ref}` re-timed: {len(pairs)} world models rerun beside the candidates; "
            f"{same} of {len(pairs)} scores equal their committed cells' bit for bit\n")


def cells_table(labels: list[str]) -> str:
    """Every finished cell, a row a view (the design's progress, whatever is complete)."""
    cols = [(lab, p.stem.split("_", 1)[1]) for lab in labels
            for p in sorted((OUT / lab).glob("*.json"))]
    cols = list(dict.fromkeys(cols))
    if not cols:
        return ""
    lines = ["Finished cells (reward-model start, G = 0; * = a collapsed VAE attempt was "
             "retried, + = a VAE whose probe missed the target was):", "",
             "| view | " + " | ".join(f"{lab} {node}" for lab, node in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for view in ALL_VIEWS:
        row = []
        for lab, node in cols:
            path = cell_path(lab, view[0], node)
            rec = json.loads(path.read_text()) if path.exists() else None
            row.append("" if rec is None else f"{rec['score']:.2f}" + "*" * rec["collapses"]
                       + "+" * rec.get("probe_misses", 0))
        if any(row):
            lines.append(f"| {view[0]} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def icc_rows(labels: list[str], seeds: int) -> tuple[str, list[dict]]:
    """Each budget's ICC over every view where its ``seeds`` world models finished (the
    split's eight and ``EXTRA_VIEWS``): how much of the score's variance is the view."""
    rows = []
    for lab in labels:
        y, _ = load(lab, [(i, {}) for i in range(seeds)], ALL_VIEWS)
        if y.shape[0] < 2:
            continue
        sp = fs.spread({i: list(row) for i, row in enumerate(y)})
        rows.append({"budget": lab, "views": int(y.shape[0]), **sp,
                     "median_score": float(np.median(y))})
    if not rows:
        return "", []
    lines = ["ICC over every view a budget finished (reward-model start, G = 0):", "",
             "| budget | views | ICC [95% CI] | median score |", "|---|---|---|---|"]
    lines += [f"| `{r['budget']}` | {r['views']} | {r['icc']:.2f} [{r['icc_low']:.2f}, "
              f"{r['icc_high']:.2f}] | {r['median_score']:.2f} |" for r in rows]
    return "\n".join(lines) + "\n", rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", action="store_true", help="standard's noise-split design")
    ap.add_argument("--budgets", default="", help="comma-separated budgets to price "
                    "(the first is the reference)")
    ap.add_argument("--seeds", type=int, default=3, help="plain world models a view")
    ap.add_argument("--retime", type=int, default=0, metavar="N",
                    help="rerun the first budget's s0 world models at the first N views "
                         "beside the others, for side-by-side seconds")
    ap.add_argument("--extra-views", action="store_true",
                    help="the budgets' world models at EXTRA_VIEWS too (ICC over 12 views)")
    ap.add_argument("--views", default="", help="comma-separated view labels: only these "
                    "views' world models for --budgets (a probe of one cell; the tables "
                    "still need every view)")
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--runs-dir", default="runs")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--cpu", default=None, help="tables of this CPU folder's cells "
                    "(with --report-only; default: this machine's CPU)")
    args = ap.parse_args(argv)
    here = cpu_folder(cpu_model())
    if args.cpu not in (None, here) and not args.report_only:
        raise SystemExit(f"--cpu {args.cpu!r} is another CPU than this machine's ({here!r}): "
                         "its cells can only be read (--report-only)")
    global OUT
    OUT = ROOT / (args.cpu or here)
    args.budgets = [b for b in args.budgets.split(",") if b]
    args.views = [v for v in args.views.split(",") if v]
    known = [v[0] for v in ALL_VIEWS]
    if any(v not in known for v in args.views):
        raise SystemExit(f"unknown views {args.views}; allowed: {', '.join(known)}")
    if not args.report_only:
        run_cells(args)
    rng = np.random.default_rng(0)
    text, result = "", {}
    if args.split:
        part, result["split"] = split_table(rng)
        text += part + "\n"
    if args.budgets:
        part, result["budgets"] = budget_rows(args.budgets, args.seeds, rng)
        text += part
        part, result["icc"] = icc_rows(args.budgets, args.seeds)
        text += "\n" + part
    text += "\n" + cells_table(list(dict.fromkeys(["standard"] * args.split + args.budgets)))
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "summary.md").write_text(text)
    (OUT / "summary.json").write_text(json.dumps(result, indent=1, default=float))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
