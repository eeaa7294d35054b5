"""The robustness map's rate and gust axes again, with the remedies of docs/guarantees.md beside
today's LCCBF: the every-instant LCCBF given the car's rate limit, given the gusts' bound, and
with the input-to-state-safe term (not given the bound). Same settings, starts and controller
groups as the map (`agents.experiments.robustness`). And a road axis the map does not have:
`curve-jump` at dt = 0.01 and 0.05 s, with the every-instant LCCBF that previews the road."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from agents.experiments.every_instant import instants_for
from agents.experiments.robustness import AXES, Search, filter_rows

INSTANTS = 5
"""Instants a hold at the map's dt = 0.01 s: 2 ms apart."""
ISSF_EPSILON = 0.1
"""The input-to-state-safe term's `eps_0`, the best of `scripts/issf.py`'s."""
PREVIEW = 0.3
"""The preview, s: the lag of Table I."""
SPACING = 0.002
"""s between the every-instant filter's instants: 5 a hold at dt = 0.01 s, 25 at 0.05 s."""
SETTINGS = {
    **AXES,
    "curve-jump": [(f"{dt:g} s", {"road": "curve-jump", "dt": dt}) for dt in (0.01, 0.05)],
}
"""The map's axes, and the road axis of the preview."""
REMEDIES: dict[str, list[tuple[str, Callable[[dict[str, Any]], dict[str, Any]]]]] = {
    "rate": [
        (
            "rate-aware",
            lambda kw: {"instants": INSTANTS, "filter_steer_rate_max": kw["steer_rate_max"]},
        ),
    ],
    "disturbance": [
        ("bound given", lambda kw: {"instants": INSTANTS, "disturbance_bound": kw["disturbance"]}),
        ("ISSf", lambda kw: {"instants": INSTANTS, "issf_epsilon": ISSF_EPSILON}),
    ],
    "curve-jump": [
        (
            "preview",
            lambda kw: {"instants": instants_for(kw["dt"], SPACING), "preview": PREVIEW},
        ),
    ],
}
"""Each axis's remedies: a label, and the filter's options at a setting's `Cell` arguments."""


def axis_rows(axis: str, search: Search) -> list[dict[str, Any]]:
    """Today's LCCBF and each remedy at every setting of ``axis``, a row per controller group."""
    rows: list[dict[str, Any]] = []
    for index, (label, kwargs) in enumerate(SETTINGS[axis]):
        base = {"axis": axis, "index": index, "label": label}
        remedies: list[tuple[str, dict[str, Any]]] = [("today", {})]
        remedies += [(name, of(kwargs)) for name, of in REMEDIES[axis]]
        for name, own in remedies:
            for row in filter_rows("lccbf", {**kwargs, **own}, 0.0, search):
                rows.append({**base, "remedy": name, **row})
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    """One line per setting and filter: episodes out (nominal / adversarial), episodes with a
    singular update, the least h, and what the filter costs the nominal controller."""
    lines = [
        "| axis | setting | LCCBF | out | singular | min h | active | tracking error (m) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    keyed = {(r["axis"], r["label"], r["remedy"], r["group"]): r for r in rows}
    for axis, label, remedy in dict.fromkeys((r["axis"], r["label"], r["remedy"]) for r in rows):
        linear = keyed[(axis, label, remedy, "linear")]
        adversarial = keyed[(axis, label, remedy, "adversarial")]
        pair = [linear, adversarial]
        lines.append(
            f"| {axis} | {label} | {remedy} | "
            f"{' / '.join(str(r['violations']) for r in pair)} | "
            f"{' / '.join(str(r['singular']) for r in pair)} | "
            f"{min(r['min_h'] for r in pair):+.1e} | {linear['active']:.3f} | "
            f"{linear['tracking']:.3f} |"
        )
    return "\n".join(lines)
