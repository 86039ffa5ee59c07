"""The safety shield: pass-through, replacement, intervention count, `gcm evaluate --shield`."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np

from baselines.cli import main
from baselines.data.evaluate import evaluate
from baselines.policies.controllers import GoToGoal
from baselines.policies.shield import Shield
from gcm_env.scenario import scenario_from_dict

#: Two robots 2 m apart fly along +x into a wall-like box (x 3.5 to 4.5, the full height).
WALL = {
    "name": "wall",
    "bounds": {"min": [0, 0, 0], "max": [12, 7, 3]},
    "obstacles": [{"type": "box", "center": [4, 3, 1.5], "size": [1, 5, 3]}],
    "fleet": {
        "start": [[1, 2, 1.5, 0], [1, 4, 1.5, 0]],
        "goal": [[10, 2, 1.5, 0], [10, 4, 1.5, 0]],
    },
}


class FullAhead:
    """Every robot commands full speed along +x, whatever is there."""

    name = "full-ahead"

    def reset(self, env, seed=None):
        self._shape = (env.unwrapped.sim.n_robots, env.unwrapped.sim.action_dim)

    def act(self, obs):
        a = np.zeros(self._shape, dtype=np.float32)
        a[:, 0] = 1.0
        return a.reshape(-1)


def _wall_env():
    return gym.make("gcm_env/GCM-v1", scenario=scenario_from_dict(WALL), max_episode_steps=120)


def _run(env, policy, seed=0):
    obs, _ = env.reset(seed=seed)
    policy.reset(env, seed)
    done, info, actions = False, {}, []
    while not done:
        a = policy.act(obs)
        actions.append(a)
        obs, _, terminated, truncated, info = env.step(a)
        done = terminated or truncated
    return info.get("termination_cause", ""), actions


def test_a_safe_action_passes_unchanged():
    """On the open map the go-to-goal command is safe at first: the very array comes back."""
    env = gym.make("gcm_env/Open-v1")
    obs, _ = env.reset(seed=0)
    inner = GoToGoal()
    shield = Shield(inner)
    shield.reset(env, 0)
    for _ in range(5):
        expected = GoToGoal.act(inner, obs)
        got = shield.act(obs)
        np.testing.assert_array_equal(got, expected)
        obs, *_ = env.step(got)
    assert shield.interventions == 0 and shield.steps == 5


def test_an_action_into_an_obstacle_is_replaced():
    """Full ahead into the wall: alone it hits the wall; shielded it never does, and the
    shield passes the command through until the prediction first sees the wall."""
    env = _wall_env()
    cause, _ = _run(env, FullAhead())
    assert cause == "obstacle"
    shield = Shield(FullAhead())
    cause, actions = _run(env, shield)
    assert cause != "obstacle"
    assert 0 < shield.interventions <= shield.steps == len(actions)
    ahead = FullAhead()
    ahead.reset(env)
    replaced = [not np.array_equal(a, ahead.act(None)) for a in actions]
    first = replaced.index(True)
    assert first > 0 and not any(replaced[:first])
    assert sum(replaced) <= shield.interventions  # a replacement may equal the command


def test_rate_is_counted_and_deterministic():
    scenario = scenario_from_dict(WALL)
    kwargs = {"scenario": scenario, "max_episode_steps": 120}
    runs = [evaluate(FullAhead(), "gcm_env/GCM-v1", [0, 1], kwargs, shield=True) for _ in range(2)]
    rows = runs[0]["episodes"]
    assert all(r["shield_interventions"] > 0 for r in rows)
    s = runs[0]["summary"]
    total = sum(r["steps"] for r in rows)
    assert s["shield_rate"] == sum(r["shield_interventions"] for r in rows) / total
    assert runs[0]["policy"] == "full-ahead + shield"
    for a, b in zip(rows, runs[1]["episodes"], strict=True):
        a, b = dict(a), dict(b)
        a.pop("compute_s"), b.pop("compute_s")
        assert a == b
    plain = evaluate(FullAhead(), "gcm_env/GCM-v1", [0], kwargs)
    assert "shield_interventions" not in plain["episodes"][0]
    assert "shield_rate" not in plain["summary"] and "compute_s_median" in plain["summary"]


def test_cli_shield_end_to_end(tmp_path, capsys):
    out = tmp_path / "e.json"
    argv = ["evaluate", "go-to-goal", "--env", "gcm_env/Open-v1", "--seeds", "0-2", "--shield"]
    assert main([*argv, "--json", str(out), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "go-to-goal + shield" in printed and "shield replaced" in printed
    result = json.loads(out.read_text())
    assert result["policy"] == "go-to-goal + shield"
    assert [r["seed"] for r in result["episodes"]] == [0, 1, 2]
    assert all(isinstance(r["shield_interventions"], int) for r in result["episodes"])
    s = result["summary"]
    assert 0.0 <= s["shield_rate"] <= 1.0 and s["compute_s_median"] > 0
    assert s["success_rate"] == 1.0 and s["violation_rate"] == 0.0
