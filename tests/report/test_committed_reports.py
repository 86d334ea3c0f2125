"""Every committed report rebuilds byte for byte from what is committed.

``vpopt report reports/<name>`` must reproduce each file it writes (the issue's "done
when" for the committed answers): a change to the statistics or the layout that is not
followed by rebuilding the committed reports fails here, instead of leaving numbers in
the repository that the code no longer gives. The contact sheet of rendered viewpoints
(``plots/views.*``) is rebuilt but not compared: its pixels come from the simulator's
software renderer, not from the statistics. The report's own path in the "rebuild with"
line is the one difference allowed.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from vpopt.cli import main

REPO = Path(__file__).resolve().parents[2]
COMMITTED = sorted(p.parent for p in (REPO / "reports").glob("*/summary.md"))
TEXT = {".md", ".html", ".csv", ".json", ".tex", ".svg"}


@pytest.mark.parametrize("folder", COMMITTED, ids=[p.name for p in COMMITTED])
def test_committed_report_rebuilds_byte_for_byte(folder, tmp_path):
    d = tmp_path / folder.name
    shutil.copytree(folder, d)
    assert main(["report", str(d)]) == 0
    rebuilt = [p for p in d.rglob("*") if p.is_file() and "views" not in p.name]
    assert len(rebuilt) >= 10
    for p in rebuilt:
        rel = p.relative_to(d)
        old = (folder / rel).read_bytes()
        new = p.read_bytes()
        if p.suffix in TEXT:
            new = new.replace(str(d).encode(), f"reports/{folder.name}".encode())
        if p.suffix == ".html":  # the views embedded in the page: pixels, as plots/views.*
            old, new = _without_views(old), _without_views(new)
        assert new == old, f"{folder.name}/{rel} differs from the committed file: rebuild it"


def _without_views(page: bytes) -> bytes:
    """The page with the rendered views' embedded image left out (the software renderer's
    pixels differ between CPUs: AVX2-only and AVX-512 EPYCs draw them apart)."""
    return re.sub(rb'(<img alt="Rendered camera views[^"]*" src=")data:image/png;base64,[^"]*"',
                  rb'\1"', page)
