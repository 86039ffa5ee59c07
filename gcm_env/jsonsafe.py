"""Plain JSON data from numpy-laden results (plan files, reports, evaluation summaries)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["json_safe"]


def json_safe(x: Any) -> Any:
    """``x`` as plain JSON data: arrays as lists, numpy scalars as Python ones, NaN/inf as None.

    Dict keys become strings; anything else is returned as it is.
    """
    if isinstance(x, np.ndarray):
        # A finite numeric array is plain data once listed (the walk below costs a call per
        # number: a 100-robot plan file holds hundreds of thousands).
        if x.dtype.kind in "biu" or (x.dtype.kind == "f" and np.all(np.isfinite(x))):
            return x.tolist()
        return json_safe(x.tolist())
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x
