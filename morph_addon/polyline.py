# SPDX-License-Identifier: GPL-3.0-or-later
"""Polyline deformation (SPEC.md section 3).

The user draws an open polyline ``Q_0 .. Q_(M-1)`` (``M >= 2`` points, ``K = M - 1``
segments) on the object; points are bound to it and follow it when its points move.

**Boundary lines.** Every segment ``k`` (from ``A = Q_k`` to ``B = Q_(k+1)``, length ``L``,
unit direction ``t``, left normal ``n = (-t_y, t_x)``) lies between two boundary lines: the
bisector of the angle between neighbouring segments at each interior polyline point, and the
perpendicular to the end segment at each of the polyline's two end points. Collinear
neighbours therefore get the perpendicular. In the segment's frame, a point ``P`` has
coordinates ``s = (P - A) . t`` (along the segment) and ``d = (P - A) . n`` (the signed
distance from the segment's line, **positive to the left** of the segment's direction). At
an interior point turning by the signed angle ``theta`` (``atan2(t0 x t1, t0 . t1)``, left
turns positive) the bisector is the line through the point with direction ``n0 + n1``; it
meets the line parallel to segment ``k`` at distance ``d`` at ``s = c_A d`` (start of
segment ``k``, ``c_A = tan(theta / 2)``) and at ``s = L + c_B d`` (end of segment ``k - 1``,
``c_B = -tan(theta / 2)``); perpendiculars have ``c = 0``. So the parallel line through
``P`` is cut by the boundary lines at::

    s_A(d) = c_A d,     s_B(d) = L + c_B d,     d1 = s_B - s_A,     d2 = s - s_A
    X_A = A + d n + s_A t,     X_B = A + d n + s_B t

**Binding** (:func:`bind`): ``segment``, ``d`` and ``r = d2 / d1`` (0 on the first boundary
line, 1 on the second), for the segment whose two boundary lines enclose the point
(``s_A <= s <= s_B``), the one with the smallest ``|d|`` when several do.

**Reconstruction** (:func:`deform`): the same ``s_A``, ``s_B`` on the moved polyline, and
``P' = A' + d n' + s' t'`` with ``s' = (1 - r) s_A' + r s_B'``, i.e. the point at ratio ``r``
along the cut of the line parallel to the moved segment at signed distance ``d``. An unchanged
polyline reproduces every point; a rigid motion of the polyline moves the points rigidly.
Points no segment encloses follow the documented rule of :func:`bind`.

Everything is 2-D (the caller carries the coordinate normal to the polyline's plane). Every
function returns NEW float64 arrays (float32, float64 and integer inputs are accepted), never
modifies its inputs, and raises ``ValueError("<function>: <problem>")`` for bad input.
"""

import math

import numpy as np

from . import _validate

__all__ = [
    "ZERO_LENGTH",
    "FOLD_TOLERANCE",
    "PolylineBinding",
    "boundary_slopes",
    "bind",
    "deform",
]

ZERO_LENGTH = 1e-12
"""A segment no longer than ``ZERO_LENGTH`` times the polyline's extent is zero-length (refused)."""

FOLD_TOLERANCE = 1e-6
"""A turn closer than this (radians) to +-180 degrees is a fold-back (refused)."""

# Point-segment pairs per block of bind: small blocks keep the ~30 temporaries (128 kB each)
# in cache, which measured about twice as fast as blocks of a million pairs.
_PAIR_BLOCK = 1 << 14

# Relative tolerance under which two region distances are a tie (then |d| decides).
_TIE = 1e-9


# ------------------------------------------------------------------------------- validation

def _polyline(value, func, name="polyline", vertex_count=None):
    """Validated float64 ``(M, 2)`` polyline, ``M >= 2`` (or exactly ``vertex_count``)."""
    arr = _validate.as_array(value, func, name)
    if arr.dtype.kind not in "iuf":
        if arr.dtype.kind == "b":
            _validate.fail(func, f"{name} must be numeric, got a boolean array")
        _validate.fail(func, f"{name} must be real numbers, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 2:
        _validate.fail(func, f"{name} must have shape (M, 2), got {arr.shape}")
    if arr.shape[0] < 2:
        _validate.fail(func, f"{name} needs at least 2 points, got {arr.shape[0]}")
    if vertex_count is not None and arr.shape[0] != vertex_count:
        _validate.fail(func, f"{name} must have {vertex_count} points like the bound "
                             f"polyline, got {arr.shape[0]}")
    arr = arr.astype(np.float64, copy=False)
    if not np.isfinite(arr).all():
        _validate.fail(func, f"{name} contains NaN or infinite values")
    return arr


class _Frames:
    """Per-segment frames of a validated polyline: ``A, t, L, cA, cB`` and its extent."""

    __slots__ = ("A", "t", "L", "cA", "cB", "extent")

    def __init__(self, q, func, name="polyline"):
        with np.errstate(over="ignore", invalid="ignore"):
            diff = np.diff(q, axis=0)
            length = np.hypot(diff[:, 0], diff[:, 1])
            extent = float(np.ptp(q, axis=0).max())
        if not (np.isfinite(length).all() and math.isfinite(extent)):
            _validate.fail(func, f"{name} coordinates are too large (segment lengths overflow)")
        short = np.flatnonzero(length <= ZERO_LENGTH * extent)
        if short.size:
            k = int(short[0])
            _validate.fail(func, f"{name} has a zero-length segment {k} (points {k} and "
                                 f"{k + 1} coincide, length {float(length[k]):g}); remove "
                                 f"repeated points")
        t = diff / length[:, None]
        cross = t[:-1, 0] * t[1:, 1] - t[:-1, 1] * t[1:, 0]
        dot = np.einsum("ij,ij->i", t[:-1], t[1:])
        theta = np.arctan2(cross, dot)
        folds = np.flatnonzero(np.abs(theta) > math.pi - FOLD_TOLERANCE)
        if folds.size:
            k = int(folds[0]) + 1
            _validate.fail(func, f"{name} folds back on itself at point {k} (segments {k - 1} "
                                 f"and {k} are antiparallel: the angle bisector is undefined)")
        c = np.tan(0.5 * theta)
        self.A = q[:-1]
        self.t = t
        self.L = length
        self.cA = np.concatenate(([0.0], c))
        self.cB = np.concatenate((-c, [0.0]))
        self.extent = extent


def _frozen(arr):
    arr.flags.writeable = False
    return arr


def _flat(value, func, name, kind):
    arr = _validate.as_array(value, func, name)
    if arr.ndim != 1:
        _validate.fail(func, f"{name} must be 1-dimensional, got shape {arr.shape}")
    if kind == "int":
        if arr.size == 0 and arr.dtype.kind in "iuf":
            return np.zeros(0, dtype=np.int64)
        if arr.dtype.kind not in "iu":
            _validate.fail(func, f"{name} must be integers, got dtype {arr.dtype}")
        return arr.astype(np.int64)
    return np.array(_validate.finite_array(arr, func, name), dtype=np.float64)


# ---------------------------------------------------------------------------------- binding

class PolylineBinding:
    """Points bound to a polyline: segment, signed distance and ratio (SPEC.md section 3).

    ``PolylineBinding(segment, d, r, n_vertices)``: 1-D arrays of one length; ``segment``
    integers in ``0..n_vertices-2``; ``d`` the signed distance from the segment's line
    (positive to the left); ``r = d2 / d1`` (in ``[0, 1]`` for enclosed points; outside that
    range it encodes the documented extrapolation of :func:`bind`); ``n_vertices`` the number
    of polyline points (>= 2). Usually made by :func:`bind`; the constructor lets a binding
    stored elsewhere (e.g. as mesh attributes) be rebuilt. The arrays are copied.

    Attributes (read-only arrays): ``segment`` (N,) int64, ``d`` (N,) float64, ``r`` (N,)
    float64, ``n_vertices``, ``n_segments``, ``n_points`` and ``enclosed`` (N,) bool,
    ``0 <= r <= 1`` (the point lay between its segment's boundary lines at binding).
    """

    def __init__(self, segment, d, r, n_vertices):
        func = "PolylineBinding"
        m = _validate.count(n_vertices, func, "n_vertices")
        if m < 2:
            _validate.fail(func, f"n_vertices must be >= 2, got {m}")
        seg = _flat(segment, func, "segment", "int")
        dd = _flat(d, func, "d", "float")
        rr = _flat(r, func, "r", "float")
        if not seg.size == dd.size == rr.size:
            _validate.fail(func, f"segment, d and r must have one length, got {seg.size}, "
                                 f"{dd.size} and {rr.size}")
        if seg.size and (seg.min() < 0 or seg.max() > m - 2):
            _validate.fail(func, f"segment must be in 0..{m - 2}, got min {seg.min()}, "
                                 f"max {seg.max()}")
        self._set(seg, dd, rr, m)

    @classmethod
    def _make(cls, segment, d, r, n_vertices):
        obj = cls.__new__(cls)
        obj._set(segment, d, r, n_vertices)
        return obj

    def _set(self, segment, d, r, n_vertices):
        self._segment = _frozen(segment)
        self._d = _frozen(d)
        self._r = _frozen(r)
        self._m = n_vertices

    segment = property(lambda self: self._segment,
                       doc="(N,) int64 segment numbers (SPEC.md section 3), read-only.")
    d = property(lambda self: self._d,
                 doc="(N,) signed distances from the segment's line, positive to the left "
                     "(SPEC.md section 3).")
    r = property(lambda self: self._r,
                 doc="(N,) ratios d2 / d1 along the parallel line (SPEC.md section 3).")
    n_vertices = property(lambda self: self._m,
                          doc="Number of polyline points (SPEC.md section 3).")
    n_segments = property(lambda self: self._m - 1,
                          doc="Number of polyline segments (SPEC.md section 3).")
    n_points = property(lambda self: self._segment.shape[0],
                        doc="Number of bound points (SPEC.md section 3).")

    @property
    def enclosed(self):
        """(N,) bool, ``0 <= r <= 1``: between its segment's boundary lines (SPEC.md section 3)."""
        return (self._r >= 0.0) & (self._r <= 1.0)

    def __repr__(self):
        return f"PolylineBinding(n_points={self.n_points}, n_vertices={self._m})"


# ------------------------------------------------------------------------------ functions

def boundary_slopes(polyline):
    """Slopes ``(c_A, c_B)`` of every segment's boundary lines (SPEC.md section 3).

    For segment ``k`` the first boundary line is ``s = c_A[k] d`` and the second
    ``s = L_k + c_B[k] d`` in the segment's frame (``s`` along the segment from its start,
    ``d`` the signed distance, positive to the left). At an interior point turning by the
    signed angle ``theta`` the bisector gives ``c_A = tan(theta/2)`` to the following segment
    and ``c_B = -tan(theta/2)`` to the preceding one; the end perpendiculars give 0 (so do
    collinear neighbours). Returns two new ``(M - 1,)`` float64 arrays. Raises ValueError for
    fewer than 2 points, zero-length segments and fold-backs (see :func:`bind`).
    """
    func = "boundary_slopes"
    fr = _Frames(_polyline(polyline, func), func)
    return fr.cA.copy(), fr.cB.copy()


def _bind_block(p, fr):
    """(segment, d, r) of a block of validated float64 points, vectorised over segments."""
    ax, ay = fr.A[:, 0], fr.A[:, 1]
    tx, ty = fr.t[:, 0], fr.t[:, 1]
    cA, cB, L = fr.cA, fr.cB, fr.L
    rx = p[:, :1] - ax
    ry = p[:, 1:] - ay
    s = rx * tx + ry * ty
    d = ry * tx - rx * ty
    gA = s - cA * d                      # >= 0: past the first boundary line
    gB = (L + cB * d) - s                # >= 0: before the second boundary line
    wA = 1.0 / np.sqrt(1.0 + cA * cA)
    wB = 1.0 / np.sqrt(1.0 + cB * cB)
    dA = gA * wA                         # signed Euclidean distances to the lines
    dB = gB * wB
    # Euclidean distance to the region {gA >= 0, gB >= 0} (a convex strip or sector).
    k_ab = -(1.0 + cA * cB) * wA * wB    # cosine between the two inward normals
    out_a = gA < 0.0
    out_b = gB < 0.0
    parallel = cA == cB
    den = np.where(parallel, 1.0, cA - cB)
    d_apex = np.where(parallel, 0.0, L / den)
    s_apex = cA * d_apex
    apex = np.hypot(s - s_apex, d - d_apex)
    apex = np.where(parallel, np.maximum(-dA, -dB), apex)
    dist = np.where(out_a & ~out_b, np.where(dB - dA * k_ab >= 0.0, -dA, apex), 0.0)
    dist = np.where(out_b & ~out_a, np.where(dA - dB * k_ab >= 0.0, -dB, apex), dist)
    dist = np.where(out_a & out_b, apex, dist)
    # Nearest region; ties (all enclosing segments have distance 0) go to the smallest |d|.
    best = dist.min(axis=1, keepdims=True)
    tied = dist <= best + _TIE * (fr.extent + best)
    seg = np.argmin(np.where(tied, np.abs(d), np.inf), axis=1)
    pick = seg[:, None]

    def take(a):
        return np.take_along_axis(a, pick, axis=1)[:, 0]

    d_k, ga, gb = take(d), take(gA), take(gB)
    length = L[seg]
    inside = (ga >= 0.0) & (gb >= 0.0)
    total = ga + gb
    with np.errstate(divide="ignore", invalid="ignore"):
        r_in = np.where(total > 0.0, ga / total, 0.0)
    use_a = ga < 0.0
    r = np.where(inside, r_in, np.where(use_a, ga / length, 1.0 - gb / length))
    return seg, d_k, r


def bind(points, polyline):
    """Bind 2-D points to a polyline: ``segment``, ``d``, ``r`` (SPEC.md section 3).

    Boundary lines: the angle bisectors at interior polyline points (the perpendicular where
    neighbouring segments are collinear) and the perpendiculars to the end segments at the two
    end points. For segment ``k`` (start ``A``, unit direction ``t``, left normal ``n``,
    length ``L``) a point has ``s = (P - A) . t`` and the signed distance
    ``d = (P - A) . n`` (**positive to the left** of the segment's direction); the parallel
    line through it is cut by the boundary lines at ``s_A = c_A d`` and ``s_B = L + c_B d``
    (see :func:`boundary_slopes`), so ``d1 = s_B - s_A``, ``d2 = s - s_A`` and
    ``r = d2 / d1`` (0 on the first boundary line). Example: polyline (0,0)-(10,0)-(10,10),
    point (5, 2) -> segment 0, ``d = 2``, ``r = 5 / 8 = 0.625`` (the bisector at (10, 0) is
    the line ``x + y = 10``).

    Choice of the segment, for every point:

    * The segment's **region** is the set enclosed by its two boundary lines,
      ``s_A(d) <= s <= s_B(d)`` (a strip, or a sector ending where the two lines cross).
      When several regions contain the point, the segment with the smallest ``|d|`` wins
      (also for self-intersecting polylines; ties go to the lowest segment number).
    * **Uncovered points** (beyond the end perpendiculars, or on the inner side of a sharp
      bend past the crossing of a segment's boundary lines): the segment whose region is
      nearest (Euclidean distance to the region; distances within ``1e-9 (extent +
      distance)`` of the smallest count as ties, again decided by ``|d|``). This is
      continuous at the border of the covered area: just outside a region, the point keeps
      that region's segment.
    * Neighbouring segments join continuously across their shared bisector. Where the
      choice switches between segments that are not neighbours (between overlapping regions,
      e.g. half-way across a U, or between two uncovered areas), a moved polyline can pull
      neighbouring points apart: one segment per point cannot avoid that.
    * Their ``r`` is **extrapolated in units of the segment length**, not of ``d1``
      (which vanishes where the boundary lines cross, and would make moved points fly off):
      beyond the first boundary line ``r = d2 / L < 0``, beyond (only) the second
      ``r = 1 + (s - s_B) / L > 1``, both measured along the parallel line. A point beyond
      both lines (past their crossing) is measured from the first one, so its segment's
      formula switches only once, on the far side of the crossing. :func:`deform` inverts
      this exactly, and it meets the interior formula continuously at ``r = 0`` and
      ``r = 1``.

    Bad polylines: fewer than 2 points, and **zero-length segments are refused** (ValueError
    naming the repeated points; they are not merged, because merging would renumber the
    segments and the moved polyline could not be matched); a segment no longer than
    ``ZERO_LENGTH`` times the polyline's extent (its bounding box's larger side) counts as
    zero-length. A fold-back (a turn within ``FOLD_TOLERANCE`` radians of 180 degrees, where
    the bisector would run along the segments) is refused too. Self-intersecting polylines are accepted.

    ``points``: ``(N, 2)``; ``polyline``: ``(M, 2)``, ``M >= 2``. Returns a
    :class:`PolylineBinding`. Vectorised over points and segments in blocks of 16384
    point-segment pairs (memory stays bounded; a million points and 50 segments take a few
    seconds).
    """
    func = "bind"
    p = _validate.as_f64(_validate.points(points, func, "points", dim=2))
    q = _polyline(polyline, func)
    fr = _Frames(q, func)
    n_pts = p.shape[0]
    k = fr.L.shape[0]
    seg = np.empty(n_pts, dtype=np.int64)
    d = np.empty(n_pts, dtype=np.float64)
    r = np.empty(n_pts, dtype=np.float64)
    rows = max(1, _PAIR_BLOCK // k)
    with np.errstate(over="ignore", invalid="ignore"):
        for a in range(0, n_pts, rows):
            b = min(n_pts, a + rows)
            seg[a:b], d[a:b], r[a:b] = _bind_block(p[a:b], fr)
    if not (np.isfinite(d).all() and np.isfinite(r).all()):
        _validate.fail(func, "binding overflows (points too far from the polyline)")
    return PolylineBinding._make(seg, d, r, q.shape[0])


def deform(binding, polyline):
    """Rebuild bound points from a moved polyline (SPEC.md section 3).

    For each point, on its (moved) segment ``k`` with start ``A'``, unit direction ``t'``,
    left normal ``n'``, length ``L'`` and boundary slopes ``c_A'``, ``c_B'``: the line
    parallel to the segment at signed distance ``d`` is cut by the new boundary lines at
    ``s_A' = c_A' d`` and ``s_B' = L' + c_B' d``, and the point is placed at ratio ``r`` along
    that cut::

        P' = A' + d n' + s' t',     s' = (1 - r) s_A' + r s_B'     (0 <= r <= 1)

    Extrapolated points (see :func:`bind`) use ``s' = s_A' + r L'`` for ``r < 0`` and
    ``s' = s_B' + (r - 1) L'`` for ``r > 1``. The unchanged polyline reproduces every bound
    point (to float64 rounding); a rigid motion (rotation plus translation) of the polyline
    moves the points by the same motion; points across a shared bisector stay continuous
    because both neighbours put them on the same point of the moved bisector.

    ``binding``: a :class:`PolylineBinding`; ``polyline``: ``(binding.n_vertices, 2)``.
    Returns a new ``(N, 2)`` float64 array. Raises ValueError when the moved polyline has a
    zero-length segment or folds back (see :func:`bind`), or for bad input.
    """
    func = "deform"
    if not isinstance(binding, PolylineBinding):
        _validate.fail(func, f"binding must be a PolylineBinding, got "
                             f"{type(binding).__name__}")
    q = _polyline(polyline, func, vertex_count=binding.n_vertices)
    fr = _Frames(q, func)
    k, d, r = binding.segment, binding.d, binding.r
    length = fr.L[k]
    with np.errstate(over="ignore", invalid="ignore"):
        s_a = fr.cA[k] * d
        s_b = length + fr.cB[k] * d
        s = np.where(r < 0.0, s_a + r * length,
                     np.where(r > 1.0, s_b + (r - 1.0) * length, (1.0 - r) * s_a + r * s_b))
        t = fr.t[k]
        normal = np.stack((-t[:, 1], t[:, 0]), axis=1)
        out = fr.A[k] + d[:, None] * normal + s[:, None] * t
    if not np.isfinite(out).all():
        _validate.fail(func, "deformed points overflow (coordinates too large)")
    return out
