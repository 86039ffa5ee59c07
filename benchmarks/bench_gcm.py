"""Microseconds per configuration of the GCM model, next to a per-pair fcl evaluation.

Run: ``.venv/bin/python benchmarks/bench_gcm.py [--repeat 5]``. For ``academic`` and
``forest``, times the compiled model (``GCMModel.cost_and_validity``, the planner's hot path,
and ``evaluate``, which adds the Fiedler vector) on one configuration and in batches of 64 and
1024, and the straightforward reference (``gcm_env.reference``: one fcl query per robot-obstacle
and link-obstacle pair) on the same configurations. Targets (issue 2): <= 50 us single, <= 5 us
per configuration at 1024 on academic (10 us on forest), >= 20x the reference in batch.
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks.common import best_time
from benchmarks.machine import machine_info
from gcm_env.connectivity import GCMModel
from gcm_env.reference import reference_adjacency
from gcm_env.scenario import load_scenario


def sample_configs(scenario, n: int, rng: np.random.Generator) -> np.ndarray:
    """Fleet configurations like a planner's: the start formation moved along start -> goal,
    shifted across the workspace and jittered (n, N, 4)."""
    s = rng.uniform(0, 1, (n, 1, 1))
    q = (1 - s) * scenario.start + s * scenario.goal
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    q[..., :3] += rng.uniform(-0.15, 0.15, (n, 1, 3)) * (hi - lo) + rng.normal(
        0, 0.3, q[..., :3].shape
    )
    q[..., :3] = np.clip(q[..., :3], lo, hi)
    return q


def bench(name: str, repeat: int, rng: np.random.Generator) -> list[tuple]:
    scenario = load_scenario(name)
    model = GCMModel.from_scenario(scenario)
    rows = []
    ref_q = sample_configs(scenario, 64, rng)
    ref_us = (
        best_time(
            lambda: [reference_adjacency(q, scenario.gcm, model.field) for q in ref_q],
            max(1, repeat // 2),
        )
        / len(ref_q)
        * 1e6
    )
    for batch in (1, 64, 1024):
        qs = sample_configs(scenario, batch, rng)
        one = qs[0] if batch == 1 else qs
        calls = 2000 if batch == 1 else max(3, 20000 // batch)
        for fn_name in ("cost_and_validity", "evaluate"):
            fn = getattr(model, fn_name)
            fn(one)  # compile / warm

            def run(fn=fn, one=one, calls=calls):
                for _ in range(calls):
                    fn(one)

            us = best_time(run, repeat) / calls / batch * 1e6
            rows.append((name, batch, fn_name, us, ref_us, ref_us / us))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timing repeats (best is kept)")
    ap.add_argument("--scenarios", nargs="+", default=["academic", "forest"])
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    print(f"machine: {machine_info()}")
    print("| scenario | batch | call | us / configuration | per-pair fcl (us) | speed-up |")
    print("|---|---|---|---|---|---|")
    for name in args.scenarios:
        for row in bench(name, args.repeat, rng):
            print("| {} | {} | `{}` | {:.2f} | {:.0f} | {:.0f}x |".format(*row))


if __name__ == "__main__":
    main()
