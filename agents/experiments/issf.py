"""Gusts of a bound the filter is not given: the every-instant LCCBF with the tunable
input-to-state-safe term (`lanekeep_env.model.issf`), for the nominal controller and the
adversarial commands, beside the depth its continuous-time theorem allows."""

from __future__ import annotations

from typing import Any

from agents.evaluation import Cell
from agents.experiments.adversarial import group_summaries, pooled
from agents.experiments.gusts import gusty_cell
from agents.experiments.robustness import price
from lanekeep_env.core.params import Params
from lanekeep_env.model.issf import Issf, invariant_floor


def setting_rows(
    epsilon: float, lam: float, bound: float, channel: str, dt: float, count: int, base: dict
) -> list[dict[str, Any]]:
    """A row per controller group at one setting of the term and one gust size, from
    S_lc ∩ S~: episodes out, singular, the least h, what the filter costs, and `B*(D)`, the
    floor of h_lc that the continuous-time theorem keeps invariant."""

    def cell_of(controller: str, episodes: int) -> Cell:
        own = {"instants": count, "issf_epsilon": epsilon, "issf_lambda": lam}
        return gusty_cell(controller, episodes, bound, channel, dt, base["seed"], None, own)

    floor = invariant_floor(bound, Issf(epsilon, lam, channel), Params().gamma)
    head = {"epsilon": epsilon, "lam": lam, "bound": bound, "channel": channel, "dt": dt}
    return [
        {**head, "group": group, "floor": floor, **pooled(rows), **price(rows[0])}
        for group, rows in group_summaries(cell_of, base["episodes"]).items()
    ]


COLUMNS = [
    ("eps_0", lambda r: f"{r['epsilon']:g}"),
    ("lam", lambda r: f"{r['lam']:g}"),
    ("D", lambda r: f"{r['bound']:g}"),
    ("group", lambda r: r["group"]),
    ("out", lambda r: r["violations"]),
    ("singular", lambda r: r["singular"]),
    ("min h", lambda r: f"{r['min_h']:+.1e}"),
    ("B*(D)", lambda r: f"{r['floor']:+.1e}"),
    ("active", lambda r: f"{r['active']:.3f}"),
    ("track err (m)", lambda r: f"{r['tracking']:.3f}"),
]
"""The table's columns."""
