"""Violation rates of every filter on curved roads: the cells of ``scripts/curved_roads.py``,
each controller group pooled per road, period and filter, and the tables of a saved run.
A filter is named ``barrier[:feedforward]`` (``lccbf:curvature``; ``full`` by default)."""

from __future__ import annotations

from typing import Any

from agents import evaluation
from agents.experiments.adversarial import GROUPS, pooled, run_cell

FILTERS = ("none", "cbf", "lccbf", "lccbf:curvature", "lccbf:none", "bscbf", "hocbf")
RADIUS_FILTERS = ("cbf", "lccbf", "lccbf:curvature")


def parse_filter(name: str) -> tuple[str, str]:
    barrier, colon, feedforward = name.partition(":")
    return barrier, feedforward if colon else "full"


def group_rows(
    road: str, radius: float | None, dt: float, flt: tuple[str, str], episodes: int, seed: int
) -> list[dict[str, Any]]:
    """One row per controller group for a road, period and filter; a radius that the car or
    the lane cannot take is a row that says so."""
    rows = []
    for group, controllers in GROUPS.items():
        base = {
            "road": road,
            "radius": radius,
            "dt": dt,
            "filter": flt[0],
            "feedforward": flt[1] if flt[0] != "none" else None,
            "controller": group,
        }
        try:
            summaries = [
                run_cell(cell(road, radius, dt, flt, c, episodes // len(controllers), seed))
                for c in controllers
            ]
        except ValueError as error:  # a radius the car or the lane cannot take
            if radius is None:
                raise
            rows.append({**base, "refused": str(error).split(": ", 1)[-1]})
            continue
        rows.append({**base, **pooled(summaries)})
    return rows


def cell(
    road: str,
    radius: float | None,
    dt: float,
    flt: tuple[str, str],
    controller: str,
    episodes: int,
    seed: int,
) -> evaluation.Cell:
    """The cell of one controller on a road at a period under a filter, from S_lc ∩ S~."""
    return evaluation.Cell(
        controller=controller,
        filter=flt[0],
        feedforward=flt[1],
        road=road,
        radius=radius,
        dt=dt,
        init_set="lccbf",
        episodes=episodes,
        seed=seed,
    )


def _label(r: dict[str, Any]) -> str:
    return r["filter"] if r["filter"] in ("none",) else f"{r['filter']} ({r['feedforward']})"


COLUMNS = [
    ("road", lambda r: r["road"] + (f" R={r['radius']:g}" if r["radius"] else "")),
    ("dt (s)", lambda r: f"{r['dt']:g}"),
    ("filter", _label),
    ("nominal", lambda r: r["controller"]),
    ("left the lane", lambda r: r.get("refused") or f"{r['violations']}/{r['episodes']}"),
    ("min h", lambda r: None if "refused" in r else f"{r['min_h']:+.1e}"),
    ("singular", lambda r: r.get("singular")),
]


def markdown(rows: list[dict[str, Any]]) -> str:
    """Two tables: episodes out of the lane per road and period (``linear / adversarial``), and
    as the radius shrinks (with the smallest h), from a saved run's rows."""
    cell = {(r["road"], r["radius"], r["dt"], _label(r), r["controller"]): r for r in rows}
    roads = sorted(
        {(r["road"], r["dt"]) for r in rows if r["radius"] is None},
        key=lambda k: (ROAD_ORDER.index(k[0]), k[1]),
    )
    labels = list(dict.fromkeys(_label(r) for r in rows if r["radius"] is None))
    lines = [
        "| filter | " + " | ".join(f"{rd} {dt:g} s" for rd, dt in roads) + " |",
        "| --- " * (len(roads) + 1) + "|",
    ]
    for label in labels:
        counts = [_pair(cell, (rd, None, dt, label)) for rd, dt in roads]
        lines.append(f"| {label} | " + " | ".join(counts) + " |")
    radii = sorted(
        {(r["radius"], r["dt"]) for r in rows if r["radius"] is not None},
        key=lambda k: (-k[0], k[1]),
    )
    shrinking = list(dict.fromkeys(_label(r) for r in rows if r["radius"] is not None))
    lines += [
        "",
        "| R (m) | dt (s) | " + " | ".join(shrinking) + " |",
        "| --- " * (len(shrinking) + 2) + "|",
    ]
    for radius, dt in radii:
        row = [_pair(cell, ("curve", radius, dt, label), with_h=True) for label in shrinking]
        lines.append(f"| {radius:g} | {dt:g} | " + " | ".join(row) + " |")
    return "\n".join(lines)


ROAD_ORDER = ["curve", "s-curve", "random", "curve-jump", "spiral", "straight"]


def _pair(cell: dict, key: tuple, with_h: bool = False) -> str:
    linear, adversarial = (cell.get((*key, group)) for group in GROUPS)
    if linear is None or adversarial is None:
        return "-"
    if "refused" in linear:
        return "refused"
    text = f"{linear['violations']} / {adversarial['violations']}"
    return text + (f" (h {min(linear['min_h'], adversarial['min_h']):+.0e})" if with_h else "")
