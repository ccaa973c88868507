"""The sweep tests' inputs and their serial reference, made once per session."""

from __future__ import annotations

import pytest

from tests.support.sweeps import write_sequence, write_spec, write_test_set
from viscompass.evaluation.sweep import run_sweep

#: One calibrated cell besides the grid: its metrics are those of ``eval --calibrate``.
CALIBRATED = "cells: [{features: 200, calibrate: true}]\n"


@pytest.fixture(scope="session")
def sweep_inputs(tmp_path_factory, panorama, small_camera, small_map_dataset):
    """(map set, test set of 6 views, sequence of 10 frames)."""
    root = tmp_path_factory.mktemp("sweep")
    test_set = write_test_set(root / "test", panorama, small_camera)
    return small_map_dataset, test_set, write_sequence(root / "seq")


@pytest.fixture(scope="session")
def sweep_serial(tmp_path_factory, sweep_inputs):
    """(spec, output folder, run) of the sweep in process (the reference): 4 grid cells, the
    calibrated cell and 2 track cells, with its report."""
    root = tmp_path_factory.mktemp("serial")
    spec = write_spec(root / "spec.yaml", *sweep_inputs, extra=CALIBRATED)
    return spec, root / "out", run_sweep(spec, root / "out", workers=0)
