"""The paper's modified Nudged Elastic Band (NEB) path smoother.

Solana, Furci, Cortés, Franchi, "Multi-Robot Path Planning with Maintenance of Generalized
Connectivity", MRS 2017, section VI, which adapts Jónsson, Mills, Jacobsen 1998 ("Nudged elastic
band method for finding minimum energy paths of transitions"). The project's reading is
``gcm-model.md`` section 6.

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
  neighbours would grow (computed from the same configurations the validity check evaluates, so
  it costs no extra model call). With the paper's rule alone (``accept="waypoint"``) every
  waypoint drifts to a low-cost formation by fixed ``delta_bar`` jumps while the local paths
  between waypoints zig-zag: on ``academic`` the robots' paths grew 2.3-fold and turned by 80
  degrees per waypoint, although the average cost fell as much. The integral condition keeps
  the length about unchanged at the same cost cut.
* **Shrinking F1 search length** (``step_shrink=0.5``, default): after a null or refused move of
  robot ``i`` at waypoint ``k`` its search length is halved (down to ``min_step``), so later
  sweeps refine instead of repeating the same failed ``delta_bar`` jumps (the paper's fixed
  length is ``step_shrink=1``).
* A move is also refused (``F = 0``) when the moved waypoint or a local path to either neighbour
  would be invalid at the checking resolution (``gcm-model.md`` section 6); candidates that are
  invalid as configurations (e.g. out of bounds) count as infinitely costly.
* One iteration is one sweep over all robots (in an order drawn from the ``rng``) and, for each,
  all interior waypoints in path order; each move is applied before the next one is computed.
* The raw path is first resampled so that no robot moves more than ``resample_step`` (default
  ``delta_bar``) between consecutive waypoints; the inserted points lie on the raw local paths.
* When ``|p_n - p_p|`` is zero (the robot does not move there), ``tau`` is taken as the vertical
  axis, so F1 searches the horizontal plane.
* Yaw is never changed by the smoother.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from baselines.planning.space import segment_configs, wrap_angle
from baselines.planning.validity import ValidityChecker

__all__ = [
    "CostModel",
    "NEBParams",
    "NEBResult",
    "NEBSmoother",
    "f_phi",
    "k_is",
    "neb_forces",
    "resample_path",
    "segment_configs",
    "path_segments_valid",
]


ACCEPT_RULES = ("waypoint", "local_path")


class CostModel(Protocol):
    """What the smoother needs from a cost model (``gcm_env.connectivity.GCMModel`` fits)."""

    def cost(self, q: np.ndarray) -> np.ndarray:
        """Cost of configurations ``q`` of shape ``(B, N, 4)``; returns ``(B,)``."""
        ...

    def is_valid(self, q: np.ndarray) -> np.ndarray:
        """Validity of configurations ``q`` of shape ``(B, N, 4)``; returns ``(B,)`` bool."""
        ...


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
        resolution: checking resolution of local paths, m of motion of any robot.
        accept: ``"local_path"`` (default: a move is kept when the moved waypoint's cost does
            not grow, its local paths stay valid and the cost integral over the two adjacent
            local paths does not grow) or ``"waypoint"`` (the paper's rule, without the
            integral condition).
        step_shrink: factor in ``(0, 1]`` applied to the F1 search length of a (robot, waypoint)
            after each move of it that is null or refused (default 0.5; 1 is the paper's fixed
            ``delta_bar``).
        min_step: smallest F1 search length, m.
        planar: robots stay on their horizontal plane (ground robots, a scenario's ``planar``
            block): the forces lose their vertical component and the F1 search plane
            perpendicular to ``tau`` becomes the horizontal line perpendicular to it, so the
            candidates are the two horizontal normals (an extension of the paper, which is 3D).
    """

    K1: float = 1.0
    K2: float = 1.5
    K3: float = 0.5
    beta_bar: float = math.pi / 4
    delta_bar: float = 0.5
    n_max: int = 3
    resample_step: float | None = None
    resolution: float = 0.05
    accept: str = "local_path"
    step_shrink: float = 0.5
    min_step: float = 0.05
    planar: bool = False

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
            "resolution": self.resolution > 0,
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

# A local path is discretised by :func:`baselines.planning.space.segment_configs` (re-exported
# here), the configurations the planner's validity checker checks.


def path_segments_valid(model: CostModel, path: np.ndarray, resolution: float) -> np.ndarray:
    """Validity of every local path of ``path`` at ``resolution``, one batched model call.

    Args:
        model: provides ``is_valid(q (B, N, 4)) -> (B,)``.
        path: ``(M, N, 4)``.
        resolution: m of motion of any robot between checked configurations.

    Returns:
        ``(M - 1,)`` bool: segment ``k`` joins waypoints ``k`` and ``k + 1``.
    """
    chunks = [segment_configs(path[k], path[k + 1], resolution) for k in range(len(path) - 1)]
    if not chunks:
        return np.zeros(0, dtype=bool)
    sizes = np.array([len(c) for c in chunks])
    ok = np.asarray(model.is_valid(np.concatenate(chunks)), dtype=bool)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    return np.logical_and.reduceat(ok, starts)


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


class _CheckerModel:
    """A :class:`~baselines.planning.validity.ValidityChecker` seen through the smoother's model
    API."""

    def __init__(self, checker: ValidityChecker) -> None:
        self.checker = checker
        self.params = checker.model.params

    def cost_and_validity(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ev = self.checker.evaluate(q)
        return ev.cost, ev.valid

    def cost_and_validity_moved(
        self, q: np.ndarray, robot: int, positions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        ev = self.checker.evaluate_moved(q, robot, positions)
        return ev.cost, ev.valid

    def cost(self, q: np.ndarray) -> np.ndarray:
        return self.checker.evaluate(q).cost

    def is_valid(self, q: np.ndarray) -> np.ndarray:
        return self.checker.evaluate(q).valid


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
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The F1 search directions and the forces F2, F3 at one point.

    Args:
        p_p, p_c, p_n: previous, current and next position of the robot, ``(3,)`` m.
        params: NEB parameters.
        step: length of the search directions, m (default ``params.delta_bar``).

    Returns:
        ``(dirs (S, 3), F2 (3,), F3 (3,))``: ``dirs`` are the ``K1 * d_s`` candidates for F1
        (length ``K1 * step``, perpendicular to ``tau``).
    """
    length = params.delta_bar if step is None else step
    if params.planar:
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


class NEBSmoother:
    """Modified NEB smoother of the paper (section VI), never making a path invalid.

    Args:
        model: the planner's :class:`~baselines.planning.validity.ValidityChecker` (its bounds,
        margin
            included, and resolution are then the smoother's), or a cost model with batched
            ``cost`` and ``is_valid`` over ``(B, N, 4)``; if it has
            ``cost_and_validity(q) -> (cost, valid)`` (``GCMModel``), that single call is used
            for the candidates.
        params: NEB parameters (the paper's values with the departures listed above;
            ``NEBParams.paper()`` is the literal method).
        objective: the planner's :class:`~baselines.planning.cost.GCMObjective`; when given, its
            ``motion_cost`` is the local-path cost of the ``local_path`` acceptance rule
            (default: the trapezoidal cost integral, the same as ``edge_cost="integral"``).

    Example:
        >>> smoother = NEBSmoother(GCMModel.from_scenario(s))            # doctest: +SKIP
        >>> res = smoother.smooth(raw_path, 10, np.random.default_rng(0))  # doctest: +SKIP
    """

    def __init__(
        self,
        model: CostModel | ValidityChecker,
        params: NEBParams | None = None,
        *,
        objective=None,
    ) -> None:
        # The planner's checker (its bounds and margin included) stands in for the model, so
        # the smoother accepts exactly the configurations the planner accepts.
        self.checker = model if isinstance(model, ValidityChecker) else None
        self.model = _CheckerModel(model) if self.checker is not None else model
        self.objective = objective
        self.params = params if params is not None else NEBParams()
        n_max = self.params.n_max
        self._shrink_scale = 1.0 - np.arange(n_max) / n_max

    # -- model access ------------------------------------------------------------------

    def _cost_valid(self, q: np.ndarray) -> np.ndarray:
        """Cost of ``q (B, N, 4)`` with ``inf`` where the configuration is invalid."""
        both = getattr(self.model, "cost_and_validity", None)
        if both is not None:
            c, ok = both(q)
            c, ok = np.asarray(c, dtype=float), np.asarray(ok, dtype=bool)
        else:
            c = np.asarray(self.model.cost(q), dtype=float)
            ok = np.asarray(self.model.is_valid(q), dtype=bool)
        return np.where(ok, c, np.inf)

    def _cost_valid_moved(self, q: np.ndarray, robot: int, positions: np.ndarray) -> np.ndarray:
        """:meth:`_cost_valid` of ``q`` (N, 4) with robot ``robot`` at each of ``positions``."""
        moved = getattr(self.model, "cost_and_validity_moved", None)
        if moved is None:
            batch = np.repeat(q[None], len(positions), axis=0)
            batch[:, robot, :3] = positions
            return self._cost_valid(batch)
        c, ok = moved(q, robot, positions)
        return np.where(np.asarray(ok, dtype=bool), np.asarray(c, dtype=float), np.inf)

    # -- one move ----------------------------------------------------------------------

    def _move(self, path: np.ndarray, costs: np.ndarray, i: int, k: int, stats: NEBResult) -> None:
        """Compute and (if allowed) apply the move of robot ``i`` at waypoint ``k``."""
        prm = self.params
        key = (self._ver[k - 1], self._ver[k], self._ver[k + 1], self._step[k, i])
        if self._null[k][i] == key:
            # Nothing this move depends on changed since it was null: it would be null again.
            stats.moves_skipped += 1
            return
        self._key = key
        p_p, p_c, p_n = path[k - 1, i, :3], path[k, i, :3], path[k + 1, i, :3]
        dirs, f2, f3 = neb_forces(p_p, p_c, p_n, prm, self._step[k, i])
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
            self._shrink(k, i)
            return
        q_new = path[k].copy()
        q_new[i, :3] = p_c + move
        r = prm.resolution
        chunks = [segment_configs(path[k - 1], q_new, r), segment_configs(q_new, path[k + 1], r)]
        # Both local paths end at waypoints whose costs are known (the discretisation gives
        # their positions exactly at t = 0 and t = 1): only the configurations between are new.
        ok, integ = self._segments(chunks, (costs[k - 1], c_new, costs[k + 1]))
        stats.model_calls += 1
        if not bool(np.all(ok)):
            stats.moves_refused_invalid += 1
            self._shrink(k, i)
            return
        if prm.accept == "local_path":
            before = self._seg_integral[k - 1] + self._seg_integral[k]
            if integ[0] + integ[1] > before * (1.0 + 1e-12):
                stats.moves_refused_local_cost += 1
                self._shrink(k, i)
                return
        self._seg_integral[k - 1 : k + 1] = integ
        self._ver[k] += 1
        path[k, i, :3] = q_new[i, :3]
        costs[k] = c_new
        stats.moves_applied += 1

    def _shrink(self, k: int, i: int) -> None:
        """Shorten the F1 search length of robot ``i`` at waypoint ``k`` after a null move."""
        prm = self.params
        self._null[k][i] = self._key
        if prm.step_shrink < 1.0:
            self._step[k, i] = max(prm.min_step, self._step[k, i] * prm.step_shrink)

    def _segments(
        self, chunks: list[np.ndarray], ends: tuple[float, float, float] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Validity and cost integral of local paths given their checked configurations.

        Args:
            chunks: per local path, ``(K_j + 1, N, 4)`` configurations including both ends.
            ends: for two chunks that join three valid waypoints (a move's local paths), the
                waypoints' costs: then only the configurations between them are evaluated.

        Returns:
            ``(valid (J,), integral (J,))``: the integral is the trapezoidal
            ``sum (c_a + c_b) / 2 * |P_b - P_a|`` over consecutive checked configurations, with
            ``P`` the ``3N`` stacked positions (cost x m); ``inf`` when invalid.
        """
        if ends is not None and self.objective is not None:
            return self._move_segments(chunks, ends)
        allq = np.concatenate(chunks)
        c = self._cost_valid(allq)
        sizes = np.array([len(ch) for ch in chunks])
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        flat = allq[..., :3].reshape(len(allq), -1)
        ds = np.linalg.norm(np.diff(flat, axis=0), axis=1)
        trap = 0.5 * (c[1:] + c[:-1]) * ds
        trap = np.append(trap, 0.0)
        trap[starts[1:] - 1] = 0.0  # no term across two local paths
        trap[-1] = 0.0
        finite = np.isfinite(c)
        ok = np.logical_and.reduceat(finite, starts)
        integ = np.add.reduceat(np.where(np.isfinite(trap), trap, 0.0), starts)
        if self.objective is not None:  # the planner's edge cost, on the same configurations
            cs = np.split(np.where(finite, c, 0.0), starts[1:])
            integ = np.array(
                [self.objective.motion_cost(q, ck) for q, ck in zip(chunks, cs, strict=True)]
            )
        return ok, np.where(ok, integ, np.inf)

    def _move_segments(
        self, chunks: list[np.ndarray], ends: tuple[float, float, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_segments` of a move's two local paths ``a -> q -> b`` with known end costs.

        The same costs and the same ``objective.motion_cost`` calls as :meth:`_segments`, with
        the three waypoints' (finite: valid) costs taken from ``ends`` instead of re-evaluated.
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

    # -- public ------------------------------------------------------------------------

    def prepare(self, path: np.ndarray) -> np.ndarray:
        """Resample ``path`` as the smoother does before its first sweep.

        Raw segments whose resampled pieces fail the validity check (a discretisation artefact of
        checking at different points) are kept whole.

        Args:
            path: ``(M, N, 4)``, M >= 2.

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
            sub = resample_path(path[k : k + 2], step)
            if len(sub) > 2 and not bool(
                np.all(path_segments_valid(self.model, sub, self.params.resolution))
            ):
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
            path: raw path ``(M, N, 4)`` whose local paths are valid at the resolution.
            n_iters: number of sweeps (iterations), >= 0.
            rng: source of the robot order of each sweep.
            time_limit: stop after the sweep that passes this wall time, s (``None``: no limit).
            callback: called as ``callback(iteration, result)`` after every sweep.
            stop: polled after every sweep; returning True ends the smoothing (Ctrl-C).

        Returns:
            The smoothed path and statistics. Its endpoints equal the input's and every local
            path of the input that was valid stays valid.
        """
        if n_iters < 0:
            raise ValueError(f"n_iters = {n_iters!r} must be >= 0")
        t0 = time.perf_counter()
        work = self.prepare(path)
        n_robots = work.shape[1]
        self._step = np.full(work.shape[:2], self.params.delta_bar)
        self._ver = np.zeros(len(work), dtype=np.int64)
        self._null: list[list[tuple | None]] = [[None] * n_robots for _ in range(len(work))]
        costs = self._cost_valid(work)
        if not np.all(np.isfinite(costs)):
            bad = np.nonzero(~np.isfinite(costs))[0].tolist()
            raise ValueError(f"path waypoints {bad[:10]} are invalid configurations")
        r = self.params.resolution
        seg_ok, self._seg_integral = self._segments(
            [segment_configs(work[k], work[k + 1], r) for k in range(len(work) - 1)]
        )
        if not np.all(seg_ok):
            bad = np.nonzero(~seg_ok)[0].tolist()
            raise ValueError(
                f"local paths {bad[:10]} of the path are invalid at resolution {r} m "
                "(the smoother needs a valid path)"
            )
        res = NEBResult(path=work, waypoint_costs=costs, model_calls=3)
        res.cost_history.append(float(np.mean(costs)))
        for it in range(n_iters):
            for i in rng.permutation(n_robots):
                for k in range(1, len(work) - 1):
                    self._move(work, costs, int(i), k, res)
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
