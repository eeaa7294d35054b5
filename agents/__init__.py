"""Controllers that drive LaneKeepLag: the nominal controller (4) and, with the ``rl`` extra, PPO.

Importing this package does not import torch.
"""

from typing import Any

from lanekeep_env import aliases

aliases.install()  # agents.rl.ppo, agents.rl.tasks, ... of earlier versions

from agents.controllers.linear import LinearController  # noqa: E402

__all__ = ["LinearController", "load", "pretrained"]


def load(path: Any) -> Any:
    """A trained policy (`agents.rl.policy.load`); imports stable-baselines3 only now."""
    from agents.rl.ppo import load as load_ppo

    return load_ppo(path)


def pretrained(name: str) -> Any:
    """A pretrained policy by name (`agents.policies.NAMES`: ``center_none``, ``track_none``,
    ``track_lccbf``), from the installed package, whatever the working folder."""
    from agents.policies import pretrained as load_pretrained

    return load_pretrained(name)
