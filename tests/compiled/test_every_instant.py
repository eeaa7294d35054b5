"""lanekeep_env.compiled.every_instant: the every-instant filter of one car, compiled, against
the numpy path's batch, option by option."""

import warnings

import numpy as np
import pytest

from lanekeep_env import compiled
from lanekeep_env.compiled import every_instant
from lanekeep_env.compiled.records import hold_arrays, zoh_record
from lanekeep_env.core.params import Params
from lanekeep_env.model import lane, safety
from lanekeep_env.model.design import design_filter

pytestmark = pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")
CARS = 2000


def compiled_commands(design, states, u_d):
    """`(h, u, active, singular)` of `every_instant_step`, car by car in a compiled loop."""
    value, numba = design.method.value, compiled.numba
    zoh, curvature, decay = hold_arrays(design, design.hold)

    @numba.njit(error_model="numpy")
    def each(states, u_d, a, u_max, zoh, curvature, decay, h, u, active, singular):
        p, data = every_instant.design_record(a)
        held = safety.Hold(zoh_record(zoh), curvature, decay)
        for i in range(states.shape[0]):
            s = (states[i, 0], states[i, 1], states[i, 2])
            h[i], out = every_instant.every_instant_step(value, s, u_d[i], p, data, u_max, held)
            u[i], active[i], singular[i] = out.u, out.active, out.singular

    n = len(states)
    h, u, active, singular = np.zeros(n), np.zeros(n), np.zeros(n, bool), np.zeros(n, bool)
    args = (every_instant.design_array(design), design.u_max, zoh, curvature, decay)
    each(states, u_d, *args, h, u, active, singular)
    return h, u, active, singular


def states_and_commands(seed=0):
    """Starts in and around LCCBF's set, and commands beyond the limit both ways."""
    rng = np.random.default_rng(seed)
    states = lane.sample_initial_states("lccbf", CARS, rng, Params(), 1.0)
    return states * rng.uniform(0.5, 1.3, (CARS, 1)), rng.uniform(-1.5, 1.5, CARS)


OPTIONS = [
    ("lccbf", 0.05, {"instants": 8}),
    ("hocbf", 0.1, {"instants": 16}),
    ("bscbf", 0.05, {"instants": 4, "steer_rate_max": 1.0}),
    ("lccbf", 0.01, {"instants": 5, "steer_rate_max": 1.0, "rate_invariant": True}),
    ("lccbf", 0.05, {"instants": 16, "disturbance_bound": 0.1}),
    ("cbf", 0.05, {"instants": 8, "disturbance_bound": 0.05, "disturbance_channel": "yaw_rate"}),
    ("lccbf", 0.05, {"instants": 16, "disturbance_bound": 0.1, "steer_rate_max": 2.0}),
    ("hocbf", 0.05, {"instants": 4, "issf_epsilon": 0.5}),
    ("lccbf", 0.05, {"instants": 8, "issf_epsilon": 0.2, "disturbance_channel": "yaw_rate"}),
]


@pytest.mark.parametrize(("barrier", "dt", "options"), OPTIONS)
def test_the_compiled_every_instant_filter_is_numpys_bit_for_bit(barrier, dt, options):
    design = design_filter(barrier, Params(), dt, 1.0, **options)
    states, u_d = states_and_commands()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        h, out = design.apply(states, u_d)
    got = compiled_commands(design, states, u_d)
    for name, numpy_side, compiled_side in zip(
        ("h", "u", "active", "singular"), (h, *out), got, strict=True
    ):
        np.testing.assert_array_equal(numpy_side, compiled_side, err_msg=name)
    assert 0.05 < out.active.mean() < 1.0  # the filter acts, and not everywhere: it can tell
    assert out.singular.any() and not out.singular.all()  # the fallback is compared too


def test_with_a_tuned_issf_term_the_two_agree_to_round_off():
    """At `lam > 0` the numpy path takes numpy's own exponential, which differs from the C
    library's in the last bit: the same flags, commands within 1e-12."""
    design = design_filter(
        "lccbf", Params(), 0.05, 1.0, instants=8, issf_epsilon=0.5, issf_lambda=20.0
    )
    states, u_d = states_and_commands(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        h, out = design.apply(states, u_d)
    got_h, got_u, active, singular = compiled_commands(design, states, u_d)
    np.testing.assert_array_equal(h, got_h)
    np.testing.assert_allclose(out.u, got_u, rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(out.singular, singular)
    assert (out.active != active).mean() < 1e-3  # a command at the saturated one, to a bit


def test_the_layout_refuses_a_design_it_does_not_hold():
    with pytest.raises(ValueError, match="every-instant design for a straight road"):
        every_instant.instants_array(design_filter("lccbf", Params(), 0.05, 1.0))
    previewed = design_filter(
        "lccbf", Params(), 0.05, 1.0, instants=8, preview=0.5, road_curvature=0.02
    )
    with pytest.raises(ValueError, match="every-instant design for a straight road"):
        every_instant.instants_array(previewed)
