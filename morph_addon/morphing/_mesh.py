# SPDX-License-Identifier: GPL-3.0-or-later
"""Triangle-mesh validation and small helpers shared by :mod:`morph_addon.morphing`.

A mesh is ``(vertices (N, 3), faces (F, 3) int)``. The helpers return float64 / int64
arrays (possibly the caller's own array, to be treated as read-only) and raise
``ValueError("<function>: <problem>")`` for bad input, through :mod:`.._validate`.
"""

import math

import numpy as np

from .. import _validate

# A triangle whose area is <= _FLAT * (bounding-box diagonal)^2 is treated as degenerate.
_FLAT = 1e-14


def vertices(value, func, name="vertices"):
    """Validated float64 ``(N, 3)`` finite coordinates (N >= 1)."""
    arr = _validate.as_f64(_validate.points(value, func, name))
    if arr.shape[0] == 0:
        _validate.fail(func, f"{name} is empty")
    with np.errstate(over="ignore", invalid="ignore"):
        if not math.isfinite(float(np.ptp(arr, axis=0).sum())):
            _validate.fail(func, f"{name} coordinates are too large (their extent overflows)")
    # volumes and normals are cubes / squares of coordinates: keep them representable
    if float(np.abs(arr).max()) > _validate.MAX_COORDINATE:
        _validate.fail(func, f"{name} coordinates are too large (|coordinate| > "
                             f"{_validate.MAX_COORDINATE:g})")
    return arr


def faces(value, vertex_count, func, name="faces"):
    """Validated int64 ``(F, 3)`` triangles (F >= 1) with indices in ``[0, vertex_count)``.

    A triangle repeating a vertex index is refused (it has no area and no orientation).
    """
    arr = _validate.as_array(value, func, name)
    if arr.ndim != 2 or arr.shape[1] != 3:
        _validate.fail(func, f"{name} must have shape (F, 3) (triangles), got {arr.shape}")
    if arr.shape[0] == 0:
        _validate.fail(func, f"{name} is empty")
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "b":
            _validate.fail(func, f"{name} must be an integer array, got a boolean array")
        _validate.fail(func, f"{name} must be an integer array, got dtype {arr.dtype}")
    if arr.dtype.kind == "u" and arr.max() > np.iinfo(np.int64).max:
        _validate.fail(func, f"{name} contains an index too large for int64")
    arr = arr.astype(np.int64, copy=False)
    lo, hi = int(arr.min()), int(arr.max())
    if vertex_count is not None and (lo < 0 or hi >= vertex_count):
        _validate.fail(func, f"{name} contains vertex indices outside [0, {vertex_count}) "
                             f"(min {lo}, max {hi})")
    if vertex_count is None and lo < 0:
        _validate.fail(func, f"{name} contains negative vertex indices (min {lo})")
    bad = np.flatnonzero((arr[:, 0] == arr[:, 1]) | (arr[:, 1] == arr[:, 2])
                         | (arr[:, 0] == arr[:, 2]))
    if bad.size:
        k = int(bad[0])
        _validate.fail(func, f"{name} has {bad.size} triangle(s) repeating a vertex index "
                             f"(first: face {k} = {tuple(arr[k].tolist())})")
    return arr


def mesh(v, f, func, label=""):
    """Validated ``(vertices, faces)``; ``label`` (e.g. ``"mesh A "``) prefixes the names."""
    vv = vertices(v, func, f"{label}vertices")
    ff = faces(f, vv.shape[0], func, f"{label}faces")
    return vv, ff


def t_value(t, func):
    """The morph factor: a finite real in ``[0, 1]``."""
    value = _validate.finite_scalar(t, func, "t")
    if not 0.0 <= value <= 1.0:
        _validate.fail(func, f"t must be in [0, 1], got {value!r}")
    return value


def diagonal(v):
    """Bounding-box diagonal length of validated vertices (float)."""
    return float(np.linalg.norm(np.ptp(v, axis=0)))


def face_normals(v, f):
    """Unnormalised normals ``(b - a) x (c - a)`` (twice the area) of the triangles."""
    a = v[f[:, 0]]
    return np.cross(v[f[:, 1]] - a, v[f[:, 2]] - a)


def half_edge_counts(f):
    """Undirected edges ``(E, 2)`` (sorted pairs, sorted rows), the number of faces using each,
    and the signed balance ``#(u -> v) - #(v -> u)`` of their directed uses (u < v)."""
    a = f.reshape(-1)
    b = f[:, [1, 2, 0]].reshape(-1)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    sign = np.where(a < b, 1, -1)
    n = int(f.max()) + 1
    keys = lo * n + hi
    uniq_keys, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    uniq = np.stack((uniq_keys // n, uniq_keys % n), axis=1)
    balance = np.bincount(inverse, weights=sign, minlength=uniq.shape[0]).astype(np.int64)
    return uniq, counts, balance


def closed_oriented(v, f, func, label=""):
    """Faces of a closed, consistently oriented mesh, flipped if needed to face outward.

    Refuses an open mesh (boundary edges), non-manifold edges, and inconsistent orientation
    (an edge used twice in one direction), saying which and how many. The orientation is
    made outward by the sign of the enclosed volume ``sum a . (b x c) / 6``. Returns a new
    int64 array (never the caller's).
    """
    _, counts, balance = half_edge_counts(f)
    boundary = int(np.count_nonzero(counts == 1))
    if boundary:
        _validate.fail(func, f"{label}is open: {boundary} boundary edge(s) (edges used by one "
                             f"face); a closed surface is needed")
    nonmanifold = int(np.count_nonzero(counts > 2))
    if nonmanifold:
        _validate.fail(func, f"{label}is non-manifold: {nonmanifold} edge(s) shared by more "
                             f"than two faces")
    flipped = int(np.count_nonzero(balance != 0))
    if flipped:
        _validate.fail(func, f"{label}is not consistently oriented: {flipped} edge(s) are used "
                             f"twice in the same direction (recalculate normals)")
    volume = float(np.einsum("ij,ij->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))) / 6.0
    scale = diagonal(v) ** 3
    if not abs(volume) > 1e-12 * scale:
        _validate.fail(func, f"{label}encloses no volume (signed volume {volume:.3g})")
    out = f.copy() if volume > 0 else f[:, ::-1].copy()
    return out


def axis_pair(value, func, name):
    """A user axis ``(origin (3,), direction (3,))`` -> two float64 vectors, unit direction."""
    if isinstance(value, (str, bytes)):
        _validate.fail(func, f"{name} must be a pair (origin, direction), got {value!r}")
    arr = _validate.as_array(value, func, name)
    if arr.shape != (2, 3) or arr.dtype.kind not in "iuf":
        _validate.fail(func, f"{name} must be a pair (origin, direction) of 3-vectors, "
                             f"got shape {arr.shape}")
    arr = _validate.finite_array(arr, func, name)
    length = float(np.linalg.norm(arr[1]))
    if not length > 0.0 or not math.isfinite(length):
        _validate.fail(func, f"{name} direction must be a non-zero finite vector")
    return arr[0].copy(), arr[1] / length
