"""A fixed-size window of the latest samples, in memory allocated once.

The node keeps its latencies for the statistics it writes at exit. A ``collections.deque`` of
Python floats grows by about 100 bytes a sample until it is full, which a long soak sees as a
leak; :class:`SampleWindow` holds a preallocated array, so the node's memory is flat from the
first frame on.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


class SampleWindow:
    """The latest ``capacity`` samples of ``width`` floats each; older ones are overwritten.

    Examples
    --------
    >>> window = SampleWindow(capacity=3)
    >>> for value in (1.0, 2.0, 3.0, 4.0):
    ...     window.append(value)
    >>> len(window), window.values().ravel().tolist()
    (3, [2.0, 3.0, 4.0])
    """

    def __init__(self, capacity: int = 100_000, width: int = 1) -> None:
        if capacity < 1 or width < 1:
            raise ValueError(f"capacity and width must be positive, got {capacity} and {width}")
        self._data = np.full((capacity, width), np.nan)  # written now: the pages are resident from the start
        self._next = 0
        self._count = 0

    def append(self, *sample: float) -> None:
        """Add one sample (``width`` numbers)."""
        self._data[self._next] = sample
        self._next = (self._next + 1) % len(self._data)
        self._count = min(self._count + 1, len(self._data))

    def __len__(self) -> int:
        return self._count

    def values(self) -> NDArray[np.float64]:
        """The samples held, oldest first: shape ``(len(self), width)``."""
        if self._count < len(self._data):
            return self._data[: self._count].copy()
        return np.concatenate([self._data[self._next :], self._data[: self._next]])
