"""The graph policy (message passing over the communication graph) and the fully local
observation (``TaskConfig.local_only``)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from baselines.policies.graph_net import SLOT, GraphPolicy  # noqa: E402
from baselines.policies.policy_nets import (  # noqa: E402
    NEIGHBOUR_SLOT,
    load_policy_file,
    save_policy_file,
)
from gcm_env.envs.gym_env import GCMEnv  # noqa: E402
from gcm_env.scenario import load_scenario  # noqa: E402

OWN = 7


def fleet(n: int, links: set[tuple[int, int]], seed: int = 0) -> torch.Tensor:
    """Per-robot observations (n, OWN + 5 (n - 1)) of a fleet whose graph has ``links``."""
    g = torch.Generator().manual_seed(seed)
    x = torch.zeros(n, OWN + SLOT * (n - 1))
    x[:, :OWN] = torch.rand(n, OWN, generator=g) * 2 - 1
    for i in range(n):
        for j in range(n):
            if i != j and ((i, j) in links or (j, i) in links):
                k = j if j < i else j - 1  # slots in index order, robot i itself skipped
                slot = OWN + SLOT * k
                x[i, slot : slot + 3] = torch.rand(3, generator=g) - 0.5
                x[i, slot + 3] = 0.5
                x[i, slot + 4] = 1.0
    return x


def chain(n: int) -> set[tuple[int, int]]:
    return {(i, i + 1) for i in range(n - 1)}


def test_slot_length_is_the_observation_slot():
    assert SLOT == NEIGHBOUR_SLOT


def test_one_set_of_weights_runs_on_any_fleet_size():
    torch.manual_seed(0)
    net = GraphPolicy(OWN, 4, (16,), rounds=2)
    for n in (1, 2, 3, 6, 10):
        out = net(fleet(n, chain(n)))
        assert out.shape == (n, 4) and torch.all(out.abs() <= 1.0)
    batch = torch.stack([fleet(5, chain(5), seed=s) for s in range(3)])
    np.testing.assert_allclose(net(batch)[1].detach(), net(batch[1]).detach(), atol=1e-6)
    with pytest.raises(ValueError, match="do not fit"):
        net(torch.zeros(3, OWN + SLOT))


def test_relabelling_the_robots_permutes_the_actions():
    torch.manual_seed(1)
    net = GraphPolicy(OWN, 3, (16,), rounds=2)
    n, links = 4, {(0, 1), (1, 2), (2, 3), (0, 3)}
    x = fleet(n, links)
    perm = [2, 0, 3, 1]  # new robot a is old robot perm[a]
    y = torch.zeros_like(x)
    for a in range(n):
        y[a, :OWN] = x[perm[a], :OWN]
        for b in range(n):
            if a == b:
                continue
            i, j = perm[a], perm[b]
            src = OWN + SLOT * (j if j < i else j - 1)
            dst = OWN + SLOT * (b if b < a else b - 1)
            y[a, dst : dst + SLOT] = x[i, src : src + SLOT]
    np.testing.assert_allclose(net(y).detach(), net(x)[perm].detach(), atol=1e-5)


@pytest.mark.parametrize("rounds", [1, 2, 3])
def test_information_travels_one_hop_per_round(rounds):
    """On the chain 0-1-2-3, robot 0's action depends on robot k's own features iff k <= K."""
    torch.manual_seed(2)
    net = GraphPolicy(OWN, 2, (16,), rounds=rounds)
    x = fleet(4, chain(4))
    for k in (1, 2, 3):
        moved = x.clone()
        moved[k, :OWN] += 0.5
        changed = not torch.equal(net(moved)[0], net(x)[0])
        assert changed == (k <= rounds), (k, rounds)


def test_robots_out_of_range_pass_nothing():
    torch.manual_seed(3)
    net = GraphPolicy(OWN, 2, (16,), rounds=2)
    x = fleet(3, {(0, 1)})  # robot 2 isolated
    moved = x.clone()
    moved[2, :OWN] -= 0.7
    np.testing.assert_allclose(net(moved)[:2].detach(), net(x)[:2].detach(), atol=1e-7)


def test_policy_file_round_trip(tmp_path):
    torch.manual_seed(4)
    net = GraphPolicy(OWN, 4, (8,), rounds=3)
    save_policy_file(tmp_path / "policy.pt", net, {"view": "graph", "method": "test"})
    back, meta = load_policy_file(tmp_path / "policy.pt")
    assert isinstance(back, GraphPolicy) and meta["config"]["rounds"] == 3
    x = fleet(6, chain(6))
    np.testing.assert_array_equal(back(x).detach(), net(x).detach())


# ----------------------------------------------------------------------------- local_only


def _agents(q: np.ndarray, local_only: bool) -> tuple[np.ndarray, float, GCMEnv]:
    env = GCMEnv("open", task_config={"local_only": local_only})
    env.reset(seed=0)
    sim = env.sim
    sim.state = sim.world.reset(np.asarray(q, dtype=np.float64))
    return sim.task.observe_agents(sim.state), float(sim.state.lambda2), env


def test_local_only_drops_the_global_lambda2():
    q = np.array(load_scenario("open").start)
    full, lam, env_full = _agents(q, False)
    local, _, env_local = _agents(q, True)
    names = [k for k, _ in env_local.sim.task.agent_obs_layout]
    assert "lambda2" not in names and "lambda2" in [
        k for k, _ in env_full.sim.task.agent_obs_layout
    ]
    assert env_local.sim.task.agent_obs_dim == env_full.sim.task.agent_obs_dim - 1
    col = sum(k for name, k in env_full.sim.task.agent_obs_layout[:6])  # the lambda2 column
    assert full[0, col] == pytest.approx(lam / len(q))
    np.testing.assert_array_equal(np.delete(full, col, axis=1), local)
    with pytest.raises(ValueError, match="local_only"):
        GCMEnv("open", task_config={"local_only": "yes"})


@pytest.mark.parametrize("local_only", [False, True])
def test_near_goal_range_adds_the_goal_offset_in_metres(local_only):
    """TaskConfig.near_goal_range: three more own features after lambda2, the goal offset over
    the range, clipped; every other feature is as without the option."""
    q = np.array(load_scenario("open").start)
    r = 0.5
    plain, _, _ = _agents(q, local_only)
    env = GCMEnv("open", task_config={"local_only": local_only, "near_goal_range": r})
    env.reset(seed=0)
    sim = env.sim
    sim.state = sim.world.reset(q)
    near = sim.task.observe_agents(sim.state)
    layout = sim.task.agent_obs_layout
    assert [k for k, _ in layout][-2:] == ["near_goal", "neighbours"]
    col = sum(k for _, k in layout[:-2])
    goal = np.array(load_scenario("open").goal)[:, :3]
    expect = np.clip((goal - q[:, :3]) / r, -1.0, 1.0)
    np.testing.assert_allclose(near[:, col : col + 3], expect, atol=1e-6)
    np.testing.assert_array_equal(np.delete(near, range(col, col + 3), axis=1), plain)
    sim.state = sim.world.reset(np.column_stack([goal + 0.1, q[:, 3]]))  # 0.1 m off the goal
    np.testing.assert_allclose(sim.task.observe_agents(sim.state)[:, col : col + 3], -0.2, 1e-6)
    with pytest.raises(ValueError, match="near_goal_range"):
        GCMEnv("open", task_config={"near_goal_range": -1.0})


def _observed_at(q: np.ndarray, *task_configs: dict) -> tuple[list[GCMEnv], list[np.ndarray]]:
    """One Open env per task config, each placed at configuration ``q``, and their per-robot
    observations there."""
    envs, obs = [], []
    for cfg in task_configs:
        e = GCMEnv("open", task_config=cfg)
        e.reset(seed=0)
        e.sim.state = e.sim.world.reset(q)
        envs.append(e)
        obs.append(e.sim.task.observe_agents(e.sim.state))
    return envs, obs


def _clipped_gradient(grad: np.ndarray, d: float, n: int) -> np.ndarray:
    """The gradient feature's definition: ``grad * D / N`` clipped to the unit ball."""
    g = grad * d / n
    return g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1.0)


@pytest.mark.parametrize("near", [0.0, 1.0])
def test_cost_feature_is_the_gcm_cost_over_c_max_last_of_the_own_features(near):
    q = np.array(load_scenario("open").start)
    base = {"near_goal_range": near}
    (_, env), obs = _observed_at(q, base, {**base, "cost_feature": True})
    layout = env.sim.task.agent_obs_layout
    assert [k for k, _ in layout][-2:] == ["gcm_cost", "neighbours"]
    col = sum(k for _, k in layout[:-2])
    c = float(env.sim.state.cost) / load_scenario("open").gcm.c_max
    assert 0.0 < c <= 1.0
    np.testing.assert_allclose(obs[1][:, col], c, rtol=1e-6)
    np.testing.assert_array_equal(np.delete(obs[1], col, axis=1), obs[0])
    with pytest.raises(ValueError, match="cost_feature"):
        GCMEnv("open", task_config={"cost_feature": True, "local_only": True})


def test_gradient_feature_is_the_clipped_scaled_lambda2_gradient_last_of_the_own_features():
    sc = load_scenario("open")
    n, d = sc.n_robots, sc.gcm.D
    q = np.array(sc.start)
    q[0, :2] += [1.2, 0.4]  # stretch one link, so some gradients are small and some clipped
    base = {"cost_feature": True}
    (plain_env, env), obs = _observed_at(q, base, {**base, "gradient_feature": True})
    layout = env.sim.task.agent_obs_layout
    assert [k for k, _ in layout][-3:] == ["gcm_cost", "lambda2_grad", "neighbours"]
    col = sum(k for _, k in layout[:-2])
    _, grad = env.sim.world.model.gradient(q)
    assert (np.linalg.norm(grad * d / n, axis=1) > 0).any()
    expect = _clipped_gradient(grad, d, n)
    np.testing.assert_allclose(obs[1][:, col : col + 3], expect, rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(np.delete(obs[1], range(col, col + 3), axis=1), obs[0])
    assert plain_env.sim.state.lambda2_grad is None  # measured only when a feature needs it
    with pytest.raises(ValueError, match="gradient_feature"):
        GCMEnv("open", task_config={"gradient_feature": True, "local_only": True})


def test_gradient_feature_of_the_vector_env_is_each_fleets():
    from gcm_env.envs.vector_env import GCMVectorEnv

    kw = {"task_config": {"gradient_feature": True}}
    vec = GCMVectorEnv(3, "academic", **kw)
    vec.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(4):
        vec.step(rng.uniform(-1, 1, vec.action_space.shape).astype(np.float32))
    agents = vec.task.observe_agents(vec._state)
    task = vec.task
    col = task._grad_col
    for k in range(3):
        q = vec._state.q[k]
        _, grad = vec.world.model.gradient(q)
        g = _clipped_gradient(grad, task.neighbour_range, task.n_robots)
        np.testing.assert_allclose(agents[k][:, col : col + 3], g, rtol=1e-5, atol=1e-7)


def test_a_robot_cannot_tell_a_far_fleet_change_without_lambda2():
    """Moving a robot that robot 0 does not sense changes lambda2 and the full observation of
    robot 0, but not its local one."""
    q = np.array(load_scenario("open").start)
    d = load_scenario("open").gcm.D
    far = q.copy()
    far[-1, :2] += [2.0, 0.0]  # farther from the others
    p0 = q[0, :3]
    for qq in (q, far):  # robot 0 senses the moved robot neither before nor after
        assert np.linalg.norm(qq[-1, :3] - p0) >= d
    full_a, lam_a, _ = _agents(q, False)
    full_b, lam_b, _ = _agents(far, False)
    local_a, _, _ = _agents(q, True)
    local_b, _, _ = _agents(far, True)
    assert lam_a != pytest.approx(lam_b)
    assert not np.array_equal(full_a[0], full_b[0])
    np.testing.assert_array_equal(local_a[0], local_b[0])


def test_a_local_policy_refuses_the_global_observation(tmp_path):
    """A graph policy trained with local_only reads one feature fewer than the global task
    gives: gcm evaluate's SavedPolicy says so instead of running on shifted inputs."""
    from baselines.data.evaluate import SavedPolicy

    _, _, env = _agents(np.array(load_scenario("open").start), True)
    task = env.sim.task
    own = task.agent_obs_dim - NEIGHBOUR_SLOT * (task.n_robots - 1)
    net = GraphPolicy(own, env.sim.dynamics.action_dim, (8,), rounds=2)
    save_policy_file(tmp_path / "policy.pt", net, {"view": "graph", "method": "t"})
    policy = SavedPolicy(tmp_path)
    policy.reset(env)  # the local env: accepted
    assert policy.act(None).shape == (task.n_robots * env.sim.dynamics.action_dim,)
    _, _, full = _agents(np.array(load_scenario("open").start), False)
    with pytest.raises(ValueError, match="observation features"):
        policy.reset(full)


def test_bc_warm_start_loads_the_same_network_and_refuses_another(tmp_path):
    """train/bc.py --init: a run continued from a policy file starts from its weights."""
    from train.bc import warm_start

    src = GraphPolicy(7, 4, (16,), 2)
    save_policy_file(tmp_path / "policy.pt", src, {"view": "graph"})
    net = GraphPolicy(7, 4, (16,), 2)
    warm_start(net, str(tmp_path))  # the folder: its policy.pt
    for a, b in zip(net.state_dict().values(), src.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    with pytest.raises(ValueError, match=r"--init .*policy.pt: a GraphPolicy"):
        warm_start(GraphPolicy(7, 4, (8,), 2), str(tmp_path / "policy.pt"))


def test_bc_warm_start_widens_the_own_features_with_zero_weights(tmp_path):
    """--init into a graph net with more own features (TaskConfig.near_goal_range appends
    three): the new inputs start at zero weight, so the net acts as the file's policy."""
    from train.bc import warm_start

    src = GraphPolicy(7, 4, (16,), 2)
    save_policy_file(tmp_path / "policy.pt", src, {"view": "graph"})
    net = GraphPolicy(10, 4, (16,), 2)
    warm_start(net, str(tmp_path), {"near_goal_range": 1.0})
    narrow = torch.randn(3, 7 + SLOT * 2)  # 3 robots, 2 neighbour slots each
    narrow[:, 7 + SLOT - 1 :: SLOT] = 1.0  # every neighbour in range
    wide = torch.cat([narrow[:, :7], torch.randn(3, 3), narrow[:, 7:]], dim=1)
    with torch.no_grad():
        assert torch.allclose(net(wide), src(narrow), atol=1e-6)
    with pytest.raises(ValueError, match="--init"):
        warm_start(GraphPolicy(5, 4, (16,), 2), str(tmp_path))  # fewer features: refused
    with pytest.raises(ValueError, match="--init"):  # 3 more features, but no option adds them
        warm_start(GraphPolicy(10, 4, (16,), 2), str(tmp_path))
    # trained with the cost feature: near_goal would land before it, so no widening
    meta = {"view": "graph", "env_kwargs": {"task_config": {"cost_feature": True}}}
    save_policy_file(tmp_path / "cost.pt", GraphPolicy(8, 4, (16,), 2), meta)
    with pytest.raises(ValueError, match="--init"):
        warm_start(GraphPolicy(11, 4, (16,), 2), str(tmp_path / "cost.pt"), {"near_goal_range": 1})
    wide = GraphPolicy(12, 4, (16,), 2)  # cost, then near + cost: refused as well
    with pytest.raises(ValueError, match="--init"):
        warm_start(wide, str(tmp_path / "cost.pt"), {"near_goal_range": 1, "cost_feature": True})


def test_a_policy_refuses_an_env_with_other_observation_options(tmp_path):
    """The same feature count, other values: a net trained with near_goal_range 1 on an env
    with 0.5 is refused by name, and runs on its own setting."""
    from baselines.data.evaluate import SavedPolicy

    env = GCMEnv("open", task_config={"near_goal_range": 0.5})
    env.reset(seed=0)
    task = env.sim.task
    own = task.agent_obs_dim - NEIGHBOUR_SLOT * (task.n_robots - 1)
    net = GraphPolicy(own, env.sim.dynamics.action_dim, (8,), rounds=2)
    meta = {"view": "graph", "method": "t", "env_kwargs": {"task_config": {"near_goal_range": 1}}}
    save_policy_file(tmp_path / "policy.pt", net, meta)
    policy = SavedPolicy(tmp_path)
    with pytest.raises(ValueError, match="near_goal_range=1"):
        policy.reset(env)
    same = GCMEnv("open", task_config={"near_goal_range": 1.0})
    same.reset(seed=0)
    policy.reset(same)
