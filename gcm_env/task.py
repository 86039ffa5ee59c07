"""The learning task on a GCM world: observations, reward, termination and info.

Every adapter (the Gymnasium env, the PettingZoo env, the native vector env) uses this one
module, and every function here is batch-first: a :class:`~gcm_env.world.WorldState` whose arrays
lead with a batch shape ``*b`` (``()`` for one fleet, ``(B,)`` for a batch) gives results with
the same leading shape. The per-episode memory of the task (goal distance before the step, the
progress scale, the shaping potential, whether ``lambda2`` has stayed above ``lambda2_min``) is
an :class:`EpisodeTrack` the adapters keep and the task updates.

Reward of one step (all weights in :class:`TaskConfig`; ``H = horizon`` or 1, ``S`` the progress
scale, 1 m or the episode's initial goal distance, ``A = action_dim`` or 1)::

    r = - (w_cost / H) * c(lambda2) / c_max                 # GCM cost, in [-w_cost / H, 0)
        + w_progress * (d_prev - d) / S                     # d: mean robot-to-goal distance, m
        - (w_action / H) * mean_i |a_i|^2 / A               # a_i: robot i's command in [-1, 1]
        + phi(s) - phi(s_prev)                              # bounds-margin shaping, phi <= 0
        + success_bonus * [success] - violation_penalty * [violation]

``phi(s) = -w_margin * mean_i max(0, 1 - b_i / bounds_margin)^2`` with ``b_i`` robot i's distance
to the nearest face of the bounds box: potential-based shaping (Ng et al., ICML 1999), so it pushes
away from the walls before they are hit, sums to ``phi(s_T) - phi(s_0)`` in ``[-w_margin,
w_margin]`` over any episode and leaves the optimal policies unchanged.

**Reward bound** (v1 configuration :meth:`TaskConfig.v1`: progress scaled by the initial goal
distance ``S = max(d_0, goal_tolerance)``, living terms divided by ``H``, episodes of at most ``H``
steps). Over one episode the progress sums to at most ``w_progress`` and (on success) at least
``-w_progress``, the living terms to ``[-(w_cost + w_action), 0]``, the shaping to ``[-w_margin,
w_margin]``. Hence, whatever the start:

* every successful episode returns more than every unsuccessful one when
  ``success_bonus > 2 w_progress + w_cost + w_action + 2 w_margin``;
* a violation returns less than 0 and less than hovering for the whole horizon (which returns at
  least ``-(w_cost + w_action)``) when ``violation_penalty > w_progress + w_margin + w_cost +
  w_action``: no progress pays for the violation it led to.

:meth:`TaskConfig.reward_bound_holds` checks both; the v1 defaults give 50 > 27.1 and 25 > 16.1.
Both are bounds on the undiscounted return. A learner's discount can reverse the first: at
``gamma = 0.99`` the planner expert's connected Academic episodes (250-350 steps) are worth
4.2-7.7, a split fleet's 100-step ``goal_without_connectivity`` 6.0, so train these
1000-step tasks with ``gamma`` near ``1 - 1/H`` (docs/rl.md: MAPPO solves Academic at 0.999).

An episode terminates on a **violation** of a hard requirement of the GCM model (docs/gcm-model.md,
section 2), as the model itself defines it (:meth:`~gcm_env.connectivity.GCMModel.violations`): a
robot within ``d_m`` of an obstacle (``"obstacle"``), two robots inside each other's alpha
cylinder, i.e. ``dxy <= dxy_min`` and ``|dz| <= dz_min`` (``"robot_collision"``), or a robot out of
the bounds (``"out_of_bounds"``); optionally also when ``lambda2 < lambda2_min``
(``"low_connectivity"``, off by default); and when every robot is within ``goal_tolerance`` of its
goal position (yaw is not scored): ``"success"``, or, with ``success_needs_connectivity`` (v1) and
some earlier step below ``lambda2_min``, ``"goal_without_connectivity"`` (no bonus, no penalty). A
violation takes precedence over the goal in the same step. Truncation is left to the caller's
time limit. ``info["cost"]`` is, with ``safety_cost_info`` (v1), the Safety-Gymnasium constraint
cost of the step: 1.0 when ``lambda2 < lambda2_min``, else 0.0 (the GCM cost is then in
``info["gcm_cost"]``; v0 keeps the GCM cost under ``"cost"``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from gcm_env.scenario import Scenario
from gcm_env.world import WorldConfig, WorldState

__all__ = [
    "CAUSES",
    "NEIGHBOUR_SLOT",
    "OBSERVATION_OPTIONS",
    "VIOLATION_CAUSES",
    "EpisodeTrack",
    "Outcome",
    "Task",
    "TaskConfig",
    "is_violation",
    "observation_options",
    "optional_own_features",
    "sample_start",
    "sample_starts",
]

#: Termination causes by code; code 0 (``""``) means the episode goes on.
CAUSES: tuple[str, ...] = (
    "",
    "obstacle",
    "robot_collision",
    "out_of_bounds",
    "low_connectivity",
    "success",
    "goal_without_connectivity",
)
_SUCCESS = 5
_CAUSE_ARRAY = np.array(CAUSES, dtype=object)

#: The causes an evaluation counts as violations: every termination but success. That takes in
#: ``"goal_without_connectivity"`` (no penalty in the reward, but the fleet lost ``lambda2``);
#: ``""`` is a running episode or, at its end, the time limit.
VIOLATION_CAUSES: tuple[str, ...] = tuple(c for c in CAUSES if c not in ("", "success"))

#: Length of one neighbour slot of the per-robot observation: offset (3), ``A_ij``, mask.
NEIGHBOUR_SLOT = 5


def is_violation(cause: str) -> bool:
    """Whether an episode that ended with ``cause`` (a :data:`CAUSES` entry) is a violation."""
    return cause not in ("", "success")


# ----------------------------------------------------------------------------- kernels
# Compiled loops over the batch (M fleets of N robots): one call per step instead of dozens of
# small numpy operations, which keeps the single env's per-step overhead to microseconds.


@njit(cache=True, inline="always")
def _clean(x):
    """x clipped to [-1, 1]; NaN becomes 0."""
    if x != x:
        return 0.0
    return min(max(x, -1.0), 1.0)


@njit(cache=True)
def _score_kernel(
    q, goal, near_obstacle, in_cylinder, in_bounds, lambda2, cost, action, lo, hi, prm,
    prev_d, scale, phi, connected, reward, cause, terminated, success, goal_distance, low,
):  # fmt: skip
    """Violations, success, goal distance and reward of M fleets (see Task.outcome); updates
    the episode memory prev_d, phi and connected in place.

    prm: (lambda2_min, terminate_on_low_lambda2, goal_tolerance, w_cost / (H c_max),
    w_progress, w_action / (H A), success_bonus, violation_penalty, success_needs_connectivity,
    bounds_margin, w_margin).
    """
    lam_min, low_on, tol = prm[0], prm[1] > 0.5, prm[2]
    need_conn, margin, w_margin = prm[8] > 0.5, prm[9], prm[10]
    m_count, n = q.shape[0], q.shape[1]
    for m in range(m_count):
        obstacle = robot = out = False
        all_in = True
        d_sum = 0.0
        a2 = 0.0
        pen = 0.0
        for i in range(n):
            obstacle |= near_obstacle[m, i]
            robot |= in_cylinder[m, i]
            out |= not in_bounds[m, i]
            dx = q[m, i, 0] - goal[i, 0]
            dy = q[m, i, 1] - goal[i, 1]
            dz = q[m, i, 2] - goal[i, 2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            d_sum += d
            all_in &= d <= tol
            for k in range(action.shape[2]):
                ak = min(max(action[m, i, k], -1.0), 1.0)
                a2 += ak * ak
            if margin > 0.0:
                b = math.inf
                for a in range(3):
                    b = min(b, q[m, i, a] - lo[a], hi[a] - q[m, i, a])
                x = max(0.0, 1.0 - b / margin)
                pen += min(x, 1.0) ** 2
        low[m] = lambda2[m] < lam_min
        connected[m] &= not low[m]
        c = 0
        if obstacle:
            c = 1
        elif robot:
            c = 2
        elif out:
            c = 3
        elif low_on and low[m]:
            c = 4
        elif all_in:
            c = 6 if need_conn and not connected[m] else 5
        cause[m] = c
        terminated[m] = c != 0
        success[m] = c == 5
        goal_distance[m] = d_sum / n
        new_phi = -w_margin * pen / n
        r = (
            -prm[3] * cost[m]
            + prm[4] * (prev_d[m] - goal_distance[m]) / scale[m]
            - prm[5] * a2 / n
            + new_phi
            - phi[m]
        )
        if c == 5:
            r += prm[6]
        elif c != 0 and c != 6:
            r -= prm[7]
        reward[m] = r
        prev_d[m] = goal_distance[m]
        phi[m] = new_phi


@njit(cache=True)
def _own_kernel(q, vel, goal, lo, inv_ext, inv_vmax, rays, inv_range, out, col, near_col,
                inv_near):  # fmt: skip
    """Per-robot features into out[m, i, col:col + 11 + R], and the near-goal offset into
    out[m, i, near_col:near_col + 3] unless near_col < 0 (see Task.observe_agents)."""
    for m in range(q.shape[0]):
        for i in range(q.shape[1]):
            c = col
            for a in range(3):
                out[m, i, c + a] = _clean((goal[i, a] - q[m, i, a]) * inv_ext[a])
                if near_col >= 0:
                    out[m, i, near_col + a] = _clean((goal[i, a] - q[m, i, a]) * inv_near)
                out[m, i, c + 3 + a] = _clean(2.0 * (q[m, i, a] - lo[a]) * inv_ext[a] - 1.0)
                out[m, i, c + 6 + a] = _clean(vel[m, i, a] * inv_vmax)
            out[m, i, c + 9] = math.sin(q[m, i, 3])
            out[m, i, c + 10] = math.cos(q[m, i, 3])
            for r in range(rays.shape[2]):
                out[m, i, c + 11 + r] = _clean(rays[m, i, r] * inv_range)


@njit(cache=True)
def _central_kernel(q, vel, goal, lo, inv_ext, inv_vmax, rays, inv_range, offsets,
                    alpha, lam, inv_n, adjacency, out):  # fmt: skip
    """The centralised observation of M fleets into out (M, obs_dim) (see Task.observe)."""
    m_count, n, n_rays = q.shape[0], q.shape[1], rays.shape[2]
    for m in range(m_count):
        c = 0
        for i in range(n):
            for a in range(3):
                out[m, c + 3 * i + a] = _clean((goal[i, a] - q[m, i, a]) * inv_ext[a])
                out[m, c + 3 * (n + i) + a] = _clean(2.0 * (q[m, i, a] - lo[a]) * inv_ext[a] - 1.0)
                out[m, c + 3 * (2 * n + i) + a] = _clean(vel[m, i, a] * inv_vmax)
        c += 9 * n
        for i in range(n):
            out[m, c + 2 * i] = math.sin(q[m, i, 3])
            out[m, c + 2 * i + 1] = math.cos(q[m, i, 3])
        c += 2 * n
        for i in range(n):
            for j in range(i + 1, n):
                for a in range(3):
                    out[m, c] = _clean(offsets[m, i, j, a] * inv_ext[a])
                    c += 1
        for i in range(n):
            for r in range(n_rays):
                out[m, c] = _clean(rays[m, i, r] * inv_range)
                c += 1
        for i in range(n):
            out[m, c] = _clean(alpha[m, i])
            c += 1
        out[m, c] = _clean(lam[m] * inv_n)
        c += 1
        for i in range(n):
            for j in range(i + 1, n):
                out[m, c] = _clean(adjacency[m, i, j])
                c += 1


@njit(cache=True)
def _neighbour_kernel(offsets, distances, adjacency, alpha, lam, inv_n, d_range, out, col,
                      with_lambda, gap, cost, inv_cmax, cost_col):  # fmt: skip
    """Own alpha, lambda2 (unless not with_lambda) and, ``gap`` columns further, the neighbour
    slots into out[m, i, col:]; the GCM cost / c_max into out[m, i, cost_col] unless
    cost_col < 0 (see Task.observe_agents)."""
    m_count, n = offsets.shape[0], offsets.shape[1]
    inv_range = 1.0 / d_range
    for m in range(m_count):
        for i in range(n):
            out[m, i, col] = _clean(alpha[m, i])
            c = col + 1
            if with_lambda:
                out[m, i, c] = _clean(lam[m] * inv_n)
                c += 1
            if cost_col >= 0:
                out[m, i, cost_col] = _clean(cost[m] * inv_cmax)
            c += gap
            for j in range(n):
                if j == i:
                    continue
                if distances[m, i, j] < d_range:
                    for a in range(3):
                        out[m, i, c + a] = _clean(offsets[m, i, j, a] * inv_range)
                    out[m, i, c + 3] = _clean(adjacency[m, i, j])
                    out[m, i, c + 4] = 1.0
                else:
                    for a in range(NEIGHBOUR_SLOT):
                        out[m, i, c + a] = 0.0
                c += NEIGHBOUR_SLOT


@dataclass(frozen=True)
class TaskConfig:
    """Reward weights and termination rules of the task.

    ``TaskConfig()`` is the v0 task (the ``-v0`` ids), :meth:`TaskConfig.v1` the learnable v1
    task (the ``-v1`` ids); see the module docstring for the reward and its bound. The range
    sensor is the world's (:class:`~gcm_env.world.WorldConfig`).

    Attributes:
        w_cost: weight of the GCM cost term ``-c(lambda2)/c_max`` (per step, or per ``horizon``
            steps when ``horizon`` is set).
        w_progress: weight of the progress term, reward per unit decrease of the mean
            robot-to-goal distance (metres, or fractions of the initial distance, see
            ``progress_scale``).
        w_action: weight of the action penalty ``mean_i |a_i|^2`` (per step; ``a_i`` is robot
            i's command in [-1, 1], so the penalty is at most ``action_dim * w_action``; with
            ``horizon`` set, divided by ``horizon * action_dim``, at most ``w_action / horizon``).
        success_bonus: reward added on the step that reaches the goal formation.
        violation_penalty: reward subtracted on the step that violates a hard requirement
            (or, if ``terminate_on_low_lambda2``, drops below ``lambda2_min``).
        goal_tolerance: success radius around each robot's goal position, m.
        terminate_on_low_lambda2: also terminate (with the penalty) when
            ``lambda2 < lambda2_min``.
        neighbour_range: radius within which a robot observes another (per-robot observations),
            m; None means the scenario's communication range ``D``.
        progress_scale: ``"metre"`` (v0: reward per metre) or ``"start_distance"`` (v1: per
            fraction of the episode's initial mean goal distance, at least ``goal_tolerance``,
            so an episode's progress sums to at most ``w_progress`` from any start).
        horizon: steps over which ``w_cost`` and ``w_action`` are spread (None: per step, v0);
            the reward bound needs episodes of at most ``horizon`` steps.
        success_needs_connectivity: success also needs ``lambda2 >= lambda2_min`` at every
            step of the episode; reaching the goal otherwise ends the episode as
            ``"goal_without_connectivity"`` (v1).
        bounds_margin: distance to the bounds' faces, m, below which the shaping potential
            falls (0: no shaping).
        w_margin: depth of the shaping potential (its total over an episode lies in
            ``[-w_margin, w_margin]``).
        safety_cost_info: ``info["cost"]`` is the constraint cost, 1.0 when ``lambda2 <
            lambda2_min`` else 0.0 (Safety-Gymnasium convention, v1); False keeps the GCM cost
            ``c(lambda2)`` there (v0). The GCM cost is always in ``info["gcm_cost"]``.
        local_only: the per-robot observations hold only what a robot senses and what its
            neighbours within range pass it: no ``lambda2`` entry (the fleet's connectivity is
            global knowledge), so ``agent_obs_dim`` is one less. The centralised observation
            is the whole fleet's and keeps it.
        near_goal_range: when > 0, m, the per-robot observations gain ``near_goal``, the goal
            offset ``(goal_i - p_i) / near_goal_range`` clipped to [-1, 1], after ``lambda2``:
            ``goal_offset`` is divided by the map's extent (20 m: the 0.3 m success radius
            reads as 0.015), which leaves a learned policy blind to the last metre. 0 (the
            default) keeps the layout of the shipped policies.
        cost_feature: the per-robot observations gain ``gcm_cost``, ``c(lambda2) / c_max`` in
            (0, 1] (1 at and below ``lambda2_min``), last of the own features: unlike
            ``lambda2 / N`` it does not shrink with the fleet size (``lambda2_min / N`` is 0.02
            with 10 robots). Global knowledge like ``lambda2``, so not with ``local_only``.
        gradient_feature: the per-robot observations gain ``lambda2_grad``, robot i's own
            ``d lambda2 / d p_i`` times ``D / N`` (``D`` the neighbour range), clipped to the
            unit ball (the direction kept), last of the own features: the way a robot moves to
            raise the fleet's connectivity, as connectivity-maintenance controllers follow it
            (a distributed power iteration estimates it from the Fiedler vector). Global
            knowledge, so not with ``local_only``; the world then also measures the gradient.
        connected_feature: the centralised observation gains ``connected``, 1.0 while
            ``lambda2 >= lambda2_min`` has held at every step of the episode so far, else 0.0,
            last. With ``success_needs_connectivity`` the goal pays its bonus only if it holds,
            so without it the centralised observation does not determine the return (two
            fleets in the same place, one that dipped below ``lambda2_min`` on the way and one
            that did not, expect returns ``success_bonus`` apart) and a critic cannot value the
            dip when it happens. The episode's memory, so :meth:`Task.observe` then needs it.
            The per-robot observations are unchanged.
        agent_connected_feature: the per-robot observations gain ``connected`` too (the same
            flag, last of the own features): what a robot told ``lambda2`` at every step can
            remember itself. For learners whose critics read only a robot's own observation
            (IPPO), which ``connected_feature`` does not reach. Global knowledge like
            ``lambda2``, so not with ``local_only``; :meth:`Task.observe_agents` then needs it.
    """

    w_cost: float = 1.0
    w_progress: float = 10.0
    w_action: float = 0.01
    success_bonus: float = 10.0
    violation_penalty: float = 10.0
    goal_tolerance: float = 0.3
    terminate_on_low_lambda2: bool = False
    neighbour_range: float | None = None
    progress_scale: str = "metre"
    horizon: int | None = None
    success_needs_connectivity: bool = False
    bounds_margin: float = 0.0
    w_margin: float = 0.0
    safety_cost_info: bool = False
    local_only: bool = False
    near_goal_range: float = 0.0
    cost_feature: bool = False
    gradient_feature: bool = False
    connected_feature: bool = False
    agent_connected_feature: bool = False

    @classmethod
    def v1(cls, horizon: int, **overrides) -> TaskConfig:
        """The learnable task of the ``-v1`` ids, for episodes of at most ``horizon`` steps
        (the envs pass their episode length, :mod:`gcm_env.envs.registration`'s table)."""
        values = dict(
            w_cost=5.0,
            w_progress=10.0,
            w_action=0.1,
            success_bonus=50.0,
            violation_penalty=25.0,
            progress_scale="start_distance",
            horizon=int(horizon),
            success_needs_connectivity=True,
            bounds_margin=0.3,
            w_margin=1.0,
            safety_cost_info=True,
        )
        values.update(overrides)
        return cls(**values)

    def reward_bound_holds(self) -> bool:
        """Whether the module docstring's two bounds hold for these weights (they need
        ``progress_scale="start_distance"`` and a ``horizon``)."""
        if self.progress_scale != "start_distance" or self.horizon is None:
            return False
        living = self.w_cost + self.w_action
        return (
            self.success_bonus > 2 * self.w_progress + living + 2 * self.w_margin
            and self.violation_penalty > self.w_progress + self.w_margin + living
        )

    def __post_init__(self) -> None:
        for name in (
            "w_cost",
            "w_progress",
            "w_action",
            "success_bonus",
            "violation_penalty",
            "bounds_margin",
            "w_margin",
            "near_goal_range",
        ):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"TaskConfig.{name} must be finite and >= 0, got {v!r}")
        v = self.goal_tolerance
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"TaskConfig.goal_tolerance must be finite and > 0, got {v!r}")
        r = self.neighbour_range
        if r is not None and not (np.isfinite(r) and r > 0):
            raise ValueError(f"TaskConfig.neighbour_range must be > 0 or None, got {r!r}")
        if self.progress_scale not in ("metre", "start_distance"):
            raise ValueError(
                "TaskConfig.progress_scale must be 'metre' or 'start_distance', got "
                f"{self.progress_scale!r}"
            )
        for name in (
            "local_only",
            "cost_feature",
            "gradient_feature",
            "connected_feature",
            "agent_connected_feature",
        ):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(
                    f"TaskConfig.{name} must be true or false, got {getattr(self, name)!r}"
                )
        for name, source in (
            ("cost_feature", "a function of lambda2"),
            ("gradient_feature", "the Fiedler vector's"),
            ("agent_connected_feature", "the history of lambda2"),
        ):
            if getattr(self, name) and self.local_only:
                raise ValueError(
                    f"TaskConfig.{name} is global knowledge ({source}): it cannot be combined "
                    "with local_only"
                )
        h = self.horizon
        if h is not None and (isinstance(h, bool) or int(h) != h or h < 1):
            raise ValueError(f"TaskConfig.horizon must be an integer >= 1 or None, got {h!r}")


#: TaskConfig fields that add or drop per-robot observation features.
OBSERVATION_OPTIONS = (
    "local_only",
    "near_goal_range",
    "cost_feature",
    "gradient_feature",
    "agent_connected_feature",
)


def observation_options(config: TaskConfig | dict | None) -> dict[str, Any]:
    """The :data:`OBSERVATION_OPTIONS` of ``config`` (a :class:`TaskConfig`, or a
    ``task_config`` mapping as in a saved policy's env kwargs; missing keys take the defaults)."""
    if not isinstance(config, TaskConfig):
        given = dict(config or {})
        config = TaskConfig(**{k: given[k] for k in OBSERVATION_OPTIONS if k in given})
    return {k: getattr(config, k) for k in OBSERVATION_OPTIONS}


def optional_own_features(config: TaskConfig | dict | None) -> tuple[tuple[str, int], ...]:
    """The per-robot features after ``alpha`` that the observation options of ``config`` (as
    in :func:`observation_options`) put there: ``(name, length)`` in layout order."""
    v = observation_options(config)
    return (
        *((("lambda2", 1),) if not v["local_only"] else ()),
        *((("near_goal", 3),) if v["near_goal_range"] > 0 else ()),
        *((("gcm_cost", 1),) if v["cost_feature"] else ()),
        *((("lambda2_grad", 3),) if v["gradient_feature"] else ()),
        *((("connected", 1),) if v["agent_connected_feature"] else ()),
    )


@dataclass
class EpisodeTrack:
    """What the task remembers of each episode; arrays of the batch shape ``*b``, updated in
    place by :meth:`Task.outcome` (rows of a batch are restarted by :meth:`Task.begin`).

    Attributes:
        goal_distance: mean goal distance after the last step, m.
        scale: the progress divisor (1 m, or the initial goal distance).
        potential: the bounds-margin shaping potential of the last state.
        connected: ``lambda2 >= lambda2_min`` at every state of the episode so far.
    """

    goal_distance: np.ndarray
    scale: np.ndarray
    potential: np.ndarray
    connected: np.ndarray


@dataclass
class Outcome:
    """The task's verdict on one step; arrays of the batch shape ``*b``.

    Attributes:
        reward: (*b,) float64.
        terminated: (*b,) bool.
        cause: (*b,) int8 index into :data:`CAUSES` (0: not terminated).
        success: (*b,) bool, every robot within the goal tolerance (and no violation).
        goal_distance: (*b,) mean robot-to-goal distance after the step, m.
        low_connectivity: (*b,) bool, ``lambda2 < lambda2_min`` after the step (the constraint
            cost).
    """

    reward: np.ndarray
    terminated: np.ndarray
    cause: np.ndarray
    success: np.ndarray
    goal_distance: np.ndarray
    low_connectivity: np.ndarray


class Task:
    """Observations, reward and termination of the GCM formation task on one scenario.

    Args:
        scenario: the problem; its goal formation and bounds define the task.
        config: weights and rules (defaults: :class:`TaskConfig`).
        v_max: the dynamics' speed scale, m/s (velocities are divided by it).
        n_rays: number R of range readings per robot (the world's, ``World.n_rays``).
        ray_range: the range sensor's cap, m (readings are divided by it; the world's).
        action_dim: command components per robot (normalises the v1 action penalty).

    Attributes:
        obs_dim: length of the centralised observation (see :meth:`observe`).
        agent_obs_dim: length of one robot's observation (see :meth:`observe_agents`).
    """

    def __init__(
        self,
        scenario: Scenario,
        config: TaskConfig | None = None,
        *,
        v_max: float = 1.0,
        n_rays: int = 14,
        ray_range: float = WorldConfig.ray_range,
        action_dim: int = 4,
    ) -> None:
        self.scenario = scenario
        self.config = config if config is not None else TaskConfig()
        self.n_robots = n = scenario.n_robots
        self.n_rays = int(n_rays)
        self.ray_range = float(ray_range)
        self.v_max = float(v_max)
        gcm = scenario.gcm
        self.c_max = gcm.c_max
        self.lambda2_min = gcm.lambda2_min
        self.neighbour_range = (
            self.config.neighbour_range if self.config.neighbour_range is not None else gcm.D
        )
        self._goal = np.array(scenario.goal[:, :3], dtype=np.float64)
        cfg = self.config
        h = float(cfg.horizon) if cfg.horizon is not None else 1.0
        a_norm = float(action_dim) if cfg.horizon is not None else 1.0
        self._score_params = np.array(
            [
                gcm.lambda2_min,
                1.0 if cfg.terminate_on_low_lambda2 else 0.0,
                cfg.goal_tolerance,
                cfg.w_cost / (h * gcm.c_max),
                cfg.w_progress,
                cfg.w_action / (h * a_norm),
                cfg.success_bonus,
                cfg.violation_penalty,
                1.0 if cfg.success_needs_connectivity else 0.0,
                cfg.bounds_margin,
                cfg.w_margin,
            ]
        )
        self._lo = scenario.bounds.lo
        self._hi = scenario.bounds.hi
        self._inv_extent = 1.0 / scenario.bounds.extent
        n_pairs = n * (n - 1) // 2
        r = self.n_rays
        # Centralised layout: (name, length) in order.
        self.obs_layout: tuple[tuple[str, int], ...] = (
            ("goal_offset", 3 * n),
            ("position", 3 * n),
            ("velocity", 3 * n),
            ("yaw_sin_cos", 2 * n),
            ("pair_offset", 3 * n_pairs),
            ("rays", r * n),
            ("alpha", n),
            ("lambda2", 1),
            ("adjacency", n_pairs),
            *((("connected", 1),) if cfg.connected_feature else ()),
        )
        self.obs_dim = sum(k for _, k in self.obs_layout)
        self.agent_obs_layout: tuple[tuple[str, int], ...] = (
            ("goal_offset", 3),
            ("position", 3),
            ("velocity", 3),
            ("yaw_sin_cos", 2),
            ("rays", r),
            ("alpha", 1),
            *optional_own_features(cfg),
            ("neighbours", NEIGHBOUR_SLOT * (n - 1)),
        )
        self.agent_obs_dim = sum(k for _, k in self.agent_obs_layout)
        # columns of the optional features (-1: absent), read by the per-step kernels
        start, col = {}, 0
        for name, k in self.agent_obs_layout:
            start[name], col = col, col + k
        self._near_col = start.get("near_goal", -1)
        self._cost_col = start.get("gcm_cost", -1)
        self._grad_col = start.get("lambda2_grad", -1)
        self._connected_col = start.get("connected", -1)
        # columns between lambda2 (or alpha) and the neighbour slots
        self._slot_gap = sum(k for name, k in optional_own_features(cfg) if name != "lambda2")

    # ------------------------------------------------------------------ observations

    def _rays(self, s: WorldState) -> np.ndarray:
        """(M, N, R) ray readings of the state (M = prod of the batch shape)."""
        n = self.n_robots
        if s.rays is None:
            if self.n_rays:
                raise ValueError(f"the task expects {self.n_rays} rays but the world has none")
            return np.zeros((math.prod(s.q.shape[:-2]), n, 0))
        if s.rays.shape[-1] != self.n_rays:
            raise ValueError(f"world gives {s.rays.shape[-1]} rays, task expects {self.n_rays}")
        return s.rays.reshape(-1, n, self.n_rays)

    def _own_inputs(self, s: WorldState) -> tuple:
        """The kernels' inputs for each robot's own features (goal, position, velocity, rays)."""
        n = self.n_robots
        return (
            s.q.reshape(-1, n, 4),
            s.velocity.reshape(-1, n, 3),
            self._goal,
            self._lo,
            self._inv_extent,
            1.0 / self.v_max,
            self._rays(s),
            1.0 / self.ray_range,
        )

    def observe(self, s: WorldState, connected: np.ndarray | None = None) -> np.ndarray:
        """Centralised observation (*b, obs_dim), float32, every entry in [-1, 1].

        ``connected`` (shape ``*b``, the :class:`EpisodeTrack`'s) is needed with
        ``TaskConfig.connected_feature`` and ignored without it.

        Layout (``extent = bounds.max - bounds.min``, per axis; robot order as in the scenario;
        pairs ``i < j`` in row-major order):

        ==================  ===========  ===================================================
        slice               length       content
        ==================  ===========  ===================================================
        ``goal_offset``     3N           ``(goal_i - p_i) / extent``
        ``position``        3N           ``2 (p_i - bounds.min) / extent - 1``
        ``velocity``        3N           ``v_i / v_max``
        ``yaw_sin_cos``     2N           ``sin(yaw_i), cos(yaw_i)``
        ``pair_offset``     3N(N-1)/2    ``(p_j - p_i) / extent`` for ``i < j``
        ``rays``            RN           range readings ``/ ray_range`` (robot-major)
        ``alpha``           N            ``alpha_i`` (0: hard violation)
        ``lambda2``         1            ``lambda2 / N``
        ``adjacency``       N(N-1)/2     ``A_ij`` for ``i < j``
        ``connected``       1            1.0 while ``lambda2 >= lambda2_min`` at every step
                                         so far, else 0.0; only with
                                         ``TaskConfig.connected_feature``
        ==================  ===========  ===================================================

        Every entry is clipped to [-1, 1] (only a robot outside the bounds, on the step that
        ends the episode, reaches the clip) and non-finite values become 0 (never NaN/inf).
        """
        b = s.q.shape[:-2]
        n = self.n_robots
        out = np.empty((math.prod(b), self.obs_dim), dtype=np.float32)
        _central_kernel(
            *self._own_inputs(s),
            s.offsets.reshape(-1, n, n, 3),
            s.alpha.reshape(-1, n),
            s.lambda2.reshape(-1),
            1.0 / n,
            s.adjacency.reshape(-1, n, n),
            out,
        )
        if self.config.connected_feature:
            if connected is None:
                raise ValueError(
                    "TaskConfig.connected_feature: observe() needs the episode's connected flag "
                    "(EpisodeTrack.connected)"
                )
            out[:, -1] = np.asarray(connected, dtype=np.float32).reshape(-1)
        return out.reshape(b + (self.obs_dim,))

    def observe_agents(self, s: WorldState, connected: np.ndarray | None = None) -> np.ndarray:
        """Per-robot observations (*b, N, agent_obs_dim), float32, every entry in [-1, 1].

        ``connected`` (shape ``*b``, the :class:`EpisodeTrack`'s) is needed with
        ``TaskConfig.agent_connected_feature`` and ignored without it.

        Robot i sees (``extent`` as in :meth:`observe`; ``D`` the neighbour range):

        ===============  ========  ==========================================================
        slice            length    content
        ===============  ========  ==========================================================
        ``goal_offset``  3         ``(goal_i - p_i) / extent``
        ``position``     3         ``2 (p_i - bounds.min) / extent - 1``
        ``velocity``     3         ``v_i / v_max``
        ``yaw_sin_cos``  2         ``sin(yaw_i), cos(yaw_i)``
        ``rays``         R         its range readings ``/ ray_range``
        ``alpha``        1         its own ``alpha_i``
        ``lambda2``      1         ``lambda2 / N`` (the team's connectivity, which robots can
                                   estimate by a distributed power iteration); absent with
                                   ``TaskConfig.local_only``
        ``near_goal``    3         ``(goal_i - p_i) / near_goal_range``; only with
                                   ``TaskConfig.near_goal_range > 0``
        ``gcm_cost``     1         ``c(lambda2) / c_max``; only with
                                   ``TaskConfig.cost_feature``
        ``lambda2_grad`` 3         ``d lambda2 / d p_i * D / N``, clipped to the unit ball;
                                   only with ``TaskConfig.gradient_feature``
        ``connected``    1         1.0 while ``lambda2 >= lambda2_min`` at every step so far,
                                   else 0.0; only with
                                   ``TaskConfig.agent_connected_feature``
        ``neighbours``   5(N-1)    one slot per other robot j, in index order: ``(p_j - p_i)
                                   / D`` (3), ``A_ij`` (1), mask (1); zeros with mask 0 when
                                   ``|p_j - p_i| >= D``
        ===============  ========  ==========================================================
        """
        b = s.q.shape[:-2]
        n = self.n_robots
        out = np.empty((math.prod(b), n, self.agent_obs_dim), dtype=np.float32)
        cfg = self.config
        _own_kernel(
            *self._own_inputs(s),
            out,
            0,
            self._near_col,
            1.0 / cfg.near_goal_range if self._near_col >= 0 else 0.0,
        )
        _neighbour_kernel(
            s.offsets.reshape(-1, n, n, 3),
            s.distances.reshape(-1, n, n),
            s.adjacency.reshape(-1, n, n),
            s.alpha.reshape(-1, n),
            s.lambda2.reshape(-1),
            1.0 / n,
            self.neighbour_range,
            out,
            11 + self.n_rays,
            not cfg.local_only,
            self._slot_gap,
            s.cost.reshape(-1),
            1.0 / self.c_max,
            self._cost_col,
        )
        if self._grad_col >= 0:
            out[:, :, self._grad_col : self._grad_col + 3] = self._gradient_feature(s)
        if self._connected_col >= 0:
            if connected is None:
                raise ValueError(
                    "TaskConfig.agent_connected_feature: observe_agents() needs the episode's "
                    "connected flag (EpisodeTrack.connected)"
                )
            flag = np.asarray(connected, dtype=np.float32).reshape(-1, 1)
            out[:, :, self._connected_col] = flag
        return out.reshape(b + (n, self.agent_obs_dim))

    def _gradient_feature(self, s: WorldState) -> np.ndarray:
        """(M, N, 3) ``d lambda2 / d p_i * D / N`` clipped to the unit ball, 0 where not finite."""
        if s.lambda2_grad is None:
            raise ValueError(
                "TaskConfig.gradient_feature needs the world to measure the gradient "
                "(World.measure_gradient = True)"
            )
        n = self.n_robots
        g = s.lambda2_grad.reshape(-1, n, 3) * (self.neighbour_range / n)
        g = np.where(np.isfinite(g), g, 0.0)
        norm = np.linalg.norm(g, axis=-1, keepdims=True)
        return g / np.maximum(norm, 1.0)

    # ------------------------------------------------------------------ reward, termination

    def goal_distance(self, s: WorldState) -> np.ndarray:
        """Mean distance (*b,) of the robots to their goal positions, m."""
        return np.linalg.norm(s.q[..., :3] - self._goal, axis=-1).mean(axis=-1)

    def begin(
        self, s: WorldState, track: EpisodeTrack | None = None, mask: np.ndarray | None = None
    ) -> EpisodeTrack:
        """Start the episode memory at the reset state ``s`` (every row, or those of ``mask``
        (*b,) bool, into ``track``); returns the track."""
        d = np.array(self.goal_distance(s), dtype=np.float64)
        if self.config.progress_scale == "start_distance":
            scale = np.maximum(d, self.config.goal_tolerance)
        else:
            scale = np.ones_like(d)
        fresh = EpisodeTrack(
            goal_distance=d,
            scale=np.array(scale, dtype=np.float64),
            potential=np.array(self.potential(s), dtype=np.float64),
            connected=np.array(s.lambda2 >= self.lambda2_min, dtype=np.bool_),
        )
        if track is None or mask is None:
            return fresh
        for name in ("goal_distance", "scale", "potential", "connected"):
            getattr(track, name)[mask] = getattr(fresh, name)[mask]
        return track

    def potential(self, s: WorldState) -> np.ndarray:
        """The bounds-margin shaping potential ``phi`` (*b,) of a state (0 without a margin)."""
        cfg = self.config
        if cfg.bounds_margin <= 0:
            return np.zeros(s.q.shape[:-2])
        p = s.q[..., :3]
        gap = np.minimum(p - self._lo, self._hi - p).min(axis=-1)
        x = np.clip(1.0 - gap / cfg.bounds_margin, 0.0, 1.0)
        return -cfg.w_margin * np.square(x).mean(axis=-1)

    def outcome(self, s: WorldState, action: np.ndarray, track: EpisodeTrack) -> Outcome:
        """Reward and termination of the step that led to ``s``; updates ``track``.

        Args:
            s: the state after the step.
            action: (*b, N, action_dim) the commands of the step (clipped to [-1, 1] here, as
                the dynamics clip them).
            track: the episode memory (from :meth:`begin`), updated in place.
        """
        b = s.q.shape[:-2]
        n = self.n_robots
        m = math.prod(b)
        reward = np.empty(m)
        cause = np.empty(m, dtype=np.int8)
        terminated = np.empty(m, dtype=np.bool_)
        success = np.empty(m, dtype=np.bool_)
        d = np.empty(m)
        low = np.empty(m, dtype=np.bool_)
        _score_kernel(
            s.q.reshape(m, n, 4),
            self._goal,
            s.near_obstacle.reshape(m, n),
            s.in_cylinder.reshape(m, n),
            s.in_bounds.reshape(m, n),
            s.lambda2.reshape(m),
            s.cost.reshape(m),
            np.asarray(action, dtype=np.float64).reshape(m, n, -1),
            self._lo,
            self._hi,
            self._score_params,
            track.goal_distance.reshape(m),
            track.scale.reshape(m),
            track.potential.reshape(m),
            track.connected.reshape(m),
            reward,
            cause,
            terminated,
            success,
            d,
            low,
        )
        return Outcome(
            reward=reward.reshape(b),
            terminated=terminated.reshape(b),
            cause=cause.reshape(b),
            success=success.reshape(b),
            goal_distance=d.reshape(b),
            low_connectivity=low.reshape(b),
        )

    def info(self, s: WorldState, out: Outcome | None = None) -> dict[str, object]:
        """The info entries of a state (after a reset: ``out`` None) or a step.

        Keys: ``lambda2``, ``cost`` (the GCM cost ``c(lambda2)``, or with ``safety_cost_info``
        the constraint cost: 1.0 when ``lambda2 < lambda2_min``, else 0.0), ``gcm_cost``
        (``c(lambda2)``), ``adjacency`` (N, N), ``alpha`` (N,), ``min_clearance`` (m, the
        smallest robot-obstacle distance; inf without obstacles), ``goal_distance`` (m),
        ``is_success`` (bool) and ``termination_cause`` (one of :data:`CAUSES`, ``""`` while
        running). For one fleet (batch shape ``()``) scalars are Python numbers and the cause
        a str; for a batch every entry is an array with the leading batch shape (the causes an
        object array of str). The arrays are the state's own (fresh every step).
        """
        safety = self.config.safety_cost_info
        if s.lambda2.ndim == 0:
            cause = int(out.cause) if out is not None else 0
            gcm_cost = float(s.cost)
            return {
                "lambda2": float(s.lambda2),
                "cost": float(s.lambda2 < self.lambda2_min) if safety else gcm_cost,
                "gcm_cost": gcm_cost,
                "adjacency": s.adjacency,
                "alpha": s.alpha,
                "min_clearance": float(s.clearance.min()),
                "goal_distance": (
                    float(out.goal_distance) if out is not None else float(self.goal_distance(s))
                ),
                "is_success": cause == _SUCCESS,
                "termination_cause": CAUSES[cause],
            }
        b = s.lambda2.shape
        cause = out.cause if out is not None else np.zeros(b, dtype=np.int8)
        return {
            "lambda2": s.lambda2,
            "cost": (s.lambda2 < self.lambda2_min).astype(np.float64) if safety else s.cost,
            "gcm_cost": s.cost,
            "adjacency": s.adjacency,
            "alpha": s.alpha,
            "min_clearance": s.clearance.min(axis=-1),
            "goal_distance": out.goal_distance if out is not None else self.goal_distance(s),
            "is_success": cause == _SUCCESS,
            "termination_cause": _CAUSE_ARRAY[cause],
        }


def sample_start(
    start: np.ndarray,
    noise: float,
    rng: np.random.Generator,
    admissible: Callable[[np.ndarray], bool],
    *,
    planar: bool = False,
    max_tries: int = 100,
) -> np.ndarray:
    """A start configuration near ``start``: Gaussian noise, redrawn until admissible.

    Args:
        start: (N, 4) nominal start (m, rad).
        noise: standard deviation of the noise on x, y, z (m) and on yaw (rad); 0 returns
            ``start``.
        rng: the only source of randomness.
        admissible: tells whether a configuration (N, 4) breaks no hard constraint.
        planar: no noise on z (ground robots at a fixed height).
        max_tries: draws before falling back to ``start``.

    Returns:
        (N, 4) a fresh array.
    """
    return sample_starts(
        np.asarray(start)[None],
        noise,
        [rng],
        lambda qs: np.array([admissible(q) for q in qs], dtype=bool),
        planar=planar,
        max_tries=max_tries,
    )[0]


def sample_starts(
    starts: np.ndarray,
    noise: float,
    rngs: list[np.random.Generator],
    admissible: Callable[[np.ndarray], np.ndarray],
    *,
    planar: bool = False,
    max_tries: int = 100,
) -> np.ndarray:
    """:func:`sample_start` for K fleets at once, fleet k drawing from ``rngs[k]`` exactly as
    :func:`sample_start` would (so a batch equals K single draws), with one batched
    ``admissible`` call per round of draws.

    Args:
        starts: (K, N, 4) nominal starts.
        admissible: (M, N, 4) -> (M,) bool, e.g. ``GCMModel.is_valid``.

    Returns:
        (K, N, 4) a fresh array.
    """
    q0 = np.array(starts, dtype=np.float64)
    if noise <= 0 or len(q0) == 0:
        return q0
    scale = np.full(4, float(noise))
    if planar:
        scale[2] = 0.0
    out = q0.copy()
    pending = np.arange(len(q0))
    for _ in range(max_tries):
        cand = np.stack([q0[k] + rngs[k].normal(size=q0[k].shape) * scale for k in pending])
        ok = np.asarray(admissible(cand), dtype=bool)
        out[pending[ok]] = cand[ok]
        pending = pending[~ok]
        if len(pending) == 0:
            break
    return out
