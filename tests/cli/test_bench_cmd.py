"""``viscompass bench``: every stage timed and compared with the seed's loop."""

from __future__ import annotations

import json

from viscompass.cli import main


def test_bench_runs_and_reports_all_stages(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert (
        main(["-q", "bench", "--detectors", "orb", "--frames", "2", "--repeats", "1", "--features", "300", "-o", str(out)]) == 0
    )
    table = capsys.readouterr().out
    assert "orb" in table and "speedup" in table
    result = json.loads(out.read_text())["results"][0]
    for key in ("detect_ms", "match_ms", "estimate_ms", "seed_loop_ms", "speedup", "median_error_default_deg"):
        assert result[key] > 0
