"""The table ``scripts/evaluate.py`` prints: the columns of the rows that say something.

Every row holds each of the cell's settings and results (``<out>.json`` and ``<out>.csv`` keep
them all); the table prints the filter, every other setting that some row holds other than its
default (the controller too, ``linear`` by default), and the results, so that a default run's
table is about 140 characters wide instead of 330.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from agents import evaluation
from agents.controllers import external
from agents.reporting.tables import Column

TABLE = [  # (title, key, format)
    ("controller", "controller", "{}"),
    ("task", "task", "{}"),
    ("filter", "filter", "{}"),
    ("xi", "xi", "{:g}"),
    ("xi_f", "xi_filter", "{}"),
    ("V", "V", "{:g}"),
    ("dt", "dt", "{:g}"),
    ("model", "model", "{}"),
    ("tyres", "tyres", "{}"),
    ("max rate", "steer_rate_max", "{:g}"),
    ("dist", "disturbance", "{:g}"),
    ("noise", "obs_noise", "{}"),
    ("margin", "margin", "{:g}"),
    ("gamma", "gamma", "{:g}"),
    ("true state", "true_state", "{}"),
    ("instants", "instants", "{}"),
    ("f dist", "disturbance_bound", "{}"),
    ("f rate", "filter_steer_rate_max", "{}"),
    ("issf eps", "issf_epsilon", "{}"),
    ("issf lam", "issf_lambda", "{:g}"),
    ("preview", "preview", "{}"),
    ("rate inv", "rate_invariant", "{}"),
    ("randomize", "randomize", "{}"),
    ("road", "road", "{}"),
    ("R", "radius", "{:g}"),
    ("ff", "feedforward", "{}"),
    ("f model", "filter_model", "{}"),
    ("f tyres", "filter_tyres", "{}"),
    ("V_f", "V_filter", "{}"),
    ("init", "init_set", "{}"),
    ("l", "l", "{:g}"),
    ("l_f", "l_f", "{:g}"),
    ("l_r", "l_r", "{:g}"),
    ("w", "w", "{:g}"),
    ("y_max", "y_max", "{:g}"),
    ("episodes", "episodes", "{}"),
    ("viol", "violations", "{}"),
    ("rate", "violation_rate", "{:.4f}"),
    ("95% CI", "ci", "{}"),
    ("singular", "singular_rate", "{:.3f}"),
    ("max|δ|°", "max_abs_delta_deg", "{:.2f}"),
    ("mean|δ|°", "mean_abs_delta_deg", "{:.3f}"),
    ("rate°/s", "mean_abs_steering_rate_deg_s", "{:.3f}"),
    ("active", "filter_active_fraction", "{:.3f}"),
    ("min h", "min_h", "{:+.2e}"),
    ("final|y|", "mean_final_abs_y", "{:.3f}"),
    ("track err", "mean_tracking_error", "{:.3f}"),
]
RESULTS = ("episodes", "episodes", "{}")
"""The first column of the results: it and those after it are always printed."""
ALWAYS_SHOWN = ("filter",)
CELL_DEFAULTS = {f.name: f.default for f in dataclasses.fields(evaluation.Cell)}


def columns(rows: list[dict[str, Any]]) -> list[Column]:
    """The printed table's columns for ``rows``: ``(title, read)`` for `print_table`."""
    return [(title, column(key, fmt)) for title, key, fmt in shown_columns(rows)]


def shown_columns(rows: list[dict[str, Any]]) -> list[tuple[str, str, str]]:
    """The printed table's columns: the filter, every other setting that some row holds other
    than the default (the controller too: ``linear``), and the results; the files keep every
    column. The table of a default run is about 140 characters wide, not 330."""
    settings = TABLE[: TABLE.index(RESULTS)]
    return [
        entry
        for entry in settings
        if entry[1] in ALWAYS_SHOWN or not all(is_default(entry[1], row) for row in rows)
    ] + TABLE[TABLE.index(RESULTS) :]


def is_default(key: str, row: dict[str, Any]) -> bool:
    """Whether the row's setting ``key`` is what a cell has unless told: a filter's lag is by
    default the car's, and a road's feedforward ``full`` (None where there is none)."""
    value = row[key]
    if key == "xi_filter":
        return value is None or value == row["xi"]
    if key == "feedforward":
        return value in (None, "full")
    return value is None or value == CELL_DEFAULTS.get(key) or value in ((), [])


def column(key: str, fmt: str) -> Any:
    """How the printed table reads the cell of ``key`` from a row, formatted with ``fmt``."""

    def read(row: dict[str, Any]) -> str | None:
        if key == "controller" and row[key].endswith(".zip"):
            return Path(row[key]).parent.name  # the model's folder names it
        if key == "controller" and external.is_import_spec(row[key]):
            return row[key].rpartition(":")[2]  # the class names it; the files say where from
        if key == "ci":
            return f"[{row['ci_low']:.4f}, {row['ci_high']:.4f}]"
        if key == "disturbance" and row[key] is not None:
            return f"{row[key]:g} {row['disturbance_profile']} {row['disturbance_channel']}"
        if key == "randomize" and row[key]:
            return " ".join(f"{name}={low:g}:{high:g}" for name, low, high in row[key])
        return None if row[key] is None or row[key] == () else fmt.format(row[key])

    return read
