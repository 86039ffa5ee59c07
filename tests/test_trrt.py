"""T-RRT and AT-RRT (baselines/planning/trrt.py, atrrt.py) with their checker and objective.

Every returned path is re-checked here independently of the planner's bookkeeping: each local
path is interpolated at the resolution by this file's own code and ``GCMModel.is_valid`` is
called directly.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from baselines.planning.atrrt import ATRRTParams
from baselines.planning.cost import GCMObjective, resample_by_arc_length
from baselines.planning.pipeline import build_problem, make_planner, plan_once, plan_result
from baselines.planning.trrt import TRRTParams
from gcm_env.connectivity import GCMModel
from gcm_env.scenario import load_scenario, scenario_from_dict
from tests.conftest import enclosed_goal_dict

RES = 0.05


def independent_check(model: GCMModel, path: np.ndarray, resolution: float = RES) -> None:
    """Assert every configuration on every local path of ``path`` is valid at ``resolution``."""
    assert path.ndim == 3 and path.shape[-1] == 4 and len(path) >= 2
    for k in range(len(path) - 1):
        a, b = path[k, :, :3], path[k + 1, :, :3]
        d = float(np.max(np.linalg.norm(b - a, axis=1)))
        n = max(1, math.ceil(d / resolution))
        t = np.linspace(0.0, 1.0, n + 1)[:, None, None]
        pts = a + t * (b - a)
        ok = model.is_valid(pts)
        assert ok.all(), f"local path {k} invalid at t = {t[~ok, 0, 0][:3]}"


def assert_plan_ok(scenario, path: np.ndarray) -> None:
    assert path is not None
    assert np.allclose(path[0, :, :3], scenario.start[:, :3])
    assert np.allclose(path[-1, :, :3], scenario.goal[:, :3])
    assert np.allclose(np.cos(path[-1, :, 3]), np.cos(scenario.goal[:, 3]))
    independent_check(GCMModel.from_scenario(scenario), path)


def stats_add_up(st) -> None:
    assert st.iterations == st.accepted + st.rejected + st.null_steps
    assert st.nodes == sum(st.nodes_per_tree)
    assert 0.0 <= st.acceptance_rate <= 1.0


def enclosed_goal_scenario():
    """Start outside, goal inside a closed box: start and goal valid, no path exists."""
    return scenario_from_dict(enclosed_goal_dict())


@pytest.fixture(scope="module")
def academic():
    return build_problem("academic")


@pytest.fixture(scope="module")
def open_problem():
    return build_problem("open")


# ----------------------------------------------------------------------------- T-RRT


@pytest.mark.parametrize("seed", [0, 1])
def test_trrt_academic_path_is_valid(academic, seed):
    path, st = plan_once(academic, seed, time_limit=None, max_iterations=300_000)
    assert st.solved and st.stop_reason == "solved" and st.failure is None
    assert_plan_ok(academic.scenario, path)
    stats_add_up(st)
    assert st.time_to_first_solution is not None and st.time_to_first_solution <= st.elapsed
    assert st.rejected_invalid > 0 and st.accepted > 0


def test_same_seed_same_path(academic, open_problem):
    a, sa = plan_once(academic, 1, time_limit=None, max_iterations=100_000)
    b, sb = plan_once(academic, 1, time_limit=None, max_iterations=100_000)
    assert a is not None and np.array_equal(a, b)
    assert sa.iterations == sb.iterations and sa.nodes == sb.nodes
    c, _ = plan_once(open_problem, 5, time_limit=None, max_iterations=20_000)
    d, _ = plan_once(open_problem, 6, time_limit=None, max_iterations=20_000)
    assert c is not None and d is not None and not np.array_equal(c, d)


@pytest.mark.parametrize(
    "planner, overrides",
    [
        ("trrt-mono", {}),
        ("trrt", {"transition": "original"}),
        ("trrt", {"connect": "direct"}),
        ("trrt-mono", {"transition": "original"}),
        ("trrt-mono", {"connect": "direct"}),
        ("trrt-mono", {"goal_climb": False}),
        ("trrt", {"extension": "connect"}),
        ("trrt-mono", {"extension": "connect", "connect": "direct", "goal_climb": False}),
    ],
)
def test_variants_give_valid_paths(open_problem, planner, overrides):
    path, st = plan_once(
        open_problem, 0, planner=planner, time_limit=None, max_iterations=100_000, **overrides
    )
    assert_plan_ok(open_problem.scenario, path)
    stats_add_up(st)
    assert st.planner == planner


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_mono_trrt_academic_path_is_valid(academic, seed):
    # the mono tree's greedy goal connection: academic's goal is costlier than its surroundings
    path, st = plan_once(
        academic, seed, planner="trrt-mono", time_limit=None, max_iterations=300_000
    )
    assert st.solved and st.stop_reason == "solved", st.failure
    assert_plan_ok(academic.scenario, path)
    stats_add_up(st)
    assert st.nodes_per_tree == [st.nodes] and st.connect_attempts > 0 and st.connect_nodes > 0
    # the last node is the goal itself, reached by a greedy connection step
    assert np.array_equal(path[-1], academic.scenario.goal)


def test_mono_greedy_connection_is_deterministic_and_direct_is_the_spec_rule(academic):
    a, sa = plan_once(academic, 7, planner="trrt-mono", time_limit=None, max_iterations=20_000)
    b, sb = plan_once(academic, 7, planner="trrt-mono", time_limit=None, max_iterations=20_000)
    assert a is not None and np.array_equal(a, b) and sa.nodes == sb.nodes
    # the spec's direct rule makes no greedy nodes: every node is an extension node (+ root)
    _, sd = plan_once(
        academic, 7, planner="trrt-mono", connect="direct", time_limit=None, max_iterations=3000
    )
    assert sd.connect_nodes == 0 and sd.nodes == sd.accepted + 1 + sd.solved
    stats_add_up(sd)


def test_connect_extension_goes_past_delta_downhill_and_stays_valid(academic):
    # Move3D's connect extension: valid paths, deterministic, and some extensions go past the
    # first delta step (so the tree's edges are longer than delta), none with "step"
    a, sa = plan_once(academic, 3, time_limit=None, max_iterations=300_000, extension="connect")
    b, _ = plan_once(academic, 3, time_limit=None, max_iterations=300_000, extension="connect")
    assert sa.solved and np.array_equal(a, b)
    assert_plan_ok(academic.scenario, a)
    stats_add_up(sa)
    assert sa.extension_steps > 0
    _, ss = plan_once(academic, 3, time_limit=None, max_iterations=300_000)
    assert ss.extension_steps == 0
    with pytest.raises(ValueError, match="extension must be one of"):
        TRRTParams(extension="jump")


def test_connect_extension_stops_at_the_sample_or_before_a_climb(open_problem):
    planner = make_planner(open_problem, "trrt", extension="connect")
    sc = open_problem.scenario
    q0 = np.array(sc.start, dtype=float)
    s = planner._setup(q0, np.array(sc.goal, dtype=float), None, 10, 0)
    half = planner.params.delta / 2.0
    # a pure translation in open space keeps the cost: on to the sample itself, one straight
    # edge whose samples are the steps' (q0 excluded), the last one the sample
    shift = np.zeros_like(q0)
    shift[:, 0] = 2.0
    first = q0 + shift * (half / 2.0)
    check = planner.checker.check_motion(q0, first)
    q_end, whole = planner._extend_on(s, first, q0 + shift, check)
    assert np.array_equal(q_end, q0 + shift) and whole.valid
    assert np.allclose(whole.configs[-1], q_end) and len(whole.costs) > len(check.costs)
    direction = (whole.configs - q0)[..., :3].reshape(len(whole.configs), -1)
    assert np.allclose(direction / np.linalg.norm(direction, axis=1, keepdims=True),
                       shift[..., :3].reshape(-1) / np.linalg.norm(shift[..., :3]))  # fmt: skip
    # spreading the formation lowers lambda2 (the cost climbs): no step past the first
    centre = q0[:, :3].mean(axis=0)
    spread = q0.copy()
    spread[:, :3] = centre + 1.8 * (q0[:, :3] - centre)
    first = q0 + (spread - q0) * 0.1
    check = planner.checker.check_motion(q0, first)
    ends = planner.checker.evaluate(np.stack([first, spread]))
    assert ends.cost[1] > ends.cost[0]
    q_end, whole = planner._extend_on(s, first, spread, check)
    assert np.array_equal(q_end, first) and whole is check


def test_original_transition_on_academic(academic):
    path, st = plan_once(
        academic, 0, time_limit=None, max_iterations=300_000, transition="original"
    )
    assert_plan_ok(academic.scenario, path)


def test_waypoint_costs_match_the_model(open_problem):
    r = plan_result(open_problem, 1, time_limit=None, max_iterations=100_000)
    ev = open_problem.model.evaluate(r.path)
    assert np.allclose(r.costs, ev.cost) and np.allclose(r.lambda2, ev.lambda2)
    assert np.all(r.lambda2 >= open_problem.scenario.gcm.lambda2_min)


@pytest.mark.parametrize("planner", ["trrt", "trrt-mono"])
def test_enclosed_goal_no_path_within_budget(planner):
    pb = build_problem(enclosed_goal_scenario())
    budget = 1.5
    t0 = time.perf_counter()
    path, st = plan_once(pb, 0, planner=planner, time_limit=budget)
    wall = time.perf_counter() - t0
    assert path is None and not st.solved
    assert st.stop_reason == "time_limit"  # the wall budget is the one that ended it
    assert st.elapsed >= budget and wall >= budget  # no assertion on how fast the machine is
    assert "time limit" in st.failure and "invalid" in st.failure
    assert st.iterations > 0 and st.rejected_invalid > 0
    stats_add_up(st)


def test_iteration_budget_and_stop_callback():
    pb = build_problem(enclosed_goal_scenario())
    path, st = plan_once(pb, 0, time_limit=None, max_iterations=500)
    assert path is None and st.iterations == 500 and st.stop_reason == "iteration_limit"
    assert "iteration limit" in st.failure
    calls = []
    r = plan_result(
        pb,
        0,
        time_limit=None,
        max_iterations=10**6,
        stop=lambda: len(calls) > 100 or calls.append(1),
    )
    assert r.path is None and r.stats.stop_reason == "stopped" and r.stats.iterations <= 101


def test_disconnected_start_fails_at_once():
    s = load_scenario("open")
    spread = np.array(s.start)
    spread[:, 0] += np.array([0, 5, 10, 15])  # 5 m apart: out of range, lambda2 = 0
    d = {
        "name": "spread",
        "bounds": {"min": s.bounds.lo.tolist(), "max": s.bounds.hi.tolist()},
        "fleet": {"start": spread.tolist(), "goal": np.array(s.goal).tolist()},
    }
    pb = build_problem(scenario_from_dict(d, check=False))
    path, st = plan_once(pb, 0, time_limit=None, max_iterations=1000)
    assert path is None and st.stop_reason == "invalid_start"
    assert "start configuration is invalid" in st.failure and "lambda2" in st.failure
    assert st.iterations == 0


def test_trivial_problem_connects_directly(open_problem):
    s = open_problem.scenario
    goal = np.array(s.start)
    goal[:, 0] += 0.3
    planner = make_planner(open_problem, "trrt-mono")
    r = planner.solve(s.start, goal, time_limit=None, max_iterations=1000, rng=0)
    assert r.solved and len(r.path) == 2 and r.stats.iterations == 0


def test_progress_callback_and_parameters(open_problem):
    seen = []
    planner = make_planner(open_problem, "trrt")
    r = planner.solve(
        open_problem.scenario.start,
        open_problem.scenario.goal,
        time_limit=None,
        max_iterations=100_000,
        rng=np.random.default_rng(0),
        progress=seen.append,
        progress_interval=0.0,
    )
    assert r.solved and seen and seen[-1].iterations <= r.stats.iterations
    with pytest.raises(ValueError, match="transition"):
        TRRTParams(transition="fast")
    with pytest.raises(ValueError, match="delta"):
        TRRTParams(delta=0)
    with pytest.raises(ValueError, match="min_cost_range"):
        TRRTParams(min_cost_range=0.0)
    with pytest.raises(ValueError, match="budget|time_limit"):
        planner.solve(open_problem.scenario.start, open_problem.scenario.goal, time_limit=None)
    assert TRRTParams().to_dict()["cost_threshold"] is None  # JSON-safe


def test_cost_threshold_rejects(open_problem):
    # every configuration costs more than 1 (c >= c_max * exp(0.2 - 4)): nothing is accepted
    path, st = plan_once(open_problem, 0, time_limit=None, max_iterations=300, cost_threshold=1.0)
    assert path is None and st.accepted == 0 and st.rejected_cost_threshold > 0


# ----------------------------------------------------------------------------- AT-RRT


def test_atrrt_improves_and_stays_valid(open_problem):
    r = plan_result(open_problem, 0, planner="atrrt", time_limit=None, max_iterations=2500)
    st = r.stats
    assert_plan_ok(open_problem.scenario, r.path)
    assert st.stop_reason == "iteration_limit" and st.solved
    assert st.cycles_added > 0
    assert st.best_solution_cost <= st.first_solution_cost + 1e-9
    # the graph cost is the objective's integral cost of the returned path
    obj = open_problem.objective
    total = 0.0
    for k in range(len(r.path) - 1):
        cfg = open_problem.checker.motion_configs(r.path[k], r.path[k + 1], include_start=True)
        total += obj.motion_cost(cfg, obj.cost(cfg))
    assert total == pytest.approx(st.best_solution_cost, rel=1e-6)


@pytest.mark.parametrize("connect", ["greedy", "direct"])
def test_atrrt_mono_improves_and_stays_valid(open_problem, connect):
    r = plan_result(
        open_problem,
        1,
        planner="atrrt",
        bidirectional=False,
        connect=connect,
        time_limit=None,
        max_iterations=4000,
    )
    st = r.stats
    assert_plan_ok(open_problem.scenario, r.path)
    assert st.solved and len(st.nodes_per_tree) == 1 and st.cycles_added > 0
    assert st.best_solution_cost <= st.first_solution_cost + 1e-9


def test_atrrt_node_limit_and_interrupt(open_problem):
    r = plan_result(
        open_problem, 1, planner="atrrt", time_limit=None, max_iterations=10**6, max_nodes=800
    )
    assert r.stats.stop_reason == "node_limit" and r.stats.nodes >= 800 and r.solved
    calls = []
    r2 = plan_result(
        open_problem,
        1,
        planner="atrrt",
        time_limit=None,
        max_iterations=10**6,
        stop=lambda: len(calls) > 3000 or calls.append(1),
    )
    assert r2.stats.stop_reason == "stopped" and r2.solved  # best path so far
    assert_plan_ok(open_problem.scenario, r2.path)
    with pytest.raises(ValueError, match="cycle_radius"):
        ATRRTParams(cycle_radius=0)


# ----------------------------------------------------------------------------- collaborators


def test_checker_motion_and_path(academic):
    s = academic.scenario
    chk = academic.checker
    assert chk.is_valid(s.start) and chk.is_valid(s.goal)
    through_wall = np.array(s.start)
    through_wall[:, 0] += 5.0  # robots at x ~ 5.6 and 7.6: fine; the motion crosses wall A
    m = chk.check_motion(s.start, through_wall)
    assert not m.valid and m.first_invalid >= 0
    assert len(m.configs) == len(m.costs) == len(m.lambda2)
    step = np.linalg.norm(np.diff(m.configs[:, :, :3], axis=0), axis=-1).max()
    assert step <= RES + 1e-12
    ok, seg = chk.check_path(np.stack([s.start, through_wall]))
    assert not ok and seg == 0
    near = np.array(s.start)
    near[:, 2] += 0.1
    m2 = chk.check_motion(s.start, near, include_start=True)
    assert m2.valid and np.allclose(m2.configs[0], s.start)
    assert chk.explain(s.start) is None
    out = np.array(s.start)
    out[0, 2] = -1.0
    assert "outside the bounds" in chk.explain(out)


def test_objective_path_cost(open_problem):
    s = open_problem.scenario
    obj = GCMObjective(open_problem.model, open_problem.space)
    # translating the start formation: constant cost along the path
    moved = np.array(s.start)
    moved[:, 0] += 3.0
    path = np.stack([s.start, moved])
    pc = obj.path_cost(path)
    c0 = float(obj.cost(s.start))
    assert pc.n_samples >= 200
    assert pc.mean == pytest.approx(c0) and pc.max == pytest.approx(c0)
    assert pc.work == pytest.approx(0.0, abs=1e-9)
    assert pc.length == pytest.approx(2 * 3.0)  # 4 robots x 3 m in the 12-D position space
    samples = resample_by_arc_length(open_problem.space, path, 201)
    steps = np.linalg.norm(np.diff(samples[:, :, :3].reshape(201, -1), axis=0), axis=1)
    assert np.allclose(steps, steps[0])
    cfg = open_problem.space.discretise(s.start, moved, RES)
    assert obj.motion_cost(cfg, obj.cost(cfg)) == pytest.approx(c0 * 6.0)
    work = GCMObjective(open_problem.model, open_problem.space, edge_cost="work")
    assert work.motion_cost(cfg, work.cost(cfg)) == pytest.approx(0.01 * 6.0)


def test_planner_modules_import_no_geometry():
    """OMPL-style separation: the planner core sees no fcl, pymunk, gymnasium or core model."""
    code = (
        "import sys, baselines.planning.trrt, baselines.planning.atrrt, "
        "baselines.planning.sampling, baselines.planning.cost, "
        "baselines.planning.validity, baselines.planning.space; "
        "print(','.join(m for m in ('fcl', 'pymunk', 'gymnasium', 'gcm_env') if m in sys.modules))"
    )
    root = Path(__file__).resolve().parent.parent
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=root,
        timeout=60,
        env=dict(os.environ, PYTHONPATH=str(root)),
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_relabel_toward_never_lengthens_the_step_and_only_permutes():
    from baselines.planning.trrt import relabel_toward

    rng = np.random.default_rng(3)
    q_from = rng.uniform(0, 5, (20, 6, 4))
    q_to = rng.uniform(0, 5, (20, 6, 4))
    out = relabel_toward(q_from, q_to)
    for k in range(20):  # the same rows, in another order
        assert sorted(map(tuple, out[k])) == sorted(map(tuple, q_to[k]))
    before = np.sum((q_to[..., :3] - q_from[..., :3]) ** 2, axis=(1, 2))
    after = np.sum((out[..., :3] - q_from[..., :3]) ** 2, axis=(1, 2))
    assert np.all(after <= before + 1e-12)
    # 2-swap optimal: no swap of two robots shortens any step
    d2 = np.sum((q_from[:, :, None, :3] - out[:, None, :, :3]) ** 2, axis=-1)
    for a in range(6):
        for b in range(a + 1, 6):
            assert np.all(d2[:, a, a] + d2[:, b, b] <= d2[:, a, b] + d2[:, b, a] + 1e-9)
