"""A deterministic policy from plain weights: a network trained elsewhere, run by the project.

A ``.npz`` file holds the linear layers in order, ``weight_0``, ``bias_0``, ``weight_1``, ...
(``weight_i`` of shape ``(out, in)``, as torch's ``nn.Linear`` stores it), and ``activation``
(``"tanh"`` or ``"relu"``) between them; the last layer has none. The network maps an
observation to an action in ``[-1, 1]`` (clipped there, as stable-baselines3 clips a Gaussian
sample), and `MLPPolicy.predict` returns the physical command ``u = u_max a`` that
LaneKeepLag-v0 takes, as `agents.rl.policy.TrainedPolicy` does. OmniSafe's actors are exported
so (``integrations/omnisafe/train.py``): their mean network is the deterministic policy.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core.limits import DEFAULT_DELTA_MAX

ACTIVATIONS: dict[str, Callable[[NDArray[np.float64]], NDArray[np.float64]]] = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
}


class MLPPolicy:
    """The policy in ``path`` (see the module), for a car of steering limit ``delta_max``.

    Raises:
        FileNotFoundError: no such file.
        ValueError: the file holds no layers, layers that do not chain, or an activation
            other than those of `ACTIVATIONS`.
    """

    def __init__(self, path: str | Path, delta_max: float = DEFAULT_DELTA_MAX) -> None:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such policy file")
        with np.load(path) as saved:
            arrays = {key: saved[key] for key in saved.files}
        self.path, self.u_max = path, math.tan(delta_max)
        self.activation = str(arrays.pop("activation", "tanh"))
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"{path}: activation {self.activation!r} is not one of {list(ACTIVATIONS)}"
            )
        count = sum(key.startswith("weight_") for key in arrays)
        try:
            self.layers = [(arrays[f"weight_{i}"], arrays[f"bias_{i}"]) for i in range(count)]
        except KeyError as missing:
            raise ValueError(f"{path}: layer {missing} is missing") from None
        shapes = [w.shape for w, _ in self.layers]
        if (
            not shapes
            or any(a[0] != b[1] for a, b in itertools.pairwise(shapes))
            or shapes[-1][0] != 1
        ):
            raise ValueError(f"{path}: layers {shapes} do not chain to one action")

    def action(self, observation: Any) -> NDArray[np.float64]:
        """The network's action in ``[-1, 1]`` for a batch of observations ``(n, obs)``."""
        x = np.asarray(observation, dtype=np.float64)
        activate = ACTIVATIONS[self.activation]
        for i, (weight, bias) in enumerate(self.layers):
            x = x @ weight.T + bias
            x = activate(x) if i < len(self.layers) - 1 else x
        return np.clip(x, -1.0, 1.0)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """stable-baselines3's ``predict``: the physical command for one observation or a
        batch (float32, ``(1,)`` or ``(n, 1)``), and ``state`` unchanged."""
        single = np.ndim(observation) == 1
        u = self.action(np.atleast_2d(observation)) * self.u_max
        return (u[0] if single else u).astype(np.float32), state
