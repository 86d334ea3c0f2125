"""The report as a format-free document, and its markdown and HTML renderings.

:func:`document` decides what a summary says and in which order; :func:`markdown` and
:func:`html_page` only render it, so ``summary.md`` and ``summary.html`` always agree.
The HTML page embeds its plots as base64 PNG ``data:`` URIs and its style inline, with
no external URL anywhere (no ``http://``/``https://`` in any ``src`` or ``href``), so it
opens from disk, offline, with no server; the markdown links the plots relatively
(``plots/<name>.png``), so it reads on GitHub next to its ``plots/`` folder. A block is
a tuple: ``("p", text)``, ``("list", [text, ...])``, ``("code", text)``,
``("table", Table)`` or ``("image", plot_name, caption)`` (``plot_name`` is the stem of
``plots/<plot_name>.png``).
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vpopt.report import tables as T
from vpopt.report.analysis import Analysis
from vpopt.report.best_set import grid_verdict, members_text
from vpopt.report.data import ReportData
from vpopt.report.paper import SCALE_NOTE
from vpopt.report.plane import worse_region, worse_region_text
from vpopt.report.selection import equivalence_text, selection_table
from vpopt.report.variance import variance_text

Block = tuple[Any, ...]

#: plot name -> caption, in the order the document shows them.
PLOT_CAPTIONS = {
    "plane": "The objective over the pan/tilt plane (pan is periodic: 360° = 0°).",
    "forest": "The top viewpoints' mean scores with their intervals.",
    "curves_all": "Learning curves: mean reward over seeds and its band at every logged "
                  "generation (cf. the paper's Fig. 7).",
    "curves_theta": "Pans compared at each tilt (cf. Fig. 8).",
    "curves_phi": "Tilts compared at each pan (cf. Fig. 9).",
    "views": ("Rendered camera views: ours (a grid's best mean; a study's recommendation, "
              "its baseline and its model's argmax) and the paper's best."),
}


@dataclass
class Section:
    title: str
    blocks: list[Block] = field(default_factory=list)


def _provenance(data: ReportData) -> Section:
    items = [f"{label}: {text}" for label, text in data.provenance.lines() if text]
    blocks: list[Block] = [("list", items)]
    blocks.append(("p", "Rebuild this report with:"))
    blocks.append(("code", f"vpopt report {data.directory}"))
    if data.kind == "study" or data.study_db is not None:
        blocks.append(("p", "Browse the study's trials (plain Optuna storage) with:"))
        blocks.append(("code", f"optuna-dashboard sqlite:///{data.directory / 'study.db'}"))
    return Section("Provenance", blocks)


def _headline(data: ReportData, a: Analysis) -> Section:
    blocks: list[Block] = []
    best, verdict = a.best, grid_verdict(a.comparisons)
    rec = (data.best or {}).get("recommendation")
    if rec:  # a study's answer first; its grid points are one part of its runs
        blocks.append(("p", _recommendation(rec)))
    worse = worse_region(data)  # only when best.json has the map
    if rec and worse is not None:
        blocks.append(("p", worse_region_text(worse)))
    elif rec and (data.best or {}).get("worse_region_note"):
        blocks.append(("p", data.best["worse_region_note"].capitalize() + "."))
    if verdict is not None and verdict["significant"] == 0:
        whose = ("The paper's six viewpoints cannot be told apart in this study's runs: "
                 "none of their" if data.kind == "study" else
                 "The grid cannot tell its viewpoints apart: none of its")
        blocks.append(("p", f"{whose} "
                            f"{verdict['n']} pairwise comparisons is significant "
                            f"({a.spec.test} test, {a.spec.correction}-corrected, alpha "
                            f"{verdict['alpha']:g}). The smallest "
                            f"difference these seeds could detect (80% power) is "
                            f"{verdict['mdd_low']:.3f} to {verdict['mdd_high']:.3f} score "
                            "units, depending on the pair."))
    elif best is not None:
        label = f" (paper viewpoint {best['label']})" if best.get("label") else ""
        blocks.append(("p", f"Highest mean score: {best['key']}{label}, "
                            f"{T.interval(best['estimate'], best['low'], best['high'])} over "
                            f"{int(best['n'])} run(s) [{best['method']}]."))
    if a.best_set:
        blocks.append(("p", members_text(a.best_set)))
        if (equivalent := equivalence_text(a.best_set)) is not None:
            blocks.append(("p", equivalent))
    if (race := selection_table(data.best)) is not None:
        blocks.append(("table", race))
    n_runs, n_vp = len(a.runs), len(a.viewpoints)
    blocks.append(("p", f"{n_runs} runs at {n_vp} viewpoints ({data.kind})."))
    return Section("Result", blocks)


def _recommendation(rec: dict[str, Any]) -> str:
    vp = rec["viewpoint"]
    words = rec.get("statement") or (
        f"posterior mean {rec['posterior_mean']:.3f} ± {rec['posterior_sd']:.3f}")
    return (f"The study recommends θ={vp['theta']:.1f}° φ={vp['phi']:.1f}° "
            f"(radius {vp['radius']:g} m; {rec.get('verdict', 'model')}): {words}")


def _known_truth(data: ReportData) -> list[Section]:
    """Where the scene's obstacles hide targets, against the worse-region map (a study on
    such a scene only: :mod:`vpopt.report.known_truth`)."""
    from vpopt.report.known_truth import report_truth, truth_text

    truth = report_truth(data)
    if truth is None:
        return []
    return [Section("Known truth: the hidden region",
                    [("p", text) for text in truth_text(truth)])]


def _written_truth(data: ReportData) -> list[Section]:
    """A grid on a scene that writes its truth (``[known_truth]``): that truth against
    the runs (:mod:`vpopt.report.written_truth`)."""
    from vpopt.report import written_truth

    check = written_truth.check_truth(data)
    return [] if check is None else [Section(
        "Known truth: the scene's written ordering",
        [("p", text) for text in written_truth.truth_text(check)])]


#: what the plane plot and the views add for a scene whose obstacles hide a target
TRUTH_CAPTIONS = {
    "plane": " Dashed: the region the scene's obstacles hide a target from (ray cast).",
    "views": " Also a view from the region the scene's obstacles hide a target from.",
}


RACES_NOTE = ("Each race is a study's select rule (Kim & Nelson's fully sequential "
              "procedure, paired on the seeds, vpopt.stats.selection) replayed on the "
              "grid's seeds in order, first stage {n0} seeds: 'within δ of the best' "
              "holds with {conf} confidence; undecided means the grid's seeds were too "
              "few at that δ, and the seeds it could need are given.")

NO_PAPER_NOTE = ("None of the paper's six viewpoints (Table I) is on this grid, so the "
                 "paper's Table III and its claims are not compared.")


def _table3(a: Analysis) -> list[Section]:
    if a.cells.empty:
        return []
    from vpopt.experiment.records import paper_label

    if not any(paper_label(t, p) for t, p in zip(a.cells["theta"], a.cells["phi"],
                                                  strict=True)):
        # a grid of other viewpoints (a scene check, say): the paper has nothing to say
        return [Section("The grid", [("table", T.table3_ours(a)), ("p", NO_PAPER_NOTE)])]
    blocks: list[Block] = [("table", T.table3_ours(a)), ("table", T.table3_paper())]
    side = T.table3_side_by_side(a)
    if side.rows:
        blocks.append(("table", side))
    blocks.append(("p", SCALE_NOTE))
    out = [Section("Table III", blocks)]
    if not a.claims.empty:
        out.append(Section("Agreement with the paper", [
            ("table", T.claims_table(a)),
            ("p", f"Significant: the {a.spec.correction}-corrected p of every test behind "
                  "the claim is "
                  f"below {a.spec.alpha:g} in the claimed direction.")]))
    if not a.races.empty:
        out.append(Section("The select rule on the paper's claims", [
            ("table", T.races_table(a)),
            ("p", RACES_NOTE.format(n0=a.spec.first_stage,
                                    conf=f"{100 * (1 - a.spec.alpha):g}%"))]))
    return out


def _comparisons(a: Analysis) -> list[Section]:
    if a.comparisons.empty:
        return [Section("Pairwise comparisons", [("p", "No comparison: fewer than two "
                                                       "viewpoints have two or more runs.")])]
    notes = [f"{r['question']}: {r['power_note']}" for r in
             a.comparisons.to_dict(orient="records")]
    return [Section("Pairwise comparisons", [
        ("table", T.comparisons_table(a)),
        ("p", "Power notes (seeds per viewpoint to detect each observed difference):"),
        ("list", notes)])]


def _notes(a: Analysis) -> list[Section]:
    warnings = sorted({str(w) for w in a.viewpoints["warning"].dropna() if str(w)})
    items = a.notes + [f"interval warning: {w}" for w in warnings]
    return [Section("Notes", [("list", items)])] if items else []


def document(data: ReportData, a: Analysis, plots: dict[str, Any]) -> list[Section]:
    """The report's sections; ``plots`` maps plot names to their saved files."""
    sections = [_provenance(data), _headline(data, a)]
    truth = _known_truth(data)
    sections += _written_truth(data) + truth + _table3(a)
    sections += _comparisons(a)
    if a.variance:
        sections.append(Section("Variance explained by the viewpoint",
                                [("p", variance_text(a.variance))]))
    sections.append(Section("Viewpoints", [("table", T.viewpoints_table(a))]))
    images = [("image", name, caption + (TRUTH_CAPTIONS.get(name, "") if truth else ""))
              for name, caption in PLOT_CAPTIONS.items() if name in plots]
    if images:
        sections.append(Section("Plots", images))
    stamp = data.provenance.stamp()
    for section in sections:  # every table states where its numbers came from
        for block in section.blocks:
            if block[0] == "table" and block[1].ours:
                block[1].note = f"{block[1].note} {stamp}".strip()
    return sections + _notes(a)


# --- renderers -----------------------------------------------------------------

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 72em; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.88em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.55em; text-align: left; }
th { background: #f3f3f3; } caption { caption-side: top; text-align: left;
       font-weight: 600; padding: 0.3em 0; }
p.note { font-size: 0.85em; color: #555; margin-top: -0.4em; }
pre { background: #f6f6f6; padding: 0.5em 0.8em; overflow-x: auto; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.88em; color: #444; }
"""


def markdown(title: str, sections: list[Section]) -> str:
    """``summary.md``: headings, lists, code blocks, pipe tables, relative plot links."""
    out = [f"# {title}", ""]
    for section in sections:
        out += [f"## {section.title}", ""]
        for block in section.blocks:
            kind = block[0]
            if kind == "p":
                out += [block[1], ""]
            elif kind == "list":
                out += [f"- {item}" for item in block[1]] + [""]
            elif kind == "code":
                out += ["```", block[1], "```", ""]
            elif kind == "table":
                out += [T.to_markdown(block[1])]
            elif kind == "image":
                out += [f"![{block[2]}](plots/{block[1]}.png)", "", f"_{block[2]}_ "
                        f"([SVG](plots/{block[1]}.svg))", ""]
    return "\n".join(out).rstrip() + "\n"


def _image(plots_dir: Path, name: str, caption: str) -> str:
    data = base64.b64encode((plots_dir / f"{name}.png").read_bytes()).decode("ascii")
    alt = html.escape(caption, quote=True)
    return (f'<figure><img alt="{alt}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def html_page(title: str, sections: list[Section], plots_dir: Path) -> str:
    """``summary.html``: one file with inline CSS and base64 PNG plots (module docstring)."""
    body = [f"<h1>{html.escape(title)}</h1>"]
    for section in sections:
        body.append(f"<h2>{html.escape(section.title)}</h2>")
        for block in section.blocks:
            kind = block[0]
            if kind == "p":
                body.append(f"<p>{html.escape(block[1])}</p>")
            elif kind == "list":
                items = "".join(f"<li>{html.escape(i)}</li>" for i in block[1])
                body.append(f"<ul>{items}</ul>")
            elif kind == "code":
                body.append(f"<pre><code>{html.escape(block[1])}</code></pre>")
            elif kind == "table":
                body.append(T.to_html(block[1]))
            elif kind == "image":
                body.append(_image(plots_dir, block[1], block[2]))
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head>"
            f"<body>{''.join(body)}</body></html>\n")
