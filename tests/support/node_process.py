"""A ``viscompass ros-node`` subprocess in the DDS tests: stop it, wait for what it should do."""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest


def stop_node(proc: subprocess.Popen, sig: int = signal.SIGTERM) -> int:
    """Send ``sig`` and return the exit code; a node that does not stop within 20 s fails the test."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            return proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
            pytest.fail("the node did not stop on a signal")
    return proc.returncode


def wait_for(predicate: Callable[[], object], timeout: float, what: str, proc: subprocess.Popen, log: Path) -> None:
    """Poll ``predicate`` until it holds; fail with the node's log if it exits or ``timeout`` passes."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            pytest.fail(f"the node exited ({proc.returncode}) while waiting for {what}:\n{log.read_text()}")
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}:\n{log.read_text()}")
        time.sleep(0.05)
