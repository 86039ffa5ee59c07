"""train/ppo_lagrangian.py: the advantage estimate, and a tiny run that exports a policy."""

from __future__ import annotations

import dataclasses
import json

import pytest

torch = pytest.importorskip("torch")

from train.ppo_lagrangian import Args, gae, train  # noqa: E402


def tiny_args(**overrides) -> Args:
    """A 256-step run on Open-v1: 2 fleets, 2 rollouts of 64 steps, one epoch."""
    base = dict(env_id="gcm_env/Open-v1", total_timesteps=256, num_envs=2, num_steps=64,
                num_minibatches=2, update_epochs=1)  # fmt: skip
    return Args(**{**base, **overrides})


def test_gae_matches_a_hand_computation_and_cuts_at_episode_ends():
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    values = torch.tensor([[0.5], [0.25], [1.0]])
    dones = torch.tensor([[0.0], [1.0], [0.0]])
    adv, ret = gae(rewards, values, torch.tensor([2.0]), dones, gamma=0.9, lam=0.5)
    d2 = 3.0 + 0.9 * 2.0 - 1.0  # last step bootstraps on the next value
    d1 = 2.0 - 0.25  # the episode ends at step 1: no bootstrap, no carry
    d0 = 1.0 + 0.9 * 0.25 - 0.5
    want = torch.tensor([[d0 + 0.9 * 0.5 * d1], [d1], [d2]])
    torch.testing.assert_close(adv, want)
    torch.testing.assert_close(ret, want + values)


def test_a_tiny_lagrangian_run_keeps_the_multiplier_and_exports_for_gcm_evaluate(tmp_path):
    from baselines.data.evaluate import evaluate

    out = tmp_path / "lag"
    args = tiny_args(cost_limit=0.0, lam_init=0.5, hidden=(32, 32), out=str(out))
    result = train(args)
    curve = json.loads((out / "curve.json").read_text())
    assert [p["env_steps"] for p in curve] == [128, 256]
    assert result["env_steps"] == 256
    assert all(p["lam"] >= 0.5 for p in curve)  # cost_limit 0: the multiplier never falls
    report = evaluate(str(out), "gcm_env/Open-v1", seeds=[2_000_000])
    assert report["episodes"][0]["steps"] >= 1


def test_env_kwargs_reach_the_env_and_the_curriculum_rises(tmp_path, monkeypatch):
    import gymnasium as gym

    made = []
    real = gym.make_vec

    def spy(*a, **kw):
        made.append(real(*a, **kw))
        return made[-1]

    monkeypatch.setattr(gym, "make_vec", spy)
    args = tiny_args(
        hidden=(16,),
        env_kwargs='{"curriculum": {"difficulty": 0.0}}',
        curriculum_fraction=0.5,
        out=str(tmp_path / "c"),
    )
    train(args)
    # difficulty 0 at the first rollout, 1 from the half of the steps on
    assert made and made[0].curriculum is not None
    assert made[0].curriculum.difficulty == 1.0
    with pytest.raises(ValueError, match="--env-kwargs: must be a JSON object"):
        train(dataclasses.replace(args, env_kwargs="[1]"))
