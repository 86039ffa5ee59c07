"""This project's planners behind the harness's interface, and the name lookup.

The interface (``setup(problem)``, ``solve(*, time_limit, max_iterations, seed)``,
:class:`PlannerOutput`) is :mod:`baselines.bench.interface`; both names are re-exported here.

A planner is named on the command line by a *spec*: ``NAME`` or ``module:Class``, optionally
followed by post-processing of the raw path, ``+neb`` (10 NEB sweeps; ``+nebK`` for K;
``+nebpaperK`` with the paper's literal parameters, ``NEBParams.paper()``) and
``+shortcut`` (:mod:`baselines.planning.shortcut`), in that order, and ``+samples`` (count the valid
samples of the shooting function; one extra batched validity call per sample batch). The
names (:data:`PRESETS`): ``trrt`` (bidirectional T-RRT, GCM shooting, Luby restarts),
``trrt-single`` (the same without restarts, the paper's single search), ``trrt-mono``,
``move3d`` (the Move3D-like T-RRT: one tree, direct downhill connection to the goal),
``trrt-connect`` and ``move3d-connect`` (the same with Move3D's connect extension, on toward
the sample while downhill: ``TRRTParams.extension``), ``atrrt``, each with ``-standard`` for
standard shooting, and ``ompl-trrt`` (OMPL 1.7's TRRT in its own interpreter,
:mod:`baselines.bench.ompl_peer`; ``ompl-trrt-discrete`` with OMPL's
``DiscreteMotionValidator``).
"""

from __future__ import annotations

import importlib
import re
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.bench.interface import BenchPlanner, PlannerOutput

__all__ = [
    "PRESETS",
    "BenchPlanner",
    "OurPlanner",
    "PlannerOutput",
    "PlannerSpec",
    "make_bench_planner",
    "parse_spec",
]


# name -> (pipeline planner, sampler, TRRTParams overrides)
MOVE3D = {"bidirectional": False, "connect": "direct", "goal_climb": False, "restarts": False}
PRESETS: dict[str, tuple[str, str, dict]] = {
    "trrt": ("trrt", "gcm", {}),
    "trrt-mono": ("trrt-mono", "gcm", {}),
    "trrt-single": ("trrt-single", "gcm", {}),
    "move3d": ("trrt-mono", "gcm", MOVE3D),
    "atrrt": ("atrrt", "gcm", {}),
    # Move3D's "connect" extension (TRRTParams.extension): on toward the sample while downhill
    "trrt-connect": ("trrt", "gcm", {"extension": "connect"}),
    "move3d-connect": ("trrt-mono", "gcm", {**MOVE3D, "extension": "connect"}),
}
for _name, (_planner, _, _over) in list(PRESETS.items()):
    PRESETS[f"{_name}-standard"] = (_planner, "standard", _over)
#: name -> (``module:Class``, its constructor keywords): OMPL's planner in its own interpreter,
#: loaded by name like a user's ``module:Class`` (this module never imports the peer's).
PEER_CLASS = "baselines.bench.ompl_peer:OMPLTRRT"
PEERS: dict[str, tuple[str, dict]] = {
    "ompl-trrt": (PEER_CLASS, {"validator": "batched"}),
    "ompl-trrt-discrete": (PEER_CLASS, {"validator": "discrete"}),
}


class CountingSampler:
    """Wraps a sampler; counts its samples and how many are valid configurations."""

    def __init__(self, sampler, checker) -> None:
        self.sampler, self.checker = sampler, checker
        self.samples = 0
        self.valid = 0

    def sample_batch(self, rng: np.random.Generator, n: int) -> np.ndarray:
        q = np.asarray(self.sampler.sample_batch(rng, n), dtype=float)
        self.samples += len(q)
        self.valid += int(np.count_nonzero(self.checker.is_valid_batch(q)))
        return q

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return self.sample_batch(rng, 1)[0]

    def prepare(self, start: np.ndarray, goal: np.ndarray):
        """Pass the endpoints to a sampler that needs them (the formation sampler, the guide)."""
        prepare = getattr(self.sampler, "prepare", None)
        return prepare(start, goal) if prepare is not None else None


class OurPlanner:
    """One of :data:`PRESETS` (a T-RRT variant or AT-RRT built by ``pipeline.make_planner``).

    Args:
        preset: a key of :data:`PRESETS`.
        count_samples: wrap the sampler in a :class:`CountingSampler` (the "valid samples"
            acceptance measure of Table III).
    """

    def __init__(self, preset: str, *, count_samples: bool = False) -> None:
        if preset not in PRESETS:
            raise ValueError(f"unknown planner {preset!r}; expected one of {', '.join(PRESETS)}")
        self.name = preset
        self.count_samples = count_samples
        self._problem = None

    def setup(self, problem) -> None:
        self._problem = problem

    def solve(
        self, *, time_limit: float | None, max_iterations: int | None, seed: int
    ) -> PlannerOutput:
        from baselines.planning.pipeline import make_planner, wrapped_sampler
        from baselines.planning.sampling import make_sampler

        pb = self._problem
        kind, sampler_name, overrides = PRESETS[self.name]
        base = make_sampler(sampler_name, pb.space, pb.scenario.gcm)
        sampler = wrapped_sampler(pb, base, guide=False)  # the formation of large fleets only
        counter = CountingSampler(sampler, pb.checker) if self.count_samples else None
        planner = make_planner(pb, kind, counter or sampler, **overrides)
        progress: list = []
        t0 = time.perf_counter()

        def record(st) -> None:
            progress.append(
                (time.perf_counter() - t0, {"iterations": st.iterations, "graph states": st.nodes})
            )

        res = planner.solve(
            pb.scenario.start,
            pb.scenario.goal,
            time_limit=time_limit,
            max_iterations=max_iterations,
            rng=np.random.default_rng(seed),
            progress=record,
            progress_interval=0.5,
        )
        stats = res.stats.to_dict()
        stats.pop("temperatures", None)  # one value per rejection: too long for the database
        attempts = res.stats.accepted + res.stats.rejected
        stats["accepted_extensions"] = res.stats.accepted
        stats["extension_attempts"] = attempts
        if counter is not None:
            stats["samples"] = counter.samples
            stats["valid_samples"] = counter.valid
        first = res.stats.time_to_first_solution if kind == "atrrt" else None
        return PlannerOutput(res.path, stats, first, progress)


@dataclass(frozen=True)
class PlannerSpec:
    """A parsed planner spec: base name (or ``module:Class``) and post-processing."""

    text: str
    base: str
    neb_iters: int = 0
    shortcut: bool = False
    count_samples: bool = False
    neb_paper: bool = False  # NEBParams.paper() instead of NEBParams()

    @property
    def simplified(self) -> bool:
        return self.neb_iters > 0 or self.shortcut


_SUFFIX = re.compile(r"^(neb(paper)?(\d+)?|shortcut|samples)$")


def parse_spec(text: str) -> PlannerSpec:
    """Parse ``NAME[+neb[K]][+shortcut][+samples]``; ``ValueError`` names the bad part."""
    parts = [p.strip() for p in str(text).split("+")]
    base, rest = parts[0], parts[1:]
    if not base:
        raise ValueError(f"planner spec {text!r}: empty planner name")
    if ":" not in base and base not in PRESETS and base not in PEERS:
        known = ", ".join([*PRESETS, *PEERS])
        raise ValueError(
            f"planner spec {text!r}: unknown planner {base!r}; known: {known}, or module:Class"
        )
    neb, shortcut, samples, paper = 0, False, False, False
    for p in rest:
        m = _SUFFIX.match(p)
        if m is None:
            raise ValueError(
                f"planner spec {text!r}: unknown post-processing {p!r} "
                "(expected neb, nebK, nebpaperK, shortcut, samples)"
            )
        if p.startswith("neb"):
            neb = int(m.group(3)) if m.group(3) else 10
            paper = m.group(2) is not None
            if neb < 1:
                raise ValueError(f"planner spec {text!r}: NEB sweeps must be >= 1, got {neb}")
        elif p == "shortcut":
            shortcut = True
        else:
            samples = True
    if samples and base not in PRESETS:
        raise ValueError(f"planner spec {text!r}: +samples only applies to {', '.join(PRESETS)}")
    return PlannerSpec(str(text), base, neb, shortcut, samples, paper)


def make_bench_planner(spec: PlannerSpec, *, ompl_python: str | None = None) -> Any:
    """An instance of the spec's base planner (not yet set up)."""
    if spec.base in PRESETS:
        return OurPlanner(spec.base, count_samples=spec.count_samples)
    if spec.base in PEERS:
        target, kwargs = PEERS[spec.base]
        return _load_class(spec, target)(python=ompl_python, **kwargs)
    planner = _load_class(spec, spec.base)()
    class_name = spec.base.partition(":")[2]
    for method in ("setup", "solve"):
        if not callable(getattr(planner, method, None)):
            raise ValueError(f"planner spec {spec.text!r}: {class_name} has no {method}() method")
    return planner


def _load_class(spec: PlannerSpec, target: str) -> type:
    """The class ``module:Class`` names; ``ValueError`` naming the spec when it cannot load."""
    module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(
            f"planner spec {spec.text!r}: cannot import {module_name!r}: {exc}"
        ) from exc
    cls = getattr(module, class_name, None)
    if cls is None:
        raise ValueError(f"planner spec {spec.text!r}: {module_name!r} has no {class_name!r}")
    return cls


def as_output(value: Any, spec_text: str) -> PlannerOutput:
    """A user's ``solve`` result as :class:`PlannerOutput` (a bare path or None accepted)."""
    if isinstance(value, PlannerOutput):
        return value
    if value is None or isinstance(value, (np.ndarray, list, tuple)):
        return PlannerOutput(None if value is None else np.asarray(value, dtype=float))
    path = getattr(value, "path", None)
    stats = getattr(value, "stats", {}) or {}
    if hasattr(stats, "to_dict"):
        stats = stats.to_dict()
    if not isinstance(stats, dict):
        raise TypeError(f"{spec_text}: solve() returned stats of type {type(stats).__name__}")
    return PlannerOutput(path, dict(stats), getattr(value, "time_to_first_solution", None))
