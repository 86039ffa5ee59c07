"""The one ``--seeds`` parser of ``gcm evaluate`` and ``gcm bench``.

``A-B`` (inclusive), ``N`` and comma lists of both (``1,5,10-19``); with ``bare_count`` (``gcm
bench``) a lone ``S`` means the seeds ``0..S-1``. The ranges are sized and checked for overlap
before any list is built, so ``0-99999999999`` is one line of error, not a ``MemoryError``.
"""

from __future__ import annotations

import argparse

__all__ = ["MAX_SEEDS", "MAX_SEED", "parse_seeds"]

MAX_SEEDS = 100_000  # seeds in one command (one episode or run each)
MAX_SEED = 2**63 - 1  # numpy's and the envs' seeds are 64-bit


def _digits(s: str) -> bool:
    return s.isascii() and s.isdigit()


def _ranges(text: str, bare_count: bool) -> list[tuple[int, int]]:
    """The inclusive ``(a, b)`` ranges of ``text``, unexpanded."""
    parts = [p.strip() for p in text.split(",")]
    if bare_count and len(parts) == 1 and _digits(parts[0]):
        n = int(parts[0])
        if n < 1:
            raise argparse.ArgumentTypeError(f"seeds: a count must be >= 1, got {text!r}")
        return [(0, n - 1)]
    out = []
    for part in parts:
        lo, sep, hi = part.partition("-")
        if not _digits(lo.strip()) or (sep and not _digits(hi.strip())):
            raise argparse.ArgumentTypeError(
                f"seeds: {part!r} is not N or A-B (non-negative integers)"
            )
        a = int(lo)
        b = int(hi) if sep else a
        if b < a:
            raise argparse.ArgumentTypeError(f"seeds: {part!r} must have A <= B")
        if b > MAX_SEED:
            raise argparse.ArgumentTypeError(f"seeds: {part!r} goes beyond {MAX_SEED}")
        out.append((a, b))
    return out


def parse_seeds(text: str, *, bare_count: bool = False) -> list[int]:
    """The seeds of ``text`` in the order given; ``ArgumentTypeError`` names the bad part.

    Raises ``ArgumentTypeError`` for an empty list, a negative or non-integer seed, more than
    :data:`MAX_SEEDS` seeds, or a seed listed twice.
    """
    ranges = _ranges(str(text), bare_count)
    total = sum(b - a + 1 for a, b in ranges)
    if total > MAX_SEEDS:
        raise argparse.ArgumentTypeError(
            f"seeds: {text!r} names {total} seeds, at most {MAX_SEEDS}"
        )
    ordered = sorted(ranges)
    for (_, b0), (a1, _) in zip(ordered, ordered[1:], strict=False):
        if a1 <= b0:
            raise argparse.ArgumentTypeError(f"seeds: {text!r} lists seed {a1} twice")
    return [s for a, b in ranges for s in range(a, b + 1)]
