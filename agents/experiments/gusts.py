"""Gusts with the bound given: today's LCCBF beside the every-instant LCCBF that is given the
disturbance's bound, in the env's gusts, for the nominal controller and the adversarial
commands."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from agents.evaluation import Cell
from agents.experiments.adversarial import group_summaries, pooled
from agents.experiments.robustness import price
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, every_instant, gusts
from lanekeep_env.model.vehicle import CHANNELS

VARIANTS = {
    "LCCBF": {"robust": False, "own_set": False},
    "LCCBF, robust set": {"robust": False, "own_set": True},
    "robust LCCBF": {"robust": True, "own_set": True},
    "robust LCCBF, from S_lc": {"robust": True, "own_set": False},
}
"""Each filter of a table and where its episodes start: in S_lc ∩ S~, or in the robust
filter's own set (`own_set`: both barriers above its floor, as a lane narrowing)."""


def robust_floor(p: Params, dt: float, count: int, u_max: float, gust: gusts.Gust) -> float:
    """How far above 0 the robust filter keeps h_lc (its margin and the buffer c_D) and h; the
    larger, the floor of its own set."""
    held = every_instant.instants(barriers.lccbf_value, p, dt, count, u_max, gust)
    return max(held.own_margin + held.buffer, held.lane_margin)


def variant_rows(
    variant: str, bound: float, channel: str, dt: float, count: int, base: dict[str, Any]
) -> list[dict[str, Any]]:
    """A row per controller group for one filter at one gust bound, or one row saying why the
    filter was refused (the buffer leaves no state)."""
    how = VARIANTS[variant]
    head = {"variant": variant, "bound": bound, "channel": channel, "dt": dt}
    try:
        return [{**head, **row} for row in group_rows(how, bound, channel, dt, count, base)]
    except ValueError as error:  # no state is left in the robust filter's set
        return [{**head, "refused": str(error)}]


def group_rows(
    how: dict[str, bool], bound: float, channel: str, dt: float, count: int, base: dict[str, Any]
) -> list[dict[str, Any]]:
    """The rows of one filter at one bound: each group's cells pooled, and what the filter
    costs the group's first controller (`robustness.price`)."""
    p, u_max = Params(), Cell().car().u_max
    margin = None
    if how["own_set"]:
        gust = gusts.Gust(channel, bound)
        margin = gusts.start_margin(p, robust_floor(p, dt, count, u_max, gust))
    robust = how["robust"]

    def cell_of(controller: str, episodes: int) -> Cell:
        own = {"instants": count, "disturbance_bound": bound} if robust else {}
        return gusty_cell(controller, episodes, bound, channel, dt, base["seed"], margin, own)

    return [
        {"group": group, "start_margin": margin, **pooled(rows), **price(rows[0])}
        for group, rows in group_summaries(cell_of, base["episodes"]).items()
    ]


def _cell(row: dict[str, Any], key: str, form: str) -> str:
    return "refused" if "refused" in row else format(row[key], form)


COLUMNS = [
    ("D", lambda r: f"{r['bound']:g}"),
    ("filter", lambda r: r["variant"]),
    (
        "start margin (m)",
        lambda r: "-" if r.get("start_margin") is None else f"{r['start_margin']:.3f}",
    ),
    ("group", lambda r: r.get("group", "-")),
    ("out", lambda r: _cell(r, "violations", "d")),
    ("min h", lambda r: _cell(r, "min_h", "+.1e")),
    ("singular", lambda r: _cell(r, "singular", "d")),
    ("active", lambda r: _cell(r, "active", ".3f")),
    ("track err (m)", lambda r: _cell(r, "tracking", ".3f")),
]
"""The table's columns; a refused filter's row says so in each."""


def gusty_cell(
    controller: str,
    episodes: int,
    bound: float,
    channel: str,
    dt: float,
    seed: int,
    start_margin: float | None,
    own: dict[str, Any],
) -> Cell:
    """LCCBF's cell under the env's gusts within `bound` on `channel`, with the filter's
    options `own` (none: today's filter)."""
    return Cell(
        controller=controller,
        filter="lccbf",
        dt=dt,
        disturbance=bound,
        disturbance_channel=channel,
        start_margin=start_margin,
        episodes=episodes,
        seed=seed,
        **own,
    )


def add_arguments(parser: argparse.ArgumentParser, out: str) -> None:
    """The flags the gust scripts share: the gusts, the period and instants, the episodes."""
    parser.add_argument("--bound", nargs="+", type=float, default=[0.1, 0.2, 0.5, 1.0])
    parser.add_argument("--channel", default=CHANNELS[0], choices=CHANNELS)
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--spacing", type=float, default=0.002, help="s between instants")
    parser.add_argument("--episodes", type=int, default=10000, help="a group's episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path(out))
