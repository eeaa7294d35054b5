"""The nominal lane-keeping controller (4), with stable-baselines3's ``predict`` interface."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.ops import Scalar
from lanekeep_env.params import Params


class LinearController:
    """State feedback ``u_d = -P_y y_R - P_psi psi`` (4), stabilising but not safe under lag.

    On a curved road whose observation carries the curvature (``curvature_preview``, as
    ``LaneKeepLagRoad-v0``'s does: ``kappa`` and ``dkappa/ds`` in columns 3 and 4), it adds the
    lag-compensating feedforward ``l kappa + xi l V dkappa/ds``: the steering that holds the curve,
    ahead by the lag, with the car's ``l``, ``xi`` and ``V`` given here (Table I by default). On
    ``[y_R, psi, e]`` alone it is (4).

    ``predict`` matches stable-baselines3's, so the controller and a trained PPO model are
    interchangeable in evaluation code. It takes one observation ``(3,)`` or a batch ``(N, 3)``
    and returns float32 actions ``(1,)`` or ``(N, 1)``; the env clips them to the steering limit.
    :meth:`command` is the law itself, a pure function that the fused evaluation compiles.
    """

    def __init__(
        self,
        P_y: float = Params.P_y,
        P_psi: float = Params.P_psi,
        *,
        l: float = Params.l,
        xi: float = Params.xi,
        V: float = Params.V,
    ) -> None:
        params = Params(P_y=P_y, P_psi=P_psi, l=l, xi=xi, V=V)  # validates them all
        self.P_y, self.P_psi = params.P_y, params.P_psi
        self.feedforward = (params.l, params.l * params.xi * params.V)

    @property
    def gains(self) -> tuple[float, float, float, float]:
        return self.P_y, self.P_psi, *self.feedforward

    @staticmethod
    def command(
        gains: tuple[float, ...], step: Scalar, y: Scalar, psi: Scalar,
        kappa: Scalar = 0.0, kappa_slope: Scalar = 0.0,
    ) -> Scalar:  # fmt: skip
        """(4) at step ``step`` of an episode, from the observed ``y_R`` and ``psi``, plus the
        feedforward of the observed curvature ``kappa`` and its slope ``dkappa/ds``."""
        return -gains[0] * y - gains[1] * psi + gains[2] * kappa + gains[3] * kappa_slope

    def __call__(self, obs: ArrayLike) -> NDArray[np.float64]:
        """The command for each observation: a float64 array of shape ``obs.shape[:-1]``."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.shape[-1] >= 5:  # the road's curvature is observed
            road = obs[..., 3], obs[..., 4]
            return np.asarray(self.command(self.gains, 0, obs[..., 0], obs[..., 1], *road))
        return np.asarray(self.command(self.gains, 0, obs[..., 0], obs[..., 1]))

    def predict(
        self,
        observation: ArrayLike,
        state: object = None,
        episode_start: object = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        """``(action, None)``, as stable-baselines3's ``BaseAlgorithm.predict`` returns."""
        return self(observation)[..., None].astype(np.float32), None

    def __repr__(self) -> str:
        l, ahead = self.feedforward
        return f"LinearController(P_y={self.P_y}, P_psi={self.P_psi}, l={l}, l xi V={ahead:g})"
