"""The examples are real programs: run them."""

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quickstart_predicts_headings(tmp_path, capsys):
    results = load("quickstart").main(tmp_path, size=(320, 240), queries=3)
    assert (tmp_path / "quickstart.vcmap").is_file()
    assert capsys.readouterr().out.startswith(f"saved the map to {tmp_path / 'quickstart.vcmap'}\n")
    for truth, predicted, confidence in results:
        assert predicted is not None and abs((predicted - truth + 180) % 360 - 180) < 2.0
        assert confidence > 0.5


def test_readme_picture_is_a_small_image_of_a_correct_answer(tmp_path, capsys):
    out = tmp_path / "view.jpg"
    truth, predicted, confidence = load("readme_picture").main(out, size=(240, 180))
    assert predicted is not None and abs((predicted - truth + 180) % 360 - 180) < 10.0 and confidence > 0.5
    assert 5_000 < out.stat().st_size < 150_000 and capsys.readouterr().out.startswith(f"wrote {out}")


def test_the_shipped_readme_picture_is_small():
    picture = EXAMPLES.parent / "docs" / "images" / "hall_view.jpg"
    assert picture.stat().st_size < 150_000
