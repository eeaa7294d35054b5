"""The paper's scenario: Table I parameters and recorded initial states.

The paper does not give the initial states of Figs. 2, 4 and 5. These were chosen to show what its
text describes; each is ``[y_R (m), psi (rad), e]``. ``scripts/compare.py`` runs all of
`PAPER_STATES`.
"""

from __future__ import annotations

PAPER_STATES: dict[str, tuple[float, float, float]] = {
    # Heading for the left boundary: the nominal controller (4) leaves the lane, and BSCBF
    # steers harder than LCCBF to stay in.
    "heading-out": (0.0, 0.12, 0.0),
    # Offset to the right, heading left with some steering: the lag-free CBF lets the lagged car
    # leave S (Fig. 2a), LCCBF and BSCBF keep it in, HOCBF goes singular.
    "crossing": (-0.5, 0.1, 0.1),
    # Offset and heading out with a little steering: all three lag-aware filters hold.
    "offset": (-0.3, 0.1, 0.05),
    # On the centre line with the wheels turned: near y_R = psi = 0 with e > 0, the HOCBF
    # singularity (30)-(31).
    "centre-steered": (0.0, 0.0, 0.1),
    # Offset to the right, heading and steering left; inside S_lc ∩ S~, S_bs and S_ho ∩ S~ at
    # once. The nominal controller takes a corner 0.4 m over the left boundary while the rear
    # axle stays 0.55 m inside it (Fig. 5a); LCCBF and BSCBF keep the box in, BSCBF steering
    # harder; HOCBF steers towards y_R = psi = 0 and goes singular at t = 0.51 s with the
    # paper's filter (10)-(11), 0.61 s with the sampled one (Figs. 4, 5, filters.gif).
    "steered-out": (-0.4, 0.125, 0.05),
}

ATTRACTED_STATES: tuple[tuple[float, float, float], ...] = (
    # Outside S_lc ∩ S~ and S_bs, but with the box in the lane: LCCBF and BSCBF bring each of
    # them into their safe domain, without a corner leaving the lane (the gray curves of
    # Fig. 4a,b).
    (0.8, 0.0, 0.0),
    (-0.8, 0.0, 0.0),
    (0.3, 0.1, 0.0),
    (-0.3, -0.1, 0.0),
)
