"""MkDocs hook (``hooks:`` in ``mkdocs.yml``): the generated reference pages join the site.

Each page of :data:`vpopt.docgen.PAGES` is added as a generated file at build time, so
nothing generated is committed. A config field without a help text is logged as a
warning, which ``mkdocs build --strict`` turns into a failed build.
"""

from __future__ import annotations

import logging

from mkdocs.structure.files import File, Files

from vpopt.docgen import PAGES, undocumented

log = logging.getLogger("mkdocs.plugins.vpopt")


def on_files(files: Files, config) -> Files:  # noqa: ANN001 - MkDocs' own signature
    for missing in undocumented():
        log.warning("config field %s has no help text (vpopt.config.doc)", missing)
    for path, make in PAGES.items():
        files.append(File.generated(config, path, content=make()))
    return files
