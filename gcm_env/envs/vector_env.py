"""Native Gymnasium vector env: B kinematic fleets stepped together by batched numpy/numba."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import logger, spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gcm_env.dynamics.base import check_action
from gcm_env.dynamics.kinematic3d import BatchedKinematic3D
from gcm_env.envs.common import (
    ScenarioLike,
    check_start_noise,
    make_renderer,
    make_world_task,
    resolve_scenario,
    resolve_task_config,
)
from gcm_env.task import TaskConfig, sample_start

__all__ = ["GCMVectorEnv"]


class GCMVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~gcm_env.envs.gym_env.GCMEnv` (``kinematic3d``) in one
    batched simulation.

    Sub-env ``i`` behaves exactly as a ``GCMEnv`` made with the same arguments, reset with seed
    ``seed + i`` and stepped with ``actions[i]``: the same observations, rewards,
    terminations and infos (tests hold them equal). Made by
    ``gymnasium.make_vec("gcm_env/Academic-v0", num_envs=1024)`` (``vector_entry_point``) or
    directly.

    ## Spaces

    ``single_action_space = Box(-1, 1, (4N,), float32)`` and ``single_observation_space =
    Box(-1, 1, (obs_dim,), float32)`` as in ``GCMEnv``; ``action_space`` and
    ``observation_space`` add a leading axis of ``num_envs``. Actions of shape
    ``(num_envs, N, 4)`` are accepted too; NaN, inf or a wrong shape raise ``ValueError``.

    ## Autoreset

    ``metadata["autoreset_mode"] = AutoresetMode.NEXT_STEP`` (Gymnasium's default): the step
    after a sub-env terminates or truncates resets it, ignores its action and returns its first
    observation with reward 0 and ``terminated = truncated = False``. A sub-env truncates after
    ``max_episode_steps`` steps (the registry's value under ``make_vec``; None: never).

    ## Info

    Gymnasium's vector convention, every key with its ``"_key"`` mask (all true): ``lambda2``
    (B,), ``cost`` (B,), ``adjacency`` (B, N, N), ``alpha`` (B, N), ``min_clearance`` (B,),
    ``goal_distance`` (B,), ``is_success`` (B,) and ``termination_cause`` (B,) str.

    ## Arguments

    ``num_envs``; ``scenario``, ``dt``, ``v_max``, ``yaw_rate_max``, ``dynamics_kwargs``,
    ``task_config``, ``start_noise``, ``render_mode`` (``"rgb_array"``: a frame of sub-env 0)
    and ``render_size`` as in ``GCMEnv``; ``dynamics`` must be ``"kinematic3d"`` (use
    ``vectorization_mode="sync"`` for the planar envs); ``max_episode_steps``.

    ## Version history

    * v0: initial release.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenario: ScenarioLike = "academic",
        *,
        dynamics: str = "kinematic3d",
        dt: float = 0.1,
        v_max: float = 1.0,
        yaw_rate_max: float = 1.0,
        dynamics_kwargs: Mapping[str, Any] | None = None,
        task_config: TaskConfig | Mapping[str, Any] | None = None,
        start_noise: float = 0.0,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 480),
    ) -> None:
        if dynamics != "kinematic3d":
            raise ValueError(
                f"the native vector env steps dynamics='kinematic3d' only, got {dynamics!r}; "
                "use gymnasium.make_vec(..., vectorization_mode='sync') for the others"
            )
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        if max_episode_steps is not None and int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps must be >= 1 or None, got {max_episode_steps!r}")
        self.start_noise = check_start_noise(start_noise)
        self.num_envs = b = int(num_envs)
        self.scenario = resolve_scenario(scenario)
        self.task_config = resolve_task_config(task_config)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        n = self.scenario.n_robots
        self.dynamics = BatchedKinematic3D(
            b, n, dt=dt, v_max=v_max, yaw_rate_max=yaw_rate_max, **dict(dynamics_kwargs or {})
        )
        self.world, self.task = make_world_task(
            self.scenario, self.dynamics, self.task_config, v_max
        )
        self.metadata = {**self.metadata, "render_fps": round(1.0 / float(dt))}
        self._action_shape = (b, n, self.dynamics.action_dim)
        self.single_action_space = spaces.Box(
            -1.0, 1.0, (n * self.dynamics.action_dim,), dtype=np.float32
        )
        self.action_space = batch_space(self.single_action_space, b)
        self.single_observation_space = spaces.Box(
            -1.0, 1.0, (self.task.obs_dim,), dtype=np.float32
        )
        self.observation_space = batch_space(self.single_observation_space, b)
        self._rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(b)]
        self._steps = np.zeros(b, dtype=np.int64)
        self._done = np.zeros(b, dtype=bool)
        self._goal_distance = np.zeros(b)
        self._state = None
        self._renderer = None

    # ------------------------------------------------------------------ helpers

    def _start_configs(self, mask: np.ndarray) -> np.ndarray:
        """(B, N, 4) start configurations; rows where ``mask`` is set are freshly drawn."""
        q0 = np.broadcast_to(self.scenario.start, self.dynamics.q.shape).copy()
        if self.start_noise > 0:
            for i in np.flatnonzero(mask):
                q0[i] = sample_start(
                    self.scenario.start, self.start_noise, self._rngs[i], self.world.is_admissible
                )
        return q0

    def _infos(self, state, out=None) -> dict[str, Any]:
        info = self.task.info(state, out)
        ones = np.ones(self.num_envs, dtype=bool)
        result: dict[str, Any] = {}
        for k, v in info.items():
            result[k] = v
            result["_" + k] = ones
        return result

    # ------------------------------------------------------------------ API

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-env (or those in ``options["reset_mask"]``, a (B,) bool array).

        Args:
            seed: None, an int (sub-env i gets ``seed + i``) or one seed per sub-env.
            options: ``{"reset_mask": mask}`` (optional).
        """
        b = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * b
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(b)]
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        else:
            seeds = list(seed)
            if len(seeds) != b:
                raise ValueError(f"seed has {len(seeds)} entries, expected num_envs={b}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            logger.warn(f"ignoring unknown reset options {sorted(options)}")
        if mask is None:
            mask = np.ones(b, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (b,) or mask.dtype != np.bool_:
                raise ValueError(f"reset_mask must be a ({b},) bool array, got {mask!r}")
        for i in np.flatnonzero(mask):
            if seeds[i] is not None:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
        self.dynamics.reset(self._start_configs(mask), mask=mask)
        state = self.world.measure()
        self._state = state
        self._goal_distance[mask] = self.task.goal_distance(state)[mask]
        self._steps[mask] = 0
        self._done[mask] = False
        return self.task.observe(state), self._infos(state)

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        a = np.asarray(actions, dtype=np.float64)
        if a.shape == self.action_space.shape:
            a = a.reshape(self._action_shape)
        elif a.shape != self._action_shape:
            raise ValueError(
                f"actions have shape {a.shape}, expected {self.action_space.shape} or "
                f"{self._action_shape}"
            )
        a = check_action(a, self._action_shape, clip=False)  # the kernels clip
        # 1. step every fleet, then put the ones that finished last step back at a start.
        self.dynamics.step(a)
        resetting = self._done
        any_reset = bool(resetting.any())
        if any_reset:
            self.dynamics.reset(self._start_configs(resetting), mask=resetting)
        # 2. measure once for all fleets and score the step.
        state = self.world.measure()
        self._state = state
        out = self.task.outcome(state, a, self._goal_distance)
        self._steps += 1
        terminated = out.terminated.copy()
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self.max_episode_steps is not None:
            truncated = ~terminated & (self._steps >= self.max_episode_steps)
        reward = out.reward
        self._goal_distance = out.goal_distance
        # 3. the autoreset fleets report their first observation, reward 0, not done.
        if any_reset:
            reward[resetting] = 0.0
            terminated[resetting] = False
            truncated[resetting] = False
            out.terminated[resetting] = False
            out.success[resetting] = False
            out.cause[resetting] = 0
            self._steps[resetting] = 0
        self._done = terminated | truncated
        return self.task.observe(state), reward, terminated, truncated, self._infos(state, out)

    def render(self) -> tuple[np.ndarray, ...] | None:
        """A frame of sub-env 0 (``rgb_array``), as a 1-tuple."""
        if self.render_mode is None:
            logger.warn("render() called without render_mode='rgb_array'")
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            self._renderer = make_renderer(self.scenario, self.render_size, "rgb_array", 0.0)
        frame = self._renderer.render(self._state.q[0], self._state.adjacency[0], mode="rgb_array")
        return (frame,)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
