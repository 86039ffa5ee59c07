"""gcm evaluate: rows and summary of the contract, seeds, saved policies, bad input."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from baselines.cli import main
from baselines.cli.evaluate import parse_env_kwarg, parse_seeds
from baselines.data.evaluate import (
    EVAL_SEEDS,
    TRAIN_SEED_LIMIT,
    VALIDATION_SEEDS,
    check_training_seeds,
    evaluate,
    summarise,
    wilson_interval,
)

ROW_KEYS = {
    "seed", "success", "cause", "steps", "return", "min_lambda2", "mean_lambda2",
    "low_lambda2_steps", "compute_s",
}  # fmt: skip
SUMMARY_KEYS = {
    "success_rate", "violation_rate", "mean_lambda2", "min_lambda2", "mean_steps",
    "compute_s_per_episode",
}  # fmt: skip


def test_seed_lists_are_disjoint_from_training():
    assert min(EVAL_SEEDS) >= TRAIN_SEED_LIMIT and min(VALIDATION_SEEDS) >= TRAIN_SEED_LIMIT
    assert not set(EVAL_SEEDS) & set(VALIDATION_SEEDS)
    assert len(EVAL_SEEDS) == 100
    check_training_seeds(range(0, 100), "demos")
    with pytest.raises(ValueError, match="not a training seed"):
        check_training_seeds([5, EVAL_SEEDS[0]], "demos")


def test_parse_seeds_and_kwargs():
    assert parse_seeds("3-5") == [3, 4, 5]
    assert parse_seeds("1,7,10-11") == [1, 7, 10, 11]
    for bad in ("5-3", "a", "1,1", "-2"):
        with pytest.raises(Exception, match="seeds"):
            parse_seeds(bad)
    assert parse_env_kwarg("start_noise=0.1") == ("start_noise", 0.1)
    assert parse_env_kwarg("task_config={w_cost: 2}") == ("task_config", {"w_cost": 2})
    with pytest.raises(Exception, match="KEY=VALUE"):
        parse_env_kwarg("nothing")


def test_wilson_interval():
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and 0.1 < hi < 0.2
    lo, hi = wilson_interval(10, 20)
    assert lo < 0.5 < hi and abs((lo + hi) / 2 - 0.5) < 1e-9


def test_rows_and_summary_on_a_real_env():
    out = evaluate("go-to-goal", "gcm_env/Academic-v0", [11, 12], {"start_noise": 0.05})
    assert [r["seed"] for r in out["episodes"]] == [11, 12]
    for r in out["episodes"]:
        assert ROW_KEYS <= set(r)
        assert r["cause"] == "obstacle" and not r["success"]  # straight into the first wall
        assert r["min_lambda2"] <= r["mean_lambda2"]
        assert 0 <= r["low_lambda2_steps"] <= r["steps"]
    s = out["summary"]
    assert SUMMARY_KEYS <= set(s)
    assert s["success_rate"] == 0.0 and s["violation_rate"] == 1.0
    assert s["violations_by_cause"] == {"obstacle": 2}


def test_same_seed_same_row():
    a = evaluate("gradient", "gcm_env/Open-v0", [5], {"start_noise": 0.1})["episodes"][0]
    b = evaluate("gradient", "gcm_env/Open-v0", [5], {"start_noise": 0.1})["episodes"][0]
    a.pop("compute_s"), b.pop("compute_s")
    assert a == b


def test_summary_counts_causes():
    rows = [
        {"success": True, "cause": "success", "time_to_goal_s": 10.0},
        {"success": False, "cause": "", "time_to_goal_s": None},
        {"success": False, "cause": "robot_collision", "time_to_goal_s": None},
        {"success": False, "cause": "robot_collision", "time_to_goal_s": None},
    ]
    for k, r in enumerate(rows):
        r.update(seed=k, steps=10, mean_lambda2=1.0, min_lambda2=0.5 * k, low_lambda2_steps=k)
        r.update(compute_s=0.1, **{"return": 1.0})
    s = summarise(rows)
    assert s["success_rate"] == 0.25 and s["violation_rate"] == 0.5
    assert s["violations_by_cause"] == {"robot_collision": 2}
    assert s["causes"]["time_limit"] == 1 and s["mean_time_to_goal_s"] == 10.0
    assert s["min_lambda2"] == 0.0


def test_saved_per_robot_policy_runs_on_any_fleet_size(tmp_path):
    """A per-robot policy file (as train/bc.py writes) runs on 4 and on 6 robots."""
    pytest.importorskip("torch")
    from baselines.data.evaluate import SavedPolicy
    from baselines.policies.policy_nets import PerRobotNet, save_policy_file
    from gcm_env.generate import generate_forest

    own = 11 + 14 + 2
    save_policy_file(tmp_path / "policy.pt", PerRobotNet(own, 4, (8,), 4), {"view": "per_robot"})
    policy = SavedPolicy(tmp_path)
    out = evaluate(policy, "gcm_env/Open-v0", [1])
    assert out["episodes"][0]["steps"] > 0
    scenario = generate_forest(np.random.default_rng(0), n_robots=6, density=0.0)
    out = evaluate(policy, "gcm_env/GCM-v0", [1], {"scenario": scenario})
    assert out["episodes"][0]["steps"] > 0


@pytest.mark.parametrize("view", ["central", "per_robot"])
def test_saved_policy_refuses_an_env_with_another_sensor(tmp_path, view):
    """A network trained on the 14-ray sensor is not run on the 34-ray one (or back)."""
    pytest.importorskip("torch")
    from baselines.data.evaluate import SavedPolicy
    from baselines.policies.policy_nets import CentralMLP, PerRobotNet, save_policy_file

    if view == "central":
        net = CentralMLP(129, 16, (8,))
    else:
        net = PerRobotNet(11 + 14 + 2, 4, (8,), 4)
    meta = {"view": view, "env_kwargs": {"start_noise": 0.1}}
    save_policy_file(tmp_path / "policy.pt", net, meta)
    policy = SavedPolicy(tmp_path)
    assert evaluate(policy, "gcm_env/Academic-v1", [1], {"max_episode_steps": 3})["episodes"]
    with pytest.raises(ValueError, match=r"reads \d+ observation features .*rays='ring'.*trained"):
        evaluate(policy, "gcm_env/Academic-v1", [1], {"task_config": {"rays": "ring"}})


def test_saved_marl_actor_refuses_an_env_with_other_observation_features(tmp_path):
    """train/marl.py's export (one MLP over a robot's whole observation) names the length it
    reads and the env kwargs it was trained with, instead of failing inside its forward."""
    pytest.importorskip("torch")
    from baselines.data.evaluate import SavedPolicy
    from baselines.policies.policy_nets import TanhMLP, save_policy_file

    kwargs = {"task_config": {"gradient_feature": True}}
    env = gym.make("gcm_env/Academic-v1", **kwargs)
    dim = env.unwrapped.sim.task.agent_obs_dim
    meta = {"view": "per_robot", "env_kwargs": kwargs}
    save_policy_file(tmp_path / "policy.pt", TanhMLP(dim, 4, (8,)), meta)
    policy = SavedPolicy(tmp_path)
    assert evaluate(policy, "gcm_env/Academic-v1", [1], {"max_episode_steps": 3, **kwargs})
    with pytest.raises(ValueError, match=rf"reads {dim} observation features .*gradient_feature"):
        evaluate(policy, "gcm_env/Academic-v1", [1])


def test_not_a_policy_file(tmp_path):
    from baselines.data.evaluate import SavedPolicy

    bad = tmp_path / "policy.pt"
    bad.write_text("hello")
    with pytest.raises(ValueError, match="not a policy file"):
        SavedPolicy(bad)


def test_cli_writes_json(tmp_path, capsys):
    out = tmp_path / "e.json"
    argv = ["evaluate", "gradient", "--env", "gcm_env/Open-v0", "--seeds", "0-1", "-q"]
    assert main([*argv, "--env-kwarg", "start_noise=0.1", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert len(doc["episodes"]) == 2 and SUMMARY_KEYS <= set(doc["summary"])
    assert "success" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["nope", "--env", "gcm_env/Open-v0", "--seeds", "0"], "policy 'nope'"),
        (["gradient", "--env", "gcm_env/Nope-v0", "--seeds", "0"], "Nope"),
        (["gradient", "--env", "gcm_env/Open-v0", "--seeds", "0", "--env-kwarg", "x=1"], "x"),
        (["missing_dir/policy.pt", "--env", "gcm_env/Open-v0", "--seeds", "0"], "missing_dir"),
        (["expert", "--env", "gcm_env/Open-v0", "--seeds", "0", "--expert", "nope=1"], "'nope'"),
        (["expert", "--env", "gcm_env/Open-v0", "--seeds", "0", "--expert", "k_p=-1"], "k_p"),
        (["gradient", "--env", "gcm_env/Open-v0", "--seeds", "0", "--expert", "k_p=1"], "--expert"),
    ],
)
def test_cli_bad_input(argv, message, capsys):
    assert main(["evaluate", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
