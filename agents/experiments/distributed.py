"""Ray for the project's grids (the ``sweep`` extra): Ray Tune trains, Ray tasks evaluate.

`start` starts Ray in this process with ``num_cpus`` CPUs and no dashboard, unless it is
running already or ``address`` names a cluster (``"auto"``, ``"ray://head:10001"``). On a
cluster, every node must see the same files: the sweep's folder and the models it evaluates.

Each evaluation cell is one Ray task of one CPU, and each training trial one Tune trial of one
CPU (torch on one thread); the compiled kernels run on one thread there
(``LANEKEEP_NUM_THREADS=1``), so that no task oversubscribes its CPU.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

from agents import evaluation
from agents.controllers.specs import controller_name
from agents.experiments import adversarial
from lanekeep_env.core import extras

ONE_THREAD = {"env_vars": {"LANEKEEP_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}}


def require_ray() -> Any:
    """The ``ray`` module, or an ImportError naming the ``sweep`` extra."""
    try:
        import ray
        import ray.tune  # ray without its tune extra has no Tuner
    except ImportError as error:
        raise extras.missing("sweep", "Ray (ray[tune])", error) from error
    return ray


def start(address: str | None = None, num_cpus: int = 2) -> Any:
    """Ray, started here unless it runs already; ``address`` joins a cluster instead."""
    ray = require_ray()
    if not ray.is_initialized():
        if address is None:
            ray.init(
                num_cpus=num_cpus,
                include_dashboard=False,
                log_to_driver=False,
                runtime_env=ONE_THREAD,
            )
        else:
            ray.init(address=address, log_to_driver=False, runtime_env=ONE_THREAD)
    return ray


def evaluate_cell(cell: evaluation.Cell, path: str = "auto") -> dict[str, Any]:
    """One cell's row, as ``scripts/evaluate.py`` makes it; a ``.zip`` controller is loaded."""
    policy = None
    if isinstance(cell.controller, str) and cell.controller.endswith(".zip"):
        from agents.rl.ppo import load

        policy = load(cell.controller)
    return adversarial.run_cell(cell, policy, path)


def evaluate_cells(
    cells: list[evaluation.Cell],
    path: str = "auto",
    address: str | None = None,
    num_cpus: int = 2,
    on_row: Callable[[int, dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Every cell's row, each cell a Ray task, in the order given; ``on_row(i, row)`` is called
    for cell ``i`` as soon as its task returns (so that finished work can be kept). Model files
    are handed to the workers as absolute paths; the rows keep the names the cells gave."""
    ray = start(address, num_cpus)
    task = ray.remote(num_cpus=1)(evaluate_cell)
    absolute = [
        dataclasses.replace(c, controller=str(Path(c.controller).resolve()))
        if isinstance(c.controller, str) and c.controller.endswith(".zip")
        else c
        for c in cells
    ]
    pending = {task.remote(cell, path): i for i, cell in enumerate(absolute)}
    rows: list[dict[str, Any]] = [{} for _ in cells]
    while pending:
        (ready,), _ = ray.wait(list(pending), num_returns=1)
        i = pending.pop(ready)
        rows[i] = {**ray.get(ready), "controller": controller_name(cells[i].controller)}
        if on_row is not None:
            on_row(i, rows[i])
    return rows
