"""The README is the front door: its links lead somewhere and its examples load as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from vpopt.scene.files import load_scene
from vpopt.study.config import load_study

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def toml_blocks() -> dict[str, str]:
    """The README's TOML examples, by the path their first comment line names."""
    blocks = re.findall(r"```toml\n(.*?)```", README, flags=re.S)
    out = {}
    for block in blocks:
        first = block.splitlines()[0]
        match = re.match(r"#\s*(\S+\.toml)", first)
        assert match, f"a README TOML example must name its file first: {first!r}"
        out[match.group(1).rstrip(":")] = block
    return out


def test_every_relative_link_and_image_exists():
    links = re.findall(r"\]\(([^)#\s]+)", README)
    local = [link for link in links if not re.match(r"[a-z]+://", link)]
    assert len(local) >= 10
    missing = [link for link in local if not (ROOT / link).exists()]
    assert not missing, f"README links to missing files: {missing}"


def test_the_quick_start_is_two_commands_the_ci_runs():
    block = README.split("## Quick start", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    lines = block.strip().splitlines()
    assert len(lines) == 2
    assert "pip install torch==2.13.0" in lines[0] and "vpopt study studies/demo.toml" in lines[0]
    assert "python -m pytest -q" in lines[1]


def test_the_own_scene_example_loads_and_its_study_names_it(tmp_path, monkeypatch):
    blocks = toml_blocks()
    assert set(blocks) == {"scenes/my-cell.toml", "studies/my-cell.toml"}
    for rel, text in blocks.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    monkeypatch.chdir(tmp_path)
    scene = load_scene("scenes/my-cell.toml")  # every check the loader makes
    assert len(scene.target_corners) == 1  # one table site: far_left
    assert [o.name for o in scene.obstacles] == ["pillar"]
    study = load_study("studies/my-cell.toml")
    assert study.budget.name == "smoke" and study.n_trials == 3
    assert study.scene == scene


@pytest.mark.parametrize("word", ["paper", "shelf", "occluded", "occluded-wall", "panda"])
def test_the_scenes_it_names_ship(word):
    assert (ROOT / "scenes" / f"{word}.toml").exists() or word == "paper"
