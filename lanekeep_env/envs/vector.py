"""`LaneKeepLag-v0` as a native `gymnasium.vector.VectorEnv`: N cars stepped at once.

`gymnasium.make_vec("LaneKeepLag-v0", num_envs=N)` builds it. It steps through the same
`Course.transition` as the single env (`lanekeep_env.envs.course`; on a straight road
`lanekeep_env.model.lane.transition`), on `(N,)` arrays, and so agrees with N single envs given
the same seeds and actions. Each sub-env has its own generator: `reset(seed=s)` seeds env `i`
with `s + i`, as `gymnasium.vector.SyncVectorEnv` does. The cars that restart draw their states
at once, each from its own generator, bit for bit what its single env draws
(`lanekeep_env.model.lane.one_state_each`; the generators are read in compiled code where
`[fast]` is installed, `lanekeep_env.core.generators`), unless they are cars of their own
(randomised, or given `params`) or the set is a dynamic car's own: those draw car by car.

Autoreset follows `autoreset_mode`: `"NextStep"` (the Gymnasium default) or `"Disabled"`,
where `reset(options={"reset_mask": ...})` restarts chosen envs. `info` holds every key of
the single env's info as an array, with the usual `_key` mask: at a next-step autoreset the
step-only keys are masked out for the envs that reset.

On a curved road, every car has its own arc length `s`; random roads are drawn per car at its
reset with its own generator (as the single env draws them), and stored as one
[Road][lanekeep_env.road.centerline.Road] with a row of curvatures per car.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.core import checks, ops
from lanekeep_env.core.checks import numeric_array, reset_options, validated_actions
from lanekeep_env.core.generators import Generators
from lanekeep_env.core.params import Params
from lanekeep_env.envs.course import STEP_KEYS, fleet_of, safety_info, step_info
from lanekeep_env.envs.env import LaneKeepLagEnv, frame_of
from lanekeep_env.envs.records import JsonSpec
from lanekeep_env.envs.settings import configured, validated_state_of
from lanekeep_env.model import barriers, lane
from lanekeep_env.plant.fleet import Car
from lanekeep_env.road.centerline import Road

MAX_ENVS = 1_000_000
"""The most cars one vector env takes: each has its own generator, and 10^6 take seconds."""


class LaneKeepLagVectorEnv(JsonSpec, VectorEnv):
    """N LaneKeepLag cars. Takes `num_envs`, `autoreset_mode` and the single env's arguments.

    The spaces are the single env's, batched: observations `(N, obs)` float32, actions `(N, 1)`
    (the command `u = tan(delta_cmd)` of each car). `info` holds the single env's keys as arrays
    of shape `(N,)`, each with its `_key` mask.

    Args:
        num_envs: the number of cars N, 1 to `MAX_ENVS`.
        autoreset_mode: `"NextStep"` (default: a car that ended restarts at the next step,
            ignoring its action there) or `"Disabled"` (restart cars with
            `reset(options={"reset_mask": ...})`).
        **kwargs: the arguments of the single env, `LaneKeepLagEnv`, with its units and
            defaults (`xi=0.3` s, `dt=0.01` s, ...).

    Raises:
        ValueError: `num_envs` out of range, an unknown `autoreset_mode` or `"SameStep"`
            (not supported), or any error of the single env's arguments.
        TypeError: `num_envs` is not an integer, or an argument of the wrong type.
    """

    def __init__(
        self,
        num_envs: int,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        num_envs = checks.integer("num_envs", num_envs, 1, MAX_ENVS)
        self.settings = settings = configured(
            "LaneKeepLag-v0 (vector)", kwargs
        )  # as the single env
        self.num_envs = num_envs
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            modes = [m.value for m in AutoresetMode]
            raise ValueError(f"autoreset_mode={autoreset_mode!r}: must be one of {modes}") from None
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            raise ValueError(
                "autoreset_mode='SameStep' is not supported: use 'NextStep' or 'Disabled'"
            )
        self.metadata = {
            **LaneKeepLagEnv.metadata,
            "render_fps": settings.render_fps,
            "autoreset_mode": self.autoreset_mode,
        }
        self.render_mode = settings.render_mode
        self.params, self.dt, self.u_max = settings.params, settings.dt, settings.u_max
        self.model, self.init_set = settings.model, settings.init_set
        self.time_limit, self.max_steps = settings.time_limit, settings.max_steps
        self.terminate_on_violation = settings.terminate_on_violation
        self.single_observation_space = settings.observation_space
        self.single_action_space = settings.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.course = settings.course
        self.road: Road = self.course.draw(np.random.default_rng(0))  # drawn anew at resets
        self.s = np.zeros(num_envs)
        self.state = np.zeros((num_envs, 3))
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.pending_reset = np.zeros(num_envs, dtype=bool)
        self._rngs = [seeding.np_random()[0] for _ in range(num_envs)]
        self._generators = Generators(self._rngs)  # the same, drawn from at once
        self.plant = settings.plant
        self.fleet = (
            None if self.course.curved else fleet_of(self.plant, self.params, self.dt, num_envs)
        )
        self.measured = self.state  # what the sensors read: the state, plus any obs_noise
        self._step_keys = STEP_KEYS + (("disturbance",) if self.plant.disturbance else ())
        """The keys of a step that a restarting car has no value for (masked off)."""
        self._plant_options = not self.plant.default  # looked up at every step: kept as a flag
        self.renderer = None
        if self.render_mode is not None:  # the render extra, only when asked
            from lanekeep_env.envs.rendering import LaneRenderer

            self.renderer = LaneRenderer(self.params)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode for the cars of `reset_mask` (all by default), each with its own
        generator.

        Args:
            seed: an integer `s` (env `i` gets `s + i`), a list of N seeds (None there: a
                fresh, unseeded generator for that env), or None (every env goes on with its
                stream).
            options: as the single env's (`state`, `init_set`, `params`), with `state` one
                `(3,)` `[y_R, psi, e]` (m, rad, 1) for every car or `(N, 3)`; and
                `reset_mask`, a boolean array `(N,)` of the cars to restart.

        Returns:
            `(observations, infos)`: float32 observations `(N, obs)`, and the info of a reset
                with arrays `(N,)` and their `_key` masks.

        Raises:
            ValueError: as the single env's reset, naming the first car whose state is
                refused; a list of seeds not N long; a `reset_mask` of the wrong shape.
            TypeError: as the single env's reset.
        """
        options = reset_options(options, ("state", "init_set", "reset_mask", "params"))
        mask = checks.reset_mask(options.get("reset_mask"), self.num_envs)
        values = checks.mapping("params", options.get("params"))
        if self.fleet is None and values:
            raise ValueError(f"params={values}: curved roads take the env's own parameters")
        self._seed(seed)
        if "state" in options:
            cars = self._draw_cars(mask, values)
            self._draw_roads(mask)
            states = self._validated_states(options["state"], mask, cars)
            self._start(mask, states, cars)
        else:
            init_set = options.get("init_set", self.init_set)
            self._draw(mask, checks.choice("init_set", init_set, lane.INIT_SETS), values)
        self.steps[mask] = 0
        self.pending_reset[mask] = False
        self._measure()
        return self._observation(), self._safety_info_at(self.state)

    def step(self, actions: ArrayLike) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        """Apply each car's command `u = tan(delta_cmd)` for one control period `dt` (s).

        Args:
            actions: the commands, shape `(N, 1)` or `(N,)`, dimensionless; each clipped to
                `[-u_max, u_max]`.

        Returns:
            `(observations, rewards, terminated, truncated, infos)`, arrays of N: as the
                single env's step for each car. At a next-step autoreset, a restarting car
                reports reward 0, `terminated` and `truncated` False and its reset info, with
                its step-only keys masked out.

        Raises:
            ValueError: the actions are not finite or not of one of those shapes.
            TypeError: the actions hold no real numbers.
        """
        commands = validated_actions(actions, self.num_envs)
        if self.fleet is not None and self._own_plant:
            out = self.fleet.step(
                self.state, commands, self.u_max, self.steps, ~self.pending_reset, self._rngs
            )
        else:
            out, s_next = self.course.transition(
                self.state,
                self.s,
                commands,
                self.params,
                self.dt,
                self.model,
                self.u_max,
                self.road,
                batch=True,
            )
            self.s = np.asarray(s_next)
        self.state = ops.stack(*out.state)
        self.steps += 1
        terminated = np.asarray(ops.short_of(out.margin, 0.0)) & self.terminate_on_violation
        truncated = self.steps >= self.max_steps
        info = _masked(step_info(out)) | self._road_info()
        plant_info = self.fleet.step_info() if self.fleet and self.fleet.reports else {}
        info.update(_masked({key: value.copy() for key, value in plant_info.items()}))
        reward = out.reward
        restarting = self.pending_reset
        if restarting.any():  # next-step autoreset: these envs ignore their action, start anew
            self._draw(restarting, self.init_set)
            self.steps[restarting] = 0
            reward = np.where(restarting, 0.0, reward)
            terminated &= ~restarting
            truncated &= ~restarting
            self._overwrite_reset_info(info, restarting)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self.pending_reset = terminated | truncated
        self._measure()
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, truncated, info

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]  # one frame, not N
        """The first sub-env, drawn as the single env draws itself.

        Returns:
            The first car's frame, `(150, 600, 3)` uint8, for `render_mode="rgb_array"`;
                None for `"human"` or without a `render_mode`.
        """
        return self.frame()

    def frame(self, filter_active: bool = False) -> NDArray[np.uint8] | None:
        """The first car's frame, coloured as corrected where `filter_active` (a vector
        filter's `render` passes what it did to that car)."""
        if self.renderer is None:
            return None
        first = slice(0, 1)
        margin = float(np.asarray(self._margin(self.state[first], first))[0])
        return frame_of(
            self.renderer,
            self.settings,
            self.state[0],
            int(self.steps[0]),
            float(self.s[0]),
            self.road.row(0),
            margin,
            filter_active,
        )

    def close_extras(self, **kwargs: Any) -> None:
        if self.renderer is not None:
            self.renderer.close()

    @property
    def road_curvature(self) -> float:
        """The sharpest curvature of the env's roads, 1/m (0 on a straight one)."""
        return self.course.kappa_max

    @property
    def car_params(self) -> list[Params]:
        """Each car's parameters this episode: the env's, unless randomised or set at reset."""
        return list(self.fleet.cars) if self.fleet else [self.params] * self.num_envs

    def _observation(self) -> NDArray[np.float32]:
        return self.course.observe(self.measured, self.s, self.road)

    @property
    def _own_plant(self) -> bool:
        """Whether the fleet steps the cars: a plant option, or a car not the env's."""
        fleet = self.fleet
        return fleet is not None and (self._plant_options or fleet.own_cars)

    def _measure(self) -> None:
        fleet = self.fleet
        noisy = fleet is not None and self.plant.obs_noise is not None
        self.measured = fleet.measured(self.state, self.steps) if fleet and noisy else self.state

    def _road_info(self, rows: Any = slice(None)) -> dict[str, Any]:
        """A curved road's info keys (`s`, `curvature`) of the cars `rows`, with masks."""
        info = self.course.info(self.s[rows], self._road(rows))
        count = len(self.s[rows])
        return info | {f"_{key}": np.ones(count, dtype=bool) for key in info}

    def _overwrite_reset_info(self, info: dict[str, Any], restarting: NDArray[np.bool_]) -> None:
        rows = np.flatnonzero(restarting)
        fresh = self._safety_info_at(self.state[rows], rows)
        for key, values in fresh.items():
            if not key.startswith("_"):
                info[key][rows] = values
        for key in self._step_keys:
            info[f"_{key}"] = ~restarting

    def _validated_states(
        self, states: ArrayLike, mask: NDArray[np.bool_], cars: list[Car] | None = None
    ) -> NDArray[np.float64]:
        """`(N, 3)` states, one `(3,)` for all; those of the cars in `mask` (the others
        are not used) each checked as the single env checks it, at the car's own `s`, for
        the `cars` drawn for them."""
        arr = numeric_array("state", states)
        arr = np.broadcast_to(arr, (self.num_envs, 3)).copy() if arr.shape == (3,) else arr
        if arr.shape != (self.num_envs, 3):
            raise ValueError(f"state must have shape (3,) or ({self.num_envs}, 3), got {arr.shape}")
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(arr).all(axis=1) | (np.abs(arr[:, 2]) > self.u_max)
            bad |= ~(np.abs(arr[:, 1]) < np.pi / 2)
            margin = np.asarray(self._margin(arr, shape=self._shape_with(mask, cars)))
            bad |= ~(margin >= 0)
        if (bad & mask).any():
            first = int(np.flatnonzero(bad & mask)[0])
            validated_state_of(arr[first], self.u_max)  # the single env's message
            raise ValueError(
                f"state {arr[first].tolist()} of env {first}: the car's box is "
                f"{-margin[first]:.3g} m out of lane"
            )
        return arr

    def _seed(self, seed: int | list[int | None] | None) -> None:
        if seed is None:
            return
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed: a list must hold {self.num_envs} seeds, got {len(seed)}")
            seeds = [checks.seed(s) for s in seed]
        else:  # an int: env i gets seed + i, in Python ints so that numpy's cannot wrap around
            first = checks.integer("seed", seed, 0)
            seeds = [first + i for i in range(self.num_envs)]
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        self._generators = Generators(self._rngs)

    def _draw(self, mask: NDArray[np.bool_], init_set: str, values: dict | None = None) -> None:
        """Each chosen car's parameters, road and state, then what its plant draws at a
        reset, each with its own generator, as the single env does."""
        cars = self._draw_cars(mask, values or {})
        self._draw_roads(mask)
        rows = np.flatnonzero(mask)
        states = self.state.copy()
        states[rows] = self._states_for(rows, init_set, cars)
        self._start(mask, states, cars)

    def _states_for(self, rows: NDArray[np.intp], init_set: str, cars: list[Car]) -> Any:
        """The states of the cars `rows`, each drawn with its own generator: all at once
        where every car is the env's (`Course.initial_state_each`), else car by car."""
        if not cars:
            drawn = self.course.initial_state_each(
                init_set, self._generators, rows, self._road(rows)
            )
            if drawn is not None:
                return drawn
        states = []
        for k, i in enumerate(rows.tolist()):
            rng, rd = self._rngs[i], self.road.row(i)
            car, tyres = cars[k] if cars else (self.params, self.course.tyres)
            states.append(
                self.course.initial_states(init_set, 1, rng, rd)[0]
                if car is self.params and tyres is self.course.tyres
                else lane.sample_initial_states(init_set, 1, rng, car, self.u_max, tyres)[0]
            )
        return np.reshape(states, (-1, 3))

    def _draw_cars(self, mask: NDArray[np.bool_], values: dict) -> list[Car]:
        """The parameters of each chosen car's next episode, drawn with its own generator;
        none where every car is the env's and stays so (an autoreset's common case)."""
        fleet = self.fleet
        if fleet is None or not (self.plant.randomize or values or fleet.own_cars):
            return []
        return [fleet.draw(self._rngs[i], values) for i in np.flatnonzero(mask).tolist()]

    def _shape_with(self, mask: NDArray[np.bool_], cars: list[Car] | None) -> Any:
        """The geometry of every car, the chosen ones' `cars` before they are theirs."""
        if self.fleet is None or not cars:
            return None
        return self.fleet.geometry_with(np.flatnonzero(mask), cars)

    def _start(self, mask: NDArray[np.bool_], states: NDArray[np.float64], cars: list[Car]) -> None:
        """Nothing failed: the chosen cars take their parameters and states, and start."""
        rows = np.flatnonzero(mask)
        self.state[mask] = states[mask]
        if self.fleet is not None:
            if cars:
                self.fleet.commit(rows, cars)
            self.fleet.start(rows, self.state[rows], self._rngs)

    def _draw_roads(self, mask: NDArray[np.bool_]) -> None:
        self.s[mask] = 0.0
        if isinstance(self.course.spec, Road):
            return  # one road for every car
        if self.road.kappa.ndim == 1:  # one road, before the first reset
            self.road = Road(self.road.s, np.tile(self.road.kappa, (self.num_envs, 1)), "random")
        rows = np.flatnonzero(mask)
        if not len(rows):
            return
        drawn = self.course.draw_each([self._rngs[i] for i in rows.tolist()])
        self.road = self.road.with_rows(rows, drawn.kappa.reshape(len(rows), -1))

    def _margin(
        self, states: NDArray[np.float64], rows: Any = slice(None), shape: Any = None
    ) -> Any:
        """The margins of `states`, those of the cars `rows` (all by default), of cars of
        geometry `shape` (by default their own)."""
        if self.course.curved:
            return self.course.batch_margin(states, self.s[rows], self.params, self._road(rows))
        return lane.lane_margin(states, shape if shape is not None else self._shape(rows))

    def _shape(self, rows: Any) -> Any:
        """The geometry of the cars `rows`: the env's, or their own wheelbases'."""
        if self.fleet is None or self.fleet.geometry is self.params:
            return self.params
        return self.fleet.geometry_of([self.fleet.cars[i] for i in np.arange(self.num_envs)[rows]])

    def _road(self, rows: Any) -> Road:
        """The road of the cars `rows`: a batch's rows, or the one road they share."""
        if self.road.kappa.ndim == 1 or isinstance(rows, slice):
            return self.road
        return Road(self.road.s, self.road.kappa[rows], self.road.name)

    def _safety_info_at(self, states: NDArray[np.float64], rows: Any = slice(None)) -> dict:
        """The info keys of a reset for `states`, those of the cars `rows` (all by default)."""
        h = barriers.lane_cbf(states, self._shape(rows) if self.fleet else self.course.narrowed)
        info = _masked(safety_info(np.asarray(h), np.asarray(self._margin(states, rows))))
        plant_info = {k: v.copy() for k, v in self.fleet.info(rows).items()} if self.fleet else {}
        return info | self._road_info(rows) | _masked(plant_info)


def _masked(info: dict[str, Any]) -> dict[str, Any]:
    """`info` with an all-true `_key` mask for each key."""
    return info | {f"_{key}": np.ones(len(value), dtype=bool) for key, value in info.items()}


def lane_keep_cars(env: VectorEnv, user: str) -> LaneKeepLagVectorEnv:
    """The LaneKeepLag vector env under `env`'s wrappers, or a TypeError naming `user`."""
    cars = env.unwrapped
    if not isinstance(cars, LaneKeepLagVectorEnv):
        raise TypeError(f"{user} needs a LaneKeepLag vector env, got {cars}")
    return cars
