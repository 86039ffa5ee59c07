"""Native Gymnasium vector env: B fleets measured and scored together by batched numpy/numba."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import logger, spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gcm_env.dynamics.base import check_action, real_array
from gcm_env.envs.fleet_sim import make_dynamics, make_world_task
from gcm_env.envs.rendering import make_renderer
from gcm_env.envs.settings import EnvSettings, ScenarioLike, check_render_mode, resolve_scenario
from gcm_env.envs.starts import check_reset_options, check_start, draw_start
from gcm_env.task import sample_starts

__all__ = ["GCMVectorEnv"]


def _replace_rows(state, fresh, mask: np.ndarray) -> None:
    """Write the rows of ``fresh`` (a state of ``mask.sum()`` fleets) into ``state``'s masked
    rows, field by field."""
    for name, value in vars(state).items():
        new = getattr(fresh, name)
        if value is not None and new is not None:
            value[mask] = new


def _copy_state(state):
    """A copy of ``state`` whose arrays are its own."""
    out = copy.copy(state)
    for name, value in vars(state).items():
        if isinstance(value, np.ndarray):
            setattr(out, name, value.copy())
    return out


class GCMVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~gcm_env.envs.gym_env.GCMEnv` in one batched simulation
    (``kinematic3d`` fleets integrate in one compiled loop; ``planar`` fleets step their own
    pymunk spaces in turn, :class:`~gcm_env.dynamics.planar.BatchedPlanar`; the world and the
    task run once for the batch either way).

    Sub-env ``i`` behaves exactly as a ``GCMEnv`` made with the same arguments, reset with seed
    ``seed + i`` and stepped with ``actions[i]``: the same observations, rewards,
    terminations and infos (tests hold them equal). Made by
    ``gymnasium.make_vec("gcm_env/Academic-v0", num_envs=1024)`` (``vector_entry_point``) or
    directly.

    ## Spaces

    ``single_action_space = Box(-1, 1, (N * action_dim,), float32)`` and
    ``single_observation_space = Box(-1, 1, (obs_dim,), float32)`` as in ``GCMEnv``;
    ``action_space`` and ``observation_space`` add a leading axis of ``num_envs``. Actions of shape
    ``(num_envs, N, action_dim)`` are accepted too; NaN, inf or a wrong shape raise ``ValueError``.

    ## Autoreset

    ``autoreset_mode="next_step"`` (default, Gymnasium's): the step after a sub-env terminates
    or truncates resets it, ignores its action and returns its first observation with reward 0
    and ``terminated = truncated = False``. ``autoreset_mode="same_step"``: the step that ends an
    episode resets the sub-env at once and returns the new episode's first observation, with
    that step's reward, flags and infos; the last observation is in ``info["final_obs"]``
    (B, obs_dim), masked by ``info["_final_obs"]`` (what SB3's ``VecEnv`` needs, see
    :mod:`gcm_env.envs.sb3_vec_env`). A sub-env truncates after ``max_episode_steps`` steps
    (the registry's value under ``make_vec``; None: never).

    ## Starts

    ``reset(options={"start": q0})``: ``q0`` (N, 4) for every reset sub-env or (B, N, 4); an
    invalid one raises ``ValueError`` naming the requirement that fails. Autoresets use the
    scenario's start or the ``curriculum`` (as in ``GCMEnv``), plus ``start_noise``.

    ## Info

    Gymnasium's vector convention, every key with its ``"_key"`` mask (all true): ``lambda2``
    (B,), ``cost`` (B,), ``adjacency`` (B, N, N), ``alpha`` (B, N), ``min_clearance`` (B,),
    ``goal_distance`` (B,), ``is_success`` (B,) and ``termination_cause`` (B,) str.

    ## Arguments

    ``num_envs``; ``scenario``, ``dt``, ``v_max``, ``yaw_rate_max``, ``dynamics_kwargs``,
    ``task_config``, ``world_config``, ``task_version``, ``horizon`` (v1:
    ``max_episode_steps`` unless given), ``curriculum``, ``start_noise``, ``render_mode``
    (``"rgb_array"``: a frame of sub-env 0) and ``render_size`` as in ``GCMEnv`` (the fields
    of :class:`~gcm_env.envs.settings.EnvSettings`, kept as ``env.settings``; or ``settings=``
    one alone); ``max_episode_steps`` (``EnvSettings.max_episode_steps``); ``autoreset_mode``;
    ``threads`` (default True): on a machine with more than one core, measure batches of at
    least 256 robots on two threads, the obstacle queries beside the GCM model (identical
    results; :meth:`~gcm_env.world.World.use_threads`).
    ``dynamics`` and ``drive`` as in ``GCMEnv``. Not for generated scenarios
    (``RandomForest``): each fleet would have its own obstacle field and the batched GCM kernel
    evaluates every fleet against one field, so a batch would be ``B`` separate evaluations; use
    ``gymnasium.make_vec(..., vectorization_mode="sync")`` or SB3's ``SubprocVecEnv`` there.

    ## Version history

    * v1: ``task_version=1`` (the ``-v1`` ids' learnable task); ``autoreset_mode="same_step"``,
      the ``start`` option, the curriculum and the planar dynamics (on every version).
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
        scenario: ScenarioLike | None = None,
        *,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        threads: bool = True,
        settings: EnvSettings | None = None,
        **kwargs: Any,
    ) -> None:
        if scenario is not None:
            kwargs["scenario"] = scenario
        self.settings = s = EnvSettings.of(settings, kwargs, "GCMVectorEnv")
        if s.scenario_generator is not None:
            raise ValueError(
                "GCMVectorEnv evaluates every fleet against one obstacle field, so it takes no "
                "scenario_generator; use gymnasium.make_vec(..., vectorization_mode='sync')"
            )
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs!r}")
        check_render_mode(s.render_mode, self.metadata["render_modes"])
        modes = {
            "next_step": AutoresetMode.NEXT_STEP,
            "same_step": AutoresetMode.SAME_STEP,
            AutoresetMode.NEXT_STEP: AutoresetMode.NEXT_STEP,
            AutoresetMode.SAME_STEP: AutoresetMode.SAME_STEP,
        }
        mode = modes.get(autoreset_mode)
        if mode is None:
            raise ValueError(
                f"autoreset_mode must be 'next_step' or 'same_step', got {autoreset_mode!r}"
            )
        self.start_noise = s.start_noise
        self.curriculum = s.make_curriculum()
        self.num_envs = b = int(num_envs)
        self.scenario = resolve_scenario(s.scenario)
        self.max_episode_steps = s.max_episode_steps
        self.task_config = s.task_config
        h = self.task_config.horizon
        if h is not None and (self.max_episode_steps is None or self.max_episode_steps > h):
            logger.warn(
                f"max_episode_steps={self.max_episode_steps} exceeds the task's horizon ({h}): "
                "the v1 reward bound assumes episodes of at most horizon steps"
            )
        self.render_mode = s.render_mode
        self.render_size = s.render_size
        n = self.scenario.n_robots
        self.dynamics = make_dynamics(self.scenario, s, num_fleets=b)
        self.planar = s.dynamics == "planar"
        self.world, self.task = make_world_task(self.scenario, self.dynamics, s)
        if threads:
            self.world.use_threads()
        self.metadata = {
            **self.metadata,
            "render_fps": round(1.0 / s.dt),
            "autoreset_mode": mode,
        }
        self.autoreset_mode = mode
        self._action_shape = (b, n, int(self.dynamics.action_dim))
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
        self._track = None
        self._state = None
        self._renderer = None

    # ------------------------------------------------------------------ helpers

    def _start_configs(self, mask: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
        """(B, N, 4) start configurations; rows where ``mask`` is set are freshly drawn (from
        ``start`` (B, N, 4) if given), each from its own generator as the single env draws
        (:func:`~gcm_env.envs.starts.draw_start`), the noise rounds checked in one batch."""
        q0 = np.array(self.dynamics.q)
        rows = np.flatnonzero(mask)
        if len(rows) == 0:
            return q0
        nominal = np.stack(
            [
                draw_start(
                    self.world,
                    self._rngs[i],
                    start=None if start is None else start[i],
                    curriculum=self.curriculum,
                    goal_tolerance=self.task.config.goal_tolerance,
                )
                for i in rows
            ]
        )
        q0[rows] = sample_starts(
            nominal,
            self.start_noise,
            [self._rngs[i] for i in rows],
            self.world.model.is_valid,
            planar=self.planar,
        )
        return q0

    def _check_starts(self, start: Any) -> np.ndarray:
        """The ``"start"`` option as (B, N, 4), each row checked (``ValueError`` naming the
        requirement and the sub-env)."""
        q = np.asarray(start, dtype=np.float64)
        n = self.scenario.n_robots
        if q.shape == (n, 4):
            q = np.broadcast_to(q, (self.num_envs, n, 4))
        elif q.shape != (self.num_envs, n, 4):
            raise ValueError(
                f"reset option 'start' has shape {q.shape}, expected {(n, 4)} or "
                f"{(self.num_envs, n, 4)}"
            )
        for i in range(self.num_envs):
            try:
                check_start(q[i], self.world)
            except ValueError as e:
                raise ValueError(f"sub-env {i}: {e}") from None
        return q

    def set_curriculum_difficulty(self, difficulty: float) -> None:
        """Raise (or lower) the start curriculum's knob, in [0, 1]; from the next resets."""
        if self.curriculum is None:
            raise ValueError("this env has no start curriculum; make it with curriculum={...}")
        self.curriculum.set_difficulty(difficulty)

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
            options: ``{"reset_mask": mask}`` (optional) and ``{"start": q0}`` (N, 4) or
                (B, N, 4) (optional; checked, see the class docstring).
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
        options = check_reset_options(options, ("reset_mask", "start"))
        mask = options.get("reset_mask")
        start = options.get("start")
        if start is not None:
            start = self._check_starts(start)
        if mask is None:
            mask = np.ones(b, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (b,) or mask.dtype != np.bool_:
                raise ValueError(f"reset_mask must be a ({b},) bool array, got {mask!r}")
        for i in np.flatnonzero(mask):
            if seeds[i] is not None:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
        self.dynamics.reset(self._start_configs(mask, start), mask=mask)
        if self._state is None or mask.all():
            state = self.world.measure()
        else:
            # Only the reset fleets are measured again (TorchRL's collectors reset a few fleets
            # at almost every step); the others keep the state of their last step, copied so
            # that what an earlier call returned is not overwritten.
            state = _copy_state(self._state)
            _replace_rows(state, self.world.measure(self.dynamics.q[mask]), mask)
        self._state = state
        self._track = self.task.begin(state, self._track, None if self._track is None else mask)
        self._steps[mask] = 0
        self._done[mask] = False
        return self.task.observe(state, self._track.connected), self._infos(state)

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        a = real_array(actions, "actions")
        if a.shape == self.action_space.shape:
            a = a.reshape(self._action_shape)
        elif a.shape != self._action_shape:
            raise ValueError(
                f"actions have shape {a.shape}, expected {self.action_space.shape} or "
                f"{self._action_shape}"
            )
        a = check_action(a, self._action_shape, clip=False)  # the kernels clip
        if self._track is None:
            raise RuntimeError("call reset() before step()")
        if self.autoreset_mode is AutoresetMode.SAME_STEP:
            return self._step_same(a)
        # 1. step every fleet, then put the ones that finished last step back at a start.
        self.dynamics.step(a)
        resetting = self._done
        any_reset = bool(resetting.any())
        if any_reset:
            self.dynamics.reset(self._start_configs(resetting), mask=resetting)
        # 2. measure once for all fleets and score the step.
        state = self.world.measure()
        self._state = state
        if any_reset:
            self.task.begin(state, self._track, resetting)
        out = self.task.outcome(state, a, self._track)
        self._steps += 1
        terminated = out.terminated.copy()
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self.max_episode_steps is not None:
            truncated = ~terminated & (self._steps >= self.max_episode_steps)
        reward = out.reward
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
        obs = self.task.observe(state, self._track.connected)
        return obs, reward, terminated, truncated, self._infos(state, out)

    def _step_same(self, a: np.ndarray):
        """One step with same-step autoreset (see the class docstring)."""
        self.dynamics.step(a)
        state = self.world.measure()
        out = self.task.outcome(state, a, self._track)
        self._steps += 1
        terminated = out.terminated.copy()
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self.max_episode_steps is not None:
            truncated = ~terminated & (self._steps >= self.max_episode_steps)
        obs = self.task.observe(state, self._track.connected)
        infos = self._infos(state, out)
        done = terminated | truncated
        if done.any():
            # Only the finished fleets are placed and measured again; the others keep theirs.
            # The infos stay those of the step (copied: the state's rows are overwritten).
            infos = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in infos.items()}
            infos["final_obs"] = obs.copy()
            infos["_final_obs"] = done.copy()
            self.dynamics.reset(self._start_configs(done), mask=done)
            fresh = self.world.measure(self.dynamics.q[done])
            _replace_rows(state, fresh, done)
            self.task.begin(state, self._track, done)
            obs[done] = self.task.observe(fresh, self._track.connected[done])
            self._steps[done] = 0
        self._state = state
        return obs, out.reward, terminated, truncated, infos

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
