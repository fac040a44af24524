# SPDX-License-Identifier: GPL-3.0-or-later
"""Blend spaces: blend-shape weights from a position in a 1D or 2D parameter space
(techniques §0, blend shapes).

techniques §0 mixes the targets ``T_i`` of one object with its base ``B`` by weights ``w_i``::

    P = B + sum_i w_i (T_i - B)                                               (techniques §0)

A *blend space* places every target at a point ``p_i`` of a parameter space and derives the
weights from one control position ``q`` there:

* **2D** (:func:`triangulate`, :func:`weights`): the target points are triangulated
  (Delaunay: no point lies inside a triangle's circumcircle) and ``q`` gets the barycentric
  coordinates of the triangle containing it. For the triangle ``(a, b, c)`` with signed area
  ``A = cross(b - a, c - a)``::

      w_a = cross(b - q, c - q) / A,  w_b = cross(c - q, a - q) / A,  w_c = cross(a - q, b - q) / A

  and every other target weighs 0. The weights are >= 0, sum to 1, reproduce target ``i``
  exactly at ``p_i`` (``w = e_i``), are linear inside each triangle and continuous across
  edges (two triangles agree on their common edge).
* **1D** (:func:`weights_1d`): targets at positions ``x_i`` along a line; between two
  neighbours ``x_j < x_(j+1)`` the weights are ``1 - t`` and ``t`` with
  ``t = (x - x_j) / (x_(j+1) - x_j)`` (piecewise linear).

**Decision (outside):** a position outside the convex hull of the target points is clamped to
the *nearest point of the hull* and gets that point's weights (in 1D: ``x`` is clipped to
``[min x_i, max x_i]``). The weights therefore stay non-negative and continuous everywhere,
and moving the control far away never extrapolates a shape. (A 2D query farther than 1e8
times the points' extent from them is first pulled radially to that distance, to keep the
arithmetic exact enough; this is still continuous.)

**Decision (collinear 2D sets):** when all 2D points lie on one line (within
``COLLINEAR_TOLERANCE`` of the set's extent) there is no triangle: :func:`triangulate` returns
an empty ``(0, 3)`` array and :func:`weights` falls back to the 1D rule along that line. This
is the same nearest-hull-point rule, since the hull of a collinear set is a segment.

Refused with ``ValueError("<function>: <problem>")``: fewer than 2 points, more than
``MAX_POINTS``, non-finite or too large (> 1e75) coordinates, and duplicate points (closer
than ``DUPLICATE_TOLERANCE`` times the extent: two targets at one place have no defined mix).
Weights are float64; nothing is modified in place. :func:`mix` applies techniques §0 to vertex
arrays, :func:`default_layout` gives the starting points a user can then move.
"""

import math

import numpy as np

from . import _validate

__all__ = [
    "MAX_POINTS",
    "DUPLICATE_TOLERANCE",
    "COLLINEAR_TOLERANCE",
    "is_collinear",
    "triangulate",
    "weights",
    "weights_1d",
    "mix",
    "default_layout",
]

MAX_POINTS = 256
"""Most target points of one blend space (the triangulation is O(K^2) Python steps)."""

DUPLICATE_TOLERANCE = 1e-9
"""Points closer than this times the extent of the set are duplicates (refused)."""

COLLINEAR_TOLERANCE = 1e-9
"""A 2D set whose points all lie within this times its extent of one line is collinear."""

# Twice the area, in the normalised coordinates (extent 1), at or below which a triangle is
# degenerate (a sliver).
_SLIVER = 1e-12
# Normalised queries are pulled radially to this distance from the centre of the points'
# bounding box (keeps squared distances well inside float64 precision; see the module doc).
_FAR = 1e8
# Query-triangle pairs per block of `weights` (bounds temporaries to a few MB).
_BLOCK = 1 << 16


# ------------------------------------------------------------------------------ validation

def _points(points, func, dim):
    """Validated float64 target points: (K, 2) for dim 2, (K,) for dim 1."""
    arr = _validate.as_array(points, func, "points" if dim == 2 else "positions")
    name = "points" if dim == 2 else "positions"
    if dim == 2:
        arr = _validate.points(arr, func, name, dim=2)
    else:
        arr = _validate.finite_array(arr, func, name, ndim=1)
    arr = _validate.as_f64(arr)
    k = arr.shape[0]
    if k < 2:
        _validate.fail(func, f"a blend space needs at least 2 {name}, got {k}")
    if k > MAX_POINTS:
        _validate.fail(func, f"at most {MAX_POINTS} {name} are supported, got {k}")
    if float(np.abs(arr).max()) > _validate.MAX_COORDINATE:
        _validate.fail(func, f"{name} are too large (|coordinate| > "
                             f"{_validate.MAX_COORDINATE:g})")
    return arr


def _frame(pts):
    """(centre, scale) normalising a (K, 2) set to extent 1 around its centroid."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = lo / 2.0 + hi / 2.0
    scale = float((hi - lo).max())
    return centre, scale


def _normalise(x, centre, scale):
    """(x - centre) / scale, computed without overflow; queries farther than _FAR extents
    are pulled radially to _FAR (the same function for points and queries, so a query equal
    to a point normalises to exactly the same numbers)."""
    d = x - centre
    m = np.abs(d).max(axis=-1, keepdims=True)
    unit = d / np.where(m > 0.0, m, 1.0)
    with np.errstate(over="ignore"):
        size = m / scale
    size = np.minimum(size, _FAR)
    return unit * size


def _check_duplicates(pts, func, name):
    """pts ((K, 2) or (K,)) normalised to extent 1: refuse two points closer than
    DUPLICATE_TOLERANCE."""
    if pts.ndim == 1:
        dist = np.abs(pts[:, None] - pts[None, :])
    else:
        diff = pts[:, None, :] - pts[None, :, :]
        dist = np.sqrt((diff * diff).sum(axis=-1))
    np.fill_diagonal(dist, np.inf)
    i, j = np.unravel_index(int(np.argmin(dist)), dist.shape)
    if dist[i, j] <= DUPLICATE_TOLERANCE:
        a, b = sorted((int(i), int(j)))
        _validate.fail(func, f"{name} {a} and {b} coincide (duplicate points: two targets "
                             "at one place have no defined mix)")


def _prepared(points, func):
    """Validated points -> (original float64 (K,2), normalised (K,2), centre, scale)."""
    pts = _points(points, func, 2)
    centre, scale = _frame(pts)
    if not scale > 0.0:
        _validate.fail(func, "all points coincide (duplicate points)")
    norm = _normalise(pts, centre, scale)
    _check_duplicates(norm, func, "points")
    return pts, norm, centre, scale


def _line(norm):
    """(origin index, unit direction, max distance from the line) of the line through the
    two points of the set that are farthest apart."""
    diff = norm[:, None, :] - norm[None, :, :]
    d2 = (diff * diff).sum(axis=-1)
    i, j = np.unravel_index(int(np.argmax(d2)), d2.shape)
    u = (norm[j] - norm[i]) / math.sqrt(float(d2[i, j]))
    rel = norm - norm[i]
    off = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
    return int(i), u, float(off.max())


def is_collinear(points):
    """True when the 2D ``points`` (K, 2) all lie on one line, within COLLINEAR_TOLERANCE of
    their extent (techniques §0, blend space: such a set is blended in 1D along its line)."""
    _, norm, _, _ = _prepared(points, "is_collinear")
    return _line(norm)[2] <= COLLINEAR_TOLERANCE


# --------------------------------------------------------------------------- triangulation
#
# The combinatorial steps (sweep, flips) use exact orientation and in-circle predicates on
# the normalised float coordinates, converted exactly to Python integers (every float is an
# integer times a power of two): no tolerance can disagree with the sort order, so the
# result is always a valid triangulation (no overlaps, no holes) however nearly collinear or
# cocircular the points are.

def _orient(a, b, c):
    """> 0 when a, b, c turn counter-clockwise (twice the signed area; exact for ints)."""
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _in_circle(a, b, c, d):
    """> 0 when d lies inside the circumcircle of the counter-clockwise triangle abc."""
    adx, ady = a[0] - d[0], a[1] - d[1]
    bdx, bdy = b[0] - d[0], b[1] - d[1]
    cdx, cdy = c[0] - d[0], c[1] - d[1]
    return ((adx * adx + ady * ady) * (bdx * cdy - cdx * bdy)
            - (bdx * bdx + bdy * bdy) * (adx * cdy - cdx * ady)
            + (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady))


def _exact(norm):
    """The float coordinates as integers over one common power-of-two denominator."""
    ratios = [float(v).as_integer_ratio() for v in norm.ravel()]
    shift = max(den.bit_length() - 1 for _, den in ratios)
    ints = [num << (shift - (den.bit_length() - 1)) for num, den in ratios]
    return [(ints[2 * i], ints[2 * i + 1]) for i in range(len(ints) // 2)]


def _sweep(norm, pts):
    """Any triangulation of the distinct, not collinear points (``pts`` exact): sorted by x
    then y, each point lies strictly outside the hull of the previous ones and is joined to
    the hull edges it sees. Triangles counter-clockwise."""
    order = [int(i) for i in np.lexsort((norm[:, 1], norm[:, 0]))]
    first, second = order[0], order[1]
    k = 2
    while _orient(pts[first], pts[second], pts[order[k]]) == 0:
        k += 1                                  # the first points lie on one line
    chain, apex = order[:k], order[k]           # the chain is sorted along its line
    if _orient(pts[chain[0]], pts[chain[-1]], pts[apex]) < 0:
        chain = chain[::-1]
    tris = [(chain[i], chain[i + 1], apex) for i in range(len(chain) - 1)]
    hull = chain + [apex]                       # counter-clockwise
    for v in order[k + 1:]:
        q = pts[v]
        n = len(hull)
        visible = [_orient(pts[hull[i]], pts[hull[(i + 1) % n]], q) < 0 for i in range(n)]
        start = next(i for i in range(n) if visible[i] and not visible[i - 1])
        i = start
        while visible[i % n]:
            tris.append((hull[i % n], v, hull[(i + 1) % n]))
            i += 1
        # hull[start] .. hull[i] are joined to v; the ones between leave the hull
        keep_first, keep_last = hull[start % n], hull[i % n]
        at = hull.index(keep_last)
        rotated = hull[at:] + hull[:at]         # starts at keep_last
        hull = rotated[:rotated.index(keep_first) + 1] + [v]
    return tris


def _lawson(tris, pts):
    """Flip edges until every interior edge is locally Delaunay (Lawson's algorithm: the
    vertex opposite an edge lies outside the other triangle's circumcircle)."""
    tris = [list(t) for t in tris]
    edges = {}

    def link(t):
        a, b, c = tris[t]
        for e in ((a, b), (b, c), (c, a)):
            edges.setdefault(frozenset(e), set()).add(t)

    def unlink(t):
        a, b, c = tris[t]
        for e in ((a, b), (b, c), (c, a)):
            edges[frozenset(e)].discard(t)

    for t in range(len(tris)):
        link(t)
    stack = [e for e, ts in edges.items() if len(ts) == 2]
    while stack:
        e = stack.pop()
        owners = edges.get(e)
        if owners is None or len(owners) != 2:
            continue
        t1, t2 = sorted(owners)
        tri1 = tris[t1]
        # rotate t1 to (a, b, c) with the edge a -> b; t2 then holds b -> a and d
        while frozenset((tri1[0], tri1[1])) != e:
            tri1 = tri1[1:] + tri1[:1]
        a, b, c = tri1
        d = next(x for x in tris[t2] if x not in e)
        if _in_circle(pts[a], pts[b], pts[c], pts[d]) <= 0:
            continue
        # d inside the circumcircle: the quad a, d, b, c is strictly convex, flip to c - d
        unlink(t1)
        unlink(t2)
        tris[t1], tris[t2] = [a, d, c], [d, b, c]
        link(t1)
        link(t2)
        edges.pop(e, None)
        stack.extend(frozenset(x) for x in ((a, d), (d, b), (b, c), (c, a)))
    return tris


def triangulate(points):
    """Delaunay triangulation of the blend-space target points (techniques §0, blend space).

    ``points`` (K, 2), 2 <= K <= MAX_POINTS, finite, no duplicates. Returns (T, 3) int64
    vertex indices, each triangle counter-clockwise, covering the convex hull of the points;
    no point lies strictly inside a triangle's circumcircle (where four or more points are
    cocircular, e.g. points on a circle or a grid, any of the valid choices is returned).
    Collinear points have no triangle: the result is empty (0, 3) and :func:`weights` then
    interpolates along their line (1D).

    Method: a sweep triangulation (points sorted by x then y, each joined to the hull edges
    it sees) made Delaunay by Lawson's edge flips, with exact predicates on coordinates
    normalised to extent 1. Slivers (twice the area <= 1e-12 of the extent squared, left
    where a point lies within round-off of the segment between two others) are dropped.
    """
    func = "triangulate"
    _, norm, _, _ = _prepared(points, func)
    if _line(norm)[2] <= COLLINEAR_TOLERANCE:
        return np.zeros((0, 3), dtype=np.int64)
    pts = _exact(norm)
    tris = _lawson(_sweep(norm, pts), pts)
    # Slivers (a point within round-off of an edge between two others, e.g. on the hull
    # boundary) cover no area and would make barycentrics meaningless: drop them.
    tris = [t for t in tris if _orient(norm[t[0]], norm[t[1]], norm[t[2]]) > _SLIVER]
    out = np.array(tris, dtype=np.int64).reshape(-1, 3)
    # canonical: each row starts at its smallest index (same cyclic order), rows sorted
    shift = np.argmin(out, axis=1)
    rows = np.arange(len(out))[:, None]
    out = out[rows, (shift[:, None] + np.arange(3)) % 3]
    return out[np.lexsort(out.T[::-1])]


# ---------------------------------------------------------------------------------- weights

def _queries(query, func):
    """(Q, 2) float64 queries and whether a single (2,) query was given."""
    arr = _validate.as_array(query, func, "query")
    single = arr.ndim == 1
    if single:
        arr = arr.reshape(1, -1)
    arr = _validate.as_f64(_validate.points(arr, func, "query", dim=2))
    if arr.size and float(np.abs(arr).max()) > _validate.MAX_COORDINATE:
        _validate.fail(func, f"query is too large (|coordinate| > {_validate.MAX_COORDINATE:g})")
    return arr, single


def _triangles(triangles, k, norm, func):
    arr = _validate.as_array(triangles, func, "triangles")
    if arr.size == 0 and arr.ndim <= 2 and (arr.ndim < 2 or arr.shape[1] in (0, 3)):
        return np.zeros((0, 3), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        _validate.fail(func, f"triangles must have shape (T, 3), got {arr.shape}")
    if arr.dtype.kind not in "iu":
        _validate.fail(func, f"triangles must be integer indices, got dtype {arr.dtype}")
    if arr.min() < 0 or arr.max() >= k:
        _validate.fail(func, f"triangles contain indices outside [0, {k})")
    arr = arr.astype(np.int64)
    if ((arr[:, 0] == arr[:, 1]) | (arr[:, 1] == arr[:, 2]) | (arr[:, 0] == arr[:, 2])).any():
        _validate.fail(func, "a triangle repeats a vertex")
    a, b, c = norm[arr[:, 0]], norm[arr[:, 1]], norm[arr[:, 2]]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    if (np.abs(area) <= _SLIVER).any():
        bad = int(np.flatnonzero(np.abs(area) <= _SLIVER)[0])
        _validate.fail(func, f"triangle {bad} is degenerate (its points are collinear)")
    return arr


def _weights_line(s, x):
    """Piecewise-linear weights of sorted-or-not 1D positions s (K,) at x (Q,), clamped."""
    k = s.shape[0]
    order = np.argsort(s, kind="stable")
    ss = s[order]
    x = np.clip(x, ss[0], ss[-1])
    j = np.clip(np.searchsorted(ss, x, side="right") - 1, 0, k - 2)
    lo, hi = ss[j], ss[j + 1]
    gap = hi - lo
    t = np.clip((x - lo) / np.where(gap > 0.0, gap, 1.0), 0.0, 1.0)
    out = np.zeros((x.shape[0], k), dtype=np.float64)
    rows = np.arange(x.shape[0])
    out[rows, order[j]] = 1.0 - t
    out[rows, order[j + 1]] += t
    return out


def _cross(ux, uy, vx, vy):
    return ux * vy - uy * vx


def _weights_triangles(norm, tris, q):
    """Barycentric weights of the nearest point of the triangulated region (see module)."""
    k = norm.shape[0]
    out = np.zeros((q.shape[0], k), dtype=np.float64)
    a, b, c = norm[tris[:, 0]], norm[tris[:, 1]], norm[tris[:, 2]]
    ux, uy, vx, vy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1], c[:, 0] - a[:, 0], c[:, 1] - a[:, 1]
    area = _cross(ux, uy, vx, vy)
    corners = (a, b, c)
    block = max(1, _BLOCK // len(tris))
    for start in range(0, q.shape[0], block):
        qx = q[start:start + block, 0:1]
        qy = q[start:start + block, 1:2]
        # The module's formula, written relative to corner a (r = q - a) so that far queries
        # keep their precision: w_b = cross(r, c - a) / A, w_c = cross(b - a, r) / A,
        # w_a = 1 - w_b - w_c. Exact at the corners (r = 0, b - a or c - a).
        rx, ry = qx - a[:, 0], qy - a[:, 1]
        lam_b = _cross(rx, ry, vx, vy) / area
        lam_c = _cross(ux, uy, rx, ry) / area
        lam = np.stack([1.0 - lam_b - lam_c, lam_b, lam_c], axis=-1)      # (Qb, T, 3)
        inside = (lam >= 0.0).all(axis=-1)
        # Outside a triangle: its nearest boundary point (edge i runs corner i -> i + 1).
        best_d2, best_t = None, None
        for i in range(3):
            u, v = corners[i], corners[(i + 1) % 3]
            ex, ey = v[:, 0] - u[:, 0], v[:, 1] - u[:, 1]
            t = np.clip(((qx - u[:, 0]) * ex + (qy - u[:, 1]) * ey) / (ex * ex + ey * ey),
                        0.0, 1.0)
            dx, dy = u[:, 0] + t * ex - qx, u[:, 1] + t * ey - qy
            d2 = dx * dx + dy * dy
            if best_d2 is None:
                best_d2, best_t, best_e = d2, t, np.zeros(d2.shape, dtype=np.int64)
            else:
                closer = d2 < best_d2
                best_d2 = np.where(closer, d2, best_d2)
                best_t = np.where(closer, t, best_t)
                best_e = np.where(closer, i, best_e)
        dist = np.where(inside, 0.0, best_d2)
        tri = np.argmin(dist, axis=1)                             # nearest triangle
        rows = np.arange(len(tri))
        w = np.zeros((len(tri), 3), dtype=np.float64)
        hit = inside[rows, tri]
        w[hit] = lam[rows[hit], tri[hit]]
        miss = ~hit
        e = best_e[rows[miss], tri[miss]]
        t = best_t[rows[miss], tri[miss]]
        rm = np.flatnonzero(miss)
        w[rm, e] = 1.0 - t
        w[rm, (e + 1) % 3] = t
        total = w.sum(axis=1, keepdims=True)
        w /= np.where(total > 0.0, total, 1.0)
        block_out = out[start:start + block]
        for i in range(3):
            block_out[rows, tris[tri, i]] = w[:, i]
    return out


def weights(points, triangles, query):
    """Blend weights at ``query`` in a 2D blend space (techniques §0, barycentric interpolation).

    ``points`` (K, 2) target points, ``triangles`` (T, 3) from :func:`triangulate` (an empty
    array for a collinear set), ``query`` (2,) or (Q, 2). Returns (K,) or (Q, K) float64
    weights ``w_i`` for ``P = B + sum_i w_i (T_i - B)``: the barycentric coordinates
    ``w_a = cross(b - q, c - q) / cross(b - a, c - a)`` (and cyclically) in the triangle
    containing q, 0 for the other targets. They are >= 0, sum to 1, equal ``e_i`` exactly at
    ``points[i]``, are linear in each triangle and continuous. Outside the triangulated region
    (the convex hull for :func:`triangulate`'s triangles) q is clamped to its nearest point
    (Decision, module doc). With no triangles the points must be collinear: the weights are
    :func:`weights_1d`'s along their line, with the same clamping to the segment.
    """
    func = "weights"
    pts, norm, centre, scale = _prepared(points, func)
    tris = _triangles(triangles, len(pts), norm, func)
    q, single = _queries(query, func)
    qn = _normalise(q, centre, scale)
    if len(tris) == 0:
        origin, u, off = _line(norm)
        if off > COLLINEAR_TOLERANCE:
            _validate.fail(func, "no triangles, but the points are not collinear "
                                 "(use triangulate(points))")
        rel, relq = norm - norm[origin], qn - norm[origin]
        out = _weights_line(rel @ u, relq @ u)
    else:
        out = _weights_triangles(norm, tris, qn)
    # A query on a target point: exactly that target (the formula already gives it; this
    # also covers a point that is not a vertex of the given triangles).
    same = (qn[:, None, :] == norm[None, :, :]).all(axis=-1)
    hit = same.any(axis=1)
    if hit.any():
        out[hit] = same[hit].astype(np.float64)
    return out[0] if single else out


def weights_1d(positions, x):
    """Blend weights at ``x`` in a 1D blend space (techniques §0, piecewise-linear interpolation).

    ``positions`` (K,) target positions (any order, no duplicates), ``x`` a number or (Q,).
    Between the neighbours ``x_j < x_(j+1)`` around x the weights are ``1 - t`` and ``t``,
    ``t = (x - x_j) / (x_(j+1) - x_j)``; all others are 0. Outside ``[min, max]`` x is
    clamped to the nearest end (Decision, module doc). Returns (K,) for a number, (Q, K) for
    an array, float64, >= 0, summing to 1, ``e_i`` exactly at ``positions[i]``.
    """
    func = "weights_1d"
    s = _points(positions, func, 1)
    extent = float(s.max() - s.min())
    if not extent > 0.0:
        _validate.fail(func, "all positions coincide (duplicate points)")
    _check_duplicates((s - s.min()) / extent, func, "positions")
    arr = _validate.as_array(x, func, "x")
    single = arr.ndim == 0
    xs = _validate.finite_array(arr.reshape(-1) if single else arr, func, "x", ndim=1)
    if xs.size and float(np.abs(xs).max()) > _validate.MAX_COORDINATE:
        _validate.fail(func, f"x is too large (|x| > {_validate.MAX_COORDINATE:g})")
    out = _weights_line(s, xs)
    same = xs[:, None] == s[None, :]
    hit = same.any(axis=1)
    if hit.any():
        out[hit] = same[hit].astype(np.float64)
    return out[0] if single else out


# ------------------------------------------------------------------------------------- mix

def mix(co, offsets, w):
    """techniques §0: ``co + sum_i w_i offsets_i`` with ``offsets_i = T_i - B`` (the blend shapes).

    ``co`` (N, 3) the points the mix is added to (the base B itself gives
    ``B + sum_i w_i (T_i - B)``), ``offsets`` (K, N, 3), ``w`` (K,). Targets of weight 0 are
    skipped. Returns a new array in ``co``'s float type (float32 stays float32)."""
    func = "mix"
    pts = _validate.points(co, func, "co")
    off = _validate.as_array(offsets, func, "offsets")
    if off.dtype.kind not in "iuf":
        _validate.fail(func, f"offsets must be real numbers, got dtype {off.dtype}")
    if off.ndim != 3 or off.shape[1:] != pts.shape:
        _validate.fail(func, f"offsets must have shape (K, {pts.shape[0]}, 3), got {off.shape}")
    if not np.isfinite(off).all():
        _validate.fail(func, "offsets contain NaN or infinite values")
    ws = _validate.finite_array(w, func, "w", ndim=1)
    if ws.shape[0] != off.shape[0]:
        _validate.fail(func, f"w has {ws.shape[0]} weights for {off.shape[0]} offsets")
    dtype = _validate.working(pts).dtype
    out = np.array(pts, dtype=dtype)
    scratch = np.empty(out.shape, dtype=dtype)
    with np.errstate(over="ignore", invalid="ignore"):
        for i in np.flatnonzero(ws):
            # in the working type: a float32 mix stays float32 (no float64 temporaries)
            np.multiply(off[i], dtype.type(ws[i]), out=scratch, casting="unsafe")
            out += scratch
    return _validate.finite_result(out, func)


def default_layout(count, dimensions=2, centre_first=True):
    """Starting points of ``count`` blend-space targets (techniques §0), (count, 2); the
    user moves them afterwards.

    1D: ``(i, 0)`` for i = 0 .. count - 1 (evenly spaced along X). 2D: on the unit circle at
    angles ``2 pi i / n`` from +X; with ``centre_first`` the first target (the base, by
    convention) sits at the centre (0, 0) and the others around it."""
    func = "default_layout"
    n = _validate.count(count, func, "count")
    if n < 1 or n > MAX_POINTS:
        _validate.fail(func, f"count must be in 1..{MAX_POINTS}, got {n}")
    if isinstance(dimensions, (bool, np.bool_)) or not isinstance(
            dimensions, (int, np.integer)) or int(dimensions) not in (1, 2):
        _validate.fail(func, f"dimensions must be 1 or 2, got {dimensions!r}")
    if dimensions == 1:
        return np.column_stack([np.arange(n, dtype=np.float64), np.zeros(n)])
    out = np.zeros((n, 2), dtype=np.float64)
    ring = out[1:] if centre_first else out
    m = len(ring)
    if m:
        angle = 2.0 * np.pi * np.arange(m) / m
        ring[:, 0], ring[:, 1] = np.cos(angle), np.sin(angle)
        ring[np.abs(ring) < 1e-15] = 0.0
    return out
