"""What the benchmark scripts share: statistics that skip missing runs, cells, command, JSON,
the best-of timer."""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from os import PathLike
from typing import Any

from gcm_env.atomic import atomic_write_text


def mean(xs: Iterable[float | None]) -> float | None:
    """The mean of the values that are not None; None if there are none."""
    xs = [x for x in xs if x is not None]
    return statistics.fmean(xs) if xs else None


def median(xs: Iterable[float | None]) -> float | None:
    """The median of the values that are not None; None if there are none."""
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def fmt(x: float | None, nd: int = 2) -> str:
    """A table cell: ``x`` with ``nd`` decimals, ``"-"`` for None."""
    return "-" if x is None else f"{x:.{nd}f}"


def command_line(script: str, argv: Sequence[str] | None) -> str:
    """The command that reruns ``benchmarks/<script>`` with ``argv`` (default ``sys.argv[1:]``)."""
    return f"PYTHONPATH=. .venv/bin/python benchmarks/{script} " + " ".join(
        sys.argv[1:] if argv is None else argv
    )


def write_json(path: str | PathLike, doc: Any, *, indent: int = 1) -> None:
    """Write ``doc`` as JSON to ``path`` atomically (folders made; numpy scalars as floats)."""
    atomic_write_text(path, json.dumps(doc, indent=indent, default=float))


def best_time(fn: Callable[[], Any], repeat: int) -> float:
    """The shortest of ``repeat`` timed calls of ``fn()``, seconds."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best
