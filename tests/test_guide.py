"""The planar workspace guide and the guided sampler (baselines/planning/guide.py), and their
wiring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.planning.guide import GuidedSampler, GuideParams, plane_guide
from baselines.planning.pipeline import PipelineConfig, build_problem, make_planner, plan_result
from baselines.planning.sampling import GCMSampler, make_sampler


@pytest.fixture(scope="module")
def warehouse():
    return PipelineConfig().build_problem("warehouse")


def _guided(problem, **kw) -> GuidedSampler:
    base = make_sampler("gcm", problem.space, problem.scenario.gcm)
    return GuidedSampler(base, problem.model, problem.space, GuideParams(**kw))


def test_guide_joins_start_and_goal_through_free_cells(warehouse):
    gs = _guided(warehouse)
    sc = warehouse.scenario
    g = gs.prepare(sc.start, sc.goal)
    assert g is not None and len(g.points) >= 2
    assert np.allclose(g.points[0], sc.start[:, :2].mean(0), atol=0.2)
    assert np.allclose(g.points[-1], sc.goal[:, :2].mean(0), atol=0.2)
    assert np.all(np.diff(g.arc) > 0) and math.isclose(g.arc[-1], g.length)
    # every vertex keeps the clearance the guide was found with (obstacles inflated by it)
    pts = np.column_stack([g.points, np.full(len(g.points), sc.planar.height)])
    clr = warehouse.model.field.min_clearance(pts)
    assert clr.min() >= g.clearance - 1e-9 >= sc.gcm.d_m
    # the guide goes through shelf row B's aisle (y 5.5-6.8 at x 8.5-9.5): the only way
    inside = (g.points[:, 0] > 8.5) & (g.points[:, 0] < 9.5)
    assert inside.any() and np.all((g.points[inside, 1] > 5.5) & (g.points[inside, 1] < 6.8))
    assert gs.prepare(sc.start, sc.goal) is g  # the same endpoints reuse it


def test_no_guide_in_3d_or_without_a_free_path(warehouse):
    academic = build_problem("academic")
    assert plane_guide(
        academic.model.field, academic.space, academic.scenario.start,
        academic.scenario.goal, GuideParams(), d_m=0.25, d_M=0.5, D=2.5,
    ) is None  # fmt: skip
    with pytest.raises(ValueError, match="planar"):
        GuidedSampler(None, academic.model, academic.space)
    # a clearance no cell keeps: no guide, and the sampler is the wrapped one, draw for draw
    gs = _guided(warehouse, clearance=50.0)
    assert gs.prepare(warehouse.scenario.start, warehouse.scenario.goal) is None
    a = gs.sample_batch(np.random.default_rng(3), 32)
    b = gs.base.sample_batch(np.random.default_rng(3), 32)
    assert np.array_equal(a, b)


def test_guide_samples_are_deterministic_on_the_plane_and_mostly_valid(warehouse):
    gs = _guided(warehouse)
    sc = warehouse.scenario
    gs.prepare(sc.start, sc.goal)
    q1 = gs.sample_batch(np.random.default_rng(7), 400)
    q2 = gs.sample_batch(np.random.default_rng(7), 400)
    assert np.array_equal(q1, q2)
    assert not np.array_equal(q1, gs.sample_batch(np.random.default_rng(8), 400))
    assert q1.shape == (400, sc.n_robots, 4)
    assert np.all(q1[..., 2] == sc.planar.height)
    assert np.all(warehouse.space.contains(q1))
    assert np.all((q1[..., 3] >= -math.pi) & (q1[..., 3] < math.pi))
    files = gs.guide_samples(np.random.default_rng(7), 1000)
    valid = warehouse.checker.evaluate(files).valid
    # filed along the guide, most are valid (the GCM shooting function: about 25 % here)
    assert valid.mean() > 0.6
    # and many lie in the aisle of shelf row B, where GCM samples almost never do
    in_aisle = ((files[..., 0] > 8.5) & (files[..., 0] < 9.5)).any(axis=1)
    assert (in_aisle & valid).mean() > 0.05


def test_fraction_zero_and_one(warehouse):
    sc = warehouse.scenario
    off = _guided(warehouse, fraction=0.0)
    off.prepare(sc.start, sc.goal)
    a = off.sample_batch(np.random.default_rng(1), 16)
    assert np.array_equal(a, off.base.sample_batch(np.random.default_rng(1), 16))
    on = _guided(warehouse, fraction=1.0, lateral=0.0)
    g = on.prepare(sc.start, sc.goal)
    q = on.sample_batch(np.random.default_rng(1), 64)
    # no lateral noise: every robot on the guide polyline
    d = np.linalg.norm(q[:, :, None, :2] - g.points[None, None], axis=-1).min(axis=-1)
    assert d.max() < 0.1


def test_bad_params_are_refused():
    for kw in (
        {"fraction": 1.5},
        {"cell": 0},
        {"clearance": -1},
        {"spacing": (1.0, 0.5)},
        {"lateral": -0.1},
        {"narrow_bias": -1},
        {"clearance_weight": -1},
    ):
        with pytest.raises(ValueError):
            GuideParams(**kw)


def test_wiring_planar_only(warehouse):
    p = make_planner(warehouse, "trrt", "gcm")
    assert isinstance(p.sampler, GuidedSampler)
    assert isinstance(make_planner(warehouse, "trrt", "gcm", guide=False).sampler, GCMSampler)
    academic = build_problem("academic")
    assert isinstance(make_planner(academic, "trrt", "gcm", guide=True).sampler, GCMSampler)
    # a sampler object is used as given
    smp = make_sampler("gcm", warehouse.space, warehouse.scenario.gcm)
    assert make_planner(warehouse, "trrt", smp).sampler is smp
    d = PipelineConfig().to_dict()
    assert d["guide"] is None and d["guide_params"]["fraction"] == GuideParams().fraction
    assert PipelineConfig(guide=False).planner_guide() is False


def test_guided_warehouse_plans_within_an_iteration_budget(warehouse):
    # unsolved in 60 000 iterations without the guide (docs/results.md); seeds 0-9 took
    # 1 742-10 639 iterations with it
    r1 = plan_result(warehouse, 3, time_limit=None, max_iterations=30_000, relabel_samples=True)
    assert r1.solved, r1.stats.failure
    ok, seg = warehouse.checker.check_path(r1.path)
    assert ok, seg
    assert np.array_equal(r1.path[0], warehouse.scenario.start)
    assert np.array_equal(r1.path[-1], warehouse.scenario.goal)
    r2 = plan_result(warehouse, 3, time_limit=None, max_iterations=30_000, relabel_samples=True)
    assert np.array_equal(r1.path, r2.path) and r1.stats.iterations == r2.stats.iterations


def test_plan_file_names_the_guided_sampler(warehouse):
    from baselines.cli import _planner_sampler, _sampler_params

    d = _sampler_params(_planner_sampler(warehouse, PipelineConfig()))
    assert d["name"] == "GuidedSampler" and d["base"]["name"] == "GCMSampler"
    assert d["guide"]["fraction"] == GuideParams().fraction
    assert d["guide"]["spacing"] == [0.7, 1.25] and d["guide"]["lateral"] == 0.25
    off = _sampler_params(_planner_sampler(warehouse, PipelineConfig(guide=False)))
    assert off == {"name": "GCMSampler", "D": 2.5, "r_in": 0.25}
    academic = build_problem("academic")
    assert _sampler_params(_planner_sampler(academic, PipelineConfig()))["name"] == "GCMSampler"
