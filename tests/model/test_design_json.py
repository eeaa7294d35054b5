"""A filter design's JSON form: exact round trip, bad forms refused by name, and a filter built
with ``design=`` whose spec rebuilds it from JSON."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from lanekeep_env.model.design import design_filter
from lanekeep_env.model.design_json import from_json, to_json
from wrappers import BSCBFFilter, LCCBFFilter

ENV = gym.make("LaneKeepLag-v0", road="curve").unwrapped
DESIGNS = {
    "lccbf, margin": design_filter(
        "lccbf", ENV.params, ENV.dt, ENV.u_max, margin=0.1, road_curvature=ENV.road_curvature
    ),
    "bscbf, continuous": design_filter("bscbf", ENV.params, ENV.dt, ENV.u_max, sampled=False),
    "cbf, no feedforward": design_filter(
        "cbf", ENV.params, 0.05, 0.5, feedforward="none", road_curvature=ENV.road_curvature
    ),
    "lccbf, every instant": design_filter("lccbf", ENV.params, 0.05, 1.0, instants=16),
    "lccbf, gusts": design_filter(
        "lccbf",
        ENV.params,
        0.05,
        1.0,
        instants=25,
        disturbance_bound=0.05,
        disturbance_channel="yaw_rate",
    ),
    "bscbf, rate limit": design_filter(
        "bscbf", ENV.params, 0.05, 1.0, instants=25, steer_rate_max=1.0
    ),
    "lccbf, preview": design_filter(
        "lccbf", ENV.params, 0.05, 1.0, road_curvature=0.01, instants=25, preview=0.3
    ),
}


@pytest.mark.parametrize("design", DESIGNS.values(), ids=list(DESIGNS))
def test_the_form_round_trips_exactly_through_json_text(design):
    assert from_json(json.loads(json.dumps(to_json(design)))) == design


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"type": "Design"}, "design type='Design'"),
        ({"radius": 3}, r"unknown keys \['radius'\]"),
        ({"barrier": "lcbf"}, "design barrier='lcbf'"),
        ({"hold": -0.01}, "design hold=-0.01"),
        ({"u_max": 0.0}, "design u_max=0.0"),
        ({"feedforward": "some"}, "design feedforward='some'"),
        ({"params": {"gama": 1.0}}, r"'gama' \(did you mean 'gamma'\?\)"),
        ({"params": {"xi": -1.0}}, "xi=-1.0"),
        ({"instants": 0}, "design instants=0"),
        ({"instants": 4, "hold": None}, "design instants=4: needs a hold"),
        ({"gust": 3}, "design gust=3: must be None or"),
        ({"gust": {"channel": "wind", "bound": 0.1}, "instants": 8}, "gust channel='wind'"),
        ({"gust": {"channel": "yaw_rate", "bound": "x"}, "instants": 8}, "gust bound='x'"),
        ({"gust": {"chanel": "yaw_rate", "bound": 0.1}}, "'chanel'"),
        ({"gust": {"channel": "yaw_rate", "bound": 0.1}}, "needs instants="),
        ({"gust": {"channel": "yaw_rate", "bound": -1.0}, "instants": 8}, "bound=-1.0"),
        ({"rate": "fast", "instants": 8}, "design rate='fast'"),
        ({"rate": 0.0, "instants": 8}, "steer_rate_max=0.0"),
        ({"rate": 1.0}, "steer_rate_max=1.0 needs instants="),
        ({"preview": "far", "instants": 8}, "design preview='far'"),
        ({"preview": 0.3}, "preview=0.3 needs instants="),
        ({"preview": 20.0, "instants": 8}, "preview=20.0: must lie in"),
        ({"gust": {"channel": "lateral_velocity", "bound": 1.0}, "instants": 5}, "leaves no state"),
    ],
)
def test_a_bad_form_is_refused_by_name(change, message):
    form = {**to_json(DESIGNS["lccbf, margin"]), **change}
    with pytest.raises((TypeError, ValueError), match=message):
        from_json(form)
    with pytest.raises(TypeError, match=r"missing \['hold'\]"):
        from_json({k: v for k, v in to_json(DESIGNS["lccbf, margin"]).items() if k != "hold"})


def test_a_filter_built_with_a_design_rebuilds_from_its_json_spec():
    env = gym.make("LaneKeepLag-v0", road="curve")
    design = DESIGNS["lccbf, margin"]
    built = LCCBFFilter(env, design=design)
    again = gym.make(EnvSpec.from_json(built.spec.to_json()))
    assert isinstance(again, LCCBFFilter) and again.design == design
    command = np.ones(1, dtype=np.float32)
    built.reset(seed=0)
    again.reset(seed=0)
    for _ in range(30):
        np.testing.assert_array_equal(built.step(command)[0], again.step(command)[0])


def test_a_filter_takes_the_form_itself_and_checks_it_as_a_design():
    env = gym.make("LaneKeepLag-v0", road="curve")
    assert LCCBFFilter(env, design=to_json(DESIGNS["lccbf, margin"])).params.y_max < 1.75
    with pytest.raises(ValueError, match="design is for barrier 'lccbf', not 'bscbf'"):
        BSCBFFilter(env, design=to_json(DESIGNS["lccbf, margin"]))
    with pytest.raises(TypeError, match=r"must be a FilterDesign .* or its JSON form"):
        LCCBFFilter(env, design=3)


def test_a_form_without_instants_reads_as_the_one_step_filter():
    form = {k: v for k, v in to_json(DESIGNS["lccbf, margin"]).items() if k != "instants"}
    assert from_json(form) == DESIGNS["lccbf, margin"] and from_json(form).instants is None


def test_a_filter_with_a_gust_rebuilds_from_its_json_spec():
    design = DESIGNS["lccbf, gusts"]
    built = LCCBFFilter(gym.make("LaneKeepLag-v0", dt=0.05), design=design)
    again = gym.make(EnvSpec.from_json(built.spec.to_json()))
    assert again.design == design and again.design.gust.channel == "yaw_rate"
