"""Where an episode starts: the ``"start"`` reset option, the curriculum, the start noise.

Every adapter resets through :func:`draw_start` (the vector env per sub-env, its noise rounds
batched by :func:`gcm_env.task.sample_starts`), so a sub-env starts where a single env would.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from difflib import get_close_matches
from typing import Any

import numpy as np

from gcm_env.envs.curriculum import StartCurriculum
from gcm_env.task import sample_start
from gcm_env.world import World

__all__ = ["check_reset_options", "check_start", "draw_start", "pop_start_option"]


def check_reset_options(
    options: Any, known: tuple[str, ...], warn: Callable[[str], Any] | None = None
) -> dict[str, Any]:
    """``options`` as a dict; ``TypeError`` unless a mapping or None, ``ValueError`` naming an
    unknown key (a typo such as ``strat`` would otherwise be a silent default reset).

    With ``warn`` (the PettingZoo adapter: PettingZoo's own API test resets with foreign
    options), an unknown key that is no near miss of a known one is only warned about.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"reset options must be a dict or None, got {type(options).__name__}")
    unknown = sorted((k for k in options if k not in known), key=repr)
    if not unknown:
        return dict(options)
    typos = [k for k in unknown if not isinstance(k, str) or get_close_matches(k, known, 1, 0.6)]
    if warn is None or typos:
        raise ValueError(f"unknown reset options {typos or unknown}; known: {list(known)}")
    warn(f"ignoring unknown reset options {unknown}; known: {list(known)}")
    return {k: v for k, v in options.items() if k in known}


def pop_start_option(
    options: Mapping[str, Any] | None, warn: Callable[[str], Any], *, strict: bool = True
) -> Any:
    """The ``"start"`` reset option (None if absent); a non-mapping or an unknown key is refused
    (:func:`check_reset_options`; ``strict=False``: only a near miss, others go to ``warn``)."""
    return check_reset_options(options, ("start",), None if strict else warn).get("start")


def check_start(start: Any, world: World) -> np.ndarray:
    """The ``"start"`` reset option as an (N, 4) float64 array, or ``ValueError`` naming the
    requirement it breaks (shape, finiteness, bounds, obstacle, robot pair or lambda2)."""
    n = world.scenario.n_robots
    try:
        q0 = np.array(start, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"reset option 'start': not a numeric (N, 4) array ({e})") from None
    if q0.shape != (n, 4):
        raise ValueError(f"reset option 'start' has shape {q0.shape}, expected {(n, 4)}")
    why = world.explain_invalid(q0)
    if why is not None:
        raise ValueError(f"reset option 'start' is not a valid configuration: {why}")
    return q0


def draw_start(
    world: World,
    rng: np.random.Generator,
    *,
    start_noise: float = 0.0,
    start: Any = None,
    curriculum: StartCurriculum | None = None,
    planar: bool = False,
    goal_tolerance: float | None = None,
) -> np.ndarray:
    """One fleet's start (N, 4): the ``start`` option (checked), else a curriculum draw (none
    that already reaches the goal within ``goal_tolerance``, the task's), else the scenario's
    start; then the admissible noise."""
    if start is not None:
        q0 = check_start(start, world)
    elif curriculum is not None:
        q0 = curriculum.draw(world.scenario, rng, world.is_admissible, goal_tolerance)
    else:
        q0 = world.scenario.start
    return sample_start(q0, start_noise, rng, world.is_admissible, planar=planar)
