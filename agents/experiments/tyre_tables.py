"""The tables of `agents.experiments.tyre_filters`' record, and the set sections its figure
draws (`set_sections`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from lanekeep_env.core.params import Params
from lanekeep_env.model import lane, tyre_lane, vehicle

NAMES = {"cbf": "CBF", "lccbf": "LCCBF", "bscbf": "BSCBF", "hocbf": "HOCBF"}
SECTION_STEERING = (-0.1, 0.0, 0.1)
"""The steering ``e`` of each (y_R, psi) section of the sets."""
SECTION_CAR = (20.0, "dry")
"""The speed (m/s) and tyres of the sections."""
GRID = 121


def label(row: dict[str, Any]) -> str:
    if row.get("filter_model") != "dynamic":
        return NAMES[row["filter"]]
    return NAMES[row["filter"]] + (" (tyres, every instant)" if row.get("instants") else " (tyres)")


def _pair(rows: list[dict[str, Any]]) -> str:
    by_group = {r["group"]: r["violations"] for r in rows}
    return f"{by_group.get('linear', '-')} / {by_group.get('adversarial', '-')}"


def _lowest(rows: list[dict[str, Any]]) -> str:
    """The lowest barrier at an update of the rows' episodes that started in the filter's own
    set, and how many did."""
    lows = [r["min_barrier"] for r in rows if r.get("min_barrier") is not None]
    own = sum(r.get("starts_in_own_set", 0) for r in rows)
    return f"{min(lows):+.1e} ({own:,})" if lows else f"- ({own:,})"


def dynamic_table(rows: list[dict[str, Any]], episodes: int) -> list[str]:
    """Episodes out (nominal / adversarial, of ``episodes`` each) per filter and setting,
    and each tyre-model filter's lowest barrier at an update."""
    filters = list(dict.fromkeys(label(r) for r in rows))
    own = [f for f in filters if "(tyres" in f]
    lines = [
        f"| dt (s) | car | {' | '.join(filters)} | "
        + " | ".join(f"min barrier, {f} (starts in its set)" for f in own)
        + " |",
        "| --- " * (2 + len(filters) + len(own)) + "|",
    ]
    for dt, V, tyres in dict.fromkeys((r["dt"], r["V"], r["tyres"]) for r in rows):
        at = [r for r in rows if (r["dt"], r["V"], r["tyres"]) == (dt, V, tyres)]
        cells = [_pair([r for r in at if label(r) == f]) for f in filters]
        lows = [_lowest([r for r in at if label(r) == f]) for f in own]
        lines.append(f"| {dt:g} | {V:g} m/s {tyres} | " + " | ".join(cells + lows) + " |")
    return [f"Episodes out of {episodes:,} (nominal / adversarial):", "", *lines]


def mismatch_table(rows: list[dict[str, Any]]) -> list[str]:
    """Per mismatch: out without a margin, the margin that brings both groups to 0 and the
    lowest barrier at an update there."""
    lines = [
        "| dt (s) | design and car | out, no margin | margin for 0 (m) "
        "| min barrier, no margin (starts in its set) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for dt, name in dict.fromkeys((r["dt"], r["label"]) for r in rows):
        at = [r for r in rows if (r["dt"], r["label"]) == (dt, name) and "refused" not in r]
        bare = [r for r in at if r["margin"] == 0.0]
        margins = sorted({r["margin"] for r in at})
        clean = [m for m in margins if all(r["violations"] == 0 for r in at if r["margin"] == m)]
        found = f"{clean[0]:g}" if clean else f"> {margins[-1]:g}"
        lines.append(f"| {dt:g} | {name} | {_pair(bare)} | {found} | {_lowest(bare)} |")
    return lines


def cost_table(rows: list[dict[str, Any]]) -> list[str]:
    """What each LCCBF costs its controller, from the same starts."""
    lines = [
        "| dt (s) | V (m/s) | controller | car and LCCBF | episodes | out | mean abs(δ) (deg) "
        "| rate (deg/s) | filter active | tracking error (m) |",
        "| --- " * 10 + "|",
    ]
    for r in rows:
        which = "tyre model" if r["filter_model"] == "dynamic" else "model (3)"
        lines.append(
            f"| {r['dt']:g} | {r['V']:g} | {r['controller']} | {which} | {r['episodes']} | "
            f"{r['violations']} | {r['mean_abs_delta_deg']:.3f} | "
            f"{r['mean_abs_steering_rate_deg_s']:.2f} | {r['filter_active_fraction']:.1%} | "
            f"{r['mean_tracking_error']:.4f} |"
        )
    return lines


def _setting(row: dict[str, Any]) -> str:
    if row["axis"] == "disturbance":
        return f"gusts {row['disturbance']:g} m/s"
    return f"rate {row['steer_rate_max']:g} rad/s"


def _starts(row: dict[str, Any]) -> str:
    if not row.get("robust_set"):
        return "S_lc ∩ S~"
    floor = row.get("start_floor")
    return "robust set" if floor is None else f"robust set (c_D = {floor:.3g})"


def _remedy_cells(rows: list[dict[str, Any]]) -> str:
    """Out and singular episodes (nominal / adversarial), the lowest barrier at an update up
    to the first singular one, and the nominal group's price; for a refused filter, why."""
    if "refused" in rows[0]:  # the bound-given filter, and with it its robust set
        if rows[0]["remedy"] == "today":
            return "no robust set" + " |" * 5
        buffer, level = rows[0]["buffer"], rows[0]["level"]
        if buffer >= level:
            return f"refused: c_D = {buffer:.3g} >= d = {level:.3g}, no state" + " |" * 5
        return f"refused: no command at the lane's centre (c_D = {buffer:.3g})" + " |" * 5
    by = {r["group"]: r for r in rows}
    nominal, adversarial = by["linear"], by["adversarial"]
    lows = [r["min_barrier_feasible"] for r in rows if r["min_barrier_feasible"] is not None]
    low = f"{min(lows):+.1e}" if lows else "-"
    return (
        f"{_pair(rows)} | {nominal['singular']} / {adversarial['singular']} | {low} | "
        f"{nominal['active']:.1%} | {nominal['tracking']:.4f} | {nominal['mean_delta_deg']:.3f}"
    )


def remedies_table(rows: list[dict[str, Any]], episodes: int) -> list[str]:
    """Per axis, a table: at each setting a row for today's tyre-model LCCBF and one for each
    remedy, from S_lc ∩ S~ or from the robust set (both barriers above the floor shown)."""
    lines = [
        f"Episodes out and singular of {episodes:,} (nominal / adversarial); the price is the "
        "nominal controller's:",
    ]
    for axis in dict.fromkeys(r["axis"] for r in rows):
        on_axis = [r for r in rows if r["axis"] == axis]
        lines += [
            "",
            "| dt (s) | setting | filter | starts | out | singular | min barrier, feasible "
            "| active | tracking (m) | abs(δ) (deg) |",
            "| --- " * 10 + "|",
        ]
        cells: dict[tuple[float, str, str, str], list[dict[str, Any]]] = {}
        for r in on_axis:  # a row per setting, filter and starts, in the record's order
            cells.setdefault((r["dt"], _setting(r), r["remedy"], _starts(r)), []).append(r)
        for (dt, setting, name, starts), at in cells.items():
            lines.append(f"| {dt:g} | {setting} | {name} | {starts} | {_remedy_cells(at)} |")
    return lines


def markdown(record: dict[str, Any]) -> str:
    rows = record["rows"]
    parts = {
        part: [r for r in rows if r["part"] == part]
        for part in ("dynamic", "remedies", "mismatch", "cost")
    }
    text: list[str] = []
    if parts["dynamic"]:
        text += [*dynamic_table(parts["dynamic"], record["episodes"]), ""]
    if parts["remedies"]:
        text += [*remedies_table(parts["remedies"], record["episodes"]), ""]
    if parts["mismatch"]:
        text += [*mismatch_table(parts["mismatch"]), ""]
    if parts["cost"]:
        text += cost_table(parts["cost"])
    return "\n".join(text).rstrip()


def set_sections() -> dict[str, Any]:
    """Membership masks on a (y_R, psi) grid at each of `SECTION_STEERING`, as rows of '0'/'1'
    (``masks[set][section][row]``, psi along a row)."""
    V, tyres_name = SECTION_CAR
    p, tyres, u_max = Params(V=V), vehicle.TYRES[tyres_name], 1.0
    y = np.linspace(-p.y_max, p.y_max, GRID)
    psi = np.linspace(-0.35, 0.35, GRID)
    Y, PSI = np.meshgrid(y, psi, indexing="ij")
    lane_cbf = tyre_lane.lane_cbf_of(p, tyres, u_max).barrier
    masks: dict[str, list[list[str]]] = {
        "S~": [],
        "S_lc ∩ S~": [],
        "(3) S_lc ∩ S~": [],
        "corners": [],
    }
    for e in SECTION_STEERING:
        states = np.column_stack([Y.ravel(), PSI.ravel(), np.full(Y.size, e)])
        z = tyre_lane.with_steady_chassis(states, p, tyres)
        found = {
            "S~": lane_cbf.value(z[:, list(tyre_lane.CHASSIS)]) >= 0.0,
            "S_lc ∩ S~": tyre_lane.in_own_set("lccbf", states, p, tyres, u_max),
            "(3) S_lc ∩ S~": np.asarray(lane.in_init_set("lccbf", states, p)),
            "corners": np.asarray(lane.lane_margin(states, p)) >= 0.0,
        }
        for name, inside in found.items():
            grid = inside.reshape(GRID, GRID)
            masks[name].append(["".join("1" if v else "0" for v in row) for row in grid])
    return {
        "V": V,
        "tyres": tyres_name,
        "steering": list(SECTION_STEERING),
        "y": y.tolist(),
        "psi": psi.tolist(),
        "masks": masks,
    }
