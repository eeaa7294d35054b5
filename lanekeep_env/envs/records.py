"""The env's keyword arguments in JSON form: what ``env.spec`` and a training run's ``run.json``
record, so that ``gymnasium.make(env.spec)``, ``env.spec.to_json()`` and ``agents.load`` rebuild
the same env.

A `Road` or `RandomRoads` becomes its
`to_json` form, a `Tyres` or a
`Disturbance` with a named profile the dict of its fields, numpy
arrays and numbers plain lists and floats. The env takes each of these forms back as it is.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from collections.abc import Mapping
from typing import Any

import numpy as np

from lanekeep_env.model.vehicle import Tyres
from lanekeep_env.plant.options import Disturbance
from lanekeep_env.road import named as roads
from lanekeep_env.road.centerline import Road


def json_value(value: Any) -> Any:
    """``value`` in a form that ``json.dumps`` takes and the env takes back; unchanged where
    there is none (a function of time as a disturbance's profile)."""
    if isinstance(value, (Road, roads.RandomRoads)):
        return roads.to_json(value)
    if isinstance(value, Tyres) or (
        isinstance(value, Disturbance) and isinstance(value.profile, str)
    ):
        return dataclasses.asdict(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {key: json_value(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(json_value(item) for item in value)
    return value


def json_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Every value of ``kwargs`` in its JSON form (`json_value`)."""
    return {key: json_value(value) for key, value in kwargs.items()}


def recorded_kwargs(kwargs: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``kwargs`` in JSON form, or a ValueError naming the first argument that has none (said
    before any work, so that a run is never lost to a record that cannot be written)."""
    form = json_kwargs(kwargs)
    for key, value in form.items():
        try:
            json.dumps(value, allow_nan=False)
        except (TypeError, ValueError) as error:
            raise ValueError(
                f"{key}={kwargs[key]!r}: {where} cannot record it as JSON "
                f"({error}); give it by name or as a dict"
            ) from error
    return form


class JsonSpec:
    """A mixin for the env classes: the spec that ``gymnasium.make`` sets keeps the env's
    arguments in JSON form, so that it serialises and rebuilds the same env."""

    _spec: Any = None

    @property
    def spec(self) -> Any:
        return self._spec

    @spec.setter
    def spec(self, value: Any) -> None:
        if value is not None:
            value = copy.copy(value)
            value.kwargs = json_kwargs(value.kwargs)
        self._spec = value
