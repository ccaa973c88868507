import threading
import time

import cv2
import pytest

from viscompass.parallel import balanced_groups, run_all, thread_count


@pytest.fixture
def opencv_threads():
    """Set OpenCV's thread count for one test and restore it after."""
    before = cv2.getNumThreads()
    yield cv2.setNumThreads
    cv2.setNumThreads(before)


def test_thread_count_follows_opencv(opencv_threads) -> None:
    opencv_threads(3)
    assert thread_count() == 3
    opencv_threads(1)
    assert thread_count() == 1


def test_run_all_keeps_the_order_and_runs_side_by_side(opencv_threads) -> None:
    opencv_threads(2)
    names: list[str] = []
    both_started = threading.Barrier(2, timeout=5)

    def task(value: int) -> int:
        names.append(threading.current_thread().name)
        both_started.wait()  # fails (BrokenBarrierError) if the two tasks ran one after the other
        return value * 10

    assert run_all([lambda: task(1), lambda: task(2)]) == [10, 20]
    assert threading.current_thread().name in names and any(n.startswith("viscompass") for n in names)


def test_run_all_waits_for_every_task_before_raising(opencv_threads) -> None:
    opencv_threads(2)
    finished = []

    def slow() -> None:
        time.sleep(0.05)
        finished.append("slow")

    def fail() -> None:
        raise ValueError("first task failed")

    with pytest.raises(ValueError, match="first task failed"):
        run_all([fail, slow])
    assert finished == ["slow"]


def test_run_all_on_one_thread_runs_in_the_caller(opencv_threads) -> None:
    opencv_threads(1)
    names: list[str] = []
    run_all([lambda: names.append(threading.current_thread().name)] * 3)
    assert names == [threading.current_thread().name] * 3


def test_balanced_groups_even_out_the_cost() -> None:
    areas = [1.0 / 1.44**level for level in range(8)]  # an ORB pyramid's level areas
    groups = balanced_groups(areas, 2)
    assert sorted(i for g in groups for i in g) == list(range(8))
    totals = [sum(areas[i] for i in g) for g in groups]
    assert max(totals) < 0.52 * sum(areas)
    assert groups == [[0, 3, 5, 7], [1, 2, 4, 6]]
    assert balanced_groups(areas, 1) == [list(range(8))]
    assert len(balanced_groups([1.0, 2.0], 5)) == 2  # no empty groups
