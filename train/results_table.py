"""The comparison table of docs/learning.md, from ``gcm evaluate --json`` files.

    python train/results_table.py out/eval/*.json > table.md

One row per file: policy, env, episodes, success with its 95 % interval, violations (rate and
by cause), mean and minimum ``lambda2``, mean steps below ``lambda2_min``, mean time to goal
(successful episodes), median compute per episode, mean return. Rows keep the order of the
arguments.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def row(path: Path) -> str:
    doc = json.loads(path.read_text())
    s = doc["summary"]
    lo, hi = s["success_ci95"]
    causes = ", ".join(f"{k} {v}" for k, v in s["violations_by_cause"].items()) or "-"
    goal = s.get("mean_time_to_goal_s")
    policy = Path(doc["policy"]).name if "/" in doc["policy"] else doc["policy"]
    cells = [
        policy,
        doc["env_id"].removeprefix("gcm_env/"),
        str(s["episodes"]),
        f"{_pct(s['success_rate'])} [{_pct(lo)}, {_pct(hi)}]",
        f"{_pct(s['violation_rate'])} ({causes})",
        f"{s['mean_lambda2']:.2f} / {s['min_lambda2']:.2f}",
        f"{s['mean_low_lambda2_steps']:.1f}",
        "-" if goal is None else f"{goal:.1f}",
        f"{s['compute_s_median'] * 1e3:.1f}",
        f"{s['mean_return']:.1f}",
    ]
    return "| " + " | ".join(cells) + " |"


HEADER = (
    "| policy | env | episodes | success [95 % CI] | violations (by cause) | lambda2 mean / min "
    "| steps < lambda2_min | time to goal, s | compute / episode, ms | return |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


def main(argv: list[str] | None = None) -> None:
    paths = [Path(p) for p in (sys.argv[1:] if argv is None else argv)]
    if not paths:
        sys.exit("usage: results_table.py EVAL.json [EVAL.json ...]")
    print(HEADER)
    for p in paths:
        print(row(p))


if __name__ == "__main__":
    main()
