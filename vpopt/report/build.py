"""placeholder"""
from __future__ import annotations

FORMATS = ("md", "html", "csv", "json", "tex")


def parse_formats(text: str) -> tuple[str, ...]:
    items = tuple(dict.fromkeys(s.strip().lower() for s in str(text).split(",") if s.strip()))
    bad = [s for s in items if s not in FORMATS]
    if bad or not items:
        raise ValueError(f"--format: unknown format(s) {bad or [text]}; allowed: {', '.join(FORMATS)}")
    return items
