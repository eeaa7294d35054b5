"""Frames of the car in its lane, drawn with highway-env's own road and vehicle graphics.

Imported only when an env is built with a ``render_mode``: highway-env and the pygame-ce it needs
are the optional ``render`` extra. Drawing goes straight onto a highway-env ``WorldSurface``, never
through its ``EnvViewer``, which switches itself off under ``SDL_VIDEODRIVER=dummy`` and then
returns blank frames.

Orientation: the car drives to the right; left, positive ``y_R``, is up in the frame (highway-env
draws its y axis downwards, so the renderer mirrors y and psi). The camera follows the car; the
dashed centre line is fixed to the road, so it runs past the car and shows its motion.

On a curved road (``draw(..., road=rd)``) the lane is a highway-env ``PolyLaneFixedWidth`` along
the centre line in the world frame, the x axis along the road's tangent at ``s = 0``:
``C(s) = int_0^s (cos theta, sin theta)`` with ``theta`` the road's heading (closed form), summed
by trapezoids `SPACING` m apart, once per road (`CentreLine`). The car's rear axle is
at ``C(s) + y_R N(s)``, ``N`` the left normal, with yaw ``theta(s) + psi``; the camera keeps it in
the middle of the frame without turning, so the lane tilts and bends as the road turns. The car's
path, its last `PATH_POINTS` drawn positions, trails behind it; a reset clears it.

A recording can set `LaneRenderer.overlay` before each ``env.render()``: a title inside the
frame, the LCCBF's predicted state (20) as a ghost box, and a track task's reference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env import road as geometry
from lanekeep_env.core.params import Params

try:
    import pygame
    from highway_env.road.graphics import LaneGraphics, WorldSurface
    from highway_env.road.lane import LineType, PolyLaneFixedWidth, StraightLane
    from highway_env.road.road import Road, RoadNetwork
    from highway_env.vehicle.graphics import VehicleGraphics
    from highway_env.vehicle.kinematics import Vehicle
except ImportError as error:  # pragma: no cover - exercised by a test that hides the modules
    raise ImportError(
        "rendering LaneKeepLag needs highway-env and pygame-ce: pip install 'lanekeep-lag[render]'"
    ) from error

COLOURS = {  # the car's colour says what the filter did on the last step
    "nominal": (50, 200, 0),  # no filter, or the filter let the command through
    "active": (255, 150, 0),  # the filter changed the command
    "violation": (200, 0, 0),  # a corner is out of the lane
}
ROAD = (100, 100, 100)
TEXT = (255, 255, 255)
TITLE = (255, 230, 80)  # the overlay's title; unlike any car's lights (its colour lightened)
ALERT = (255, 60, 60)  # "SINGULAR"
CENTRE_LINE = (215, 215, 215)  # not pure white: the tests find the boundaries by their white
GHOST = (0, 200, 255)  # the predicted state's box
REFERENCE = (255, 0, 255)  # a track task's y_ref
DASH, GAP = 3.0, 3.0  # m, the centre line's marks
BARRIER_LABEL = "h (lane CBF 13)"  # the h that the env passes to draw()
PATH = (150, 150, 255)  # the car's recent path on a curved road
PATH_POINTS = 200  # positions of the rear axle kept, one per frame
SPACING = 0.5  # m between the points of a curved road's centre line
BEHIND = 50.0  # m of road before s = 0
REACH = 20.0  # m of road drawn either side of the car: the frame's half-diagonal (12 m) and more
PIECE = 2.0  # m, the straight pieces of a curved lane's boundary lines


@dataclass
class Overlay:
    """What a recording adds to the frame; empty by default, so a plain render is unchanged.

    ``ghost`` is ``(y_hat, psi_hat)``, the predicted state (20) ``x + xi dx/dt``, drawn ``V xi``
    ahead of the car, where the car will be when the prediction comes due. ``reference`` holds
    ``(x, y_ref)`` points of a track task's reference, ``preview`` one point ahead of the car.
    """

    title: str = ""
    ghost: tuple[float, float] | None = None
    reference: Sequence[tuple[float, float]] = field(default_factory=list)
    preview: tuple[float, float] | None = None
    singular: bool = False  # the filter found no admissible command on the last step
    notes: list[tuple[str, tuple[int, int, int]]] = field(default_factory=list)  # bottom line


class CentreLine:
    """Road ``rd``'s centre line in the world frame (y left, not mirrored), from ``s = -BEHIND``
    to at least ``end``, and highway-env's lane along it (y mirrored); ``C(0) = (0, 0)``."""

    def __init__(self, rd: geometry.Road, end: float, width: float) -> None:
        self.road = rd
        count = math.ceil((end + BEHIND) / SPACING) + 1
        self.s = np.asarray(-BEHIND + SPACING * np.arange(count), dtype=np.float64)
        theta = np.asarray(geometry.heading(rd, self.s))
        steps = SPACING * (np.exp(1j * theta[1:]) + np.exp(1j * theta[:-1])) / 2  # trapezoids
        points = np.concatenate([[0.0], np.cumsum(steps)])
        points -= points[round(BEHIND / SPACING)]  # the origin at s = 0
        self.x, self.y = points.real, points.imag
        continuous = (LineType.CONTINUOUS, LineType.CONTINUOUS)
        self.lane = PolyLaneFixedWidth(
            list(zip(self.x, -self.y, strict=True)), width=width, line_types=continuous
        )

    @property
    def end(self) -> float:
        return float(self.s[-1])

    def pose(self, s: float, y: float, psi: float) -> tuple[float, float, float]:
        """``(x, y, yaw)`` in the world of a point ``y`` m left of the centre line at ``s``, with
        heading ``psi`` from the road's tangent there."""
        theta = float(geometry.heading(self.road, s))
        cx, cy = float(np.interp(s, self.s, self.x)), float(np.interp(s, self.s, self.y))
        return cx - y * math.sin(theta), cy + y * math.cos(theta), theta + psi

    def points(self, s: NDArray[np.float64]) -> list[tuple[float, float]]:
        """The centre line's world points at arc lengths ``s``."""
        return list(zip(np.interp(s, self.s, self.x), np.interp(s, self.s, self.y), strict=True))

    def longitudinal(self, s: float) -> float:
        """The lane's own coordinate at arc length ``s``."""
        return s + BEHIND


class LaneRenderer:
    """Draws one car; ``frame`` returns an ``(height, width, 3)`` uint8 array."""

    def __init__(self, params: Params, width: int = 600, height: int = 150) -> None:
        self.params = params
        self.size = (width, height)
        self.surface = WorldSurface(self.size, 0, pygame.Surface(self.size))
        self.surface.scaling = 0.6 * height / (2 * params.y_max)  # the lane fills 60% of the height
        continuous = (LineType.CONTINUOUS, LineType.CONTINUOUS)
        # A lane long enough for any episode: its lines at y = +-y_max.
        self.lane = StraightLane(
            [-1e3, 0.0], [1e7, 0.0], width=2 * params.y_max, line_types=continuous
        )
        network = RoadNetwork()
        network.add_lane("start", "end", self.lane)
        self.vehicle = Vehicle(Road(network), [0.0, 0.0])
        self.vehicle.LENGTH = params.l + params.l_f + params.l_r
        self.vehicle.WIDTH = params.w
        if not pygame.font.get_init():
            pygame.font.init()
        self.font = pygame.font.Font(None, max(12, height // 7))
        self.overlay = Overlay()
        self.line: CentreLine | None = None  # the last curved road's, cached
        self.curved = False  # whether the last frame was of a curved road
        self.path: list[tuple[float, float]] = []  # the rear axle's world positions
        self.window: Any = None
        self.clock: Any = None

    def draw(
        self,
        state: NDArray[np.float64],
        time: float,
        h: float,
        status: str,
        s: float = 0.0,
        road: geometry.Road | None = None,
    ) -> None:
        """Draw the car of ``state`` coloured by ``status``: at ``x_R = V time`` on the straight
        road (``road=None``), at arc length ``s`` of a curved ``road``."""
        p = self.params
        y, psi, e = (float(v) for v in state)
        self.curved = road is not None
        pose = (p.V * time, y, psi) if road is None else self.follow(road, s, y, psi, time)
        centre = self.box_centre(*pose)
        self.vehicle.position, self.vehicle.heading = centre, -pose[2]
        self.vehicle.action["steering"] = -math.atan(e)  # highway-env turns the front tyres by it
        self.vehicle.color = COLOURS[status]
        camera = centre if self.curved else np.array([centre[0], 0.0])  # follow the car
        self.surface.move_display_window_to(camera)
        self.surface.fill(ROAD)
        if self.curved:
            self.draw_curved_road(s)
        else:
            LaneGraphics.display(self.lane, self.surface)
            self.draw_centre_line()
        self.draw_reference()
        VehicleGraphics.display(self.vehicle, self.surface, offscreen=True)  # no display needed
        if self.overlay.ghost is not None:  # V xi ahead along the road
            along = s if self.curved else p.V * time
            self.draw_ghost(*self.world(along + p.V * p.xi, *self.overlay.ghost))
        self.draw_text(math.degrees(math.atan(e)), h, status)

    def follow(
        self, rd: geometry.Road, s: float, y: float, psi: float, time: float
    ) -> tuple[float, float, float]:
        """The car's world pose at ``s`` on ``rd``; caches the road's centre line (a new road, or
        one that the car is about to drive off, rebuilds it) and records the car's path."""
        line = self.line
        same_road = line is not None and (line.road is rd or line.road == rd)
        if not same_road or time == 0.0:
            self.path = []  # a new episode
        if line is None or not same_road or s + REACH > line.end:
            end = max(float(rd.s[-1]), 2.0 * s) + 4 * REACH
            line = self.line = CentreLine(rd, end, 2 * self.params.y_max)
        pose = line.pose(s, y, psi)
        self.path = [*self.path[1 - PATH_POINTS :], pose[:2]]
        return pose

    def world(self, x: float, y: float, psi: float = 0.0) -> tuple[float, float, float]:
        """The world pose of lane coordinates ``(x, y, psi)``: ``x`` is the distance along the
        straight road, the arc length on a curved one."""
        if self.curved and self.line is not None:
            return self.line.pose(x, y, psi)
        return x, y, psi

    def box_centre(self, x: float, y: float, psi: float) -> NDArray[np.float64]:
        """The middle of the box of a car with its rear axle at ``(x, y)``, in highway-env's
        coordinates (y mirrored)."""
        to_centre = (self.params.l + self.params.l_f - self.params.l_r) / 2
        return np.array([x + to_centre * math.cos(psi), -(y + to_centre * math.sin(psi))])

    def draw_centre_line(self) -> None:
        """Road marks at y = 0, fixed to the road: they run past as the camera follows the car."""
        left = self.surface.origin[0]
        right = left + self.size[0] / self.surface.scaling
        period = DASH + GAP
        row = self.surface.pos2pix(0.0, 0.0)[1]
        thickness = max(1, self.surface.pix(0.15))
        for start in np.arange(math.floor(left / period) * period, right, period):
            x0 = self.surface.pos2pix(start, 0.0)[0]
            rect = (x0, row - thickness // 2, self.surface.pix(DASH), thickness)
            pygame.draw.rect(self.surface, CENTRE_LINE, rect)

    def draw_curved_road(self, s: float) -> None:
        """The lane's boundary lines, the dashed centre line and the car's path, near ``s``."""
        assert self.line is not None
        lane, surface = self.line.lane, self.surface
        starts = self.line.longitudinal(s - REACH) + PIECE * np.arange(2 * REACH / PIECE)
        for side in (-0.5, 0.5):
            lats = [side * lane.width_at(a) for a in starts]
            LaneGraphics.draw_stripes(lane, surface, list(starts), list(starts + PIECE), lats)
        period = DASH + GAP
        thickness = max(1, surface.pix(0.15))
        starts = np.arange(math.floor((s - REACH) / period) * period, s + REACH, period)
        dashes = self.line.points(np.linspace(starts, starts + DASH, 7, axis=-1).ravel())
        for k in range(0, len(dashes), 7):
            pixels = [surface.pos2pix(x, -y) for x, y in dashes[k : k + 7]]
            pygame.draw.lines(surface, CENTRE_LINE, False, pixels, thickness)
        if len(self.path) >= 2:
            path = [surface.pos2pix(x, -y) for x, y in self.path]
            pygame.draw.lines(surface, PATH, False, path, 2)

    def draw_ghost(self, x: float, y: float, psi: float) -> None:
        """The outline of the box of a car with its rear axle at ``(x, y)`` and yaw ``psi``."""
        p = self.params
        ahead, behind, half = p.l + p.l_f, -p.l_r, p.w / 2
        c, s = math.cos(psi), math.sin(psi)
        corners = [
            (x + a * c - b * s, y + a * s + b * c)
            for a, b in ((ahead, half), (ahead, -half), (behind, -half), (behind, half))
        ]
        pixels = [self.surface.pos2pix(cx, -cy) for cx, cy in corners]
        pygame.draw.polygon(self.surface, GHOST, pixels, width=2)

    def draw_reference(self) -> None:
        """A track task's reference: the path of ``y_ref`` so far and the previewed point, as
        ``(x, y_ref)`` lane coordinates (see `world`)."""
        world = [self.world(x, y)[:2] for x, y in self.overlay.reference]
        points = [self.surface.pos2pix(x, -y) for x, y in world]
        if len(points) >= 2:
            pygame.draw.lines(self.surface, REFERENCE, False, points, width=2)
        if self.overlay.preview is not None:
            x, y, _ = self.world(*self.overlay.preview)
            pygame.draw.circle(self.surface, REFERENCE, self.surface.pos2pix(x, -y), 4)

    def draw_text(self, delta_deg: float, h: float, status: str) -> None:
        """Title, steering, barrier and status above the lane; the overlay's notes below it."""
        top = [(self.overlay.title, TITLE)] if self.overlay.title else []
        top += [(f"delta {delta_deg:+5.1f} deg", TEXT), (f"{BARRIER_LABEL} {h:+.4f}", TEXT)]
        top += [("SINGULAR", ALERT) if self.overlay.singular else (status, TEXT)]
        self.blit_line(top, 4)
        if self.overlay.notes:
            self.blit_line(self.overlay.notes, self.size[1] - self.font.get_height() - 3)

    def blit_line(self, parts: list[tuple[str, tuple[int, int, int]]], top: int) -> None:
        """``parts`` in a row at ``top``, on a band of the road's colour: where the road turns,
        its lines pass under the text, and the band keeps them from running through it."""
        band = pygame.Rect(0, top - 2, self.size[0], self.font.get_height() + 3)
        self.surface.fill(ROAD, band)
        left = 6
        for text, colour in parts:
            rendered = self.font.render(text, True, colour)
            self.surface.blit(rendered, (left, top))
            left += rendered.get_width() + 12

    def frame(self) -> NDArray[np.uint8]:
        # Row-major RGB bytes in one copy: several times cheaper than surfarray plus a transpose.
        raw = pygame.image.tobytes(self.surface, "RGB")
        width, height = self.size
        return np.frombuffer(raw, dtype=np.uint8).reshape(height, width, 3).copy()

    def show(self, fps: float) -> None:
        """Put the drawn frame in a window (render mode ``"human"``)."""
        if self.window is None:
            pygame.display.init()
            self.window = pygame.display.set_mode(self.size)
            pygame.display.set_caption("LaneKeepLag-v0")
            self.clock = pygame.time.Clock()
        pygame.event.pump()
        self.window.blit(self.surface, (0, 0))
        pygame.display.flip()
        self.clock.tick(fps)

    def close(self) -> None:
        if self.window is not None:
            pygame.display.quit()
            self.window = None
