"""Cost-aware path shortcutting, run after NEB (in the manner of OMPL's ``PathSimplifier``).

Each iteration draws two waypoints ``i < j`` (at least one waypoint apart) from a seeded
``numpy.random.Generator`` and tries to replace the sub-path ``i .. j`` by the direct local path
``path[i] -> path[j]``. The replacement is kept only when

* it is valid: the planner's :class:`~baselines.planning.validity.ValidityChecker` accepts every
  configuration on it at its resolution (so the margin and bounds of the planner hold);
* it does not raise the path's cost integral: the planner's
  :class:`~baselines.planning.cost.GCMObjective` ``motion_cost`` of the new local path is at most
  the sum over the local paths it replaces (both computed on the checker's configurations);
* with ``keep_mean``, it does not raise the path's average cost either (the cost
  integral divided by the arc length in the space of all robot positions): a shortcut through a
  costlier region may lower the integral by being shorter while raising the mean, the figure
  the paper reports.

The path's cost integral, its validity and its endpoints are therefore never made worse. The
budget is a number of iterations (plus an optional wall-time limit and a stop callback).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from baselines.planning.compiled import COUNTERS, compiled_model_args, local_path_costs
from baselines.planning.defaults import SHORTCUT_ITERS

__all__ = ["ShortcutParams", "ShortcutResult", "Shortcutter", "path_segment_costs"]


@dataclass(frozen=True)
class ShortcutParams:
    """Parameters of the shortcutter.

    Attributes:
        iterations: attempts (random waypoint pairs), >= 0.
        keep_mean: also refuse a shortcut that raises the path's average cost (off by default:
            the pipeline re-runs NEB after shortcutting, which brings the average down on the
            shorter path; with it on, ``academic`` paths hardly shorten).
        max_failures: stop after this many refused attempts in a row (``None``: never).
        partial: share of attempts that straighten one robot only (the others keep their
            motion), like OMPL's ``partialShortcutPath`` on one component of a compound state.
        window: half of the attempts pick ``j`` within ``i + 2 .. i + window + 1`` (local
            corners, mostly valid); the other half anywhere after ``i``.
    """

    iterations: int = SHORTCUT_ITERS
    keep_mean: bool = False
    max_failures: int | None = 150
    partial: float = 0.5
    window: int = 8

    def __post_init__(self) -> None:
        if int(self.iterations) != self.iterations or self.iterations < 0:
            raise ValueError(f"ShortcutParams.iterations = {self.iterations!r} must be >= 0")
        if self.max_failures is not None and not self.max_failures >= 1:
            raise ValueError(f"ShortcutParams.max_failures = {self.max_failures!r} must be >= 1")
        if not 0 <= self.partial <= 1:
            raise ValueError(f"ShortcutParams.partial = {self.partial!r} must be in [0, 1]")
        if int(self.window) != self.window or self.window < 1:
            raise ValueError(f"ShortcutParams.window = {self.window!r} must be >= 1")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class ShortcutResult:
    """Outcome of a shortcutting run.

    Attributes:
        path: the shortened path ``(M', N, 4)``, a subsequence of the input's waypoints.
        iterations: attempts made.
        accepted: shortcuts applied.
        refused_invalid / refused_cost: attempts refused for validity / for cost.
        integral_before / integral_after: the path's cost integral (sum of ``motion_cost``).
        length_before / length_after: arc length in the space of all positions, m.
        time_s: wall time, s.
        stop_reason: ``"iterations"``, ``"failures"``, ``"time_limit"``, ``"stopped"`` or
            ``"too_short"`` (fewer than 3 waypoints).
    """

    path: np.ndarray
    iterations: int = 0
    accepted: int = 0
    refused_invalid: int = 0
    refused_cost: int = 0
    integral_before: float = 0.0
    integral_after: float = 0.0
    length_before: float = 0.0
    length_after: float = 0.0
    time_s: float = 0.0
    stop_reason: str = ""
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("path")
        return d


def _lengths(path: np.ndarray) -> np.ndarray:
    """Arc length of each local path in the space of all ``3N`` positions, m: ``(M - 1,)``."""
    flat = path[..., :3].reshape(len(path), -1)
    return np.linalg.norm(np.diff(flat, axis=0), axis=1)


def path_segment_costs(checker, objective, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validity and ``objective.motion_cost`` of every local path of ``path`` (M, N, 4).

    Evaluated on exactly the configurations ``checker`` checks, in one batched call.

    Returns:
        ``(valid (M - 1,), cost (M - 1,))``.
    """
    parts = [
        checker.motion_configs(path[k], path[k + 1], include_start=True)
        for k in range(len(path) - 1)
    ]
    if not parts:
        return np.zeros(0, dtype=bool), np.zeros(0)
    ev = checker.evaluate(np.concatenate(parts))
    valid, cost = [], []
    k = 0
    for p in parts:
        sl = slice(k, k + len(p))
        k += len(p)
        valid.append(bool(np.all(ev.valid[sl])))
        cost.append(objective.motion_cost(p, ev.cost[sl]))
    return np.array(valid), np.array(cost, dtype=float)


def _costs_if_valid(checker, objective, path: np.ndarray) -> np.ndarray | None:
    """``objective.motion_cost`` of every local path of ``path`` if all are valid, else None.

    The costs :func:`path_segment_costs` gives (the same configurations and values, and the
    same ``motion_cost`` calls), evaluating each joint once (a local path's first configuration
    is the previous one's last: both are the waypoint's position exactly) and stopping at the
    first invalid configuration found
    (:meth:`~baselines.planning.validity.ValidityChecker.costs_if_valid`).
    """
    parts = [
        checker.motion_configs(path[k], path[k + 1], include_start=True)
        for k in range(len(path) - 1)
    ]
    if not parts:
        return np.zeros(0)
    unique = np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])
    c = checker.costs_if_valid(unique)
    if c is None:
        return None
    cost = []
    k = 0
    for p in parts:
        cost.append(objective.motion_cost(p, c[k : k + len(p)]))
        k += len(p) - 1
    return np.array(cost, dtype=float)


class Shortcutter:
    """Random cost-aware shortcuts that never break validity nor raise the cost integral.

    Args:
        checker: the planner's validity checker.
        objective: the planner's objective (its ``motion_cost`` is the local-path cost).
        params: budget and acceptance.
        compiled: evaluate each attempt's local paths in one compiled call
            (:func:`~baselines.planning.compiled.local_path_costs`) where the model allows it
            (as :class:`~baselines.planning.neb.NEBSmoother` does); the same values, the same
            path; ``compiled=False`` forces the Python reference.

    Example:
        >>> sc = Shortcutter(problem.checker, problem.objective)         # doctest: +SKIP
        >>> res = sc.shortcut(path, np.random.default_rng(0))             # doctest: +SKIP
    """

    def __init__(
        self, checker, objective, params: ShortcutParams | None = None, *, compiled: bool = True
    ) -> None:
        self.checker = checker
        self.objective = objective
        self.params = params if params is not None else ShortcutParams()
        self.compiled = compiled
        self._kernel: tuple | None = None

    def _choose_kernel(self, n_robots: int) -> None:
        """Evaluate attempts compiled from now on if the model allows it (else in Python)."""
        args = compiled_model_args(self.checker, self.objective, n_robots)
        self._kernel = args if self.compiled else None

    def warm_up(self, path: np.ndarray) -> None:
        """Compile (or load) the compiled attempt for this checker's types, on ``path``."""
        self._choose_kernel(path.shape[1])
        if self._kernel is not None:
            self._local_costs(path)

    def _local_costs(self, path: np.ndarray) -> np.ndarray | None:
        """``motion_cost`` of every local path of ``path`` (J, N, 4) if all are valid, else
        None (:func:`_costs_if_valid`, compiled where it applies)."""
        if self._kernel is None:
            return _costs_if_valid(self.checker, self.objective, path)
        out = np.empty(len(path) - 1)
        counters = np.zeros(len(COUNTERS), dtype=np.int64)
        ok = local_path_costs(np.ascontiguousarray(path), *self._kernel, out, counters)
        self.checker.n_evaluations += int(counters[COUNTERS.index("n_evaluations")])
        return out if ok else None

    def shortcut(
        self,
        path: np.ndarray,
        rng: np.random.Generator,
        *,
        time_limit: float | None = None,
        stop: Callable[[], bool] | None = None,
        callback: Callable[[int, ShortcutResult], None] | None = None,
    ) -> ShortcutResult:
        """Shorten ``path`` (M, N, 4), whose local paths must be valid for the checker.

        Args:
            path: the path; its first and last waypoints are kept exactly.
            rng: source of the waypoint pairs.
            time_limit: stop once this wall time has passed, s (``None``: none).
            stop: polled every iteration; True ends the run.
            callback: ``callback(iteration, result)`` every 25 iterations and at the end.

        Returns:
            the result; ``result.path`` is valid wherever the input was.
        """
        t0 = time.perf_counter()
        prm = self.params
        work = [np.array(q, dtype=float) for q in np.asarray(path, dtype=float)]
        arr = np.array(work)
        self._kernel = None
        if arr.ndim == 3:
            self._choose_kernel(arr.shape[1])
        valid, seg_cost = path_segment_costs(self.checker, self.objective, arr)
        if not np.all(valid):
            bad = np.flatnonzero(~valid).tolist()
            raise ValueError(
                f"local paths {bad[:10]} are invalid; the shortcutter needs a valid path"
            )
        seg_cost = list(seg_cost)
        seg_len = list(_lengths(arr))
        res = ShortcutResult(path=arr)
        res.integral_before = res.integral_after = float(sum(seg_cost))
        res.length_before = res.length_after = float(sum(seg_len))
        fails = 0
        if len(work) < 3:
            res.stop_reason = "too_short"
        while not res.stop_reason:
            if res.iterations >= prm.iterations:
                res.stop_reason = "iterations"
                break
            if prm.max_failures is not None and fails >= prm.max_failures:
                res.stop_reason = "failures"
                break
            if time_limit is not None and time.perf_counter() - t0 > time_limit:
                res.stop_reason = "time_limit"
                break
            if stop is not None and stop():
                res.stop_reason = "stopped"
                break
            if len(work) < 3:
                res.stop_reason = "too_short"
                break
            res.iterations += 1
            m = len(work)
            i = int(rng.integers(0, m - 2))
            far = rng.random() < 0.5
            j = int(rng.integers(i + 2, m if far else min(m, i + 2 + prm.window)))
            if rng.random() < prm.partial:
                robot = int(rng.integers(0, work[0].shape[0]))
                ok = self._try_robot(work, seg_cost, seg_len, i, j, robot, res)
            else:
                ok = self._try(work, seg_cost, seg_len, i, j, res)
            if ok:
                fails = 0
            else:
                fails += 1
            if callback is not None and res.iterations % 25 == 0:
                callback(res.iterations, res)
        res.path = np.array(work)
        res.integral_after = float(sum(seg_cost))
        res.length_after = float(sum(seg_len))
        res.time_s = time.perf_counter() - t0
        if callback is not None:
            callback(res.iterations, res)
        return res

    def _accepts(self, seg_cost, seg_len, i, j, new_cost, new_len, res) -> bool:
        """Whether new local paths of total cost / length replace those of ``i .. j``."""
        old_cost = float(sum(seg_cost[i:j]))
        if new_cost > old_cost:
            res.refused_cost += 1
            return False
        if self.params.keep_mean:
            total_c, total_l = float(sum(seg_cost)), float(sum(seg_len))
            new_total_l = total_l - float(sum(seg_len[i:j])) + new_len
            # mean_new <= mean_old  <=>  C_new * L_old <= C_old * L_new (lengths > 0)
            c_new_total = total_c - old_cost + new_cost
            if new_total_l > 0 and c_new_total * total_l > total_c * new_total_l:
                res.refused_cost += 1
                return False
        return True

    def _try_robot(self, work, seg_cost, seg_len, i, j, robot, res) -> bool:
        """Move robot ``robot`` onto the straight line from waypoint ``i`` to ``j``.

        Its intermediate positions keep their share of its old arc length, so it keeps its
        pace relative to the fleet; the other robots are unchanged.
        """
        sub = np.array(work[i : j + 1])
        p = sub[:, robot, :3]
        steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
        total = float(steps.sum())
        if total <= 1e-12:
            res.refused_cost += 1
            return False
        frac = np.concatenate([[0.0], np.cumsum(steps)]) / total
        new = sub.copy()
        new[:, robot, :3] = p[0] + frac[:, None] * (p[-1] - p[0])
        if float(np.max(np.abs(new - sub))) <= 1e-12:  # np.allclose(atol=1e-12, rtol=0)
            res.refused_cost += 1
            return False
        cost = self._local_costs(new)
        if cost is None:
            res.refused_invalid += 1
            return False
        lens = _lengths(new)
        if not self._accepts(seg_cost, seg_len, i, j, float(cost.sum()), float(lens.sum()), res):
            return False
        for k in range(1, len(new) - 1):
            work[i + k] = new[k]
        seg_cost[i:j] = list(cost)
        seg_len[i:j] = list(lens)
        res.accepted += 1
        res.extra["partial"] = res.extra.get("partial", 0) + 1
        return True

    def _try(self, work, seg_cost, seg_len, i: int, j: int, res: ShortcutResult) -> bool:
        """Replace waypoints ``i + 1 .. j - 1`` by the direct local path if allowed."""
        ab = np.stack([work[i], work[j]])
        cost = self._local_costs(ab)
        if cost is None:
            res.refused_invalid += 1
            return False
        new_cost = float(cost[0])
        new_len = float(_lengths(ab)[0])
        if not self._accepts(seg_cost, seg_len, i, j, new_cost, new_len, res):
            return False
        del work[i + 1 : j]
        seg_cost[i:j] = [new_cost]
        seg_len[i:j] = [new_len]
        res.accepted += 1
        return True
