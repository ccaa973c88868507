"""The callbacks a long job takes from its caller: a progress bar over its items, and warnings.

The library never prints: commands pass the CLI's progress bars and warning lines in, other
callers pass their own (or nothing).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

#: ``progress(items, desc, total)``: the items again, while showing progress (``total`` may be unknown).
Progress = Callable[[Iterable[Any], str, "int | None"], Iterable[Any]]

#: ``warn(message)``: one line about an input that could not be used; the job goes on.
Warn = Callable[[str], None]


def no_progress(items: Iterable[Any], desc: str, total: int | None) -> Iterable[Any]:
    """A :data:`Progress` that shows nothing."""
    return items
