"""The paper's scenario: Table I parameters and recorded initial states.

The paper does not give the initial states of Figs. 2, 4 and 5. These were chosen to show what its
text describes; each is ``[y_R (m), psi (rad), e]``. ``scripts/compare.py`` runs them all.
"""

from __future__ import annotations

PAPER_STATES: dict[str, tuple[float, float, float]] = {
    # Heading for the left boundary: the nominal controller (4) leaves the lane, and BSCBF
    # steers harder than LCCBF to stay in (Fig. 4).
    "heading-out": (0.0, 0.12, 0.0),
    # Offset to the right, heading left with some steering: the lag-free CBF lets the lagged car
    # leave S (Fig. 2a), LCCBF and BSCBF keep it in, HOCBF goes singular.
    "crossing": (-0.5, 0.1, 0.1),
    # Offset and heading out with a little steering: all three lag-aware filters hold.
    "offset": (-0.3, 0.1, 0.05),
    # On the centre line with the wheels turned: near y_R = psi = 0 with e > 0, the HOCBF
    # singularity (30)-(31).
    "centre-steered": (0.0, 0.0, 0.1),
}
