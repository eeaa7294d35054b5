"""Controllers that drive LaneKeepLag: the nominal controller (4) and, with the ``rl`` extra, PPO.

Importing this package does not import torch.
"""

from typing import Any

from agents.linear import LinearController

__all__ = ["LinearController", "load"]


def load(path: Any) -> Any:
    """A trained PPO policy (:func:`agents.ppo.load`); imports stable-baselines3 only now."""
    from agents.ppo import load as load_ppo

    return load_ppo(path)
