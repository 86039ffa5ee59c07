"""BenchMARL tasks (gcm_env.benchmarl), the PettingZoo path and a small MAPPO run."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("benchmarl")

from gcm_env.benchmarl import GcmTask, GcmTaskClass, pettingzoo_torchrl_env  # noqa: E402
from gcm_env.torchrl_adapter import GcmTorchEnv  # noqa: E402


def test_every_member_loads_its_yaml_like_benchmarl_tasks():
    from benchmarl.environments import task_config_registry

    for member in GcmTask:
        task = member.get_from_yaml()
        assert isinstance(task, GcmTaskClass)
        assert task.config["env_id"].endswith("-v1")
        assert task.max_steps(None) >= 1
        assert task_config_registry[f"gcm/{member.name.lower()}"] is member
    assert GcmTask.ACADEMIC.get_from_yaml().config["env_kwargs"]["curriculum"] == {
        "difficulty": 0.0
    }


def test_bad_task_files_name_the_file_and_key(tmp_path):
    bad = tmp_path / "t.yaml"
    bad.write_text("env_id: gcm_env/Open-v1\nmax_steps: 10\nn_agents: 3\n")
    with pytest.raises(ValueError, match=r"t\.yaml: unknown keys \['n_agents'\]"):
        GcmTask.OPEN.get_from_yaml(str(bad))
    bad.write_text("env_id: gcm_env/Nope-v1\nmax_steps: 10\n")
    with pytest.raises(ValueError, match=r"t\.yaml: env_id: not a registered"):
        GcmTask.OPEN.get_from_yaml(str(bad))
    bad.write_text("env_id: gcm_env/Open-v1\nmax_steps: 0\n")
    with pytest.raises(ValueError, match=r"t\.yaml: max_steps: must be an integer >= 1"):
        GcmTask.OPEN.get_from_yaml(str(bad))


def test_pettingzoo_path_gives_the_native_episodes():
    """TorchRL's PettingZooWrapper over gcm_env.parallel_env and the native TorchRL env: the
    same seed and actions give the same observations, rewards and ends, across a reset."""
    from torchrl.envs.utils import check_env_specs

    pz = pettingzoo_torchrl_env("gcm_env/Open-v1", max_steps=8, start_noise=0.1)
    check_env_specs(pz)
    native = GcmTorchEnv("gcm_env/Open-v1", 1, max_episode_steps=8, horizon=8, start_noise=0.1)
    pz.set_seed(3)
    native.set_seed(3)
    a, b = pz.reset(), native.reset()
    g = torch.Generator().manual_seed(0)
    ends = 0
    for _ in range(12):
        act = torch.rand((4, 4), generator=g) * 2 - 1
        a["agents", "action"] = act
        b["agents", "action"] = act[None]
        sa, a = pz.step_and_maybe_reset(a)
        sb, b = native.step_and_maybe_reset(b)
        for key in [("agents", "observation"), ("agents", "reward"), "state", "done"]:
            assert torch.equal(sa["next", key], sb["next", key][0]), key
        for key in ("is_success", "cost"):
            assert torch.equal(
                sa["next", "agents", "info", key], sb["next", "agents", "info", key][0]
            )
        ends += int(sa["next", "done"])
    assert ends == 1
    assert torch.equal(a["agents", "observation"], b["agents", "observation"][0])


def tiny_args(**overrides):
    """train/marl.py's arguments for a 1 200-frame MAPPO run on OPEN (30-step episodes)."""
    from train.marl import Args

    base = dict(task="open", frames=1200, frames_per_batch=600, n_envs=6, minibatch=300,
                epochs=1, max_steps=30, eval_every=600, eval_episodes=2)  # fmt: skip
    return Args(**{**base, **overrides})


def test_mappo_runs_through_the_experiment_api_and_exports_for_gcm_evaluate(tmp_path):
    """A tiny BenchMARL MAPPO run on OPEN (train/marl.py): the curve, and an exported actor
    that gives BenchMARL's deterministic actions and runs under gcm evaluate."""
    from baselines.data.evaluate import evaluate
    from train.marl import train_one

    args = tiny_args(export="last", out=str(tmp_path / "mappo_open"))
    result = train_one(args)  # export_actor raises if the export differs from the policy
    assert result["frames"] == 1200
    curve = json.loads((tmp_path / "mappo_open" / "curve.json").read_text())
    assert [p["env_steps"] for p in curve] == [600, 1200]
    assert result["exported"] == curve[-1]
    assert all(0.0 <= p["success_rate"] <= 1.0 and p["episodes"] == 2 for p in curve)
    report = evaluate(str(tmp_path / "mappo_open"), "gcm_env/Open-v1", seeds=[2_000_000])
    assert len(report["episodes"]) == 1 and report["episodes"][0]["steps"] >= 1

    # --init: a second run starts from the first one's checkpoint; at lr 0 its actor is the
    # first one's exactly. --env-kwargs reach the task (here: episodes end on low lambda2).
    checkpoint = Path(result["folder"]) / "checkpoints" / "checkpoint_1200.pt"  # the last
    again = dataclasses.replace(
        args,
        frames=600,
        lr=0.0,
        init=str(checkpoint),
        env_kwargs='{"task_config": {"terminate_on_low_lambda2": true}}',
        out=str(tmp_path / "again"),
    )
    train_one(again)
    a = torch.load(tmp_path / "mappo_open" / "policy.pt", weights_only=False)["state_dict"]
    b = torch.load(tmp_path / "again" / "policy.pt", weights_only=False)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    # the export names the env kwargs it was trained with (gcm evaluate checks the options)
    meta = torch.load(tmp_path / "again" / "policy.pt", weights_only=False)["meta"]
    assert meta["env_kwargs"]["task_config"] == {"terminate_on_low_lambda2": True}
    from train.marl import build_experiment

    exp = build_experiment(dataclasses.replace(again, out=str(tmp_path / "built")))
    base = exp.test_env
    while not hasattr(base, "vec"):
        base = base.base_env
    assert base.vec.task_config.terminate_on_low_lambda2


def test_export_best_writes_the_actor_of_the_best_evaluation(tmp_path):
    """--export best (the default) writes the actor of the evaluation with the highest
    success, then return: the same weights as that evaluation's checkpoint (one per
    evaluation here)."""
    from train.marl import build_experiment, export_actor, load_networks, train_one

    args = tiny_args(frames=1800, checkpoint_every=600, out=str(tmp_path / "best"))
    result = train_one(args)
    curve = json.loads((tmp_path / "best" / "curve.json").read_text())
    best = max(curve, key=lambda p: (p["success_rate"], p["return"]))  # first of equals
    assert result["exported"] == best
    saved = torch.load(tmp_path / "best" / "policy.pt", weights_only=False)
    assert saved["meta"]["exported"]["env_steps"] == best["env_steps"]
    checkpoint = Path(result["folder"]) / "checkpoints" / f"checkpoint_{best['env_steps']}.pt"
    fresh = build_experiment(dataclasses.replace(args, out=str(tmp_path / "fresh")))
    load_networks(fresh, str(checkpoint))
    want = export_actor(fresh).state_dict()
    assert all(torch.equal(want[k], saved["state_dict"][k]) for k in want)
    with pytest.raises(ValueError, match="--export: must be best or last"):
        train_one(dataclasses.replace(args, export="first"))


def test_mappo_runs_on_randomforest_over_the_sync_vector_env(tmp_path):
    """RandomForest (a new forest per reset) has no native vector env: its BenchMARL task runs
    GcmTorchEnv over gymnasium's SyncVectorEnv (train/marl.py finds no curriculum to set)."""
    from train.marl import train_one

    args = tiny_args(task="randomforest", frames=600, n_envs=2, eval_episodes=1,
                     out=str(tmp_path / "rf"))  # fmt: skip
    result = train_one(args)
    assert result["frames"] == 600 and Path(result["policy"]).is_file()


def test_masac_actor_is_exported_and_runs_under_gcm_evaluate(tmp_path):
    """The off-policy MASAC's actor (an MLP with a TanhNormal head, as MAPPO's) is exported
    too: export_actor checks it against BenchMARL's deterministic actions; gcm evaluate runs it."""
    from baselines.data.evaluate import evaluate
    from train.marl import train_one

    args = tiny_args(algorithm="masac", optimizer_steps=5, out=str(tmp_path / "masac"))
    result = train_one(args)
    saved = torch.load(result["policy"], weights_only=False)
    assert saved["meta"]["method"] == "masac" and saved["meta"]["view"] == "per_robot"
    report = evaluate(str(tmp_path / "masac"), "gcm_env/Open-v1", seeds=[2_000_000])
    assert report["episodes"][0]["steps"] >= 1


def test_mappo_with_benchmarl_gnn_model_runs_on_our_task(tmp_path):
    """BenchMARL's GNN actor (torch-geometric, in the marl extra) on OPEN: it trains and
    evaluates; only MLP actors are exported (no policy.pt)."""
    pytest.importorskip("torch_geometric")
    from train.marl import train_one

    args = tiny_args(model="gnn", out=str(tmp_path / "gnn"))
    result = train_one(args)
    assert result["frames"] == 1200 and "policy" not in result
    curve = json.loads((tmp_path / "gnn" / "curve.json").read_text())
    assert [p["env_steps"] for p in curve] == [600, 1200]


def test_marl_refuses_bad_env_kwargs_and_init_files(tmp_path):
    from train.marl import Args, build_experiment, load_networks

    for text, match in (("{oops", "not JSON"), ("[1]", "JSON object")):
        with pytest.raises(ValueError, match=match):
            build_experiment(Args(task="open", env_kwargs=text, out=str(tmp_path / "x")))
    with pytest.raises(FileNotFoundError, match="no checkpoint file"):
        load_networks(None, str(tmp_path / "missing.pt"))
    for kw, match in (({"gamma": 1.5}, "--gamma"), ({"gae_lambda": -1.0}, "--gae-lambda")):
        with pytest.raises(ValueError, match=match):
            build_experiment(Args(task="open", out=str(tmp_path / "y"), **kw))
    with pytest.raises(ValueError, match="no GAE"):
        build_experiment(Args(algorithm="masac", task="open", gae_lambda=0.95, out=str(tmp_path)))


def test_marl_passes_the_discount_and_gae_lambda_to_benchmarl(tmp_path):
    from train.marl import Args, build_experiment

    default = build_experiment(Args(task="open", out=str(tmp_path / "a")))
    assert default.config.gamma == 0.99 and default.algorithm_config.lmbda == 0.9
    exp = build_experiment(Args(task="open", gamma=0.999, gae_lambda=0.95, out=str(tmp_path)))
    assert exp.config.gamma == 0.999 and exp.algorithm_config.lmbda == 0.95
    gae = exp.algorithm.get_loss_and_updater("agents")[0].value_estimator
    assert float(gae.gamma) == pytest.approx(0.999) and float(gae.lmbda) == pytest.approx(0.95)


def test_marl_passes_the_entropy_bonus_to_the_loss(tmp_path):
    from train.marl import Args, build_experiment

    default = build_experiment(Args(task="open", out=str(tmp_path / "a")))
    assert default.algorithm_config.entropy_coef == 0.0
    args = Args(algorithm="ippo", task="open", entropy_coef=0.01, out=str(tmp_path))
    exp = build_experiment(args)
    loss = exp.algorithm.get_loss_and_updater("agents")[0]
    assert float(loss.entropy_coeff) == pytest.approx(0.01)
    with pytest.raises(ValueError, match="no entropy bonus"):
        build_experiment(dataclasses.replace(args, algorithm="maddpg"))
    with pytest.raises(ValueError, match="must be finite"):  # not taken for "use the YAML's"
        build_experiment(dataclasses.replace(args, entropy_coef=float("nan")))


def _tiny_experiment(folder) -> list[str]:
    """BenchMARL command-line overrides of a tiny on-policy experiment saved in ``folder``:
    600-frame batches of 6 fleets, one minibatch pass, no evaluation, csv logs."""
    return [
        "experiment.on_policy_collected_frames_per_batch=600",
        "experiment.on_policy_n_envs_per_worker=6",
        "experiment.on_policy_minibatch_size=300",
        "experiment.on_policy_n_minibatch_iters=1",
        "experiment.evaluation=false",
        "experiment.loggers=[csv]",
        "experiment.render=false",
        f"experiment.save_folder={folder}",
    ]


def test_benchmarl_command_line_runs_mappo_on_our_task(tmp_path):
    """``python -m gcm_env.benchmarl.run algorithm=mappo task=gcm/open`` (BenchMARL's hydra
    entry point), on a tiny budget."""
    import subprocess
    import sys

    overrides = [
        "algorithm=mappo",
        "task=gcm/open",
        "task.max_steps=30",
        "experiment.max_n_frames=1200",
        *_tiny_experiment(tmp_path),
        f"hydra.run.dir={tmp_path / 'hydra'}",
    ]
    cmd = [sys.executable, "-m", "gcm_env.benchmarl.run", *overrides]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "Task: gcm/open" in out.stdout
    assert list(tmp_path.glob("mappo_open_mlp_*"))


def test_benchmarl_hydra_sweep_runs_every_algorithm_and_task(tmp_path):
    """``python -m gcm_env.benchmarl.run -m algorithm=mappo,ippo task=gcm/open,gcm/randomforest``
    (hydra's multirun: BenchMARL's own way to spread a benchmark) runs all four experiments,
    the RandomForest ones over the SyncVectorEnv."""
    import subprocess
    import sys

    overrides = [
        "-m",
        "algorithm=mappo,ippo",
        "task=gcm/open,gcm/randomforest",
        "experiment.max_n_frames=600",
        *_tiny_experiment(tmp_path),
        f"hydra.sweep.dir={tmp_path / 'hydra'}",
    ]
    cmd = [sys.executable, "-m", "gcm_env.benchmarl.run", *overrides]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    runs = sorted(p.name.split("_mlp_")[0] for p in tmp_path.glob("*_mlp_*"))
    assert runs == ["ippo_open", "ippo_randomforest", "mappo_open", "mappo_randomforest"]


def test_marl_evaluation_runs_the_real_task_without_the_curriculum():
    """train/marl.py evaluates from the scenario's start: a curriculum at difficulty 1 would
    still start episodes anywhere along the path."""
    from gcm_env import torchrl_env
    from train.marl import _drop_curriculum

    env = torchrl_env("gcm_env/Academic-v1", 2, curriculum={"difficulty": 1.0}, start_noise=0.0)
    _drop_curriculum(env)
    assert env.vec.curriculum is None
    env.reset()
    start = np.asarray(env.vec.scenario.start)
    np.testing.assert_allclose(env.vec.dynamics.q, np.stack([start, start]))
