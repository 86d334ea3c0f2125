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

Cells live under their CPU (``<cpu>``: ``cpu_folder``, its model name and kernels) and
every table reads one CPU's cells: a world model's numbers are not portable across CPUs
(the same seed's VAE trains to other weights under another CPU's kernels), so the
split's contrasts, which share a
world model's rollouts or VAE, and a price, whose seconds must be measured side by side,
are only valid within one CPU. Tables for another CPU's cells: ``--cpu <folder>``.

    python -P benchmarks/bench_world_noise.py --split                     # 40 world models
    python -P benchmarks/bench_world_noise.py --budgets standard,decision --seeds 3
    python -P benchmarks/bench_world_noise.py --split --budgets standard,decision --report-only
    python -P benchmarks/bench_world_noise.py --budgets standard,decision-probe6 --seeds 3 \\
        --derive decision-probe6=decision-probe --report-only --cpu amd-epyc
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from vpopt.experiment.files import seed_list
from vpopt.experiment.runner import cpu_model
from vpopt.objective import noise_split as ns
from vpopt.objective.budget import Budget, get_budget
from vpopt.objective.vae_attempts import probe_verdict

sys.path.insert(0, str(Path(__file__).resolve().parent))
import world_noise_tables as tables  # noqa: E402
from world_noise_tables import ALL_VIEWS, RETIMED, cell_path, finished, numbers  # noqa: E402

ROOT = Path(__file__).resolve().parent / "fidelity-results" / "world-noise"


#: the bf16 unit each committed folder's cells were measured with: a CPU of the same model
#: name with another unit (a Xeon without AMX) trains and encodes in other kernels, at
#: other seconds, so it gets a folder of its own
FOLDER_BF16_UNITS = {"intel-xeon-processor": "amx_bf16", "amd-epyc": "avx512_bf16"}


def cpu_folder(model: str, capability: str = "AVX512", bf16: str = "avx512_bf16") -> str:
    """A CPU's folder name: ``AMD EPYC`` -> ``amd-epyc``; a CPU of the same model name
    with narrower kernels gets its own (``AMD EPYC``, ``AVX2`` -> ``amd-epyc-avx2``; AVX-512
    without native bf16 -> ``-nobf16``; another bf16 unit than the folder's cells were
    measured with, ``FOLDER_BF16_UNITS`` -> ``-avx512-bf16``, ``-amx-bf16``). ``bf16``:
    ``compute.cpu_bf16_unit()``. Their VAEs train in other kernels and encode in fp32
    or other bf16 kernels, at other seconds, so their cells must not mix."""
    name = re.sub(r"[^a-z0-9]+", "-", re.sub(r"\((r|tm)\)", "", model.lower())).strip("-")
    if capability.upper() != "AVX512":
        return f"{name}-{capability.lower()}"
    if not bf16:
        return f"{name}-nobf16"
    if FOLDER_BF16_UNITS.get(name, bf16) != bf16:
        return f"{name}-{bf16.replace('_', '-')}"
    return name


def this_cpu_folder() -> str:
    """This machine's folder (``cpu_folder`` of its model, torch's kernels, bf16 unit)."""
    import torch

    from vpopt.worldmodel.compute import cpu_bf16_unit

    return cpu_folder(cpu_model(), torch.backends.cpu.get_cpu_capability(), cpu_bf16_unit())


#: the sweep's candidate world models: ``standard`` with these fields changed (its
#: controller unchanged); a preset's name works too. The ``decision`` preset is the
#: candidate ``decision-probe6`` with the miss judged against the pixels
#: (``probe_reference``); its earlier definitions keep their cells under their own
#: labels: ``decision-ramp`` (a batch ramp to 128 at lr 3e-3 from epoch 3, Xeon),
#: ``decision-noprobe`` (8 epochs on the fast kernels, no probe rule: the EPYC's cells
#: that were the folder ``decision``) and ``decision-probe6`` (the absolute threshold:
#: the Xeon's cells that were the folder ``decision``).
CANDIDATES: dict[str, dict] = {
    "decision-ramp": {"vae_epochs": 8, "vae_kernels": "fast", "vae_ramp_epoch": 3},
    "decision-noprobe": {"vae_epochs": 8, "vae_kernels": "fast"},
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
def budget_for(label: str) -> Budget:
    """A preset by name, or a candidate of ``CANDIDATES``."""
    if label in CANDIDATES:
        return get_budget("standard", **CANDIDATES[label])
    try:
        return get_budget(label)
    except ValueError:
        raise SystemExit(f"unknown budget {label!r}; allowed: presets and the candidates "
                         f"{', '.join(CANDIDATES) or '(none)'}") from None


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
              **miss_readings(result.controller.get("vae_probe_misses", [])),
              "compute": result.compute, "cpu": cpu_model(),
              "when": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1))


def miss_readings(misses: list[dict]) -> dict:
    """A cell's probe misses as ``derive_cells`` reads them: how many, each one's target
    accuracy, and the frames' pixel accuracy where the budget's pixel reference read it."""
    pixels = [m["pixel_corner_accuracy"] for m in misses if "pixel_corner_accuracy" in m]
    return {"probe_misses": len(misses),
            "miss_accuracies": [m["corner_accuracy"] for m in misses],
            **({"pixel_accuracy": pixels[0]} if pixels else {})}


def same_attempts(rec: dict, target: Budget, origin: Budget) -> bool:
    """Would ``target`` have trained the attempts ``origin`` trained for this cell? Yes
    when their references agree; else when every recorded miss is a miss under
    ``target`` too and the attempt that passed passes it (it passed ``origin``'s check
    outright when ``origin`` reads no pixels). The pixel accuracy comes from the cell
    (``pixel_accuracy``) or its hand check (``pixel_check``); unknown means no."""
    if target.probe_reference == origin.probe_reference:
        return True
    check = rec.get("pixel_check", {})
    pixels = rec.get("pixel_accuracy", check.get("pixel_corner_accuracy"))
    misses = rec.get("miss_accuracies", [check["missed_corner_accuracy"]] if check else [])
    if len(misses) != rec.get("probe_misses", 0) or origin.probe_reference != "none":
        return False  # a miss unread, or a pass below the threshold that target may refuse
    return all(probe_verdict(a, target, pixels) is False for a in misses)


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
        if key not in seen and not finished(cell_path(args.folder, *key), budget):
            seen.add(key)
            out.append((label, budget, view, node))
    return out


def run_cells(args: argparse.Namespace) -> None:
    from joblib import Parallel, delayed

    seeds = seed_list(0, max(args.seeds, 3))
    todo = todo_cells(args)
    tqdm.write(f"world-noise: {len(todo)} world models to train")
    with tqdm(total=len(todo), desc="world models", unit="wm") as bar:
        for _ in Parallel(n_jobs=args.n_jobs, return_as="generator_unordered")(
                delayed(run_cell)(b, cell_path(args.folder, label, v[0], ns.node_label(n)), v, n,
                                  seeds, args.runs_dir)
                for label, b, v, n in todo):
            bar.update(1)


def derive_cells(folder: Path, label: str, source: str) -> int:
    """Write ``label``'s cells that are ``source``'s computation bit for bit; how many.

    A cell qualifies when the two budgets differ only in ``vae_attempts`` and
    ``probe_reference`` and the source's world model ended at an attempt that passed (its
    failed attempts, collapses plus probe misses, fewer than both budgets' limits) and
    each attempt's verdict is the same under both (``same_attempts``): the attempts limit
    is read only when an attempt fails, and the pixel reference only below
    ``probe_min_accuracy``, so both budgets trained the same VAEs (measured:
    ``decision-probe6``'s `steep` s0 and s1, computed, equal ``decision-probe``'s to the
    bit). A derived cell
    names its source (``derived_from``) and keeps its seconds and time; a cell whose
    source exhausted its attempts is left to compute."""
    target, origin = budget_for(label), budget_for(source)
    mine, theirs = numbers(target.to_dict()), numbers(origin.to_dict())
    differ = {k for k in mine.keys() | theirs.keys() if mine.get(k) != theirs.get(k)}
    if not differ <= {"vae_attempts", "probe_reference"}:
        raise SystemExit(f"--derive {label}={source}: {label!r} differs from it in "
                         f"{sorted(differ)}, not only in vae_attempts and probe_reference; "
                         "nothing derived")
    limit = min(target.vae_attempts, origin.vae_attempts)
    written = 0
    for path in sorted((folder / source).glob("*.json")):
        rec = json.loads(path.read_text())
        out = folder / label / path.name
        if out.exists() or "variant" in rec and rec["variant"] \
                or rec["collapses"] + rec.get("probe_misses", 0) >= limit \
                or not same_attempts(rec, target, origin):
            continue
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({**rec, "budget": target.to_dict(),
                                   "derived_from": f"{source}/{path.name}"}, indent=1))
        written += 1
    return written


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
    ap.add_argument("--derive", default="", metavar="LABEL=SOURCE",
                    help="before computing, take LABEL's cells that are SOURCE's "
                         "computation bit for bit (budgets differing only in vae_attempts; "
                         "derive_cells)")
    args = ap.parse_args(argv)
    here = this_cpu_folder()
    if args.cpu not in (None, here) and not args.report_only:
        raise SystemExit(f"--cpu {args.cpu!r} is another CPU than this machine's ({here!r}): "
                         "its cells can only be read (--report-only)")
    args.folder = folder = ROOT / (args.cpu or here)
    args.budgets = [b for b in args.budgets.split(",") if b]
    args.views = [v for v in args.views.split(",") if v]
    known = [v[0] for v in ALL_VIEWS]
    if any(v not in known for v in args.views):
        raise SystemExit(f"unknown views {args.views}; allowed: {', '.join(known)}")
    if args.derive:
        label, sep, source = args.derive.partition("=")
        if not (sep and label and source):
            raise SystemExit(f"--derive {args.derive!r}: expected LABEL=SOURCE, e.g. "
                             "decision-probe6=decision-probe")
        n = derive_cells(folder, label, source)
        tqdm.write(f"world-noise: {n} {label} cells derived from {source}'s")
    if not args.report_only:
        run_cells(args)
    rng = np.random.default_rng(0)
    text, result = "", {}
    if args.split:
        part, result["split"] = tables.split_table(folder, rng)
        text += part + "\n"
    if args.budgets:
        part, result["budgets"] = tables.budget_rows(folder, args.budgets, args.seeds, rng)
        text += part
        part, result["icc"] = tables.icc_rows(folder, args.budgets, args.seeds)
        text += "\n" + part
    # every label's cells, probes of a view or two included
    labels = list(dict.fromkeys(["standard"] * args.split + args.budgets
                                + sorted(p.name for p in folder.iterdir() if p.is_dir())))
    text += "\n" + tables.cells_table(folder, labels)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.md").write_text(text)
    (folder / "summary.json").write_text(json.dumps(result, indent=1, default=float))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
