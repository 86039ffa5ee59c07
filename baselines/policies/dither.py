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
  making progress acts exactly as without the wrapper;
* with ``hold`` H > 1, a robot keeps each draw for H steps: a push in one direction moves it a
  random walk's step away, where a fresh draw every step mostly shakes it in place (the
  bounded acceleration averages it out);
* with ``withdraw``, the wrapper offers the action before its push as ``fallback``: a shield
  that refuses the pushed action takes the policy's own where that is safe, and its filter's
  choice only where neither is, so a push never makes the shield replace a safe action.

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
        hold: steps a robot keeps one draw of its push (its direction and size in units of the
            standard deviation) before the next; 1: a new draw every step. A held push moves a
            robot along a random walk's step instead of shaking it in place, as the Randomized
            Path Planner's random walks do.
        withdraw: offer the action before the push as ``fallback``, so that a
            :class:`~baselines.policies.shield.Shield` that refuses the pushed action takes the
            policy's own one where that is safe, before its filter's choice.

    Attributes:
        dither_steps: steps of the current episode in which some robot got a push.
        steps: steps of the current episode.
        fallback: with ``withdraw``, the policy's action before the push of the last step (None
            when that step had none, and always without ``withdraw``).
    """

    def __init__(
        self,
        policy: Any,
        *,
        sigma: float = 0.2,
        window: int = 100,
        distance: float = 0.3,
        growth: float = 1.0,
        hold: int = 1,
        withdraw: bool = False,
    ) -> None:
        for key, value, ok, rule in (
            ("sigma", sigma, np.isfinite(sigma) and sigma > 0, "finite and > 0"),
            ("window", window, int(window) == window and window >= 1, "an integer >= 1"),
            ("distance", distance, np.isfinite(distance) and distance >= 0, "finite and >= 0"),
            ("growth", growth, np.isfinite(growth) and growth >= 1, "finite and >= 1"),
            ("hold", hold, int(hold) == hold and hold >= 1, "an integer >= 1"),
            ("withdraw", withdraw, isinstance(withdraw, bool), "True or False"),
        ):
            if not ok:
                raise ValueError(f"StallDither: {key} must be {rule}, got {value!r}")
        self.policy = policy
        self.sigma, self.window, self.distance = float(sigma), int(window), float(distance)
        self.growth, self.hold, self.withdraw = float(growth), int(hold), withdraw
        inner = getattr(policy, "name", type(policy).__name__)
        self.name = f"{inner} + {self.label}"
        self.dither_steps = 0
        self.steps = 0
        self.fallback: np.ndarray | None = None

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
        self._run = np.zeros(n, dtype=np.int64)  # each robot's consecutive stalled steps
        self._draw = np.zeros((n, self._low.shape[1]))  # each robot's push, in units of s
        self.dither_steps = 0
        self.steps = 0
        self.fallback = None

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
        self.fallback = None
        stalled = self.stalled()
        if not stalled.any():
            return action
        self.dither_steps += 1
        # a new draw on a run's first step and every `hold` steps after (hold 1: every step)
        redraw = stalled & ((self._run - 1) % self.hold == 0)
        self._draw[redraw] = self._rng.normal(0.0, 1.0, self._draw[redraw].shape)
        command = np.array(action, dtype=np.float64).reshape(stalled.size, -1)
        grown = np.minimum(1.0 + (self._run[stalled] - 1) / self.window, self.growth)
        scale = (self.sigma * grown)[:, None]  # sigma itself on a run's first step
        command[stalled] += self._draw[stalled] * scale
        np.clip(command, self._low, self._high, out=command)
        if self.withdraw:
            self.fallback = action
        return command.astype(np.float32).reshape(np.shape(action))

    @property
    def label(self) -> str:
        """``dither(sigma)``, with ``, growth G``, ``, hold H`` and ``, withdrawn if unsafe``
        where those settings are not the defaults."""
        grows = f", growth {self.growth:g}" if self.growth != 1 else ""
        grows += f", hold {self.hold}" if self.hold != 1 else ""
        grows += ", withdrawn if unsafe" if self.withdraw else ""
        return f"dither({self.sigma:g}{grows})"
