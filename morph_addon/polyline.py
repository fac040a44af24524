# SPDX-License-Identifier: GPL-3.0-or-later
"""Polyline deformation (techniques §3).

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
(``s_A <= s <= s_B``), the one with the smallest ``|d|`` when several do. A spatial index
(a quadtree over the points) tests only the segments that can win, with the result of
testing them all.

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
    "bind_cost",
    "deform",
]

ZERO_LENGTH = 1e-12
"""A segment no longer than ``ZERO_LENGTH`` times the polyline's extent is zero-length (refused)."""

FOLD_TOLERANCE = 1e-6
"""A turn closer than this (radians) to +-180 degrees is a fold-back (refused)."""

# Point-segment pairs per block of bind: small blocks keep the ~30 temporaries (128 kB each)
# in cache, which measured about twice as fast as blocks of a million pairs.
_PAIR_BLOCK = 1 << 14

# Points per block of deform (the gathered constants stay in cache).
_DEFORM_BLOCK = 1 << 16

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
    """Points bound to a polyline: segment, signed distance and ratio (techniques §3).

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
        self._segment = _validate.frozen(segment)
        self._d = _validate.frozen(d)
        self._r = _validate.frozen(r)
        self._m = n_vertices

    segment = property(lambda self: self._segment,
                       doc="(N,) int64 segment numbers (techniques §3), read-only.")
    d = property(lambda self: self._d,
                 doc="(N,) signed distances from the segment's line, positive to the left "
                     "(techniques §3).")
    r = property(lambda self: self._r,
                 doc="(N,) ratios d2 / d1 along the parallel line (techniques §3).")
    n_vertices = property(lambda self: self._m,
                          doc="Number of polyline points (techniques §3).")
    n_segments = property(lambda self: self._m - 1,
                          doc="Number of polyline segments (techniques §3).")
    n_points = property(lambda self: self._segment.shape[0],
                        doc="Number of bound points (techniques §3).")

    @property
    def enclosed(self):
        """(N,) bool, ``0 <= r <= 1``: between its segment's boundary lines (techniques §3)."""
        return (self._r >= 0.0) & (self._r <= 1.0)

    def __repr__(self):
        return f"PolylineBinding(n_points={self.n_points}, n_vertices={self._m})"


# ------------------------------------------------------------------------------ functions

def boundary_slopes(polyline):
    """Slopes ``(c_A, c_B)`` of every segment's boundary lines (techniques §3).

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


# ------------------------------------------------------------------- the indexed search
#
# bind() gives every point the segment that the exhaustive rule of _bind_block picks, but
# tests only the segments that can win.  The points are sorted along a Morton (Z-order)
# curve and cut into chunks; each chunk is a quadtree whose cells are the points' own
# bounding boxes.  For a cell (centre c, half-diagonal h) and a segment k, every quantity
# the rule compares is bounded over the cell by its value at c plus or minus h: the signed
# distances to the lines and |d| are 1-Lipschitz, the Euclidean distance to the region is
# 1-Lipschitz and is a lower bound of the rule's region distance, and the rule's region
# distance is at most the distance to the crossing of the two boundary lines (and equals
# the Euclidean distance where no point of the cell lies beyond both lines).  A segment is
# dropped from a cell when, for every point of the cell, (1) its region distance exceeds the
# tie tolerance of an upper bound of the smallest region distance (then it is neither the
# nearest region nor tied with it), or (2) its |d| exceeds the largest |d| of a band of
# consecutive candidate regions covering the cell (see _band_bound).  The leaves are
# evaluated exactly, with the operations of _bind_block, on the remaining candidates, so
# the winner's segment, d and r are the same bits.  Rule (2) assumes that the region
# covering a point is tied in floating point; each leaf point checks that its winner is
# tied (distance <= _TIE * extent) with |d| within the bound, which makes the dropped
# segments provably worse, and a point failing the check (possible only through rounding
# on a band's inner bisectors) is searched exhaustively.  Every bound carries a slack of
# _SLACK times the magnitudes involved, far above float64 rounding.

_CHUNK = 1 << 15          # points per chunk (progress is reported between chunks)
_EVAL_BLOCK = 1 << 14     # point-segment pairs per vectorised block (cache sized)
_LEAF_POINTS = 4          # a cell with this many points or fewer is evaluated exactly
_LEAF_PAIRS = 32         # ... and one with at most this many point-segment pairs
_CODE_BITS = 26           # bits per axis of the Morton code (2 * 26 < 53: exact in float64)
_SLACK = 1e-12            # relative slack of every bound (float64 rounding is ~1e-15)
_HUGE = 1e100             # beyond this coordinate magnitude the exhaustive search is used
_EXHAUSTIVE_PAIRS = 1 << 16   # problems this small (points x segments) are searched exhaustively
_PAIR_BYTES = 360         # temporaries per pair in a block (about 45 float64 values)
_LEVEL_BYTES = 130        # per pair of a quadtree level (bounds, masks, candidate lists)
_TESTS_PER_POINT = 40     # bind_cost's estimate of the tests per point of the index


_DENSE = 10               # rows of the segment table gathered for every pair


def _segment_table(fr):
    """(13, K) per-segment constants, computed with exactly the operations of _bind_block
    (the last three rows, used only where a crossing's distance is needed: d_apex, s_apex,
    parallel)."""
    cA, cB, L = fr.cA, fr.cB, fr.L
    wA = 1.0 / np.sqrt(1.0 + cA * cA)
    wB = 1.0 / np.sqrt(1.0 + cB * cB)
    k_ab = -(1.0 + cA * cB) * wA * wB
    parallel = cA == cB
    den = np.where(parallel, 1.0, cA - cB)
    d_apex = np.where(parallel, 0.0, L / den)
    s_apex = cA * d_apex
    return np.stack((fr.A[:, 0], fr.A[:, 1], fr.t[:, 0], fr.t[:, 1], L, cA, cB, wA, wB,
                     k_ab, d_apex, s_apex, parallel.astype(np.float64)))


def _pair_terms(px, py, g):
    """The per-pair quantities of _bind_block (same operations, so the same bits) for
    points ``px, py`` and gathered segment constants ``g`` (rows of _segment_table). The
    distance to the crossing (``apex``, a hypot) is computed only where it is used."""
    ax, ay, tx, ty, L, cA, cB, wA, wB, k_ab = g
    rx = px - ax
    ry = py - ay
    s = rx * tx + ry * ty
    d = ry * tx - rx * ty
    gA = s - cA * d
    gB = (L + cB * d) - s
    dA = gA * wA
    dB = gB * wB
    out_a = gA < 0.0
    out_b = gB < 0.0
    only_a = out_a & ~out_b
    only_b = out_b & ~out_a
    both = out_a & out_b
    proj_a = dB - dA * k_ab >= 0.0
    proj_b = dA - dB * k_ab >= 0.0
    dist = np.where(only_a, -dA, 0.0)
    dist = np.where(only_b, -dB, dist)
    need = (only_a & ~proj_a) | (only_b & ~proj_b) | both
    return d, gA, gB, dA, dB, dist, need, s


def _apex(mask, s, d, dA, dB, tab, seg):
    """The rule's distance to the crossing of the boundary lines where ``mask``."""
    k = seg[mask]
    apex = np.hypot(s[mask] - tab[11, k], d[mask] - tab[10, k])
    return np.where(tab[12, k] != 0.0, np.maximum(-dA[mask], -dB[mask]), apex)


def _ratio(ga, gb, length):
    """r of _bind_block from the chosen pair's gA, gB and the segment length."""
    inside = (ga >= 0.0) & (gb >= 0.0)
    total = ga + gb
    with np.errstate(divide="ignore", invalid="ignore"):
        r_in = np.where(total > 0.0, ga / total, 0.0)
    use_a = ga < 0.0
    return np.where(inside, r_in, np.where(use_a, ga / length, 1.0 - gb / length))


def _cell_bounds(cx, cy, h, g, scale, tab, seg):
    """Bounds over a cell (centre, half-diagonal) of one segment's quantities, per pair:
    lower and upper bounds of the rule's region distance, lower and upper bounds of |d|,
    and whether the cell lies wholly on the inner side of the first / second boundary line.

    At the centre: ``euclid`` is the Euclidean distance to the region (``max(-dA, -dB, 0)``
    where the nearest point is the projection on a boundary line, else the distance to the
    lines' crossing); the rule's distance is ``euclid`` except beyond both lines of a sector,
    where it is the crossing's distance (never smaller, and never larger than it anywhere).
    """
    ax, ay, tx, ty, L, cA, cB, wA, wB, k_ab = g
    rx = cx - ax
    ry = cy - ay
    s = rx * tx + ry * ty
    d = ry * tx - rx * ty
    dA = (s - cA * d) * wA
    dB = ((L + cB * d) - s) * wB
    base = scale + h
    margin = h + _SLACK * base
    in_a = dA >= margin
    in_b = dB >= margin
    out = np.maximum(np.maximum(-dA, -dB), 0.0)
    valid = ((dA < 0.0) & (dB - dA * k_ab >= 0.0)) | ((dB < 0.0) & (dA - dB * k_ab >= 0.0))
    valid |= out == 0.0
    parallel = cA == cB
    one_side = parallel | in_a | in_b
    apex = out.copy()
    wanted = ~(valid & one_side) & ~parallel
    if wanted.any():
        k = seg[wanted]
        apex[wanted] = np.hypot(s[wanted] - tab[11, k], d[wanted] - tab[10, k])
    euclid = np.where(valid, out, apex)
    upper = np.where(one_side, euclid, apex)
    upper = np.where(in_a & in_b, 0.0, upper + h + _SLACK * (base + upper))
    lower = euclid - h - _SLACK * (base + euclid)
    absd = np.abs(d)
    spread = h + _SLACK * (base + absd)
    return lower, upper, absd - spread, absd + spread, in_a, in_b


def _segment_starts(counts):
    starts = np.zeros(counts.size, dtype=np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    return starts


def _expand(starts, counts):
    """Concatenated ``arange(starts[i], starts[i] + counts[i])``."""
    total = int(counts.sum())
    offsets = _segment_starts(counts)
    return np.repeat(starts - offsets, counts) + np.arange(total, dtype=np.int64)


_BAND = 5                 # bands of up to 2**_BAND consecutive segments


def _band_bound(cand, starts, d_hi, in_a, in_b):
    """Per cell, the smallest over bands of the largest upper bound ``d_hi`` of |d| in the
    band (infinity when there is none). A band is a run ``a..b`` of consecutive candidate
    segments with the cell inside the first boundary line of ``a`` and the second one of
    ``b``: the union of the regions ``a..b`` covers the intersection of those two
    half-planes (walking from ``a``, a point leaves a region only across its second line,
    into the next region), so a point of the cell lies in one of them. The band ending at
    the first ``b`` of each stretch of ``in_b`` is tried, from the last ``a`` before it."""
    n = cand.size
    out = np.full(starts.size, np.inf)
    run = np.ones(n, dtype=bool)
    run[1:] = cand[1:] != cand[:-1] + 1
    run[starts] = True
    b_pos = in_b.copy()
    b_pos[1:] &= ~in_b[:-1] | run[1:]
    b_pos = np.flatnonzero(b_pos)
    a_pos = np.flatnonzero(in_a)
    if not (b_pos.size and a_pos.size):
        return out
    runs = np.flatnonzero(run)
    k = np.searchsorted(a_pos, b_pos, side="right") - 1
    ok = k >= 0
    b_pos, a = b_pos[ok], a_pos[k[ok]]
    start = runs[np.searchsorted(runs, b_pos, side="right") - 1]
    span = b_pos - a
    ok = (a >= start) & (span < (1 << _BAND))
    b_pos, a, span = b_pos[ok], a[ok], span[ok]
    if not b_pos.size:
        return out
    top = d_hi[b_pos].copy()
    for off in range(1, int(span.max()) + 1):
        m = np.flatnonzero(span >= off)
        top[m] = np.maximum(top[m], d_hi[b_pos[m] - off])
    cell = np.searchsorted(starts, b_pos, side="right") - 1
    np.minimum.at(out, cell, top)
    return out


def _prune(cx, cy, h, counts, cand, tab, scale, extent):
    """Mask of the candidates (grouped by cell, ``counts`` per cell) that can still win,
    and per cell the |d| bound used to drop covered segments (infinity when none)."""
    n_pairs = cand.size
    cxr = np.repeat(cx, counts)
    cyr = np.repeat(cy, counts)
    hr = np.repeat(h, counts)
    lower = np.empty(n_pairs)
    upper = np.empty(n_pairs)
    d_lo = np.empty(n_pairs)
    d_hi = np.empty(n_pairs)
    in_a = np.empty(n_pairs, dtype=bool)
    in_b = np.empty(n_pairs, dtype=bool)
    for a in range(0, n_pairs, _EVAL_BLOCK):
        b = min(n_pairs, a + _EVAL_BLOCK)
        seg = cand[a:b]
        lower[a:b], upper[a:b], d_lo[a:b], d_hi[a:b], in_a[a:b], in_b[a:b] = _cell_bounds(
            cxr[a:b], cyr[a:b], hr[a:b], np.take(tab[:_DENSE], seg, axis=1), scale, tab, seg)
    starts = _segment_starts(counts)
    best = np.minimum.reduceat(upper, starts)          # >= the smallest region distance
    tie = best + _TIE * (extent + best)
    tie = tie + _SLACK * (scale + h + tie)
    enclosing = _band_bound(cand, starts, d_hi, in_a, in_b)
    # Written as "not (provably worse)" so that a NaN bound never drops a segment.
    keep = ~((lower > np.repeat(tie, counts)) | (d_lo > np.repeat(enclosing, counts)))
    return keep, enclosing


def _evaluate(xs, ys, pts, cstart, ccount, limit, cand, tab, extent, seg_out, d_out, r_out):
    """Exact rule of _bind_block for points ``pts`` over their cells' candidates. Returns
    the points whose result is not certified (their winner is not tied with distance
    <= _TIE * extent and |d| <= ``limit``, the bound used to drop covered segments)."""
    n = pts.size
    failed = []
    if not n:
        return failed
    pair_end = np.cumsum(ccount)
    a = 0
    while a < n:
        # As many points as fit in a block of pairs (at least one).
        base = pair_end[a - 1] if a else 0
        b = int(np.searchsorted(pair_end, base + _EVAL_BLOCK, side="right"))
        b = min(n, max(b, a + 1))
        counts = ccount[a:b]
        owner = np.repeat(np.arange(b - a, dtype=np.int64), counts)
        seg = cand[_expand(cstart[a:b], counts)]
        p = pts[a:b]
        g = np.take(tab[:_DENSE], seg, axis=1)
        d, gA, gB, dA, dB, dist, need, s = _pair_terms(np.repeat(xs[p], counts),
                                                       np.repeat(ys[p], counts), g)
        if need.any():
            dist[need] = _apex(need, s, d, dA, dB, tab, seg)
        starts = _segment_starts(counts)
        best = np.minimum.reduceat(dist, starts)[owner]
        tied = dist <= best + _TIE * (extent + best)
        key = np.where(tied, np.abs(d), np.inf)
        smallest = np.minimum.reduceat(key, starts)[owner]
        # Candidates are in increasing segment order: the first smallest key is argmin's.
        index = np.arange(key.size, dtype=np.int64)
        pick = np.minimum.reduceat(np.where(key == smallest, index, key.size), starts)
        pick = np.minimum(pick, key.size - 1)
        chosen = seg[pick]
        seg_out[p] = chosen
        d_k = d[pick]
        d_out[p] = d_k
        r_out[p] = _ratio(gA[pick], gB[pick], tab[4, chosen])
        lim = limit[a:b]
        bad = ~((dist[pick] <= _TIE * extent) & (np.abs(d_k) <= lim)) & (lim < np.inf)
        if bad.any():
            failed.append(p[bad])
        a = b
    return failed


def _bind_chunk(xs, ys, codes, tab, fr, scale, seg_out, d_out, r_out):
    """Bind one Morton-ordered chunk of points with the quadtree search."""
    n = xs.size
    k = tab.shape[1]
    extent = fr.extent
    xe = np.append(xs, 0.0)
    ye = np.append(ys, 0.0)
    lo = np.zeros(1, dtype=np.int64)
    hi = np.full(1, n, dtype=np.int64)
    counts = np.full(1, k, dtype=np.int64)
    limit = np.full(1, np.inf)
    cand = np.arange(k, dtype=np.int64)
    failed = []
    while lo.size:
        ends = np.empty(2 * lo.size, dtype=np.int64)
        ends[0::2] = lo
        ends[1::2] = hi
        x0 = np.minimum.reduceat(xe, ends)[0::2]
        x1 = np.maximum.reduceat(xe, ends)[0::2]
        y0 = np.minimum.reduceat(ye, ends)[0::2]
        y1 = np.maximum.reduceat(ye, ends)[0::2]
        cx = 0.5 * (x0 + x1)
        cy = 0.5 * (y0 + y1)
        h = 0.5 * np.hypot(x1 - x0, y1 - y0)
        keep, enclosing = _prune(cx, cy, h, counts, cand, tab, scale, extent)
        limit = np.fmin(limit, enclosing)
        kept = np.concatenate(([0], np.cumsum(keep)))
        cstart = _segment_starts(counts)
        counts = kept[cstart + counts] - kept[cstart]
        cand = cand[keep]
        cstart = _segment_starts(counts)
        size = hi - lo
        empty = counts == 0     # impossible (the winner always stays); searched exhaustively
        if empty.any():
            failed.append(_expand(lo[empty], size[empty]))
            full = ~empty
            lo, hi, size, limit = lo[full], hi[full], size[full], limit[full]
            counts, cstart = counts[full], cstart[full]
        leaf = ((counts <= 1) | (size <= _LEAF_POINTS) | (codes[lo] == codes[hi - 1])
                | (size * counts <= _LEAF_PAIRS))
        if leaf.any():
            sizes = size[leaf]
            pts = _expand(lo[leaf], sizes)
            failed += _evaluate(xs, ys, pts, np.repeat(cstart[leaf], sizes),
                                np.repeat(counts[leaf], sizes), np.repeat(limit[leaf], sizes),
                                cand, tab, extent, seg_out, d_out, r_out)
        split = ~leaf
        if not split.any():
            break
        lo, hi, size = lo[split], hi[split], size[split]
        counts, cstart, limit = counts[split], cstart[split], limit[split]
        # Children: the quadtree cells one level below the cell's common code prefix.
        diff = (codes[lo] ^ codes[hi - 1]).astype(np.float64)
        shift = 2 * ((np.frexp(diff)[1].astype(np.int64) - 1) // 2)
        pts = _expand(lo, size)
        parent = np.repeat(np.arange(lo.size, dtype=np.int64), size)
        key = codes[pts] >> shift[parent]
        first = np.ones(pts.size, dtype=bool)
        first[1:] = (key[1:] != key[:-1]) | (parent[1:] != parent[:-1])
        child_lo = pts[first]
        child_parent = parent[first]
        child_hi = np.empty_like(child_lo)
        child_hi[:-1] = child_lo[1:]
        last = np.ones(child_lo.size, dtype=bool)
        last[:-1] = child_parent[1:] != child_parent[:-1]
        child_hi[last] = hi[child_parent[last]]
        child_counts = counts[child_parent]
        cand = cand[_expand(cstart[child_parent], child_counts)]
        lo, hi, counts = child_lo, child_hi, child_counts
        limit = limit[child_parent]
    if failed:
        # Not certified (float rounding at a band's inner bisectors): search exhaustively.
        p = np.concatenate(failed)
        pts = np.stack((xs[p], ys[p]), axis=1)
        for a in range(0, p.size, max(1, _PAIR_BLOCK // k)):
            b = min(p.size, a + max(1, _PAIR_BLOCK // k))
            q = p[a:b]
            seg_out[q], d_out[q], r_out[q] = _bind_block(pts[a:b], fr)
    return sum(f.size for f in failed)


def _spread(v):
    """Bits of ``v`` (< 2**26) moved to the even positions of an int64."""
    v = (v | (v << 16)) & 0x0000FFFF0000FFFF
    v = (v | (v << 8)) & 0x00FF00FF00FF00FF
    v = (v | (v << 4)) & 0x0F0F0F0F0F0F0F0F
    v = (v | (v << 2)) & 0x3333333333333333
    return (v | (v << 1)) & 0x5555555555555555


def _morton(p):
    """Morton (Z-order) codes of points on a square grid over their bounding box."""
    lo = p.min(axis=0)
    span = float((p.max(axis=0) - lo).max())
    top = (1 << _CODE_BITS) - 1
    scale = top / span if span > 0.0 else 0.0
    cells = np.clip(((p - lo) * scale).astype(np.int64), 0, top)
    return _spread(cells[:, 0]) | (_spread(cells[:, 1]) << 1)


def _bind_indexed(p, fr, scale, progress=None):
    """(segment, d, r) of validated float64 points with the quadtree search."""
    n = p.shape[0]
    seg = np.empty(n, dtype=np.int64)
    d = np.empty(n, dtype=np.float64)
    r = np.empty(n, dtype=np.float64)
    if not n:
        return seg, d, r
    tab = _segment_table(fr)
    codes = _morton(p)
    order = np.argsort(codes, kind="stable")
    codes = codes[order]
    xs = p[order, 0]
    ys = p[order, 1]

    def run(a):
        b = min(n, a + _CHUNK)
        s_c = np.empty(b - a, dtype=np.int64)
        d_c = np.empty(b - a)
        r_c = np.empty(b - a)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            _bind_chunk(xs[a:b], ys[a:b], codes[a:b], tab, fr, scale, s_c, d_c, r_c)
        where = order[a:b]
        seg[where], d[where], r[where] = s_c, d_c, r_c
        return b

    for a in range(0, n, _CHUNK):
        b = run(a)
        if progress is not None:
            progress(b / n)
    return seg, d, r


def _bind_exhaustive(p, fr, progress=None):
    """(segment, d, r) testing every segment for every point (_bind_block in blocks)."""
    n_pts = p.shape[0]
    k = fr.L.shape[0]
    seg = np.empty(n_pts, dtype=np.int64)
    d = np.empty(n_pts, dtype=np.float64)
    r = np.empty(n_pts, dtype=np.float64)
    rows = max(1, _PAIR_BLOCK // k)
    report = max(rows, _CHUNK)
    for a in range(0, n_pts, rows):
        b = min(n_pts, a + rows)
        seg[a:b], d[a:b], r[a:b] = _bind_block(p[a:b], fr)
        if progress is not None and (b == n_pts or b // report != a // report):
            progress(b / n_pts)
    return seg, d, r


def bind(points, polyline, progress=None):
    """Bind 2-D points to a polyline: ``segment``, ``d``, ``r`` (techniques §3).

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
      nearest (distances within ``1e-9 (extent + distance)`` of the smallest count as ties,
      again decided by ``|d|``). The distance to a region is the Euclidean distance, except
      for a point beyond both of a sector's boundary lines (past their crossing), where it is
      the distance to the crossing. This is continuous at the border of the covered area:
      just outside a region, the point keeps that region's segment.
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

    **Cost.** The result is exactly (bit for bit) that of testing every segment for every
    point, but only the segments that can win are tested: the points are sorted along a
    Z-order curve and, in chunks of 32768, put in a quadtree
    whose cells keep only the segments not provably beaten for every point of the cell (by
    bounds of the distances over the cell, and by bands of consecutive regions covering the
    cell); a point whose result the bounds do not certify is searched exhaustively. The
    work per point grows with the number of segments near it within the spacing of the
    points, not with ``M``: a million points and a 10,000-point curve take seconds, and
    memory stays bounded (tens of MB per chunk besides the ``N``-sized arrays); see
    :func:`bind_cost`. Tiny problems and coordinates beyond ``1e100`` are searched
    exhaustively.

    ``points``: ``(N, 2)``; ``polyline``: ``(M, 2)``, ``M >= 2``. ``progress``: optional
    callable receiving the fraction done (0..1, a float) between chunks; any exception it
    raises (e.g. to cancel) propagates, and nothing is left half-made. Returns a
    :class:`PolylineBinding`.
    """
    func = "bind"
    p = _validate.as_f64(_validate.points(points, func, "points", dim=2))
    q = _polyline(polyline, func)
    if progress is not None:
        _validate.callable_(progress, func, "progress")
    fr = _Frames(q, func)
    n_pts = p.shape[0]
    k = fr.L.shape[0]
    scale = float(np.abs(q).max())
    if n_pts:
        scale = max(scale, float(np.abs(p).max()))
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if n_pts * k <= _EXHAUSTIVE_PAIRS or k == 1 or not scale <= _HUGE:
            seg, d, r = _bind_exhaustive(p, fr, progress)
        else:
            seg, d, r = _bind_indexed(p, fr, scale, progress)
    if not (np.isfinite(d).all() and np.isfinite(r).all()):
        _validate.fail(func, "binding overflows (points too far from the polyline)")
    return PolylineBinding._make(seg, d, r, q.shape[0])


def bind_cost(n_points, n_polyline):
    """Estimated cost of :func:`bind` for ``n_points`` points and an ``n_polyline``-point
    polyline: ``(work, peak_bytes)``, two ints.

    ``work`` counts point-segment tests (each some 40 numpy element operations; machine
    independent: bench/polyline_bind.py measures what one costs). The exhaustive
    search of tiny problems makes ``n_points x (n_polyline - 1)`` of them; the indexed one
    about ``_TESTS_PER_POINT`` per point (measured 14 to 110 with 10,000-point curves over
    grids of 262k and 1M points: more where the segments are much shorter than the spacing
    of the points) plus every segment a few times per chunk of 32768 points.
    ``peak_bytes`` is the memory bind allocates besides its input: about 90 bytes per point
    (the Morton codes, the sorted copy, the result) plus the temporaries of one quadtree
    level of one chunk (measured 60 to 100 MB at most). Estimates, meant to warn before a
    long bind, not limits.
    """
    func = "bind_cost"
    n = _validate.count(n_points, func, "n_points")
    m = _validate.count(n_polyline, func, "n_polyline")
    if m < 2:
        _validate.fail(func, f"n_polyline must be >= 2, got {m}")
    k = m - 1
    if n * k <= _EXHAUSTIVE_PAIRS or k == 1:
        return int(n * k), int(80 * n + _PAIR_BYTES * min(n * k, max(_PAIR_BLOCK, k)))
    chunks = -(-n // _CHUNK)
    work = n * min(k, _TESTS_PER_POINT) + chunks * k * 8
    level = _LEVEL_BYTES * min(n, _CHUNK) * min(k, _TESTS_PER_POINT // 2)
    return int(work), int(90 * n + level + _PAIR_BYTES * max(_EVAL_BLOCK, k))


def deform(binding, polyline):
    """Rebuild bound points from a moved polyline (techniques §3).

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
    # One gather of the per-segment constants (rows stay contiguous), then the formula.
    table = np.stack((fr.A[:, 0], fr.A[:, 1], fr.t[:, 0], fr.t[:, 1], fr.L, fr.cA, fr.cB))
    out = np.empty((k.shape[0], 2))
    with np.errstate(over="ignore", invalid="ignore"):
        for a in range(0, k.shape[0], _DEFORM_BLOCK):
            b = min(k.shape[0], a + _DEFORM_BLOCK)
            ax, ay, tx, ty, length, ca, cb = np.take(table, k[a:b], axis=1)
            dd, rr = d[a:b], r[a:b]
            s_a = ca * dd
            s_b = length + cb * dd
            s = np.where(rr < 0.0, s_a + rr * length,
                         np.where(rr > 1.0, s_b + (rr - 1.0) * length,
                                  (1.0 - rr) * s_a + rr * s_b))
            out[a:b, 0] = ax + dd * -ty + s * tx
            out[a:b, 1] = ay + dd * tx + s * ty
    if not np.isfinite(out).all():
        _validate.fail(func, "deformed points overflow (coordinates too large)")
    return out
