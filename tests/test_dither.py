"""The stalled robots' push: none while robots make progress or wait at their goal, seeded
pushes once they stall, `evaluate(..., dither=)` and `gcm evaluate --dither`."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from baselines.cli import main
from baselines.data.evaluate import evaluate
from baselines.policies.controllers import GoToGoal
from baselines.policies.dither import StallDither
from baselines.policies.shield import Shield
from gcm_env.scenario import scenario_from_dict
from tests.conftest import drive

#: Robot 0 starts on its goal; robot 1 starts 2.7 m from its own.
OPEN = {
    "name": "open",
    "bounds": {"min": [0, 0, 0], "max": [12, 7, 3]},
    "obstacles": [],
    "fleet": {
        "start": [[2, 2, 1.5, 0], [1, 4, 1.5, 0]],
        "goal": [[2, 2, 1.5, 0], [3.5, 3, 1.5, 0]],
    },
}


class Still:
    """Every robot commands zero: a fleet stalled from the first step."""

    name = "still"

    def reset(self, env, seed=None):
        self._size = env.action_space.shape[0]

    def act(self, obs):
        return np.zeros(self._size, dtype=np.float32)


def _env(steps=60):
    return gym.make("gcm_env/GCM-v1", scenario=scenario_from_dict(OPEN), max_episode_steps=steps)


def _actions(env, policy, seed=0):
    return drive(env, policy, seed)[1]


def test_robots_making_progress_are_not_pushed():
    env = _env(40)
    plain = _actions(env, GoToGoal())
    dithered = StallDither(GoToGoal(), window=10, distance=0.05)
    np.testing.assert_array_equal(_actions(env, dithered), plain)
    assert dithered.dither_steps == 0 and dithered.steps == len(plain)


def test_stalled_robots_are_pushed_from_the_window_on_but_not_one_at_its_goal():
    env = _env(60)
    policy = StallDither(Still(), sigma=0.5, window=10, distance=0.1)
    actions = _actions(env, policy).reshape(60, 2, -1)
    # the first `window` steps have no history to judge by; robot 0 waits on its goal
    assert not actions[:10].any() and not actions[:, 0].any()
    # robot 1 moves under the pushes and, while it still makes progress, may go unpushed
    assert actions[10, 1].any() and 0 < policy.dither_steps <= 50
    assert np.abs(actions).max() <= 1.0 and actions.dtype == np.float32
    # the same seed gives the same pushes, another seed others
    np.testing.assert_array_equal(_actions(env, policy).reshape(60, 2, -1), actions)
    assert not np.array_equal(_actions(env, policy, seed=1).reshape(60, 2, -1), actions)


def test_a_growing_push_grows_with_the_run_of_stalled_steps_up_to_its_cap():
    env = _env(80)
    policy = StallDither(Still(), sigma=0.05, window=10, growth=3.0)
    pushes = np.abs(_actions(env, policy).reshape(80, 2, -1)[:, 1])
    early, late = pushes[10:15].mean(), pushes[40:80].mean()  # 0.05-0.07 against 0.15
    assert 2.0 < late / early < 4.0
    assert "dither(0.05, growth 3)" in policy.name
    # growth 1 is the constant push, draw for draw
    constant = _actions(env, StallDither(Still(), sigma=0.05, window=10))
    np.testing.assert_array_equal(_actions(env, StallDither(Still(), sigma=0.05, window=10,
                                                            growth=1.0)), constant)  # fmt: skip


def test_a_held_push_keeps_its_draw_for_hold_steps():
    env = _env(40)
    policy = StallDither(Still(), sigma=0.05, window=10, hold=5)
    pushes = _actions(env, policy).reshape(40, 2, -1)[:, 1]
    # robot 1 stalls from step 10 on: one draw for steps 10-14, the next for 15-19, ...
    for start in range(10, 40, 5):
        np.testing.assert_array_equal(
            pushes[start : start + 5], np.repeat(pushes[start : start + 1], 5, 0)
        )
    assert not np.array_equal(pushes[10], pushes[15]) and "hold 5" in policy.name
    # hold 1 is a new draw every step, the default's draws
    default = _actions(env, StallDither(Still(), sigma=0.05, window=10))
    np.testing.assert_array_equal(
        _actions(env, StallDither(Still(), sigma=0.05, window=10, hold=1)), default
    )


def test_withdraw_offers_the_action_before_the_push_as_fallback():
    env = _env(30)
    for withdraw in (True, False):
        policy = StallDither(Still(), sigma=0.5, window=10, withdraw=withdraw)
        env.reset(seed=0)
        policy.reset(env, 0)
        for _ in range(30):
            pushes = policy.dither_steps
            action = policy.act(None)
            env.step(action)
            if withdraw and policy.dither_steps > pushes:  # pushed: Still's zero command
                assert policy.fallback is not None and not policy.fallback.any()
            else:
                assert policy.fallback is None
        assert policy.dither_steps > 0
        assert ("withdrawn if unsafe" in policy.name) == withdraw


@pytest.mark.parametrize(
    "kwargs, key",
    [({"sigma": 0.0}, "sigma"), ({"sigma": float("nan")}, "sigma"), ({"window": 2.5}, "window"),
     ({"window": 0}, "window"), ({"distance": -1.0}, "distance"), ({"growth": 0.5}, "growth"),
     ({"hold": 0}, "hold"), ({"hold": 1.5}, "hold"), ({"withdraw": 1}, "withdraw")],
)  # fmt: skip
def test_bad_settings_are_refused(kwargs, key):
    with pytest.raises(ValueError, match=f"StallDither: {key} must be"):
        StallDither(Still(), **kwargs)


def test_evaluate_counts_pushes_alone_and_behind_the_shield():
    kwargs = {"scenario": scenario_from_dict(OPEN), "max_episode_steps": 130}
    doc = evaluate(Still(), "gcm_env/GCM-v1", [0, 1], kwargs, dither=0.3)
    rows, summary = doc["episodes"], doc["summary"]
    assert all(0 < r["dither_steps"] <= 30 for r in rows)  # the default window: 100 steps
    assert summary["dither_rate"] == sum(r["dither_steps"] for r in rows) / 260
    behind = evaluate(Still(), "gcm_env/GCM-v1", [0], kwargs, dither=0.3, shield="brake")
    assert "dither_steps" in behind["episodes"][0] and "shield_rate" in behind["summary"]
    assert "shield_interventions" in behind["episodes"][0]
    plain = evaluate(Still(), "gcm_env/GCM-v1", [0], kwargs)
    assert "dither_steps" not in plain["episodes"][0] and "dither_rate" not in plain["summary"]


def test_the_shield_checks_the_pushed_command():
    env = _env(30)
    shield = Shield(StallDither(Still(), sigma=0.5, window=5), mode="brake")
    _actions(env, shield)
    assert shield.policy.dither_steps > 0 and shield.steps == 30


def test_cli_dither(tmp_path, capsys):
    out = tmp_path / "r.json"
    code = main(
        ["evaluate", "go-to-goal", "--env", "gcm_env/Open-v1", "--seeds", "0", "--dither",
         "0.2", "--env-kwarg", "max_episode_steps=20", "--json", str(out), "-q"]
    )  # fmt: skip
    assert code == 0 and "pushes in" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["policy"] == "go-to-goal + dither(0.2)" and "dither_rate" in doc["summary"]
    bad = ["evaluate", "go-to-goal", "--env", "gcm_env/Open-v1", "--seeds", "0", "--dither", "-1"]
    assert main(bad) == 2
    assert "expected a finite number > 0, got '-1'" in capsys.readouterr().err
    grow = ["evaluate", "go-to-goal", "--env", "gcm_env/Open-v1", "--seeds", "0", "--dither-growth",
            "3", "--env-kwarg", "max_episode_steps=5", "-q"]  # fmt: skip
    assert main(grow) == 2 and "--dither-growth needs --dither" in capsys.readouterr().err
    assert main([*grow, "--dither", "0.2", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["policy"] == "go-to-goal + dither(0.2, growth 3)"
    held = [*grow[:6], "--dither", "0.2", "--dither-hold", "10", "--dither-withdraw", "--env-kwarg",
            "max_episode_steps=5", "-q"]  # fmt: skip
    assert main(held) == 2 and "--dither-withdraw needs --shield" in capsys.readouterr().err
    assert main([*held, "--shield-mode", "brake", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert (
        doc["policy"] == "go-to-goal + dither(0.2, hold 10, withdrawn if unsafe) + shield (brake)"
    )
    assert "fallback_rate" in doc["summary"] and "shield_fallbacks" in doc["episodes"][0]
    assert main([*held[:-3], "--dither-hold", "0"]) == 2
    assert "expected an integer >= 1, got '0'" in capsys.readouterr().err


def test_the_pushes_take_the_graph_policy_out_of_a_standstill():
    """Validation map 1500012 at 3 robots: `graph-near` behind `brake` stands still until the
    time limit; with the pushes it reaches the goal (in 594 steps), with no violation."""
    kwargs = {
        "start_noise": 0.1,
        "task_config": {"rays": "ring", "near_goal_range": 1.0},
        "generator_kwargs": {"n_robots": 3},
        "max_episode_steps": 700,
    }
    policy, env_id = "models/graph_bc_randomforest_near", "gcm_env/RandomForest-v1"
    (still,) = evaluate(policy, env_id, [1500012], kwargs, shield="brake")["episodes"]
    (pushed,) = evaluate(policy, env_id, [1500012], kwargs, shield="brake", dither=0.2)["episodes"]
    assert (still["cause"], still["steps"]) == ("", 700)
    assert pushed["success"] and pushed["cause"] == "success" and pushed["dither_steps"] > 0
