"""A straightforward evaluation of the GCM model, written from the spec with per-pair fcl calls.

It is the yardstick for :mod:`gcm_env.connectivity`: the tests hold the compiled model equal to
it, and ``benchmarks/bench_gcm.py`` times the compiled model against it. It is slow by design
(one fcl query per robot-obstacle and per link-obstacle pair, Python loops); do not use it in
hot loops.
"""

from __future__ import annotations

import numpy as np

from gcm_env.connectivity import cost_from_lambda2, fall, rise
from gcm_env.geometry import ObstacleField
from gcm_env.scenario import GCMParams


def reference_adjacency(q: np.ndarray, params: GCMParams, field: ObstacleField) -> dict:
    """Weights, adjacency and lambda2 of one configuration ``q`` (N, 3 or 4).

    Returns:
        dict with ``adjacency`` (N, N), ``alpha`` (N,), ``lambda2``, ``cost`` and the weights
        ``gamma_a``, ``gamma_b``, ``beta``, ``alpha_r`` (N, N) and ``alpha_e`` (N, K).
    """
    p = np.asarray(q, dtype=float)[:, :3]
    n, k = len(p), field.n_obstacles
    pr = params
    w = {name: np.zeros((n, n)) for name in ("gamma_a", "gamma_b", "beta", "alpha_r")}
    alpha_e = np.ones((n, k)) * pr.k_alpha_e
    if k:
        d_obs = field.point_distances_fcl(p)
        alpha_e = rise(d_obs, pr.d_m, pr.d_M, pr.k_alpha_e)
    # Each gain once: alpha_i = k_alpha k_alpha_e prod(unit ramps), so a saturated factor is 1.
    alpha = pr.k_alpha * pr.k_alpha_e * (alpha_e / pr.k_alpha_e).prod(axis=1)
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            dxy = np.hypot(*(p[i, :2] - p[j, :2]))
            dz = abs(p[i, 2] - p[j, 2])
            d = np.linalg.norm(p[i] - p[j])
            w["alpha_r"][i, j] = pr.k_alpha * (
                1
                - (1 - rise(dxy, pr.dxy_min, pr.dxy_max, 1))
                * (1 - rise(dz, pr.dz_min, pr.dz_max, 1))
            )
            alpha[i] *= w["alpha_r"][i, j] / pr.k_alpha
            w["gamma_a"][i, j] = fall(d, pr.d_1, pr.D, pr.k_gamma_a)
            w["beta"][i, j] = pr.k_beta * np.exp(-((d - pr.d_0) ** 2) / (2 * pr.sigma**2))
            d_o = field.segment_distances_fcl(p[i], p[j]).min() if k else np.inf
            w["gamma_b"][i, j] = rise(d_o, pr.d_o_min, pr.d_o_max, pr.k_gamma_b)
    a = np.outer(alpha, alpha) * w["gamma_a"] * w["gamma_b"] * w["beta"]
    np.fill_diagonal(a, 0.0)
    lap = np.diag(a.sum(axis=1)) - a
    lam = max(float(np.linalg.eigvalsh(lap)[1]), 0.0)
    return dict(
        adjacency=a,
        alpha=alpha,
        lambda2=lam,
        cost=float(cost_from_lambda2(lam, pr)),
        alpha_e=alpha_e,
        **w,
    )
