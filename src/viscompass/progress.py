"""The progress callback a long job takes from its caller (a progress bar over its items).

The library never prints: commands pass the CLI's progress bars in (and warnings as a plain
``warn(message)`` callable); other callers pass their own, or nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

#: ``progress(items, desc, total)``: the items again, while showing progress (``total`` may be unknown).
Progress = Callable[[Iterable[Any], str, "int | None"], Iterable[Any]]


def no_progress(items: Iterable[Any], desc: str, total: int | None) -> Iterable[Any]:
    """A :data:`Progress` that shows nothing."""
    return items
