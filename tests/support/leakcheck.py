"""Does anything leave loopback? ``python -m tests.support.leakcheck confined|default`` in a
fresh network namespace (``unshare -n``; run by ``tests/ros/test_rclpy_camera.py``).

It gives the namespace a second, real interface (one end of a veth pair, 10.231.0.1/24, the
default route, so multicast and every other address would go out there; IPv4 only, as the
kernel's IPv6 neighbour discovery would send on it by itself), then runs a Cyclone
DDS participant (this process, :func:`viscompass.ros.dds.participant`) and an rclpy talker
(``rmw_fastrtps_cpp``, a subprocess) publishing ``sensor_msgs/Image`` to it for a few seconds,
with the loopback configurations (``confined``) or the vendors' defaults (``default``, the
control that shows the check can fail). Prints one JSON line: the packets sent on the veth end
and the images received.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TALKER = """
import time, rclpy
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Image
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node("vc_leak_talker")
pub = node.create_publisher(Image, "/vc_leak/image_raw", qos_profile_sensor_data)
deadline = time.monotonic() + float(__import__("sys").argv[1])
while time.monotonic() < deadline:
    pub.publish(Image(height=4, width=4, encoding="mono8", step=4, data=bytes(16)))
    rclpy.spin_once(node, timeout_sec=0.05)
rclpy.try_shutdown()
"""


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True)


def main(mode: str, seconds: float = 4.0) -> dict[str, int]:
    _ip("link", "set", "lo", "up")
    _ip("link", "add", "vcleak0", "type", "veth", "peer", "name", "vcleak1")
    for end in ("vcleak0", "vcleak1"):  # no IPv6 there: the kernel's own neighbour discovery would count
        Path(f"/proc/sys/net/ipv6/conf/{end}/disable_ipv6").write_text("1")
    _ip("addr", "add", "10.231.0.1/24", "dev", "vcleak0")
    _ip("link", "set", "vcleak0", "up")
    _ip("link", "set", "vcleak1", "up")
    _ip("route", "add", "default", "via", "10.231.0.2")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("CYCLONEDDS", "FAST", "ROS_"))}
    env.update(RMW_IMPLEMENTATION="rmw_fastrtps_cpp", ROS_DOMAIN_ID="17")
    work = Path(tempfile.mkdtemp(prefix="vcleak"))
    if mode == "confined":
        from viscompass.ros.dds_camera import loopback_config
        from viscompass.ros.rclpy_camera import fastdds_loopback_profile

        env["CYCLONEDDS_URI"] = loopback_config(work / "cyclonedds.xml").as_uri()
        env["FASTDDS_DEFAULT_PROFILES_FILE"] = env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(
            fastdds_loopback_profile(work / "fastdds.xml")
        )
    os.environ.clear()
    os.environ.update(env)
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from viscompass.ros import messages as m
    from viscompass.ros.dds import SENSOR_DATA_QOS, participant

    dp = participant(17)
    reader = DataReader(dp, Topic(dp, "rt/vc_leak/image_raw", m.Image), qos=SENSOR_DATA_QOS)
    talker = subprocess.Popen([sys.executable, "-c", TALKER, str(seconds)], env=env)
    received, deadline = 0, time.monotonic() + seconds + 10.0
    while talker.poll() is None and time.monotonic() < deadline:
        received += len(reader.take(N=32))
        time.sleep(0.05)
    if talker.poll() is None:
        talker.kill()
    talker.wait(5)
    received += len(reader.take(N=32))
    return {"veth_tx_packets": _tx_packets("vcleak0"), "images_received": received}


def _tx_packets(interface: str) -> int:
    """Packets sent on ``interface`` (``/proc/self/net/dev`` is this namespace's; ``/sys`` is not)."""
    for line in Path("/proc/self/net/dev").read_text().splitlines():
        name, _, fields = line.partition(":")
        if name.strip() == interface:
            return int(fields.split()[9])
    raise LookupError(interface)


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1])), flush=True)
