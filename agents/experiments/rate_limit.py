"""Which states LCCBF can serve on a car whose steering motor is rate-limited: today's filter
beside the every-instant one that respects the limit (``steer_rate_max=``), on the env's
rate-limited car, from the same states of S_lc ∩ S~, under worst-case commands; and the
rate-invariant one (``rate_invariant=True``) from states of its proven set."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from agents.experiments.every_instant import PATTERNS, commands
from lanekeep_env.core.limits import DEFAULT_DELTA_MAX, steering_limit
from lanekeep_env.core.params import Params
from lanekeep_env.model import lane
from lanekeep_env.model.design import design_filter
from wrappers import vector as vector_filters

FILTERS = ("LCCBF", "rate-aware LCCBF")
INVARIANT = "rate-invariant LCCBF, from its set"


def episodes(
    rate: float,
    dt: float,
    count: int,
    starts: NDArray,
    aware: bool,
    args: Any,
    invariant: bool = False,
) -> dict[str, NDArray]:
    """Per car (each start under each of `PATTERNS`, stacked), over ``args.duration`` s on the
    rate-limited vector env: whether it left the lane, whether an update was singular, its
    least h, its share of steps the filter acted on, and (``invariant``) the least value of
    the invariant set's barrier at the updates."""
    n = len(starts) * len(PATTERNS)
    venv = gym.make_vec(
        "LaneKeepLag-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        dt=dt,
        steer_rate_max=rate,
        terminate_on_violation=False,
        time_limit=args.duration,
    )
    env = vector_filters.LCCBFFilter(
        venv,
        instants=count if aware else None,
        steer_rate_max=rate if aware else None,
        rate_invariant=invariant,
    )
    env.reset(seed=args.seed, options={"state": np.tile(starts, (len(PATTERNS), 1))})
    rng, u_max = np.random.default_rng(args.seed + 1), steering_limit(DEFAULT_DELTA_MAX)
    out, singular = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    min_h, active, min_in_set = np.full(n, np.inf), np.zeros(n), np.full(n, np.inf)
    kept = env.design.invariant_set() if invariant else None
    steps = round(args.duration / dt)
    with warnings.catch_warnings():  # singular states are counted, not warned of
        warnings.simplefilter("ignore", RuntimeWarning)
        for k in range(steps):
            u_d = commands(k, dt, u_max, rng, len(starts))
            _, _, _, _, info = env.step(u_d[:, None])
            out |= info["violation"]
            singular |= info["singular"]
            min_h = np.minimum(min_h, info["h"])
            active += info["filter_active"]
            if kept is not None:
                min_in_set = np.minimum(min_in_set, kept.value(tuple(env.car.state.T)))
    env.close()
    cars = {"out": out, "singular": singular, "min_h": min_h, "active": active / steps}
    return cars | ({"min_in_set": min_in_set} if invariant else {})


def row(rate: float, name: str, cars: dict[str, NDArray], n: int) -> dict[str, Any]:
    """A table row: episodes out, singular, and out without a singular update (which the
    theorem excludes for the rate-aware filter), the least h of the clean episodes, and the
    share of the starts served (no singular update under any pattern)."""
    clean = ~cars["singular"]
    served = np.all(clean.reshape(len(PATTERNS), n), axis=0)
    return {
        "rate": rate,
        "filter": name,
        "episodes": len(clean),
        "out": int(cars["out"].sum()),
        "singular": int(cars["singular"].sum()),
        "out_clean": int((cars["out"] & clean).sum()),
        "min_h_clean": float(np.min(cars["min_h"][clean], initial=np.inf)),
        "active": float(np.mean(cars["active"])),
        "served": float(np.mean(served)),
        "served_mask": served.tolist(),
    }


def starts_of(args: Any) -> NDArray:
    """``args.states`` starts drawn from S_lc ∩ S~ (Table I), the same at every rate."""
    u_max = steering_limit(DEFAULT_DELTA_MAX)
    rng = np.random.default_rng(args.seed)
    return lane.sample_initial_states("lccbf", args.states, rng, Params(), u_max)


def compare(rate: float, dt: float, count: int, starts: NDArray, args: Any) -> list[dict[str, Any]]:
    """Both filters' rows at one rate, from the same starts, and the rate-invariant filter's
    from as many states of its own set (`invariant_row`)."""
    rows = [
        row(rate, name, episodes(rate, dt, count, starts, aware, args), len(starts))
        for name, aware in zip(FILTERS, (False, True), strict=True)
    ]
    return [*rows, invariant_row(rate, dt, count, starts, args)]


def invariant_row(rate: float, dt: float, count: int, starts: NDArray, args: Any) -> dict[str, Any]:
    """The rate-invariant filter from ``len(starts)`` states drawn uniformly in its set, with
    the set itself (``X``, ``level``: for the figure) and the share of ``starts`` (of
    S_lc ∩ S~) that lie in it."""
    design = design_filter(
        "lccbf",
        Params(),
        dt,
        steering_limit(DEFAULT_DELTA_MAX),
        instants=count,
        steer_rate_max=rate,
        rate_invariant=True,
    )
    kept = design.invariant_set()
    own = kept.sample(len(starts), np.random.default_rng(args.seed + 2))
    cars = episodes(rate, dt, count, own, True, args, invariant=True)
    return row(rate, INVARIANT, cars, len(own)) | {
        "min_in_set": float(np.min(cars["min_in_set"])),
        "set_share": float(np.mean(kept.contains(starts))),
        "set": {"X": kept.X.tolist(), "level": kept.level, "K": kept.K.tolist()},
    }


COLUMNS = [
    ("rate (rad/s)", lambda r: f"{r['rate']:g}"),
    ("filter", lambda r: r["filter"]),
    ("episodes", lambda r: r["episodes"]),
    ("out", lambda r: r["out"]),
    ("singular", lambda r: r["singular"]),
    ("out, never singular", lambda r: r["out_clean"]),
    ("min h, never singular", lambda r: f"{r['min_h_clean']:+.1e}"),
    ("active", lambda r: f"{r['active']:.3f}"),
    ("served", lambda r: f"{r['served']:.3f}"),
    ("in its set", lambda r: f"{r['set_share']:.3f}" if "set_share" in r else ""),
]
"""The table's columns."""
