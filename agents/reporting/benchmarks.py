"""The benchmark harness: measurements interleaved so that machine noise hits all alike, their
medians beside a baseline, and the machine they came from."""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from agents.reporting.files import write_text_atomic
from agents.reporting.tables import Column, print_table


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


def write_record(out: Path, started: float, **fields: Any) -> dict[str, Any]:
    """A measurement's ``fields``, the machine and the seconds since ``started`` (a
    ``time.perf_counter()``), written to ``out`` as JSON; returns the record."""
    record = {"machine": machine(), "seconds": time.perf_counter() - started, **fields}
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, json.dumps(record, indent=2) + "\n")
    print(f"wrote {out} in {record['seconds']:.0f} s")
    return record
