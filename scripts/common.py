"""What the scripts share: one table printer, one progress bar, one benchmark harness.

The scripts put their own folder first on ``sys.path`` when run as ``python scripts/x.py``, so
they import this as ``common``. Tables and the progress bar are rich's; progress goes to stderr.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from rich.console import Console
from rich.progress import track
from rich.table import Table
from rich.text import Text

from agents.rl.runs import write_text_atomic

T = TypeVar("T")
Column = tuple[str, Callable[[dict[str, Any]], Any]]
"""A table column: its title, and how to read the cell from a row."""


def print_table(rows: Sequence[dict[str, Any]], columns: Sequence[Column], title: str = "") -> None:
    """``rows`` as a table on stdout, one column per ``(title, read)``; a None cell prints "-"."""
    table = Table(title=title or None, show_edge=False, header_style="bold")
    for heading, _ in columns:
        table.add_column(Text(heading), justify="right")  # Text: "[...]" is not rich markup
    for row in rows:
        table.add_row(*(Text("-" if (v := read(row)) is None else str(v)) for _, read in columns))
    Console(width=max(100, len(columns) * 12)).print(table)


def progress(items: Iterable[T], description: str, total: int | None = None) -> Iterable[T]:
    """``items``, with a progress bar on stderr while they are consumed."""
    return track(items, description=description, total=total, console=Console(stderr=True))


def machine() -> dict[str, Any]:
    """Where a measurement was made, for the files that record it."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"platform": platform.platform(), "processor": platform.processor(), "cores": cores}


def interleaved_medians(
    measurements: Mapping[str, Callable[[], float]], rounds: int
) -> dict[str, list[float]]:
    """Each measurement ``rounds`` times, interleaved so that machine noise hits all alike."""
    if rounds < 1:
        raise ValueError(f"rounds={rounds}: must be >= 1")
    results: dict[str, list[float]] = {name: [] for name in measurements}
    for _ in range(rounds):
        for name, measure in measurements.items():
            results[name].append(measure())
    return results


def report_rates(
    results: dict[str, list[float]], baseline: str, unit: str, out: Path, **extra: Any
) -> dict[str, float]:
    """Print the medians of ``results`` with their ratio to ``baseline``, and write them, every
    round and the machine to ``out`` as JSON. Returns the medians."""
    medians = {name: statistics.median(values) for name, values in results.items()}
    base = medians[baseline]
    rounds = len(next(iter(results.values())))
    rows = [{"name": n, "median": m, "ratio": m / base} for n, m in medians.items()]
    columns: list[Column] = [
        ("", lambda r: r["name"]),
        (f"median {unit}", lambda r: f"{r['median']:,.0f}"),
        (f"x {baseline}", lambda r: f"{r['ratio']:.2f}"),
    ]
    print_table(rows, columns, title=f"medians of {rounds} interleaved rounds")
    record = {"machine": machine(), "medians": medians, "rounds": results, **extra}
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, json.dumps(record, indent=2) + "\n")
    print(f"wrote {out}")
    return medians


def pooled(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    """The statistics of several cells as one: counts added, extremes of extremes."""
    episodes = sum(s["episodes"] for s in summaries)
    return {
        "episodes": episodes,
        "violations": sum(s["violations"] for s in summaries),
        "violation_rate": sum(s["violations"] for s in summaries) / episodes,
        "min_h": min(s["min_h"] for s in summaries),
        "singular": sum(round(s["singular_rate"] * s["episodes"]) for s in summaries),
        "max_abs_delta_deg": max(s["max_abs_delta_deg"] for s in summaries),
    }


def check_writable(out: Path, flag: str = "--out") -> None:
    """A ValueError naming ``flag`` unless a file can be written in ``out``'s folder (which is
    created); a permission check would not do: root passes it, and writing can still fail."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out.parent):
            pass
    except OSError as error:
        raise ValueError(f"{flag} {str(out)!r}: cannot write there ({error})") from None


def check_out_file(out: Path, flag: str = "--out") -> None:
    """A ValueError naming ``flag`` unless ``out`` can be written as a file (not a folder)."""
    if out.is_dir():
        raise ValueError(f"{flag} {str(out)!r}: is a folder; give a file name")
    check_writable(out, flag)


def saved_record(path: Path, flag: str, keys: Sequence[str], what: str) -> dict[str, Any]:
    """The JSON object saved in ``path`` with ``keys``, or a ValueError naming ``flag`` and
    saying why it is not one (``what`` names what it should be)."""
    if not path.is_file():
        raise ValueError(f"{flag} {path}: no such file")
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{flag} {path}: not JSON ({error})") from None
    if not isinstance(record, dict) or any(key not in record for key in keys):
        raise ValueError(f"{flag} {path}: not {what}")
    return record


def write_record(out: Path, started: float, **fields: Any) -> dict[str, Any]:
    """A measurement's ``fields``, the machine and the seconds since ``started`` (a
    ``time.perf_counter()``), written to ``out`` as JSON; returns the record."""
    record = {"machine": machine(), "seconds": time.perf_counter() - started, **fields}
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, json.dumps(record, indent=2) + "\n")
    print(f"wrote {out} in {record['seconds']:.0f} s")
    return record
