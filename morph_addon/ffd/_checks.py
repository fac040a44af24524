# SPDX-License-Identifier: GPL-3.0-or-later
"""Input checks and constants shared by the FFD modules (techniques §5).

Validation of the techniques §5 inputs: degrees ``1..MAX_DEGREE``, a non-degenerate
parallelepiped ``P0, S, T, U``, control-point arrays ``(l+1, m+1, n+1, 3)``; bad input raises
``ValueError("<function>: <problem>")``.
"""

import math
import numbers

import numpy as np

from .. import _validate

MAX_DEGREE = 16
"""Highest supported Bernstein degree along one lattice axis (techniques §5)."""

INSIDE_TOLERANCE = 1e-9
"""A point is inside the lattice when ``-tol <= s, t, u <= 1 + tol`` (parameter units).

Points placed exactly on the box (a lattice fitted to the bounding box) get local coordinates
like ``1 + 1e-16`` through rounding; the tolerance keeps them inside.
"""

OUTSIDE_MODES = ("KEEP", "FALLOFF")

# Largest ``samples`` of continuity_jump (a samples^2 grid) and ``samples_per_degree`` of
# resample (bounds their memory on small inputs).
_MAX_SAMPLES = 1000
_MAX_SUBSTEPS = 100_000   # largest substeps per frame of simulate_springs (bounds its time)

# Vertices per block of the staged contraction (bounds the temporary memory of a deform).
_CHUNK = 4096

# |det[S, T, U]| <= _COPLANAR * |S| |T| |U| means a degenerate (flat) parallelepiped.
_COPLANAR = 1e-9

# Larger control-point coordinates are refused (the sums could overflow).
_MAX_ABS = 1e300


# ------------------------------------------------------------------------------- validation

def _degree(value, func, name):
    """A lattice degree: an integer in ``1..MAX_DEGREE``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        _validate.fail(func, f"{name} must be an integer in 1..{MAX_DEGREE}, got {value!r}")
    value = int(value)
    if not 1 <= value <= MAX_DEGREE:
        _validate.fail(func, f"{name} must be in 1..{MAX_DEGREE}, got {value}")
    return value


def _degrees(value, func, name="degrees"):
    """Three lattice degrees ``(l, m, n)``."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        _validate.fail(func, f"{name} must be a sequence of 3 integers, got {value!r}")
    try:
        items = list(value)
    except TypeError:
        _validate.fail(func, f"{name} must be a sequence of 3 integers, got {value!r}")
    if len(items) != 3:
        _validate.fail(func, f"{name} must have 3 entries (l, m, n), got {len(items)}")
    return tuple(_degree(v, func, f"{name}[{a}]") for a, v in enumerate(items))


def _frame(origin, S, T, U, func):
    """Validated float64 ``origin, S, T, U``; ValueError for a flat or degenerate box."""
    o = _validate.vector(origin, func, "origin")
    edges = [_validate.vector(v, func, name) for v, name in ((S, "S"), (T, "T"), (U, "U"))]
    norms = []
    for v, name in zip(edges, "STU"):
        with np.errstate(over="ignore", invalid="ignore"):
            norm = float(np.linalg.norm(v))
        if norm == 0.0:
            _validate.fail(func, f"edge vector {name} is zero")
        if not math.isfinite(norm):
            _validate.fail(func, f"edge vector {name} is too large (its length overflows)")
        norms.append(norm)
    s, t, u = edges
    with np.errstate(over="ignore", invalid="ignore"):
        det = float(np.dot(s, np.cross(t, u)))
    scale = norms[0] * norms[1] * norms[2]
    if not (math.isfinite(det) and math.isfinite(scale)):
        _validate.fail(func, "edge vectors S, T, U are too large (their volume overflows)")
    if not abs(det) > _COPLANAR * scale:
        _validate.fail(
            func,
            f"edge vectors S, T, U are (nearly) coplanar: |det[S,T,U]| = {abs(det):.3g} "
            f"<= {_COPLANAR:g} * |S||T||U| = {_COPLANAR * scale:.3g}",
        )
    return o, s, t, u


def _control_points(value, func, name="control_points", degrees=None):
    """Validated float64 control points ``(l+1, m+1, n+1, 3)`` with degrees in 1..MAX_DEGREE."""
    arr = _validate.as_array(value, func, name)
    if arr.dtype.kind not in "iuf":
        if arr.dtype.kind == "b":
            _validate.fail(func, f"{name} must be numeric, got a boolean array")
        _validate.fail(func, f"{name} must be real numbers, got dtype {arr.dtype}")
    if arr.ndim != 4 or arr.shape[3] != 3:
        _validate.fail(func, f"{name} must have shape (l+1, m+1, n+1, 3), got {arr.shape}")
    for axis in range(3):
        deg = arr.shape[axis] - 1
        if not 1 <= deg <= MAX_DEGREE:
            _validate.fail(
                func,
                f"{name} has degree {deg} along axis {axis} (shape {arr.shape}); "
                f"each degree must be in 1..{MAX_DEGREE}",
            )
    if degrees is not None and tuple(d - 1 for d in arr.shape[:3]) != tuple(degrees):
        want = tuple(d + 1 for d in degrees) + (3,)
        _validate.fail(func, f"{name} must have shape {want} for degrees {tuple(degrees)}, "
                             f"got {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not np.isfinite(arr).all():
        _validate.fail(func, f"{name} contains NaN or infinite values")
    if np.abs(arr).max() > _MAX_ABS:
        _validate.fail(func, f"{name} has coordinates too large (|value| > {_MAX_ABS:g})")
    return arr


def _stu(value, func, name="stu"):
    """Validated float64 ``(N, 3)`` parameters."""
    return _validate.as_f64(_validate.points(value, func, name))


def _indices(value, count, func, name="indices"):
    """A 1-D int64 index array (order and repeats kept) with entries in ``[0, count)``."""
    arr = _validate.as_array(value, func, name)
    if arr.ndim > 1:
        _validate.fail(func, f"{name} must be a 1-D integer array, got shape {arr.shape}")
    arr = arr.reshape(-1)
    if arr.size == 0 and arr.dtype.kind in "iuf":
        return np.zeros(0, dtype=np.int64)
    if arr.dtype.kind not in "iu":
        _validate.fail(func, f"{name} must be integers, got dtype {arr.dtype}")
    if arr.min() < 0 or arr.max() >= count:
        _validate.fail(func, f"{name} must be in [0, {count}), got min {arr.min()}, "
                             f"max {arr.max()}")
    return arr.astype(np.int64)


def _float_dtype(value, func):
    try:
        dtype = np.dtype(value)
    except TypeError as exc:
        _validate.fail(func, f"dtype must be float32 or float64, got {value!r} ({exc})")
    if dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
        _validate.fail(func, f"dtype must be float32 or float64, got {dtype}")
    return dtype


def _lengths(value, func):
    arr = _validate.as_array(value, func, "lengths")
    if arr.shape != (2,) or arr.dtype.kind not in "iuf":
        _validate.fail(func, f"lengths must be a pair (hA, hB) of numbers, got {value!r}")
    h = arr.astype(np.float64)
    if not (np.isfinite(h).all() and (h > 0).all()):
        _validate.fail(func, f"lengths must be finite and > 0, got {tuple(h.tolist())}")
    return float(h[0]), float(h[1])


def _finite_result(arr, func, what):
    if not _validate.all_finite(arr):
        _validate.fail(func, f"{what} overflow (inputs too large)")
    return arr


_frozen = _validate.frozen        # (the package's modules import it from here)
