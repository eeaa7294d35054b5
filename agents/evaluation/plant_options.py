"""A cell's plant options (`lanekeep_env.plant`): what only a cell checks of them, and the env
arguments they make. The env checks the values themselves when the cell builds its settings."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from lanekeep_env.core import checks
from lanekeep_env.model.vehicle import CHANNELS


class PlantFields(Protocol):
    """What of an `agents.evaluation.Cell` these functions read: its plant options and the
    filter settings they constrain (a protocol, so that this module needs no cell)."""

    @property
    def filter(self) -> str: ...

    @property
    def model(self) -> str: ...

    @property
    def tyres(self) -> str | None: ...

    @property
    def steer_rate_max(self) -> float | None: ...

    @property
    def disturbance(self) -> float | None: ...

    @property
    def disturbance_profile(self) -> str: ...

    @property
    def disturbance_channel(self) -> str: ...

    @property
    def obs_noise(self) -> Any: ...

    @property
    def randomize(self) -> tuple[tuple[str, float, float], ...]: ...

    @property
    def margin(self) -> float: ...

    @property
    def start_margin(self) -> float | None: ...

    @property
    def true_state(self) -> bool: ...

    @property
    def gamma(self) -> float | None: ...


def check_plant(cell: PlantFields) -> None:
    """The plant's settings are checked by the env; here what only a cell has (a filter's
    settings without a filter, a margin for a randomised car), and the forms kept hashable."""
    if cell.filter == "none" and (cell.margin or cell.true_state or cell.gamma is not None):
        raise ValueError(
            f"margin={cell.margin!r}, true_state={cell.true_state!r}, gamma="
            f"{cell.gamma!r}: settings of a filter, and filter='none'"
        )
    object.__setattr__(cell, "true_state", checks.flag("true_state", cell.true_state))
    if cell.model == "dynamic" and cell.tyres is None:  # said, so that its row shows it
        object.__setattr__(cell, "tyres", "dry")
    checks.choice("disturbance_profile", cell.disturbance_profile, ("constant", "gusts"))
    checks.choice("disturbance_channel", cell.disturbance_channel, CHANNELS)
    if isinstance(cell.obs_noise, (list, np.ndarray)):  # kept hashable, as a tuple
        object.__setattr__(cell, "obs_noise", tuple(np.asarray(cell.obs_noise).tolist()))
    if not isinstance(cell.randomize, tuple) or any(
        not isinstance(r, tuple) or len(r) != 3 for r in cell.randomize
    ):
        raise TypeError(f"randomize={cell.randomize!r}: must be ((name, low, high), ...)")
    names = [r[0] for r in cell.randomize]
    if len(set(names)) < len(names):
        raise ValueError(f"randomize={cell.randomize!r}: a name twice")
    if cell.randomize and (cell.margin or cell.start_margin):
        raise ValueError(
            f"margin={cell.margin!r}: a randomised car draws its initial state "
            "in its own lane, not in one narrowed by the margin"
        )


def plant_kwargs(cell: PlantFields) -> dict[str, Any]:
    """The env's plant options of ``cell``; empty by default."""
    kwargs: dict[str, Any] = {
        "tyres": cell.tyres,
        "steer_rate_max": cell.steer_rate_max,
        "obs_noise": cell.obs_noise,
    }
    if cell.disturbance is not None:
        kwargs["disturbance"] = {
            "amplitude": cell.disturbance,
            "profile": cell.disturbance_profile,
            "channel": cell.disturbance_channel,
        }
    if cell.randomize:
        kwargs["randomize"] = {name: (low, high) for name, low, high in cell.randomize}
    return {key: value for key, value in kwargs.items() if value is not None}
