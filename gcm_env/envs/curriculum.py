"""Start curriculum: episodes start along a reference path, nearer the goal first.

A :class:`StartCurriculum` holds a bank of start configurations taken at even arc-length steps
along a reference path from the scenario's start to its goal (the planner expert's trajectory,
from a ``gcm plan`` file or an array, or by default the straight line between the two
formations), keeping only valid GCM configurations. ``difficulty`` in [0, 1] is the knob a
training script raises: a reset draws uniformly among the bank entries whose path fraction is at
least ``1 - difficulty`` (0: only the entry nearest the goal; 1: anywhere from the start on,
the scenario's start included). Entries that already reach the goal (every robot within the
task's ``goal_tolerance`` of its goal) are left out: an episode started there would end in
success on its first step (the easiest rung would teach nothing and a collector would spend
every step resetting). The draw uses the env's own generator, so it is seeded like the
rest of the reset. The single, PettingZoo and vector envs take it as ``curriculum=`` (the object
or a dict of its arguments) and expose ``set_curriculum_difficulty``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from gcm_env.scenario import Scenario

__all__ = ["StartCurriculum", "resolve_curriculum"]


def _check_difficulty(value: float) -> float:
    v = float(value)
    if not (0.0 <= v <= 1.0):
        raise ValueError(f"curriculum difficulty must be in [0, 1], got {value!r}")
    return v


def _load_reference(reference: str | PathLike | np.ndarray) -> np.ndarray:
    """(M, N, 4) path from an array or a plan file (``gcm plan`` output, key ``waypoints``)."""
    if isinstance(reference, str | PathLike):
        path = Path(reference)
        try:
            data = json.loads(path.read_text())
            waypoints = data["waypoints"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ValueError(f"{path}: not a plan file with 'waypoints' ({e})") from None
        reference = waypoints
    try:
        q = np.array(reference, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"curriculum reference: not a numeric path ({e})") from None
    if q.ndim != 3 or q.shape[2] != 4 or q.shape[0] < 2 or not np.isfinite(q).all():
        raise ValueError(
            f"curriculum reference must be a finite (M >= 2, N, 4) path, got shape {q.shape}"
        )
    return q


def _resample(path: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` configurations at even arc length (mean robot displacement) and their
    fractions in [0, 1]; yaw interpolated on the shorter arc."""
    step = np.linalg.norm(np.diff(path[:, :, :3], axis=0), axis=-1).mean(axis=-1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    total = s[-1]
    frac = np.linspace(0.0, 1.0, count)
    if total <= 0:
        return np.repeat(path[:1], count, axis=0), frac
    target = frac * total
    k = np.clip(np.searchsorted(s, target, side="right") - 1, 0, len(s) - 2)
    seg = np.where(step[k] > 0, step[k], 1.0)
    t = np.clip((target - s[k]) / seg, 0.0, 1.0)[:, None, None]
    a, b = path[k], path[k + 1]
    out = a + t * (b - a)
    dyaw = (b[..., 3] - a[..., 3] + np.pi) % (2 * np.pi) - np.pi
    out[..., 3] = (a[..., 3] + t[..., 0] * dyaw + np.pi) % (2 * np.pi) - np.pi
    return out, frac


class StartCurriculum:
    """Starts drawn along a reference path, from near the goal to the scenario's start.

    Args:
        reference: the path, ``(M, N, 4)`` array or a ``gcm plan`` JSON file (its
            ``waypoints``); None: the straight line from the scenario's start to its goal.
        difficulty: in [0, 1] (see the module docstring); change it with
            :meth:`set_difficulty` or the envs' ``set_curriculum_difficulty``.
        n_starts: bank size before the invalid configurations are dropped (>= 2).
    """

    def __init__(
        self,
        reference: str | PathLike | np.ndarray | None = None,
        *,
        difficulty: float = 0.0,
        n_starts: int = 64,
    ) -> None:
        if int(n_starts) < 2:
            raise ValueError(f"curriculum n_starts must be >= 2, got {n_starts!r}")
        self.reference = None if reference is None else _load_reference(reference)
        self.difficulty = _check_difficulty(difficulty)
        self.n_starts = int(n_starts)
        self._banks: dict[tuple, tuple[Scenario, np.ndarray, np.ndarray]] = {}

    def set_difficulty(self, value: float) -> None:
        """Set the knob, in [0, 1]."""
        self.difficulty = _check_difficulty(value)

    def bank(
        self,
        scenario: Scenario,
        admissible: Callable[[np.ndarray], bool],
        goal_tolerance: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The valid starts ``(K, N, 4)`` of ``scenario`` and their path fractions ``(K,)``
        (the goal itself left out, and with ``goal_tolerance`` every entry whose robots are all
        within it of their goals; the scenario's start always in)."""
        key = (id(scenario), goal_tolerance)
        hit = self._banks.get(key)
        if hit is not None and hit[0] is scenario:
            return hit[1], hit[2]
        if self.reference is None:
            path = np.stack([scenario.start, scenario.goal])
        else:
            path = self.reference
            if path.shape[1] != scenario.n_robots:
                raise ValueError(
                    f"curriculum reference has {path.shape[1]} robots, scenario "
                    f"{scenario.name!r} has {scenario.n_robots}"
                )
        q, frac = _resample(path, self.n_starts)
        goal = np.asarray(scenario.goal)

        def at_goal(c: np.ndarray) -> bool:
            gap = np.linalg.norm(c[:, :3] - goal[:, :3], axis=1)
            return goal_tolerance is not None and bool(np.all(gap <= goal_tolerance))

        keep = [i for i in range(len(q) - 1) if not at_goal(q[i]) and admissible(q[i])]
        starts = np.concatenate([np.asarray(scenario.start)[None], q[keep]])
        fracs = np.concatenate([[0.0], frac[keep]])
        if len(self._banks) > 32:  # generated scenarios: keep the memory bounded
            self._banks.clear()
        self._banks[key] = (scenario, starts, fracs)
        return starts, fracs

    def draw(
        self,
        scenario: Scenario,
        rng: np.random.Generator,
        admissible: Callable[[np.ndarray], bool],
        goal_tolerance: float | None = None,
    ) -> np.ndarray:
        """One start ``(N, 4)`` (a fresh array) for the current difficulty, drawn with ``rng``
        from :meth:`bank`."""
        starts, fracs = self.bank(scenario, admissible, goal_tolerance)
        ok = np.flatnonzero(fracs >= 1.0 - self.difficulty - 1e-12)
        if len(ok) == 0:  # the window holds no valid entry: the one nearest the goal
            ok = np.array([int(np.argmax(fracs))])
        return np.array(starts[ok[int(rng.integers(len(ok)))]], dtype=np.float64)


def resolve_curriculum(
    curriculum: StartCurriculum | Mapping[str, Any] | None,
) -> StartCurriculum | None:
    """A :class:`StartCurriculum` from itself, a dict of its arguments, or None."""
    if curriculum is None or isinstance(curriculum, StartCurriculum):
        return curriculum
    if isinstance(curriculum, Mapping):
        try:
            return StartCurriculum(**curriculum)
        except TypeError as e:
            raise ValueError(f"curriculum: {e}") from None
    raise TypeError(f"curriculum must be a StartCurriculum, a dict or None, got {type(curriculum)}")
