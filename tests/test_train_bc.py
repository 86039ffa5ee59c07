"""train/bc.py end to end on a tiny dataset in the layout of gcm demos (Minari hdf5 + npz)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import gcm_env  # noqa: F401
from baselines.policies.controllers import GoToGoal, PotentialField

pytest.importorskip("torch")
minari = pytest.importorskip("minari")

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "gcm_env/Open-v0"


def make_demo_dataset(root: Path, dataset_id: str, seeds, n_steps: int = 40) -> Path:
    """Go-to-goal episodes (cut at ``n_steps``) written as gcm demos writes the expert's."""
    from minari.data_collector import EpisodeBuffer

    env = gym.make(ENV_ID, start_noise=0.1, max_episode_steps=n_steps)
    buffers, per_obs, per_act, lengths = [], [], [], []
    for k, seed in enumerate(seeds):
        policy = GoToGoal()
        obs, _ = env.reset(seed=int(seed))
        policy.reset(env, int(seed))
        sim = env.unwrapped.sim
        o, a, r, te, tr = [obs], [], [], [], []
        po, pa = [sim.task.observe_agents(sim.state)], []
        done = False
        while not done:
            act = policy.act(obs)
            obs, reward, terminated, truncated, _ = env.step(act)
            o.append(obs), a.append(act), r.append(reward), te.append(terminated)
            tr.append(truncated), po.append(sim.task.observe_agents(sim.state))
            pa.append(act.reshape(sim.n_robots, -1))
            done = terminated or truncated
        buffers.append(
            EpisodeBuffer(
                id=k,
                seed=int(seed),
                observations=np.array(o),
                actions=np.array(a),
                rewards=r,
                terminations=te,
                truncations=tr,
                infos={},
            )
        )
        per_obs.append(np.array(po)), per_act.append(np.array(pa)), lengths.append(len(a))
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        minari.create_dataset_from_buffers(dataset_id, buffers, env=env.spec, data_format="hdf5")
    finally:
        os.environ.pop("MINARI_DATASETS_PATH")
    folder = root / dataset_id
    np.savez(
        folder / "per_robot.npz",
        observations=np.concatenate(per_obs).astype(np.float32),
        actions=np.concatenate(per_act).astype(np.float32),
        episode_lengths=np.array(lengths, dtype=np.int64),
        episode_seeds=np.array(seeds, dtype=np.int64),
    )
    return folder


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_demo_dataset(tmp_path_factory.mktemp("demos"), "gcm/open-test-v0", [0, 1, 2])


def test_load_dataset_views_agree(dataset):
    sys.path.insert(0, str(ROOT))
    from train.bc import load_dataset

    central = load_dataset(str(dataset), "central")
    per = load_dataset(str(dataset), "per_robot")
    n = central["n_robots"]
    assert len(central["obs"]) == len(central["act"]) == 3 * 40
    assert len(per["obs"]) == n * len(central["obs"])
    np.testing.assert_allclose(per["act"].reshape(len(central["act"]), -1), central["act"])


@pytest.mark.parametrize("view", ["central", "per_robot"])
def test_bc_script_runs(dataset, tmp_path, view):
    out = tmp_path / view
    cmd = [
        sys.executable, str(ROOT / "train" / "bc.py"),
        "--dataset", str(dataset), "--view", view, "--epochs", "2", "--batch-size", "32",
        "--hidden", "16", "16", "--eval-episodes", "1", "--eval-env-kwargs",
        "{max_episode_steps: 30}", "--out", str(out),
    ]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    for name in ("policy.pt", "args.json", "eval.json", "curve.json"):
        assert (out / name).is_file(), name
    assert list((out / "tb").iterdir()), "no TensorBoard events"
    summary = json.loads((out / "eval.json").read_text())["summary"]
    assert summary["eval_env"] == ENV_ID and summary["episodes"] == 1
    assert "bc.py" in json.loads((out / "args.json").read_text())["command"]


@pytest.mark.slow
def test_bc_learns_the_demonstrations(dataset, tmp_path):
    """Enough epochs fit go-to-goal well: the clone's error on the training data falls."""
    sys.path.insert(0, str(ROOT))
    from train.bc import Args, train_one

    args = Args(
        dataset=str(dataset), view="per_robot", epochs=40, batch_size=64, hidden=(64, 64),
        eval_episodes=1, eval_env_kwargs="{max_episode_steps: 10}", out=str(tmp_path / "fit"),
    )  # fmt: skip
    train_one(args)
    curve = json.loads((tmp_path / "fit" / "curve.json").read_text())
    assert curve[-1]["train_loss"] < 0.2 * curve[0]["train_loss"]


def test_bc_refuses_evaluation_seeds(tmp_path):
    sys.path.insert(0, str(ROOT))
    from baselines.data.evaluate import EVAL_SEEDS
    from train.bc import load_dataset

    folder = make_demo_dataset(tmp_path, "gcm/leak-v0", [EVAL_SEEDS[0]], n_steps=5)
    with pytest.raises(ValueError, match="not a training seed"):
        load_dataset(str(folder), "central")


@pytest.mark.slow
def test_two_seeds_in_parallel(dataset, tmp_path):
    cmd = [
        sys.executable, str(ROOT / "train" / "bc.py"),
        "--dataset", str(dataset), "--epochs", "1", "--hidden", "8", "--eval-episodes", "1",
        "--eval-env-kwargs", "{max_episode_steps: 5}", "--seeds", "3", "4", "--workers", "2",
        "--out", str(tmp_path / "multi"),
    ]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    runs = json.loads((tmp_path / "multi" / "seeds.json").read_text())["runs"]
    assert [r["seed"] for r in runs] == [3, 4]
    assert (tmp_path / "multi" / "seed_3" / "policy.pt").is_file()


@pytest.mark.parametrize("view", [pytest.param("central", marks=pytest.mark.slow), "per_robot"])
def test_dagger_adds_the_clones_states_labelled_by_the_expert(dataset, tmp_path, view):
    sys.path.insert(0, str(ROOT))
    from train.bc import Args, train_one

    args = Args(
        dataset=str(dataset), view=view, epochs=1, batch_size=32, hidden=(16, 16),
        eval_episodes=1, eval_env_kwargs="{max_episode_steps: 12}", out=str(tmp_path / view),
        dagger_rounds=2, dagger_episodes=1, dagger_epochs=1,
    )  # fmt: skip
    summary = train_one(args)
    rounds = summary["dagger"]
    assert [r["round"] for r in rounds] == [1, 2] and summary["epochs"] == 3
    n_robots = np.load(dataset / "per_robot.npz")["actions"].shape[1]
    per_row = 1 if view == "central" else n_robots  # per_robot: one row per robot and step
    base = rounds[0]["samples"] - per_row * rounds[0]["clone_steps"]
    assert 0 < base and 1 <= rounds[0]["clone_steps"] <= 12
    assert rounds[1]["samples"] == rounds[0]["samples"] + per_row * rounds[1]["clone_steps"]
    curve = json.loads((tmp_path / view / "curve.json").read_text())
    assert [p["epoch"] for p in curve] == [1, 2, 3] and curve[-1]["samples"] == summary["samples"]


@pytest.mark.parametrize("view", ["central", "per_robot"])
def test_a_controller_teacher_without_a_dataset(tmp_path, view):
    """--dataset '' --teacher potential-field: the teacher drives the first episodes, then labels
    the clone's states; the teacher's actions are exactly its labels."""
    sys.path.insert(0, str(ROOT))
    from train.bc import Args, teacher_dataset, train_one
    from train.common import training_seed

    kw = "{max_episode_steps: 15}"
    args = Args(
        dataset="", teacher="potential-field", teacher_episodes=2, eval_env=ENV_ID, view=view,
        eval_env_kwargs=kw, epochs=1, batch_size=8, hidden=(8,), eval_episodes=1,
        dagger_rounds=1, dagger_episodes=1, dagger_epochs=1, out=str(tmp_path / view),
    )  # fmt: skip
    data = teacher_dataset(args, ENV_ID, {"max_episode_steps": 15})
    n = data["n_robots"]
    rows = 2 * 15 * (n if view == "per_robot" else 1)  # Open: 15 steps, no early end
    assert len(data["obs"]) == len(data["act"]) == len(data["episode"]) == rows
    env = gym.make(ENV_ID, max_episode_steps=15)
    pf = PotentialField()
    obs, _ = env.reset(seed=training_seed(args.seed, 0))
    pf.reset(env, 0)
    first = pf.act(obs)
    got = data["act"][0] if view == "central" else data["act"][:n].reshape(-1)
    np.testing.assert_allclose(got, first, atol=1e-6)
    summary = train_one(args)
    assert summary["teacher"] == "potential-field" and summary["dagger"][0]["clone_steps"] >= 1
    with pytest.raises(ValueError, match="--teacher"):
        train_one(Args(dataset="", teacher="expert", out=str(tmp_path / "bad")))
    with pytest.raises(ValueError, match="at most 1000"):
        teacher_dataset(
            Args(dataset="", teacher="potential-field", teacher_episodes=1001), ENV_ID, {}
        )


def test_graph_policy_on_mixed_fleets(tmp_path):
    """--view graph --fleet-sizes 3,5: the teacher's and DAgger's episodes alternate the fleet
    sizes, the rows are kept per size, one network fits them all, the run is deterministic,
    and the saved policy runs on a size it never saw."""
    sys.path.insert(0, str(ROOT))
    from baselines.data.evaluate import evaluate
    from train.bc import Args, teacher_dataset, train_one

    def args(out: str) -> Args:
        return Args(
            dataset="", teacher="potential-field", teacher_episodes=2, view="graph",
            eval_env="gcm_env/RandomForest-v1", eval_env_kwargs="{max_episode_steps: 6}",
            fleet_sizes="3,5", densities="0.02", dagger_max_steps=6, epochs=2, batch_size=4,
            hidden=(8,), rounds=2, dagger_rounds=1, dagger_episodes=2, dagger_epochs=1,
            eval_episodes=1, out=str(tmp_path / out),
        )  # fmt: skip

    data = teacher_dataset(args("a"), "gcm_env/RandomForest-v1", {})
    assert sorted(data["groups"]) == [3, 5]
    for n, g in data["groups"].items():
        assert g["obs"].shape[:2] == (6, n) and g["act"].shape == (6, n, 4)
    first = train_one(args("a"))
    again = train_one(args("b"))
    # fleet-steps, 6 per episode: one of the two teacher episodes is held out for validation
    assert first["samples"] == again["samples"] == 6 + 2 * 6
    assert set(first["by_fleet_size"]) == {"3", "5"}
    curve_a = json.loads((tmp_path / "a" / "curve.json").read_text())
    curve_b = json.loads((tmp_path / "b" / "curve.json").read_text())
    assert [p["train_loss"] for p in curve_a] == [p["train_loss"] for p in curve_b]
    kw = {"max_episode_steps": 3, "generator_kwargs": {"n_robots": 4}}
    row = evaluate(str(tmp_path / "a"), "gcm_env/RandomForest-v1", [1_500_000], kw)["episodes"]
    assert row[0]["steps"] == 3
    with pytest.raises(ValueError, match="--fleet-sizes"):
        teacher_dataset(Args(**{**vars(args("c")), "fleet_sizes": "3,one"}), "x", {})


def test_dagger_unsafe_copies_weigh_the_states_where_the_clone_would_fail(tmp_path):
    """--dagger-unsafe-copies K: a clone flying full ahead into a wall; every state where its
    action fails the brake check is kept K + 1 times, the others once, with the same labels."""
    import torch

    sys.path.insert(0, str(ROOT))
    from gcm_env.scenario import scenario_from_dict
    from tests.test_shield import WALL
    from train.bc import Args, dagger_data, train_one

    class FullAhead(torch.nn.Module):
        def forward(self, x):  # central view: (1, obs_dim) -> (1, 2 robots x 4)
            a = torch.zeros(x.shape[0], 8)
            a[:, 0] = a[:, 4] = 1.0
            return a

    kwargs = {"scenario": scenario_from_dict(WALL)}
    clone, teacher = FullAhead(), "potential-field"
    runs = [
        dagger_data(clone, "central", "gcm_env/GCM-v1", kwargs, {}, [7], False, teacher, 60, k)
        for k in (0, 3)
    ]
    (plain, stats0, _), (weighted, stats3, _) = runs
    x0, y0 = plain[2]
    x3, y3 = weighted[2]
    unsafe = stats3["clone_unsafe_states"]
    assert "clone_unsafe_states" not in stats0 and stats0["clone_steps"] == stats3["clone_steps"]
    assert 0 < unsafe < stats3["clone_steps"]  # safe at first, unsafe near the wall
    assert len(x3) == len(x0) + 3 * unsafe and len(y3) == len(x3)
    assert {tuple(r) for r in y3.numpy().round(6)} == {tuple(r) for r in y0.numpy().round(6)}
    with pytest.raises(ValueError, match="--dagger-unsafe-copies must be >= 0"):
        train_one(Args(dagger_unsafe_copies=-1, out=str(tmp_path / "bad")))


def test_a_teacher_per_fleet_size(tmp_path):
    """--teacher-by-size 3:expert: the fleets of 3 robots are driven and labelled by the
    planner expert (with --expert-kwargs over its settings), the others by --teacher; the
    labels of each size are exactly its teacher's actions."""
    sys.path.insert(0, str(ROOT))
    from baselines.policies.expert import ExpertConfig, ExpertPolicy
    from train.bc import Args, expert_settings, teacher_dataset, teachers_by_size

    env_id, steps = "gcm_env/RandomForest-v1", 4
    args = Args(
        dataset="", teacher="potential-field", teacher_episodes=2, view="graph",
        teacher_by_size="3:expert", expert_kwargs="{clock: progress, max_plans: 2}",
        eval_env=env_id, fleet_sizes="3,5", densities="0.02", dagger_max_steps=steps,
    )  # fmt: skip
    data = teacher_dataset(args, env_id, {})
    assert data["expert"] == {"clock": "progress", "max_plans": 2}
    assert sorted(data["groups"]) == [3, 5]
    from train.common import training_seed

    for e, (n, teacher) in enumerate([(3, "expert"), (5, "potential-field")]):
        kw = {"generator_kwargs": {"n_robots": n, "density": 0.02}, "max_episode_steps": steps}
        env = gym.make(env_id, **kw)
        seed = training_seed(args.seed, e)
        obs, _ = env.reset(seed=seed)
        if teacher == "expert":
            labeller = ExpertPolicy(ExpertConfig().with_overrides(data["expert"]))
        else:
            labeller = PotentialField()
        labeller.reset(env, seed)
        first = labeller.act(obs)
        np.testing.assert_allclose(data["groups"][n]["act"][0].reshape(-1), first, atol=1e-6)
        assert not np.allclose(first, 0)
        env.close()
    assert teachers_by_size("a", " 3:expert , 10:b") == {None: "a", 3: "expert", 10: "b"}
    for bad in ("3", "x:expert", "1:expert", "3:"):
        with pytest.raises(ValueError, match="--teacher-by-size"):
            teachers_by_size("a", bad)
    with pytest.raises(ValueError, match="max_plan"):
        expert_settings({}, "{max_plan: 2}")
    with pytest.raises(ValueError, match="--expert-kwargs"):
        expert_settings({}, "[1, 2]")


def test_a_saved_policy_teaches_a_smaller_network(tmp_path):
    """--teacher models/NAME (distillation): the saved policy drives the first episodes and
    labels every state with its own action; the student may be of another width."""
    sys.path.insert(0, str(ROOT))
    from baselines.data.evaluate import SavedPolicy
    from train.bc import Args, make_teacher, teacher_dataset, train_one

    def args(teacher: str, out: str, width: int) -> Args:
        return Args(
            dataset="", teacher=teacher, teacher_episodes=2, view="graph",
            eval_env="gcm_env/RandomForest-v1", eval_env_kwargs="{max_episode_steps: 5}",
            fleet_sizes="3", densities="0.02", dagger_max_steps=5, epochs=1, batch_size=4,
            hidden=(width,), rounds=2, dagger_rounds=1, dagger_episodes=1, dagger_epochs=1,
            eval_episodes=1, out=str(tmp_path / out),
        )  # fmt: skip

    train_one(args("potential-field", "big", 8))
    teacher = str(tmp_path / "big")
    data = teacher_dataset(args(teacher, "small", 4), "gcm_env/RandomForest-v1", {})
    (group,) = data["groups"].values()
    policy = SavedPolicy(teacher)
    labels = [policy._forward(x) for x in group["obs"]]
    np.testing.assert_array_equal(np.stack(labels), group["act"])
    summary = train_one(args(teacher, "small", 4))
    assert summary["teacher"] == teacher
    assert SavedPolicy(str(tmp_path / "small")).net.config["hidden"] == [4]
    with pytest.raises(ValueError, match="or a saved policy's folder"):
        make_teacher(str(tmp_path / "nothing"), {})


def test_a_teacher_behind_the_shield_labels_with_the_shields_choice(tmp_path):
    """--teacher-shield: each label is what the shielded teacher does (gcm evaluate --shield's
    Shield around it), and the shield does replace some of the teacher's own actions."""
    sys.path.insert(0, str(ROOT))
    from baselines.policies.shield import Shield
    from train.bc import Args, teacher_dataset, teacher_shield, train_one, training_seed

    shield = {"mode": "brake", "choice": "command"}
    args = Args(
        dataset="", teacher="go-to-goal", teacher_shield="{mode: brake, choice: command}",
        teacher_episodes=2, view="graph", eval_env="gcm_env/RandomForest-v1",
        fleet_sizes="3", densities="0.2", dagger_max_steps=40, out=str(tmp_path / "run"),
    )  # fmt: skip
    data = teacher_dataset(args, args.eval_env, {})
    labels = data["groups"][3]["act"].reshape(len(data["groups"][3]["act"]), -1)
    env = gym.make(args.eval_env, generator_kwargs={"n_robots": 3, "density": 0.2},
                   max_episode_steps=40)  # fmt: skip
    replay, replaced = [], 0
    for e in range(2):
        seed = training_seed(args.seed, e)
        obs, _ = env.reset(seed=seed)
        policy = Shield(GoToGoal(), mode="brake", choice="command")
        policy.reset(env, seed)
        done = False
        while not done:
            a = policy.act(obs)
            replay.append(a)
            obs, _, terminated, truncated, _ = env.step(a)
            done = terminated or truncated
        replaced += policy.interventions
    env.close()
    np.testing.assert_array_equal(np.stack(replay), labels)
    assert replaced > 0  # the shield's replacements are among the labels
    assert teacher_shield("") is None and teacher_shield("brake") == "brake"
    assert teacher_shield("{mode: brake, choice: command}") == shield
    for bad in ("[1, 2]", "fly", "{mode: brake, choice: nearest}", "{speed: 1}"):
        with pytest.raises(ValueError, match="--teacher-shield"):
            teacher_shield(bad)
    with pytest.raises(ValueError, match="--dagger-replan"):
        train_one(Args(**{**vars(args), "dagger_replan": True}))
