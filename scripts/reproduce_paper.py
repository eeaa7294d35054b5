"""Draw the paper's Figures 2-5 from simulations of its scenario (Table I).

First simulates the recorded initial states of ``lanekeep_env.scenario`` with the nominal
controller (4) and each filter, using the paper's instantaneous filter (10)-(11), and saves the
trajectories to ``<results>/paper_trajectories.npz``; then draws every figure from that file
into ``--figures``:

* fig2_lag_free_cbf.png: S and the lag-free filter with and without lag; S~ = S x R;
* fig3_safe_sets.png: S_lc, S_bs and S_ho against S~, sliced at e = 0 and stacked over e;
* fig4_trajectories.png: the filters' trajectories over their sets, steering and barriers;
* fig5_paths.png: the paths in (x_R, y_R) between the lane boundaries.

    python scripts/reproduce_paper.py [--figures docs/figures] [--results results]
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents import LinearController
from agents.rollout import rollout
from lanekeep_env import barriers
from lanekeep_env.params import Params
from lanekeep_env.scenario import PAPER_STATES
from wrappers import FILTERS

RUNS = {  # name: (initial state, filter or None, car's lag)
    "fig2_no_lag": (PAPER_STATES["crossing"], "cbf", 0.0),
    "fig2_lag": (PAPER_STATES["crossing"], "cbf", Params.xi),
    "nominal": (PAPER_STATES["heading-out"], None, Params.xi),
    "lccbf": (PAPER_STATES["heading-out"], "lccbf", Params.xi),
    "bscbf": (PAPER_STATES["heading-out"], "bscbf", Params.xi),
    "hocbf": (PAPER_STATES["centre-steered"], "hocbf", Params.xi),
}
COLOURS = {"nominal": "tab:orange", "lccbf": "tab:blue", "bscbf": "black", "hocbf": "tab:purple"}
SETS = {"lccbf": "S_lc", "bscbf": "S_bs", "hocbf": "S_ho"}


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", type=Path, default=Path("docs/figures"))
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--dt", type=float, default=0.01)
    return parser.parse_args()


def main(args: argparse.Namespace) -> None:
    saved = simulate(args.results / "paper_trajectories.npz", args.dt)
    args.figures.mkdir(parents=True, exist_ok=True)
    data = dict(np.load(saved))
    for draw in (figure_2, figure_3, figure_4, figure_5):
        path = draw(data, args.figures)
        print(f"wrote {path}")


def simulate(out: Path, dt: float) -> Path:
    """Run every entry of RUNS and save states, commands and barriers as arrays."""
    arrays: dict[str, np.ndarray] = {}
    for name, (state, filt, xi) in RUNS.items():
        env = gym.make("LaneKeepLag-v0", xi=xi, dt=dt, terminate_on_violation=False)
        if filt is not None:
            env = FILTERS[filt](env, sampled=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            traj = rollout(LinearController(), env, state)
        arrays |= {f"{name}/states": traj.states, f"{name}/u_nominal": traj.u_nominal,
                   f"{name}/u_sent": traj.u_sent, f"{name}/barrier": traj.barrier,
                   f"{name}/h": traj.h, f"{name}/times": traj.times}  # fmt: skip
        if filt is not None:
            p = env.params
            b = barriers.BARRIERS[filt].with_lie(traj.states[:-1], p)
            with np.errstate(divide="ignore", invalid="ignore"):
                arrays[f"{name}/u_safe"] = -(b.lf + p.gamma * b.h) / b.lg  # (11)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, **arrays)
    print(f"wrote {out}")
    return out


def grid(n: int = 301, e: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    psi, y = np.meshgrid(np.linspace(-0.35, 0.35, n), np.linspace(-1.6, 1.6, n))
    return psi, y, np.column_stack([y.ravel(), psi.ravel(), np.full(y.size, e)])


def draw_sets(ax: plt.Axes, name: str | None, e: float = 0.0) -> None:
    """S~ in green, and the named filter's set in purple, on the (psi, y_R) plane at this e."""
    p = Params()
    psi, y, states = grid(e=e)
    lane = barriers.lane_cbf(states, p).reshape(psi.shape)
    ax.contourf(psi, y, lane, levels=[0, np.inf], colors=["#b7e4b0"], alpha=0.8)
    if name is not None:
        values = barriers.BARRIERS[name].value(states, p).reshape(psi.shape)
        ax.contourf(psi, y, values, levels=[0, np.inf], colors=["#c9a6e0"], alpha=0.45)
        ax.contour(psi, y, values, levels=[0], colors=["#6a3d9a"], linewidths=1)
    ax.contour(psi, y, lane, levels=[0], colors=["green"], linewidths=1)
    ax.set_xlabel(r"$\psi$ (rad)")
    ax.set_ylabel(r"$y_R$ (m)")


def figure_2(data: dict[str, np.ndarray], out: Path) -> Path:
    fig = plt.figure(figsize=(10, 4))
    ax = fig.add_subplot(1, 2, 1)
    draw_sets(ax, None)
    for name, colour, label in (
        ("fig2_no_lag", "tab:blue", "no lag"),
        ("fig2_lag", "tab:orange", "lag 0.3 s"),
    ):
        s = data[f"{name}/states"]
        ax.plot(s[:, 1], s[:, 0], color=colour, label=label)
        ax.plot(s[0, 1], s[0, 0], "o", color=colour)
    ax.set_title("(a) S and the lag-free CBF filter (16)-(17)")
    ax.legend()
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    t = np.linspace(0, 2 * np.pi, 100)
    a, b, c, d = Params().lane_cbf_coefficients
    chol = np.linalg.cholesky(-np.array([[c, b / 2], [b / 2, a]]))
    y, psi = np.sqrt(d) * np.linalg.solve(chol.T, np.stack([np.cos(t), np.sin(t)]))
    for e in np.linspace(-0.5, 0.5, 11):
        ax3.plot(psi, np.full_like(psi, e), y, color="green", linewidth=0.8)
    ax3.set_xlabel(r"$\psi$")
    ax3.set_ylabel("e")
    ax3.set_zlabel(r"$y_R$")
    ax3.set_title(r"(b) $\tilde S = S \times \mathbb{R}$")
    return save(fig, out / "fig2_lag_free_cbf.png")


def figure_3(data: dict[str, np.ndarray], out: Path) -> Path:
    fig = plt.figure(figsize=(13, 8))
    for column, name in enumerate(SETS):
        ax = fig.add_subplot(2, 3, column + 1)
        draw_sets(ax, name)
        ax.set_title(f"{SETS[name]} (purple) and S~ (green), e = 0")
        ax3 = fig.add_subplot(2, 3, column + 4, projection="3d")
        for e in np.linspace(-0.4, 0.4, 9):  # the set's boundary in the plane of each e
            psi, y, states = grid(121, e)
            values = barriers.BARRIERS[name].value(states, Params()).reshape(psi.shape)
            ax3.contour(psi, y, values, levels=[0], zdir="z", offset=e, colors=["#6a3d9a"])
        ax3.set_zlim(-0.4, 0.4)
        ax3.set_xlabel(r"$\psi$")
        ax3.set_ylabel(r"$y_R$")
        ax3.set_zlabel("e")
        ax3.set_title(f"{SETS[name]} stacked over e")
    return save(fig, out / "fig3_safe_sets.png")


def figure_4(data: dict[str, np.ndarray], out: Path) -> Path:
    fig, axes = plt.subplots(3, 3, figsize=(14, 11))
    for column, name in enumerate(("lccbf", "bscbf", "hocbf")):
        ax = axes[0, column]
        draw_sets(ax, name)
        for run in ("nominal", name):
            s = data[f"{run}/states"]
            ax.plot(s[:, 1], s[:, 0], color=COLOURS[run], label=run)
        ax.set_title(f"{name.upper()}: trajectory over {SETS[name]} ∩ S~")
        ax.legend(loc="lower left")
        t = data[f"{name}/times"][:-1]
        ax = axes[1, column]
        ax.plot(
            t, np.degrees(np.arctan(data[f"{name}/u_nominal"])), color="tab:orange", label="nominal"
        )
        safe = np.degrees(np.arctan(data[f"{name}/u_safe"]))
        ax.plot(t, np.clip(safe, -45, 45), color="green", alpha=0.7, label="safe (11)")
        ax.plot(
            t, np.degrees(np.arctan(data[f"{name}/u_sent"])), color=COLOURS[name], label="filtered"
        )
        ax.set_ylim(-20, 20)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(r"$\delta$ (deg)")
        ax.legend()
        ax = axes[2, column]
        ax.plot(t, data[f"{name}/barrier"], color=COLOURS[name], label=f"$h_{{{name[:2]}}}$")
        ax.plot(data[f"{name}/times"], data[f"{name}/h"], color="green", label="h")
        ax.axhline(0, color="grey", linewidth=0.5)
        ax.set_xlabel("t (s)")
        ax.legend()
    return save(fig, out / "fig4_trajectories.png")


def figure_5(data: dict[str, np.ndarray], out: Path) -> Path:
    p = Params()
    fig, axes = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
    for ax, name in zip(axes, ("nominal", "lccbf", "bscbf", "hocbf"), strict=True):
        x = p.V * data[f"{name}/times"]
        ax.plot(x, data[f"{name}/states"][:, 0], color=COLOURS[name])
        for boundary in (-p.y_max, p.y_max):
            ax.axhline(boundary, color="grey", linestyle="--")
        ax.set_ylim(-2.2, 2.2)
        ax.set_ylabel(r"$y_R$ (m)")
        ax.set_title(name if name == "nominal" else f"{name.upper()} filter", loc="left")
    axes[-1].set_xlabel(r"$x_R$ (m)")
    return save(fig, out / "fig5_paths.png")


def save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


if __name__ == "__main__":
    main(parse_args())
