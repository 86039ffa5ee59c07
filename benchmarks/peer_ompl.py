"""Peer run: OMPL's TRRT against this project's T-RRT on the same cost, validity and seeds.

OMPL (``ompl==1.7.0``, the official Python wheels) runs in its own process from a separate
virtual environment (default ``.venv-ompl``, made by ``make``-free set-up below), so its C++
runtime never shares an interpreter with ours. Both planners see the same problem:

* **state space**: OMPL plans the ``3N`` robot positions (``RealVectorStateSpace(3N)`` with the
  scenario's bounds); yaw, on which no GCM weight depends, is interpolated from start to goal
  afterwards (every shipped scenario has equal start and goal yaws). Our planner samples yaw too;
  the comparison favours OMPL, if anything;
* **validity**: a ``StateValidityChecker`` calling ``GCMModel.is_valid``, and as motion validator
  either ``batched`` (our rule, one batched model call per motion: every robot moves at most
  0.05 m between checked configurations, exactly as ``baselines.validity``) or ``discrete``
  (OMPL's ``DiscreteMotionValidator`` calling ``isValid`` state by state, with a resolution of
  0.05 m of the ``3N``-space distance, which bounds every robot's motion by 0.05 m too);
* **cost**: an ``OptimizationObjective`` with ``stateCost = c(q)`` (``GCMModel.cost``) and
  ``motionCost = max(0, c(q2) - c(q1))`` (mechanical work, what OMPL's TRRT transition test
  expects as the cost difference);
* **parameters**: range ``= delta * sqrt(N)`` (OMPL's distance is the ``3N``-space norm; our
  ``delta`` bounds the motion of each robot, and a fleet moving together moves ``sqrt(N)``
  times farther in that norm), goal bias 0.05, initial temperature 100, frontier node ratio
  ``rho = 0.1`` and frontier threshold just below the range (a refinement step reaches its
  sample, as in ours; OMPL counts a step as frontier only when it is *longer* than the
  threshold, and a clipped step measures exactly the range), and
  temperature change factor ``0.1 ln 2`` (our ``T *= 2^0.1`` on a rejection).
* **seeds**: ``ompl.util.RNG.setSeed(seed + 1)`` in a fresh process per run (OMPL turns seed 0
  into 1); ours ``numpy.random.default_rng(seed)``.

Each returned path is re-checked with OUR ``ValidityChecker`` at 0.05 m and scored with OUR
``GCMObjective.path_cost`` (arc-length resampled average cost). Times are wall-clock seconds of
``solve`` (OMPL) and ``TRRT.solve`` (ours), set-up excluded for both.

Set-up of the OMPL environment (once)::

    python3.11 -m venv .venv-ompl
    .venv-ompl/bin/pip install ompl==1.7.0 numpy python-fcl pyyaml numba gymnasium

Run::

    PYTHONPATH=. .venv/bin/python benchmarks/peer_ompl.py --scenario academic --seeds 10 \\
        --time-limit 60 --out out/peer_ompl.json

OMPL 1.7's Python module aborts at interpreter exit, so the worker ends with ``os._exit(0)``
after flushing its output.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.common import command_line, fmt, mean, median, write_json
from benchmarks.machine import cpu_model

REPO = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- OMPL worker


def run_worker(args: argparse.Namespace) -> None:
    """Solve one seed with OMPL's TRRT and print one JSON line (runs in the OMPL venv)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.RNG.setSeed(int(args.seed) + 1)  # OMPL refuses seed 0 (it would use 1)
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)

    from baselines.pipeline import build_problem
    from baselines.trrt import TRRTParams

    pb = build_problem(args.scenario)
    s, model, checker = pb.scenario, pb.model, pb.checker
    n = s.n_robots
    dim = 3 * n
    yaw0, yaw1 = s.start[:, 3].copy(), s.goal[:, 3].copy()

    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    for i in range(n):
        for d in range(3):
            bounds.setLow(3 * i + d, float(s.bounds.lo[d]))
            bounds.setHigh(3 * i + d, float(s.bounds.hi[d]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)

    def to_q(st) -> np.ndarray:
        q = np.empty((n, 4))
        q[:, :3] = np.array([st[j] for j in range(dim)]).reshape(n, 3)
        q[:, 3] = yaw0
        return q

    counts = {"is_valid": 0, "motions": 0, "state_costs": 0}

    class Checker(ob.StateValidityChecker):
        def isValid(self, st) -> bool:  # noqa: N802 - OMPL's name
            counts["is_valid"] += 1
            return bool(model.is_valid(to_q(st)))

    class Motion(ob.MotionValidator):
        def checkMotion(self, *a) -> bool:  # noqa: N802 - OMPL's name
            counts["motions"] += 1
            return bool(checker.check_motion(to_q(a[0]), to_q(a[1])).valid)

    class Objective(ob.OptimizationObjective):
        def stateCost(self, st):  # noqa: N802 - OMPL's name
            counts["state_costs"] += 1
            return ob.Cost(float(model.cost(to_q(st))))

        def motionCost(self, s1, s2):  # noqa: N802 - OMPL's name
            return ob.Cost(max(0.0, self.stateCost(s2).value() - self.stateCost(s1).value()))

    keep = [Checker(si)]
    si.setStateValidityChecker(keep[0])
    if args.validator == "batched":
        keep.append(Motion(si))
        si.setMotionValidator(keep[-1])
    si.setup()
    if args.validator == "discrete":
        si.setStateValidityCheckingResolution(args.resolution / si.getMaximumExtent())
        si.setup()
    start, goal = ob.State(space), ob.State(space)
    for j, v in enumerate(s.start[:, :3].reshape(-1)):
        start[j] = float(v)
    for j, v in enumerate(s.goal[:, :3].reshape(-1)):
        goal[j] = float(v)
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal)
    obj = Objective(si)
    keep.append(obj)
    pdef.setOptimizationObjective(obj)
    ours = TRRTParams()
    rng = args.range if args.range > 0 else ours.delta * math.sqrt(n)
    planner = og.TRRT(si)
    planner.setRange(rng)
    planner.setGoalBias(ours.goal_bias)
    planner.setInitTemperature(ours.init_temperature)
    planner.setFrontierNodeRatio(ours.rho)
    # OMPL measures a clipped step as exactly `range` and counts only steps *beyond* the threshold
    # as frontier ones: a threshold of `range` itself would make every step a refinement.
    planner.setFrontierThreshold(rng * (1.0 - 1e-6))
    planner.setTempChangeFactor(0.1 * math.log(2.0))
    planner.setProblemDefinition(pdef)
    planner.setup()
    t0 = time.perf_counter()
    status = planner.solve(float(args.time_limit))
    elapsed = time.perf_counter() - t0
    out: dict = {
        "seed": args.seed,
        "validator": args.validator,
        "status": str(status),
        "solved": bool(pdef.hasExactSolution()),
        "time": elapsed,
        "range": rng,
        **counts,
    }
    pd = ob.PlannerData(si)
    planner.getPlannerData(pd)
    out["nodes"] = int(pd.numVertices())
    if out["solved"]:
        sol = pdef.getSolutionPath()
        m = sol.getStateCount()
        path = np.empty((m, n, 4))
        for k in range(m):
            path[k] = to_q(sol.getState(k))
        # yaw: shortest-angle interpolation from start to goal along the path's arc length
        flat = path[:, :, :3].reshape(m, -1)
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(flat, axis=0), axis=1))])
        frac = cum / cum[-1] if cum[-1] > 0 else np.linspace(0, 1, m)
        dyaw = (yaw1 - yaw0 + math.pi) % (2 * math.pi) - math.pi
        path[:, :, 3] = yaw0[None] + frac[:, None] * dyaw[None]
        out["path"] = path.tolist()
    sys.stdout.write(json.dumps(out) + "\n")
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)  # OMPL 1.7 aborts at interpreter exit


# ----------------------------------------------------------------------------- driver


def _ompl(args, seed: int, validator: str) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [
        str(args.ompl_python),
        str(Path(__file__).resolve()),
        "--worker",
        "--scenario",
        args.scenario,
        "--seed",
        str(seed),
        "--validator",
        validator,
        "--time-limit",
        str(args.time_limit),
        "--range",
        str(args.range),
        "--resolution",
        str(args.resolution),
    ]
    try:
        p = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            env=env,
            cwd=REPO,
            timeout=args.time_limit * 1.5 + 60,
        )
    except subprocess.TimeoutExpired:
        return {
            "seed": seed,
            "validator": validator,
            "solved": False,
            "time": None,
            "error": "worker timed out",
        }
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        return {
            "seed": seed,
            "validator": validator,
            "solved": False,
            "time": None,
            "error": f"worker rc={p.returncode}: {p.stderr.strip()[-400:]}",
        }
    return json.loads(lines[-1])


def _score(problem, path) -> dict:
    path = np.asarray(path, dtype=float)
    ok, seg = problem.checker.check_path(path)
    return {
        "cost": problem.objective.path_cost(path).mean,
        "valid": bool(ok),
        "first_invalid_segment": seg,
        "n_waypoints": len(path),
        "length": problem.space.path_length(path),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="OMPL TRRT against our T-RRT (same cost, validity)")
    ap.add_argument("--scenario", default="academic")
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0..S-1")
    ap.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--time-limit", type=float, default=60.0, help="budget per run, s")
    ap.add_argument(
        "--validators",
        default="batched,discrete",
        help="OMPL motion validators to run: batched, discrete (comma separated)",
    )
    ap.add_argument("--validator", default="batched", help=argparse.SUPPRESS)
    ap.add_argument(
        "--range",
        type=float,
        default=0.0,
        help="OMPL range in the 3N-space norm, m (0: delta * sqrt(N))",
    )
    ap.add_argument("--resolution", type=float, default=0.05, help="motion check resolution, m")
    ap.add_argument("--ompl-python", type=Path, default=REPO / ".venv-ompl" / "bin" / "python")
    ap.add_argument(
        "--with-mono",
        action="store_true",
        help="also run our mono-directional T-RRT (OMPL's TRRT is mono-directional)",
    )
    ap.add_argument("--out", type=Path, default=None, help="write JSON results here")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        run_worker(args)
        return 0
    if not args.ompl_python.exists():
        print(
            f"no OMPL interpreter at {args.ompl_python}; see the module docstring for the set-up",
            file=sys.stderr,
        )
        return 2

    from baselines.pipeline import build_problem, make_planner

    validators = [v.strip() for v in args.validators.split(",") if v.strip()]
    for v in validators:
        if v not in ("batched", "discrete"):
            ap.error(f"unknown validator {v!r}")
    problem = build_problem(args.scenario)
    s = problem.scenario
    ours_names = ["trrt", "trrt-mono"] if args.with_mono else ["trrt"]
    load0 = os.getloadavg()
    rows = []
    for seed in range(args.seeds):
        row: dict = {"seed": seed}
        for name in ours_names:
            planner = make_planner(problem, name)
            t0 = time.perf_counter()
            res = planner.solve(
                s.start, s.goal, time_limit=args.time_limit, rng=np.random.default_rng(seed)
            )
            r = {
                "solved": res.path is not None,
                "time": time.perf_counter() - t0,
                "nodes": res.stats.nodes,
            }
            if res.path is not None:
                r |= _score(problem, res.path)
            row[name] = r
        for v in validators:
            o = _ompl(args, seed, v)
            if o.get("solved"):
                o |= _score(problem, o.pop("path"))
            row[f"ompl-{v}"] = o
        rows.append(row)
        print(
            f"[seed {seed}] "
            + " ".join(
                f"{k}: {'ok' if x.get('solved') else 'FAIL'} t={fmt(x.get('time'))} "
                f"c={fmt(x.get('cost'))}"
                for k, x in row.items()
                if k != "seed"
            ),
            file=sys.stderr,
            flush=True,
        )
    methods = ours_names + [f"ompl-{v}" for v in validators]
    labels = {
        "trrt": "ours, T-RRT (bidirectional, default)",
        "trrt-mono": "ours, T-RRT mono",
        "ompl-batched": "OMPL TRRT, our batched motion check",
        "ompl-discrete": "OMPL TRRT, DiscreteMotionValidator",
    }
    ours_t = [r["trrt"]["time"] if r["trrt"]["solved"] else None for r in rows]
    ours_c = [r["trrt"].get("cost") for r in rows]
    summary = {}
    lines = [
        f"### OMPL 1.7.0 TRRT vs ours: {args.scenario}, {args.seeds} seeds, "
        f"{args.time_limit:g} s budget\n",
        "| planner | solved | valid (our check) | time to first solution (s), median | "
        "mean | average cost, mean | time ratio to ours (median of per-seed) | "
        "cost ratio to ours (mean) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m in methods:
        xs = [r[m] for r in rows]
        ok = [x for x in xs if x.get("solved")]
        times = [x["time"] for x in ok]
        costs = [x["cost"] for x in ok]
        tr = [x["time"] / t for x, t in zip(xs, ours_t, strict=True) if x.get("solved") and t]
        cr = [x["cost"] / c for x, c in zip(xs, ours_c, strict=True) if x.get("solved") and c]
        valid = sum(1 for x in ok if x.get("valid"))
        summary[m] = {
            "solved": len(ok),
            "runs": len(xs),
            "valid": valid,
            "time_median": median(times),
            "time_mean": mean(times),
            "cost_mean": mean(costs),
            "time_ratio_median": median(tr),
            "cost_ratio_mean": mean(cr),
        }
        lines.append(
            f"| {labels[m]} | {len(ok)}/{len(xs)} | {valid}/{len(ok)} | "
            f"{fmt(median(times))} | {fmt(mean(times))} | {fmt(mean(costs))} | "
            f"{fmt(median(tr))} | {fmt(mean(cr))} |"
        )
    cpu = cpu_model()
    cmd = command_line("peer_ompl.py", argv)
    print(f"Command: `{cmd}`\n")
    print(
        f"Machine: {cpu}, {os.cpu_count()} cores, load average {load0[0]:.2f} at start, "
        f"{os.getloadavg()[0]:.2f} at end\n"
    )
    print("\n".join(lines))
    if args.out is not None:
        doc = {
            "command": cmd,
            "summary": summary,
            "rows": rows,
            "loadavg_start": load0,
            "cpu": cpu,
        }
        write_json(args.out, doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
