"""Small statistics shared by the evaluation (``gcm evaluate``) and the planner harness
(``gcm bench-report``): one definition of each interval, so both report the same numbers."""

from __future__ import annotations

import math

__all__ = ["wilson_interval"]


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate ``successes / n`` (Wilson, JASA 1927).

    Stays inside [0, 1] for 0 or ``n`` successes, unlike the normal approximation; ``n == 0``
    gives ``(0.0, 1.0)`` (nothing is known).
    """
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))
