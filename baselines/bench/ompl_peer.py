"""OMPL's TRRT behind the harness's planner interface, run in its own interpreter.

OMPL (``ompl==1.7.0``, the official Python wheels) lives in a separate virtual environment
(default ``.venv-ompl`` at the repository root), so its C++ runtime never shares an
interpreter with ours. Set-up, once::

    python3.11 -m venv .venv-ompl
    .venv-ompl/bin/pip install ompl==1.7.0 numpy python-fcl pyyaml numba gymnasium

:class:`OMPLTRRT` starts ``.venv-ompl/bin/python -m baselines.bench.ompl_peer`` per run; this
module's :func:`main` (the worker) builds the same problem and prints one JSON line. Both
planners see the same problem:

* **state space**: ``RealVectorStateSpace(3N)`` of the robot positions with the scenario's
  bounds; yaw, on which no GCM weight depends, is interpolated from start to goal afterwards;
* **validity**: a ``StateValidityChecker`` calling ``GCMModel.is_valid``, and as motion
  validator ``batched`` (default: our rule, one batched model call per motion, every robot
  moving at most ``resolution`` m between checked configurations, as
  ``baselines.planning.validity``) or ``discrete`` (OMPL's ``DiscreteMotionValidator`` at
  ``resolution`` m of the ``3N``-space distance); ``resolution`` defaults to
  ``baselines.planning.defaults.RESOLUTION``;
* **cost**: ``stateCost = c(q)`` and ``motionCost = max(0, c(q2) - c(q1))`` (mechanical work,
  what OMPL's TRRT transition test expects);
* **parameters**: range ``= delta * sqrt(N)`` (OMPL's distance is the ``3N``-space norm, our
  ``delta`` bounds each robot's motion), goal bias, initial temperature and frontier ratio
  ``rho`` from ``TRRTParams()``, frontier threshold just below the range (OMPL counts a step as
  frontier only when *longer* than the threshold, and a clipped step measures exactly the
  range), temperature change factor ``0.1 ln 2`` (our ``T *= 2^0.1`` on a rejection);
* **seed**: ``ompl.util.RNG.setSeed(seed + 1)`` in a fresh process (OMPL refuses seed 0).

The reported time is OMPL's ``solve`` alone (the interpreter start and set-up are excluded, as
the harness excludes ours). OMPL 1.7's Python module aborts at interpreter exit, so the worker
ends with ``os._exit(0)`` after flushing its output.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from baselines.bench.interface import PlannerOutput
from baselines.planning.defaults import RESOLUTION

REPO = Path(__file__).resolve().parents[2]
DEFAULT_PYTHON = REPO / ".venv-ompl" / "bin" / "python"
VALIDATORS = ("batched", "discrete")


def ompl_python(path: str | os.PathLike | None = None) -> Path | None:
    """The OMPL interpreter (``path``, ``$GCM_OMPL_PYTHON`` or ``.venv-ompl``); None if absent."""
    p = Path(path or os.environ.get("GCM_OMPL_PYTHON") or DEFAULT_PYTHON)
    return p if p.exists() else None


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    # The harness kills a run's process from outside; the OMPL worker must not outlive it.
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class OMPLTRRT:
    """OMPL 1.7's ``og.TRRT`` on the harness's problem (see the module docstring).

    ``solve`` takes OMPL's time budget only: ``max_iterations`` is not passed on (OMPL's
    ``solve(time)`` has no iteration budget).

    Args:
        python: the OMPL interpreter (default :func:`ompl_python`).
        validator: ``"batched"`` or ``"discrete"``.
        resolution: motion check resolution, m.
        range: OMPL range in the ``3N``-space norm, m (None: ``delta * sqrt(N)``).
    """

    name = "ompl-trrt"

    def __init__(
        self,
        python: str | os.PathLike | None = None,
        validator: str = "batched",
        resolution: float = RESOLUTION,
        range: float | None = None,  # noqa: A002 - OMPL's name
    ) -> None:
        if validator not in VALIDATORS:
            raise ValueError(f"validator must be one of {VALIDATORS}, got {validator!r}")
        self.python = ompl_python(python)
        if self.python is None:
            raise RuntimeError(
                f"no OMPL interpreter at {python or DEFAULT_PYTHON}: "
                "see baselines/bench/ompl_peer.py"
            )
        self.validator, self.resolution, self.range = validator, resolution, range
        self._scenario_file: str | None = None

    def setup(self, problem) -> None:
        """Start the worker; it builds the problem and OMPL's planner, then waits for ``go``."""
        src = problem.scenario.source
        if src is None or not Path(src).is_file():
            from gcm_env.scenario import save_scenario

            fd, src = tempfile.mkstemp(suffix=".yaml", prefix="gcm-ompl-")
            os.close(fd)
            save_scenario(problem.scenario, src)
        self._scenario_file = str(src)
        self._proc = None

    def _start(self, time_limit: float, seed: int) -> subprocess.Popen:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
        cmd = [str(self.python), "-m", "baselines.bench.ompl_peer", self._scenario_file]
        cmd += ["--seed", str(seed), "--time-limit", str(time_limit)]
        cmd += ["--validator", self.validator, "--resolution", str(self.resolution)]
        if self.range is not None:
            cmd += ["--range", str(self.range)]
        return subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=REPO,
            preexec_fn=_die_with_parent,
        )

    def solve(self, *, time_limit: float, max_iterations: int | None, seed: int):
        from baselines.data.parallel import restart_clock

        # The interpreter start and OMPL's set-up come before "ready": untimed, like ours (the
        # worker's clock starts at "go"), and the harness's kill deadline restarts after them.
        proc = self._start(time_limit, seed)
        ready = proc.stdout.readline()
        if ready.strip() != "ready":
            err = proc.communicate(timeout=30)[1]
            raise RuntimeError(f"OMPL worker exit code {proc.returncode}: {err.strip()[-400:]}")
        restart_clock()
        try:
            out_text, err = proc.communicate("go\n", timeout=time_limit + 120)
        finally:
            if proc.poll() is None:
                proc.kill()
        lines = [ln for ln in out_text.splitlines() if ln.startswith("{")]
        if not lines:
            raise RuntimeError(f"OMPL worker exit code {proc.returncode}: {err.strip()[-400:]}")
        out = json.loads(lines[-1])
        path = np.asarray(out.pop("path"), dtype=float) if out.get("solved") else None
        out.pop("path", None)
        return PlannerOutput(path, out, out["time"] if path is not None else None, [], out["time"])


def main(argv: list[str] | None = None) -> None:
    """The worker: solve one seed with OMPL's TRRT, print one JSON line (in the OMPL venv)."""
    ap = argparse.ArgumentParser(description="one OMPL TRRT run (the harness's peer worker)")
    ap.add_argument("scenario")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--validator", choices=VALIDATORS, default="batched")
    ap.add_argument("--resolution", type=float, default=RESOLUTION)
    ap.add_argument("--range", type=float, default=0.0)
    args = ap.parse_args(argv)

    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    from baselines.planning.pipeline import build_problem
    from baselines.planning.trrt import TRRTParams

    ou.RNG.setSeed(int(args.seed) + 1)  # OMPL refuses seed 0 (it would use 1)
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    pb = build_problem(args.scenario, resolution=args.resolution)  # batched: checks at it too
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
    fixed_z = pb.space.fixed_height

    def to_q(st) -> np.ndarray:
        q = np.empty((n, 4))
        q[:, :3] = np.array([st[j] for j in range(dim)]).reshape(n, 3)
        if fixed_z is not None:
            q[:, 2] = fixed_z  # planar scenarios: the robots stay on their plane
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
    planner.setFrontierThreshold(rng * (1.0 - 1e-6))
    planner.setTempChangeFactor(0.1 * math.log(2.0))
    planner.setProblemDefinition(pdef)
    planner.setup()
    sys.stdout.write("ready\n")  # set-up done: the harness says when to start
    sys.stdout.flush()
    sys.stdin.readline()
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


if __name__ == "__main__":
    main()
