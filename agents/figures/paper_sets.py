"""The paper's Figs. 2 and 3: the safe sets, and the pure helpers that say what is drawn.

Each figure function takes the arrays saved by ``reproduce_paper.py`` and the output folder, and
returns ``(path, drawn)``: ``drawn`` holds the data behind each panel (boundary polylines in
``(psi, y_R)``, trajectories), so that tests can check what the figure shows, not only that a file
appeared.
"""

from __future__ import annotations

from pathlib import Path
from typing import cast

import numpy as np

from agents.reporting.files import save_figure_atomic
from lanekeep_env.core import extras
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers

try:
    import matplotlib

    matplotlib.use("Agg")  # files, no window
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.axes3d import Axes3D
except ImportError as error:
    raise extras.missing("plot", "drawing the paper's figures", error) from error

Polylines = list[np.ndarray]  # a contour's closed curves, each an (n, 2) array in (psi, y_R)
Sections = dict[str, Polylines] | dict[float, Polylines]  # a panel's boundaries, by set or level

PSI_LIMITS = (-0.35, 0.35)  # rad: the (psi, y_R) panels' axes
Y_LIMITS = (-1.6, 1.6)  # m
E_LEVELS = np.linspace(-0.8, 0.8, 9)  # the slices of the 3-D panels; |e| <= u_max = 1
LAGS = (0.1, 0.3, 0.5)  # s: the lags of S_lc in Fig. 3(a)
SETS = {"lccbf": r"$S_{lc}$", "bscbf": r"$S_{bs}$", "hocbf": r"$S_{ho}$"}
GREEN, LIGHT_GREEN, PURPLE, LIGHT_PURPLE = "#2e8b3a", "#b7e4b0", "#6a3d9a", "#c9a6e0"


def grid(
    n: int = 301, e: float = 0.0, margin: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A ``(psi, y_R)`` mesh over the panels' axes (times ``margin``) and its states
    ``[y_R, psi, e]``. A margin > 1 keeps boundaries that leave the axes closed curves."""
    (psi_lo, psi_hi), (y_lo, y_hi) = PSI_LIMITS, Y_LIMITS
    psi, y = np.meshgrid(
        np.linspace(psi_lo * margin, psi_hi * margin, n),
        np.linspace(y_lo * margin, y_hi * margin, n),
    )
    return psi, y, np.column_stack([y.ravel(), psi.ravel(), np.full(y.size, e)])


def set_value(name: str | None, states: np.ndarray, p: Params) -> np.ndarray:
    """The barrier whose 0-superlevel set is drawn: S~ (``None``) or the named filter's set."""
    if name is None:
        return np.asarray(barriers.lane_cbf(states, p))  # an array: a batch of states
    return np.asarray(barriers.BARRIERS[name].value(states, p))


def safe_domain_value(name: str, states: np.ndarray, p: Params) -> np.ndarray:
    """``>= 0`` on the safe domain of the named filter: S_lc ∩ S~, S_bs (inside S~, since
    h_bs <= h) or S_ho ∩ S~; the domains of Theorem 2 and Section IV."""
    return np.minimum(set_value(name, states, p), set_value(None, states, p))


def boundary(
    ax: plt.Axes,
    psi: np.ndarray,
    y: np.ndarray,
    value: np.ndarray,
    *,
    colors: list[str],
    linewidths: float | None = None,
    linestyles: str | None = None,
) -> Polylines:
    """Draw the zero level of ``value`` and return its polylines as ``(psi, y_R)`` arrays."""
    cs = ax.contour(
        psi, y, value, levels=[0], colors=colors, linewidths=linewidths, linestyles=linestyles
    )
    return [seg for seg in cs.allsegs[0] if len(seg)]


def principal_angle(points: np.ndarray) -> float:
    """Angle (deg, from the +psi axis, counter-clockwise) of the major axis of a closed curve
    of ``(psi, y_R)`` points, measured in the panel's own box (each axis scaled to its span), so
    that "clockwise" means what the eye sees."""
    scaled = (points - points.mean(0)) / [np.ptp(PSI_LIMITS), np.ptp(Y_LIMITS)]
    _, vectors = np.linalg.eigh(scaled.T @ scaled)
    major = vectors[:, -1] * np.sign(vectors[0, -1] or 1.0)
    return float(np.degrees(np.arctan2(major[1], major[0])))


def draw_section(ax: plt.Axes, name: str, p: Params, outline: bool = True) -> dict[str, Polylines]:
    """Fig. 3(a,c,e)-style panel at e = 0: S~ (green outline), the named set (purple, outlined
    unless ``outline`` is False) and the safe domain filled green; returns the boundaries."""
    psi, y, states = grid()
    lane = set_value(None, states, p).reshape(psi.shape)
    own = set_value(name, states, p).reshape(psi.shape)
    ax.contourf(psi, y, own, levels=[0, np.inf], colors=[LIGHT_PURPLE], alpha=0.6)
    safe = safe_domain_value(name, states, p).reshape(psi.shape)
    ax.contourf(psi, y, safe, levels=[0, np.inf], colors=[LIGHT_GREEN])
    drawn = {
        "S~": boundary(ax, psi, y, lane, colors=[GREEN], linewidths=1.5),
        "set": boundary(ax, psi, y, own, colors=[PURPLE], linewidths=1.2 * outline),
        "safe": boundary(ax, psi, y, safe, colors=[GREEN], linewidths=0.6),
    }
    ax.set_xlim(PSI_LIMITS)
    ax.set_ylim(Y_LIMITS)
    ax.set_xlabel(r"$\psi$ (rad)")
    ax.set_ylabel(r"$y_R$ (m)")
    return drawn


def legend_handles(name: str) -> list[object]:
    return [
        Line2D([], [], color=GREEN, lw=1.5, label=r"$\tilde S$ (lane, h of (13))"),
        Patch(color=LIGHT_PURPLE, label=f"{SETS[name]} (purple)"),
        Patch(color=LIGHT_GREEN, label="safe domain"),
    ]


def draw_lags(ax: plt.Axes, p: Params) -> dict[float, Polylines]:
    """S_lc at e = 0 for each lag of LAGS: it rotates clockwise and stretches as xi grows."""
    psi, y, states = grid(401, margin=1.6)  # S_lc at xi = 0.5 reaches beyond the axes
    styles = dict(zip(LAGS, (":", "--", "-"), strict=True))
    drawn: dict[float, Polylines] = {}
    for xi in LAGS:
        value = np.asarray(barriers.lccbf_value(states, Params(xi=xi))).reshape(psi.shape)
        drawn[xi] = boundary(ax, psi, y, value, colors=[PURPLE], linestyles=styles[xi])
    handles = [
        Line2D([], [], color=PURPLE, ls=styles[xi], label=rf"$S_{{lc}}$, $\xi$ = {xi} s")
        for xi in LAGS
    ]
    ax.legend(handles=legend_handles("lccbf")[::2] + handles, loc="lower left", fontsize=8)
    return drawn


def draw_stack(ax3: Axes3D, name: str, p: Params) -> dict[float, Polylines]:
    """Fig. 3(b,d,f)-style panel: S~, the named set and the safe domain's outline over e."""
    drawn: dict[float, Polylines] = {}
    for e in E_LEVELS:
        psi, y, states = grid(121, e)
        for value, colour, width in (
            (set_value(None, states, p), LIGHT_GREEN, 0.8),
            (set_value(name, states, p), PURPLE, 0.8),
            (safe_domain_value(name, states, p), GREEN, 2.0),
        ):
            cs = ax3.contour(
                psi,
                y,
                value.reshape(psi.shape),
                levels=[0],
                zdir="z",
                offset=e,
                colors=[colour],
                linewidths=width,
            )
        drawn[float(e)] = [seg for seg in cs.allsegs[0] if len(seg)]  # the safe domain's outline
    ax3.set(xlim=PSI_LIMITS, ylim=Y_LIMITS, zlim=(E_LEVELS[0], E_LEVELS[-1]))
    ax3.set_xlabel(r"$\psi$ (rad)")
    ax3.set_ylabel(r"$y_R$ (m)")
    ax3.set_zlabel("e")
    ax3.legend(
        handles=[
            Line2D([], [], color=c, lw=w, label=t)
            for c, w, t in (
                (LIGHT_GREEN, 1, r"$\tilde S$"),
                (PURPLE, 1, SETS[name]),
                (GREEN, 2, "safe domain"),
            )
        ],
        loc="upper left",
        fontsize=8,
    )
    return drawn


def add_3d(fig: plt.Figure, *position: int) -> Axes3D:
    """A 3-D panel of ``fig`` at ``position`` (rows, columns, index)."""
    return cast(Axes3D, fig.add_subplot(*position, projection="3d"))


def figure_2(
    data: dict[str, np.ndarray], out: Path
) -> tuple[Path, dict[str, Polylines | np.ndarray]]:
    p = Params()
    fig = plt.figure(figsize=(11, 4.2))
    ax = fig.add_subplot(1, 2, 1)
    psi, y, states = grid()
    lane = set_value(None, states, p).reshape(psi.shape)
    ax.contourf(psi, y, lane, levels=[0, np.inf], colors=[LIGHT_GREEN])
    drawn: dict[str, Polylines | np.ndarray] = {"S": boundary(ax, psi, y, lane, colors=[GREEN])}
    for name, colour, label in (
        ("fig2_no_lag", "tab:blue", "no lag (2)"),
        ("fig2_lag", "tab:orange", r"lag $\xi$ = 0.3 s (3)"),
    ):
        s = data[f"{name}/states"]
        ax.plot(s[:, 1], s[:, 0], color=colour, label=label)
        ax.plot(s[0, 1], s[0, 0], "o", color=colour)
        drawn[name] = s[:, 1::-1]  # (psi, y_R)
    ax.set(xlim=PSI_LIMITS, ylim=Y_LIMITS, xlabel=r"$\psi$ (rad)", ylabel=r"$y_R$ (m)")
    ax.set_title("(a) S and the lag-free CBF filter (16)-(17)")
    ax.legend(
        handles=[Patch(color=LIGHT_GREEN, label="S: h ≥ 0"), *ax.get_legend_handles_labels()[0]],
        loc="lower left",
    )
    ax3 = add_3d(fig, 1, 2, 2)
    for e in E_LEVELS:
        psi, y, states = grid(121, e)
        ax3.contour(
            psi,
            y,
            set_value(None, states, p).reshape(psi.shape),
            levels=[0],
            zdir="z",
            offset=e,
            colors=[GREEN],
            linewidths=0.8,
        )
    ax3.set(xlim=PSI_LIMITS, ylim=Y_LIMITS, zlim=(E_LEVELS[0], E_LEVELS[-1]))
    ax3.set(xlabel=r"$\psi$ (rad)", ylabel=r"$y_R$ (m)", zlabel="e")
    ax3.set_title(r"(b) $\tilde S = S \times \mathbb{R}$")
    return save(fig, out / "fig2_lag_free_cbf.png"), drawn


def figure_3(data: dict[str, np.ndarray], out: Path) -> tuple[Path, dict[str, Sections]]:
    """(a,c,e) the e = 0 sections, (b,d,f) the sets over e, as in the paper's layout."""
    p = Params()
    fig = plt.figure(figsize=(15, 9.5))
    drawn: dict[str, Sections] = {}
    panels = (("a", "b"), ("c", "d"), ("e", "f"))
    for column, (name, (top, bottom)) in enumerate(zip(SETS, panels, strict=True)):
        ax = fig.add_subplot(2, 3, column + 1)
        drawn[top] = draw_section(ax, name, p, outline=name != "lccbf")
        if name == "lccbf":
            drawn["a_lags"] = draw_lags(ax, p)
            ax.set_title(
                rf"(a) $S_{{lc}}$ for several $\xi$; safe domain $S_{{lc}} \cap"
                rf" \tilde S$ at $\xi$ = {p.xi} s, e = 0"
            )
        else:
            domain = r"$S_{bs}$" if name == "bscbf" else r"$S_{ho} \cap \tilde S$"
            ax.set_title(f"({top}) {SETS[name]} (any ξ); safe domain {domain}, e = 0")
            ax.legend(handles=legend_handles(name), loc="lower left", fontsize=8)
        ax3 = add_3d(fig, 2, 3, column + 4)
        drawn[bottom] = draw_stack(ax3, name, p)
        ax3.set_title(f"({bottom}) {SETS[name]} and " + r"$\tilde S$ over e")
    return save(fig, out / "fig3_safe_sets.png"), drawn


def save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=90)
    plt.close(fig)
    return path
