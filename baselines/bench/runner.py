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
from dataclasses import asdict, dataclass

import numpy as np

from baselines.bench.check import check_path, score_path
from baselines.bench.db import plain_json
from baselines.bench.planner import as_output, make_bench_planner, parse_spec
from baselines.data.parallel import TaskError, TaskTimeout, restart_clock, run_tasks
from baselines.planning.defaults import RESOLUTION

__all__ = ["Judge", "RunTask", "SweepSummary", "check_loadable", "run_one", "sweep"]


@dataclass(frozen=True)
class RunTask:
    """One run: a planner spec on a scenario file with a seed and budgets."""

    planner: str
    scenario: str
    seed: int
    time_limit: float
    max_iterations: int | None = None
    resolution: float = RESOLUTION
    ompl_python: str | None = None


def _simplify_config(spec):
    """The :class:`~baselines.planning.simplify.SimplifyConfig` a post-processed spec asks for."""
    from baselines.planning.neb import NEBParams
    from baselines.planning.simplify import SimplifyConfig

    return SimplifyConfig(
        neb_iters=spec.neb_iters,
        shortcut_rounds=SimplifyConfig.shortcut_rounds if spec.shortcut else 0,
        neb=NEBParams.paper() if spec.neb_paper else NEBParams(),
    )


def _simplify(problem, spec, path: np.ndarray, seed: int) -> np.ndarray:
    """The pipeline's simplifier as the spec asks; the seed's own streams.

    :func:`baselines.planning.simplify.simplify` on the problem's own checker (the planner's
    margin and resolution) and objective, as ``gcm plan`` runs it: ``+nebK`` is K NEB sweeps;
    ``+shortcut`` adds the pipeline's shortcut rounds (each followed by the spec's NEB sweeps)
    and its last pass. A stage that refuses the path (one that enters the margin, say) fails
    the simplification with its reason.
    """
    from baselines.planning.simplify import simplify

    out = simplify(
        problem,
        path,
        _simplify_config(spec),
        np.random.default_rng([seed, 1]),
        np.random.default_rng([seed, 2]),
    )
    if out.errors:
        raise ValueError("; ".join(out.errors))
    return out.path


def run_one(task: RunTask) -> dict:
    """Run ``task`` (in a worker process); returns the run's record (the ``runs`` columns of
    :mod:`baselines.bench.db`) with the returned ``"path"`` and, for a post-processed spec,
    ``"simplified path"``, which the sweep's parent checks and scores (:class:`Judge`).

    An exception of the planner is recorded as a crash; the parent's check decides success.
    """
    import multiprocessing as mp

    from baselines.planning.pipeline import build_problem

    if mp.parent_process() is not None:  # a worker: its own process group, killed as a whole
        os.setpgid(0, 0)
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
        st = dict(out.stats)
        rec["time"] = float(out.time if out.time is not None else wall)
        first = out.time_to_first_solution
        rec["first"] = float(first) if first is not None else None
        path = None if out.path is None else np.asarray(out.path, dtype=float)
        progress = list(out.progress or [])
    except Exception as exc:  # noqa: BLE001 - a failing planner is a result of the sweep
        rec["message"] = f"{type(exc).__name__}: {exc}"
        rec["stats"] = {"traceback": traceback.format_exc()}
        rec["wall time"] = time.perf_counter() - t_start
        return rec
    rec["status"] = "returned"
    rec["iterations"] = st.get("iterations")
    rec["graph states"] = st.get("nodes")
    acc, att = st.get("accepted_extensions"), st.get("extension_attempts")
    rec["accepted extensions"], rec["extension attempts"] = acc, att
    rec["samples"], rec["valid samples"] = st.get("samples"), st.get("valid_samples")
    rec["stats"] = plain_json(st)  # a set or an object in the statistics is no crash
    rec["progress"] = progress
    rec["path"] = path
    if path is None:
        rec["message"] = st.get("failure") or st.get("stop_reason") or ""
    elif spec.simplified and check_path(problem, path, resolution=task.resolution).valid:
        # the planner's own process decides only whether post-processing is worth doing; the
        # parent checks both paths again
        from baselines.planning.simplify import warm_up

        warm_up(problem, _simplify_config(spec))  # compiling is neither timed nor killed
        restart_clock()  # post-processing has a deadline of its own too
        t1 = time.perf_counter()
        try:
            rec["simplified path"] = _simplify(problem, spec, path, task.seed)
            rec["simplification time"] = time.perf_counter() - t1
        except Exception as exc:  # noqa: BLE001 - the raw path stays the result
            rec["message"] = f"simplification failed: {type(exc).__name__}: {exc}"
    rec["wall time"] = time.perf_counter() - t_start
    return rec


def _ratio(num, den) -> float | None:
    try:
        return float(num) / float(den) if num is not None and den else None
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        return None


class Judge:
    """The sweep parent's check and score of the paths its runs return.

    The problem is built here, in the parent, from the scenario file before any run starts: a
    planner can change whatever it is handed (``problem.scenario``, the model, the file), and
    none of it reaches this copy.

    Args:
        scenario: the scenario file.
        resolution: the check's resolution, m.
    """

    def __init__(self, scenario: str, resolution: float) -> None:
        from baselines.planning.pipeline import build_problem

        self.problem = build_problem(scenario, resolution=resolution)
        self.resolution = resolution

    def __call__(self, rec: dict) -> dict:
        """Turn a :func:`run_one` record into the row to store (paths checked and dropped)."""
        rec = dict(rec)
        path = rec.pop("path", None)
        smooth = rec.pop("simplified path", None)
        first = rec.pop("first", None)
        rec["acceptance rate"] = _ratio(
            rec.get("accepted extensions"), rec.get("extension attempts")
        )
        rec["valid sample rate"] = _ratio(rec.get("valid samples"), rec.get("samples"))
        if rec["status"] != "returned":
            return rec
        if path is None:
            rec["status"] = "no path"
            return rec
        verdict = check_path(self.problem, path, resolution=self.resolution)
        rec["valid"] = verdict.valid
        if not verdict.valid:
            rec["status"], rec["message"] = "invalid path", verdict.reason
            return rec
        rec["status"], rec["solved"] = "solved", True
        rec["time to first solution"] = first if first is not None else rec["time"]
        sc = score_path(self.problem, path)
        rec["solution cost"] = sc["cost"]
        rec["solution length"] = sc["length"]
        rec["solution waypoints"] = sc["waypoints"]
        if smooth is not None:
            verdict = check_path(self.problem, smooth, resolution=self.resolution)
            if not verdict.valid:
                rec["message"] = f"simplified path rejected: {verdict.reason}"
                rec.pop("simplification time", None)
                return rec
            sc = score_path(self.problem, smooth)
            rec["simplified solution cost"] = sc["cost"]
            rec["simplified solution length"] = sc["length"]
            if rec["solution cost"]:
                rec["smoothing gain"] = 1.0 - sc["cost"] / rec["solution cost"]
        return rec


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
    resolution: float = RESOLUTION,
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

    if not time_limit > 0:
        raise ValueError(f"time_limit must be > 0 s, got {time_limit}")
    check_loadable(planners)  # a bad spec fails before anything runs
    cpu = _cpu()
    tasks: list[RunTask] = []
    keys: list[tuple[int, int]] = []
    judges: dict[str, Judge] = {}
    skipped = 0
    with BenchDB(db_path) as db:
        for scen_name, path in scenarios:
            s = load_scenario(path)
            judges[path] = Judge(path, resolution)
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
                rec = _record_of(tasks[i], result, time_limit + grace_s, judges[tasks[i].scenario])
                _add_run(db, keys[i], rec)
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


def _add_run(db, key: tuple[int, int], rec: dict) -> None:
    """Store ``rec``; a record the database refuses is stored as the run's crash."""
    import sqlite3

    prog = rec.pop("progress", None) or []
    try:
        db.add_run(*key, rec, prog)
    except (sqlite3.Error, TypeError, ValueError, OverflowError) as exc:
        crash = {"seed": rec["seed"], "status": "crash", "solved": False,
                 "message": f"the run's record could not be stored: {type(exc).__name__}: {exc}",
                 "wall time": rec.get("wall time")}  # fmt: skip
        db.add_run(*key, crash)
        rec["status"] = "crash"  # for the caller's counts


def check_loadable(planners: Sequence[str]) -> None:
    """Every spec parses and every ``module:Class`` imports and instantiates, else ValueError.

    The user modules are loaded in a worker process, as the runs will load them, never in the
    sweep's parent (whose copy of each problem judges the runs).
    """
    specs = [parse_spec(p) for p in planners]
    users = list(dict.fromkeys(s.text for s in specs if ":" in s.base))
    if not users:
        return
    for i, result in run_tasks(_probe_spec, users, workers=1, timeout_s=_PROBE_S):
        if isinstance(result, TaskTimeout):
            raise ValueError(f"planner spec {users[i]!r}: loading took over {_PROBE_S:g} s")
        if isinstance(result, TaskError):
            raise ValueError(f"planner spec {users[i]!r}: cannot be loaded: {result}")
        if result is not None:
            raise ValueError(result)


_PROBE_S = 120.0  # s to import and instantiate a user's planner class


def _probe_spec(text: str) -> str | None:
    """In a worker: load the spec's planner; the error in one line, or None."""
    try:
        make_bench_planner(parse_spec(text))
    except ValueError as exc:
        return str(exc)
    except Exception as exc:  # noqa: BLE001 - any failure to load is the user's bad input
        return f"planner spec {text!r}: cannot be loaded: {type(exc).__name__}: {exc}"
    return None


def _record_of(task: RunTask, result, kill_after: float, judge: Judge) -> dict:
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
    if not isinstance(result, dict) or result.get("status") not in ("returned", "crash"):
        return {"seed": task.seed, "status": "crash", "solved": False,
                "message": f"the run returned {type(result).__name__}, not a record"}  # fmt: skip
    return judge(result)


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
