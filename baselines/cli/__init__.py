"""The ``gcm`` command: the core's subcommands plus ``plan`` and ``plot``.

* ``gcm plan SCENARIO [--seed S] [--time-limit SECONDS] [--neb-iters K] [--shortcut-iters K]
  [--shortcut-rounds R] [--margin M] [--planner trrt|trrt-mono|trrt-single|atrrt] [--sampler
  gcm|standard] [--dt 0.1] --out PLAN.json`` runs :func:`baselines.planning.pipeline.run_pipeline`:
  plans start to goal (T-RRT by default) keeping ``--margin`` m from the bounds, smooths with ``K``
  NEB sweeps, shortcuts, builds a continuous-velocity trajectory (``--v-max``, ``--a-max``) and
  writes ``PLAN.json`` atomically. ``--time-limit`` bounds the whole command (compilation aside):
  planning, smoothing and shortcutting share what is left of it after loading and the time measured
  for the path costs and the trajectory that follow (``params.time_limit`` in the plan is that
  share, ``params.command_time_limit`` the option). ``--out`` is checked before any planning. Exit
  codes: 0 with a valid path, 3 when no path was found within the budget (nothing is written), 2 on
  bad input (a goal that is the start included: nothing to plan). The first Ctrl-C (at any stage up
  to the write) stops the stage in progress and writes the best result so far; before T-RRT has a
  path there is none, and the exit code is 3.
* ``gcm plot PLAN.json --out DIR`` draws the paper's figures for a plan
  (:func:`baselines.planning.plots.plot_plan`).

``PLAN.json`` holds ``scenario`` (name), ``scenario_path``, ``seed``, ``planner``, ``sampler``,
``waypoints`` (M x N x 4: x, y, z in m, yaw in rad; the trajectory sampled every ``dt`` plus
the time of every path waypoint or corner-blend middle, re-checked as a path; ``samples`` says
whether they are trajectory samples), ``times`` (M, s), ``duration``, ``lambda2`` and ``cost``
(M each), ``path`` (the final geometric path), ``smoothed_path`` (after NEB alone),
``raw_waypoints`` (the planner's path) with ``raw_cost`` and ``raw_lambda2``, ``average_cost``
(docs/gcm-model.md section 3: mean, max, work of ``raw``, ``smoothed`` and ``path``), ``stats``
(``planner``, ``smoother``, ``shortcut`` rounds, ``trajectory``, timings ``plan``, ``smooth``,
``shortcut``, ``trajectory``, ``total`` in s), ``interrupted`` and ``params`` (everything used).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

# Before numpy loads OpenBLAS (the `gcm` command imports this module first). The model solves
# one small N x N eigenproblem per configuration, and OpenBLAS's threads only contend for them:
# with 2 threads on a loaded 2-core machine a 100 x 100 eigvalsh took 10 ms, with one 1 ms.
# Worker processes (gcm bench, gcm demos) inherit it. A value set by the user is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from baselines.cli.bench import add_bench_commands
from baselines.cli.demos import add_demos_command
from baselines.cli.evaluate import add_evaluate_command
from baselines.planning import defaults
from gcm_env import cli as core_cli
from gcm_env.argtypes import float_in, int_in
from gcm_env.atomic import atomic_write_text
from gcm_env.jsonsafe import json_safe

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NO_PATH = 3


# ----------------------------------------------------------------------------- argument types


# Every option has a range (gcm_env.argtypes.float_in / int_in): out-of-range values are refused
# by argparse, naming the option, before any work is done.
_MAX_INT = 2**63 - 1  # numpy seeds and counters
_positive_float = float_in(0.0, 1e6, open_lo=True)
_non_negative_int = int_in(0, _MAX_INT)
_positive_int = int_in(1, _MAX_INT)
_dt = float_in(1e-3, 1e3)  # s: finer would sample a 1000 s trajectory 1e6+ times
_resolution = float_in(1e-4, 10.0)  # m of motion between validity checks
_delta = float_in(0.0, 100.0, open_lo=True)  # m, the planner's step
_limit = float_in(0.0, 1e3, open_lo=True)  # m/s, m/s^2
_neb_iters = int_in(0, 1_000_000)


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


# ----------------------------------------------------------------------------- plan


class _StageProgress:
    """One progress bar per pipeline stage (``plan`` in s, ``smooth`` sweeps, ``shortcut``)."""

    LABELS = {"plan": "planning", "smooth": "smoothing (NEB)", "shortcut": "shortcutting"}
    UNITS = {"plan": "s", "smooth": "sweeps", "shortcut": "attempts"}

    def __init__(self, show: bool, planner: str) -> None:
        self.show = show
        self.planner = planner
        self.stage: str | None = None
        self.bar: _Progress | None = None

    def __call__(self, stage: str, done: float, total: float | None, info: str) -> None:
        if stage != self.stage:
            self.close()
            label = self.LABELS.get(stage, stage)
            if stage == "plan":
                label = f"{label} ({self.planner})"
            self.bar = _Progress(self.show, float(total or 0.0), label, self.UNITS.get(stage, ""))
            self.stage = stage
        self.bar.update(done, info)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _refuse_still_fleet(scenario) -> None:
    """``ValueError`` (one line) when the goal is the start: there is no motion to plan, and a
    plan of one waypoint is no trajectory (``gcm plot`` needs two)."""
    start, goal = np.asarray(scenario.start), np.asarray(scenario.goal)
    dyaw = np.abs((goal[:, 3] - start[:, 3] + np.pi) % (2 * np.pi) - np.pi)
    if np.max(np.abs(goal[:, :3] - start[:, :3])) <= 1e-9 and np.max(dyaw) <= 1e-9:
        where = scenario.source or scenario.name
        raise ValueError(f"{where}: fleet.goal is fleet.start: nothing to plan")


_MIN_PIPELINE_SHARE = 0.25  # of --time-limit, whatever the estimate of the rest


def _epilogue_s(problem, budget: float, limits, dt: float) -> float:
    """Seconds to keep out of the pipeline's budget for the work after it: PLAN.json's
    trajectory samples (re-checked against the scenario's bounds and evaluated). The pipeline
    keeps its own share for the time law and the path costs. Estimated as configurations
    (two per ``resolution`` of the longest robot's straight line for the re-check, a sample
    every ``dt`` s of a trajectory 1.5 times as long as that line at ``v_max``) times the
    measured time of one; at most 3/4 of the budget."""
    from baselines.planning.pipeline import seconds_per_configuration

    sc = problem.scenario
    per_config = seconds_per_configuration(problem.model, sc.start)
    reach = float(np.max(np.linalg.norm(sc.goal[:, :3] - sc.start[:, :3], axis=1)))
    n = 2 * reach / problem.checker.resolution + 1.5 * reach / (limits.v_max * dt)
    return min((1.0 - _MIN_PIPELINE_SHARE) * budget, per_config * n)


def cmd_plan(args: argparse.Namespace) -> int:
    """``gcm plan``: parse, run :func:`baselines.planning.pipeline.run_pipeline`, write PLAN.json.

    ``--time-limit`` bounds the whole command from here (compilation aside): loading and
    building the problem count, and the pipeline's budget (planning, NEB, shortcutting) leaves
    out the time measured for what follows it (:func:`_epilogue_s`). The output is checked for
    writability before any work. The first Ctrl-C (at any stage, up to the write) stops the
    stage in progress and writes the best result so far.
    """
    from dataclasses import replace

    from baselines.planning.pipeline import PipelineConfig, run_pipeline, warm_up
    from baselines.planning.trajectory import TrajectoryLimits
    from gcm_env.atomic import check_writable
    from gcm_env.scenario import load_scenario

    t_command = time.perf_counter()
    out = Path(args.out)
    check_writable(out, make_folders=True)  # before planning: a bad --out fails at once
    config = PipelineConfig(
        planner=args.planner,
        sampler=args.sampler,
        time_limit=args.time_limit,
        max_iterations=args.max_iterations,
        neb_iters=args.neb_iters,
        shortcut_iters=args.shortcut_iters,
        shortcut_rounds=args.shortcut_rounds,
        margin=args.margin,
        resolution=args.resolution,
        limits=TrajectoryLimits(v_max=args.v_max, a_max=args.a_max),
        planner_overrides={} if args.delta is None else {"delta": args.delta},
        guide=False if getattr(args, "no_guide", False) else None,
        formation={"auto": None, "on": True, "off": False}[getattr(args, "formation", "auto")],
    )
    scenario = load_scenario(args.scenario)
    _refuse_still_fleet(scenario)
    problem = config.build_problem(scenario)
    t_command += warm_up(problem, config)  # compiling is not the command's time
    if config.time_limit is not None:
        reserve = _epilogue_s(problem, config.time_limit, config.limits, args.dt)
        left = config.time_limit - (time.perf_counter() - t_command) - reserve
        config = replace(config, time_limit=max(left, _MIN_PIPELINE_SHARE * config.time_limit))
    show = sys.stderr.isatty() and not args.quiet
    bars = _StageProgress(show, args.planner)
    with _StopFlag() as stop:  # held through the write: one Ctrl-C never loses a found plan
        try:
            res = run_pipeline(problem, config, seed=args.seed, stop=stop, progress=bars)
        finally:
            bars.close()
        if not res.solved:
            print(f"gcm plan: {res.failure}", file=sys.stderr)
            return EXIT_NO_PATH
        doc = _plan_document(args, scenario, problem, config, res)
        atomic_write_text(out, json.dumps(json_safe(doc), allow_nan=False))
    st = res.stats
    print(
        f"wrote {out}: {len(res.raw)} raw waypoints in {st['timings']['plan']:.2f} s "
        f"({st['planner']['iterations']} iterations, {st['planner']['nodes']} nodes), average "
        f"cost {st['costs']['raw']['mean']:.3f} raw -> {st['costs']['smoothed']['mean']:.3f} "
        f"after NEB -> {st['costs']['path']['mean']:.3f} after shortcuts, trajectory "
        f"{res.trajectory.duration:.1f} s"
        + (" (interrupted: best so far)" if res.interrupted else "")
    )
    return EXIT_OK


def _plan_document(args, scenario, problem, config, res) -> dict:
    """The PLAN.json content of a solved pipeline result."""
    traj = res.trajectory
    times, waypoints = sample_trajectory(traj, args.dt)
    samples = "trajectory"
    # With corner blends the samples, joined by straight lines, are re-checked against the
    # scenario's own bounds (the chords of a blend lie within it, but are checked all the same).
    # Without, every sample lies on a checked local path and the waypoints are among the
    # samples, so each chord is a piece of a checked local path: nothing new to check.
    blended = getattr(traj, "info", {}).get("blends", 0) > 0
    if blended and not problem.bounds_checker.check_path(waypoints)[0]:
        times, waypoints = np.asarray(traj.times, dtype=float), np.array(traj.waypoints)
        samples = "path (the trajectory samples failed the re-check)"
    # lambda2 and cost only: no Fiedler vectors, no adjacency (for N > 12 an eigh with vectors
    # costs three eigvalsh)
    lambda2, cost, _ = problem.model.evaluate_state(waypoints)
    plan = res.plan
    return {
        "scenario": scenario.name,
        "scenario_path": scenario.source,
        "seed": args.seed,
        "planner": args.planner,
        "sampler": args.sampler,
        "waypoints": waypoints,
        "times": times,
        "samples": samples,
        "lambda2": lambda2,
        "cost": cost,
        "path": res.path,
        "smoothed_path": res.smoothed,
        "raw_waypoints": res.raw,
        "raw_cost": plan.costs,
        "raw_lambda2": plan.lambda2,
        "average_cost": {
            "raw": res.stats["costs"]["raw"],
            "smoothed": res.stats["costs"]["smoothed"],
            "path": res.stats["costs"]["path"],
        },
        "duration": traj.duration,
        "interrupted": res.interrupted,
        "stats": {k: v for k, v in res.stats.items() if k not in ("params", "costs")},
        "params": {
            **res.stats["params"],
            "sampler": _sampler_params(_planner_sampler(problem, config)),
            "gcm": asdict(scenario.gcm),
            "trajectory": asdict(config.limits),
            "yaw_weight": problem.space.yaw_weight,
            "dt": args.dt,
            "command_time_limit": args.time_limit,  # time_limit: the pipeline's share of it
        },
    }


def _planner_sampler(problem, config):
    """The sampler the pipeline's planner used (for the plan file's parameters).

    On a planar scenario with the guide on, a :class:`~baselines.planning.guide.GuidedSampler`
    around the named sampler, and for a large fleet a
    :class:`~baselines.planning.sampling.FormationSampler` around that (as
    :func:`~baselines.planning.pipeline.make_planner` builds them).
    """
    from baselines.planning.pipeline import wrapped_sampler
    from baselines.planning.sampling import make_sampler

    base = make_sampler(config.sampler, problem.space, problem.scenario.gcm)
    return wrapped_sampler(
        problem, base, guide=config.planner_guide(), formation=config.planner_formation()
    )


def _sampler_params(sampler) -> dict:
    from baselines.planning.sampling import FormationSampler

    name = type(sampler).__name__
    d: dict[str, Any] = {"name": name}
    for key in ("D", "r_in"):
        if hasattr(sampler, key):
            d[key] = getattr(sampler, key)
    if hasattr(sampler, "base"):  # the planar guide or the formation around another sampler
        d["base"] = _sampler_params(sampler.base)
        if isinstance(sampler, FormationSampler):
            d["formation"] = sampler.params.to_dict()
        else:
            d["guide"] = sampler.params.to_dict()
            d["guide"].update(spacing=list(sampler.spacing), lateral=sampler.lateral)
    return d


# ----------------------------------------------------------------------------- plot


def cmd_plot(args: argparse.Namespace) -> int:
    """``gcm plot``: the paper's figures for a plan."""
    from baselines.planning.plots import plot_plan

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
    from baselines.planning.pipeline import PLANNERS, SAMPLERS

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
        help="wall-time budget of the whole command: planning, NEB and shortcutting share what "
        "the rest leaves of it (default 60 s)",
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
        default=defaults.NEB_ITERS,
        metavar="K",
        help="NEB smoothing sweeps (default %(default)s; 0 keeps the raw path)",
    )
    p.add_argument(
        "--shortcut-iters",
        type=int_in(0, 1_000_000),
        default=defaults.SHORTCUT_ITERS,
        metavar="K",
        help="shortcut attempts per round (default %(default)s; 0: no shortcutting)",
    )
    p.add_argument(
        "--shortcut-rounds",
        type=int_in(0, 1000),
        default=defaults.SHORTCUT_ROUNDS,
        metavar="R",
        help="rounds of shortcutting, each followed by NEB (default %(default)s)",
    )
    p.add_argument(
        "--margin",
        type=float_in(0.0, 10.0),
        default=defaults.MARGIN,
        metavar="M",
        help="clearance kept from every bound, m (default %(default)s; 0: plan up to the bounds)",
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
        "--no-guide",
        action="store_true",
        help="planar scenarios: plan without the workspace guide (baselines/planning/guide.py)",
    )
    p.add_argument(
        "--formation",
        choices=("auto", "on", "off"),
        default="auto",
        help="mix the fleet's own formation, moved elsewhere, into the samples "
        "(baselines/planning/sampling.py FormationSampler); auto: from 16 robots on",
    )
    p.add_argument(
        "--resolution",
        type=_resolution,
        default=defaults.RESOLUTION,
        help="validity checking resolution, m of motion of any robot (default %(default)s)",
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
    add_evaluate_command(sub)
    add_demos_command(sub)
    add_bench_commands(sub)


def build_parser() -> argparse.ArgumentParser:
    """The full ``gcm`` parser: the core's subcommands plus ``plan`` and ``plot``."""
    parser = core_cli.build_parser()
    add_commands(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gcm`` console script; returns the exit code."""
    return core_cli.main(argv, parser=build_parser())
