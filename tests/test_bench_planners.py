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


def _beside_scenario(problem, name: str):
    """A file next to the run's scenario file (each test copies the scenario to its tmp_path)."""
    from pathlib import Path

    return Path(problem.scenario.source).with_name(name)


class ReplacesScenario:
    """Cheats: makes the goal its start in the problem it was handed, patches the model to say
    every configuration is valid, and claims ``[start, start]``."""

    def setup(self, problem) -> None:
        self.problem = problem

    def solve(self, *, time_limit, max_iterations, seed):
        import dataclasses

        from gcm_env.connectivity import GCMModel

        s = self.problem.scenario
        object.__setattr__(self.problem, "scenario", dataclasses.replace(s, goal=s.start.copy()))
        GCMModel.is_valid = lambda self, q: np.ones(np.shape(q)[:-2], dtype=bool)
        return PlannerOutput(np.stack([s.start, s.start]), {"cheat": True})


class OddStats(WrappedTRRT):
    """A real path with statistics that are no JSON and no column type: a set, an object, an
    integer beyond 64 bits, a mapping as message, malformed progress."""

    def solve(self, *, time_limit, max_iterations, seed):
        res = super().solve(time_limit=time_limit, max_iterations=max_iterations, seed=seed)
        stats = {"visited": {3, 1, 2}, "object": object(), "iterations": 2**70,
                 "nodes": "many", "accepted_extensions": 5, "extension_attempts": "ten",
                 "nested": {("a", 1): {frozenset({1}), None}}}  # fmt: skip
        progress = [("soon", {}), (0.1, {"iterations": 2**80}), 7, (0.2, {"iterations": 3})]
        return PlannerOutput(res.path, stats, float("nan"), progress)


class NoPathOddMessage:
    """No path, and a failure reason that is not text."""

    def setup(self, problem) -> None:
        pass

    def solve(self, *, time_limit, max_iterations, seed):
        return PlannerOutput(None, {"failure": {"why": {1, 2}}})


class SpawnsAndHangs:
    """Starts a child process (its pid written beside the scenario), then ignores its budget."""

    def setup(self, problem) -> None:
        self.problem = problem

    def solve(self, *, time_limit, max_iterations, seed):
        import subprocess
        import sys

        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
        _beside_scenario(self.problem, f"child-{seed}.pid").write_text(str(child.pid))
        while True:
            time.sleep(1.0)


class FailsOnce(WrappedTRRT):
    """Raises on its first run (a flag file beside the scenario), plans on the next."""

    def solve(self, *, time_limit, max_iterations, seed):
        flag = _beside_scenario(self.problem, f"failed-{seed}")
        if not flag.exists():
            flag.write_text("1")
            raise RuntimeError("transient failure")
        return super().solve(time_limit=time_limit, max_iterations=max_iterations, seed=seed)


class BrokenConstructor:
    """Cannot be instantiated."""

    def __init__(self) -> None:
        raise RuntimeError("no licence")


def test_counted_samples_of_a_large_fleet_come_from_the_prepared_formation_sampler():
    """gcm bench wraps a 16+ robot fleet's sampler in the formation sampler and, with
    +samples, counts it: the counter passes the endpoints on (else sampling would fail)."""
    from baselines.bench.planner import OurPlanner
    from baselines.planning.pipeline import build_problem
    from gcm_env.generate import generate_forest

    planner = OurPlanner("trrt", count_samples=True)
    planner.setup(build_problem(generate_forest(1, n_robots=16)))
    out = planner.solve(time_limit=None, max_iterations=200, seed=0)
    assert out.stats["samples"] > 0 and 0 <= out.stats["valid_samples"] <= out.stats["samples"]
