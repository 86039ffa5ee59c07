"""Generalized connectivity: weights -> adjacency A -> Laplacian L -> lambda2, gradient, cost.

Implements ``docs/gcm-model.md`` sections 2-3 (after Robuffo Giordano et al., IJRR 2013,
and Solana et al., MRS 2017). The closed forms marked **choice** in the spec are used with their
defaults; every one is a field of :class:`~gcm_env.scenario.GCMParams`.

One compiled kernel computes the weights for a batch of configurations with a bounding-box cull:
an obstacle whose bounding box is farther than ``d_M`` from a robot leaves ``alpha_e`` saturated,
and one farther than ``d_o_max`` from a link leaves ``gamma_b`` saturated, so exact distances are
computed only where they change a weight. ``lambda2`` and the Fiedler vector come from a
compiled cyclic Jacobi solver for fleets up to ``_JACOBI_MAX_N`` (12) robots and from a batched
``numpy.linalg.eigh`` (LAPACK) above.

Gains count once: ``alpha_i = k_alpha * k_alpha_e * prod(unit robot-robot ramps) * prod(unit
robot-obstacle ramps)``, so a saturated factor contributes 1 and far obstacles change nothing
(with ``k_alpha_e = 0.9`` a robot far from every obstacle has ``alpha_i = 0.9``, not ``0.9^K``).
The reported per-requirement weights keep their gains (``alpha_e`` in ``[0, k_alpha_e]``).
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np
from numba import njit

from gcm_env.geometry import ObstacleField, aabb_gap, point_closest, segment_closest
from gcm_env.scenario import Bounds, GCMParams, Scenario, ScenarioError

# Eigen-solver noise makes a disconnected graph's lambda2 about +-1e-16; snap it to exactly 0.
_LAMBDA2_ZERO = 1e-12
# Placeholders for the per-requirement weights when they are not asked for (never written).
_NO_WEIGHTS = [np.ones((0, 0, 0))] * 5

_P = {f.name: i for i, f in enumerate(fields(GCMParams))}
(
    K_GA,
    D1,
    DMAX,
    K_GB,
    DO_MIN,
    DO_MAX,
    K_B,
    D0,
    SIGMA,
    K_AR,
    DXY_MIN,
    DXY_MAX,
    DZ_MIN,
    DZ_MAX,
    K_AE,
    DM,
    DMM,
    C_MAX,
    L2_MIN,
    XI,
) = range(len(_P))
assert _P["xi"] == XI and _P["d_M"] == DMM


# ----------------------------------------------------------------------------- ramps


@njit(cache=True)
def _rise(x, a, b, k):
    if x <= a:
        return 0.0
    if x >= b:
        return k
    return 0.5 * k * (1.0 - math.cos(math.pi * (x - a) / (b - a)))


@njit(cache=True)
def _drise(x, a, b, k):
    if x <= a or x >= b:
        return 0.0
    w = math.pi / (b - a)
    return 0.5 * k * w * math.sin(w * (x - a))


def rise(x: np.ndarray, a: float, b: float, k: float) -> np.ndarray:
    """The C1 raised-cosine ramp from 0 (x <= a) to k (x >= b), elementwise."""
    x = np.asarray(x, dtype=float)
    s = np.clip((x - a) / (b - a), 0.0, 1.0)
    return 0.5 * k * (1.0 - np.cos(np.pi * s))


def fall(x: np.ndarray, a: float, b: float, k: float) -> np.ndarray:
    """``k - rise(x; a, b, k)``."""
    return k - rise(x, a, b, k)


# ----------------------------------------------------------------------------- kernels


@njit(cache=True)
def _pair_terms(prm, dx, dy, dz):
    """Range, preferred-distance and robot-robot weights of one pair, and the raw distances."""
    dxy = math.sqrt(dx * dx + dy * dy)
    adz = abs(dz)
    d = math.sqrt(dxy * dxy + dz * dz)
    rxy, rz = _keepout_ramps(prm, dxy, adz)
    ar = prm[K_AR] * _keepout_unit(rxy, rz)
    ga = prm[K_GA] - _rise(d, prm[D1], prm[DMAX], prm[K_GA])
    e = d - prm[D0]
    be = prm[K_B] * math.exp(-e * e / (2.0 * prm[SIGMA] * prm[SIGMA]))
    return ar, ga, be, d, dxy, adz, rxy, rz


@njit(cache=True)
def _link_clearance(kind, center, ext, rot, lo, hi, cap, pi, pj):
    """min(cap, distance of the segment [pi, pj] to the nearest obstacle) and where it is.

    Returns (d_o, k, t, ox, oy, oz) with k = -1 when no obstacle is closer than ``cap``.
    """
    best, kb, tb, bx, by, bz = cap, -1, 0.0, 0.0, 0.0, 0.0
    ux, uy, uz = pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2]
    for k in range(kind.shape[0]):
        if aabb_gap(lo[k], hi[k], pi[0], pi[1], pi[2], pj[0], pj[1], pj[2]) >= best:
            continue
        d, t, ox, oy, oz = segment_closest(
            kind[k], center[k], ext[k], rot[k, 0], rot[k, 1], pi[0], pi[1], pi[2], ux, uy, uz
        )
        if d < best:
            best, kb, tb, bx, by, bz = d, k, t, ox, oy, oz
    return best, kb, tb, bx, by, bz


@njit(cache=True)
def _point_gap(lo, hi, p):
    gx = max(lo[0] - p[0], p[0] - hi[0], 0.0)
    gy = max(lo[1] - p[1], p[1] - hi[1], 0.0)
    gz = max(lo[2] - p[2], p[2] - hi[2], 0.0)
    return math.sqrt(gx * gx + gy * gy + gz * gz)


# The hard requirements, each written once. alpha_i (spec section 2) is the product of its
# gains and of these unit factors; a requirement is broken exactly where its factor is 0, and
# being outside the bounds is the third. _weights and _state_moved multiply the factors (the
# validity flag is alpha_i > 0 and inside), _violations tests them one by one (which robot,
# obstacle or pair), and explain_invalid words what _violations finds.


@njit(cache=True)
def _keepout_ramps(prm, dxy, adz):
    """The unit ramps of the robot-robot factor in the horizontal distance ``dxy`` and the
    vertical one ``adz``: 0 up to dxy_min (dz_min), 1 from dxy_max (dz_max) on."""
    return _rise(dxy, prm[DXY_MIN], prm[DXY_MAX], 1.0), _rise(adz, prm[DZ_MIN], prm[DZ_MAX], 1.0)


@njit(cache=True)
def _keepout_unit(rxy, rz):
    """Robot-robot factor of alpha: 0 inside the keep-out cylinder (dxy <= dxy_min and
    |dz| <= dz_min), from the unit ramps ``rxy``, ``rz`` of :func:`_pair_terms`."""
    return 1.0 - (1.0 - rxy) * (1.0 - rz)


@njit(cache=True)
def _obstacle_unit(prm, d):
    """Robot-obstacle factor of alpha at distance ``d`` from an obstacle: 0 within d_m, 1 from
    d_M on (callers skip, as 1, an obstacle whose bounding box is d_M or more away)."""
    return _rise(d, prm[DM], prm[DMM], 1.0)


@njit(cache=True)
def _outside(p, b_lo, b_hi):
    """Whether the robot at ``p`` is outside the closed box [b_lo, b_hi]."""
    out = False
    for c in range(3):
        if p[c] < b_lo[c] or p[c] > b_hi[c]:
            out = True
    return out


@njit(cache=True, nogil=True)
def _weights(
    P,
    prm,
    kind,
    center,
    ext,
    rot,
    lo,
    hi,
    b_lo,
    b_hi,
    A,
    L,
    alpha,
    ok,
    inb,
    store,
    w_ga,
    w_gb,
    w_be,
    w_ar,
    w_ae,
):
    """Adjacency A, Laplacian L and alpha for every configuration of P (B, N, 3).

    ``inb[b]``: every robot inside [b_lo, b_hi]; ``ok[b]``: that and every alpha_i > 0. When
    ``store`` is set, also the per-requirement weights (w_* arrays, else of size 0).
    """
    n_b, n = P.shape[0], P.shape[1]
    n_k = kind.shape[0]
    ga_ = np.empty((n, n))
    be_ = np.empty((n, n))
    for b in range(n_b):
        p = P[b]
        for i in range(n):  # each gain once; every factor below is a unit ramp (spec section 2)
            alpha[b, i] = prm[K_AR] * prm[K_AE]
        for i in range(n):
            for j in range(i + 1, n):
                ar, ga, be, _, _, _, rxy, rz = _pair_terms(
                    prm, p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], p[i, 2] - p[j, 2]
                )
                unit = _keepout_unit(rxy, rz)
                alpha[b, i] *= unit
                alpha[b, j] *= unit
                ga_[i, j] = ga
                be_[i, j] = be
                if store:
                    w_ar[b, i, j] = w_ar[b, j, i] = ar
                    w_ga[b, i, j] = w_ga[b, j, i] = ga
                    w_be[b, i, j] = w_be[b, j, i] = be
        for i in range(n):
            for k in range(n_k):
                ae = 1.0  # a saturated factor contributes 1 (the gain is already in alpha)
                if _point_gap(lo[k], hi[k], p[i]) < prm[DMM]:
                    d, _, _, _ = point_closest(
                        kind[k], center[k], ext[k], rot[k, 0], rot[k, 1], p[i, 0], p[i, 1], p[i, 2]
                    )
                    ae = _obstacle_unit(prm, d)
                    alpha[b, i] *= ae
                if store:
                    w_ae[b, i, k] = ae * prm[K_AE]
        ok[b] = True
        inb[b] = True
        for i in range(n):
            A[b, i, i] = 0.0
            L[b, i, i] = 0.0
            if alpha[b, i] <= 0.0:
                ok[b] = False
            if _outside(p[i], b_lo, b_hi):
                ok[b] = False
                inb[b] = False
        for i in range(n):
            for j in range(i + 1, n):
                w = alpha[b, i] * alpha[b, j] * ga_[i, j] * be_[i, j]
                if w != 0.0 or store:
                    d_o = _link_clearance(kind, center, ext, rot, lo, hi, prm[DO_MAX], p[i], p[j])[
                        0
                    ]
                    gb = _rise(d_o, prm[DO_MIN], prm[DO_MAX], prm[K_GB])
                    w *= gb
                    if store:
                        w_gb[b, i, j] = w_gb[b, j, i] = gb
                A[b, i, j] = A[b, j, i] = w
                L[b, i, j] = L[b, j, i] = -w
                L[b, i, i] += w
                L[b, j, j] += w


@njit(cache=True, nogil=True)
def _violations(P, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi, obstacle, partner, outside):
    """Which hard requirement each robot of configurations P (B, N, 3) breaks, into (B, N):

    ``obstacle``: the nearest obstacle whose factor is 0 (-1: none), ``partner``: the lowest
    other robot whose keep-out factor with it is 0 (-1: none), ``outside``: out of bounds. The
    factors are those :func:`_weights` multiplies into alpha_i, so a robot is flagged where one
    of them is 0 (alpha_i is then 0 too).
    """
    n_b, n = P.shape[0], P.shape[1]
    for b in range(n_b):
        p = P[b]
        for i in range(n):
            partner[b, i] = -1
        for i in range(n):
            for j in range(i + 1, n):
                dx, dy = p[i, 0] - p[j, 0], p[i, 1] - p[j, 1]
                rxy, rz = _keepout_ramps(prm, math.sqrt(dx * dx + dy * dy), abs(p[i, 2] - p[j, 2]))
                if _keepout_unit(rxy, rz) <= 0.0:
                    if partner[b, i] < 0:
                        partner[b, i] = j
                    if partner[b, j] < 0:
                        partner[b, j] = i
            hit, nearest = -1, math.inf
            for k in range(kind.shape[0]):
                if _point_gap(lo[k], hi[k], p[i]) < prm[DMM]:
                    d = point_closest(
                        kind[k], center[k], ext[k], rot[k, 0], rot[k, 1], p[i, 0], p[i, 1], p[i, 2]
                    )[0]
                    if _obstacle_unit(prm, d) <= 0.0 and d < nearest:
                        hit, nearest = k, d
            obstacle[b, i] = hit
            outside[b, i] = _outside(p[i], b_lo, b_hi)


@njit(cache=True)
def _gradient(P, V, prm, kind, center, ext, rot, lo, hi, G):
    """G[b, k] = d lambda2 / d p_k by Hellmann-Feynman, V (B, N) the unit Fiedler vectors."""
    n_b, n = P.shape[0], P.shape[1]
    n_k = kind.shape[0]
    alpha = np.empty(n)
    dalpha_self = np.empty((n, 3))  # d alpha_i / d p_i
    dar = np.zeros((n, n, 3))  # d alpha_r_ij / d p_i
    ar_ = np.ones((n, n))
    s_ = np.zeros((n, n))  # pair term ga * be * gb
    ds_i = np.zeros((n, n, 3))  # d s_ij / d p_i (for i < j)
    ds_j = np.zeros((n, n, 3))  # d s_ij / d p_j
    for b in range(n_b):
        p = P[b]
        v = V[b]
        for i in range(n):
            alpha[i] = prm[K_AR] * prm[K_AE]  # each gain once, as in _weights
            dalpha_self[i, :] = 0.0
        # 1. robot-robot factors and their derivatives (stored as sums of f'/f)
        for i in range(n):
            for j in range(i + 1, n):
                dx, dy, dz = p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], p[i, 2] - p[j, 2]
                ar, ga, be, d, dxy, adz, rxy, rz = _pair_terms(prm, dx, dy, dz)
                ar_[i, j] = ar_[j, i] = ar
                alpha[i] *= ar / prm[K_AR]
                alpha[j] *= ar / prm[K_AR]
                gxy = _drise(dxy, prm[DXY_MIN], prm[DXY_MAX], 1.0) * (1.0 - rz) * prm[K_AR]
                gz = _drise(adz, prm[DZ_MIN], prm[DZ_MAX], 1.0) * (1.0 - rxy) * prm[K_AR]
                g0 = gxy * dx / dxy if gxy != 0.0 else 0.0
                g1 = gxy * dy / dxy if gxy != 0.0 else 0.0
                g2 = gz * (1.0 if dz > 0 else -1.0) if gz != 0.0 else 0.0
                dar[i, j, 0], dar[i, j, 1], dar[i, j, 2] = g0, g1, g2
                dar[j, i, 0], dar[j, i, 1], dar[j, i, 2] = -g0, -g1, -g2
                # pair term s_ij = ga * be * gb and its derivatives
                s_[i, j] = 0.0
                ds_i[i, j, :] = 0.0
                ds_j[i, j, :] = 0.0
                if ga == 0.0 or d == 0.0:
                    continue
                d_o, kb, t, ox, oy, oz = _link_clearance(
                    kind, center, ext, rot, lo, hi, prm[DO_MAX], p[i], p[j]
                )
                gb = _rise(d_o, prm[DO_MIN], prm[DO_MAX], prm[K_GB])
                s_[i, j] = ga * be * gb
                dga = -_drise(d, prm[D1], prm[DMAX], prm[K_GA])
                dbe = -be * (d - prm[D0]) / (prm[SIGMA] * prm[SIGMA])
                radial = (dga * be + ga * dbe) * gb / d
                for c in range(3):
                    u = p[i, c] - p[j, c]
                    ds_i[i, j, c] = radial * u
                    ds_j[i, j, c] = -radial * u
                dgb = _drise(d_o, prm[DO_MIN], prm[DO_MAX], prm[K_GB])
                if kb >= 0 and dgb != 0.0:
                    sx = p[i, 0] + t * (p[j, 0] - p[i, 0])
                    sy = p[i, 1] + t * (p[j, 1] - p[i, 1])
                    sz = p[i, 2] + t * (p[j, 2] - p[i, 2])
                    f = ga * be * dgb / d_o
                    ex, ey, ez = sx - ox, sy - oy, sz - oz
                    ds_i[i, j, 0] += f * (1.0 - t) * ex
                    ds_i[i, j, 1] += f * (1.0 - t) * ey
                    ds_i[i, j, 2] += f * (1.0 - t) * ez
                    ds_j[i, j, 0] += f * t * ex
                    ds_j[i, j, 1] += f * t * ey
                    ds_j[i, j, 2] += f * t * ez
        # 2. robot-obstacle factors
        for i in range(n):
            for k in range(n_k):
                if _point_gap(lo[k], hi[k], p[i]) >= prm[DMM]:
                    continue  # saturated: contributes 1
                d, ox, oy, oz = point_closest(
                    kind[k], center[k], ext[k], rot[k, 0], rot[k, 1], p[i, 0], p[i, 1], p[i, 2]
                )
                ae = _rise(d, prm[DM], prm[DMM], prm[K_AE])
                alpha[i] *= ae / prm[K_AE]
                dae = _drise(d, prm[DM], prm[DMM], prm[K_AE])
                if dae != 0.0:
                    dalpha_self[i, 0] += dae / ae * (p[i, 0] - ox) / d
                    dalpha_self[i, 1] += dae / ae * (p[i, 1] - oy) / d
                    dalpha_self[i, 2] += dae / ae * (p[i, 2] - oz) / d
        for i in range(n):
            for m in range(n):
                if m != i and ar_[i, m] > 0.0:
                    for c in range(3):
                        dalpha_self[i, c] += dar[i, m, c] / ar_[i, m]
        # 3. assemble: dA_ij = s (alpha_j dalpha_i + alpha_i dalpha_j) + alpha_i alpha_j ds
        for k in range(n):
            G[b, k, :] = 0.0
        for i in range(n):
            if alpha[i] == 0.0:
                continue
            # G_i = sum_j c_ij s_ij alpha_j ; d alpha_i / d p_k contributes G_i * d alpha_i
            gi = 0.0
            for j in range(n):
                if j != i:
                    s = s_[i, j] if i < j else s_[j, i]
                    gi += (v[i] - v[j]) ** 2 * s * alpha[j]
            if gi == 0.0:
                continue
            for c in range(3):
                G[b, i, c] += gi * alpha[i] * dalpha_self[i, c]
            for m in range(n):
                if m != i and ar_[i, m] > 0.0:
                    for c in range(3):  # d alpha_r_im / d p_m = -d alpha_r_im / d p_i
                        G[b, m, c] -= gi * alpha[i] * dar[i, m, c] / ar_[i, m]
        for i in range(n):
            for j in range(i + 1, n):
                w = (v[i] - v[j]) ** 2 * alpha[i] * alpha[j]
                if w != 0.0:
                    for c in range(3):
                        G[b, i, c] += w * ds_i[i, j, c]
                        G[b, j, c] += w * ds_j[i, j, c]


@njit(cache=True)
def _jacobi_fiedler(L, want_vec, vec):
    """lambda2 of one symmetric matrix L (N, N) by cyclic Jacobi rotations; vec <- v2.

    For the small Laplacians of a fleet it is quicker than a LAPACK call through numpy (figures
    in docs/benchmarks.md, "The GCM model") and as accurate (Jacobi is backward stable). L is
    overwritten.
    """
    n = L.shape[0]
    V = np.zeros((n, n))  # the identity, written out: np.eye costs compile time
    for i in range(n):
        V[i, i] = 1.0
    for _ in range(60):
        off = 0.0
        for p in range(n - 1):
            for q in range(p + 1, n):
                off += L[p, q] * L[p, q]
        scale = 0.0
        for p in range(n):
            scale += L[p, p] * L[p, p]
        if off <= 1e-32 * scale or off < 1e-300:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = L[p, q]
                if apq == 0.0:
                    continue
                theta = (L[q, q] - L[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp, akq = L[k, p], L[k, q]
                    L[k, p] = c * akp - s * akq
                    L[k, q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = L[p, k], L[q, k]
                    L[p, k] = c * apk - s * aqk
                    L[q, k] = s * apk + c * aqk
                if want_vec:
                    for k in range(n):
                        vkp, vkq = V[k, p], V[k, q]
                        V[k, p] = c * vkp - s * vkq
                        V[k, q] = s * vkp + c * vkq
    # the second smallest diagonal entry
    i1, i2 = -1, -1
    for i in range(n):
        if i1 < 0 or L[i, i] < L[i1, i1]:
            i1, i2 = i, i1
        elif i2 < 0 or L[i, i] < L[i2, i2]:
            i2 = i
    if want_vec:
        for k in range(n):
            vec[k] = V[k, i2]
    return L[i2, i2]


@njit(cache=True, nogil=True)
def _spectrum(L, ok, prm, want_vec, lam, cost, valid, vec):
    """lambda2 (snapped to 0 below _LAMBDA2_ZERO), cost, validity and v2 of each L (B, N, N)."""
    work = np.empty_like(L[0])
    for b in range(L.shape[0]):
        for i in range(L.shape[1]):  # element-wise: a slice copy compiles a shape-error path
            for j in range(L.shape[2]):
                work[i, j] = L[b, i, j]
        x = _jacobi_fiedler(work, want_vec, vec[b])
        x = 0.0 if x < _LAMBDA2_ZERO else x
        lam[b] = x
        cost[b] = (
            prm[C_MAX] if x < prm[L2_MIN] else prm[C_MAX] * math.exp(prm[XI] * (prm[L2_MIN] - x))
        )
        valid[b] = ok[b] and x >= prm[L2_MIN]


# Fleets up to this size use the compiled Jacobi solver, larger ones LAPACK.
_JACOBI_MAX_N = 12


@njit(cache=True)
def _state_moved(base, m, X, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi, lam, cost, valid):
    """lambda2, cost and validity of ``base`` (N, 3 or 4) with robot ``m`` at each ``X[b]``.

    The batch the NEB smoother's candidates form: only robot ``m`` differs between them, so the
    terms that do not involve it (pair weights, link clearances, obstacle factors and bounds of
    the other robots) are computed once, by the same functions on the same positions, and every
    product and sum is formed in :func:`_weights`'s order: the values are those of
    :func:`_weights` then :func:`_spectrum` (as :meth:`GCMModel.evaluate_state` gives them).
    Returns False, having computed nothing, when a position is not finite.
    """
    n, n_b, n_k = base.shape[0], X.shape[0], kind.shape[0]
    for i in range(n):
        for c in range(3):
            if not math.isfinite(base[i, c]):
                return False
    for b in range(n_b):
        for c in range(3):
            if not math.isfinite(X[b, c]):
                return False
    p = np.empty((n, 3))
    for i in range(n):
        for c in range(3):
            p[i, c] = base[i, c]
    unit_ = np.ones((n, n))
    ga_ = np.zeros((n, n))
    be_ = np.zeros((n, n))
    gb_ = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            if i == m or j == m:
                continue
            _, ga, be, _, _, _, rxy, rz = _pair_terms(
                prm, p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], p[i, 2] - p[j, 2]
            )
            unit_[i, j] = _keepout_unit(rxy, rz)
            ga_[i, j] = ga
            be_[i, j] = be
            d_o = _link_clearance(kind, center, ext, rot, lo, hi, prm[DO_MAX], p[i], p[j])[0]
            gb_[i, j] = _rise(d_o, prm[DO_MIN], prm[DO_MAX], prm[K_GB])
    near = np.zeros((n, n_k), dtype=np.bool_)
    ae_ = np.ones((n, n_k))
    rest_in = True
    for i in range(n):
        if i == m:
            continue
        for k in range(n_k):
            if _point_gap(lo[k], hi[k], p[i]) < prm[DMM]:
                d, _, _, _ = point_closest(
                    kind[k], center[k], ext[k], rot[k, 0], rot[k, 1], p[i, 0], p[i, 1], p[i, 2]
                )
                near[i, k] = True
                ae_[i, k] = _obstacle_unit(prm, d)
        if _outside(p[i], b_lo, b_hi):
            rest_in = False
    alpha = np.empty(n)
    L = np.empty((n, n))
    work = np.empty((n, n))
    novec = np.empty(0)
    for b in range(n_b):
        for c in range(3):
            p[m, c] = X[b, c]
        for i in range(n):
            alpha[i] = prm[K_AR] * prm[K_AE]
        for i in range(n):
            for j in range(i + 1, n):
                if i == m or j == m:
                    _, ga, be, _, _, _, rxy, rz = _pair_terms(
                        prm, p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], p[i, 2] - p[j, 2]
                    )
                    unit = _keepout_unit(rxy, rz)
                    ga_[i, j] = ga
                    be_[i, j] = be
                else:
                    unit = unit_[i, j]
                alpha[i] *= unit
                alpha[j] *= unit
        for i in range(n):
            for k in range(n_k):
                if i == m:
                    if _point_gap(lo[k], hi[k], p[i]) < prm[DMM]:
                        d, _, _, _ = point_closest(
                            kind[k], center[k], ext[k], rot[k, 0], rot[k, 1],
                            p[i, 0], p[i, 1], p[i, 2],
                        )  # fmt: skip
                        alpha[i] *= _obstacle_unit(prm, d)
                elif near[i, k]:
                    alpha[i] *= ae_[i, k]
        ok = rest_in and not _outside(p[m], b_lo, b_hi)
        for i in range(n):
            L[i, i] = 0.0
            if alpha[i] <= 0.0:
                ok = False
        for i in range(n):
            for j in range(i + 1, n):
                w = alpha[i] * alpha[j] * ga_[i, j] * be_[i, j]
                if w != 0.0:
                    if i == m or j == m:
                        d_o = _link_clearance(
                            kind, center, ext, rot, lo, hi, prm[DO_MAX], p[i], p[j]
                        )[0]
                        gb = _rise(d_o, prm[DO_MIN], prm[DO_MAX], prm[K_GB])
                    else:
                        gb = gb_[i, j]
                    w *= gb
                L[i, j] = L[j, i] = -w
                L[i, i] += w
                L[j, j] += w
        for i in range(n):
            for j in range(n):
                work[i, j] = L[i, j]
        x = _jacobi_fiedler(work, False, novec)
        x = 0.0 if x < _LAMBDA2_ZERO else x
        lam[b] = x
        cost[b] = (
            prm[C_MAX] if x < prm[L2_MIN] else prm[C_MAX] * math.exp(prm[XI] * (prm[L2_MIN] - x))
        )
        valid[b] = ok and x >= prm[L2_MIN]
    return True


# ----------------------------------------------------------------------------- model


@dataclass
class GCMEval:
    """The model evaluated at a batch of configurations (leading shape ``...``)."""

    lambda2: np.ndarray  # (...,)
    cost: np.ndarray  # (...,)
    adjacency: np.ndarray  # (..., N, N)
    alpha: np.ndarray  # (..., N)
    fiedler: np.ndarray  # (..., N) unit Fiedler vector
    valid: np.ndarray  # (...,) bool
    in_bounds: np.ndarray  # (...,) bool
    weights: dict[str, np.ndarray] | None = (
        None  # gamma_a, gamma_b, beta, alpha_r (..., N, N); alpha_e (..., N, K)
    )
    gradient: np.ndarray | None = None  # (..., N, 3) d lambda2 / d p_k, when asked for


def cost_from_lambda2(lam: np.ndarray, params: GCMParams) -> np.ndarray:
    """The planning cost c(lambda2) of docs/gcm-model.md section 3."""
    lam = np.asarray(lam, dtype=float)
    c = params.c_max * np.exp(params.xi * (params.lambda2_min - lam))
    return np.where(lam < params.lambda2_min, params.c_max, c)


class GCMModel:
    """The generalized-connectivity model of one scenario.

    Args:
        params: the model's parameters.
        field: the obstacles.
        bounds: the workspace; configurations outside it are invalid (None: no bounds).
    """

    def __init__(
        self, params: GCMParams, field: ObstacleField, bounds: Bounds | None = None
    ) -> None:
        self.params = params
        self.field = field
        self.bounds = bounds
        self._prm = np.array(astuple(params), dtype=float)
        self._packed = field.packed
        inf = np.full(3, np.inf)
        self._box = (-inf, inf) if bounds is None else (bounds.lo, bounds.hi)

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> GCMModel:
        return cls(scenario.gcm, ObstacleField(scenario.obstacles), scenario.bounds)

    # --------------------------------------------------------------- internals

    @staticmethod
    def _positions(q: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
        q = np.asarray(q, dtype=float)
        if q.ndim < 2 or q.shape[-1] not in (3, 4) or q.shape[-2] < 2:
            raise ValueError(
                f"configurations must have shape (..., N, 3 or 4) with N >= 2, got {q.shape}"
            )
        batch = q.shape[:-2]
        p = np.ascontiguousarray(q[..., :3]).reshape((-1,) + q.shape[-2:-1] + (3,))
        if not np.isfinite(p).all():
            raise ValueError("configurations contain NaN or infinite positions")
        return p, batch

    def _laplacian(self, p: np.ndarray, store: bool = False, box=None):
        """The weights kernel's outputs for positions ``p`` (B, N, 3); ``box``: (lo, hi) in
        place of the model's bounds."""
        n_b, n = p.shape[0], p.shape[1]
        A = np.empty((n_b, n, n))
        L = np.empty((n_b, n, n))
        alpha = np.empty((n_b, n))
        ok = np.empty(n_b, dtype=np.bool_)
        inb = np.empty(n_b, dtype=np.bool_)
        k = self.field.n_obstacles
        if store:
            w = [np.ones((n_b, n, n)) for _ in range(4)] + [np.ones((n_b, n, k))]
        else:
            w = _NO_WEIGHTS
        lo, hi = self._box if box is None else box
        _weights(p, self._prm, *self._packed, lo, hi, A, L, alpha, ok, inb, store, *w)
        weights = None
        if store:
            for arr in w[:4]:
                idx = np.arange(n)
                arr[:, idx, idx] = 0.0
            weights = dict(
                zip(("gamma_a", "gamma_b", "beta", "alpha_r", "alpha_e"), w, strict=True)
            )
        return A, L, alpha, ok, inb, weights

    def _spectral(self, L: np.ndarray, ok: np.ndarray, want_vec: bool):
        """(lambda2, cost, valid, fiedler or None), each with the batch as first axis."""
        n_b, n = L.shape[0], L.shape[1]
        if n <= _JACOBI_MAX_N:
            lam, cost = np.empty(n_b), np.empty(n_b)
            valid = np.empty(n_b, dtype=np.bool_)
            vec = np.empty((n_b, n) if want_vec else (n_b, 0))
            _spectrum(L, ok, self._prm, want_vec, lam, cost, valid, vec)
            return lam, cost, valid, (vec if want_vec else None)
        if want_vec:
            vals, vecs = np.linalg.eigh(L)
            vec = vecs[:, :, 1]
        else:
            vals, vec = np.linalg.eigvalsh(L), None
        lam = _snap(vals[:, 1])
        valid = ok & (lam >= self.params.lambda2_min)
        return lam, cost_from_lambda2(lam, self.params), valid, vec

    # --------------------------------------------------------------- public

    def evaluate(
        self, q: np.ndarray, *, need_weights: bool = False, need_gradient: bool = False
    ) -> GCMEval:
        """Everything the model says about configurations ``q`` (..., N, 3 or 4); with
        ``need_gradient`` also d lambda2 / d p_k (as :meth:`gradient`, from the same
        Fiedler vectors)."""
        p, batch = self._positions(q)
        A, L, alpha, ok, in_bounds, weights = self._laplacian(p, need_weights)
        lam, cost, valid, vec = self._spectral(L, ok, True)
        n = p.shape[1]
        grad = self._fiedler_gradient(p, vec).reshape(batch + (n, 3)) if need_gradient else None
        out = GCMEval(
            lambda2=lam.reshape(batch),
            cost=cost.reshape(batch),
            adjacency=A.reshape(batch + (n, n)),
            alpha=alpha.reshape(batch + (n,)),
            fiedler=vec.reshape(batch + (n,)),
            valid=valid.reshape(batch),
            in_bounds=in_bounds.reshape(batch),
            gradient=grad,
        )
        if weights is not None:
            out.weights = {k: v.reshape(batch + v.shape[1:]) for k, v in weights.items()}
        return out

    def evaluate_state(
        self, q: np.ndarray, box: tuple[np.ndarray, np.ndarray] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(lambda2, cost, valid)`` (...,) of configurations (..., N, 3 or 4), nothing else.

        The values :meth:`evaluate` gives (the same kernels, without the Fiedler vector and the
        adjacency; the eigenvalue iteration does not depend on the vector), for the planner's
        validity checker. ``box``: the ``(lo, hi)`` bounds that validity requires instead of
        the model's (the checker passes the intersection of its space's and the model's).
        """
        q = np.asarray(q, dtype=float)
        if q.ndim < 2 or q.shape[-1] != 4 or not 2 <= q.shape[-2] <= _JACOBI_MAX_N:
            p, batch = self._positions(q)
            _, L, _, ok, _, _ = self._laplacian(p)
            lam, cost, valid, _ = self._spectral(L, ok, False)  # eigenvalues only: no vectors
            if box is not None:
                inside = np.all((p >= box[0]) & (p <= box[1]), axis=(-1, -2))
                valid = valid & inside
            return lam.reshape(batch), cost.reshape(batch), valid.reshape(batch)
        batch = q.shape[:-2]
        # (B, N, 3) and the kernels' argument types as evaluate's: their compiled code is shared
        p = np.ascontiguousarray(q[..., :3]).reshape((-1,) + q.shape[-2:-1] + (3,))
        lo, hi = self._box if box is None else box
        lam, cost = np.empty(len(p)), np.empty(len(p))
        valid = np.empty(len(p), dtype=np.bool_)
        if not np.isfinite(p).all():
            raise ValueError("configurations contain NaN or infinite positions")
        _, L, _, ok, _, _ = self._laplacian(p, box=(lo, hi))
        _spectrum(L, ok, self._prm, False, lam, cost, valid, np.empty((len(p), 0)))
        return lam.reshape(batch), cost.reshape(batch), valid.reshape(batch)

    def evaluate_state_moved(
        self,
        q: np.ndarray,
        robot: int,
        positions: np.ndarray,
        box: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`evaluate_state` of ``q`` (N, 4) with robot ``robot`` moved to each of
        ``positions`` (B, 3): the same values, computing the other robots' terms once."""
        q = np.asarray(q, dtype=float)
        x = np.ascontiguousarray(positions, dtype=float)
        n = q.shape[0] if q.ndim == 2 else 0
        if q.ndim != 2 or q.shape[1] != 4 or not 2 <= n <= _JACOBI_MAX_N or x.ndim != 2:
            batch = np.repeat(q[None], len(x), axis=0)
            batch[:, robot, :3] = x
            return self.evaluate_state(batch, box)
        if not 0 <= robot < n or x.shape[1] != 3:
            raise ValueError(f"robot {robot} / positions {x.shape} do not fit {q.shape}")
        lo, hi = self._box if box is None else box
        lam, cost = np.empty(len(x)), np.empty(len(x))
        valid = np.empty(len(x), dtype=np.bool_)
        if not _state_moved(q, int(robot), x, self._prm, *self._packed, lo, hi, lam, cost, valid):
            raise ValueError("configurations contain NaN or infinite positions")
        return lam, cost, valid

    def lambda2(self, q: np.ndarray) -> np.ndarray:
        """lambda2 (...,) of configurations (..., N, 3 or 4)."""
        p, batch = self._positions(q)
        _, L, _, ok, _, _ = self._laplacian(p)
        return self._spectral(L, ok, False)[0].reshape(batch)

    def cost(self, q: np.ndarray) -> np.ndarray:
        """The planning cost c(lambda2(q)) (...,)."""
        return cost_from_lambda2(self.lambda2(q), self.params)

    def cost_and_validity(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cost (...,) and validity (...,) in one pass (the planner's hot path)."""
        p, batch = self._positions(q)
        _, L, _, ok, _, _ = self._laplacian(p)
        _, cost, valid, _ = self._spectral(L, ok, False)
        return cost.reshape(batch), valid.reshape(batch)

    def is_valid(self, q: np.ndarray) -> np.ndarray:
        """In bounds, no hard requirement violated and lambda2 >= lambda2_min; bool (...)."""
        return self.cost_and_validity(q)[1]

    def violations(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Which robots break which hard requirement, each (..., N) bool: ``(obstacle, robot,
        out_of_bounds)``: within ``d_m`` of an obstacle, inside another robot's alpha cylinder
        (``dxy <= dxy_min`` and ``|dz| <= dz_min``), outside the bounds. The one definition the
        world and the task reuse: the zeros of alpha_i's factors, which the validity flag
        multiplies (a robot flagged here has alpha_i = 0)."""
        p, batch = self._positions(q)
        obstacle, partner, outside = self._violators(p)
        full = batch + p.shape[1:2]
        return (obstacle >= 0).reshape(full), (partner >= 0).reshape(full), outside.reshape(full)

    def _violators(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`_violations` of positions ``p`` (B, N, 3): the nearest obstacle and the lowest
        partner robot each robot breaks a requirement with (-1: none), and out of bounds."""
        shape = p.shape[:2]
        obstacle = np.empty(shape, dtype=np.int64)
        partner = np.empty(shape, dtype=np.int64)
        outside = np.empty(shape, dtype=np.bool_)
        _violations(p, self._prm, *self._packed, *self._box, obstacle, partner, outside)
        return obstacle, partner, outside

    def gradient(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """lambda2 (...,) and its analytic gradient d lambda2 / d p_k (..., N, 3).

        Exact where lambda2 is a simple eigenvalue (Hellmann-Feynman).
        """
        p, batch = self._positions(q)
        _, L, _, ok, _, _ = self._laplacian(p)
        lam, _, _, v = self._spectral(L, ok, True)
        return lam.reshape(batch), self._fiedler_gradient(p, v).reshape(batch + p.shape[1:])

    def _fiedler_gradient(self, p: np.ndarray, fiedler: np.ndarray) -> np.ndarray:
        """d lambda2 / d p_k (B, N, 3) at positions ``p`` (B, N, 3) with unit Fiedler
        vectors ``fiedler`` (B, N)."""
        G = np.empty_like(p)
        _gradient(p, np.ascontiguousarray(fiedler), self._prm, *self._packed, G)
        return G

    def explain_invalid(self, q: np.ndarray) -> str | None:
        """Why one configuration (N, 3 or 4) is invalid (robot, obstacle or pair), or None."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2:
            raise ValueError(f"explain_invalid takes one configuration (N, 3 or 4), got {q.shape}")
        if not np.isfinite(q).all():
            return "it contains NaN or infinite values"
        prm = self.params
        p = q[:, :3]
        # which robot breaks which requirement is _violations' (the kernel flag's factors);
        # here only the words: bounds first, then obstacles, then pairs, lowest robot first
        obstacle, partner, outside = (a[0] for a in self._violators(self._positions(q)[0]))
        for i in np.flatnonzero(outside):
            return (
                f"robot {i} at {_fmt(p[i])} is outside the bounds "
                f"{_fmt(self.bounds.lo)} to {_fmt(self.bounds.hi)}"
            )
        for i in np.flatnonzero(obstacle >= 0):
            k = int(obstacle[i])
            o = self.field.obstacles[k]
            d = float(self.field.point_distances(p[i])[k])
            return (
                f"robot {i} at {_fmt(p[i])} is {d:.3f} m from obstacle {k} "
                f"({type(o).__name__.lower()} at {_fmt(o.center)}), within d_m = {prm.d_m}"
            )
        for i in np.flatnonzero(partner >= 0):
            j = int(partner[i])  # > i: a lower partner would have been flagged first
            dxy = float(np.hypot(*(p[i, :2] - p[j, :2])))
            dz = abs(float(p[i, 2] - p[j, 2]))
            return (
                f"robots {i} and {j} are {dxy:.3f} m apart horizontally and {dz:.3f} m "
                f"vertically, inside the alpha cylinder (dxy_min = {prm.dxy_min}, "
                f"dz_min = {prm.dz_min})"
            )
        ev = self.evaluate(q)
        lam = float(ev.lambda2)
        if lam >= prm.lambda2_min:
            return None
        groups = _components(ev.adjacency > 0)
        if len(groups) > 1:
            parts = " | ".join(",".join(str(i) for i in g) for g in groups)
            why = f"the fleet is disconnected into groups of robots {parts}"
        else:
            why = "the links are too weak (range, line of sight or preferred distance)"
        return f"lambda2 = {lam:.4f} is below lambda2_min = {prm.lambda2_min}: {why}"


def check_scenario(scenario: Scenario) -> None:
    """Raise ScenarioError unless the scenario's start and goal are valid configurations.

    ``load_scenario(..., check=True)`` calls it.
    """
    model = GCMModel.from_scenario(scenario)
    for key in ("start", "goal"):
        why = model.explain_invalid(getattr(scenario, key))
        if why is not None:
            raise ScenarioError(
                f"{scenario.source or scenario.name}: fleet.{key} is not a valid "
                f"configuration: {why}"
            )


def _snap(lam: np.ndarray) -> np.ndarray:
    return np.where(lam < _LAMBDA2_ZERO, 0.0, lam)


def _fmt(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:.3g}" for x in v) + ")"


def _components(adj: np.ndarray) -> list[list[int]]:
    n = adj.shape[0]
    seen, groups = set(), []
    for s in range(n):
        if s in seen:
            continue
        stack, g = [s], []
        seen.add(s)
        while stack:
            i = stack.pop()
            g.append(i)
            for j in np.flatnonzero(adj[i]):
                if int(j) not in seen:
                    seen.add(int(j))
                    stack.append(int(j))
        groups.append(sorted(g))
    return groups
