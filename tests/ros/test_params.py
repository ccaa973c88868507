"""The node's parameters: a ROS 2 parameters file."""

from __future__ import annotations

import os

import pytest

from viscompass.errors import ViscompassError
from viscompass.ros import NodeParams, load_params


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


def test_node_params_put_the_options_over_the_file(tmp_path) -> None:
    from viscompass.ros import node_params

    path = tmp_path / "params.yaml"
    path.write_text("visual_compass:\n  ros__parameters:\n    relative: true\n    max_rate: 5\n    imu_topic: /imu\n")
    p = node_params(path)
    assert p.relative and p.max_rate == 5.0 and p.imu_topic == "/imu"
    p = node_params(path, map="m.vcmap", max_rate=2, prior_topic="/amcl_pose", estimator="seed", second_half=True)
    assert (p.map, p.relative, p.max_rate, p.position_prior_topic, p.estimator, p.second_half) == (
        "m.vcmap",
        False,
        2.0,
        "/amcl_pose",
        "seed",
        True,
    )
    assert p.imu_topic == "/imu" and p.fusing  # the file's value stays where no option is given
    assert node_params(fuse=True, relative=True) == NodeParams(relative=True, fuse=True)
    with pytest.raises(ViscompassError, match="command line: parameter estimator must be a string"):
        node_params(estimator=3)  # type: ignore[arg-type]
    with pytest.raises(ViscompassError, match="max_rate must be >= 0"):
        node_params(max_rate=-1.0)
    p = node_params(path, web_port=0, debug_image=True)
    assert (p.web_port, p.web_host, p.debug_image, p.debug_image_rate) == (0, "127.0.0.1", True, 10.0)
    assert (NodeParams().web_port, NodeParams().debug_image) == (-1, False)  # both off by default
    with pytest.raises(ViscompassError, match="web_port must be a port"):
        node_params(web_port=-2)


def test_domain_id_from_the_value_or_the_environment() -> None:
    from viscompass.ros import domain_id

    assert domain_id(5, {}) == 5 and domain_id(None, {}) == 0 and domain_id(None, {"ROS_DOMAIN_ID": "42"}) == 42
    assert domain_id(3, {"ROS_DOMAIN_ID": "42"}) == 3
    with pytest.raises(ViscompassError, match="ROS_DOMAIN_ID 'abc' is not a number"):
        domain_id(None, {"ROS_DOMAIN_ID": "abc"})
    with pytest.raises(ViscompassError, match="domain id 233 is out of range"):
        domain_id(233)


def test_a_parameters_file_with_aliases_or_a_fifo_is_refused(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("a: &a [1, 2, 3]\nviscompass:\n  ros__parameters: {x: *a}\n")
    with pytest.raises(ViscompassError, match=r"uses a YAML alias \(\*a on line 3\)"):
        load_params(path)
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo.yaml")
        with pytest.raises(ViscompassError, match="parameters file .* is a FIFO"):
            load_params(tmp_path / "fifo.yaml")
