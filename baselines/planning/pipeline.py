"""Wiring and the one planning chain: scenario -> problem -> plan -> NEB -> shortcut -> trajectory.

* :func:`build_problem`: the model, the planner's space (the bounds shrunk by a clearance
  ``margin``), its validity checker and cost objective, for one scenario.
* :func:`make_planner`, :func:`plan_once`, :func:`plan_result`: one raw path (the benchmarks'
  and ``gcm bench``'s entry).
* :func:`run_pipeline` with :class:`PipelineConfig`: the whole chain ``gcm plan`` and the expert
  policy run: plan, :func:`~baselines.planning.simplify.simplify` (NEB and shortcuts, with the
  planner's own checker and objective, so every stage accepts exactly what the planner
  accepts), time law; one wall budget covers all stages.

Endpoints closer than ``margin`` to a bound (an expert planning from the fleet's actual state)
are moved straight inside the margin (:func:`into_margin`); the path keeps the original endpoint
and its first (last) local path is that short move, checked against the scenario's own bounds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from baselines.planning import simplify as _simplify
from baselines.planning.atrrt import ATRRT, ATRRTParams
from baselines.planning.cost import GCMObjective
from baselines.planning.defaults import MARGIN, RESOLUTION
from baselines.planning.guide import GuidedSampler, GuideParams
from baselines.planning.sampling import (
    FormationParams,
    FormationSampler,
    Sampler,
    formation_params,
    make_sampler,
)
from baselines.planning.simplify import SimplifyConfig, simplify
from baselines.planning.space import FleetSpace, wrap_angle
from baselines.planning.trajectory import (
    Trajectory,
    TrajectoryLimits,
    TrajectoryTimeout,
    blended_trajectory,
    time_parameterise,
)
from baselines.planning.trrt import TRRT, PlannerStats, PlanResult, TRRTParams
from baselines.planning.validity import ValidityChecker
from gcm_env.connectivity import GCMModel
from gcm_env.scenario import Scenario, load_scenario

PLANNERS = ("trrt", "trrt-mono", "trrt-single", "atrrt")
# A time-limited run: one path cost takes at most this share of the budget (the sample count is
# capped to fit, GCMObjective.capped), and the stages before the time law leave it what its
# corner checks and the three path costs of the stats were measured to need, at least
# EPILOGUE_MIN_SHARE (the blend's own arithmetic grows with the fleet too) and at most
# EPILOGUE_SHARE of the budget (past its own deadline the trajectory stops at every waypoint).
PATH_COST_SHARE = 0.02
EPILOGUE_MIN_SHARE = 0.1
EPILOGUE_SHARE = 0.5
SAMPLERS = ("gcm", "standard")


@dataclass
class Problem:
    """Everything a planner needs for one scenario.

    ``space``, ``checker`` and ``objective`` are the planner's: their bounds are the scenario's
    shrunk by ``margin`` on the free axes (:func:`build_problem` builds them; ``margin``
    records what ``space`` was built with, so it has no default of its own).
    ``bounds_checker`` checks the scenario's own bounds (the model's hard requirements); it is
    the ``checker`` itself when ``margin`` is 0.
    """

    scenario: Scenario
    model: GCMModel
    space: FleetSpace
    checker: ValidityChecker
    objective: GCMObjective
    margin: float
    bounds_checker: ValidityChecker | None = None

    def __post_init__(self) -> None:
        if self.bounds_checker is None:
            self.bounds_checker = self.checker


def margin_space(scenario: Scenario, margin: float, yaw_weight: float = 0.1) -> FleetSpace:
    """The scenario's fleet space with its bounds shrunk by ``margin`` m on the free axes.

    Planar scenarios keep their z bounds (robots stay on their plane). Raises ``ValueError``
    naming the margin when nothing is left of an axis.
    """
    if not (math.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin = {margin!r} must be finite and >= 0 m")
    full = FleetSpace.from_scenario(scenario, yaw_weight=yaw_weight)
    if margin == 0:
        return full
    shrink = np.full(3, float(margin))
    if full.fixed_height is not None:
        shrink[2] = 0.0
    lo, hi = full.lo + shrink, full.hi - shrink
    if not np.all(lo[: full.free_axes] < hi[: full.free_axes]):
        raise ValueError(
            f"margin = {margin} m leaves no room inside the bounds "
            f"{full.lo.tolist()}..{full.hi.tolist()} of {scenario.name!r}"
        )
    return replace(full, lo=lo, hi=hi)


def build_problem(
    scenario: Scenario | str,
    *,
    margin: float = MARGIN,
    resolution: float = RESOLUTION,
    yaw_weight: float = 0.1,
    edge_cost: str = "integral",
) -> Problem:
    """Build the model, space, checker and objective of a scenario (or a scenario name/path).

    Args:
        scenario: a scenario, or its name or file path.
        margin: clearance the planner keeps from every bound, m (x, y and z; x, y on a planar
            scenario); 0 plans in the scenario's own bounds (the paper's setting). Default
            :data:`~baselines.planning.defaults.MARGIN`.
        resolution: validity checking resolution, m of motion of any robot (default
            :data:`~baselines.planning.defaults.RESOLUTION`).
        yaw_weight: weight of yaw in the metric, m/rad.
        edge_cost: ``"integral"`` or ``"work"`` (:class:`~baselines.planning.cost.GCMObjective`).
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    model = GCMModel.from_scenario(scenario)
    space = margin_space(scenario, margin, yaw_weight)
    checker = ValidityChecker(model, space, resolution=resolution)
    objective = GCMObjective(model, space, edge_cost=edge_cost)
    bounds_checker = None
    if margin > 0:
        full = FleetSpace.from_scenario(scenario, yaw_weight=yaw_weight)
        bounds_checker = ValidityChecker(model, full, resolution=resolution)
    return Problem(scenario, model, space, checker, objective, float(margin), bounds_checker)


def guided(guide: bool | GuideParams | None, space: FleetSpace) -> GuideParams | None:
    """The guide settings a planner on ``space`` uses: ``guide`` None means planar only.

    ``True`` or ``None`` on a planar space: :class:`~baselines.planning.guide.GuideParams` defaults;
    a ``GuideParams``: those (planar spaces only); ``False``, or any 3D space: no guide.
    """
    if space.fixed_height is None or guide is False:
        return None
    return guide if isinstance(guide, GuideParams) else GuideParams()


def wrapped_sampler(
    problem: Problem,
    base: Sampler,
    *,
    guide: bool | GuideParams | None = None,
    formation: bool | FormationParams | None = None,
) -> Sampler:
    """``base`` as :func:`make_planner` wraps a sampler given by name: in the planar guide's
    :class:`~baselines.planning.guide.GuidedSampler` (:func:`guided`), then in the
    :class:`~baselines.planning.sampling.FormationSampler` of a large fleet
    (:func:`~baselines.planning.sampling.formation_params`)."""
    smp = base
    gp = guided(guide, problem.space)
    if gp is not None and gp.fraction > 0:
        smp = GuidedSampler(smp, problem.model, problem.space, gp)
    fp = formation_params(formation, problem.space.n_robots)
    if fp is not None and fp.share > 0:
        smp = FormationSampler(smp, problem.space, fp)
    return smp


def make_planner(
    problem: Problem,
    planner: str = "trrt",
    sampler: str | Sampler = "gcm",
    params: TRRTParams | ATRRTParams | None = None,
    *,
    guide: bool | GuideParams | None = None,
    formation: bool | FormationParams | None = None,
    **overrides,
) -> TRRT:
    """A planner by name: ``trrt`` (bidirectional T-RRT, Luby restarts), ``trrt-mono``,
    ``trrt-single`` (``trrt`` without restarts: the paper's single search), ``atrrt``.

    ``overrides`` replace fields of the planner's parameter dataclass (e.g. ``delta=0.5``).
    ``guide``: on a planar scenario a sampler given by name is wrapped in a
    :class:`~baselines.planning.guide.GuidedSampler` (a share of the samples filed along a workspace
    guide path; :func:`guided`): ``None`` (default) or ``True`` with the default
    :class:`~baselines.planning.guide.GuideParams`, a ``GuideParams`` for others, ``False`` for
    none. A sampler passed as an object is used as it is, and 3D scenarios never get a guide.
    ``formation``: a sampler given by name is wrapped in a
    :class:`~baselines.planning.sampling.FormationSampler` (a share of the samples are the
    fleet's start or goal formation elsewhere;
    :func:`~baselines.planning.sampling.formation_params`): ``None`` (default) from
    ``FormationParams.min_robots`` (16) robots on, ``True`` always, ``False`` never, a
    ``FormationParams`` with its settings.
    """
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; expected one of {', '.join(PLANNERS)}")
    smp = (
        wrapped_sampler(
            problem,
            make_sampler(sampler, problem.space, problem.scenario.gcm),
            guide=guide,
            formation=formation,
        )
        if isinstance(sampler, str)
        else sampler
    )
    if planner == "atrrt":
        prm = params if params is not None else ATRRTParams()
        if not isinstance(prm, ATRRTParams):
            raise TypeError(f"atrrt takes ATRRTParams, got {type(prm).__name__}")
        prm = replace(prm, **overrides) if overrides else prm
        return ATRRT(problem.space, problem.checker, problem.objective, smp, prm)
    prm = params if params is not None else TRRTParams()
    if planner == "trrt-mono":
        prm = replace(prm, bidirectional=False)
    if planner == "trrt-single":
        prm = replace(prm, restarts=False)
    prm = replace(prm, **overrides) if overrides else prm
    out = TRRT(problem.space, problem.checker, problem.objective, smp, prm)
    if planner != "trrt":
        out.name = planner
    return out


def plan_once(
    scenario: Scenario | str | Problem,
    seed: int | None,
    *,
    planner: str = "trrt",
    sampler: str = "gcm",
    time_limit: float | None = 60.0,
    max_iterations: int | None = None,
    guide: bool | GuideParams | None = None,
    **overrides,
) -> tuple[np.ndarray | None, PlannerStats]:
    """Plan one raw path (no smoothing): ``(path (M, N, 4) | None, stats)``.

    Args:
        scenario: a scenario, its name or path, or a prebuilt :class:`Problem` (reuse it
            across seeds to skip the set-up).
        seed: seed of the planner's generator.
        planner: ``trrt`` | ``trrt-mono`` | ``trrt-single`` | ``atrrt``.
        sampler: ``gcm`` | ``standard``.
        time_limit: s. max_iterations: iteration budget.
        guide: the planar workspace guide (:func:`make_planner`; default on planes only).
        overrides: planner parameters (fields of ``TRRTParams`` / ``ATRRTParams``).
    """
    result = plan_result(
        scenario,
        seed,
        planner=planner,
        sampler=sampler,
        time_limit=time_limit,
        max_iterations=max_iterations,
        guide=guide,
        **overrides,
    )
    return result.path, result.stats


def plan_result(
    scenario: Scenario | str | Problem,
    seed: int | None,
    *,
    planner: str = "trrt",
    sampler: str = "gcm",
    time_limit: float | None = 60.0,
    max_iterations: int | None = None,
    stop=None,
    progress=None,
    guide: bool | GuideParams | None = None,
    **overrides,
) -> PlanResult:
    """Like :func:`plan_once` but returns the full :class:`PlanResult` (costs, lambda2)."""
    problem = scenario if isinstance(scenario, Problem) else build_problem(scenario)
    p = make_planner(problem, planner, sampler, guide=guide, **overrides)
    s = problem.scenario
    return solve_between(
        problem,
        p,
        s.start,
        s.goal,
        time_limit=time_limit,
        max_iterations=max_iterations,
        rng=np.random.default_rng(seed),
        stop=stop,
        progress=progress,
    )


def into_margin(problem: Problem, q: np.ndarray, name: str = "start") -> tuple[np.ndarray, bool]:
    """``q`` (N, 4) moved straight inside the planner's margin, and whether it moved.

    A configuration that is valid for the scenario but closer than ``margin`` to a bound (the
    fleet's actual state, say) is clamped into the planner's box. The short local path from
    ``q`` to the clamped one must be valid for the scenario's own bounds (``bounds_checker``)
    and the clamped one valid for the planner; otherwise ``ValueError`` says which fails.
    """
    q = problem.space.check_shape(q, name)
    if q.ndim != 2:
        raise ValueError(f"{name} must be one configuration ({problem.space.n_robots}, 4)")
    if bool(problem.space.contains(q)):
        return q.copy(), False
    inner = q.copy()
    inner[:, :3] = np.clip(q[:, :3], problem.space.lo, problem.space.hi)
    if not problem.bounds_checker.check_motion(q, inner, include_start=True).valid:
        why = problem.bounds_checker.explain(q) or "the move inside the margin is invalid"
        raise ValueError(f"{name} cannot be moved {problem.margin} m inside the bounds: {why}")
    if not problem.checker.is_valid(inner):
        why = problem.checker.explain(inner)
        raise ValueError(f"{name} moved {problem.margin} m inside the bounds is invalid: {why}")
    return inner, True


def solve_between(
    problem: Problem, planner, start: np.ndarray, goal: np.ndarray, **solve_kwargs
) -> PlanResult:
    """``planner.solve(start, goal)`` with endpoints closer than the margin to a bound.

    Such an endpoint is moved inside the margin (:func:`into_margin`), the planner plans between
    the moved endpoints, and the returned path starts (ends) with the original endpoint, so its
    first (last) local path is the short straight move across the margin zone, checked against
    the scenario's own bounds.
    """
    try:
        s_in, s_moved = into_margin(problem, start, "start")
        g_in, g_moved = into_margin(problem, goal, "goal")
    except ValueError:  # let the planner report the invalid endpoint in its own words
        return planner.solve(start, goal, **solve_kwargs)
    res = planner.solve(s_in, g_in, **solve_kwargs)
    if res.path is None or not (s_moved or g_moved):
        return res
    return _with_endpoints(problem, res, start if s_moved else None, goal if g_moved else None)


def _with_endpoints(problem: Problem, res: PlanResult, start, goal) -> PlanResult:
    """``res`` with ``start`` prepended and ``goal`` appended (either may be None)."""
    q, c, lam = [res.path], [res.costs], [res.lambda2]
    for end, where in ((start, 0), (goal, None)):
        if end is None:
            continue
        e = np.asarray(end, dtype=float)[None].copy()
        e[..., 3] = wrap_angle(e[..., 3])
        ev = problem.bounds_checker.evaluate(e)
        at = 0 if where == 0 else len(q)
        q.insert(at, e)
        c.insert(at, ev.cost)
        lam.insert(at, ev.lambda2)
    return PlanResult(np.concatenate(q), np.concatenate(c), np.concatenate(lam), res.stats)


# ----------------------------------------------------------------------------- the pipeline


@dataclass(frozen=True)
class PipelineConfig:
    """Settings of :func:`run_pipeline`: plan, NEB, shortcut, time-parameterise.

    Attributes:
        planner: ``trrt`` | ``trrt-mono`` | ``trrt-single`` | ``atrrt``.
        sampler: ``gcm`` | ``standard``.
        time_limit: wall budget of the whole pipeline (planning, smoothing, shortcutting), s;
            ``None``: none (then ``max_iterations`` must be given). Planning stops at its first
            path; smoothing and shortcutting get what is left and stop early when it runs out.
        max_iterations: planner iteration budget (``None``: none).
        neb_iters: NEB sweeps (0 skips NEB).
        shortcut_iters: shortcut attempts per round (0 skips shortcutting).
        shortcut_rounds: rounds of shortcutting, each followed by ``neb_iters`` NEB sweeps on
            the shortened path (shortcuts cut length, NEB then lowers the average cost again).
            The final path is the shortest round result whose average cost is at most the
            NEB stage's (the NEB path itself if none is), after one more shortcut pass that
            may not raise the average cost at all.
        margin: clearance kept from every bound by the planner, NEB, the shortcutter and the
            corner blends, m (default :data:`~baselines.planning.defaults.MARGIN`).
        resolution: validity checking resolution, m of motion of any robot (default
            :data:`~baselines.planning.defaults.RESOLUTION`); the corner blends are checked at
            it too.
        limits: the robots' motion limits for the trajectory.
        blend: continuous-velocity trajectory with corner blends (default); False: the
            polyline time law of :func:`~baselines.planning.trajectory.time_parameterise` (stops at
            bent corners unless ``limits.corner_jump`` > 0).
        planner_overrides: fields of the planner's parameter dataclass (e.g. ``{"delta": 0.5}``).
            Default ``{"relabel_samples": True}``: samples relabelled toward their nearest node
            in 3D as well as on planes (``TRRTParams.relabel_samples``; ``plan_once`` keeps
            the paper's planner, relabelling on planes only).
        guide: the planar workspace guide (:func:`make_planner`, :mod:`baselines.planning.guide`):
            ``None`` (default): on planar scenarios only, with ``guide_params``; ``True``: the
            same; ``False``: off. 3D scenarios never use it.
        guide_params: its settings (:class:`~baselines.planning.guide.GuideParams`).
        formation: the formation sampler for large fleets (:func:`make_planner`):
            ``None`` (default): from ``formation_params.min_robots`` robots on; ``True``: at
            any fleet size; ``False``: off.
        formation_params: its settings (:class:`~baselines.planning.sampling.FormationParams`).
    """

    planner: str = "trrt"
    sampler: str = "gcm"
    time_limit: float | None = 60.0
    max_iterations: int | None = None
    neb_iters: int = SimplifyConfig.neb_iters
    shortcut_iters: int = SimplifyConfig.shortcut_iters
    shortcut_rounds: int = SimplifyConfig.shortcut_rounds
    margin: float = MARGIN
    resolution: float = RESOLUTION
    limits: TrajectoryLimits = field(default_factory=TrajectoryLimits)
    blend: bool = True
    planner_overrides: Mapping[str, Any] = field(default_factory=lambda: {"relabel_samples": True})
    guide: bool | None = None
    guide_params: GuideParams = field(default_factory=GuideParams)
    formation: bool | None = None
    formation_params: FormationParams = field(default_factory=FormationParams)

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(
                f"PipelineConfig.planner = {self.planner!r}; expected one of {PLANNERS}"
            )
        if self.sampler not in SAMPLERS:
            raise ValueError(
                f"PipelineConfig.sampler = {self.sampler!r}; expected one of {SAMPLERS}"
            )
        if self.time_limit is not None and not (self.time_limit > 0):
            raise ValueError(
                f"PipelineConfig.time_limit = {self.time_limit!r} must be > 0 s or None"
            )
        if self.time_limit is None and self.max_iterations is None:
            raise ValueError("PipelineConfig needs time_limit and/or max_iterations")
        for name in ("neb_iters", "shortcut_iters", "shortcut_rounds"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"PipelineConfig.{name} = {v!r} must be a whole number >= 0")
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise ValueError(f"PipelineConfig.margin = {self.margin!r} must be >= 0 m")

    def build_problem(self, scenario: Scenario | str) -> Problem:
        """The problem of ``scenario`` with this configuration's margin and resolution."""
        return build_problem(scenario, margin=self.margin, resolution=self.resolution)

    def simplifier(self) -> SimplifyConfig:
        """The NEB and shortcut settings, as :func:`~baselines.planning.simplify.simplify`
        takes them (default NEB parameters)."""
        return SimplifyConfig(self.neb_iters, self.shortcut_iters, self.shortcut_rounds)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["planner_overrides"] = dict(self.planner_overrides)
        d["guide_params"] = self.guide_params.to_dict()
        d["formation_params"] = self.formation_params.to_dict()
        return d

    def planner_guide(self) -> GuideParams | bool:
        """What :func:`make_planner` gets as ``guide``: the settings, or False when off."""
        return False if self.guide is False else self.guide_params

    def planner_formation(self) -> FormationParams | bool:
        """What :func:`make_planner` gets as ``formation``: the settings (from one robot on
        when ``formation`` is True), or False when off."""
        if self.formation is False:
            return False
        return (
            replace(self.formation_params, min_robots=1)
            if self.formation
            else self.formation_params
        )


@dataclass
class PipelineResult:
    """What :func:`run_pipeline` returns.

    Attributes:
        solved: a path was found.
        failure: why not, in words (None when solved).
        raw: the planner's path ``(M, N, 4)`` (with the endpoints outside the margin, if any).
        smoothed: after NEB.
        path: the final geometric path (after shortcutting); every local path valid.
        trajectory: the time-parameterised ``path``.
        stats: ``planner``, ``smoother``, ``shortcut``, ``trajectory`` statistics, ``costs``
            (average cost of raw, smoothed, path), ``timings`` (``plan``, ``smooth``,
            ``shortcut``, ``trajectory``, ``total``, s) and ``params``.
        interrupted: ``stop`` returned True (the result holds what was done by then).
        plan: the planner's :class:`~baselines.planning.result.PlanResult` (waypoint costs,
        lambda2).
    """

    solved: bool
    failure: str | None
    raw: np.ndarray | None
    smoothed: np.ndarray | None
    path: np.ndarray | None
    trajectory: Trajectory | None
    stats: dict
    interrupted: bool
    plan: PlanResult | None = None


def _seed_sequence(seed) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return seed
    return np.random.SeedSequence(seed)


def warm_up(problem: Problem, config: PipelineConfig | None = None) -> float:
    """Compile (or load from numba's cache) the kernels a pipeline run calls, on ``problem``'s
    argument types; returns the seconds it took.

    :func:`run_pipeline` calls it before its clock starts and ``gcm plan`` leaves its time out
    of ``--time-limit`` ("compilation aside"), so a first run on a fresh cache (tens of
    seconds of compiling) plans, smooths and shortcuts as far as a later one. Later calls cost
    about a millisecond (four robots). The checker's evaluation count is left as it was.
    """
    t0 = time.perf_counter()
    cfg = config if config is not None else PipelineConfig()
    checker, sc = problem.checker, problem.scenario
    before = checker.n_evaluations
    a, b = np.array(sc.start, dtype=float), np.array(sc.goal, dtype=float)
    checker.evaluate(a[None])
    checker.evaluate_moved(a, 0, np.ascontiguousarray(a[:1, :3]))
    for x, y in ((a, b), (sc.start, sc.goal)):  # the tree's copies and the scenario's own
        checker.check_motion(x, y)  # (read-only arrays type, and compile, apart)
    checker.costs_if_valid(np.stack([a, b]))  # its coarse-to-fine order (Python shortcuts)
    problem.model.evaluate(a[None])
    problem.objective.path_cost(np.stack([a, b]), n_samples=2)
    _simplify.warm_up(problem, cfg.simplifier())
    checker.n_evaluations = before
    return time.perf_counter() - t0


def seconds_per_configuration(model: GCMModel, config: np.ndarray) -> float:
    """Wall seconds of one configuration in a batched model evaluation of this fleet: one call
    on 16 copies of ``config`` (N, 4), after a first call that loads the compiled code."""
    q = np.repeat(np.asarray(config, dtype=float)[None], 16, axis=0)
    model.evaluate_state(q[:1])
    t0 = time.perf_counter()
    model.evaluate_state(q)
    return (time.perf_counter() - t0) / len(q)


def epilogue_seconds(problem: Problem, per_config: float, budget: float) -> float:
    """Seconds the stages leave for the work after them: the three path costs of the stats
    (each :meth:`GCMObjective.n_samples_for` the straight start-goal line, under the
    objective's cap) and the time law: its corner checks (about two configurations per
    ``resolution`` of the longest robot's straight line) or ``EPILOGUE_MIN_SHARE`` of the
    budget, whichever is more; at most ``EPILOGUE_SHARE`` of the budget in all."""
    sc = problem.scenario
    line = np.stack([sc.start, sc.goal])
    reach = float(np.max(np.linalg.norm(sc.goal[:, :3] - sc.start[:, :3], axis=1)))
    costs = 3 * per_config * problem.objective.n_samples_for(line)
    blend = max(EPILOGUE_MIN_SHARE * budget, 2 * per_config * reach / problem.checker.resolution)
    return min(EPILOGUE_SHARE * budget, costs + blend)


def _stats_costs_s(problem: Problem, path: np.ndarray, per_config: float) -> float:
    """Seconds to keep after the time law for the three path costs of the stats."""
    return 3 * per_config * problem.objective.n_samples_for(path)


def run_pipeline(
    problem: Problem | Scenario | str,
    config: PipelineConfig | None = None,
    *,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    seed: int | np.random.SeedSequence | None = 0,
    stop: Callable[[], bool] | None = None,
    progress: Callable[[str, float, float | None, str], None] | None = None,
) -> PipelineResult:
    """Plan, NEB-smooth, shortcut and time-parameterise, start to goal.

    Args:
        problem: a :class:`Problem` built with ``config.margin`` and ``config.resolution``
            (reuse it across calls), or a scenario / name / path to build one from.
        config: the settings (default :class:`PipelineConfig`).
        start, goal: ``(N, 4)``; default the scenario's. A valid endpoint closer than the
            margin to a bound is moved straight inside it (:func:`into_margin`); the path
            starts (ends) with the original endpoint, and the corner blends at the moved
            endpoint are checked with the margin too, so the fleet comes to rest there.
        seed: seeds the planner, NEB and shortcutter generators (spawned from one
            ``SeedSequence``): same seed, same result, unless the wall budget cuts a stage.
        stop: polled by every stage; True ends the pipeline with what is done (Ctrl-C).
        progress: ``progress(stage, done, total, info)`` with stage ``plan`` (done in s),
            ``smooth`` (sweeps) or ``shortcut`` (attempts).

    Returns:
        a :class:`PipelineResult`.
    """
    cfg = config if config is not None else PipelineConfig()
    if not isinstance(problem, Problem):
        problem = cfg.build_problem(problem)
    if problem.margin != cfg.margin or problem.checker.resolution != cfg.resolution:
        raise ValueError(
            f"the problem was built with margin {problem.margin} m and resolution "
            f"{problem.checker.resolution} m, the config says {cfg.margin} and {cfg.resolution}; "
            "build it with config.build_problem(scenario)"
        )
    warm_up(problem, cfg)  # compiling is outside the wall budget
    t0 = time.perf_counter()
    deadline = None if cfg.time_limit is None else t0 + cfg.time_limit
    stage_deadline, per_config = deadline, 0.0
    if deadline is not None:
        per_config = seconds_per_configuration(problem.model, problem.scenario.start)
        cap = max(1, int(PATH_COST_SHARE * cfg.time_limit / max(per_config, 1e-9)))
        problem = replace(problem, objective=problem.objective.capped(cap))
        stage_deadline = deadline - epilogue_seconds(problem, per_config, cfg.time_limit)
    rng_plan, rng_neb, rng_cut = (np.random.default_rng(s) for s in _seed_sequence(seed).spawn(3))
    sc = problem.scenario
    start = sc.start if start is None else start
    goal = sc.goal if goal is None else goal
    stopped = stop if stop is not None else (lambda: False)
    timings = {"plan": 0.0, "smooth": 0.0, "shortcut": 0.0, "trajectory": 0.0, "total": 0.0}
    stats: dict[str, Any] = {"timings": timings, "params": cfg.to_dict()}
    stats["path_cost_max_samples"] = problem.objective.max_samples  # None: no cap

    def left() -> float | None:
        return None if stage_deadline is None else stage_deadline - time.perf_counter()

    def failed(why: str) -> PipelineResult:
        timings["total"] = time.perf_counter() - t0
        return PipelineResult(False, why, None, None, None, None, stats, bool(stopped()))

    try:
        s_in, s_moved = into_margin(problem, start, "start")
        g_in, g_moved = into_margin(problem, goal, "goal")
    except ValueError as e:
        return failed(str(e))
    stats.update(start_moved=s_moved, goal_moved=g_moved, margin=problem.margin)

    # 1. Plan.
    planner = make_planner(
        problem,
        cfg.planner,
        cfg.sampler,
        guide=cfg.planner_guide(),
        formation=cfg.planner_formation(),
        **dict(cfg.planner_overrides),
    )
    stats["params"]["planner_params"] = planner.params.to_dict()
    on_plan = None
    if progress is not None:

        def on_plan(st) -> None:
            progress("plan", st.elapsed, cfg.time_limit, f"it {st.iterations} nodes {st.nodes}")

    res = planner.solve(
        s_in,
        g_in,
        time_limit=left(),
        max_iterations=cfg.max_iterations,
        rng=rng_plan,
        stop=stopped,
        progress=on_plan,
    )
    timings["plan"] = time.perf_counter() - t0
    stats["planner"] = res.stats.to_dict()
    if not res.solved:
        return failed(res.stats.failure or res.stats.stop_reason or "no path found")
    inner = np.array(res.path)

    # 2-3. NEB, rounds of shortcuts each followed by NEB, a last pass (the planner's checker
    # and objective throughout).
    simple = simplify(
        problem,
        inner,
        cfg.simplifier(),
        rng_neb,
        rng_cut,
        deadline=stage_deadline,
        stop=stopped,
        progress=progress,
    )
    stats.update(simple.stats)
    timings.update(simple.timings)
    smoothed, path = simple.smoothed, simple.path

    def full(p: np.ndarray) -> np.ndarray:
        parts = ([np.asarray(start, float)[None]] if s_moved else []) + [p]
        parts += [np.asarray(goal, float)[None]] if g_moved else []
        out = np.concatenate(parts)
        out[..., 3] = wrap_angle(out[..., 3])
        return out

    raw, smoothed, path = full(inner), full(smoothed), full(path)

    # 4. Time law.
    t1 = time.perf_counter()
    blend_skipped = None
    if cfg.blend:
        try:
            traj = blended_trajectory(
                path,
                cfg.limits,
                problem.checker.is_valid_batch,
                resolution=problem.checker.resolution,
                deadline=None
                if deadline is None
                else deadline - _stats_costs_s(problem, path, per_config),
            )
        except TrajectoryTimeout as e:  # out of time: stop at every waypoint (nothing to check)
            blend_skipped = str(e)
            traj = time_parameterise(path, cfg.limits)
    else:
        traj = time_parameterise(path, cfg.limits)
    timings["trajectory"] = time.perf_counter() - t1
    stats["trajectory"] = {"duration": traj.duration, **getattr(traj, "info", {})}
    if blend_skipped is not None:
        stats["trajectory"]["blend_skipped"] = blend_skipped
    stats["costs"] = {
        name: problem.objective.path_cost(p).to_dict()
        for name, p in (("raw", raw), ("smoothed", smoothed), ("path", path))
    }
    timings["total"] = time.perf_counter() - t0
    plan = (
        res
        if not (s_moved or g_moved)
        else _with_endpoints(problem, res, start if s_moved else None, goal if g_moved else None)
    )
    return PipelineResult(True, None, raw, smoothed, path, traj, stats, bool(stopped()), plan)
