"""The examples in the numeric core's docstrings run and hold."""

from __future__ import annotations

import doctest
import importlib

import pytest

#: Modules whose docstrings carry examples.
MODULES = [
    "viscompass.geometry",
    "viscompass.camera",
    "viscompass.inputs",
    "viscompass.matching",
    "viscompass.absolute.estimators",
    "viscompass.absolute.planar",
    "viscompass.absolute.pose_estimator",
    "viscompass.relative.angles",
    "viscompass.relative.increments",
    "viscompass.relative.robust",
    "viscompass.relative.similarity",
    "viscompass.fusion.likelihood",
    "viscompass.fusion.heading_filter",
    "viscompass.ros.tf",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
    assert result.attempted >= 1, f"{name} has no docstring examples"
