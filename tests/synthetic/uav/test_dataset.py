"""``viscompass.synthetic.uav.dataset.aerial_photo``: the ground photo a UAV sequence is rendered from."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from viscompass.data import DEFAULT_AERIAL, DEFAULT_AERIAL_GSD, data_path
from viscompass.errors import ViscompassError
from viscompass.synthetic.uav.dataset import aerial_photo


def test_the_default_photo_has_its_gsd():
    photo, gsd, name = aerial_photo()
    assert gsd == DEFAULT_AERIAL_GSD and name == data_path(DEFAULT_AERIAL).name
    assert photo.dtype == np.uint8 and photo.ndim == 3 and photo.shape[2] == 3
    assert aerial_photo(gsd=0.2)[1] == 0.2


def test_ones_own_photo_needs_a_gsd(tmp_path):
    path = tmp_path / "mine.png"
    cv2.imwrite(str(path), np.zeros((40, 60, 3), np.uint8))
    with pytest.raises(ViscompassError, match="give --gsd"):
        aerial_photo(path)
    with pytest.raises(ViscompassError, match="is not positive"):
        aerial_photo(path, 0.0)
    photo, gsd, name = aerial_photo(path, 0.16)
    assert photo.shape == (40, 60, 3) and gsd == 0.16 and name == "mine.png"


def test_a_grey_photo_becomes_three_channels(tmp_path):
    path = tmp_path / "grey.png"
    grey = np.arange(40 * 60, dtype=np.uint32).reshape(40, 60).astype(np.uint8)
    cv2.imwrite(str(path), grey)
    photo, _, _ = aerial_photo(path, 0.1)
    assert photo.shape == (40, 60, 3) and photo.dtype == np.uint8
    assert all(np.array_equal(photo[:, :, c], grey) for c in range(3))


def test_render_uav_sequences_checks_every_footprint_first(tmp_path):
    from viscompass.synthetic.uav.dataset import render_uav_sequences

    with pytest.raises(ViscompassError):
        render_uav_sequences(tmp_path / "big", scenarios=["RcDe"], lights=["dark"], seconds=0.2, fps=5, altitude=1e5)
    assert not (tmp_path / "big").exists()
    seen: list[tuple[str, int]] = []

    def progress(items, desc, total):
        seen.append((desc, total))
        return iter(items)

    specs = render_uav_sequences(
        tmp_path / "out", scenarios=["RcDe"], lights=["dark", "bright"], seconds=0.4, fps=5, size=(64, 48), progress=progress
    )
    assert [(s.scenario, s.light) for s in specs] == [("RcDe", "dark"), ("RcDe", "bright")]
    assert seen == [("render", 2 * specs[0].frame_count)]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["RcDe-bright", "RcDe-dark"]
