"""Behaviour cloning (torch) from a planner-expert dataset written by ``gcm demos``, in one file.

Three views of the same episodes:

* ``--view central``: one network (:class:`~baselines.policies.policy_nets.CentralMLP`) maps the
  env's flat observation to the whole fleet's action; read from the Minari dataset (hdf5).
* ``--view per_robot``: one network shared by every robot
  (:class:`~baselines.policies.policy_nets.PerRobotNet`) maps a robot's own observation to its
  action; read from the dataset's ``per_robot.npz``. Its neighbour slots are pooled, so the policy
  runs on fleets of any size.
* ``--view graph``: :class:`~baselines.policies.graph_net.GraphPolicy`, ``--rounds`` rounds of
  message passing over the communication graph that the per-robot observations describe; one
  sample is one step of the whole fleet, (N, D).

``--fleet-sizes 3,4,6,8 --densities 0.04,0.06,0.08`` (RandomForest, with ``--dataset ''``) runs
the teacher's and DAgger's episodes on every (fleet size, density) in turn through the env's
``generator_kwargs``; the rows are kept per fleet size, each minibatch holds one size, and the
end-of-training evaluation adds each size's success (``by_fleet_size``). ``--max-batches`` and
``--dagger-max-steps`` budget the fits and the episodes::

    python train/bc.py --dataset '' --teacher predictive-field --teacher-episodes 80 \
        --eval-env gcm_env/RandomForest-v1 --eval-env-kwargs '{start_noise: 0.1, task_config:
        {rays: ring}}' --view graph --hidden 64 --fleet-sizes 3,4,6,8 --densities 0.04,0.08 \
        --max-batches 150 --dagger-rounds 5 --dagger-episodes 20 --out runs/graph_bc

``task_config: {local_only: true}`` in ``--eval-env-kwargs`` trains the fully local variant
(no global ``lambda2`` in a robot's observation, :class:`gcm_env.task.TaskConfig`).

    gcm demos gcm_env/Academic-v1 --episodes 200 --seed 0 --dataset-id gcm/academic-v1 --root data
    python train/bc.py --dataset data/gcm/academic-v1 --view central --out runs/bc_academic
    gcm evaluate runs/bc_academic --env gcm_env/Academic-v1 --seeds 2000000-2000099

``--dagger-rounds K`` adds DAgger (Ross et al., AISTATS 2011) after the first fit: each round
rolls the clone out for ``--dagger-episodes`` training seeds in the evaluation env, labels every
state it visits with the dataset's own expert (the settings in the dataset's metadata; it
replans only with ``--dagger-replan true``), adds them to the training data and refits for
``--dagger-epochs``; the last fit is kept. The labels agree with the demonstrations when the
expert's action is a function of the state: record the dataset with ``gcm demos ... --expert
clock=progress`` (and, on a fixed scenario, ``--expert reference=shared``: one plan for every
episode; see ``baselines/policies/expert.py``).

``--teacher potential-field`` (any controller of :mod:`baselines.policies.controllers`) labels the
DAgger states with that controller instead of the planner expert, and with ``--dataset ''``
the first data are ``--teacher-episodes`` episodes it drives itself in ``--eval-env``: a cheap
privileged teacher (it reads the exact obstacles; the clone sees only its observation) whose
action is a function of the state, so labels cost microseconds, not a plan::

    python train/bc.py --dataset '' --teacher potential-field --teacher-episodes 300 \
        --eval-env gcm_env/RandomForest-v1 --eval-env-kwargs '{start_noise: 0.1}' \
        --dagger-rounds 8 --dagger-episodes 60 --dagger-epochs 8 --out runs/bc_pf_rf

``--teacher-by-size 3:expert`` gives the fleets of some sizes another teacher: here the
planner expert drives and labels the 3-robot episodes (it plans at each reset and, with
``--dagger-replan true``, again from a state past its replan error), where the predictive field
stalls in front of trunks; ``--expert-kwargs '{clock: progress, max_plans: 12}'`` sets its
:class:`~baselines.policies.expert.ExpertConfig` (over the dataset's settings, if any).

``--teacher-shield '{mode: brake, choice: command}'`` puts the teacher behind the shield of
``gcm evaluate --shield`` (:mod:`baselines.policies.shield`): a label is the teacher's action
where the bounded-acceleration prediction keeps every hard requirement and ``lambda2_min``, else
the shield's safe replacement (``lambda2_margin: M`` in the mapping: safe also needs ``lambda2 >=
lambda2_min + M``, room for the student's errors). With a saved policy as teacher and ``--init``
the same policy, the clone learns its own shielded behaviour: the same actions wherever they are
safe, the shield's correction where they are not (``--dagger-unsafe-copies`` weights those
states).

Loss: mean squared error between the network's output and the expert's action (both in
[-1, 1]), Adam, minibatches drawn from a ``numpy.random.Generator`` seeded by ``--seed``; a
tenth of the episodes (at least one) is held out for a validation loss. Outputs under
``--out``: ``policy.pt`` (best validation loss, or the last DAgger fit; ``gcm evaluate`` reads
it), ``args.json``,
``eval.json`` (the end-of-training evaluation on :data:`~baselines.data.evaluate.VALIDATION_SEEDS`,
never the held-out evaluation seeds), ``curve.json`` and TensorBoard logs under ``tb/``.
The dataset's episode seeds must be training seeds (below ``TRAIN_SEED_LIMIT``).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

from baselines.data.evaluate import VALIDATION_SEEDS, check_training_seeds, evaluate  # noqa: E402
from baselines.policies import policy_nets as nets  # noqa: E402
from baselines.policies.graph_net import GraphPolicy  # noqa: E402
from train.common import (  # noqa: E402
    command_line,
    parse_args,
    run_seeds,
    training_seed,
    write_json,
)


@dataclass
class Args:
    dataset: str = "data/gcm/academic-v1"
    """dataset folder ROOT/ID written by gcm demos (Minari hdf5 + per_robot.npz)"""
    view: str = "central"
    """central (one network for the fleet), per_robot (one shared network per robot) or graph
    (message passing over the communication graph, any fleet size)"""
    seed: int = 1
    """seed of the network initialisation, the minibatches and the split"""
    out: str = "runs/bc"
    """output folder"""
    epochs: int = 30
    """passes over the training transitions"""
    batch_size: int = 256
    """transitions per gradient step"""
    learning_rate: float = 1e-3
    """Adam learning rate"""
    hidden: tuple[int, ...] = (256, 256)
    """hidden layer sizes"""
    embed: int = 32
    """per_robot: size of the neighbour encoding"""
    rounds: int = 2
    """graph: message-passing rounds (hops); its width is the first of --hidden"""
    fleet_sizes: str = ""
    """comma-separated fleet sizes (e.g. 3,4,6,8) of the teacher's and DAgger's episodes, in
    turn, through the env's generator_kwargs n_robots (RandomForest); '': the env's own"""
    densities: str = ""
    """comma-separated forest densities (obstacles per m^2) crossed with --fleet-sizes, through
    generator_kwargs density; '': the generator's default"""
    max_batches: int = 0
    """at most this many minibatches per epoch, drawn from a full shuffle (0: a full pass); it
    budgets the graph network's fits, whose data grow every DAgger round"""
    init: str = ""
    """a policy.pt (or its folder) whose weights start the network: the same view and
    configuration (a run continued with new data); '': a fresh initialisation"""
    dagger_max_steps: int = 0
    """time limit of the teacher's and DAgger's episodes (0: the env's own); a stalled clone
    then costs fewer labels of the same state"""
    val_fraction: float = 0.1
    """fraction of the episodes held out for the validation loss"""
    eval_env: str = ""
    """env id of the evaluations (default: the dataset's env)"""
    eval_env_kwargs: str = "{}"
    """YAML mapping of gymnasium.make arguments for the evaluations"""
    eval_episodes: int = 20
    """episodes of the final evaluation (VALIDATION_SEEDS)"""
    eval_every: int = 0
    """also evaluate every this many epochs (curve.json, TensorBoard); 0: only at the end"""
    curve_episodes: int = 5
    """episodes of each intermediate evaluation"""
    threads: int = 1
    """torch CPU threads"""
    dagger_rounds: int = 0
    """DAgger rounds after the first fit: roll the clone out, label every state it visits with
    the dataset's expert (its settings from the metadata; no replanning), refit on all data"""
    dagger_episodes: int = 20
    """clone episodes per DAgger round (training seeds)"""
    dagger_epochs: int = 10
    """epochs of each DAgger refit"""
    dagger_replan: bool = False
    """DAgger's expert replans from a state past its replan error (else it steers back)"""
    dagger_unsafe_copies: int = 0
    """DAgger keeps this many extra copies of each state where the clone's own action fails the
    shield's brake check (it would leave the fleet unable to brake safely): more weight on the
    states where its imitation errors become violations; 0: every state once"""
    teacher: str = "expert"
    """who labels the DAgger states: expert (the dataset's planner expert), a controller of
    baselines.policies.controllers (e.g. potential-field, a privileged reactive teacher), or a
    saved policy's folder (models/NAME: distillation)"""
    teacher_episodes: int = 0
    """with --dataset '': the first data are this many episodes driven by the teacher in
    --eval-env (training seeds)"""
    teacher_by_size: str = ""
    """comma-separated N:TEACHER pairs (e.g. 3:expert) that replace --teacher for the fleets of
    N robots, in the teacher's episodes and DAgger's labels; '': --teacher for every size"""
    teacher_shield: str = ""
    """the teacher behind the safety shield of gcm evaluate --shield: hold or brake (the check),
    or a YAML mapping of its mode, choice and lambda2_margin ({mode: brake, choice: command});
    each label is the teacher's action where the shield predicts it safe, else the shield's
    replacement (with a saved policy: the clone learns its own shielded behaviour); a margin
    makes the check stricter than the task's; '': the teacher alone"""
    expert_kwargs: str = "{}"
    """YAML mapping of ExpertConfig settings (e.g. {clock: progress, max_plans: 12}) over the
    expert teacher's: the dataset's, or the defaults with --dataset ''"""


# ----------------------------------------------------------------------------- data


def load_dataset(path: str, view: str) -> dict:
    """Transitions of a ``gcm demos`` dataset folder: ``obs``, ``act``, ``episode`` per row.

    central: obs (T, obs_dim), act (T, N * A) from the Minari dataset; per_robot: obs (T * N,
    D), act (T * N, A) from ``per_robot.npz``, each robot's row its own sample.
    """
    folder = Path(path)
    npz = folder / "per_robot.npz"
    if not npz.is_file():
        raise ValueError(f"{path}: no per_robot.npz (expected a dataset folder of gcm demos)")
    with np.load(npz, allow_pickle=False) as z:
        per = {k: z[k] for k in z.files}
    lengths = per["episode_lengths"].astype(np.int64)
    check_training_seeds(per["episode_seeds"], f"{path} episode_seeds")
    # the reset observation comes first in each episode: drop each episode's last observation
    ends = np.cumsum(lengths + 1)
    keep = np.ones(int(ends[-1]), dtype=bool)
    keep[ends - 1] = False
    episode = np.repeat(np.arange(len(lengths)), lengths)
    if view == "graph":  # one row per step: every robot's observation, (T, N, D)
        obs, act = per["observations"][keep].astype(np.float32), per["actions"]
        n = obs.shape[1]
        group = {"obs": obs, "act": act.astype(np.float32), "episode": episode}
        return {
            "groups": {n: group},
            "n_robots": n,
            "env_id": _dataset_env(folder),
            "expert": _dataset_expert(folder),
        }
    if view == "per_robot":
        obs, act = per["observations"][keep], per["actions"]
        n = obs.shape[1]
        return {
            "obs": obs.reshape(-1, obs.shape[-1]).astype(np.float32),
            "act": act.reshape(-1, act.shape[-1]).astype(np.float32),
            "episode": np.repeat(episode, n),
            "n_robots": n,
            "env_id": _dataset_env(folder),
            "expert": _dataset_expert(folder),
        }
    if view != "central":
        raise ValueError(f"--view must be central, per_robot or graph, got {view!r}")
    import minari

    data = minari.MinariDataset(folder / "data")
    obs, act = [], []
    for ep in data.iterate_episodes():
        obs.append(np.asarray(ep.observations)[:-1])
        act.append(np.asarray(ep.actions))
    if [len(a) for a in act] != list(lengths):
        raise ValueError(f"{path}: Minari episodes and per_robot.npz episode_lengths differ")
    return {
        "obs": np.concatenate(obs).astype(np.float32),
        "act": np.concatenate(act).astype(np.float32),
        "episode": episode,
        "n_robots": per["actions"].shape[1],
        "env_id": _dataset_env(folder),
        "expert": _dataset_expert(folder),
    }


def _dataset_expert(folder: Path) -> dict:
    """The expert settings the dataset was recorded with (its metadata), or ``{}``."""
    meta = json.loads((folder / "data" / "metadata.json").read_text())
    return dict(meta.get("gcm_env", {}).get("expert", {}))


def make_teacher(teacher: str, expert: dict, shield: str | dict | None = None):
    """The labeller: the planner expert with the dataset's settings, a named controller, or a
    saved policy (a folder or ``policy.pt`` of ``models/``: distillation into another network,
    e.g. a smaller one that acts faster); behind :func:`~baselines.policies.shield.shielded`'s
    ``shield`` (None: none)."""
    from baselines.data.evaluate import make_policy
    from baselines.policies.controllers import CONTROLLERS
    from baselines.policies.shield import shielded

    if teacher == "expert":
        from baselines.policies.expert import ExpertConfig, ExpertPolicy

        return shielded(ExpertPolicy(ExpertConfig.from_dict(expert)), shield)
    if teacher in CONTROLLERS or Path(teacher).exists():
        return shielded(make_policy(teacher), shield)  # gcm evaluate's resolution of a spec
    known = ["expert", *sorted(CONTROLLERS)]
    raise ValueError(
        f"--teacher must be one of {known} or a saved policy's folder or file, got {teacher!r}"
    )


def teacher_shield(text: str) -> str | dict | None:
    """``--teacher-shield``'s setting for :func:`make_teacher`: None for ``''``, else the check's
    name or a mapping of mode, choice and lambda2_margin; one clear error naming the flag
    otherwise."""
    value = yaml.safe_load(text) if text.strip() else None
    if value is not None and not isinstance(value, str | dict):
        raise ValueError(f"--teacher-shield must be hold, brake or a YAML mapping, got {text!r}")
    if value is not None:
        from baselines.policies.shield import shielded

        try:  # the shield's own checks of mode and choice, on a stand-in policy
            shielded(object(), value)
        except ValueError as e:
            raise ValueError(f"--teacher-shield {text!r}: {e}") from None
    return value


def teachers_by_size(teacher: str, by_size: str) -> dict[int | None, str]:
    """``{None: --teacher, N: teacher of the fleets of N robots}`` from ``--teacher-by-size``
    (``"3:expert,4:predictive-field"``); one clear error naming the flag and pair otherwise."""
    out: dict[int | None, str] = {None: teacher}
    for pair in filter(None, (p.strip() for p in by_size.split(","))):
        n, sep, name = pair.partition(":")
        if not sep or not n.strip().isdigit() or int(n) < 2 or not name.strip():
            raise ValueError(f"--teacher-by-size must be N:TEACHER pairs (N >= 2), got {pair!r}")
        out[int(n)] = name.strip()
    return out


def expert_settings(expert: dict, expert_kwargs: str) -> dict:
    """The expert teacher's settings: ``expert`` (the dataset's) with ``--expert-kwargs`` over
    them, checked by :class:`~baselines.policies.expert.ExpertConfig` (naming a bad key)."""
    from baselines.policies.expert import ExpertConfig

    extra = yaml.safe_load(expert_kwargs) or {}
    if not isinstance(extra, dict):
        raise ValueError(f"--expert-kwargs must be a YAML mapping, got {expert_kwargs!r}")
    ExpertConfig.from_dict(expert).with_overrides(extra)  # raises on an unknown key or type
    return {**expert, **extra}


def episode_settings(env_kwargs: dict, fleet_sizes: str, densities: str) -> list[dict]:
    """The env kwargs of each episode in turn: ``env_kwargs`` with every (fleet size, density)
    of ``--fleet-sizes`` x ``--densities`` in ``generator_kwargs`` (one entry when both are
    empty)."""
    sizes = _parse_list(fleet_sizes, int, "--fleet-sizes", lambda v: v >= 2, "integers >= 2")
    dens = _parse_list(densities, float, "--densities", lambda v: v >= 0, "numbers >= 0")
    if not sizes and not dens:
        return [dict(env_kwargs)]
    base = dict(env_kwargs.get("generator_kwargs") or {})
    settings = []
    for n in sizes or [None]:
        for d in dens or [None]:
            gen = {
                **base,
                **({"n_robots": n} if n else {}),
                **({"density": d} if d is not None else {}),
            }
            settings.append({**env_kwargs, "generator_kwargs": gen})
    return settings


def _parse_list(text: str, kind: type, flag: str, ok, what: str) -> list:
    """``"3,4,6"`` -> ``[3, 4, 6]``; one clear error naming the flag and value otherwise."""
    if not text.strip():
        return []
    try:
        values = [kind(v) for v in text.split(",")]
    except ValueError:
        values = []
    if not values or not all(np.isfinite(v) and ok(v) for v in values):
        raise ValueError(f"{flag} must be comma-separated {what}, got {text!r}")
    return values


def dagger_data(
    net,
    view: str,
    env_id: str,
    env_kwargs: dict | list[dict],
    expert: dict,
    seeds,
    replan: bool = False,
    teacher: str = "expert",
    max_steps: int = 0,
    unsafe_copies: int = 0,
    by_size: dict[int, str] | None = None,
    shield: str | dict | None = None,
) -> tuple:
    """DAgger's new data: the states the clone visits, labelled with the teacher's actions.

    The clone acts (or, with ``net=None``, the teacher itself: plain demonstrations); the
    teacher (:func:`make_teacher`, reset on each episode like the demonstrations) labels every
    state, the expert with ``act(obs, replan)``. ``env_kwargs`` may be a list (see
    :func:`episode_settings`): episode ``e`` runs with entry ``e % len``, so one call mixes
    fleet sizes and maps; ``max_steps > 0`` caps each episode; ``unsafe_copies > 0`` adds that
    many copies of each state where the clone's action fails the brake check of
    :class:`~baselines.policies.controllers.SafetyFilter`; ``by_size[N]`` names the teacher of
    the fleets of N robots in place of ``teacher`` (:func:`teachers_by_size`); every teacher is
    behind ``shield`` (:func:`teacher_shield`; None: none; a shielded expert does not replan).
    Returns ``(groups, stats, episodes)``: ``groups[N] = (x, y)``, float32 tensors in the view's
    layout for the fleets of N robots (central (T, obs_dim); per_robot (T * N, D); graph (T, N,
    D)), the success and step count, and ``{"lengths": each episode's steps, "n_robots": each
    episode's N}``.
    """
    import gymnasium as gym
    import torch

    import gcm_env  # noqa: F401 - registers the ids
    from baselines.policies.controllers import SafetyFilter
    from gcm_env.connectivity import GCMModel

    by_size = {n: t for n, t in (by_size or {}).items() if n is not None}
    labellers = {name: make_teacher(name, expert, shield) for name in {teacher, *by_size.values()}}
    check = SafetyFilter(mode="brake") if net is not None and unsafe_copies > 0 else None
    settings = env_kwargs if isinstance(env_kwargs, list) else [env_kwargs]
    cap = {"max_episode_steps": int(max_steps)} if max_steps > 0 else {}
    envs = [gym.make(env_id, **{**kw, **cap}) for kw in settings]
    rows: dict[int, tuple[list, list]] = {}
    wins, lengths, sizes, unsafe = [], [], [], 0
    if net is not None:
        net.eval()
    for e, seed in enumerate(seeds):
        env = envs[e % len(envs)]
        obs, _ = env.reset(seed=int(seed))
        sim = env.unwrapped.sim
        n = sim.n_robots
        name = by_size.get(n, teacher)
        labeller = labellers[name]
        labeller.reset(env, int(seed))
        if check is not None:
            check.reset(sim, GCMModel.from_scenario(sim.scenario), int(seed))
        xs, ys = rows.setdefault(n, ([], []))
        done, info, t = False, {}, 0
        while not done:
            if name == "expert" and shield is None:
                label = labeller.act(obs, replan=replan)
            else:
                label = labeller.act(obs)
            x = obs
            if view != "central":
                x = sim.task.observe_agents(sim.state, sim.track.connected)
            x = np.asarray(x, dtype=np.float32)
            if net is None:
                a = label
            else:
                with torch.no_grad():
                    xt = torch.from_numpy(x)
                    a = (net(xt[None])[0] if view == "central" else net(xt)).numpy()
            copies = 1
            if check is not None:
                if not check.is_safe(check.command(a)):
                    copies += unsafe_copies
                    unsafe += 1
            for _ in range(copies):
                xs.append(x if view != "per_robot" else x.reshape(n, -1))
                ys.append(label if view == "central" else np.asarray(label).reshape(n, -1))
            obs, _, terminated, truncated, info = env.step(np.asarray(a).reshape(-1))
            done = terminated or truncated
            t += 1
        wins.append(bool(info.get("is_success")))
        lengths.append(t)
        sizes.append(n)
    for env in envs:
        env.close()
    stack = np.concatenate if view == "per_robot" else np.stack
    groups = {
        n: (
            torch.from_numpy(stack(xs).astype(np.float32)),
            torch.from_numpy(stack(ys).astype(np.float32)),
        )
        for n, (xs, ys) in rows.items()
    }
    who = "clone" if net is not None else "teacher"
    stats = {f"{who}_success": sum(wins) / len(seeds), f"{who}_steps": sum(lengths)}
    if check is not None:
        stats["clone_unsafe_states"] = unsafe
    if len(set(sizes)) > 1:  # and per fleet size
        for n in sorted(set(sizes)):
            won = [w for w, m in zip(wins, sizes, strict=True) if m == n]
            stats[f"{who}_success_n{n}"] = sum(won) / len(won)
    return groups, stats, {"lengths": lengths, "n_robots": sizes}


def teacher_dataset(args: Args, env_id: str, env_kwargs: dict) -> dict:
    """``--dataset ''``: the first data, ``--teacher-episodes`` episodes the teacher drives
    (training seeds), in :func:`load_dataset`'s layout (``groups`` by fleet size for the graph
    view or several fleet sizes)."""
    if args.teacher == "expert" or args.teacher_episodes < 1 or not env_id:
        raise ValueError(
            "--dataset '' needs --teacher CONTROLLER (or a saved policy), --teacher-episodes >= 1 "
            "and --eval-env"
        )
    if args.teacher_episodes > 1000:  # DAgger round r uses the run's seeds 1000 r + e
        raise ValueError("--teacher-episodes must be at most 1000 (their seeds precede DAgger's)")
    seeds = [training_seed(args.seed, e) for e in range(args.teacher_episodes)]
    settings = episode_settings(env_kwargs, args.fleet_sizes, args.densities)
    expert = expert_settings({}, args.expert_kwargs)
    groups, stats, episodes = dagger_data(
        None, args.view, env_id, settings, expert, seeds, True, args.teacher,
        args.dagger_max_steps, by_size=teachers_by_size(args.teacher, args.teacher_by_size),
        shield=teacher_shield(args.teacher_shield),
    )  # fmt: skip
    out = {
        "groups": {
            n: {
                "obs": x.numpy(),
                "act": y.numpy(),
                "episode": _episode_rows(args.view, n, episodes),
            }
            for n, (x, y) in groups.items()
        },
        "env_id": env_id,
        "expert": expert,
        "teacher_success": stats["teacher_success"],
    }
    return _flatten_single(out, args.view)


def _episode_rows(view: str, n: int, episodes: dict) -> np.ndarray:
    """The episode index of each row of fleet size ``n`` (per_robot: one row per robot)."""
    index = [
        np.full(t * (n if view == "per_robot" else 1), e)
        for e, (t, m) in enumerate(zip(episodes["lengths"], episodes["n_robots"], strict=True))
        if m == n
    ]
    return np.concatenate(index).astype(np.int64)


def _flatten_single(data: dict, view: str) -> dict:
    """One fleet size and a central or per_robot view: the flat ``obs``/``act``/``episode``
    layout of :func:`load_dataset` (``n_robots`` always set)."""
    groups = data["groups"]
    data["n_robots"] = max(groups)
    if len(groups) > 1 or view == "graph":
        return data
    (group,) = groups.values()
    del data["groups"]
    return {**group, **data}


def _dataset_env(folder: Path) -> str:
    """The env id the dataset was recorded in (its Minari metadata)."""
    meta = json.loads((folder / "data" / "metadata.json").read_text())
    if "gcm_env" in meta and "env_id" in meta["gcm_env"]:
        return meta["gcm_env"]["env_id"]
    spec = meta.get("env_spec")
    return json.loads(spec)["id"] if isinstance(spec, str) else ""


def warm_start(net, init: str, task_config: dict | None = None) -> None:
    """Load the weights of policy file ``init`` (or ``init/policy.pt``) into ``net``, which
    must be the same network with the same configuration (``ValueError`` naming the file).

    One exception: a :class:`GraphPolicy` may have more own features than the file's, when this
    run's ``task_config`` adds observation options (``TaskConfig.near_goal_range``,
    ``cost_feature``, ``gradient_feature``) whose features come after all of the file's. The
    encoder's weights on the new inputs start at zero, so the warm-started net acts exactly as
    the file's policy until training gives them weight.
    """
    import torch

    from baselines.policies.policy_nets import load_policy_file
    from gcm_env.task import optional_own_features

    path = Path(init)
    path = path / "policy.pt" if path.is_dir() else path
    other, meta = load_policy_file(path)
    mine, theirs = getattr(net, "config", None), getattr(other, "config", None)
    state = other.state_dict()
    old = optional_own_features((meta.get("env_kwargs") or {}).get("task_config"))
    new = optional_own_features(task_config)
    widen = (
        isinstance(net, GraphPolicy)
        and type(other) is GraphPolicy
        and {**theirs, "own_dim": mine["own_dim"]} == mine
        and new[: len(old)] == old
        and theirs["own_dim"] + sum(k for _, k in new[len(old) :]) == mine["own_dim"]
    )
    if widen:
        w = state["encoder.0.weight"]
        extra = torch.zeros(w.shape[0], mine["own_dim"] - theirs["own_dim"], dtype=w.dtype)
        state["encoder.0.weight"] = torch.cat([w, extra], dim=1)
        print(f"--init {path}: {extra.shape[1]} new own features start with zero weights")
    elif type(other) is not type(net) or theirs != mine:
        raise ValueError(
            f"--init {path}: a {type(other).__name__} {theirs or ''}, this run "
            f"builds a {type(net).__name__} {mine or ''}"
        )
    net.load_state_dict(state)


def make_net(args: Args, obs_dim: int, act_dim: int, n_robots: int):
    """The view's network for observations of ``obs_dim`` and actions of ``act_dim`` (per
    robot, for the per_robot and graph views, in fleets of ``n_robots``)."""
    if args.view == "central":
        return nets.CentralMLP(obs_dim, act_dim, args.hidden)
    own = obs_dim - nets.NEIGHBOUR_SLOT * (n_robots - 1)
    if args.view == "graph":
        return GraphPolicy(own, act_dim, (args.hidden[0],), args.rounds)
    if args.view != "per_robot":
        raise ValueError(f"--view must be central, per_robot or graph, got {args.view!r}")
    return nets.PerRobotNet(own, act_dim, args.hidden, args.embed)


# ----------------------------------------------------------------------------- training


def train_one(args: Args) -> dict:
    """One BC run; returns the summary it writes to ``eval.json``."""
    import torch
    from torch.utils.tensorboard import SummaryWriter

    if args.dagger_unsafe_copies < 0:
        raise ValueError(f"--dagger-unsafe-copies must be >= 0, got {args.dagger_unsafe_copies}")
    by_size = teachers_by_size(args.teacher, args.teacher_by_size)
    shield = teacher_shield(args.teacher_shield)
    if shield is not None and args.dagger_replan:
        raise ValueError("--dagger-replan needs the expert alone, not behind --teacher-shield")

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "args.json", {**asdict(args), "command": command_line()})

    # 1. data (the dataset, or the teacher's own episodes), split by episode
    eval_kwargs = yaml.safe_load(args.eval_env_kwargs) or {}
    if not isinstance(eval_kwargs, dict):
        raise ValueError(f"--eval-env-kwargs must be a YAML mapping, got {args.eval_env_kwargs!r}")
    if args.dataset:
        data = load_dataset(args.dataset, args.view)
        data["expert"] = expert_settings(data["expert"], args.expert_kwargs)
    else:
        data = teacher_dataset(args, args.eval_env, eval_kwargs)
    groups = data.get("groups") or {data["n_robots"]: data}  # fleet size -> rows
    n_eps = max(int(g["episode"].max()) for g in groups.values()) + 1
    n_val = max(1, round(args.val_fraction * n_eps)) if n_eps > 1 else 0
    val_eps = rng.choice(n_eps, n_val, replace=False)
    train, val = {}, {}  # fleet size -> (x, y) tensors
    for n, g in groups.items():
        is_val = np.isin(g["episode"], val_eps)
        train[n] = (torch.from_numpy(g["obs"][~is_val]), torch.from_numpy(g["act"][~is_val]))
        val[n] = (torch.from_numpy(g["obs"][is_val]), torch.from_numpy(g["act"][is_val]))
    eval_env = args.eval_env or data["env_id"]
    settings = episode_settings(eval_kwargs, args.fleet_sizes, args.densities)

    # 2. network and optimiser
    n0 = min(train)
    net = make_net(args, train[n0][0].shape[-1], train[n0][1].shape[-1], n0)
    if args.init:
        warm_start(net, args.init, eval_kwargs.get("task_config"))
    opt = torch.optim.Adam(net.parameters(), lr=args.learning_rate)
    meta = {
        "view": args.view,
        "method": f"bc-{args.view}",
        "env_id": eval_env,
        "env_kwargs": eval_kwargs,
        "dataset": args.dataset or f"{args.teacher} x {args.teacher_episodes} episodes",
        "seed": args.seed,
        "command": command_line(),
    }
    if args.fleet_sizes or args.densities:
        meta["trained_on"] = {"fleet_sizes": args.fleet_sizes, "densities": args.densities}
    writer = SummaryWriter(str(out / "tb"))
    curve: list[dict] = []
    best = float("inf")
    t0 = time.perf_counter()
    total_epochs = args.epochs + args.dagger_rounds * args.dagger_epochs
    progress = _bar(total_epochs, f"bc {args.view} seed {args.seed}")

    def batches() -> list[tuple[int, torch.Tensor]]:
        """One epoch's minibatches (fleet size, row indices); several fleet sizes: each size's
        rows shuffled and cut, then the batches of every size in a shuffled order."""
        out = []
        for n, (x, _) in train.items():
            if not len(x):  # a fleet size seen only in validation episodes so far
                continue
            order = torch.from_numpy(rng.permutation(len(x)))
            steps = max(1, len(x) // args.batch_size)
            out += [
                (n, order[k * args.batch_size : (k + 1) * args.batch_size]) for k in range(steps)
            ]
        if len(train) > 1:
            out = [out[k] for k in rng.permutation(len(out))]
        return out[: args.max_batches] if args.max_batches > 0 else out

    def val_loss(fallback: float) -> float:
        """Mean squared error over every validation row (all fleet sizes)."""
        err, count = 0.0, 0
        with torch.no_grad():
            for x, y in val.values():
                for k in range(0, len(x), 4096):  # chunks: the graph net's messages are large
                    err += float(torch.sum((net(x[k : k + 4096]) - y[k : k + 4096]) ** 2))
                count += y.numel()
        return err / count if count else fallback

    def fit(epochs: int, first_epoch: int, keep_best: bool) -> None:
        """Epochs of minibatch regression; saves the best validation loss (or the last)."""
        nonlocal best
        for epoch in range(first_epoch, first_epoch + epochs):
            net.train()
            total, plan = 0.0, batches()
            for n, idx in plan:
                x, y = train[n]
                pred = net.raw(x[idx])
                loss = torch.mean((pred - y[idx]) ** 2)
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += loss.item()
            net.eval()
            val = val_loss(total)
            mean_loss = total / max(1, len(plan))
            writer.add_scalar("loss/train", mean_loss, epoch)
            writer.add_scalar("loss/val", val, epoch)
            if val < best or not keep_best:
                best = min(best, val)
                nets.save_policy_file(out / "policy.pt", net, {**meta, "epoch": epoch})
            point = {"epoch": epoch, "train_loss": mean_loss, "val_loss": val}
            point["train_s"] = time.perf_counter() - t0
            point["samples"] = sum(len(x) for x, _ in train.values())
            if args.eval_every and epoch % args.eval_every == 0 and epoch < total_epochs:
                seeds = VALIDATION_SEEDS[: args.curve_episodes]
                s = evaluate(str(out / "policy.pt"), eval_env, seeds, eval_kwargs)["summary"]
                point["success_rate"] = s["success_rate"]
                writer.add_scalar("eval/success_rate", s["success_rate"], epoch)
            curve.append(point)
            progress(epoch, val)

    # 3. epochs of minibatch regression, then DAgger rounds (the last fit is kept)
    fit(args.epochs, 1, keep_best=args.dagger_rounds == 0)
    dagger = []
    for r in range(args.dagger_rounds):
        seeds = [training_seed(args.seed, 1000 * (r + 1) + e) for e in range(args.dagger_episodes)]
        new, stats, _ = dagger_data(
            net,
            args.view,
            eval_env,
            settings,
            data["expert"],
            seeds,
            args.dagger_replan,
            args.teacher,
            args.dagger_max_steps,
            args.dagger_unsafe_copies,
            by_size,
            shield,
        )
        for n, (x_new, y_new) in new.items():
            x, y = train.get(n, (x_new[:0], y_new[:0]))
            train[n] = (torch.cat([x, x_new]), torch.cat([y, y_new]))
            val.setdefault(n, (x_new[:0], y_new[:0]))
        samples = sum(len(x) for x, _ in train.values())
        dagger.append({"round": r + 1, **stats, "samples": samples})
        writer.add_scalar("dagger/clone_success", stats["clone_success"], r + 1)
        first = args.epochs + r * args.dagger_epochs + 1
        fit(args.dagger_epochs, first, keep_best=False)
    train_s = time.perf_counter() - t0

    # 4. final evaluation of the saved (best validation) policy
    result = evaluate(
        str(out / "policy.pt"), eval_env, VALIDATION_SEEDS[: args.eval_episodes], eval_kwargs
    )
    by_size = {}  # several fleet sizes: each one's success on the same validation seeds
    sizes = sorted({kw["generator_kwargs"]["n_robots"] for kw in settings if len(settings) > 1
                    and "n_robots" in kw.get("generator_kwargs", {})})  # fmt: skip
    for n in sizes:
        kw = {**eval_kwargs, "generator_kwargs": {**(eval_kwargs.get("generator_kwargs") or {}),
                                                  "n_robots": n}}  # fmt: skip
        seeds = VALIDATION_SEEDS[: args.eval_episodes]
        by_size[n] = evaluate(str(out / "policy.pt"), eval_env, seeds, kw)["summary"]
    summary = {
        **result["summary"],
        "method": meta["method"],
        "seed": args.seed,
        "train_s": train_s,
        "epochs": total_epochs,
        "dagger": dagger,
        "teacher": args.teacher,
        **({"teacher_by_size": args.teacher_by_size} if args.teacher_by_size else {}),
        **({"teacher_shield": shield} if shield is not None else {}),
        "teacher_success": data.get("teacher_success"),
        "samples": sum(len(x) for x, _ in train.values()),
        "best_val_loss": best,
        "eval_env": eval_env,
    }
    if by_size:
        summary["by_fleet_size"] = {
            str(n): {k: v[k] for k in ("success_rate", "violation_rate") if k in v}
            for n, v in by_size.items()
        }
    writer.add_scalar("eval/success_rate", summary["success_rate"], total_epochs)
    writer.close()
    curve[-1]["success_rate"] = summary["success_rate"]
    write_json(out / "curve.json", curve)
    write_json(out / "eval.json", {"summary": summary, "episodes": result["episodes"]})
    return summary


def _bar(total: int, desc: str):
    """A tqdm bar on a terminal (epoch, validation loss); silent otherwise."""
    if not sys.stderr.isatty():
        return lambda epoch, val: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="epoch")

    def update(epoch: int, val: float) -> None:
        bar.update(1)
        bar.set_postfix(val_loss=f"{val:.4f}")
        if epoch == total:
            bar.close()

    return update


def main(argv: list[str] | None = None) -> None:
    args, runner = parse_args(Args, __doc__.split("\n\n")[0], argv)
    for summary in run_seeds(train_one, args, runner):
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
