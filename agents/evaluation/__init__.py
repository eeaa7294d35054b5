"""Violation rates of a controller under a filter: a `Cell` is one evaluation,
`evaluate` runs it (numpy or fused path) and `summarize` makes its row."""

from agents.evaluation.cells import FILTER_NAMES, U_MAX, Cell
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

__all__ = [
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
    "run_numpy",
    "runs_fused",
    "summarize",
]
