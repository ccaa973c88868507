import numpy as np

from viscompass.relative.keypoints import ClusterSettings, cluster_representatives, clustered_keypoints


def test_one_representative_per_dense_cluster_nearest_its_core_centre():
    rng = np.random.default_rng(0)
    blobs = [np.array([100.0, 100.0]), np.array([400.0, 120.0]), np.array([250.0, 380.0])]
    points = np.concatenate([c + rng.normal(0, 4, size=(15, 2)) for c in blobs] + [rng.uniform(0, 500, size=(5, 2)) + [600, 600]])
    result = cluster_representatives(points, eps=12.0, min_samples=4, max_clusters=10)
    assert len(result) == 3
    for rep in result.points:
        centre = min(blobs, key=lambda c: np.hypot(*(rep - c)))
        members = points[np.hypot(*(points - centre).T) < 20]
        nearest = members[np.argmin(np.hypot(*(members - members.mean(axis=0)).T))]
        assert np.hypot(*(rep - nearest)) < 4.0  # a real keypoint next to the core centre
        assert any(np.allclose(rep, p, atol=1e-4) for p in points)


def test_sparse_points_make_no_cluster():
    points = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0], [100.0, 100.0]])
    assert len(cluster_representatives(points, eps=12.0, min_samples=3, max_clusters=10)) == 0


def test_clusters_on_a_real_photo_are_many_and_spread(aerial):
    reps = clustered_keypoints(aerial[:480, :640], ClusterSettings())
    assert len(reps) >= 15
    assert np.ptp(reps.points[:, 0]) > 320 and np.ptp(reps.points[:, 1]) > 240


def test_blank_image_gives_no_keypoints():
    assert len(clustered_keypoints(np.zeros((480, 640), np.uint8), ClusterSettings())) == 0
