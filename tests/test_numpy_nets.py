"""The numpy acting path computes what the torch networks compute, for every network class,
fleet size and batch shape; ``gcm evaluate`` acts through it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.policies.graph_net import SLOT, GraphPolicy
from baselines.policies.numpy_nets import numpy_forward
from baselines.policies.policy_nets import CentralMLP, PerRobotNet, TanhMLP

OWN = 14


def _robots(rng: np.random.Generator, n: int, lead: tuple[int, ...] = ()) -> np.ndarray:
    """Per-robot rows with neighbour slots whose masks are 0 or 1, as the task writes them."""
    x = rng.normal(0, 2.0, size=(*lead, n, OWN + SLOT * (n - 1))).astype(np.float32)
    if n > 1:
        slots = x[..., OWN:].reshape(*lead, n, n - 1, SLOT)
        slots[..., SLOT - 1] = rng.random((*lead, n, n - 1)) < 0.6
    return x


def _torch(net: torch.nn.Module, x: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return net(torch.as_tensor(x)).numpy()


@pytest.mark.parametrize("rounds", [1, 2, 3])
@pytest.mark.parametrize("n", [1, 2, 5, 12])
def test_graph_policy_matches_torch(n, rounds):
    torch.manual_seed(n + 10 * rounds)
    net = GraphPolicy(OWN, 3, (32,), rounds)
    rng = np.random.default_rng(n)
    f = numpy_forward(net)
    for x in (_robots(rng, n), _robots(rng, n, (3,))):  # one fleet and a batch of fleets
        y = f(x)
        assert y.shape == x.shape[:-1] + (3,) and y.dtype == np.float32
        np.testing.assert_allclose(y, _torch(net, x), atol=2e-6)
    # inputs outside the clip range are clipped as torch's forward clamps them
    big = numpy_forward(GraphPolicy(OWN, 3, (8,), rounds))
    assert np.abs(big(_robots(rng, n) * 100)).max() <= 1.0


def test_graph_policy_rejects_rows_that_do_not_fit():
    f = numpy_forward(GraphPolicy(OWN, 3, (8,), 2))
    with pytest.raises(ValueError, match="do not fit 3 robots"):
        f(np.zeros((3, OWN + SLOT), np.float32))


@pytest.mark.parametrize("neighbours", [0, 1, 7])
def test_per_robot_net_matches_torch(neighbours):
    torch.manual_seed(neighbours)
    net = PerRobotNet(OWN, 4, (16, 16), 8)
    x = _robots(np.random.default_rng(neighbours), neighbours + 1)
    np.testing.assert_allclose(numpy_forward(net)(x), _torch(net, x), atol=2e-6)


@pytest.mark.parametrize("cls", [CentralMLP, TanhMLP])
def test_mlps_match_torch(cls):
    torch.manual_seed(0)
    net = cls(20, 6, (32, 16))
    x = np.random.default_rng(1).normal(0, 3, size=(5, 20)).astype(np.float32)
    np.testing.assert_allclose(numpy_forward(net)(x), _torch(net, x), atol=2e-6)


def test_weights_are_copied_when_converted():
    """Training after the conversion does not change the numpy function (a snapshot)."""
    net = CentralMLP(4, 2, (8,))
    f = numpy_forward(net)
    x = np.ones((1, 4), np.float32)
    before = f(x).copy()
    with torch.no_grad():
        net.head.bias += 1.0
    np.testing.assert_array_equal(f(x), before)


def test_unknown_network_is_refused():
    with pytest.raises(TypeError, match="no numpy version of Linear"):
        numpy_forward(torch.nn.Linear(2, 2))


def test_saved_policy_acts_as_its_torch_network(tmp_path):
    """gcm evaluate's SavedPolicy gives the torch network's action on a real env step."""
    import gymnasium as gym

    from baselines.data.evaluate import SavedPolicy
    from baselines.policies.policy_nets import save_policy_file

    env = gym.make("gcm_env/RandomForest-v1", generator_kwargs={"n_robots": 3})
    env.reset(seed=5)
    task = env.unwrapped.sim.task
    own = task.agent_obs_dim - SLOT * (task.n_robots - 1)
    torch.manual_seed(0)
    net = GraphPolicy(own, env.action_space.shape[0] // task.n_robots, (16,), 2)
    save_policy_file(tmp_path / "policy.pt", net, {"view": "graph", "method": "test"})
    policy = SavedPolicy(tmp_path)
    obs, _ = env.reset(seed=5)
    policy.reset(env, 5)
    sim = env.unwrapped.sim
    want = _torch(net, task.observe_agents(sim.state).astype(np.float32)).reshape(-1)
    np.testing.assert_allclose(policy.act(obs), want, atol=2e-6)


def test_forward_benchmark_prints_both_sides_and_their_agreement(tmp_path, capsys):
    import json

    from benchmarks import bench_policy_forward

    out = tmp_path / "forward.json"
    bench_policy_forward.main(["--robots", "3", "--repeat", "2", "--json", str(out)])
    printed = capsys.readouterr().out
    assert "robots | numpy, us/step | torch, us/step" in printed and "\n3 | " in printed
    (row,) = json.loads(out.read_text())["rows"]
    assert row["robots"] == 3 and row["numpy_us"] > 0 and row["max_diff"] < 1e-5
