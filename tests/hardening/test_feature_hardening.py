"""Regression tests of what an attack on the curved roads, the plant options and the CLIs found:
each case as it was reported, and the behaviour it now has."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec
from hypothesis import given, settings
from hypothesis import strategies as st

import wrappers
from agents.evaluation.engine import Cell, check_observation, observation_preview
from agents.reporting import files
from lanekeep_env import plant
from lanekeep_env.core.params import Params
from lanekeep_env.envs.vector import LaneKeepLagVectorEnv
from lanekeep_env.model import vehicle
from lanekeep_env.road.centerline import Road
from lanekeep_env.road.named import RandomRoads, curve, from_json, to_json
from wrappers import vector as vector_wrappers

ROOT = Path(__file__).resolve().parents[2]
ROADS = [
    curve(radius=50),
    RandomRoads(kappa_max=0.02),
    Road(np.array([0.0, 30.0]), np.array([0, 0.01])),
]


def script(name: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, f"scripts/{name}", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )


# 1. A road object is recorded in JSON form: in run.json and in the env's spec.


@pytest.mark.parametrize("road", ROADS, ids=lambda r: type(r).__name__)
def test_a_road_has_a_json_form_that_rebuilds_it(road):
    form = json.loads(json.dumps(to_json(road)))
    assert from_json(form) == road and type(from_json(form)) is type(road)


@pytest.mark.parametrize(
    ("form", "message"),
    [
        ({"type": "Road", "s": [0.0], "kappa": [0.0], "radius": 5}, "unknown keys \\['radius'\\]"),
        ({"type": "Road", "s": [0.0]}, "needs the keys \\['kappa'\\]"),
        ({"type": "Roads"}, "road type='Roads'"),
        ({"type": "RandomRoads", "kappa_max": -1.0}, "kappa_max=-1.0"),
    ],
)
def test_a_bad_json_road_is_refused_by_name(form, message):
    with pytest.raises((TypeError, ValueError), match=message):
        gym.make("LaneKeepLag-v0", road=form)


@pytest.mark.parametrize("road", ROADS, ids=lambda r: type(r).__name__)
def test_the_env_spec_of_a_road_object_round_trips_through_json(road):
    env = gym.make("LaneKeepLag-v0", road=road, tyres=None)
    again = gym.make(EnvSpec.from_json(env.spec.to_json()))
    assert again.unwrapped.course.spec == env.unwrapped.course.spec
    assert np.array_equal(env.reset(seed=4)[0], again.reset(seed=4)[0])
    rebuilt = gym.make(env.spec)
    assert np.array_equal(env.reset(seed=4)[0], rebuilt.reset(seed=4)[0])


def test_the_vector_env_spec_of_a_road_object_serialises():
    env = gym.make_vec(
        "LaneKeepLag-v0", 2, vectorization_mode="vector_entry_point", road=curve(radius=50)
    )
    kwargs = json.loads(env.spec.to_json())["kwargs"]
    assert from_json(kwargs["road"]) == curve(radius=50)


@pytest.mark.slow
@pytest.mark.parametrize("road", ROADS[:2], ids=lambda r: type(r).__name__)
def test_training_on_a_road_object_records_it_and_loads(road, tmp_path):
    pytest.importorskip("stable_baselines3")
    import agents
    from agents.rl.ppo import train

    train(tmp_path / "run", timesteps=1, road=road)
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert from_json(run["env_kwargs"]["road"]) == road
    policy = agents.load(tmp_path / "run")
    assert policy.make_env().unwrapped.course.spec == road


def test_an_argument_that_run_json_cannot_record_is_refused_before_training(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.rl.ppo import train

    gust = {"amplitude": 0.1, "profile": lambda t: 0.0 * t}
    with pytest.raises(ValueError, match=r"disturbance=.*run.json cannot record it"):
        train(tmp_path / "run", timesteps=1, disturbance=gust)
    assert not (tmp_path / "run").exists()


# 2. A trained policy is evaluated on the observation it was trained on.


@pytest.fixture(scope="module")
def preview_models(tmp_path_factory):
    pytest.importorskip("stable_baselines3")
    from agents.rl.ppo import train

    root = tmp_path_factory.mktemp("models")
    for name, preview in (("road", (10.0, 20.0, 40.0)), ("five", (5.0,))):
        train(root / name, timesteps=1, road="random", curvature_preview=preview)
    return root


@pytest.mark.slow
@pytest.mark.parametrize("model", ["road", "five"])
@pytest.mark.parametrize("road", ["straight", "random"])
def test_evaluate_gives_a_model_the_observation_it_was_trained_on(
    preview_models, model, road, tmp_path
):
    out = tmp_path / "eval"
    result = script(
        "evaluate.py",
        "--controllers",
        str(preview_models / model / "model.zip"),
        "--road",
        road,
        "--filters",
        "none",
        "lccbf",
        "--episodes",
        "4",
        "--out",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    rows = json.loads(out.with_name("eval.json").read_text())
    assert [r["filter"] for r in rows] == ["none", "lccbf"]


@pytest.mark.slow
def test_the_preview_of_a_trained_model_is_its_own(preview_models):
    import agents

    policy = agents.load(preview_models / "five")
    assert observation_preview(policy, Cell(road="straight")) == (5.0,)
    assert observation_preview(policy, Cell(road="random")) == (5.0,)


class WidePolicy:
    """A policy with an observation space that no cell gives."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (7,))

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(observation), 1)), state


def test_a_policy_of_another_observation_is_refused_in_one_line():
    with pytest.raises(ValueError, match=r"takes observations of shape \(7,\).* gives \(3,\)"):
        check_observation(Cell(controller="x.zip"), WidePolicy())


# 3. The critical speed is checked over the whole box of a randomised car.


def test_an_oversteering_car_inside_the_ranges_is_refused_when_the_env_is_built():
    kwargs = {"model": "dynamic", "V": 35.0, "randomize": {"l": (4.0, 12.0)}}
    for corner in (4.0, 12.0):  # both corners are fine: only the inside runs away
        speed = vehicle.critical_speed(Params(l=corner), vehicle.Tyres())
        assert plant.CRITICAL_SHARE * speed > 35.0
    with pytest.raises(ValueError, match=r"V=35\.0: this car oversteers"):
        gym.make("LaneKeepLag-v0", **kwargs)
    with pytest.raises(ValueError, match="oversteers"):
        Cell(model="dynamic", V=35.0, randomize=(("l", 4.0, 12.0),))


def test_evaluate_refuses_an_oversteering_range_before_any_work(tmp_path):
    result = script(
        "evaluate.py",
        "--model",
        "dynamic",
        "--V",
        "35",
        "--randomize",
        "l=4:12",
        "--filters",
        "none",
        "--episodes",
        "4",
        "--out",
        str(tmp_path / "x"),
    )
    assert result.returncode == 2
    assert "oversteers" in result.stderr.strip().splitlines()[-1]


ranges = st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)).map(sorted)


@settings(max_examples=60, deadline=None)
@given(
    l=ranges,
    V=ranges,
    C_f=ranges,
    C_r=ranges,
    inside=st.lists(st.tuples(*[st.floats(0.0, 1.0)] * 4), min_size=20, max_size=20),
)
def test_a_box_that_builds_holds_only_cars_that_pass_the_check(l, V, C_f, C_r, inside):
    """Against the definition, car by car: if the env accepts the ranges, no car drawn inside
    them is refused at a reset."""
    scale = {"l": (1.7, 9.0), "V": (5.0, 40.0), "C_f": (4e4, 3e5), "C_r": (4e4, 3e5)}
    box = {
        name: tuple(lo + (hi - lo) * x for x in unit)
        for (name, (lo, hi)), unit in zip(scale.items(), (l, V, C_f, C_r), strict=True)
    }
    try:
        chosen = plant.plant_of("dynamic", None, None, None, None, box, Params())
    except ValueError:
        return  # refused as a whole: nothing to check car by car
    for point in inside:
        car = {
            name: low + (high - low) * x
            for (name, (low, high)), x in zip(box.items(), point, strict=True)
        }
        plant.car_params(chosen, Params(), car)  # raises if a car inside runs away


def test_the_worst_car_of_a_box_is_the_one_that_runs_away_first():
    chosen = plant.plant_of("dynamic", None, None, None, None, {"l": (4.0, 12.0)}, Params(V=30))
    (worst,) = {tuple(w.items()) for w in plant.oversteer_worst(chosen, Params(V=30))}
    tyres = vehicle.Tyres()
    worst_l = dict(worst)["l"]
    assert worst_l == pytest.approx(tyres.mass * 30**2 / (2 * 0.81 * tyres.C_r))
    grid = np.linspace(4.0, 12.0, 2001)  # g = s^2 l^2 C_f C_r - m V^2 (a C_f - b C_r)
    g = 0.81 * grid**2 * tyres.C_f * tyres.C_r - tyres.mass * 30**2 * (
        (grid - tyres.cg_to_rear) * tyres.C_f - tyres.cg_to_rear * tyres.C_r
    )
    assert abs(grid[np.argmin(g)] - worst_l) < 4e-3


# 4. Outputs are written whole, and a pair never shows one new beside one old.


def test_a_pair_is_never_seen_mixed_nor_half_written(tmp_path, monkeypatch):
    json_path, csv_path = tmp_path / "out.json", tmp_path / "out.csv"
    files.write_rows([{"a": 1}], json_path, csv_path)
    old = {json_path: json_path.read_text(), csv_path: csv_path.read_text()}
    seen = []
    real_replace = Path.replace

    def replace(self, target):  # what a reader sees before each file moves in
        seen.append({p: p.read_text() if p.exists() else None for p in old})
        return real_replace(self, target)

    monkeypatch.setattr(Path, "replace", replace)
    files.write_rows([{"a": 2, "b": 3}], json_path, csv_path)
    seen.append({p: p.read_text() for p in old})
    for view in seen:
        present = [text for p, text in view.items() if text is not None]
        kinds = {"old" if text == old[p] else "new" for p, text in view.items() if text}
        assert len(kinds) <= 1, view
        assert all(text.endswith("\n") for text in present)
    assert json.loads(json_path.read_text()) == [{"a": 2, "b": 3}]
    assert csv_path.read_bytes() == b"a,b\r\n2,3\r\n"


def test_an_interrupt_while_writing_leaves_the_old_pair(tmp_path, monkeypatch):
    json_path, csv_path = tmp_path / "out.json", tmp_path / "out.csv"
    files.write_rows([{"a": 1}], json_path, csv_path)
    before = json_path.read_text(), csv_path.read_text()
    syncs = []

    def interrupted(descriptor):  # the second file, the CSV, is cut off while it is written
        syncs.append(descriptor)
        if len(syncs) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(files.os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        files.write_rows([{"a": 2}], json_path, csv_path)
    assert (json_path.read_text(), csv_path.read_text()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv", "out.json"]


def test_two_writers_never_share_a_partial_file(tmp_path):
    """Many writes at once to one pair: each lands whole, and no partial file is left."""
    from concurrent.futures import ThreadPoolExecutor

    json_path, csv_path = tmp_path / "r.json", tmp_path / "r.csv"

    def write(i):
        files.write_rows([{"i": i}], json_path, csv_path)

    with ThreadPoolExecutor(4) as pool:
        list(pool.map(write, range(40)))
    assert json.loads(json_path.read_text())[0]["i"] in range(40)
    assert not list(tmp_path.glob("*.partial"))


# 5. The scripts' bad arguments are one line, before any work.


@pytest.mark.parametrize(
    ("name", "args", "message"),
    [
        ("curved_roads.py", ["--out", "{tmp}"], "is a folder"),
        ("curved_roads.py", ["--out", "{tmp}/file/x.json"], "cannot write there"),
        ("curved_roads.py", ["--markdown", "{tmp}/missing.json"], "no such file"),
        ("curved_roads.py", ["--markdown", "{tmp}/file"], "not JSON"),
        ("curved_roads.py", ["--markdown", "{tmp}/list.json"], "not a run saved by this script"),
        ("robustness.py", ["--stiff-gamma", "nan"], "--stiff-gamma nan: gamma=nan"),
        ("robustness.py", ["--stiff-gamma", "-1"], "--stiff-gamma -1.0: gamma=-1.0"),
    ],
)
def test_a_scripts_bad_argument_is_one_line_before_any_work(name, args, message, tmp_path):
    (tmp_path / "file").write_text("not json")
    (tmp_path / "list.json").write_text("[1, 2]")
    args = [a.format(tmp=tmp_path) for a in args]
    result = script(name, *args, "--episodes", "4")
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert message in lines[-1] and "Traceback" not in result.stderr


# 6. A cell's env checks the set the cell draws from.


@pytest.mark.parametrize("init_set", ["lccbf", "hocbf"])
def test_a_cell_on_a_sharp_curve_checks_its_own_set(init_set):
    gym.make("LaneKeepLag-v0", road=curve(radius=10.33), init_set=init_set)
    cell = Cell(road="curve", radius=10.33, init_set=init_set, episodes=4)
    assert cell.car().init_set == init_set
    with pytest.raises(ValueError, match="init_set='box'"):
        Cell(road="curve", radius=10.33, init_set="box")


# 7. A feedforward on a straight road is refused everywhere.


def test_a_curvature_feedforward_on_a_straight_road_is_refused_everywhere():
    message = "feedforward='curvature' on a straight road"
    with pytest.raises(ValueError, match=message):
        wrappers.LCCBFFilter(gym.make("LaneKeepLag-v0"), feedforward="curvature")
    with pytest.raises(ValueError, match=message):
        vector_wrappers.LCCBFFilter(LaneKeepLagVectorEnv(2), feedforward="curvature")
    with pytest.raises(ValueError, match="feedforward='curvature'"):
        Cell(feedforward="curvature")
    wrappers.LCCBFFilter(gym.make("LaneKeepLag-v0", road="curve"), feedforward="curvature")


# 8. A road whose table overflows is refused.


@pytest.mark.parametrize("length", [1e300, 1e200])
def test_a_road_too_long_for_float64_is_refused(length):
    with pytest.raises(ValueError, match="overflow float64"):
        Road(np.array([0.0, length]), np.array([0.0, 0.01]))


# 9. A long random road draws quickly, and draws the road it drew before.


def reference_walk(roads: RandomRoads, rng: np.random.Generator, length: float, n: int | None):
    """The walk as first written: numpy's clip, one cell at a time."""
    cells = int(np.ceil(length / roads.cell)) + 2
    child = np.random.default_rng(int(rng.integers(2**63)))
    draws = child.uniform(0.0, 1.0, (1 if n is None else n, cells - 2, 2))
    change = (2.0 * draws[..., 0] - 1.0) * roads.kappa_rate_max * roads.cell
    change *= draws[..., 1] >= roads.arc
    kappa = np.zeros((len(change), cells))
    for i in range(2, cells):
        kappa[:, i] = np.clip(kappa[:, i - 1] + change[:, i - 2], -roads.kappa_max, roads.kappa_max)
    return kappa if n is not None else kappa[0]


@pytest.mark.parametrize("n", [None, 3])
@pytest.mark.parametrize("roads", [RandomRoads(), RandomRoads(kappa_max=1e-3, kappa_rate_max=0.01)])
def test_the_random_walk_is_the_clipped_walk_bit_for_bit(roads, n):
    drawn = roads.draw(np.random.default_rng(7), 20_000.0, n).kappa
    assert np.array_equal(drawn, reference_walk(roads, np.random.default_rng(7), 20_000.0, n))
    assert np.abs(drawn).max() == roads.kappa_max  # the bound is reached and held


def test_a_long_episode_on_a_random_road_resets(tmp_path):
    env = gym.make("LaneKeepLag-v0", road="random", time_limit=9e4)
    env.reset(seed=0)
    assert env.unwrapped.road.s[-1] >= 9e5  # 10 m/s for 9e4 s: the road reaches that far
    assert dataclasses.asdict(env.unwrapped.course.spec) == dataclasses.asdict(RandomRoads())


# Found by the attack on these fixes: the rest of "never after the work".


@pytest.mark.parametrize("kind", ["file", "under_a_file", "not_a_path"])
def test_trainings_output_is_checked_before_training(kind, tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from agents.rl import ppo

    monkeypatch.setattr(ppo.PPO, "learn", lambda *a, **k: pytest.fail("trained before the check"))
    (tmp_path / "run.json").write_text("{}")
    out = {
        "file": tmp_path / "run.json",
        "under_a_file": tmp_path / "run.json" / "x",
        "not_a_path": 3.5,
    }[kind]
    with pytest.raises((TypeError, ValueError), match="out="):
        ppo.train(out, timesteps=1)


def test_a_random_road_of_numpy_numbers_serialises():
    road = RandomRoads(kappa_max=np.float32(0.02), cell=np.int64(10))
    assert all(type(getattr(road, f.name)) is float for f in dataclasses.fields(road))
    env = gym.make("LaneKeepLag-v0", road=road)
    assert json.loads(env.spec.to_json())["kwargs"]["road"]["cell"] == 10.0


def test_a_road_form_with_keys_that_are_no_strings_is_refused_by_name():
    with pytest.raises(TypeError, match="its keys must be strings"):
        from_json({"type": "Road", "s": [0, 10], "kappa": [0, 0.01], 3: 4})


@pytest.mark.parametrize(
    ("name", "content", "extra"),
    [
        ("curved_roads.py", '{"rows": 5}', []),
        ("curved_roads.py", '{"rows": [{"road": "curve"}]}', []),
        ("robustness.py", '{"rows": 5, "episodes": 8}', []),
    ],
)
def test_a_saved_file_with_the_right_keys_and_wrong_rows_is_one_line(
    name, content, extra, tmp_path
):
    saved = tmp_path / "saved.json"
    saved.write_text(content)
    result = script(name, "--markdown", str(saved), *extra)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "not a" in result.stderr.strip().splitlines()[-1]


def test_outputs_get_the_mode_open_would_give_them(tmp_path):
    import os
    import stat

    mask = os.umask(0o022)
    try:
        files.write_rows([{"a": 1}], tmp_path / "r.json", tmp_path / "r.csv")
        files.write_text_atomic(tmp_path / "t.json", "{}")
    finally:
        os.umask(mask)
    for name in ("r.json", "r.csv", "t.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == files.FILE_MODE
