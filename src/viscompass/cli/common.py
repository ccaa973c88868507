"""The command's context: info and warning lines, progress bars (tqdm, imported when used).

On a terminal, progress is a tqdm bar with its ETA; when stderr is a file or a pipe (a log), it
is a plain line at every tenth of the items instead, without carriage returns or escape codes.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import TypeVar

T = TypeVar("T")


@dataclass
class CliContext:
    quiet: bool = False

    def info(self, message: str) -> None:
        if not self.quiet:
            print(message, file=sys.stderr)

    def warn(self, message: str) -> None:
        print(f"viscompass: warning: {message}", file=sys.stderr)

    def progress(self, items: Iterable[T], desc: str, total: int | None = None) -> Iterator[T]:
        if self.quiet:
            return iter(items)
        if not sys.stderr.isatty():
            return log_progress(items, desc, total)
        from tqdm import tqdm

        return iter(tqdm(items, desc=desc, total=total, unit="img", disable=self.quiet, file=sys.stderr, leave=False))

    def progress_fn(self, items: Iterable[T], desc: str, total: int | None) -> Iterator[T]:
        """:meth:`progress` with positional arguments, for library callbacks."""
        return self.progress(items, desc, total)


def log_progress(items: Iterable[T], desc: str, total: int | None, steps: int = 10) -> Iterator[T]:
    """Yield ``items``, printing ``desc: k/total (p%), ETA m:ss`` to stderr at every ``1/steps`` of them.

    An item counts when it is handed out: callers that take the next item when one is done
    (``on_image=lambda: next(bar)``) see their last item counted without asking for one more.
    """
    start = time.monotonic()
    next_mark = 1
    done = 0
    for item in items:
        done += 1
        if total and done * steps >= next_mark * total:
            while done * steps >= next_mark * total:
                next_mark += 1
            elapsed = time.monotonic() - start
            eta = elapsed * (total - done) / done
            print(f"{desc}: {done}/{total} ({done / total:.0%}), ETA {int(eta) // 60}:{int(eta) % 60:02d}", file=sys.stderr)
        yield item
    if not total:
        print(f"{desc}: {done} done", file=sys.stderr)


class WarningLimiter:
    """A ``warn`` callback that prints the first ``limit`` warnings, then only counts."""

    def __init__(self, ctx: CliContext, limit: int = 10):
        self.ctx, self.limit, self.count = ctx, limit, 0

    def __call__(self, message: str) -> None:
        self.count += 1
        if self.count <= self.limit:
            self.ctx.warn(message)
        elif self.count == self.limit + 1:
            self.ctx.warn("more frames cannot be used; counting only")
