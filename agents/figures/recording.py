"""Record one episode per filter, stacked, from the same initial state, as a GIF or MP4."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

from lanekeep_env.core import extras
from lanekeep_env.model.design import FILTER_CHOICES

try:
    import imageio.v2 as imageio
except ImportError as error:  # pragma: no cover - exercised by a test that hides imageio
    raise extras.missing("render", "recording (imageio, and highway-env to draw)", error) from error

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents.controllers.linear import LinearController
from lanekeep_env.core.scenario import PAPER_STATES
from lanekeep_env.envs.env import LaneKeepLagEnv, lane_keep_car
from lanekeep_env.envs.rendering import ALERT, GHOST, REFERENCE, Overlay  # the render extra too
from lanekeep_env.model import barriers
from wrappers import FILTERS

STRIPS = FILTER_CHOICES
TRAIL = 200  # reference points kept behind the car
SEPARATOR = 3  # px of black at the top of each strip
GHOST_NOTE = "ghost: the prediction x + xi dx/dt (20)"
REFERENCE_NOTE = "magenta: the task's y_ref"
CURVE_STATE = (0.3, 0.04, 0.0)  # in S_lc ∩ S~ of the lane narrowed for curve, s-curve and spiral
DEFAULTS = {  # --road straight's, then any curved road's
    "straight": {"state": list(PAPER_STATES["steered-out"]), "seconds": 3.0},
    "curved": {"state": list(CURVE_STATE), "seconds": 8.0},
}


def defaults(road: str) -> dict[str, Any]:
    """The state, the seconds and the output file of a recording on ``road`` unless given:
    the paper's "steered-out" state for 3 s on the straight road, a state of the narrowed
    lane's safe set for 8 s on a curved one, into ``results/figures/filters[_<road>].gif``
    (``make demo`` redraws the docs' copy with ``--out``)."""
    suffix = "" if road == "straight" else "_" + road.replace("-", "_")
    kind = "straight" if road == "straight" else "curved"
    return {**DEFAULTS[kind], "out": Path(f"results/figures/filters{suffix}.gif")}


def record(args: argparse.Namespace) -> Path:
    """Every strip's episode stacked frame by frame into ``args.out`` (an ended episode holds
    its last frame), a GIF or, with imageio-ffmpeg, an MP4."""
    strips = [episode_frames(name, args) for name in STRIPS]
    length = max(len(s) for s in strips)
    strips = [s + [s[-1]] * (length - len(s)) for s in strips]
    video: list[ArrayLike] = [np.concatenate([s[k] for s in strips], axis=0) for k in range(length)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.out.suffix == ".gif":
        imageio.mimsave(args.out, video, duration=1000 / args.fps, loop=0)
    else:
        imageio.mimsave(args.out, video, fps=args.fps)
    height, width = np.shape(video[0])[:2]
    print(f"wrote {args.out}: {length} frames of {width}x{height}")
    return args.out


def make_policy(spec: str) -> tuple[Any, dict[str, Any], str]:
    """``(policy, env kwargs it was trained with, task)`` for ``linear`` or a model file."""
    if spec == "linear":
        return LinearController(), {}, "center"
    from agents.rl.ppo import load  # the rl extra: imported only for a model file

    policy = load(spec)
    kwargs = {k: v for k, v in policy.run["env_kwargs"].items() if k != "init_set"}
    return policy, kwargs, policy.task


def make_env(name: str, args: argparse.Namespace) -> tuple[gym.Env, Any]:
    """The strip's env (car, filter, task) and its policy."""
    policy, kwargs, task = make_policy(args.policy)
    kwargs |= {
        "render_mode": "rgb_array",
        "time_limit": args.seconds,
        "terminate_on_violation": False,
        "road": args.road,
    }
    env = gym.make("LaneKeepLag-v0", **kwargs)
    if name != "none":
        env = FILTERS[name](env)
    if task == "track":
        from agents.rl.tasks import TrackTask

        env = TrackTask(env)
    return env, policy


def episode_frames(name: str, args: argparse.Namespace) -> list[np.ndarray]:
    """The strip of one filter: a frame every ``speed / fps`` simulated seconds."""
    env, policy = make_env(name, args)
    car = lane_keep_car(env, "record.py")
    if car.renderer is None:
        raise TypeError(f"record.py needs an env built with render_mode='rgb_array', got {car}")
    every = max(1, round(args.speed / (args.fps * car.dt)))
    obs, _ = env.reset(seed=args.seed, options={"state": args.state})
    overlay = car.renderer.overlay = Overlay(title=title(name))
    frames, done = [render(env, name, overlay)], False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a singular HOCBF is what is shown
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            done = terminated or truncated
            annotate(overlay, name, car, obs, info)
            if car.steps % every == 0 or done:
                frames.append(render(env, name, overlay))
    return frames


def title(name: str) -> str:
    return "no filter" if name == "none" else f"{name.upper()} filter"


def annotate(
    overlay: Overlay, name: str, car: LaneKeepLagEnv, obs: np.ndarray, info: dict[str, Any]
) -> None:
    """Update the overlay after a step: singularity, and a track task's reference."""
    singular = bool(info.get("singular", False))
    overlay.singular |= singular  # since the last frame: render() clears it
    if singular and not any("singular" in text for text, _ in overlay.notes):
        overlay.notes.insert(0, (f"singular first at t = {(car.steps - 1) * car.dt:.2f} s", ALERT))
    if "y_ref" in info:
        from agents.rl.tasks import PREVIEW

        x = car.s if car.course.curved else car.params.V * car.steps * car.dt  # along the road
        overlay.reference = [*overlay.reference[-TRAIL:], (x, float(info["y_ref"]))]
        y_ref_ahead = float(obs[4] + obs[0])  # the observation's previewed error, plus y_R
        overlay.preview = (x + car.params.V * PREVIEW, y_ref_ahead)
        if (REFERENCE_NOTE, REFERENCE) not in overlay.notes:
            overlay.notes.append((REFERENCE_NOTE, REFERENCE))


def render(env: gym.Env, name: str, overlay: Overlay) -> np.ndarray:
    """A frame, with the LCCBF's prediction (20) at the current state for the LCCBF strip,
    and a dark top edge that separates it from the strip above."""
    if name == "lccbf":
        y_hat, psi_hat = barriers.predicted_state(
            lane_keep_car(env, "record.py").state, env.get_wrapper_attr("params")
        )
        overlay.ghost = (float(y_hat), float(psi_hat))
        if (GHOST_NOTE, GHOST) not in overlay.notes:
            overlay.notes.append((GHOST_NOTE, GHOST))
    frame = env.render()
    if not isinstance(frame, np.ndarray):
        raise TypeError(f"record.py needs rgb_array frames, got {type(frame).__name__}")
    frame[:SEPARATOR] = 0
    overlay.singular = False
    return frame
