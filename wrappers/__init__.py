"""CBF safety filters for LaneKeepLag envs, as Gymnasium ActionWrappers."""

from wrappers.filters import (
    FILTERS,
    BSCBFFilter,
    CBFFilter,
    HOCBFFilter,
    LCCBFFilter,
    SafetyFilter,
)

__all__ = [
    "FILTERS",
    "BSCBFFilter",
    "CBFFilter",
    "HOCBFFilter",
    "LCCBFFilter",
    "SafetyFilter",
]
