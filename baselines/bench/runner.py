"""A sweep: planners x scenarios x seeds, each run in its own process, into the database.

:func:`run_one` is one run (it executes in a worker process of :mod:`baselines.data.parallel`):
build the problem, set the planner up, ``solve`` within the budget, re-check the returned path
with the harness's checker (:mod:`baselines.bench.check`), score it, then post-process it
(NEB, shortcut) if the spec asks and check and score that too. :func:`sweep` runs the runs not
yet in the database, writes each as it ends (so an interrupted sweep resumes where it stopped)
and kills a run whose set-up (imports, the problem, the planner's ``setup``), ``solve`` (with the
check) or post-processing outlives ``time_limit + grace_s`` (recorded as a timeout): each phase
has a deadline of that length.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np

from baselines.bench.check import check_path, score_path
from baselines.bench.planner import as_output, make_bench_planner, parse_spec
from baselines.data.parallel import TaskError, TaskTimeout, restart_clock, run_tasks

__all__ = ["RunTask", "SweepSummary", "run_one", "sweep"]


@dataclass(frozen=True)
class RunTask:
    """One run: a planner spec on a scenario file with a seed and budgets."""

    planner: str
    scenario: str
    seed: int
    time_limit: float
    max_iterations: int | None = None
    resolution: float = 0.05
    ompl_python: str | None = None


def _json_safe(x):
    from gcm_env.cli import json_safe

    return json_safe(x)


def _simplify(problem, spec, path: np.ndarray, seed: int) -> np.ndarray:
    """NEB then shortcut, as the spec asks; the seed's own streams."""
    rng = np.random.default_rng([seed, 1])
    if spec.neb_iters > 0 and len(path) >= 3:
        from baselines.planning.neb import NEBParams, NEBSmoother

        base = NEBParams.paper() if spec.neb_paper else NEBParams()
        params = replace(
            base,
            resolution=problem.checker.resolution,
            planar=problem.space.fixed_height is not None,
        )
        path = np.asarray(NEBSmoother(problem.model, params).smooth(path, spec.neb_iters, rng).path)
    if spec.shortcut and len(path) >= 3:
        from baselines.planning.shortcut import Shortcutter

        path = np.asarray(Shortcutter(problem.checker, problem.objective).shortcut(path, rng).path)
    return path


def run_one(task: RunTask) -> dict:
    """Run ``task``; returns the run's record (the ``runs`` columns of :mod:`baselines.bench.db`).

    An exception of the planner is recorded as a crash; the check decides success.
    """
    from baselines.planning.pipeline import build_problem

    t_start = time.perf_counter()
    spec = parse_spec(task.planner)
    rec: dict = {"seed": task.seed, "status": "crash", "solved": False}
    try:
        problem = build_problem(task.scenario, resolution=task.resolution)
        planner = make_bench_planner(spec, ompl_python=task.ompl_python)
        planner.setup(problem)
        restart_clock()  # the kill deadline counts from here: a slow set-up eats no budget
        t0 = time.perf_counter()
        raw = planner.solve(
            time_limit=task.time_limit, max_iterations=task.max_iterations, seed=task.seed
        )
        wall = time.perf_counter() - t0
        out = as_output(raw, spec.text)
    except Exception as exc:  # noqa: BLE001 - a failing planner is a result of the sweep
        rec["message"] = f"{type(exc).__name__}: {exc}"
        rec["stats"] = {"traceback": traceback.format_exc()}
        rec["wall time"] = time.perf_counter() - t_start
        return rec
    st = out.stats
    rec["time"] = float(out.time if out.time is not None else wall)
    rec["iterations"] = st.get("iterations")
    rec["graph states"] = st.get("nodes")
    acc, att = st.get("accepted_extensions"), st.get("extension_attempts")
    rec["accepted extensions"], rec["extension attempts"] = acc, att
    rec["acceptance rate"] = acc / att if acc is not None and att else None
    samples, valid = st.get("samples"), st.get("valid_samples")
    rec["samples"], rec["valid samples"] = samples, valid
    rec["valid sample rate"] = valid / samples if samples else None
    rec["stats"] = _json_safe(st)
    rec["progress"] = out.progress
    if out.path is None:
        rec["status"] = "no path"
        rec["message"] = st.get("failure") or st.get("stop_reason") or ""
    else:
        verdict = check_path(problem, out.path, resolution=task.resolution)
        rec["valid"] = verdict.valid
        if not verdict.valid:
            rec["status"] = "invalid path"
            rec["message"] = verdict.reason
        else:
            rec["status"], rec["solved"] = "solved", True
            first = out.time_to_first_solution
            rec["time to first solution"] = float(first if first is not None else rec["time"])
            sc = score_path(problem, out.path)
            rec["solution cost"] = sc["cost"]
            rec["solution length"] = sc["length"]
            rec["solution waypoints"] = sc["waypoints"]
            if spec.simplified:
                restart_clock()  # post-processing has a deadline of its own too
                _post_process(problem, spec, np.asarray(out.path, dtype=float), task, rec)
    rec["wall time"] = time.perf_counter() - t_start
    return rec


def _post_process(problem, spec, path, task: RunTask, rec: dict) -> None:
    t1 = time.perf_counter()
    try:
        smooth = _simplify(problem, spec, path, task.seed)
    except Exception as exc:  # noqa: BLE001 - the raw path stays the result
        rec["message"] = f"simplification failed: {type(exc).__name__}: {exc}"
        return
    rec["simplification time"] = time.perf_counter() - t1
    verdict = check_path(problem, smooth, resolution=task.resolution)
    if not verdict.valid:
        rec["message"] = f"simplified path rejected: {verdict.reason}"
        return
    sc = score_path(problem, smooth)
    rec["simplified solution cost"] = sc["cost"]
    rec["simplified solution length"] = sc["length"]
    if rec["solution cost"]:
        rec["smoothing gain"] = 1.0 - sc["cost"] / rec["solution cost"]


@dataclass
class SweepSummary:
    """What a sweep did: runs asked, already in the database, run now, by status."""

    total: int
    skipped: int
    ran: int
    by_status: dict


def _planner_settings(spec_text: str) -> dict:
    spec = parse_spec(spec_text)
    from baselines.bench.planner import PRESETS

    d = asdict(spec)
    if spec.base in PRESETS:
        kind, sampler, overrides = PRESETS[spec.base]
        d |= {"planner": kind, "sampler": sampler, "overrides": overrides}
    return d


def sweep(
    planners: Sequence[str],
    scenarios: Sequence[tuple[str, str]],
    seeds: Sequence[int],
    db_path: str,
    *,
    time_limit: float,
    max_iterations: int | None = None,
    grace_s: float = 30.0,
    workers: int | None = None,
    ray: str | bool | None = None,
    name: str = "bench",
    resolution: float = 0.05,
    ompl_python: str | None = None,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
) -> SweepSummary:
    """Run every (planner, scenario, seed) not yet in ``db_path``; see the module docstring.

    Args:
        planners: planner specs (:func:`baselines.bench.planner.parse_spec`).
        scenarios: ``(name, file)`` pairs (:func:`baselines.bench.suite.resolve_scenarios`).
        seeds: the seeds.
        db_path: the SQLite file (created if new).
        time_limit: planning budget of each run, s.
        max_iterations: iteration budget of each run (None: none).
        grace_s: a run's process is killed when its set-up, its ``solve`` (with the check)
            or its post-processing takes more than ``time_limit + grace_s`` s. With Ray the
            deadline counts from the run's submission, for the whole run.
        workers, ray: as :func:`baselines.data.parallel.run_tasks`.
        name: sweep name; experiment names are ``name/scenario``.
        progress: a tqdm progress bar on stderr.
    """
    from baselines.bench.db import BenchDB
    from baselines.bench.suite import scenario_info
    from gcm_env.scenario import load_scenario

    for p in planners:
        parse_spec(p)  # a bad spec fails before anything runs
    if not time_limit > 0:
        raise ValueError(f"time_limit must be > 0 s, got {time_limit}")
    cpu = _cpu()
    tasks: list[RunTask] = []
    keys: list[tuple[int, int]] = []
    skipped = 0
    with BenchDB(db_path) as db:
        for scen_name, path in scenarios:
            s = load_scenario(path)
            eid = db.experiment(
                f"{name}/{scen_name}",
                scenario=path,
                info=scenario_info(s),
                timelimit=float(time_limit),
                maxiterations=max_iterations,
                runcount=len(seeds),
                version=_version(),
                cpuinfo=cpu,
                setup={"grace_s": grace_s, "resolution": resolution, "seeds": list(seeds)},
            )
            for spec in planners:
                pid = db.planner(spec, _planner_settings(spec))
                done = db.done(eid, pid)
                for seed in seeds:
                    if seed in done:
                        skipped += 1
                        continue
                    tasks.append(
                        RunTask(
                            spec,
                            path,
                            int(seed),
                            float(time_limit),
                            max_iterations,
                            resolution,
                            ompl_python,
                        )
                    )
                    keys.append((eid, pid))
        by_status: dict[str, int] = {}
        bar = None
        if progress and tasks:
            from tqdm import tqdm

            bar = tqdm(total=len(tasks), desc=f"gcm bench {name}", unit="run", file=sys.stderr)
        results = run_tasks(
            run_one, tasks, workers=workers, ray=ray, timeout_s=time_limit + grace_s
        )
        try:
            for i, result in results:
                rec = _record_of(tasks[i], result, time_limit + grace_s)
                prog = rec.pop("progress", None) or []
                db.add_run(*keys[i], rec, prog)
                by_status[rec["status"]] = by_status.get(rec["status"], 0) + 1
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(by_status, refresh=False)
                if log is not None:
                    t = tasks[i]
                    log(
                        f"{t.planner} {os.path.basename(t.scenario)} seed {t.seed}: "
                        f"{rec['status']} {rec.get('message') or ''}".rstrip()
                    )
        finally:
            results.close()  # Ctrl-C: kill the runs in flight; the finished ones are saved
            if bar is not None:
                bar.close()
    return SweepSummary(len(tasks) + skipped, skipped, sum(by_status.values()), by_status)


def _record_of(task: RunTask, result, kill_after: float) -> dict:
    if isinstance(result, TaskTimeout):
        return {
            "seed": task.seed,
            "status": "timeout",
            "solved": False,
            "wall time": kill_after,
            "message": f"killed after {kill_after:g} s",
        }
    if isinstance(result, TaskError):
        return {
            "seed": task.seed,
            "status": "crash",
            "solved": False,
            "message": str(result),
            "stats": {"traceback": result.traceback},
        }
    return result


def _cpu() -> str:
    """The CPU model (``/proc/cpuinfo``) and core count, for the experiments table."""
    import platform

    model = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            model = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")),
                         model)  # fmt: skip
    except OSError:
        pass
    return f"{model}; {os.cpu_count()} cores"


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"gcm-env {version('gcm-env')}"
    except PackageNotFoundError:
        return "gcm-env (not installed)"
