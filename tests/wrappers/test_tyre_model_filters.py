"""The filters designed on the tyre model (``model="dynamic"``, `lanekeep_env.model.tyre_lane`)
as wrappers: safe from their own sets on the dynamic car, the vector filter a loop of single
ones, the arguments they refuse, the spec, follow_car and an evaluation cell."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanekeep_env.core.params import Params
from lanekeep_env.model import design_json, tyre_lane
from lanekeep_env.model.design import LongPeriodWarning, design_filter
from lanekeep_env.model.vehicle import TYRES
from wrappers import BSCBFFilter, CBFFilter, HOCBFFilter, LCCBFFilter, vector

H_TOLERANCE = 1e-9
"""Round-off allowance: an active filter drives its barrier onto 0 itself."""
N_CARS = 16
COMMANDS = ("random", "full lock left", "full lock right", "bang-bang")
"""Four cars each: random commands, +u_max held, -u_max held, and +-u_max switched every 0.5 s."""


def dynamic_cars(**kwargs):
    """The vector env of the dynamic car, run to the time limit without ending early."""
    kwargs = {
        "model": "dynamic",
        "init_set": "lccbf",
        "terminate_on_violation": False,
        "time_limit": 3.0,
        "autoreset_mode": "Disabled",
        **kwargs,
    }
    return gym.make_vec(
        "LaneKeepLag-v0", num_envs=N_CARS, vectorization_mode="vector_entry_point", **kwargs
    )


def commands(k: int, dt: float, rng: np.random.Generator) -> np.ndarray:
    u = rng.uniform(-1.0, 1.0, N_CARS)
    u[4:8], u[8:12] = 1.0, -1.0
    u[12:] = 1.0 if (k * dt) % 1.0 < 0.5 else -1.0
    return u[:, None].astype(np.float32)


def bscbf_starts(p: Params, tyres, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` starts ``(y_R, psi, e)`` in the tyre BSCBF's own set ``h_bs >= 0`` with the chassis
    in steady cornering (where the env starts it): S_lc ∩ S~ is the LCCBF's set, not the BSCBF's,
    whose barrier is negative on parts of it."""
    bs = tyre_lane.tyre_model_filter("bscbf", p, tyres, 1.0, None)
    box = tyre_lane.sampling_box(p, tyres, 1.0)
    found = []
    while sum(len(f) for f in found) < n:
        candidates = rng.uniform(-1.0, 1.0, (4096, 3)) * box
        z = tyre_lane.with_steady_chassis(candidates, p, tyres)
        found.append(candidates[np.asarray(bs.value(z)) >= 0.0])
    return np.concatenate(found)[:n]


def final_barrier(f) -> np.ndarray:
    car = f.unwrapped
    return np.asarray(f.design.linear.value(np.hstack([car.state, car.fleet.chassis])))


@pytest.mark.parametrize("dt", [0.01, 0.05])
@pytest.mark.parametrize("V", [5.0, 20.0, 30.0])
@pytest.mark.parametrize("tyres", sorted(TYRES))
@pytest.mark.parametrize("name", ["lccbf", "bscbf"])
def test_from_its_own_set_the_filter_keeps_every_corner_in(name, tyres, V, dt):
    venv = dynamic_cars(tyres=tyres, V=V, dt=dt)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LongPeriodWarning)  # lccbf at 30 m/s, 0.05 s
        f = vector.FILTERS[name](venv, model="dynamic")
    assert f.design.tyres == TYRES[tyres] and f.design.hold == dt
    if name == "lccbf":  # the env's init set on a dynamic car is this filter's S_lc ∩ S~
        f.reset(seed=0)
    else:
        starts = bscbf_starts(f.design.params, TYRES[tyres], N_CARS, np.random.default_rng(0))
        f.reset(seed=0, options={"state": starts})
    rng = np.random.default_rng(1)
    car = f.unwrapped
    active = 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no "singular" warning, no overflow
        for k in range(car.max_steps):
            *_, terminated, truncated, info = f.step(commands(k, dt, rng))
            assert np.all(info["margin"] >= 0.0), f"corner out at step {k}"
            assert np.all(info["barrier"] >= -H_TOLERANCE), f"barrier {info['barrier'].min()}"
            assert not np.any(info["singular"]) and not np.any(terminated)
            active += int(np.sum(info["filter_active"]))
    assert np.all(truncated)
    assert np.all(final_barrier(f) >= -H_TOLERANCE)
    assert active > 0  # the filter had work to do


@pytest.mark.parametrize(
    ("cls", "single"), [(vector.LCCBFFilter, LCCBFFilter), (vector.BSCBFFilter, BSCBFFilter)]
)
@pytest.mark.parametrize("tyres", sorted(TYRES))
def test_the_vector_filter_is_a_loop_of_single_filters(cls, single, tyres):
    kwargs = {"model": "dynamic", "tyres": tyres, "V": 20.0, "dt": 0.05, "init_set": "lccbf"}
    venv = cls(dynamic_cars(**kwargs), model="dynamic")
    venv.reset(seed=3)
    starts = venv.unwrapped.state.copy()
    envs = [
        single(gym.make("LaneKeepLag-v0", terminate_on_violation=False, **kwargs), model="dynamic")
        for _ in range(4)
    ]
    for i, env in enumerate(envs):
        env.reset(seed=3 + i)
        np.testing.assert_array_equal(env.unwrapped.state, starts[i])  # env i has seed 3 + i
        assert env.design == venv.design
    rng = np.random.default_rng(2)
    for k in range(40):
        u = commands(k, 0.05, rng)
        *_, info = venv.step(u)
        for i, env in enumerate(envs):
            *_, one = env.step(u[i])
            assert one["u_filtered"] == pytest.approx(info["u_filtered"][i], rel=0, abs=1e-12)
            assert one["barrier"] == pytest.approx(info["barrier"][i], rel=0, abs=1e-12)
            assert one["filter_active"] == info["filter_active"][i]
            assert one["singular"] == info["singular"][i]
            np.testing.assert_allclose(
                env.unwrapped.state, venv.unwrapped.state[i], rtol=0, atol=1e-12
            )
            np.testing.assert_allclose(
                env.unwrapped.fleet.chassis[0], venv.unwrapped.fleet.chassis[i], rtol=0, atol=1e-12
            )


# Errors ------------------------------------------------------------------------------------


def dynamic_env(**kwargs):
    return gym.make("LaneKeepLag-v0", model="dynamic", **kwargs)


@pytest.mark.parametrize("model", ["linear", "kinematic"])
@pytest.mark.parametrize("cls", [LCCBFFilter, BSCBFFilter])
def test_the_dynamic_filter_needs_a_car_with_a_chassis(cls, model):
    message = rf"{cls.__name__}: model='dynamic' reads the chassis \(v, r\).*model='{model}'"
    with pytest.raises(ValueError, match=message):
        cls(gym.make("LaneKeepLag-v0", model=model), model="dynamic")
    vector_cls = vector.FILTERS[cls.barrier_name]
    with pytest.raises(ValueError, match="model='dynamic' reads the chassis"):
        vector_cls(
            gym.make_vec("LaneKeepLag-v0", 2, vectorization_mode="vector_entry_point", model=model),
            model="dynamic",
        )


def test_tyres_need_the_dynamic_model():
    with pytest.raises(ValueError, match=r"LCCBFFilter: tyres='wet' needs model='dynamic'"):
        LCCBFFilter(dynamic_env(), tyres="wet")
    with pytest.raises(ValueError, match=r"tyres='wet' needs model='dynamic'"):
        vector.LCCBFFilter(dynamic_cars(), tyres="wet")


@pytest.mark.parametrize("cls", [CBFFilter, HOCBFFilter])
def test_cbf_and_hocbf_have_no_tyre_model_filter(cls):
    message = (
        rf"{cls.__name__}: the tyre model has the filters \('lccbf', 'bscbf'\); {cls.barrier_name}"
    )
    with pytest.raises(ValueError, match=message):
        cls(dynamic_env(), model="dynamic")
    with pytest.raises(ValueError, match="the tyre model has the filters"):
        vector.FILTERS[cls.barrier_name](dynamic_cars(), model="dynamic")


def test_a_typo_of_the_model_is_refused_by_name():
    with pytest.raises(ValueError, match="model='dynamc'"):
        LCCBFFilter(dynamic_env(), model="dynamc")
    with pytest.raises(ValueError, match="model='dynamc'"):
        vector.LCCBFFilter(dynamic_cars(), model="dynamc")


def test_the_bscbf_of_the_tyre_model_takes_no_virtual_controller_gains():
    with pytest.raises(ValueError, match="BSCBFFilter: k_y: the tyre-model BSCBF's virtual"):
        BSCBFFilter(dynamic_env(), model="dynamic", k_y=1.0)
    assert BSCBFFilter(dynamic_env(), model="dynamic", mu=0.5).params.mu == 0.5


def test_the_tyre_model_filter_is_for_straight_roads():
    car = Params()
    with pytest.raises(
        ValueError, match="lccbf: the tyre-model filter is built for the straight road"
    ):
        design_filter("lccbf", car, 0.01, 1.0, road_curvature=0.01, tyres=TYRES["dry"])
    with pytest.raises(
        ValueError, match="bscbf: the tyre-model filter is built for the straight road"
    ):
        design_filter("bscbf", car, 0.01, 1.0, road_curvature=0.02, tyres=TYRES["wet"])


def test_a_car_the_tyre_model_cannot_serve_is_refused_by_the_wrapper():
    with pytest.raises(ValueError, match=r"LCCBFFilter on the tyre model: xi=0\.0: must be > 0"):
        LCCBFFilter(dynamic_env(xi=0.0), model="dynamic")
    with pytest.raises(
        ValueError, match=r"xi=0\.0: BSCBFFilter divides by the lag"
    ):  # BSCBF divides by the lag
        BSCBFFilter(dynamic_env(), model="dynamic", xi=0.0)


@pytest.mark.parametrize("sampled", [True, False])
@pytest.mark.parametrize("filter_class", ["LCCBFFilter", "BSCBFFilter"])
def test_the_compiled_vector_tyre_model_filter_is_numpys_bit_for_bit(filter_class, sampled):
    pytest.importorskip("numba")

    def run(compiled: bool) -> list:
        venv = gym.make_vec("LaneKeepLag-v0", num_envs=64, model="dynamic", tyres="wet")
        env = getattr(vector, filter_class)(
            venv, model="dynamic", sampled=sampled, compiled=compiled
        )
        env.reset(seed=4)
        rng, out = np.random.default_rng(4), []
        for _ in range(60):
            _, _, _, _, info = env.step(rng.uniform(-0.6, 0.6, (64, 1)))
            out.append([info[k].tolist() for k in ("u_filtered", "barrier", "filter_active")])
        return out

    compiled, numpys = run(True), run(False)
    assert compiled == numpys
    assert any(any(step[2]) for step in compiled)  # the filter acted


def test_a_tyre_design_on_a_car_without_a_chassis_is_refused():
    design = design_filter("lccbf", Params(), 0.01, 1.0, tyres=TYRES["dry"])
    with pytest.raises(ValueError, match=r"LCCBFFilter: model='dynamic' reads the chassis"):
        LCCBFFilter(gym.make("LaneKeepLag-v0", model="kinematic"), design=design)
    with pytest.raises(ValueError, match="model='dynamic' reads the chassis"):
        vector.LCCBFFilter(
            gym.make_vec("LaneKeepLag-v0", 2, vectorization_mode="vector_entry_point"),
            design=design,
        )
    with pytest.raises(TypeError, match="design= holds model already"):
        LCCBFFilter(dynamic_env(), design=design, model="dynamic")
    given = LCCBFFilter(dynamic_env(), design=design)
    assert given.design is design


# The spec, follow_car and an evaluation cell -----------------------------------------------


@pytest.mark.parametrize("tyres", [None, "wet", TYRES["wet"], {"C_f": 1.2e5, "C_r": 1.4e5}])
@pytest.mark.parametrize("cls", [LCCBFFilter, BSCBFFilter])
def test_the_spec_rebuilds_the_same_design(cls, tyres):
    original = cls(dynamic_env(tyres="dry", dt=0.02), model="dynamic", tyres=tyres, gamma=2.0)
    rebuilt = gym.make(original.spec)
    assert rebuilt.design == original.design and rebuilt.design.tyres is not None
    assert rebuilt.design.tyres == original.design.tyres
    assert rebuilt.design.params.gamma == 2.0
    from_design = gym.make(cls(dynamic_env(tyres="dry", dt=0.02), design=original.design).spec)
    assert from_design.design == original.design
    assert design_json.from_json(design_json.to_json(original.design)) == original.design
    state = np.array([0.2, 0.03, -0.1, 0.05, -0.02])
    for u_d in (1.0, -1.0, 0.2):  # and the rebuilt filter runs as the original
        a, b = original.design.apply(state, u_d), rebuilt.design.apply(state, u_d)
        assert a[0] == b[0] and a[1].u == b[1].u


def test_follow_car_redesigns_for_each_episodes_tyres():
    kwargs = {"randomize": {"C_f": (1e5, 2e5)}, "V": 20.0, "init_set": "lccbf"}
    f = LCCBFFilter(dynamic_env(**kwargs), model="dynamic", follow_car=True)
    fixed = LCCBFFilter(dynamic_env(**kwargs), model="dynamic")
    own = LCCBFFilter(dynamic_env(**kwargs), model="dynamic", follow_car=True, tyres="wet")
    seen = set()
    for seed in range(4):
        for wrapper in (f, fixed, own):
            wrapper.reset(seed=seed)
        episode = f.unwrapped.fleet.tyres[0]
        assert f.design.tyres.C_f == episode.C_f and 1e5 <= episode.C_f <= 2e5
        assert f.design.tyres == episode
        assert fixed.design.tyres == TYRES["dry"]  # the env's tyres, whatever the car's
        assert own.design.tyres == TYRES["wet"]  # its own tyres, whatever the car's
        seen.add(episode.C_f)
        for _ in range(5):
            *_, info = f.step(np.array([1.0], dtype=np.float32))
            assert info["barrier"] >= -H_TOLERANCE
    assert len(seen) == 4


def test_follow_car_names_the_episodes_car_where_its_design_is_refused():
    """A lag drawn too short for the every-instant options is refused at the reset that draws
    it, with what the car drew (tyres included): the error says which car, not only which
    design; and the next reset designs again."""
    env = dynamic_env(randomize={"xi": (0.001, 0.004), "C_f": (1e5, 2e5)}, V=20.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # what the options do not cover on a randomised car
        f = LCCBFFilter(env, model="dynamic", instants=5, follow_car=True)
    drawn = r"\(xi=0.00\d+, V=20, l=2.7, C_f=1\.\d+e\+05, C_r="
    with pytest.raises(
        ValueError, match=r"^LCCBFFilter with follow_car=True, this episode's car " + drawn
    ) as e:
        f.reset(seed=0)
    car, tyres = f.unwrapped.car_params, f.unwrapped.fleet.tyres[0]
    assert f"xi={car.xi:.4g}" in str(e.value) and f"C_f={tyres.C_f:.4g}" in str(e.value)
    assert "no command even at the lane's centre" in str(e.value)
    assert f._designed_for is None  # so the next reset designs again, and is refused again
    with pytest.raises(ValueError, match="follow_car=True, this episode's car"):
        f.reset(seed=1)


def test_the_singular_warning_names_the_rate_box_and_the_chassis_the_filter_read():
    """Heading out at half a metre from the centre, the rate-aware filter has no command at
    its first update: the warning says the rate box bound the commands too, and gives the
    state with the chassis ``(v, r)``, single and vector."""
    kwargs = {"model": "dynamic", "V": 20.0, "steer_rate_max": 0.5}
    options = {"model": "dynamic", "instants": 5, "steer_rate_max": 0.5}
    venv = gym.make_vec("LaneKeepLag-v0", 2, vectorization_mode="vector_entry_point", **kwargs)
    cars = (
        (LCCBFFilter(gym.make("LaneKeepLag-v0", **kwargs), **options), [1.0], "at state"),
        (vector.LCCBFFilter(venv, **options), [[1.0], [1.0]], "(env 0, state"),
    )
    for f, command, where in cars:
        f.reset(seed=0, options={"state": [0.5, 0.05, 0.0]})
        with pytest.warns(RuntimeWarning) as caught:
            *_, info = f.step(np.array(command, dtype=np.float32))
        assert np.all(info["singular"])
        said = str(caught[0].message)
        assert "no command within the steering limit and the rate box" in said
        assert f"{where} [0.5, 0.05, 0.0, " in said and said.count(",") >= 5


def test_a_cell_with_the_tyre_model_filter_keeps_every_episode_in_the_lane():
    from agents.evaluation import Cell, evaluate, initial_states, summarize

    cell = Cell(
        controller="limit",
        filter="lccbf",
        model="dynamic",
        filter_model="dynamic",
        V=20,
        dt=0.05,
        episodes=40,
    )
    design = cell.design()
    assert design.tyres == TYRES["dry"]  # the car's
    starts = tyre_lane.with_steady_chassis(initial_states(cell), design.params, design.tyres)
    assert np.min(design.linear.value(starts)) >= 0.0  # the episodes start in its own set
    row = summarize(cell, evaluate(cell))
    assert row["episodes"] == 40 and row["violations"] == 0
    assert row["singular_rate"] == 0 and row["filter_active_fraction"] > 0


def test_a_cell_refuses_the_tyre_model_filter_on_a_car_without_tyres():
    from agents.evaluation import Cell

    for model in ("linear", "kinematic"):
        with pytest.raises(ValueError, match=rf"filter_model='dynamic'.*model='{model}'"):
            Cell(filter_model="dynamic", model=model)
    with pytest.raises(ValueError, match=r"filter_model='dynamic'.*filter='none'"):
        Cell(filter="none", filter_model="dynamic", model="dynamic")


@settings(max_examples=10, deadline=None)
@given(
    V=st.floats(5.0, 30.0),
    tyres=st.sampled_from(sorted(TYRES)),
    dt=st.sampled_from([0.01, 0.05]),
    seed=st.integers(0, 2**16),
)
def test_the_sampled_tyre_lccbf_keeps_its_barrier_and_every_corner_as_a_property(
    V, tyres, dt, seed
):
    """From its own S_lc ∩ S~, at any speed of 5 to 30 m/s: h_lc >= -1e-9 at every update and
    every corner in, under random, constant and bang-bang commands, for whole episodes."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LongPeriodWarning)
        f = vector.LCCBFFilter(
            dynamic_cars(tyres=tyres, V=V, dt=dt, time_limit=2.0), model="dynamic"
        )
    f.reset(seed=seed)
    rng, car = np.random.default_rng(seed), f.unwrapped
    for k in range(car.max_steps):
        *_, info = f.step(commands(k, dt, rng))
        assert np.all(info["margin"] >= 0.0), f"corner out at step {k}"
        assert np.all(info["barrier"] >= -H_TOLERANCE), f"barrier {info['barrier'].min()}"
    assert np.all(final_barrier(f) >= -H_TOLERANCE)
