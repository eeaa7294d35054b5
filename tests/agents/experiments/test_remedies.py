"""The map's axes with the remedies: each setting's rows, the options each remedy gives its
filter, and the table."""

from agents.evaluation import Cell
from agents.experiments import remedies
from agents.experiments.robustness import AXES, Search

SEARCH = Search(8, 0, ("lccbf",), (), 0.0)


def test_each_remedy_gives_its_filter_the_settings_own_value():
    for axis, options in remedies.REMEDIES.items():
        for _, kwargs in remedies.SETTINGS[axis]:
            for _, of in options:
                cell = Cell(filter="lccbf", **kwargs, **of(kwargs))
                design = cell.design()
                assert design is not None
                if axis == "curve-jump":  # instants 2 ms apart at the setting's own period
                    assert design.preview == remedies.PREVIEW and design.hold == kwargs["dt"]
                    assert design.instants == round(kwargs["dt"] / remedies.SPACING)
                    continue
                assert design.instants == remedies.INSTANTS
                if axis == "rate":
                    assert design.rate == kwargs["steer_rate_max"]
                elif "disturbance_bound" in of(kwargs):
                    assert design.gust.bound == kwargs["disturbance"]
                else:
                    assert design.issf is not None and design.issf.epsilon == 0.1


def test_the_curve_jump_axis_is_todays_filter_and_the_previewing_one_on_the_road():
    rows = remedies.axis_rows("curve-jump", SEARCH)
    assert {(r["label"], r["remedy"]) for r in rows} == {
        (label, remedy) for label in ("0.01 s", "0.05 s") for remedy in ("today", "preview")
    }
    preview = [r for r in rows if r["remedy"] == "preview"]
    assert all(r["violations"] == 0 and r["min_h"] >= 0.0 for r in preview)


def test_the_rate_axis_has_today_and_the_rate_aware_filter_in_both_groups():
    rows = remedies.axis_rows("rate", SEARCH)
    keys = {(r["label"], r["remedy"], r["group"]) for r in rows}
    assert len(rows) == len(keys) == len(AXES["rate"]) * 2 * 2
    assert all(r["episodes"] == 8 and r["filter"] == "lccbf" for r in rows)
    table = remedies.markdown(rows).splitlines()
    assert len(table) == 2 + len(AXES["rate"]) * 2 and "| rate | 2 rad/s | rate-aware |" in table[3]
