"""The filters designed on the tyre model beside those designed on model (3), on the dynamic
car: how often each lets a car out, how low its own barrier falls at the updates, where the
design and the car differ (tyres, speed) and what margin restores them, and what the tyre-aware
filter costs. ``scripts/tyre_filters.py`` is the command; docs/linear_plants.md the results.

Every episode starts in the set of the filter's own design (`start_states`): the tyre-model
LCCBF's S_lc ∩ S~ of the car on the dynamic axis, the mismatched design's own set on the
mismatch rows, with the car's chassis in its own steady cornering at the start's steering.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.evaluation import Cell, policies, summarize
from agents.evaluation.engine import run_numpy
from agents.experiments.adversarial import GROUPS, pooled
from agents.experiments.every_instant import instants_for
from agents.experiments.robustness import price
from lanekeep_env.model import lane, tyre_lane
from lanekeep_env.model.design import LongPeriodWarning

FILTERS = (
    ("cbf", "linear"),
    ("lccbf", "linear"),
    ("bscbf", "linear"),
    ("hocbf", "linear"),
    ("lccbf", "dynamic"),
    ("bscbf", "dynamic"),
)
"""``(barrier, the model it is designed on)``: today's four filters, then the tyre model's."""
SETTINGS = [(V, tyres) for V in (10.0, 20.0, 30.0) for tyres in ("dry", "wet")]
"""The dynamic axis of the robustness map: speed (m/s) and tyres."""
MISMATCHES: dict[str, dict[str, Any]] = {
    **{
        f"dry filter, wet car, {V:g} m/s": {"V": V, "tyres": "wet", "filter_tyres": "dry"}
        for V in (10.0, 20.0, 30.0)
    },
    **{
        f"wet filter, dry car, {V:g} m/s": {"V": V, "tyres": "dry", "filter_tyres": "wet"}
        for V in (10.0, 20.0, 30.0)
    },
    "10 m/s filter, 12 m/s car (dry)": {"V": 12.0, "tyres": "dry", "V_filter": 10.0},
    "20 m/s filter, 24 m/s car (dry)": {"V": 24.0, "tyres": "dry", "V_filter": 20.0},
}
"""The tyre-model LCCBF where its design and the car differ: the Cell arguments."""
MARGINS = (0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)


@dataclass(frozen=True)
class Run:
    """``episodes`` per group (split evenly over its controllers) from ``seed``, at ``dt``."""

    episodes: int
    seed: int
    dt: float


ROBUST_ROUNDS = 100
"""The most rounds of draws `start_states` makes for a set with a floor."""


def start_states(cell: Cell, floor: float = 0.0) -> NDArray[np.float64]:
    """The cell's starts, drawn with its seed from its filter's own initial-state set: of its
    design's car and tyres (the tyre-model LCCBF's set where the filter is of model (3)); with
    a ``floor`` (in ``[0, d)``, ``d`` the tyre lane CBF's level), the states of the tyre-model
    LCCBF's set with both barriers at least ``floor`` (a robust set,
    `tyre_lane.in_own_set`), by rejection from it."""
    design, car = cell.design(), cell.car()
    tyres = design.tyres if design is not None and design.tyres is not None else car.plant.tyres
    own = design.params if design is not None and design.tyres is not None else car.params
    rng = np.random.default_rng(cell.seed)
    if floor == 0.0:
        return lane.sample_initial_states("lccbf", cell.episodes, rng, own, car.u_max, tyres)
    if tyres is None:
        raise ValueError(f"floor={floor}: a floor is for the tyre-model LCCBF's set (tyres)")
    level = tyre_lane.lane_cbf_of(own, tyres, car.u_max).level
    if not 0.0 <= floor < level:
        raise ValueError(f"floor={floor}: must lie in [0, {level:.4g}), the barriers' largest")
    found: list[NDArray[np.float64]] = []
    for _ in range(ROBUST_ROUNDS):
        drawn = lane.sample_initial_states("lccbf", 4 * cell.episodes, rng, own, car.u_max, tyres)
        inside = tyre_lane.in_own_set("lccbf", drawn, own, tyres, car.u_max, None, floor)
        found.append(drawn[inside])
        if sum(map(len, found)) >= cell.episodes:
            return np.concatenate(found)[: cell.episodes]
    raise ValueError(f"floor={floor}: too few states of the set have both barriers above it")


class BarrierMinimum:
    """The lowest value of the filter's own barrier at an update of a running episode that
    started in the filter's own set (barrier >= 0 at the first update: a BSCBF's S_bs is not
    the LCCBF's set the starts are drawn from), and how many did; ``feasible``, the same up to
    each episode's first singular update. An update is where the filter decides: the state
    after an episode's last command is not one."""

    def __init__(self) -> None:
        self.value = np.inf
        self.feasible = np.inf
        self.own: NDArray[np.bool_] | None = None
        self.certified: NDArray[np.bool_] | None = None

    def __call__(self, info: dict[str, Any], running: NDArray[np.bool_]) -> None:
        if self.own is None:
            self.own = np.asarray(info["barrier"]) >= 0.0
            self.certified = self.own.copy()
        assert self.certified is not None
        at = running & info.get("_barrier", running) & self.own
        if at.any():
            self.value = min(self.value, float(np.min(info["barrier"][at])))
        # `feasible`: what the every-instant theorem covers, the updates up to and including
        # an episode's first singular one (its state was reached under certified commands).
        at &= self.certified
        if at.any():
            self.feasible = min(self.feasible, float(np.min(info["barrier"][at])))
        self.certified &= ~(running & np.asarray(info.get("singular", False), dtype=bool))


def quiet(cell_of: Any, /, *args: Any, **kwargs: Any) -> Any:
    """``cell_of(*args, **kwargs)`` with the filters' warnings silenced: the rows count singular
    states, and measure the periods beyond the rule (`LongPeriodWarning`)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", LongPeriodWarning)
        return cell_of(*args, **kwargs)


def measured(cell: Cell, floor: float = 0.0) -> dict[str, Any]:
    """The cell's row, from its filter's own starts (above ``floor``: `start_states`), with
    ``min_barrier`` at the updates."""
    watch = BarrierMinimum()
    policy, starts = policies.cell_policy(cell), start_states(cell, floor)
    stats = quiet(run_numpy, cell=cell, policy=policy, states=starts, watch=watch)
    own = 0 if watch.own is None else int(watch.own.sum())
    lows = {
        "min_barrier": None if np.isinf(watch.value) else watch.value,  # None: no own start
        "min_barrier_feasible": None if np.isinf(watch.feasible) else watch.feasible,
    }
    return {**summarize(cell, stats), **lows, "starts_in_own_set": own}


def group_rows(run: Run, floor: float = 0.0, **kwargs: Any) -> list[dict[str, Any]]:
    """A row per controller group: its controllers' cells pooled, with their barrier minimum;
    from starts above ``floor`` (`start_states`)."""
    rows = []
    for group, controllers in GROUPS.items():
        summaries = [
            measured(
                quiet(
                    Cell,
                    controller=c,
                    model="dynamic",
                    dt=run.dt,
                    seed=run.seed,
                    episodes=run.episodes // len(controllers),
                    **kwargs,
                ),
                floor,
            )
            for c in controllers
        ]
        pooled_row = {**pooled(summaries), **price(summaries[0])}
        for key in ("min_barrier", "min_barrier_feasible"):
            lows = [s[key] for s in summaries if s[key] is not None]
            pooled_row[key] = min(lows) if lows else None
        pooled_row["starts_in_own_set"] = sum(s["starts_in_own_set"] for s in summaries)
        rows.append({"group": group, "dt": run.dt, **kwargs, **pooled_row})
    return rows


def dynamic_axis(run: Run) -> list[dict[str, Any]]:
    """Every filter of `FILTERS` at every setting of `SETTINGS`."""
    rows = []
    for V, tyres in SETTINGS:
        for barrier, model in FILTERS:
            setting: dict[str, Any] = {
                "V": V,
                "tyres": tyres,
                "filter": barrier,
                "filter_model": model,
            }
            rows += [{"part": "dynamic", **r} for r in group_rows(run, **setting)]
    return rows


INSTANT_SPACING = 0.002
"""s between the instants of the every-instant rows: 5 a hold at 0.01 s, 25 at 0.05 s."""


def every_instant_axis(run: Run) -> list[dict[str, Any]]:
    """The tyre-model LCCBF with ``instants=`` (`lanekeep_env.model.linear_every_instant`) at
    every setting of `SETTINGS`: rows of the dynamic axis, beside today's."""
    count = instants_for(run.dt, INSTANT_SPACING)
    rows = []
    for V, tyres in SETTINGS:
        setting: dict[str, Any] = {
            "V": V,
            "tyres": tyres,
            "filter": "lccbf",
            "filter_model": "dynamic",
            "instants": count,
        }
        rows += [{"part": "dynamic", **r} for r in group_rows(run, **setting)]
    return rows


def mismatch_rows(run: Run) -> list[dict[str, Any]]:
    """The tyre-model LCCBF at each of `MISMATCHES`, then at `MARGINS` in turn while a group
    still leaves the lane (a margin that leaves its set empty ends the search with a row that
    says so)."""
    rows = []
    for label, setting in MISMATCHES.items():
        setting = {**setting, "filter": "lccbf", "filter_model": "dynamic"}
        for margin in (0.0, *MARGINS):
            try:
                tried = group_rows(run, **setting, margin=margin)
            except ValueError as error:  # the margin leaves the filter no set to start from
                row = {"margin": margin, "dt": run.dt, "refused": str(error)}
                rows.append({"part": "mismatch", "label": label, **row})
                break
            rows += [{"part": "mismatch", "label": label, **r} for r in tried]
            if all(r["violations"] == 0 for r in tried):
                break
    return rows


def cost_rows(run: Run) -> list[dict[str, Any]]:
    """What each LCCBF costs the nominal and the random controller on its own car, from the
    same starts (the tyre-model set, kept where the kinematic set holds them too): the
    kinematic LCCBF on the kinematic car, the tyre-model LCCBF on the dynamic one (dry)."""
    rows = []
    for V in (10.0, 20.0, 30.0):
        for controller in ("linear", "random"):
            dynamic = quiet(
                Cell,
                controller=controller,
                model="dynamic",
                tyres="dry",
                filter_model="dynamic",
                V=V,
                dt=run.dt,
                seed=run.seed,
                episodes=run.episodes,
            )
            starts = start_states(dynamic)
            starts = starts[np.asarray(lane.in_init_set("lccbf", starts, dynamic.car().params))]
            kinematic = {"model": "linear", "tyres": None, "filter_model": "linear"}
            for changes in (kinematic, {}):
                cell = quiet(dataclasses.replace, dynamic, **changes, episodes=len(starts))
                policy = policies.cell_policy(cell)
                stats = quiet(run_numpy, cell=cell, policy=policy, states=starts)
                rows.append({"part": "cost", **summarize(cell, stats)})
    return rows
