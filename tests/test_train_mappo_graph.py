"""train/mappo_graph.py: MAPPO fine-tuning of the graph policy, on tiny budgets."""

from __future__ import annotations

import json

import pytest

torch = pytest.importorskip("torch")

from baselines.policies.policy_nets import load_policy_file  # noqa: E402
from train.mappo_graph import Args, train  # noqa: E402

INIT = "models/graph_bc_randomforest_detour"


def tiny_args(out, **overrides) -> Args:
    """Two rollouts of 2 three-robot fleets x 16 steps, one validation map."""
    base = dict(init=INIT, fleet_sizes="3", densities="0.04", total_timesteps=64, num_envs=2,
                num_steps=16, num_minibatches=2, update_epochs=1, critic_warmup=0,
                eval_every=0, eval_episodes=1, max_episode_steps=40, out=str(out))  # fmt: skip
    return Args(**{**base, **overrides})


def _weights(path) -> dict:
    net, meta = load_policy_file(path)
    assert meta["view"] == "graph"
    return net.state_dict()


def test_the_critic_warm_up_leaves_the_actor_as_it_was(tmp_path):
    train(tiny_args(tmp_path / "warm", critic_warmup=10))
    curve = json.loads((tmp_path / "warm" / "curve.json").read_text())
    assert [p.get("critic_only") for p in curve[1:]] == [True, True]
    assert "validation" in curve[0]  # the start is scored, so a fine-tune can be compared
    start, kept = _weights(f"{INIT}/policy.pt"), _weights(tmp_path / "warm" / "policy.pt")
    assert all(torch.equal(start[k], kept[k]) for k in start)


def test_a_tiny_run_moves_the_actor_and_the_same_seed_repeats_it(tmp_path):
    runs = [tmp_path / "a", tmp_path / "b"]
    for out in runs:
        result = train(tiny_args(out))
        assert result["env_steps"] == 64
    curves = [json.loads((out / "curve.json").read_text()) for out in runs]
    strip = [[{k: v for k, v in p.items() if k != "wall_s"} for p in c] for c in curves]
    assert strip[0] == strip[1]
    assert curves[0][-1]["fleet_size"] == 3 and "validation" in curves[0][-1]
    assert "success_steps" in curves[0][-1] and "steps" in curves[0][-1]["validation"]
    start = _weights(f"{INIT}/policy.pt")
    last = [_weights(out / "last.pt") for out in runs]
    assert all(torch.equal(last[0][k], last[1][k]) for k in start)
    assert any(not torch.equal(start[k], last[0][k]) for k in start)


def test_an_init_that_is_not_a_graph_policy_is_refused(tmp_path):
    with pytest.raises(ValueError, match="bc_dagger_central_academic.*not a GraphPolicy"):
        train(tiny_args(tmp_path / "x", init="models/bc_dagger_central_academic"))


def test_validation_kwargs_per_size_drop_the_density_and_add_no_generator():
    from train.mappo_graph import _first_per_size

    fixed = {"start_noise": 0.1}
    assert _first_per_size([fixed]) == {None: fixed}  # a fixed scenario takes no generator
    mixed = [
        {"generator_kwargs": {"n_robots": n, "density": d}} for n in (3, 6) for d in (0.04, 0.08)
    ]
    assert _first_per_size(mixed) == {
        3: {"generator_kwargs": {"n_robots": 3}}, 6: {"generator_kwargs": {"n_robots": 6}}
    }  # fmt: skip


def test_the_kept_policy_has_more_success_or_as_much_in_fewer_steps():
    from train.mappo_graph import better

    assert better({"mean": 0.6, "steps": 400.0}, {"mean": 0.5, "steps": 200.0})
    assert not better({"mean": 0.4, "steps": 100.0}, {"mean": 0.5, "steps": 200.0})
    assert better({"mean": 1.0, "steps": 230.0}, {"mean": 1.0, "steps": 248.0})
    assert not better({"mean": 0.0, "steps": None}, {"mean": 0.0, "steps": None})
