"""The safety shield: pass-through, replacement, intervention count, `gcm evaluate --shield`,
the two checks."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from baselines.cli import main
from baselines.data.evaluate import evaluate
from baselines.policies.controllers import GoToGoal
from baselines.policies.shield import Shield
from gcm_env.scenario import scenario_from_dict
from tests.conftest import drive

#: Two robots 2 m apart fly along +x into a wall-like box (x 3.5 to 4.5, the full height); also
#: the scenario of tests/test_train_bc.py's unsafe-copies test.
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
    cause, _ = drive(env, FullAhead())
    assert cause == "obstacle"
    shield = Shield(FullAhead())
    cause, actions = drive(env, shield)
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


def test_brake_mode_keeps_braking_safe_and_acts_later_than_hold():
    """The "brake" check accepts an action when braking after it stays safe: into the wall it
    never hits it, braking from every state it reaches is safe (the induction behind its
    guarantee), and it lets the command through for longer than the "hold" check."""
    env = _wall_env()
    brake = Shield(FullAhead(), mode="brake")
    obs, _ = env.reset(seed=0)
    brake.reset(env, 0)
    zero = np.zeros((2, 4))
    first_replaced, done, info = None, False, {}
    while not done:
        assert brake.filter.is_safe(zero)  # braking from here is a path found safe before
        before = brake.interventions
        obs, _, terminated, truncated, info = env.step(brake.act(obs))
        if first_replaced is None and brake.interventions > before:
            first_replaced = brake.steps
        done = terminated or truncated
    assert info["termination_cause"] == "" and first_replaced is not None
    hold = Shield(FullAhead())
    _, actions = drive(env, hold)
    ahead = FullAhead()
    ahead.reset(env)
    hold_first = 1 + [not np.array_equal(a, ahead.act(None)) for a in actions].index(True)
    assert hold_first < first_replaced
    assert brake.name == "full-ahead + shield (brake)"


def test_brake_mode_stops_every_violation_of_a_blind_policy():
    """go-to-goal ignores the trees and the links; behind the "brake" check no episode breaks a
    requirement on generated forests of 3 and 6 robots (a step budget, not a time)."""
    for n in (3, 6):
        kwargs = {"generator_kwargs": {"n_robots": n}, "max_episode_steps": 250}
        plain = evaluate("go-to-goal", "gcm_env/RandomForest-v1", [11, 12], kwargs)
        assert plain["summary"]["violation_rate"] == 1.0  # the control: it hits a tree
        doc = evaluate("go-to-goal", "gcm_env/RandomForest-v1", [11, 12], kwargs, shield="brake")
        assert doc["summary"]["violation_rate"] == 0.0, doc["summary"]
        assert all(r["low_lambda2_steps"] == 0 for r in doc["episodes"])
        assert doc["policy"] == "go-to-goal + shield (brake)"


def test_shield_modes_are_checked():
    import pytest

    from baselines.policies.shield import shielded

    inner = GoToGoal()
    assert shielded(inner, False) is inner and shielded(inner, None) is inner
    assert shielded(inner, True).filter.mode == "hold"
    assert shielded(inner, "brake").filter.mode == "brake"
    with pytest.raises(ValueError, match="'sideways'"):
        shielded(inner, "sideways")
    with pytest.raises(ValueError, match="mode must be one of"):
        Shield(inner, mode="")


def test_cli_shield_mode(tmp_path, capsys):
    out = tmp_path / "e.json"
    argv = ["evaluate", "go-to-goal", "--env", "gcm_env/Open-v1", "--seeds", "0"]
    assert main([*argv, "--shield-mode", "brake", "--json", str(out), "-q"]) == 0
    assert "go-to-goal + shield (brake)" in capsys.readouterr().out
    result = json.loads(out.read_text())
    assert "shield_interventions" in result["episodes"][0]


class AheadWithFallback(FullAhead):
    """Full ahead, offering the zero command as its ``fallback`` (as StallDither with
    ``withdraw`` offers the action before its push)."""

    def reset(self, env, seed=None):
        super().reset(env, seed)
        self.fallback = np.zeros(self._shape, dtype=np.float32).reshape(-1)


def test_a_safe_fallback_is_taken_before_the_filter_and_counted_apart():
    env = _wall_env()
    shield = Shield(AheadWithFallback(), mode="brake")
    cause, actions = drive(env, shield)
    assert cause == ""  # the fleet stops before the wall and waits there
    ahead = np.abs(actions - 1.0).min(axis=1) == 0  # the command, or the zero fallback
    assert all(a.any() == h for a, h in zip(actions, ahead, strict=True))
    assert shield.interventions == 0 and shield.fallbacks == int((~ahead).sum()) > 0
    kwargs = {"scenario": scenario_from_dict(WALL), "max_episode_steps": 120}
    rows = evaluate(AheadWithFallback(), "gcm_env/GCM-v1", [0], kwargs, shield="brake")
    assert rows["episodes"][0]["shield_fallbacks"] == shield.fallbacks
    assert rows["summary"]["fallback_rate"] == shield.fallbacks / 120


def test_the_command_choice_replaces_by_the_safe_alternative_nearest_the_command():
    """At the wall, both choices draw the same candidates; "command" takes the safe one nearest
    the command, "goal" the safe one whose fleet ends nearest the goal."""
    env = _wall_env()
    picks = {}
    for choice in ("goal", "command"):
        obs, _ = env.reset(seed=0)
        shield = Shield(FullAhead(), mode="brake", choice=choice)
        shield.reset(env, 0)
        command = shield.filter.command(FullAhead.act(shield.policy, obs))
        while shield.filter.is_safe(command):  # up to the first unsafe command: one state
            obs, *_ = env.step(shield.act(obs))
            command = shield.filter.command(FullAhead.act(shield.policy, obs))
        picks[choice] = shield.filter.alternative(command)
        assert shield.filter.is_safe(picks[choice]) and shield.interventions == 0
    gap = {k: np.linalg.norm(v - command) for k, v in picks.items()}
    assert gap["command"] < gap["goal"]
    assert (
        "(brake, nearest the command)" in Shield(FullAhead(), mode="brake", choice="command").name
    )


def test_the_command_choice_keeps_a_blind_policy_safe_and_is_set_by_name(tmp_path, capsys):
    from baselines.policies.shield import shielded

    kwargs = {"scenario": scenario_from_dict(WALL), "max_episode_steps": 120}
    spec = {"mode": "brake", "choice": "command"}
    doc = evaluate(FullAhead(), "gcm_env/GCM-v1", [0, 1], kwargs, shield=spec)
    assert doc["summary"]["violation_rate"] == 0.0 and doc["summary"]["shield_rate"] > 0
    with pytest.raises(ValueError, match="choice must be one of"):
        shielded(FullAhead(), {"mode": "brake", "choice": "nearest"})
    with pytest.raises(ValueError, match="settings are mode, choice and lambda2_margin"):
        shielded(FullAhead(), {"mode": "brake", "horizon": 3})
    out = tmp_path / "c.json"
    argv = ["evaluate", "go-to-goal", "--env", "gcm_env/Open-v1", "--seeds", "0", "-q"]
    assert (
        main([*argv, "--shield-mode", "brake", "--shield-choice", "command", "--json", str(out)])
        == 0
    )
    assert (
        json.loads(out.read_text())["policy"] == "go-to-goal + shield (brake, nearest the command)"
    )
    assert main([*argv, "--shield-choice", "near"]) == 2


def _path_by_single_steps(sim, commands, horizon, hold):
    """The filter's prediction (K, H, N, 4) as it was before the compiled rollout: the
    kinematic3d step one call at a time, ended once braking has stopped every robot."""
    from gcm_env.dynamics.kinematic3d import _integrate_kernel

    k, n, _ = commands.shape
    hold = horizon if hold is None else hold
    q = np.repeat(sim.state.q[None], k, axis=0).reshape(-1, 4)
    v = np.repeat(sim.dynamics.velocity[None], k, axis=0).reshape(-1, 3).astype(np.float64)
    w = np.repeat(sim.dynamics.yaw_rate[None], k, axis=0).reshape(-1).astype(np.float64)
    c = commands.reshape(-1, 4).copy()
    out = []
    for t in range(horizon):
        _integrate_kernel(q, v, w, c if t < hold else np.zeros_like(c), *sim.dynamics._kernel_args)
        out.append(q.reshape(k, n, 4).copy())
        if t >= hold and not v.any():
            break
    return np.stack(out, axis=1)


@pytest.mark.parametrize("mode", ["brake", "hold"])
def test_the_prediction_and_its_first_bad_step_are_the_step_by_step_ones(mode):
    """The compiled rollout gives the configurations of single kinematic3d steps, bit for bit,
    ending where braking has stopped the fleet; the first bad step read from the model's
    validity flag is the one read from its violations and lambda2 (RandomForest-v1, 6 robots,
    random commands from moving fleets, and random walks that hit trees, each other, the
    bounds and low lambda2)."""
    from baselines.policies.controllers import SafetyFilter, _predict_configs
    from gcm_env.connectivity import GCMModel

    env = gym.make("gcm_env/RandomForest-v1", start_noise=0.1, generator_kwargs={"n_robots": 6})
    env.reset(seed=5)
    sim = env.unwrapped.sim
    model = GCMModel.from_scenario(sim.scenario)
    filt = SafetyFilter(mode=mode)
    filt.reset(sim, model, 0)
    rng = np.random.default_rng(1)
    lengths, firsts = set(), set()
    for _ in range(20):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset(seed=int(rng.integers(100)))
        commands = rng.uniform(-1, 1, (16, sim.n_robots, 4))
        commands[0] = 0.0  # a braking fleet: its path ends early once it has stopped
        path = _predict_configs(sim, commands, filt._steps, filt._hold)
        want = _path_by_single_steps(sim, commands, filt._steps, filt._hold)
        assert path.shape == want.shape and np.array_equal(path, want)
        lengths.add(path.shape[1])
        walks = sim.state.q + np.cumsum(rng.normal(0.0, 0.4, (16, filt._steps) + path.shape[2:]), 1)
        for p in (path, walks):
            lam = model.evaluate_state(p)[0]
            broken = np.any(model.violations(p), axis=0).any(-1)
            bad = broken | (lam < model.params.lambda2_min)
            first = np.where(bad.any(1), np.argmax(bad, 1) + 1, filt._steps + 1)
            assert np.array_equal(filt._first_bad(p)[0], first)
            firsts.update(first.tolist())
    assert len(firsts) > 5  # early, late and no bad steps
    # braking paths end once the fleet has stopped; a held command flies the whole horizon
    assert len(lengths) > 1 if mode == "brake" else lengths == {filt._steps}


def test_a_lambda2_margin_is_stricter_and_keeps_the_task_requirement_first():
    """``lambda2_margin``: a command safe under it is safe without it; a margin no fleet can keep
    makes every command unsafe, and the replacement is then the one chosen without a margin
    (the task's requirement ranks first, the margin only breaks its ties)."""
    from baselines.policies.shield import shielded

    env = _wall_env()
    obs, _ = env.reset(seed=0)
    plain, strict, huge = (
        Shield(FullAhead(), mode="brake", choice="command", lambda2_margin=m) for m in (0, 1, 1e6)
    )
    for shield in (plain, strict, huge):
        shield.reset(env, 0)
    unsafe_seen = 0
    for _ in range(60):
        command = plain.filter.command(FullAhead.act(plain.policy, obs))
        safe = plain.filter.is_safe(command)
        assert not strict.filter.is_safe(command) or safe
        assert not huge.filter.is_safe(command)
        if not safe:
            unsafe_seen += 1
            np.testing.assert_array_equal(
                huge.filter.alternative(command), plain.filter.alternative(command)
            )
        obs, *_ = env.step(plain.act(obs))
        huge.filter._rng = np.random.default_rng(unsafe_seen)  # the same draws for both
        plain.filter._rng = np.random.default_rng(unsafe_seen)
    assert unsafe_seen > 0
    assert "lambda2 margin 1" in strict.name and "margin" not in plain.name
    assert (
        shielded(GoToGoal(), {"mode": "brake", "lambda2_margin": 0.5}).filter.lambda2_margin == 0.5
    )
    for bad in (-1, "a", True):
        with pytest.raises(ValueError, match="lambda2_margin"):
            shielded(GoToGoal(), {"lambda2_margin": bad})
