"""``vpopt evaluate``: score one viewpoint for one seed at one budget, with progress bars."""

from __future__ import annotations

import argparse
import dataclasses
import json

from vpopt.config import field_help
from vpopt.objective.base import RunSpec
from vpopt.objective.budget import PRESETS, Budget, get_budget
from vpopt.scene.config import SceneConfig
from vpopt.scene.viewpoint import DEFAULT_RADIUS, Viewpoint


def parse_overrides(items: list[str], cls: type) -> dict:
    """``["generations=20", "vae_lr=1e-3"]`` -> typed values for ``cls``'s fields."""
    types = {f.name: f.type for f in dataclasses.fields(cls)}
    out = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ValueError(f"override {item!r} must look like key=value")
        if key not in types:
            raise ValueError(f"unknown {cls.__name__} field {key!r}; allowed: "
                             f"{', '.join(sorted(types))}")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw  # a plain string; the dataclass check rejects it if it must not be
    return out


def cli_scene(path: str | None, visual_detail: str | None) -> SceneConfig:
    """The scene of ``--scene`` (validated) with ``--visual-detail`` over it."""
    if path is None:
        scene = SceneConfig()
    else:
        from vpopt.scene.files import load_scene

        scene = load_scene(path)
    if visual_detail is not None:
        scene = dataclasses.replace(scene, visual_detail=visual_detail)
    return scene


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--theta", type=float, required=True, help="pan, degrees (periodic)")
    parser.add_argument("--phi", type=float, required=True, help="tilt, degrees in (0, 90]")
    parser.add_argument("--radius", type=float, default=DEFAULT_RADIUS, help="camera distance, m")
    parser.add_argument("--seed", type=int, default=0, help="run seed (default %(default)s)")
    parser.add_argument("--budget", default="quick", choices=sorted(PRESETS),
                        help="budget preset (default %(default)s)")
    budget_fields = "; ".join(f"{k}: {v}" for k, v in field_help(Budget).items() if k != "name")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help=f"override a budget field (repeatable). Fields: {budget_fields}")
    parser.add_argument("--scene", default=None, metavar="FILE",
                        help="scene file (scenes/NAME.toml) or a shipped scene's name "
                             "(paper, shelf, occluded, panda); default: the paper's scene")
    parser.add_argument("--visual-detail", default=None, choices=("stock", "simplified"),
                        help="override the scene's visual detail (default: simplified)")
    parser.add_argument("--runs-dir", default="runs", help="run cache folder (default %(default)s)")
    parser.add_argument("--json", action="store_true", help="print the whole RunResult as JSON")


def run(args: argparse.Namespace) -> int:
    from vpopt.objective.pipeline import WORLD_MODEL

    viewpoint = Viewpoint(args.theta, args.phi, args.radius)
    budget = get_budget(args.budget, **parse_overrides(args.set, Budget))
    scene = cli_scene(args.scene, args.visual_detail)
    spec = RunSpec(objective=WORLD_MODEL.name, budget=budget, scene=scene,
                   runs_dir=args.runs_dir)
    result = WORLD_MODEL.evaluate(spec, viewpoint, args.seed, progress=not args.json)
    if args.json:
        print(result.to_json())
        return 0
    norm = "n/a" if result.normalised_score is None else f"{result.normalised_score:.3f}"
    refs = result.references
    print(f"{viewpoint.label()} seed={args.seed} budget={budget.name}: "
          f"score {result.score:.3f} (normalised {norm}; blind {refs['blind']:.2f}, "
          f"oracle {refs['oracle']:.2f}){' [cached]' if result.cached else ''}")
    if result.status == "collapsed":
        print(f"every VAE attempt collapsed ({len(result.controller['vae_collapses'])}): the "
              "run is kept and scored as image-blind")
    else:
        probe = result.probe
        read = (f"target position probe R^2 {probe['target_r2']:.2f} (RMSE "
                f"{probe['target_rmse']:.3f} m)" if "target_r2" in probe else
                f"target probe accuracy {probe['corner_accuracy']:.2f} "
                f"(chance {probe['chance']:.2f})")
        print(f"{read}; run dir {result.run_dir}")
    for line in controller_lines(result.controller):
        print(line)
    return 0


def controller_lines(record: dict) -> list[str]:
    """How the controller trained, in words (the dream's checks, the throughput)."""
    lines = []
    init = record.get("init") or {}
    if init.get("kind") == "reward_model" and "gain" in init:
        tried = ", ".join(f"k={k:g}: {t:.2f}" for k, t in zip(init["gains"], init["totals"],
                                                             strict=True))
        lines.append(f"start: the reward model's controller at gain {init['gain']:g} "
                     f"(real totals {tried})")
    if record.get("frames"):
        lines.append(f"controller: {record['training']} training, {record['frames']} scene "
                     f"frames at {record['frames_per_s']:.0f}/s")
    if record.get("agent_steps"):
        lines.append(f"dream: {record['agent_steps']} agent-steps at "
                     f"{record.get('agent_steps_per_s', 0):.0f}/s")
    checks = record.get("dream_checks") or []
    if checks:
        rhos = ", ".join(f"g{g}: {'n/a' if r is None else f'{r:.2f}'}" for g, r in checks)
        lines.append(f"dream vs scene ranking (Spearman) {rhos}")
        switched = record.get("dream_switched_at")
        lines.append("the dream kept ranking candidates; it trained to the end" if switched
                     is None else f"the ranking fell below dream_min_spearman at generation "
                     f"{switched}: the remaining generations trained in the scene")
    return lines
