"""gcm demos: Minari datasets that replay exactly, the same for any backend, and resume."""

from __future__ import annotations

import json

import gymnasium as gym
import minari
import numpy as np
import pytest

import gcm_env  # noqa: F401 - registers the ids
from baselines.cli import main
from baselines.data.demos import dataset_digest, load_per_robot, make_demos
from baselines.planning.pipeline import PipelineConfig
from baselines.policies.expert import ExpertConfig

ENV = "gcm_env/Open-v0"
KW = {"start_noise": 0.05}  # every seed starts elsewhere, so the episodes differ
# A cheaper expert than the default (the properties tested do not depend on the budgets).
EXPERT = ExpertConfig(
    pipeline=PipelineConfig(time_limit=None, max_iterations=20_000, neb_iters=2, shortcut_iters=50)
)


def demos(root, seed=10, **kwargs):
    """The 2-episode Open dataset gcm/open-v0 under ``root`` (``kwargs``: backend, callbacks)."""
    return make_demos(ENV, episodes=2, dataset_id="gcm/open-v0", seed=seed, root=root,
                      env_kwargs=KW, expert=EXPERT, **kwargs)  # fmt: skip


def load(root, dataset_id):
    return minari.MinariDataset(root / dataset_id / "data")


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    root = tmp_path_factory.mktemp("minari")
    summary = demos(root, workers=1)
    return root, summary


def test_every_kept_episode_replays_exactly(small):
    root, summary = small
    assert summary.kept == 2 and summary.path == root / "gcm/open-v0"
    ds = load(root, "gcm/open-v0")
    env = ds.recover_environment()
    assert env.spec.kwargs["start_noise"] == 0.05
    meta = ds.storage.get_episode_metadata(ds.episode_indices)
    for ep, m in zip(ds.iterate_episodes(), meta, strict=True):
        obs, _ = env.reset(seed=int(m["seed"]))
        np.testing.assert_array_equal(obs, ep.observations[0])
        for t, a in enumerate(ep.actions):
            obs, r, term, trunc, info = env.step(a)
            np.testing.assert_array_equal(obs, ep.observations[t + 1])
            assert r == ep.rewards[t] and term == ep.terminations[t] and trunc == ep.truncations[t]
            assert info["lambda2"] == ep.infos["lambda2"][t + 1]
        assert ep.infos["cause"][-1] == b"success" and ep.infos["success"][-1]
        assert ep.infos["cost"].sum() == 0  # lambda2 >= lambda2_min at every step


def test_metadata_and_per_robot_view(small):
    root, _ = small
    ds = load(root, "gcm/open-v0")
    meta = ds.storage.metadata["gcm_env"]
    assert meta["env_id"] == ENV and meta["seed"] == 10 and meta["env_kwargs"] == KW
    assert [f["seed"] for f in meta["episode_flags"]] == [10, 11]
    assert "pipeline" in meta["expert"] and meta["gcm_env_version"]
    per = load_per_robot(root / "gcm/open-v0")
    lengths = per["episode_lengths"]
    assert per["actions"].shape[0] == lengths.sum()
    assert per["observations"].shape[0] == (lengths + 1).sum()
    # The per-robot view is the PettingZoo env's, replayed from the same seed.
    pz = gcm_env.parallel_env(scenario="open", start_noise=0.05)
    o0 = a0 = 0
    for k, ep in enumerate(ds.iterate_episodes()):
        steps = int(lengths[k])
        obs, _ = pz.reset(seed=int(per["episode_seeds"][k]))
        for i, agent in enumerate(per["agents"]):
            np.testing.assert_array_equal(obs[str(agent)], per["observations"][o0, i])
        np.testing.assert_array_equal(
            per["actions"][a0 : a0 + steps].reshape(steps, -1), ep.actions
        )
        o0 += steps + 1
        a0 += steps


@pytest.mark.slow
def test_one_and_two_workers_and_ray_give_the_same_dataset(small, tmp_path):
    ray = pytest.importorskip("ray")
    root, _ = small
    demos(tmp_path / "two", workers=2)
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        demos(tmp_path / "ray", workers=2, ray=True)
    finally:
        ray.shutdown()
    ref = dataset_digest(root / "gcm/open-v0")
    assert dataset_digest(tmp_path / "two" / "gcm/open-v0") == ref
    assert dataset_digest(tmp_path / "ray" / "gcm/open-v0") == ref


def test_an_interrupted_run_resumes(small, tmp_path):
    root, _ = small

    def interrupt(rec, done, total):
        raise KeyboardInterrupt

    first = demos(tmp_path, workers=1, on_episode=interrupt)
    assert first.interrupted and first.episodes == 1 and first.path is None
    assert not (tmp_path / "gcm/open-v0").exists()
    with pytest.raises(ValueError, match="other settings"):
        demos(tmp_path, seed=11, workers=1)
    second = demos(tmp_path, workers=1)
    assert second.resumed == 1 and second.kept == 2
    assert dataset_digest(tmp_path / "gcm/open-v0") == dataset_digest(root / "gcm/open-v0")
    assert not any(p.name.startswith(".gcm-demos") for p in tmp_path.iterdir())


def test_bad_input_exits_2_and_writes_nothing(small, tmp_path, capsys):
    root, _ = small
    cases = [
        ["gcm_env/Nope-v0", "--episodes", "1", "--dataset-id", "gcm/x-v0"],
        [ENV, "--episodes", "1", "--dataset-id", "no version"],
        [ENV, "--episodes", "0", "--dataset-id", "gcm/x-v0"],
        [ENV, "--episodes", "1", "--dataset-id", "gcm/x-v0", "--env-kwarg", "bogus=1"],
    ]
    for argv in cases:
        assert main(["demos", *argv, "--root", str(tmp_path), "-q"]) == 2, argv
        err = capsys.readouterr().err
        assert "Traceback" not in err and err.strip(), argv
    assert (
        main(
            [
                "demos",
                ENV,
                "--episodes",
                "1",
                "--dataset-id",
                "gcm/open-v0",
                "--root",
                str(root),
                "-q",
            ]
        )
        == 2
    )
    assert "already exists" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_cli_writes_a_loadable_dataset(tmp_path, monkeypatch, capsys):
    assert (
        main(
            [
                "demos",
                ENV,
                "--episodes",
                "1",
                "--seed",
                "4",
                "--dataset-id",
                "gcm/one-v0",
                "--root",
                str(tmp_path),
                "--workers",
                "1",
                "-q",
            ]
        )
        == 0
    )
    assert "1 of 1 episodes kept" in capsys.readouterr().out
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    ds = minari.load_dataset("gcm/one-v0")
    assert ds.total_episodes == 1
    spec = json.loads((tmp_path / "gcm/one-v0/data/metadata.json").read_text())["env_spec"]
    assert gym.envs.registration.EnvSpec.from_json(spec).id == ENV


def test_a_shared_reference_dataset_is_the_same_for_1_and_2_workers(tmp_path, monkeypatch):
    shared = EXPERT.with_overrides(
        {"reference": "shared", "clock": "progress", "replan_error": 0.5}
    )
    one = make_demos("gcm_env/Open-v1", episodes=3, dataset_id="gcm/shared-v0",
                     root=tmp_path / "one", env_kwargs=KW, expert=shared, workers=1)  # fmt: skip
    monkeypatch.chdir(tmp_path)  # a relative root (Minari once doubled it)
    two = make_demos("gcm_env/Open-v1", episodes=3, dataset_id="gcm/shared-v0", root="two",
                     env_kwargs=KW, expert=shared, workers=2)  # fmt: skip
    assert one.kept == two.kept == 3
    assert two.path == tmp_path / "two" / "gcm/shared-v0"
    assert dataset_digest(one.path) == dataset_digest(two.path)
    meta = json.loads((two.path / "data" / "metadata.json").read_text())["gcm_env"]
    assert ExpertConfig.from_dict(meta["expert"]).to_dict() == shared.to_dict()
