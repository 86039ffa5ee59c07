"""The ``gcm`` command: the core's subcommands plus ``plan`` and ``plot``.

* ``gcm plan SCENARIO [--seed S] [--time-limit SECONDS] [--neb-iters K]
  [--planner trrt|trrt-mono|atrrt] [--sampler gcm|standard] [--dt 0.1] --out PLAN.json``
  plans start to goal (T-RRT by default), smooths the raw path with ``K`` NEB sweeps,
  time-parameterises it (``--v-max``, ``--a-max``) and writes ``PLAN.json`` atomically.
  Exit codes: 0 with a valid path, 3 when no path was found within the budget (nothing is
  written), 2 on bad input. Ctrl-C stops the search (or the smoothing) and writes the best
  result so far; before T-RRT has a path there is none, and the exit code is 3.
* ``gcm plot PLAN.json --out DIR`` draws the paper's figures for a plan
  (:func:`baselines.plots.plot_plan`).

``PLAN.json`` holds ``scenario`` (name), ``scenario_path``, ``seed``, ``planner``, ``sampler``,
``waypoints`` (M x N x 4: x, y, z in m, yaw in rad; the trajectory sampled every ``dt`` plus
every waypoint of the path, so consecutive samples lie on one checked local path), ``times``
(M, s), ``lambda2`` and ``cost`` (M each), ``path`` (the smoothed waypoints), ``raw_waypoints``
(the planner's path, before smoothing) with ``raw_cost`` and ``raw_lambda2``,
``average_cost`` (gcm-model.md section 3: mean, max, work of raw and smoothed), ``stats``
(planner statistics, smoother statistics, timings ``plan``, ``smooth``, ``total`` in s),
``interrupted`` and ``params`` (everything used).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from baselines.bench.cli import add_bench_commands
from gcm_env import cli as core_cli
from gcm_env.atomic import atomic_write_text

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NO_PATH = 3


# ----------------------------------------------------------------------------- argument types


# Every option has a range (gcm_env.cli.float_in / int_in): out-of-range values are refused
# by argparse, naming the option, before any work is done.
_MAX_INT = 2**63 - 1  # numpy seeds and counters
_positive_float = core_cli.float_in(0.0, 1e6, open_lo=True)
_non_negative_int = core_cli.int_in(0, _MAX_INT)
_positive_int = core_cli.int_in(1, _MAX_INT)
_dt = core_cli.float_in(1e-3, 1e3)  # s: finer would sample a 1000 s trajectory 1e6+ times
_resolution = core_cli.float_in(1e-4, 10.0)  # m of motion between validity checks
_delta = core_cli.float_in(0.0, 100.0, open_lo=True)  # m, the planner's step
_limit = core_cli.float_in(0.0, 1e3, open_lo=True)  # m/s, m/s^2
_neb_iters = core_cli.int_in(0, 1_000_000)


# ----------------------------------------------------------------------------- progress


class _Progress:
    """A progress line on stderr when it is a terminal (tqdm if installed); silent otherwise."""

    def __init__(self, enabled: bool, total: float, desc: str, unit: str) -> None:
        self.enabled = enabled
        self.total = total
        self.desc = desc
        self.unit = unit
        self._bar = None
        self._done = 0.0
        self._plain_last = 0.0
        if not enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            return
        self._bar = tqdm(
            total=total,
            desc=desc,
            unit=unit,
            file=sys.stderr,
            leave=False,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} {unit} {postfix}",
        )

    def update(self, done: float, info: str = "") -> None:
        if not self.enabled:
            return
        done = min(done, self.total)
        if self._bar is not None:
            self._bar.update(done - self._done)
            if info:
                self._bar.set_postfix_str(info, refresh=False)
        else:
            now = time.perf_counter()
            if now - self._plain_last < 0.2:
                return
            self._plain_last = now
            frac = done / self.total if self.total else 1.0
            bar = "#" * int(30 * frac)
            sys.stderr.write(
                f"\r{self.desc}: [{bar:<30}] {done:.1f}/{self.total:.1f} {self.unit} {info}"
            )
            sys.stderr.flush()
        self._done = done

    def close(self) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
        else:
            sys.stderr.write("\r" + " " * 100 + "\r")
            sys.stderr.flush()


class _StopFlag:
    """Turns the first Ctrl-C into a stop request (the second one interrupts as usual)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def __call__(self) -> bool:
        return self.requested

    def _handler(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print("\ngcm plan: stopping (Ctrl-C again to abort) ...", file=sys.stderr)

    def __enter__(self) -> _StopFlag:
        try:
            self._previous = signal.signal(signal.SIGINT, self._handler)
        except ValueError:  # not the main thread: no handler, Ctrl-C interrupts
            self._previous = None
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


# ----------------------------------------------------------------------------- helpers


def sample_trajectory(traj, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Samples every ``dt`` s merged with the waypoint times: ``(times (M,), q (M, N, 4))``.

    Including every waypoint keeps consecutive samples on one local path of the checked path.
    """
    grid, _ = traj.sample(dt)
    ts = np.union1d(np.asarray(grid, dtype=float), np.asarray(traj.times, dtype=float))
    keep = np.concatenate([[True], np.diff(ts) > 1e-9])
    ts = ts[keep]
    ts[-1] = traj.duration
    q = np.asarray(traj.at(ts), dtype=float)
    q[-1] = traj.waypoints[-1]
    return ts, q


def _smooth(problem, raw: np.ndarray, iters: int, rng, show: bool) -> tuple[np.ndarray, dict]:
    """NEB-smooth ``raw``; on Ctrl-C keep the last finished sweep. Returns (path, stats)."""
    from baselines.neb import NEBParams, NEBSmoother

    params = NEBParams(
        resolution=problem.checker.resolution, planar=problem.space.fixed_height is not None
    )
    smoother = NEBSmoother(problem.model, params)
    best = {"path": raw, "iterations": 0}
    bar = _Progress(show, float(iters), "smoothing (NEB)", "sweeps")

    def on_sweep(it: int, res) -> None:
        best["path"] = np.array(res.path)
        best["iterations"] = it
        bar.update(float(it))

    info: dict[str, Any] = {"params": asdict(params), "iterations_requested": iters}
    try:
        res = smoother.smooth(raw, iters, rng, callback=on_sweep)
        path = np.asarray(res.path)
        info.update(
            iterations=res.iterations,
            moves_tried=res.moves_tried,
            moves_applied=res.moves_applied,
            model_calls=res.model_calls,
            interrupted=False,
        )
    except KeyboardInterrupt:
        path = best["path"]
        info.update(iterations=best["iterations"], interrupted=True)
    except ValueError as e:  # the smoother refused the path: keep the raw one
        print(f"gcm plan: warning: smoothing skipped: {e}", file=sys.stderr)
        path = raw
        info.update(iterations=0, interrupted=False, error=str(e))
    finally:
        bar.close()
    return path, info


# ----------------------------------------------------------------------------- plan


def cmd_plan(args: argparse.Namespace) -> int:
    """``gcm plan``: plan, smooth, time-parameterise, write PLAN.json."""
    from baselines.pipeline import build_problem, make_planner
    from baselines.trajectory import TrajectoryLimits, time_parameterise
    from gcm_env.scenario import load_scenario

    t_start = time.perf_counter()
    out = Path(args.out)
    if out.exists() and out.is_dir():
        raise ValueError(f"--out {out} is a directory; expected a file path such as plan.json")
    limits = TrajectoryLimits(v_max=args.v_max, a_max=args.a_max)
    scenario = load_scenario(args.scenario)
    problem = build_problem(scenario, resolution=args.resolution)
    overrides = {} if args.delta is None else {"delta": args.delta}
    planner = make_planner(problem, args.planner, args.sampler, **overrides)
    planner_rng, neb_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(args.seed).spawn(2)
    )
    show = sys.stderr.isatty() and not args.quiet

    # 1. Plan.
    bar = _Progress(show, args.time_limit, f"planning ({args.planner})", "s")

    def on_progress(st) -> None:
        bar.update(st.elapsed, f"it {st.iterations} nodes {st.nodes}")

    with _StopFlag() as stop:
        try:
            result = planner.solve(
                scenario.start,
                scenario.goal,
                time_limit=args.time_limit,
                max_iterations=args.max_iterations,
                rng=planner_rng,
                stop=stop,
                progress=on_progress,
            )
        finally:
            bar.close()
        interrupted = stop.requested
    t_plan = time.perf_counter() - t_start
    stats = result.stats
    if not result.solved:
        print(f"gcm plan: {stats.failure}", file=sys.stderr)
        return EXIT_NO_PATH
    raw = result.path

    # 2. Smooth (never makes the path invalid; re-checked below all the same).
    t0 = time.perf_counter()
    smooth_info: dict[str, Any] = {"iterations_requested": args.neb_iters, "iterations": 0}
    path = raw
    if args.neb_iters > 0 and len(raw) > 2 and not interrupted:
        path, smooth_info = _smooth(problem, raw, args.neb_iters, neb_rng, show)
        interrupted = interrupted or bool(smooth_info.get("interrupted"))
        ok, seg = problem.checker.check_path(path)
        if not ok:
            print(
                f"gcm plan: warning: the smoothed path is invalid at local path {seg}; "
                "writing the raw path",
                file=sys.stderr,
            )
            path = raw
            smooth_info["rejected"] = f"invalid at local path {seg}"
    t_smooth = time.perf_counter() - t0

    # 3. Time-parameterise; the samples are re-checked as a path of their own.
    traj = time_parameterise(path, limits)
    times, waypoints = sample_trajectory(traj, args.dt)
    if not problem.checker.check_path(waypoints)[0]:
        times, waypoints = np.asarray(traj.times, dtype=float), np.array(path)
    ev = problem.model.evaluate(waypoints)
    raw_cost = problem.objective.path_cost(raw)
    final_cost = problem.objective.path_cost(path)
    t_total = time.perf_counter() - t_start

    doc = {
        "scenario": scenario.name,
        "scenario_path": scenario.source,
        "seed": args.seed,
        "planner": args.planner,
        "sampler": args.sampler,
        "waypoints": waypoints,
        "times": times,
        "lambda2": ev.lambda2,
        "cost": ev.cost,
        "path": path,
        "raw_waypoints": raw,
        "raw_cost": result.costs,
        "raw_lambda2": result.lambda2,
        "average_cost": {"raw": raw_cost.to_dict(), "smoothed": final_cost.to_dict()},
        "duration": traj.duration,
        "interrupted": interrupted,
        "stats": {
            "planner": stats.to_dict(),
            "smoother": smooth_info,
            "timings": {"plan": t_plan, "smooth": t_smooth, "total": t_total},
        },
        "params": {
            "planner": planner.params.to_dict(),
            "sampler": _sampler_params(planner.sampler),
            "gcm": asdict(scenario.gcm),
            "trajectory": asdict(limits),
            "resolution": problem.checker.resolution,
            "yaw_weight": problem.space.yaw_weight,
            "dt": args.dt,
            "time_limit": args.time_limit,
            "max_iterations": args.max_iterations,
            "neb_iters": args.neb_iters,
        },
    }
    atomic_write_text(out, json.dumps(core_cli.json_safe(doc), allow_nan=False))
    print(
        f"wrote {out}: {len(raw)} raw waypoints in {t_plan:.2f} s "
        f"({stats.iterations} iterations, {stats.nodes} nodes), average cost "
        f"{raw_cost.mean:.3f} raw -> {final_cost.mean:.3f} after "
        f"{smooth_info.get('iterations', 0)} NEB sweeps, trajectory {traj.duration:.1f} s"
        + (" (interrupted: best so far)" if interrupted else "")
    )
    return EXIT_OK


def _sampler_params(sampler) -> dict:
    name = type(sampler).__name__
    d: dict[str, Any] = {"name": name}
    for key in ("D", "r_in"):
        if hasattr(sampler, key):
            d[key] = getattr(sampler, key)
    return d


# ----------------------------------------------------------------------------- plot


def cmd_plot(args: argparse.Namespace) -> int:
    """``gcm plot``: the paper's figures for a plan."""
    from baselines.plots import plot_plan

    plan = Path(args.plan)
    if not plan.exists():
        raise ValueError(f"{plan}: no such plan file")
    files = plot_plan(plan, args.out)  # validates the plan's schema, sizes and the folder
    for f in files:
        print(f"wrote {f}")
    return EXIT_OK


# ----------------------------------------------------------------------------- parser


def add_commands(parser: argparse.ArgumentParser) -> None:
    """Add ``plan`` and ``plot`` to a parser from :func:`gcm_env.cli.build_parser`."""
    from baselines.pipeline import PLANNERS, SAMPLERS

    sub = getattr(parser, "subcommands", None)
    if sub is None:
        raise TypeError("expected the parser of gcm_env.cli.build_parser() (parser.subcommands)")

    p = sub.add_parser("plan", help="plan a path from start to goal, smooth it, write PLAN.json")
    core_cli.add_scenario_argument(p)
    p.add_argument("--seed", type=_non_negative_int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--time-limit",
        type=_positive_float,
        default=60.0,
        metavar="SECONDS",
        help="planning budget in wall-time seconds (default 60)",
    )
    p.add_argument(
        "--max-iterations",
        type=_positive_int,
        default=None,
        help="planning budget in iterations (default: none; AT-RRT: 1e6)",
    )
    p.add_argument(
        "--neb-iters",
        type=_neb_iters,
        default=10,
        metavar="K",
        help="NEB smoothing sweeps (default 10; 0 keeps the raw path)",
    )
    p.add_argument(
        "--planner", choices=PLANNERS, default="trrt", help="default trrt (bidirectional)"
    )
    p.add_argument(
        "--sampler", choices=SAMPLERS, default="gcm", help="shooting function (default gcm)"
    )
    p.add_argument(
        "--delta", type=_delta, default=None, help="step: largest robot motion, m (0.75)"
    )
    p.add_argument(
        "--resolution",
        type=_resolution,
        default=0.05,
        help="validity checking resolution, m of motion of any robot (default 0.05)",
    )
    p.add_argument("--dt", type=_dt, default=0.1, help="trajectory sampling step, s [0.001, 1000]")
    p.add_argument("--v-max", type=_limit, default=1.0, help="robot speed limit, m/s")
    p.add_argument("--a-max", type=_limit, default=1.0, help="acceleration limit, m/s^2")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, metavar="PLAN.json", help="output plan file")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("plot", help="draw a plan's paths, cost and adjacency along the path")
    p.add_argument("plan", metavar="PLAN.json", help="a plan written by `gcm plan`")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder for the PNG files")
    p.set_defaults(func=cmd_plot)
    add_bench_commands(sub)


def build_parser() -> argparse.ArgumentParser:
    """The full ``gcm`` parser: the core's subcommands plus ``plan`` and ``plot``."""
    parser = core_cli.build_parser()
    add_commands(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gcm`` console script; returns the exit code."""
    return core_cli.main(argv, parser=build_parser())


if __name__ == "__main__":
    raise SystemExit(main())
