import tracemalloc

import numpy as np
import pytest

from viscompass.ros.window import SampleWindow


def test_keeps_the_latest_samples_oldest_first():
    window = SampleWindow(capacity=4, width=2)
    assert len(window) == 0 and window.values().shape == (0, 2)
    for i in range(6):
        window.append(i, 10 * i)
    assert len(window) == 4
    np.testing.assert_array_equal(window.values(), [[2, 20], [3, 30], [4, 40], [5, 50]])


def test_memory_does_not_grow_with_samples():
    window = SampleWindow(capacity=10_000)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for i in range(50_000):
            window.append(i * 1e-3)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert grown < 10_000  # bytes: a deque of floats would have grown by about 1 MB
    assert window.values()[-1, 0] == pytest.approx(49.999)


def test_rejects_an_empty_shape():
    with pytest.raises(ValueError, match="positive"):
        SampleWindow(capacity=0)
