"""The nominal lane-keeping controller (4), with stable-baselines3's `predict` interface."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.core import checks
from lanekeep_env.core.ops import Scalar
from lanekeep_env.core.params import Params


class LinearController:
    """State feedback `u_d = -P_y y_R - P_psi psi` (4), stabilising but not safe under lag.

    With `observes_road=True` the observation carries the road's curvature `kappa` and its
    slope `dkappa/ds` in columns 3 and 4 (`curvature_preview`'s layout, as in
    `LaneKeepLagRoad-v0`), and the controller adds the lag-compensating feedforward
    `l kappa + xi l V dkappa/ds`: the steering that holds the curve, ahead by the lag, with
    the car's `l`, `xi` and `V` given here (Table I by default). Without it, it is (4) on
    the first two columns, whatever follows them (a task's reference, say).

    `predict` matches stable-baselines3's, so the controller and a trained PPO model are
    interchangeable in evaluation code. It takes one observation `(obs,)` or a batch
    `(N, obs)` and returns float32 actions `(1,)` or `(N, 1)`; the env clips them to the
    steering limit. [command][agents.controllers.linear.LinearController.command] (4) and
    [feedforward][agents.controllers.linear.LinearController.feedforward] are the law itself,
    pure functions that the fused evaluation compiles.

    Args:
        P_y: gain on `y_R`, 1/m (Table I: 0.007).
        P_psi: gain on `psi`, dimensionless (Table I: 0.27).
        observes_road: whether the observation carries `kappa` and `dkappa/ds` in columns 3
            and 4, and the controller adds the feedforward.
        l: the car's wheelbase for the feedforward, m (Table I: 2.7).
        xi: the car's steering lag for the feedforward, s (Table I: 0.3).
        V: the car's speed for the feedforward, m/s (Table I: 10).

    Raises:
        ValueError: a value out of the range [Params][lanekeep_env.core.params.Params] takes.
        TypeError: a value that is not a real number, or `observes_road` that is not a bool.
    """

    def __init__(
        self,
        P_y: float = Params.P_y,
        P_psi: float = Params.P_psi,
        *,
        observes_road: bool = False,
        l: float = Params.l,
        xi: float = Params.xi,
        V: float = Params.V,
    ) -> None:
        params = Params(P_y=P_y, P_psi=P_psi, l=l, xi=xi, V=V)  # validates them all
        self.P_y, self.P_psi = params.P_y, params.P_psi
        self.observes_road = checks.flag("observes_road", observes_road)
        self.ahead = (params.l, params.l * params.xi * params.V)

    @property
    def gains(self) -> tuple[float, float, float, float]:
        """`(P_y, P_psi, l, xi l V)`: what `command` and `feedforward` take (1/m, 1, m, m^2)."""
        return self.P_y, self.P_psi, *self.ahead

    @staticmethod
    def command(gains: tuple[float, ...], step: Scalar, y: Scalar, psi: Scalar) -> Scalar:
        """(4) at step `step` of an episode, from the observed `y_R` and `psi`.

        Args:
            gains: `gains` of a controller; (4) reads `P_y` (1/m) and `P_psi`.
            step: the step of the episode (unused by (4); a scripted law's clock).
            y: the observed `y_R`, m: a float, or an array for a batch.
            psi: the observed `psi`, rad, of the same shape.

        Returns:
            The command `u_d = -P_y y_R - P_psi psi`, dimensionless, of the shape of `y`.
        """
        return -gains[0] * y - gains[1] * psi

    @staticmethod
    def feedforward(gains: tuple[float, ...], kappa: Scalar, kappa_slope: Scalar) -> Scalar:
        """`l kappa + xi l V dkappa/ds` from the observed curvature and its slope.

        Args:
            gains: `gains` of a controller; reads `l` (m) and `xi l V` (m^2).
            kappa: the road's curvature at the car, 1/m.
            kappa_slope: its slope `dkappa/ds`, 1/m^2.

        Returns:
            The feedforward command, dimensionless, of the shape of `kappa`.
        """
        return gains[2] * kappa + gains[3] * kappa_slope

    def __call__(self, obs: ArrayLike) -> NDArray[np.float64]:
        """The command for each observation: a float64 array of shape `obs.shape[:-1]`."""
        obs = np.asarray(obs, dtype=np.float64)
        u = self.command(self.gains, 0, obs[..., 0], obs[..., 1])
        if self.observes_road:
            if obs.shape[-1] < 5:
                raise ValueError(
                    f"observes_road=True needs kappa and dkappa/ds in columns 3 and"
                    f" 4 (curvature_preview), got observations {obs.shape}"
                )
            u = u + self.feedforward(self.gains, obs[..., 3], obs[..., 4])
        return np.asarray(u)

    def predict(
        self,
        observation: ArrayLike,
        state: object = None,
        episode_start: object = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        """`(action, None)`, as stable-baselines3's `BaseAlgorithm.predict` returns.

        Args:
            observation: one observation `(obs,)` or a batch `(N, obs)`: `[y_R, psi, ...]` (m,
                rad), with `kappa` and `dkappa/ds` in columns 3 and 4 if `observes_road`.
            state: ignored (the controller has no recurrent state).
            episode_start: ignored.
            deterministic: ignored (the law is deterministic).

        Returns:
            `(action, None)`: float32 commands `u_d`, shape `(1,)` or `(N, 1)`, dimensionless.

        Raises:
            ValueError: `observes_road` and fewer than 5 columns.
        """
        return self(observation)[..., None].astype(np.float32), None

    def __repr__(self) -> str:
        road = ", observes_road=True" if self.observes_road else ""
        return f"LinearController(P_y={self.P_y}, P_psi={self.P_psi}{road})"
