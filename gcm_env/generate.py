"""Seeded procedural generation of forest-like scenarios with a valid start and goal.

A generated forest is a box-shaped workspace with trees (vertical cylinder trunks standing on
the ground, some with a sphere crown at the top) and rocks (spheres half buried in the ground or
yawed boxes lying on it). The fleet starts as a compact formation (:func:`formation`) near the
``(min x, min y)`` corner and must reach the same formation near the opposite corner.

Validity is guaranteed, not hoped for: each candidate obstacle (a whole tree, trunk and crown
together, or a rock) is evaluated with the GCM model against the start and the goal and redrawn
when it changes any weight of either formation (``alpha_e`` of a robot or ``gamma_b`` of a
link) or comes closer than ``d_M + zone_margin`` to a robot; at the end
``GCMModel.explain_invalid`` must accept both (else a ``RuntimeError``: a bug).

Everything random comes from the ``numpy.random.Generator`` made from ``seed`` (or passed in):
the same seed and arguments give the same scenario. Numbers are rounded to millimetres (yaw to
0.1 degree) so a saved file reloads to the same scenario.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gcm_env.connectivity import GCMModel
from gcm_env.geometry import ObstacleField
from gcm_env.scenario import Bounds, Box, Cylinder, GCMParams, Obstacle, Scenario, Sphere

#: Horizontal spacing (m) of the formation grid: the diagonal (2.33 m) stays below ``d_1``, so
#: every robot links to its up to 8 grid neighbours with full range weight.
FORMATION_SPACING = 1.65
#: Vertical spacing (m) of formation layers (above ``dz_max`` = 1 m: no downwash keep-out).
LAYER_SPACING = 1.2
#: The largest fleet :func:`generate_forest` accepts (``gcm generate --robots`` takes 2 to 100).
MAX_ROBOTS = 100


def formation(
    n_robots: int,
    *,
    spacing: float = FORMATION_SPACING,
    max_extent: tuple[float, float] | None = None,
    layer_spacing: float = LAYER_SPACING,
) -> np.ndarray:
    """Offsets (n_robots, 3), m, of a compact, connected fleet formation centred on the origin.

    Robots fill a square-ish grid row by row (``ceil(sqrt(n))`` columns) with the given
    horizontal ``spacing``. When ``max_extent`` would be exceeded the grid gets fewer columns
    (more rows), then further robots go into layers stacked ``layer_spacing`` above, each robot
    directly over one below. The bottom layer is at z = 0 (the offsets' horizontal mean is 0).
    With the defaults every robot is within ``D`` of its grid neighbours, diagonals included,
    so the formation is connected.

    Args:
        n_robots: fleet size, at least 2.
        spacing: horizontal grid step, m.
        max_extent: largest (x, y) extent of one layer, m (``None``: unlimited, one layer).
        layer_spacing: vertical step between layers, m.

    Raises:
        ValueError: ``n_robots < 2`` or non-positive spacings.
    """
    if isinstance(n_robots, bool) or int(n_robots) != n_robots or n_robots < 2:
        raise ValueError(f"n_robots must be an integer >= 2, got {n_robots!r}")
    if not spacing > 0 or not layer_spacing > 0:
        raise ValueError(f"spacings must be positive, got {spacing!r} and {layer_spacing!r}")
    n = int(n_robots)
    cap_cols = cap_rows = n
    if max_extent is not None:
        cap_cols = max(1, int(max(max_extent[0], 0.0) // spacing) + 1)
        cap_rows = max(1, int(max(max_extent[1], 0.0) // spacing) + 1)
    cols = min(max(math.ceil(math.sqrt(n)), math.ceil(n / cap_rows)), cap_cols)
    rows = min(math.ceil(n / cols), cap_rows)
    per_layer = cols * rows
    grid = np.array([[c * spacing, r * spacing] for r in range(rows) for c in range(cols)])
    out = np.zeros((n, 3))
    for k in range(n):
        layer, slot = divmod(k, per_layer)
        out[k, :2] = grid[slot]
        out[k, 2] = layer * layer_spacing
    out[:, :2] -= out[:, :2].mean(axis=0)
    return out


def _rng(seed: int | np.random.Generator) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer or a numpy Generator, got {seed!r}")
    return np.random.default_rng(int(seed))


def _r3(v: Sequence[float]) -> list[float]:
    return [round(float(x), 3) for x in v]


def _fleet_formation(
    bounds: Bounds, n_robots: int, params: GCMParams
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal (N, 4) in opposite corners, or ``ValueError`` when they do not fit.

    The grid of :func:`formation` first (what every fleet that fits it has always had); when it
    does not fit or is not valid (a long grid's ``lambda2`` falls below ``lambda2_min``, or it
    leaves the workspace), the :func:`_packed_formation` that fits with the highest ``lambda2``.
    """
    lo, hi = bounds.lo, bounds.hi
    ext = hi - lo
    margin = 1.0  # m from the walls of the workspace to the formation's outer robots
    # each formation may take 45 % of the length (so start and goal, in opposite corners, never
    # overlap) and the whole width between the margins
    max_extent = (0.45 * float(ext[0]) - margin, float(ext[1]) - 2 * margin)
    z0 = float(lo[2]) + min(1.5, 0.35 * float(ext[2]))
    free = GCMModel(params, ObstacleField(()), bounds)
    try:
        return _grid_formation(free, n_robots, z0, max_extent, margin)
    except ValueError as e:
        packed = _packed_formation(free, n_robots, z0, max_extent, margin)
        if packed is None:
            raise ValueError(f"{e} (nor does any packed lattice fit)") from None
        return packed


def _grid_formation(
    free: GCMModel, n_robots: int, z0: float, max_extent: tuple[float, float], margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """The start and goal of :func:`formation`'s grid, or ``ValueError`` saying why not."""
    assert free.bounds is not None
    lo, hi = free.bounds.lo, free.bounds.hi
    ext = hi - lo
    off = formation(n_robots, max_extent=max_extent)
    top = z0 + float(off[:, 2].max())
    if top > float(hi[2]) - 0.3:
        raise ValueError(
            f"{n_robots} robots do not fit: their formation needs {top + 0.3 - float(lo[2]):.2f} m "
            f"of height, the workspace has {float(ext[2]):.2f} m"
        )
    half = np.abs(off[:, :2]).max(axis=0)
    c_start = lo[:2] + margin + half
    c_goal = hi[:2] - margin - half
    if np.all(c_goal - c_start < 2 * half + 1.0):
        raise ValueError(
            f"{n_robots} robots do not fit: start and goal formations (each "
            f"{2 * half[0]:.2f} x {2 * half[1]:.2f} m) overlap in a "
            f"{float(ext[0]):g} x {float(ext[1]):g} m workspace"
        )
    start, goal = _corners(off, c_start, c_goal, z0)
    for key, q in (("start", start), ("goal", goal)):
        why = free.explain_invalid(q)
        if why is not None:
            raise ValueError(f"the {n_robots}-robot {key} formation is not valid: {why}")
    return start, goal


def _corners(
    off: np.ndarray, c_start: np.ndarray, c_goal: np.ndarray, z0: float
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal (N, 4): the offsets ``off`` (N, 3) about the two centres, facing the goal."""
    heading = round(math.degrees(math.atan2(*(c_goal - c_start)[::-1])), 1)
    n = len(off)
    start = np.zeros((n, 4))
    goal = np.zeros((n, 4))
    for q, c in ((start, c_start), (goal, c_goal)):
        q[:, :2] = np.round(c + off[:, :2], 3)
        q[:, 2] = np.round(z0 + off[:, 2], 3)
        q[:, 3] = math.radians(heading)
    return start, goal


def _packed_formation(
    free: GCMModel, n_robots: int, z0: float, max_extent: tuple[float, float], margin: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """The valid start and goal of the best packed lattice, or ``None`` if none is valid.

    Lattices of ``cols x rows x layers`` slots (filled layer by layer, row by row) that fit
    ``max_extent`` and the height, the horizontal step from the model (at most the preferred
    distance ``d_0``, and short enough that diagonal neighbours stay within full range
    ``d_1``), the vertical step ``dz_max + 0.2`` (no downwash keep-out between layers). Of
    those whose start and goal are valid, the one with the highest ``lambda2`` (ties: the
    first in the order of enumeration), so the choice is the same on every call.
    """
    prm, bounds = free.params, free.bounds
    assert bounds is not None
    spacing = math.floor(100 * min(prm.d_0, prm.d_1 / math.sqrt(2) - 0.05)) / 100
    layer_step = prm.dz_max + 0.2
    if spacing <= prm.dxy_max or layer_step > prm.d_1:  # no lattice links without a keep-out
        return None
    lo, hi = bounds.lo, bounds.hi
    cap_cols = int(max(max_extent[0], 0.0) // spacing) + 1
    cap_rows = int(max(max_extent[1], 0.0) // spacing) + 1
    cap_layers = int(max(float(hi[2]) - 0.3 - z0, 0.0) // layer_step) + 1
    options = []
    for layers in range(1, cap_layers + 1):
        for rows in range(1, cap_rows + 1):
            cols = math.ceil(n_robots / (layers * rows))
            if cols > cap_cols or (layers - 1) * rows * cols >= n_robots:
                continue  # too wide, or an empty top layer
            k = np.arange(n_robots)
            layer, slot = np.divmod(k, rows * cols)
            off = np.stack(
                [(slot % cols) * spacing, (slot // cols) * spacing, layer * layer_step], axis=1
            )
            box_lo, box_hi = off[:, :2].min(axis=0), off[:, :2].max(axis=0)
            c_start = lo[:2] + margin - box_lo
            c_goal = hi[:2] - margin - box_hi
            if np.all(c_goal - c_start < box_hi - box_lo + 1.0):
                continue  # start and goal would overlap
            options.append(_corners(off.astype(float), c_start, c_goal, z0))
    if not options:
        return None
    starts = np.stack([s for s, _ in options])
    goals = np.stack([g for _, g in options])
    lam_s, _, ok_s = free.evaluate_state(starts)
    lam_g, _, ok_g = free.evaluate_state(goals)
    score = np.where(ok_s & ok_g, np.minimum(lam_s, lam_g), -np.inf)
    best = int(np.argmax(score))
    return options[best] if np.isfinite(score[best]) else None


def _draw_tree(
    rng: np.random.Generator, xy: np.ndarray, z0: float, height: float, crown_prob: float
) -> list[Obstacle]:
    r = round(float(rng.uniform(0.15, 0.35)), 3)
    h = round(float(rng.uniform(0.55, 0.85)) * height, 3)
    parts: list[Obstacle] = [Cylinder(_r3([xy[0], xy[1], z0 + h / 2]), r, h)]
    if rng.random() < crown_prob:
        rc = round(float(rng.uniform(0.6, 1.2)), 3)
        parts.append(Sphere(_r3([xy[0], xy[1], z0 + h]), rc))
    return parts


def _draw_rock(rng: np.random.Generator, xy: np.ndarray, z0: float) -> list[Obstacle]:
    if rng.random() < 0.5:
        r = round(float(rng.uniform(0.3, 0.9)), 3)
        return [Sphere(_r3([xy[0], xy[1], z0 + rng.uniform(-0.3, 0.3) * r]), r)]
    sx, sy = rng.uniform(0.5, 1.6, size=2)
    sz = float(rng.uniform(0.3, 1.0))
    yaw_deg = round(float(rng.uniform(0.0, 180.0)), 1)
    return [Box(_r3([xy[0], xy[1], z0 + sz / 2]), _r3([sx, sy, sz]), math.radians(yaw_deg))]


def _footprint(parts: Sequence[Obstacle]) -> float:
    """Horizontal radius (m) of the base of a tree or rock (for spacing them apart)."""
    o = parts[0]
    if isinstance(o, Box):
        return 0.5 * float(np.hypot(o.size[0], o.size[1]))
    return float(o.radius)


def _gap_to_box(parts: Sequence[Obstacle], lo: np.ndarray, hi: np.ndarray) -> float:
    """A lower bound (m) on the horizontal gap between ``parts`` and the rectangle [lo, hi]."""
    gap = np.inf
    for o in parts:
        c = o.center[:2]
        r = 0.5 * float(np.hypot(o.size[0], o.size[1])) if isinstance(o, Box) else float(o.radius)
        d = np.hypot(*np.maximum(np.maximum(lo - c, c - hi), 0.0))
        gap = min(gap, float(d) - r)
    return gap


def _interferes(
    parts: Sequence[Obstacle], fleets: Sequence[np.ndarray], params: GCMParams, zone_margin: float
) -> bool:
    """Whether ``parts`` change any weight of a fleet or crowd a robot (see module docstring)."""
    field = ObstacleField(parts)
    model = GCMModel(params, field, None)
    for q in fleets:
        if field.min_clearance(q[:, :3]).min() < params.d_M + zone_margin:
            return True
        w = model.evaluate(q, need_weights=True).weights
        assert w is not None
        if np.any(w["alpha_e"] < params.k_alpha_e):
            return True
        linked = (w["gamma_a"] > 0) & (w["beta"] > 0)
        if np.any(linked & (w["gamma_b"] < params.k_gamma_b)):
            return True
    return False


def _scatter(
    rng: np.random.Generator,
    n: int,
    lo: np.ndarray,
    hi: np.ndarray,
    z0: float,
    height: float,
    fleets: tuple[np.ndarray, np.ndarray],
    params: GCMParams,
    placed: list[tuple[np.ndarray, float]],
    tree_fraction: float,
    zone_margin: float = 0.5,
    crown_prob: float = 0.6,
) -> list[Obstacle]:
    """Up to ``n`` trees and rocks on the ground at ``z0`` in the rectangle ``[lo, hi]``, apart
    from each other and from ``placed`` (extended), none changing a weight of ``fleets``."""
    # Robots and links lie in the fleets' horizontal bounding boxes: a part farther than
    # `reach` from both cannot change a weight, so the exact test is skipped for it.
    boxes = [(q[:, :2].min(axis=0), q[:, :2].max(axis=0)) for q in fleets]
    reach = max(params.d_M + zone_margin, params.d_o_max) + 1e-6
    out: list[Obstacle] = []
    for _ in range(n):
        for _try in range(200):
            xy = rng.uniform(lo, hi)
            if rng.random() < tree_fraction:
                parts = _draw_tree(rng, xy, z0, height, crown_prob)
            else:
                parts = _draw_rock(rng, xy, z0)
            r = _footprint(parts)
            if any(np.hypot(*(xy - c)) < r + rc + 0.4 for c, rc in placed):
                continue
            near = any(_gap_to_box(parts, b_lo, b_hi) < reach for b_lo, b_hi in boxes)
            if near and _interferes(parts, fleets, params, zone_margin):
                continue
            placed.append((xy, r))
            out.extend(parts)
            break
        else:  # no free spot in 200 draws: the area is full
            break
    return out


def generate_forest(
    seed: int | np.random.Generator,
    *,
    size: Sequence[float] = (20.0, 20.0, 5.0),
    density: float = 0.06,
    n_robots: int = 4,
    name: str | None = None,
    tree_fraction: float = 0.65,
    crown_prob: float = 0.6,
    zone_margin: float = 0.5,
    params: GCMParams | None = None,
) -> Scenario:
    """A random forest-like scenario whose start and goal are valid GCM configurations.

    Args:
        seed: a non-negative integer or a ``numpy.random.Generator`` (used as is).
        size: workspace extent (x, y, z), m; the workspace spans ``[0, size]``.
        density: trees and rocks per square metre of ground (0.06 puts 24 on 20 x 20 m).
        n_robots: fleet size, 2 to :data:`MAX_ROBOTS` (a grid formation, see :func:`formation`;
            a packed lattice in as many layers as the height allows where that grid is not
            valid). Every size in that range gets a valid start and goal in the default
            20 x 20 x 5 m workspace (``tests/test_generate.py`` checks each).
        name: scenario name; default ``forest-s{seed}`` (``forest-generated`` for a Generator).
        tree_fraction: probability that an obstacle is a tree rather than a rock.
        crown_prob: probability that a tree has a sphere crown.
        zone_margin: extra clearance (m) beyond ``d_M`` kept between every obstacle and every
            start or goal robot.
        params: GCM parameters (default: the spec's defaults).

    Returns:
        The scenario (``source=None``). Fewer obstacles than asked are placed only when no
        free spot is found in ``200`` draws per obstacle (very high densities).

    Raises:
        ValueError: bad arguments, or a fleet that does not fit the workspace.
    """
    rng = _rng(seed)
    if (
        isinstance(n_robots, bool)
        or not isinstance(n_robots, (int, np.integer))
        or not 2 <= n_robots <= MAX_ROBOTS
    ):
        raise ValueError(f"n_robots must be an integer in [2, {MAX_ROBOTS}], got {n_robots!r}")
    ext = np.asarray(size, dtype=float).reshape(-1)
    if ext.shape != (3,) or not np.all(np.isfinite(ext)) or np.any(ext <= 0):
        raise ValueError(f"size must be 3 positive finite numbers (x, y, z in m), got {size!r}")
    if not (math.isfinite(density) and density >= 0):
        raise ValueError(
            f"density must be a finite number >= 0 (obstacles per m^2), got {density!r}"
        )
    for label, p in (("tree_fraction", tree_fraction), ("crown_prob", crown_prob)):
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"{label} must be in [0, 1], got {p!r}")
    params = GCMParams() if params is None else params
    bounds = Bounds(np.zeros(3), ext)
    start, goal = _fleet_formation(bounds, int(n_robots), params)
    if name is None:
        name = "forest-generated" if isinstance(seed, np.random.Generator) else f"forest-s{seed}"

    n_target = int(round(density * ext[0] * ext[1]))
    placed: list[tuple[np.ndarray, float]] = []  # (xy, footprint radius)
    z_ground = 0.0
    obstacles = _scatter(
        rng,
        n_target,
        np.array([0.3, 0.3]),
        ext[:2] - 0.3,
        z_ground,
        float(ext[2]),
        (start, goal),
        params,
        placed,
        tree_fraction,
        zone_margin,
        crown_prob,
    )

    n_trees = sum(isinstance(o, Cylinder) for o in obstacles)
    n_rocks = len(placed) - n_trees
    seed_text = "a caller's Generator" if isinstance(seed, np.random.Generator) else f"seed {seed}"
    description = (
        f"Procedural forest (gcm_env.generate.generate_forest, {seed_text}): "
        f"{ext[0]:g} x {ext[1]:g} x {ext[2]:g} m, density {density:g}/m^2, {n_trees} trees and "
        f"{n_rocks} rocks; {n_robots} robots cross from the (min x, min y) corner to the "
        f"opposite one."
    )
    scenario = Scenario(
        name=name,
        bounds=bounds,
        start=start,
        goal=goal,
        obstacles=tuple(obstacles),
        gcm=params,
        description=description,
    )
    model = GCMModel.from_scenario(scenario)
    for key, q in (("start", start), ("goal", goal)):
        why = model.explain_invalid(q)
        if why is not None:  # pragma: no cover - guarded by _interferes
            raise RuntimeError(f"generate_forest produced an invalid {key}: {why}")
    return scenario
