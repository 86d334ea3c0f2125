"""Where a report's numbers came from: budget, seeds, machine and package versions.

Every plot and table of a report states its :class:`Provenance` (``footer`` for plots,
``lines`` for documents). Sources, best first:

1. ``grid.json`` (written by ``vpopt grid``): the budget, the seed list, the machine the
   runs were made on and the versions from the runs' ``RunResult.versions``;
2. ``best.json`` (written by ``vpopt study``): its ``provenance`` (budget, seeds, the
   machine description of the finalising process, the same ``machine_info`` a grid
   records, and every worker host of a distributed study; versions);
3. ``runs.csv`` alone: budget names, seeds and worker hosts from its columns, versions
   from a run's ``result.json`` when its ``run_dir`` is readable, else this machine's
   ``package_versions()`` (and the source says so).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from vpopt.objective.cache import load_json
from vpopt.objective.result import package_versions

#: Packages named in a footer (the full dict goes into the documents).
KEY_PACKAGES = ("vpopt", "torch", "pybullet", "cma", "numpy", "optuna", "python")


@dataclass(frozen=True)
class Provenance:
    """The budget, seeds, machine and versions behind a report (see module docstring)."""

    budget: str
    budget_detail: dict[str, Any] = field(default_factory=dict)
    seeds: tuple[int, ...] = ()
    seeds_per_viewpoint: str = ""
    machine: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    source: str = ""
    #: ``"cpu/bf16" -> runs``: what the runs were computed with (empty: not recorded)
    compute: dict[str, int] = field(default_factory=dict)
    #: what the runs cost when computed (:func:`compute_spent`; empty: not recorded)
    spent: dict[str, Any] = field(default_factory=dict)

    def budget_text(self) -> str:
        """``"quick (40 generations, popsize 8, reward every 5)"`` or just the name."""
        b = self.budget_detail
        if not b:
            return self.budget
        return (f"{self.budget} ({b.get('generations')} generations, popsize "
                f"{b.get('popsize')}, reward logged every {b.get('eval_every')}, "
                f"{b.get('rollouts')} rollouts, VAE {b.get('vae_epochs')} / MDN-RNN "
                f"{b.get('mdrnn_epochs')} epochs)")

    def seeds_text(self) -> str:
        shown = ", ".join(str(s) for s in self.seeds[:8])
        more = f", ... ({len(self.seeds)} in all)" if len(self.seeds) > 8 else ""
        listed = f"seeds {shown}{more}" if shown else "seeds unknown"
        if not self.seeds_per_viewpoint:
            return listed
        return f"{self.seeds_per_viewpoint} per viewpoint ({listed})"

    def machine_text(self) -> str:
        m = self.machine
        if not m:
            return "machine unknown"
        cpus = m.get("cpu_count")
        model = f"{m['cpu']}, " if m.get("cpu") else ""
        text = (f"{m.get('node', '?')} ({model}{m.get('machine', '?')}, "
                f"{cpus if cpus else '?'} CPUs{', ' + m['system'] if m.get('system') else ''})")
        if len(self.compute) > 1:  # the recorded machine is only the one that wrote the file
            text += f" and machines with other numerics ({', '.join(self.compute)})"
        return text

    def compute_text(self) -> str:
        """``"cpu/bf16 (36 runs)"``; several entries say the numerics are mixed."""
        parts = [f"{k} ({n} run{'s' if n != 1 else ''})" for k, n in self.compute.items()]
        if len(parts) > 1:
            return (", ".join(parts) + ": runs computed on machines with different "
                    "numerics (a resumed study reuses finished runs from any machine)")
        return ", ".join(parts)

    def spent_text(self) -> str:
        """How long the runs took when computed: ``"3.21 h of compute (88 runs ...)"``."""
        sp = self.spent
        by = sp.get("stages") or {}
        split = ", ".join(f"{st} {v['runs']} runs {_duration(v['s'])}" for st, v in by.items())
        parts = [f"{sp['runs']} runs {_duration(sp['runs_s'])}" + (f" ({split})" if by else "")]
        if sp.get("screen"):
            parts.append(f"a screen of {sp['screen']} runs {_duration(sp['screen_s'])}")
        return (f"{_duration(sp['total_s'])} of compute ({', '.join(parts)}; each run once, "
                "the seconds it cost when computed, runs read from the cache included"
                + (f"; {sp['total_s']:.0f} s)" if sp["total_s"] >= 120 else ")"))

    def versions_text(self) -> str:
        return ", ".join(f"{k} {self.versions[k]}" for k in KEY_PACKAGES if k in self.versions)

    def stamp(self) -> str:
        """One short line for under a table: budget, seeds per viewpoint, machine."""
        per = f"{self.seeds_per_viewpoint} seeds per viewpoint" if self.seeds_per_viewpoint \
            else f"{len(self.seeds)} seeds"
        return f"Budget {self.budget}; {per}; {self.machine_text()}."

    def footer(self, width: int = 150) -> str:
        """Two or three short lines for the bottom of a plot."""
        compute = f" | compute {', '.join(self.compute)}" if self.compute else ""
        text = (f"budget {self.budget} | {self.seeds_text()} | {self.machine_text()}"
                f"{compute} | {self.versions_text()}")
        return "\n".join(textwrap.wrap(text, width))

    def lines(self) -> list[tuple[str, str]]:
        """``(label, text)`` pairs for a document's provenance section."""
        compute = [("compute", self.compute_text())] if self.compute else []
        spent = [("compute time", self.spent_text())] if self.spent else []
        return [("budget", self.budget_text()), ("seeds", self.seeds_text()),
                ("machine", self.machine_text()), *compute, *spent,
                ("versions", self.versions_text()), ("source", self.source)]

    def to_dict(self) -> dict[str, Any]:
        return {"budget": self.budget, "budget_detail": self.budget_detail,
                "seeds": list(self.seeds), "seeds_per_viewpoint": self.seeds_per_viewpoint,
                "machine": self.machine, "versions": self.versions, "source": self.source,
                **({"compute": self.compute} if self.compute else {}),
                **({"spent": self.spent} if self.spent else {})}


def _duration(seconds: float) -> str:
    """``"42 s"``, ``"12.5 min"`` or ``"3.21 h"``."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.1f} min" if seconds < 7200 else f"{seconds / 3600:.2f} h"


def compute_spent(runs: pd.DataFrame) -> dict[str, Any]:
    """What a study's runs cost, from ``runs.csv``'s ``compute_s`` over its distinct runs
    (a run listed by the search and the confirm stage counts once, by ``cache_key``),
    the screen's rows (``stage = "screen"``) apart. ``{}`` for a runs table from before
    ``compute_s`` existed. A study with more than one stage of runs also gets
    ``stages``: ``{stage: {"runs", "s"}}`` in the table's order, a run listed twice
    counted in its first row's stage (the search's, when the confirm stage reused it):
    where the compute went, e.g. the search against the confirm race."""
    if "compute_s" not in runs.columns:
        return {}
    distinct = runs.drop_duplicates("cache_key") if "cache_key" in runs.columns else runs
    is_screen = (distinct["stage"] == "screen" if "stage" in distinct.columns
                 else pd.Series(False, index=distinct.index))
    seconds = distinct["compute_s"].astype(float).fillna(0.0)
    out: dict[str, Any] = {"runs": int((~is_screen).sum()),
                           "runs_s": float(seconds[~is_screen].sum())}
    if is_screen.any():
        out.update(screen=int(is_screen.sum()), screen_s=float(seconds[is_screen].sum()))
    out["total_s"] = out["runs_s"] + out.get("screen_s", 0.0)
    if "stage" in distinct.columns:
        stages = distinct["stage"][~is_screen].astype(str)
        if stages.nunique() > 1:
            out["stages"] = {st: {"runs": int((stages == st).sum()),
                                  "s": float(seconds[~is_screen][stages == st].sum())}
                             for st in dict.fromkeys(stages)}
    return out


def _compute(runs: pd.DataFrame) -> dict[str, int]:
    """Runs per compute label, most first (``{}`` for a runs table without the column)."""
    if "compute" not in runs.columns:
        return {}
    labels = runs["compute"].astype("string").fillna("")
    counts = labels[labels != ""].value_counts()
    return {str(k): int(v) for k, v in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))}


def _per_viewpoint(runs: pd.DataFrame) -> str:
    if runs.empty:
        return ""
    counts = runs.groupby(["theta", "phi"])["seed"].nunique()
    lo, hi = int(counts.min()), int(counts.max())
    return str(lo) if lo == hi else f"{lo} to {hi}"


def _run_versions(runs: pd.DataFrame) -> dict[str, str] | None:
    """Versions from the first readable run directory's ``result.json``."""
    for run_dir in runs.get("run_dir", pd.Series(dtype=str)).dropna().astype(str)[:20]:
        try:  # a stage file: digest header, then JSON (vpopt.objective.cache)
            versions = (load_json(Path(run_dir) / "result.json") or {}).get("versions")
        except (OSError, ValueError):
            continue
        if versions:
            return dict(versions)
    return None


def _hosts(runs: pd.DataFrame) -> str:
    hosts = sorted({str(w).rsplit(":", 1)[0] for w in runs.get("worker", []) if str(w)
                    and str(w) != "nan"})
    return ", ".join(hosts)


def from_grid(meta: dict[str, Any], runs: pd.DataFrame) -> Provenance:
    budget = meta.get("budget") or {}
    return Provenance(
        budget=str(budget.get("name", "?")), budget_detail=budget,
        seeds=tuple(int(s) for s in meta.get("seeds") or ()),
        seeds_per_viewpoint=_per_viewpoint(runs), machine=meta.get("machine") or {},
        versions=meta.get("versions") or {}, source="grid.json (written by vpopt grid)",
        compute=_compute(runs))


def from_study(best: dict[str, Any], runs: pd.DataFrame) -> Provenance:
    prov = best.get("provenance") or {}
    budget = prov.get("budget") or {}
    versions = _run_versions(runs) or prov.get("versions") or {}
    worker = prov.get("worker") or {}
    machine = dict(prov.get("machine") or {  # best.json from before studies recorded it
        "node": worker.get("host") or _hosts(runs), "machine": versions.get("machine", "?"),
        "cpu_count": None})
    hosts = _hosts(runs)
    if "," in hosts:  # a distributed study: name every worker host
        machine["node"] = f"{machine.get('node', '?')}; workers {hosts}"
    return Provenance(
        budget=str(budget.get("name", "?")), budget_detail=budget,
        seeds=tuple(int(s) for s in prov.get("seeds") or ()),
        seeds_per_viewpoint=_per_viewpoint(runs), machine=machine, versions=versions,
        source="best.json (written by vpopt study)", compute=_compute(runs),
        spent=compute_spent(runs))


def from_runs(runs: pd.DataFrame) -> Provenance:
    """Provenance from the runs table alone (no grid.json or best.json)."""
    budgets = sorted({str(b) for b in runs.get("budget", pd.Series(dtype=str)).dropna()})
    versions = _run_versions(runs)
    source = "runs.csv"
    if versions is None:
        versions = package_versions()
        source += "; versions are the reporting machine's (no run's result.json was readable)"
    seeds = sorted({int(s) for s in runs["seed"].dropna()}) if "seed" in runs else []
    machine = {"node": _hosts(runs) or "?", "machine": versions.get("machine", "?"),
               "cpu_count": None}
    return Provenance(budget=", ".join(budgets) or "?", seeds=tuple(seeds),
                      seeds_per_viewpoint=_per_viewpoint(runs), machine=machine,
                      versions=versions, source=source, compute=_compute(runs))
