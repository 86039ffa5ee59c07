"""The one path simplifier: NEB, rounds of shortcuts each followed by NEB, a last shortcut pass.

OMPL's ``PathSimplifier`` role. :func:`~baselines.planning.pipeline.run_pipeline` (``gcm plan``,
the expert) and the benchmark harness (``gcm bench``'s ``+neb`` / ``+shortcut`` suffixes) both
call :func:`simplify`, always with the problem's own checker (its bounds shrunk by the margin,
its resolution) and objective, so every stage accepts exactly what the planner accepts.

1. NEB (:class:`~baselines.planning.neb.NEBSmoother`), ``neb_iters`` sweeps: the reference.
2. ``shortcut_rounds`` rounds, each ``shortcut_iters`` random cost-aware shortcut attempts
   (:class:`~baselines.planning.shortcut.Shortcutter`: they cut length) and NEB again on the
   shorter path (it lowers the average cost again). The shortest round result whose average
   cost is at most the reference's is kept (the reference if none is). A round whose
   shortcutting was skipped (off, out of time, stopped) ends the rounds.
3. One more shortcut pass on the kept path that may not raise the average cost at all
   (``keep_mean``); kept when shorter and not costlier on average than the reference.

A stage that is off (0 sweeps or attempts), out of time or stopped returns its input; so does
one that refuses its input (an invalid path), with the reason under ``error`` in its statistics
(:attr:`Simplified.errors` collects them). One wall deadline covers every stage.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from baselines.planning.defaults import NEB_ITERS, SHORTCUT_ITERS, SHORTCUT_ROUNDS
from baselines.planning.neb import NEBParams, NEBSmoother
from baselines.planning.shortcut import ShortcutParams, Shortcutter

__all__ = ["SimplifyConfig", "Simplified", "simplify", "warm_up"]

Progress = Callable[[str, float, float | None, str], None]


@dataclass(frozen=True)
class SimplifyConfig:
    """Settings of :func:`simplify` (defaults: :mod:`baselines.planning.defaults`).

    Attributes:
        neb_iters: NEB sweeps of every NEB stage (0: no NEB).
        shortcut_iters: shortcut attempts per round (0: no shortcutting).
        shortcut_rounds: rounds of shortcutting, each followed by ``neb_iters`` NEB sweeps
            (0: NEB only, once).
        neb: NEB parameters (``NEBParams.paper()`` for the paper's literal method).
        compiled: NEB's moves and the shortcut attempts in compiled calls where the model
            allows it (:mod:`baselines.planning.compiled`: the same path, bit for bit);
            False runs the Python reference.
    """

    neb_iters: int = NEB_ITERS
    shortcut_iters: int = SHORTCUT_ITERS
    shortcut_rounds: int = SHORTCUT_ROUNDS
    neb: NEBParams = field(default_factory=NEBParams)
    compiled: bool = True

    def __post_init__(self) -> None:
        for name in ("neb_iters", "shortcut_iters", "shortcut_rounds"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"SimplifyConfig.{name} = {v!r} must be a whole number >= 0")


@dataclass
class Simplified:
    """What :func:`simplify` returns.

    Attributes:
        smoothed: the path after stage 1 (NEB), ``(M1, N, 4)``.
        path: the final path, ``(M, N, 4)``; every local path valid for the checker.
        stats: ``smoother`` (stage 1: parameters, sweeps, moves) and ``shortcut`` (``rounds``:
            one dict per round with its ``shortcut`` and ``smoother`` statistics, ``mean_cost``
            and ``length``; ``final``: the last pass, ``kept``).
        timings: ``smooth`` (stage 1) and ``shortcut`` (stages 2 and 3), s.
    """

    smoothed: np.ndarray
    path: np.ndarray
    stats: dict
    timings: dict

    @property
    def errors(self) -> list[str]:
        """Why stages refused their input (``"NEB: ..."``, ``"shortcut: ..."``), in order."""
        out = []
        for part in [self.stats] + self.stats.get("shortcut", {}).get("rounds", []):
            for key, label in (("smoother", "NEB"), ("shortcut", "shortcut")):
                why = part.get(key, {}).get("error")
                if why is not None:
                    out.append(f"{label}: {why}")
        why = self.stats.get("shortcut", {}).get("final", {}).get("shortcut", {}).get("error")
        if why is not None:
            out.append(f"shortcut: {why}")
        return out


def warm_up(problem, config: SimplifyConfig | None = None) -> None:
    """Compile (or load from numba's cache) the compiled moves for ``problem``'s argument types.

    Callers with a wall budget call it before their clock starts, so that a first run (a fresh
    cache: about 10 s of compiling) smooths and shortcuts as far as every later run does; later
    calls cost well under a millisecond. Nothing is done where the moves run in Python (see
    :func:`~baselines.planning.compiled.compiled_model_args`).
    """
    cfg = config if config is not None else SimplifyConfig()
    start = np.ascontiguousarray(problem.scenario.start, dtype=float)
    path = np.repeat(start[None], 3, axis=0)  # three equal waypoints: every move is null
    before = problem.checker.n_evaluations
    NEBSmoother(problem.checker, problem.objective, cfg.neb, compiled=cfg.compiled).warm_up(path)
    Shortcutter(problem.checker, problem.objective, compiled=cfg.compiled).warm_up(path[:2])
    problem.checker.n_evaluations = before  # statistics count real work only


def simplify(
    problem,
    path: np.ndarray,
    config: SimplifyConfig,
    neb_rng: np.random.Generator,
    shortcut_rng: np.random.Generator,
    *,
    deadline: float | None = None,
    stop: Callable[[], bool] | None = None,
    progress: Progress | None = None,
) -> Simplified:
    """Simplify ``path`` (M, N, 4), valid for ``problem.checker``; see the module docstring.

    Args:
        problem: a :class:`~baselines.planning.pipeline.Problem` (its ``checker`` and
            ``objective`` are every stage's).
        path: the planner's path.
        config: the stages' settings.
        neb_rng: the first NEB's generator.
        shortcut_rng: the rounds' parent generator (each round spawns its shortcut and NEB
            generators from it; the last pass draws from it).
        deadline: ``time.perf_counter()`` value after which no stage starts and a running one
            stops early (``None``: none).
        stop: polled by every stage; True ends the simplification with what is done.
        progress: ``progress(stage, done, total, info)`` with stage ``smooth`` (sweeps of stage
            1) or ``shortcut`` (attempts of each round).
    """
    t0 = time.perf_counter()
    stopped = stop if stop is not None else (lambda: False)

    def left() -> float | None:
        return None if deadline is None else deadline - time.perf_counter()

    stats: dict[str, Any] = {}
    smoothed = _neb(problem, path, config, neb_rng, left, stopped, progress, stats)
    t1 = time.perf_counter()

    rounds: list[dict] = []
    stats["shortcut"] = {"rounds": rounds}
    reference = problem.objective.path_cost(smoothed)
    best, best_len = smoothed, reference.length
    path = smoothed
    for rng_round in shortcut_rng.spawn(config.shortcut_rounds):
        rng_sc, rng_nb = rng_round.spawn(2)
        info: dict[str, Any] = {}
        rounds.append(info)
        path = _shortcut(problem, path, config, rng_sc, left, stopped, progress, info)
        path = _neb(problem, path, config, rng_nb, left, stopped, None, info)
        pc = problem.objective.path_cost(path)
        info.update(mean_cost=pc.mean, length=pc.length)
        # Keep the shortest result that is not costlier on average than NEB alone.
        if pc.mean <= reference.mean and pc.length < best_len:
            best, best_len = path, pc.length
        if "skipped" in info.get("shortcut", {}):
            break
    # A last pass that may not raise the average cost at all shortens whichever path was kept.
    path = best
    if rounds and not stopped():
        final: dict[str, Any] = {}
        cand = _shortcut(
            problem, best, config, shortcut_rng, left, stopped, None, final, keep_mean=True
        )
        pc = problem.objective.path_cost(cand)
        final.update(mean_cost=pc.mean, length=pc.length, kept=False)
        if pc.mean <= reference.mean and pc.length < best_len:
            path, final["kept"] = cand, True
        stats["shortcut"]["final"] = final
    timings = {"smooth": t1 - t0, "shortcut": time.perf_counter() - t1}
    return Simplified(smoothed, path, stats, timings)


def _neb(problem, path, config, rng, left, stopped, progress, stats) -> np.ndarray:
    """NEB-smooth ``path`` within the budget; the input back if NEB is off or refuses it."""
    info: dict[str, Any] = {"iterations_requested": config.neb_iters, "iterations": 0}
    stats["smoother"] = info
    remaining = left()
    if (
        config.neb_iters == 0
        or len(path) < 3
        or stopped()
        or (remaining is not None and remaining <= 0)
    ):
        info["skipped"] = "off" if config.neb_iters == 0 else "no time left or stopped"
        return path
    smoother = NEBSmoother(problem.checker, problem.objective, config.neb, compiled=config.compiled)
    cb = None
    if progress is not None:

        def cb(it: int, r) -> None:
            progress("smooth", float(it), float(config.neb_iters), f"cost {r.cost_history[-1]:.3f}")

    try:
        r = smoother.smooth(
            path, config.neb_iters, rng, time_limit=remaining, callback=cb, stop=stopped
        )
    except ValueError as e:  # the smoother refused the path: keep it as it is
        info["error"] = str(e)
        return path
    info.update(
        params=asdict(config.neb),
        iterations=r.iterations,
        moves_tried=r.moves_tried,
        moves_applied=r.moves_applied,
        model_calls=r.model_calls,
        time_s=r.time_s,
    )
    ok, seg = problem.checker.check_path(r.path)
    if not ok:  # never expected: NEB keeps every local path valid; checked all the same
        info["rejected"] = f"invalid at local path {seg}"
        return path
    return np.array(r.path)


def _shortcut(problem, path, config, rng, left, stopped, progress, stats, keep_mean=False):
    """Shortcut ``path`` within the budget; the input back if off or out of time."""
    remaining = left()
    if (
        config.shortcut_iters == 0
        or len(path) < 3
        or stopped()
        or (remaining is not None and remaining <= 0)
    ):
        stats["shortcut"] = {
            "skipped": "off" if config.shortcut_iters == 0 else "no time left or stopped"
        }
        return path
    sc = Shortcutter(
        problem.checker,
        problem.objective,
        ShortcutParams(iterations=config.shortcut_iters, keep_mean=keep_mean),
        compiled=config.compiled,
    )
    cb = None
    if progress is not None:

        def cb(it: int, r) -> None:
            progress("shortcut", float(it), float(config.shortcut_iters), f"accepted {r.accepted}")

    try:
        r = sc.shortcut(path, rng, time_limit=remaining, stop=stopped, callback=cb)
    except ValueError as e:
        stats["shortcut"] = {"error": str(e)}
        return path
    stats["shortcut"] = r.to_dict()
    ok, seg = problem.checker.check_path(r.path)
    if not ok:  # never expected; checked all the same
        stats["shortcut"]["rejected"] = f"invalid at local path {seg}"
        return path
    return r.path
