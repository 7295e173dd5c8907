"""Values made safe for strict JSON: NaN and inf become null (ROS-free)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["to_jsonable"]


def to_jsonable(value: Any) -> Any:
    """``value`` with dicts and sequences walked, tuples as lists, numpy scalars as Python
    numbers and every non-finite float as None (``json.dumps`` would write NaN, which is not JSON).

    :param value: a JSON-like structure
    """
    if isinstance(value, dict):
        return {k: to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
