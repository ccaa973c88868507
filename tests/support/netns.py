"""Loopback-only DDS for the tests: a fresh network namespace where the kernel allows it, and
configurations that bind and send on 127.0.0.1 only, for both vendors, always.

- **Namespace** (Linux, root, as in CI): :func:`enter_loopback_namespace` moves the calling thread
  into a new network namespace whose only interface is ``lo`` (brought up). The DDS participants
  the test process creates from that thread, and every process it starts, live there: nothing
  they send can leave the machine. :func:`leave_namespace` returns.
- **Configurations** (everywhere, inside the namespace too): Cyclone DDS on ``lo`` with unicast
  discovery on 127.0.0.1 and no multicast (:func:`viscompass.ros.dds_camera.loopback_config`);
  Fast DDS with one UDPv4 transport whitelisting 127.0.0.1, no built-in transports (so no shared
  memory either) and 127.0.0.1 as its only initial peer
  (:func:`viscompass.ros.rclpy_camera.fastdds_loopback_profile`).
"""

from __future__ import annotations

import ctypes
import fcntl
import os
import socket
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

CLONE_NEWNET = 0x40000000
SIOCGIFFLAGS, SIOCSIFFLAGS, IFF_UP = 0x8913, 0x8914, 0x1


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None, use_errno=True)


def _bring_up(name: str) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        ifreq = struct.pack("16sH22x", name.encode(), 0)
        flags = struct.unpack("16sH22x", fcntl.ioctl(sock, SIOCGIFFLAGS, ifreq))[1]
        fcntl.ioctl(sock, SIOCSIFFLAGS, struct.pack("16sH22x", name.encode(), flags | IFF_UP))


def enter_loopback_namespace() -> int | None:
    """Move this thread into a new network namespace with only ``lo`` up; returns a descriptor of
    the namespace it was in (for :func:`leave_namespace`), or ``None`` where that is not allowed."""
    if sys.platform != "linux" or os.geteuid() != 0:
        return None
    original = os.open("/proc/thread-self/ns/net", os.O_RDONLY)
    if _libc().unshare(CLONE_NEWNET) != 0:
        os.close(original)
        return None
    try:
        _bring_up("lo")
    except OSError:
        leave_namespace(original)
        return None
    return original


def leave_namespace(original: int) -> None:
    """Return this thread to the namespace :func:`enter_loopback_namespace` left."""
    try:
        if _libc().setns(original, CLONE_NEWNET) != 0:
            raise OSError(ctypes.get_errno(), "setns failed")
    finally:
        os.close(original)


def interfaces() -> list[str]:
    """The network interfaces this thread sees."""
    return sorted(name for _, name in socket.if_nameindex())


@dataclass(frozen=True)
class LoopbackNetwork:
    """Where the DDS tests run: ``namespace`` says whether a fresh network namespace holds them."""

    namespace: bool
    cyclone_config: Path
    fastdds_profile: Path

    def environ(self, domain: int) -> dict[str, str]:
        """The environment of a process on this network: both vendors' loopback configurations
        (Fast DDS 2 reads ``FASTRTPS_DEFAULT_PROFILES_FILE``, 3 ``FASTDDS_DEFAULT_PROFILES_FILE``),
        ``rmw_fastrtps_cpp`` and the domain; ROS 2's discovery-range variables are removed, as
        they would replace the profile's peers."""
        env = {
            k: v
            for k, v in os.environ.items()
            if k not in ("ROS_LOCALHOST_ONLY", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")
        }
        env.update(
            CYCLONEDDS_URI=self.cyclone_config.as_uri(),
            FASTDDS_DEFAULT_PROFILES_FILE=str(self.fastdds_profile),
            FASTRTPS_DEFAULT_PROFILES_FILE=str(self.fastdds_profile),
            RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
            ROS_DOMAIN_ID=str(domain),
        )
        return env
