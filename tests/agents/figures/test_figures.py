"""The paper's figures show what the paper says: checked on the data behind each panel.

``agents.figures.paper_runs.reproduce`` simulates, saves the runs, and draws every figure from
the saved file; each figure function returns what it drew, which these tests read.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from agents.figures import paper_figures, paper_runs, paper_sets
from lanekeep_env.core.params import Params
from lanekeep_env.core.scenario import ATTRACTED_STATES, PAPER_STATES
from lanekeep_env.model import barriers
from lanekeep_env.model.lane import in_init_set, lane_margin

P = Params()


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """Run the script once: ``(what each figure drew, the saved arrays, the figures folder)``."""
    root = tmp_path_factory.mktemp("paper")
    drawn = paper_runs.reproduce(root / "fig", root, dt=0.01)
    return drawn, dict(np.load(root / "paper_trajectories.npz")), root / "fig"


def test_every_figure_is_drawn_from_the_saved_runs(paper):
    drawn, data, figures = paper
    assert sorted(p.name for p in figures.glob("*.png")) == [
        "fig2_lag_free_cbf.png",
        "fig3_safe_sets.png",
        "fig4_trajectories.png",
        "fig5_paths.png",
    ]
    stop = paper_figures.stop_index(data, "hocbf")
    hocbf = data["hocbf/states"][: stop + 1]
    np.testing.assert_array_equal(drawn["figure_4"]["c"]["states"], hocbf)
    np.testing.assert_array_equal(drawn["figure_5"]["lccbf"]["y"], data["lccbf/states"][:, 0])


def test_fig2_the_lag_free_filter_keeps_only_the_lag_free_car_in_s(paper):
    _, data, _ = paper
    assert data["fig2_no_lag/h"].min() >= -1e-9
    assert data["fig2_lag/h"].min() < -1e-3  # the orange trajectory escapes S


def test_fig3a_s_lc_rotates_clockwise_and_stretches_as_the_lag_grows(paper):
    lags = paper[0]["figure_3"]["a_lags"]
    assert tuple(lags) == (0.1, 0.3, 0.5)
    curves = {xi: max(segments, key=len) for xi, segments in lags.items()}
    for xi, curve in curves.items():
        assert np.allclose(curve[0], curve[-1]), "a closed curve, not cut by the axes"
        states = np.column_stack([curve[:, 1], curve[:, 0], np.zeros(len(curve))])
        on_own = np.abs(barriers.lccbf_value(states, Params(xi=xi)))
        assert on_own.max() < 2e-3  # it is S_lc's boundary for its own xi ...
        for other in set(curves) - {xi}:  # ... and no other's
            assert np.abs(barriers.lccbf_value(states, Params(xi=other))).max() > 0.01
    angles = [paper_sets.principal_angle(curves[xi]) for xi in (0.1, 0.3, 0.5)]
    assert angles[0] > angles[1] + 5 > angles[2] + 10  # clockwise, by degrees, as drawn
    reach = [np.abs(curves[xi]).max(axis=0)[1] for xi in (0.1, 0.3, 0.5)]
    assert reach[0] < reach[1] < reach[2]  # and stretched


def test_principal_angle_of_an_ellipse():
    t = np.linspace(0, 2 * np.pi, 400)
    span = np.array([np.ptp(paper_sets.PSI_LIMITS), np.ptp(paper_sets.Y_LIMITS)])
    for angle in (-60.0, -20.0, 30.0):
        a = np.radians(angle)
        box = np.outer(2 * np.cos(t), [np.cos(a), np.sin(a)]) + np.outer(
            0.5 * np.sin(t), [-np.sin(a), np.cos(a)]
        )
        assert paper_sets.principal_angle(box * span) == pytest.approx(angle, abs=0.5)


@pytest.mark.parametrize("panel, name", [("a", "lccbf"), ("c", "bscbf"), ("e", "hocbf")])
def test_fig3_safe_domain_is_drawn_inside_s_tilde(paper, panel, name):
    section = paper[0]["figure_3"][panel]
    points = np.concatenate(section["safe"])
    states = np.column_stack([points[:, 1], points[:, 0], np.zeros(len(points))])
    assert np.abs(paper_sets.safe_domain_value(name, states, P)).max() < 2e-3
    assert barriers.lane_cbf(states, P).min() > -2e-3  # on or inside S~
    assert len(section["S~"]) == 1 and len(section["set"]) >= 1
    stack = paper[0]["figure_3"][chr(ord(panel) + 1)]  # (b), (d), (f): outlines over e
    assert 0.0 in stack and len(stack[0.0]) >= 1
    # Only the HOCBF's safe domain reaches |e| = 0.8: it allows unbounded e (Fig. 3d,f).
    assert (len(stack[0.8]) > 0) == (name == "hocbf")


def test_fig4_one_initial_state_per_column_for_every_filter_and_the_nominal(paper):
    drawn = paper[0]["figure_4"]
    for panel in "abc":
        np.testing.assert_array_equal(drawn[panel]["states"][0], PAPER_STATES["steered-out"])
        np.testing.assert_array_equal(drawn[panel]["nominal"][0], PAPER_STATES["steered-out"])
    assert lane_margin(drawn["a"]["nominal"], P).min() < 0  # the nominal controller fails


@pytest.mark.parametrize("panel, name", [("a", "lccbf"), ("b", "bscbf")])
def test_fig4_lccbf_and_bscbf_stay_in_their_safe_domain(paper, panel, name):
    drawn = paper[0]["figure_4"][panel]
    assert not drawn["singular"]
    assert in_init_set(name, drawn["states"], P).all()


def test_fig4_lccbf_steers_less_than_bscbf(paper):
    drawn = paper[0]["figure_4"]
    assert np.abs(drawn["d"]["filtered"]).max() < np.abs(drawn["f"]["filtered"]).max()


@pytest.mark.parametrize("panel, name", [("a", "lccbf"), ("b", "bscbf")])
def test_fig4_gray_trajectories_start_outside_the_safe_domain_and_end_inside(paper, panel, name):
    gray = paper[0]["figure_4"][panel]["gray"]
    assert len(gray) == len(ATTRACTED_STATES)
    for states in gray:
        assert not in_init_set(name, states[0], P)
        assert in_init_set(name, states[-1], P)
        assert lane_margin(states, P).min() >= 0  # attracted without leaving the lane


def test_fig4_hocbf_stops_at_its_first_singular_instant_at_full_lock(paper):
    drawn, data, _ = paper
    singular = data["hocbf/singular"]
    assert singular[-1] and not singular[:-1].any()  # the simulation stopped there
    trajectory, steering = drawn["figure_4"]["c"], drawn["figure_4"]["h"]
    assert trajectory["singular"]
    assert len(trajectory["states"]) == len(singular)  # up to the state where it is singular
    assert abs(steering["filtered"][-1]) == pytest.approx(45.0)  # full lock ...
    assert steering["ylim"][1] >= 45.0  # ... inside the axis
    assert np.abs(steering["safe"][-1]) > 45.0  # (11) asks for more than the car can steer
    assert steering["t"][-1] == pytest.approx(0.51)


def test_fig4_safe_command_has_no_false_jumps(paper):
    for panel in "dfh":
        safe = paper[0]["figure_4"][panel]["safe"]
        assert not (np.abs(np.diff(safe)) > 90).any()  # NaN-separated where (11) flips sign
    assert np.isnan(paper_figures.broken(np.array([0.0, 89.0, -89.0, -80.0]))).tolist() == [
        False,
        False,
        True,
        False,
    ]


def test_fig5_nominal_corner_leaves_the_lane_while_the_rear_axle_stays_in(paper):
    nominal = paper[0]["figure_5"]["nominal"]
    assert np.abs(nominal["y"]).max() < P.y_max
    out = [corners for corners, is_out in nominal["boxes"] if is_out]
    assert len(out) >= 3  # several boxes drawn red
    assert all(np.abs(corners[:, 1]).max() > P.y_max for corners in out)
    for name in ("lccbf", "bscbf"):
        boxes = paper[0]["figure_5"][name]["boxes"]
        assert all(np.abs(c[:, 1]).max() <= P.y_max and not o for c, o in boxes)


def test_fig5_hocbf_is_stuck_at_its_singular_state(paper):
    drawn, data, _ = paper
    hocbf = drawn["figure_5"]["hocbf"]
    assert hocbf["x"][-1] == pytest.approx(P.V * 0.51)
    np.testing.assert_array_equal(
        hocbf["boxes"][-1][0],
        paper_figures.box_corners(data["hocbf/states"][-2], hocbf["x"][-1], P),
    )


def test_box_corners_match_the_lane_margin():
    rng = np.random.default_rng(0)
    for state in rng.uniform([-1, -0.3, 0], [1, 0.3, 0], size=(50, 3)):
        corners = paper_figures.box_corners(state, 0.0, P)
        assert P.y_max - np.abs(corners[:, 1]).max() == pytest.approx(lane_margin(state, P))
