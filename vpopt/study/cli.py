"""``vpopt study STUDY.toml [flags]``: run, resume or join a viewpoint search.

This module only maps flags onto :class:`~vpopt.study.config.StudyConfig`; the work is
:func:`vpopt.study.run.run_study`. Flags override the study file. Importing it is
cheap (no Optuna, no scikit-learn), so ``--help`` and bad study files answer at once.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from vpopt.objective.budget import PRESETS
from vpopt.search.config import SAMPLER_NAMES
from vpopt.study.config import load_study

EPILOG = """\
Re-running the same command resumes the study until it holds --n-trials COMPLETE trials;
nothing completed is recomputed. Several processes (on several machines) running the
same file with the same --storage postgresql://user@host/db share one study. Results:
reports/<study>/runs.csv, curves.csv, best.json; browse the trials with
  optuna-dashboard sqlite:///reports/<study>/study.db
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("study_file", help="the study's TOML file (see studies/demo.toml)")
    parser.add_argument("--n-trials", type=int, help="COMPLETE trials the study ends with")
    parser.add_argument("--storage", help="Optuna storage URL, e.g. postgresql://user@host/db "
                        "(default sqlite:///reports/<study>/study.db)")
    parser.add_argument("--n-jobs", type=int, help="processes: a trial's seeds, and "
                        "n_jobs // seeds trials at once")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run every run on the "
                        "dask.distributed cluster at ADDRESS (tcp://host:8786); sets "
                        "[compute] backend = \"dask\"")
    parser.add_argument("--budget", help=f"budget preset ({', '.join(PRESETS)}); replaces "
                        "the file's [budget] table")
    parser.add_argument("--confirm", type=int, metavar="N",
                        help="confirm the N best viewpoints with more seeds (0: skip)")
    parser.add_argument("--seeds", type=int, help="seeds (training runs) per trial")
    parser.add_argument("--sampler", help=f"search strategy ({', '.join(SAMPLER_NAMES)})")
    parser.add_argument("--name", help="study name (default: the file's name or stem)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The flags that were given, as ``load_study`` overrides."""
    return {"n_trials": args.n_trials, "storage": args.storage, "n_jobs": args.n_jobs,
            "budget": args.budget, "confirm": args.confirm, "seeds": args.seeds,
            "sampler": args.sampler, "name": args.name, "scheduler": args.scheduler}


#: verdicts whose statement is a decision; the others say why there is none
UNDECIDED = ("max_seeds", "unconfirmed")


def _summary(result: Any) -> str:
    """The study's last lines: the decision (or why there is none) first, then details."""
    report = result.report
    lines = [_decision_line(report)] if report else []
    lines.append(f"study {result.name}: {result.n_complete}/{result.n_trials} complete "
                 f"trials in {result.storage}")
    if result.note:
        lines.append(result.note)
    if report:
        lines += _answer_lines(report)
    lines.append(f"tables: {result.runs_csv}, {result.curves_csv}")
    if result.best_json:
        lines.append(f"report: {result.best_json}")
    return "\n".join(lines)


def _decision_line(report: dict[str, Any]) -> str:
    """One line in ``best.json``'s words: the decision, or why there is none and what
    would decide it."""
    rec = report["recommendation"]
    if rec["verdict"] not in UNDECIDED:
        return f"decision ({rec['verdict']}): {rec['statement']}"
    if rec["verdict"] == "unconfirmed":
        hint = "a confirm stage ([confirm] n_candidates >= 1, or --confirm N)"
    else:
        hint = (f"more seeds (raise [confirm] max_seeds, now "
                f"{report['selection']['selection']['max_seeds']}, and run the same "
                "command again: the race goes on from the runs it has)")
    return f"no decision yet: {rec['statement']} What could decide it: {hint}."


def _answer_lines(report: dict[str, Any]) -> list[str]:
    """The details under the decision: the model's guess, the confirm runs, the set as
    good as the best."""
    arg = report.get("model_argmax") or report["recommendation"]
    vp = arg["viewpoint"]
    lines = [f"model's best guess (posterior-mean argmax, before confirmation): "
             f"theta={vp['theta']:.1f} phi={vp['phi']:.1f} radius={vp['radius']:g} "
             f"(posterior mean {arg['posterior_mean']:.3f} +/- {arg['posterior_sd']:.3f})"]
    if any(c.get("confirm") for c in report["candidates"]):
        lines.append("confirmation:")
        lines += ["  " + _confirm_line(c) for c in report["candidates"]]
        base = report.get("baseline")
        if base and base.get("confirm"):
            iv = base["confirm"]["interval"]
            lines.append(f"  {base['label']} (baseline): mean {iv['estimate']:.3f} "
                         f"[{iv['low']:.3f}, {iv['high']:.3f}] over "
                         f"{len(base['confirm']['scores'])} seeds")
    mcb = report.get("as_good_as_best")
    if mcb:
        names = ", ".join(f"{m['label']} (theta={m['viewpoint']['theta']:.1f} "
                          f"phi={m['viewpoint']['phi']:.1f})" for m in mcb["members"])
        lines.append(f"as good as the best ({mcb['method']}): {names}")
    return lines


def _confirm_line(cand: dict[str, Any]) -> str:
    conf = cand.get("confirm")
    vp = cand["viewpoint"]
    head = f"{cand['label']}: theta={vp['theta']:.1f} phi={vp['phi']:.1f}"
    if not conf:
        return head
    iv = conf["interval"]
    text = (f"{head} mean {iv['estimate']:.3f} [{iv['low']:.3f}, {iv['high']:.3f}] "
            f"over {len(conf['scores'])} seeds")
    comp = conf.get("comparison") or {}
    if "p_value" in comp:
        diff = comp["difference"]
        text += (f"; vs {comp['b']}: {diff['estimate']:+.3f} [{diff['low']:+.3f}, "
                 f"{diff['high']:+.3f}], {comp['test']} p={comp['p_value']:.3g}")
    elif comp:
        text += f"; {comp.get('note') or comp.get('error')}"
    return text


def run(args: argparse.Namespace) -> int:
    config = load_study(args.study_file, overrides(args))
    config.run_spec().resolve()  # fail fast, before Optuna is even imported
    from vpopt.study.run import run_study  # heavy imports only once the file is valid
    from vpopt.study.trials import StudyError

    try:
        result = run_study(config, progress=not args.no_progress)
    except StudyError as exc:
        print(f"vpopt study: error: {exc}", file=sys.stderr)
        return 1
    print(_summary(result))
    return 0
