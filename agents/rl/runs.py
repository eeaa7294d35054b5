"""What a training run is called: its folder and its TensorBoard run."""

from __future__ import annotations


def run_name(
    task: str,
    filter: str,
    seed: int,
    intervention_penalty: float = 0.0,
    cost_limit: float | None = None,
    corrected_actions: bool = False,
    xi: float | None = None,
) -> str:
    """``<task>_<filter>[_xi<lag>][_c<penalty>][_d<cost limit>][_corrected]_s<seed>``: a run's
    folder and its TensorBoard run. Numbers keep six significant digits; ``agents.sweep``
    refuses a grid in which two trials would share a name."""
    parts = [task, filter]
    parts += [] if xi is None else [f"xi{xi:g}"]
    parts += [f"c{intervention_penalty:g}"] if intervention_penalty else []
    parts += [] if cost_limit is None else [f"d{cost_limit:g}"]
    parts += ["corrected"] if corrected_actions else []
    return "_".join([*parts, f"s{seed}"])
