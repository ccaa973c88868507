"""The DDS tests' network: loopback only (see :mod:`tests.support.netns`)."""

from __future__ import annotations

import os
import warnings

import pytest

from tests.support.netns import LoopbackNetwork, enter_loopback_namespace, interfaces, leave_namespace
from viscompass.ros.dds_camera import loopback_config
from viscompass.ros.rclpy_camera import fastdds_loopback_profile


@pytest.fixture(scope="module")
def loopback_network(tmp_path_factory):
    """Enter a fresh network namespace with only ``lo`` (where allowed) and point both DDS vendors
    at loopback-only configurations, in this process's environment too; undone at the end of the
    module, so that the tests after it (in this pytest-xdist worker) see the namespace they started
    in, with the session's Dask cluster on its 127.0.0.1."""
    root = tmp_path_factory.mktemp("loopback")
    original = enter_loopback_namespace()
    if original is None:
        warnings.warn(
            "no network namespace (needs root on Linux): the DDS tests are confined by their loopback configurations only",
            stacklevel=1,
        )
    else:
        assert interfaces() == ["lo"], interfaces()
    network = LoopbackNetwork(
        original is not None, loopback_config(root / "cyclonedds.xml"), fastdds_loopback_profile(root / "fastdds.xml")
    )
    saved = dict(os.environ)
    os.environ.update(network.environ(0))
    os.environ.pop("ROS_DOMAIN_ID")
    try:
        yield network
    finally:
        os.environ.clear()
        os.environ.update(saved)
        if original is not None:
            leave_namespace(original)
