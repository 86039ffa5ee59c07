"""3D matplotlib drawing of scenarios and fleets, shared by ``gcm show`` and the planner's plots.

The functions draw onto an existing :class:`mpl_toolkits.mplot3d.axes3d.Axes3D`; they never
create figures or pick a backend, except :func:`scenario_figure` (a ready-made picture) and
:func:`save_figure` (atomic write). Obstacles are drawn as semi-transparent solids (boxes with
yaw, vertical cylinders, spheres); a fleet as coloured markers, and each link ``i-j`` with
``A_ij > 0`` as a segment whose width, opacity and colour follow the weight, with a text label.

Example::

    import matplotlib
    matplotlib.use("Agg")
    from gcm_env.plotting import scenario_figure, save_figure
    fig = scenario_figure(scenario, q, adjacency=A, title="lambda2 = 2.0")
    save_figure(fig, "out/academic.png")
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gcm_env.atomic import atomic_output
from gcm_env.scenario import Bounds, Box, Cylinder, Obstacle, Scenario, Sphere

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.axes3d import Axes3D

#: Face colours by obstacle role (see :func:`obstacle_colour`).
COLOURS = {
    "box": "#7f8c9a",  # walls, plateaus, box rocks
    "leaf": "#3c9a3c",  # thin boxes high up: canopy leaves
    "cylinder": "#8b5a2b",  # tree trunks, pillars
    "crown": "#4caf50",  # spheres high up: tree crowns
    "sphere": "#9e9e9e",  # spheres near the ground: rocks
}
#: Colours of robots, cycled by index.
ROBOT_COLOURS = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#9467bd",
    "#ff7f0e",
    "#17becf",
    "#e377c2",
    "#8c564b",
)
LINK_CMAP = "viridis"


def obstacle_colour(obstacle: Obstacle) -> str:
    """A face colour for ``obstacle`` by its likely role (a display heuristic only).

    Thin boxes (height under a tenth of their width) whose bottom is above 1.5 m are leaves;
    spheres whose centre is above 2.5 m are tree crowns; other spheres are rocks.
    """
    if isinstance(obstacle, Box):
        sx, sy, sz = (float(v) for v in obstacle.size)
        bottom = float(obstacle.center[2]) - sz / 2
        if sz <= 0.1 * min(sx, sy) and bottom > 1.5:
            return COLOURS["leaf"]
        return COLOURS["box"]
    if isinstance(obstacle, Cylinder):
        return COLOURS["cylinder"]
    return COLOURS["crown"] if float(obstacle.center[2]) > 2.5 else COLOURS["sphere"]


# ----------------------------------------------------------------------------- solids


def box_faces(box: Box) -> np.ndarray:
    """The six faces of ``box`` (yaw about z applied) as an array (6, 4, 3), metres."""
    h = np.asarray(box.size, dtype=float) / 2
    signs = np.array([[sx, sy, sz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)], float)
    local = signs * h  # (8, 3), corner k has bits (x, y, z) = (k & 1, k & 2, k & 4)
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    corners = local @ rot.T + np.asarray(box.center, dtype=float)
    quads = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return corners[np.array(quads)]


def cylinder_faces(cyl: Cylinder, n: int = 24) -> list[np.ndarray]:
    """Side quads and the two caps of a vertical cylinder, polygons of shape (k, 3)."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    cx, cy, cz = (float(v) for v in cyl.center)
    x = cx + cyl.radius * np.cos(t)
    y = cy + cyl.radius * np.sin(t)
    z0, z1 = cz - cyl.height / 2, cz + cyl.height / 2
    faces = []
    for k in range(n):
        m = (k + 1) % n
        faces.append(
            np.array([[x[k], y[k], z0], [x[m], y[m], z0], [x[m], y[m], z1], [x[k], y[k], z1]])
        )
    faces.append(np.column_stack([x, y, np.full(n, z0)]))
    faces.append(np.column_stack([x, y, np.full(n, z1)]))
    return faces


def sphere_faces(sph: Sphere, n_lon: int = 16, n_lat: int = 10) -> list[np.ndarray]:
    """Quads (4, 3) tiling a sphere by longitude and latitude."""
    lon = np.linspace(0.0, 2 * np.pi, n_lon + 1)
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)
    c = np.asarray(sph.center, dtype=float)

    def pt(a: float, b: float) -> np.ndarray:
        return c + sph.radius * np.array([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)])

    faces = []
    for i in range(n_lon):
        for j in range(n_lat):
            faces.append(
                np.array(
                    [
                        pt(lon[i], lat[j]),
                        pt(lon[i + 1], lat[j]),
                        pt(lon[i + 1], lat[j + 1]),
                        pt(lon[i], lat[j + 1]),
                    ]
                )
            )
    return faces


def obstacle_faces(obstacle: Obstacle) -> list[np.ndarray]:
    """Polygons (each (k, 3), metres) that draw ``obstacle`` as a solid."""
    if isinstance(obstacle, Box):
        return list(box_faces(obstacle))
    if isinstance(obstacle, Cylinder):
        return cylinder_faces(obstacle)
    if isinstance(obstacle, Sphere):
        return sphere_faces(obstacle)
    raise TypeError(f"cannot draw obstacle of type {type(obstacle).__name__}")


def draw_obstacles(
    ax: Axes3D,
    scenario: Scenario | Sequence[Obstacle],
    *,
    alpha: float = 0.25,
    colour: str | None = None,
    clip: Bounds | None = None,
) -> list[Any]:
    """Draw every obstacle of ``scenario`` as a semi-transparent solid.

    Args:
        ax: a 3D axes.
        scenario: a scenario (its obstacles and bounds) or a plain sequence of obstacles.
        alpha: face opacity in [0, 1]; edges are drawn slightly more opaque.
        colour: one face colour for all; default :func:`obstacle_colour` per obstacle.
        clip: clip polygons to these bounds (default: the scenario's bounds) so solids that
            reach past the workspace do not stretch the picture.

    Returns:
        The added ``Poly3DCollection`` objects, one per obstacle.
    """
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if isinstance(scenario, Scenario):
        obstacles: Sequence[Obstacle] = scenario.obstacles
        clip = scenario.bounds if clip is None else clip
    else:
        obstacles = scenario
    added = []
    for o in obstacles:
        faces = obstacle_faces(o)
        if clip is not None:
            faces = [np.clip(f, clip.lo, clip.hi) for f in faces]
        fc = colour or obstacle_colour(o)
        coll = Poly3DCollection(faces, facecolors=fc, linewidths=0.3, alpha=alpha)
        # Spheres and cylinder sides are tiled: draw no tile edges, only box edges.
        if isinstance(o, Box):
            coll.set_edgecolor((0.2, 0.2, 0.2, min(1.0, alpha + 0.15)))
        else:
            coll.set_edgecolor((0.0, 0.0, 0.0, 0.0))
        # matplotlib pads ragged faces (a cylinder's quads and 24-gon caps) with np.empty and
        # its autolim scans the padding too, so garbage (even NaN) could set the limits: scale
        # to the real vertices instead.
        had_data = ax.has_data()
        ax.add_collection3d(coll, autolim=False)
        v = np.concatenate(faces)
        ax.auto_scale_xyz(v[:, 0], v[:, 1], v[:, 2], had_data=had_data)
        added.append(coll)
    return added


def draw_bounds(ax: Axes3D, bounds: Bounds, *, colour: str = "0.6", lw: float = 0.6) -> None:
    """Draw the 12 edges of the workspace box as thin dashed lines."""
    lo, hi = np.asarray(bounds.lo, float), np.asarray(bounds.hi, float)
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    for a in range(8):
        for b in range(a + 1, 8):
            if np.count_nonzero(corners[a] != corners[b]) == 1:
                seg = corners[[a, b]]
                ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=colour, lw=lw, ls="--")


def set_equal_aspect(ax: Axes3D, bounds: Bounds) -> None:
    """Limit the axes to ``bounds`` with equal scale on x, y and z (metres)."""
    lo, hi = np.asarray(bounds.lo, float), np.asarray(bounds.hi, float)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ext = hi - lo
    # flat workspaces (academic: 12 x 5 x 2) leave empty margins: zoom in a little
    flatness = float(ext[:2].max() / max(ext[2], 1e-9))
    ax.set_box_aspect(tuple(ext), zoom=1.25 if flatness > 3 else 1.0)
    from matplotlib.ticker import MaxNLocator

    ax.zaxis.set_major_locator(MaxNLocator(nbins=4))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


# ----------------------------------------------------------------------------- fleet


def draw_fleet(
    ax: Axes3D,
    q: np.ndarray,
    adjacency: np.ndarray | None = None,
    *,
    labels: bool = True,
    link_labels: bool = True,
    min_weight: float = 1e-3,
    marker: str = "o",
    size: float = 60.0,
    alpha: float = 1.0,
    drop_lines: bool = True,
    ground: float | None = None,
) -> dict[str, Any]:
    """Draw a fleet configuration and, optionally, its weighted links.

    Args:
        ax: a 3D axes.
        q: fleet configuration (N, 3) or (N, 4) (x, y, z in m; yaw ignored).
        adjacency: (N, N) weights ``A_ij`` in [0, 1]; a link ``i-j`` is drawn when
            ``A_ij > min_weight``, its width, opacity and colour (``LINK_CMAP``) growing with
            the weight, and labelled with the weight at its midpoint when ``link_labels``.
        labels: write each robot's index next to it.
        link_labels: write ``A_ij`` (two decimals) at the middle of each link.
        min_weight: links with a smaller weight are not drawn.
        marker, size, alpha: matplotlib scatter style of the robots.
        drop_lines: draw a thin vertical line from each robot down to ``ground``.
        ground: height (m) of the drop lines' foot; default the axes' lower z limit.

    Returns:
        ``{"robots": PathCollection, "links": [Line3D, ...]}``.
    """
    import matplotlib as mpl

    p = np.asarray(q, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (3, 4):
        raise ValueError(f"q must have shape (N, 3) or (N, 4), got {p.shape}")
    p = p[:, :3]
    n = len(p)
    links = []
    if adjacency is not None:
        a = np.asarray(adjacency, dtype=float)
        if a.shape != (n, n):
            raise ValueError(f"adjacency must have shape ({n}, {n}), got {a.shape}")
        cmap = mpl.colormaps[LINK_CMAP]
        for i in range(n):
            for j in range(i + 1, n):
                w = float(a[i, j])
                if not np.isfinite(w) or w <= min_weight:
                    continue
                wc = min(max(w, 0.0), 1.0)
                seg = p[[i, j]]
                (line,) = ax.plot(
                    seg[:, 0],
                    seg[:, 1],
                    seg[:, 2],
                    color=cmap(0.15 + 0.8 * wc),
                    lw=0.8 + 3.2 * wc,
                    alpha=(0.35 + 0.65 * wc) * alpha,
                    solid_capstyle="round",
                )
                links.append(line)
                if link_labels:
                    mid = seg.mean(axis=0)
                    ax.text(
                        mid[0],
                        mid[1],
                        mid[2],
                        f"{w:.2f}",
                        fontsize=7,
                        color="0.15",
                        ha="center",
                        va="center",
                        alpha=alpha,
                    )
    if drop_lines:
        z0 = ax.get_zlim()[0] if ground is None else ground
        for pi in p:
            ax.plot(
                [pi[0], pi[0]],
                [pi[1], pi[1]],
                [z0, pi[2]],
                color="0.5",
                lw=0.5,
                ls=":",
                alpha=0.7 * alpha,
            )
    colours = [ROBOT_COLOURS[i % len(ROBOT_COLOURS)] for i in range(n)]
    robots = ax.scatter(
        p[:, 0],
        p[:, 1],
        p[:, 2],
        c=colours,
        s=size,
        marker=marker,
        edgecolors="k",
        linewidths=0.6,
        alpha=alpha,
        depthshade=False,
    )
    if labels:
        for i, pi in enumerate(p):
            ax.text(
                pi[0],
                pi[1],
                pi[2] + 0.15,
                str(i),
                fontsize=8,
                fontweight="bold",
                color=colours[i],
                alpha=alpha,
            )
    return {"robots": robots, "links": links}


def draw_path(ax: Axes3D, path: np.ndarray, *, robot: int | None = None, **style: Any) -> None:
    """Draw the trace of each robot (or one ``robot``) along a path (M, N, 3|4)."""
    p = np.asarray(path, dtype=float)
    if p.ndim != 3 or p.shape[2] not in (3, 4):
        raise ValueError(f"path must have shape (M, N, 3) or (M, N, 4), got {p.shape}")
    robots = range(p.shape[1]) if robot is None else [robot]
    for i in robots:
        kw = {"color": ROBOT_COLOURS[i % len(ROBOT_COLOURS)], "lw": 1.2} | style
        ax.plot(p[:, i, 0], p[:, i, 1], p[:, i, 2], **kw)


# ----------------------------------------------------------------------------- figures


def scenario_figure(
    scenario: Scenario,
    q: np.ndarray | None = None,
    adjacency: np.ndarray | None = None,
    *,
    title: str | None = None,
    show_goal: bool = True,
    show_start: bool = False,
    figsize: tuple[float, float] | None = None,
    elev: float = 35.0,
    azim: float = -70.0,
    weight_table: bool = True,
    min_weight: float = 1e-3,
) -> Figure:
    """A complete picture: obstacles, bounds, a configuration with links, start/goal markers.

    Args:
        scenario: what to draw.
        q: the configuration (N, 3|4) drawn with its links; default ``scenario.start``.
        adjacency: (N, N) weights of ``q``'s links (none drawn when ``None``).
        title: figure title.
        show_goal: draw the goal formation as faint squares (no links).
        show_start: draw the start formation as faint triangles (when ``q`` is not the start).
        figsize: inches; default scaled to the workspace's aspect.
        elev, azim: the 3D view angles in degrees.
        weight_table: list every link ``i-j: A_ij`` beside the plot (fleets of up to 12).
        min_weight: links with a smaller weight are neither drawn nor listed.
    """
    from matplotlib.figure import Figure

    ext = np.asarray(scenario.bounds.hi - scenario.bounds.lo, dtype=float)
    if figsize is None:
        figsize = (11.0, 7.0) if ext[0] >= 1.8 * ext[1] else (9.0, 8.0)
    fig = Figure(figsize=figsize, dpi=110)
    ax = fig.add_subplot(projection="3d")
    set_equal_aspect(ax, scenario.bounds)
    ax.view_init(elev=elev, azim=azim)
    draw_bounds(ax, scenario.bounds)
    draw_obstacles(ax, scenario)
    z0 = float(scenario.bounds.lo[2])
    if show_start:
        draw_fleet(
            ax, scenario.start, labels=False, marker="^", size=30, alpha=0.45, drop_lines=False
        )
    if show_goal:
        draw_fleet(
            ax, scenario.goal, labels=False, marker="s", size=30, alpha=0.45, drop_lines=False
        )
    draw_fleet(ax, scenario.start if q is None else q, adjacency, ground=z0, min_weight=min_weight)
    if adjacency is not None:
        import matplotlib as mpl
        from matplotlib.cm import ScalarMappable

        sm = ScalarMappable(
            norm=mpl.colors.Normalize(0.0, 1.0),
            cmap=mpl.colors.ListedColormap(mpl.colormaps[LINK_CMAP](np.linspace(0.15, 0.95, 256))),
        )
        cax = fig.add_axes((0.70, 0.9, 0.25, 0.015))
        fig.colorbar(sm, cax=cax, orientation="horizontal", label="link weight $A_{ij}$")
        n = adjacency.shape[0]
        if weight_table and n <= 12:
            pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
            rows = [
                f"{i}-{j}: {adjacency[i, j]:.2f}" for i, j in pairs if adjacency[i, j] > min_weight
            ]
            if len(rows) < len(pairs):
                rows.append(f"({len(pairs) - len(rows)} pairs: 0)")
            fig.text(
                0.01,
                0.97,
                "links $A_{ij}$\n" + "\n".join(rows),
                va="top",
                ha="left",
                family="monospace",
                fontsize=7 if len(rows) > 15 else 8,
                bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9},
            )
    if title:
        ax.set_title(title)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.05, top=0.95)
    return fig


def save_figure(fig: Figure, path: str | os.PathLike, **savefig_kw: Any) -> Path:
    """Save ``fig`` to ``path`` atomically (temporary file in the same folder, then rename).

    The format follows the suffix of ``path`` (png, pdf, svg ...). Returns the path written.
    """
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format=fmt, **({"bbox_inches": "tight"} | savefig_kw))
    return path
