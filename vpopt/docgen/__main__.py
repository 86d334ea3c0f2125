"""``python -m vpopt.docgen [DIR]``: write the generated reference pages to DIR to read
without MkDocs (default ``site-reference/``)."""

import sys

from vpopt.docgen import write_pages

for written in write_pages(sys.argv[1] if len(sys.argv) > 1 else "site-reference"):
    print(written)
