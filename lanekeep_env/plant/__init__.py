"""The car that drives where it is not the filters' model: the plant options (`.options`),
its motion and the fleet of a vector env (the dynamic single-track car itself is
`lanekeep_env.model.vehicle`, which the tyre-model filters design on too)."""

from lanekeep_env.plant.options import (
    CRITICAL_SHARE,
    DISTURBANCE_MAX,
    MODELS,
    NOISE_CHUNK,
    NOISE_MAX,
    RANDOMIZABLE,
    RATE_MAX,
    Disturbance,
    Plant,
    car_params,
    oversteer_worst,
    plant_of,
    range_corners,
    stacked,
    with_rows,
)

__all__ = [
    "CRITICAL_SHARE",
    "DISTURBANCE_MAX",
    "MODELS",
    "NOISE_CHUNK",
    "NOISE_MAX",
    "RANDOMIZABLE",
    "RATE_MAX",
    "Disturbance",
    "Plant",
    "car_params",
    "oversteer_worst",
    "plant_of",
    "range_corners",
    "stacked",
    "with_rows",
]
