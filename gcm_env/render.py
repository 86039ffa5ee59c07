"""Drawing a fleet in its scenario: top-down (and side) views as RGB frames or a window.

:class:`Renderer` draws with matplotlib's Agg canvas, off-screen and without pyplot. The static
part (bounds, obstacles shaded by their top height, goal markers) is drawn once per scenario
and kept as a bitmap; each frame restores it and draws only the robots, their headings, the
links (coloured and sized by weight) and the text, so a 640 x 480 frame costs a few
milliseconds and ``gymnasium.wrappers.RecordVideo`` can record every step.

``mode="human"`` shows the frame in a window: with pygame when it is installed (as Gymnasium's
classic-control envs do), otherwise in a matplotlib pyplot window. On a machine without a
display it warns once and shows nothing (``rgb_array`` still works).
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection, PatchCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

if TYPE_CHECKING:
    from gcm_env.scenario import Scenario

__all__ = ["MAX_RENDER_SIDE", "MIN_RENDER_SIDE", "Renderer", "check_render_size"]

MIN_RENDER_SIDE = 64  # pixels
MAX_RENDER_SIDE = 4096  # pixels: a 4096 x 4096 RGB frame is 48 MiB (matplotlib draws RGBA)


def check_render_size(width: Any, height: Any) -> tuple[int, int]:
    """``(width, height)`` as integers, or ``ValueError`` in one line unless each is an integer
    from :data:`MIN_RENDER_SIDE` to :data:`MAX_RENDER_SIDE` pixels."""
    out = []
    for v in (width, height):
        if isinstance(v, bool) or not isinstance(v, int | np.integer | float | np.floating):
            raise ValueError(f"render size must be integers, got {width!r} x {height!r}")
        if not (math.isfinite(v) and float(v).is_integer()):
            raise ValueError(f"render size must be integers, got {width!r} x {height!r}")
        out.append(int(v))
    if not all(MIN_RENDER_SIDE <= v <= MAX_RENDER_SIDE for v in out):
        raise ValueError(
            f"render size must be {MIN_RENDER_SIDE} to {MAX_RENDER_SIDE} pixels a side, "
            f"got {out[0]} x {out[1]}"
        )
    return out[0], out[1]


Mode = Literal["rgb_array", "human"]
Views = Literal["auto", "top", "top+side"]
HumanBackend = Literal["auto", "pygame", "matplotlib"]

_ROBOT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                  "#7f7f7f", "#bcbd22", "#17becf")  # fmt: skip
_LINK_CMAP = "viridis"
_MIN_LINK = 1e-3  # links lighter than this weight are not drawn


def _box_corners(center: np.ndarray, size: np.ndarray, yaw: float) -> np.ndarray:
    """Footprint corners of a yawed box, (4, 2) m, counter-clockwise."""
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + center[:2]


def _obstacle_patches(ob: Any, view: str) -> tuple[Any, float]:
    """A patch for one obstacle in the ``top`` (x-y) or ``side`` (x-z) view, and its top z."""
    kind = type(ob).__name__
    c = np.asarray(ob.center, dtype=float)
    if kind == "Box":
        size = np.asarray(ob.size, dtype=float)
        corners = _box_corners(c, size, float(ob.yaw))
        top = c[2] + size[2] / 2
        if view == "top":
            return Polygon(corners, closed=True), top
        x0, x1 = corners[:, 0].min(), corners[:, 0].max()
        return Rectangle((x0, c[2] - size[2] / 2), x1 - x0, size[2]), top
    if kind == "Cylinder":
        top = c[2] + ob.height / 2
        if view == "top":
            return Circle((c[0], c[1]), ob.radius), top
        return Rectangle((c[0] - ob.radius, c[2] - ob.height / 2), 2 * ob.radius, ob.height), top
    if kind == "Sphere":
        top = c[2] + ob.radius
        xy = (c[0], c[1]) if view == "top" else (c[0], c[2])
        return Circle(xy, ob.radius), top
    raise TypeError(f"unknown obstacle type {kind!r}: expected Box, Cylinder or Sphere")


def _no_display() -> bool:
    """True on a Linux / BSD machine with no X11 or Wayland display and no SDL driver chosen."""
    if sys.platform.startswith(("win", "darwin")):
        return False
    return not any(os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"))


def _lambda2(adjacency: np.ndarray) -> float:
    """Second smallest Laplacian eigenvalue of a symmetric weighted adjacency (N, N)."""
    lap = np.diag(adjacency.sum(axis=1)) - adjacency
    ev = np.linalg.eigvalsh(lap)
    return float(ev[1]) if ev.size > 1 else 0.0


class Renderer:
    """Top-down (and side) views of a fleet in a scenario.

    Args:
        scenario: the scenario to draw (bounds, obstacles, goal, n_robots).
        width: frame width, pixels.
        height: frame height, pixels.
        views: ``"top"`` (x-y), ``"top+side"`` (x-y above x-z) or ``"auto"``: top only for a
            planar scenario, both otherwise.
        robot_radius: drawn radius of each robot, m.
        human_backend: window for ``mode="human"``: ``"pygame"``, ``"matplotlib"`` or
            ``"auto"`` (pygame if installed, else matplotlib).
        fps: frames per second a ``human`` window paces itself to (0: no pacing).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        width: int = 640,
        height: int = 480,
        views: Views = "auto",
        robot_radius: float = 0.2,
        human_backend: HumanBackend = "auto",
        fps: float = 0.0,
    ) -> None:
        width, height = check_render_size(width, height)
        if views not in ("auto", "top", "top+side"):
            raise ValueError(f"views must be 'auto', 'top' or 'top+side', got {views!r}")
        if human_backend not in ("auto", "pygame", "matplotlib"):
            raise ValueError(
                f"human_backend must be 'auto', 'pygame' or 'matplotlib', got {human_backend!r}"
            )
        if not robot_radius > 0:
            raise ValueError(f"robot_radius must be > 0, got {robot_radius!r}")
        self.width, self.height = int(width), int(height)
        self.views = views
        self.robot_radius = float(robot_radius)
        self.human_backend = human_backend
        self.fps = float(fps)
        self._window: Any = None  # pygame surface or pyplot figure
        self._window_kind: str | None = None
        self._clock: Any = None
        self.set_scenario(scenario)

    # ------------------------------------------------------------------ static layer

    def set_scenario(self, scenario: Scenario) -> None:
        """Draw the static layer for ``scenario`` (call after the scenario changes)."""
        self.scenario = scenario
        views = self.views
        if views == "auto":
            views = "top" if getattr(scenario, "planar", None) is not None else "top+side"
        names = ["top"] if views == "top" else ["top", "side"]
        lo, hi = np.asarray(scenario.bounds.lo, float), np.asarray(scenario.bounds.hi, float)
        ext = hi - lo
        dpi = 100.0
        fig = Figure(figsize=(self.width / dpi, self.height / dpi), dpi=dpi)
        canvas = FigureCanvasAgg(fig)
        ratios = [ext[1], max(ext[2], 0.25 * ext[1])] if len(names) == 2 else [1.0]
        grid = fig.add_gridspec(len(names), 1, height_ratios=ratios, left=0.07, right=0.98,
                                bottom=0.07, top=0.92, hspace=0.25)  # fmt: skip
        self._axes: dict[str, Any] = {}
        z_lo, z_span = lo[2], max(ext[2], 1e-9)
        tops = [_obstacle_patches(ob, "top")[1] for ob in scenario.obstacles]
        order = sorted(range(len(tops)), key=tops.__getitem__)  # low obstacles first
        m = 0.05 * max(ext[0], ext[1])
        for row, name in enumerate(names):
            ax = fig.add_subplot(grid[row])
            j = 1 if name == "top" else 2
            ax.set_xlim(lo[0] - m, hi[0] + m)
            ax.set_ylim(lo[j] - m, hi[j] + m)
            ax.set_aspect("equal", adjustable="box")
            ax.tick_params(labelsize=7, length=2, pad=1)
            ax.set_ylabel("y (m)" if name == "top" else "z (m)", fontsize=7, labelpad=1)
            ax.add_patch(Rectangle((lo[0], lo[j]), ext[0], ext[j], fill=False, ec="0.2", lw=1.0))
            patches, shades = [], []
            for k in order:
                patch, top = _obstacle_patches(scenario.obstacles[k], name)
                patches.append(patch)
                shades.append(0.78 - 0.4 * float(np.clip((top - z_lo) / z_span, 0, 1)))
            if patches:
                ax.add_collection(PatchCollection(patches, facecolors=[(s, s, s) for s in shades],
                                                  edgecolors="0.25", linewidths=0.5))  # fmt: skip
            goal = np.asarray(scenario.goal, float)
            colours = [_ROBOT_COLOURS[i % len(_ROBOT_COLOURS)] for i in range(len(goal))]
            ax.scatter(goal[:, 0], goal[:, j], s=40, marker="x", c=colours, linewidths=1.2,
                       zorder=2)  # fmt: skip
            self._axes[name] = ax
        self._axes[names[-1]].set_xlabel("x (m)", fontsize=7, labelpad=1)
        self._title = fig.text(0.07, 0.955, "", fontsize=9, va="center", ha="left")
        self._info = fig.text(0.98, 0.955, "", fontsize=9, va="center", ha="right")
        self._fig, self._canvas = fig, canvas
        canvas.draw()
        self._background = canvas.copy_from_bbox(fig.bbox)
        self._make_dynamic_artists()

    def _make_dynamic_artists(self) -> None:
        n = int(self.scenario.n_robots)
        colours = [_ROBOT_COLOURS[i % len(_ROBOT_COLOURS)] for i in range(n)]
        self._norm = Normalize(0.0, 1.0, clip=True)
        self._dyn: dict[str, dict[str, Any]] = {}
        d = 2 * self.robot_radius
        for name, ax in self._axes.items():
            links = LineCollection([], cmap=_LINK_CMAP, norm=self._norm, zorder=3)
            robots = EllipseCollection(
                np.full(n, d), np.full(n, d), np.zeros(n), units="xy", offsets=np.zeros((n, 2)),
                offset_transform=ax.transData, facecolors=colours, edgecolors="k",
                linewidths=0.6, zorder=4)  # fmt: skip
            heading = LineCollection([], colors="k", linewidths=1.0, zorder=5)
            for art in (links, robots, heading):
                ax.add_artist(art)
                art.set_animated(True)
            self._dyn[name] = {"links": links, "robots": robots, "heading": heading}
        self._title.set_animated(True)
        self._info.set_animated(True)

    # ------------------------------------------------------------------ frames

    def render(
        self,
        q: np.ndarray,
        adjacency: np.ndarray | None = None,
        *,
        mode: Mode = "rgb_array",
        title: str | None = None,
    ) -> np.ndarray | None:
        """Draw one frame.

        Args:
            q: fleet configuration ``(N, 4)``: x, y, z (m), yaw (rad); ``(N, 3)`` is accepted.
            adjacency: weighted adjacency ``(N, N)`` (links drawn for weights above 1e-3,
                coloured on viridis over [0, 1]; ``lambda2`` of its Laplacian is printed), or
                ``None`` for no links.
            mode: ``"rgb_array"`` returns the frame; ``"human"`` shows it in a window.
            title: text at the top left (e.g. scenario name and step).

        Returns:
            ``(height, width, 3)`` uint8 for ``rgb_array``; ``None`` for ``human``.

        Raises:
            ValueError: a bad shape or mode.
        """
        if mode not in ("rgb_array", "human"):
            raise ValueError(f"mode must be 'rgb_array' or 'human', got {mode!r}")
        frame = self._draw(q, adjacency, title)
        if mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def _draw(self, q: np.ndarray, adjacency: np.ndarray | None, title: str | None) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        n = int(self.scenario.n_robots)
        if q.ndim != 2 or q.shape[0] != n or q.shape[1] not in (3, 4):
            raise ValueError(f"q has shape {q.shape}, expected ({n}, 4) or ({n}, 3)")
        yaw = q[:, 3] if q.shape[1] == 4 else np.zeros(n)
        if adjacency is not None:
            adjacency = np.asarray(adjacency, dtype=float)
            if adjacency.shape != (n, n):
                raise ValueError(f"adjacency has shape {adjacency.shape}, expected ({n}, {n})")
        canvas = self._canvas
        canvas.restore_region(self._background)
        iu, ju = np.triu_indices(n, 1)
        if adjacency is not None:
            w = np.nan_to_num(adjacency[iu, ju])
            keep = w > _MIN_LINK
            iu, ju, w = iu[keep], ju[keep], w[keep]
        else:
            iu, ju, w = iu[:0], ju[:0], np.zeros(0)
        tip = 2.2 * self.robot_radius
        for name, ax in self._axes.items():
            j = 1 if name == "top" else 2
            xy = q[:, [0, j]]
            art = self._dyn[name]
            art["links"].set_segments(np.stack([xy[iu], xy[ju]], axis=1))
            art["links"].set_array(w)
            art["links"].set_linewidths(0.5 + 2.5 * np.clip(w, 0, 1))
            art["robots"].set_offsets(xy)
            if name == "top":
                ends = xy + tip * np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
                art["heading"].set_segments(np.stack([xy, ends], axis=1))
            for a in art.values():
                ax.draw_artist(a)
        self._title.set_text(title or getattr(self.scenario, "name", ""))
        self._info.set_text(
            "" if adjacency is None else f"$\\lambda_2$ = {_lambda2(adjacency):.3f}"
        )
        self._fig.draw_artist(self._title)
        self._fig.draw_artist(self._info)
        buf = np.asarray(canvas.buffer_rgba())
        return np.ascontiguousarray(buf[: self.height, : self.width, :3])

    # ------------------------------------------------------------------ window

    def _show(self, frame: np.ndarray) -> None:
        if self._window_kind is None:
            self._open_window()
        if self._window_kind == "none":
            return
        if self._window_kind == "pygame":
            import pygame

            pygame.event.pump()
            surf = pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
            self._window.blit(surf, (0, 0))
            pygame.display.flip()
            if self.fps > 0:
                self._clock.tick(self.fps)
        else:
            import matplotlib.pyplot as plt

            self._image.set_data(frame)
            self._window.canvas.draw_idle()
            plt.pause(1.0 / self.fps if self.fps > 0 else 1e-3)

    def _open_window(self) -> None:
        kind = self.human_backend
        if _no_display():
            warnings.warn(
                "human rendering: no display (DISPLAY, WAYLAND_DISPLAY and SDL_VIDEODRIVER are "
                "unset), so frames are drawn but not shown; use render_mode='rgb_array' "
                "(or SDL_VIDEODRIVER=dummy with pygame)",
                RuntimeWarning,
                stacklevel=4,
            )
            self._window_kind = "none"
            return
        if kind in ("auto", "pygame"):
            try:
                import pygame
            except ImportError as e:
                if kind == "pygame":
                    raise ImportError(
                        "human rendering with human_backend='pygame' needs pygame: "
                        "pip install pygame"
                    ) from e
            else:
                pygame.init()
                pygame.display.init()
                self._window = pygame.display.set_mode((self.width, self.height))
                pygame.display.set_caption(f"gcm_env: {self.scenario.name}")
                self._clock = pygame.time.Clock()
                self._window_kind = "pygame"
                return
        import matplotlib
        import matplotlib.pyplot as plt

        if matplotlib.get_backend().lower() in ("agg", "pdf", "svg", "ps", "cairo", "template"):
            warnings.warn(
                f"human rendering: matplotlib's backend {matplotlib.get_backend()!r} cannot "
                "open a window (no display?); install pygame (pip install pygame) or use an "
                "interactive backend such as TkAgg or QtAgg (pip install pyqt6)",
                RuntimeWarning,
                stacklevel=4,
            )
        plt.ion()
        fig = plt.figure(figsize=(self.width / 100, self.height / 100), dpi=100)
        ax = fig.add_axes((0, 0, 1, 1))
        ax.set_axis_off()
        self._image = ax.imshow(np.zeros((self.height, self.width, 3), np.uint8))
        self._window = fig
        self._window_kind = "matplotlib"

    def close(self) -> None:
        """Close the human window, if any (frames can still be drawn afterwards)."""
        if self._window_kind == "pygame":
            import pygame

            pygame.display.quit()
            pygame.quit()
        elif self._window_kind == "matplotlib":
            import matplotlib.pyplot as plt

            plt.close(self._window)
        self._window = None
        self._window_kind = None
