"""The car's path on a curve of decreasing radius, with no filter, the lag-free CBF and LCCBF
with and without the feedforward's xi term: the figure of docs/curved_roads.md.

The road is ``spiral``: 10 m straight, then a clothoid whose radius shrinks to ``--radius``
over ``--length``. The nominal command steers steadily out of the curve (``--command``, to the
right), so that the filters have to hold the car at the outer boundary while the curvature
grows. The runs are saved to ``<out>.json`` first and the figure drawn from them (``--plot-only``
draws from a saved file): (a) the curvature, (b) the lane-relative path with the bounding box
every second from each corner's exact lane coordinates, (c) the outer corner's exact distance
from the centre line, (d) the lane CBF h of the narrowed lane over time. The filters keep the
box inside the narrowed lane in the frame of the road's tangent at the rear axle, which keeps
every corner inside the real, curved lane; so h < 0 in (d) is a breach of the filters' lane, not
yet of the real one.

    python scripts/curved_figure.py [--radius 20] [--out results/curved_paths] \
        [--figure results/figures/curved_road.png]   # docs/figures/ by make demo
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from agents.reporting.files import save_figure_atomic, write_text_atomic
from lanekeep_env import road
from lanekeep_env.core import checks, extras
from lanekeep_env.core.limits import TIME_LIMIT_MAX
from lanekeep_env.envs.env import LaneKeepLagEnv
from lanekeep_env.model import curved
from lanekeep_env.road import named as roads
from wrappers import FILTERS

plt = extras.pyplot("drawing")  # matplotlib on Agg, or an ImportError naming the plot extra

RUNS = {  # label: (filter, feedforward)
    "no filter": (None, None),
    "CBF (lag-free)": ("cbf", "full"),
    "LCCBF, l kappa + xi l dkappa/dt": ("lccbf", "full"),
    "LCCBF, l kappa only": ("lccbf", "curvature"),
}
COLOURS = ("tab:orange", "tab:red", "tab:blue", "tab:green")
BOX_EVERY = 1.0  # s


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--radius", type=float, default=20.0, help="the spiral's last radius, m")
    parser.add_argument("--length", type=float, default=60.0, help="the clothoid's length, m")
    parser.add_argument("--command", type=float, default=-0.1, help="the nominal u, held")
    parser.add_argument("--seconds", type=float, default=9.0)
    parser.add_argument("--out", type=Path, default=Path("results/curved_paths"))
    parser.add_argument("--figure", type=Path, default=Path("results/figures/curved_road.png"))
    parser.add_argument("--plot-only", action="store_true", help="draw from <out>.json")
    args = parser.parse_args(argv)
    try:  # every number checked before any work, by the names the env gives them
        roads.spiral(radius=args.radius, length=args.length)
        checks.in_range("--seconds", args.seconds, 0.0, TIME_LIMIT_MAX, "s")
        checks.real_number("--command", args.command)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> Path:
    saved = args.out.with_name(args.out.name + ".json")
    if not args.plot_only:
        saved.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(saved, json.dumps(simulate(args)) + "\n")
        print(f"wrote {saved}")
    draw(json.loads(saved.read_text()), args.figure)
    print(f"wrote {args.figure}")
    return args.figure


def simulate(args: argparse.Namespace) -> dict[str, Any]:
    """Every run's samples, with the road and the lanes they were measured against."""
    rd = roads.spiral(radius=args.radius, length=args.length)
    runs = {label: run(rd, flt, ff, args) for label, (flt, ff) in RUNS.items()}
    car = LaneKeepLagEnv(road=rd)
    s = np.linspace(0.0, 10.0 + args.length + 10.0, 400)
    return {
        "radius": args.radius,
        "command": args.command,
        "y_max": car.params.y_max,
        "narrowed_y_max": car.course.narrowed.y_max,
        "road": {"s": s.tolist(), "kappa": np.asarray(road.curvature(rd, s)).tolist()},
        "runs": runs,
    }


def run(rd: road.Road, flt: str | None, ff: str | None, args: argparse.Namespace) -> dict:
    """One episode from the lane's centre, going on out of the lane."""
    env: Any = LaneKeepLagEnv(road=rd, time_limit=args.seconds, terminate_on_violation=False)
    if flt is not None:
        env = FILTERS[flt](env, feedforward=ff or "full")
    env.reset(options={"state": [0.0, 0.0, 0.0]})
    car, dt = env.unwrapped, env.unwrapped.dt
    rows: dict[str, list] = {
        "t": [],
        "s": [],
        "y": [],
        "h": [],
        "margin": [],
        "outer": [],
        "boxes": [],
    }
    every = round(BOX_EVERY / dt)
    for k in range(car.max_steps):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            *_, info = env.step(np.array([args.command], dtype=np.float32))
        y, psi, _ = car.state
        s_c, n_c = curved.corner_frenet(y, psi, car.s, car.params, car.road)
        for key, value in (
            ("t", (k + 1) * dt),
            ("s", car.s),
            ("y", y),
            ("h", info["h"]),
            ("margin", info["margin"]),
            ("outer", n_c.min()),
        ):
            rows[key].append(float(value))
        if (k + 1) % every == 0:
            rows["boxes"].append([s_c.tolist(), n_c.tolist()])
        if info["margin"] < -1.0:  # far out: the lane coordinates stop meaning much
            break
    return rows


def draw(data: dict[str, Any], figure: Path) -> None:
    fig, (kappa_ax, path_ax, outer_ax, h_ax) = plt.subplots(
        4, 1, figsize=(9, 10), gridspec_kw={"height_ratios": [1, 2.2, 1.6, 1.4]}
    )
    kappa_ax.plot(data["road"]["s"], data["road"]["kappa"], color="black")
    kappa_ax.set(ylabel="kappa (1/m)", title=f"(a) the spiral: radius down to {data['radius']:g} m")
    _lane(path_ax, data)
    for (label, rows), colour in zip(data["runs"].items(), COLOURS, strict=True):
        path_ax.plot(rows["s"], rows["y"], color=colour, label=label)
        for s_c, n_c in rows["boxes"]:
            order = [0, 1, 3, 2, 0]  # front left, front right, rear right, rear left
            path_ax.plot(np.take(s_c, order), np.take(n_c, order), color=colour, lw=0.8)
        h_ax.plot(rows["t"], rows["h"], color=colour, label=label)
        outer_ax.plot(rows["s"], rows["outer"], color=colour, label=label)
        first_out = next((i for i, m in enumerate(rows["margin"]) if m < 0), None)
        if first_out is not None:
            path_ax.plot(rows["s"][first_out], rows["y"][first_out], "x", color=colour, ms=9)
    path_ax.set(
        xlabel="s along the road (m)",
        ylabel="y_R (m)",
        ylim=(-2.2, 1.2),
        title="(b) the lane straightened: rear-axle paths, boxes every 1 s "
        "(x: a corner leaves the lane)",
    )
    path_ax.legend(loc="upper right", fontsize=8)
    outer_ax.axhline(-data["y_max"], color="black", lw=1.5)
    outer_ax.set(
        xlabel="s along the road (m)",
        ylabel="n (m)",
        ylim=(-data["y_max"] - 0.1, -data["narrowed_y_max"] + 0.25),
        title="(c) the outer corner's exact signed distance from the centre line "
        "(the lane ends at the black line)",
    )
    h_ax.axhline(0.0, color="gray", lw=0.8)
    h_ax.set(
        xlabel="t (s)",
        ylabel="h",
        ylim=(-0.02, 0.03),
        title="(d) lane CBF of the narrowed lane: below 0, out of the filters' lane",
    )
    for ax in (kappa_ax, path_ax, outer_ax):
        ax.set_xlim(0.0, max(data["road"]["s"]))
    fig.tight_layout()
    figure.parent.mkdir(parents=True, exist_ok=True)
    save_figure_atomic(fig, figure, dpi=110, metadata={"Software": None})
    plt.close(fig)


def _lane(ax: Any, data: dict[str, Any]) -> None:
    for sign in (-1, 1):
        ax.axhline(sign * data["y_max"], color="black", lw=1.5)


if __name__ == "__main__":
    main(parse_args())
