"""Draw the paper's Figures 2-5 from simulations of its scenario (Table I).

First simulates the recorded initial states of ``lanekeep_env.scenario`` with the nominal
controller (4) and each filter, using the paper's instantaneous filter (10)-(11), and saves the
trajectories to ``<results>/paper_trajectories.npz``; then draws every figure from that file
into ``--figures`` (``paper_sets.py`` draws Figs. 2-3, ``paper_figures.py`` Figs. 4-5):

* fig2_lag_free_cbf.png: S and the lag-free filter with and without lag; S~ = S x R;
* fig3_safe_sets.png: S_lc (for several lags), S_bs and S_ho against S~, sliced at e = 0 and
  stacked over e, with the safe domains in green;
* fig4_trajectories.png: the filters' trajectories over their sets from one state, with gray
  ones from outside the safe domains; steering and barriers; HOCBF stopped where it is singular;
* fig5_paths.png: the paths in (x_R, y_R) between the lane boundaries, with the bounding box.

A run with a lag-aware filter stops after the first step at which the filter is singular (no
command within the steering limit meets its CBF condition), as the paper's simulations do.

    python scripts/reproduce_paper.py [--figures docs/figures] [--results results]
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import paper_figures  # with paper_sets, needs matplotlib: an ImportError names the `plot` extra
import paper_sets

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents import LinearController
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
FIGURES: tuple[Figure, ...] = (paper_sets.figure_2, paper_sets.figure_3, paper_figures.figure_4,
                               paper_figures.figure_5)  # fmt: skip


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", type=Path, default=Path("docs/figures"))
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--dt", type=float, default=0.01)
    return parser.parse_args(argv)


def main(args: argparse.Namespace) -> dict[str, Mapping[str, object]]:
    """Simulate, save, then draw each figure from the saved file; returns what each drew."""
    saved = simulate(args.results / "paper_trajectories.npz", args.dt)
    args.figures.mkdir(parents=True, exist_ok=True)
    data = dict(np.load(saved))
    drawn: dict[str, Mapping[str, object]] = {}
    for draw in FIGURES:
        path, drawn[draw.__name__] = draw(data, args.figures)
        print(f"wrote {path}")
    return drawn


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


def run(state: tuple[float, float, float], filt: str | None, xi: float, dt: float
        ) -> dict[str, np.ndarray]:  # fmt: skip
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
            for key, value in (("states", car.state.copy()), ("h", info["h"]),
                               ("margin", info["margin"]), ("u_sent", info["u"]),
                               ("u_nominal", info.get("u_nominal", float(action[0]))),
                               ("barrier", info.get("barrier", np.nan)),
                               ("singular", singular)):  # fmt: skip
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


if __name__ == "__main__":
    main(parse_args())
