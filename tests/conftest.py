"""Shared fixtures: every shipped scenario, small synthetic obstacle sets."""

from __future__ import annotations

import numpy as np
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
