"""The procedural forest generator: validity, determinism, round trips, fleet formations."""

from __future__ import annotations

import numpy as np
import pytest

from gcm_env.connectivity import GCMModel
from gcm_env.generate import MAX_ROBOTS, formation, generate_forest
from gcm_env.geometry import ObstacleField
from gcm_env.scenario import (
    Cylinder,
    GCMParams,
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)


def _assert_valid(s):
    model = GCMModel.from_scenario(s)
    for key in ("start", "goal"):
        q = getattr(s, key)
        assert model.explain_invalid(q) is None, key
        assert bool(model.is_valid(q))
        assert s.bounds.contains(q[:, :3]).all()


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 11])
@pytest.mark.parametrize("n_robots", range(2, 9))
def test_start_and_goal_always_valid(seed, n_robots):
    s = generate_forest(seed, n_robots=n_robots)
    assert s.n_robots == n_robots
    assert s.start.shape == s.goal.shape == (n_robots, 4)
    _assert_valid(s)
    assert len(s.obstacles) >= 20  # density 0.06 on 20 x 20 m: 24 trees and rocks (+ crowns)


@pytest.mark.parametrize("density", [0.15, 0.3])
def test_dense_forests_still_valid(density):
    s = generate_forest(5, density=density, n_robots=4)
    _assert_valid(s)
    trunks_and_rocks = len(s.obstacles) - sum(
        1 for o in s.obstacles if not isinstance(o, Cylinder) and o.center[2] > 1.5
    )
    assert trunks_and_rocks > 0.5 * density * 400


def test_obstacles_keep_clear_of_start_and_goal():
    s = generate_forest(4, density=0.2)
    field = ObstacleField(s.obstacles)
    p = s.gcm
    for q in (s.start, s.goal):
        assert field.min_clearance(q[:, :3]).min() >= p.d_M + 0.5 - 1e-9
        ev = GCMModel.from_scenario(s).evaluate(q, need_weights=True)
        linked = (ev.weights["gamma_a"] > 0) & (ev.weights["beta"] > 0)
        assert np.all(ev.weights["gamma_b"][linked] == 1.0)


def test_same_seed_same_scenario_and_seeds_differ():
    a = scenario_to_dict(generate_forest(7))
    b = scenario_to_dict(generate_forest(7))
    c = scenario_to_dict(generate_forest(8))
    assert a == b
    assert a["obstacles"] != c["obstacles"]


def test_generator_argument_is_used_as_is():
    a = generate_forest(np.random.default_rng(42), name="g")
    b = generate_forest(np.random.default_rng(42), name="g")
    assert scenario_to_dict(a) == scenario_to_dict(b)
    assert generate_forest(np.random.default_rng(0)).name == "forest-generated"


def test_save_load_round_trip(tmp_path):
    s = generate_forest(3, n_robots=6, size=(16, 12, 4), density=0.1)
    path = tmp_path / "f.yaml"
    save_scenario(s, path)
    back = load_scenario(path)  # runs the loader's validity check too
    d0, d1 = scenario_to_dict(s), scenario_to_dict(back)
    assert d0["name"] == d1["name"] == "forest-s3"
    assert len(d0["obstacles"]) == len(d1["obstacles"])
    for o0, o1 in zip(d0["obstacles"], d1["obstacles"], strict=True):
        assert o0.keys() == o1.keys()
        for k in o0:
            np.testing.assert_allclose(o0[k], o1[k], rtol=0, atol=1e-9) if k != "type" else None
    np.testing.assert_allclose(back.start, s.start, atol=1e-12)
    np.testing.assert_allclose(back.goal, s.goal, atol=1e-12)
    again = scenario_from_dict(d1, source="dict")
    assert scenario_to_dict(again) == d1


def test_names_and_description():
    s = generate_forest(9)
    assert s.name == "forest-s9"
    assert "seed 9" in s.description
    assert generate_forest(9, name="mine").name == "mine"


def test_start_and_goal_in_opposite_corners():
    s = generate_forest(2, size=(30, 20, 5))
    cs, cg = s.start[:, :2].mean(axis=0), s.goal[:, :2].mean(axis=0)
    assert cs[0] < 10 and cs[1] < 10
    assert cg[0] > 20 and cg[1] > 10


@pytest.mark.parametrize("n", [2, 3, 4, 5, 8, 9, 16, 25])
def test_formation_is_connected_and_collision_free(n):
    off = formation(n)
    assert off.shape == (n, 3)
    np.testing.assert_allclose(off[:, :2].mean(axis=0), 0.0, atol=1e-12)
    model = GCMModel(GCMParams(), ObstacleField(()))
    q = off + [0.0, 0.0, 1.5]
    assert model.explain_invalid(q) is None
    assert float(model.lambda2(q)) >= 0.5


def test_formation_respects_max_extent_with_layers():
    off = formation(12, max_extent=(2.0, 2.0))
    assert np.ptp(off[:, 0]) <= 2.0 + 1e-9 and np.ptp(off[:, 1]) <= 2.0 + 1e-9
    assert len(np.unique(off[:, 2])) == 3  # 2 x 2 per layer
    model = GCMModel(GCMParams(), ObstacleField(()))
    assert model.explain_invalid(off + [0, 0, 1]) is None


def test_narrow_workspace_uses_a_long_formation():
    s = generate_forest(0, size=(20, 4, 2), n_robots=8)
    assert np.ptp(s.start[:, 2]) == 0.0  # one layer fits
    _assert_valid(s)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_robots": 1}, "n_robots"),
        ({"n_robots": 2.5}, "n_robots"),
        ({"size": (20, 20)}, "size"),
        ({"size": (20, 0, 5)}, "size"),
        ({"size": (20, float("nan"), 5)}, "size"),
        ({"density": -0.1}, "density"),
        ({"density": float("inf")}, "density"),
        ({"n_robots": 40, "size": (6, 6, 2)}, "do not fit"),
        ({"tree_fraction": 1.5}, "tree_fraction"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        generate_forest(0, **kwargs)


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True])
def test_bad_seed(seed):
    with pytest.raises(ValueError, match="seed"):
        generate_forest(seed)


def test_zero_density_is_empty():
    s = generate_forest(0, density=0.0, n_robots=3)
    assert s.obstacles == ()
    _assert_valid(s)


def test_every_accepted_fleet_size_gets_a_valid_start_and_goal():
    """Issue 18: each n_robots from 2 to MAX_ROBOTS in the default workspace (RandomForest's),
    one formation check per size; the same formation on every call."""
    for n in range(2, MAX_ROBOTS + 1):
        s = generate_forest(n, n_robots=n, density=0.0)
        assert s.n_robots == n
        _assert_valid(s)
        assert np.ptp(s.start[:, :2], axis=0).max() < 20 and s.start[:, 0].max() < 10
    again = generate_forest(1, n_robots=64, density=0.0)
    np.testing.assert_array_equal(again.start, generate_forest(2, n_robots=64, density=0.0).start)
    with pytest.raises(ValueError, match=r"n_robots must be an integer in \[2, 100\]"):
        generate_forest(0, n_robots=MAX_ROBOTS + 1)


def test_grid_formation_kept_where_valid():
    """Sizes whose grid formation was valid keep it (trained policies and datasets rely on it);
    64 robots, whose grid was not (lambda2 0.169), get a packed lattice in layers."""
    for n in (3, 4, 6, 8, 48):
        s = generate_forest(0, n_robots=n, density=0.0)
        off = formation(n, max_extent=(8.0, 18.0))
        np.testing.assert_allclose(
            s.start[:, :3] - s.start[:, :3].mean(0), off - off.mean(0), atol=2e-3
        )
    s = generate_forest(0, n_robots=64, density=0.0)
    assert len(np.unique(s.start[:, 2])) > 2
    assert float(GCMModel.from_scenario(s).lambda2(s.start)) > 1.0


@pytest.mark.parametrize("n_robots", [64, 80])
def test_random_forest_env_makes_large_fleets(n_robots):
    """The fleets of issue 18 on the env itself, obstacles included."""
    import gymnasium as gym

    import gcm_env  # noqa: F401

    env = gym.make("gcm_env/RandomForest-v1", generator_kwargs={"n_robots": n_robots})
    env.reset(seed=3)
    sim = env.unwrapped.sim
    assert sim.n_robots == n_robots
    _assert_valid(sim.scenario)
