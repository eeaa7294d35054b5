"""Frames of the car in its lane, drawn with highway-env's own road and vehicle graphics.

Imported only when an env is built with a ``render_mode``: highway-env and the pygame-ce it needs
are the optional ``render`` extra. Drawing goes straight onto a highway-env ``WorldSurface``, never
through its ``EnvViewer``, which switches itself off under ``SDL_VIDEODRIVER=dummy`` and then
returns blank frames.

Orientation: the car drives to the right; left, positive ``y_R``, is up in the frame (highway-env
draws its y axis downwards, so the renderer mirrors y and psi).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.params import Params

try:
    import pygame
    from highway_env.road.graphics import LaneGraphics, WorldSurface
    from highway_env.road.lane import LineType, StraightLane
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
        self.window: Any = None
        self.clock: Any = None

    def draw(self, state: NDArray[np.float64], time: float, h: float, status: str) -> None:
        """Draw the car of ``state`` at ``x_R = V time``, coloured by ``status``."""
        p = self.params
        y, psi, e = (float(v) for v in state)
        x = p.V * time
        to_centre = (p.l + p.l_f - p.l_r) / 2  # from the rear axle to the middle of the box
        centre = np.array([x + to_centre * math.cos(psi), -(y + to_centre * math.sin(psi))])
        self.vehicle.position, self.vehicle.heading = centre, -psi
        self.vehicle.action["steering"] = -math.atan(e)  # highway-env turns the front tyres by it
        self.vehicle.color = COLOURS[status]
        self.surface.move_display_window_to(np.array([centre[0], 0.0]))  # follow the car along x
        self.surface.fill(ROAD)
        LaneGraphics.display(self.lane, self.surface)
        VehicleGraphics.display(self.vehicle, self.surface, offscreen=True)  # no display needed
        label = f"delta {math.degrees(math.atan(e)):+5.1f} deg   h {h:+.4f}   {status}"
        self.surface.blit(self.font.render(label, True, TEXT), (6, 4))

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
