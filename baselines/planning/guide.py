"""A workspace guide for planar scenarios, and a sampler that draws fleets along it.

Why: on a plane the robots cannot pass over one another, so a fleet crosses a passage narrower
than its formation (``warehouse``'s 1.3 m aisle through shelf row B) only in single file. The
GCM shooting function places a chain of robots anywhere in the bounds; the chance that a sample
lies *in* such a passage, filed along it, is tiny, and the trees stall at its mouth
(docs/results.md, "Planning time, the planner alone").

* :func:`plane_guide` computes a centroid guide path: a grid over the planner's bounds at the
  robots' height, the cells whose clearance (distance to the nearest obstacle) is at least
  ``clearance``, and the cheapest 8-connected grid path (Dijkstra, each step's length times a
  penalty for low clearance so the guide keeps to the middle of passages) from the cell nearest
  the start fleet's centroid to the cell nearest the goal fleet's. The obstacles are thus
  inflated by the robots' keep-out distance, the configuration-space obstacle of a point robot.
* :class:`GuidedSampler` wraps a sampler: a fraction ``fraction`` of its samples is replaced by
  fleets filed along the guide (a random place on the guide, the robots spread along its arc
  length with random spacings, plus noise across it), the rest are the wrapped sampler's
  (the GCM shooting function) as before. It computes the guide when the planner calls
  :meth:`GuidedSampler.prepare` with the start and goal of a search (the planner knows no
  geometry; the hook is duck-typed). Without a guide (no free grid path from start to goal)
  it is the wrapped sampler itself.

The guide is a sampling bias only: every sample still faces the planner's validity check and
transition test, so what the planner returns is checked exactly as before; the guide changes
where the trees are pulled, never what is accepted.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from baselines.planning.space import FleetSpace

__all__ = ["GuideParams", "Guide", "GuidedSampler", "plane_guide"]


@dataclass(frozen=True)
class GuideParams:
    """Settings of the planar guide and of the guided sampler.

    Attributes:
        fraction: share of the samples drawn along the guide, [0, 1] (default 0.8); the others
            are the wrapped sampler's. On ``warehouse``, seeds 0-9, 60 000 iterations: median
            iterations to a path 5 060 at 0.8, about 9 000-12 000 at 0.6-0.7 and 15 000-20 000
            at 0.5 (the default cooling; unsolved without the guide); on ``planar_academic``
            and ``planar_open`` 0.5 and 0.8 both cut them 3-10x; 1.0 (no GCM samples at
            all) had a slow outlier on ``planar_academic``.
        cell: grid cell side, m (> 0; default 0.1).
        clearance: clearance every guide cell keeps from the obstacles, m; ``None`` (default):
            the model's ``d_M`` (where the robot-obstacle weight ``alpha_e`` is 1), falling
            back to ``d_m`` (the hard keep-out) plus half a cell when no path keeps ``d_M``.
        clearance_weight: how strongly the guide keeps to the middle of passages: a grid step
            costs its length times ``1 + clearance_weight * (1 - min(c, c_sat) / c_sat)``
            with ``c`` its cells' clearance and ``c_sat`` the communication range ``D`` / 2
            (default 2).
        spacing: ``(lo, hi)`` m: consecutive robots along the guide are this far apart in arc
            length, uniform (default ``None``: ``(dxy_max, D / 2)`` of the model: apart enough
            for the robot-robot weight, close enough that most pairs of a 4-robot file are
            linked, which keeps ``lambda2`` and so the cost near a compact formation's).
        lateral: standard deviation of each robot's offset across the guide, m (default
            ``None``: ``d_M - d_m``, the width of the obstacle weight's ramp).
        narrow_bias: the file's centre is drawn on the guide with a density proportional to
            ``(c_sat / max(c, d_m)) ** narrow_bias`` per unit length (``c`` the guide's
            clearance there, capped at ``c_sat = D / 2``): narrow passages, where the GCM
            samples rarely fall, get more guide samples. 0 (default): uniform in arc length
            (1 and 2 made no difference on ``warehouse``, seeds 0-19).
    """

    fraction: float = 0.8
    cell: float = 0.1
    clearance: float | None = None
    clearance_weight: float = 2.0
    spacing: tuple[float, float] | None = None
    lateral: float | None = None
    narrow_bias: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.fraction <= 1.0:
            raise ValueError(f"fraction must be in [0, 1], got {self.fraction}")
        if not (math.isfinite(self.cell) and self.cell > 0):
            raise ValueError(f"cell must be finite and > 0 m, got {self.cell}")
        if self.clearance is not None and not self.clearance >= 0:
            raise ValueError(f"clearance must be >= 0 m, got {self.clearance}")
        if not self.clearance_weight >= 0:
            raise ValueError(f"clearance_weight must be >= 0, got {self.clearance_weight}")
        if self.spacing is not None:
            lo, hi = self.spacing
            if not 0 <= lo <= hi:
                raise ValueError(f"spacing must be (lo, hi) with 0 <= lo <= hi, got {self.spacing}")
        if self.lateral is not None and not self.lateral >= 0:
            raise ValueError(f"lateral must be >= 0 m, got {self.lateral}")
        if not (math.isfinite(self.narrow_bias) and self.narrow_bias >= 0):
            raise ValueError(f"narrow_bias must be finite and >= 0, got {self.narrow_bias}")

    def to_dict(self) -> dict:
        d = asdict(self)
        if d["spacing"] is not None:
            d["spacing"] = list(d["spacing"])
        return d


@dataclass(frozen=True)
class Guide:
    """A guide polyline on the plane, parametrised by arc length.

    Attributes:
        points: (K, 2) vertices, m (K >= 2).
        arc: (K,) cumulative arc length, m (``arc[0] = 0``).
        clearance: the clearance the guide's cells keep, m.
        vertex_clearance: (K,) the obstacle clearance at each vertex, m.
    """

    points: np.ndarray
    arc: np.ndarray
    clearance: float
    vertex_clearance: np.ndarray

    @property
    def length(self) -> float:
        return float(self.arc[-1])

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points (..., 2) at arc lengths ``s`` (clipped to the guide), unit tangents (..., 2)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        i = np.clip(np.searchsorted(self.arc, s, side="right") - 1, 0, len(self.arc) - 2)
        seg = self.points[i + 1] - self.points[i]
        ln = self.arc[i + 1] - self.arc[i]
        t = ((s - self.arc[i]) / np.where(ln > 0, ln, 1.0))[..., None]
        tangent = seg / np.where(ln > 0, ln, 1.0)[..., None]
        return self.points[i] + t * seg, tangent


def _clearance_grid(field, space: FleetSpace, cell: float):
    """Cell centres (nx, ny) axes and the clearance (nx, ny) at the robots' height."""
    lo, hi = space.lo[:2], space.hi[:2]
    nx = max(2, int(math.ceil((hi[0] - lo[0]) / cell)))
    ny = max(2, int(math.ceil((hi[1] - lo[1]) / cell)))
    xs = np.linspace(lo[0], hi[0], nx)
    ys = np.linspace(lo[1], hi[1], ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    pts = np.stack([gx, gy, np.full_like(gx, float(space.fixed_height))], axis=-1)
    clr = np.asarray(field.min_clearance(pts), dtype=float)
    return xs, ys, np.where(np.isfinite(clr), clr, 1e9)


def _grid_path(free, cost_factor, xs, ys, a, b):
    """Cheapest 8-connected path of free cells from cell index ``a`` to ``b`` (flat), or None."""
    nx, ny = free.shape
    idx = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, w = [], [], []
    hx, hy = xs[1] - xs[0], ys[1] - ys[0]
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        i0, i1 = max(0, -di), nx - max(0, di)
        j0, j1 = max(0, -dj), ny - max(0, dj)
        src = idx[i0:i1, j0:j1]
        dst = idx[i0 + di : i1 + di, j0 + dj : j1 + dj]
        ok = free[i0:i1, j0:j1] & free[i0 + di : i1 + di, j0 + dj : j1 + dj]
        if di and dj:  # a diagonal step must not cut an obstacle's corner
            ok &= free[i0 + di : i1 + di, j0:j1] & free[i0:i1, j0 + dj : j1 + dj]
        step = math.hypot(di * hx, dj * hy)
        f = 0.5 * (cost_factor[i0:i1, j0:j1] + cost_factor[i0 + di : i1 + di, j0 + dj : j1 + dj])
        rows.append(src[ok])
        cols.append(dst[ok])
        w.append(step * f[ok])
    # scipy here, not at import: 3D planning (and the OMPL peer's lean venv) never needs it
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    graph = csr_matrix(
        (np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))),
        shape=(nx * ny, nx * ny),
    )
    dist, pred = dijkstra(graph, indices=a, return_predecessors=True)
    if not np.isfinite(dist[b]):
        return None
    path = [b]
    while path[-1] != a:
        path.append(int(pred[path[-1]]))
    return np.array(path[::-1])


def plane_guide(
    field,
    space: FleetSpace,
    start: np.ndarray,
    goal: np.ndarray,
    params: GuideParams,
    *,
    d_m: float,
    d_M: float,
    D: float,
    grid=None,
) -> Guide | None:
    """The centroid guide from ``start`` to ``goal`` (both (N, 4)) on a planar space, or None.

    Args:
        field: the obstacles (anything with ``min_clearance(points (..., 3))``).
        space: a planar :class:`FleetSpace` (its bounds and ``fixed_height``).
        start, goal: the fleet's endpoints; the guide joins their centroids' nearest free cells.
        params: :class:`GuideParams`.
        d_m, d_M, D: the model's keep-out, saturation and range distances, m.
        grid: a precomputed ``_clearance_grid(field, space, params.cell)`` (speed only).

    Returns:
        the guide, or None when no grid path keeps the clearance (or the space is not planar).
    """
    if space.fixed_height is None:
        return None
    xs, ys, clr = grid if grid is not None else _clearance_grid(field, space, params.cell)
    c_sat = max(D / 2.0, 1e-9)
    factor = 1.0 + params.clearance_weight * (1.0 - np.minimum(clr, c_sat) / c_sat)
    wanted = (
        [params.clearance]
        if params.clearance is not None
        else [d_M, 0.5 * (d_m + d_M), d_m + 0.5 * params.cell]
    )
    ends = np.stack([np.mean(np.asarray(q, float)[:, :2], axis=0) for q in (start, goal)])
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    for c_req in wanted:
        free = clr >= c_req
        if not free.any():
            continue
        cells = np.flatnonzero(free.ravel())
        d2 = (gx.ravel()[cells, None] - ends[None, :, 0]) ** 2 + (
            gy.ravel()[cells, None] - ends[None, :, 1]
        ) ** 2
        a, b = (int(cells[np.argmin(d2[:, k])]) for k in range(2))
        if a == b:
            continue
        path = _grid_path(free, factor, xs, ys, a, b)
        if path is None:
            continue
        i, j = np.unravel_index(path, free.shape)
        pts = np.stack([xs[i], ys[j]], axis=1)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        return Guide(pts, arc, float(c_req), clr[i, j].copy())
    return None


class GuidedSampler:
    """A sampler mixing fleets filed along a planar guide into another sampler's samples.

    Args:
        base: the wrapped sampler (the GCM shooting function, normally).
        model: the GCM model (its obstacles and parameters ``d_m``, ``d_M``, ``D``, ``dxy_max``).
        space: the planner's (planar) space.
        params: :class:`GuideParams`.

    Each batch of ``n``: ``base.sample_batch(rng, n)``, then a draw per sample of whether it is
    replaced (probability ``params.fraction``), then the replacements. A guide sample: the
    robots (in a random order) at ``s0 - span / 2 + cumsum(spacings)`` with spacings uniform in
    ``params.spacing`` and ``s0`` drawn with the ``narrow_bias`` density (then moved so the
    file fits on the guide), each moved across the guide by a normal offset of deviation
    ``params.lateral``, clipped to the bounds; yaw uniform. Same generator state, same samples.
    """

    def __init__(self, base, model, space: FleetSpace, params: GuideParams | None = None) -> None:
        if space.fixed_height is None:
            raise ValueError("GuidedSampler needs a planar space (fixed_height)")
        self.base = base
        self.model = model
        self.space = space
        self.params = params or GuideParams()
        g = model.params
        self.spacing = self.params.spacing or (float(g.dxy_max), float(g.D) / 2.0)
        self.lateral = (
            self.params.lateral if self.params.lateral is not None else float(g.d_M - g.d_m)
        )
        self.guide: Guide | None = None
        self._centre_cdf: np.ndarray | None = None
        self._grid = None
        self._ends: tuple[bytes, bytes] | None = None

    def prepare(self, start: np.ndarray, goal: np.ndarray) -> Guide | None:
        """Compute (or reuse) the guide between ``start`` and ``goal``; returns it (or None)."""
        key = (np.asarray(start, float).tobytes(), np.asarray(goal, float).tobytes())
        if key == self._ends:
            return self.guide
        if self._grid is None:
            self._grid = _clearance_grid(self.model.field, self.space, self.params.cell)
        g = self.model.params
        self.guide = plane_guide(
            self.model.field,
            self.space,
            start,
            goal,
            self.params,
            d_m=float(g.d_m),
            d_M=float(g.d_M),
            D=float(g.D),
            grid=self._grid,
        )
        self._ends = key
        self._centre_cdf = None
        if self.guide is not None:
            gd = self.guide
            c_sat = float(g.D) / 2.0
            c = np.clip(0.5 * (gd.vertex_clearance[1:] + gd.vertex_clearance[:-1]), g.d_m, c_sat)
            w = np.diff(gd.arc) * (c_sat / c) ** self.params.narrow_bias
            self._centre_cdf = np.cumsum(w) / max(float(np.sum(w)), 1e-300)
        return self.guide

    def _centres(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` arc lengths (n,) on the guide with the ``narrow_bias`` density."""
        gd = self.guide
        u, v = rng.random(n), rng.random(n)
        k = np.minimum(np.searchsorted(self._centre_cdf, u, side="right"), len(gd.arc) - 2)
        return gd.arc[k] + v * (gd.arc[k + 1] - gd.arc[k])

    def guide_samples(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` fleets (n, N, 4) filed along the guide (requires a guide)."""
        s = self.space
        m = s.n_robots
        guide = self.guide
        lo, hi = self.spacing
        gaps = rng.uniform(lo, hi, size=(n, m - 1))
        offs = np.concatenate([np.zeros((n, 1)), np.cumsum(gaps, axis=1)], axis=1)
        span = offs[:, -1:]
        length = guide.length
        centre = np.clip(
            self._centres(rng, n)[:, None], span / 2.0, np.maximum(length - span / 2.0, span / 2.0)
        )
        arc = np.where(
            span > length, offs * (length / np.maximum(span, 1e-12)), offs + centre - span / 2.0
        )
        order = np.argsort(rng.random((n, m)), axis=1)
        arc = np.take_along_axis(arc, order, axis=1)
        pts, tan = guide.at(arc)
        normal = np.stack([-tan[..., 1], tan[..., 0]], axis=-1)
        pts = pts + normal * (self.lateral * rng.standard_normal((n, m)))[..., None]
        q = np.empty((n, m, 4))
        q[..., :2] = np.clip(pts, s.lo[:2], s.hi[:2])
        q[..., 2] = s.fixed_height
        q[..., 3] = rng.uniform(-math.pi, math.pi, size=(n, m))
        return q

    def sample_batch(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` configurations (n, N, 4): the wrapped sampler's, some replaced by guide ones."""
        q = np.array(self.base.sample_batch(rng, n), dtype=float)
        if self.guide is None or self.params.fraction == 0.0 or self.space.n_robots < 2:
            return q
        pick = np.flatnonzero(rng.random(n) < self.params.fraction)
        if pick.size:
            q[pick] = self.guide_samples(rng, pick.size)
        return q

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One configuration (N, 4)."""
        return self.sample_batch(rng, 1)[0]
