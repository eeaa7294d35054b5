"""The parts of ``scripts/tyre_filters.py`` that are rows, and what makes each at a period."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from agents.experiments import tyre_filters, tyre_remedies
from agents.experiments.tyre_filters import Run

PART_ROWS: dict[str, Callable[[Run], list[dict[str, Any]]]] = {
    "dynamic": tyre_filters.dynamic_axis,
    "every_instant": tyre_filters.every_instant_axis,
    "remedies": tyre_remedies.remedy_rows,
    "mismatch": tyre_filters.mismatch_rows,
    "cost": tyre_filters.cost_rows,
}


def part_rows(parts: list[str], run: Run) -> list[dict[str, Any]]:
    """The rows of each part named in ``parts`` (of `PART_ROWS`) at ``run``, in that order: a
    function of a module, so that a process pool can run a period each."""
    return [row for part in parts for row in PART_ROWS[part](run)]
