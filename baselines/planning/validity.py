"""Validity of fleet configurations and of local paths, with the GCM cost computed alongside.

A configuration is valid when every robot is inside the bounds and ``lambda2 >= lambda2_min``
(docs/gcm-model.md section 3). A local path (the straight motion of :meth:`FleetSpace.interpolate`)
is valid when every configuration on it, taken at a resolution of at most ``resolution`` metres
of motion of any robot, is valid. All the configurations of one local path are evaluated in a
single batched call of the model, and their costs are returned so that the planner never
evaluates the same configuration twice.

The checker wraps anything with the ``GCMModel.evaluate`` interface (``evaluate(q (..., N, 4))``
returning an object with ``lambda2``, ``cost`` and ``valid`` arrays), so the planner sees
``is_valid`` / ``check_motion`` only, never geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from baselines.planning.defaults import RESOLUTION
from baselines.planning.space import FleetSpace, segment_configs


@dataclass(frozen=True)
class StateEval:
    """Model values of a batch of configurations ``(...)``."""

    valid: np.ndarray  # bool (...)
    cost: np.ndarray  # (...), c(lambda2)
    lambda2: np.ndarray  # (...)


@dataclass(frozen=True)
class MotionCheck:
    """The result of checking one local path from ``a`` to ``b``.

    Attributes:
        valid: True when every checked configuration is valid.
        configs: (K, N, 4) the configurations checked, at ``t = 1/K, ..., 1`` (``a`` itself is
            not re-checked; it is a tree node, valid already) or from ``t = 0`` when asked.
        costs: (K,) their costs ``c``.
        lambda2: (K,) their ``lambda2``.
        first_invalid: index into ``configs`` of the first invalid one, or -1.
    """

    valid: bool
    configs: np.ndarray
    costs: np.ndarray
    lambda2: np.ndarray
    first_invalid: int

    @property
    def end_cost(self) -> float:
        """Cost of the last configuration (``b``)."""
        return float(self.costs[-1])


class ValidityChecker:
    """Configuration and local-path validity for a GCM model.

    Args:
        model: a ``gcm_env.connectivity.GCMModel`` (or anything with its ``evaluate``).
        space: the fleet space; its bounds are enforced in addition to the model's own.
        resolution: largest motion of any robot between two checked configurations, m
            (default :data:`~baselines.planning.defaults.RESOLUTION`, docs/gcm-model.md
            section 3).

    Attributes:
        n_evaluations: configurations evaluated so far (for statistics).
    """

    def __init__(self, model, space: FleetSpace, resolution: float = RESOLUTION) -> None:
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be finite and > 0 m, got {resolution}")
        self.model = model
        self.space = space
        self.resolution = float(resolution)
        self.n_evaluations = 0
        mb = getattr(model, "bounds", None)
        # The model enforces its own bounds; only re-check when the space's differ.
        self._check_bounds = not (
            mb is not None and np.array_equal(mb.lo, space.lo) and np.array_equal(mb.hi, space.hi)
        )
        # A GCMModel evaluates validity, cost and lambda2 alone (evaluate_state), with the
        # bounds of both the model and the space (their intersection: inside it exactly when
        # inside each) tested in the kernel.
        self._state = getattr(model, "evaluate_state", None)
        if self._state is not None:
            lo, hi = np.array(space.lo, dtype=float), np.array(space.hi, dtype=float)
            if mb is not None:
                lo = np.maximum(lo, np.asarray(mb.lo, dtype=float))
                hi = np.minimum(hi, np.asarray(mb.hi, dtype=float))
            lo, hi = np.ascontiguousarray(lo), np.ascontiguousarray(hi)
            lo.setflags(write=False)  # read-only like the model's bounds: the kernels' compiled
            hi.setflags(write=False)  # code (argument types) is then shared with evaluate's
            self._box = (lo, hi)

    @property
    def lambda2_min(self) -> float:
        """The model's validity threshold on ``lambda2``."""
        return float(self.model.params.lambda2_min)

    def evaluate(self, q: np.ndarray) -> StateEval:
        """Validity, cost and ``lambda2`` of configurations ``(..., N, 4)``."""
        q = np.asarray(q, dtype=float)
        if self._state is not None:
            lam, cost, valid = self._state(q, self._box)
            self.n_evaluations += math.prod(q.shape[:-2])
            return StateEval(valid=valid, cost=cost, lambda2=lam)
        ev = self.model.evaluate(q)
        self.n_evaluations += math.prod(q.shape[:-2])
        valid = np.asarray(ev.valid, dtype=bool)
        if self._check_bounds:
            valid = valid & self.space.contains(q)
        return StateEval(valid=valid, cost=np.asarray(ev.cost), lambda2=np.asarray(ev.lambda2))

    def evaluate_moved(self, q: np.ndarray, robot: int, positions: np.ndarray) -> StateEval:
        """:meth:`evaluate` of ``q`` (N, 4) with robot ``robot`` moved to each ``positions``
        (B, 3) (its yaw kept): the same values, computed faster by a GCMModel."""
        moved = getattr(self.model, "evaluate_state_moved", None)
        if self._state is None or moved is None:
            batch = np.repeat(np.asarray(q, dtype=float)[None], len(positions), axis=0)
            batch[:, robot, :3] = positions
            return self.evaluate(batch)
        lam, cost, valid = moved(q, robot, positions, self._box)
        self.n_evaluations += len(valid)
        return StateEval(valid=valid, cost=cost, lambda2=lam)

    def is_valid(self, q: np.ndarray) -> bool:
        """Whether one configuration (N, 4) is valid."""
        return bool(self.evaluate(np.asarray(q, dtype=float)[None]).valid[0])

    def is_valid_batch(self, q: np.ndarray) -> np.ndarray:
        """Validity of a batch ``(..., N, 4)``: bool ``(...)``."""
        return self.evaluate(q).valid

    def explain(self, q: np.ndarray) -> str | None:
        """Why one configuration is invalid (robot, obstacle or pair), or None if valid."""
        q = np.asarray(q, dtype=float)
        outside = ~np.all((q[:, :3] >= self.space.lo) & (q[:, :3] <= self.space.hi), axis=1)
        if np.any(outside):
            i = int(np.flatnonzero(outside)[0])
            return f"robot {i} at {q[i, :3].tolist()} is outside the bounds"
        explain = getattr(self.model, "explain_invalid", None)
        if explain is not None:
            return explain(q)
        return None if self.is_valid(q) else "lambda2 below lambda2_min"

    def motion_configs(
        self, a: np.ndarray, b: np.ndarray, *, include_start: bool = False
    ) -> np.ndarray:
        """The configurations checked on the local path ``a -> b``: (K or K + 1, N, 4).

        :func:`baselines.planning.space.segment_configs` at the checker's resolution.
        """
        return segment_configs(a, b, self.resolution, include_start=include_start)

    def check_motion(
        self, a: np.ndarray, b: np.ndarray, *, include_start: bool = False
    ) -> MotionCheck:
        """Check the local path from ``a`` to ``b`` (both (N, 4)) in one batched model call.

        Args:
            a: (N, 4) start (assumed valid unless ``include_start``).
            b: (N, 4) end.
            include_start: also evaluate ``a`` (``t = 0``).

        Returns:
            a :class:`MotionCheck` with the costs of every checked configuration.
        """
        configs = self.motion_configs(a, b, include_start=include_start)
        ev = self.evaluate(configs)
        bad = np.flatnonzero(~ev.valid)
        return MotionCheck(
            valid=bad.size == 0,
            configs=configs,
            costs=ev.cost,
            lambda2=ev.lambda2,
            first_invalid=int(bad[0]) if bad.size else -1,
        )

    def costs_if_valid(self, configs: np.ndarray) -> np.ndarray | None:
        """The costs ``(K,)`` of configurations ``(K, N, 4)`` if all are valid, else None.

        The values :meth:`evaluate` gives (each configuration's are independent of the batch),
        evaluated coarse to fine (every 2^m-th configuration first) in chunks that stop at the
        first invalid one found: a long invalid local path costs a few configurations only.
        """
        n = len(configs)
        order = _coarse_to_fine(n)
        cost = np.empty(n)
        done, size = 0, 8
        while done < n:
            idx = order[done : done + size]
            ev = self.evaluate(configs[idx])
            if not bool(np.all(ev.valid)):
                return None
            cost[idx] = ev.cost
            done += len(idx)
            size = min(2 * size, 64) if done >= 16 else size
        return cost

    def check_motions(self, a: np.ndarray, bs: np.ndarray) -> list[MotionCheck]:
        """Check several local paths ``a -> bs[j]`` (bs: (J, N, 4)) in one batched model call."""
        parts = [self.motion_configs(a, b) for b in bs]
        if not parts:
            return []
        ev = self.evaluate(np.concatenate(parts, axis=0))
        out = []
        k = 0
        for c in parts:
            sl = slice(k, k + len(c))
            k += len(c)
            bad = np.flatnonzero(~ev.valid[sl])
            out.append(
                MotionCheck(
                    valid=bad.size == 0,
                    configs=c,
                    costs=ev.cost[sl],
                    lambda2=ev.lambda2[sl],
                    first_invalid=int(bad[0]) if bad.size else -1,
                )
            )
        return out

    def check_path(self, path: np.ndarray) -> tuple[bool, int]:
        """Check every waypoint and local path of ``path`` (M, N, 4) in one batched call.

        Returns:
            ``(valid, segment)``: ``segment`` is the index ``k`` of the first invalid local
            path ``path[k] -> path[k+1]`` (``-1`` when all valid; ``0`` also covers an invalid
            first waypoint).
        """
        path = self.space.check_shape(path, "path")
        k = first_invalid_local_path(self.is_valid_batch, path, self.resolution)
        return k < 0, k


def first_invalid_local_path(is_valid, path: np.ndarray, resolution: float) -> int:
    """The one check of a whole path: its first waypoint and every local path at ``resolution``.

    The configurations of :func:`~baselines.planning.space.segment_configs` (the planner's own
    discretisation) go into one batched ``is_valid`` call. The planner's checker passes its
    :meth:`ValidityChecker.is_valid_batch` (:meth:`ValidityChecker.check_path`); the benchmark
    harness passes the model's ``is_valid`` (the scenario's bounds, no margin), so a planner that
    skips checks is still caught.

    Args:
        is_valid: ``is_valid(q (B, N, 4)) -> (B,) bool``.
        path: ``(M, N, 4)``, M >= 1.
        resolution: largest motion of any robot between checked configurations, m.

    Returns:
        The index ``k`` of the first invalid local path ``path[k] -> path[k + 1]`` (``0`` also
        covers an invalid first waypoint), or ``-1`` when all are valid.
    """
    parts = [path[:1]] + [
        segment_configs(path[k], path[k + 1], resolution, include_start=False)
        for k in range(len(path) - 1)
    ]
    seg = np.concatenate([[0]] + [np.full(len(p), k) for k, p in enumerate(parts[1:])])
    ok = np.asarray(is_valid(np.concatenate(parts, axis=0)), dtype=bool)
    bad = np.flatnonzero(~ok)
    return -1 if bad.size == 0 else int(seg[bad[0]])


_ORDERS: dict[int, np.ndarray] = {}


def _coarse_to_fine(n: int) -> np.ndarray:
    """:func:`coarse_to_fine_order` of ``n``, cached (read-only)."""
    out = _ORDERS.get(n)
    if out is None:
        out = coarse_to_fine_order(n)
        out.setflags(write=False)
        if len(_ORDERS) < 4096:
            _ORDERS[n] = out
    return out


@njit(cache=True)
def coarse_to_fine_order(n):
    """A permutation of ``range(n)``: every 2^m-th index (largest power first), then finer."""
    order = np.empty(n, dtype=np.int64)
    seen = np.zeros(n, dtype=np.bool_)
    step = 1
    while 2 * step <= n:
        step *= 2
    m = 0
    while step >= 1:
        for j in range(step - 1, n, step):
            if not seen[j]:
                seen[j] = True
                order[m] = j
                m += 1
        step //= 2
    return order
