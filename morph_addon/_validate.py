# SPDX-License-Identifier: GPL-3.0-or-later
"""Input validation shared by every module of ``morph_addon``.

Every public function of the package checks its arguments with these helpers, so that all
bad input raises :class:`ValueError` with a message of the form ``"<function>: <problem>"``
(for example ``"taper: degenerate extent along axis 2 (all coordinates equal)"``) and never
another exception type. Nothing here mutates its argument; array helpers return either the
argument itself (when it already has the right type, to be treated as read-only) or a new
array.
"""

import math
import numbers

import numpy as np

__all__ = [
    "fail",
    "as_array",
    "points",
    "as_f64",
    "working",
    "finite_array",
    "finite_scalar",
    "count",
    "axis_index",
    "interval",
    "vector",
    "edges",
    "seeds",
    "choice",
    "callable_",
    "finite_result",
    "MAX_COORDINATE",
]

MAX_COORDINATE = 1e75
"""Largest coordinate magnitude accepted where cubes of coordinates are computed (meshes)."""

_NUMERIC_KINDS = "iuf"


def fail(func, message):
    """Raise ``ValueError("<func>: <message>")``."""
    raise ValueError(f"{func}: {message}")


def as_array(value, func, name):
    """``np.asarray(value)`` with every conversion error turned into ValueError."""
    try:
        return np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:
        fail(func, f"{name} is not convertible to an array ({exc})")


def _numeric(arr, func, name):
    kind = arr.dtype.kind
    if kind not in _NUMERIC_KINDS:
        if kind == "b":
            fail(func, f"{name} must be numeric, got a boolean array")
        if kind == "c":
            fail(func, f"{name} must be real, got complex dtype {arr.dtype}")
        fail(func, f"{name} must be numeric, got dtype {arr.dtype}")


def frozen(arr):
    """``arr`` made read-only (for arrays a binding keeps and hands out), returned."""
    arr.flags.writeable = False
    return arr


def all_finite(arr):
    """True when every value of the float array ``arr`` is finite: their sum first (one
    pass, no temporary; finite unless a value is not, or the sum overflows), the full test
    only when the sum is not finite."""
    with np.errstate(over="ignore", invalid="ignore"):
        total = np.add.reduce(arr, axis=None)
    return bool(np.isfinite(total)) or bool(np.isfinite(arr).all())


def _check_finite(arr, func, name):
    if arr.dtype.kind == "f" and arr.size and not all_finite(arr):
        fail(func, f"{name} contains NaN or infinite values")


def points(co, func, name="co", dim=3):
    """Validate an ``(N, dim)`` array of finite real coordinates.

    Returns a float ndarray whose dtype is the output dtype of the calling function: the input
    dtype for floating inputs (float32 stays float32), float64 for integer inputs. The result
    may be the caller's own array (no copy): callers must treat it as read-only.
    """
    arr = as_array(co, func, name)
    _numeric(arr, func, name)
    if arr.ndim != 2 or arr.shape[1] != dim:
        fail(func, f"{name} must have shape (N, {dim}), got {arr.shape}")
    if arr.dtype.kind != "f":
        arr = arr.astype(np.float64)
    _check_finite(arr, func, name)
    return arr


def working(arr):
    """The dtype to compute in: float32 input stays float32 (its trigonometry is an order
    of magnitude faster and the result is float32 anyway), anything else float64."""
    return np.asarray(arr, dtype=np.float32 if arr.dtype == np.float32 else np.float64)


def as_f64(arr):
    """float64 version of a validated array (no copy when already float64; read-only use)."""
    return np.asarray(arr, dtype=np.float64)


def finite_array(values, func, name, ndim=None):
    """Validate an array (any shape, or exactly ``ndim`` dims) of finite reals -> float64."""
    arr = as_array(values, func, name)
    _numeric(arr, func, name)
    if ndim is not None and arr.ndim != ndim:
        fail(func, f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    _check_finite(arr, func, name)
    return arr


def finite_scalar(value, func, name, minimum=None):
    """Validate a finite real scalar (not bool, not str); return it as a Python float.

    With ``minimum`` the value must also be ``>= minimum``.
    """
    if isinstance(value, (bool, np.bool_)):
        fail(func, f"{name} must be a real number, got bool {value!r}")
    if isinstance(value, numbers.Real):
        try:
            result = float(value)
        except (OverflowError, TypeError, ValueError):
            fail(func, f"{name} is not representable as a float ({value!r})")
    else:
        arr = value if isinstance(value, np.ndarray) else None
        if arr is None or arr.ndim != 0 or arr.dtype.kind not in _NUMERIC_KINDS:
            fail(func, f"{name} must be a real number, got {type(value).__name__}")
        result = float(arr)
    if not math.isfinite(result):
        fail(func, f"{name} must be finite, got {result!r}")
    if minimum is not None and result < minimum:
        fail(func, f"{name} must be >= {minimum:g}, got {result!r}")
    return result


def count(value, func, name):
    """Validate a non-negative integer (Python or numpy int, not bool); return an int."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        fail(func, f"{name} must be a non-negative integer, got {value!r}")
    value = int(value)
    if value < 0:
        fail(func, f"{name} must be a non-negative integer, got {value}")
    return value


def axis_index(axis, func, name="axis"):
    """Validate a coordinate axis index; it must be the integer 0, 1 or 2."""
    if (
        isinstance(axis, (bool, np.bool_))
        or not isinstance(axis, (numbers.Integral, np.integer))
        or int(axis) not in (0, 1, 2)
    ):
        fail(func, f"{name} must be 0, 1 or 2, got {axis!r}")
    return int(axis)


def interval(limits, func, name="limits", allow_infinite=False):
    """Validate ``None`` or a pair ``(lo, hi)`` with ``lo < hi``; return None or two floats.

    With ``allow_infinite`` an end may be -inf/+inf (a one-sided bound); NaN is never allowed.
    """
    if limits is None:
        return None
    if isinstance(limits, (str, bytes)):
        fail(func, f"{name} must be None or a pair (lo, hi), got {limits!r}")
    arr = as_array(limits, func, name)
    if arr.shape != (2,):
        fail(func, f"{name} must be None or a pair (lo, hi), got shape {arr.shape}")
    _numeric(arr, func, name)
    lo, hi = (float(v) for v in arr)
    if math.isnan(lo) or math.isnan(hi):
        fail(func, f"{name} contains NaN")
    if not allow_infinite and not (math.isfinite(lo) and math.isfinite(hi)):
        fail(func, f"{name} must be finite, got ({lo!r}, {hi!r})")
    if not hi > lo:
        fail(func, f"{name} must satisfy lo < hi, got ({lo!r}, {hi!r})")
    return lo, hi


def vector(value, func, name, dim=3, rows=None):
    """Validate a finite float64 vector of shape ``(dim,)`` (or ``(rows, dim)`` when given)."""
    arr = as_array(value, func, name)
    _numeric(arr, func, name)
    shapes = [(dim,)] + ([(rows, dim)] if rows is not None else [])
    if arr.shape not in shapes:
        wanted = " or ".join(str(s) for s in shapes)
        fail(func, f"{name} must have shape {wanted}, got {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    _check_finite(arr, func, name)
    return arr


def _index_array(arr, func, name):
    if arr.size == 0 and arr.dtype.kind in "iuf":
        return arr.astype(np.int64)
    if arr.dtype.kind not in "iu":
        fail(func, f"{name} must be an integer array, got dtype {arr.dtype}")
    if arr.dtype.kind == "u" and arr.size and arr.max() > np.iinfo(np.int64).max:
        fail(func, f"{name} contains an index too large for int64")
    return arr.astype(np.int64, copy=False)


def edges(value, vertex_count, func, name="edges"):
    """Validate an ``(M, 2)`` integer edge array with indices in ``[0, vertex_count)``.

    An empty sequence is accepted as ``(0, 2)``. Returns int64.
    """
    arr = as_array(value, func, name)
    if arr.size == 0 and arr.ndim <= 2 and (arr.ndim < 2 or arr.shape[1] in (0, 2)):
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        fail(func, f"{name} must have shape (M, 2), got {arr.shape}")
    arr = _index_array(arr, func, name)
    if arr.size and (arr.min() < 0 or arr.max() >= vertex_count):
        fail(
            func,
            f"{name} contains vertex indices outside [0, {vertex_count}) "
            f"(min {arr.min()}, max {arr.max()})",
        )
    return arr


def seeds(value, vertex_count, func, name="seeds"):
    """Validate seeds: a bool mask of length ``vertex_count`` or an array of vertex indices.

    Returns the sorted unique seed indices as int64 (possibly empty).
    """
    arr = as_array(value, func, name)
    if arr.dtype.kind == "b":
        if arr.shape != (vertex_count,):
            fail(func, f"{name} mask must have shape ({vertex_count},), got {arr.shape}")
        return np.flatnonzero(arr).astype(np.int64)
    if arr.ndim > 1:
        fail(func, f"{name} must be a 1-D index array or a bool mask, got shape {arr.shape}")
    arr = _index_array(arr.reshape(-1), func, name)
    if arr.size and (arr.min() < 0 or arr.max() >= vertex_count):
        fail(
            func,
            f"{name} contains vertex indices outside [0, {vertex_count}) "
            f"(min {arr.min()}, max {arr.max()})",
        )
    return np.unique(arr)


def choice(value, options, func, name):
    """Validate that ``value`` is one of the strings in ``options``."""
    if not isinstance(value, str) or value not in options:
        fail(func, f"{name} must be one of {', '.join(map(repr, options))}, got {value!r}")
    return value


def callable_(value, func, name):
    """Validate that ``value`` is callable."""
    if not callable(value):
        fail(func, f"{name} must be callable, got {type(value).__name__}")
    return value


def finite_result(out, func, dtype=None, what="result"):
    """``out`` (cast to ``dtype`` when given) checked finite: a computation that overflowed
    (coordinates or parameters too large for the float type) raises ValueError instead of
    returning inf/NaN. Cast overflow warnings are suppressed (the check reports them)."""
    if dtype is not None:
        with np.errstate(over="ignore", invalid="ignore"):
            out = out.astype(dtype, copy=False)
    if out.dtype.kind == "f" and out.size and not all_finite(out):
        fail(func, f"{what} is not finite (overflow: coordinates or parameters too large "
                   f"for {out.dtype})")
    return out
