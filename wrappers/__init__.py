"""CBF safety filters for LaneKeepLag envs, as Gymnasium ActionWrappers."""

from wrappers.cost_api import CostInInfo, CostInTuple
from wrappers.filters import (
    FILTERS,
    BSCBFFilter,
    CBFFilter,
    HOCBFFilter,
    LCCBFFilter,
    SafetyFilter,
)
from wrappers.placement import passes_through

__all__ = [
    "FILTERS",
    "BSCBFFilter",
    "CBFFilter",
    "CostInInfo",
    "CostInTuple",
    "HOCBFFilter",
    "LCCBFFilter",
    "SafetyFilter",
    "passes_through",
]
