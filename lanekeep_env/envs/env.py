"""`LaneKeepLag-v0`: a car in a lane whose steering answers with a first-order lag."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.core import checks, extras, ops
from lanekeep_env.core.checks import reset_options, validated_action
from lanekeep_env.core.limits import DEFAULT_DELTA_MAX as DEFAULT_DELTA_MAX  # re-exported
from lanekeep_env.core.limits import DEFAULT_DT
from lanekeep_env.core.limits import DEFAULT_TIME_LIMIT as DEFAULT_TIME_LIMIT  # re-exported
from lanekeep_env.core.limits import DELTA_MAX_RANGE as DELTA_MAX_RANGE  # re-exported
from lanekeep_env.core.limits import DT_RANGE as DT_RANGE  # re-exported
from lanekeep_env.core.limits import TIME_LIMIT_MAX as TIME_LIMIT_MAX  # re-exported
from lanekeep_env.core.limits import steering_limit as steering_limit  # re-exported
from lanekeep_env.core.params import Params
from lanekeep_env.envs.course import fleet_of, safety_info, step_info
from lanekeep_env.envs.records import JsonSpec
from lanekeep_env.envs.settings import (
    RENDER_MODES,
    RENDER_MODULES,
    EnvSettings,
    configured,
    validated_state_of,
)
from lanekeep_env.model import barriers, lane
from lanekeep_env.plant.fleet import Fleet
from lanekeep_env.road.centerline import Road


class LaneKeepLagEnv(JsonSpec, gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Lane keeping with a first-order steering lag (Chen, Vörös, Molnar and Orosz).

    ## Description
    A kinematic single-track car drives at constant speed `V` along a lane whose boundaries lie
    at `y = ±y_max` (straight by default; see Roads). The steering answers the command
    `u = tan(delta_cmd)` through a first-order lag `xi`: the lagged input `e = tan(delta)`
    obeys `de/dt = (u - e) / xi`. The small-angle model (3) is propagated exactly under a
    zero-order hold over each control period `dt`; `model="kinematic"` replaces
    `dy/dt = V psi` by the nonlinear `V sin(psi)` of model (1). The car's bounding box
    reaches `l + l_f` ahead of the rear-axle centre R, `l_r` behind it, and is `w` wide.

    ## Action space
    `Box(-u_max, u_max, (1,), float32)`: the commanded `u = tan(delta_cmd)`, with
    `u_max = tan(delta_max)`. At the default `delta_max = 45°` this is exactly `[-1, 1]`;
    the LCCBF and BSCBF filters stay well inside it in the paper's scenario (`scripts/compare.py`
    prints their largest steering angle). An action outside the box is clipped and
    `info["clipped"]` is True; a NaN or infinite action raises `ValueError`.

    ## Observation space
    | index | symbol | meaning                                | unit | bounds       |
    |-------|--------|----------------------------------------|------|--------------|
    | 0     | y_R    | lateral position of the rear axle      | m    | float32 max  |
    | 1     | psi    | yaw angle                              | rad  | float32 max  |
    | 2     | e      | lagged input tan(delta)                | 1    | ±u_max       |

    The observation is the state as float32 (plus the noise of `obs_noise`, see Plant
    options); `env.unwrapped.state` is the true float64 state.
    `|e| <= u_max` always holds, since `e` relaxes towards a command inside the limit. With
    `curvature_preview` (see Roads) it goes on with `kappa` (1/m, ±0.2), `dkappa/ds`
    (1/m², ±10) and `kappa` at each preview distance.

    ## Rewards
    `r = 1 - (y_R / y_max)^2 - 0.1 (e / u_max)^2 - 0.01 (de/dt)^2` per step: centring at the
    new state, and comfort through the steering `e = tan(delta)` and its mean rate over the step
    in 1/s (for the small angles of lane keeping, `e` is delta in radians within 1%). `info`
    carries the three penalties as `reward_center`, `reward_steer` and `reward_rate`.

    ## Starting state
    `reset(options={"state": [y_R, psi, e]})` sets an exact state: it must be finite, of shape
    `(3,)`, have `|e| <= u_max` and its box inside the lane. Otherwise the state is drawn
    uniformly, with the env's `np_random`, from the set `init_set` (or
    `options={"init_set": ...}`):
    `"box"` (default) `|y_R| <= 0.5 m, |psi| <= 0.05 rad, |e| <= 0.05`; `"cbf"` the lane set
    S; `"lccbf"` S_lc ∩ S~; `"bscbf"` S_bs; `"hocbf"` S ∩ S_ho; all cut to `|e| <= u_max`.
    On a car of `model="dynamic"`, `"lccbf"` and `"bscbf"` are the S_lc ∩ S~ and S_bs of the
    filters designed on its tyre model (`lanekeep_env.model.tyre_lane`), on the slice where its
    chassis starts.

    ## Episode end
    * Termination: a corner of the bounding box crosses `y = ±y_max` (exact trigonometry, also
      for the linear model). With `terminate_on_violation=False` the episode goes on, and the
      per-step `info["cost"]` is the safe-RL signal.
    * Truncation: after `time_limit` seconds (default 10 s, 1000 steps at the default `dt`).

    ## Info
    At reset and after every step: `h` (lane CBF (13)), `margin` (m from the nearest corner to
    its boundary, negative when out), `violation` (bool) and `cost` (1.0 on a violating step).
    After a step also `clipped`, `u` (the command applied) and the reward penalties.

    ## Roads
    `road=` takes `"straight"` (default), `"curve"` (straight, clothoid, arc of 100 m,
    clothoid, straight), `"s-curve"`, `"spiral"` (radius decreasing to 50 m),
    `"curve-jump"` (an arc right after a straight), `"random"` (`RandomRoads()`: clothoids
    and arcs, radius >= 100 m, drawn at each reset with `np_random`), or a
    [Road][lanekeep_env.road.centerline.Road] or [RandomRoads][lanekeep_env.road.named.RandomRoads]
    (both in `lanekeep_env.road`) of your own numbers. On a curved road the state is
    lane-relative (Frenet): `y_R` from the centre line, `psi` from its tangent;
    `env.unwrapped.s` is the arc length, and `info` adds `s` and `curvature`.
    Termination uses each corner's exact distance from the curved centre line; `h` is the lane
    CBF in the lane narrowed by [lane_narrowing][lanekeep_env.road.centerline.lane_narrowing]
    (the filters' lane), where the initial-state sets are drawn too.
    `curvature_preview=(d_1, ...)` (m) appends
    `kappa(s)`, `dkappa/ds(s)` and `kappa(s + d_i)` to the observation (`()`: the first
    two only); `LaneKeepLagRoad-v0` is `road="random", curvature_preview=(10, 20, 40)`. A
    road whose feedforward `l kappa + xi l V dkappa/ds` reaches `u_max`, or that is too sharp
    for the lane, is a ValueError. With the `fast` extra, a single env's exact corner test is
    compiled. The model, and what is proven and what measured on it: docs/curved_roads.md.

    ## Plant options (a car that is not the model; straight roads)
    Off by default; the filters keep their design model (3) whatever is chosen
    (`lanekeep_env.plant`, docs/robustness.md), unless made with `model="dynamic"`, which designs
    LCCBF and BSCBF on the tyre model (docs/linear_plants.md). `model="dynamic"`: the dynamic
    single-track model with linear tyres (`tyres="dry"`, `"wet"` or a
    `lanekeep_env.model.vehicle.Tyres`; Rajamani's passenger car); the observation stays `[y_R, psi,
    e]` and `info` adds `lateral_velocity` (m/s) and `yaw_rate` (rad/s). `steer_rate_max` (rad/s): a
    steering rate limit on top of the lag. `disturbance`: a number (a constant lateral velocity,
    m/s), or a dict of `lanekeep_env.plant.Disturbance` (`amplitude`, `channel` lateral_velocity or
    yaw_rate, `profile` constant, gusts or a function of t, `gust_period`); `info` adds the
    `disturbance` of the step. `obs_noise`: the standard deviation of Gaussian noise on the
    observation, one number or three (m, rad, 1), which lifts the bound of `e` to float32's;
    `env.measured` is what the sensors read, `env.state` the truth. `randomize={name: (low, high)}`
    for `xi, V, l, C_f, C_r`: drawn at every reset with `np_random` (`env.car_params`; `env.params`
    stays the model), and `reset(options={"params": {...}})` sets them for one episode. Episodes
    start from the init set of the episode's car; the dynamic model's chassis starts in steady
    cornering at the initial steering. Seeded draws make each trajectory reproducible.

    ## Rendering
    `render_mode="rgb_array"` returns `(150, 600, 3)` uint8 frames, `"human"` opens a window;
    both draw with highway-env's graphics (the `render` extra, see `rendering.py`). The car is
    green, orange while a filter corrects the command, red when out of the lane; left is up.

    ## Arguments
    The paper's symbols, with Table I defaults and units: `l=2.7` m wheelbase, `l_f=0.9` and
    `l_r=0.7` m overhangs, `w=1.8` m width, `V=10` m/s, `xi=0.3` s lag (0 for the lag-free
    model (2)), `y_max=1.75` m. Also `dt=0.01` s control period, `delta_max=pi/4` rad,
    `model="linear"`, `time_limit=10` s, `terminate_on_violation=True`, `init_set="box"`
    and `render_mode=None`.

    Ranges: lengths up to 100 m (`l > 0.1` m, `l_f, l_r < l`, `w < 2 y_max`),
    `0.1 < V <= 100` m/s, `xi` 0 or in `[1e-6, 10]` s, `dt` in `[1e-4, 1]` s,
    `delta_max` in `[1e-3, 80°]`, `time_limit` in `(0, 1e5]` s (the gains' ranges are in
    `lanekeep_env.core.params.RANGES`). Numbers of numpy's types are numbers; a bool or a string is
    not. A value of the wrong type raises `TypeError`, one out of its range `ValueError`,
    each naming the parameter, its value and the rule it breaks, and so does an `init_set` too
    small to draw from (checked when the env is built):

        gymnasium.make("LaneKeepLag-v0", xi=0.5, dt=0.02)

    A sampled LCCBF filter warns
    ([LongPeriodWarning][lanekeep_env.model.design.LongPeriodWarning]) at a `dt` beyond
    `min(xi, l/V)/2`, a rule drawn from measured periods, not a guarantee: what the sampled
    filter proves is `h_lc >= 0` at the sample instants while it is feasible (on its model);
    between samples it is measured (docs/filters.md).

    ## Version history
    * v0: initial release; `road=` and `curvature_preview=` added with the straight road
      as default, so that `LaneKeepLag-v0` is unchanged; then the plant options, all off by
      default, and the reset option `params`; then, for `model="dynamic"` only,
      `init_set="lccbf"` and `"bscbf"` draw from the tyre-model filters' own sets
      (`lanekeep_env.model.tyre_lane`) instead of model (3)'s; the kinematic cars are
      unchanged; then a plant option's period is summed in one fixed order (not a matrix
      product), and BSCBF and HOCBF square by products, so that a single env, the vector env
      and the compiled paths agree bit for bit: trajectories move in the last bit.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012  (gymnasium declares it so)
        # Only the modes this install can draw: without the `render` extra there are none, so
        # that gymnasium's check_env does not try one (`render_mode=` then names the extra).
        "render_modes": list(RENDER_MODES) if extras.installed(*RENDER_MODULES) else [],
        "render_fps": round(1 / DEFAULT_DT),
    }

    def __init__(self, **kwargs: Any) -> None:
        """The env of the arguments above (see Parameters), checked by
        [configure][lanekeep_env.envs.settings.configure]."""
        self.settings = settings = configured("LaneKeepLag-v0", kwargs)
        self.params, self.dt, self.u_max = settings.params, settings.dt, settings.u_max
        self.delta_max, self.plant, self.model = settings.delta_max, settings.plant, settings.model
        self.time_limit, self.max_steps = settings.time_limit, settings.max_steps
        self.terminate_on_violation = settings.terminate_on_violation
        self.init_set, self.render_mode = settings.init_set, settings.render_mode
        self.metadata = {**self.metadata, "render_fps": settings.render_fps}
        self.action_space = settings.action_space
        self.observation_space = settings.observation_space
        self.course = settings.course
        self.car_params = self.params  # this episode's car: the env's, unless randomised
        self.fleet = self._fleet()
        self._plant_options = not self.plant.default  # looked up at every step: kept as flags
        self._noisy = self.plant.obs_noise is not None

        self.road = self.course.draw(np.random.default_rng(0))  # drawn anew at each reset
        self.s = 0.0
        self.state = np.zeros(3)
        self.measured = self.state  # what the sensors read: the state, plus any obs_noise
        self.steps = 0
        self.renderer = None
        if self.render_mode is not None:
            from lanekeep_env.envs.rendering import (
                LaneRenderer,  # the `render` extra, only when asked
            )

            self.renderer = LaneRenderer(self.params)

    def _fleet(self) -> Fleet | None:
        """The plant options' car (straight roads only: configure refuses them on a curve)."""
        if self.course.curved:
            return None
        return fleet_of(self.plant, self.params, self.dt, 1, single=True)

    @property
    def road_curvature(self) -> float:
        """The sharpest curvature of the env's roads, 1/m (0 on a straight one)."""
        return self.course.kappa_max

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode: this episode's car, road and state, drawn with `np_random`.

        The episode's car, road and state become the env's only once every check has passed.

        Args:
            seed: seeds `np_random` (an integer >= 0), as Gymnasium's `reset` does; None
                goes on with its stream.
            options: `state`, an exact `[y_R, psi, e]` (m, rad, 1); or `init_set`, the set to
                draw the state from in this episode (see Starting state), not both; and
                `params`, this episode's car (the symbols of `randomize`, straight roads only).

        Returns:
            `(observation, info)`: the observation as float32 (see Observation space), and the
                info of a reset: `h`, `margin` (m), `violation`, `cost`, and on a curved road
                or with plant options their keys.

        Raises:
            ValueError: an unknown option, both `state` and `init_set`, a state that is not
                finite, not of shape `(3,)`, with `|psi| >= pi/2`, `|e| > u_max` or its box
                out of the lane, an unknown `init_set`, `params` on a curved road, or a
                negative `seed`.
            TypeError: `options` or `params` is not a dict with string keys, a state that
                holds no real numbers, or a `seed` that is not an integer.
        """
        super().reset(seed=checks.seed(seed))
        options = reset_options(options, ("state", "init_set", "params"))
        values = checks.mapping("params", options.get("params"))
        if self.fleet is None and values:
            raise ValueError(f"params={values}: curved roads take the env's own parameters")
        fleet, row = self.fleet, np.zeros(1, dtype=np.intp)
        car = fleet.draw(self.np_random, values) if fleet else (self.params, None)
        road_drawn = self.course.draw(self.np_random)
        if "state" in options:
            state = self.validated_state(options["state"], car=car[0])
        else:
            init_set = checks.choice(
                "init_set", options.get("init_set", self.init_set), lane.INIT_SETS
            )
            rng, (p, tyres) = self.np_random, car
            own = p is not self.params or tyres is not self.course.tyres
            state = (
                lane.sample_initial_states(init_set, 1, rng, p, self.u_max, tyres)[0]
                if own
                else self.course.initial_states(init_set, 1, rng, road_drawn)[0]
            )
        # Nothing above failed: the episode's car, road and state are the env's from here.
        self.car_params, self.road, self.s, self.state = car[0], road_drawn, 0.0, state
        if fleet is not None:
            fleet.commit(row, [car])
        self.steps = 0
        if fleet is not None:
            fleet.start(row, self.state[None], [self.np_random])
        self.measured = self._measured()
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._safety_info(self.state)

    def step(
        self, action: ArrayLike
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply the command `u = tan(delta_cmd)` for one control period `dt` (s).

        Args:
            action: the command `u`, shape `(1,)` or a scalar, dimensionless; clipped to
                `[-u_max, u_max]` (`info["clipped"]`).

        Returns:
            `(observation, reward, terminated, truncated, info)`, as Gymnasium's `step`:
                see Rewards, Episode end and Info.

        Raises:
            ValueError: the action is not finite, or not of shape `(1,)` or `()`.
            TypeError: the action holds no real numbers (a string or a bool).
        """
        u = validated_action(action)
        curve = self.course.curved
        if self.fleet is not None and (self._plant_options or self.car_params is not self.params):
            t = self.fleet.step_one(self.state, u, self.u_max, self.steps, self.np_random)
        else:
            t, s_next = self.course.transition(
                self.state, self.s, u, self.params, self.dt, self.model, self.u_max, self.road
            )
            self.s = float(s_next)
        self.state = np.array(t.state)  # floats in, float64 (3,) out
        self.steps += 1
        self.measured = self._measured() if self._noisy else self.state
        info = step_info(t)
        violation = info["violation"] = bool(info["violation"])
        if curve:
            info.update(self.course.info(self.s, self.road))
        elif self.fleet is not None and self.fleet.reports:
            info.update(self.fleet.step_info(0))
        terminated = violation and self.terminate_on_violation
        truncated = self.steps >= self.max_steps
        if self.render_mode == "human":
            self.render()
        plain = not curve and self.course.preview is None  # [y_R, psi, e] alone, kept fast
        obs = self.measured.astype(np.float32) if plain else self._observation()
        return obs, float(t.reward), terminated, truncated, info

    def render(self) -> NDArray[np.uint8] | None:
        """An RGB frame (`"rgb_array"`), or a window update (`"human"`); see rendering.py.

        Returns:
            The frame, `(150, 600, 3)` uint8, for `render_mode="rgb_array"`; None for
                `"human"`, and None (with a warning) without a `render_mode`.
        """
        return self.frame()

    def frame(self, filter_active: bool = False) -> NDArray[np.uint8] | None:
        """What [render][lanekeep_env.envs.env.LaneKeepLagEnv.render] draws, with the car
        coloured as corrected where `filter_active`: a filter wrapper's `render` passes what it
        did, which it reports in `info`; the env is never told.

        Args:
            filter_active: whether a filter changed the last command.

        Returns:
            The frame, or None, as `render` returns it.
        """
        if self.renderer is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make()")
            return None
        margin = self._margin(self.state)
        return frame_of(
            self.renderer,
            self.settings,
            self.state,
            self.steps,
            self.s,
            self.road,
            margin,
            filter_active,
        )

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()

    def validated_state(
        self, state: ArrayLike, in_lane: bool = True, car: Params | None = None
    ) -> NDArray[np.float64]:
        """`state` as a float64 `(3,)` array, or a `ValueError` saying what is wrong;
        `in_lane=False` skips the test that its box is in the lane here (of the car `car`,
        by default this episode's).

        Args:
            state: `[y_R, psi, e]`, in m, rad and 1.
            in_lane: whether to check that the car's box is in the lane.
            car: the car whose box is checked; None: this episode's.

        Returns:
            The state, float64, shape `(3,)`.

        Raises:
            ValueError: the state is not of shape `(3,)`, not finite, has `|psi| >= pi/2` or
                `|e| > u_max`, or (with `in_lane`) its box is out of the lane.
            TypeError: the state holds no real numbers.
        """
        arr = validated_state_of(state, self.u_max)
        margin = float(self._margin(arr, car)) if in_lane else 0.0
        if margin < 0:
            raise ValueError(f"state {arr.tolist()}: the car's box is {-margin:.3g} m out of lane")
        return arr

    def _observation(self) -> NDArray[np.float32]:
        return self.course.observe(self.measured, self.s, self.road)

    def _measured(self) -> NDArray[np.float64]:
        if self.fleet is None or self.plant.obs_noise is None:
            return self.state
        return self.fleet.measured(self.state[None], np.array([self.steps]))[0]

    def _margin(self, state: ops.State, car: Params | None = None) -> float:
        if not self.course.curved:
            return float(lane.lane_margin(state, car or self.car_params))
        return float(self.course.margin(state, self.s, self.params, self.road))

    def _safety_info(self, state: ArrayLike) -> dict[str, Any]:
        """The info at reset; `step` builds the same keys inline, since it runs hot."""
        components, curved = ops.unstack(state), self.course.curved
        h = barriers.lane_cbf(components, self.course.narrowed if curved else self.car_params)
        return {
            **safety_info(h, self._margin(components)),
            **self.course.info(self.s, self.road),
            **(self.fleet.info(0) if self.fleet else {}),
        }


def lane_keep_car(env: gym.Env, user: str) -> LaneKeepLagEnv:
    """The LaneKeepLag env under `env`'s wrappers, or a TypeError saying `user` needs one."""
    car = env.unwrapped
    if not isinstance(car, LaneKeepLagEnv):
        raise TypeError(f"{user} needs a LaneKeepLag env, got {car}")
    return car


def frame_of(
    renderer: Any,
    settings: EnvSettings,
    state: ArrayLike,
    steps: int,
    s: float,
    rd: Road,
    margin: float,
    active: bool,
) -> NDArray[np.uint8] | None:
    """One car drawn by `renderer`: green, orange while a filter corrects it (`active`), red
    once out of the lane; a frame for `"rgb_array"`, a window update for `"human"`. The single
    and the vector env both draw through here."""
    status = "violation" if ops.short_of(margin, 0.0) else "active" if active else "nominal"
    h = barriers.lane_cbf(state, settings.course.narrowed)
    road = rd if settings.course.curved else None
    renderer.draw(state, steps * settings.dt, float(h), status, s=s, road=road)
    if settings.render_mode == "human":
        renderer.show(settings.render_fps)
        return None
    return renderer.frame()
