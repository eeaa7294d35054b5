"""Where a trained policy's mean lies when the filter corrects it: beyond the bound it was cut at?

    python scripts/corrected_steps.py results/safe_rl/trials/track_lccbf_xi0.3_s0 --episodes 20

Runs each trained policy (a folder with ``model.zip`` and ``run.json``) under the filter it was
trained under, sampling its actions as in training, and counts, at the steps where the filter
cut the command (not singular), those at which the policy's mean itself lies beyond the bound:
where relabelling the corrected action pulls the wrong way (docs/safe_rl.md). Prints one line a
policy: corrected steps and that share.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=100, help="the first episode's seed")
    return parser.parse_args(argv)


def beyond_the_bound(folder: Path, episodes: int, seed: int) -> tuple[int, float]:
    """(corrected steps, the share of them with the policy's mean beyond the bound)."""
    from agents.rl.policy import load

    policy = load(folder)
    env = policy.make_env()
    corrected = beyond = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        done = False
        while not done:
            action, _ = policy.model.predict(obs, deterministic=False)
            # The mean, clipped to [-1, 1]: beyond a bound inside the interval exactly when the
            # mean itself is.
            mean = float(policy.model.predict(obs, deterministic=True)[0][0])
            obs, _, terminated, truncated, info = env.step(action * policy.u_max)
            done = terminated or truncated
            if info["filter_active"] and not info["singular"]:
                corrected += 1
                bound = info["u_filtered"] / policy.u_max
                cut_from_above = info["u_nominal"] > info["u_filtered"]
                beyond += mean > bound if cut_from_above else mean < bound
    return corrected, beyond / max(1, corrected)


def main(args: argparse.Namespace) -> None:
    for folder in args.policies:
        corrected, share = beyond_the_bound(folder, args.episodes, args.seed)
        print(f"{folder}: {corrected} corrected steps, the mean beyond the bound at {share:.1%}")


if __name__ == "__main__":
    main(parse_args())
