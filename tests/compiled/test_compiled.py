"""lanekeep_env.compiled: the thread count of parallel kernels, and copies of compiled filters."""

import copy
import io
import os
import pickle

import gymnasium as gym
import numpy as np
import pytest

import wrappers.vector
from lanekeep_env import compiled
from lanekeep_env.compiled import threads
from lanekeep_env.core.params import Params
from lanekeep_env.plant import motion, plant_of

pytestmark = pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")


def test_threads_follow_the_free_cores_and_never_exceed_numbas_cap(monkeypatch):
    monkeypatch.delenv("LANEKEEP_NUM_THREADS", raising=False)
    cap = compiled.numba.config.NUMBA_NUM_THREADS
    assert compiled.kernel_threads(10) == 1  # too few cars to share out
    assert 1 <= compiled.kernel_threads(100_000) <= min(cap, threads.free_cores())
    monkeypatch.setattr(threads, "free_cores", lambda: 1)
    assert compiled.kernel_threads(100_000) == 1  # a busy machine: one thread, no oversubscription


def test_free_cores_leaves_out_what_others_run(monkeypatch):
    available = threads.free_cores()
    assert available >= 1
    threads._running_cache[:] = [-np.inf, 0.0]
    busy = "cpu 0 0 0 0\nprocs_running 99\n"
    monkeypatch.setattr(threads, "open", lambda *a, **k: io.StringIO(busy), raising=False)
    assert threads.free_cores() == 1  # 98 other tasks running: at least one thread all the same
    threads._running_cache[:] = [-np.inf, 0.0]


def test_free_cores_does_not_count_this_processs_own_threads(monkeypatch):
    """numba's OpenMP workers spin after a parallel region: three running tasks that are all
    this process's own leave every core free."""
    available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    threads._running_cache[:] = [-np.inf, 0.0]
    busy = "cpu 0 0 0 0\nprocs_running 3\n"
    monkeypatch.setattr(threads, "open", lambda *a, **k: io.StringIO(busy), raising=False)
    monkeypatch.setattr(threads, "_running_here", lambda: 3)
    assert threads.free_cores() == available
    threads._running_cache[:] = [-np.inf, 0.0]


def test_this_processs_running_threads_are_counted_from_proc():
    if not os.path.isdir("/proc/self/task"):
        pytest.skip("no /proc")
    assert 1 <= threads._running_here() <= len(os.listdir("/proc/self/task"))


@pytest.mark.parametrize(("value", "ok"), [("1", True), ("0", False), ("x", False), ("-2", False)])
def test_the_thread_count_can_be_fixed(monkeypatch, value, ok):
    monkeypatch.setenv("LANEKEEP_NUM_THREADS", value)
    if ok:
        assert compiled.kernel_threads(100_000) == 1
    else:
        with pytest.raises(ValueError, match="LANEKEEP_NUM_THREADS"):
            compiled.kernel_threads(100_000)


@pytest.mark.parametrize("clone", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))])
def test_a_copied_compiled_vector_filter_steps_as_the_original(clone):
    original = wrappers.vector.LCCBFFilter(gym.make_vec("LaneKeepLag-v0", num_envs=4))
    original.reset(seed=3)
    twin = clone(original)
    actions = np.full((4, 1), 1.0, dtype=np.float32)
    for _ in range(20):
        a, b = original.step(actions), twin.step(actions)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[4]["u_filtered"], b[4]["u_filtered"])


@pytest.mark.parametrize(
    "options",
    [
        {"model": "dynamic"},
        {"model": "dynamic", "tyres": "wet", "steer_rate_max": 0.5},
        {"model": "linear", "steer_rate_max": 1.0},
        {"model": "linear"},
    ],
)
def test_the_compiled_plant_period_is_numpys_bit_for_bit(options):
    p = Params()
    plant = plant_of(
        options["model"], options.get("tyres"), options.get("steer_rate_max"), 0.2, None, {}, p
    )
    m = motion.motion(plant, p, plant.tyres, 0.01)
    rng = np.random.default_rng(4)
    z = rng.normal(size=(700, 3 if plant.tyres is None else 5)) * 0.1
    u, d = rng.uniform(-0.3, 0.3, 700), rng.uniform(-0.2, 0.2, 700)
    twin, numpys = compiled.batch_period(z, u, d, m, 0.01), motion.propagate(z, u, d, m, 0.01)
    # The rate limit's substeps take no tangent (the addition formula): bit for bit even where
    # numpy's own SIMD tan and arctan (AVX-512) are a last bit from the C library's.
    np.testing.assert_array_equal(twin, numpys)


@pytest.mark.parametrize("model", ["linear", "dynamic"])
def test_the_branch_free_rate_limited_period_is_the_branching_one_bit_for_bit(model):
    """The vector loops' period (every substep and the exact period, one picked) against
    `motion.one_period`, where the limit binds and where it does not."""
    p = Params()
    plant = plant_of(model, "dry" if model == "dynamic" else None, 0.5, 0.2, None, {}, p)
    fm = motion.flat_motion(motion.motion(plant, p, plant.tyres, 0.01), 0.01)
    floats = motion.as_floats(fm)
    coefficients, scalars = compiled.motion_arrays(fm)
    size = 3 if plant.tyres is None else 5
    motion_of, either = compiled.motion_from_arrays(size), compiled.vector_period_rule(fm.substeps)
    period = compiled.numba.njit(lambda c, s, z, u, d: either(motion_of(c, s), z, u, d))
    rng, bound = np.random.default_rng(9), 0
    for _ in range(300):
        z = tuple((rng.normal(size=size) * 0.1).tolist())
        u, d = float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-0.2, 0.2))
        bound += bool(motion.binds(floats, z[2], u))
        expected = motion.one_period(floats, z, u, d)
        assert period(coefficients, scalars, z, u, d) == expected
        assert motion.either_period(floats, z, u, d, fm.substeps) == expected
    assert 30 < bound < 270  # both branches taken


@pytest.mark.parametrize("barrier", ["cbf", "lccbf", "bscbf", "hocbf"])
@pytest.mark.parametrize("sampled", [True, False])
def test_the_compiled_single_filter_is_the_python_floats_bit_for_bit(barrier, sampled):
    from lanekeep_env.model.design import design_filter

    design = design_filter(barrier, Params(), 0.01, 0.5, sampled=sampled)
    rng = np.random.default_rng(6)
    for state, u_d in zip(
        rng.normal(size=(500, 3)) * (0.5, 0.1, 0.1), rng.uniform(-1, 1, 500), strict=True
    ):
        h, out = compiled.single_filter(design, state, float(u_d))
        h_py, out_py = design.apply(state, float(u_d))
        assert (h, out.u, out.active, out.singular) == (
            h_py,
            out_py.u,
            out_py.active,
            out_py.singular,
        )


def test_the_compiled_road_margin_is_numpys_to_round_off():
    """On every kind of stretch (straight, clothoid, arc, a hairpin, across breakpoints, a
    batch of random roads): the compiled twin, car by car and for one car, and numpy's."""
    from lanekeep_env.model import curved
    from lanekeep_env.road import Road
    from lanekeep_env.road import named as roads

    p, rng = Params(), np.random.default_rng(5)
    hairpin = Road(np.array([0.0, 5.0, 7.0]), np.array([0.0, 0.0, 0.2]))
    batch = roads.RandomRoads(kappa_max=0.05, kappa_rate_max=0.01).draw(rng, 120.0, 400)
    for rd in (roads.curve(), roads.s_curve(), roads.spiral(), hairpin, batch):
        y, psi = rng.uniform(-1.5, 1.5, 400), rng.uniform(-0.4, 0.4, 400)
        s = rng.uniform(-10.0, 110.0, 400)
        states = np.stack([y, psi, np.zeros(400)], axis=1)
        numpys = curved.road_margin(states, s, p, rd)
        np.testing.assert_allclose(
            compiled.batch_road_margin(states, s, p, rd), numpys, rtol=0, atol=1e-12
        )
        one = [compiled.road_margin(states[i], s[i], p, rd.row(i)) for i in range(20)]
        np.testing.assert_allclose(one, numpys[:20], rtol=0, atol=1e-12)


def test_the_compiled_road_lookups_of_a_batch_are_numpys_bit_for_bit():
    """The hold's offset and the curvature (arithmetic alone), on every kind of road and a
    batch of random ones, across breakpoints and before s = 0."""
    from lanekeep_env import road
    from lanekeep_env.road import named as roads

    rng = np.random.default_rng(8)
    batch = roads.RandomRoads(kappa_max=0.05, kappa_rate_max=0.01).draw(rng, 120.0, 5000)
    for rd in (roads.curve(), roads.s_curve(), roads.spiral(), roads.curve_jump(), batch):
        s = rng.uniform(-10.0, 110.0, 5000)
        for ds in (0.01, 0.1, 5.0):  # within a segment, and across breakpoints
            got, want = compiled.batch_hold_offset(rd, s, ds), road.hold_offset(rd, s, ds)
            assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
        assert np.array_equal(compiled.batch_curvature(rd, s), road.curvature(rd, s))


@pytest.mark.parametrize("barrier", ["cbf", "lccbf", "bscbf", "hocbf"])
@pytest.mark.parametrize(
    ("sampled", "feedforward"), [(True, "full"), (True, "curvature"), (False, "full")]
)
def test_the_compiled_road_filter_is_numpys_bit_for_bit(barrier, sampled, feedforward):
    """The vector filter's kernel on a curved road, on a named road and a batch of random
    ones, against `FilterDesign.apply` in numpy."""
    from lanekeep_env.model.design import design_filter
    from lanekeep_env.road import named as roads

    rng = np.random.default_rng(10)
    batch = roads.RandomRoads(kappa_max=0.05, kappa_rate_max=0.01).draw(rng, 120.0, 500)
    for rd in (roads.s_curve(), batch):
        design = design_filter(
            barrier,
            Params(),
            0.01,
            0.5,
            sampled=sampled,
            road_curvature=0.05,
            feedforward=feedforward,
        )
        states = rng.normal(size=(500, 3)) * (0.4, 0.05, 0.05)
        s, u_d = rng.uniform(-5.0, 110.0, 500), rng.uniform(-1.0, 1.0, 500)
        h, out = compiled.batch_road_filter(design, states, s, rd, u_d)
        h_np, out_np = design.apply(states, u_d, s, rd)
        np.testing.assert_array_equal(h, h_np)
        for got, want in zip(out, out_np, strict=True):
            np.testing.assert_array_equal(got, want)
        assert out_np.active.any()  # the filter acted: the test can tell


def test_the_compiled_constant_stretch_is_numpys():
    from lanekeep_env import road
    from lanekeep_env.road import named as roads

    twin = compiled.numba.njit(lambda grid, table, s: road.constant_stretch(grid, table, s))
    for rd in (roads.curve(), roads.s_curve(), roads.straight(), roads.curve_jump()):
        for s in np.linspace(-20.0, 150.0, 341):
            expected = tuple(float(v) for v in road.constant_stretch(rd.s, rd.table, s))
            assert twin(rd.s, rd.table, s) == expected, (rd.name, s)


@pytest.mark.parametrize(
    "options",
    [
        {"model": "dynamic"},
        {"model": "dynamic", "tyres": "wet", "steer_rate_max": 0.5},
        {"model": "linear", "steer_rate_max": 1.0},
    ],
)
def test_the_compiled_single_period_is_the_floats_bit_for_bit(options):
    """The single env's period (`compiled.single_period`) against Python floats, and the
    single env with it against the floats' fleet, step by step."""
    from lanekeep_env.plant.fleet import _in_floats

    p = Params()
    plant = plant_of(
        options["model"], options.get("tyres"), options.get("steer_rate_max"), 0.2, None, {}, p
    )
    fm = motion.flat_motion(motion.motion(plant, p, plant.tyres, 0.01), 0.01)
    twin, floats = compiled.single_period(fm), _in_floats(fm)
    rng = np.random.default_rng(8)
    for _ in range(300):
        z = tuple((rng.normal(size=3 if plant.tyres is None else 5) * 0.1).tolist())
        u, d = rng.uniform(-0.3, 0.3, 2).tolist()
        assert twin(z, u, d) == floats(z, u, d)


def test_the_single_env_with_a_compiled_period_steps_as_with_floats(monkeypatch):
    from lanekeep_env.envs import course

    def run() -> list:
        env = gym.make("LaneKeepLag-v0", model="dynamic", steer_rate_max=1.0)
        env.reset(seed=3)
        env.action_space.seed(3)
        return [env.step(env.action_space.sample())[0].tolist() for _ in range(200)]

    compiled_run = run()
    monkeypatch.setattr(course, "_compiled", lambda: None)
    assert run() == compiled_run
