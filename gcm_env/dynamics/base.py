"""The dynamics contract every fleet model implements.

A dynamics model owns the state of one fleet of ``n_robots`` robots and advances it by a fixed
time step ``dt`` given normalised commands in ``[-1, 1]``. It knows nothing of rewards or RL,
nor of the GCM model: the world (:mod:`gcm_env.world`) checks the model's requirements, the task
(:mod:`gcm_env.task`) scores. Obstacles enter only as a model's physics needs them (the planar
pymunk model collides its discs with the obstacles' footprints; the kinematic one ignores them).

Conventions (see ``docs/architecture.md``): metres, seconds, radians; a fleet configuration
``q`` is a float64 array ``(n_robots, 4)`` holding ``x, y, z, yaw``.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Dynamics", "check_action"]


@runtime_checkable
class Dynamics(Protocol):
    """A fleet's motion model.

    Attributes:
        n_robots: number of robots N.
        dt: integration time step, s.
        action_dim: command components per robot (the action of one step is
            ``(n_robots, action_dim)``, each entry in ``[-1, 1]``).
    """

    n_robots: int
    dt: float
    action_dim: int

    def reset(self, q0: np.ndarray) -> None:
        """Place the fleet at ``q0`` (``(n_robots, 4)``: x, y, z in m, yaw in rad), at rest."""
        ...

    def step(self, action: np.ndarray) -> None:
        """Advance the fleet by ``dt`` under ``action`` (``(n_robots, action_dim)`` in [-1, 1]).

        Implementations clip to [-1, 1] and raise ``ValueError`` on a wrong shape or a
        non-finite entry (see :func:`check_action`).
        """
        ...

    @property
    def q(self) -> np.ndarray:
        """Current configuration, ``(n_robots, 4)``: x, y, z (m), yaw (rad, in [-pi, pi))."""
        ...

    @property
    def velocity(self) -> np.ndarray:
        """Current linear velocity, ``(n_robots, 3)``, m/s."""
        ...

    @property
    def yaw_rate(self) -> np.ndarray:
        """Current yaw rate, ``(n_robots,)``, rad/s."""
        ...


def real_array(x: object, what: str = "action") -> np.ndarray:
    """``x`` as a float64 array; ``ValueError`` in one line for complex, text or object entries
    (numpy would drop an imaginary part silently, or fail on text in words of its own)."""
    try:
        a = np.asarray(x)
    except (TypeError, ValueError) as e:  # ragged nesting
        raise ValueError(f"{what} is not an array of numbers ({e})") from None
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{what} must hold real numbers, got dtype {a.dtype}")
    return a.astype(np.float64, copy=False)


def check_action(action: object, shape: tuple[int, ...], *, clip: bool = True) -> np.ndarray:
    """Validate a command array and return it as float64, clipped to [-1, 1].

    Args:
        action: the command, array-like of shape ``shape``.
        shape: the expected shape, e.g. ``(n_robots, action_dim)``.
        clip: clip to [-1, 1] (False: the caller clips, e.g. inside a compiled kernel).

    Returns:
        A float64 array of ``shape``, with every entry in [-1, 1] if ``clip``.

    Raises:
        ValueError: the shape differs from ``shape``, an entry is not a real number, or is NaN
            or infinite.
    """
    a = real_array(action)
    if a.shape != shape:
        raise ValueError(f"action has shape {a.shape}, expected {shape}")
    # A sum is finite only if every term is (NaN and inf propagate), so this is exact and fast;
    # the full scan runs only when the sum is not finite (a NaN, an inf or an overflow).
    if not math.isfinite(a.sum()) and not np.isfinite(a).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise ValueError(f"action contains a non-finite value {a[bad]!r} at index {bad}")
    return np.clip(a, -1.0, 1.0) if clip else a
