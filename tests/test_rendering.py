"""Rendering through highway-env's graphics: frames, orientation, colours, headless, extra."""

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("highway_env")

from lanekeep_env.rendering import COLOURS
from wrappers import LCCBFFilter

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
