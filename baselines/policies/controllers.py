"""Hand-written fleet controllers: ``go-to-goal``, ``gradient`` (connectivity maintenance),
``potential-field`` (reactive formation control), ``predictive-field`` (the same behind a
sampling-based safety filter), ``predictive-detour`` (with a detour round obstacles) and
``predictive-escape`` (that one, calling the planner when the fleet stalls).

Both follow the policy protocol of :mod:`baselines.data.evaluate` (the planner expert's shape):
``policy.reset(env, seed)`` right after ``env.reset(seed=seed)``, then ``policy.act(obs)`` each
step. They read the fleet's true state from ``env.unwrapped.sim`` (privileged, like the
expert), so they work for any scenario, fleet size and dynamics the env supports.

* :class:`GoToGoal`: every robot flies straight at its goal position, speed
  ``min(v_max, gain * distance)``; it ignores obstacles and connectivity (the lower bound).
* :class:`GradientAscent`: the classic connectivity-maintenance controller (Sabattini et al.,
  "Distributed control of multirobot systems with global connectivity maintenance", IEEE T-RO
  2013; Solana et al. 2017 use the same gradient inside the planner): goal seeking plus ascent
  of ``lambda2`` along the model's analytic gradient ``GCMModel.gradient``::

      v_i = min(v_max, gain |g_i - p_i|) (g_i - p_i) / |g_i - p_i|
            + k_lambda (c(lambda2) / c_max) dlambda2/dp_i

  The weight ``c(lambda2) / c_max`` (the GCM cost, 1 below ``lambda2_min``) makes the ascent
  dominate as connectivity falls, as the potential-based controllers do. Because the GCM
  weights include line of sight and the obstacle and inter-robot keep-outs, the ascent also
  pushes robots away from obstacles and from each other. Departure from the paper: none; the
  controller is not part of it.

* :class:`PotentialField`: a reactive formation controller with exact obstacle geometry, the
  cheap privileged teacher of the learned policies on generated maps (``train/bc.py --teacher
  potential-field``; "learning by cheating", Chen et al., CoRL 2019). The fleet follows a
  virtual leader (Leonard and Fiorelli, CDC 2001) that moves from the fleet's centroid toward
  the goal formation's centroid; robot i steers to ``leader + f_i`` (``f_i`` its offset in the
  goal formation). Near an obstacle (closer than ``rho``) it drops the part of its velocity
  that heads into the obstacle (it slides along it) and is pushed away by the potential
  ``k_rep (1 / (d - d_m) - 1 / (rho - d_m))`` (Khatib, IJRR 1986); the floor and ceiling push
  back inside ``bounds_margin``; the goal part is scaled by ``(lambda2 - lambda2_min) /
  lambda_slow`` (in [0.1, 1]), so the fleet slows down as connectivity falls, and the
  ``gradient`` controller's ascent of ``lambda2`` is added. Its gains were chosen on training
  seeds of ``RandomForest-v1`` (docs/learning.md). ``k_vortex > 0`` turns the dropped
  heading-in part into a horizontal detour round the obstacle (a vortex field).

* :class:`PredictiveField`: the potential field behind a sampling-based safety filter
  (:class:`SafetyFilter`, which :class:`baselines.policies.shield.Shield` puts behind any
  policy), the stronger teacher (:class:`PredictiveDetour`: the same with the detour, for
  every fleet size). Each step it predicts the fleet ``horizon`` steps ahead under the field's
  command held constant; when some predicted configuration breaks a hard requirement or has
  ``lambda2 < lambda2_min``, it predicts ``candidates`` alternatives as well (the command
  halved, zero, and Gaussian perturbations of it drawn from a generator seeded at reset) and
  takes the one whose first bad step is latest, then whose fleet ends nearest the goal. The
  prediction is exact for ``kinematic3d`` (its own integrator); for the planar drives it is
  the same bounded-acceleration tracking without pymunk's contacts.
* :class:`PredictiveEscape`: :class:`PredictiveDetour` until the fleet stalls (a local minimum
  of the field), then the planner expert's plan from there, tracked horizontally behind the
  same filter: the teacher that is good at 3 robots too.

The velocity command ``v_i`` (m/s) becomes the action of the env's dynamics: ``v / v_max``
(norm capped at 1) for ``kinematic3d`` (4 values per robot) and planar holonomic robots (3),
forward speed and a heading-correcting yaw rate for planar differential drive (2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcm_env.connectivity import GCMModel

__all__ = [
    "CONTROLLERS",
    "GoToGoal",
    "GradientAscent",
    "PotentialField",
    "PredictiveDetour",
    "PredictiveEscape",
    "PredictiveField",
    "SafetyFilter",
    "velocity_to_action",
]


def velocity_to_action(sim: Any, v: np.ndarray) -> np.ndarray:
    """The env action (N * action_dim,) float32 that commands velocities ``v`` (N, 3), m/s."""
    v_max = float(sim.dynamics.v_max)
    n, a_dim = sim.n_robots, sim.action_dim
    u = v / v_max
    norm = np.linalg.norm(u, axis=-1, keepdims=True)
    u = u / np.maximum(norm, 1.0)  # the dynamics cap the norm at v_max too
    act = np.zeros((n, a_dim))
    if a_dim == 4:  # kinematic3d: vx, vy, vz, yaw_rate
        act[:, :3] = u
    elif a_dim == 3:  # planar holonomic: vx, vy, yaw_rate
        act[:, :2] = u[:, :2]
    elif a_dim == 2:  # planar diff drive: forward speed along the yaw, yaw rate to the heading
        yaw = sim.state.q[:, 3]
        heading = np.arctan2(u[:, 1], u[:, 0])
        err = np.angle(np.exp(1j * (heading - yaw)))
        speed = np.linalg.norm(u[:, :2], axis=-1)
        act[:, 0] = speed * np.maximum(np.cos(err), 0.0)
        act[:, 1] = np.clip(2.0 * err, -1.0, 1.0)
    else:
        raise ValueError(f"no velocity mapping for action_dim {a_dim}")
    return np.clip(act, -1.0, 1.0).astype(np.float32).reshape(-1)


def _goal_velocity(q: np.ndarray, goal: np.ndarray, gain: float, v_max: float) -> np.ndarray:
    """Straight-line velocity (N, 3) toward each goal, speed ``min(v_max, gain * distance)``."""
    delta = goal[:, :3] - q[:, :3]
    dist = np.linalg.norm(delta, axis=-1, keepdims=True)
    speed = np.minimum(v_max, gain * dist)
    return delta / np.maximum(dist, 1e-9) * speed


@dataclass
class GoToGoal:
    """Every robot heads straight for its goal, ignoring obstacles and connectivity.

    Args:
        gain: proportional gain near the goal, 1/s (speed ``min(v_max, gain * distance)``).
    """

    gain: float = 1.5
    name: str = "go-to-goal"

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Attach to the env just reset (``seed`` unused: the controller is deterministic)."""
        self._sim = env.unwrapped.sim

    def act(self, obs: np.ndarray) -> np.ndarray:
        sim = self._sim
        v = _goal_velocity(sim.state.q, sim.scenario.goal, self.gain, float(sim.dynamics.v_max))
        return velocity_to_action(sim, v)


@dataclass
class GradientAscent:
    """Goal seeking plus ascent of ``lambda2`` (the connectivity-maintenance controller).

    Args:
        gain: goal gain, 1/s, as in :class:`GoToGoal`.
        k_lambda: ascent gain, m/s per unit of ``dlambda2/dp`` (per metre).
    """

    gain: float = 1.5
    k_lambda: float = 1.0
    name: str = "gradient"

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Attach to the env just reset and build the GCM model of its (current) scenario."""
        self._sim = env.unwrapped.sim
        self._model = GCMModel.from_scenario(self._sim.scenario)

    def act(self, obs: np.ndarray) -> np.ndarray:
        sim = self._sim
        q = sim.state.q
        v = _goal_velocity(q, sim.scenario.goal, self.gain, float(sim.dynamics.v_max))
        v = v + _lambda2_ascent(self._model, q, self.k_lambda)[1]
        if sim.planar:
            v[:, 2] = 0.0
        return velocity_to_action(sim, v)


def _detour(v: np.ndarray, away: np.ndarray) -> np.ndarray:
    """Unit horizontal tangent of an obstacle (``away``: unit normal) on the side ``v`` already
    heads to (counter-clockwise when head-on): a vortex field (De Luca and Oriolo, ICRA 1994)
    that leads a robot around the obstacle instead of stalling in front of it. (Keeping the
    side while the robot stays near the obstacle did worse on training maps: 35 of 40.)"""
    t = np.array([-away[1], away[0], 0.0])
    norm = float(np.linalg.norm(t))
    if norm < 1e-6:  # the obstacle is straight above or below: no horizontal way round
        return np.zeros(3)
    t /= norm
    return -t if float(v @ t) < 0.0 else t


def _lambda2_ascent(model: GCMModel, q: np.ndarray, k_lambda: float) -> tuple[float, np.ndarray]:
    """``lambda2`` of ``q`` and the ascent velocity ``k (c(lambda2) / c_max) dlambda2/dp``."""
    prm = model.params
    lam, grad = model.gradient(q)
    lam = float(lam)
    weight = 1.0 if lam < prm.lambda2_min else np.exp(prm.xi * (prm.lambda2_min - lam))
    return lam, k_lambda * weight * np.nan_to_num(grad)


@dataclass
class PotentialField:
    """Virtual-leader formation control with obstacle sliding and repulsion (see the module
    docstring).

    Args:
        gain: proportional gain toward each robot's target, 1/s.
        lead: how far ahead of the centroid the virtual leader moves, m.
        rho: obstacle influence distance, m (robot to obstacle surface).
        k_rep: repulsion gain, m^2/s.
        k_lambda: gain of the ``lambda2`` ascent (as in :class:`GradientAscent`).
        lambda_slow: ``lambda2`` margin over ``lambda2_min`` below which the fleet slows down.
        bounds_margin: distance to the floor and ceiling below which they push back, m.
        k_vortex: share of the heading-in velocity that sliding turns into a horizontal
            detour around the obstacle (0: none; see :class:`PredictiveField`).
    """

    gain: float = 1.5
    lead: float = 1.0
    rho: float = 1.2
    k_rep: float = 0.06
    k_lambda: float = 3.0
    lambda_slow: float = 2.0
    bounds_margin: float = 0.6
    k_vortex: float = 0.0
    name: str = "potential-field"

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Attach to the env just reset and build the GCM model of its (current) scenario."""
        self._sim = env.unwrapped.sim
        self._model = GCMModel.from_scenario(self._sim.scenario)
        goal = self._sim.scenario.goal[:, :3]
        self._goal_centre = goal.mean(axis=0)
        self._formation = goal - self._goal_centre

    def act(self, obs: np.ndarray) -> np.ndarray:
        sim, model = self._sim, self._model
        q = sim.state.q
        p = q[:, :3]
        prm = model.params
        v_max = float(sim.dynamics.v_max)
        # 1. the virtual leader and each robot's place behind it
        centre = p.mean(axis=0)
        to_goal = self._goal_centre - centre
        dist = float(np.linalg.norm(to_goal))
        leader = centre + to_goal / max(dist, 1e-9) * min(self.lead, dist)
        v = _goal_velocity(q, leader + self._formation, self.gain, v_max)
        lam = float(sim.state.lambda2)
        v *= np.clip((lam - prm.lambda2_min) / self.lambda_slow, 0.1, 1.0)
        # 2. obstacles: slide along (drop the heading-in part) and repulsion
        if model.field.n_obstacles:
            d, closest = model.field.point_closest(p)
            span = self.rho - prm.d_m
            for i, k in zip(*np.nonzero(d < self.rho), strict=True):  # robot by robot
                away = p[i] - closest[i, k]
                away /= max(float(np.linalg.norm(away)), 1e-9)
                into = float(v[i] @ away)
                if into < 0.0:
                    share = min(1.0, (self.rho - d[i, k]) / span)
                    v[i] -= share * into * away
                    if self.k_vortex > 0.0:
                        v[i] += self.k_vortex * share * -into * _detour(v[i], away)
                gap = max(float(d[i, k]) - prm.d_m, 0.02)
                v[i] += self.k_rep * (1.0 / gap - 1.0 / span) * away
        # 3. floor and ceiling, then the connectivity ascent
        lo, hi = sim.scenario.bounds.lo, sim.scenario.bounds.hi
        m = self.bounds_margin
        v[:, 2] += 0.5 * np.maximum(0.0, lo[2] + m - p[:, 2])
        v[:, 2] -= 0.5 * np.maximum(0.0, p[:, 2] - (hi[2] - m))
        v = v + _lambda2_ascent(model, q, self.k_lambda)[1]
        if sim.planar:
            v[:, 2] = 0.0
        return velocity_to_action(sim, v)


class SafetyFilter:
    """The sampling-based safety filter of :class:`PredictiveField` and of
    :class:`baselines.policies.shield.Shield`: one piece, so both act alike.

    :meth:`filter` predicts the fleet under a command; when some predicted configuration breaks
    a hard requirement or has ``lambda2 < lambda2_min``, it predicts ``candidates``
    alternatives as well (the command halved, zero, and Gaussian perturbations of its steering
    components, drawn from a generator seeded at :meth:`reset`) and returns one of them.

    Two checks (``mode``):

    * ``"hold"`` (the teachers'): the command held constant for ``horizon`` steps; an unsafe
      command is replaced by the alternative whose first bad step is latest, then whose fleet
      ends nearest the goal.
    * ``"brake"`` (a backup check, as in predictive safety filters: Wabersich and Zeilinger,
      Automatica 2021): the command for one step, then the zero command until every robot has
      stopped (``ceil(v_max / (a_max dt)) + 1`` steps under the acceleration bound). Braking
      from a state this check accepted is the rest of a path it found safe, and a stopped fleet
      in a static world stays as it is, so from a valid start at rest no episode can break a
      requirement while the prediction is exact (``kinematic3d``); ``horizon`` is not used.

    Which alternative replaces an unsafe command (``choice``): the one whose first bad step is
    latest, and among those

    * ``"goal"`` (the default, the teachers' rule): the one whose fleet ends nearest the goal;
    * ``"command"``: the one nearest the command itself (Euclidean, over the fleet's action),
      the minimally invasive choice of predictive safety filters. It keeps the direction of the
      policy's command, and of a push on it, where the goal rule pulls a fleet held at
      ``lambda2_min`` back toward the goal, into the standstill it is in.

    Args:
        horizon: prediction steps (of the env's ``dt``) of ``"hold"``.
        candidates: random alternatives predicted when the command is unsafe.
        sigma: standard deviation of their perturbation, in action units.
        mode: ``"hold"`` or ``"brake"``.
        choice: ``"goal"`` or ``"command"``.
        lambda2_margin: a check stricter than the task's (0: the task's): a command is safe when
            its prediction also keeps ``lambda2 >= lambda2_min + lambda2_margin``; an unsafe one
            is replaced by the alternative whose first step below ``lambda2_min`` or breaking a
            hard requirement is latest, then whose first step below the margin is latest, then
            by ``choice``. A teacher behind it leaves its student that margin for its errors.
    """

    MODES = ("hold", "brake")
    CHOICES = ("goal", "command")

    def __init__(
        self,
        horizon: int = 8,
        candidates: int = 64,
        sigma: float = 0.8,
        mode: str = "hold",
        choice: str = "goal",
        lambda2_margin: float = 0.0,
    ) -> None:
        if mode not in self.MODES:
            raise ValueError(f"safety filter mode must be one of {self.MODES}, got {mode!r}")
        if choice not in self.CHOICES:
            raise ValueError(f"safety filter choice must be one of {self.CHOICES}, got {choice!r}")
        self.horizon, self.candidates, self.sigma = int(horizon), int(candidates), float(sigma)
        if not math.isfinite(lambda2_margin) or lambda2_margin < 0:
            raise ValueError(
                f"safety filter lambda2_margin must be a finite number >= 0, got {lambda2_margin!r}"
            )
        self.mode, self.choice = mode, choice
        self.lambda2_margin = float(lambda2_margin)

    def reset(self, sim: Any, model: GCMModel, seed: int | None = None) -> None:
        """Attach to the env's simulation (just reset) and the GCM model of its scenario."""
        self._sim, self._model = sim, model
        self._goal_centre = sim.scenario.goal[:, :3].mean(axis=0)
        self._rng = np.random.default_rng(0 if seed is None else seed)
        # the command components that steer (kinematic3d and holonomic: not the yaw rate)
        self._steer = slice(0, 3) if sim.dynamics.action_dim == 4 else slice(0, 2)
        if self.mode == "hold":
            self._steps, self._hold = self.horizon, None
        else:  # one step of the command, then braking from at most v_max to a stop (one
            # step more for the rounding of the velocity's decrements)
            dyn = sim.dynamics
            self._steps = 2 + math.ceil(float(dyn.v_max) / (float(dyn.a_max) * float(dyn.dt)))
            self._hold = 1

    def command(self, action: np.ndarray) -> np.ndarray:
        """A fleet action as the env applies it (clipped to the action box), as the (N, A)
        float64 command that :meth:`is_safe` and :meth:`filter` take."""
        clipped = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return clipped.reshape(self._sim.n_robots, -1)

    def is_safe(self, command: np.ndarray) -> bool:
        """Whether the fleet stays valid over the check of ``mode`` under ``command`` (N, A)."""
        path = self._path(np.asarray(command, dtype=np.float64)[None])
        return bool(self._first_bad(path)[1][0] > self._steps)

    def filter(self, command: np.ndarray) -> tuple[np.ndarray, bool]:
        """``(command, False)`` when ``command`` (N, A), float64, is predicted safe, else
        ``(the filter's choice (N, A), True)``."""
        if self.is_safe(command):
            return command, False
        return self.alternative(command), True

    def alternative(self, command: np.ndarray) -> np.ndarray:
        """The filter's choice (N, A) in place of ``command`` (N, A), float64, found unsafe."""
        n = command.shape[0]
        noise = np.zeros((self.candidates,) + command.shape)
        noise[..., self._steer] = self._rng.normal(
            0.0, self.sigma, (self.candidates, n, self._steer.stop)
        )
        options = np.concatenate(
            [command[None], 0.5 * command[None], 0.0 * command[None], command[None] + noise]
        )
        options = np.clip(options, -1.0, 1.0)
        path = self._path(options)
        first, strict = self._first_bad(path)
        if self.choice == "command":
            dist = np.linalg.norm((options - command).reshape(len(options), -1), axis=1)
        else:
            dist = self._goal_distance(path)
        # latest first bad step, then latest below the margin (the same without one), nearest
        best = int(np.lexsort((dist, -strict, -first))[0])
        return options[best]

    def predict(self, commands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For K commands (K, N, A) under the check of ``mode``: the first predicted step that
        breaks a hard requirement or has ``lambda2 < lambda2_min`` (past the last step: none),
        and the distance of the fleet's final centroid to the goal's, each (K,)."""
        path = self._path(commands)
        return self._first_bad(path)[0], self._goal_distance(path)

    def _goal_distance(self, path: np.ndarray) -> np.ndarray:
        """The distance (K,) of each predicted path's (K, H, N, 4) final centroid to the goal's."""
        return np.linalg.norm(path[:, -1, :, :3].mean(axis=1) - self._goal_centre, axis=-1)

    def _path(self, commands: np.ndarray) -> np.ndarray:
        """The predicted configurations (K, H, N, 4) of K commands (K, N, A) under ``mode``."""
        return _predict_configs(self._sim, commands, self._steps, self._hold)

    def _first_bad(self, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The first step (K,) of each predicted path (K, H, N, 4) that is invalid, counted
        from 1 (``steps + 1``: none), and the first that is invalid or below the margin (the
        same array without one). Invalid is the model's validity flag: a hard requirement
        broken (a factor of some alpha_i at 0, the same zeros ``GCMModel.violations`` flags) or
        out of bounds, or ``lambda2 < lambda2_min``."""
        lam, _, valid = self._model.evaluate_state(path)
        first = self._first_false(valid)
        if not self.lambda2_margin:
            return first, first
        floor = self._model.params.lambda2_min + self.lambda2_margin
        return first, self._first_false(valid & (lam >= floor))

    def _first_false(self, ok: np.ndarray) -> np.ndarray:
        """The first False step (K,) of each row of ``ok`` (K, H), from 1 (``steps + 1``:
        none)."""
        first = np.argmin(ok, axis=1) + 1  # the first False (0 where all are True)
        first[ok.all(axis=1)] = self._steps + 1
        return first


@dataclass
class PredictiveField(PotentialField):
    """:class:`PotentialField` behind the :class:`SafetyFilter` (module docstring).

    Args (beyond :class:`PotentialField`'s): ``horizon``, ``candidates``, ``sigma`` of the
    :class:`SafetyFilter`.
    """

    horizon: int = 8
    candidates: int = 64
    sigma: float = 0.8
    name: str = "predictive-field"

    def reset(self, env: Any, seed: int | None = None) -> None:
        super().reset(env, seed)
        self._filter = SafetyFilter(self.horizon, self.candidates, self.sigma)
        self._filter.reset(self._sim, self._model, seed)

    def act(self, obs: np.ndarray) -> np.ndarray:
        n = self._sim.n_robots
        nominal = super().act(obs).reshape(n, -1).astype(np.float64)
        chosen, _ = self._filter.filter(nominal)
        return chosen.astype(np.float32).reshape(-1)


@dataclass
class PredictiveDetour(PredictiveField):
    """:class:`PredictiveField` with the obstacle detour (``k_vortex = 1``), the teacher for
    every fleet size. Without the detour the filter holds a fleet that meets a tree head-on
    still in front of it until the time limit, most often with 3 robots, whose single triangle
    of links leaves no way to pass a trunk between them: on 10 training maps of
    ``RandomForest-v1`` (ring sensor) it reaches 9, 10, 8, 9 of 10 with 3, 4, 6, 8 robots
    against 5, 9, 8, 8 without (docs/learning.md). Not the default of ``predictive-field``: the
    detour costs that one a map it solved (seed 300039, ``tests/test_controllers.py``).
    """

    k_vortex: float = 1.0
    name: str = "predictive-detour"


@dataclass
class PredictiveEscape(PredictiveDetour):
    """:class:`PredictiveDetour` that calls the planner when the fleet stalls: the teacher for
    3 robots. The field's local minima are fleets split round trunks (a line of robots across
    the way, each link through a gap, ``lambda2`` about 1): the goal pull, scaled down by the
    connectivity margin, balances the ascent of ``lambda2`` and the trees' repulsion, and the
    fleet stands still until the time limit (``predictive-detour`` on 11 of 20 validation maps
    at 3 robots). When the fleet's centroid has come less than ``stall_distance``
    closer to the goal formation's in the last ``stall_steps`` steps, the planner expert
    (:class:`~baselines.policies.expert.ExpertPolicy`, ``clock="progress"``) plans from the
    current configuration and its tracker drives the fleet for the rest of the episode; when
    that plan fails, the field goes on and the next stall plans again (at most ``max_plans``).
    The tracker steers only horizontally: the climb is the field's, and the command passes the
    same safety filter as the field's. The planner's paths climb and sink at random (a 3D
    search), which the field never does; a student that learned the climbs from the 3-robot
    labels flew out of bounds at every fleet size.

    Its action is a function of the state until the first stall; after it, of the plan, whose
    planner seed comes from the reset seed and the number of plans (deterministic).
    """

    stall_steps: int = 100
    stall_distance: float = 0.3
    max_plans: int = 3
    name: str = "predictive-escape"

    def reset(self, env: Any, seed: int | None = None) -> None:
        from baselines.policies.expert import ExpertConfig, ExpertPolicy

        super().reset(env, seed)
        self._env, self._seed = env, 0 if seed is None else int(seed)
        self._expert = ExpertPolicy(ExpertConfig(clock="progress", max_plans=self.max_plans))
        self._tracking, self._plans, self._recent = False, 0, []

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self._tracking:
            return self._track(obs)
        centre = self._sim.state.q[:, :3].mean(axis=0)
        self._recent.append(float(np.linalg.norm(centre - self._goal_centre)))
        if len(self._recent) > self.stall_steps:
            progress = self._recent.pop(0) - self._recent[-1]
            if progress < self.stall_distance and self._plans < self.max_plans:
                self._recent.clear()
                self._plans += 1
                self._expert.reset(self._env, self._seed * 100 + self._plans)
                if self._expert.trajectory is not None:
                    self._tracking = True
                    return self._track(obs)
        return super().act(obs)

    def _track(self, obs: np.ndarray) -> np.ndarray:
        """The planner's tracker, horizontally, with the field's climb, behind the filter."""
        n = self._sim.n_robots
        command = self._expert.act(obs, replan=True).reshape(n, -1).astype(np.float64)
        if not self._sim.planar:
            command[:, 2] = PotentialField.act(self, obs).reshape(n, -1)[:, 2]
        chosen, _ = self._filter.filter(command)
        return chosen.astype(np.float32).reshape(-1)


def _predict_configs(
    sim: Any, commands: np.ndarray, horizon: int, hold: int | None = None
) -> np.ndarray:
    """Configurations (K, H, N, 4) of the fleet under K commands (K, N, A), each held for
    ``hold`` steps (``None``: all ``horizon``) and then zero (braking). Once braking has
    stopped every robot, the later configurations would all equal the last: the path ends
    there (H < ``horizon``), which leaves every check on it unchanged.

    Every drive tracks its velocity set point under an acceleration bound, from the fleet's
    current velocity, as ``kinematic3d``'s integrator does (exactly, for ``kinematic3d``). The
    planar drives' set point is the commanded world-frame velocity (holonomic) or the forward
    speed along the predicted heading (diff drive); contacts are ignored.
    """
    from gcm_env.dynamics.kinematic3d import _integrate_kernel, rollout_kernel

    dyn = sim.dynamics
    k, n, a_dim = commands.shape
    hold = horizon if hold is None else int(hold)
    q = np.repeat(sim.state.q[None], k, axis=0).reshape(-1, 4)
    v = np.repeat(np.asarray(dyn.velocity, dtype=np.float64)[None], k, axis=0).reshape(-1, 3)
    w = np.repeat(np.asarray(dyn.yaw_rate, dtype=np.float64)[None], k, axis=0).reshape(-1)
    c = np.ascontiguousarray(commands.reshape(-1, a_dim), dtype=np.float64)
    if a_dim == 4:  # kinematic3d: its own step, every step in one compiled call
        steps = np.empty((horizon, k * n, 4))
        done = rollout_kernel(q, v, w, c, hold, steps, *dyn._kernel_args)
        return steps[:done].reshape(done, k, n, 4).transpose(1, 0, 2, 3)
    out = np.empty((k, horizon, n, 4))
    dt = float(dyn.dt)
    limits = (dt, float(dyn.v_max), dyn.a_max * dt, float(dyn.yaw_rate_max), dyn.yaw_acc_max * dt)
    a = np.zeros((len(c), 4))
    for t in range(horizon):
        if t == hold:
            c = np.zeros_like(c)
        if a_dim == 3:  # holonomic: (vx, vy, yaw rate)
            a[:, 0], a[:, 1], a[:, 3] = c[:, 0], c[:, 1], c[:, 2]
        else:  # diff drive: (forward speed, yaw rate)
            a[:, 0], a[:, 1], a[:, 3] = (
                c[:, 0] * np.cos(q[:, 3]),
                c[:, 0] * np.sin(q[:, 3]),
                c[:, 1],
            )
        _integrate_kernel(q, v, w, a, *limits)
        out[:, t] = q.reshape(k, n, 4)
        if t >= hold and not v.any():
            return out[:, : t + 1]
    return out


#: The controllers ``gcm evaluate`` knows by name.
CONTROLLERS = {
    "go-to-goal": GoToGoal,
    "gradient": GradientAscent,
    "potential-field": PotentialField,
    "predictive-field": PredictiveField,
    "predictive-detour": PredictiveDetour,
    "predictive-escape": PredictiveEscape,
}
