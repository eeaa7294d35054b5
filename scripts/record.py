"""Record one episode per filter, side by side, from the same initial state, as a GIF or MP4.

Each panel is one LaneKeepLag-v0 episode driven by the nominal controller (4): no filter, then
each of the four filters (sampled), from ``--state``. The car is green while the command passes
unchanged, orange while the filter corrects it, red once a corner is out of the lane.

    python scripts/record.py [--state 0.0 0.12 0.0] [--seconds 6] [--out docs/figures/filters.gif]
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np
import pygame

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents import LinearController
from lanekeep_env.scenario import PAPER_STATES
from wrappers import FILTERS


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--state", nargs=3, type=float, default=list(PAPER_STATES["heading-out"]))
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--fps", type=float, default=10.0, help="frames per second of the video")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("docs/figures/filters.gif"),
        help="a .gif, or a .mp4 (needs imageio-ffmpeg)",
    )
    return parser.parse_args()


def main(args: argparse.Namespace) -> Path:
    panels = [episode_frames(name, args) for name in ("none", *FILTERS)]
    length = max(len(p) for p in panels)
    panels = [p + [p[-1]] * (length - len(p)) for p in panels]  # an ended episode holds its frame
    video = [np.concatenate([p[k] for p in panels], axis=0) for k in range(length)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.out.suffix == ".gif":
        imageio.mimsave(args.out, video, duration=1000 / args.fps, loop=0)
    else:
        imageio.mimsave(args.out, video, fps=args.fps)
    print(f"wrote {args.out}: {length} frames of {video[0].shape[1]}x{video[0].shape[0]}")
    return args.out


def episode_frames(name: str, args: argparse.Namespace) -> list[np.ndarray]:
    env = gym.make("LaneKeepLag-v0", render_mode="rgb_array", time_limit=args.seconds)
    if name != "none":
        env = FILTERS[name](env)
    every = max(1, round(1 / (args.fps * env.unwrapped.dt)))
    obs, _ = env.reset(options={"state": args.state})
    frames, controller, done, step = [labelled(env.render(), name)], LinearController(), False, 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        while not done:
            obs, _, terminated, truncated, _ = env.step(controller.predict(obs)[0])
            done, step = terminated or truncated, step + 1
            if step % every == 0 or done:
                frames.append(labelled(env.render(), name))
    return frames


def labelled(frame: np.ndarray, name: str) -> np.ndarray:
    """The frame with the filter's name in its lower left corner."""
    if not pygame.font.get_init():
        pygame.font.init()
    text = pygame.font.Font(None, 22).render(
        "no filter" if name == "none" else name.upper(), True, (255, 255, 255)
    )
    pixels = np.transpose(pygame.surfarray.array3d(text), (1, 0, 2))
    mask = (
        pygame.surfarray.array_alpha(text).T > 0
        if text.get_flags() & pygame.SRCALPHA
        else pixels.sum(-1) > 0
    )
    out = frame.copy()
    h, w = pixels.shape[:2]
    region = out[-h - 4 : -4, 6 : 6 + w]
    region[mask] = pixels[mask]
    return out


if __name__ == "__main__":
    main(parse_args())
