"""The robustness map: how often each filter lets a car that is not its model leave the lane,
and the margin (then the gain) that brings LCCBF back. ``scripts/robustness.py`` is its command
and says what each axis varies.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from agents.evaluation import Cell
from agents.experiments.adversarial import GROUPS, pooled, run_cell
from agents.reporting.tables import progress
from lanekeep_env.model.design import FILTER_CHOICES

XI = 0.3
AXES: dict[str, list[tuple[str, dict[str, Any]]]] = {
    "lag": [(f"{k:g}x", {"xi_filter": XI * k}) for k in (0.5, 0.75, 1.0, 1.5, 2.0)],
    "speed": [(f"{V:g} m/s", {"V": V}) for V in (5.0, 10.0, 20.0, 30.0)],
    "dynamic": [
        (f"{V:g} m/s {t}", {"model": "dynamic", "tyres": t, "V": V})
        for V in (10.0, 20.0, 30.0)
        for t in ("dry", "wet")
    ],
    "rate": [(f"{r:g} rad/s", {"steer_rate_max": r}) for r in (2.0, 1.0, 0.5)],
    "disturbance": [(f"{a:g} m/s", {"disturbance": a}) for a in (0.1, 0.2, 0.5)],
    "noise": [(f"{s:g} m", {"obs_noise": (s, s / 10, s / 10)}) for s in (0.02, 0.05, 0.1)],
}
"""Each axis's settings: a label and the `Cell` arguments."""
FILTERS = FILTER_CHOICES
MARGINS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)


@dataclass(frozen=True)
class Search:
    """What a map runs: ``episodes`` per setting and group from ``seed``, the ``filters``, the
    ``margins`` (m) tried in turn for LCCBF and the gain ``stiff_gamma`` (1/s; 0: none) of
    the second search where no margin is enough."""

    episodes: int
    seed: int
    filters: tuple[str, ...]
    margins: tuple[float, ...]
    stiff_gamma: float


def run_map(search: Search, axes: list[str]) -> list[dict[str, Any]]:
    """Every setting of ``axes``: a row per filter and group, and LCCBF's margin search."""
    grid = [
        (axis, i, label, kwargs) for axis in axes for i, (label, kwargs) in enumerate(AXES[axis])
    ]
    rows: list[dict[str, Any]] = []
    for axis, index, label, kwargs in progress(grid, "settings"):
        base = {"axis": axis, "index": index, "label": label}
        setting = [r for flt in search.filters for r in filter_rows(flt, kwargs, 0.0, search)]
        if "lccbf" in search.filters:
            setting += restoring_margin(setting, kwargs, search)
            if search.stiff_gamma and not restored(setting):
                setting += with_stiffer_gain(kwargs, search)
        rows += [{**base, **r} for r in setting]
    return rows


def filter_rows(
    flt: str, kwargs: dict[str, Any], margin: float, search: Search, gamma: float | None = None
) -> list[dict[str, Any]]:
    """One row per controller group for a filter at a setting (its gain ``gamma``, 1/s, or
    Table I's)."""
    if flt in ("none", "cbf"):
        kwargs = {k: v for k, v in kwargs.items() if k != "xi_filter"}  # no lag to assume
    rows = []
    for group, controllers in GROUPS.items():
        summaries = [
            run_cell(
                Cell(
                    controller=c,
                    filter=flt,
                    margin=margin,
                    seed=search.seed,
                    episodes=search.episodes // len(controllers),
                    gamma=gamma,
                    **kwargs,
                )
            )
            for c in controllers
        ]
        row = {
            "filter": flt,
            "margin": margin,
            "group": group,
            "gamma": gamma,
            **pooled(summaries),
            **price(summaries[0]),
        }
        if margin and group == "linear":  # the price of the margin alone, from the same starts
            same = run_cell(
                Cell(
                    controller=controllers[0],
                    filter=flt,
                    start_margin=margin,
                    seed=search.seed,
                    episodes=search.episodes,
                    gamma=gamma,
                    **kwargs,
                )
            )
            row["without_margin"] = price(same)
        rows.append(row)
    return rows


def price(summary: dict[str, Any]) -> dict[str, float]:
    """What a filter costs the controller of a group's first cell (for ``linear``, the nominal
    one): tracking error (m), steering (deg) and the share of steps the filter acted on."""
    return {
        "tracking": summary["mean_tracking_error"],
        "active": summary["filter_active_fraction"],
        "mean_delta_deg": summary["mean_abs_delta_deg"],
    }


def restoring_margin(
    rows: list[dict[str, Any]], kwargs: dict[str, Any], search: Search, gamma: float | None = None
) -> list[dict[str, Any]]:
    """LCCBF's rows at each of ``search.margins`` in turn, while a controller group still leaves
    the lane, given a setting's ``rows`` without a margin; a margin whose initial-state set is
    empty (the lane left too narrow) ends the search with a row that says so."""
    found: list[dict[str, Any]] = []
    left = {r["group"] for r in rows if r["filter"] == "lccbf" and r["violations"]}
    for margin in search.margins:
        if not left:
            break
        try:
            tried = filter_rows("lccbf", kwargs, margin, search, gamma)
        except ValueError as error:  # no state of S_lc ∩ S~ fits the narrowed lane
            found.append(
                {"filter": "lccbf", "margin": margin, "gamma": gamma, "refused": str(error)}
            )
            break
        found += tried
        left -= {r["group"] for r in tried if r["violations"] == 0}
    return found


def restored(rows: list[dict[str, Any]]) -> bool:
    """Whether each group of LCCBF kept every episode in the lane at some margin (or none)."""
    zero = {r["group"] for r in rows if r["filter"] == "lccbf" and r.get("violations") == 0}
    return zero == set(GROUPS)


def with_stiffer_gain(kwargs: dict[str, Any], search: Search) -> list[dict[str, Any]]:
    """LCCBF at ``search.stiff_gamma`` without a margin, then with the margins as above."""
    plain = filter_rows("lccbf", kwargs, 0.0, search, search.stiff_gamma)
    return plain + restoring_margin(plain, kwargs, search, search.stiff_gamma)


COLUMNS = [
    ("axis", lambda r: r["axis"]),
    ("setting", lambda r: r["label"]),
    ("filter", lambda r: r["filter"]),
    ("margin", lambda r: f"{r['margin']:g}"),
    ("gamma", lambda r: None if r.get("gamma") is None else f"{r['gamma']:g}"),
    ("group", lambda r: r["group"]),
    ("out", lambda r: r["violations"]),
    ("min h", lambda r: f"{r['min_h']:+.1e}"),
]
NAMES = {"none": "none", "cbf": "CBF", "lccbf": "LCCBF", "bscbf": "BSCBF", "hocbf": "HOCBF"}


def markdown(rows: list[dict[str, Any]], episodes: int) -> str:
    """The map as one table: episodes out of ``episodes`` (linear / adversarial) per filter, and
    the margin that brings LCCBF back to 0 with the nominal controller's price."""
    stiff = [r for r in rows if r.get("gamma") is not None]
    rows = [r for r in rows if r.get("gamma") is None]
    cell = {
        (r["axis"], r["label"], r["filter"], r["margin"], r["group"]): r
        for r in rows
        if "refused" not in r
    }
    filters = list(dict.fromkeys(r["filter"] for r in rows))
    lines = [
        "| axis | setting | "
        + " | ".join(NAMES[f] for f in filters)
        + " | LCCBF margin (m) for 0 | tracking (m) without → with the larger | filter active"
        + (f" | at γ = {stiff[0]['gamma']:g}/s: out, margin for 0 |" if stiff else " |"),
        "| --- " * (len(filters) + 5 + bool(stiff)) + "|",
    ]
    for axis, label in dict.fromkeys((r["axis"], r["label"]) for r in rows):
        counts = [_pair(cell, (axis, label, f, 0.0)) for f in filters]
        at = [r for r in stiff if (r["axis"], r["label"]) == (axis, label)]
        stiffer = (
            "-"
            if not at
            else (
                _pair({(r["margin"], r["group"]): r for r in at if "refused" not in r}, (0.0,))
                + ", "
                + _margins(at)
            )
        )
        lines.append(
            f"| {axis} | {label} | "
            + " | ".join(counts)
            + " | "
            + _margin_cells(rows, cell, axis, label)
            + (f" | {stiffer} |" if stiff else " |")
        )
    return "\n".join(lines)


def _smallest(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any] | None]:
    """Each group's row at its smallest margin with no episode out (None: no such margin)."""
    tried = [r for r in rows if "refused" not in r]
    smallest: dict[str, dict[str, Any] | None] = {}
    for group in GROUPS:
        zero = [r for r in tried if r["group"] == group and r["violations"] == 0]
        smallest[group] = min(zero, key=lambda r: r["margin"]) if zero else None
    return smallest


def _margins(rows: list[dict[str, Any]]) -> str:
    """``linear / adversarial`` smallest margins, ``> largest`` where none was enough."""
    largest = max(r["margin"] for r in rows)
    return " / ".join(
        f"{r['margin']:g}" if r else f"> {largest:g}" for r in _smallest(rows).values()
    )


def _pair(cell: dict, key: tuple) -> str:
    linear, adversarial = cell.get((*key, "linear")), cell.get((*key, "adversarial"))
    return (
        "-"
        if linear is None or adversarial is None
        else (f"{linear['violations']} / {adversarial['violations']}")
    )


def _margin_cells(rows: list[dict[str, Any]], cell: dict, axis: str, label: str) -> str:
    """The smallest margins that keep each group in the lane (``linear / adversarial``), and
    at the larger, which keeps both, its price to the nominal controller: tracking error and
    filter activity without and with it, from the same starts."""
    if cell.get((axis, label, "lccbf", 0.0, "linear")) is None:
        return "- | - | -"
    mine = [r for r in rows if (r["axis"], r["label"], r["filter"]) == (axis, label, "lccbf")]
    smallest = _smallest(mine).values()
    both = max(r["margin"] for r in smallest) if all(smallest) else None  # type: ignore[index]
    own = next((r for r in mine if r.get("group") == "linear" and r["margin"] == both), None)
    if own is None or not own["margin"]:
        return f"{_margins(mine)} | - | -"
    bare = own["without_margin"]
    return (
        f"{_margins(mine)} | {bare['tracking']:.3f} → {own['tracking']:.3f} | "
        f"{bare['active']:.1%} → {own['active']:.1%}"
    )
