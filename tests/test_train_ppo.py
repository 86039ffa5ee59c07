"""train/ppo.py and train/bc_ppo.py end to end on tiny budgets."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("minari")

ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "--total-timesteps", "512", "--num-envs", "2", "--n-steps", "128", "--batch-size", "128",
    "--n-epochs", "1", "--hidden", "16", "16", "--eval-every", "256", "--curve-episodes", "1",
    "--eval-episodes", "1", "--eval-env-kwargs", "{max_episode_steps: 20}",
]  # fmt: skip


def run(script: str, *argv: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(ROOT / "train" / script), *argv]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("vec", ["native", pytest.param("dummy", marks=pytest.mark.slow)])
def test_ppo_script_runs(tmp_path, vec):
    out = tmp_path / vec
    done = run("ppo.py", "--env-id", "gcm_env/Open-v1", "--vec", vec, *TINY, "--out", str(out))
    assert done.returncode == 0, done.stderr
    for name in ("policy.pt", "model.zip", "args.json", "eval.json", "curve.json"):
        assert (out / name).is_file(), name
    curve = json.loads((out / "curve.json").read_text())
    assert [p["env_steps"] for p in curve] == [256, 512]
    summary = json.loads((out / "eval.json").read_text())["summary"]
    assert summary["env_steps"] == 512 and summary["method"] == "ppo"
    assert any((out / "tb").rglob("events.out.tfevents.*"))


def test_ppo_policy_names_the_env_kwargs_it_was_trained_with(tmp_path):
    """With connected_feature the centralised observation is one longer: the policy file keeps
    the training kwargs (not the curriculum), and gcm evaluate names them when the env differs."""
    from baselines.data.evaluate import evaluate
    from baselines.policies.policy_nets import load_policy_file

    out = tmp_path / "flag"
    kwargs = "{task_config: {connected_feature: true}}"
    short = "{max_episode_steps: 20, task_config: {connected_feature: true}}"
    argv = ["--env-id", "gcm_env/Open-v1", *TINY, "--env-kwargs", kwargs, "--curriculum", "true",
            "--eval-env-kwargs", short]  # fmt: skip
    done = run("ppo.py", *argv, "--out", str(out))
    assert done.returncode == 0, done.stderr
    _, meta = load_policy_file(out / "policy.pt")
    assert meta["env_kwargs"] == {"task_config": {"connected_feature": True}}
    flag = {"task_config": {"connected_feature": True}, "max_episode_steps": 5}
    report = evaluate(str(out), "gcm_env/Open-v1", seeds=[2_000_000], env_kwargs=flag)
    assert report["episodes"][0]["steps"] == 5
    with pytest.raises(ValueError, match="trained with env kwargs .*connected_feature"):
        evaluate(str(out), "gcm_env/Open-v1", seeds=[2_000_000])


@pytest.mark.slow
def test_ppo_with_curriculum(tmp_path):
    out = tmp_path / "cur"
    argv = ["--env-id", "gcm_env/Academic-v1", "--curriculum", "true", *TINY, "--out", str(out)]
    done = run("ppo.py", *argv)
    assert done.returncode == 0, done.stderr


def test_ppo_refuses_evaluation_seeds(tmp_path):
    done = run("ppo.py", *TINY, "--seeds", "2000000", "--out", str(tmp_path / "x"))
    assert done.returncode != 0 and "not a training seed" in done.stderr


@pytest.mark.slow
def test_bc_ppo_starts_from_the_clone(tmp_path):
    """BC then BC+PPO: the PPO actor's first export equals the BC policy on any observation."""
    import numpy as np
    import torch
    from test_train_bc import make_demo_dataset

    from baselines.policies.policy_nets import load_policy_file

    data = make_demo_dataset(tmp_path, "gcm/open-bcppo-v0", [0, 1], n_steps=30)
    bc_out = tmp_path / "bc"
    done = run(
        "bc.py", "--dataset", str(data), "--epochs", "2", "--hidden", "16", "16",
        "--eval-episodes", "1", "--eval-env-kwargs", "{max_episode_steps: 10}",
        "--out", str(bc_out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    out = tmp_path / "bcppo"
    argv = ["--env-id", "gcm_env/Open-v0", "--bc-policy", str(bc_out), "--bc-dataset", str(data)]
    argv += ["--critic-warmup", "100000", *TINY, "--out", str(out)]  # actor frozen throughout
    done = run("bc_ppo.py", *argv)
    assert done.returncode == 0, done.stderr
    bc, _ = load_policy_file(bc_out / "policy.pt")
    tuned, meta = load_policy_file(out / "policy.pt")
    assert meta["method"] == "bc-ppo"
    x = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, (8, 129)).astype(np.float32))
    with torch.no_grad():
        torch.testing.assert_close(bc(x), tuned(x))


@pytest.mark.slow
def test_bc_ppo_rejects_a_per_robot_clone(tmp_path):
    from baselines.policies.policy_nets import PerRobotNet, save_policy_file

    save_policy_file(tmp_path / "policy.pt", PerRobotNet(27, 4, (16, 16)), {"view": "per_robot"})
    done = run("bc_ppo.py", "--bc-policy", str(tmp_path), *TINY, "--out", str(tmp_path / "o"))
    assert done.returncode != 0 and "central BC policy" in done.stderr


@pytest.mark.slow
def test_old_ppo_centralised_name_still_works(tmp_path):
    argv = ["--total-timesteps", "256", "--num-envs", "2", "--n-steps", "64", "--batch-size", "64"]
    argv += ["--n-epochs", "1", "--eval-episodes", "1", "--net-arch", "16", "16", "--eval-every"]
    argv += ["0", "--eval-env-kwargs", "{max_episode_steps: 10}", "--out", str(tmp_path / "r")]
    done = run("ppo_centralised.py", *argv)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "r" / "model.zip").is_file() and (tmp_path / "r" / "eval.json").is_file()
