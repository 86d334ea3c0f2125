"""The confirm stage's ``rule = "select"``: a race that adds seeds only where it is undecided.

The contestants are the study's confirm candidates and the baseline (the paper's best
grid point), every one on the same seed list, so :func:`vpopt.stats.select` compares them
paired. The race (Kim & Nelson's fully sequential procedure with an indifference zone
``delta``, ``vpopt.stats.selection``):

1. Every contestant's longest prefix of the seed list already in the storage (search
   trials, an earlier confirm, the grid's runs through the shared run cache) is reused.
2. ``select`` is called on the table; until it is done, each *survivor* gets the seeds it
   lacks up to ``Selection.next_n``; eliminated contestants keep the seeds they had.
   Missing runs go ``n_jobs`` at a time, each batch stored in the study before the next
   starts, so a killed race resumes with no seed run twice (a run is keyed by viewpoint
   and seed, in the storage and in the run cache alike).
3. It ends "selected" (one viewpoint within ``delta`` of the best with probability
   ``1 - alpha``), "equivalent" (the survivors are within ``delta`` of each other) or
   "max_seeds" (the cap reached: these remain).

``delta`` is ``confirm.delta`` in reward units or, by default, ``confirm.
delta_normalised`` times the image-blind-to-oracle range of the runs' references (the
score scale ``vpopt.objective.references`` defines).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any

from tqdm import tqdm

from vpopt import stats
from vpopt.decision.config import StudySettings
from vpopt.scene.viewpoint import Viewpoint

#: ``(label, viewpoint)`` of every contestant, in order; the baseline last
Targets = list[tuple[str, Viewpoint]]
#: runs ``[(label, viewpoint, seed)]`` and returns their records, storing them
RunBatch = Callable[[list[tuple[str, Viewpoint, int]]], list[dict[str, Any]]]


def resolve_delta(config: StudySettings, records: list[dict[str, Any]]) -> dict[str, Any]:
    """``{"delta", "source", ...}``: ``confirm.delta`` as given, or ``delta_normalised``
    times ``oracle - blind`` of the runs' references; ``ValueError`` if neither exists."""
    cfg = config.confirm
    if cfg.delta is not None:
        return {"delta": float(cfg.delta), "source": "confirm.delta (reward units)"}
    refs = next((r.get("references") for r in records if r.get("references")), None)
    if not refs or "oracle" not in refs or "blind" not in refs:
        raise ValueError(
            f"study {config.name!r}: confirm.delta_normalised needs the runs' references "
            "(image-blind and oracle scores) and objective "
            f"{config.objective!r} records none; set confirm.delta in reward units")
    span = float(refs["oracle"]) - float(refs["blind"])
    if not span > 0:
        raise ValueError(f"study {config.name!r}: the references' oracle - blind range is "
                         f"{span!r}; set confirm.delta in reward units")
    return {"delta": cfg.delta_normalised * span, "source": "confirm.delta_normalised",
            "delta_normalised": cfg.delta_normalised, "blind": float(refs["blind"]),
            "oracle": float(refs["oracle"])}


def _prefix(known: dict[tuple[Viewpoint, int], dict], vp: Viewpoint, seeds: list[int]
            ) -> list[float]:
    out = []
    for s in seeds:
        if (vp, s) not in known:
            break
        out.append(float(known[(vp, s)]["score"]))
    return out


def _with_lookahead(targets: Targets, sel: stats.Selection, table: list[list[float]],
                    seeds: list[int], known: dict[tuple[Viewpoint, int], dict], batch: int
                    ) -> list[tuple[str, Viewpoint, int]]:
    """The runs the race asks for, then the survivors' next seeds up to a full batch.

    With 3 survivors and 2 processes the last batch of a stage would run one seed and
    leave a process idle; it runs a survivor's next seed instead, which the next stage
    needs unless that survivor is eliminated first. ``select`` replays the table's
    prefix, so a seed run ahead never changes a decision, whatever ``n_jobs`` is; it
    only spends compute that was idle anyway (``record`` counts the runs no decision
    used as ``seeds_run_ahead``).
    """
    todo = [(label, vp, seeds[j]) for i, (label, vp) in enumerate(targets)
            if i in sel.survivors for j in range(len(table[i]), sel.next_n)
            if (vp, seeds[j]) not in known]
    spare = (-len(todo)) % batch
    if spare and sel.next_n < len(seeds):
        todo += [(label, vp, seeds[sel.next_n]) for i, (label, vp) in enumerate(targets)
                 if i in sel.survivors and (vp, seeds[sel.next_n]) not in known][:spare]
    return todo


def ahead_count(targets: Targets, table: list[list[float]], seeds: list[int],
                known: dict[tuple[Viewpoint, int], dict]) -> int:
    """Stored runs of the contestants on seeds past the prefix the race used."""
    return sum(1 for i, (_, vp) in enumerate(targets) for s in seeds[len(table[i]):]
               if (vp, s) in known)


def run_race(config: StudySettings, targets: Targets, seeds: list[int],
             known: dict[tuple[Viewpoint, int], dict], run_batch: RunBatch, delta: float, *,
             progress: bool = False) -> tuple[stats.Selection, list[list[float]]]:
    """Race ``targets`` on ``seeds`` (the study's list, ``max_seeds`` long) to a decision.

    ``known`` maps ``(viewpoint, seed)`` to a stored record and is updated in place.
    Returns the final :class:`~vpopt.stats.Selection` and each contestant's scores (the
    prefix of ``seeds`` the race used).
    """
    cfg = config.confirm
    common = min(len(_prefix(known, vp, seeds)) for _, vp in targets)
    table = [_prefix(known, vp, seeds)[:common] for _, vp in targets]
    batch = max(1, config.n_jobs if config.n_jobs > 0 else os.cpu_count() or 1)
    bar = tqdm(desc=f"confirm {config.name} (select)", unit="run", file=sys.stderr,
               disable=not progress, dynamic_ncols=True)
    with bar:
        while True:
            sel = stats.select(table, delta, cfg.alpha, n0=cfg.first_stage,
                               max_seeds=cfg.max_seeds)
            # seeds every survivor has (the stage is 0 until the first stage is complete)
            bar.set_postfix(survivors=len(sel.survivors),
                            seeds=min(len(table[i]) for i in sel.survivors), refresh=True)
            if sel.done:
                return sel, table
            todo = _with_lookahead(targets, sel, table, seeds, known, batch)
            bar.total = (bar.n + len(todo)) if bar.total is None else bar.total + len(todo)
            for start in range(0, len(todo), batch):
                chunk = todo[start:start + batch]
                for (_, vp, s), rec in zip(chunk, run_batch(chunk), strict=True):
                    known[(vp, s)] = rec
                bar.update(len(chunk))
            for i in sel.survivors:
                table[i] = _prefix(known, targets[i][1], seeds)[:sel.next_n]


def statement(sel: stats.Selection, labels: list[str], where: dict[str, str],
              delta: float, confidence: float, detectable: float | None = None) -> str:
    """The race's decision in plain words, naming the viewpoints; ``detectable`` is the
    smallest difference the final seeds could detect (said when the race ran out)."""
    pct = f"{100 * confidence:g}%"
    name = [f"{labels[i]} ({where[labels[i]]})" for i in range(len(labels))]
    if sel.reason == "selected":
        return (f"Choose {name[sel.chosen]}: it is within δ = {delta:.3g} of the best of "
                f"these {len(labels)} viewpoints with {pct} confidence (select rule, "
                f"{sel.n_seeds[sel.chosen]} seeds).")
    if sel.reason == "equivalent":
        members = ", ".join(name[i] for i in sel.survivors)
        return (f"These survivors are equivalent within δ = {delta:.3g}: {members}. "
                f"{name[sel.chosen]} has the highest mean and is within δ of the best with "
                f"{pct} confidence; each other one trails it by less than δ by the race's "
                "bound, so choose among them on other grounds.")
    remain = ", ".join(name[i] for i in sel.survivors)
    could = ("" if detectable is None else f" (these seeds could detect a difference of "
             f"{detectable:.3g} with 80% power)")
    return (f"max_seeds reached ({sel.max_seeds} seeds): these remain: {remain}. The data "
            f"cannot tell them apart within δ = {delta:.3g}{could}; the highest mean is "
            f"{name[sel.leader]}, with no guarantee.")


def detectable_difference(sel: stats.Selection, table: list[list[float]], test: str,
                          alpha: float, rng: Any) -> float | None:
    """The paired test's 80%-power detectable difference between the leader and the next
    survivor on the seeds both ran (``None`` if there is no such pair or no spread)."""
    others = [i for i in sel.survivors if i != sel.leader]
    if sel.leader is None or not others:
        return None
    runner = max(others, key=lambda i: sel.means[i])
    n = min(len(table[sel.leader]), len(table[runner]))
    try:
        comp = stats.compare(table[sel.leader][:n], table[runner][:n], test=test,
                             alpha=alpha, rng=rng, seeds_a=list(range(n)),
                             seeds_b=list(range(n)))
    except ValueError:
        return None
    return float(comp.min_detectable_difference)


def record(sel: stats.Selection, targets: Targets, table: list[list[float]],
           seeds: list[int], delta_info: dict[str, Any], ahead: int = 0) -> dict[str, Any]:
    """``best.json``'s ``selection``: the rule, δ, every contestant's seeds and fate."""
    contestants = []
    for i, (label, vp) in enumerate(targets):
        contestants.append({
            "label": label, "viewpoint": vp.to_dict(), "key": vp.key(),
            "seeds": seeds[:len(table[i])], "scores": table[i],
            "n_seeds": len(table[i]), "mean": sel.means[i],
            "eliminated_after_seeds": sel.eliminated_at[i],
            "survivor": i in sel.survivors})
    return {"rule": "select", "procedure": "Kim & Nelson (2001) fully sequential, "
            f"variance {sel.variance}", **delta_info, "selection": sel.to_dict(),
            "contestants": contestants,
            "seeds_run": sum(len(t) for t in table), "seeds_run_ahead": ahead}
