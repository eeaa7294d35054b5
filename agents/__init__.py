"""Controllers that drive LaneKeepLag: the nominal controller (4) and, with the ``rl`` extra, PPO.

Importing this package does not import torch.
"""

from agents.linear import LinearController

__all__ = ["LinearController"]
