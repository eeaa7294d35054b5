"""A robustness map: how often each filter lets a car that is not its model leave the lane.

The filters keep their design model, (3) with Table I's car and the car's speed; the car departs
from it along one axis at a time (the rest at Table I, V = 10 m/s, dt = 0.01 s):

* ``lag``: the filter assumes ``xi_filter`` = 0.5 to 2 times the car's lag of 0.3 s;
* ``speed``: V from 5 to 30 m/s (the filter knows V; a range of operation, not a mismatch);
* ``dynamic``: the dynamic single-track model at 10, 20 and 30 m/s, dry and wet tyres;
* ``rate``: a steering-rate limit of 2, 1 and 0.5 rad/s;
* ``disturbance``: gusts of lateral velocity (the drift a crosswind would cause), a value in
  ``[-A, A]`` m/s held for 1 s, A = 0.1, 0.2, 0.5;
* ``noise``: Gaussian observation noise, sigma = 0.02, 0.05, 0.1 m on y_R and a tenth of it
  (rad, 1) on psi and e; the filters read the noisy state.

Every setting runs ``--episodes`` episodes of 10 s from states of S_lc ∩ S~ under the nominal
controller (4) (``linear``) and as many under four adversarial commands (``adversarial``: full
lock either way and bang-bang every 0.2 s and 1 s, a quarter each), for no filter, CBF, LCCBF,
BSCBF and HOCBF. Where LCCBF lets a car out, the map tries ``--margins`` in turn until no episode
of either group leaves the lane, and reports each group's smallest margin with its price: the
nominal controller's tracking error (mean |y_R|), filter activity and steering, against LCCBF
without a margin from the same starts. With a margin, episodes start in S_lc ∩ S~ of the lane
narrowed by it (the filter's own set). Where no margin is enough, the search runs again at the
gain ``--stiff-gamma``.

    python scripts/robustness.py [--episodes 10000] [--axes lag speed dynamic rate ...]
        [--margins 0.05 0.1 ... 0.7] [--out results/robustness.json]
    python scripts/robustness.py --markdown docs/results/robustness.json  # the README's table
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path
from typing import Any

from common import check_out_file, pooled, print_table, progress, saved_record, write_record

from agents import evaluation
from agents.evaluation.engine import Cell
from lanekeep_env.core import checks

XI = 0.3
AXES: dict[str, list[tuple[str, dict[str, Any]]]] = {
    "lag": [(f"{k:g}x", {"xi_filter": XI * k}) for k in (0.5, 0.75, 1.0, 1.5, 2.0)],
    "speed": [(f"{V:g} m/s", {"V": V}) for V in (5.0, 10.0, 20.0, 30.0)],
    "dynamic": [(f"{V:g} m/s {t}", {"model": "dynamic", "tyres": t, "V": V})
                for V in (10.0, 20.0, 30.0) for t in ("dry", "wet")],
    "rate": [(f"{r:g} rad/s", {"steer_rate_max": r}) for r in (2.0, 1.0, 0.5)],
    "disturbance": [(f"{a:g} m/s", {"disturbance": a}) for a in (0.1, 0.2, 0.5)],
    "noise": [(f"{s:g} m", {"obs_noise": (s, s / 10, s / 10)}) for s in (0.02, 0.05, 0.1)],
}
"""Each axis's settings: a label and the :class:`~agents.evaluation.Cell` arguments."""
FILTERS = ("none", "cbf", "lccbf", "bscbf", "hocbf")
ADVERSARIAL = ("limit", "limit:-1", "bangbang:0.2", "bangbang:1")
GROUPS = {"linear": ("linear",), "adversarial": ADVERSARIAL}
MARGINS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10_000, help="per setting and group")
    parser.add_argument("--axes", nargs="+", default=list(AXES), choices=list(AXES))
    parser.add_argument("--filters", nargs="+", default=list(FILTERS), choices=FILTERS)
    parser.add_argument("--margins", nargs="+", type=float, default=list(MARGINS),
                        help="margins (m) tried in turn for LCCBF")  # fmt: skip
    parser.add_argument("--stiff-gamma", type=float, default=10.0,
                        help="where no margin helps LCCBF, search again at this gain (1/s); "
                        "0: do not")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/robustness.json"))
    parser.add_argument("--markdown", type=Path, help="print a saved map as the README's table")
    args = parser.parse_args(argv)
    try:
        if args.episodes < len(ADVERSARIAL) or args.episodes % len(ADVERSARIAL):
            raise ValueError(f"--episodes {args.episodes}: must be a positive multiple of "
                             f"{len(ADVERSARIAL)}, one share for each adversarial command")
        args.margins = sorted({checks.in_range("--margins", m, 0.0, 0.85, "m")
                               for m in args.margins})  # fmt: skip
        Cell(episodes=args.episodes, seed=args.seed)
        if args.stiff_gamma != 0:  # 0: no second search; else the gain as a cell takes it
            try:
                Cell(gamma=args.stiff_gamma)
            except (TypeError, ValueError) as error:
                raise ValueError(f"--stiff-gamma {args.stiff_gamma}: {error}") from None
        if args.markdown is not None:
            args.record = saved_record(args.markdown, "--markdown", ("rows", "episodes"),
                                       "a map saved by this script")
        if args.markdown is None:
            check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args




def main(args: argparse.Namespace) -> dict[str, Any]:
    if args.markdown:
        record = args.record
        print(markdown(record["rows"], record["episodes"]))
        return record
    started = time.perf_counter()
    grid = [(axis, i, label, kwargs) for axis in args.axes
            for i, (label, kwargs) in enumerate(AXES[axis])]  # fmt: skip
    rows: list[dict[str, Any]] = []
    for axis, index, label, kwargs in progress(grid, "settings"):
        base = {"axis": axis, "index": index, "label": label}
        setting = [r for flt in args.filters for r in filter_rows(flt, kwargs, 0.0, args)]
        if "lccbf" in args.filters:
            setting += restoring_margin(setting, kwargs, args)
            if args.stiff_gamma and not restored(setting):
                setting += with_stiffer_gain(kwargs, args)
        rows += [{**base, **r} for r in setting]
    print_table([r for r in rows if r.get("group") == "adversarial"], COLUMNS,
                title="episodes out of the lane, adversarial commands")  # fmt: skip
    return write_record(args.out, started, episodes=args.episodes, seed=args.seed, rows=rows)


def filter_rows(flt: str, kwargs: dict[str, Any], margin: float, args: argparse.Namespace,
                gamma: float | None = None) -> list[dict[str, Any]]:  # fmt: skip
    """One row per controller group for a filter at a setting (its gain ``gamma``, 1/s, or
    Table I's)."""
    if flt in ("none", "cbf"):
        kwargs = {k: v for k, v in kwargs.items() if k != "xi_filter"}  # no lag to assume
    rows = []
    for group, controllers in GROUPS.items():
        summaries = [run_cell(Cell(controller=c, filter=flt, margin=margin, seed=args.seed,
                                   episodes=args.episodes // len(controllers), gamma=gamma,
                                   **kwargs)) for c in controllers]  # fmt: skip
        row = {"filter": flt, "margin": margin, "group": group, "gamma": gamma,
               **pooled(summaries), **price(summaries[0])}  # fmt: skip
        if margin and group == "linear":  # the price of the margin alone, from the same starts
            same = run_cell(Cell(controller=controllers[0], filter=flt, start_margin=margin,
                                 seed=args.seed, episodes=args.episodes, gamma=gamma, **kwargs))
            row["without_margin"] = price(same)
        rows.append(row)
    return rows


def run_cell(cell: Cell) -> dict[str, Any]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # singular states are counted
        return evaluation.summarize(cell, evaluation.evaluate(cell))


def price(summary: dict[str, Any]) -> dict[str, float]:
    """What a filter costs the controller of a group's first cell (for ``linear``, the nominal
    one): tracking error (m), steering (deg) and the share of steps the filter acted on."""
    return {"tracking": summary["mean_tracking_error"], "active": summary["filter_active_fraction"],
            "mean_delta_deg": summary["mean_abs_delta_deg"]}  # fmt: skip


def restoring_margin(rows: list[dict[str, Any]], kwargs: dict[str, Any],
                     args: argparse.Namespace, gamma: float | None = None) -> list[dict[str, Any]]:
    """LCCBF's rows at each of ``args.margins`` in turn, while a controller group still leaves
    the lane, given a setting's ``rows`` without a margin; a margin whose initial-state set is
    empty (the lane left too narrow) ends the search with a row that says so."""
    found: list[dict[str, Any]] = []
    left = {r["group"] for r in rows if r["filter"] == "lccbf" and r["violations"]}
    for margin in args.margins:
        if not left:
            break
        try:
            tried = filter_rows("lccbf", kwargs, margin, args, gamma)
        except ValueError as error:  # no state of S_lc ∩ S~ fits the narrowed lane
            found.append({"filter": "lccbf", "margin": margin, "gamma": gamma,
                          "refused": str(error)})  # fmt: skip
            break
        found += tried
        left -= {r["group"] for r in tried if r["violations"] == 0}
    return found


def restored(rows: list[dict[str, Any]]) -> bool:
    """Whether each group of LCCBF kept every episode in the lane at some margin (or none)."""
    zero = {r["group"] for r in rows if r["filter"] == "lccbf" and r.get("violations") == 0}
    return zero == set(GROUPS)


def with_stiffer_gain(kwargs: dict[str, Any], args: argparse.Namespace) -> list[dict[str, Any]]:
    """LCCBF at ``args.stiff_gamma`` without a margin, then with the margins as above."""
    plain = filter_rows("lccbf", kwargs, 0.0, args, args.stiff_gamma)
    return plain + restoring_margin(plain, kwargs, args, args.stiff_gamma)


COLUMNS = [
    ("axis", lambda r: r["axis"]), ("setting", lambda r: r["label"]),
    ("filter", lambda r: r["filter"]), ("margin", lambda r: f"{r['margin']:g}"),
    ("gamma", lambda r: None if r.get("gamma") is None else f"{r['gamma']:g}"),
    ("group", lambda r: r["group"]), ("out", lambda r: r["violations"]),
    ("min h", lambda r: f"{r['min_h']:+.1e}"),
]  # fmt: skip
NAMES = {"none": "none", "cbf": "CBF", "lccbf": "LCCBF", "bscbf": "BSCBF", "hocbf": "HOCBF"}


def markdown(rows: list[dict[str, Any]], episodes: int) -> str:
    """The map as one table: episodes out of ``episodes`` (linear / adversarial) per filter, and
    the margin that brings LCCBF back to 0 with the nominal controller's price."""
    stiff = [r for r in rows if r.get("gamma") is not None]
    rows = [r for r in rows if r.get("gamma") is None]
    cell = {(r["axis"], r["label"], r["filter"], r["margin"], r["group"]): r
            for r in rows if "refused" not in r}  # fmt: skip
    filters = list(dict.fromkeys(r["filter"] for r in rows))
    lines = ["| axis | setting | " + " | ".join(NAMES[f] for f in filters)
             + " | LCCBF margin (m) for 0 | tracking (m) without → with the larger | filter active"
             + (f" | at γ = {stiff[0]['gamma']:g}/s: out, margin for 0 |" if stiff else " |"),
             "| --- " * (len(filters) + 5 + bool(stiff)) + "|"]  # fmt: skip
    for axis, label in dict.fromkeys((r["axis"], r["label"]) for r in rows):
        counts = [_pair(cell, (axis, label, f, 0.0)) for f in filters]
        at = [r for r in stiff if (r["axis"], r["label"]) == (axis, label)]
        stiffer = "-" if not at else (
            _pair({(r["margin"], r["group"]): r for r in at if "refused" not in r}, (0.0,))
            + ", " + _margins(at))  # fmt: skip
        lines.append(f"| {axis} | {label} | " + " | ".join(counts) + " | "
                     + _margin_cells(rows, cell, axis, label)
                     + (f" | {stiffer} |" if stiff else " |"))  # fmt: skip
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
    return " / ".join(f"{r['margin']:g}" if r else f"> {largest:g}"
                      for r in _smallest(rows).values())  # fmt: skip


def _pair(cell: dict, key: tuple) -> str:
    linear, adversarial = cell.get((*key, "linear")), cell.get((*key, "adversarial"))
    return "-" if linear is None or adversarial is None else (
        f"{linear['violations']} / {adversarial['violations']}")  # fmt: skip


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
    return (f"{_margins(mine)} | {bare['tracking']:.3f} → {own['tracking']:.3f} | "
            f"{bare['active']:.1%} → {own['active']:.1%}")  # fmt: skip


if __name__ == "__main__":
    main(parse_args())
