"""Shooting functions: random fleet configurations for the planner to grow toward.

* :class:`StandardSampler` draws every robot uniformly in the bounds (the paper's "standard
  shooting function").
* :class:`GCMSampler` is the paper's GCM shooting function (section V.B; docs/gcm-model.md
  section 4): a random permutation of the robots; the first uniform in the bounds; each next
  one uniform *in volume* in the spherical shell ``[r_in, D]`` around the previous robot of
  the permutation, redrawn until inside the bounds; yaw uniform. The chain keeps consecutive
  robots in communication range (requirement 1) and apart (requirement 4), which is why most
  samples are near-valid. Default ``r_in = d_m`` as the paper says (``dxy_min`` is the
  stricter alternative).
* :class:`FormationSampler` mixes into another sampler's samples the fleet's own formation (the
  start's or the goal's shape) moved to a random place: for large fleets, where a step toward
  a GCM chain scrambles the formation and almost always breaks it (see its docstring).

All take a ``numpy.random.Generator`` in ``sample`` and keep no random state of their own.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from baselines.planning.space import FleetSpace


class Sampler(Protocol):
    """Anything that draws fleet configurations ``(N, 4)`` from a generator."""

    def sample(self, rng: np.random.Generator) -> np.ndarray: ...

    def sample_batch(self, rng: np.random.Generator, n: int) -> np.ndarray: ...


class StandardSampler:
    """Every robot uniform in the workspace bounds, yaw uniform in ``[-pi, pi)``.

    Args:
        space: the fleet space (bounds, fleet size, optional fixed height).
    """

    def __init__(self, space: FleetSpace) -> None:
        self.space = space

    def sample_batch(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` independent configurations (n, N, 4)."""
        s = self.space
        q = np.empty((n, s.n_robots, 4))
        q[..., :3] = rng.uniform(s.lo, s.hi, size=(n, s.n_robots, 3))
        if s.fixed_height is not None:
            q[..., 2] = s.fixed_height
        q[..., 3] = rng.uniform(-math.pi, math.pi, size=(n, s.n_robots))
        return q

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One configuration (N, 4)."""
        return self.sample_batch(rng, 1)[0]


class GCMSampler:
    """The GCM shooting function (paper section V.B): a chain of robots in range of each other.

    Args:
        space: the fleet space.
        D: outer radius of the shell, m (the communication range ``D``).
        r_in: inner radius of the shell, m (the paper's ``d_m``); ``0 <= r_in < D``.
        batch: candidates drawn at once per robot (speed only: the first candidate inside the
            bounds is kept, which is rejection sampling, so the distribution is the same).
        max_redraws: give up after this many candidates for one robot (a robot whose shell
            lies almost entirely outside the bounds), restarting the whole chain; a
            ``RuntimeError`` after ``max_restarts`` restarts means the bounds are far too
            small for the shell.
        max_restarts: see ``max_redraws``.

    Use :meth:`from_params` to take ``D`` and ``d_m`` from a ``GCMParams`` (the model's values
    live there only: this module imports no part of ``gcm_env``, so it has no defaults).
    """

    def __init__(
        self,
        space: FleetSpace,
        D: float,
        r_in: float,
        *,
        batch: int = 16,
        max_redraws: int = 1000,
        max_restarts: int = 100,
    ) -> None:
        if not (math.isfinite(D) and D > 0):
            raise ValueError(f"D must be finite and > 0, got {D}")
        if not 0 <= r_in < D:
            raise ValueError(f"r_in must satisfy 0 <= r_in < D={D}, got {r_in}")
        if batch < 1 or max_redraws < 1 or max_restarts < 1:
            raise ValueError(
                f"batch, max_redraws, max_restarts must be >= 1, got {batch}, {max_redraws}, "
                f"{max_restarts}"
            )
        self.space = space
        self.D = float(D)
        self.r_in = float(r_in)
        self.batch = int(batch)
        self.max_redraws = int(max_redraws)
        self.max_restarts = int(max_restarts)

    @classmethod
    def from_params(cls, space: FleetSpace, params, r_in: float | None = None) -> GCMSampler:
        """Shell ``[r_in, params.D]`` with ``r_in`` defaulting to ``params.d_m``."""
        return cls(space, D=params.D, r_in=params.d_m if r_in is None else r_in)

    def _shell_offsets(self, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        """Offsets uniform in volume (area on a plane) of the shell: ``shape + (3,)``."""
        k = self.space.free_axes
        u = rng.random(shape)
        r = (self.r_in**k + u * (self.D**k - self.r_in**k)) ** (1.0 / k)
        d = rng.standard_normal(shape + (k,))
        d *= (r / np.maximum(np.sqrt(np.sum(d * d, axis=-1)), 1e-300))[..., None]
        if k == 3:
            return d
        out = np.zeros(shape + (3,))
        out[..., :k] = d
        return out

    def sample_batch(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` independent configurations (n, N, 4), vectorised over the batch."""
        return self.sample_batch_with_order(rng, n)[0]

    def sample_batch_with_order(
        self, rng: np.random.Generator, n: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Configurations (n, N, 4) and the permutation (n, N) each chain was built in.

        ``order[k, j]`` is the robot placed ``j``-th in sample ``k``; robot ``order[k, j]`` lies
        in the shell ``[r_in, D]`` around robot ``order[k, j - 1]``.
        """
        s = self.space
        m = s.n_robots
        out = np.empty((n, m, 4))
        orders = np.empty((n, m), dtype=np.int64)
        todo = np.arange(n)
        for _ in range(self.max_restarts):
            pos, order, ok = self._chains(rng, len(todo))
            out[todo[ok], :, :3] = pos[ok]
            orders[todo[ok]] = order[ok]
            todo = todo[~ok]
            if todo.size == 0:
                out[..., 3] = rng.uniform(-math.pi, math.pi, size=(n, m))
                return out, orders
        raise RuntimeError(
            f"GCMSampler: could not place a chain of {m} robots with shell "
            f"[{self.r_in}, {self.D}] m inside bounds {s.lo.tolist()}..{s.hi.tolist()}"
        )

    def _chains(self, rng: np.random.Generator, n: int):
        """Positions (n, N, 3) of ``n`` chains, their orders (n, N) and success flags (n,)."""
        s = self.space
        m = s.n_robots
        lo, hi = s.lo, s.hi
        rows = np.arange(n)
        order = np.argsort(rng.random((n, m)), axis=1)  # a random permutation per sample
        pos = np.empty((n, m, 3))
        prev = rng.uniform(lo, hi, size=(n, 3))
        if s.fixed_height is not None:
            prev[:, 2] = s.fixed_height
        pos[rows, order[:, 0]] = prev
        ok = np.ones(n, dtype=bool)
        if m == 1:
            return pos, order, ok
        # One batch of candidate offsets for every link of every chain; per link the first
        # candidate inside the bounds is kept (rejection sampling: uniform in shell & bounds).
        offsets = self._shell_offsets(rng, (n, m - 1, self.batch))
        for j in range(1, m):
            cand = prev[:, None, :] + offsets[:, j - 1]
            inside = ((cand >= lo) & (cand <= hi)).all(axis=2)
            hit = inside.argmax(axis=1)
            nxt = cand[rows, hit]
            for i in np.flatnonzero(~inside[rows, hit]):  # whole batch outside: redraw
                p = self._redraw(rng, prev[i])
                if p is None:
                    ok[i] = False
                else:
                    nxt[i] = p
            prev = nxt
            pos[rows, order[:, j]] = prev
        return pos, order, ok

    def _redraw(self, rng: np.random.Generator, prev: np.ndarray) -> np.ndarray | None:
        s = self.space
        drawn = self.batch
        while drawn < self.max_redraws:
            cand = prev + self._shell_offsets(rng, (self.batch,))
            inside = ((cand >= s.lo) & (cand <= s.hi)).all(axis=1)
            if inside.any():
                return cand[inside.argmax()]
            drawn += self.batch
        return None

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One configuration (N, 4)."""
        return self.sample_batch(rng, 1)[0]


@dataclass(frozen=True)
class FormationParams:
    """Settings of :class:`FormationSampler`.

    Attributes:
        share: probability that a sample is a formation sample, in [0, 1].
        sigma: standard deviation of each robot's offset from its place in the formation, m
            (every free axis).
        min_robots: the fleet size from which planners turn the formation sampler on by
            themselves (:func:`formation_params` with ``None``).
    """

    share: float = 0.5
    sigma: float = 0.3
    min_robots: int = 16

    def __post_init__(self) -> None:
        if not 0.0 <= self.share <= 1.0:
            raise ValueError(f"FormationParams.share = {self.share!r} must be in [0, 1]")
        if not (math.isfinite(self.sigma) and self.sigma >= 0.0):
            raise ValueError(f"FormationParams.sigma = {self.sigma!r} must be >= 0 m")
        if int(self.min_robots) != self.min_robots or self.min_robots < 1:
            raise ValueError(f"FormationParams.min_robots = {self.min_robots!r} must be >= 1")

    def to_dict(self) -> dict:
        return asdict(self)


def formation_params(
    formation: bool | FormationParams | None, n_robots: int
) -> FormationParams | None:
    """The formation settings a planner of ``n_robots`` uses: ``None`` means the defaults from
    ``min_robots`` robots on (off below), ``True`` the defaults, ``False`` none, a
    :class:`FormationParams` those (from its ``min_robots`` on when given as ``None``)."""
    if formation is False:
        return None
    if formation is True:
        return FormationParams()
    fp = formation if isinstance(formation, FormationParams) else FormationParams()
    return fp if n_robots >= fp.min_robots else None


class FormationSampler:
    """Another sampler's samples, a share of them replaced by the fleet's formation elsewhere.

    A large fleet (tens of robots) moves well as a formation and badly toward a GCM chain: the
    chain gives each robot an unrelated place, so a step toward it pulls the formation apart
    and some pair or some robot's clearance almost always breaks on the way (32 robots in a
    generated forest: 95 % of the T-RRT steps invalid, no path in 60 s). A formation sample
    is the start's or the goal's shape (each robot's offset from the fleet's centroid, drawn
    one or the other with equal chance), its centroid uniform over where the shape fits in
    the bounds, each robot moved by a normal offset of deviation ``sigma`` on every free axis,
    clipped to the bounds; yaw the shape's. A step toward it translates the formation and
    deforms it a little, which lets the tree file the fleet between obstacles.

    Args:
        base: the wrapped sampler (the GCM shooting function, normally); its ``prepare``, if
            any, is called with the endpoints too.
        space: the planner's space.
        params: :class:`FormationParams`.

    :meth:`prepare` (the planner calls it with the start and goal) must come before sampling.
    Each batch of ``n``: ``base.sample_batch(rng, n)``, then a draw per sample of whether it
    is replaced, then the replacements: the same generator state gives the same samples.
    """

    def __init__(self, base, space: FleetSpace, params: FormationParams | None = None) -> None:
        self.base = base
        self.space = space
        self.params = params if params is not None else FormationParams()
        self._shapes: np.ndarray | None = None  # (2, N, 3) offsets from the centroid
        self._yaws: np.ndarray | None = None  # (2, N)

    def prepare(self, start: np.ndarray, goal: np.ndarray):
        """Take the formations of ``start`` and ``goal`` (N, 4); pass them to the base."""
        ends = np.stack([np.asarray(start, dtype=float), np.asarray(goal, dtype=float)])
        if ends.shape[1:] != (self.space.n_robots, 4):
            raise ValueError(
                f"FormationSampler: start and goal must be ({self.space.n_robots}, 4), got "
                f"{ends.shape[1:]}"
            )
        self._shapes = ends[..., :3] - ends[..., :3].mean(axis=1, keepdims=True)
        self._yaws = ends[..., 3].copy()
        prepare = getattr(self.base, "prepare", None)
        return prepare(start, goal) if prepare is not None else None

    def sample_batch(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` configurations (n, N, 4)."""
        if self._shapes is None:
            raise RuntimeError("FormationSampler.prepare(start, goal) must come before sampling")
        q = np.array(self.base.sample_batch(rng, n), dtype=float)
        replace = np.flatnonzero(rng.random(n) < self.params.share)
        if not len(replace):
            return q
        sp = self.space
        k = len(replace)
        which = rng.integers(0, 2, size=k)
        shape = self._shapes[which]  # (k, N, 3)
        c_lo = sp.lo - shape.min(axis=1)  # centroids where the shape fits in the bounds
        c_hi = sp.hi - shape.max(axis=1)
        wide = c_lo > c_hi  # the shape is wider than the bounds on this axis: centre it
        mid = 0.5 * (c_lo + c_hi)
        c_lo, c_hi = np.where(wide, mid, c_lo), np.where(wide, mid, c_hi)
        centroid = c_lo + rng.random((k, 3)) * (c_hi - c_lo)
        pos = centroid[:, None, :] + shape + self.params.sigma * rng.standard_normal(shape.shape)
        pos = np.clip(pos, sp.lo, sp.hi)
        if sp.fixed_height is not None:
            pos[..., 2] = sp.fixed_height
        q[replace, :, :3] = pos
        q[replace, :, 3] = self._yaws[which]
        return q

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One configuration (N, 4)."""
        return self.sample_batch(rng, 1)[0]


def make_sampler(name: str, space: FleetSpace, params) -> Sampler:
    """``"gcm"`` or ``"standard"``; ``params`` is the scenario's ``GCMParams``."""
    if name == "gcm":
        return GCMSampler.from_params(space, params)
    if name == "standard":
        return StandardSampler(space)
    raise ValueError(f"unknown sampler {name!r}; expected 'gcm' or 'standard'")
