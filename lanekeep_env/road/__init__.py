"""Roads: the centre line of piecewise-linear curvature as pure functions of arc length
(:mod:`.centerline`), and the roads the env names or draws at random (:mod:`.named`)."""

from lanekeep_env.road.centerline import (
    KAPPA_MAX,
    MAX_BREAKPOINTS,
    SLOPE_MAX,
    Road,
    check_road,
    curvature,
    curvature_of,
    curvature_slope,
    curvature_slope_of,
    heading,
    heading_integral,
    heading_integral_of,
    heading_of,
    hold_offset,
    hold_offset_of,
    lane_narrowing,
    segment,
)
from lanekeep_env.road.named import (
    NAMED_ROADS,
    RADIUS_MAX,
    ROAD_NAMES,
    RandomRoads,
    curve,
    curve_jump,
    from_json,
    from_pieces,
    road_spec,
    s_curve,
    spiral,
    straight,
    to_json,
)

__all__ = [
    "KAPPA_MAX", "MAX_BREAKPOINTS", "NAMED_ROADS", "RADIUS_MAX", "ROAD_NAMES", "SLOPE_MAX",
    "RandomRoads", "Road", "check_road", "curvature", "curvature_of", "curvature_slope",
    "curvature_slope_of", "curve", "curve_jump", "from_json", "from_pieces", "heading",
    "heading_integral", "heading_integral_of", "heading_of", "hold_offset", "hold_offset_of",
    "lane_narrowing", "road_spec", "s_curve", "segment", "spiral", "straight", "to_json",
]
