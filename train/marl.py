"""Multi-agent RL on the GCM tasks through BenchMARL's experiment API, in one file.

Every robot is an agent of the group ``"agents"`` (:mod:`gcm_env.benchmarl`); the algorithms
are BenchMARL's own (MAPPO, IPPO, MASAC, ...), unchanged, with its MLP or GNN models.

    python train/marl.py --algorithm mappo --task open --frames 3000000 --out runs/mappo_open
    python train/marl.py --algorithm ippo --tasks open corridor --seeds 0 1 2 --workers 2
    gcm evaluate runs/mappo_open --env gcm_env/Open-v1 --seeds 2000000-2000049

``--curriculum-fraction F`` (tasks whose config has a start ``curriculum``, such as
``academic``) raises the start curriculum's difficulty linearly from 0 to 1 over the first F of
the frames; evaluation always runs without it, from the scenario's start (the real task: a
curriculum at difficulty 1 still draws starts anywhere along the path, which overstated the
curve's success). Each of BenchMARL's
evaluations (every ``--eval-every`` frames, ``--eval-episodes`` episodes) adds a point to the
learning curve (``success_rate``, mean ``return``, ``violations``: the steps with
``info["cost"] = 1``, i.e. ``lambda2 < lambda2_min``, per episode), as ``train/plot_curves.py``
reads it.
Outputs under ``--out`` (``OUT/TASK/seed_S`` for several runs): ``policy.pt`` (the
deterministic actor, :class:`~baselines.policies.policy_nets.TanhMLP`, for ``gcm evaluate``;
MLP actors with shared parameters only), ``curve.json``, ``args.json`` and BenchMARL's own
folder (CSV logs, checkpoints).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

from benchmarl.experiment.callback import Callback  # noqa: E402

from train.common import command_line, json_object, write_json  # noqa: E402


@dataclass(frozen=True)
class Args:
    algorithm: str = "mappo"
    """BenchMARL algorithm: mappo, ippo, masac, isac, maddpg, iddpg, mappo..."""
    task: str = "open"
    """GcmTask member, lower case: open, corridor, wall_gap, academic, forest, randomforest..."""
    model: str = "mlp"
    """actor and critic model: mlp or gnn"""
    seed: int = 0
    """seed of the experiment (torch, the env's resets)"""
    frames: int = 1_000_000
    """env steps (frames) to train on, over all fleets"""
    frames_per_batch: int = 6000
    """frames collected per iteration (on-policy) or per collection (off-policy)"""
    n_envs: int = 30
    """fleets stepped together in the collector's batch"""
    minibatch: int = 400
    """on-policy minibatch size"""
    epochs: int = 45
    """on-policy minibatch iterations per batch (BenchMARL's on_policy_n_minibatch_iters)"""
    lr: float = 5e-5
    """learning rate"""
    gamma: float = 0.99
    """discount factor (BenchMARL's default 0.99, under which a fast split fleet outscores the
    expert's connected Academic episodes; MAPPO solves Academic at 0.999: docs/rl.md)"""
    gae_lambda: float = 0.0
    """GAE's lambda of the on-policy algorithms (0: the algorithm's YAML, 0.9 for MAPPO)"""
    entropy_coef: float = -1.0
    """entropy bonus of the on-policy algorithms' loss (negative: the algorithm's YAML, 0 for
    MAPPO and IPPO)"""
    optimizer_steps: int = 1000
    """off-policy gradient steps per collected batch (BenchMARL's off_policy_n_optimizer_steps)"""
    max_steps: int = 0
    """episode time limit (0: the task's config)"""
    curriculum_fraction: float = 0.5
    """fraction of the frames over which the start curriculum reaches difficulty 1"""
    eval_every: int = 120_000
    """frames between evaluations (BenchMARL's evaluation_interval)"""
    eval_episodes: int = 10
    """episodes per evaluation"""
    env_kwargs: str = ""
    """JSON object merged into the task's env kwargs, e.g. '{"task_config":
    {"terminate_on_low_lambda2": true}}' (training and BenchMARL's evaluations; gcm evaluate
    runs the registered task)"""
    init: str = ""
    """a BenchMARL checkpoint (checkpoints/checkpoint_F.pt of an earlier run, same algorithm,
    task and model) whose actor and critic start this run; frames, curriculum and optimiser
    start afresh"""
    export: str = "best"
    """which actor policy.pt holds: best (the evaluation with the highest success rate, then
    return, as SB3's EvalCallback keeps best_model) or last (the end of training)"""
    checkpoint_every: int = 0
    """frames between BenchMARL checkpoints (a multiple of --frames-per-batch; 0: at the end
    only; BenchMARL keeps its last keep_checkpoints_num)"""
    out: str = "runs/marl"
    """output folder"""


# -------------------------------------------------------------------- the experiment


def _gcm_base(env: Any) -> Any:
    """The :class:`~gcm_env.torchrl_adapter.GcmTorchEnv` under TorchRL's wrappers, or None."""
    from torchrl.envs.batched_envs import BatchedEnvBase

    from gcm_env.torchrl_adapter import GcmTorchEnv

    seen = 0
    while env is not None and not isinstance(env, GcmTorchEnv) and seen < 8:
        if isinstance(env, BatchedEnvBase):  # SerialEnv (the PettingZoo path): no GcmTorchEnv
            return None  # below, and its __getattr__ would ask every sub-env, recursively
        env = getattr(env, "base_env", None)
        seen += 1
    return env if isinstance(env, GcmTorchEnv) else None


def _drop_curriculum(env: Any) -> None:
    """Episodes of ``env`` start at the scenario's start (its curriculum removed)."""
    base = _gcm_base(env)
    if base is not None:
        base.fleets.drop_curriculum()


def _set_difficulty(env: Any, difficulty: float) -> None:
    base = _gcm_base(env)
    if base is not None and base.fleets.curriculum is not None:
        base.fleets.set_curriculum_difficulty(difficulty)


def _episode_stats(rollouts: list) -> dict[str, float]:
    """Success rate, mean return and mean violations of BenchMARL's evaluation rollouts (one
    episode each)."""
    import torch

    success, returns, violations = [], [], []
    for r in rollouts:
        nxt = r.get("next")
        success.append(float(nxt.get(("agents", "info", "is_success"))[..., 0, 0].max()))
        returns.append(float(nxt.get(("agents", "reward"))[..., 0, 0].sum()))
        violations.append(float(nxt.get(("agents", "info", "cost"))[..., 0, 0].sum()))
    t = torch.tensor
    return {
        "success_rate": float(t(success).mean()),
        "return": float(t(returns).mean()),
        "violations": float(t(violations).mean()),
        "episodes": len(rollouts),
    }


def _rank(point: dict) -> tuple[float, float]:
    """How evaluations compare for ``--export best``: success first, then return."""
    return (point["success_rate"], point["return"])


class GcmCallback(Callback):
    """Start curriculum on the collector's env, none on the evaluation env (the real task),
    and the learning curve (``curve.json``). Top level: BenchMARL pickles its callbacks."""

    def __init__(self, args: Args, curve: list[dict]) -> None:
        super().__init__()
        self.args, self.curve, self.start = args, curve, time.time()
        self.best: tuple[dict, dict] | None = None  # (curve point, policy state) of the best

    def on_setup(self) -> None:
        _drop_curriculum(self.experiment.test_env)
        self._difficulty(0)

    def _difficulty(self, frames: int) -> float:
        span = max(1.0, self.args.curriculum_fraction * self.args.frames)
        d = min(1.0, frames / span)
        _set_difficulty(getattr(self.experiment.collector, "env", None), d)
        return d

    def on_batch_collected(self, batch) -> None:
        self._difficulty(self.experiment.total_frames)

    def on_evaluation_end(self, rollouts: list) -> None:
        point = {"env_steps": int(self.experiment.total_frames), **_episode_stats(rollouts)}
        point["wall_s"] = round(time.time() - self.start, 1)
        self.curve.append(point)
        if self.best is None or _rank(point) > _rank(self.best[0]):
            self.best = (point, copy.deepcopy(self.experiment.policy.state_dict()))
        write_json(Path(self.args.out) / "curve.json", self.curve)  # as train/ppo.py's
        print(f"eval at {point['env_steps']} frames: {point}", flush=True)


def build_experiment(args: Args, curve: list[dict] | None = None):
    """The BenchMARL ``Experiment`` of ``args`` (not yet run)."""
    import benchmarl.algorithms as algorithms
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import GnnConfig, MlpConfig

    from gcm_env.benchmarl import GcmTask

    name = args.algorithm.lower()
    configs = {k.lower().removesuffix("config"): v for k, v in vars(algorithms).items()}
    if name not in configs or not isinstance(configs[name], type):
        known = sorted(k for k, v in configs.items() if isinstance(v, type) and k.isalpha())
        raise ValueError(f"--algorithm: unknown {args.algorithm!r}; known: {known}")
    try:
        task = GcmTask[args.task.upper()].get_from_yaml()
    except KeyError:
        known = [t.name.lower() for t in GcmTask]
        raise ValueError(f"--task: unknown {args.task!r}; known: {known}") from None
    if args.max_steps:
        task.config["max_steps"] = int(args.max_steps)
    if args.env_kwargs:
        extra = json_object(args.env_kwargs, "--env-kwargs")
        task.config["env_kwargs"] = {**task.config.get("env_kwargs", {}), **extra}
    models = {"mlp": MlpConfig, "gnn": GnnConfig}
    if args.model not in models:
        raise ValueError(f"--model: must be mlp or gnn, got {args.model!r}")
    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = int(args.frames)
    cfg.lr = float(args.lr)
    if not 0.0 < args.gamma <= 1.0:
        raise ValueError(f"--gamma: must be in (0, 1], got {args.gamma!r}")
    cfg.gamma = float(args.gamma)
    cfg.on_policy_collected_frames_per_batch = cfg.off_policy_collected_frames_per_batch = int(
        args.frames_per_batch
    )
    cfg.on_policy_n_envs_per_worker = cfg.off_policy_n_envs_per_worker = int(args.n_envs)
    cfg.on_policy_minibatch_size = int(args.minibatch)
    cfg.on_policy_n_minibatch_iters = int(args.epochs)
    cfg.off_policy_n_optimizer_steps = int(args.optimizer_steps)
    cfg.evaluation_interval = int(args.eval_every)
    cfg.evaluation_episodes = int(args.eval_episodes)
    cfg.render = False
    cfg.loggers = ["csv"]
    cfg.create_json = True
    cfg.checkpoint_at_end = True
    cfg.checkpoint_interval = int(args.checkpoint_every)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    cfg.save_folder = str(Path(args.out))
    model = models[args.model]
    if args.model == "gnn":
        import torch_geometric  # noqa: F401 - BenchMARL's GNN needs it; fail with its name

        actor = model.get_from_yaml()
        critic = MlpConfig.get_from_yaml()  # MAPPO's critic reads the flat state
    else:
        actor = critic = model.get_from_yaml()
    algorithm = configs[name].get_from_yaml()
    if args.gae_lambda:
        if not hasattr(algorithm, "lmbda"):
            raise ValueError(f"--gae-lambda: {args.algorithm} has no GAE (an off-policy algorithm)")
        if not 0.0 < args.gae_lambda <= 1.0:
            raise ValueError(f"--gae-lambda: must be in (0, 1], got {args.gae_lambda!r}")
        algorithm.lmbda = float(args.gae_lambda)
    if not math.isfinite(args.entropy_coef):  # checked first: NaN is not negative either
        raise ValueError(f"--entropy-coef: must be finite, got {args.entropy_coef!r}")
    if args.entropy_coef >= 0:
        if not hasattr(algorithm, "entropy_coef"):
            raise ValueError(f"--entropy-coef: {args.algorithm} has no entropy bonus to set")
        algorithm.entropy_coef = float(args.entropy_coef)
    return Experiment(
        task=task,
        algorithm_config=algorithm,
        model_config=actor,
        critic_model_config=critic,
        seed=int(args.seed),
        config=cfg,
        callbacks=[GcmCallback(args, [] if curve is None else curve)],
    )


def load_networks(experiment: Any, checkpoint: str) -> None:
    """Start ``experiment``'s actor and critic from a BenchMARL checkpoint's (the losses hold
    both; BenchMARL's own restore does the same, plus frames, buffers and the collector)."""
    import torch

    path = Path(checkpoint)
    if not path.is_file():
        raise FileNotFoundError(f"--init: no checkpoint file {path}")
    state = torch.load(path, map_location="cpu", weights_only=False)
    for group, loss in experiment.losses.items():
        key = f"loss_{group}"
        if key not in state:
            raise ValueError(f"--init: {path} has no {key!r} (keys: {sorted(state)})")
        try:
            loss.load_state_dict(state[key])
        except RuntimeError as e:
            raise ValueError(f"--init: {path} does not fit this experiment: {e}") from None


# -------------------------------------------------------------------- the export

# BenchMARL's algorithms whose actor is an MLP with a TanhNormal head (loc, then scale): the
# deterministic action is the squashed loc, which export_actor copies. MADDPG's and IDDPG's
# actors (a TanhDelta head) and GNN actors are not exported.
TANH_NORMAL_ACTORS = ("mappo", "ippo", "masac", "isac")


def export_actor(experiment: Any) -> Any:
    """The deterministic actor of a BenchMARL experiment with a shared MLP actor and a
    TanhNormal head, as a :class:`~baselines.policies.policy_nets.TanhMLP` (checked to give
    the same actions as BenchMARL's policy on random observations)."""
    import torch
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from baselines.policies.policy_nets import TanhMLP

    state = experiment.policy.state_dict()
    prefix = next(k for k in state if k.endswith("mlp.params.0.weight"))[: -len("0.weight")]
    rest = [k[len(prefix) :] for k in state if k.startswith(prefix)]
    layers = sorted({int(r.split(".")[0]) for r in rest if r[:1].isdigit()})
    weights = [state[f"{prefix}{i}.weight"] for i in layers]
    biases = [state[f"{prefix}{i}.bias"] for i in layers]
    weights = [w[0] if w.ndim == 3 else w for w in weights]  # shared: one copy
    biases = [b[0] if b.ndim == 2 else b for b in biases]
    obs_dim = weights[0].shape[1]
    act_dim = weights[-1].shape[0] // 2  # NormalParamExtractor: loc rows, then scale rows
    net = TanhMLP(obs_dim, act_dim, tuple(int(w.shape[0]) for w in weights[:-1]))
    linears = [m for m in net.body if isinstance(m, torch.nn.Linear)] + [net.head]
    with torch.no_grad():
        for lin, w, b in zip(linears[:-1], weights[:-1], biases[:-1], strict=True):
            lin.weight.copy_(w)
            lin.bias.copy_(b)
        net.head.weight.copy_(weights[-1][:act_dim])
        net.head.bias.copy_(biases[-1][:act_dim])
    env = experiment.test_env
    n = len(experiment.group_map["agents"])
    gen = torch.Generator().manual_seed(0)
    obs = torch.rand((5, n, obs_dim), generator=gen) * 2 - 1
    td = TensorDict({"agents": TensorDict({"observation": obs}, [5, n])}, [5])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        want = experiment.policy(td.to(env.device))["agents", "action"].cpu()
        got = net(obs)
    if not torch.allclose(want, got, atol=1e-5):
        raise RuntimeError(f"exported actor differs from BenchMARL's by {(want - got).abs().max()}")
    return net.eval()


# -------------------------------------------------------------------- one run, many runs


def train_one(args: Args) -> dict:
    """Train one (algorithm, task, seed); write the actor, the curve and the args."""
    import torch

    from baselines.policies.policy_nets import save_policy_file

    torch.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "args.json", {"args": dataclasses.asdict(args), "command": command_line()})
    if args.export not in ("best", "last"):
        raise ValueError(f"--export: must be best or last, got {args.export!r}")
    curve: list[dict] = []
    t0 = time.time()
    experiment = build_experiment(args, curve)
    if args.init:
        load_networks(experiment, args.init)
    experiment.run()
    callback = next(c for c in experiment.callbacks if isinstance(c, GcmCallback))
    exported = curve[-1] if curve else None
    if args.export == "best" and callback.best is not None:
        exported, state = callback.best
        experiment.policy.load_state_dict(state)
    result = {
        "algorithm": args.algorithm,
        "task": args.task,
        "seed": args.seed,
        "frames": int(experiment.total_frames),
        "wall_s": round(time.time() - t0, 1),
        "final": curve[-1] if curve else None,
        "exported": exported,
        "folder": str(experiment.folder_name),
    }
    if args.model == "mlp" and args.algorithm.lower() in TANH_NORMAL_ACTORS:
        net = export_actor(experiment)
        meta = {"view": "per_robot", "method": args.algorithm.lower(), "command": command_line()}
        meta["exported"] = {"which": args.export, **(exported or {})}
        # the observation options the actor was trained with: gcm evaluate refuses other ones
        meta["env_kwargs"] = experiment.task.config.get("env_kwargs", {})
        save_policy_file(out / "policy.pt", net, {**meta, "task": args.task})
        result["policy"] = str(out / "policy.pt")
    write_json(out / "result.json", result)
    return result


def main(argv: list[str] | None = None) -> int:
    import argparse

    from train.common import field_docs

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    docs = field_docs(Args)
    for f in dataclasses.fields(Args):
        parser.add_argument(
            "--" + f.name.replace("_", "-"),
            type=type(f.default),
            default=f.default,
            help=f"{docs.get(f.name, '')} (default {f.default})",
        )
    parser.add_argument("--tasks", nargs="+", default=None, help="several tasks (one run each)")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="several seeds")
    parser.add_argument("--workers", type=int, default=None, help="runs trained at once")
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS")
    ns = vars(parser.parse_args(argv))
    tasks, seeds = ns.pop("tasks"), ns.pop("seeds")
    workers, ray = ns.pop("workers"), ns.pop("ray")
    base = Args(**ns)
    tasks = tasks or [base.task]
    seeds = seeds or [base.seed]
    if len(tasks) == 1 and len(seeds) == 1 and ray is None:
        print(train_one(dataclasses.replace(base, task=tasks[0], seed=seeds[0])))
        return 0
    from baselines.data.parallel import run_tasks

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    runs = [
        dataclasses.replace(base, task=t, seed=s, out=str(Path(base.out) / t / f"seed_{s}"))
        for t in tasks
        for s in seeds
    ]
    results: list[Any] = [None] * len(runs)
    for i, result in run_tasks(train_one, runs, workers=workers, ray=ray):
        results[i] = result if isinstance(result, dict) else {"error": str(result)}
        print(runs[i].task, runs[i].seed, results[i], flush=True)
    write_json(Path(base.out) / "runs.json", {"runs": results})
    return 0 if all("error" not in r for r in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
