"""The robustness map's gust and rate axes on the dynamic car, with the tyre-model remedies:
today's tyre-model LCCBF beside its every-instant form given the gusts' bound (with its buffer,
`lanekeep_env.model.tyre_instants.lccbf_buffer`), with the input-to-state-safe term, or given
the car's rate. ``scripts/tyre_filters.py --parts remedies`` is the command; docs/
linear_plants.md, "Gusts and rate limits on the dynamic car", the results.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from agents.evaluation import Cell
from agents.experiments.every_instant import instants_for
from agents.experiments.tyre_filters import INSTANT_SPACING, Run, group_rows, quiet
from lanekeep_env.model import tyre_instants

REMEDY_CAR: dict[str, Any] = {
    "V": 20.0,
    "tyres": "dry",
    "filter": "lccbf",
    "filter_model": "dynamic",
}
"""The car of the remedies' rows: the dynamic axis's 20 m/s on dry tyres, its own filter."""
ISSF_EPSILON = 0.3
"""The input-to-state-safe term's `eps_0` (s/m^2) on the dynamic car: of 0.01, 0.1, 0.3, 1, 3
and 10, tried on 40 episodes a group at gusts of 0.2 and 0.5 m/s (dt = 0.01 s), the only one
with no episode singular at both (0.01 and 0.1 raise the floor beyond reach, 1 and more leave
the car too little room). Model (3)'s is 0.1 (`agents.experiments.remedies.ISSF_EPSILON`)."""
REMEDY_AXES: dict[str, list[dict[str, Any]]] = {
    "disturbance": [{"disturbance": D} for D in (0.1, 0.2, 0.5, 1.0)],
    "rate": [{"steer_rate_max": r} for r in (2.0, 1.0, 0.5)],
}
"""The map's gust (m/s) and rate (rad/s) axes on the dynamic car: the car's `Cell` arguments."""


class Remedy(NamedTuple):
    """A row's filter: its label, the every-instant filter's options (beside ``instants=``) at
    a setting's car (None: today's filter), and whether it starts from the bound-given filter's
    robust set (`robust_floor`) instead of S_lc ∩ S~."""

    label: str
    options: Callable[[dict[str, Any]], dict[str, Any]] | None
    from_robust_set: bool = False


def _bound(car: dict[str, Any]) -> dict[str, Any]:
    return {"disturbance_bound": car["disturbance"]}


TODAY = Remedy("today", None)
REMEDIES: dict[str, list[Remedy]] = {
    "disturbance": [
        TODAY,
        Remedy("bound given", _bound),
        Remedy("ISSf", lambda car: {"issf_epsilon": ISSF_EPSILON}),
        Remedy("today", None, from_robust_set=True),
        Remedy("bound given", _bound, from_robust_set=True),
    ],
    "rate": [
        TODAY,
        Remedy("rate-aware", lambda car: {"filter_steer_rate_max": car["steer_rate_max"]}),
    ],
}
"""Each axis's rows at a setting, in order."""


def robust_floor(run: Run, car: dict[str, Any]) -> float:
    """The buffer ``c_D`` of the bound-given every-instant filter at the gusts of ``car``
    (`tyre_instants.lccbf_buffer`), the floor of its robust set; a ValueError where its design
    is refused (the buffer leaves it no state)."""
    made = _cell(run, car, {**_bound(car), "instants": instants_for(run.dt, INSTANT_SPACING)})
    design = made.design()
    assert design is not None and design.linear_instants is not None  # an every-instant LCCBF
    return design.linear_instants.buffer


def _cell(run: Run, car: dict[str, Any], options: dict[str, Any]) -> Cell:
    return quiet(Cell, model="dynamic", dt=run.dt, **REMEDY_CAR, **car, **options)


def remedy_rows(run: Run) -> list[dict[str, Any]]:
    """The rows of `REMEDIES` along `REMEDY_AXES` (the every-instant filters' instants
    `INSTANT_SPACING` apart), each group from the same starts: S_lc ∩ S~, or the robust set
    (both barriers above `robust_floor`); a row that says so where the bound-given filter, and
    with it its robust set, is refused."""
    count = instants_for(run.dt, INSTANT_SPACING)
    rows = []
    for axis, cars in REMEDY_AXES.items():
        for car in cars:
            for remedy in REMEDIES[axis]:
                own = {} if remedy.options is None else {**remedy.options(car), "instants": count}
                head = {
                    "part": "remedies",
                    "axis": axis,
                    "remedy": remedy.label,
                    "robust_set": remedy.from_robust_set,
                }
                try:  # the designs the rows need, built before any episode runs
                    floor = robust_floor(run, car) if remedy.from_robust_set else 0.0
                    _cell(run, car, own).design()
                except tyre_instants.UnservedError as error:  # the bound leaves the filter no state
                    refused = {"refused": str(error), "buffer": error.buffer, "level": error.level}
                    rows.append({**head, "dt": run.dt, **car, **refused})
                    continue
                found = group_rows(run, floor, **REMEDY_CAR, **car, **own)
                rows += [{**head, "start_floor": floor, **r} for r in found]
    return rows
