"""A real Dask cluster for the tests: a ``dask scheduler`` and ``dask worker`` processes on
127.0.0.1 (no dashboard, bounded, stopped at the end), shared by the tests of a session."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import viscompass

START_TIMEOUT_S = 60


def _env() -> dict[str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(Path(viscompass.__file__).parents[1]), env.get("PYTHONPATH", "")])
    return env


def _spawn(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(args, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


def spawn_worker(address: str) -> subprocess.Popen:
    """One more ``dask worker`` process (one thread, no nanny) joining the scheduler at ``address``."""
    return _spawn(
        [sys.executable, "-m", "distributed.cli.dask_worker", address, "--host", "127.0.0.1", "--nthreads", "1",
         "--no-nanny", "--no-dashboard", "--death-timeout", "30"]
    )  # fmt: skip


def wait_for_workers(address: str, count: int) -> None:
    from distributed import Client

    with Client(address, timeout=START_TIMEOUT_S) as client:
        client.wait_for_workers(count, timeout=START_TIMEOUT_S)


def stop(procs: list[subprocess.Popen]) -> None:
    """SIGTERM, then SIGKILL after 5 s, to each process group."""
    for proc in reversed(procs):
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(timeout=5)  # a scheduler with a worker lost may wait for it longer: then kill
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _scheduler_address(info: Path, deadline: float) -> str:
    """The address in the scheduler file, once it is whole: dask writes it in place, so a
    reader can find it there but still empty or cut short."""
    while True:
        try:
            return str(json.loads(info.read_text())["address"])
        except (OSError, ValueError, KeyError):
            if time.monotonic() >= deadline:
                raise
            time.sleep(0.1)


@contextmanager
def running_cluster(root: Path, workers: int = 2) -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """(scheduler address, the worker processes) of a scheduler and ``workers`` workers."""
    info = root / "scheduler.json"
    procs = [
        _spawn(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(info), "--idle-timeout", "600"]
        )
    ]  # fmt: skip
    try:
        address = _scheduler_address(info, time.monotonic() + START_TIMEOUT_S)
        assert address.startswith("tcp://127.0.0.1:")
        procs += [spawn_worker(address) for _ in range(workers)]
        wait_for_workers(address, workers)
        yield address, procs[1:]
    finally:
        stop(procs)
