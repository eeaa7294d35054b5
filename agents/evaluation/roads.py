"""The road of a cell: a name, a `Road` or a `RandomRoads` (or the JSON form of either), how a
row and a table name it, and the road files of ``scripts/evaluate.py --road-file``.

A road file holds one road's breakpoints: either (a ``.json`` file, or any that starts with
``{``) the JSON form that
`lanekeep_env.road.to_json` writes (``{"type": "Road", "s": [...], "kappa": [...]}``, or a
``RandomRoads`` form), or text with one breakpoint a line, ``s kappa`` (m and 1/m, separated by
spaces, tabs or a comma); blank lines, ``#`` comments and a first line of column names (``s
kappa``) are skipped. The road is named after the file's stem unless its JSON form names it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lanekeep_env.core import checks
from lanekeep_env.road.centerline import Road
from lanekeep_env.road.named import ROAD_NAMES, RandomRoads, from_json, to_json

RoadSpec = str | Road | RandomRoads
"""What a cell's ``road`` holds: a name of `ROAD_NAMES`, or a road object."""
DEFAULT_RANDOM = RandomRoads()


def cell_road(road: object) -> RoadSpec:
    """``road`` as a cell keeps it: a name checked against `ROAD_NAMES`, a JSON form read into
    its road (so that a cell given either form is the same cell), a road object as it is."""
    if isinstance(road, Mapping):
        road = from_json(road)
    if isinstance(road, Road):
        if road.kappa.ndim != 1:
            raise ValueError("road: give one road (kappa of shape (n,)), not a batch")
        return road
    if isinstance(road, RandomRoads):
        return road
    if not isinstance(road, str):
        raise TypeError(
            f"road={road!r}: must be a name of {ROAD_NAMES}, a Road, a RandomRoads "
            "or the JSON form of one (lanekeep_env.road.to_json)"
        )
    return checks.choice("road", road, ROAD_NAMES)


def is_curved(road: RoadSpec) -> bool:
    """Whether the road bends anywhere (random roads may: they count as curved)."""
    if isinstance(road, Road):
        return not road.is_straight
    return road != "straight"


def road_label(road: RoadSpec | Mapping[str, Any]) -> str:
    """A short name for a table or a message: the road's name, or a random road's bound."""
    if isinstance(road, Mapping):  # a row's JSON form
        road = from_json(road)
    if isinstance(road, Road):
        return road.name
    if isinstance(road, RandomRoads):
        if road == DEFAULT_RANDOM:
            return "random"
        return f"random(kappa_max={road.kappa_max:g})"
    return road


def road_record(road: RoadSpec) -> str | dict[str, Any]:
    """The road as a row holds it: its name, or the JSON form of a road object, exactly as
    ``run.json`` records an env's road (`lanekeep_env.road.from_json` reads it back)."""
    return road if isinstance(road, str) else to_json(road)


def read_road_file(path: str | Path) -> Road | RandomRoads:
    """The road in the file ``path`` (JSON or ``s kappa`` text, see the module), or a one-line
    ValueError naming the file and what is wrong with it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"--road-file {str(path)!r}: cannot read it ({error})") from None
    try:
        if path.suffix.lower() == ".json" or text.lstrip().startswith(("{", "[")):
            return _json_road(text, path.stem)
        s, kappa = _breakpoints(text)
        return Road(s, kappa, path.stem)
    except (ValueError, TypeError) as error:
        raise ValueError(f"--road-file {str(path)!r}: {error}") from None


def _json_road(text: str, name: str) -> Road | RandomRoads:
    form = json.loads(text)  # a JSONDecodeError is a ValueError that says where
    if not isinstance(form, dict):
        raise ValueError('the JSON form of a road is an object, {"type": "Road", ...}')
    if form.get("type") == "Road":
        form = {"name": name, **form}
    return from_json(form)


def _breakpoints(text: str) -> tuple[np.ndarray, np.ndarray]:
    """``s`` and ``kappa`` of ``s kappa`` lines (the road checks their values)."""
    rows: list[tuple[float, float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split("#", 1)[0].replace(",", " ").split()
        if not fields:
            continue
        if not rows and fields == ["s", "kappa"]:  # a header
            continue
        try:
            if len(fields) != 2:
                raise ValueError
            rows.append((float(fields[0]), float(fields[1])))
        except ValueError:
            raise ValueError(
                f"line {number}: {line.strip()!r}: needs two numbers, s (m) and kappa (1/m)"
            ) from None
    if not rows:
        raise ValueError("no breakpoints: give one 's kappa' line per breakpoint")
    s, kappa = np.array(rows).T
    return s, kappa
