"""Fingerprints of the planning chain and the expert: SHA-256 of their exact output bytes.

The refactors of the code base promise "behaviour bit-identical"; this is the yardstick.
``python tests/fingerprint.py --write`` records the digests in ``tests/data/fingerprints.json``
(do it only when a change of behaviour is intended, and say so in the commit);
``tests/test_fingerprint.py`` recomputes them. Budgets are iterations, never seconds.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

FILE = Path(__file__).with_name("data") / "fingerprints.json"

#: (scenario, planner, sampler, seed): the pipeline runs whose paths are fingerprinted.
PIPELINE_CASES = [
    ("academic", "trrt", "gcm", 0),
    ("academic", "trrt", "standard", 1),
    ("academic", "atrrt", "gcm", 2),
    ("planar_academic", "trrt", "gcm", 0),
    ("warehouse", "trrt-mono", "gcm", 3),
]

#: (env id, seed, expert overrides): the expert episodes whose every step is fingerprinted.
EXPERT_CASES = [
    ("gcm_env/Open-v1", 0, {}),
    ("gcm_env/Academic-v1", 5, {}),
    ("gcm_env/Academic-v1", 7, {"reference": "shared", "clock": "progress"}),
    ("gcm_env/PlanarAcademic-v1", 1, {}),
]


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def pipeline_fingerprint(scenario: str, planner: str, sampler: str, seed: int) -> str:
    from baselines.planning.pipeline import PipelineConfig, run_pipeline

    cfg = PipelineConfig(
        planner=planner,
        sampler=sampler,
        time_limit=None,
        max_iterations=20_000,
        shortcut_iters=150,
    )
    res = run_pipeline(scenario, cfg, seed=seed)
    assert res.solved, f"{scenario} {planner} {sampler} seed {seed}: {res.failure}"
    times, configs = res.trajectory.sample(0.1)
    return _digest(res.raw, res.smoothed, res.path, times, configs)


def expert_fingerprint(env_id: str, seed: int, overrides: dict) -> str:
    from baselines.data.demos import record_episode
    from baselines.policies.expert import ExpertConfig

    rec = record_episode(env_id, seed, expert=ExpertConfig().with_overrides(overrides))
    return _digest(rec.observations, rec.actions, rec.rewards, rec.agent_observations)


def case_key(case: tuple) -> str:
    return " ".join(json.dumps(c, sort_keys=True) if isinstance(c, dict) else str(c) for c in case)


def compute() -> dict[str, str]:
    out = {}
    for case in PIPELINE_CASES:
        out["pipeline " + case_key(case)] = pipeline_fingerprint(*case)
    for case in EXPERT_CASES:
        out["expert " + case_key(case)] = expert_fingerprint(*case)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"record the digests in {FILE}")
    args = ap.parse_args()
    got = compute()
    print(json.dumps(got, indent=2))
    if args.write:
        FILE.parent.mkdir(exist_ok=True)
        FILE.write_text(json.dumps(got, indent=2) + "\n")


if __name__ == "__main__":
    main()
