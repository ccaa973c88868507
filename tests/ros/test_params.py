"""The node's parameters: a ROS 2 parameters file."""

from __future__ import annotations

import os

import pytest

from viscompass.errors import ViscompassError
from viscompass.ros import load_params


def test_parameters_file_in_ros2_layout(tmp_path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(
        "visual_compass:\n  ros__parameters:\n    max_rate: 5\n    image_topic: /cam/image_raw\n    second_half: true\n"
    )
    p = load_params(path)
    assert p.max_rate == 5.0 and p.image_topic == "/cam/image_raw" and p.second_half and p.output_frame == "map"
    path.write_text("/**:\n  ros__parameters:\n    relative: true\n")
    assert load_params(path).output_frame == "odom"
    path.write_text("visual_compass:\n  ros__parameters:\n    max_rat: 5\n")
    with pytest.raises(ViscompassError, match="unknown parameter max_rat; known: .*max_rate"):
        load_params(path)
    path.write_text("visual_compass:\n  ros__parameters:\n    max_rate: fast\n")
    with pytest.raises(ViscompassError, match="max_rate must be a number"):
        load_params(path)
    path.write_text("other_node:\n  ros__parameters: {}\n")
    with pytest.raises(ViscompassError, match="no 'visual_compass:'.*other_node"):
        load_params(path)


def test_a_parameters_file_with_aliases_or_a_fifo_is_refused(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("a: &a [1, 2, 3]\nviscompass:\n  ros__parameters: {x: *a}\n")
    with pytest.raises(ViscompassError, match=r"uses a YAML alias \(\*a on line 3\)"):
        load_params(path)
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo.yaml")
        with pytest.raises(ViscompassError, match="parameters file .* is a FIFO"):
            load_params(tmp_path / "fifo.yaml")
