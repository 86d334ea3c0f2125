"""The world-noise benchmark's tables (``bench_world_noise.py``): pure functions of one CPU
folder's finished cells, ``<folder>/<budget>/<view>_<node>.json``.

A cell is one world model read at G = 0 (score, status, seed, CPU and wall seconds, stage
seconds, VAE collapses and probe misses, CPU, time). CPU seconds are not load-free on a
shared 2-core machine (the same cell took 150-250 CPU s as the other core idled or
worked), so a price compares seconds only in pairs run side by side (``seconds_ratio``)
and charges a budget's extra VAE attempts on top (``attempts_surcharge``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from vpopt.objective import fidelity_stats as fs
from vpopt.objective import noise_split as ns

#: views beyond the split's eight, for a budget's ICC over twelve views: the paper's sixth
#: grid view (d) and three from the sphere's other quadrants
EXTRA_VIEWS: tuple[tuple[str, str, float, float], ...] = (
    ("d", "paper", 0, 45), ("g", "paper", 135, 60), ("h", "paper", 225, 30),
    ("k", "paper", 315, 45))
ALL_VIEWS = ns.DESIGN_VIEWS + EXTRA_VIEWS
#: a re-timed reference's label suffix: its world models rerun in this run, beside the
#: candidates, for side-by-side seconds (and a check that they reproduce the committed cells)
RETIMED = "-retimed"


def cell_path(folder: Path, budget_label: str, view: str, node: str) -> Path:
    return folder / budget_label / f"{view}_{node}.json"


def numbers(budget: dict) -> dict:
    """A recorded budget without its name: what a cell was computed with."""
    return {k: v for k, v in budget.items() if k != "name"}


def finished(path: Path, budget) -> bool:
    """Whether ``path`` holds this budget's cell (world-noise or nested). A cell of another
    budget under the same name (a preset whose numbers changed) is refused, never silently
    reused; one of the same numbers under another name (a candidate since promoted) is
    this budget's. A nested cell from before cells recorded their budget is its folder's
    by name: a preset's redefinition moves the folder aside (``nested-decision-probe6``,
    docs/changelog.md)."""
    if not path.exists():
        return False
    recorded = json.loads(path.read_text()).get("budget")
    if recorded is not None and numbers(recorded) != numbers(budget.to_dict()):
        raise SystemExit(f"{path} was computed with another {budget.name!r} budget than "
                         f"today's; move it aside (a changed preset needs new cells)")
    return True


def load(folder: Path, label: str, nodes: list[tuple], views: tuple = ns.DESIGN_VIEWS
         ) -> tuple[np.ndarray, list[dict]]:
    """``(V, len(nodes))`` scores over ``views`` and the records; missing views out."""
    rows, recs = [], []
    for view in views:
        paths = [cell_path(folder, label, view[0], ns.node_label(n)) for n in nodes]
        if all(p.exists() for p in paths):
            cells = [{**json.loads(p.read_text()), "view": view[0]} for p in paths]
            rows.append([c["score"] for c in cells])
            recs += cells
    return np.array(rows, dtype=float).reshape(-1, len(nodes)), recs


def plain_cells(folder: Path, label: str) -> list[dict]:
    """Every plain world model of ``label`` (seeds s0, s1, ...; not the split's variants,
    whose linked stages make their seconds partial), each with its ``view``."""
    cells = []
    for path in sorted((folder / label).glob("*_s*.json")):
        view, node = path.stem.split("_", 1)
        if node[1:].isdigit():
            cells.append({**json.loads(path.read_text()), "view": view})
    return cells


def split_table(folder: Path, rng: np.random.Generator) -> tuple[str, dict]:
    # the whole design, or the one before s2 where that covers more views
    full = load(folder, "standard", list(ns.NODES))
    early = load(folder, "standard", list(ns.NODES[:-1]))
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
                                        if all(cell_path(folder, "standard", v[0], ns.node_label(n))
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


def failed_attempts(rec: dict) -> int:
    """A cell's VAE attempts that were retried: collapses and probe misses."""
    return rec["collapses"] + rec.get("probe_misses", 0)


def retry_cpu_seconds(rec: dict) -> float:
    """CPU seconds a cell spent on the VAE attempts it retried. Its stage seconds (wall
    clock) are the kept attempt's, so the rest of its wall time, scaled to CPU seconds,
    is the failed attempts' (0 for a cell with none, or one that resumed)."""
    if not failed_attempts(rec) or resumed(rec):
        return 0.0
    wall = rec["wall_seconds"]
    return rec["cpu_seconds"] * max(wall - sum(rec["timings"].values()), 0.0) / wall


def attempts_surcharge(recs: list[dict]) -> float:
    """What a budget's retried VAE attempts add to a world model's cost, as a factor over
    its cells' seconds without them: a pair of world models side by side compares one
    training each (``seconds_ratio`` pairs only cells without a retry), and the rule's
    retries are charged here, on the budget's own cells, so the price is the expected
    cost of a world model, retries included (1.0 for a budget with no retry)."""
    fresh = [r for r in recs if not resumed(r)]
    total = sum(r["cpu_seconds"] for r in fresh)
    retried = sum(retry_cpu_seconds(r) for r in fresh)
    return total / (total - retried) if total > retried else float("nan")


def seconds_ratio(recs: list[dict], ref_recs: list[dict], hours: float = 1.0
                  ) -> tuple[float, int]:
    """``recs``' CPU seconds over the reference's, from pairs run side by side: the same
    view and seed, the reference's cell that finished closest in time, within ``hours``
    (the ratio of the two medians over the pairs; ``(nan, 0)`` without a pair). A cell that
    retried a VAE attempt pairs with none (``attempts_surcharge`` charges it). Measured
    here, a world model's CPU seconds are not load-free: the same cell took 150-250 CPU s
    as the other core idled or worked, so seconds are only compared in pairs."""
    def when(r: dict) -> float:
        return time.mktime(time.strptime(r["when"], "%Y-%m-%d %H:%M"))

    mine, theirs = [], []
    for r in recs:
        near = [x for x in ref_recs if (x["view"], x["seed"]) == (r["view"], r["seed"])
                and abs(when(x) - when(r)) <= 3600 * hours and not resumed(x)]
        if near and not resumed(r) and not failed_attempts(r):
            mine.append(r["cpu_seconds"])
            theirs.append(min(near, key=lambda x: abs(when(x) - when(r)))["cpu_seconds"])
    if not mine:
        return float("nan"), 0
    return float(np.median(mine) / np.median(theirs)), len(mine)


def cpu_seconds(recs: list[dict]) -> tuple[float, float]:
    """Median and mean CPU seconds of the cells computed whole (``resumed`` ones out)."""
    fresh = [r["cpu_seconds"] for r in recs if not resumed(r)] or [np.nan]
    return float(np.median(fresh)), float(np.mean(fresh))


def budget_rows(folder: Path, labels: list[str], seeds: int, rng: np.random.Generator,
                n_boot: int = 4000) -> tuple[str, list[dict]]:
    nodes = [(i, {}) for i in range(seeds)]
    data = {lab: load(folder, lab, nodes) for lab in labels}
    common = min(d[0].shape[0] for d in data.values())
    if common < 2:
        return "budgets: fewer than two views finished for every budget\n", []
    ref = labels[0]
    timed = {lab: plain_cells(folder, lab) for lab in labels}
    ref_timed = timed[ref] + plain_cells(folder, ref + RETIMED)
    rows = []
    for lab in labels:
        y, recs = data[lab][0][:common], data[lab][1][:common * seeds]
        t, t_mean = cpu_seconds(recs)
        # seconds from every plain cell of both, seeds beyond the table's included: a pair
        # needs only the same view and seed run side by side
        ratio, pairs = ((1.0, len(recs)) if lab == ref
                        else seconds_ratio(timed[lab], ref_timed))
        surcharge = attempts_surcharge(timed[lab]) / (attempts_surcharge(timed[ref]) or 1.0)
        groups = {i: list(row) for i, row in enumerate(y)}
        rows.append({"budget": lab, "views": common, "world_models": int(y.size),
                     **fs.noise_cost(groups, t), "spread": fs.spread(groups),
                     "mean_seconds": t_mean, "seconds_ratio": ratio * surcharge,
                     "paired_ratio": ratio, "surcharge": surcharge, "pairs": pairs,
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
             f"(mean) | CPU s over `{ref}`'s: pairs side by side (n) x retried attempts | "
             f"wall s | price vs "
             f"`{ref}` [95% CI] | collapsed VAE attempts | probe misses |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        sp = r["spread"]
        lines.append(f"| `{r['budget']}` | {r['s2']:.2f} | {np.sqrt(r['s2']):.2f} | "
                     f"{sp['icc']:.2f} [{sp['icc_low']:.2f}, {sp['icc_high']:.2f}] | "
                     f"{r['seconds']:.0f} ({r['mean_seconds']:.0f}) | "
                     f"{r['paired_ratio']:.2f} ({r['pairs']}) x {r['surcharge']:.2f} | "
                     f"{r['wall_seconds']:.0f} | "
                     f"{r['price']:.2f} "
                     f"[{r['price_ci'][0]:.2f}, {r['price_ci'][1]:.2f}] | {r['collapses']} | "
                     f"{r['probe_misses']} |")
    for r in rows:
        r["y"] = r["y"].tolist()
    recs = sum((data[lab][1] for lab in labels), []) + load(folder, ref + RETIMED, [(0, {})])[1]
    return "\n".join(lines) + "\n" + machines(recs) + retimed_note(folder, ref), rows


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


def retimed_note(folder: Path, ref: str) -> str:
    """Whether the reference's world models rerun in a later session reproduced their
    committed scores (the same CPU model: they should, bit for bit)."""
    again = [(view, cell_path(folder, ref + RETIMED, view[0], "s0"),
              cell_path(folder, ref, view[0], "s0"))
             for view in ns.DESIGN_VIEWS]
    pairs = [(json.loads(a.read_text()), json.loads(b.read_text()))
             for _, a, b in again if a.exists() and b.exists()]
    if not pairs:
        return ""
    same = sum(a["score"] == b["score"] for a, b in pairs)
    return (f"`{ref}` re-timed: {len(pairs)} world models rerun beside the candidates; "
            f"{same} of {len(pairs)} scores equal their committed cells' bit for bit\n")


def cells_table(folder: Path, labels: list[str]) -> str:
    """Every finished cell, a row a view (the design's progress, whatever is complete)."""
    cols = [(lab, p.stem.split("_", 1)[1]) for lab in labels
            for p in sorted((folder / lab).glob("*.json"))]
    cols = list(dict.fromkeys(cols))
    if not cols:
        return ""
    lines = ["Finished cells (reward-model start, G = 0; * = a collapsed VAE attempt was "
             "retried, + = a VAE whose probe missed the target was, = = taken from another "
             "budget's cell, the same computation: derive_cells):", "",
             "| view | " + " | ".join(f"{lab} {node}" for lab, node in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for view in ALL_VIEWS:
        row = []
        for lab, node in cols:
            path = cell_path(folder, lab, view[0], node)
            rec = json.loads(path.read_text()) if path.exists() else None
            row.append("" if rec is None else f"{rec['score']:.2f}" + "*" * rec["collapses"]
                       + "+" * rec.get("probe_misses", 0) + "=" * ("derived_from" in rec))
        if any(row):
            lines.append(f"| {view[0]} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def icc_rows(folder: Path, labels: list[str], seeds: int) -> tuple[str, list[dict]]:
    """Each budget's ICC over every view where its ``seeds`` world models finished (the
    split's eight and ``EXTRA_VIEWS``): how much of the score's variance is the view."""
    rows = []
    for lab in labels:
        y, _ = load(folder, lab, [(i, {}) for i in range(seeds)], ALL_VIEWS)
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
