"""The paper's figures for one plan (Solana et al., MRS 2017, Figs. 5-9).

:func:`plot_plan` reads a ``PLAN.json`` (``shared/spec/interfaces.md``: ``scenario``,
``waypoints`` (smoothed), optionally ``raw_waypoints``, ``lambda2``, ``cost``, ``times``) and
writes three PNG files:

* ``paths.png``: every robot's path, raw (thin, dashed) and smoothed (solid), in 3D among the
  obstacles and from above (the paper's Figs. 5 and 7 show one robot; here all are drawn);
* ``cost.png``: the cost ``c(q)`` and ``lambda2`` along the path, raw against smoothed, against
  the normalised arc length in the space of all robot positions (Figs. 6 and 8);
* ``adjacency.png``: the upper-triangle entries ``A_ij`` along the path (Fig. 9), smoothed and
  (if present) raw.

Costs, ``lambda2`` and ``A_ij`` are re-evaluated from the scenario with the GCM model on
``n_samples`` arc-length samples; when the scenario cannot be loaded, the waypoint values stored
in the plan are drawn instead (no ``A_ij``, no obstacles). Drawing uses matplotlib's ``Figure``
directly (the Agg canvas, no GUI backend) and every file is written atomically (a temporary file
in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from baselines.planning.cost import resample_by_arc_length
from baselines.planning.space import FleetSpace
from gcm_env.atomic import check_writable
from gcm_env.connectivity import GCMModel
from gcm_env.plotting import (
    ROBOT_COLOURS,
    draw_bounds,
    draw_obstacles,
    save_figure,
    set_equal_aspect,
)
from gcm_env.safe_load import parse_json, read_bounded
from gcm_env.scenario import MAX_LENGTH, MAX_ROBOTS, Scenario, load_scenario

__all__ = ["plot_plan", "load_plan", "path_profile"]


# A plan of 100,000 samples of 12 robots is about 40 MB of JSON.
MAX_PLAN_BYTES = 64 * 1024 * 1024


def _array(plan: dict, key: str, source: Path, ndim: int) -> np.ndarray | None:
    """``plan[key]`` as a finite float array of ``ndim`` dimensions (None when absent)."""
    v = plan.get(key)
    if v is None:
        return None
    try:
        arr = np.asarray(v, dtype=float)
    except (ValueError, TypeError, OverflowError):
        raise ValueError(f"{source}: '{key}' must be a rectangular array of numbers") from None
    if arr.ndim != ndim:
        raise ValueError(f"{source}: '{key}' must have {ndim} dimensions, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{source}: '{key}' contains null, NaN or infinite values")
    if arr.size and np.abs(arr).max() > MAX_LENGTH:
        raise ValueError(f"{source}: '{key}' has values beyond +-{MAX_LENGTH:g}")
    return arr


def load_plan(plan_json_path: str | os.PathLike) -> dict[str, Any]:
    """Read a ``PLAN.json`` (bounded: size, nesting) and check the schema the figures need.

    ``waypoints`` (M >= 2, N >= 2, 4) is required; ``raw_waypoints`` (M', N, 4) and the per-
    waypoint ``lambda2``, ``cost``, ``times`` (M,) are optional; ``scenario`` and
    ``scenario_path`` must be strings when present.

    Raises:
        ValueError: one line naming the file and the missing or malformed key.
    """
    path = Path(plan_json_path)
    plan = parse_json(read_bounded(path, limit=MAX_PLAN_BYTES), str(path))
    if not isinstance(plan, dict):
        raise ValueError(f"{path}: a plan must be a JSON object, got {type(plan).__name__}")
    if "waypoints" not in plan:
        raise ValueError(f"{path}: key 'waypoints' is missing")
    for key in ("scenario", "scenario_path"):
        v = plan.get(key)
        if v is not None and not (isinstance(v, str) and len(v) <= 4096):
            raise ValueError(f"{path}: '{key}' must be a string of at most 4096 characters")
    n_robots = None
    for key in ("waypoints", "raw_waypoints"):
        arr = _array(plan, key, path, 3)
        if arr is None:
            continue
        if arr.shape[-1] != 4 or len(arr) < 2 or not 2 <= arr.shape[1] <= MAX_ROBOTS:
            raise ValueError(
                f"{path}: '{key}' must have shape (M >= 2, N in 2..{MAX_ROBOTS}, 4), "
                f"got {arr.shape}"
            )
        if n_robots is not None and arr.shape[1] != n_robots:
            raise ValueError(
                f"{path}: 'raw_waypoints' has {arr.shape[1]} robots, 'waypoints' {n_robots}"
            )
        n_robots = arr.shape[1]
        plan[key] = arr
    m = len(plan["waypoints"])
    for key in ("lambda2", "cost", "times"):
        arr = _array(plan, key, path, 1)
        if arr is None:
            continue
        if len(arr) != m:
            raise ValueError(f"{path}: '{key}' has {len(arr)} values for {m} waypoints")
        plan[key] = arr
    return plan


def _scenario(plan: dict[str, Any]) -> Scenario | None:
    """The plan's scenario, if one loads (bounded) and has the plan's fleet size."""
    n_robots = plan["waypoints"].shape[1]
    for ref in (plan.get("scenario_path"), plan.get("scenario")):
        if not ref:
            continue
        try:
            scenario = load_scenario(ref, check=False)
        except ValueError:  # ScenarioError included: draw without the scenario
            continue
        if scenario.n_robots == n_robots:
            return scenario
    return None


def _arc(path: np.ndarray) -> np.ndarray:
    """Normalised arc length (0..1) of the waypoints in the space of all positions."""
    flat = path[..., :3].reshape(len(path), -1)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(flat, axis=0), axis=1))])
    return cum / cum[-1] if cum[-1] > 0 else np.linspace(0.0, 1.0, len(path))


def path_profile(model: GCMModel, path: np.ndarray, n_samples: int = 400) -> dict[str, np.ndarray]:
    """Cost, ``lambda2`` and adjacency along ``path`` at uniform arc-length samples.

    Args:
        model: the scenario's GCM model.
        path: ``(M, N, 4)``.
        n_samples: >= 2.

    Returns:
        ``s`` (normalised arc length, ``(n_samples,)``), ``cost``, ``lambda2`` (same shape),
        ``adjacency`` ``(n_samples, N, N)``.
    """
    n = path.shape[1]
    space = FleetSpace(n, np.full(3, -1e9), np.full(3, 1e9))
    samples = resample_by_arc_length(space, path, n_samples)
    ev = model.evaluate(samples)
    return {
        "s": np.linspace(0.0, 1.0, n_samples),
        "cost": np.asarray(ev.cost),
        "lambda2": np.asarray(ev.lambda2),
        "adjacency": np.asarray(ev.adjacency),
    }


def _figure(figsize: tuple[float, float]):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, dpi=110)


def _plot_paths(plan: dict, scenario: Scenario | None, out: Path) -> Path:
    smooth = plan["waypoints"]
    raw = plan.get("raw_waypoints")
    n = smooth.shape[1]
    fig = _figure((12.0, 8.5))
    ax = fig.add_subplot(2, 1, 1, projection="3d")
    top = fig.add_subplot(2, 1, 2)
    if scenario is not None:
        set_equal_aspect(ax, scenario.bounds)
        draw_bounds(ax, scenario.bounds)
        draw_obstacles(ax, scenario, alpha=0.18)
        _draw_top_obstacles(top, scenario)
        top.set_xlim(scenario.bounds.lo[0], scenario.bounds.hi[0])
        top.set_ylim(scenario.bounds.lo[1], scenario.bounds.hi[1])
    ax.view_init(elev=32.0, azim=-62.0)
    for i in range(n):
        col = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
        if raw is not None:
            ax.plot(raw[:, i, 0], raw[:, i, 1], raw[:, i, 2], color=col, lw=0.8, ls="--", alpha=0.6)
            top.plot(raw[:, i, 0], raw[:, i, 1], color=col, lw=0.8, ls="--", alpha=0.6)
        ax.plot(smooth[:, i, 0], smooth[:, i, 1], smooth[:, i, 2], color=col, lw=1.8)
        top.plot(smooth[:, i, 0], smooth[:, i, 1], color=col, lw=1.8, label=f"robot {i}")
    for q, marker in ((smooth[0], "^"), (smooth[-1], "s")):
        cols = [ROBOT_COLOURS[i % len(ROBOT_COLOURS)] for i in range(n)]
        ax.scatter(
            q[:, 0], q[:, 1], q[:, 2], c=cols, marker=marker, s=40, edgecolors="k", depthshade=False
        )
        top.scatter(q[:, 0], q[:, 1], c=cols, marker=marker, s=40, edgecolors="k", zorder=3)
    name = plan.get("scenario", "?")
    what = "raw (dashed) and smoothed (solid)" if raw is not None else "path"
    ax.set_title(f"{name}: {what} paths of the {n} robots (start ^, goal s)")
    top.set_aspect("equal")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title("seen from above")
    top.legend(loc="upper left", fontsize=7, ncol=n, framealpha=0.7)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.06, top=0.95, hspace=0.12)
    return save_figure(fig, out / "paths.png")


def _draw_top_obstacles(ax, scenario: Scenario) -> None:
    from matplotlib.patches import Circle, Polygon

    from gcm_env.plotting import obstacle_colour
    from gcm_env.scenario import Box, Cylinder, Sphere

    for o in scenario.obstacles:
        col = obstacle_colour(o)
        if isinstance(o, Box):
            hx, hy = o.size[0] / 2, o.size[1] / 2
            c, s = np.cos(o.yaw), np.sin(o.yaw)
            corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
            rot = corners @ np.array([[c, s], [-s, c]]) + o.center[:2]
            ax.add_patch(Polygon(rot, closed=True, fc=col, ec="0.3", alpha=0.35, lw=0.5))
        elif isinstance(o, (Cylinder, Sphere)):
            ax.add_patch(Circle(o.center[:2], o.radius, fc=col, ec="0.3", alpha=0.35, lw=0.5))


def _profiles(plan: dict, model: GCMModel | None, n_samples: int) -> dict[str, dict]:
    out = {}
    for key, label in (("raw_waypoints", "raw T-RRT"), ("waypoints", "smoothed")):
        path = plan.get(key)
        if path is None:
            continue
        if model is not None:
            out[label] = path_profile(model, path, n_samples)
        elif key == "waypoints" and plan.get("cost") is not None:
            out[label] = {
                "s": _arc(path),
                "cost": np.asarray(plan["cost"], dtype=float),
                "lambda2": np.asarray(plan.get("lambda2", np.full(len(path), np.nan)), float),
            }
    return out


def _plot_cost(plan: dict, prof: dict[str, dict], out: Path) -> Path:
    fig = _figure((10.0, 6.5))
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    styles = {"raw T-RRT": dict(color="#d62728", lw=1.2), "smoothed": dict(color="#1f77b4", lw=1.8)}
    for label, p in prof.items():
        st = styles.get(label, {})
        ax.plot(p["s"], p["cost"], label=f"{label} (mean {np.mean(p['cost']):.2f})", **st)
        ax2.plot(p["s"], p["lambda2"], label=label, **st)
    ax.set_ylabel("cost c(q)")
    ax.set_title(f"{plan.get('scenario', '?')}: cost along the path")
    ax.grid(alpha=0.3)
    ax2.set_ylabel("lambda2")
    ax2.set_xlabel("normalised arc length (space of all robot positions)")
    ax2.grid(alpha=0.3)
    if prof:  # nothing to draw when the plan has no costs and its scenario did not load
        ax.legend(fontsize=8)
        ax2.legend(fontsize=8)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.09, top=0.94, hspace=0.08)
    return save_figure(fig, out / "cost.png")


def _plot_adjacency(plan: dict, prof: dict[str, dict], out: Path) -> Path | None:
    have = [(k, p) for k, p in prof.items() if "adjacency" in p]
    if not have:
        return None
    have.sort(key=lambda kp: kp[0] != "smoothed")  # smoothed first
    fig = _figure((10.0, 3.4 * len(have) + 0.4))
    axes = np.atleast_1d(fig.subplots(len(have), 1, sharex=True))
    for ax, (label, p) in zip(axes, have, strict=True):
        a = p["adjacency"]
        n = a.shape[-1]
        for i in range(n):
            for j in range(i + 1, n):
                ax.plot(p["s"], a[:, i, j], lw=1.2, label=f"A{i}{j}")
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("A_ij")
        ax.set_title(f"{label}: upper-triangle adjacency entries", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=min(6, n * (n - 1) // 2), loc="lower left")
    axes[-1].set_xlabel("normalised arc length (space of all robot positions)")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.12 / len(have), top=0.95, hspace=0.25)
    return save_figure(fig, out / "adjacency.png")


def plot_plan(
    plan_json_path: str | os.PathLike, out_dir: str | os.PathLike, *, n_samples: int = 400
) -> list[Path]:
    """Draw the paper's figures for a plan.

    Args:
        plan_json_path: a ``PLAN.json`` written by ``gcm plan``.
        out_dir: folder for the PNG files (created if missing).
        n_samples: arc-length samples for the cost and adjacency curves (>= 200 recommended).

    Returns:
        The files written: ``paths.png``, ``cost.png`` and (when the scenario loads)
        ``adjacency.png``.
    """
    plan = load_plan(plan_json_path)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: is not a folder; --out names the folder for the PNG files")
    out.mkdir(parents=True, exist_ok=True)
    for name in ("paths.png", "cost.png", "adjacency.png"):
        check_writable(out / name)  # before any drawing
    scenario = _scenario(plan)
    model = GCMModel.from_scenario(scenario) if scenario is not None else None
    prof = _profiles(plan, model, n_samples)
    files = [_plot_paths(plan, scenario, out), _plot_cost(plan, prof, out)]
    adj = _plot_adjacency(plan, prof, out)
    if adj is not None:
        files.append(adj)
    return files
