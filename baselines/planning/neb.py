"""The paper's modified Nudged Elastic Band (NEB) path smoother.

Solana, Furci, Cortés, Franchi, "Multi-Robot Path Planning with Maintenance of Generalized
Connectivity", MRS 2017, section VI, which adapts Jónsson, Mills, Jacobsen 1998 ("Nudged elastic
band method for finding minimum energy paths of transitions"). The project's reading is
``docs/gcm-model.md`` section 6.

For robot ``i`` at interior waypoint ``k`` with positions ``p_c`` (at ``k``), ``p_p`` (at
``k - 1``) and ``p_n`` (at ``k + 1``), ``tau = (p_n - p_p) / |p_n - p_p|``:

* ``F1 = K1 * d_s``: the lowest-cost of ``2 pi / beta_bar`` vectors of length ``delta_bar`` (see
  ``step_shrink`` below) in the plane perpendicular to ``tau`` (zero when none is cheaper than
  ``p_c``), eq. (4);
* ``F2 = K2 * K_is * F_is_par`` with ``F_is = (p_p - p_c) + (p_n - p_c)`` and ``K_is`` of
  eq. (5);
* ``F3 = K3 * f(phi) * F_is_perp`` with ``f`` of eq. (8), ``phi`` the angle between
  ``p_p - p_c`` and ``p_c - p_n``;
* Algorithm 1: ``F = F1 + F2 + F3``; while the cost at ``p_c + F`` is higher than at ``p_c``,
  ``F2`` and ``F3`` lose ``1/n_max`` of their size, at most ``n_max`` times; ``F = 0`` if the cost
  is still higher. The paper's loop condition "``c' > c_c`` or ``n < n_max``" is read as "and"
  (with "or" the loop would always shrink ``F2`` and ``F3`` to zero).

"The cost of waypoint ``k`` with robot ``i`` moved to ``p``" is the fleet cost ``c(q)`` of the
whole configuration ``q_k`` with only robot ``i``'s position replaced. Every candidate of one move
(the ``2 pi / beta_bar`` F1 directions and, speculatively for each possible F1 outcome, the
``n_max`` Algorithm-1 reductions) goes into **one** batched model call; the cost of every waypoint
is cached and updated when a move is applied, so ``cost(p_c)`` is never recomputed. A move that
was null is not recomputed while nothing it depends on (waypoints ``k - 1``, ``k``, ``k + 1`` and
its F1 length) has changed: it would be null again, so this is exact and keeps late sweeps cheap.

Departures from the paper (each a parameter or documented choice; ``NEBParams.paper()`` gives
the literal method):

* **Local-path acceptance** (``accept="local_path"``, default): a move is also refused when the
  cost integral ``sum c ds`` over the two local paths that join the moved waypoint to its
  neighbours would grow (the objective's ``motion_cost`` on the same configurations the
  validity check evaluates, so it costs no extra model call). With the paper's rule alone
  (``accept="waypoint"``) every waypoint drifts to a low-cost formation by fixed ``delta_bar``
  jumps while the local paths between waypoints zig-zag, and the robots' paths grow longer;
  the integral condition keeps the raw path's length (figures: docs/results.md, Table II,
  "Default NEB vs paper-literal").
* **Shrinking F1 search length** (``step_shrink=0.5``, default): after a null or refused move of
  robot ``i`` at waypoint ``k`` its search length is halved (down to ``min_step``), so later
  sweeps refine instead of repeating the same failed ``delta_bar`` jumps (the paper's fixed
  length is ``step_shrink=1``).
* A move is also refused (``F = 0``) when the moved waypoint or a local path to either neighbour
  would be invalid at the checking resolution (``docs/gcm-model.md`` section 6); candidates that
  are invalid as configurations (e.g. out of bounds) count as infinitely costly. Validity, the
  resolution and the bounds (the planner's margin included) are those of the planner's
  :class:`~baselines.planning.validity.ValidityChecker` the smoother is given, so it accepts
  exactly what the planner accepts.
* One iteration is one sweep over all robots (in an order drawn from the ``rng``) and, for each,
  all interior waypoints in path order; each move is applied before the next one is computed.
* The raw path is first resampled so that no robot moves more than ``resample_step`` (default
  ``delta_bar``) between consecutive waypoints; the inserted points lie on the raw local paths.
* When ``|p_n - p_p|`` is zero (the robot does not move there), ``tau`` is taken as the vertical
  axis, so F1 searches the horizontal plane.
* Yaw is never changed by the smoother.
* On a planar space (the checker's ``space.fixed_height``, ground robots) the forces lose their
  vertical component and the F1 search plane perpendicular to ``tau`` becomes the horizontal
  line perpendicular to it: the candidates are the two horizontal normals (an extension of the
  paper, which is 3D).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from baselines.planning.compiled import COUNTERS, compiled_model_args, robot_pass
from baselines.planning.cost import GCMObjective
from baselines.planning.shortcut import path_segment_costs
from baselines.planning.space import segment_configs, wrap_angle
from baselines.planning.validity import ValidityChecker

__all__ = [
    "NEBParams",
    "NEBResult",
    "NEBSmoother",
    "f_phi",
    "k_is",
    "neb_forces",
    "resample_path",
]


ACCEPT_RULES = ("waypoint", "local_path")


@dataclass(frozen=True)
class NEBParams:
    """Parameters of the modified NEB.

    ``NEBParams()`` is this project's method: the paper's section VII-A.3 values for the
    forces and search, with local-path acceptance and a shrinking F1 length (see the module's
    departures); ``NEBParams.paper()`` is the paper's literal method.

    Attributes:
        K1: weight of the local-search force F1 (eq. 4), > 0.
        K2: weight of the bounded spring force F2 (eq. 6), >= 0.
        K3: weight of the straightening force F3 (eq. 7), >= 0.
        beta_bar: angle between the F1 search directions, rad; ``2 pi / beta_bar`` directions.
        delta_bar: length of the F1 search directions, m.
        n_max: maximum number of F2/F3 reductions in Algorithm 1, >= 1.
        resample_step: resample the input so that no robot moves more than this between
            consecutive waypoints, m; ``None`` means ``delta_bar``; ``0`` disables resampling.
        accept: ``"local_path"`` (default: a move is kept when the moved waypoint's cost does
            not grow, its local paths stay valid and the cost integral over the two adjacent
            local paths does not grow) or ``"waypoint"`` (the paper's rule, without the
            integral condition).
        step_shrink: factor in ``(0, 1]`` applied to the F1 search length of a (robot, waypoint)
            after each move of it that is null or refused (default 0.5; 1 is the paper's fixed
            ``delta_bar``).
        min_step: smallest F1 search length, m.

    The checking resolution, the bounds and whether the robots stay on a plane are no
    parameters: the smoother reads them from the checker it is given.
    """

    K1: float = 1.0
    K2: float = 1.5
    K3: float = 0.5
    beta_bar: float = math.pi / 4
    delta_bar: float = 0.5
    n_max: int = 3
    resample_step: float | None = None
    accept: str = "local_path"
    step_shrink: float = 0.5
    min_step: float = 0.05

    @classmethod
    def paper(cls, **overrides: float) -> NEBParams:
        """The paper's literal method: waypoint-cost acceptance and a fixed F1 length."""
        return cls(**({"accept": "waypoint", "step_shrink": 1.0} | overrides))

    def __post_init__(self) -> None:
        checks = {
            "K1": self.K1 > 0,
            "K2": self.K2 >= 0,
            "K3": self.K3 >= 0,
            "beta_bar": 0 < self.beta_bar <= math.pi,
            "delta_bar": self.delta_bar > 0,
            "n_max": int(self.n_max) == self.n_max and self.n_max >= 1,
            "resample_step": self.resample_step is None or self.resample_step >= 0,
            "accept": self.accept in ACCEPT_RULES,
            "step_shrink": 0 < self.step_shrink <= 1,
            "min_step": 0 < self.min_step <= self.delta_bar,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"NEBParams.{name} = {getattr(self, name)!r} is out of range")

    @property
    def n_directions(self) -> int:
        """Number of F1 search directions, ``round(2 pi / beta_bar)``."""
        return max(1, int(round(2 * math.pi / self.beta_bar)))


@dataclass
class NEBResult:
    """Outcome of a smoothing run.

    Attributes:
        path: smoothed path, ``(M, N, 4)`` (after resampling; endpoints unchanged).
        waypoint_costs: cost of every waypoint of ``path``, ``(M,)``.
        iterations: completed sweeps.
        moves_tried: (robot, waypoint) moves computed.
        moves_applied: moves with a non-zero displacement that were applied.
        moves_refused_invalid: non-zero moves refused because a local path would be invalid.
        moves_refused_local_cost: non-zero moves refused because the cost integral of the two
            adjacent local paths would grow (``accept="local_path"`` only).
        moves_skipped: moves not recomputed because they were null and nothing they depend on
            (the three waypoints, the F1 search length) changed since; exact, not a heuristic.
        model_calls: batched model calls made.
        time_s: wall time, s.
        cost_history: mean waypoint cost before the first and after every sweep.
    """

    path: np.ndarray
    waypoint_costs: np.ndarray
    iterations: int = 0
    moves_tried: int = 0
    moves_applied: int = 0
    moves_refused_invalid: int = 0
    moves_refused_local_cost: int = 0
    moves_skipped: int = 0
    model_calls: int = 0
    time_s: float = 0.0
    cost_history: list[float] = field(default_factory=list)


# --------------------------------------------------------------------------- local paths


def resample_path(path: np.ndarray, max_step: float) -> np.ndarray:
    """Insert waypoints so that no robot moves more than ``max_step`` between neighbours.

    Inserted points lie on the straight local paths (yaw on the shortest arc); the original
    waypoints are kept. Segments where no robot moves are dropped (duplicates removed).

    Args:
        path: ``(M, N, 4)``.
        max_step: m, > 0.

    Returns:
        ``(M', N, 4)`` with ``M' >= 2`` when ``M >= 2``.
    """
    if max_step <= 0:
        raise ValueError(f"max_step = {max_step!r} must be > 0")
    path = np.asarray(path, dtype=float)
    out = [path[0]]
    for k in range(len(path) - 1):
        qa, qb = path[k], path[k + 1]
        d = float(np.max(np.linalg.norm(qb[:, :3] - qa[:, :3], axis=1)))
        dyaw = float(np.max(np.abs(wrap_angle(qb[:, 3] - qa[:, 3]))))
        if d == 0.0 and dyaw == 0.0:
            continue
        n = max(1, math.ceil(d / max_step - 1e-9))
        sub = segment_configs(qa, qb, d / n if d > 0 else 1.0)
        out.extend(sub[1:])
    if len(out) == 1 and len(path) > 1:
        out.append(path[-1])
    res = np.array(out)
    res[-1] = path[-1]  # exact endpoint (no interpolation round-off)
    return res


# --------------------------------------------------------------------------- forces


def f_phi(phi: float | np.ndarray) -> float | np.ndarray:
    """The paper's eq. (8): ``1/2 + 1/2 cos(pi cos(pi sin(phi/2) / 2))``.

    ``f(0) = 0`` (a straight path is not straightened), ``f(pi) = 1`` (a reversal is).
    """
    return 0.5 + 0.5 * np.cos(np.pi * np.cos(np.pi * np.sin(np.asarray(phi) / 2.0) / 2.0))


def k_is(p_p: np.ndarray, p_c: np.ndarray, p_n: np.ndarray) -> float:
    """The paper's eq. (5): the bound ``K_is`` of the spring force.

    ``min(|(p_n - p_c).tau|, |(p_c - p_p).tau|) / |p_n - p_p| + 1/2`` when
    ``|F_is| > |p_n - p_p|``, else 1 (``d_cn||`` and ``d_pc||`` read as the components along
    ``tau``).
    """
    d_pn = float(np.linalg.norm(p_n - p_p))
    f_is = (p_p - p_c) + (p_n - p_c)
    if d_pn == 0.0 or float(np.linalg.norm(f_is)) <= d_pn:
        return 1.0
    tau = (p_n - p_p) / d_pn
    return min(abs(float((p_n - p_c) @ tau)), abs(float((p_c - p_p) @ tau))) / d_pn + 0.5


def _tangent_basis(p_p: np.ndarray, p_n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``tau`` and an orthonormal basis ``(u, v)`` of the plane perpendicular to it."""
    t = p_n - p_p
    n = math.sqrt(float(t @ t))
    tau = t / n if n > 1e-12 else np.array([0.0, 0.0, 1.0])
    ref = (0.0, 0.0, 1.0) if abs(tau[2]) < 0.9 else (1.0, 0.0, 0.0)
    u = _cross(tau, ref)
    u /= np.linalg.norm(u)
    v = _cross(tau, u)
    return tau, u, v


def _cross(a, b) -> np.ndarray:
    """``np.cross`` of two 3-vectors, the same products and differences without its overhead."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


@functools.lru_cache(maxsize=64)
def _circle(n: int, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """``cos`` and ``sin`` of the F1 direction angles ``k * beta``, ``(n, 1)`` each (read-only)."""
    ang = np.arange(n) * beta
    cos_a, sin_a = np.cos(ang)[:, None], np.sin(ang)[:, None]
    cos_a.setflags(write=False)
    sin_a.setflags(write=False)
    return cos_a, sin_a


def neb_forces(
    p_p: np.ndarray,
    p_c: np.ndarray,
    p_n: np.ndarray,
    params: NEBParams,
    step: float | None = None,
    *,
    planar: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The F1 search directions and the forces F2, F3 at one point.

    Args:
        p_p, p_c, p_n: previous, current and next position of the robot, ``(3,)`` m.
        params: NEB parameters.
        step: length of the search directions, m (default ``params.delta_bar``).
        planar: the robot stays on its horizontal plane: horizontal forces, and the two
            horizontal normals of ``tau`` as the F1 candidates.

    Returns:
        ``(dirs (S, 3), F2 (3,), F3 (3,))``: ``dirs`` are the ``K1 * d_s`` candidates for F1
        (length ``K1 * step``, perpendicular to ``tau``).
    """
    length = params.delta_bar if step is None else step
    if planar:
        flat = np.array([1.0, 1.0, 0.0])
        p_p, p_c, p_n = p_p * flat, p_c * flat, p_n * flat
        tau, _, _ = _tangent_basis(p_p, p_n)
        normal = np.array([-tau[1], tau[0], 0.0])
        dirs = params.K1 * length * np.stack([normal, -normal])
    else:
        tau, u, v = _tangent_basis(p_p, p_n)
        cos_a, sin_a = _circle(params.n_directions, params.beta_bar)
        dirs = params.K1 * length * (cos_a * u + sin_a * v)
    f_is = (p_p - p_c) + (p_n - p_c)
    f_par = float(f_is @ tau) * tau
    f_perp = f_is - f_par
    a, b = p_p - p_c, p_c - p_n
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    phi = (
        0.0 if na == 0.0 or nb == 0.0 else math.acos(max(-1.0, min(1.0, float(a @ b) / (na * nb))))
    )
    f2 = params.K2 * k_is(p_p, p_c, p_n) * f_par
    f3 = params.K3 * float(f_phi(phi)) * f_perp
    return dirs, f2, f3


# --------------------------------------------------------------------------- the smoother


@dataclass
class _Run:
    """The bookkeeping of one :meth:`NEBSmoother.smooth` call on one (prepared) path.

    Attributes:
        step: F1 search length of each (waypoint, robot), m, ``(M, N)``.
        version: how many moves of each waypoint were applied, ``(M,)``.
        has_null, null_ver, null_step: per waypoint and robot, the key of its last null or
            refused move (if ``has_null``): the versions of waypoints ``k - 1, k, k + 1``
            ``(M, N, 3)`` and the search length then ``(M, N)``.
        seg_integral: the objective's ``motion_cost`` of each local path, ``(M - 1,)``.
    """

    step: np.ndarray
    version: np.ndarray
    has_null: np.ndarray
    null_ver: np.ndarray
    null_step: np.ndarray
    seg_integral: np.ndarray

    @classmethod
    def start(cls, n_waypoints: int, n_robots: int, delta_bar: float, seg_integral) -> _Run:
        return cls(
            step=np.full((n_waypoints, n_robots), delta_bar),
            version=np.zeros(n_waypoints, dtype=np.int64),
            has_null=np.zeros((n_waypoints, n_robots), dtype=bool),
            null_ver=np.zeros((n_waypoints, n_robots, 3), dtype=np.int64),
            null_step=np.zeros((n_waypoints, n_robots)),
            seg_integral=np.array(seg_integral, dtype=float),
        )

    def key(self, k: int, i: int) -> tuple[int, int, int, float]:
        """What the move of robot ``i`` at waypoint ``k`` depends on."""
        v = self.version
        return int(v[k - 1]), int(v[k]), int(v[k + 1]), float(self.step[k, i])

    def was_null(self, k: int, i: int, key: tuple) -> bool:
        """Whether the last null move of robot ``i`` at ``k`` had this key."""
        v0, v1, v2, step = key
        nv = self.null_ver[k, i]
        return bool(
            self.has_null[k, i]
            and nv[0] == v0
            and nv[1] == v1
            and nv[2] == v2
            and self.null_step[k, i] == step
        )


class NEBSmoother:
    """Modified NEB smoother of the paper (section VI), never making a path invalid.

    Args:
        checker: the planner's :class:`~baselines.planning.validity.ValidityChecker`; its
            bounds (the planner's margin included), its resolution and its space's plane (a
            planar scenario) are the smoother's.
        objective: the planner's :class:`~baselines.planning.cost.GCMObjective`; its
            ``motion_cost`` is the local-path cost of the ``local_path`` acceptance rule.
        params: NEB parameters (the paper's values with the departures listed above;
            ``NEBParams.paper()`` is the literal method).
        compiled: make each robot's moves of a sweep in one compiled call
            (:mod:`baselines.planning.compiled`) where the model allows it (a
            :class:`~gcm_env.connectivity.GCMModel` of at most 12 robots, the project's checker
            and objective); the path is bit for bit the one of the Python moves, which
            ``compiled=False`` forces (the reference the tests compare with).

    Example:
        >>> smoother = NEBSmoother(problem.checker, problem.objective)     # doctest: +SKIP
        >>> res = smoother.smooth(raw_path, 10, np.random.default_rng(0))  # doctest: +SKIP
    """

    def __init__(
        self,
        checker: ValidityChecker,
        objective: GCMObjective,
        params: NEBParams | None = None,
        *,
        compiled: bool = True,
    ) -> None:
        self.checker = checker
        self.objective = objective
        self.params = params if params is not None else NEBParams()
        self.compiled = compiled
        self.planar = checker.space.fixed_height is not None
        n_max = self.params.n_max
        self._shrink_scale = 1.0 - np.arange(n_max) / n_max

    # -- model access ------------------------------------------------------------------

    def _cost_valid(self, q: np.ndarray) -> np.ndarray:
        """Cost of ``q (B, N, 4)`` with ``inf`` where the checker finds it invalid."""
        ev = self.checker.evaluate(q)
        return np.where(np.asarray(ev.valid, dtype=bool), np.asarray(ev.cost, dtype=float), np.inf)

    def _cost_valid_moved(self, q: np.ndarray, robot: int, positions: np.ndarray) -> np.ndarray:
        """:meth:`_cost_valid` of ``q`` (N, 4) with robot ``robot`` at each of ``positions``."""
        ev = self.checker.evaluate_moved(q, robot, positions)
        return np.where(np.asarray(ev.valid, dtype=bool), np.asarray(ev.cost, dtype=float), np.inf)

    # -- one move ----------------------------------------------------------------------

    def _move(
        self, run: _Run, path: np.ndarray, costs: np.ndarray, i: int, k: int, stats: NEBResult
    ) -> None:
        """Compute and (if allowed) apply the move of robot ``i`` at waypoint ``k``."""
        prm = self.params
        key = run.key(k, i)
        if run.was_null(k, i, key):
            # Nothing this move depends on changed since it was null: it would be null again.
            stats.moves_skipped += 1
            return
        p_p, p_c, p_n = path[k - 1, i, :3], path[k, i, :3], path[k + 1, i, :3]
        dirs, f2, f3 = neb_forces(p_p, p_c, p_n, prm, key[3], planar=self.planar)
        shrink = self._shrink_scale  # F2, F3 scale for n = 0..n_max-1
        # Candidates: the S F1 directions first; then, for the F1 outcome they select, the
        # n_max Algorithm-1 displacements F1 + shrink_n (F2 + F3). Each configuration's cost
        # is independent of the others in a batch, so evaluating only the outcome's n_max
        # (not all S + 1 outcomes' speculatively) gives the same costs with fewer model calls.
        c = self._cost_valid_moved(path[k], i, p_c + dirs)
        stats.model_calls += 1
        stats.moves_tried += 1
        c_c = costs[k]
        # F1: the lowest-cost direction if cheaper than p_c.
        j = int(np.argmin(c))
        opt, c_f1 = (j + 1, c[j]) if c[j] < c_c else (0, c_c)
        # Algorithm 1 with "and": first n with cost(p_c + F) <= c_c; at n = n_max, F = F1.
        f1 = dirs[opt - 1] if opt else np.zeros(3)  # option 0: F1 = 0
        alg_disp = f1 + shrink[:, None] * (f2 + f3)
        alg = self._cost_valid_moved(path[k], i, p_c + alg_disp)
        ok = np.nonzero(alg <= c_c)[0]
        if len(ok):
            n = int(ok[0])
            move, c_new = alg_disp[n], alg[n]
        else:
            move, c_new = f1, c_f1
        if not np.any(move):
            self._shrink(run, k, i, key)
            return
        q_new = path[k].copy()
        q_new[i, :3] = p_c + move
        r = self.checker.resolution
        chunks = [segment_configs(path[k - 1], q_new, r), segment_configs(q_new, path[k + 1], r)]
        ok, integ = self._move_segments(chunks, (costs[k - 1], c_new, costs[k + 1]))
        stats.model_calls += 1
        if not bool(np.all(ok)):
            stats.moves_refused_invalid += 1
            self._shrink(run, k, i, key)
            return
        if prm.accept == "local_path":
            before = run.seg_integral[k - 1] + run.seg_integral[k]
            if integ[0] + integ[1] > before * (1.0 + 1e-12):
                stats.moves_refused_local_cost += 1
                self._shrink(run, k, i, key)
                return
        run.seg_integral[k - 1 : k + 1] = integ
        run.version[k] += 1
        path[k, i, :3] = q_new[i, :3]
        costs[k] = c_new
        stats.moves_applied += 1

    def _shrink(self, run: _Run, k: int, i: int, key: tuple) -> None:
        """Record the null move ``key`` of robot ``i`` at waypoint ``k``; shorten its F1 length."""
        prm = self.params
        run.has_null[k, i] = True
        run.null_ver[k, i] = key[:3]
        run.null_step[k, i] = key[3]
        if prm.step_shrink < 1.0:
            run.step[k, i] = max(prm.min_step, run.step[k, i] * prm.step_shrink)

    def _move_segments(
        self, chunks: list[np.ndarray], ends: tuple[float, float, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Validity and ``objective.motion_cost`` of a move's two local paths ``a -> q -> b``.

        Args:
            chunks: the two local paths' checked configurations, both ends included
                (``segment_configs`` gives the waypoints' positions exactly at ``t = 0, 1``).
            ends: the costs of ``a``, ``q`` and ``b`` (valid, so finite): only the
                configurations between them are evaluated.

        Returns:
            ``(valid (2,), cost (2,))``, the cost ``inf`` where invalid.
        """
        c0, c1 = chunks
        n0 = len(c0) - 2
        inner = np.concatenate([c0[1:-1], c1[1:-1]])
        c = self._cost_valid(inner) if len(inner) else np.zeros(0)
        ca, cq, cb = ends
        cs = (
            np.concatenate([[ca], c[:n0], [cq]]),
            np.concatenate([[cq], c[n0:], [cb]]),
        )
        ok = np.array([bool(np.all(np.isfinite(ck))) for ck in cs])
        integ = np.array(
            [
                self.objective.motion_cost(q, np.where(np.isfinite(ck), ck, 0.0))
                for q, ck in zip(chunks, cs, strict=True)
            ]
        )
        return ok, np.where(ok, integ, np.inf)

    # -- the compiled moves ---------------------------------------------------------------

    def _kernel_args(self, n_robots: int) -> tuple | None:
        """The fixed arguments of :func:`~baselines.planning.compiled.robot_pass`, or None
        where it does not apply (the Python moves are then made)."""
        model_args = compiled_model_args(self.checker, self.objective, n_robots)
        if not self.compiled or model_args is None:
            return None
        prm = self.params
        cos_a, sin_a = _circle(prm.n_directions, prm.beta_bar)
        fprm = np.array([prm.K1, prm.K2, prm.K3, prm.step_shrink, prm.min_step])
        return (
            fprm,
            np.ascontiguousarray(cos_a[:, 0]),
            np.ascontiguousarray(sin_a[:, 0]),
            np.ascontiguousarray(self._shrink_scale),
            self.planar,
            prm.accept == "local_path",
            *model_args,
        )

    def warm_up(self, path: np.ndarray) -> None:
        """Compile (or load) the compiled moves for this checker's types: robot 0's pass over
        ``path`` (M >= 3, N, 4) with zero waypoint costs, so every move is null and nothing
        is written back; nothing where the Python moves would run."""
        args = self._kernel_args(path.shape[1])
        if args is not None:
            work, costs = np.array(path, dtype=float), np.zeros(len(path))
            run = _Run.start(
                len(work), work.shape[1], self.params.delta_bar, np.zeros(len(work) - 1)
            )
            self._robot_pass(args, run, work, costs, 0, NEBResult(work, costs))

    def _robot_pass(self, args: tuple, run: _Run, path, costs, i: int, res: NEBResult) -> None:
        """Robot ``i``'s moves at every interior waypoint, compiled; counts into ``res``."""
        counters = np.zeros(len(COUNTERS), dtype=np.int64)
        robot_pass(
            path, costs, run.step, run.version, run.has_null, run.null_ver, run.null_step,
            run.seg_integral, i, *args, counters,
        )  # fmt: skip
        for name, v in zip(COUNTERS, counters.tolist(), strict=True):
            if name == "n_evaluations":
                self.checker.n_evaluations += v
            else:
                setattr(res, name, getattr(res, name) + v)

    # -- public ------------------------------------------------------------------------

    def prepare(self, path: np.ndarray, deadline: float | None = None) -> np.ndarray:
        """Resample ``path`` as the smoother does before its first sweep.

        Raw segments whose resampled pieces fail the validity check (a discretisation artefact of
        checking at different points) are kept whole.

        Args:
            path: ``(M, N, 4)``, M >= 2.
            deadline: a ``time.perf_counter()`` value past which the remaining segments are
                kept whole (``None``: none).

        Returns:
            ``(M', N, 4)``.
        """
        path = np.array(path, dtype=float)
        if path.ndim != 3 or path.shape[-1] != 4 or len(path) < 2:
            raise ValueError(f"path must have shape (M >= 2, N, 4), got {path.shape}")
        step = (
            self.params.delta_bar
            if self.params.resample_step is None
            else self.params.resample_step
        )
        if step == 0:
            return path
        pieces = [path[:1]]
        for k in range(len(path) - 1):
            if deadline is not None and time.perf_counter() > deadline:
                pieces.append(path[k + 1 :])
                break
            sub = resample_path(path[k : k + 2], step)
            if len(sub) > 2 and not self.checker.check_path(sub)[0]:
                sub = path[k : k + 2]
            pieces.append(sub[1:])
        return np.concatenate(pieces)

    def smooth(
        self,
        path: np.ndarray,
        n_iters: int,
        rng: np.random.Generator,
        *,
        time_limit: float | None = None,
        callback: Callable[[int, NEBResult], None] | None = None,
        stop: Callable[[], bool] | None = None,
    ) -> NEBResult:
        """Run ``n_iters`` NEB sweeps on ``path``.

        Args:
            path: raw path ``(M, N, 4)`` whose local paths the checker finds valid.
            n_iters: number of sweeps (iterations), >= 0.
            rng: source of the robot order of each sweep.
            time_limit: stop once this wall time has passed, s (``None``: no limit); checked
                while resampling (the rest of the path is then kept whole, and no sweep runs)
                and after every move (a cut sweep is not counted).
            callback: called as ``callback(iteration, result)`` after every sweep.
            stop: polled after every move and every sweep; returning True ends the
                smoothing (Ctrl-C).

        Returns:
            The smoothed path and statistics. Its endpoints equal the input's and every local
            path of the input that was valid stays valid.
        """
        if n_iters < 0:
            raise ValueError(f"n_iters = {n_iters!r} must be >= 0")
        t0 = time.perf_counter()
        work = self.prepare(path, deadline=None if time_limit is None else t0 + time_limit)
        n_robots = work.shape[1]
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            # out of time while resampling (a large fleet): the resampled path, every piece
            # of it checked, and no sweep
            res = NEBResult(path=work, waypoint_costs=np.asarray(self.objective.cost(work)))
            res.time_s = time.perf_counter() - t0
            return res
        costs = self._cost_valid(work)
        if not np.all(np.isfinite(costs)):
            bad = np.nonzero(~np.isfinite(costs))[0].tolist()
            raise ValueError(f"path waypoints {bad[:10]} are invalid configurations")
        seg_ok, seg_integral = path_segment_costs(self.checker, self.objective, work)
        if not np.all(seg_ok):
            bad = np.nonzero(~seg_ok)[0].tolist()
            raise ValueError(
                f"local paths {bad[:10]} of the path are invalid at resolution "
                f"{self.checker.resolution} m (the smoother needs a valid path)"
            )
        run = _Run.start(len(work), n_robots, self.params.delta_bar, seg_integral)
        res = NEBResult(path=work, waypoint_costs=costs, model_calls=3)
        res.cost_history.append(float(np.mean(costs)))

        def out_of_budget() -> bool:
            if time_limit is not None and time.perf_counter() - t0 > time_limit:
                return True
            return stop is not None and bool(stop())

        kernel = self._kernel_args(n_robots)
        for it in range(n_iters):
            cut = False
            for i in rng.permutation(n_robots):
                if kernel is not None:  # polled after each robot's pass
                    self._robot_pass(kernel, run, work, costs, int(i), res)
                    cut = out_of_budget()
                else:
                    for k in range(1, len(work) - 1):
                        self._move(run, work, costs, int(i), k, res)
                        # A sweep of a large fleet is long (N x M moves): polled after each move.
                        if out_of_budget():
                            cut = True
                            break
                if cut:
                    break
            if cut:  # the sweep is cut short; every move made kept the path valid
                res.cost_history.append(float(np.mean(costs)))
                break
            res.iterations = it + 1
            res.cost_history.append(float(np.mean(costs)))
            if callback is not None:
                callback(it + 1, res)
            if time_limit is not None and time.perf_counter() - t0 > time_limit:
                break
            if stop is not None and stop():
                break
        res.time_s = time.perf_counter() - t0
        return res
