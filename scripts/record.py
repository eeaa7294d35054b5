"""Record one episode per filter, stacked, from the same initial state, as a GIF or MP4.

Each strip is one LaneKeepLag-v0 episode driven by one policy, the nominal controller (4) or a
trained PPO model (``--policy path/model.zip``): no filter, then each of the four filters
(sampled), from ``--state``. The filter's name is written inside its strip. The car is green
while the command passes unchanged, orange while the filter corrects it, red once a corner is out
of the lane (episodes go on out of the lane, to show how far). "h (lane CBF 13)" is the lane
barrier; the LCCBF strip draws its prediction (20) ``x + xi dx/dt`` as a cyan ghost box, ``V xi``
ahead; a ``track`` policy's reference is drawn in magenta. The dashed centre line is fixed to the
road, so it runs past as the camera follows the car.

The default state ("steered-out" of ``lanekeep_env.scenario``) keeps every filter busy for about
half a second to a second, and makes the HOCBF singular; ``--speed 0.5`` plays it at half speed.

``--road curve`` (or ``s-curve``, ``spiral``, ``random``: the env's ``road=``) records the strips
on a curved road, drawn in the world frame: the lane tilts and bends as the road turns, the camera
keeps the car in the middle, and a thin line trails its path. There the defaults are 8 s (at
``V = 10`` m/s the default curve's 80 m, to its end) from ``(0.3, 0.04, 0.0)``, a state of the
LCCBF's safe set in each named road's narrowed lane, written to ``docs/figures/filters_<road>.gif``
(``filters_curve.gif``). The nominal controller (4) observes only ``[y_R, psi, e]``: unfiltered,
it leaves the lane in the curve; each filter keeps the car in it.

    python scripts/record.py [--state -0.4 0.125 0.05] [--seconds 3] [--policy models/x/model.zip]
    python scripts/record.py --road curve [--out docs/figures/filters_curve.gif]
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

try:
    import imageio.v2 as imageio
except ImportError as error:  # pragma: no cover - exercised by a test that hides imageio
    raise ImportError("recording needs imageio (and highway-env, pygame-ce to draw): "
                      "pip install 'lanekeep-lag[render]'") from error  # fmt: skip

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents import LinearController, load
from lanekeep_env.core.scenario import PAPER_STATES
from lanekeep_env.envs.env import LaneKeepLagEnv, lane_keep_car
from lanekeep_env.envs.rendering import ALERT, GHOST, REFERENCE, Overlay  # the render extra too
from lanekeep_env.model import barriers
from lanekeep_env.road.named import ROAD_NAMES
from wrappers import FILTERS

STRIPS = ("none", *FILTERS)
TRAIL = 200  # reference points kept behind the car
SEPARATOR = 3  # px of black at the top of each strip
GHOST_NOTE = "ghost: the prediction x + xi dx/dt (20)"
REFERENCE_NOTE = "magenta: the task's y_ref"
CURVE_STATE = (0.3, 0.04, 0.0)  # in S_lc ∩ S~ of the lane narrowed for curve, s-curve and spiral
DEFAULTS = {  # --road straight's, then any curved road's
    "straight": {"state": list(PAPER_STATES["steered-out"]), "seconds": 3.0},
    "curved": {"state": list(CURVE_STATE), "seconds": 8.0},
}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--road", choices=ROAD_NAMES, default="straight",
                        help="the env's road= (a random road is drawn with --seed)")
    parser.add_argument("--state", nargs=3, type=float, default=None,
                        help=f"[y_R, psi, e]; default {DEFAULTS['straight']['state']}, "
                             f"{DEFAULTS['curved']['state']} on a curved road")
    parser.add_argument("--seconds", type=float, default=None,
                        help="episode length; default 3, 8 on a curved road")
    parser.add_argument("--fps", type=float, default=10.0, help="frames per second of the video")
    parser.add_argument("--speed", type=float, default=0.5,
                        help="simulated seconds per second of video (0.5: half speed)")
    parser.add_argument("--policy", default="linear",
                        help="'linear' for (4), or a PPO model.zip (agents.load)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seeds a track task's references and a random road")
    parser.add_argument("--out", type=Path, default=None,
                        help="a .gif, or a .mp4 (needs imageio-ffmpeg); default "
                             "docs/figures/filters.gif, filters_<road>.gif on a curved road")
    args = parser.parse_args(argv)
    defaults = DEFAULTS["straight" if args.road == "straight" else "curved"]
    for name, value in defaults.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    if args.out is None:
        suffix = "" if args.road == "straight" else "_" + args.road.replace("-", "_")
        args.out = Path(f"docs/figures/filters{suffix}.gif")
    for name in ("seconds", "fps", "speed"):
        if not getattr(args, name) > 0:
            parser.error(f"--{name} {getattr(args, name)}: must be > 0")
    return args


def main(args: argparse.Namespace) -> Path:
    strips = [episode_frames(name, args) for name in STRIPS]
    length = max(len(s) for s in strips)
    strips = [s + [s[-1]] * (length - len(s)) for s in strips]  # an ended episode holds its frame
    video: list[ArrayLike] = [np.concatenate([s[k] for s in strips], axis=0)
                              for k in range(length)]  # fmt: skip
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
    policy = load(spec)
    kwargs = {k: v for k, v in policy.run["env_kwargs"].items() if k != "init_set"}
    return policy, kwargs, policy.task


def make_env(name: str, args: argparse.Namespace) -> tuple[gym.Env, Any]:
    """The strip's env (car, filter, task) and its policy."""
    policy, kwargs, task = make_policy(args.policy)
    kwargs |= {"render_mode": "rgb_array", "time_limit": args.seconds,
               "terminate_on_violation": False, "road": args.road}  # fmt: skip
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


def annotate(overlay: Overlay, name: str, car: LaneKeepLagEnv, obs: np.ndarray,
             info: dict[str, Any]) -> None:  # fmt: skip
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
            lane_keep_car(env, "record.py").state, env.get_wrapper_attr("params"))  # fmt: skip
        overlay.ghost = (float(y_hat), float(psi_hat))
        if (GHOST_NOTE, GHOST) not in overlay.notes:
            overlay.notes.append((GHOST_NOTE, GHOST))
    frame = env.render()
    if not isinstance(frame, np.ndarray):
        raise TypeError(f"record.py needs rgb_array frames, got {type(frame).__name__}")
    frame[:SEPARATOR] = 0
    overlay.singular = False
    return frame


if __name__ == "__main__":
    main(parse_args())
