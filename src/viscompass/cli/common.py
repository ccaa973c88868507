"""The command's context: info and warning lines, progress bars (tqdm, imported when used)."""

from __future__ import annotations

import sys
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
        from tqdm import tqdm

        return iter(tqdm(items, desc=desc, total=total, unit="img", disable=self.quiet, file=sys.stderr, leave=False))

    def progress_fn(self, items: Iterable[T], desc: str, total: int | None) -> Iterator[T]:
        """:meth:`progress` with positional arguments, for library callbacks."""
        return self.progress(items, desc, total)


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
