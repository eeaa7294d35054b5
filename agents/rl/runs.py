"""What a training run is called (its folder and its TensorBoard run), and where it may go."""

from __future__ import annotations

import hashlib
import json
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def run_name(
    task: str,
    filter: str,
    seed: int,
    intervention_penalty: float = 0.0,
    cost_limit: float | None = None,
    corrected_actions: bool = False,
    xi: float | None = None,
    algorithm: str = "ppo",
    hyperparameters: Mapping[str, Any] | None = None,
    lagrangian_lr: float | None = None,
    lagrangian: str | None = None,
    censored_actions: bool = False,
) -> str:
    """``<task>_<filter>[_<algorithm>][_xi<lag>][_c<penalty>][_d<cost limit>[_ppolag]]
    [_dlr<rate>][_corrected][_censored][_h<digest>]_s<seed>``: a run's folder and its
    TensorBoard run.
    ``_ppolag`` marks the cost-critic PPO-Lagrangian (``lagrangian="ppo-lag"``); a cost limit
    without it is the reward-shaping one, the only one before there were two, so that older
    runs keep their names and what they mean. The algorithm
    is named unless it is PPO, the Lagrangian rate unless it is the default (None), and
    hyperparameters given over the defaults by `hyperparameter_digest`; so PPO's runs with
    the defaults keep the names they always had. Numbers keep six significant digits;
    ``agents.sweep`` refuses a grid in which two trials would share a name."""
    parts = [task, filter]
    parts += [] if algorithm == "ppo" else [algorithm]
    parts += [] if xi is None else [f"xi{xi:g}"]
    parts += [f"c{intervention_penalty:g}"] if intervention_penalty else []
    parts += [] if cost_limit is None else [f"d{cost_limit:g}"]
    parts += ["ppolag"] if cost_limit is not None and lagrangian == "ppo-lag" else []
    parts += [] if lagrangian_lr is None else [f"dlr{lagrangian_lr:g}"]
    parts += ["corrected"] if corrected_actions else []
    parts += ["censored"] if censored_actions else []
    parts += [f"h{hyperparameter_digest(hyperparameters)}"] if hyperparameters else []
    return "_".join([*parts, f"s{seed}"])


def hyperparameter_digest(hyperparameters: Mapping[str, Any]) -> str:
    """Six hex digits of the SHA-256 of the hyperparameters as canonical JSON: a short name
    for any set of them (the set itself is in the run's ``run.json``)."""
    canonical = json.dumps(hyperparameters, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:6]


def check_out_place(out: Path, flag: str = "--out") -> None:
    """A one-line ValueError naming ``flag`` unless ``out`` is, or can be made as, a folder
    to write in: its nearest existing ancestor (itself, if it exists) must be a folder that a
    file can be written in. It makes nothing, so a refused command leaves nothing behind."""
    existing = next(p for p in (out, *out.parents) if p.exists())  # "." ends a relative one
    if not existing.is_dir():
        where = "is a file" if existing == out else f"lies under the file {existing}"
        raise ValueError(f"{flag} {out}: {where}, not a folder")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        raise ValueError(f"{flag} {out}: cannot write in {existing} ({error.strerror})") from None
