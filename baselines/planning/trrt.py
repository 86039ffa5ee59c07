"""T-RRT: the transition-based RRT for continuous cost spaces.

Jaillet, Cortés, Siméon, "Sampling-based path planning on configuration-space costmaps",
IEEE T-RO 2010 (T-RRT, the original transition test and minimal expansion control);
Devaurs, Siméon, Cortés, "Enhancing the transition-based RRT to deal with complex cost spaces",
ICRA 2013 (the enhanced transition test, the default here as in Move3D and OMPL) and
"Optimal path planning in complex cost spaces with sampling-based algorithms", T-ASE 2016
(bidirectional T-RRT). The algorithm is docs/gcm-model.md section 5.

One iteration (phases numbered as in :meth:`TRRT._run_batch` and :meth:`TRRT._iterate`):

1. sample ``q_rand`` (the target root with probability ``goal_bias``, else the sampler);
2. ``q_near`` = nearest node of the growing tree (metric of :class:`FleetSpace`);
3. step at most ``delta`` (largest motion of any robot) toward ``q_rand``;
4. reject if the local path is invalid (checked at the checker's resolution, one batched call);
5. minimal expansion control: a refinement step (``q_rand`` reached within ``delta``) is
   rejected while refinement nodes exceed ``rho`` of the tree's nodes;
6. transition test (enhanced or original);
7. add the node;
8. try to connect it, by default greedily (``connect="greedy"``): bi, BiT-RRT's connection
   (Devaurs 2016, OMPL's ``BiTRRT``): the other tree extends from its nearest node toward the
   new node in ``delta`` steps, each valid and accepted by that tree's own transition test,
   until it reaches it; mono, the same toward the goal: the tree extends from the new node
   toward the goal in ``delta`` steps, each an ordinary extension with the goal as sample
   (valid, accepted by the transition test) until one reaches the goal
   (:meth:`TRRT._connect_goal_greedy`). ``connect="direct"`` gives the spec's rule instead:
   one local path to the goal (mono) or the other tree's nearest node (bi) when within
   ``connect_factor * delta``, valid and with its cost monotone between its two ends (see
   :meth:`TRRT._try_connect` for the direction).

Choice: bidirectional with greedy connection is the default because it is what meets the
project's time target on ``academic`` (it needs fewer iterations to a path than ``"direct"``;
figures in docs/results.md, "Planner settings: figures moved out of docstrings").

Why the mono tree connects greedily by default (a departure from the spec's direct rule, kept
as ``connect="direct"``): on ``academic`` the goal (a square of side 2 around a pole) lies in a
narrow valid region costlier than the tree's surroundings (compact formations). The tree
crowds the goal region but its nodes stay a few metres (largest robot motion) from the goal,
where a single straight local path to the goal is mostly invalid (the links weaken below
``lambda2_min`` on the way) or not monotone in cost, so the direct rule seldom even tries a
connection and fails within the budget (figures in docs/results.md, the same section).
Reaching the goal by ordinary extension alone (as OMPL's ``TRRT`` does: it tests every new
node for the goal and relies on its goal bias) needs a goal-biased sample for each of the last
steps, which at the spec's ``goal_bias = 0.05`` is too rare. The greedy connection is
RRT-Connect's "connect" toward the goal: every node it adds is a valid extension toward the
goal, as a run of goal-biased samples would add, transition-tested except where it climbs no
higher than the goal's own cost (``goal_climb``, see :class:`TRRTParams`; ``goal_climb=False``
tests every step).

Speed: the per-iteration work that does not depend on the tree's growth is done for
``batch_size`` iterations at once (samples, nearest neighbours, steps, and the validity of the
step ends in one model call); the iterations are then processed in order, and an iteration whose
nearest node changed because an earlier one of the batch added a nearer node is recomputed. So
every iteration sees exactly the tree that sequential T-RRT would; only the order in which the
generator's numbers are drawn differs. A step whose end is valid is then checked whole.

Departures from the papers, all parameters: ``delta`` is measured as the largest
motion of any one robot (not the fleet metric), so it means the same for 4 or 40 robots; the
refinement counter counts nodes actually added by refinement steps (OMPL counts before the
transition test); a goal reached exactly by a step counts as a solution like a connection.

Restarts (``TRRTParams.restarts``, default on): after ``restart_base * luby(k + 1)``
iterations tree ``k`` is dropped and the search starts again from the roots with a generator of
its own (:func:`restart_rng`), a Luby schedule as for randomised search (Luby, Sinclair,
Zuckerman 1993), so one unlucky tree no longer spends the whole budget. ``restarts=False`` (the
``trrt-single`` planner) is the paper's single search; the default base is large enough that
every fingerprinted case is solved by the first tree (figures in docs/benchmarks.md, "Fleet
size").

The planner sees only a :class:`FleetSpace`, a :class:`ValidityChecker`, a
:class:`GCMObjective` and a sampler; it imports no geometry.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from baselines.planning.cost import GCMObjective
from baselines.planning.result import PlannerStats, PlanResult, dedupe_waypoints
from baselines.planning.sampling import Sampler
from baselines.planning.space import FleetSpace, wrap_angle
from baselines.planning.tree import SearchTree
from baselines.planning.validity import MotionCheck, ValidityChecker

__all__ = [
    "CONNECTS",
    "TRANSITIONS",
    "PlanResult",
    "PlannerStats",
    "TRRT",
    "TRRTParams",
    "luby",
    "restart_rng",
]

TRANSITIONS = ("enhanced", "original")
CONNECTS = ("greedy", "direct")
EXTENSIONS = ("step", "connect")

#: Spawn-key tag of the restart generators, so that they never coincide with the children a
#: caller spawns from the same seed (the pipeline spawns planner, NEB and shortcut ones).
RESTART_KEY = 0x7E57A27


def luby(i: int) -> int:
    """The Luby sequence 1, 1, 2, 1, 1, 2, 4, 1, ... (``i >= 1``): within a log factor of the
    best fixed restart budget for any run-time distribution (Luby, Sinclair, Zuckerman 1993)."""
    if i < 1:
        raise ValueError(f"luby(i) needs i >= 1, got {i}")
    while True:
        k = i.bit_length()  # 2**(k-1) <= i < 2**k
        if i == (1 << k) - 1:
            return 1 << (k - 1)
        i -= (1 << (k - 1)) - 1


def restart_rng(
    seed: np.random.SeedSequence | None, k: int, fallback: np.random.Generator
) -> np.random.Generator:
    """The generator of restart ``k`` (>= 1) of a search seeded by ``seed``.

    A child of ``seed`` (spawn key ``seed.spawn_key + (RESTART_KEY, k)``), so it depends on the
    run's seed and ``k`` only, not on how many numbers earlier trees drew. A generator without
    a ``SeedSequence`` gets a seed drawn from ``fallback`` (the search's current generator):
    still deterministic, as the draws before it are.
    """
    if seed is None:
        return np.random.default_rng(fallback.integers(0, 2**63))
    child = np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, RESTART_KEY, k))
    return np.random.default_rng(child)


def relabel_toward(q_from: np.ndarray, q_to: np.ndarray, max_passes: int = 64) -> np.ndarray:
    """Permute the robots of each ``q_to[k]`` so that no swap of two reduces the step from
    ``q_from[k]`` (sum of squared position displacements): a 2-swap optimal assignment.

    Args:
        q_from: (K, N, 4) configurations the steps start from.
        q_to: (K, N, 4) targets whose robots are interchangeable.
        max_passes: at most this many improving swaps per target (each strictly shortens).

    Returns:
        (K, N, 4) the targets with their rows permuted.
    """
    q_to = np.array(q_to, dtype=float)
    k, n = q_to.shape[:2]
    if n < 2 or k == 0:
        return q_to
    a, b = np.triu_indices(n, 1)
    rows = np.arange(k)
    d2 = np.sum((q_from[:, :, None, :3] - q_to[:, None, :, :3]) ** 2, axis=-1)  # (K, N, N)
    perm = np.tile(np.arange(n), (k, 1))  # robot i takes the sample's position perm[i]
    for _ in range(max_passes):
        pa, pb = perm[:, a], perm[:, b]
        gain = (
            d2[rows[:, None], a, pa]
            + d2[rows[:, None], b, pb]
            - d2[rows[:, None], a, pb]
            - d2[rows[:, None], b, pa]
        )
        best = np.argmax(gain, axis=1)
        todo = gain[rows, best] > 1e-12
        if not todo.any():
            break
        r, ia, ib = rows[todo], a[best[todo]], b[best[todo]]
        perm[r, ia], perm[r, ib] = perm[r, ib], perm[r, ia]
    return q_to[rows[:, None], perm]


@dataclass(frozen=True)
class TRRTParams:
    """Tunables of T-RRT, with units and defaults.

    Attributes:
        delta: largest motion of any robot per extension step, m (> 0). Default 0.75: three
            times the robot keep-out ``d_m`` and well under the range ``D = 2.5``, so one step
            cannot jump across a thin wall or break a link outright.
        goal_bias: probability of sampling the goal (or the other tree's root), [0, 1].
        rho: largest fraction of refinement nodes (minimal expansion control), [0, 1].
        transition: ``"enhanced"`` (Devaurs 2013, default) or ``"original"`` (Jaillet 2010).
        bidirectional: grow a tree from the start and one from the goal (default True).
        connect: how a new node is joined to the other tree (bi) or the goal (mono).
            ``"direct"``: the spec's single local path when the target (the other tree's
            nearest node, or the goal) is within ``connect_factor * delta``, its cost monotone
            between its ends. ``"greedy"`` (default): bi, BiT-RRT's connection as in Devaurs
            2016 and OMPL's ``BiTRRT``: the other tree extends from its nearest node toward the
            new node in steps of ``delta``, each step a valid local path that passes that
            tree's transition test, until it reaches the node or a step fails (at most
            ``max_connect_steps``); mono, the tree extends the same way from the new node
            toward the goal (see the module docstring for why this is the mono default).
        extension: how far one iteration extends toward its sample. ``"step"`` (default, the
            spec's and OMPL's ``TRRT``): one step of at most ``delta``. ``"connect"``: Move3D's
            cost-space connect (``TransitionExpansion::expandCostConnect`` of
            libmove3d-planners, the planner the paper ran): after the first step passes every
            test, keep stepping toward the sample while each step is valid and does not climb
            (a first step that climbs ends the extension), and add one node where it stops, the
            sample itself when it is reached. The new edge is the straight path from the near
            node, checked step by step.
        goal_climb: mono greedy connection only: a step whose end costs at most the goal's cost
            (``+ connect_tolerance``) is accepted without the transition test (default True).
            Every path must climb to the goal's cost, so such a climb is no detour and crosses
            no barrier above the goal, the property the spec's monotone rule guarantees for a
            direct connection; a step costlier than the goal still faces the transition test
            (and ``cost_threshold``). The enhanced test cools the tree by
            ``2**(dc / (range_fraction * range))`` at every accepted climb, so without this a
            climb to an expensive goal in ``delta`` steps stalls until rejections warm it
            again (figures in docs/results.md, "Planner settings").
            False: every step faces the transition test (T-RRT's rule for every extension).
        connect_factor: try a ``"direct"`` connection when the target is within this many
            ``delta``.
        max_connect_steps: longest greedy connection, in steps.
        connect_tolerance: slack on the monotone-cost test of a connection, cost units.
        init_temperature: initial temperature ``T`` of each tree, cost units (OMPL's 100).
        temperature_exponent: enhanced test: ``T <- T * 2**temperature_exponent`` on reject.
        range_fraction: enhanced test: ``T <- T / 2**((c_j - c_i) / (range_fraction * range))``.
        n_fail_max: original test: double ``T`` after this many consecutive failures.
        cost_threshold: reject any new node costlier than this (default: no threshold).
        min_cost_range: floor of the tree's cost range in the enhanced test's cooling, cost
            units (> 0). A tree whose nodes all cost about the same (cheap start and goal, as
            on ``warehouse``) otherwise cools by ``2**(dc / (range_fraction * 1))`` at every
            small climb and never climbs the barrier of a narrow passage.
        relabel_samples: give a sample's robot positions to the robots of its nearest node so
            that no swap of two robots would shorten the step (:func:`relabel_toward`).
            The samplers' robots are interchangeable (the GCM chain order is a random
            permutation), so this changes which robot goes where, not where samples fall.
            Straight steps toward such a labelling do not make robots cross (the pairwise
            optimality behind Turpin et al.'s CAPT), which on a plane, where robots cannot pass
            over one another, would always break a keep-out distance. ``None`` (default): on
            planar spaces only, so 3D results stay those of the paper's planner.
        initial_capacity: preallocated nodes per tree (grows by doubling).
        batch_size: iterations prepared at once (speed only; see the module docstring).
        restarts: restart the search from fresh trees on a Luby schedule (default True):
            tree ``k`` (0-based) gets ``restart_base * luby(k + 1)`` iterations (1, 1, 2, 1, 1,
            2, 4, ... times the base), then the trees are dropped and regrown from the start
            and goal with a generator of their own (:func:`restart_rng`), so one unlucky tree
            no longer spends the whole budget (the search's heavy tail). Same seed, same plan.
            ``False``: the paper's single search (the ``trrt-single`` planner). AT-RRT never
            restarts (its anytime phase improves the one graph it has).
        restart_base: iterations of the first tree (>= 2, even so that the trees keep taking
            turns in the same order after a restart). Default 16384: every fingerprinted
            pipeline case (at most 11452 iterations) solves within it, so results that the
            first tree finds are those of the single search.
    """

    delta: float = 0.75
    goal_bias: float = 0.05
    rho: float = 0.1
    transition: str = "enhanced"
    bidirectional: bool = True
    connect: str = "greedy"
    extension: str = "step"
    connect_factor: float = 3.0
    max_connect_steps: int = 50
    goal_climb: bool = True
    connect_tolerance: float = 1e-9
    init_temperature: float = 100.0
    temperature_exponent: float = 0.1
    range_fraction: float = 0.1
    n_fail_max: int = 10
    cost_threshold: float = math.inf
    relabel_samples: bool | None = None
    min_cost_range: float = 1.0
    initial_capacity: int = 1024
    batch_size: int = 16
    restarts: bool = True
    restart_base: int = 16384

    def __post_init__(self) -> None:
        if not (math.isfinite(self.delta) and self.delta > 0):
            raise ValueError(f"delta must be finite and > 0 m, got {self.delta}")
        for name in ("goal_bias", "rho"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v}")
        if self.transition not in TRANSITIONS:
            raise ValueError(f"transition must be one of {TRANSITIONS}, got {self.transition!r}")
        if self.connect not in CONNECTS:
            raise ValueError(f"connect must be one of {CONNECTS}, got {self.connect!r}")
        if self.extension not in EXTENSIONS:
            raise ValueError(f"extension must be one of {EXTENSIONS}, got {self.extension!r}")
        if self.max_connect_steps < 1:
            raise ValueError(f"max_connect_steps must be >= 1, got {self.max_connect_steps}")
        if not self.connect_factor >= 0:
            raise ValueError(f"connect_factor must be >= 0, got {self.connect_factor}")
        for name in ("init_temperature", "range_fraction"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")
        if int(self.restart_base) != self.restart_base or self.restart_base < 2:
            raise ValueError(f"restart_base must be a whole number >= 2, got {self.restart_base}")
        if self.restart_base % 2:
            raise ValueError(
                f"restart_base must be even (the trees take turns), got {self.restart_base}"
            )
        if not (math.isfinite(self.min_cost_range) and self.min_cost_range > 0):
            raise ValueError(f"min_cost_range must be finite and > 0, got {self.min_cost_range}")
        if self.n_fail_max < 1 or self.initial_capacity < 2:
            raise ValueError(
                f"n_fail_max must be >= 1 and initial_capacity >= 2, got {self.n_fail_max}, "
                f"{self.initial_capacity}"
            )

    def to_dict(self) -> dict:
        d = asdict(self)
        if math.isinf(d["cost_threshold"]):
            d["cost_threshold"] = None  # JSON has no infinity
        return d


@dataclass
class _Search:
    """Mutable state of one ``solve`` call."""

    trees: list[SearchTree]
    rng: np.random.Generator
    stats: PlannerStats
    t0: float
    goal: np.ndarray
    goal_cost: float
    goal_lam: float
    mean_endpoint_cost: float
    n_global: int = 0
    # a connection: (tree_a, node_a, tree_b, node_b, check)
    connection: tuple | None = None
    active: int = 0
    extra: dict = field(default_factory=dict)  # subclasses' state (AT-RRT's graph)
    # restarts: the run's seed, the roots' costs, where the current trees began and must end
    seed: np.random.SeedSequence | None = None
    start: np.ndarray | None = None
    start_cost: float = 0.0
    start_lam: float = 0.0
    restart_begin: int = 0
    restart_end: int | None = None
    finished_trees: list[int] = field(default_factory=list)  # iterations of each dropped tree
    deadline: float | None = None  # time.perf_counter() of the time limit: greedy connects stop

    def out_of_time(self) -> bool:
        return self.deadline is not None and time.perf_counter() >= self.deadline

    def new_gid(self) -> int:
        self.n_global += 1
        return self.n_global - 1


class TRRT:
    """Transition-based RRT (mono- or bidirectional) for the GCM cost.

    Args:
        space: the fleet space (metric, steering).
        checker: configuration and local-path validity (also returns costs).
        objective: the cost objective (edge costs, for AT-RRT; path figures).
        sampler: a shooting function (:class:`GCMSampler` or :class:`StandardSampler`).
        params: :class:`TRRTParams`.
    """

    name = "trrt"

    def __init__(
        self,
        space: FleetSpace,
        checker: ValidityChecker,
        objective: GCMObjective,
        sampler: Sampler,
        params: TRRTParams | None = None,
    ) -> None:
        self.space = space
        self.checker = checker
        self.objective = objective
        self.sampler = sampler
        self.params = params or TRRTParams()

    # ------------------------------------------------------------------ public API

    def solve(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        *,
        time_limit: float | None = 60.0,
        max_iterations: int | None = None,
        rng: np.random.Generator | int | None = None,
        stop: Callable[[], bool] | None = None,
        progress: Callable[[PlannerStats], None] | None = None,
        progress_interval: float = 0.1,
    ) -> PlanResult:
        """Plan from ``start`` to ``goal`` (both (N, 4)) within the budgets.

        Args:
            start: (N, 4) start configuration.
            goal: (N, 4) goal configuration.
            time_limit: wall-time budget, s (None: no limit).
            max_iterations: iteration budget (None: no limit). At least one budget is needed.
            rng: a ``numpy.random.Generator`` or a seed (same seed, same path, if no time
                budget cuts the run short).
            stop: polled every iteration; returning True ends the search (Ctrl-C handling).
            progress: called with the live statistics about every ``progress_interval`` s.

        Returns:
            a :class:`PlanResult`; ``path`` is None when none was found, and
            ``stats.failure`` says why.
        """
        s = self._setup(start, goal, time_limit, max_iterations, rng)
        if s.connection is not None:  # start and goal joined directly
            return self._finish(s, self._connection_path(s))
        if s.stats.stop_reason:
            return self._finish(s, None)
        if self.params.restarts:
            s.restart_end = self.params.restart_base * luby(1)
        last_progress = s.t0
        while True:
            reason = self._run_batch(s, time_limit, max_iterations, stop)
            if s.connection is None and not reason and s.stats.iterations == s.restart_end:
                self._restart(s)
            if s.connection is not None:
                s.stats.stop_reason = "solved"
                return self._finish(s, self._connection_path(s))
            if reason:
                s.stats.stop_reason = reason
                return self._finish(s, None)
            last_progress = self._report_progress(s, progress, progress_interval, last_progress)

    def _report_progress(
        self,
        s: _Search,
        progress: Callable[[PlannerStats], None] | None,
        interval: float,
        last: float,
    ) -> float:
        """Call ``progress`` with the live statistics if ``interval`` s passed since ``last``.

        Returns:
            the time (``time.perf_counter()``) of the latest report: now, or ``last``.
        """
        if progress is None:
            return last
        now = time.perf_counter()
        if now - last < interval:
            return last
        self._update_stats(s)
        progress(s.stats)
        return now

    # ------------------------------------------------------------------ set-up and budgets

    def _setup(self, start, goal, time_limit, max_iterations, rng) -> _Search:
        if time_limit is None and max_iterations is None:
            raise ValueError(
                "give time_limit and/or max_iterations: an unbounded search never ends"
            )
        if time_limit is not None and not time_limit > 0:
            raise ValueError(f"time_limit must be > 0 s, got {time_limit}")
        if max_iterations is not None and max_iterations < 0:
            raise ValueError(f"max_iterations must be >= 0, got {max_iterations}")
        start = self.space.check_shape(start, "start").copy()
        goal = self.space.check_shape(goal, "goal").copy()
        if start.ndim != 2 or goal.ndim != 2:
            raise ValueError("start and goal must be single configurations (N, 4)")
        start[:, 3] = wrap_angle(start[:, 3])
        goal[:, 3] = wrap_angle(goal[:, 3])
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(rng)
        t0 = time.perf_counter()
        self.checker.n_evaluations = 0
        stats = PlannerStats(planner=self.name)
        ev = self.checker.evaluate(np.stack([start, goal]))
        seed = getattr(rng.bit_generator, "seed_seq", None)
        s = _Search(
            trees=self._new_trees(),
            rng=rng,
            stats=stats,
            t0=t0,
            goal=goal,
            goal_cost=float(ev.cost[1]),
            goal_lam=float(ev.lambda2[1]),
            mean_endpoint_cost=float(0.5 * (ev.cost[0] + ev.cost[1])),
            seed=seed if isinstance(seed, np.random.SeedSequence) else None,
            start=start,
            start_cost=float(ev.cost[0]),
            start_lam=float(ev.lambda2[0]),
            deadline=None if time_limit is None else t0 + time_limit,
        )
        for key, i in (("start", 0), ("goal", 1)):
            if not ev.valid[i]:
                why = self.checker.explain([start, goal][i]) or "invalid"
                stats.stop_reason = f"invalid_{key}"
                stats.failure = f"the {key} configuration is invalid: {why}"
                return s
        prepare = getattr(self.sampler, "prepare", None)
        if prepare is not None:  # a sampler that depends on the endpoints (the planar guide)
            prepare(start, goal)
        self._plant(s)
        if s.connection is not None:
            stats.stop_reason = "solved"
        return s

    def _new_trees(self) -> list[SearchTree]:
        p = self.params
        return [
            SearchTree(
                self.space.n_robots, p.initial_capacity, self.space.yaw_weight, p.init_temperature
            )
            for _ in range(2 if p.bidirectional else 1)
        ]

    def _plant(self, s: _Search) -> None:
        """Root the (empty) trees at the start and goal, then try start -> goal directly
        (trivial problems end here)."""
        s.trees[0].add(s.start, s.start_cost, s.start_lam, -1, s.new_gid())
        if self.params.bidirectional:
            s.trees[1].add(s.goal, s.goal_cost, s.goal_lam, -1, s.new_gid())
        self._on_root_added(s)
        self._try_connect(s, 0, 0)

    def _restart(self, s: _Search) -> None:
        """Drop the trees and grow fresh ones from the roots, with restart ``k``'s generator
        and a budget of ``restart_base * luby(k + 1)`` iterations."""
        st = s.stats
        s.finished_trees.append(st.iterations - s.restart_begin)
        st.restarts += 1
        k = st.restarts
        s.rng = restart_rng(s.seed, k, s.rng)
        s.trees = self._new_trees()
        s.n_global = 0
        s.extra = {}
        s.restart_begin = st.iterations
        s.restart_end = st.iterations + self.params.restart_base * luby(k + 1)
        self._plant(s)

    def _on_root_added(self, s: _Search) -> None:
        """Hook for subclasses (AT-RRT builds its graph)."""

    def _budget_exhausted(self, s: _Search, time_limit, max_iterations, stop) -> str:
        if max_iterations is not None and s.stats.iterations >= max_iterations:
            return "iteration_limit"
        if time_limit is not None and time.perf_counter() - s.t0 >= time_limit:
            return "time_limit"
        if stop is not None and stop():
            return "stopped"
        return ""

    # ------------------------------------------------------------------ one iteration

    def _expansion_control(self, s: _Search) -> bool:
        """Whether minimal expansion control applies now (AT-RRT drops it after a solution)."""
        return True

    def _stop_on_connection(self) -> bool:
        return True

    def _run_batch(self, s: _Search, time_limit, max_iterations, stop) -> str:
        """Prepare and run up to ``batch_size`` iterations.

        Returns a stop reason when a budget ran out (else ""); returns early after a
        connection when :meth:`_stop_on_connection`.
        """
        p = self.params
        st = s.stats
        k = p.batch_size
        if max_iterations is not None:
            k = min(k, max_iterations - st.iterations)
        if k <= 0:
            return "iteration_limit"
        if s.restart_end is not None:  # the batch ends where the trees restart
            k = min(k, s.restart_end - st.iterations)
        n_trees = len(s.trees)
        tree_of = (st.iterations + np.arange(k)) % n_trees

        # 1. Samples (goal bias: the goal, or the root of the other tree).
        q_rand = self._sample_batch(s.rng, k)
        biased = s.rng.random(k) < p.goal_bias
        for i in np.flatnonzero(biased):
            q_rand[i] = s.goal if not p.bidirectional else s.trees[1 - tree_of[i]].q[0]

        # 2. Nearest nodes, per tree, against the trees as they are now.
        near = np.empty(k, dtype=np.int64)
        near_d2 = np.empty(k)
        n_at = np.empty(k, dtype=np.int64)
        for ti in range(n_trees):
            sel = np.flatnonzero(tree_of == ti)
            if sel.size:
                near[sel], near_d2[sel] = s.trees[ti].nearest_many(q_rand[sel])
                n_at[sel] = s.trees[ti].n
        q_near = np.stack([s.trees[tree_of[i]].q[near[i]] for i in range(k)])
        if self._relabel:
            free = np.flatnonzero(~biased)  # the goal and the other root keep their labels
            q_rand[free] = relabel_toward(q_near[free], q_rand[free])

        # 3. Steps of at most delta, and 4a. the validity of their ends in one call.
        q_new, reached = self.space.steer_many(q_near, q_rand, p.delta)
        end_valid = self.checker.evaluate(q_new).valid

        for i in range(k):
            reason = self._budget_exhausted(s, time_limit, max_iterations, stop)
            if reason:
                return reason
            ti = int(tree_of[i])
            tree = s.trees[ti]
            if tree.n > n_at[i]:  # an earlier iteration grew this tree: is a new node nearer?
                d2 = tree.sq_distances_many(q_rand[i : i + 1], lo=int(n_at[i]))[:, 0]
                j = int(np.argmin(d2))
                if d2[j] < near_d2[i]:
                    near[i] = n_at[i] + j
                    q_new_i, reached_i = self.space.steer(tree.q[near[i]], q_rand[i], p.delta)
                    q_new[i], reached[i] = q_new_i, reached_i
                    end_valid[i] = self.checker.is_valid(q_new_i)
            self._iterate(
                s, ti, int(near[i]), q_new[i], bool(reached[i]), bool(end_valid[i]), q_rand[i]
            )
            if s.connection is not None and self._stop_on_connection():
                return ""
        return ""

    @property
    def _relabel(self) -> bool:
        r = self.params.relabel_samples
        return self.space.fixed_height is not None if r is None else bool(r)

    def _sample_batch(self, rng: np.random.Generator, k: int) -> np.ndarray:
        batch = getattr(self.sampler, "sample_batch", None)
        if batch is not None:
            return np.array(batch(rng, k), dtype=float)
        return np.stack([self.sampler.sample(rng) for _ in range(k)])

    def _iterate(
        self,
        s: _Search,
        ti: int,
        near: int,
        q_new: np.ndarray,
        reached: bool,
        end_valid: bool,
        q_rand: np.ndarray | None = None,
    ) -> int | None:
        """Phases 4-8 of one iteration on tree ``ti``; returns the new node or None.
        ``q_rand`` (the sample) is needed by ``extension="connect"`` only."""
        p = self.params
        st = s.stats
        st.iterations += 1
        tree = s.trees[ti]
        q_near = tree.q[near]
        if reached and np.array_equal(q_new, q_near):  # the sample is the node itself
            st.null_steps += 1
            return None

        # 4. Validity of the local path (its end was checked in the batch; the rest in one call).
        if not end_valid:
            st.rejected_invalid += 1
            return None
        check = self.checker.check_motion(q_near, q_new)
        if not check.valid:
            st.rejected_invalid += 1
            return None

        # 5. Minimal expansion control (refinement = q_rand reached within delta).
        if reached and self._expansion_control(s) and tree.n_refine > p.rho * tree.n:
            st.rejected_expansion += 1
            return None

        # 6. Transition test.
        c_near, c_new = float(tree.cost[near]), check.end_cost
        verdict = self._transition(s, tree, c_near, c_new, q_near, q_new)
        if verdict == "threshold":
            st.rejected_cost_threshold += 1
            return None
        if verdict == "reject":
            st.rejected_transition += 1
            return None

        # 6b. Move3D's connect extension: on toward the sample while valid and not climbing.
        if p.extension == "connect" and not reached and c_new <= c_near and q_rand is not None:
            q_new, check = self._extend_on(s, q_new, q_rand, check)
            c_new = check.end_cost

        # 7. Add the node.
        new = tree.add(q_new, c_new, float(check.lambda2[-1]), near, s.new_gid())
        if reached:
            tree.n_refine += 1
        st.accepted += 1
        self._on_node_added(s, ti, new, near, check)

        # 8. Connect to the goal / the other tree.
        if s.connection is None:
            self._try_connect(s, ti, new)
        return new

    def _extend_on(
        self, s: _Search, q: np.ndarray, q_rand: np.ndarray, check: MotionCheck
    ) -> tuple[np.ndarray, MotionCheck]:
        """Steps of ``delta`` from ``q`` (the accepted first step, whose local path is
        ``check``) toward ``q_rand``, each valid and no costlier than the one before, until
        the sample is reached, a step fails, or ``max_connect_steps``. Returns the furthest
        configuration and the check of the whole straight path to it (the steps' samples,
        concatenated: they lie on that path, at the checker's resolution)."""
        p = self.params
        parts = [check]
        for _ in range(p.max_connect_steps):
            if s.out_of_time():
                break
            q_step, reached = self.space.steer(q, q_rand, p.delta)
            step = self.checker.check_motion(q, q_step)
            s.stats.extension_steps += 1
            if not step.valid or step.end_cost > parts[-1].end_cost + p.connect_tolerance:
                break
            parts.append(step)
            q = q_step
            if reached:
                break
        if len(parts) == 1:
            return q, check
        return q, MotionCheck(
            valid=True,
            configs=np.concatenate([c.configs for c in parts]),
            costs=np.concatenate([c.costs for c in parts]),
            lambda2=np.concatenate([c.lambda2 for c in parts]),
            first_invalid=-1,
        )

    def _on_node_added(self, s: _Search, ti: int, new: int, parent: int, check: MotionCheck):
        """Hook for subclasses (AT-RRT adds graph edges and cycles)."""

    # ------------------------------------------------------------------ transition test

    def _transition(self, s, tree: SearchTree, c_i: float, c_j: float, q_i, q_j) -> str:
        """``"accept"``, ``"reject"`` or ``"threshold"``, updating the tree's temperature."""
        p = self.params
        if c_j > p.cost_threshold:
            return "threshold"
        if c_j <= c_i:
            return "accept"
        dc = c_j - c_i
        if p.transition == "enhanced":
            # Devaurs 2013: deterministic acceptance, self-tuning temperature.
            if math.exp(-dc / tree.temperature) > 0.5:
                span = max(tree.c_max, c_j) - min(tree.c_min, c_j)
                cost_range = max(p.min_cost_range, span)
                tree.temperature /= 2.0 ** (dc / (p.range_fraction * cost_range))
                return "accept"
            tree.temperature *= 2.0**p.temperature_exponent
            return "reject"
        # Jaillet 2010: Metropolis-like acceptance on the cost slope.
        d_ij = float(self.space.distance(q_i, q_j))
        k = max(s.mean_endpoint_cost, 1e-12)
        prob = math.exp(-dc / (max(d_ij, 1e-12) * k * tree.temperature))
        if s.rng.random() < prob:
            tree.temperature /= 2.0
            tree.n_fail = 0
            return "accept"
        tree.n_fail += 1
        if tree.n_fail >= p.n_fail_max:
            tree.temperature *= 2.0
            tree.n_fail = 0
        return "reject"

    # ------------------------------------------------------------------ connection

    def _try_connect(self, s: _Search, ti: int, node: int) -> bool:
        """Try to join node ``node`` of tree ``ti`` to the goal (mono) or the other tree (bi).

        ``connect="greedy"`` hands over to :meth:`_connect_greedy` (bi) or
        :meth:`_connect_goal_greedy` (mono). ``"direct"`` (the spec's rule, below): the local
        path must be valid and its cost monotone between its ends (non-increasing
        from the costlier end to the cheaper one, within ``connect_tolerance``). Direction:
        the goal tree grows *from* the goal, so "downhill" for it points away from the goal;
        requiring the profile to be non-increasing in the path direction would favour the
        start tree. A profile monotone between its ends is a pure downhill extension for
        whichever tree holds the costlier end, which its own transition test always accepts,
        and it never crosses a cost barrier higher than both ends.
        """
        p = self.params
        if p.connect == "greedy":
            if p.bidirectional:
                return self._connect_greedy(s, ti, node)
            return self._connect_goal_greedy(s, node)
        tree = s.trees[ti]
        q = tree.q[node]
        c_q = float(tree.cost[node])
        if p.bidirectional:
            other = s.trees[1 - ti]
            j = other.nearest(q)
            target, c_t = other.q[j], float(other.cost[j])
        else:
            j, target, c_t = -1, s.goal, s.goal_cost
        if float(self.space.max_motion(q, target)) > p.connect_factor * p.delta:
            return False
        s.stats.connect_attempts += 1
        check = self.checker.check_motion(q, target)
        if not check.valid:
            s.stats.connect_rejected_invalid += 1
            return False
        profile = np.concatenate([[c_q], check.costs[:-1], [c_t]])
        diffs = np.diff(profile)
        tol = p.connect_tolerance
        if not (np.all(diffs <= tol) or np.all(diffs >= -tol)):
            s.stats.connect_rejected_cost += 1
            return False
        if not p.bidirectional:
            j = tree.add(s.goal, s.goal_cost, s.goal_lam, node, s.new_gid())
            self._on_goal_added(s, node, j, check)
            s.connection = (ti, j, ti, j, check)
        else:
            s.connection = (ti, node, 1 - ti, j, check)
        self._on_connected(s)
        return True

    def _connect_greedy(self, s: _Search, ti: int, node: int) -> bool:
        """Grow the other tree from its nearest node toward ``node`` of tree ``ti``."""
        p = self.params
        st = s.stats
        target = s.trees[ti].q[node]
        tj = 1 - ti
        other = s.trees[tj]
        j = other.nearest(target)
        st.connect_attempts += 1
        for _ in range(p.max_connect_steps):
            if s.out_of_time():  # a large fleet's connect is long: it keeps the time limit too
                return False
            q_from = other.q[j]
            q_step, reached = self.space.steer(q_from, target, p.delta)
            check = self.checker.check_motion(q_from, q_step)
            if not check.valid:
                st.connect_rejected_invalid += 1
                return False
            c_from, c_step = float(other.cost[j]), check.end_cost
            if self._transition(s, other, c_from, c_step, q_from, q_step) != "accept":
                st.connect_rejected_cost += 1
                return False
            parent = j
            j = other.add(q_step, c_step, float(check.lambda2[-1]), parent, s.new_gid())
            st.connect_nodes += 1
            self._on_node_added(s, tj, j, parent, check)
            if reached:
                s.connection = (ti, node, tj, j, None)
                self._on_connected(s)
                return True
        return False

    def _connect_goal_greedy(self, s: _Search, node: int) -> bool:
        """Mono: extend the tree from ``node`` toward the goal in ``delta`` steps.

        Each step is a T-RRT extension with the goal as its sample: a valid local path, accepted
        by the tree's transition test, without expansion control (the steps are not
        refinements of explored space), repeated until the goal is reached (it becomes a node,
        and the search is solved) or a step fails (the nodes added so far stay in the tree).
        With ``goal_climb`` (default) a step whose end costs no more than the goal is accepted
        without the transition test (see :class:`TRRTParams`); costlier steps still face it.
        """
        p = self.params
        st = s.stats
        tree = s.trees[0]
        j = node
        st.connect_attempts += 1
        for _ in range(p.max_connect_steps):
            if s.out_of_time():
                return False
            q_from = tree.q[j]
            q_step, reached = self.space.steer(q_from, s.goal, p.delta)
            if reached:
                q_step = s.goal
            check = self.checker.check_motion(q_from, q_step)
            if not check.valid:
                st.connect_rejected_invalid += 1
                return False
            c_from, c_step = float(tree.cost[j]), check.end_cost
            climb = (
                p.goal_climb
                and c_step <= s.goal_cost + p.connect_tolerance
                and c_step <= p.cost_threshold
            )
            if not climb and self._transition(s, tree, c_from, c_step, q_from, q_step) != "accept":
                st.connect_rejected_cost += 1
                return False
            parent = j
            j = tree.add(q_step, c_step, float(check.lambda2[-1]), parent, s.new_gid())
            if reached:
                self._on_goal_added(s, parent, j, check)
                s.connection = (0, j, 0, j, check)
                self._on_connected(s)
                return True
            st.connect_nodes += 1
            self._on_node_added(s, 0, j, parent, check)
        return False

    def _on_goal_added(self, s: _Search, parent: int, goal_node: int, check: MotionCheck):
        """Hook: mono-directional goal node added as a tree node (AT-RRT adds the edge)."""

    def _on_connected(self, s: _Search) -> None:
        """Hook: the first connection was made."""
        if s.stats.time_to_first_solution is None:
            s.stats.time_to_first_solution = time.perf_counter() - s.t0
            s.stats.iterations_to_first_solution = s.stats.iterations

    # ------------------------------------------------------------------ results

    def _connection_path(self, s: _Search) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ta, na, tb, nb, _ = s.connection
        if ta == tb:  # mono: the goal is a node of the single tree
            idx = s.trees[0].branch(na)[::-1]
            t0 = s.trees[0]
            return dedupe_waypoints(t0.q[idx], t0.cost[idx], t0.lam[idx])
        # bi: start tree branch (root -> node), then the goal tree branch (node -> root).
        if ta == 1:
            na, nb = nb, na
        a_idx = s.trees[0].branch(na)[::-1]
        b_idx = s.trees[1].branch(nb)
        ta_, tb_ = s.trees[0], s.trees[1]
        q = np.concatenate([ta_.q[a_idx], tb_.q[b_idx]])
        c = np.concatenate([ta_.cost[a_idx], tb_.cost[b_idx]])
        lam = np.concatenate([ta_.lam[a_idx], tb_.lam[b_idx]])
        return dedupe_waypoints(q, c, lam)

    def _update_stats(self, s: _Search) -> None:
        st = s.stats
        st.nodes_per_tree = [t.n for t in s.trees]
        st.nodes = sum(st.nodes_per_tree)
        st.temperatures = [t.temperature for t in s.trees]
        st.tree_iterations = [*s.finished_trees, st.iterations - s.restart_begin]
        st.elapsed = time.perf_counter() - s.t0
        st.model_evaluations = self.checker.n_evaluations

    def _finish(self, s: _Search, found) -> PlanResult:
        self._update_stats(s)
        st = s.stats
        if found is None:
            st.solved = False
            if st.failure is None:
                st.failure = self._failure_text(s)
            return PlanResult(None, None, None, st)
        st.solved = True
        st.failure = None
        q, c, lam = found
        return PlanResult(q, c, lam, st)

    def _failure_text(self, s: _Search) -> str:
        st = s.stats
        what = {
            "time_limit": f"time limit reached after {st.elapsed:.3g} s",
            "iteration_limit": f"iteration limit of {st.iterations} reached",
            "node_limit": f"node limit reached ({st.nodes} nodes)",
            "stopped": f"stopped by request after {st.elapsed:.3g} s",
        }.get(st.stop_reason, st.stop_reason)
        return (
            f"no path: {what}; {st.iterations} iterations, trees of {st.nodes_per_tree} nodes, "
            f"{st.accepted} accepted, rejected: {st.rejected_invalid} invalid, "
            f"{st.rejected_expansion} expansion control, {st.rejected_transition} transition, "
            f"{st.rejected_cost_threshold} cost threshold; {st.connect_attempts} connection "
            f"attempts ({st.connect_rejected_invalid} invalid, {st.connect_rejected_cost} "
            f"rejected on cost: not monotone, or failed the transition test)"
            + (
                f"; {st.restarts} restarts, iterations per tree {st.tree_iterations}"
                if st.restarts
                else ""
            )
        )
