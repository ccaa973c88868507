"""A RoboCup kid-size hall rendered by ray casting from real photographs (the absolute compass's test scene)."""

from .game import GameConditions, apply_game_conditions, random_game_conditions
from .geometry import HallConfig, field_grid
from .scene import HallScene, HallSets, render_hall_dataset, render_hall_sets
from .walk import Walk, WalkSpec, plan_walk, render_walk

__all__ = [
    "GameConditions",
    "HallConfig",
    "HallScene",
    "HallSets",
    "Walk",
    "WalkSpec",
    "apply_game_conditions",
    "field_grid",
    "plan_walk",
    "random_game_conditions",
    "render_hall_dataset",
    "render_hall_sets",
    "render_walk",
]
