"""The confirm stage, and :func:`conclude`: a study's decision on its complete trials.

1. Fit the sphere GP to every COMPLETE trial and name the viewpoint with the highest
   posterior mean (:func:`vpopt.search.gp.recommend`: over dense candidates and the
   evaluated points; evaluated points only for the ``grid`` sampler), not the luckiest
   trial.
2. Confirm: the ``confirm.n_candidates`` best by posterior mean (``min_separation``
   apart) and the baseline paper viewpoint are each evaluated on the first
   ``confirm.seeds`` seeds of the study's seed list (``rule = "select"``: a race,
   :mod:`vpopt.decision.race`). Runs already in the storage (the search's own seeds, or
   an earlier confirm) are reused, new ones are stored as study user attributes
   ``vpopt_confirm:<theta>:<phi>:<radius>:<seed>`` batch by batch, so an interrupted
   confirm resumes.
3. Report each candidate with ``vpopt.stats.mean_interval`` and
   ``vpopt.stats.compare`` against the baseline (same seeds, so ``paired`` is valid).
4. Decide (:mod:`vpopt.decision.decide`): ``best.json``'s ``recommendation`` is the
   answer *after* confirmation (a candidate that beats the baseline, or the baseline),
   with its verdict and a plain-words ``statement``; ``as_good_as_best`` is the set of
   confirmed viewpoints not significantly worse than the best one. The model's argmax
   stays in the file as ``model_argmax``. Without a confirm stage
   (``confirm.n_candidates = 0``) the recommendation is the argmax, marked unconfirmed.
5. Map the worse region (:mod:`vpopt.decision.map_checks`).

:func:`conclude` returns all of it as a dict; the study adds its provenance and writes
it as ``reports/<study>/best.json`` (:func:`vpopt.study.run.finalize`).
"""

from __future__ import annotations

import datetime as dt
import os
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np
import optuna
from tqdm import tqdm

from vpopt import stats
from vpopt.decision import race
from vpopt.decision.config import StudySettings
from vpopt.decision.decide import as_good_as_best, decide, statement
from vpopt.decision.map_checks import CHECK_PREFIX, map_stage
from vpopt.experiment.runner import run_many
from vpopt.scene.viewpoint import Viewpoint
from vpopt.search.gp import Candidate, SphereGP, recommend
from vpopt.search.space import PAN, RADIUS, TILT
from vpopt.search.storage import attr_runs, trial_runs, worker_info

CONFIRM_PREFIX = "vpopt_confirm:"


def confirm_key(vp: Viewpoint, seed: int) -> str:
    """The study user-attribute key of a confirm run.

    A storage name, not a viewpoint identity (code compares ``Viewpoint`` objects, tables
    use ``vpopt.stats.viewpoint_key``); its format is what stored studies hold.
    """
    return f"{CONFIRM_PREFIX}{vp.theta:.6f}:{vp.phi:.6f}:{vp.radius:.6f}:{int(seed)}"


def stored_runs(study: optuna.Study) -> Iterator[dict[str, Any]]:
    """Every stored run of the decision rung, as ``{stage, trial, candidate, worker,
    datetime, record}``: the trials' (``search``), then the confirm stage's, then the map
    checks' (``check``), each stage's in key order."""
    keys = sorted(study.user_attrs)
    yield from trial_runs(study)
    yield from attr_runs(study, "confirm", [k for k in keys if k.startswith(CONFIRM_PREFIX)],
                         lambda item: item.get("candidate", ""))
    yield from attr_runs(study, "check", [k for k in keys if k.startswith(CHECK_PREFIX)],
                         lambda item: f"check-{item['check'] + 1}")


def _baseline(config: StudySettings, points: np.ndarray, values: np.ndarray,
              prior: Any = None) -> tuple[str, Viewpoint, float | None] | None:
    """The paper viewpoint to test against: ``(label, viewpoint, posterior mean)``."""
    choice = config.confirm.baseline
    if choice == "none":
        return None
    paper = config.search.paper_points()
    if len(points) < 3:  # no model worth the name: the named point, or the paper's a
        label = paper[0][0] if choice == "best-grid" else choice
        return label, dict(paper)[label], None
    model = (SphereGP if prior is None else prior.model)(config.search.zone(),
                                                         random_state=config.sampler_seed())
    model.fit(points, values)
    query = np.array([[vp.theta, vp.phi, vp.radius] for _, vp in paper])
    mean, _ = model.predict(query)
    if choice == "best-grid":
        i = int(np.argmax(mean))
    else:
        i = [label for label, _ in paper].index(choice)
    return paper[i][0], paper[i][1], float(mean[i])


def _known_runs(study: optuna.Study) -> dict[tuple[Viewpoint, int], dict[str, Any]]:
    known: dict[tuple[Viewpoint, int], dict[str, Any]] = {}
    for item in stored_runs(study):
        rec = item["record"]
        known.setdefault((Viewpoint(**rec["viewpoint"]), int(rec["seed"])), rec)
    return known


def store_batch(study: optuna.Study, config: StudySettings,
                chunk: list[tuple[str, Viewpoint, int]]) -> list[dict[str, Any]]:
    """Run ``chunk`` (``(label, viewpoint, seed)``, at most ``n_jobs`` long) and store
    each record as a study user attribute before returning (a kill loses no finished run)."""
    records = run_many(config.run_spec(), [(vp, s) for _, vp, s in chunk], config.n_jobs)
    now = dt.datetime.now(dt.UTC).isoformat()
    for (label, vp, s), rec in zip(chunk, records, strict=True):
        study.set_user_attr(confirm_key(vp, s), {
            "candidate": label, "record": rec, "worker": worker_info(), "datetime": now})
    return records


def _batch_size(config: StudySettings) -> int:
    return max(1, config.n_jobs if config.n_jobs > 0 else os.cpu_count() or 1)


def confirm_runs(study: optuna.Study, config: StudySettings, targets: list[tuple[str, Viewpoint]],
                 seeds: list[int], *, progress: bool = False) -> dict[str, list[float]]:
    """Scores of each ``(label, viewpoint)`` on ``seeds``, running only what is missing.

    ``progress`` shows a bar (with ETA) over the missing runs, advanced batch by batch,
    each batch stored before the next starts.
    """
    known = _known_runs(study)
    todo = [(label, vp, s) for label, vp in targets for s in seeds
            if (vp, s) not in known]
    batch = _batch_size(config)
    bar = tqdm(total=len(todo), desc=f"confirm {config.name}", unit="run", file=sys.stderr,
               disable=not progress or not todo, dynamic_ncols=True)
    with bar:
        for start in range(0, len(todo), batch):
            chunk = todo[start:start + batch]
            for (_, vp, s), rec in zip(chunk, store_batch(study, config, chunk), strict=True):
                known[(vp, s)] = rec
            bar.update(len(chunk))
    return {label: [float(known[(vp, s)]["score"]) for s in seeds]
            for label, vp in targets}


def _vp(c: Candidate) -> Viewpoint:
    return Viewpoint(c.theta, c.phi, c.radius)


def _describe(label: str, c: Candidate) -> dict[str, Any]:
    vp = _vp(c)
    return {"label": label, "viewpoint": vp.to_dict(),
            "params": {PAN: c.theta, TILT: c.phi, RADIUS: c.radius},
            "posterior_mean": c.posterior_mean, "posterior_sd": c.posterior_sd,
            "nearest_trial": c.nearest_trial, "nearest_trial_distance_deg": c.nearest_distance}


def _statistics(config: StudySettings, scores: list[float], base: list[float] | None,
                names: tuple[str, str], seeds: list[int], same: bool) -> dict[str, Any]:
    """Interval of ``scores`` (on ``seeds``, its own) and its comparison with the baseline
    on the seeds both have (a prefix of the seed list: the select rule stops some early)."""
    cfg = config.confirm
    out: dict[str, Any] = {"seeds": seeds, "scores": scores}
    out["interval"] = stats.mean_interval(  # seeded: a rerun writes the same numbers
        scores, confidence=cfg.confidence, rng=np.random.default_rng(config.root_seed)
    ).to_dict()
    n = min(len(scores), len(base)) if base is not None else len(scores)
    scores, base, seeds = scores[:n], None if base is None else base[:n], seeds[:n]
    if base is None:
        out["comparison"] = None
    elif same:
        out["comparison"] = {"note": f"{names[0]} is the baseline viewpoint itself"}
    else:
        try:
            out["comparison"] = stats.compare(
                scores, base, test=cfg.test, alpha=cfg.alpha, names=names,
                rng=np.random.default_rng(config.root_seed), seeds_a=seeds,
                seeds_b=seeds).to_dict()
        except ValueError as exc:  # e.g. zero spread: say so instead of failing the study
            out["comparison"] = {"error": str(exc)}
    return out


def conclude(study: optuna.Study, config: StudySettings,
             fitted: tuple[np.ndarray, np.ndarray, list], seeds: list[int], *,
             progress: bool = False, screen: np.ndarray | None = None, prior: Any = None
             ) -> dict[str, Any]:
    """Recommend, confirm, decide and map: ``best.json``'s decision, as a dict.

    ``fitted``: the complete trials' points, values and trials
    (:func:`vpopt.search.storage.complete_trials`); ``seeds``: the study's seed list.
    ``screen`` (the screen's points) and ``prior``: a multi-fidelity study's
    (docs/search.md).
    """
    points, values, trials = fitted
    if not len(values):
        raise ValueError(f"study {config.name!r} has no complete trial to recommend from")
    cfg = config.confirm
    candidates = recommend(
        config.search.zone(), points, values, config.sampler_seed(),
        n_top=max(1, cfg.n_candidates), min_separation=cfg.min_separation,
        evaluated_only=config.sampler.name == "grid",
        trial_numbers=[t.number for t in trials], prior=prior)
    labelled = [(f"candidate-{i + 1}", c) for i, c in enumerate(candidates)]
    described = [_describe(label, c) for label, c in labelled]
    base = _baseline(config, points, values, prior)
    report: dict[str, Any] = {"study": config.name, "recommendation": None,
                              "model_argmax": described[0], "candidates": described,
                              "baseline": None, "as_good_as_best": None}
    if base is not None:
        report["baseline"] = {"label": f"paper-{base[0]}", "paper_point": base[0],
                              "viewpoint": base[1].to_dict(), "posterior_mean": base[2]}
    if cfg.n_candidates > 0 and cfg.rule == "select":
        _select(study, config, seeds[:cfg.max_seeds], labelled, described, base, report,
                progress)
    elif cfg.n_candidates > 0:
        _confirm(study, config, seeds[:cfg.seeds], labelled, described, base, report,
                 progress)
        _decide(config, report, seeds[:cfg.seeds])
    else:
        report["recommendation"] = {
            **described[0], "verdict": "unconfirmed",
            "statement": f"{_where(described[0]['viewpoint'])} is the model's posterior-mean "
                         "argmax, not confirmed (confirm.n_candidates = 0)."}
    map_stage(study, config, report, fitted, screen, prior,
              seeds[:config.seeds_per_trial], progress=progress)
    return report

def _confirm(study: optuna.Study, config: StudySettings, seeds: list[int],
             labelled: list[tuple[str, Candidate]], described: list[dict[str, Any]],
             base: tuple[str, Viewpoint, float | None] | None, report: dict[str, Any],
             progress: bool) -> None:
    targets = [(label, _vp(c)) for label, c in labelled]
    if base is not None:
        targets.append((f"paper-{base[0]}", base[1]))
    scores = confirm_runs(study, config, targets, seeds, progress=progress)
    base_scores = scores[f"paper-{base[0]}"] if base is not None else None
    for (label, c), entry in zip(labelled, described, strict=True):
        same = base is not None and _vp(c) == base[1]
        names = (label, f"paper-{base[0]}" if base is not None else "")
        entry["confirm"] = _statistics(config, scores[label], base_scores, names, seeds, same)
    if base is not None:
        report["baseline"]["confirm"] = {
            "seeds": seeds, "scores": base_scores,
            "interval": stats.mean_interval(
                base_scores, confidence=config.confirm.confidence,
                rng=np.random.default_rng(config.root_seed)).to_dict()}


def _select(study: optuna.Study, config: StudySettings, seeds: list[int],
            labelled: list[tuple[str, Candidate]], described: list[dict[str, Any]],
            base: tuple[str, Viewpoint, float | None] | None, report: dict[str, Any],
            progress: bool) -> None:
    """``rule = "select"``: race the candidates and the baseline (:mod:`.race`)."""
    targets = [(label, _vp(c)) for label, c in labelled
               if base is None or _vp(c) != base[1]]
    if base is not None:
        targets.append((f"paper-{base[0]}", base[1]))
    if len(targets) < 2:  # one candidate, and it is the baseline: nothing to race
        targets.append((labelled[0][0], _vp(labelled[0][1])))
    known = _known_runs(study)
    delta_info = race.resolve_delta(config, list(known.values()))
    sel, table = race.run_race(config, targets, seeds, known,
                               lambda chunk: store_batch(study, config, chunk),
                               delta_info["delta"], progress=progress)
    scores = {label: table[i] for i, (label, _) in enumerate(targets)}
    base_scores = scores[targets[-1][0]] if base is not None else None
    by_vp = {vp: label for label, vp in targets}
    for (label, c), entry in zip(labelled, described, strict=True):
        own = scores[by_vp[_vp(c)]]
        same = base is not None and _vp(c) == base[1]
        names = (label, f"paper-{base[0]}" if base is not None else "")
        entry["confirm"] = _statistics(config, own, base_scores, names, seeds[:len(own)],
                                       same)
    if base is not None:
        report["baseline"]["confirm"] = _statistics(
            config, base_scores, None, ("", ""), seeds[:len(base_scores)], False)
    report["selection"] = race.record(sel, targets, table, seeds, delta_info,
                                      race.ahead_count(targets, table, seeds, known))
    _decide_select(config, report, sel, targets, table, seeds, delta_info["delta"])


def _decide_select(config: StudySettings, report: dict[str, Any], sel: stats.Selection,
                   targets: list[tuple[str, Viewpoint]], table: list[list[float]],
                   seeds: list[int], delta: float) -> None:
    """The recommendation in the select rule's words; the as-good-as-best set on the
    seeds every contestant has, each member's equivalence with the chosen one."""
    cfg = config.confirm
    labels = [label for label, _ in targets]
    where = {label: _where(vp.to_dict()) for label, vp in targets}
    pick = sel.chosen if sel.chosen is not None else sel.leader
    interval = stats.mean_interval(table[pick], confidence=cfg.confidence,
                                   rng=np.random.default_rng(config.root_seed)).to_dict()
    report["recommendation"] = {
        "label": labels[pick], "viewpoint": targets[pick][1].to_dict(),
        "verdict": sel.reason, "guaranteed": sel.chosen is not None, "delta": delta,
        "statement": race.statement(
            sel, labels, where, delta, 1 - cfg.alpha,
            race.detectable_difference(sel, table, cfg.test, cfg.alpha,
                                       np.random.default_rng(config.root_seed))
            if sel.reason == "max_seeds" else None),
        "confirm": {"seeds": seeds[:len(table[pick])], "scores": table[pick],
                    "interval": interval}}
    n = min(len(t) for t in table)
    rng = np.random.default_rng(config.root_seed)
    mcb = as_good_as_best(dict(zip(labels, (t[:n] for t in table), strict=True)),
                          seeds[:n], alpha=cfg.alpha, test=cfg.test, rng=rng)
    members = []
    for label in mcb["members"]:
        i = labels.index(label)
        m = min(len(table[i]), len(table[pick]))
        eq = None if i == pick else _equivalence(table[i][:m], table[pick][:m], seeds[:m],
                                                 delta, cfg.alpha, rng)
        members.append({"label": label, "viewpoint": targets[i][1].to_dict(),
                        "interval": stats.mean_interval(
                            table[i], confidence=cfg.confidence,
                            rng=np.random.default_rng(config.root_seed)).to_dict(),
                        "equivalent_to_recommendation": eq})
    mcb["members"] = members
    mcb["n_seeds"] = n
    report["as_good_as_best"] = mcb


def _equivalence(a: list[float], b: list[float], seeds: list[int], margin: float,
                 alpha: float, rng: np.random.Generator) -> dict[str, Any]:
    """TOST of ``a`` against ``b`` on shared seeds (a dict; an error says why not)."""
    try:
        return stats.equivalence(a, b, margin, alpha=alpha, seeds_a=seeds, seeds_b=seeds,
                                 rng=rng).to_dict()
    except ValueError as exc:
        return {"error": str(exc)}


def _where(vp: dict[str, float]) -> str:
    return f"θ = {vp['theta']:.1f}°, φ = {vp['phi']:.1f}°"


def _decide(config: StudySettings, report: dict[str, Any], seeds: list[int]) -> None:
    """Fill ``recommendation`` and ``as_good_as_best`` from the confirm runs."""
    cfg, base = config.confirm, report["baseline"]
    base_vp = Viewpoint(**base["viewpoint"]) if base is not None else None
    entries = {c["label"]: c for c in report["candidates"]  # not the baseline itself
               if Viewpoint(**c["viewpoint"]) != base_vp}
    if base is not None:
        entries[base["label"]] = base
    scores = {k: e["confirm"]["scores"] for k, e in entries.items()}
    cands = {k: v for k, v in scores.items() if base is None or k != base["label"]}
    rng = np.random.default_rng(config.root_seed)
    decision = decide(cands, (base["label"], scores[base["label"]]) if base else None,
                      seeds, alpha=cfg.alpha, test=cfg.test, rng=rng)
    where = {k: _where(e["viewpoint"]) for k, e in entries.items()}
    intervals = {k: e["confirm"]["interval"] for k, e in entries.items()}
    name = "no baseline"
    if base is not None:
        which = "best grid viewpoint" if cfg.baseline == "best-grid" else "viewpoint"
        name = f"the paper's {which} {base['paper_point']}"
    chosen = entries[decision["label"]]
    report["recommendation"] = {
        "label": decision["label"], "viewpoint": chosen["viewpoint"],
        "verdict": decision["verdict"],
        "statement": statement(decision, where, intervals, len(seeds), name),
        "confirm": {"seeds": seeds, "scores": scores[decision["label"]],
                    "interval": intervals[decision["label"]]},
        **{k: decision.get(k) for k in ("comparison", "p_adjusted", "n_tested",
                                         "correction", "min_detectable")}}
    mcb = as_good_as_best(scores, seeds, alpha=cfg.alpha, test=cfg.test, rng=rng)
    mcb["members"] = [{"label": k, "viewpoint": entries[k]["viewpoint"],
                       "interval": intervals[k]} for k in mcb["members"]]
    report["as_good_as_best"] = mcb



