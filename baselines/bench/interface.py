"""The harness's planner interface: what a benchmark planner is and what its ``solve`` returns.

A benchmark planner is any class with this shape (OMPL's split: the problem is set up once, the
budget is an argument of ``solve``)::

    class MyPlanner:
        name = "my-planner"                      # optional; the spec is used otherwise
        def setup(self, problem) -> None: ...    # a baselines.planning.pipeline.Problem
        def solve(self, *, time_limit: float, max_iterations: int | None,
                  seed: int) -> PlannerOutput: ...

``problem`` gives the scenario (``start``, ``goal``: (N, 4); bounds, obstacles), the
``GCMModel``, the ``FleetSpace``, the ``ValidityChecker`` and the ``GCMObjective``. ``solve``
must return within ``time_limit`` seconds (the harness kills it from outside a grace period
later and records a timeout) and should draw all randomness from ``numpy.random.default_rng(
seed)``. Whatever path it returns is re-checked by :func:`baselines.bench.check.check_path`
and scored by :func:`baselines.bench.check.score_path`; a path that fails is recorded as
invalid, never as a success.

This module imports nothing of the harness: this project's planners
(:mod:`baselines.bench.planner`) and the OMPL peer (:mod:`baselines.bench.ompl_peer`) both
implement it without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["BenchPlanner", "PlannerOutput"]


@dataclass
class PlannerOutput:
    """What ``solve`` returns.

    Attributes:
        path: (M, N, 4) waypoints from start to goal, or None when no path was found.
        stats: JSON-ready statistics (counters, ``stop_reason``...), stored with the run.
        time_to_first_solution: s from the start of ``solve``; None: the harness uses the
            time ``solve`` took (right for planners that stop at their first path).
        progress: ``[(time s, {property: value}), ...]`` sampled during the run (optional).
        time: s the planning itself took, where the planner measures it apart from work the
            harness should not count (a peer's interpreter start and set-up); None: the
            harness's wall time of ``solve``.
    """

    path: np.ndarray | None
    stats: dict = field(default_factory=dict)
    time_to_first_solution: float | None = None
    progress: list = field(default_factory=list)
    time: float | None = None


@runtime_checkable
class BenchPlanner(Protocol):
    """The interface (see the module docstring)."""

    def setup(self, problem: Any) -> None: ...

    def solve(self, *, time_limit: float, max_iterations: int | None, seed: int) -> Any: ...
