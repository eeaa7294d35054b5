"""CBF safety filters for LaneKeepLag envs, as Gymnasium ActionWrappers."""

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
    "HOCBFFilter",
    "LCCBFFilter",
    "SafetyFilter",
    "passes_through",
]
