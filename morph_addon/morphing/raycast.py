# SPDX-License-Identifier: GPL-3.0-or-later
"""Ray casting from one origin: the farthest hit per ray (techniques §6, star-shaped
sampling).

Internal to :mod:`.star` (its :func:`~.star.ray_mesh_hits` is the public, validated entry
point): the arrays here are already validated float64 vertices ``(N, 3)``, int64 triangles
``(F, 3)``, an origin ``(3,)`` and unit directions ``(K, 3)``.

Every ray is tested with Moller-Trumbore: with ``e1 = v1 - v0``, ``e2 = v2 - v0``,
``n = e1 x e2`` and ``w = o - v0``, ``det = -d . n``, ``u = d . (e2 x w) / det``,
``v = d . (w x e1) / det``, ``t = e2 . (w x e1) / det``; a hit when ``|det| > 1e-12 |n|``,
``u, v >= -1e-9``, ``u + v <= 1 + 1e-9`` and ``t > 0``. :func:`brute_force` tests every
(ray, triangle) pair. :func:`farthest_hits` tests only candidate pairs from a
**central-projection bucket grid**, which is possible because all rays share the origin:

* a ray ``o + t d`` can only hit a triangle if ``d`` lies in the triangle's cone
  ``{sum l_i (v_i - o), l_i >= 0}`` (the hit point ``o + t d`` is a convex combination of
  the vertices); the cone of the triangle enlarged by a barycentric margin
  (``_ENLARGE``, much larger than the test's 1e-9 slack) is what is binned;
* directions are mapped to a cube map: face ``(m, s)`` holds the directions with
  ``s d_m >= |d_j|, |d_k|``, at gnomonic coordinates ``(d_j / (s d_m), d_k / (s d_m))`` in
  ``[-1, 1]^2``, split into ``G x G`` cells;
* a triangle whose vertices lie inside one face, farther from its boundary than the
  enlargement can move them, is binned by the bounding box of their projections, padded
  by the most the enlargement can move a projection (the face region is convex, so the
  whole cone is in it); any other triangle's enlarged cone is clipped against each face's
  four boundary planes (all through the origin): the bounding box of the clipped cone's
  section is the box of its corners inside the face, its edges' crossings of the boundary
  planes and the face corners inside its cone;
* triangles whose plane passes (nearly) through the origin or that are (nearly)
  degenerate have a flat cone where rounding decides the test: they are tested against
  every ray; a triangle whose box covers more cells than its face has rays is tested
  against the rays of that face inside its box.

The candidates are expanded with ``np.repeat`` over CSR offsets of the rays sorted by cell,
tested in blocks of about ``_PAIR_BLOCK`` pairs, and the farthest hit per ray is kept with
``np.maximum.at``. Both paths compute every pair's dot products in one fixed order
(:func:`_dot`), so the result is the brute force's bit for bit: the same arithmetic on
every pair the brute force could count as a hit.
"""

import math

import numpy as np

__all__ = []

# Ray-triangle pairs per block (bounds the temporaries to ~100-200 MB).
_PAIR_BLOCK = 1 << 21

# Barycentric slack of the ray-triangle test: a ray through an edge or a vertex hits both
# (all) neighbouring triangles instead of slipping between them.
_BARY_SLACK = 1e-9

# The triangles are binned enlarged by this barycentric margin (1000 x the slack: rounding
# in the test and in the binning cannot lose a hit) ...
_ENLARGE = 1e-6
# ... and their projected boxes padded by this much in cube-face coordinates.
_PAD = 1e-9
# Membership tolerance (relative) of the clipping tests: loose, so only ever too many cells.
_TOL = 1e-9
# A triangle is tested against every ray when its plane is so close to the origin that
# rounding decides the test: the error of u, v for a ray in its cone is about
# eps |e| |w| reach / |n . w| (|e| its longest edge, reach its farthest vertex from the
# origin), which must stay far below _ENLARGE: |n . w| <= _FLAT_CONE |e| reach^2. This
# also takes in (nearly) degenerate triangles and triangles through the origin.
_FLAT_CONE = 1e-8

# Brute force below this many ray-triangle pairs, or for this few rays.
_BRUTE_PAIRS = 1 << 17
_BRUTE_RAYS = 12

# Cube-map resolution: the median triangle box about _BOX_CELLS cells wide, at most
# _MAX_CELLS cells per triangle (or per ray, if more), and at most _MAX_G cells a side.
_BOX_CELLS = 1.5
_MAX_CELLS = 4.0
_MAX_G = 1024

# The three corners' barycentric coordinates of the enlarged triangle.
_E = _ENLARGE
_CORNERS = np.array([[-_E, -_E], [1.0 + 2.0 * _E, -_E], [-_E, 1.0 + 2.0 * _E]])


def _triangles(v, f, origin):
    """Per-triangle terms of the test: ``n``, ``e2 x w``, ``w x e1`` stacked ``(F, 3, 3)``,
    ``t``'s numerator ``e2 . (w x e1)`` and ``|n|``."""
    v0 = v[f[:, 0]]
    e1 = v[f[:, 1]] - v0
    e2 = v[f[:, 2]] - v0
    w = origin - v0
    terms = np.empty((f.shape[0], 3, 3))
    terms[:, 0] = np.cross(e1, e2)
    terms[:, 1] = np.cross(e2, w)
    terms[:, 2] = np.cross(w, e1)
    tnum = _dot(e2, terms[:, 2])
    nlen = np.linalg.norm(terms[:, 0], axis=1)
    return terms, tnum, nlen, (v0, e1, e2, w)


def _dot(a, b):
    """``a . b`` over the last axis (broadcast), summed in one fixed order so that the
    brute force and the grid compute every pair bit for bit alike."""
    return (a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]) + a[..., 2] * b[..., 2]


def _hit_test(det, uu, vv, tnum, nlen):
    """Moller-Trumbore decision from ``det``, ``d . (e2 x w)``, ``d . (w x e1)``:
    ``(hit mask, t)``."""
    ok = np.abs(det) > 1e-12 * nlen
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        u = uu * inv
        vb = vv * inv
        t = tnum * inv
        hit = ok & (u >= -_BARY_SLACK) & (vb >= -_BARY_SLACK) & (u + vb <= 1.0 + _BARY_SLACK)
    hit &= t > 0.0
    return hit, t


def brute_force(v, f, origin, dirs):
    """Farthest hit distance per ray (NaN for a miss), every (ray, triangle) pair tested."""
    terms, tnum, nlen, _ = _triangles(v, f, origin)
    n, uvec, qvec = terms[:, 0], terms[:, 1], terms[:, 2]
    out = np.full(dirs.shape[0], np.nan)
    block = max(1, _PAIR_BLOCK // max(1, f.shape[0]))
    for a in range(0, dirs.shape[0], block):
        d = dirs[a:a + block, None, :]
        hit, t = _hit_test(-_dot(d, n), _dot(d, uvec), _dot(d, qvec), tnum, nlen)
        dist = np.where(hit, t, -np.inf).max(axis=1)
        out[a:a + block] = np.where(np.isfinite(dist), dist, np.nan)
    return out


# ------------------------------------------------------------------------- cube map

def _ray_cells(dirs, g):
    """Cube-map cell of every direction: ``(cell, face, ci, cj)`` (``cell = face g^2 +
    ci g + cj``, face ``2 m + (d_m < 0)``)."""
    k = dirs.shape[0]
    rows = np.arange(k)
    ad = np.abs(dirs)
    m = np.argmax(ad, axis=1)
    big = ad[rows, m]
    face = 2 * m + (dirs[rows, m] < 0)
    pj = dirs[rows, (m + 1) % 3] / big
    pk = dirs[rows, (m + 2) % 3] / big
    ci = _cell_index(pj, g)
    cj = _cell_index(pk, g)
    return face * (g * g) + ci * g + cj, face, ci, cj


def _cell_index(coordinate, g):
    """Cell index along one cube-face axis of coordinates in ``[-1, 1]`` (clamped)."""
    with np.errstate(invalid="ignore"):
        idx = np.floor((np.clip(coordinate, -1.0, 1.0) + 1.0) * (0.5 * g))
    return np.clip(idx, 0, g - 1).astype(np.int64)


def _enlarged(v0, e1, e2, w):
    """The enlarged triangles' corners relative to the origin, ``(F, 3, 3)``."""
    a = -w
    return (a[:, None, :] + _CORNERS[None, :, 0, None] * e1[:, None, :]
            + _CORNERS[None, :, 1, None] * e2[:, None, :])


def _vertex_faces(a):
    """Cube face of every vertex ``a`` (relative to the origin) and its place there:
    ``(face, h, margin, pj, pk)`` with ``h = |a_m|``, ``margin = h - max(|a_j|, |a_k|)``
    (>= 0; how far inside the face) and the projections ``a_j / h``, ``a_k / h``."""
    rows = np.arange(a.shape[0])
    ad = np.abs(a)
    m = np.argmax(ad, axis=1)
    h = ad[rows, m]
    xj, xk = a[rows, (m + 1) % 3], a[rows, (m + 2) % 3]
    margin = h - np.maximum(np.abs(xj), np.abs(xk))
    safe = np.where(h > 0.0, h, 1.0)
    return 2 * m + (a[rows, m] < 0), h, margin, xj / safe, xk / safe


def _clipped_boxes(p, face):
    """Projected boxes on cube face ``face`` of the cones of the triangles ``p`` (F, 3, 3)
    clipped to that face; ``lo > hi`` where a cone misses the face."""
    m, sign = face // 2, 1.0 - 2.0 * (face % 2)
    j, k = (m + 1) % 3, (m + 2) % 3
    count = p.shape[0]
    pts, valid = [], []

    def inside(x, skip=None):
        h, xj, xk = sign * x[..., m], x[..., j], x[..., k]
        scale = _TOL * _norm(x)
        g = (h - xj, h + xj, h - xk, h + xk)
        ok = h > 0.0
        for index, value in enumerate(g):
            if index != skip:
                ok &= value >= -scale
        return ok, g

    ok, g_vertex = inside(p)                          # vertices in the face
    pts.append(p)
    valid.append(ok)
    for a, b in ((0, 1), (1, 2), (2, 0)):             # edges across the boundary planes
        pa, pb = p[:, a], p[:, b]
        for plane in range(4):
            ga, gb = g_vertex[plane][:, a], g_vertex[plane][:, b]
            cross = (ga * gb <= 0.0) & (ga != gb)
            with np.errstate(divide="ignore", invalid="ignore"):
                lam = np.where(cross, ga / np.where(cross, ga - gb, 1.0), 0.0)
            x = pa + lam[:, None] * (pb - pa)
            ok, _ = inside(x, skip=plane)
            pts.append(x[:, None])
            valid.append((cross & ok)[:, None])
    c12, c20, c01 = (np.cross(p[:, 1], p[:, 2]), np.cross(p[:, 2], p[:, 0]),
                     np.cross(p[:, 0], p[:, 1]))
    orient = np.sign(np.einsum("ij,ij->i", p[:, 0], c12))     # the sign of det[p0 p1 p2]
    scale = _TOL * math.sqrt(3.0) * _norm(np.stack((c12, c20, c01), 1))
    for sj in (-1.0, 1.0):                           # face corners inside the cone
        for sk in (-1.0, 1.0):
            corner = np.zeros(3)
            corner[m], corner[j], corner[k] = sign, sj, sk
            s = np.stack((c12 @ corner, c20 @ corner, c01 @ corner), axis=1) * orient[:, None]
            ok = (s >= -scale).all(axis=1)
            pts.append(np.broadcast_to(corner, (count, 1, 3)))
            valid.append(ok[:, None])
    pts = np.concatenate(pts, axis=1)
    valid = np.concatenate(valid, axis=1)
    h = sign * pts[..., m]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        pj = np.clip(pts[..., j] / np.where(valid, h, 1.0), -1.0, 1.0)
        pk = np.clip(pts[..., k] / np.where(valid, h, 1.0), -1.0, 1.0)
    return (np.where(valid, pj, np.inf).min(axis=1), np.where(valid, pj, -np.inf).max(axis=1),
            np.where(valid, pk, np.inf).min(axis=1), np.where(valid, pk, -np.inf).max(axis=1))


def _norm(x):
    """Euclidean norms over the last axis (of length 3)."""
    return np.sqrt(x[..., 0] ** 2 + x[..., 1] ** 2 + x[..., 2] ** 2)


def _min3(x):
    return np.minimum(np.minimum(x[:, 0], x[:, 1]), x[:, 2])


def _max3(x):
    return np.maximum(np.maximum(x[:, 0], x[:, 1]), x[:, 2])


def _boxes(v, f, origin, e1, e2, w, longest, rest):
    """(triangle, face, box) entries of the triangles ``rest``: their boxes on every face
    their (enlarged) cones reach, in face coordinates ``(tri, face, lo_j, hi_j, lo_k,
    hi_k)``.

    ``longest`` is ``max(|e1|, |e2|)`` per triangle. A triangle whose enlarged corners stay
    inside its vertices' common face is binned by its vertices' projections: each corner
    moves by at most ``delta = 3 _ENLARGE longest``, which moves a projection by at most
    ``2 delta / (h - delta)``, the pad of its box. Any other triangle is clipped against
    every face (:func:`_clipped_boxes`)."""
    face, h, margin, pj, pk = _vertex_faces(v - origin)
    fr = f[rest]
    fv = face[fr]
    delta = (3.0 * _ENLARGE * (1.0 + 1e-6)) * longest[rest]
    hv = h[fr]
    low = _min3(hv)
    strict = ((fv[:, 0] == fv[:, 1]) & (fv[:, 1] == fv[:, 2])
              & (_min3(margin[fr]) > 2.0 * delta + 1e-12 * _max3(hv)) & (low > 2.0 * delta))
    tri_s, fs = rest[strict], fr[strict]
    pad = 2.0 * delta[strict] / (low[strict] - delta[strict]) + _PAD
    bj, bk = pj[fs], pk[fs]
    boxes = [(tri_s, fv[strict, 0], _min3(bj) - pad, _max3(bj) + pad, _min3(bk) - pad,
              _max3(bk) + pad)]
    others = rest[~strict]
    if others.size:
        q = _enlarged(v[f[others, 0]], e1[others], e2[others], w[others])
        for side in range(6):
            # only cones with a corner in front of the face (s x_m > 0) can reach it
            near = np.flatnonzero(((1.0 - 2.0 * (side % 2)) * q[:, :, side // 2] > 0.0)
                                  .any(axis=1))
            lo_j, hi_j, lo_k, hi_k = _clipped_boxes(q[near], side)
            keep = (lo_j <= hi_j) & (lo_k <= hi_k)
            boxes.append((others[near[keep]], np.full(int(keep.sum()), side, dtype=np.int64),
                          lo_j[keep] - _PAD, hi_j[keep] + _PAD, lo_k[keep] - _PAD,
                          hi_k[keep] + _PAD))
    return tuple(np.concatenate(parts) for parts in zip(*boxes))


def _grid_size(boxes, triangles, rays):
    """Cells per cube-face side: the median box about ``_BOX_CELLS`` cells wide, at most
    ``_MAX_CELLS`` cells per triangle or per ray, and at most ``_MAX_G``."""
    _, _, lo_j, hi_j, lo_k, hi_k = boxes
    extent = np.maximum(np.clip(hi_j, -1, 1) - np.clip(lo_j, -1, 1),
                        np.clip(hi_k, -1, 1) - np.clip(lo_k, -1, 1))
    typical = float(np.median(extent)) if extent.size else 2.0
    g = 2.0 * _BOX_CELLS / max(typical, 1e-9)
    g = min(g, math.sqrt(_MAX_CELLS * max(triangles, rays) / 6.0), _MAX_G)
    return int(max(1, round(g)))


def _cells(boxes, g):
    """Boxes in cube-face coordinates -> cell ranges ``(tri, face, i0, i1, j0, j1)``."""
    tri, face, lo_j, hi_j, lo_k, hi_k = boxes
    return (tri, face, _cell_index(lo_j, g), _cell_index(hi_j, g), _cell_index(lo_k, g),
            _cell_index(hi_k, g))


# ------------------------------------------------------------------------- casting

class _Best:
    """The farthest hit so far per ray (-inf: none), and the per-pair test."""

    def __init__(self, dirs, terms, tnum, nlen):
        self.dirs, self.terms, self.tnum, self.nlen = dirs, terms, tnum, nlen
        self.t = np.full(dirs.shape[0], -np.inf)

    def pairs(self, rays, tris):
        if rays.size == 0:
            return
        dots = _dot(self.terms[tris], self.dirs[rays][:, None, :])
        hit, t = _hit_test(-dots[:, 0], dots[:, 1], dots[:, 2], self.tnum[tris],
                           self.nlen[tris])
        np.maximum.at(self.t, rays[hit], t[hit])


def _chunks(sizes, limit):
    """Bounds ``[(a, b), ...]`` splitting ``sizes`` into runs of total about ``limit``
    (a run is never empty; a single size above the limit makes a run of its own)."""
    if sizes.size == 0:
        return []
    ends = np.cumsum(sizes)
    cuts = np.searchsorted(ends, np.arange(limit, int(ends[-1]), limit)) + 1
    bounds = np.unique(np.concatenate(([0], cuts, [sizes.size])))
    return list(zip(bounds[:-1].tolist(), bounds[1:].tolist()))


def _cast_cells(best, entries, order, starts, counts, g):
    """Pairs of every small-box entry with the rays of each cell of its box."""
    tri, face, i0, i1, j0, j1 = entries
    base = face * (g * g) + i0 * g + j0
    di, dj = i1 - i0, j1 - j0

    def cast(cell, ctri):
        rc = counts[cell]
        keep = rc > 0
        cell, rc, ctri = cell[keep], rc[keep], ctri[keep]
        for c, d in _chunks(rc, _PAIR_BLOCK):
            m = rc[c:d]
            first = np.repeat(starts[cell[c:d]] - (np.cumsum(m) - m), m)
            best.pairs(order[first + np.arange(int(m.sum()))], np.repeat(ctri[c:d], m))

    small = (di <= 1) & (dj <= 1)            # most boxes: up to 2 x 2 cells, no repeat
    use = np.stack((small, small & (dj > 0), small & (di > 0), small & (di > 0) & (dj > 0)),
                   axis=1)
    cast((base[:, None] + np.array([0, 1, g, g + 1]))[use],
         np.broadcast_to(tri[:, None], use.shape)[use])
    large = np.flatnonzero(~small)
    width = dj[large] + 1
    ncell = (di[large] + 1) * width
    for a, b in _chunks(ncell, _PAIR_BLOCK):
        n = ncell[a:b]
        own = np.repeat(np.arange(a, b), n)
        local = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        cast(base[large[own]] + (local // width[own]) * g + local % width[own],
             tri[large[own]])


def _cast_boxes(best, entries, ray_face, ray_ci, ray_cj):
    """Pairs of every big-box entry with the rays of its face inside its box."""
    tri, face, i0, i1, j0, j1 = entries
    for side in range(6):
        mine = np.flatnonzero(face == side)
        rays = np.flatnonzero(ray_face == side)
        if mine.size == 0 or rays.size == 0:
            continue
        ci, cj = ray_ci[rays], ray_cj[rays]
        step = max(1, _PAIR_BLOCK // rays.size)
        for a in range(0, mine.size, step):
            e = mine[a:a + step]
            inside = ((ci >= i0[e, None]) & (ci <= i1[e, None])
                      & (cj >= j0[e, None]) & (cj <= j1[e, None]))
            which, ray = np.nonzero(inside)
            best.pairs(rays[ray], tri[e][which])


def _cast_all(best, tris, k):
    """Pairs of the triangles ``tris`` with every ray."""
    step = max(1, _PAIR_BLOCK // k)
    for a in range(0, tris.size, step):
        t = tris[a:a + step]
        best.pairs(np.tile(np.arange(k), t.size), np.repeat(t, k))


def farthest_hits(v, f, origin, dirs):
    """Farthest hit distance per ray ``origin + t dirs`` (NaN for a miss).

    The same result as :func:`brute_force` (the same test on every pair it could count),
    from candidate pairs of a cube-map bucket grid around the origin (module docstring);
    brute force for small inputs.
    """
    k, count = dirs.shape[0], f.shape[0]
    if k * count <= _BRUTE_PAIRS or k <= _BRUTE_RAYS:
        return brute_force(v, f, origin, dirs)
    terms, tnum, nlen, parts = _triangles(v, f, origin)
    v0, e1, e2, w = parts
    longest = np.maximum(_norm(e1), _norm(e2))
    reach = _max3(_norm(v - origin)[f])
    plane = np.abs(np.einsum("ij,ij->i", terms[:, 0], w))
    flat = ~(plane > _FLAT_CONE * longest * reach * reach)
    best = _Best(dirs, terms, tnum, nlen)
    _cast_all(best, np.flatnonzero(flat), k)
    rest = np.flatnonzero(~flat)
    if rest.size:
        boxes = _boxes(v, f, origin, e1, e2, w, longest, rest)
        g = _grid_size(boxes, count, k)
        cell, ray_face, ray_ci, ray_cj = _ray_cells(dirs, g)
        order = np.argsort(cell, kind="stable")
        counts = np.bincount(cell, minlength=6 * g * g)
        starts = np.cumsum(counts) - counts
        entries = _cells(boxes, g)
        tri, face, i0, i1, j0, j1 = entries
        ncell = (i1 - i0 + 1) * (j1 - j0 + 1)
        on_face = np.bincount(ray_face, minlength=6)
        big = ncell > on_face[face]
        _cast_cells(best, tuple(x[~big] for x in entries), order, starts, counts, g)
        _cast_boxes(best, tuple(x[big] for x in entries), ray_face, ray_ci, ray_cj)
    return np.where(np.isfinite(best.t), best.t, np.nan)
