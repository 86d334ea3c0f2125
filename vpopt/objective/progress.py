"""Progress bars for long stages (tqdm, with ETA); silent when disabled, e.g. in workers."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager


class Bars:
    def __init__(self, enabled: bool, label: str = "") -> None:
        self.enabled, self.label = enabled, label

    @contextmanager
    def bar(self, stage: str, total: int, unit: str) -> Iterator[Callable[..., None]]:
        """Yields ``tick(n=1, **postfix)``; the bar closes (in ``finally``) even on Ctrl-C."""
        if not self.enabled:
            yield lambda n=1, **postfix: None
            return
        from tqdm.auto import tqdm

        bar = tqdm(total=total, unit=unit, desc=f"{self.label} {stage}".strip(), leave=True)

        def tick(n: int = 1, **postfix: object) -> None:
            if postfix:
                bar.set_postfix(postfix, refresh=False)
            bar.update(n)

        try:
            yield tick
        finally:
            bar.close()
