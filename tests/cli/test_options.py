"""The CLI's literal choices equal the library's constants; building the parser stays light."""

from __future__ import annotations

import json
import subprocess
import sys

from viscompass.cli import options


def test_literal_choices_equal_the_library_constants() -> None:
    from viscompass.absolute.compass import ESTIMATORS
    from viscompass.features import DEFAULT_MAX_FEATURES, DETECTOR_NAMES
    from viscompass.matching import DEFAULT_RATIO, MATCHER_METHODS
    from viscompass.relative import METHODS, SPARSE_MODES
    from viscompass.ros.params import NODE_NAME
    from viscompass.synthetic.hall.scene import TEST_HEADINGS
    from viscompass.synthetic.uav.flight import LIGHT_NAMES, SCENARIOS
    from viscompass.synthetic.uav.motion import MOTIONS
    from viscompass.synthetic.uav.sensor import SENSORS

    assert tuple(options.DETECTOR_NAMES) == tuple(DETECTOR_NAMES)
    assert options.DEFAULT_MAX_FEATURES == DEFAULT_MAX_FEATURES
    assert tuple(options.ESTIMATORS) == tuple(ESTIMATORS)
    assert tuple(options.MATCHER_METHODS) == tuple(MATCHER_METHODS)
    assert options.DEFAULT_RATIO == DEFAULT_RATIO
    assert tuple(options.RELATIVE_METHODS) == tuple(METHODS)
    assert tuple(options.SPARSE_MODES) == tuple(SPARSE_MODES)
    assert tuple(options.TEST_HEADINGS) == tuple(TEST_HEADINGS)
    assert tuple(options.UAV_SCENARIOS) == tuple(SCENARIOS)
    assert tuple(options.UAV_LIGHTS) == tuple(LIGHT_NAMES)
    assert tuple(options.UAV_MOTIONS) == tuple(MOTIONS)
    assert tuple(options.UAV_SENSORS) == tuple(SENSORS)
    assert options.NODE_NAME == NODE_NAME
    from viscompass.io.live_web import DEFAULT_WEB_PORT

    assert options.DEFAULT_WEB_PORT == DEFAULT_WEB_PORT


HEAVY = ("numpy", "cv2", "sklearn", "scipy", "tqdm", "matplotlib", "rosbags", "cyclonedds", "yaml")

PROBE = """
import json, sys
import viscompass.cli
viscompass.cli.build_parser()
print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)))
"""


def test_building_the_parser_imports_no_heavy_module() -> None:
    result = subprocess.run(
        [sys.executable, "-c", PROBE.format(heavy=HEAVY)], capture_output=True, text=True, check=True, timeout=60
    )
    assert json.loads(result.stdout) == []


def test_a_bad_argument_is_reported_without_heavy_imports() -> None:
    probe = (
        "import sys, viscompass.cli\n"
        "try:\n    viscompass.cli.main(['track', '--fps', 'x'])\n"
        "except SystemExit as e:\n    code = e.code\n"
        f"print(code, sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=60)
    assert result.stdout.split(None, 1) == ["2", "[]\n"]
    assert "argument --fps: invalid float value: 'x'" in result.stderr


def test_negative_comma_values_may_follow_their_option_after_a_space() -> None:
    argv = [
        "predict",
        "--position",
        "-1,2",
        "--mount",
        "-5,10,0",
        "--falls",
        "-.5,3",
        "--ratio",
        "-1",
        "--",
        "--position",
        "-1,2",
    ]
    assert options.attach_negative_values(argv) == [
        "predict", "--position=-1,2", "--mount=-5,10,0", "--falls=-.5,3", "--ratio", "-1", "--", "--position", "-1,2"
    ]  # fmt: skip
    assert options.attach_negative_values(["predict", "--position", "1,2"]) == ["predict", "--position", "1,2"]


def test_predict_position_with_a_space_reaches_the_parser(capsys, tmp_path) -> None:
    from tests.support.cli import assert_user_error, run

    code, _, err = run(capsys, "predict", "--map", str(tmp_path / "none.vcmap"), "x.png", "--position", "-1,2")
    assert_user_error(code, err, "none.vcmap")  # not argparse's bare "expected one argument"
