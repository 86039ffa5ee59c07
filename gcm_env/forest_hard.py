"""The hard forest: the layout of the paper's realistic scenario (Fig. 7-8), seeded.

Solana et al. (MRS 2017, section VI.C): a 20 x 20 x 5 m forest whose fleet crosses from one
corner to the opposite one through three areas: "on the bottom left, where the formation
starts, a relatively empty area over a plateau; on the right another big plateau cluttered with
obstacles (rocks and trees) which offer very narrow passages; between the two plateau areas, a
dry river offers a lower passage below the leaves (the big green rectangles)". Their planner
took about an hour on it. :func:`generate_hard_forest` builds that layout:

* two plateaus, boxes ``PLATEAU_HEIGHT`` m high spanning the workspace's width, on either side
  of a dry river band (``RIVER_X``) whose bed is the floor;
* a canopy over the river: boxes from ``CANOPY_BOTTOM`` m up to the ceiling, over the whole
  river band and overhanging both banks, so the fleet cannot fly over it and must dive
  between the plateau's edge and the leaves, then cross the river under them, between the
  trunks that carry them (cylinders standing in the river bed);
* a sparse start plateau (``density_start``) and a dense goal plateau (``density_goal``) of
  trees and rocks drawn as :func:`gcm_env.generate.generate_forest` draws them, standing on the
  plateau, each redrawn when it would change a weight of the start or goal formation.

The fleet starts and ends as :func:`gcm_env.generate.generate_forest`'s formations (the
bottom-left and top-right corners), ``PLATEAU_HEIGHT`` higher. Same seed, same scenario.
"""

from __future__ import annotations

import math

import numpy as np

from gcm_env.connectivity import GCMModel
from gcm_env.generate import (
    _fleet_formation,
    _interferes,
    _r3,
    _rng,
    _scatter,
)
from gcm_env.scenario import Bounds, Box, Cylinder, GCMParams, Obstacle, Scenario

__all__ = ["CANOPY_BOTTOM", "PLATEAU_HEIGHT", "RIVER_X", "SIZE", "generate_hard_forest"]

#: Workspace extent, m (the paper's).
SIZE = (20.0, 20.0, 5.0)
#: Height of both plateaus above the river bed, m.
PLATEAU_HEIGHT = 0.6
#: The river band, x from .. to, m (the plateaus lie on either side, across the whole width).
RIVER_X = (8.5, 11.5)
#: Height of the underside of the canopy, m: the passage under it is
#: ``CANOPY_BOTTOM - PLATEAU_HEIGHT`` high at the banks.
CANOPY_BOTTOM = 2.0
#: How far the canopy overhangs each bank, m.
CANOPY_OVERHANG = 0.6


def generate_hard_forest(
    seed: int | np.random.Generator,
    *,
    n_robots: int = 4,
    density_start: float = 0.02,
    density_goal: float = 0.14,
    trunks: int = 5,
    name: str | None = None,
    params: GCMParams | None = None,
) -> Scenario:
    """The paper's forest layout (see the module docstring), seeded.

    Args:
        seed: a non-negative integer or a ``numpy.random.Generator`` (used as is).
        n_robots: fleet size (2 and up, while its formations stay clear of the canopy).
        density_start: trees and rocks per m^2 on the start plateau.
        density_goal: trees and rocks per m^2 on the goal plateau.
        trunks: trunks carrying the canopy, standing in the river bed.
        name: scenario name; default ``forest-hard-s{seed}``.
        params: GCM parameters (default: the spec's).

    Raises:
        ValueError: bad arguments, or a fleet whose formations would touch the canopy.
    """
    for label, d in (("density_start", density_start), ("density_goal", density_goal)):
        if not (math.isfinite(d) and 0 <= d <= 1):
            raise ValueError(f"{label} must be in [0, 1] obstacles per m^2, got {d!r}")
    if isinstance(trunks, bool) or not isinstance(trunks, (int, np.integer)) or trunks < 0:
        raise ValueError(f"trunks must be an integer >= 0, got {trunks!r}")
    rng = _rng(seed)
    params = GCMParams() if params is None else params
    ext = np.asarray(SIZE)
    bounds = Bounds(np.zeros(3), ext)
    start, goal = _fleet_formation(bounds, int(n_robots), params)
    start[:, 2] += PLATEAU_HEIGHT
    goal[:, 2] += PLATEAU_HEIGHT
    if name is None:
        name = (
            "forest-hard-generated"
            if isinstance(seed, np.random.Generator)
            else (f"forest-hard-s{seed}")
        )

    x0, x1 = RIVER_X
    h = PLATEAU_HEIGHT
    ground: list[Obstacle] = [
        Box(_r3([x0 / 2, ext[1] / 2, h / 2]), _r3([x0, ext[1], h])),
        Box(_r3([(x1 + ext[0]) / 2, ext[1] / 2, h / 2]), _r3([ext[0] - x1, ext[1], h])),
    ]
    # The canopy: four leaves over the river, edge to edge, from CANOPY_BOTTOM to the ceiling.
    cx0, cx1 = x0 - CANOPY_OVERHANG, x1 + CANOPY_OVERHANG
    leaf_h = float(ext[2]) - CANOPY_BOTTOM
    canopy: list[Obstacle] = [
        Box(
            _r3([(cx0 + cx1) / 2, (k + 0.5) * ext[1] / 4, CANOPY_BOTTOM + leaf_h / 2]),
            _r3([cx1 - cx0, ext[1] / 4, leaf_h]),
        )
        for k in range(4)
    ]
    fleets = (start, goal)
    for o in (*ground, *canopy):
        if _interferes([o], fleets, params, 0.0):
            raise ValueError(
                f"{n_robots} robots do not fit the hard forest: their formations reach the "
                f"plateau or the canopy (river at x {x0:g}..{x1:g} m)"
            )

    placed: list[tuple[np.ndarray, float]] = []
    river: list[Obstacle] = []
    for _ in range(int(trunks)):  # trunks in the river bed, spread along it
        for _try in range(200):
            xy = np.array([rng.uniform(x0 + 0.6, x1 - 0.6), rng.uniform(0.5, ext[1] - 0.5)])
            r = round(float(rng.uniform(0.2, 0.35)), 3)
            if any(np.hypot(*(xy - c)) < r + rc + 1.5 for c, rc in placed):
                continue
            placed.append((xy, r))
            river.append(Cylinder(_r3([xy[0], xy[1], CANOPY_BOTTOM / 2]), r, CANOPY_BOTTOM))
            break
    tree_h = float(ext[2]) - h
    sparse = _scatter(
        rng,
        int(round(density_start * x0 * ext[1])),
        np.array([0.3, 0.3]),
        np.array([x0 - 0.3, ext[1] - 0.3]),
        h,
        tree_h,
        fleets,
        params,
        placed,
        0.5,
    )
    dense = _scatter(
        rng,
        int(round(density_goal * (ext[0] - x1) * ext[1])),
        np.array([x1 + 0.3, 0.3]),
        np.array([ext[0] - 0.3, ext[1] - 0.3]),
        h,
        tree_h,
        fleets,
        params,
        placed,
        0.65,
    )
    seed_text = "a caller's Generator" if isinstance(seed, np.random.Generator) else f"seed {seed}"
    description = (
        f"Hard forest after the paper's Fig. 7 (gcm_env.forest_hard, {seed_text}): a sparse "
        f"start plateau ({len(sparse)} parts), a dry river at x {x0:g}..{x1:g} m under a canopy "
        f"from {CANOPY_BOTTOM:g} m to the ceiling on {len(river)} trunks, and a dense goal "
        f"plateau ({len(dense)} parts); plateaus {h:g} m high; {n_robots} robots."
    )
    scenario = Scenario(
        name=name,
        bounds=bounds,
        start=start,
        goal=goal,
        obstacles=tuple([*ground, *canopy, *river, *sparse, *dense]),
        gcm=params,
        description=description,
    )
    model = GCMModel.from_scenario(scenario)
    for key, q in (("start", start), ("goal", goal)):
        why = model.explain_invalid(q)
        if why is not None:
            raise ValueError(f"{n_robots} robots: the hard forest's {key} is not valid: {why}")
    return scenario
