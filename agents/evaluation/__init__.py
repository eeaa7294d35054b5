"""Violation rates of a controller under a filter: a `Cell` is one evaluation,
`evaluate` runs it (numpy or fused path) and `summarize` makes its row."""

from agents.evaluation.cells import CAR_PARAMETERS, FILTER_NAMES, U_MAX, Cell
from agents.evaluation.engine import (
    CONTROLLERS,
    PATHS,
    check_observation,
    episode_roads,
    evaluate,
    initial_states,
    observation_preview,
    run_numpy,
    runs_fused,
    summarize,
)
from agents.evaluation.policies import warn_unseen_road
from agents.evaluation.roads import read_road_file

__all__ = [
    "CAR_PARAMETERS",
    "CONTROLLERS",
    "FILTER_NAMES",
    "PATHS",
    "U_MAX",
    "Cell",
    "check_observation",
    "episode_roads",
    "evaluate",
    "initial_states",
    "observation_preview",
    "read_road_file",
    "run_numpy",
    "runs_fused",
    "summarize",
    "warn_unseen_road",
]
