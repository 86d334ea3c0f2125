"""Credentials out of everything vpopt records or prints.

A storage URL (``postgresql://alice:s3cret@host/db``) or a scheduler address may carry a
password. :func:`mask_url` replaces it by ``***`` in one URL, :func:`mask_text` in every
URL inside a text (a study file, an error message, a command line), and :func:`scrub` in
every string of a JSON-like structure (best.json's provenance, grid.json). The user name,
host, port and database stay, so a record still says where the trials were. A
``password=`` query parameter is masked the same way.

No imports beyond the standard library: the loaders use it before anything heavy loads.
"""

from __future__ import annotations

import re
from typing import Any

MASK = "***"
#: ``scheme://user:password@`` (the password: anything up to the last ``@`` of the
#: authority, so an unescaped ``@`` or ``:`` in it is masked too)
_USERINFO = re.compile(r"(?P<head>\b[A-Za-z][A-Za-z0-9+.-]*://[^\s:/@'\"]*):"
                       r"(?P<password>[^\s/'\"]*)@(?=[^\s@/'\"]*(?:[/\s'\"?#]|$))")
_QUERY = re.compile(r"(?P<head>[?&;]password=)(?P<password>[^&\s'\"#]*)", re.IGNORECASE)


def mask_text(text: str) -> str:
    """``text`` with the password of every URL in it replaced by ``***``."""
    if "://" not in text and "password=" not in text.lower():
        return text
    text = _USERINFO.sub(lambda m: f"{m['head']}:{MASK}@" if m["password"] else m[0], text)
    return _QUERY.sub(lambda m: f"{m['head']}{MASK}", text)


def mask_url(url: str) -> str:
    """One URL (or address) with its password replaced by ``***``."""
    return mask_text(url)


def scrub(data: Any) -> Any:
    """``data`` (dicts, lists, tuples, strings, scalars) with every string masked."""
    if isinstance(data, str):
        return mask_text(data)
    if isinstance(data, dict):
        return {k: scrub(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return type(data)(scrub(v) for v in data)
    return data
