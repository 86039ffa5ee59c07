"""The hard forest (the paper's Fig. 7 layout): seeded, valid ends, a canopy that must be passed
under, and the shipped ``forest_hard`` is its seed 1."""

from __future__ import annotations

import numpy as np
import pytest

from gcm_env.connectivity import GCMModel
from gcm_env.forest_hard import CANOPY_BOTTOM, PLATEAU_HEIGHT, RIVER_X, generate_hard_forest
from gcm_env.geometry import ObstacleField
from gcm_env.scenario import SCENARIO_DIR, load_scenario, save_scenario


def test_same_seed_same_forest_and_other_seeds_differ(tmp_path):
    a, b, c = generate_hard_forest(3), generate_hard_forest(3), generate_hard_forest(4)
    save_scenario(a, tmp_path / "a.yaml")
    save_scenario(b, tmp_path / "b.yaml")
    save_scenario(c, tmp_path / "c.yaml")
    assert (tmp_path / "a.yaml").read_text() == (tmp_path / "b.yaml").read_text()
    assert (tmp_path / "a.yaml").read_text() != (tmp_path / "c.yaml").read_text()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ends_are_valid_and_the_canopy_closes_the_sky_over_the_river(seed):
    s = generate_hard_forest(seed)
    model = GCMModel.from_scenario(s)
    assert model.explain_invalid(s.start) is None and model.explain_invalid(s.goal) is None
    assert np.all(s.start[:, 2] > PLATEAU_HEIGHT) and np.all(s.start[:, 0] < RIVER_X[0])
    assert np.all(s.goal[:, 0] > RIVER_X[1])
    field = ObstacleField(s.obstacles)
    x_mid = 0.5 * sum(RIVER_X)
    ys = np.linspace(0.2, 19.8, 50)
    for z in (CANOPY_BOTTOM + 0.3, 3.5, 4.8):  # inside the leaves everywhere across the river
        pts = np.column_stack([np.full_like(ys, x_mid), ys, np.full_like(ys, z)])
        assert np.all(field.min_clearance(pts) < 1e-9), z
    # under the leaves, between the plateau's height and the canopy, most of the river is open
    low = np.column_stack([np.full_like(ys, x_mid), ys, np.full_like(ys, 1.3)])
    assert np.mean(field.min_clearance(low) > s.gcm.d_M) > 0.5


def test_shipped_forest_hard_is_seed_one(tmp_path):
    save_scenario(generate_hard_forest(1, name="forest_hard"), tmp_path / "f.yaml")
    assert (tmp_path / "f.yaml").read_text() == (SCENARIO_DIR / "forest_hard.yaml").read_text()
    assert load_scenario("forest_hard").name == "forest_hard"


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"density_goal": -0.1}, "density_goal"),
        ({"density_start": float("nan")}, "density_start"),
        ({"trunks": -1}, "trunks"),
        ({"n_robots": 96}, "96 robots"),
    ],
)
def test_bad_arguments_say_which(kwargs, message):
    with pytest.raises(ValueError, match=message):
        generate_hard_forest(0, **kwargs)


@pytest.mark.slow
def test_trrt_crosses_the_hard_forest_within_an_iteration_budget():
    from baselines.planning.pipeline import build_problem, make_planner

    problem = build_problem("forest_hard")
    planner = make_planner(problem, "trrt", relabel_samples=True)
    sc = problem.scenario
    res = planner.solve(sc.start, sc.goal, time_limit=None, max_iterations=30_000, rng=0)
    assert res.stats.solved, res.stats.failure
    under = res.path[:, :, 0].mean(axis=1)
    in_river = (under > RIVER_X[0] + 0.5) & (under < RIVER_X[1] - 0.5)
    assert in_river.any() and np.all(res.path[in_river][:, :, 2] < CANOPY_BOTTOM)
