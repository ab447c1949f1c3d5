"""Progress bars for long work, on a terminal only: logs and CI stay quiet.

tqdm is imported only when a bar is shown (its import alone costs ~0.1 s, a few % of a whole run).
"""
from __future__ import annotations

import sys


class _Quiet:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def update(self, n: int = 1) -> None:
        return None


def bar(total: int, unit: str, enabled: bool = True):
    """A tqdm bar on stderr when ``enabled`` and stderr is a terminal, else a bar that shows nothing."""
    if not (enabled and sys.stderr.isatty()):
        return _Quiet()
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, mininterval=0.5, leave=False)
