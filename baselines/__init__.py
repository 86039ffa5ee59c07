"""Planning baselines for GCM fleets: T-RRT / AT-RRT, GCM shooting, NEB, trajectories.

Kept apart from the geometry as OMPL keeps its planners apart: :mod:`baselines.space` (the
configuration space), :mod:`baselines.validity` (configuration and local-path validity),
:mod:`baselines.cost` (the objective), :mod:`baselines.sampling` (shooting functions),
:mod:`baselines.tree` (the search tree), :mod:`baselines.result` (what a planner returns),
:mod:`baselines.trrt` and :mod:`baselines.atrrt` (planners) see no obstacle and import no fcl;
:mod:`baselines.pipeline` wires a scenario's GCM model into them.

Quick use::

    from baselines import plan_once
    path, stats = plan_once("academic", seed=0, planner="trrt", sampler="gcm", time_limit=60)

``plan_once``, ``plan_result``, ``build_problem`` and ``make_planner`` are loaded on first use
(they pull in the GCM model).
"""

from __future__ import annotations

from typing import Any

__all__ = ["plan_once", "plan_result", "build_problem", "make_planner", "PLANNERS", "SAMPLERS"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from baselines import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'baselines' has no attribute {name!r}")
