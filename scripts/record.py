"""Record one episode per filter, stacked, from the same initial state, as a GIF or MP4.

Each strip is one LaneKeepLag-v0 episode driven by one policy, the nominal controller (4) or a
trained PPO model (``--policy path/model.zip``): no filter, then each of the four filters
(sampled), from ``--state``. The filter's name is written inside its strip. The car is green
while the command passes unchanged, orange while the filter corrects it, red once a corner is out
of the lane (episodes go on out of the lane, to show how far). "h (lane CBF 13)" is the lane
barrier; the LCCBF strip draws its prediction (20) ``x + xi dx/dt`` as a cyan ghost box, ``V xi``
ahead; a ``track`` policy's reference is drawn in magenta. The dashed centre line is fixed to the
road, so it runs past as the camera follows the car.

The default state ("steered-out" of ``lanekeep_env.core.scenario``) keeps every filter busy for
about half a second to a second, and makes the HOCBF singular; ``--speed 0.5`` plays it at half
speed.

``--road curve`` (or ``s-curve``, ``spiral``, ``random``: the env's ``road=``) records the strips
on a curved road, drawn in the world frame: the lane tilts and bends as the road turns, the camera
keeps the car in the middle, and a thin line trails its path. There the defaults are 8 s (at
``V = 10`` m/s the default curve's 80 m, to its end) from ``(0.3, 0.04, 0.0)``, a state of the
LCCBF's safe set in each named road's narrowed lane, written to
``results/figures/filters_<road>.gif`` (``filters_curve.gif``). The nominal controller (4)
observes only ``[y_R, psi, e]``: unfiltered, it leaves the lane in the curve; each filter keeps
the car in it.

    python scripts/record.py [--state -0.4 0.125 0.05] [--seconds 3]
        [--policy agents/policies/track_lccbf/model.zip]
    python scripts/record.py --road curve [--out docs/figures/filters_curve.gif]   # the docs' copy
"""

from __future__ import annotations

import argparse
from pathlib import Path

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents.figures import recording
from lanekeep_env.road.named import ROAD_NAMES


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--road",
        choices=ROAD_NAMES,
        default="straight",
        help="the env's road= (a random road is drawn with --seed)",
    )
    parser.add_argument(
        "--state",
        nargs=3,
        type=float,
        default=None,
        help=f"[y_R, psi, e]; default {recording.DEFAULTS['straight']['state']}, "
        f"{recording.DEFAULTS['curved']['state']} on a curved road",
    )
    parser.add_argument(
        "--seconds", type=float, default=None, help="episode length; default 3, 8 on a curved road"
    )
    parser.add_argument("--fps", type=float, default=10.0, help="frames per second of the video")
    parser.add_argument(
        "--speed",
        type=float,
        default=0.5,
        help="simulated seconds per second of video (0.5: half speed)",
    )
    parser.add_argument(
        "--policy", default="linear", help="'linear' for (4), or a PPO model.zip (agents.load)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seeds a track task's references and a random road"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="a .gif, or a .mp4 (needs imageio-ffmpeg); default "
        "results/figures/filters.gif, filters_<road>.gif on a curved road",
    )
    args = parser.parse_args(argv)
    for name, value in recording.defaults(args.road).items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    for name in ("seconds", "fps", "speed"):
        if not getattr(args, name) > 0:
            parser.error(f"--{name} {getattr(args, name)}: must be > 0")
    return args


def main(args: argparse.Namespace) -> Path:
    return recording.record(args)


if __name__ == "__main__":
    main(parse_args())
