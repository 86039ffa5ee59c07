"""The adapters' renderer, made on the first ``render()`` (matplotlib loads only then)."""

from __future__ import annotations

from gcm_env.scenario import Scenario

__all__ = ["make_renderer"]


def make_renderer(
    scenario: Scenario, render_size: tuple[int, int], render_mode: str, render_fps: float
):
    """A :class:`~gcm_env.render.Renderer` of ``render_size`` (width, height) pixels.

    ``render_fps`` paces the ``"human"`` window; other modes are not paced.
    """
    try:
        from gcm_env.render import Renderer
    except ImportError as e:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("rendering needs matplotlib: pip install matplotlib") from e
    fps = render_fps if render_mode == "human" else 0.0
    return Renderer(scenario, width=render_size[0], height=render_size[1], fps=fps)
