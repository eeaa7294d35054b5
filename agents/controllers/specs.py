"""A controller as a cell or a command names it: checked before any work, named in a row.

It is a name of `agents.controllers.scripted.CONTROLLERS`, a PPO model ``.zip``,
``"module:Class"`` (`agents.controllers.external`) or any object with ``predict``.
"""

from __future__ import annotations

from agents.controllers import external
from agents.controllers.scripted import make_controller


def check_controller(controller: object, u_max: float, dt: float, seed: int) -> None:
    """A one-line error unless ``controller`` is one of the four (see the module); a ``.zip``
    is loaded only where it runs, and a class is imported but not built."""
    if not isinstance(controller, str):
        if not callable(getattr(controller, "predict", None)):
            raise TypeError(
                f"controller={controller!r}: must be a name, a .zip, 'module:Class' or an "
                "object with predict(observation, deterministic=...)"
            )
    elif external.is_import_spec(controller):
        external.import_class(controller)
    elif not controller.endswith(".zip"):
        make_controller(controller, u_max, dt, seed)


def controller_name(controller: object) -> str:
    """How a row names the controller: as the cell names it, or an object's class as
    ``module:Class``."""
    if isinstance(controller, str):
        return controller
    cls = type(controller)
    return f"{cls.__module__}:{cls.__qualname__}"
