"""The hard requirements are defined once: the validity flag, violations() and explain_invalid
agree on every configuration, up to the rounding of the ramps; a scenario's d_m is honoured."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.planning.sampling import make_sampler
from baselines.planning.space import FleetSpace
from gcm_env.connectivity import GCMModel
from gcm_env.scenario import ScenarioError, load_scenario, scenario_from_dict

TRIANGLE = [[2.0, 2.0, 1.0, 0.0], [4.0, 2.0, 1.0, 0.0], [3.0, 3.7, 1.0, 0.0]]


def _scenario(gap: float, gcm: dict | None = None, check: bool = True):
    """A triangle fleet whose robot 0 is ``gap`` m above a box's top face (y = 1.7 - ...)."""
    d = {
        "name": "keepout",
        "bounds": {"min": [0, 0, 0], "max": [10, 6, 2]},
        "obstacles": [{"type": "box", "center": [2.0, 1.5 - gap, 1.0], "size": [1, 1, 2]}],
        "fleet": {"start": TRIANGLE, "goal": [[x + 4, y, z, a] for x, y, z, a in TRIANGLE]},
    }
    if gcm:
        d["gcm"] = gcm
    return scenario_from_dict(d, source="keepout.yaml", check=check)


def test_a_scenario_d_m_is_honoured_by_the_check_the_model_and_the_sampler():
    assert _scenario(0.45).gcm.d_m == 0.25  # the default keeps 0.45 m: valid
    with pytest.raises(ScenarioError, match=r"robot 0 .* 0\.450 m from obstacle 0 .*d_m = 0\.46"):
        _scenario(0.45, {"d_m": 0.46})
    s = _scenario(0.45, {"d_m": 0.46}, check=False)
    model = GCMModel.from_scenario(s)
    obstacle, robot, outside = model.violations(s.start)
    assert obstacle.tolist() == [True, False, False] and not robot.any() and not outside.any()
    assert not model.is_valid(s.start)
    sampler = make_sampler("gcm", FleetSpace.from_scenario(s), s.gcm)
    assert sampler.r_in == 0.46  # the shooting function's inner radius is the scenario's d_m


def test_flag_violations_and_explanation_agree_at_the_edges():
    s = load_scenario("academic")
    model = GCMModel.from_scenario(s)
    prm = s.gcm
    wall = s.obstacles[0]  # box at x = 4, solid for y in [0, 1]
    face = wall.center[0] - wall.size[0] / 2
    eps = [-1e-9, -1e-15, 0.0, 1e-16, 1e-15, 1e-12, 1e-9, 1e-6]
    q = np.repeat(s.start[None], 3 * len(eps), axis=0)
    for n, e in enumerate(eps):
        q[n, 0, :3] = [face - prm.d_m - e, 0.5, 1.0]  # robot 0 about d_m from the wall
        q[len(eps) + n, 1, :3] = q[len(eps) + n, 0, :3] + [prm.dxy_min + e, 0, prm.dz_min / 2]
        q[2 * len(eps) + n, 3, :3] = [12.0 + e, 3.5, 1.0]  # robot 3 about the x bound
    obstacle, robot, outside = model.violations(q)
    ev = model.evaluate(q)
    flagged = obstacle | robot | outside
    for b in range(len(q)):
        why = model.explain_invalid(q[b])
        hard = why is not None and "lambda2" not in why
        assert hard == bool(flagged[b].any()), (b, why)
        if hard:
            assert not ev.valid[b]
        inside = not outside[b].any()
        if inside:  # in bounds, a robot is flagged exactly where its alpha is zero
            np.testing.assert_array_equal(obstacle[b] | robot[b], ev.alpha[b] == 0.0)
    # each kind of edge is seen on both sides
    for part, flags in ((0, obstacle[:, 0]), (1, robot[:, 1]), (2, outside[:, 3])):
        seen = flags[part * len(eps) : (part + 1) * len(eps)]
        assert seen.any() and not seen.all(), part
