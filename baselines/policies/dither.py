"""A random push for robots that have stalled (``gcm evaluate POLICY --dither``).

A deterministic reactive policy, learned or not, has fixed points away from the goal: a fleet
in a line across the way between trunks, where the goal pull balances the ascent of
``lambda2`` and the trees' repulsion, stands still until the time limit (the graph students'
main failure at 3 robots, and their teachers'). Random motion is the classic way out of a
potential field's local minima (the Randomized Path Planner, Barraquand and Latombe, IJRR
1991). :class:`StallDither` wraps any policy of the :mod:`baselines.data.evaluate` protocol
and adds Gaussian noise to the command of each robot that has stalled:

* robot i has stalled when its own distance to its goal position fell by less than
  ``distance`` over the last ``window`` steps, and it is farther than the task's
  ``goal_tolerance`` from that position (a robot that has arrived waits for the others);
* a stalled robot's command gets ``N(0, s^2)`` per component, then is clipped to the env's
  action box. ``s = sigma * min(1 + k / window, growth)``, with k the steps the robot has
  already been stalled in a row, grows up to ``growth`` times ``sigma`` (``growth=1``: a
  constant ``sigma``), so a deep minimum gets ever larger pushes, as the Randomized Path
  Planner's random walks lengthen. The others' commands pass unchanged, so a policy that is
  making progress acts exactly as without the wrapper.

Each robot needs only its own position and goal, so the wrapper is as decentralised as the
policy it wraps. The noise comes from the episode's seed (the same seed, the same episode).
Behind a :class:`~baselines.policies.shield.Shield` (``Shield(StallDither(policy))``) the
shield checks the pushed command like any other, so the push never breaks a requirement; the
rows count the steps with a push (``dither_steps``) beside the shield's interventions.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

__all__ = ["StallDither"]

#: Mixed into the episode seed, so the pushes do not repeat another seeded stream.
_SALT = 0x5D17


class StallDither:
    """``policy`` plus Gaussian noise on the commands of the robots that have stalled.

    Args:
        policy: any object with ``reset(env, seed)`` and ``act(obs) -> action``.
        sigma: the noise's standard deviation, in action units (the v1 commands lie in [-1, 1]).
        window: steps over which a robot's progress is measured.
        distance: a robot whose goal distance fell by less than this (m) over ``window`` steps
            has stalled.
        growth: the most the standard deviation grows over a run of stalled steps (it is
            ``sigma * (1 + k / window)`` after k of them, at most ``growth * sigma``); 1: none.

    Attributes:
        dither_steps: steps of the current episode in which some robot got a push.
        steps: steps of the current episode.
    """

    def __init__(
        self,
        policy: Any,
        *,
        sigma: float = 0.2,
        window: int = 100,
        distance: float = 0.3,
        growth: float = 1.0,
    ) -> None:
        for key, value, ok, rule in (
            ("sigma", sigma, np.isfinite(sigma) and sigma > 0, "finite and > 0"),
            ("window", window, int(window) == window and window >= 1, "an integer >= 1"),
            ("distance", distance, np.isfinite(distance) and distance >= 0, "finite and >= 0"),
            ("growth", growth, np.isfinite(growth) and growth >= 1, "finite and >= 1"),
        ):
            if not ok:
                raise ValueError(f"StallDither: {key} must be {rule}, got {value!r}")
        self.policy = policy
        self.sigma, self.window, self.distance = float(sigma), int(window), float(distance)
        self.growth = float(growth)
        inner = getattr(policy, "name", type(policy).__name__)
        self.name = f"{inner} + {self.label}"
        self.dither_steps = 0
        self.steps = 0

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Reset the policy, then the robots' progress memory and the noise stream."""
        self.policy.reset(env, seed)
        self._sim = sim = env.unwrapped.sim
        self._goal = np.asarray(sim.scenario.goal, dtype=np.float64)[:, :3]
        self._tolerance = float(sim.task.config.goal_tolerance)
        n = self._goal.shape[0]
        space = env.action_space
        self._low = np.asarray(space.low, dtype=np.float64).reshape(n, -1)
        self._high = np.asarray(space.high, dtype=np.float64).reshape(n, -1)
        self._distances: deque[np.ndarray] = deque(maxlen=self.window + 1)
        self._rng = np.random.default_rng([0 if seed is None else int(seed), _SALT])
        self._run = np.zeros(n)  # each robot's consecutive stalled steps
        self.dither_steps = 0
        self.steps = 0

    def stalled(self) -> np.ndarray:
        """(N,) bool: the robots that have stalled at the current state (records the state)."""
        q = np.asarray(self._sim.state.q, dtype=np.float64)
        d = np.linalg.norm(q[:, :3] - self._goal, axis=1)
        self._distances.append(d)
        if len(self._distances) <= self.window:
            stalled = np.zeros(d.shape, dtype=bool)
        else:
            stalled = (self._distances[0] - d < self.distance) & (d > self._tolerance)
        self._run = np.where(stalled, self._run + 1, 0)
        return stalled

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The policy's action, with a push on each stalled robot's command."""
        action = self.policy.act(obs)
        self.steps += 1
        stalled = self.stalled()
        if not stalled.any():
            return action
        self.dither_steps += 1
        command = np.array(action, dtype=np.float64).reshape(stalled.size, -1)
        grown = np.minimum(1.0 + (self._run[stalled] - 1) / self.window, self.growth)
        scale = (self.sigma * grown)[:, None]  # sigma itself on a run's first step
        command[stalled] += self._rng.normal(0.0, 1.0, command[stalled].shape) * scale
        np.clip(command, self._low, self._high, out=command)
        return command.astype(np.float32).reshape(np.shape(action))

    @property
    def label(self) -> str:
        """``dither(sigma)``, or ``dither(sigma, growth x)`` when the push grows."""
        grows = f", growth {self.growth:g}" if self.growth != 1 else ""
        return f"dither({self.sigma:g}{grows})"
