"""A study's select-rule race in the report: who ran how many seeds, and who was dropped.

Read from ``best.json``'s ``selection`` (written by ``vpopt.decision.race``): one row per
contestant with its seeds, mean and interval, and when it was eliminated; the section
says the rule, δ and where δ came from, and the seeds the race cost. A study decided by
``rule = "fixed"`` has no ``selection`` and the report shows nothing of this.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from vpopt.report import tables as T

SELECTION_COLUMNS = ["label", "key", "theta", "phi", "radius", "n_seeds", "mean",
                     "eliminated_after_seeds", "survivor", "seeds"]


def selection_frame(best: dict[str, Any] | None) -> pd.DataFrame:
    """One row per contestant (``SELECTION_COLUMNS``); empty without a race."""
    sel = (best or {}).get("selection")
    if not sel:
        return pd.DataFrame(columns=SELECTION_COLUMNS)
    rows = [{"label": c["label"], "key": c["key"], **c["viewpoint"], "n_seeds": c["n_seeds"],
             "mean": c["mean"], "eliminated_after_seeds": c["eliminated_after_seeds"],
             "survivor": c["survivor"], "seeds": ",".join(str(s) for s in c["seeds"])}
            for c in sel["contestants"]]
    return pd.DataFrame(rows, columns=SELECTION_COLUMNS)


def delta_text(sel: dict[str, Any]) -> str:
    if sel.get("delta_normalised") is not None:
        return (f"δ = {sel['delta']:.3f} reward units ({sel['delta_normalised']:g} of the "
                f"image-blind {sel['blind']:.2f} to oracle {sel['oracle']:.2f} range)")
    return f"δ = {sel['delta']:.3f} reward units (set in the study file)"


def selection_table(best: dict[str, Any] | None) -> T.Table | None:
    """The race as a report table, or ``None`` without one."""
    frame = selection_frame(best)
    if frame.empty:
        return None
    sel = best["selection"]
    rows = []
    for r in frame.to_dict(orient="records"):
        fate = ("in the final set" if r["survivor"] else
                f"eliminated after {int(r['eliminated_after_seeds'])} seeds")
        rows.append([T._c(r["label"]), T._c(f"θ={r['theta']:.1f}° φ={r['phi']:.1f}°"),
                     T._c(str(r["n_seeds"])), T._c(T.num(r["mean"])), T._c(fate)])
    s = sel["selection"]
    return T.Table(
        ["contestant", "viewpoint", "seeds", "mean score", "fate"], rows,
        caption=(f"Confirm stage, select rule: {sel['procedure']}, {delta_text(sel)}, "
                 f"alpha {s['alpha']:g}, first stage {s['n0']} seeds, at most "
                 f"{s['max_seeds']}; {sel['seeds_run']} runs in all{_ahead(sel)}"),
        align="llrrl")


def _ahead(sel: dict[str, Any]) -> str:
    n = int(sel.get("seeds_run_ahead") or 0)
    return (f", and {n} run ahead on an otherwise idle process that no decision used"
            if n else "")


def equivalence_text(best_set: dict[str, Any] | None) -> str | None:
    """Which as-good-as-best members are also equivalent to the recommendation within δ."""
    members = (best_set or {}).get("members") or []
    tested = [m for m in members if m.get("equivalent_to_recommendation")]
    if not tested:
        return None
    yes = [m["key"] for m in tested if m["equivalent_to_recommendation"].get("equivalent")]
    no = [m["key"] for m in tested if not m["equivalent_to_recommendation"].get("equivalent")]
    margin = tested[0]["equivalent_to_recommendation"].get("margin")
    parts = [f"Equivalent to the recommendation within δ = {margin:.3f} (TOST, paired): "
             f"{', '.join(yes) if yes else 'none'}"]
    if no:
        parts.append(f"not shown equivalent: {', '.join(no)}")
    return "; ".join(parts) + "."
