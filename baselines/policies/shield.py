"""A safety shield around any fleet policy (``gcm evaluate POLICY --shield``).

:class:`Shield` wraps a policy of the :mod:`baselines.data.evaluate` protocol (the planner
expert, a controller, a learned network): each step it predicts the fleet under the policy's
action with the bounded-acceleration model of the env's dynamics (the
:class:`~baselines.policies.controllers.SafetyFilter` that :class:`PredictiveField` uses) and
keeps the action unless the prediction breaks a hard requirement (obstacle, robot, bounds) or
falls below ``lambda2_min``; then it takes the filter's choice. The prediction is the action
held for 8 steps (``mode="hold"``, the default) or the action for one step and then braking to
a stop (``mode="brake"``: safe by induction, and it replaces far fewer actions). It counts the
steps it replaced (``interventions``), so a bad policy cannot hide behind it: ``gcm evaluate``
reports the count per episode and the rate over all steps (the standard safe-learning pattern,
a learned policy plus a filter; Alshiekh et al., "Safe Reinforcement Learning via Shielding",
AAAI 2018).

The shield reads the fleet's true state from ``env.unwrapped.sim`` (privileged, like the
controllers); its randomness (the filter's candidates) comes from the episode's seed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from baselines.policies.controllers import SafetyFilter
from gcm_env.connectivity import GCMModel

__all__ = ["Shield", "shielded"]


class Shield:
    """``policy`` behind the safety filter; counts the steps where the filter replaced it.

    Args:
        policy: any object with ``reset(env, seed)`` and ``act(obs) -> action``.
        horizon, candidates, sigma, mode, choice, lambda2_margin: the :class:`SafetyFilter`'s
            settings (``mode``: ``"hold"``, the command held for ``horizon`` steps, or
            ``"brake"``, the command for one step and then braking to a stop, the less intrusive
            check; ``choice``: the replacement whose fleet ends nearest the goal, ``"goal"``, or
            the one nearest the command, ``"command"``; ``lambda2_margin``: a check stricter
            than the task's, for a teacher whose student needs room for its errors,
            ``train/bc.py --teacher-shield``).

    Attributes:
        interventions: steps of the current episode whose action the filter replaced.
        fallbacks: steps whose action was unsafe and whose policy's ``fallback`` (an attribute,
            None when it has none: :class:`~baselines.policies.dither.StallDither` with
            ``withdraw`` offers the action before its push) was safe and taken instead; not
            interventions, as the policy's own action passed, and counted apart.
        steps: steps of the current episode.
    """

    def __init__(
        self,
        policy: Any,
        *,
        horizon: int = 8,
        candidates: int = 64,
        sigma: float = 0.8,
        mode: str = "hold",
        choice: str = "goal",
        lambda2_margin: float = 0.0,
    ) -> None:
        self.policy = policy
        self.filter = SafetyFilter(horizon, candidates, sigma, mode, choice, lambda2_margin)
        inner = getattr(policy, "name", type(policy).__name__)
        #: what the shield adds to a policy's name in results
        notes = ([] if mode == "hold" else [mode]) + (
            [] if choice == "goal" else ["nearest the command"]
        )
        notes += [f"lambda2 margin {lambda2_margin:g}"] if lambda2_margin else []
        self.suffix = " + shield" + (f" ({', '.join(notes)})" if notes else "")
        self.name = inner + self.suffix
        self.interventions = 0
        self.fallbacks = 0
        self.steps = 0

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Reset the policy, then attach the filter to the env just reset."""
        self.policy.reset(env, seed)
        sim = env.unwrapped.sim
        self.filter.reset(sim, GCMModel.from_scenario(sim.scenario), seed)
        self.interventions = 0
        self.fallbacks = 0
        self.steps = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The policy's action, unchanged where predicted safe; else its ``fallback`` where the
        policy offers one and it is predicted safe; else the filter's choice."""
        action = self.policy.act(obs)
        self.steps += 1
        command = self.filter.command(action)
        if self.filter.is_safe(command):
            return action
        fallback = getattr(self.policy, "fallback", None)
        if fallback is not None and self.filter.is_safe(self.filter.command(fallback)):
            self.fallbacks += 1
            return fallback
        self.interventions += 1
        return self.filter.alternative(command).astype(np.float32).reshape(-1)


def shielded(policy: Any, shield: bool | str | Mapping[str, str] | None) -> Any:
    """``policy`` as it is (``shield`` False or None) or behind a :class:`Shield`: ``True`` is
    the ``"hold"`` check, a string names the mode (``"hold"`` or ``"brake"``), a mapping gives
    the :class:`Shield`'s keyword arguments (``{"mode": "brake", "choice": "command"}``, and
    optionally ``lambda2_margin``)."""
    if shield is None or shield is False:
        return policy
    margin = 0.0
    if isinstance(shield, Mapping):
        unknown = set(shield) - {"mode", "choice", "lambda2_margin"}
        if unknown:
            raise ValueError(
                f"shield settings are mode, choice and lambda2_margin, got {sorted(unknown)}"
            )
        mode, choice = shield.get("mode", "hold"), shield.get("choice", "goal")
        margin = shield.get("lambda2_margin", 0.0)
        if isinstance(margin, bool) or not isinstance(margin, int | float):  # range: the filter's
            raise ValueError(f"shield lambda2_margin must be a number, got {margin!r}")
    else:
        mode, choice = ("hold" if shield is True else shield), "goal"
    if mode not in SafetyFilter.MODES:
        raise ValueError(
            f"shield must be a bool, one of {SafetyFilter.MODES} or a mapping of mode and "
            f"choice, got {shield!r}"
        )
    if choice not in SafetyFilter.CHOICES:
        raise ValueError(f"shield choice must be one of {SafetyFilter.CHOICES}, got {choice!r}")
    return Shield(policy, mode=mode, choice=choice, lambda2_margin=float(margin))
