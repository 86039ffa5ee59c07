"""PettingZoo adapter: one agent per robot, decentralised observations, a shared team reward.

This module follows PettingZoo's environment-module convention, so it can be used like
``pettingzoo.mpe.simple_spread_v3``: :func:`parallel_env` makes the ``ParallelEnv``,
:func:`env` the AEC env (through ``parallel_to_aec``) and :func:`raw_env` is an alias of
:func:`parallel_env`. ``gcm_env.parallel_env(...)`` and ``gcm_env.env(...)`` are the same.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from gymnasium import logger, spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from gcm_env.dynamics.base import real_array
from gcm_env.envs.fleet_sim import FleetSim, first_sim, redraw_sim
from gcm_env.envs.rendering import make_renderer
from gcm_env.envs.settings import EnvSettings, ScenarioLike, check_render_mode
from gcm_env.envs.starts import pop_start_option

__all__ = ["GCMParallelEnv", "env", "parallel_env", "raw_env"]


class GCMParallelEnv(ParallelEnv):
    """The GCM formation task as a PettingZoo ``ParallelEnv``: agent ``"robot_i"`` is robot i.

    The world, reward and termination are those of :class:`~gcm_env.envs.gym_env.GCMEnv`
    (see its docstring and :mod:`gcm_env.task`); only the interface differs.

    ## Agents, actions

    ``possible_agents = ["robot_0", ..., "robot_{N-1}"]``. Each agent's action space is
    ``Box(-1, 1, (action_dim,), float32)``: ``(vx, vy, vz, yaw_rate)`` for ``kinematic3d``,
    ``(vx, vy, yaw_rate)`` or ``(v, yaw_rate)`` for ``planar`` (holonomic / diff drive). Every
    live agent must act at every step; a missing agent, NaN, inf or a wrong shape raise
    ``ValueError``.

    ## Observations

    Each agent sees ``Box(-1, 1, (agent_obs_dim,), float32)``, ``agent_obs_dim = 13 + R +
    5 (N - 1)`` (42 for 4 robots and R = 14 rays):

    | slice | length | content |
    |---|---|---|
    | goal_offset | 3 | ``(goal_i - p_i) / extent`` |
    | position | 3 | ``2 (p_i - bounds.min) / extent - 1`` |
    | velocity | 3 | ``v_i / v_max`` |
    | yaw_sin_cos | 2 | ``sin(yaw_i), cos(yaw_i)`` |
    | rays | R | its range readings ``/ ray_range`` |
    | alpha | 1 | its own hard-requirement weight ``alpha_i`` |
    | lambda2 | 1 | the team's ``lambda2 / N`` |
    | neighbours | 5(N-1) | per other robot j: ``(p_j - p_i) / D`` (3), ``A_ij`` (1), mask (1) |

    ``task_config={"local_only": True}`` drops the ``lambda2`` entry, and
    ``task_config={"near_goal_range": r}`` (m) adds ``near_goal`` before the neighbours: the
    goal offset ``/ r``, clipped, which still reads the last metre to the goal;
    ``task_config={"cost_feature": True}`` adds ``gcm_cost``, ``c(lambda2) / c_max``, after it;
    ``task_config={"gradient_feature": True}`` adds ``lambda2_grad``, the robot's own
    ``d lambda2 / d p_i`` scaled and clipped to the unit ball, last
    (:class:`~gcm_env.task.TaskConfig`).

    Neighbour slots follow the robot index order (robot i's own slot left out); a robot farther
    than the neighbour range ``D`` (the scenario's communication range) fills its slot with
    zeros, mask 0.

    ``state()`` returns the centralised observation of ``GCMEnv`` (``state_space``), for
    centralised critics.

    ## Rewards, episode end

    The team reward of ``GCMEnv`` is given to every agent (the GCM cost, the progress and the
    success are team quantities; the action penalty is the fleet's mean). The episode ends
    for all agents together: ``terminations`` on a violation or success (the cause in
    ``infos[agent]["termination_cause"]``), ``truncations`` after ``max_cycles`` steps. Each
    agent's info is the team info of ``GCMEnv`` plus ``"robot_alpha"``, its own ``alpha_i``.

    ## Arguments

    ``scenario``, ``dynamics``, ``drive``, ``dt``, ``v_max``, ``yaw_rate_max``,
    ``dynamics_kwargs``, ``task_config``, ``world_config``, ``start_noise``,
    ``scenario_generator``, ``generator_kwargs``, ``render_mode``, ``render_size`` as in
    ``GCMEnv`` (the fields of :class:`~gcm_env.envs.settings.EnvSettings`, kept as
    ``env.settings``; or ``settings=`` one alone); ``max_cycles``: steps before truncation
    (PettingZoo's name for ``EnvSettings.max_episode_steps``; default: the episode length of
    ``gcm_env/GCM-v0`` or ``-v1``, 1000 or 2000, as ``pettingzoo.make`` passes each id's own;
    also the v1 horizon unless ``horizon`` is given). ``task_version``, ``horizon`` and
    ``curriculum`` as in ``GCMEnv``: an invalid ``start`` reset option raises ``ValueError``
    naming the requirement that fails.

    Also registered in PettingZoo's registry under the Gymnasium ids:
    ``pettingzoo.make("parallel", "gcm_env/Academic-v0")`` (after ``import gcm_env``).

    ## Version history

    * v1: the learnable task of ``GCMEnv`` v1 (``task_version=1``; the ``-v1`` ids).
    * v0: initial release (``metadata["name"] = "gcm_fleet_v0"``).
    """

    metadata = {
        "render_modes": ["human", "rgb_array"],
        "name": "gcm_fleet_v0",
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(
        self,
        scenario: ScenarioLike | None = None,
        *,
        max_cycles: int | None = None,
        settings: EnvSettings | None = None,
        **kwargs: Any,
    ) -> None:
        if scenario is not None:
            kwargs["scenario"] = scenario
        if max_cycles is not None:
            kwargs["max_episode_steps"] = max_cycles
        s = EnvSettings.of(settings, kwargs, "GCMParallelEnv")
        if s.max_episode_steps is None:  # truncation needs a length: the table's
            s = replace(s, max_episode_steps=s.episode_steps())
        self.settings = s
        check_render_mode(s.render_mode, self.metadata["render_modes"])
        self.start_noise = s.start_noise
        self.curriculum = s.make_curriculum()
        self._sim = first_sim(s)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / s.dt)}
        self.max_cycles = s.max_episode_steps
        self.render_mode = s.render_mode
        self.render_size = s.render_size
        n = self._sim.n_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        task = self._sim.task
        self._obs_space = spaces.Box(-1.0, 1.0, (task.agent_obs_dim,), dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (self._sim.action_dim,), dtype=np.float32)
        self.state_space = spaces.Box(-1.0, 1.0, (task.obs_dim,), dtype=np.float32)
        self._np_random, _ = seeding.np_random(None)
        self._steps = 0
        self._renderer = None

    # ------------------------------------------------------------------ spaces

    @functools.cache  # noqa: B019 - one space object per agent, as PettingZoo asks
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._act_space

    def _check_agent(self, agent: str) -> None:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")

    @property
    def sim(self) -> FleetSim:
        """The fleet simulation (dynamics, world, task) behind the env."""
        return self._sim

    def set_curriculum_difficulty(self, difficulty: float) -> None:
        """Raise (or lower) the start curriculum's knob, in [0, 1]; from the next reset."""
        if self.curriculum is None:
            raise ValueError("this env has no start curriculum; make it with curriculum={...}")
        self.curriculum.set_difficulty(difficulty)

    # ------------------------------------------------------------------ API

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
        start = pop_start_option(options, logger.warn, strict=False)  # PettingZoo's API test
        if self.settings.scenario_generator is not None:
            self._sim = redraw_sim(self._sim, self.settings, self._np_random)
            if self._renderer is not None:
                self._renderer.set_scenario(self._sim.scenario)
        state = self._sim.reset(
            self._np_random, start_noise=self.start_noise, start=start, curriculum=self.curriculum
        )
        self.agents = list(self.possible_agents)
        self._steps = 0
        obs = self._sim.task.observe_agents(state, self._sim.track.connected)
        team = self._sim.task.info(state)
        if self.render_mode == "human":
            self.render()
        return self._per_agent(obs), self._infos(team, state.alpha)

    def step(self, actions: Mapping[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset()")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions missing for agents {missing}")
        extra = [a for a in actions if a not in self._index]
        if extra:
            raise ValueError(f"actions for unknown agents {extra}")
        sim = self._sim
        a = np.empty((sim.n_robots, sim.action_dim))
        for agent in self.possible_agents:
            act = real_array(actions[agent], f"action of {agent}")
            if act.shape != (sim.action_dim,):
                raise ValueError(
                    f"action of {agent} has shape {act.shape}, expected ({sim.action_dim},)"
                )
            a[self._index[agent]] = act
        state, out = sim.step(a)
        self._steps += 1
        terminated = bool(out.terminated)
        truncated = not terminated and self._steps >= self.max_cycles
        reward = float(out.reward)
        obs = self._per_agent(sim.task.observe_agents(state, sim.track.connected))
        infos = self._infos(sim.task.info(state, out), state.alpha)
        agents = self.agents
        rewards = dict.fromkeys(agents, reward)
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The centralised observation (``state_space``) of the current step."""
        if self._sim.state is None:
            raise RuntimeError("call reset() before state()")
        sim = self._sim  # reset() sets the state and its episode track together
        return sim.task.observe(sim.state, sim.track.connected)

    def _per_agent(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {a: obs[i] for i, a in enumerate(self.possible_agents) if a in self.agents}

    def _infos(self, team: dict[str, Any], alpha: np.ndarray) -> dict[str, dict]:
        return {
            a: {**team, "robot_alpha": float(alpha[i])}
            for i, a in enumerate(self.possible_agents)
            if a in self.agents
        }

    def render(self) -> np.ndarray | None:
        """Draw the fleet (``rgb_array``: an (H, W, 3) uint8 frame; ``human``: a window)."""
        if self.render_mode is None:
            logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        state = self._sim.state
        if state is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            self._renderer = make_renderer(
                self._sim.scenario, self.render_size, self.render_mode, self.metadata["render_fps"]
            )
        title = f"{self._sim.scenario.name}  step {self._steps}"
        return self._renderer.render(state.q, state.adjacency, mode=self.render_mode, title=title)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def parallel_env(**kwargs: Any) -> GCMParallelEnv:
    """The PettingZoo ``ParallelEnv`` (arguments of :class:`GCMParallelEnv`)."""
    return GCMParallelEnv(**kwargs)


#: PettingZoo modules name the unwrapped parallel env ``raw_env``.
raw_env = parallel_env


def env(**kwargs: Any):
    """The PettingZoo AEC env: :class:`GCMParallelEnv` through ``parallel_to_aec``."""
    return parallel_to_aec(GCMParallelEnv(**kwargs))
