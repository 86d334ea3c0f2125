# The docs site: `mkdocs build --strict` (run by .ci/run) or `mkdocs serve`. The reference
# pages (study, grid and scene files, budgets, CLI) are generated at build time by
# vpopt/docgen/hook.py from the config dataclasses and argparse; nothing of them is committed.
site_name: vpopt
site_description: Choose a teleoperation camera viewpoint without human subject experiments
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
hooks:
  - vpopt/docgen/hook.py
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            heading_level: 2
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started:
      - Install: getting-started/install.md
      - Your first study: getting-started/first-study.md
      - Reading the report: getting-started/reading-the-report.md
  - How-to guides:
      - Your own scene: how-to/own-scene.md
      - The target can be anywhere here: how-to/target-regions.md
      - A multi-fidelity study: how-to/multi-fidelity.md
      - A grid: how-to/grid.md
      - Many workers: how-to/many-workers.md
      - Resuming: how-to/resuming.md
      - Your own objective: how-to/own-objective.md
  - Reference:
      - Study file: reference/study-file.md
      - Grid file: reference/grid-file.md
      - Scene file: reference/scene-file.md
      - Budgets: reference/budgets.md
      - Command line: reference/cli.md
      - Python API: reference/api.md
  - Explanation:
      - The scene and the camera: the-scene.md
      - The objective: objective.md
      - Scenes in depth: scenes.md
      - The fidelity ladder: fidelity.md
      - Statistics and their calibration: statistics.md
      - The noise (viewpoint signal): signal.md
      - The search: search.md
      - Reports: report.md
      - How the code is laid out: architecture.md
  - Results:
      - The research record: results/index.md
      - Table III: results/table3.md
      - The whole sphere: results/sphere.md
      - The known truth: results/known-truth.md
      - "Perception: what a ray cast cannot see": results/perception.md
  - Changelog: changelog.md
