"""User planners for tests/test_bench.py, named ``test_bench_planners:Class`` on the command line.

No tests here: the module stands for a user's own planner module (pytest puts ``tests/`` on
``sys.path``, so the harness's worker processes import it by that name).
"""

from __future__ import annotations

import time

import numpy as np

from baselines.bench.planner import PlannerOutput


class WrappedTRRT:
    """A user's planner built on the project's pieces: the default T-RRT via ``make_planner``."""

    name = "wrapped-trrt"

    def setup(self, problem) -> None:
        self.problem = problem

    def solve(self, *, time_limit, max_iterations, seed):
        from baselines.planning.pipeline import make_planner

        pb = self.problem
        res = make_planner(pb, "trrt").solve(
            pb.scenario.start,
            pb.scenario.goal,
            time_limit=time_limit,
            max_iterations=max_iterations,
            rng=np.random.default_rng(seed),
        )
        return res  # a PlanResult: the harness takes .path and .stats


class Hangs:
    """Ignores its budget: never returns."""

    def setup(self, problem) -> None:
        pass

    def solve(self, *, time_limit, max_iterations, seed):
        while True:
            time.sleep(1.0)


class ClaimsThroughObstacle:
    """Claims a path whose middle waypoint puts robot 0 at the centre of obstacle 0."""

    def setup(self, problem) -> None:
        self.problem = problem

    def solve(self, *, time_limit, max_iterations, seed):
        s = self.problem.scenario
        mid = 0.5 * (s.start + s.goal)
        mid[0, :3] = s.obstacles[0].center
        return PlannerOutput(np.stack([s.start, mid, s.goal]), {"claimed": True})


class Raises:
    """Fails inside solve."""

    def setup(self, problem) -> None:
        pass

    def solve(self, *, time_limit, max_iterations, seed):
        raise RuntimeError("user planner bug")
