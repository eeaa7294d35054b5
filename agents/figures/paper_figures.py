"""The paper's Figs. 4 and 5: trajectories, steering, barriers and paths, from the saved runs.

Each figure function takes the arrays saved by ``reproduce_paper.py`` (``<run>/<array>``) and the
output folder, and returns ``(path, drawn)`` with the data behind each panel. A run whose filter
went singular is drawn up to that instant and ends in a cross, as in the paper.
"""

from __future__ import annotations

from pathlib import Path
from typing import TypedDict

import numpy as np

from agents.figures.paper_sets import SETS, draw_section, plt, save
from lanekeep_env.core.params import Params

COLOURS = {"nominal": "tab:orange", "lccbf": "tab:blue", "bscbf": "black", "hocbf": "tab:purple"}
# the paper's panels (a-i) by column: states, steering, barriers
PANELS = {"lccbf": ("a", "d", "e"), "bscbf": ("b", "f", "g"), "hocbf": ("c", "h", "i")}
FULL_LOCK_DEG = 45.0  # the env's steering limit, delta_max
BOX_EVERY = 0.5  # s between the bounding boxes of Fig. 5
FIG5_X_LIMIT = 60.0  # m: the filters have done their work well within the first 6 s


class StatesPanel(TypedDict):
    """Fig. 4(a-c): the filtered run up to its stop, the nominal run, the gray runs."""

    states: np.ndarray
    nominal: np.ndarray
    gray: list[np.ndarray]
    singular: bool


class SteeringPanel(TypedDict):
    """Fig. 4(d,f,h): the commands as angles (deg) over ``t``, and the axis' limits."""

    t: np.ndarray
    nominal: np.ndarray
    safe: np.ndarray
    filtered: np.ndarray
    ylim: tuple[float, float]


class BarriersPanel(TypedDict):
    """Fig. 4(e,g,i): the filter's barrier over ``t``."""

    t: np.ndarray
    barrier: np.ndarray


class PathPanel(TypedDict):
    """One panel of Fig. 5: the path, the boxes ``(corners, a corner is out)`` and the flags."""

    x: np.ndarray
    y: np.ndarray
    boxes: list[tuple[np.ndarray, bool]]
    corner_out: np.ndarray


def stop_index(data: dict[str, np.ndarray], run: str) -> int:
    """Index of the last state drawn: the first singular instant, else the final state."""
    singular = np.flatnonzero(data.get(f"{run}/singular", np.zeros(0, bool)))
    return int(singular[0]) if len(singular) else len(data[f"{run}/states"]) - 1


def degrees(u: np.ndarray) -> np.ndarray:
    """Steering angle ``delta = arctan(u)`` in degrees."""
    return np.degrees(np.arctan(u))


def broken(values: np.ndarray, jump: float = 90.0) -> np.ndarray:
    """``values`` with NaN where they jump by more than ``jump``: the safe command (11) flips
    between -inf and +inf where L_G h crosses zero, which would draw a false vertical line."""
    out = values.astype(float).copy()
    out[1:][np.abs(np.diff(values)) > jump] = np.nan
    return out


def box_corners(state: np.ndarray, x: float, p: Params) -> np.ndarray:
    """The four corners ``(x, y)`` of the bounding box of Fig. 1, exact trigonometry: it reaches
    ``l + l_f`` ahead of the rear axle and ``l_r`` behind it, and is ``w`` wide."""
    y, psi = state[0], state[1]
    ahead, side = np.array([np.cos(psi), np.sin(psi)]), np.array([-np.sin(psi), np.cos(psi)])
    return np.array(
        [
            [x, y] + s * ahead + t * p.w / 2 * side
            for s, t in ((p.l + p.l_f, 1), (p.l + p.l_f, -1), (-p.l_r, -1), (-p.l_r, 1))
        ]
    )


def draw_states(ax: plt.Axes, data: dict[str, np.ndarray], name: str) -> StatesPanel:
    """Panel (a), (b) or (c): the set, gray runs from outside it, nominal and filtered runs."""
    draw_section(ax, name, Params())
    gray = [
        data[k] for k in sorted(data) if k.startswith(f"gray_{name}_") and k.endswith("/states")
    ]
    for s in gray:
        ax.plot(s[:, 1], s[:, 0], color="grey", lw=1)
        ax.plot(s[0, 1], s[0, 0], "o", color="grey", mfc="none")
    stop = stop_index(data, name)
    nominal, filtered = data["nominal/states"], data[f"{name}/states"][: stop + 1]
    ax.plot(nominal[:, 1], nominal[:, 0], color=COLOURS["nominal"], label="nominal (4)")
    ax.plot(filtered[:, 1], filtered[:, 0], color=COLOURS[name], lw=2, label=f"{name.upper()}")
    ax.plot(filtered[0, 1], filtered[0, 0], "o", color=COLOURS[name])
    singular = stop < len(data[f"{name}/states"]) - 1
    if singular:
        ax.plot(
            filtered[-1, 1],
            filtered[-1, 0],
            "x",
            color="red",
            ms=12,
            mew=3,
            label=f"singular, t = {data[f'{name}/times'][stop]:.2f} s",
        )
    if gray:
        ax.plot([], [], color="grey", label="from outside the safe domain")
    ax.legend(loc="lower left", fontsize=8)
    return {"states": filtered, "nominal": nominal, "gray": gray, "singular": singular}


def draw_steering(ax: plt.Axes, data: dict[str, np.ndarray], name: str) -> SteeringPanel:
    """Panel (d), (f) or (h): nominal, safe (11) and filtered commands as angles."""
    stop = stop_index(data, name) + 1  # per-step arrays: up to the singular step, or all
    lines = {
        "nominal": degrees(data[f"{name}/u_nominal"][:stop]),
        "safe": broken(degrees(data[f"{name}/u_safe"][:stop])),
        "filtered": degrees(data[f"{name}/u_sent"][:stop]),
    }
    t = data[f"{name}/times"][: len(lines["filtered"])]
    ax.plot(t, lines["nominal"], color=COLOURS["nominal"], label="nominal (4)")
    ax.plot(t, lines["safe"], color="green", alpha=0.8, label="safe (11)")
    ax.plot(t, lines["filtered"], color=COLOURS[name], label="filtered")
    if data[f"{name}/singular"].any():
        ax.plot(t[-1], lines["filtered"][-1], "x", color="red", ms=12, mew=3)
    for bound in (-FULL_LOCK_DEG, FULL_LOCK_DEG):
        ax.axhline(bound, color="grey", ls=":", lw=1)
    # The axis fits the nominal and filtered commands (full lock included, where the filter
    # saturates); the safe command, unbounded near L_G h = 0, may run off it.
    limit = 1.2 * max(5.0, float(np.nanmax(np.abs([lines["nominal"], lines["filtered"]]))))
    ax.set_ylim(-limit, limit)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"$\delta$ (deg)")
    ax.legend(loc="lower right", fontsize=8)
    return {
        "t": t,
        "nominal": lines["nominal"],
        "safe": lines["safe"],
        "filtered": lines["filtered"],
        "ylim": (-limit, limit),
    }


def draw_barriers(ax: plt.Axes, data: dict[str, np.ndarray], name: str) -> BarriersPanel:
    """Panel (e), (g) or (i): the filter's barrier and the lane CBF h along the run."""
    stop = stop_index(data, name)
    times = data[f"{name}/times"][: stop + 1]
    barrier = data[f"{name}/barrier"][: stop + 1]  # per step: at most one entry fewer
    t = times[: len(barrier)]
    ax.plot(t, barrier, color=COLOURS[name], label=f"$h_{{{name[:2]}}}$")
    ax.plot(times, data[f"{name}/h"][: stop + 1], color="green", label="h (13)")
    if data[f"{name}/singular"].any():
        ax.plot(t[-1], barrier[-1], "x", color="red", ms=12, mew=3)
    ax.axhline(0, color="grey", lw=0.5)
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=8)
    return {"t": t, "barrier": barrier}


def figure_4(
    data: dict[str, np.ndarray], out: Path
) -> tuple[Path, dict[str, StatesPanel | SteeringPanel | BarriersPanel]]:
    fig, axes = plt.subplots(3, 3, figsize=(15, 12))
    drawn: dict[str, StatesPanel | SteeringPanel | BarriersPanel] = {}
    for column, (name, (top, middle, bottom)) in enumerate(PANELS.items()):
        drawn[top] = states = draw_states(axes[0, column], data, name)
        drawn[middle] = steering = draw_steering(axes[1, column], data, name)
        drawn[bottom] = draw_barriers(axes[2, column], data, name)
        domain = r"$S_{bs}$" if name == "bscbf" else SETS[name] + r"$\,\cap\,\tilde S$"
        axes[0, column].set_title(f"({top}) {name.upper()}: states over {domain} (e = 0)")
        axes[1, column].set_title(f"({middle}) {name.upper()}: steering")
        axes[2, column].set_title(f"({bottom}) {name.upper()}: barriers")
        if states["singular"]:  # zoom in on the short run, to the singular instant
            end = 2.0 * steering["t"][-1] + 0.1
            axes[1, column].set_xlim(0, end)
            axes[2, column].set_xlim(0, end)
    return save(fig, out / "fig4_trajectories.png"), drawn


def draw_path(ax: plt.Axes, data: dict[str, np.ndarray], run: str, p: Params) -> PathPanel:
    """One panel of Fig. 5: the rear axle's path, boxes every BOX_EVERY s (red where a corner
    is out) and the stretch where a corner is out shaded red."""
    stop = stop_index(data, run)
    states, times = data[f"{run}/states"][: stop + 1], data[f"{run}/times"][: stop + 1]
    x = p.V * times
    out = np.concatenate([[False], data[f"{run}/margin"] < 0])[: stop + 1]
    every = max(1, round(BOX_EVERY / (times[1] - times[0])))
    drawn_at = sorted({*range(0, stop + 1, every), stop})  # the final (or singular) state too
    boxes = [(box_corners(states[k], x[k], p), bool(out[k])) for k in drawn_at]
    for corners, is_out in boxes:
        ax.fill(
            *corners.T,
            fc="red" if is_out else "none",
            alpha=0.5 if is_out else 1,
            ec="red" if is_out else COLOURS[run],
            lw=0.8,
        )
    for start, end in runs_of(out):
        ax.axvspan(x[start], x[end], color="red", alpha=0.1, lw=0)
    ax.plot(x, states[:, 0], color=COLOURS[run], lw=2)
    for side in (-1, 1):
        ax.axhline(side * p.y_max, color="grey", ls="--")
        ax.axhspan(side * p.y_max, side * 3 * p.y_max, color="grey", alpha=0.25, lw=0)
    if stop < len(data[f"{run}/states"]) - 1:
        ax.plot(x[-1], states[-1, 0], "x", color="red", ms=12, mew=3)
    ax.set(xlim=(-p.l_r - 1, FIG5_X_LIMIT), ylim=(-2.3, 2.3), ylabel=r"$y_R$ (m)")
    return {"x": x, "y": states[:, 0], "boxes": boxes, "corner_out": out}


def runs_of(flags: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` indices of each stretch of True in ``flags``."""
    edges = np.diff(np.concatenate([[0], flags.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def figure_5(data: dict[str, np.ndarray], out: Path) -> tuple[Path, dict[str, PathPanel]]:
    p = Params()
    fig, axes = plt.subplots(4, 1, figsize=(12, 10), sharex=True)
    titles = {
        "nominal": "(a) nominal controller (4) only",
        "lccbf": "(b) LCCBF filter",
        "bscbf": "(c) BSCBF filter",
        "hocbf": "(d) HOCBF filter",
    }
    drawn: dict[str, PathPanel] = {}
    for ax, (run, title) in zip(axes, titles.items(), strict=True):
        drawn[run] = d = draw_path(ax, data, run, p)
        margin = data[f"{run}/margin"][: len(d["x"]) - 1]
        note = (
            f"a corner {-margin.min():.2f} m out of the lane (red), while the rear axle "
            rf"stays at $|y_R| \leq$ {np.abs(d['y']).max():.2f} m < $y_{{max}}$ = {p.y_max} m"
            if margin.min() < 0
            else "the box stays inside the lane"
        )
        if data.get(f"{run}/singular", np.zeros(0, bool)).any():
            note = f"singular at t = {d['x'][-1] / p.V:.2f} s: stuck, the simulation stops"
        ax.set_title(f"{title}: {note}", loc="left")
    axes[-1].set_xlabel(r"$x_R$ (m)")
    return save(fig, out / "fig5_paths.png"), drawn
