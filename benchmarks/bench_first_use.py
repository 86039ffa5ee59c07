"""First use: the first ``gym.make`` + step and the first ``gcm plan``, each with a fresh numba
cache (everything compiles), next to the same command with the cache then filled (nothing
compiles), in one run.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_first_use.py [--json out/first_use.json]

Each command runs in its own process; wall time and the process's CPU time (user + system, from
``resource.getrusage(RUSAGE_CHILDREN)``) are printed. CPU time is the figure that does not
depend on what else the machine runs; the target (issue 9) is a wall time under 8 s on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import command_line, write_json
from benchmarks.machine import machine, machine_info

REPO = Path(__file__).resolve().parent.parent
GYM = (
    "import gymnasium as gym, gcm_env; e = gym.make('gcm_env/Academic-v0'); e.reset(seed=0); "
    "e.step(e.action_space.sample())"
)


def timed(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall s, CPU s) of one child process; raises when it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=REPO, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({proc.returncode}): {proc.stderr[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    out_plan = Path(tempfile.mkdtemp(prefix="gcm-first-use-")) / "plan.json"
    commands = {
        "gym.make + reset + step (Academic-v0)": [sys.executable, "-W", "ignore", "-c", GYM],
        "gcm plan academic --time-limit 5": [
            sys.executable,
            "-m",
            "baselines.cli",
            "plan",
            "academic",
            "--time-limit",
            "5",
            "-q",
            "--out",
            str(out_plan),
        ],
    }
    print(machine_info())
    print(f"command: {command_line('bench_first_use.py', argv)}")
    print("| command | cache | wall (s) | CPU (s) |")
    print("|---|---|---|---|")
    rows = []
    for name, cmd in commands.items():
        env = {**os.environ, "NUMBA_CACHE_DIR": tempfile.mkdtemp(prefix="gcm-numba-")}
        for cache in ("fresh", "filled"):
            wall, cpu = timed(cmd, env)
            rows.append({"command": name, "cache": cache, "wall_s": wall, "cpu_s": cpu})
            print(f"| {name} | {cache} | {wall:.2f} | {cpu:.2f} |")
    print(f"load average after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.json:
        write_json(args.json, {"machine": machine(), "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
