"""Wiring: a scenario -> space, checker, objective, sampler, planner; and one-call planning.

This is the only place in ``baselines`` that touches the core's ``GCMModel``; the planners get
the pieces it builds. ``plan_once`` is the API of the benchmarks (``benchmarks/paper_tables.py``)
and of ``gcm plan``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from baselines.atrrt import ATRRT, ATRRTParams
from baselines.cost import GCMObjective
from baselines.sampling import Sampler, make_sampler
from baselines.space import FleetSpace
from baselines.trrt import TRRT, PlannerStats, PlanResult, TRRTParams
from baselines.validity import ValidityChecker
from gcm_env.connectivity import GCMModel
from gcm_env.scenario import Scenario, load_scenario

PLANNERS = ("trrt", "trrt-mono", "atrrt")
SAMPLERS = ("gcm", "standard")


@dataclass
class Problem:
    """Everything a planner needs for one scenario."""

    scenario: Scenario
    model: GCMModel
    space: FleetSpace
    checker: ValidityChecker
    objective: GCMObjective


def build_problem(
    scenario: Scenario | str,
    *,
    resolution: float = 0.05,
    yaw_weight: float = 0.1,
    edge_cost: str = "integral",
) -> Problem:
    """Build the model, space, checker and objective of a scenario (or a scenario name/path)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    model = GCMModel.from_scenario(scenario)
    space = FleetSpace.from_scenario(scenario, yaw_weight=yaw_weight)
    checker = ValidityChecker(model, space, resolution=resolution)
    objective = GCMObjective(model, space, edge_cost=edge_cost)
    return Problem(scenario, model, space, checker, objective)


def make_planner(
    problem: Problem,
    planner: str = "trrt",
    sampler: str | Sampler = "gcm",
    params: TRRTParams | ATRRTParams | None = None,
    **overrides,
) -> TRRT:
    """A planner by name: ``trrt`` (bidirectional T-RRT), ``trrt-mono``, ``atrrt``.

    ``overrides`` replace fields of the planner's parameter dataclass (e.g. ``delta=0.5``).
    """
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; expected one of {', '.join(PLANNERS)}")
    smp = (
        make_sampler(sampler, problem.space, problem.scenario.gcm)
        if isinstance(sampler, str)
        else sampler
    )
    if planner == "atrrt":
        prm = params if params is not None else ATRRTParams()
        if not isinstance(prm, ATRRTParams):
            raise TypeError(f"atrrt takes ATRRTParams, got {type(prm).__name__}")
        prm = replace(prm, **overrides) if overrides else prm
        return ATRRT(problem.space, problem.checker, problem.objective, smp, prm)
    prm = params if params is not None else TRRTParams()
    if planner == "trrt-mono":
        prm = replace(prm, bidirectional=False)
    prm = replace(prm, **overrides) if overrides else prm
    out = TRRT(problem.space, problem.checker, problem.objective, smp, prm)
    if planner == "trrt-mono":
        out.name = "trrt-mono"
    return out


def plan_once(
    scenario: Scenario | str | Problem,
    seed: int | None,
    *,
    planner: str = "trrt",
    sampler: str = "gcm",
    time_limit: float | None = 60.0,
    max_iterations: int | None = None,
    **overrides,
) -> tuple[np.ndarray | None, PlannerStats]:
    """Plan one raw path (no smoothing): ``(path (M, N, 4) | None, stats)``.

    Args:
        scenario: a scenario, its name or path, or a prebuilt :class:`Problem` (reuse it
            across seeds to skip the set-up).
        seed: seed of the planner's generator.
        planner: ``trrt`` | ``trrt-mono`` | ``atrrt``.
        sampler: ``gcm`` | ``standard``.
        time_limit: s. max_iterations: iteration budget.
        overrides: planner parameters (fields of ``TRRTParams`` / ``ATRRTParams``).
    """
    result = plan_result(
        scenario,
        seed,
        planner=planner,
        sampler=sampler,
        time_limit=time_limit,
        max_iterations=max_iterations,
        **overrides,
    )
    return result.path, result.stats


def plan_result(
    scenario: Scenario | str | Problem,
    seed: int | None,
    *,
    planner: str = "trrt",
    sampler: str = "gcm",
    time_limit: float | None = 60.0,
    max_iterations: int | None = None,
    stop=None,
    progress=None,
    **overrides,
) -> PlanResult:
    """Like :func:`plan_once` but returns the full :class:`PlanResult` (costs, lambda2)."""
    problem = scenario if isinstance(scenario, Problem) else build_problem(scenario)
    p = make_planner(problem, planner, sampler, **overrides)
    s = problem.scenario
    return p.solve(
        s.start,
        s.goal,
        time_limit=time_limit,
        max_iterations=max_iterations,
        rng=np.random.default_rng(seed),
        stop=stop,
        progress=progress,
    )
