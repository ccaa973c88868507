"""``viscompass.evaluation.benchmark.run_bench``: the benchmark without the CLI."""

from __future__ import annotations

import pytest

from viscompass.errors import ViscompassError
from viscompass.evaluation.benchmark import format_table, results_dict, run_bench


def test_run_bench_gives_a_result_per_detector_and_the_setup():
    infos: list[str] = []
    results, setup = run_bench(detectors=["orb"], features=200, frames=2, repeats=1, info=infos.append)
    assert [r.detector for r in results] == ["orb"]
    assert setup["frames"] == 2 and setup["size"] == [640, 480] and setup["map_images"] == 16
    assert len(infos) == 1 and infos[0].startswith("rendering 16 map views and 2 query views from ")
    assert "orb" in format_table(results) and results_dict(results, setup)


@pytest.mark.parametrize("options", [{"frames": 0}, {"repeats": 0}, {"features": 0}])
def test_counts_below_one_are_refused(options):
    with pytest.raises(ViscompassError, match="must be at least 1"):
        run_bench(**options)
