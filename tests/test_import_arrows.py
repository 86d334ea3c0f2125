"""The one-way rule: search proposes, decision concludes, study runs both.

``vpopt.search`` never imports ``vpopt.decision`` or ``vpopt.study``, and
``vpopt.decision`` never imports ``vpopt.study``: read from every module's import
statements (function-level and ``TYPE_CHECKING`` ones included), and seen in the modules
a fresh interpreter loads. The old paths of moved names in ``vpopt/search`` forward by
name, only when such a name is read (:mod:`vpopt._moved`); they go in the next version.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: package -> the packages it must never import
NEVER = {"search": ("vpopt.decision", "vpopt.study"), "decision": ("vpopt.study",)}


def imported(path: Path) -> list[tuple[int, str]]:
    """``(line, module)`` of every import statement in ``path`` (``from vpopt import x``
    counts as ``vpopt.x``)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.append((node.lineno, node.module))
            out += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
        elif isinstance(node, ast.ImportFrom):  # relative: this tree uses none
            out.append((node.lineno, "." * node.level + (node.module or "")))
    return out


def _breaks(module: str, banned: tuple[str, ...]) -> bool:
    return module.startswith(".") or any(module == b or module.startswith(b + ".")
                                         for b in banned)


def _modules(package: str) -> list[str]:
    """The package's modules, less its old paths (each only forwards to where it went)."""
    return [f"vpopt.{package}.{p.stem}" for p in sorted((ROOT / "vpopt" / package).glob("*.py"))
            if p.stem != "__init__" and 'rest="vpopt.' not in p.read_text()]


@pytest.mark.parametrize("package", sorted(NEVER))
def test_no_module_imports_a_package_above_it(package):
    files = sorted((ROOT / "vpopt" / package).rglob("*.py"))
    assert len(files) > 5
    found = [f"{path.relative_to(ROOT)}:{line}: {module}" for path in files
             for line, module in imported(path) if _breaks(module, NEVER[package])]
    assert not found, f"vpopt.{package} may not import {NEVER[package]}: {found}"


def test_the_reader_sees_an_arrow_where_there_is_one():
    """The study runs the decision: ``run`` imports it, and the reader says so."""
    run = {module for _, module in imported(ROOT / "vpopt" / "study" / "run.py")}
    assert "vpopt.decision.confirm.conclude" in run
    assert _breaks("vpopt.study.config", NEVER["decision"])
    assert not _breaks("vpopt.studying", NEVER["decision"])


def test_loading_search_and_decision_loads_nothing_above_them():
    modules = _modules("search") + _modules("decision")
    assert "vpopt.search.gp" in modules and "vpopt.search.race" not in modules
    code = (f"import importlib, json, sys\nfor m in {modules!r}:\n"
            "    importlib.import_module(m)\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('vpopt.'))))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    loaded = json.loads(out)
    assert "vpopt.decision.confirm" in loaded
    assert not [m for m in loaded if m == "vpopt.study" or m.startswith("vpopt.study.")]


def test_a_study_config_has_everything_the_decision_reads():
    """The decision reads the study file through a protocol (so it never imports the study
    package); ``StudyConfig`` must keep every member of it."""
    import dataclasses

    from vpopt.decision.config import StudySettings
    from vpopt.study.config import StudyConfig

    wanted = set(StudySettings.__annotations__) | {
        n for n in vars(StudySettings) if not n.startswith("_")}
    have = {f.name for f in dataclasses.fields(StudyConfig)} | set(dir(StudyConfig))
    assert len(wanted) >= 10 and wanted <= have, sorted(wanted - have)
