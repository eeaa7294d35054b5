"""The one adversarial command set, the controller groups the experiments report, and a cell
run quietly to its row.

The adversarial commands are full lock either way (``limit``, ``limit:-1``) and bang-bang
every 0.2 s and every 1 s: a quarter of a group's episodes each. Next to them the nominal
controller (4) (``linear``) forms a group of its own.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

from agents import evaluation
from agents.controllers.rollout import Policy

ADVERSARIAL = ("limit", "limit:-1", "bangbang:0.2", "bangbang:1")
"""Full lock to the left and to the right, and bang-bang switching every 0.2 s and 1 s."""
GROUPS = {"linear": ("linear",), "adversarial": ADVERSARIAL}
"""The controller groups of a table: the nominal controller, and the adversarial commands."""


def check_episodes(episodes: int, flag: str = "--episodes") -> None:
    """A ValueError unless ``episodes`` splits evenly over the adversarial commands."""
    if episodes < len(ADVERSARIAL) or episodes % len(ADVERSARIAL):
        raise ValueError(
            f"{flag} {episodes}: must be a positive multiple of "
            f"{len(ADVERSARIAL)}, one share for each adversarial command"
        )


def run_cell(
    cell: evaluation.Cell, policy: Policy | None = None, path: str = "auto"
) -> dict[str, Any]:
    """The cell's row (`agents.evaluation.summarize`), with the filters' warnings of a
    singular state silenced: the rows count those states."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return evaluation.summarize(cell, evaluation.evaluate(cell, policy, path))


def group_summaries(
    cell_of: Callable[[str, int], evaluation.Cell],
    episodes: int,
) -> dict[str, list[dict[str, Any]]]:
    """Each group's rows: ``cell_of(controller, episodes)`` for each of its controllers, the
    group's ``episodes`` shared evenly among them."""
    return {
        group: [run_cell(cell_of(c, episodes // len(controllers))) for c in controllers]
        for group, controllers in GROUPS.items()
    }


def pooled(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    """The statistics of several cells as one: counts added, extremes of extremes."""
    episodes = sum(s["episodes"] for s in summaries)
    return {
        "episodes": episodes,
        "violations": sum(s["violations"] for s in summaries),
        "violation_rate": sum(s["violations"] for s in summaries) / episodes,
        "min_h": min(s["min_h"] for s in summaries),
        "singular": sum(round(s["singular_rate"] * s["episodes"]) for s in summaries),
        "max_abs_delta_deg": max(s["max_abs_delta_deg"] for s in summaries),
    }
