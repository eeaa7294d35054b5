"""The native vector env and the vector filters equal a loop of single envs."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import wrappers
import wrappers.vector
from lanekeep_env.core import generators
from lanekeep_env.envs.vector import LaneKeepLagVectorEnv

N = 6
KWARGS = {"time_limit": 0.5, "init_set": "lccbf"}  # short episodes, so that autoresets happen


def test_make_vec_uses_the_native_vector_env():
    env = gym.make_vec("LaneKeepLag-v0", num_envs=N, xi=0.5)
    assert isinstance(env.unwrapped, LaneKeepLagVectorEnv)
    assert env.unwrapped.params.xi == 0.5
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert env.observation_space.shape == (N, 3) and env.action_space.shape == (N, 1)


def run_single(seed, actions, wrap=None, **kwargs):
    """N single envs, seeded s + i, stepped with next-step autoreset as Gymnasium defines it."""
    envs = [gym.make("LaneKeepLag-v0", **KWARGS, **kwargs) for _ in range(N)]
    envs = [wrap(e) for e in envs] if wrap else envs
    obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(envs)]
    done = [False] * N
    record = [np.array(obs)]
    for step_actions in actions:
        rows = []
        for i, env in enumerate(envs):
            if done[i]:
                obs_i, info = env.reset()
                reward, done[i] = 0.0, False
            else:
                obs_i, reward, term, trunc, info = env.step(step_actions[i])
                done[i] = term or trunc
            rows.append((obs_i, reward, done[i], info["h"], info.get("u_filtered", np.nan)))
        record.append(rows)
    return record


def run_vector(seed, actions, wrap=None, **kwargs):
    env = gym.make_vec("LaneKeepLag-v0", num_envs=N, **KWARGS, **kwargs)
    env = wrap(env) if wrap else env
    obs, _ = env.reset(seed=seed)
    record = [obs]
    for step_actions in actions:
        obs, reward, term, trunc, info = env.step(step_actions)
        filtered = np.where(
            info.get("_u_filtered", np.zeros(N, bool)), info.get("u_filtered", 0), np.nan
        )
        record.append(list(zip(obs, reward, term | trunc, info["h"], filtered, strict=True)))
    return record


@pytest.mark.parametrize(
    ("single_wrap", "vector_wrap", "kwargs"),
    [
        (None, None, {}),
        (None, None, {"model": "kinematic"}),
        (wrappers.LCCBFFilter, wrappers.vector.LCCBFFilter, {}),
        (wrappers.BSCBFFilter, wrappers.vector.BSCBFFilter, {"xi": 0.4}),
        (
            lambda e: wrappers.HOCBFFilter(e, sampled=False),
            lambda e: wrappers.vector.HOCBFFilter(e, sampled=False),
            {},
        ),
        (wrappers.CBFFilter, wrappers.vector.CBFFilter, {"terminate_on_violation": False}),
    ],
)
def test_vector_env_equals_a_loop_of_single_envs(single_wrap, vector_wrap, kwargs):
    actions = np.random.default_rng(0).uniform(-1, 1, size=(120, N, 1)).astype(np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        single = run_single(3, actions, single_wrap, **kwargs)
        vector = run_vector(3, actions, vector_wrap, **kwargs)
    np.testing.assert_array_equal(single[0], vector[0])
    resets = 0
    for rows_single, rows_vector in zip(single[1:], vector[1:], strict=True):
        for a, b in zip(rows_single, rows_vector, strict=True):
            np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-12)
            assert a[1] == pytest.approx(b[1], abs=1e-12) and a[2] == b[2]
            assert a[3] == pytest.approx(b[3], abs=1e-12)
            np.testing.assert_allclose(a[4], b[4], rtol=0, atol=1e-12)  # nan where reset
            resets += a[2]
    assert resets > N  # the comparison covered autoresets


def test_seeding_is_per_env_and_deterministic():
    env = gym.make_vec("LaneKeepLag-v0", num_envs=N)
    first, _ = env.reset(seed=11)
    again, _ = env.reset(seed=11)
    np.testing.assert_array_equal(first, again)
    assert len({tuple(row) for row in first}) == N
    explicit, _ = env.reset(seed=[11 + i for i in range(N)])
    np.testing.assert_array_equal(first, explicit)


def test_reset_options():
    env = gym.make_vec("LaneKeepLag-v0", num_envs=N, autoreset_mode="Disabled")
    obs, _ = env.reset(options={"state": [0.1, 0.0, 0.0]})
    np.testing.assert_allclose(obs, np.tile([0.1, 0.0, 0.0], (N, 1)), atol=1e-7)
    mask = np.arange(N) % 2 == 0
    obs, _ = env.reset(seed=0, options={"reset_mask": mask, "init_set": "box"})
    np.testing.assert_allclose(obs[~mask], np.tile([0.1, 0.0, 0.0], (N // 2, 1)), atol=1e-7)
    with pytest.raises(ValueError, match="out of lane"):
        env.reset(options={"state": [1.5, 0.0, 0.0]})
    with pytest.raises(ValueError, match="reset options"):
        env.reset(options={"states": [0.0, 0.0, 0.0]})


def test_disabled_autoreset_keeps_stepping_the_same_episode():
    env = gym.make_vec(
        "LaneKeepLag-v0", num_envs=2, autoreset_mode="Disabled", terminate_on_violation=False
    )
    env.reset(options={"state": [0.0, 0.05, 0.0]})
    for _ in range(200):
        obs, reward, *_ = env.step(np.ones((2, 1)))
    assert (reward != 0).all() and (np.abs(obs[:, 0]) > 1.0).all()


@pytest.mark.parametrize("actions", [np.full((N, 1), np.nan), np.zeros((N + 1, 1))])
def test_bad_actions_raise(actions):
    env = gym.make_vec("LaneKeepLag-v0", num_envs=N)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="actions"):
        env.step(actions)


def test_unsupported_autoreset_mode_and_bad_num_envs():
    with pytest.raises(ValueError, match="SameStep"):
        gym.make_vec("LaneKeepLag-v0", num_envs=2, autoreset_mode="SameStep")
    with pytest.raises(ValueError, match="num_envs"):
        LaneKeepLagVectorEnv(0)


def test_vector_filter_info_and_singular_warning():
    env = wrappers.vector.HOCBFFilter(gym.make_vec("LaneKeepLag-v0", num_envs=N))
    env.reset(options={"state": [0.0, 0.0, 0.1]})
    with pytest.warns(RuntimeWarning, match="steering limit"):
        _, _, _, _, info = env.step(np.zeros((N, 1)))
    assert info["singular"].all() and info["_singular"].all()
    for key in ("u_nominal", "u_filtered", "filter_active", "barrier", "singular"):
        assert info[key].shape == (N,)
    with pytest.raises(TypeError, match=r"[Vv]ector ?[Ee]nv"):
        wrappers.vector.LCCBFFilter(gym.make("LaneKeepLag-v0"))


@pytest.mark.parametrize("sampled", [True, False])
@pytest.mark.parametrize("name", list(wrappers.vector.FILTERS))
def test_the_compiled_vector_filter_equals_the_numpy_one_bit_for_bit(name, sampled):
    pytest.importorskip("numba")
    cls = wrappers.vector.FILTERS[name]
    fast = cls(gym.make_vec("LaneKeepLag-v0", num_envs=500), sampled=sampled, compiled=True)
    slow = cls(gym.make_vec("LaneKeepLag-v0", num_envs=500), sampled=sampled, compiled=False)
    for env in (fast, slow):
        env.reset(seed=2, options={"init_set": "cbf"})
    actions = np.random.default_rng(1).uniform(-1, 1, size=(40, 500, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for action in actions:
            a, b = fast.step(action), slow.step(action)
            np.testing.assert_array_equal(a[0], b[0])
            for key in ("u_filtered", "filter_active", "barrier", "singular"):
                np.testing.assert_array_equal(a[4][key], b[4][key])


@pytest.mark.parametrize("compiled_from", [0, generators.COMPILED_FROM])
@pytest.mark.parametrize("road", ["straight", "curve", "random"])
@pytest.mark.parametrize("init_set", ["box", "lccbf"])
def test_resets_draw_each_cars_state_bit_for_bit(road, init_set, compiled_from, monkeypatch):
    """The vector env tests every restarting car's candidates at once (its generators read
    in compiled code, or one by one); each car's state is still, bit for bit, the one its
    single env draws with the same generator."""
    if compiled_from == 0:
        pytest.importorskip("numba")
    monkeypatch.setattr(generators, "COMPILED_FROM", compiled_from)
    kwargs = {"init_set": init_set, "road": road}
    vector = gym.make_vec("LaneKeepLag-v0", num_envs=N, **kwargs).unwrapped
    singles = [gym.make("LaneKeepLag-v0", **kwargs).unwrapped for _ in range(N)]
    vector.reset(seed=3)
    for i, env in enumerate(singles):
        env.reset(seed=3 + i)
    for _ in range(3):  # and again, from where the last reset left each generator
        np.testing.assert_array_equal(vector.state, [env.state for env in singles])
        vector.reset()
        for env in singles:
            env.reset()
