"""Draw the paper's Figures 2-5 from simulations of its scenario (Table I)."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents.controllers.linear import LinearController
from agents.figures import paper_figures, paper_sets  # the plot extra, named if missing
from lanekeep_env.core.params import Params
from lanekeep_env.core.scenario import ATTRACTED_STATES, PAPER_STATES
from lanekeep_env.envs.env import lane_keep_car
from lanekeep_env.model import barriers
from wrappers import FILTERS

Run = tuple[tuple[float, float, float], str | None, float]  # initial state, filter, car's lag
FIG4_STATE = PAPER_STATES["steered-out"]  # one state for every column of Fig. 4 and all of Fig. 5
RUNS: dict[str, Run] = {
    "fig2_no_lag": (PAPER_STATES["crossing"], "cbf", 0.0),
    "fig2_lag": (PAPER_STATES["crossing"], "cbf", Params.xi),
    "nominal": (FIG4_STATE, None, Params.xi),
    "lccbf": (FIG4_STATE, "lccbf", Params.xi),
    "bscbf": (FIG4_STATE, "bscbf", Params.xi),
    "hocbf": (FIG4_STATE, "hocbf", Params.xi),
} | {  # the gray trajectories of Fig. 4(a,b): from outside the safe domain, attracted into it
    f"gray_{filt}_{k}": (state, filt, Params.xi)
    for filt in ("lccbf", "bscbf")
    for k, state in enumerate(ATTRACTED_STATES)
}
Figure = Callable[[dict[str, np.ndarray], Path], tuple[Path, Mapping[str, object]]]
FIGURES: tuple[Figure, ...] = (
    paper_sets.figure_2,
    paper_sets.figure_3,
    paper_figures.figure_4,
    paper_figures.figure_5,
)


def simulate(out: Path, dt: float) -> Path:
    """Run every entry of RUNS and save its arrays as ``<run>/<array>`` in one npz file."""
    # Any, not np.ndarray: numpy's stub would also match the mapping to savez's allow_pickle
    arrays: dict[str, Any] = {}
    for name, (state, filt, xi) in RUNS.items():
        arrays |= {f"{name}/{key}": value for key, value in run(state, filt, xi, dt).items()}
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, **arrays)
    print(f"wrote {out}")
    return out


def run(
    state: tuple[float, float, float], filt: str | None, xi: float, dt: float
) -> dict[str, np.ndarray]:
    """One episode of (4) under ``filt``, stopped after the filter's first singular step.

    ``states`` has one row more than the per-step arrays, whose entry k is the command and
    barrier at ``states[k]``. The episode goes on out of the lane, so that the figures can show
    how far the nominal car leaves it.
    """
    env = gym.make("LaneKeepLag-v0", xi=xi, dt=dt, terminate_on_violation=False)
    safety = None if filt is None else FILTERS[filt](env, sampled=False)
    if safety is not None:
        env = safety
    car = lane_keep_car(env, "reproduce_paper.run")
    obs, info = env.reset(options={"state": state})
    rows: dict[str, list[Any]] = {"states": [car.state.copy()], "h": [info["h"]]}
    policy, done = LinearController(), False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the singularity is what is drawn
        while not done:
            action = policy.predict(obs)[0]
            obs, _, terminated, truncated, info = env.step(action)
            singular = bool(info.get("singular", False))
            done = terminated or truncated or singular
            for key, value in (
                ("states", car.state.copy()),
                ("h", info["h"]),
                ("margin", info["margin"]),
                ("u_sent", info["u"]),
                ("u_nominal", info.get("u_nominal", float(action[0]))),
                ("barrier", info.get("barrier", np.nan)),
                ("singular", singular),
            ):
                rows.setdefault(key, []).append(value)
    arrays = {key: np.array(value) for key, value in rows.items()}
    arrays["times"] = dt * np.arange(len(arrays["states"]))
    if safety is not None:  # (11) with the filter's own model
        arrays["u_safe"] = safe_command(safety.barrier_name, arrays["states"][:-1], safety.params)
    return arrays


def safe_command(filt: str, states: np.ndarray, p: Params) -> np.ndarray:
    """The safe controller (11), ``-(L_F h + gamma h) / L_G h``, at each state (infinite where
    L_G h = 0)."""
    b = barriers.BARRIERS[filt].with_lie(states, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(-(b.lf + p.gamma * b.h) / b.lg)  # an array: a batch of states


def reproduce(figures: Path, results: Path, dt: float) -> dict[str, Mapping[str, object]]:
    """Simulate every run into ``results/paper_trajectories.npz``, then draw each figure from
    that file into ``figures``; returns what each figure drew (the data behind its panels)."""
    saved = simulate(results / "paper_trajectories.npz", dt)
    figures.mkdir(parents=True, exist_ok=True)
    data = dict(np.load(saved))
    drawn: dict[str, Mapping[str, object]] = {}
    for draw in FIGURES:
        path, drawn[draw.__name__] = draw(data, figures)
        print(f"wrote {path}")
    return drawn
