"""Does ``gcm plan --time-limit`` bound the whole command at any fleet size? (issue 16)

Run: ``PYTHONPATH=. .venv/bin/python benchmarks/bench_plan_limit.py [--robots 64 100 200]
[--limits 1 2 5] [--json out.json]``. For each fleet size an open world (no obstacles, so the
search is short and the time goes to NEB, the shortcuts, the time law and the path costs, as it
did in the issue) holds a grid formation (:func:`gcm_env.generate.formation`) that crosses from
one corner to the other. ``gcm plan`` runs in this process, after one warm-up plan that loads
the compiled model, and its wall time from the call to its return is printed beside the limit,
as a ratio, with what the pipeline's stages took, the path-cost sample cap and whether the
time law fell back to stopping at every waypoint.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from baselines.cli import main as gcm
from benchmarks.common import command_line, write_json
from benchmarks.machine import machine, machine_info
from gcm_env.generate import formation


def open_world(n_robots: int) -> dict:
    """An obstacle-free scenario: a grid formation from the (min x, min y) corner to the other."""
    side = max(20.0, 2.0 * np.sqrt(n_robots) * 1.64 + 6.0)
    extent = min(side / 2 - 2, 12.0)  # wider single layers of 200 robots fall below lambda2_min
    off = formation(n_robots, max_extent=(extent, extent))
    off[:, :2] -= off[:, :2].min(axis=0)
    z_top = 1.5 + float(off[:, 2].max()) + 1.5
    start = off + [1.0, 1.0, 1.5]
    goal = off + [side - 1.0 - off[:, 0].max(), side - 1.0 - off[:, 1].max(), 1.5]
    yaw = np.full((n_robots, 1), 45.0)
    return {
        "name": f"open-{n_robots}",
        "bounds": {
            "min": [0.0, 0.0, 0.0],
            "max": [round(float(side), 2), round(float(side), 2), round(max(5.0, z_top), 2)],
        },
        "obstacles": [],
        "fleet": {
            "start": np.hstack([start, yaw]).round(3).tolist(),
            "goal": np.hstack([goal, yaw]).round(3).tolist(),
        },
    }


def plan_once(folder: Path, n_robots: int, limit: float) -> dict:
    scen = folder / f"open-{n_robots}.yaml"
    if not scen.exists():
        scen.write_text(yaml.safe_dump(open_world(n_robots)))
    out = folder / f"plan-{n_robots}-{limit}.json"
    with contextlib.redirect_stdout(io.StringIO()):  # its one-line summary
        t0 = time.perf_counter()
        rc = gcm(["plan", str(scen), "--time-limit", str(limit), "-q", "--out", str(out)])
        wall = time.perf_counter() - t0
    row = {"robots": n_robots, "limit_s": limit, "wall_s": wall, "ratio": wall / limit, "rc": rc}
    if rc == 0:
        doc = json.loads(out.read_text())
        st = doc["stats"]
        row.update(
            pipeline_share_s=doc["params"]["time_limit"],
            stages={k: round(v, 3) for k, v in st["timings"].items()},
            path_cost_max_samples=st.get("path_cost_max_samples"),
            blend_skipped=st["trajectory"].get("blend_skipped"),
        )
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[64, 100, 200])
    ap.add_argument("--limits", type=float, nargs="+", default=[1.0, 2.0, 5.0])
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    print(machine_info())
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        plan_once(folder, 4, 5.0)  # warm-up: compiled code loaded
        print(f"{'robots':>6} {'limit s':>8} {'wall s':>8} {'wall/limit':>10}  stages (s)")
        for n in args.robots:
            for limit in args.limits:
                r = plan_once(folder, n, limit)
                rows.append(r)
                extra = (
                    f"  {r['stages']}  cap {r['path_cost_max_samples']}"
                    + (f"  blend skipped ({r['blend_skipped']})" if r["blend_skipped"] else "")
                    if r["rc"] == 0
                    else f"  exit {r['rc']}"
                )
                print(f"{n:>6} {limit:>8.1f} {r['wall_s']:>8.2f} {r['ratio']:>10.2f}{extra}")
    if args.json:
        write_json(
            args.json,
            {
                "machine": machine(),
                "command": command_line("bench_plan_limit.py", argv),
                "rows": rows,
            },
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
