"""The parts of scripts/tyre_filters.py: one each, in order."""

from agents.experiments import tyre_parts
from agents.experiments.tyre_filters import Run


def test_the_parts_are_the_scripts_and_their_rows_come_in_order(monkeypatch):
    assert list(tyre_parts.PART_ROWS) == [
        "dynamic",
        "every_instant",
        "remedies",
        "mismatch",
        "cost",
    ]
    calls = []
    fake = {part: (lambda run, part=part: calls.append(part) or [{"part": part}]) for part in "ab"}
    monkeypatch.setattr(tyre_parts, "PART_ROWS", fake)
    assert tyre_parts.part_rows(["b", "a"], Run(1, 0, 0.05)) == [{"part": "b"}, {"part": "a"}]
    assert calls == ["b", "a"]
