"""Exact distances between robots, line-of-sight segments and obstacles.

This is the only module that touches python-fcl. :class:`ObstacleField` owns the fcl objects
(the reference, used by tests and the benchmark peer) and a packed copy of the primitive shapes
(boxes with yaw, vertical cylinders, spheres) for compiled kernels that serve the hot loops.
Tests hold the kernels equal to fcl to 1e-6 on random queries.

Why compiled kernels (numba) and not vectorised numpy: the exact segment-to-solid distance is a
small 1-D convex minimisation per (segment, obstacle) pair; in numpy each step allocates
temporaries over every pair, while a scalar loop with a bounding-box cull does the work only
where an obstacle is near. Every distance here is Euclidean and exact (not sampled); inside a
solid the distance is 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import fcl
import numpy as np
from numba import njit

from gcm_env.scenario import Box, Cylinder, Obstacle, Sphere

BOX, CYLINDER, SPHERE = 0, 1, 2
_BISECTION_STEPS = 36  # segment parameter resolved to 2**-36 (distance is C1 at its minimum)


# ----------------------------------------------------------------------------- kernels


@njit(cache=True)
def _project(kind, c, ext, cs, sn, px, py, pz):
    """Closest point of one solid to the point p (p itself when inside)."""
    dx, dy, dz = px - c[0], py - c[1], pz - c[2]
    if kind == BOX:
        lx = cs * dx + sn * dy  # into the box frame (rotate by -yaw)
        ly = -sn * dx + cs * dy
        lx = min(max(lx, -ext[0]), ext[0])
        ly = min(max(ly, -ext[1]), ext[1])
        lz = min(max(dz, -ext[2]), ext[2])
        return c[0] + cs * lx - sn * ly, c[1] + sn * lx + cs * ly, c[2] + lz
    if kind == CYLINDER:
        r = math.sqrt(dx * dx + dy * dy)
        if r > ext[0]:
            dx *= ext[0] / r
            dy *= ext[0] / r
        return c[0] + dx, c[1] + dy, c[2] + min(max(dz, -ext[1]), ext[1])
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    if r > ext[0]:
        s = ext[0] / r
        return c[0] + dx * s, c[1] + dy * s, c[2] + dz * s
    return px, py, pz


@njit(cache=True)
def point_closest(kind, c, ext, cs, sn, px, py, pz):
    """Distance from p to one solid and the closest point on it: (d, ox, oy, oz)."""
    ox, oy, oz = _project(kind, c, ext, cs, sn, px, py, pz)
    d = math.sqrt((px - ox) ** 2 + (py - oy) ** 2 + (pz - oz) ** 2)
    return d, ox, oy, oz


@njit(cache=True)
def segment_closest(kind, c, ext, cs, sn, ax, ay, az, ux, uy, uz):
    """Distance from the segment a + t u, t in [0, 1], to one solid: (d, t, ox, oy, oz).

    ``phi(t) = dist(a + t u)^2 / 2`` is convex with the monotone derivative
    ``(p(t) - proj(p(t))) . u``; the minimiser is found by bisection on its sign.
    """
    uu = ux * ux + uy * uy + uz * uz
    lo, hi = 0.0, 1.0
    if uu > 0.0:
        ox, oy, oz = _project(kind, c, ext, cs, sn, ax, ay, az)
        g0 = (ax - ox) * ux + (ay - oy) * uy + (az - oz) * uz
        bx, by, bz = ax + ux, ay + uy, az + uz
        ox, oy, oz = _project(kind, c, ext, cs, sn, bx, by, bz)
        g1 = (bx - ox) * ux + (by - oy) * uy + (bz - oz) * uz
        if g0 >= 0.0:
            hi = 0.0
        elif g1 <= 0.0:
            lo = 1.0
        else:
            for _ in range(_BISECTION_STEPS):
                m = 0.5 * (lo + hi)
                px, py, pz = ax + m * ux, ay + m * uy, az + m * uz
                ox, oy, oz = _project(kind, c, ext, cs, sn, px, py, pz)
                g = (px - ox) * ux + (py - oy) * uy + (pz - oz) * uz
                if g > 0.0:
                    hi = m
                elif g < 0.0:
                    lo = m
                else:
                    lo = hi = m
                    break
    else:
        hi = 0.0
    t = 0.5 * (lo + hi)
    px, py, pz = ax + t * ux, ay + t * uy, az + t * uz
    ox, oy, oz = _project(kind, c, ext, cs, sn, px, py, pz)
    d = math.sqrt((px - ox) ** 2 + (py - oy) ** 2 + (pz - oz) ** 2)
    return d, t, ox, oy, oz


@njit(cache=True)
def aabb_gap(lo, hi, ax, ay, az, bx, by, bz):
    """Lower bound on the distance between the box [lo, hi] and the segment [a, b]."""
    gx = max(lo[0] - max(ax, bx), min(ax, bx) - hi[0], 0.0)
    gy = max(lo[1] - max(ay, by), min(ay, by) - hi[1], 0.0)
    gz = max(lo[2] - max(az, bz), min(az, bz) - hi[2], 0.0)
    return math.sqrt(gx * gx + gy * gy + gz * gz)


@njit(cache=True)
def _point_distances(points, kind, center, ext, rot, out_d, out_o):
    for m in range(points.shape[0]):
        for k in range(kind.shape[0]):
            d, ox, oy, oz = point_closest(
                kind[k],
                center[k],
                ext[k],
                rot[k, 0],
                rot[k, 1],
                points[m, 0],
                points[m, 1],
                points[m, 2],
            )
            out_d[m, k] = d
            out_o[m, k, 0], out_o[m, k, 1], out_o[m, k, 2] = ox, oy, oz


@njit(cache=True, nogil=True)
def _min_distances(points, kind, center, ext, rot, lo, hi, out):
    """Distance from each point to the nearest obstacle, skipping boxes that cannot be nearer."""
    for m in range(points.shape[0]):
        px, py, pz = points[m, 0], points[m, 1], points[m, 2]
        best = np.inf
        for k in range(kind.shape[0]):
            if aabb_gap(lo[k], hi[k], px, py, pz, px, py, pz) >= best:
                continue
            d = point_closest(kind[k], center[k], ext[k], rot[k, 0], rot[k, 1], px, py, pz)[0]
            if d < best:
                best = d
        out[m] = best


@njit(cache=True)
def _segment_distances(a, b, kind, center, ext, rot, out_d, out_t, out_o):
    for m in range(a.shape[0]):
        ux, uy, uz = b[m, 0] - a[m, 0], b[m, 1] - a[m, 1], b[m, 2] - a[m, 2]
        for k in range(kind.shape[0]):
            d, t, ox, oy, oz = segment_closest(
                kind[k],
                center[k],
                ext[k],
                rot[k, 0],
                rot[k, 1],
                a[m, 0],
                a[m, 1],
                a[m, 2],
                ux,
                uy,
                uz,
            )
            out_d[m, k] = d
            out_t[m, k] = t
            out_o[m, k, 0], out_o[m, k, 1], out_o[m, k, 2] = ox, oy, oz


@njit(cache=True)
def _ray_hit(kind, c, ext, cs, sn, px, py, pz, dx, dy, dz, max_range):
    """Distance along the unit ray p + s d to the first point of one solid (max_range if none)."""
    # Move into the solid's frame; the ray enters where every slab / quadric constraint holds.
    ox, oy, oz = px - c[0], py - c[1], pz - c[2]
    if kind == BOX:
        lo_s, hi_s = 0.0, max_range
        o = (cs * ox + sn * oy, -sn * ox + cs * oy, oz)
        v = (cs * dx + sn * dy, -sn * dx + cs * dy, dz)
        for i in range(3):
            if abs(v[i]) < 1e-15:
                if abs(o[i]) > ext[i]:
                    return max_range
            else:
                t1, t2 = (-ext[i] - o[i]) / v[i], (ext[i] - o[i]) / v[i]
                lo_s = max(lo_s, min(t1, t2))
                hi_s = min(hi_s, max(t1, t2))
        return lo_s if lo_s <= hi_s else max_range
    if kind == SPHERE:
        bq = ox * dx + oy * dy + oz * dz
        cq = ox * ox + oy * oy + oz * oz - ext[0] * ext[0]
        if cq <= 0.0:
            return 0.0
        disc = bq * bq - cq
        if disc < 0.0 or bq > 0.0:
            return max_range
        s = -bq - math.sqrt(disc)
        return s if s <= max_range else max_range
    # Vertical cylinder: radial quadric interval intersected with the height slab.
    lo_s, hi_s = 0.0, max_range
    if abs(dz) < 1e-15:
        if abs(oz) > ext[1]:
            return max_range
    else:
        t1, t2 = (-ext[1] - oz) / dz, (ext[1] - oz) / dz
        lo_s, hi_s = max(lo_s, min(t1, t2)), min(hi_s, max(t1, t2))
    aq = dx * dx + dy * dy
    cq = ox * ox + oy * oy - ext[0] * ext[0]
    if aq < 1e-15:
        if cq > 0.0:
            return max_range
    else:
        bq = ox * dx + oy * dy
        disc = bq * bq - aq * cq
        if disc < 0.0:
            return max_range
        sq = math.sqrt(disc)
        lo_s, hi_s = max(lo_s, (-bq - sq) / aq), min(hi_s, (-bq + sq) / aq)
    return lo_s if lo_s <= hi_s else max_range


@njit(cache=True, nogil=True)
def _ray_distances(origins, dirs, max_range, kind, center, ext, rot, aabb_lo, aabb_hi, out):
    for m in range(origins.shape[0]):
        px, py, pz = origins[m, 0], origins[m, 1], origins[m, 2]
        for r in range(dirs.shape[0]):
            dx, dy, dz = dirs[r, 0], dirs[r, 1], dirs[r, 2]
            best = max_range
            for k in range(kind.shape[0]):
                # cull: the ray's segment up to the best hit so far misses the obstacle's box
                if (
                    aabb_gap(
                        aabb_lo[k],
                        aabb_hi[k],
                        px,
                        py,
                        pz,
                        px + best * dx,
                        py + best * dy,
                        pz + best * dz,
                    )
                    > 0.0
                ):
                    continue
                s = _ray_hit(
                    kind[k], center[k], ext[k], rot[k, 0], rot[k, 1], px, py, pz, dx, dy, dz, best
                )
                if s < best:
                    best = s
            out[m, r] = best


# ----------------------------------------------------------------------------- field


class ObstacleField:
    """The obstacles of a scenario: exact distances by compiled kernels, with an fcl reference.

    Args:
        obstacles: the scenario's solids.

    Attributes:
        kind: (K,) int, 0 box, 1 cylinder, 2 sphere.
        center: (K, 3) m.
        ext: (K, 3): box half sizes; cylinder (radius, half height, 0); sphere (radius, 0, 0).
        rot: (K, 2): cos and sin of the yaw (boxes; 1, 0 otherwise).
        aabb_lo, aabb_hi: (K, 3) world-aligned bounding boxes, m.
    """

    def __init__(self, obstacles: Sequence[Obstacle]) -> None:
        self.obstacles = tuple(obstacles)
        k = len(self.obstacles)
        self.kind = np.zeros(k, dtype=np.int64)
        self.center = np.zeros((k, 3))
        self.ext = np.zeros((k, 3))
        self.rot = np.tile([1.0, 0.0], (k, 1))
        half = np.zeros((k, 3))
        for i, o in enumerate(self.obstacles):
            self.center[i] = o.center
            if isinstance(o, Box):
                self.kind[i] = BOX
                self.ext[i] = 0.5 * np.asarray(o.size)
                c, s = math.cos(o.yaw), math.sin(o.yaw)
                self.rot[i] = (c, s)
                hx, hy, hz = self.ext[i]
                half[i] = (abs(c) * hx + abs(s) * hy, abs(s) * hx + abs(c) * hy, hz)
            elif isinstance(o, Cylinder):
                self.kind[i] = CYLINDER
                self.ext[i] = (o.radius, 0.5 * o.height, 0.0)
                half[i] = (o.radius, o.radius, 0.5 * o.height)
            elif isinstance(o, Sphere):
                self.kind[i] = SPHERE
                self.ext[i] = (o.radius, 0.0, 0.0)
                half[i] = o.radius
            else:
                raise TypeError(f"obstacle {i}: unsupported shape {type(o).__name__}")
        self.aabb_lo = self.center - half
        self.aabb_hi = self.center + half
        self._fcl_objects: list[fcl.CollisionObject] | None = None

    @property
    def n_obstacles(self) -> int:
        return len(self.obstacles)

    @property
    def packed(self) -> tuple[np.ndarray, ...]:
        """(kind, center, ext, rot, aabb_lo, aabb_hi), the arrays the kernels take."""
        return self.kind, self.center, self.ext, self.rot, self.aabb_lo, self.aabb_hi

    # --------------------------------------------------------------- compiled path

    def point_closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances (..., K) from points (..., 3) to each obstacle, closest points (..., K, 3)."""
        p = np.ascontiguousarray(points, dtype=float)
        flat = p.reshape(-1, 3)
        d = np.empty((flat.shape[0], self.n_obstacles))
        o = np.empty((flat.shape[0], self.n_obstacles, 3))
        _point_distances(flat, self.kind, self.center, self.ext, self.rot, d, o)
        return d.reshape(p.shape[:-1] + (-1,)), o.reshape(p.shape[:-1] + (-1, 3))

    def point_distances(self, points: np.ndarray) -> np.ndarray:
        """Distances (..., K) from points (..., 3) to every obstacle, m (0 inside)."""
        return self.point_closest(points)[0]

    def min_clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (...,) from each point (..., 3) to the nearest obstacle (inf if none)."""
        p = np.ascontiguousarray(points, dtype=float)
        flat = p.reshape(-1, 3)
        out = np.empty(flat.shape[0])
        _min_distances(
            flat, self.kind, self.center, self.ext, self.rot, self.aabb_lo, self.aabb_hi, out
        )
        return out.reshape(p.shape[:-1])

    def segment_closest(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, ...]:
        """Segment [a, b] (..., 3) to every obstacle.

        Returns:
            d: (..., K) distances, m; t: (..., K) parameter of the closest point on the segment
            (a + t (b - a)); o: (..., K, 3) closest point on the obstacle.
        """
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        a, b = np.broadcast_arrays(a, b)
        shape = a.shape[:-1]
        fa = np.ascontiguousarray(a.reshape(-1, 3))
        fb = np.ascontiguousarray(b.reshape(-1, 3))
        m, k = fa.shape[0], self.n_obstacles
        d, t, o = np.empty((m, k)), np.empty((m, k)), np.empty((m, k, 3))
        _segment_distances(fa, fb, self.kind, self.center, self.ext, self.rot, d, t, o)
        return d.reshape(shape + (k,)), t.reshape(shape + (k,)), o.reshape(shape + (k, 3))

    def segment_distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Distances (..., K) from the segments [a, b] (..., 3) to every obstacle, m."""
        return self.segment_closest(a, b)[0]

    def ray_distances(
        self, origins: np.ndarray, directions: np.ndarray, max_range: float
    ) -> np.ndarray:
        """Range readings: distance along each unit direction to the first obstacle.

        Args:
            origins: (..., 3) m. directions: (R, 3) unit vectors. max_range: cap, m.

        Returns:
            (..., R) distances in [0, max_range] (0 when the origin is inside an obstacle).
        """
        o = np.ascontiguousarray(origins, dtype=float)
        flat = o.reshape(-1, 3)
        dirs = np.ascontiguousarray(directions, dtype=float).reshape(-1, 3)
        out = np.empty((flat.shape[0], dirs.shape[0]))
        _ray_distances(flat, dirs, float(max_range), *self.packed, out)
        return out.reshape(o.shape[:-1] + (dirs.shape[0],))

    # --------------------------------------------------------------- fcl reference

    def _fcl(self) -> list[fcl.CollisionObject]:
        if self._fcl_objects is None:
            objs = []
            for o in self.obstacles:
                if isinstance(o, Box):
                    geom = fcl.Box(*(float(s) for s in o.size))
                    c, s = math.cos(o.yaw), math.sin(o.yaw)
                    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
                    tf = fcl.Transform(rot, np.asarray(o.center, dtype=float))
                elif isinstance(o, Cylinder):
                    geom = fcl.Cylinder(float(o.radius), float(o.height))
                    tf = fcl.Transform(np.asarray(o.center, dtype=float))
                else:
                    geom = fcl.Sphere(float(o.radius))
                    tf = fcl.Transform(np.asarray(o.center, dtype=float))
                objs.append(fcl.CollisionObject(geom, tf))
            self._fcl_objects = objs
        return self._fcl_objects

    @staticmethod
    def _fcl_distance(a: fcl.CollisionObject, b: fcl.CollisionObject) -> float:
        # The unsigned request takes fcl's analytic solvers where it has them (signed distance
        # goes through GJK/EPA, 1e-5 off); an overlap is reported as -1, which is distance 0.
        return max(0.0, fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult()))

    def point_distances_fcl(self, points: np.ndarray) -> np.ndarray:
        """Reference: distances (M, K) by fcl, one query per (point, obstacle) pair."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.empty((pts.shape[0], self.n_obstacles))
        for m, p in enumerate(pts):
            probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform(p))
            for k, obj in enumerate(self._fcl()):
                out[m, k] = self._fcl_distance(probe, obj)
        return out

    def segment_distances_fcl(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Reference: segment distances (M, K) by fcl (a capsule of radius 0 per segment)."""
        fa = np.asarray(a, dtype=float).reshape(-1, 3)
        fb = np.asarray(b, dtype=float).reshape(-1, 3)
        out = np.empty((fa.shape[0], self.n_obstacles))
        for m in range(fa.shape[0]):
            probe = _fcl_segment(fa[m], fb[m])
            for k, obj in enumerate(self._fcl()):
                out[m, k] = self._fcl_distance(probe, obj)
        return out


def _fcl_segment(a: np.ndarray, b: np.ndarray) -> fcl.CollisionObject:
    """The segment [a, b] as an fcl capsule of radius 0 (a sphere of radius 0 if a == b)."""
    d = b - a
    length = float(np.linalg.norm(d))
    if length < 1e-12:
        return fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform(a))
    z = d / length
    # rotation taking the capsule's z axis onto d (Rodrigues)
    axis = np.cross([0.0, 0.0, 1.0], z)
    s, c = float(np.linalg.norm(axis)), float(z[2])
    if s < 1e-12:
        rot = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        k = axis / s
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        rot = np.eye(3) + s * kx + (1 - c) * kx @ kx
    return fcl.CollisionObject(fcl.Capsule(0.0, length), fcl.Transform(rot, (a + b) / 2))
