"""Rendering through highway-env's graphics: frames, orientation, colours, headless, extra; and
what scripts/record.py adds: labels inside each strip, motion, the LCCBF's ghost, references;
curved roads: the lane in the world frame, the camera on the car, its path, record.py --road."""

import itertools
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("highway_env")

from lanekeep_env import road
from lanekeep_env.core.params import Params
from lanekeep_env.envs.rendering import (
    ALERT,
    BARRIER_LABEL,
    CENTRE_LINE,
    COLOURS,
    GHOST,
    PATH,
    REACH,
    REFERENCE,
    ROAD,
    TITLE,
    CentreLine,
    Overlay,
)
from lanekeep_env.model import barriers
from lanekeep_env.road import named as roads
from wrappers import LCCBFFilter

ROOT = Path(__file__).resolve().parents[2]
WHITE = np.array([255, 255, 255])


def frame_at(state, wrap=None, action=None, **kwargs):
    env = gym.make("LaneKeepLag-v0", render_mode="rgb_array", **kwargs)
    env = wrap(env) if wrap else env
    env.reset(options={"state": state})
    if action is not None:
        env.step(np.array([action], np.float32))
    return env.render()


def pixels(frame, colour):
    return np.argwhere((frame == np.array(colour)).all(axis=-1))


def test_frame_shape_dtype_and_metadata():
    frame = frame_at([0.0, 0.0, 0.0], dt=0.02)
    assert frame.shape == (150, 600, 3) and frame.dtype == np.uint8
    env = gym.make("LaneKeepLag-v0", render_mode="rgb_array", dt=0.02)
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    assert env.metadata["render_fps"] == pytest.approx(50.0)


def test_frame_shows_both_lane_lines_and_the_car():
    frame = frame_at([0.0, 0.0, 0.0])
    white_rows = np.flatnonzero((frame == WHITE).all(axis=-1).mean(axis=1) > 0.9)
    lines = [white_rows[0], white_rows[-1]]  # continuous lines across the whole width
    assert lines[1] - lines[0] > 60  # one above, one below the car
    car = pixels(frame, COLOURS["nominal"])
    assert len(car) > 500
    assert lines[0] < car[:, 0].min() and car[:, 0].max() < lines[1]


def test_left_is_up_in_the_frame():
    up = pixels(frame_at([0.5, 0.0, 0.0]), COLOURS["nominal"])[:, 0].mean()
    down = pixels(frame_at([-0.5, 0.0, 0.0]), COLOURS["nominal"])[:, 0].mean()
    assert up < down - 10  # positive y_R (left of the car's direction) is drawn higher


def test_colour_shows_what_the_filter_did():
    # Heading out at full lock from the edge of S_lc: LCCBF must act at once.
    state = [0.0, 0.12, 0.0]
    filtered = frame_at(state, LCCBFFilter, action=1.0)
    assert len(pixels(filtered, COLOURS["active"])) > 500
    assert len(pixels(filtered, COLOURS["nominal"])) == 0
    unfiltered = frame_at(state, action=1.0)
    assert len(pixels(unfiltered, COLOURS["nominal"])) > 500


def test_violation_is_red():
    env = gym.make("LaneKeepLag-v0", render_mode="rgb_array", terminate_on_violation=False)
    env.reset(options={"state": [0.0, 0.05, 0.0]})
    for _ in range(300):
        *_, info = env.step(np.array([1.0], np.float32))
        if info["violation"]:
            break
    assert info["violation"]
    assert len(pixels(env.render(), COLOURS["violation"])) > 500


def test_vector_env_renders_its_first_sub_env():
    env = gym.make_vec("LaneKeepLag-v0", num_envs=3, render_mode="rgb_array")
    env.reset(options={"state": [0.5, 0.0, 0.0]})
    frame = env.render()
    np.testing.assert_array_equal(frame, frame_at([0.5, 0.0, 0.0]))


HEADLESS = """
import gymnasium as gym, numpy as np, lanekeep_env
for mode in ("rgb_array", "human"):
    env = gym.make("LaneKeepLag-v0", render_mode=mode)
    env.reset(seed=0)
    env.step(np.zeros(1, np.float32))
frame = gym.make("LaneKeepLag-v0", render_mode="rgb_array")
frame.reset(seed=0)
print(int((frame.render() == 255).all(axis=-1).sum()))
"""


@pytest.mark.parametrize("driver", ["dummy", None])
def test_rendering_works_with_and_without_the_dummy_video_driver(driver):
    env = {k: v for k, v in os.environ.items() if k != "SDL_VIDEODRIVER"}
    if driver:
        env["SDL_VIDEODRIVER"] = driver
    code = HEADLESS if driver else HEADLESS.replace('("rgb_array", "human")', '("rgb_array",)')
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert int(result.stdout.split()[-1]) > 1000  # white lane lines: not a blank frame


def test_missing_extra_names_it():
    code = (
        "import sys; sys.modules['highway_env'] = None\n"
        "import gymnasium as gym, lanekeep_env\n"
        "try:\n    gym.make('LaneKeepLag-v0', render_mode='rgb_array')\n"
        "except ImportError as e:\n    print(e)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert "lanekeep-lag[render]" in result.stdout


def test_gymnasium_check_env_passes_with_rendering():
    from gymnasium.utils.env_checker import check_env

    check_env(
        gym.make("LaneKeepLag-v0", render_mode="rgb_array").unwrapped, skip_render_check=False
    )


# What a recording adds: the centre line, the overlay, and scripts/record.py's strips.


def renderer_after(state, overlay=None, steps=0):
    env = gym.make("LaneKeepLag-v0", render_mode="rgb_array")
    env.reset(options={"state": state})
    car = env.unwrapped
    car.steps = steps  # the car is drawn at x_R = V t, with t = steps * dt
    car.renderer.overlay = overlay or Overlay()
    return env.render(), car.renderer


def test_centre_line_runs_past_as_the_camera_follows_the_car():
    state = [0.0, 0.0, 0.0]
    before, renderer = renderer_after(state, steps=0)
    after, _ = renderer_after(state, steps=5)  # 0.5 m further along the road
    car = pixels(before, COLOURS["nominal"])
    np.testing.assert_array_equal(car, pixels(after, COLOURS["nominal"]))  # the car stays put
    row = renderer.surface.pos2pix(0.0, 0.0)[1]
    marks = [np.flatnonzero((f[row] == CENTRE_LINE).all(-1)) for f in (before, after)]
    shift = round(0.5 * renderer.surface.scaling)
    assert len(marks[0]) > 100 and not np.array_equal(marks[0], marks[1])
    moved = np.intersect1d(marks[0] - shift, marks[1])
    assert len(moved) >= 0.9 * min(len(m) for m in marks)  # the marks moved back by 0.5 m


def test_ghost_box_is_drawn_at_the_lccbf_prediction():
    p = Params()
    state = np.array([-0.4, 0.125, 0.05])
    y_hat, psi_hat = barriers.predicted_state(state, p)
    frame, renderer = renderer_after(state, Overlay(ghost=(y_hat, psi_hat)))
    ghost = pixels(frame, GHOST)
    assert len(ghost) > 150
    # Its middle is where the box of the predicted state lies, V xi ahead of the car.
    centre = renderer.box_centre(p.V * p.xi, y_hat, psi_hat)
    expected = np.array(renderer.surface.pos2pix(*centre))[::-1]  # (row, column)
    np.testing.assert_allclose(ghost.mean(axis=0), expected, atol=3)
    car = pixels(frame, COLOURS["nominal"])
    assert ghost[:, 0].mean() < car[:, 0].mean() - 5  # heading left: the prediction is higher up
    assert ghost[:, 1].mean() > car[:, 1].mean() + 50  # and ahead
    assert len(pixels(renderer_after(state)[0], GHOST)) == 0  # no overlay, no ghost


def test_reference_and_title_are_drawn_where_asked():
    overlay = Overlay(
        title="LCCBF filter",
        reference=[(-5.0, 1.0), (0.0, 1.0)],
        preview=(10.0, 1.0),
        notes=[("note", ALERT)],
    )
    frame, renderer = renderer_after([0.0, 0.0, 0.0], overlay)
    reference = pixels(frame, REFERENCE)
    row = renderer.surface.pos2pix(0.0, -1.0)[1]
    assert len(reference) > 50 and np.abs(reference[:, 0] - row).max() <= 4
    title = pixels(frame, TITLE)
    assert len(title) > 20 and title[:, 0].max() < 0.2 * frame.shape[0]  # in the top band
    assert pixels(frame, ALERT)[:, 0].min() > 0.8 * frame.shape[0]  # notes: the bottom band
    assert BARRIER_LABEL == "h (lane CBF 13)"


def record(tmp_path, *extra):
    """scripts/record.py's strips, as ``(frames, strip height)``."""
    imageio = pytest.importorskip("imageio.v2")
    out = tmp_path / "filters.gif"
    subprocess.run(
        [sys.executable, "scripts/record.py", "--seconds", "1", "--out", str(out), *extra],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    frames = [f[..., :3] for f in imageio.mimread(out)]
    return frames, frames[0].shape[0] // 5


def test_record_labels_each_strip_inside_it_and_shows_the_filters_at_work(tmp_path):
    frames, height = record(tmp_path)
    assert height == 150 and len(frames) == 21  # a frame per 0.05 s, played at half speed
    assert all(np.any(a != b) for a, b in itertools.pairwise(frames))  # never frozen
    strips = [[f[k * height : (k + 1) * height] for f in frames] for k in range(5)]
    for strip in strips:
        title = pixels(strip[0], TITLE)
        assert len(title) > 20 and title[:, 0].max() < 30  # its label, in its own top band
        assert (strip[0][:3] == 0).all()  # a dark edge parts it from the strip above
    assert all(len(pixels(f, GHOST)) > 150 for f in strips[2])  # LCCBF (third strip) only
    assert not any(len(pixels(f, GHOST)) for k in (0, 1, 3, 4) for f in strips[k])
    assert any(len(pixels(f, COLOURS["violation"])) > 500 for f in strips[0])  # no filter: out
    assert any(len(pixels(f, ALERT)) for f in strips[4])  # HOCBF: singular
    assert not any(len(pixels(f, ALERT)) for k in range(4) for f in strips[k])
    for k in range(1, 5):  # each filter acts, for longer than the first 0.2 s
        active = [len(pixels(f, COLOURS["active"])) > 500 for f in strips[k]]
        assert sum(active) >= 5, k


def test_record_draws_a_track_policys_reference(tmp_path):
    pytest.importorskip("stable_baselines3")
    frames, height = record(tmp_path, "--policy", "agents/policies/track_lccbf/model.zip")
    last = frames[-1]
    for k in range(5):
        assert len(pixels(last[k * height : (k + 1) * height], REFERENCE)) > 30


# Curved roads.

CURVE_STATE = [0.3, 0.04, 0.0]
TEXT_BAND = 30  # px at the top: the overlay's white text, not lane lines


def curved_env(rd="curve", wrap=None, **kwargs):
    env = gym.make(
        "LaneKeepLag-v0", road=rd, render_mode="rgb_array", terminate_on_violation=False, **kwargs
    )
    return wrap(env) if wrap else env


def frame_after(env, steps, state=CURVE_STATE):
    env.reset(options={"state": state})
    for _ in range(steps):
        env.step(np.zeros(1, np.float32))
    return env.render()


def white_slope(frame, line="lower"):
    """The slope (rows per column, up negative) of a white lane line below the text band: the
    lowest (``"lower"``) or highest white pixel of each column that has one."""
    white = (frame[TEXT_BAND:] == WHITE).all(axis=-1)
    columns = np.flatnonzero(white.any(axis=0))
    assert len(columns) > 300  # a line across most of the frame
    if line == "lower":
        rows = white.shape[0] - 1 - np.argmax(white[::-1, columns], axis=0)
    else:
        rows = np.argmax(white[:, columns], axis=0)
    return np.polyfit(columns, rows, 1)[0]


def test_curved_frame_has_the_shape_and_differs_from_the_straight_one():
    curved = frame_after(curved_env(wrap=LCCBFFilter), 250)  # s = 25 m: into the left arc
    straight = frame_after(curved_env("straight", LCCBFFilter), 250)
    assert curved.shape == straight.shape == (150, 600, 3) and curved.dtype == np.uint8
    assert np.any(curved != straight)
    full_rows = (curved[TEXT_BAND:] == WHITE).all(axis=-1).mean(axis=1) > 0.9
    assert not full_rows.any()  # no boundary runs level across the frame, as on a straight road
    # Turning left, the lane rises to the right (left is up), so its lower line runs across the
    # frame; a right turn is its mirror image: the lane falls, and its upper line runs across.
    right_turn = frame_after(curved_env(roads.curve(left=False), LCCBFFilter), 250)
    assert white_slope(curved) < -0.02 and white_slope(right_turn, "upper") > 0.02
    assert abs(white_slope(straight)) < 1e-3 and abs(white_slope(straight, "upper")) < 1e-3


def test_curved_lane_lines_run_y_max_either_side_of_the_dashed_centre_line():
    env = curved_env(wrap=LCCBFFilter)
    frame = frame_after(env, 400)  # s = 40 m, in the arc
    offset = env.unwrapped.params.y_max * env.unwrapped.renderer.surface.scaling  # px
    white = (frame == WHITE).all(axis=-1)
    checked = 0
    for column in [*range(0, 200, 10), *range(420, 600, 10)]:  # clear of the car
        dashes = np.flatnonzero((frame[:, column] == CENTRE_LINE).all(axis=-1))
        if len(dashes) == 0:
            continue
        for row in (dashes.mean() - offset, dashes.mean() + offset):
            if TEXT_BAND < row < frame.shape[0] - 5:
                near = white[round(row) - 5 : round(row) + 6, column]
                assert near.any(), (column, row)
                checked += 1
    assert checked >= 10


def test_curved_centre_line_is_the_integrated_heading():
    kappa = 0.01  # an arc of 100 m radius from s = 0: a circle, before 0 as well
    line = CentreLine(road.Road(np.zeros(1), np.array([kappa])), 120.0, 3.5)
    for s in (-40.0, 0.0, 30.0, 100.0):
        x, y, yaw = line.pose(s, 0.5, 0.1)  # 0.5 m to the left, 0.1 rad from the tangent
        angle = kappa * s
        expected = (
            np.sin(angle) / kappa - 0.5 * np.sin(angle),
            (1 - np.cos(angle)) / kappa + 0.5 * np.cos(angle),
        )
        np.testing.assert_allclose((x, y), expected, atol=1e-3)
        assert yaw == pytest.approx(angle + 0.1)
    assert line.end >= 120.0


def test_left_is_up_on_a_curved_road():
    """At the start of the curve road (straight), offsets to the left bring the upper line nearer
    to the car in the middle of the frame."""
    gaps = []
    for y in (0.5, -0.5):
        frame = frame_after(curved_env(), 0, [y, 0.0, 0.0])
        rows = np.flatnonzero((frame[:, 560] == WHITE).all(axis=-1))  # right of the text
        gaps.append(rows[rows > 75].min() - 75 - (75 - rows[rows < 75].max()))
    assert gaps[0] > 15 and gaps[1] < -15


def car_pixels(frame):
    return np.concatenate([pixels(frame, colour) for colour in COLOURS.values()])


@pytest.mark.parametrize("rd", ["curve", "s-curve", "spiral"])
def test_camera_keeps_the_car_in_the_middle_along_a_whole_curved_episode(rd):
    env = curved_env(rd, time_limit=8.0)  # no filter: it leaves the lane, the camera follows it
    env.reset(options={"state": CURVE_STATE})
    done, centres, statuses = False, [], set()
    while not done:
        *_, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        done = terminated or truncated
        if env.unwrapped.steps % 40 == 0:
            car = car_pixels(env.render())
            assert len(car) > 500
            centres.append(car.mean(axis=0))
            statuses.add(bool(info["violation"]))
    assert env.unwrapped.s == pytest.approx(80.0, abs=0.5) and len(centres) == 20
    np.testing.assert_allclose(centres, [[75, 300]] * len(centres), atol=12)
    assert statuses == {False, True}  # in the lane, then out of it


def test_recent_path_trails_the_car_and_a_reset_clears_it():
    env = curved_env(wrap=LCCBFFilter)
    env.reset(options={"state": CURVE_STATE})
    assert len(pixels(env.render(), PATH)) == 0  # one position: no line yet
    for _ in range(30):
        for _ in range(10):
            env.step(np.zeros(1, np.float32))
        frame = env.render()
    path = pixels(frame, PATH)
    assert len(path) > 300
    assert path[:, 1].max() <= 300 and path[:, 1].min() < 50  # behind the car, across the frame
    renderer = env.unwrapped.renderer
    assert len(renderer.path) == 31
    env.reset(options={"state": CURVE_STATE})
    assert len(pixels(env.render(), PATH)) == 0 and len(renderer.path) == 1


def test_a_new_road_rebuilds_the_centre_line_and_clears_the_path():
    env = curved_env("random")
    env.reset(seed=0)
    env.render()
    renderer, first = env.unwrapped.renderer, env.unwrapped.road
    assert renderer.line.road is first
    env.unwrapped.steps = 5  # not a reset: only the new road tells
    env.render()
    assert len(renderer.path) == 2
    env.unwrapped.road = roads.curve(radius=50.0)
    frame = env.render()
    assert renderer.line.road is env.unwrapped.road and len(renderer.path) == 1
    assert len(pixels(frame, PATH)) == 0


def test_an_equal_road_keeps_the_path_as_the_vector_env_redraws_its_first_car():
    env = gym.make_vec("LaneKeepLag-v0", num_envs=2, road="random", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(20):  # its render hands over road.row(0): a new object, the same road
        for _ in range(5):
            env.step(np.zeros((2, 1), np.float32))
        frame = env.render()
    assert len(pixels(frame, PATH)) > 100


def test_centre_line_extends_ahead_of_a_car_far_along_the_road():
    env = curved_env()
    frame_after(env, 0)
    car = env.unwrapped
    car.s, car.steps = 1000.0, 10_000  # far beyond the road's last breakpoint (80 m)
    frame = env.render()
    assert car.renderer.line.end >= 1000.0 + REACH
    rows, columns = np.nonzero((frame[TEXT_BAND:] == WHITE).all(axis=-1))
    assert len(rows) > 1000 and columns.min() < 150 and columns.max() > 450  # lines across
    assert len(car_pixels(frame)) > 500


def test_record_on_a_curved_road(tmp_path):
    frames, height = record(tmp_path, "--road", "curve", "--seconds", "2.5")
    assert height == 150 and len(frames) == 51
    assert all(np.any(a != b) for a, b in itertools.pairwise(frames))
    strips = [frames[-1][k * height : (k + 1) * height] for k in range(5)]
    for strip in strips:
        assert len(pixels(strip, TITLE)) > 20
        assert len(pixels(strip, PATH)) > 100  # each car's path
        assert white_slope(strip) < -0.02  # s = 25 m: the lane rises into the left turn
    assert len(pixels(strips[2], GHOST)) > 150


def test_record_defaults_follow_the_road():
    pytest.importorskip("imageio")
    from agents.figures import recording

    straight, curve = recording.defaults("straight"), recording.defaults("s-curve")
    assert (straight["seconds"], straight["out"]) == (3.0, Path("results/figures/filters.gif"))
    assert straight["state"] == [-0.4, 0.125, 0.05]
    assert (curve["seconds"], curve["out"]) == (8.0, Path("results/figures/filters_s_curve.gif"))
    assert curve["state"] == list(CURVE_STATE)


def test_record_video_works_with_the_render_extra(tmp_path):
    pytest.importorskip("moviepy")  # in the render extra, for gymnasium's RecordVideo
    env = gym.make("LaneKeepLag-v0", render_mode="rgb_array", time_limit=0.3)
    folder = tmp_path / "videos"
    env = gym.wrappers.RecordVideo(LCCBFFilter(env), str(folder), disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.ones(1, dtype=np.float32))
        done = terminated or truncated
    env.close()
    videos = list(folder.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_the_header_sits_on_a_band_that_the_turning_lane_lines_do_not_cross():
    env = curved_env(wrap=LCCBFFilter)
    env.reset(options={"state": CURVE_STATE})
    renderer = env.unwrapped.renderer
    band = slice(2, 5 + renderer.font.get_height())  # blit_line's band at the top
    clear = slice(480, None)  # columns right of the header's text
    crossed = 0
    for _ in range(16):
        for _ in range(50):
            env.step(np.zeros(1, np.float32))
        frame = env.render()
        assert (frame[band, clear] == ROAD).all()  # the band: only the road's colour
        below = frame[band.stop : band.stop + 3, clear]
        crossed += bool((below == WHITE).all(axis=-1).any())  # a lane line reaches the band
    assert crossed > 0
