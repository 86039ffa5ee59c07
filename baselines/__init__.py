"""Planning, policies, data and benchmarks for GCM fleets, in rooms that import downwards only.

* :mod:`baselines.planning`: the paper's planner (space, validity, cost, sampling, tree, T-RRT,
  AT-RRT, NEB, shortcuts, trajectories, the planar guide, the pipeline, plan figures);
* :mod:`baselines.policies`: what acts in an env (the planner expert, reactive controllers, the
  learned networks);
* :mod:`baselines.data`: many episodes at once (the parallel backend, demonstration datasets,
  evaluation on held-out seeds);
* :mod:`baselines.bench`: the planner benchmark harness (OMPL-like database and report);
* :mod:`baselines.cli`: the ``gcm`` command on top of all of them.

A room imports only the rooms listed before it (and :mod:`gcm_env`); ``tests/test_layout.py``
holds the rule. The flat layout's module names (``baselines.trrt``, ...) still import, with a
``DeprecationWarning``, for one release (:mod:`baselines._moved`).

Quick use::

    from baselines import plan_once
    path, stats = plan_once("academic", seed=0, planner="trrt", sampler="gcm", time_limit=60)

``plan_once``, ``plan_result``, ``build_problem`` and ``make_planner`` are loaded on first use
(they pull in the GCM model).
"""

from __future__ import annotations

from typing import Any

from baselines import _moved

_moved.install()  # the flat layout's module names, for one release

__all__ = ["plan_once", "plan_result", "build_problem", "make_planner", "PLANNERS", "SAMPLERS"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from baselines.planning import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'baselines' has no attribute {name!r}")
