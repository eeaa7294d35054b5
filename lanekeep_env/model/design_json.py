"""A `FilterDesign`'s JSON form, so that a filter built with ``design=`` has a spec that
``env.spec.to_json()`` can write and ``gym.make(EnvSpec.from_json(...))`` can rebuild.

The form is ``{"type": "FilterDesign", "barrier", "params", "hold", "u_max", "feedforward",
"tyres", "instants"}``, with ``params`` every field of `Params`, ``tyres`` None (model (3); a
form without the key, written before the tyre model, reads so too) or every field of `Tyres`,
``instants`` None (a form without it reads so) or the every-instant filter's count, and
``gust`` None (no disturbance; so too without the key) or ``{"channel", "bound"}``, and
``rate`` None (so too without the key) or the steering-rate limit the filter respects, and
``issf`` None (so too without the key) or ``{"epsilon", "lam", "channel"}``, and
``preview`` None (so too without the key) or the every-instant filter's preview, s, and
``rate_invariant`` False (so too without the key) or True.
`from_json` inverts `to_json` exactly (floats go through JSON's shortest round-trip repr) and
checks every value, as `design_filter` would have.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from lanekeep_env.core import checks
from lanekeep_env.core.limits import DT_RANGE
from lanekeep_env.core.params import Params
from lanekeep_env.model.design import BARRIER_NAMES, FilterDesign
from lanekeep_env.model.every_instant import MAX_INSTANTS
from lanekeep_env.model.gusts import NO_GUST, Gust
from lanekeep_env.model.issf import Issf
from lanekeep_env.model.safety import FEEDFORWARDS
from lanekeep_env.model.vehicle import CHANNELS, Tyres

FIELDS = (
    "barrier",
    "params",
    "hold",
    "u_max",
    "feedforward",
    "tyres",
    "instants",
    "gust",
    "rate",
    "issf",
    "preview",
    "rate_invariant",
)
OPTIONAL = ("tyres", "instants", "gust", "rate", "issf", "preview", "rate_invariant")
"""The keys of the form beside ``type``; all but ``OPTIONAL`` are required."""


def to_json(design: FilterDesign) -> dict[str, Any]:
    """The JSON form of ``design``."""
    if not isinstance(design, FilterDesign):
        raise TypeError(f"design={design!r}: to_json takes a FilterDesign")
    return {
        "type": "FilterDesign",
        "barrier": design.barrier,
        "params": dataclasses.asdict(design.params),
        "hold": design.hold,
        "u_max": design.u_max,
        "feedforward": design.feedforward,
        "tyres": None if design.tyres is None else dataclasses.asdict(design.tyres),
        "instants": design.instants,
        "gust": None if design.gust == NO_GUST else design.gust._asdict(),
        "rate": design.rate,
        "issf": None if design.issf is None else design.issf._asdict(),
        "preview": design.preview,
        "rate_invariant": design.rate_invariant,
    }


def from_json(form: Mapping[str, Any]) -> FilterDesign:
    """The design of a form of `to_json`; an error naming a key or a value it does not take."""
    if form.get("type") != "FilterDesign":
        raise ValueError(f"design type={form.get('type')!r}: must be 'FilterDesign'")
    unknown = sorted(set(form) - {"type", *FIELDS})
    missing = sorted(set(FIELDS) - set(form) - set(OPTIONAL))
    if unknown or missing:
        raise TypeError(f"design form: unknown keys {unknown}, missing {missing}; takes {FIELDS}")
    if not isinstance(form["params"], Mapping):
        raise TypeError(f"design params={form['params']!r}: must be a mapping of Params' fields")
    checks.known_names("design params", form["params"], {"the fields": _param_names()})
    hold = form["hold"]
    if hold is not None:
        hold = checks.in_range("design hold", hold, *DT_RANGE, "s", low_open=False)
    u_max = checks.real_number("design u_max", form["u_max"])
    if not 0.0 < u_max < math.inf:
        raise ValueError(f"design u_max={u_max!r}: must be > 0")
    return FilterDesign(
        checks.choice("design barrier", form["barrier"], BARRIER_NAMES),
        Params(**form["params"]),
        hold,
        u_max,
        checks.choice("design feedforward", form["feedforward"], FEEDFORWARDS),
        _tyres_of(form.get("tyres")),
        _instants_of(form.get("instants"), hold),
        _gust_of(form.get("gust")),
        None if form.get("rate") is None else checks.real_number("design rate", form["rate"]),
        _issf_of(form.get("issf")),
        _preview_of(form.get("preview")),
        checks.flag("design rate_invariant", form.get("rate_invariant", False)),
    )


def _preview_of(preview: object) -> float | None:
    return None if preview is None else checks.real_number("design preview", preview)


def _instants_of(count: object, hold: float | None) -> int | None:
    if count is None:
        return None
    if hold is None:
        raise ValueError(f"design instants={count!r}: needs a hold (the sampled filter)")
    return checks.integer("design instants", count, 1, MAX_INSTANTS)


def _gust_of(form: object) -> Gust:
    if form is None:
        return NO_GUST
    if not isinstance(form, Mapping):
        raise TypeError(f"design gust={form!r}: must be None or {{'channel': ..., 'bound': ...}}")
    checks.known_names("design gust", form, {"the fields": Gust._fields})
    bound = checks.real_number("design gust bound", form.get("bound"))
    return Gust(checks.choice("design gust channel", form.get("channel"), CHANNELS), bound)


def _issf_of(form: object) -> Issf | None:
    if form is None:
        return None
    if not isinstance(form, Mapping):
        raise TypeError(f"design issf={form!r}: must be None or {{'epsilon', 'lam', 'channel'}}")
    checks.known_names("design issf", form, {"the fields": Issf._fields})
    epsilon = checks.real_number("design issf epsilon", form.get("epsilon"))
    lam = checks.real_number("design issf lam", form.get("lam", 0.0))
    channel = form.get("channel", CHANNELS[0])
    return Issf(epsilon, lam, checks.choice("design issf channel", channel, CHANNELS))


def _tyres_of(form: object) -> Tyres | None:
    if form is None:
        return None
    if not isinstance(form, Mapping):
        raise TypeError(f"design tyres={form!r}: must be None or a mapping of Tyres' fields")
    names = tuple(f.name for f in dataclasses.fields(Tyres))
    checks.known_names("design tyres", form, {"the fields": names})
    return Tyres(**form)


def _param_names() -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(Params))
