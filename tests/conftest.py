"""Shared fixtures: every shipped scenario, synthetic obstacle sets, a problem with no path."""

from __future__ import annotations

import os

# One torch / OpenMP thread in tests: with two, torch's OpenMP workers spin against any other
# busy process and a small MAPPO smoke run went from 14 s to 197 s on a loaded 2-core machine.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest

from gcm_env.scenario import Box, Cylinder, Sphere, list_scenarios, load_scenario

SHIPPED = list_scenarios()


@pytest.fixture(params=SHIPPED)
def shipped_scenario(request):
    return load_scenario(request.param)


def random_obstacles(rng: np.random.Generator, n: int = 6, span: float = 4.0) -> list:
    """A mix of yawed boxes, vertical cylinders and spheres inside [0, span]^3."""
    out = []
    for i in range(n):
        c = rng.uniform(0, span, 3)
        kind = i % 3
        if kind == 0:
            out.append(Box(c, rng.uniform(0.2, 1.5, 3), float(rng.uniform(-np.pi, np.pi))))
        elif kind == 1:
            out.append(Cylinder(c, float(rng.uniform(0.1, 0.8)), float(rng.uniform(0.3, 2.5))))
        else:
            out.append(Sphere(c, float(rng.uniform(0.1, 0.8))))
    return out


def enclosed_goal_dict() -> dict:
    """A scenario file's fields: start outside, goal inside a closed box; no path exists.

    Start and goal are valid configurations; the six walls seal the goal in.
    """
    walls = [
        ([7.95, 2.5, 1.5], [0.1, 3.2, 1.2]),
        ([11.05, 2.5, 1.5], [0.1, 3.2, 1.2]),
        ([9.5, 0.95, 1.5], [3.2, 0.1, 1.2]),
        ([9.5, 4.05, 1.5], [3.2, 0.1, 1.2]),
        ([9.5, 2.5, 0.95], [3.2, 3.2, 0.1]),
        ([9.5, 2.5, 2.05], [3.2, 3.2, 0.1]),
    ]
    return {
        "name": "enclosed",
        "bounds": {"min": [0, 0, 0], "max": [12, 5, 3]},
        "obstacles": [{"type": "box", "center": c, "size": s} for c, s in walls],
        "fleet": {
            "start": [[1, 1.5, 1.5, 0], [1, 3.5, 1.5, 0], [3, 1.5, 1.5, 0], [3, 3.5, 1.5, 0]],
            "goal": [
                [8.5, 1.5, 1.5, 0],
                [8.5, 3.5, 1.5, 0],
                [10.5, 1.5, 1.5, 0],
                [10.5, 3.5, 1.5, 0],
            ],
        },
    }


def drive(env, policy, seed: int = 0) -> tuple[str, np.ndarray]:
    """One episode of ``policy`` (the ``reset(env, seed)``/``act(obs)`` protocol of
    baselines.data.evaluate) from ``env.reset(seed=seed)``: its termination cause ("" for the
    time limit) and the actions it took, one row per step."""
    obs, _ = env.reset(seed=seed)
    policy.reset(env, seed)
    done, info, actions = False, {}, []
    while not done:
        actions.append(policy.act(obs))
        obs, _, terminated, truncated, info = env.step(actions[-1])
        done = terminated or truncated
    return info.get("termination_cause", ""), np.array(actions)
