"""``viscompass ros-node`` bad input: one line, exit code 2, before any transport starts."""

from __future__ import annotations

from tests.support.cli import assert_user_error, run


def test_ros_node_bad_input(capsys, tmp_path, monkeypatch) -> None:
    code, _, err = run(capsys, "ros-node")
    assert_user_error(code, err, "give --map MAP, --relative or --record")
    code, _, err = run(capsys, "ros-node", "--map", str(tmp_path / "none.vcmap"), "--params-file", str(tmp_path / "p.yaml"))
    assert_user_error(code, err, "parameters file", "does not exist")
    (tmp_path / "p.yaml").write_text("visual_compass:\n  ros__parameters:\n    max_age: 0\n")
    code, _, err = run(capsys, "ros-node", "--map", str(tmp_path / "none.vcmap"), "--params-file", str(tmp_path / "p.yaml"))
    assert_user_error(code, err, "max_age > 0")
    code, _, err = run(capsys, "ros-node", "--map", str(tmp_path / "none.vcmap"), "--domain-id", "999")
    assert_user_error(code, err, "domain id 999", "0..232")
    monkeypatch.setenv("ROS_DOMAIN_ID", "abc")
    code, _, err = run(capsys, "ros-node", "--map", str(tmp_path / "none.vcmap"))
    assert_user_error(code, err, "ROS_DOMAIN_ID 'abc'")
    monkeypatch.delenv("ROS_DOMAIN_ID")
    code, _, err = run(capsys, "ros-node", "--map", str(tmp_path / "none.vcmap"))
    assert_user_error(code, err, "none.vcmap")
    code, _, err = run(capsys, "ros-node", "--record", str(tmp_path / "r.vcmap"), "--transport", "rclpy")
    assert_user_error(code, err, "--transport dds")
    (tmp_path / "nan.yaml").write_text("visual_compass:\n  ros__parameters:\n    max_rate: .nan\n")
    code, _, err = run(capsys, "ros-node", "--map", str(tmp_path / "none.vcmap"), "--params-file", str(tmp_path / "nan.yaml"))
    assert_user_error(code, err, "max_rate must be >= 0", "finite")
    code, _, err = run(capsys, "ros-node", "--map", str(tmp_path / "none.vcmap"), "--ros-args", "-p", "max_rate:=5.0")
    assert_user_error(code, err, "--ros-args is read by --transport rclpy only")


def test_ros_node_without_the_extra_prints_only_the_error(capsys, monkeypatch) -> None:
    import sys

    import viscompass.ros

    monkeypatch.setitem(sys.modules, "viscompass.ros.dds", None)  # as without cyclonedds (the [ros] extra)
    monkeypatch.delattr(viscompass.ros, "dds", raising=False)
    code, _, err = run(capsys, "ros-node", "--relative")
    assert_user_error(code, err, "needs cyclonedds", "pip install 'viscompass[ros]'")
    assert "publishing" not in err
    monkeypatch.setitem(sys.modules, "rclpy", None)
    code, _, err = run(capsys, "ros-node", "--relative", "--transport", "rclpy")
    assert_user_error(code, err, "needs a sourced ROS 2 installation")
    assert "publishing" not in err


def test_the_live_page_and_debug_image_options(capsys, tmp_path) -> None:
    code, _, err = run(capsys, "ros-node", "--map", str(tmp_path / "none.vcmap"), "--web", "70000")
    assert_user_error(code, err, "--web 70000 is not a port", "1..65535")
    code, _, err = run(capsys, "ros-node", "--record", str(tmp_path / "r.vcmap"), "--debug-image")
    assert_user_error(code, err, "--debug-image", "recording mode")
    (tmp_path / "rate.yaml").write_text("visual_compass:\n  ros__parameters:\n    debug_image_rate: 0.0\n")
    code, _, err = run(capsys, "ros-node", "--map", str(tmp_path / "none.vcmap"), "--params-file", str(tmp_path / "rate.yaml"))
    assert_user_error(code, err, "debug_image_rate must be > 0")
