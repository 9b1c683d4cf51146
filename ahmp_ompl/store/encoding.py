"""How values become SQLite cells: JSON text (numpy scalars and arrays as lists) and ``.npy``
bytes without pickling."""

from __future__ import annotations

import io
import json
import math
from typing import Any

import numpy as np

from ..errors import StoreError


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serializable")


def _dumps(value: Any, what: str) -> str:
    try:
        return json.dumps(value, default=_json_default, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise StoreError(f"{what} is not JSON-serialisable: {exc}") from exc


def _loads(text: str, what: str) -> Any:
    try:
        return json.loads(text)
    except (TypeError, ValueError) as exc:
        raise StoreError(f"stored {what} is not valid JSON: {exc}") from exc


def _npy(array: Any, what: str) -> bytes:
    buf = io.BytesIO()
    try:
        np.save(buf, np.asarray(array), allow_pickle=False)
    except (TypeError, ValueError) as exc:
        raise StoreError(f"{what} cannot be stored as .npy without pickling: {exc}") from exc
    return buf.getvalue()


def _float(value: float | None) -> float:
    return math.nan if value is None else float(value)
