import numpy as np
import pytest

from viscompass.matching import DescriptorIndex, Neighbours, consistent_ratio_test, ratio_test


def test_ratio_test_exact():
    d = np.array([[10.0, 20.0], [16.0, 20.0], [15.9, 20.0], [5.0, np.inf], [np.inf, np.inf]])
    np.testing.assert_array_equal(ratio_test(d, ratio=0.8), [True, False, True, False, False])


def test_consistent_ratio_test_compares_with_the_nearest_other_direction():
    bearings = np.radians([10.0, 10.5, 200.0])
    nb = Neighbours(
        np.array([[0, 1, 2], [0, 2, 1], [0, 1, -1], [0, 1, 1]]),
        np.array([[10, 11, 20], [10, 11, 12], [10, 11, np.inf], [10, 11, 12]], np.float32),
    )
    # row 0: runner-up is a copy (same direction), the nearest other direction is at 20 -> pass
    # row 1: another direction at 11 -> ambiguous -> reject
    # row 2: copy, then nothing -> no runner-up to compare with -> reject
    # row 3: all copies -> falls back on the 3rd (12) -> reject
    np.testing.assert_array_equal(consistent_ratio_test(nb, bearings, ratio=0.8), [True, False, False, False])
    # plain Lowe (first two columns) rejects all four
    assert not ratio_test(nb.distances[:, :2], ratio=0.8).any()


def _binary(n, seed):
    return np.random.default_rng(seed).integers(0, 256, (n, 32), dtype=np.uint8)


@pytest.mark.parametrize("method", ["exact", "opencv", "approx"])
def test_binary_knn_finds_planted_neighbours(method):
    train = _binary(3000, 0)
    query = train[[5, 17, 2999]].copy()
    query[:, 0] ^= 0b1  # one bit off
    nb = DescriptorIndex(train, "hamming", method).knn(query, k=2)
    np.testing.assert_array_equal(nb.indices[:, 0], [5, 17, 2999])
    np.testing.assert_array_equal(nb.distances[:, 0], [1, 1, 1])
    assert np.all(nb.distances[:, 1] > 60)  # random 256-bit strings differ by ~128 bits


@pytest.mark.parametrize("method", ["exact", "opencv", "approx"])
def test_float_knn_returns_l2_distances(method):
    rng = np.random.default_rng(1)
    train = rng.normal(size=(2500, 128)).astype(np.float32)
    query = train[[3, 400]] + 0.3  # faiss computes |x|^2+|y|^2-2xy: tiny distances lose digits
    nb = DescriptorIndex(train, "l2", method).knn(query, k=2)
    np.testing.assert_array_equal(nb.indices[:, 0], [3, 400])
    expected = np.linalg.norm(query - train[[3, 400]], axis=1)
    np.testing.assert_allclose(nb.distances[:, 0], expected, rtol=1e-3)


def test_degenerate_inputs_give_typed_empty_results():
    empty_index = DescriptorIndex(np.zeros((0, 32), np.uint8), "hamming")
    nb = empty_index.knn(_binary(4, 2))
    assert nb.indices.shape == (4, 2) and np.all(nb.indices == -1) and np.all(np.isinf(nb.distances))
    nb = DescriptorIndex(_binary(10, 3), "hamming").knn(np.zeros((0, 32), np.uint8))
    assert nb.indices.shape == (0, 2)
    one = DescriptorIndex(_binary(1, 4), "hamming").knn(_binary(2, 5))
    assert np.all(one.indices[:, 1] == -1) and np.all(np.isinf(one.distances[:, 1]))
    assert not np.any(ratio_test(one.distances))  # a lone neighbour is not distinctive: it fails
    assert not np.any(consistent_ratio_test(empty_index.knn(_binary(4, 2), k=3), np.zeros(0)))


def test_missing_second_neighbour_never_passes():
    """Reviewer's case: a map of one descriptor matched 881 queries at confidence 0.89."""
    one = DescriptorIndex(_binary(1, 4), "hamming")
    query = _binary(881, 8)
    assert not ratio_test(one.knn(query, k=2).distances).any()
    assert not consistent_ratio_test(one.knn(query, k=3), np.zeros(1)).any()
    two = DescriptorIndex(_binary(2, 9), "hamming")  # a copy pair: second exists, third missing
    nb = two.knn(two.descriptors, k=3)
    assert not consistent_ratio_test(nb, np.zeros(2)).any()


def test_empty_searched_map_gives_no_matches():
    """Reviewer's case: --horizon 45 with a tilted mount masked the whole map (IndexError)."""
    nb = DescriptorIndex(np.zeros((0, 32), np.uint8), "hamming").knn(_binary(5, 1), k=3)
    good = consistent_ratio_test(nb, np.zeros(0))
    assert good.dtype == bool and good.shape == (5,) and not good.any()


def test_auto_picks_approximate_search_for_large_maps():
    assert DescriptorIndex(_binary(100, 6), "hamming").method == "exact"
    assert DescriptorIndex(_binary(5000, 7), "hamming").method == "approx"


def test_search_is_single_threaded_in_any_calling_thread() -> None:
    """OpenMP's thread count is per calling thread; a worker thread must not spin up a team."""
    import threading

    from viscompass.matching import _faiss

    rng = np.random.default_rng(3)
    index = DescriptorIndex(_binary(3000, 3), "hamming", "approx")
    seen = []

    def worker() -> None:
        index.knn(rng.integers(0, 256, (10, 32), dtype=np.uint8), k=2)
        seen.append(_faiss().omp_get_max_threads())

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen == [1]


@pytest.mark.parametrize(
    ("norm", "method"), [("hamming", "exact"), ("hamming", "approx"), ("l2", "exact"), ("l2", "approx")]
)  # exact L2 is not split (BLAS): it must be equal too
def test_a_search_split_over_threads_finds_what_one_search_finds(norm, method) -> None:
    import cv2

    rng = np.random.default_rng(11)
    if norm == "hamming":
        train, query = _binary(4000, 12), rng.integers(0, 256, (1100, 32), dtype=np.uint8)
    else:
        train, query = rng.normal(size=(4000, 128)).astype(np.float32), rng.normal(size=(1100, 128)).astype(np.float32)
    index = DescriptorIndex(train, norm, method)
    before = cv2.getNumThreads()
    try:
        cv2.setNumThreads(1)
        one = index.knn(query, k=3)
        cv2.setNumThreads(4)  # four chunks of 275 queries
        split = index.knn(query, k=3)
    finally:
        cv2.setNumThreads(before)
    assert np.array_equal(one.indices, split.indices) and np.array_equal(one.distances, split.distances)
    assert (one.indices[:, 0] >= 0).all()
