"""How big the tyre-model filter's starting set is for each choice of its Riccati weights.

For each weight choice ``(psi, v, r, rho)`` (``y_R``'s weight 1), the share of `--samples`
states drawn uniformly from the box ``|y_R| <= 0.85 m, |psi| <= 0.3 rad, |e| <= 0.5`` that lie
in the tyre-model LCCBF's S_lc ∩ S~ with the chassis in steady cornering (where episodes
start), divided by the share in model (3)'s S_lc ∩ S~ at the same speed; at 10, 20 and 30 m/s,
dry and wet. `lanekeep_env.model.tyre_lane.LANE_WEIGHTS` is the grid's best at its worst car;
the first row is the weights on ``(y_R, psi)`` alone. Then the chosen weights on cars of other
stiffness (both axles at `STIFFNESSES`, 10 and 30 m/s), as they are and with ``rho`` grown as
the square root of the stiffness.

    python scripts/tyre_weights.py [--samples 40000] [--out results/tyre_weights.json]
    # docs/results/tyre_weights.json is its record at the defaults
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.reporting.benchmarks import write_record
from agents.reporting.files import check_out_file
from lanekeep_env.core.params import Params
from lanekeep_env.model import lane, tyre_lane, vehicle

CARS = [(V, tyres) for V in (10.0, 20.0, 30.0) for tyres in ("dry", "wet")]
BOX = np.array([0.85, 0.3, 0.5])
STIFFNESSES = (1e3, 4e4, 1.6e5, 1e6, 1e7, 1e9)
"""Cornering stiffnesses (N/rad, both axles) of the stiffness rows; Table I's car has 1.6e5."""
GRID = list(itertools.product((3.0, 10.0, 30.0), (0.03, 0.1, 0.3), (0.3, 1.0, 3.0), (3, 10, 30)))


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=40_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/tyre_weights.json"))
    args = parser.parse_args(argv)
    if args.samples < 1000:
        parser.error(f"--samples {args.samples}: must be >= 1000")
    if args.seed < 0:
        parser.error(f"--seed {args.seed}: must be >= 0")
    try:
        check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def share(
    weights: tuple[float, ...], rho: float, V: float, tyres: str | vehicle.Tyres, states: Any
) -> float:
    """The share of ``states`` in the tyre LCCBF's S_lc ∩ S~ at these weights."""
    p, car = Params(V=V), vehicle.tyres_of(tyres)
    lane = tyre_lane.tyre_lane_cbf(p, car, 1.0, weights, rho)
    return float(tyre_lane.in_own_set("lccbf", states, p, car, 1.0, lane).mean())


def main(args: argparse.Namespace) -> dict[str, Any]:
    started = time.perf_counter()
    states = np.random.default_rng(args.seed).uniform(-1.0, 1.0, (args.samples, 3)) * BOX
    kinematic = {V: float(np.mean(lane.in_init_set("lccbf", states, Params(V=V)))) for V, _ in CARS}
    rows: list[dict[str, Any]] = []
    for psi, v, r, rho in [(10.0, 0.0, 0.0, 1.0), *GRID]:
        ratios = [share((1.0, psi, v, r), rho, V, t, states) / kinematic[V] for V, t in CARS]
        rows.append({"weights": [1.0, psi, v, r], "rho": rho, "ratios": ratios})
        print(f"W = (1, {psi:g}, {v:g}, {r:g}), rho = {rho:g}: worst {min(ratios):.3f}")
    best = max(rows[1:], key=lambda row: min(row["ratios"]))
    print(f"best at its worst car: W = {best['weights']}, rho = {best['rho']:g}")
    stiffness = stiffness_rows(kinematic, states)
    return write_record(
        args.out,
        started,
        samples=args.samples,
        cars=CARS,
        rows=rows,
        best=best,
        stiffness=stiffness,
    )


def stiffness_rows(kinematic: dict[float, float], states: Any) -> list[dict[str, Any]]:
    """The chosen weights' share against model (3)'s on cars of each of `STIFFNESSES`."""
    weights, rho = tyre_lane.LANE_WEIGHTS, tyre_lane.STEER_WEIGHT
    rows = []
    for C in STIFFNESSES:
        car = vehicle.Tyres(C_f=C, C_r=C)
        scaled = rho * (C / vehicle.TYRES["dry"].C_f) ** 0.5
        for V in (10.0, 30.0):
            row = {"C": C, "V": V}
            row["ratio"] = share(weights, rho, V, car, states) / kinematic[V]
            row["ratio_sqrt_rho"] = share(weights, scaled, V, car, states) / kinematic[V]
            print(
                f"C = {C:g} N/rad, V = {V:g} m/s: {row['ratio']:.3f}, with rho grown "
                f"{row['ratio_sqrt_rho']:.3f}"
            )
            rows.append(row)
    return rows


if __name__ == "__main__":
    main(parse_args())
