"""Scenario files: YAML -> frozen dataclasses, with strict keys and errors that name the problem.

The format is the contract in ``shared/spec/interfaces.md``: metres and degrees in the file,
metres and radians in code. Unknown or duplicate keys, wrong types, numbers that are not finite
or out of range (every length within ``MAX_LENGTH``), ``gcm:`` values that contradict their
meaning and invalid start or goal configurations raise :class:`ScenarioError`, one line naming
the file, the key path and the value. Files are read bounded (:mod:`gcm_env.safe_load`: size,
nesting, alias expansion) as YAML 1.2.
"""

from __future__ import annotations

import math
import os
import reprlib
import sys
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gcm_env.atomic import atomic_write_text
from gcm_env.safe_load import parse_yaml, read_bounded

# Lengths (m), coordinates and angles (deg) beyond this are refused: far past any real workspace,
# and far enough below the float range that extents, squares and sums stay finite.
MAX_LENGTH = 1e6
MAX_ROBOTS = 1000
MAX_NAME = 100


def _scenario_dir() -> Path:
    # A checkout (or editable install) has scenarios/ beside the package; a wheel installs the
    # same files under <prefix>/share/gcm-env/scenarios (pyproject's data-files).
    here = Path(__file__).resolve().parent.parent / "scenarios"
    if here.is_dir():
        return here
    return Path(sys.prefix) / "share" / "gcm-env" / "scenarios"


SCENARIO_DIR = _scenario_dir()


class ScenarioError(ValueError):
    """A scenario file or dictionary is malformed or describes an impossible problem."""


@dataclass(frozen=True)
class GCMParams:
    """Parameters of the generalized-connectivity model (docs/gcm-model.md, paper's Table I).

    Distances in metres. Names are the ones used in scenario files under ``gcm:``.
    """

    k_gamma_a: float = 1.0  # gain of the range weight gamma_a
    d_1: float = 2.4  # range weight starts falling here (m)
    D: float = 2.5  # maximum communication range (m)
    k_gamma_b: float = 1.0  # gain of the line-of-sight weight gamma_b
    d_o_min: float = 0.05  # segment clearance at which line of sight is lost (m)
    d_o_max: float = 0.3  # segment clearance at which line of sight is full (m)
    k_beta: float = 1.0  # gain of the preferred-distance weight beta
    d_0: float = 2.0  # preferred inter-robot distance (m)
    sigma: float = 2.0  # width of the preferred-distance Gaussian (m)
    k_alpha: float = 1.0  # gain of the robot-robot weight alpha_r
    dxy_min: float = 0.5  # horizontal keep-out radius (m)
    dxy_max: float = 0.7  # horizontal distance of full alpha_r (m)
    dz_min: float = 0.8  # vertical keep-out half-height (m)
    dz_max: float = 1.0  # vertical distance of full alpha_r (m)
    k_alpha_e: float = 1.0  # gain of the robot-obstacle weight alpha_e
    d_m: float = 0.25  # robot-obstacle keep-out distance (m)
    d_M: float = 0.5  # robot-obstacle distance of full alpha_e (m)
    c_max: float = 100.0  # maximum cost
    lambda2_min: float = 0.2  # minimum acceptable connectivity
    xi: float = 1.0  # rate of the exponential cost

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"gcm.{f.name}: expected a finite number, got {_show(v)}")
            if abs(v) > MAX_LENGTH:
                raise ScenarioError(f"gcm.{f.name}: must be within +-{MAX_LENGTH:g}, got {v!r}")
            if f.name in _NON_NEGATIVE:
                if v < 0:
                    raise ScenarioError(f"gcm.{f.name}: must be >= 0, got {v!r}")
            elif v <= 0:  # gains, distances, widths, the cost's scale and rate, lambda2_min
                raise ScenarioError(f"gcm.{f.name}: must be positive, got {v!r}")
        for lo, hi in (
            ("d_1", "D"),
            ("d_o_min", "d_o_max"),
            ("dxy_min", "dxy_max"),
            ("dz_min", "dz_max"),
            ("d_m", "d_M"),
        ):
            if not getattr(self, lo) < getattr(self, hi):
                raise ScenarioError(
                    f"gcm.{lo}: {getattr(self, lo)!r} must be smaller than gcm.{hi} "
                    f"({getattr(self, hi)!r})"
                )


# d_o_min = 0: line of sight is lost only when a link touches an obstacle. Every other GCM
# parameter is a gain, a distance, a width or a rate, and must be positive.
_NON_NEGATIVE = {"d_o_min"}


def _vec3(v: Any) -> np.ndarray:
    a = np.array(v, dtype=float).reshape(3)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Box:
    """A box: ``center`` (3,) m, full ``size`` (3,) m, ``yaw`` rad about the vertical axis."""

    center: np.ndarray
    size: np.ndarray
    yaw: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center))
        object.__setattr__(self, "size", _vec3(self.size))


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder: ``center`` (3,) is its middle, ``radius`` and full ``height`` in m."""

    center: np.ndarray
    radius: float
    height: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center))


@dataclass(frozen=True)
class Sphere:
    """A sphere: ``center`` (3,) m, ``radius`` m."""

    center: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center))


Obstacle = Box | Cylinder | Sphere


@dataclass(frozen=True)
class Bounds:
    """An axis-aligned workspace ``lo`` (3,) to ``hi`` (3,), metres."""

    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "lo", _vec3(self.lo))
        object.__setattr__(self, "hi", _vec3(self.hi))

    @property
    def extent(self) -> np.ndarray:
        return self.hi - self.lo

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (..., 3) lies inside the closed box; returns bool (...)."""
        p = np.asarray(points)
        return np.all((p >= self.lo) & (p <= self.hi), axis=-1)


@dataclass(frozen=True)
class PlanarSpec:
    """Ground robots on a plane: they move at the fixed ``height`` (m)."""

    height: float


@dataclass(frozen=True)
class Scenario:
    """A planning / learning problem: workspace, obstacles, fleet start and goal, GCM model."""

    name: str
    bounds: Bounds
    start: np.ndarray  # (N, 4): x, y, z (m), yaw (rad)
    goal: np.ndarray  # (N, 4)
    obstacles: tuple[Obstacle, ...] = ()
    gcm: GCMParams = field(default_factory=GCMParams)
    description: str = ""
    planar: PlanarSpec | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        for key in ("start", "goal"):
            a = np.array(getattr(self, key), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, key, a)

    @property
    def n_robots(self) -> int:
        return int(self.start.shape[0])


# ----------------------------------------------------------------------------- parsing

_TOP_KEYS = {"name", "description", "bounds", "obstacles", "fleet", "gcm", "planar"}
_OBSTACLE_KEYS = {
    "box": ({"type", "center", "size"}, {"yaw"}),
    "cylinder": ({"type", "center", "radius", "height"}, set()),
    "sphere": ({"type", "center", "radius"}, set()),
}
_GCM_KEYS = {f.name for f in fields(GCMParams)}


class _Ctx:
    """Builds error messages that name the file and the key path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, msg: str) -> ScenarioError:
        where = f"{self.source}: {path}: " if path else f"{self.source}: "
        return ScenarioError(where + msg)

    def mapping(self, v: Any, path: str) -> dict:
        if not isinstance(v, dict):
            raise self.fail(path, f"expected a mapping, got {_show(v)}")
        return v

    def keys(self, d: dict, path: str, required: set[str], optional: set[str]) -> None:
        for k in d:
            if k not in required | optional:
                allowed = ", ".join(sorted(required | optional))
                raise self.fail(_join(path, _key(k)), f"unknown key (allowed: {allowed})")
        for k in sorted(required):
            if k not in d:
                raise self.fail(_join(path, k), "missing required key")

    def number(self, v: Any, path: str, *, positive: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(path, f"expected a number, got {_show(v)}")
        try:
            x = float(v)
        except OverflowError:  # an integer beyond the float range
            x = math.inf
        if not math.isfinite(x):
            raise self.fail(path, f"expected a finite number, got {_show(v)}")
        if abs(x) > MAX_LENGTH:
            raise self.fail(path, f"must be within +-{MAX_LENGTH:g}, got {_show(v)}")
        if positive and x <= 0:
            raise self.fail(path, f"expected a positive number, got {_show(v)}")
        return x

    def vector(self, v: Any, path: str, n: int, *, positive: bool = False) -> list[float]:
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise self.fail(path, f"expected a list of {n} numbers, got {_show(v)}")
        return [self.number(x, f"{path}[{i}]", positive=positive) for i, x in enumerate(v)]

    def string(self, v: Any, path: str) -> str:
        why = check_name(v)
        if why is not None:
            raise self.fail(path, why)
        return v


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 2, 40, 40, 40


def _show(v: Any) -> str:
    """A short repr: bounded in work too, so a huge aliased value cannot hang the error."""
    s = _REPR.repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _key(k: Any) -> str:
    return k if isinstance(k, str) and len(k) <= 60 and k.isprintable() else _show(k)


def check_name(v: Any) -> str | None:
    """Why ``v`` is not a usable scenario name (None if it is): 1-100 printable characters."""
    if not isinstance(v, str) or not v.strip():
        return f"expected a non-empty string, got {_show(v)}"
    if len(v) > MAX_NAME:
        return f"longer than {MAX_NAME} characters: {_show(v)}"
    if not v.isprintable():
        return f"contains control characters: {_show(v)}"
    return None


def _parse_obstacle(ctx: _Ctx, raw: Any, path: str) -> Obstacle:
    d = ctx.mapping(raw, path)
    kind = d.get("type")
    if kind not in _OBSTACLE_KEYS:
        raise ctx.fail(
            _join(path, "type"), f"expected one of box, cylinder, sphere, got {_show(kind)}"
        )
    required, optional = _OBSTACLE_KEYS[kind]
    ctx.keys(d, path, required, optional)
    center = ctx.vector(d["center"], _join(path, "center"), 3)
    if kind == "box":
        size = ctx.vector(d["size"], _join(path, "size"), 3, positive=True)
        yaw = math.radians(ctx.number(d.get("yaw", 0.0), _join(path, "yaw")))
        return Box(center, size, yaw)
    radius = ctx.number(d["radius"], _join(path, "radius"), positive=True)
    if kind == "cylinder":
        return Cylinder(
            center, radius, ctx.number(d["height"], _join(path, "height"), positive=True)
        )
    return Sphere(center, radius)


def _parse_fleet(ctx: _Ctx, raw: Any) -> tuple[np.ndarray, np.ndarray]:
    d = ctx.mapping(raw, "fleet")
    ctx.keys(d, "fleet", {"start", "goal"}, set())
    out = []
    for key in ("start", "goal"):
        path = f"fleet.{key}"
        rows = d[key]
        if not isinstance(rows, (list, tuple)) or len(rows) < 2:
            raise ctx.fail(
                path, f"expected a list of at least 2 robots [x, y, z, yaw], got {_show(rows)}"
            )
        if len(rows) > MAX_ROBOTS:
            raise ctx.fail(path, f"{len(rows)} robots; at most {MAX_ROBOTS} are supported")
        q = np.array([ctx.vector(r, f"{path}[{i}]", 4) for i, r in enumerate(rows)], dtype=float)
        q[:, 3] = np.radians(q[:, 3])
        out.append(q)
    if out[0].shape != out[1].shape:
        raise ctx.fail("fleet", f"start has {len(out[0])} robots but goal has {len(out[1])}")
    return out[0], out[1]


def scenario_from_dict(data: Any, *, source: str = "<dict>", check: bool = True) -> Scenario:
    """Build a :class:`Scenario` from a parsed YAML mapping.

    Args:
        data: the mapping, as in ``scenarios/*.yaml``.
        source: what to call it in error messages (a file path).
        check: verify that start and goal are valid configurations of the GCM model
            (:func:`gcm_env.connectivity.check_scenario`, which loads the model); with
            ``False`` this is pure parsing and validation, without numba or the model.

    Raises:
        ScenarioError: naming ``source``, the key path and the offending value.
    """
    ctx = _Ctx(source)
    d = ctx.mapping(data, "")
    ctx.keys(d, "", {"name", "bounds", "fleet"}, _TOP_KEYS - {"name", "bounds", "fleet"})
    name = ctx.string(d["name"], "name")
    description = d.get("description", "")
    if not isinstance(description, str):
        raise ctx.fail("description", f"expected a string, got {_show(description)}")
    if len(description) > 10_000:
        raise ctx.fail("description", "longer than 10000 characters")

    b = ctx.mapping(d["bounds"], "bounds")
    ctx.keys(b, "bounds", {"min", "max"}, set())
    lo, hi = ctx.vector(b["min"], "bounds.min", 3), ctx.vector(b["max"], "bounds.max", 3)
    for i, axis in enumerate("xyz"):
        if not lo[i] < hi[i]:
            raise ctx.fail("bounds", f"min {axis} ({lo[i]}) must be below max {axis} ({hi[i]})")
    bounds = Bounds(lo, hi)

    raw_obs = d.get("obstacles") or []
    if not isinstance(raw_obs, list):
        raise ctx.fail("obstacles", f"expected a list, got {_show(raw_obs)}")
    obstacles = tuple(_parse_obstacle(ctx, o, f"obstacles[{i}]") for i, o in enumerate(raw_obs))

    start, goal = _parse_fleet(ctx, d["fleet"])

    g = ctx.mapping(d.get("gcm") or {}, "gcm")
    ctx.keys(g, "gcm", set(), _GCM_KEYS)
    values = {k: ctx.number(v, f"gcm.{k}") for k, v in g.items()}
    try:
        params = GCMParams(**values)
    except ScenarioError as e:
        raise ScenarioError(f"{source}: {e}") from None

    planar = None
    if d.get("planar") is not None:
        p = ctx.mapping(d["planar"], "planar")
        ctx.keys(p, "planar", {"height"}, set())
        planar = PlanarSpec(ctx.number(p["height"], "planar.height"))
        for key, q in (("start", start), ("goal", goal)):
            bad = np.flatnonzero(np.abs(q[:, 2] - planar.height) > 1e-9)
            if bad.size:
                raise ctx.fail(
                    f"fleet.{key}[{bad[0]}]",
                    f"z must equal planar.height ({planar.height}) on a planar scenario",
                )

    scenario = Scenario(
        name=name,
        bounds=bounds,
        start=start,
        goal=goal,
        obstacles=obstacles,
        gcm=params,
        description=description,
        planar=planar,
        source=source,
    )
    if check:
        # The check is the model's (it imports this module, so it is imported here, on use):
        # parsing above stays free of numba, and the result does not depend on import order.
        from gcm_env.connectivity import check_scenario

        check_scenario(scenario)
    return scenario


def load_scenario(name_or_path: str | os.PathLike, *, check: bool = True) -> Scenario:
    """Load a shipped scenario by name (``academic``) or any YAML file by path.

    ``check``: as in :func:`scenario_from_dict` (``False``: parse and validate only).
    """
    p = Path(name_or_path)
    if p.suffix not in (".yaml", ".yml") and not p.exists():
        shipped = SCENARIO_DIR / f"{name_or_path}.yaml"
        if not shipped.exists():
            raise ScenarioError(
                f"unknown scenario {str(name_or_path)!r}: not a file, and not one of: "
                + ", ".join(list_scenarios())
            )
        p = shipped
    try:
        data = parse_yaml(read_bounded(p), str(p))
    except ValueError as e:
        raise ScenarioError(str(e)) from None
    if data is None:
        raise ScenarioError(f"{p}: the file is empty")
    return scenario_from_dict(data, source=str(p), check=check)


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``scenarios/``."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


# ----------------------------------------------------------------------------- writing


def _obstacle_to_dict(o: Obstacle) -> dict:
    c = [float(x) for x in o.center]
    if isinstance(o, Box):
        d = {"type": "box", "center": c, "size": [float(x) for x in o.size]}
        if o.yaw:
            d["yaw"] = math.degrees(o.yaw)
        return d
    if isinstance(o, Cylinder):
        return {
            "type": "cylinder",
            "center": c,
            "radius": float(o.radius),
            "height": float(o.height),
        }
    return {"type": "sphere", "center": c, "radius": float(o.radius)}


def scenario_to_dict(s: Scenario) -> dict:
    """The YAML-ready mapping of a scenario (degrees); ``scenario_from_dict`` inverts it."""

    def fleet(q: np.ndarray) -> list[list[float]]:
        return [[float(r[0]), float(r[1]), float(r[2]), math.degrees(float(r[3]))] for r in q]

    d: dict[str, Any] = {"name": s.name}
    if s.description:
        d["description"] = s.description
    d["bounds"] = {"min": [float(x) for x in s.bounds.lo], "max": [float(x) for x in s.bounds.hi]}
    d["obstacles"] = [_obstacle_to_dict(o) for o in s.obstacles]
    d["fleet"] = {"start": fleet(s.start), "goal": fleet(s.goal)}
    defaults = GCMParams()
    overrides = {k: v for k, v in asdict(s.gcm).items() if v != getattr(defaults, k)}
    if overrides:
        d["gcm"] = overrides
    if s.planar is not None:
        d["planar"] = {"height": s.planar.height}
    return d


def save_scenario(s: Scenario, path: str | os.PathLike) -> None:
    """Write a scenario as YAML, atomically."""
    atomic_write_text(
        path, yaml.safe_dump(scenario_to_dict(s), sort_keys=False, default_flow_style=None)
    )
