"""Which viewpoints a report's runs cannot tell from the best, and the Result's wording.

:func:`best_set` is the multiple comparison with the best of
:func:`vpopt.decision.decide.as_good_as_best`: a study's comes from its ``best.json``
(computed on the confirm runs); a grid's is computed here from its runs, paired by seed
on the seeds every rated viewpoint shares (the unpaired default test of
``vpopt.stats`` when fewer than two are shared), with the report's seeded Generator.
:func:`grid_verdict` says, from the grid family of pairwise comparisons, whether the
grid told any two viewpoints apart and which differences its seeds could have detected.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from vpopt import stats
from vpopt.decision.decide import as_good_as_best
from vpopt.report.data import shared_seeds


def best_set(data: Any, runs: pd.DataFrame, viewpoints: pd.DataFrame, alpha: float,
             rng: np.random.Generator | None = None) -> dict[str, Any] | None:
    """``{"members": [{"key", "theta", "phi"}...], "method", "alpha", ...}`` or None."""
    stored = (data.best or {}).get("as_good_as_best") if data.kind == "study" else None
    if stored:
        members = [{"key": m["label"], "theta": float(m["viewpoint"]["theta"]) % 360.0,
                    "phi": float(m["viewpoint"]["phi"]),
                    **({"equivalent_to_recommendation": m["equivalent_to_recommendation"]}
                       if "equivalent_to_recommendation" in m else {})}
                   for m in stored["members"]]
        return {**stored, "members": members, "source": "confirm runs (best.json)"}
    rated = viewpoints[viewpoints["n"] >= 2]
    if len(rated) < 2 or runs.empty:
        return None
    groups = {k: g for k, g in runs[runs["key"].isin(set(rated["key"]))].groupby("key")}
    common = sorted(shared_seeds(runs, groups))
    paired = len(common) >= 2
    scores = {k: (g.set_index("seed").loc[common, "score"] if paired else g["score"])
              .to_numpy(float).tolist() for k, g in groups.items()}
    test = stats.DEFAULT_PAIRED_TEST if paired else stats.DEFAULT_TEST
    out = as_good_as_best(scores, common, alpha=alpha, test=test,
                          rng=np.random.default_rng(0) if rng is None else rng)
    where = rated.set_index("key")
    out["members"] = [{"key": k, "theta": float(where.loc[k, "theta"]),
                       "phi": float(where.loc[k, "phi"])} for k in out["members"]]
    out["source"] = f"{'paired' if paired else 'unpaired'} runs of the report"
    return out


def grid_verdict(comparisons: pd.DataFrame) -> dict[str, Any] | None:
    """``{"n", "significant", "mdd_low", "mdd_high", "alpha"}`` of the grid family."""
    if comparisons.empty or "family" not in comparisons:
        return None
    grid = comparisons[comparisons["family"] == "grid"]
    if grid.empty:
        return None
    mdd = pd.to_numeric(grid["min_detectable_difference"], errors="coerce").dropna()
    return {"n": len(grid), "significant": int(grid["significant"].astype(bool).sum()),
            "mdd_low": float(mdd.min()) if len(mdd) else float("nan"),
            "mdd_high": float(mdd.max()) if len(mdd) else float("nan"),
            "alpha": float(grid["alpha"].iloc[0]) if "alpha" in grid else 0.05}


def members_text(best: dict[str, Any]) -> str:
    names = ", ".join(m["key"] if m["key"].startswith("theta=") else
                      f"{m['key']} (θ={m['theta']:.1f}° φ={m['phi']:.1f}°)"
                      for m in best["members"])
    return (f"As good as the best ({best['method']}; from the {best['source']}): "
            f"{names}.")
