"""The report's tables as plain data, and their markdown, HTML and LaTeX renderings.

A :class:`Table` is headers plus rows of :class:`Cell` (text and a bold flag: the paper
marks the better tilt of each pan column in bold). Builders turn an
:class:`~vpopt.report.analysis.Analysis` into tables; renderers only format, so every
format shows the same numbers.
"""

from __future__ import annotations

import html
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from vpopt.report.analysis import Analysis
from vpopt.report.paper import PAPER_TABLE3


@dataclass(frozen=True)
class Cell:
    text: str
    bold: bool = False


@dataclass
class Table:
    """``headers`` and ``rows`` (lists of :class:`Cell`), with a caption and a footnote."""

    headers: list[str]
    rows: list[list[Cell]]
    caption: str = ""
    note: str = ""
    align: str = field(default="")  # one of l/r/c per column, for LaTeX
    ours: bool = True  # False for the paper's own table: no budget/seeds/machine stamp


def num(x: Any, digits: int = 3) -> str:
    """``x`` with ``digits`` decimals, ``"-"`` for missing or NaN (a readable minus sign)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "-"
    return "-" if math.isnan(v) else f"{v:.{digits}f}"


def interval(est: Any, low: Any, high: Any, digits: int = 3) -> str:
    if num(low) == "-":
        return num(est, digits)
    return f"{num(est, digits)} [{num(low, digits)}, {num(high, digits)}]"


def _c(text: Any, bold: bool = False) -> Cell:
    return Cell("" if text is None else str(text), bool(bold))


def _cell_text(row: dict[str, Any]) -> str:
    if row["n"] == 0:
        return "not run"
    text = f"{interval(row['estimate'], row.get('low'), row.get('high'))} (n={row['n']}"
    if num(row.get("normalised_estimate")) != "-":
        text += f"; normalised {num(row['normalised_estimate'], 2)}"
    return text + ")"


def methods_text(methods: Any) -> str:
    """The interval methods a table's cells used, most used first: ``"bootstrap-t or t"``."""
    names = Counter(str(m) for m in methods if isinstance(m, str) and m and m != "single run")
    return " or ".join(name for name, _ in names.most_common()) or "no"


def collapsed_text(row: dict[str, Any]) -> str:
    """``"0"`` or ``"1 of 4 (25%)"``: the viewpoint's runs whose VAE collapsed."""
    k, n = int(row.get("collapsed") or 0), int(row["n"])
    return "0" if k == 0 else f"{k} of {n} ({k / n:.0%})"


def table3_ours(a: Analysis) -> Table:
    """Table III laid out as the paper does: pan across, tilt down, the better tilt bold."""
    cells = a.cells.to_dict(orient="records")
    rows = []
    for phi in a.phis:
        line = [_c(f"φ = {phi:g}°")]
        for theta in a.thetas:
            cell = next(c for c in cells if c["phi"] == phi and c["theta"] == theta)
            line.append(_c(_cell_text(cell), cell["best_tilt"]))
        rows.append(line)
    conf = f"{a.spec.confidence:.0%}"
    methods = methods_text(a.cells.get("method", []))
    return Table([""] + [f"θ = {t:g}°" for t in a.thetas], rows,
                 caption=f"Table III (ours): top-25% mean reward per viewpoint, mean over "
                         f"seeds [{conf} {methods} interval] (n runs; normalised score)",
                 note="Bold: the better tilt in each pan column, as in the paper.",
                 align="l" + "c" * len(a.thetas))


def table3_paper() -> Table:
    """The paper's own Table III, its better tilt per pan in bold."""
    rows = []
    for phi in (30.0, 45.0):
        line = [_c(f"φ = {phi:g}°")]
        for theta in (0.0, 45.0, 90.0):
            v = PAPER_TABLE3[(theta, phi)]
            line.append(_c(f"{v:.2f}", v == max(PAPER_TABLE3[(theta, p)] for p in (30.0, 45.0))))
        rows.append(line)
    return Table(["", "θ = 0°", "θ = 45°", "θ = 90°"], rows,
                 caption="Table III (paper): top-25% mean reward, the paper's reward scale",
                 align="lccc", ours=False)


def _ranks(values: list[float]) -> list[str]:
    order = sorted(range(len(values)), key=lambda i: -values[i])
    out = [""] * len(values)
    for r, i in enumerate(order, start=1):
        out[i] = str(r)
    return out


def table3_side_by_side(a: Analysis) -> Table:
    """Each grid viewpoint: ours (interval, n, normalised, rank) beside the paper's value."""
    cells = [c for c in a.cells.to_dict(orient="records")
             if c["n"] >= 1 and c["paper"] is not None and not _nan(c["paper"])]
    ours = _ranks([float(c["estimate"]) for c in cells])
    paper = _ranks([float(c["paper"]) for c in cells])
    rows = [[_c(f"{c.get('label') or ''} θ={c['theta']:g}° φ={c['phi']:g}°"),
             _c(interval(c["estimate"], c.get("low"), c.get("high")), c["best_tilt"]),
             _c(c["n"]), _c(num(c.get("normalised_estimate"), 2)), _c(ours[i]),
             _c(f"{c['paper']:.2f}", c["paper_best_tilt"]), _c(paper[i])]
            for i, c in enumerate(cells)]
    return Table(["viewpoint", "ours: mean [interval]", "n", "normalised", "our rank",
                  "paper", "paper rank"], rows,
                 caption="Ours beside the paper (ranks among the viewpoints listed)",
                 align="lrrrrrr")


def _nan(x: Any) -> bool:
    try:
        return math.isnan(float(x))
    except (TypeError, ValueError):
        return True


def viewpoints_table(a: Analysis, top: int = 15) -> Table:
    rows = []
    for r in a.viewpoints.head(top).to_dict(orient="records"):
        rows.append([_c(r["rank"]), _c(r["key"]), _c(r.get("label") or ""), _c(r["n"]),
                     _c(interval(r["estimate"], r["low"], r["high"])),
                     _c(interval(r["normalised_estimate"], r["normalised_low"],
                                 r["normalised_high"], 2)), _c(r["method"]),
                     _c(collapsed_text(r))])
    more = len(a.viewpoints) - top
    notes = ["Collapsed: runs whose VAE collapsed; they score as image-blind and are "
             "kept in every statistic."]
    if more > 0:
        notes.append(f"{more} more in viewpoints.csv.")
    return Table(["rank", "viewpoint", "paper", "n", "mean score [interval]",
                  "normalised [interval]", "method", "collapsed"], rows,
                 caption=f"Viewpoints by mean score ({a.spec.confidence:.0%} intervals)",
                 note=" ".join(notes), align="rllrrrlr")


def comparisons_table(a: Analysis) -> Table:
    rows = []
    for r in a.comparisons.to_dict(orient="records"):
        sig = r["significant"]
        rows.append([_c(r["question"]),
                     _c(interval(r["difference_estimate"], r["difference_low"],
                                 r["difference_high"])),
                     _c(r["test"]), _c(f"{r['p_value']:.3g}"),
                     _c(f"{r['p_adjusted']:.3g}", sig),
                     _c(interval(r["hedges_g"], r["hedges_g_low"], r["hedges_g_high"], 2)),
                     _c(num(r["prob_improvement"], 2)), _c(num(r["power"], 2)),
                     _c("-" if _nan(r["seeds_needed"]) else int(r["seeds_needed"]))])
    return Table(["comparison (a vs b)", "difference a - b [interval]", "test", "p",
                  f"p ({a.spec.correction})", "Hedges' g [interval]", "P(a > b)", "power",
                  "seeds needed"], rows,
                 caption=f"Pairwise tests, {a.spec.correction}-corrected within each family; "
                         f"bold: corrected p < {a.spec.alpha:g}",
                 note="Seeds needed: per viewpoint, to detect the observed difference with "
                      f"{a.spec.power:.0%} power at alpha/m (see comparisons.csv, power_note).",
                 align="lrlrrrrrr")


def _yes(value: Any) -> str:
    return "-" if value is None or _nan(value) else ("yes" if bool(value) else "no")


def claims_table(a: Analysis) -> Table:
    rows = [[_c(r["claim"]), _c(r["scope"]), _c(r["paper"]), _c(r["ours"]),
             _c(_yes(r["agrees"])), _c(_yes(r["significant"])), _c(r["verdict"])]
            for r in a.claims.to_dict(orient="records")]
    return Table(["paper's claim", "where", "paper", "ours", "same direction",
                  "significant", "verdict"], rows,
                 caption="Agreement with the paper's Sections III-IV", align="lllllll")


def races_table(a: Analysis) -> Table:
    rows = [[_c(r["race"]), _c(r["paper"]), _c(r["seeds"]), _c(num(r["delta"])),
             _c(r["eliminated"] or "-"), _c(r["verdict"])]
            for r in a.races.to_dict(orient="records")]
    return Table(["race", "paper", "paired seeds", "δ", "eliminated (after seeds)",
                  "ending"], rows, caption="The select rule on each claim's viewpoints",
                 align="llrrll")


# --- renderers -----------------------------------------------------------------------


def to_markdown(t: Table) -> str:
    def cell(c: Cell) -> str:
        text = c.text.replace("|", "\\|")
        return f"**{text}**" if c.bold and text else text

    lines = [f"**{t.caption}**", ""] if t.caption else []
    lines += ["| " + " | ".join(t.headers) + " |",
              "|" + "|".join("---" for _ in t.headers) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in t.rows]
    if t.note:
        lines += ["", f"_{t.note}_"]
    return "\n".join(lines) + "\n"


def to_html(t: Table) -> str:
    def cell(c: Cell, tag: str = "td") -> str:
        text = html.escape(c.text)
        return f"<{tag}>{'<b>' + text + '</b>' if c.bold else text}</{tag}>"

    head = "".join(f"<th>{html.escape(h)}</th>" for h in t.headers)
    body = "".join("<tr>" + "".join(cell(c) for c in row) + "</tr>" for row in t.rows)
    cap = f"<caption>{html.escape(t.caption)}</caption>" if t.caption else ""
    note = f'<p class="note">{html.escape(t.note)}</p>' if t.note else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{note}"


_TEX = {"&": r"\&", "%": r"\%", "#": r"\#", "_": r"\_", "$": r"\$", "{": r"\{", "}": r"\}",
        "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "\\": r"\textbackslash{}"}
_SYMBOLS = {"°": r"$^\circ$", "θ": r"$\theta$", "φ": r"$\phi$", "≥": r"$\geq$"}


def tex_escape(text: str) -> str:
    out = re.sub(r"[&%#_${}~^\\]", lambda m: _TEX[m.group()], str(text))
    for sym, tex in _SYMBOLS.items():
        out = out.replace(sym, tex)
    return out


def to_latex(t: Table, label: str = "") -> str:
    def cell(c: Cell) -> str:
        text = tex_escape(c.text)
        return rf"\textbf{{{text}}}" if c.bold and text else text

    align = t.align or "l" * len(t.headers)
    lines = [r"\begin{table}[t]", r"\centering", r"\small",
             rf"\begin{{tabular}}{{{align}}}", r"\toprule",
             " & ".join(tex_escape(h) for h in t.headers) + r" \\", r"\midrule"]
    lines += [" & ".join(cell(c) for c in row) + r" \\" for row in t.rows]
    lines += [r"\bottomrule", r"\end{tabular}"]
    caption = t.caption + (f". {t.note}" if t.note else "")
    lines.append(rf"\caption{{{tex_escape(caption)}}}")
    if label:
        lines.append(rf"\label{{{label}}}")
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"
