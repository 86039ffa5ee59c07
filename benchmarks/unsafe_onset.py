"""How suddenly an unshielded episode goes wrong (docs/learning.md, twenty-fourth session).

Runs a policy unshielded on RandomForest-v1 maps and records, at every step, whether the
shield's ``brake`` check (:class:`~baselines.policies.controllers.SafetyFilter`) would have
passed the policy's own action; the check is not applied. Per episode: the end, the failing
steps, and the run of consecutive failing steps that ends where the episode went wrong (the
violation's step; for ``goal_without_connectivity`` the first step below ``lambda2_min``)::

    PYTHONPATH=. python benchmarks/unsafe_onset.py models/graph_bc_randomforest_near \\
        --robots 8 --seeds 1500000-1500099 --out onset.json

A saved policy runs with the task config it was trained with, as in ``learning_tables.py``.
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import gcm_env  # noqa: F401  (registers the ids)
from baselines.cli.seeds import parse_seeds
from baselines.data.evaluate import make_policy
from baselines.policies.controllers import SafetyFilter
from benchmarks.common import write_json
from benchmarks.learning_tables import ENV_ID, env_kwargs_for
from gcm_env.connectivity import GCMModel


def episode(env: gym.Env, spec: str, seed: int) -> dict:
    """One unshielded episode of ``spec`` with the brake check of each action recorded."""
    obs, _ = env.reset(seed=seed)
    policy = make_policy(spec)
    policy.reset(env, seed)
    sim = env.unwrapped.sim
    check = SafetyFilter(mode="brake")
    check.reset(sim, GCMModel.from_scenario(sim.scenario), seed)
    fails, lost, t, terminated, info = [], None, 0, False, {}
    while True:
        action = policy.act(obs)
        if not check.is_safe(check.command(action)):
            fails.append(t)
        obs, _, terminated, truncated, info = env.step(action)
        if lost is None and not bool(np.asarray(sim.track.connected).all()):
            lost = t  # the first step after which lambda2 < lambda2_min
        t += 1
        if terminated or truncated:
            break
    cause = info.get("termination_cause", "") if terminated else ""
    end = lost if cause == "goal_without_connectivity" else t - 1
    failing = set(fails)
    run = 0
    while end - run in failing:
        run += 1
    return {
        "seed": seed, "cause": cause, "steps": t, "failing_steps": len(fails),
        "lost_connectivity_at": lost, "went_wrong_at": end, "final_run": run,
        "failing_before": sum(s <= end for s in fails),
    }  # fmt: skip


def summary(rows: list[dict]) -> dict:
    """The final runs of each violation cause and the failing steps of the rest."""
    runs = collections.defaultdict(list)
    for r in rows:
        if r["cause"] not in ("", "success"):
            runs[r["cause"]].append(r["final_run"])
    won = [r for r in rows if r["cause"] == "success"]
    return {
        "episodes": len(rows),
        "final_runs_by_cause": {c: sorted(v) for c, v in sorted(runs.items())},
        "violations_without_earlier_failures": sum(
            r["failing_before"] == r["final_run"] for r in rows if r["cause"] not in ("", "success")
        ),
        "successes_with_failing_steps": sum(r["failing_steps"] > 0 for r in won),
        "successes": len(won),
        "failing_steps": sum(r["failing_steps"] for r in rows),
        "steps": sum(r["steps"] for r in rows),
    }


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy", help="a saved policy's folder or a controller name")
    ap.add_argument("--robots", type=int, default=8, help="fleet size (default 8)")
    ap.add_argument("--seeds", default="1500000-1500099", help="A-B or A,B,... (validation maps)")
    ap.add_argument("--out", default="", help="write every episode and the summary here (JSON)")
    args = ap.parse_args(argv)
    if args.robots < 2:
        raise SystemExit(f"unsafe_onset: --robots must be at least 2, got {args.robots}")
    env = gym.make(ENV_ID, **env_kwargs_for(args.policy, args.robots, {}))
    rows = [episode(env, args.policy, s) for s in parse_seeds(args.seeds)]
    env.close()
    doc = {"policy": args.policy, "robots": args.robots, "summary": summary(rows), "episodes": rows}
    print(json.dumps(doc["summary"], indent=1))
    if args.out:
        write_json(Path(args.out), doc)
    return doc


if __name__ == "__main__":
    main()
