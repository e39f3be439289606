"""JSON that every strict parser reads: NaN and ±Infinity become null."""

from __future__ import annotations

import json
import math
from typing import Any, TextIO


def finite_or_null(value: Any) -> Any:
    """`value` with every non-finite float inside it (dicts, lists, tuples, numpy scalars) replaced by None."""
    if isinstance(value, dict):
        return {k: finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_null(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return finite_or_null(value.tolist())  # numpy arrays and scalars
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any, **kwargs) -> str:
    """`json.dumps` of `value` with non-finite numbers as null; refuses anything else that is not JSON."""
    return json.dumps(finite_or_null(value), allow_nan=False, **kwargs)


def dump(value: Any, stream: TextIO, **kwargs) -> None:
    """`json.dump` of `value` with non-finite numbers as null."""
    stream.write(dumps(value, **kwargs))
