"""The NEB smoother's moves, compiled: one robot's pass over every interior waypoint.

:class:`~baselines.planning.neb.NEBSmoother` calls :func:`robot_pass` when the checker's model is
a :class:`~gcm_env.connectivity.GCMModel` whose fleet its compiled eigen-solver handles (up to
``_JACOBI_MAX_N`` robots). It is the smoother's ``_move`` and ``_move_segments`` (with
:func:`~baselines.planning.neb.neb_forces` and ``GCMObjective.motion_cost``) written out for
numba, the same floating-point operations in the same order, and it calls the model's own
kernels (``_state_moved`` for the candidates, ``_weights`` then ``_spectrum`` for the local
paths), so the smoothed path is bit for bit the one the Python moves give (tested on every
scenario kind in ``tests/test_neb.py``). What it saves is Python: three model calls, the forces
and the local-path costs of every move cost some 50 us of interpreter time at four robots, more
than the model's own work.

Two numpy reductions are reproduced exactly: a dot product of 3-vectors (``a0 b0 + a1 b1 + a2
b2``, what numpy's ``@`` and ``linalg.norm`` give for 3 elements) and ``np.sum`` / ``np.add.reduce``
along a contiguous axis (numpy's pairwise summation, :func:`_pairwise_sum`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from baselines.planning.cost import GCMObjective
from baselines.planning.space import _segment_configs
from baselines.planning.validity import ValidityChecker, coarse_to_fine_order
from gcm_env.connectivity import _JACOBI_MAX_N, GCMModel, _spectrum, _state_moved, _weights

__all__ = ["COUNTERS", "compiled_model_args", "local_path_costs", "robot_pass"]

#: the order of :func:`robot_pass`'s ``counters`` (NEBResult fields, then the checker's)
COUNTERS = (
    "moves_skipped",
    "moves_tried",
    "moves_applied",
    "moves_refused_invalid",
    "moves_refused_local_cost",
    "model_calls",
    "n_evaluations",
)
_SKIPPED, _TRIED, _APPLIED, _INVALID, _LOCAL, _CALLS, _EVALS = range(len(COUNTERS))


def compiled_model_args(checker, objective, n_robots: int) -> tuple | None:
    """``(resolution, integral, work_epsilon, prm, kind, center, ext, rot, lo, hi, b_lo,
    b_hi)``, what the kernels take of the checker, its model and the objective; None where
    the kernels do not reproduce them (another model, checker or objective class, or a fleet
    above the compiled eigen-solver's size: the callers then run their Python code)."""
    model = checker.model
    if not (
        n_robots <= _JACOBI_MAX_N
        and type(model) is GCMModel
        and type(checker) is ValidityChecker
        and type(objective) is GCMObjective
    ):
        return None
    lo, hi = checker._box
    return (
        checker.resolution,
        objective.edge_cost == "integral",
        objective.work_epsilon,
        model._prm,
        *model._packed,
        lo,
        hi,
    )


@njit(cache=True)
def _block_sum(a, lo, n):
    """numpy's pairwise summation of ``a[lo : lo + n]`` for ``n <= 128`` (one block)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_sum(a, lo, n):
    """``np.sum(a[lo : lo + n])`` of a 1-D float array: numpy's pairwise summation, exactly.

    Above 128 elements numpy sums the two halves (the first a multiple of 8 long)
    recursively; that recursion is unrolled here on an explicit stack (numba's cache crashes
    on recursive functions, numba issues 6061 and 6713).
    """
    if n <= 128:
        return _block_sum(a, lo, n)
    t_lo = np.empty(192, dtype=np.int64)  # tasks: (start, length, combine?) ...
    t_n = np.empty(192, dtype=np.int64)
    t_comb = np.empty(192, dtype=np.bool_)
    vals = np.empty(96)  # ... and the partial sums they leave
    n_t, n_v = 1, 0
    t_lo[0], t_n[0], t_comb[0] = lo, n, False
    while n_t:
        n_t -= 1
        l, m = t_lo[n_t], t_n[n_t]
        if t_comb[n_t]:
            vals[n_v - 2] = vals[n_v - 2] + vals[n_v - 1]
            n_v -= 1
        elif m <= 128:
            vals[n_v] = _block_sum(a, l, m)
            n_v += 1
        else:  # left + right: the left half is evaluated first, then the right, then added
            m2 = m // 2
            m2 -= m2 % 8
            t_lo[n_t], t_n[n_t], t_comb[n_t] = 0, 0, True
            t_lo[n_t + 1], t_n[n_t + 1], t_comb[n_t + 1] = l + m2, m - m2, False
            t_lo[n_t + 2], t_n[n_t + 2], t_comb[n_t + 2] = l, m2, False
            n_t += 3
    return vals[0]


@njit(cache=True)
def _copy_rows(src, i, dst, j, n):
    """``dst[j : j + n] = src[i : i + n]`` of (K, N, 4) arrays, element-wise: a slice
    assignment compiles numba's shape-error path, seconds of compile time."""
    for r in range(n):
        for a in range(src.shape[1]):
            for b in range(src.shape[2]):
                dst[j + r, a, b] = src[i + r, a, b]


@njit(cache=True)
def _dot(a0, a1, a2, b0, b1, b2):
    return a0 * b0 + a1 * b1 + a2 * b2


@njit(cache=True)
def _motion_cost(configs, costs, integral, work_epsilon):
    """``GCMObjective.motion_cost(configs (K, N, 4), costs (K,))``."""
    n_k, n_r = configs.shape[0], configs.shape[1]
    if n_k < 2:
        return 0.0
    ds = np.empty(n_k - 1)
    sq = np.empty(3 * n_r)
    for r in range(n_k - 1):
        for i in range(n_r):
            for c in range(3):
                d = configs[r + 1, i, c] - configs[r, i, c]
                sq[3 * i + c] = d * d
        ds[r] = math.sqrt(_pairwise_sum(sq, 0, 3 * n_r))
    terms = np.empty(n_k - 1)
    if integral:
        for r in range(n_k - 1):
            terms[r] = 0.5 * (costs[r + 1] + costs[r]) * ds[r]
        return _pairwise_sum(terms, 0, n_k - 1)
    for r in range(n_k - 1):
        terms[r] = max(0.0, costs[r + 1] - costs[r])
    return _pairwise_sum(terms, 0, n_k - 1) + work_epsilon * _pairwise_sum(ds, 0, n_k - 1)


@njit(cache=True)
def _cost_valid_batch(q, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi, out):
    """``out[b]``: the cost of configuration ``q[b]`` (B, N, 4), ``inf`` where invalid (the
    checker's ``evaluate``: ``GCMModel.evaluate_state`` with the checker's box)."""
    n_b, n = q.shape[0], q.shape[1]
    p = np.empty((n_b, n, 3))
    for b in range(n_b):
        for i in range(n):
            for c in range(3):
                p[b, i, c] = q[b, i, c]
    A = np.empty((n_b, n, n))
    L = np.empty((n_b, n, n))
    alpha = np.empty((n_b, n))
    ok = np.empty(n_b, dtype=np.bool_)
    inb = np.empty(n_b, dtype=np.bool_)
    none = np.ones((0, 0, 0))
    _weights(p, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi, A, L, alpha, ok, inb, False,
             none, none, none, none, none)  # fmt: skip
    lam = np.empty(n_b)
    cost = np.empty(n_b)
    valid = np.empty(n_b, dtype=np.bool_)
    _spectrum(L, ok, prm, False, lam, cost, valid, np.empty((n_b, 0)))
    for b in range(n_b):
        out[b] = cost[b] if valid[b] else np.inf


@njit(cache=True)
def _cost_valid_moved(q, robot, x, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi):
    """The cost of ``q`` (N, 4) with ``robot`` at each ``x[b]`` (B, 3), ``inf`` where invalid."""
    n_b = x.shape[0]
    lam = np.empty(n_b)
    cost = np.empty(n_b)
    valid = np.empty(n_b, dtype=np.bool_)
    _state_moved(q, robot, x, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi, lam, cost, valid)
    for b in range(n_b):
        if not valid[b]:
            cost[b] = np.inf
    return cost


@njit(cache=True)
def _tangent(pp, pn):
    """``tau`` of :func:`~baselines.planning.neb._tangent_basis`."""
    t0, t1, t2 = pn[0] - pp[0], pn[1] - pp[1], pn[2] - pp[2]
    n = math.sqrt(_dot(t0, t1, t2, t0, t1, t2))
    if n > 1e-12:
        return t0 / n, t1 / n, t2 / n
    return 0.0, 0.0, 1.0


@njit(cache=True)
def _forces(pp, pc, pn, length, fprm, cos_a, sin_a, planar, dirs, f23):
    """:func:`~baselines.planning.neb.neb_forces`: ``dirs`` (S, 3) <- the F1 candidates,
    ``f23`` (3,) <- ``F2 + F3``."""
    k1, k2, k3 = fprm[0], fprm[1], fprm[2]
    if planar:  # p * [1, 1, 0], as neb_forces multiplies
        pp = np.array([pp[0] * 1.0, pp[1] * 1.0, pp[2] * 0.0])
        pc = np.array([pc[0] * 1.0, pc[1] * 1.0, pc[2] * 0.0])
        pn = np.array([pn[0] * 1.0, pn[1] * 1.0, pn[2] * 0.0])
    tau0, tau1, tau2 = _tangent(pp, pn)
    scale = k1 * length
    if planar:
        # normal = (-tau1, tau0, 0); dirs = scale * [normal, -normal]
        dirs[0, 0], dirs[0, 1], dirs[0, 2] = scale * -tau1, scale * tau0, scale * 0.0
        dirs[1, 0], dirs[1, 1], dirs[1, 2] = scale * tau1, scale * -tau0, scale * -0.0
    else:
        if abs(tau2) < 0.9:
            r0, r1, r2 = 0.0, 0.0, 1.0
        else:
            r0, r1, r2 = 1.0, 0.0, 0.0
        u0 = tau1 * r2 - tau2 * r1
        u1 = tau2 * r0 - tau0 * r2
        u2 = tau0 * r1 - tau1 * r0
        nu = math.sqrt(_dot(u0, u1, u2, u0, u1, u2))
        u0, u1, u2 = u0 / nu, u1 / nu, u2 / nu
        v0 = tau1 * u2 - tau2 * u1
        v1 = tau2 * u0 - tau0 * u2
        v2 = tau0 * u1 - tau1 * u0
        for s in range(cos_a.shape[0]):
            ca, sa = cos_a[s], sin_a[s]
            dirs[s, 0] = scale * (ca * u0 + sa * v0)
            dirs[s, 1] = scale * (ca * u1 + sa * v1)
            dirs[s, 2] = scale * (ca * u2 + sa * v2)
    a0, a1, a2 = pp[0] - pc[0], pp[1] - pc[1], pp[2] - pc[2]
    b0, b1, b2 = pn[0] - pc[0], pn[1] - pc[1], pn[2] - pc[2]
    fi0, fi1, fi2 = a0 + b0, a1 + b1, a2 + b2  # F_is = (p_p - p_c) + (p_n - p_c)
    proj = _dot(fi0, fi1, fi2, tau0, tau1, tau2)
    fpar0, fpar1, fpar2 = proj * tau0, proj * tau1, proj * tau2
    fperp0, fperp1, fperp2 = fi0 - fpar0, fi1 - fpar1, fi2 - fpar2
    # phi: the angle between a = p_p - p_c and b = p_c - p_n
    c0, c1, c2 = pc[0] - pn[0], pc[1] - pn[1], pc[2] - pn[2]
    na = math.sqrt(_dot(a0, a1, a2, a0, a1, a2))
    nb = math.sqrt(_dot(c0, c1, c2, c0, c1, c2))
    if na == 0.0 or nb == 0.0:
        phi = 0.0
    else:
        phi = math.acos(max(-1.0, min(1.0, _dot(a0, a1, a2, c0, c1, c2) / (na * nb))))
    # K_is, eq. (5)
    t0, t1, t2 = pn[0] - pp[0], pn[1] - pp[1], pn[2] - pp[2]
    d_pn = math.sqrt(_dot(t0, t1, t2, t0, t1, t2))
    kis = 1.0
    if d_pn != 0.0 and not math.sqrt(_dot(fi0, fi1, fi2, fi0, fi1, fi2)) <= d_pn:
        e0, e1, e2 = t0 / d_pn, t1 / d_pn, t2 / d_pn
        x = abs(_dot(b0, b1, b2, e0, e1, e2))
        y = abs(_dot(pc[0] - pp[0], pc[1] - pp[1], pc[2] - pp[2], e0, e1, e2))
        kis = min(x, y) / d_pn + 0.5
    fphi = 0.5 + 0.5 * math.cos(math.pi * math.cos(math.pi * math.sin(phi / 2.0) / 2.0))
    g2 = k2 * kis
    g3 = k3 * fphi
    f23[0] = g2 * fpar0 + g3 * fperp0
    f23[1] = g2 * fpar1 + g3 * fperp1
    f23[2] = g2 * fpar2 + g3 * fperp2


@njit(cache=True)
def _shrink(step, has_null, null_ver, null_step, k, i, v0, v1, v2, key_step, fprm):
    """Record the null move (its key) of robot ``i`` at waypoint ``k``; shorten its F1 length."""
    has_null[k, i] = True
    null_ver[k, i, 0], null_ver[k, i, 1], null_ver[k, i, 2] = v0, v1, v2
    null_step[k, i] = key_step
    if fprm[3] < 1.0:
        step[k, i] = max(fprm[4], step[k, i] * fprm[3])


@njit(cache=True)
def robot_pass(
    path,
    costs,
    step,
    version,
    has_null,
    null_ver,
    null_step,
    seg_integral,
    robot,
    fprm,
    cos_a,
    sin_a,
    shrink_scale,
    planar,
    local_path,
    resolution,
    integral,
    work_epsilon,
    prm,
    kind,
    center,
    ext,
    rot,
    lo,
    hi,
    b_lo,
    b_hi,
    counters,
):
    """The moves of robot ``robot`` at waypoints ``1 .. M - 2`` of ``path`` (M, N, 4), in order.

    The smoother's bookkeeping is updated in place (``path``, ``costs``, ``step``,
    ``version``, the null-move keys, ``seg_integral``, ``counters``). ``fprm``: K1, K2, K3,
    step_shrink, min_step.
    """
    n_m, n_r = path.shape[0], path.shape[1]
    n_s = 2 if planar else cos_a.shape[0]
    n_max = shrink_scale.shape[0]
    i = robot
    dirs = np.empty((n_s, 3))
    f23 = np.empty(3)
    x1 = np.empty((n_s, 3))
    alg_disp = np.empty((n_max, 3))
    x2 = np.empty((n_max, 3))
    q_new = np.empty((n_r, 4))
    move = np.empty(3)
    for k in range(1, n_m - 1):
        v0, v1, v2, key_step = version[k - 1], version[k], version[k + 1], step[k, i]
        if (
            has_null[k, i]
            and null_ver[k, i, 0] == v0
            and null_ver[k, i, 1] == v1
            and null_ver[k, i, 2] == v2
            and null_step[k, i] == key_step
        ):
            counters[_SKIPPED] += 1
            continue
        pp, pc, pn = path[k - 1, i, :3], path[k, i, :3], path[k + 1, i, :3]
        _forces(pp, pc, pn, key_step, fprm, cos_a, sin_a, planar, dirs, f23)
        for s in range(n_s):
            for c in range(3):
                x1[s, c] = pc[c] + dirs[s, c]
        c_dirs = _cost_valid_moved(path[k], i, x1, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi)
        counters[_CALLS] += 1
        counters[_TRIED] += 1
        counters[_EVALS] += n_s
        c_c = costs[k]
        j = 0
        for s in range(1, n_s):
            if c_dirs[s] < c_dirs[j]:
                j = s
        if c_dirs[j] < c_c:
            opt, c_f1 = j + 1, c_dirs[j]
        else:
            opt, c_f1 = 0, c_c
        for n in range(n_max):
            for c in range(3):
                f1c = dirs[opt - 1, c] if opt else 0.0
                alg_disp[n, c] = f1c + shrink_scale[n] * f23[c]
                x2[n, c] = pc[c] + alg_disp[n, c]
        c_alg = _cost_valid_moved(path[k], i, x2, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi)
        counters[_EVALS] += n_max
        chosen = -1
        for n in range(n_max):
            if c_alg[n] <= c_c:
                chosen = n
                break
        if chosen >= 0:
            for c in range(3):
                move[c] = alg_disp[chosen, c]
            c_new = c_alg[chosen]
        else:
            for c in range(3):
                move[c] = dirs[opt - 1, c] if opt else 0.0
            c_new = c_f1
        if move[0] == 0.0 and move[1] == 0.0 and move[2] == 0.0:
            _shrink(step, has_null, null_ver, null_step, k, i, v0, v1, v2, key_step, fprm)
            continue
        for r in range(n_r):
            for c in range(4):
                q_new[r, c] = path[k, r, c]
        for c in range(3):
            q_new[i, c] = pc[c] + move[c]
        seg0 = _segment_configs(path[k - 1], q_new, resolution, True)
        seg1 = _segment_configs(q_new, path[k + 1], resolution, True)
        counters[_CALLS] += 1
        n0, n1 = seg0.shape[0] - 2, seg1.shape[0] - 2
        inner = np.empty((n0 + n1, n_r, 4))
        _copy_rows(seg0, 1, inner, 0, n0)
        _copy_rows(seg1, 1, inner, n0, n1)
        c_in = np.empty(n0 + n1)
        if n0 + n1 > 0:
            _cost_valid_batch(inner, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi, c_in)
            counters[_EVALS] += n0 + n1
        cs0 = np.empty(n0 + 2)
        cs1 = np.empty(n1 + 2)
        cs0[0], cs0[n0 + 1] = costs[k - 1], c_new
        cs1[0], cs1[n1 + 1] = c_new, costs[k + 1]
        for r in range(n0):
            cs0[1 + r] = c_in[r]
        for r in range(n1):
            cs1[1 + r] = c_in[n0 + r]
        valid = True
        for x in cs0:
            valid = valid and math.isfinite(x)
        for x in cs1:
            valid = valid and math.isfinite(x)
        if not valid:
            counters[_INVALID] += 1
            _shrink(step, has_null, null_ver, null_step, k, i, v0, v1, v2, key_step, fprm)
            continue
        integ0 = _motion_cost(seg0, cs0, integral, work_epsilon)
        integ1 = _motion_cost(seg1, cs1, integral, work_epsilon)
        if local_path:
            before = seg_integral[k - 1] + seg_integral[k]
            if integ0 + integ1 > before * (1.0 + 1e-12):
                counters[_LOCAL] += 1
                _shrink(step, has_null, null_ver, null_step, k, i, v0, v1, v2, key_step, fprm)
                continue
        seg_integral[k - 1] = integ0
        seg_integral[k] = integ1
        version[k] += 1
        for c in range(3):
            path[k, i, c] = q_new[i, c]
        costs[k] = c_new
        counters[_APPLIED] += 1


# --------------------------------------------------------------------------- shortcuts


@njit(cache=True)
def _costs_if_valid(configs, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi, out, counters):
    """:meth:`~baselines.planning.validity.ValidityChecker.costs_if_valid`: ``out`` <- the
    costs of ``configs`` (K, N, 4) and True if all are valid, else False; the same chunks, so
    the same configurations are evaluated (counted in ``counters``)."""
    n = configs.shape[0]
    order = coarse_to_fine_order(n)
    done, size = 0, 8
    while done < n:
        m = min(size, n - done)
        chunk = np.empty((m,) + configs.shape[1:])
        for j in range(m):
            _copy_rows(configs, order[done + j], chunk, j, 1)
        c = np.empty(m)
        _cost_valid_batch(chunk, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi, c)
        counters[_EVALS] += m
        for j in range(m):
            if not math.isfinite(c[j]):
                return False
        for j in range(m):
            out[order[done + j]] = c[j]
        done += m
        if done >= 16:
            size = min(2 * size, 64)
    return True


@njit(cache=True)
def local_path_costs(
    path, resolution, integral, work_epsilon, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi,
    out, counters,
):  # fmt: skip
    """The shortcutter's ``_costs_if_valid``: ``out`` (J - 1,) <- ``motion_cost`` of every local
    path of ``path`` (J, N, 4) and True if all are valid, else False (``out`` undefined).

    Every joint is evaluated once (a local path's first configuration is the previous one's
    last), coarse to fine over the whole sub-path, stopping at the first invalid chunk.
    """
    n_j = path.shape[0]
    sizes = np.empty(n_j - 1, dtype=np.int64)
    total = 1
    for k in range(n_j - 1):
        sizes[k] = _segment_configs(path[k], path[k + 1], resolution, True).shape[0]
        total += sizes[k] - 1
    unique = np.empty((total, path.shape[1], path.shape[2]))
    at = 0
    for k in range(n_j - 1):
        p = _segment_configs(path[k], path[k + 1], resolution, True)
        skip = 0 if k == 0 else 1  # a joint is written once, as the earlier local path's end
        _copy_rows(p, skip, unique, at + skip, sizes[k] - skip)
        at += sizes[k] - 1
    c = np.empty(total)
    if not _costs_if_valid(unique, prm, kind, center, ext, rot, lo, hi, b_lo, b_hi, c, counters):
        return False
    at = 0
    for k in range(n_j - 1):  # (the joint's yaw is the earlier path's: costs ignore yaw)
        out[k] = _motion_cost(
            unique[at : at + sizes[k]], c[at : at + sizes[k]], integral, work_epsilon
        )
        at += sizes[k] - 1
    return True
