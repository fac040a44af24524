# SPDX-License-Identifier: GPL-3.0-or-later
"""Common topology of two sphere-mapped meshes: the overlay (techniques §6, "Mapping to
a sphere"; Kent, Carlson and Parent 1992, Alexa 2002).

Both objects are given with an embedding of their vertices on the unit sphere that covers
the sphere once without fold-overs (every spherical triangle ``(a, b, c)`` positive,
``det[a, b, c] = a . (b x c) > 0``, total area ``4 pi``). The common topology is the
**overlay** of the two spherical triangulations: the arrangement of the edges of A and of
B as great-circle arcs, with a vertex at every vertex of A, every vertex of B and every
crossing of an A edge with a B edge. Each of its faces is the (convex) intersection of one
triangle of A with one triangle of B; it is triangulated without new vertices.

Every vertex ``x`` of the overlay is mapped back onto both objects. Inside a triangle
``(a, b, c)`` of A (sphere points of the vertices ``i, j, k``) its position on A is

    x_A = (w_a A_i + w_b A_j + w_c A_k) / (w_a + w_b + w_c),
    w_a = det[x, b, c],  w_b = det[a, x, c],  w_c = det[a, b, x]

(the central projection of the sphere onto the triangle's plane: great-circle arcs go to
straight lines), on an A edge ``(a0, a1)`` the same with ``x = w_0 a0 + w_1 a1``, and A's
own vertices map to themselves; likewise on B. Every face lies in one triangle of A and
one of B, so ``(1 - t) points_a + t points_b`` is A's surface exactly at ``t = 0`` and B's
at ``t = 1``.

Construction (vectorised; the walks run in lock step):

1. each B vertex is located in A's triangulation (a walk along the great circle from the
   nearest triangle centroid to the point; a triangle contains ``p`` when ``n_k . p >= 0``
   for the unit normals ``n_k`` of its three sides); a B vertex closer than ``SNAP`` times
   the local edge length to an A vertex is merged with it (moved onto it), one close to an
   A edge is moved onto that edge's great circle (a move that would fold a B triangle over
   is not made);
2. each A vertex is located in B's (moved) triangulation; one close to a B edge lies on it:
   A's map never moves, the B edge is split there into two arcs (bent by less than the
   tolerance);
3. every piece of B edge, a great-circle arc between two such nodes ``p, q``, is walked
   through A's triangles from the one it leaves ``p`` through to the one holding ``q`` (all
   arcs in lock step): with ``n = p x q`` and ``s_k = n . v_k`` the arc leaves a triangle
   through the side ``(v_k, v_k+1)`` with ``s_k < 0 <= s_k+1``; the crossing is
   ``x = (a0 x a1) x n`` (on the side of ``a0 + a1``), normalised;
4. the A edges and B arcs, split at the points on them, form a planar graph; the half-edges
   at each vertex are sorted by angle in its tangent plane and the faces are the cycles of
   ``next(u -> v) = the edge clockwise before (v -> u) at v``; each face is cut into a fan
   from the corner that maximises its smallest triangle quality ``det / sum |edge|^2``.

The result is checked (Euler characteristic 2, every triangle positive on the sphere, total
area ``4 pi``); a failure raises ValueError rather than returning a broken mesh.
"""

import math

import numpy as np

from .. import _validate
from . import _mesh

__all__ = ["SNAP", "common_topology"]

SNAP = 5e-2
"""Snapping tolerance, relative to the shortest sphere edge at the vertices involved: a B
vertex nearer than ``SNAP * L`` to an A vertex is merged with it, one nearer than
``SNAP * L / 2`` to an A edge lies on it, and so does an A vertex near a B edge. Features
smaller than this (the slivers and tiny triangles near-coincidences would make) do not
arise; B's sphere points move by at most this much, which changes the correspondence
imperceptibly and the endpoints not at all."""

_UNIT = 1e-4       # accepted | |s| - 1 | of the sphere points (float32 input)
_COVER = 1e-6      # accepted relative error of the total spherical area 4 pi
_COVERED = 1e-9    # a located point may lie this far (sine distance) outside its triangle
_ON = 1e-13        # ... and a walk stops where it lies no farther outside than this
_MIN_CELL = 2.0 ** -19


def _dot(a, b):
    return np.einsum("...j,...j->...", a, b)


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _tri_det(s, f):
    """``det[a, b, c]`` of the spherical triangles (six times the flat tetra volume)."""
    return _dot(s[f[:, 0]], np.cross(s[f[:, 1]], s[f[:, 2]]))


def _spherical_area(s, f):
    """Areas (spherical excess) ``E = 2 atan2(det, 1 + a.b + b.c + c.a)`` (Van Oosterom and
    Strackee)."""
    a, b, c = s[f[:, 0]], s[f[:, 1]], s[f[:, 2]]
    den = 1.0 + _dot(a, b) + _dot(b, c) + _dot(c, a)
    return 2.0 * np.arctan2(_tri_det(s, f), den)


# --------------------------------------------------------------------------- validation

def _prepare(v, f, s, func, label, name):
    """Validated ``(vertices, faces, sphere, mirrored)`` of one object.

    Faces are made outward (by the enclosed volume), then the sphere map is checked: every
    triangle positive on the sphere (or every one negative: ``mirrored``, the faces are then
    reversed so that they are positive on the sphere) and the total area ``4 pi``.
    """
    vv, ff = _mesh.mesh(v, f, func, f"mesh {label} ")
    ff = _mesh.closed_oriented(vv, ff, func, f"mesh {label} ")
    n = vv.shape[0]
    used = np.zeros(n, dtype=bool)
    used[ff.reshape(-1)] = True
    loose = int(n - np.count_nonzero(used))
    if loose:
        _validate.fail(func, f"mesh {label} has {loose} vertex(es) used by no face (loose "
                             f"vertices); remove them")
    ss = _validate.as_f64(_validate.points(s, func, name))
    if ss.shape[0] != n:
        _validate.fail(func, f"{name} must have one point per vertex of mesh {label} "
                             f"({n}), got {ss.shape[0]}")
    with np.errstate(over="ignore", invalid="ignore"):
        length = np.linalg.norm(ss, axis=1)
    bad = np.flatnonzero(~(np.abs(length - 1.0) <= _UNIT))
    if bad.size:
        k = int(bad[0])
        _validate.fail(func, f"{name} must hold unit vectors: {bad.size} row(s) are not "
                             f"(first: row {k} has length {float(length[k]):.6g})")
    ss = ss / length[:, None]
    det = _tri_det(ss, ff)
    mirrored = np.count_nonzero(det < 0) > np.count_nonzero(det > 0)
    if mirrored:
        ff = ff[:, ::-1].copy()
        det = -det
    folds = np.flatnonzero(~(det > 0))
    if folds.size:
        k = int(folds[0])
        _validate.fail(func, f"{name} has {folds.size} fold-over(s): triangle(s) of mesh "
                             f"{label} reversed or flat on the sphere (first: face {k}); the "
                             f"map must cover the sphere once without overlaps")
    cover = float(_spherical_area(ss, ff).sum()) / (4.0 * math.pi)
    if not abs(cover - 1.0) <= _COVER:
        _validate.fail(func, f"{name} covers the sphere {cover:.6g} times, not once "
                             f"(overlapping triangles)")
    return vv, ff, ss, bool(mirrored)


# ------------------------------------------------------------------------ mesh structure

class _Tri:
    """A spherical triangulation: sphere points ``s``, positive faces ``f``, edges ``e``
    (``u < v``), face sides ``fe`` (side k from ``f[k]`` to ``f[k+1]``), the two faces of
    each edge ``ef`` (the one using ``u -> v`` first), the faces around each vertex (CSR
    ``ptr``, ``face``, ``corner``) and the shortest edge at each vertex ``short``."""

    def __init__(self, s, f):
        n = s.shape[0]
        self.f = f
        a = f.reshape(-1)
        b = f[:, [1, 2, 0]].reshape(-1)
        keys = np.minimum(a, b) * n + np.maximum(a, b)
        uniq, inverse = np.unique(keys, return_inverse=True)
        inverse = inverse.reshape(-1)
        self.e = np.stack((uniq // n, uniq % n), axis=1)
        self.fe = inverse.reshape(-1, 3)
        face = np.repeat(np.arange(f.shape[0], dtype=np.int64), 3)
        self.ef = np.empty((uniq.size, 2), dtype=np.int64)
        fwd = a < b
        self.ef[inverse[fwd], 0] = face[fwd]
        self.ef[inverse[~fwd], 1] = face[~fwd]
        order = np.argsort(a, kind="stable")
        self.ptr = np.concatenate(([0], np.cumsum(np.bincount(a, minlength=n))))
        self.face = order // 3
        self.corner = order % 3
        self.set_points(s)

    def set_points(self, s):
        self.s = s
        length = np.linalg.norm(s[self.e[:, 0]] - s[self.e[:, 1]], axis=1)
        short = np.full(s.shape[0], np.inf)
        np.minimum.at(short, self.e[:, 0], length)
        np.minimum.at(short, self.e[:, 1], length)
        self.short = short
        self.nrm = _unit(np.cross(s[self.f], s[self.f[:, [1, 2, 0]]]))


# ------------------------------------------------------------------------ point location

def _order(minor, major):
    """Indices sorting by ``major`` (integers), ties by ``minor``: ``np.lexsort((minor,
    major))``, as a sort of ``minor`` then a stable (radix) sort of ``major``, much faster."""
    first = np.argsort(minor)
    return first[np.argsort(major[first], kind="stable")]


def _ranges(left, count):
    """Concatenated ``arange(left[i], left[i] + count[i])`` and the row of each entry."""
    total = int(count.sum())
    rows = np.repeat(np.arange(count.size, dtype=np.int64), count)
    offs = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(count) - count, count)
    return np.repeat(left, count) + offs, rows


def _best(rows, score, size):
    """Per row the index (into ``rows``) of the highest score, -1 where a row has none."""
    out = np.full(size, -1, dtype=np.int64)
    if rows.size and (rows[1:] >= rows[:-1]).all():
        # rows already grouped (the usual case): per group maximum, first index holding it
        starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
        top = np.fmax.reduceat(score, starts)
        count = np.diff(np.r_[starts, rows.size])
        hit = np.flatnonzero(score == np.repeat(top, count))
        first = np.r_[True, rows[hit][1:] != rows[hit][:-1]]
        out[rows[hit[first]]] = hit[first]
        # rows whose maximum is NaN (no hit): the first entry, as the sort would give
        missing = rows[starts][out[rows[starts]] < 0]
        if missing.size:
            out[missing] = starts[out[rows[starts]] < 0]
        return out
    if rows.size:
        order = _order(-score, rows)
        first = np.r_[True, rows[order][1:] != rows[order][:-1]]
        out[rows[order[first]]] = order[first]
    return out


def _nearest_centroid(p, cen):
    """Per point the index of a near triangle centroid: centroids bucketed on a grid of
    cells of about their spacing; a point whose cell holds none looks again with cells
    twice as large (its nearest centroid in the first non-empty cell)."""
    out = np.empty(p.shape[0], dtype=np.int64)
    todo = np.arange(p.shape[0])
    cell = max(math.sqrt(4.0 * math.pi / cen.shape[0]), _MIN_CELL)
    while todo.size:
        if cell >= 4.0:                       # one cell holds everything: nearest of all
            out[todo] = np.argmax(p[todo] @ cen.T, axis=1) if todo.size * cen.shape[0] \
                <= (1 << 24) else _nearest_chunked(p[todo], cen)
            break
        off = int(1.0 / cell) + 2
        size = 2 * off + 2
        c = np.floor(cen / cell).astype(np.int64) + off
        keys = (c[:, 0] * size + c[:, 1]) * size + c[:, 2]
        order = np.argsort(keys, kind="stable")
        keys = keys[order]
        c = np.floor(p[todo] / cell).astype(np.int64) + off
        kp = (c[:, 0] * size + c[:, 1]) * size + c[:, 2]
        left = np.searchsorted(keys, kp, "left")
        count = np.searchsorted(keys, kp, "right") - left
        found = count > 0
        idx, rows = _ranges(left[found], count[found])
        cand = order[idx]
        score = _dot(p[todo[found]][rows], cen[cand])
        out[todo[found]] = cand[_best(rows, score, int(found.sum()))]
        todo = todo[~found]
        cell *= 2.0
    return out


def _nearest_chunked(p, cen):
    out = np.empty(p.shape[0], dtype=np.int64)
    chunk = max(1, (1 << 22) // cen.shape[0])
    for lo in range(0, p.shape[0], chunk):
        out[lo:lo + chunk] = np.argmax(p[lo:lo + chunk] @ cen.T, axis=1)
    return out


def _locate(p, tri, func, what, start=None):
    """The triangle of ``tri`` containing each sphere point of ``p`` and the signed sine
    distances ``n_k . p`` (``(P, 3)``, >= 0 inside) to its three sides.

    Each point starts in the triangle whose centroid ``c`` is nearest (bucketed centroids)
    and walks along the great-circle arc from ``c`` to ``p`` through the triangulation (all
    points in lock step, leaving each triangle through the side ``(v_k, v_k+1)`` with
    ``s_k < 0 <= s_k+1``, ``s_k = (c x p) . v_k``) until a triangle holds ``p`` (``n_k . p >=
    0`` for its three side normals ``n_k``, up to round-off). The cost follows the length
    of the walks, not the shape of the triangles (long slivers cost no more). A point whose
    walk does not end is tested against every triangle. ``start``: optional triangles to
    start from instead (one per point, -1 for the nearest centroid's), e.g. one near each
    point already known.
    """
    s, f, nrm = tri.s, tri.f, tri.nrm
    cen = _unit(s[f].sum(axis=1))
    if start is None:
        cur = _nearest_centroid(p, cen)
    else:
        cur = np.array(start, dtype=np.int64)
        unknown = np.flatnonzero(cur < 0)
        if unknown.size:
            cur[unknown] = _nearest_centroid(p[unknown], cen)
    normal = np.cross(cen[cur], p)
    act = np.arange(p.shape[0])
    tc = cur.copy()
    limit = f.shape[0] + 2
    for _ in range(limit):
        inside = np.einsum("mkj,mj->mk", nrm[tc], p[act]).min(axis=1) >= -_ON
        cur[act[inside]] = tc[inside]
        act, tc = act[~inside], tc[~inside]
        if not act.size:
            break
        neg = np.einsum("mkj,mj->mk", s[f[tc]], normal[act]) < 0
        leave = neg & ~neg[:, [1, 2, 0]]
        lost = ~leave.any(axis=1)             # no way on (round-off): brute force below
        if lost.any():
            act, tc, leave = act[~lost], tc[~lost], leave[~lost]
        e = tri.fe[tc, np.argmax(leave, axis=1)]
        tc = np.where(tri.ef[e, 0] == tc, tri.ef[e, 1], tri.ef[e, 0])
    d = np.einsum("nkj,nj->nk", nrm[cur], p)
    margin = d.min(axis=1)
    miss = np.flatnonzero(margin < -_ON)
    if miss.size:                                       # brute force for the few left
        chunk = max(1, (1 << 22) // f.shape[0])
        for lo_i in range(0, miss.size, chunk):
            ids = miss[lo_i:lo_i + chunk]
            m = np.einsum("fkj,qj->qfk", nrm, p[ids]).min(axis=2)
            cur[ids] = np.argmax(m, axis=1)
        d = np.einsum("nkj,nj->nk", nrm[cur], p)
        margin = d.min(axis=1)
    if not (margin >= -_COVERED).all():
        k = int(np.argmin(margin))
        _validate.fail(func, f"{what}: point {k} lies in no triangle of the other sphere map "
                             f"(sine distance {float(-margin[k]):.3g} outside); the map does "
                             f"not cover the sphere")
    return cur, d


def _edge_weights(x, a0, a1):
    """``(w0, w1)``, ``w0 + w1 = 1``, with ``x`` proportional to ``w0 a0 + w1 a1`` (the point
    of the chord ``a0 a1`` on the ray through ``x``)."""
    n = np.cross(a0, a1)
    w0 = np.maximum(_dot(np.cross(x, a1), n), 0.0)
    w1 = np.maximum(_dot(np.cross(a0, x), n), 0.0)
    total = w0 + w1
    total = np.where(total > 0, total, 1.0)
    return w0 / total, w1 / total


def _bary(p, a, b, c):
    """Barycentric weights ``(det[p,b,c], det[a,p,c], det[a,b,p])`` clipped and normalised:
    the central projection of ``p`` onto the triangle's plane."""
    w = np.stack((_dot(p, np.cross(b, c)), _dot(p, np.cross(c, a)), _dot(p, np.cross(a, b))),
                 axis=1)
    w = np.maximum(w, 0.0)
    total = w.sum(axis=1, keepdims=True)
    return w / np.where(total > 0, total, 1.0)


def _near(p, short_p, where, dist, tri):
    """For points ``p`` located in triangles ``where`` of ``tri`` (side distances ``dist``):
    the vertex of that triangle each is nearer than ``SNAP * L`` to (else -1; one point at
    most per vertex, the nearest), the side it is nearer than ``tol = SNAP * L / 2`` to with
    its foot (projection onto the side's great circle) inside the side and farther than
    ``tol`` from both ends (else -1), and that foot. ``L`` is the shortest edge at the point
    and at the vertex (the side's two vertices): on the scale of both meshes, so that a move
    or a bend never reaches past a neighbouring vertex. The two tests are independent.
    """
    rows = np.arange(p.shape[0])
    corners = tri.f[where]
    dv = np.linalg.norm(p[:, None, :] - tri.s[corners], axis=2)
    kv = np.argmin(dv, axis=1)
    dmin = dv[rows, kv]
    vid = corners[rows, kv]
    near_v = dmin < SNAP * np.minimum(short_p, tri.short[vid])
    cand = np.flatnonzero(near_v)
    if cand.size:
        order = cand[_order(dmin[cand], vid[cand])]
        dup = np.r_[False, vid[order][1:] == vid[order][:-1]]
        near_v[order[dup]] = False
    ke = np.argmin(np.abs(dist), axis=1)
    de = np.abs(dist[rows, ke])
    eid = tri.fe[where, ke]
    u, w = tri.e[eid, 0], tri.e[eid, 1]
    n = tri.nrm[where, ke]
    foot = _unit(p - _dot(p, n)[:, None] * n)
    su, sw = tri.s[u], tri.s[w]
    nuw = np.cross(su, sw)
    tol = 0.5 * SNAP * np.minimum(short_p, np.minimum(tri.short[u], tri.short[w]))
    inside = ((_dot(np.cross(foot, sw), nuw) > 0) & (_dot(np.cross(su, foot), nuw) > 0)
              & (np.linalg.norm(foot - su, axis=1) > tol)
              & (np.linalg.norm(foot - sw, axis=1) > tol))
    near_e = (de < tol) & inside
    return np.where(near_v, vid, -1), np.where(near_e, eid, -1), foot


def _unfolding(s, f, target, moved):
    """Which of the ``moved`` points may go to ``target`` without folding a triangle over
    (a triangle's ``det`` may not fall below half its value)."""
    keep = moved.copy()
    det0 = _tri_det(s, f)
    while True:
        cur = np.where(keep[:, None], target, s)
        bad = _tri_det(cur, f) <= 0.5 * det0
        if not bad.any():
            return keep
        keep[f[bad].reshape(-1)] = False


# ------------------------------------------------------------------------------ the walk

def _start_faces(start_type, start_idx, normal, ta):
    """The A triangle each arc leaves its start through, decided with the very signs
    ``s(v) = normal . v`` the walk uses (so that near-collinear arcs stay consistent): the
    start's own triangle; for a start on an edge ``(u, v)`` the face in which that edge is
    read ``s >= 0`` then ``s < 0`` (the arc enters it there); for a start at a vertex ``a``
    the triangle ``(a, b, c)`` around it with ``s(b) < 0 <= s(c)``, the one wedge the
    forward direction lies in (around ``a`` the signs change from negative to non-negative
    once, counter-clockwise)."""
    cur = np.empty(normal.shape[0], dtype=np.int64)
    k = start_type == 2
    cur[k] = start_idx[k]
    k = np.flatnonzero(start_type == 1)
    if k.size:
        e = start_idx[k]
        su = _dot(normal[k], ta.s[ta.e[e, 0]])
        sv = _dot(normal[k], ta.s[ta.e[e, 1]])
        cur[k] = np.where((sv >= 0) & (su < 0), ta.ef[e, 1], ta.ef[e, 0])
    k = np.flatnonzero(start_type == 0)
    if k.size:
        a = start_idx[k]
        idx, rows = _ranges(ta.ptr[a], ta.ptr[a + 1] - ta.ptr[a])
        face, corner = ta.face[idx], ta.corner[idx]
        nn = normal[k][rows]
        sb = _dot(nn, ta.s[ta.f[face, (corner + 1) % 3]])
        sc = _dot(nn, ta.s[ta.f[face, (corner + 2) % 3]])
        margin = np.minimum(-sb, sc)
        score = np.where((sb < 0) & (sc >= 0), 4.0 + margin, margin)
        cur[k] = face[_best(rows, score, k.size)]
    return cur


def _walk(cur, normal, end_type, end_idx, ta, func):
    """Walk every arc (great circle of ``normal``) from its start triangle ``cur`` through
    A's triangles until a triangle holds its end (``end_type``: 0 vertex, 1 edge, 2
    triangle); returns the crossed A edges, the arc of each and its rank along the arc."""
    act = np.arange(cur.size, dtype=np.int64)
    tc = cur.copy()
    out_e, out_arc, out_step = [], [], []
    step = 0
    limit = ta.f.shape[0] + 2
    while True:
        typ, ix = end_type[act], end_idx[act]
        done = np.zeros(act.size, dtype=bool)
        w = typ == 2
        done[w] = tc[w] == ix[w]
        w = typ == 1
        done[w] = (ta.ef[ix[w], 0] == tc[w]) | (ta.ef[ix[w], 1] == tc[w])
        w = typ == 0
        done[w] = (ta.f[tc[w]] == ix[w, None]).any(axis=1)
        act, tc = act[~done], tc[~done]
        if not act.size:
            break
        if step > limit:
            _validate.fail(func, f"the walk of {act.size} B edge(s) through A's triangles does "
                                 f"not end (numerically degenerate sphere maps)")
        neg = np.einsum("mkj,mj->mk", ta.s[ta.f[tc]], normal[act]) < 0
        leave = neg & ~neg[:, [1, 2, 0]]
        if not leave.any(axis=1).all():
            _validate.fail(func, "a B edge loses its way through A's triangles (numerically "
                                 "degenerate sphere maps)")
        e = ta.fe[tc, np.argmax(leave, axis=1)]
        out_e.append(e)
        out_arc.append(act)
        out_step.append(np.full(act.size, step, dtype=np.int64))
        tc = np.where(ta.ef[e, 0] == tc, ta.ef[e, 1], ta.ef[e, 0])
        step += 1
    if not out_e:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    return np.concatenate(out_e), np.concatenate(out_arc), np.concatenate(out_step)


def _chains(group, key, node):
    """Consecutive ``(node, node)`` pairs along each group ordered by key."""
    order = _order(key, group)
    g, n = group[order], node[order]
    same = g[1:] == g[:-1]
    return np.stack((n[:-1][same], n[1:][same]), axis=1), g[:-1][same]


# --------------------------------------------------------------------- faces and triangles

def _faces(s, edges, func):
    """The faces of the planar graph ``edges`` on the sphere (points ``s``): lists of node
    ids, counter-clockwise seen from outside, grouped by length (dict length -> (n, len))."""
    m = edges.shape[0]
    org = np.concatenate((edges[:, 0], edges[:, 1]))
    dst = np.concatenate((edges[:, 1], edges[:, 0]))
    k = s.shape[0]
    axis = np.zeros((k, 3))
    axis[np.arange(k), np.argmin(np.abs(s), axis=1)] = 1.0
    e1 = _unit(np.cross(s, axis))
    e2 = np.cross(s, e1)
    nv = np.cross(s[org], s[dst])          # normal of the arc; tangent is nv x s[org]
    angle = np.arctan2(-_dot(nv, e1[org]), _dot(nv, e2[org]))
    order = _order(angle, org)
    pos = np.empty(2 * m, dtype=np.int64)
    pos[order] = np.arange(2 * m)
    count = np.bincount(org, minlength=k)
    start = np.cumsum(count) - count
    twin = np.concatenate((np.arange(m, 2 * m), np.arange(m)))
    p = pos[twin]
    nxt = order[start[dst] + (p - start[dst] - 1) % count[dst]]
    label = np.arange(2 * m, dtype=np.int64)
    jump = nxt.copy()
    while True:                                   # cycle minima by pointer doubling
        new = np.minimum(label, label[jump])
        if np.array_equal(new, label):
            break
        label = new
        jump = jump[jump]
    heads = np.flatnonzero(label == np.arange(2 * m))
    size = np.bincount(label)[heads]
    if k - m + heads.size != 2 or size.min() < 3:
        _validate.fail(func, f"the overlay graph is inconsistent (V - E + F = "
                             f"{k - m + heads.size}, not 2); the sphere maps are numerically "
                             f"too degenerate")
    out = {}
    for n in np.unique(size):
        cur = heads[size == n]
        seq = np.empty((cur.size, int(n)), dtype=np.int64)
        for i in range(int(n)):
            seq[:, i] = org[cur]
            cur = nxt[cur]
        out[int(n)] = seq
    return out


def _triangulate(polys, s):
    """Fan triangles of convex spherical polygons, from the corner whose fan has the best
    smallest quality ``det[a, b, c] / (|a-b|^2 + |b-c|^2 + |c-a|^2)``."""
    tris = []
    for n, seq in polys.items():
        if n == 3:
            tris.append(seq)
            continue
        pts = s[seq]
        best_q = np.full(seq.shape[0], -np.inf)
        best_k = np.zeros(seq.shape[0], dtype=np.int64)
        for k in range(n):
            q = np.full(seq.shape[0], np.inf)
            a = pts[:, k]
            for i in range(1, n - 1):
                b, c = pts[:, (k + i) % n], pts[:, (k + i + 1) % n]
                det = _dot(a, np.cross(b, c))
                l2 = _dot(a - b, a - b) + _dot(b - c, b - c) + _dot(c - a, c - a)
                q = np.minimum(q, det / l2)
            better = q > best_q
            best_q[better] = q[better]
            best_k[better] = k
        rows = np.arange(seq.shape[0])
        for i in range(1, n - 1):
            tris.append(np.stack((seq[rows, best_k], seq[rows, (best_k + i) % n],
                                  seq[rows, (best_k + i + 1) % n]), axis=1))
    return np.concatenate(tris)


# --------------------------------------------------------------------------------- public

def common_topology(vertices_a, faces_a, sphere_a, vertices_b, faces_b, sphere_b):
    """Two models of A and B on one common topology, the overlay of their sphere maps
    (techniques §6, "Mapping to a sphere").

    ``vertices_x (N, 3)`` and ``faces_x (F, 3)`` are a closed, consistently oriented mesh
    (made outward here) and ``sphere_x (N, 3)`` unit vectors: an embedding of its vertices
    on the unit sphere without fold-overs (every spherical triangle positive, or every one
    negative for a mirrored map: both maps must have the same handedness) covering the
    sphere once. The overlay contains every vertex of A, every vertex of B and a vertex at
    every crossing of an A edge with a B edge (vertices within :data:`SNAP` are merged or
    put on the edge); each face lies in one triangle of A and one of B. Returns new
    ``(points_a (K, 3) float64, points_b (K, 3) float64, faces (T, 3) int64)``: ``points_a``
    are the overlay's vertices on A (A's vertices ``0..N_A-1`` first, exactly), ``points_b``
    on B (each B vertex appears exactly), so ``(1 - t) points_a + t points_b`` is the morph
    and reproduces A at ``t = 0`` and B at ``t = 1``. The faces are outward, closed, manifold,
    genus 0. Bad input raises ValueError (shapes, counts, non-unit or non-finite sphere
    points, fold-overs, open or inconsistent meshes).
    """
    func = "common_topology"
    va, fa, sa, mir_a = _prepare(vertices_a, faces_a, sphere_a, func, "A", "sphere_a")
    vb, fb, sb, mir_b = _prepare(vertices_b, faces_b, sphere_b, func, "B", "sphere_b")
    if mir_a != mir_b:
        _validate.fail(func, "sphere_a and sphere_b have opposite handedness (one map is "
                             "mirrored relative to its outward faces)")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # a numerical breakdown shows as NaN or a failed check below, never as a warning
        pa, pb, tris = _overlay(va, fa, sa, vb, fb, sb, func)
    pa = _validate.finite_result(pa, func, what="points_a")
    pb = _validate.finite_result(pb, func, what="points_b")
    if mir_a:
        tris = tris[:, ::-1]
    return pa, pb, np.ascontiguousarray(tris, dtype=np.int64)


def _overlay(va, fa, sa, vb, fb, sb, func):
    """The overlay of validated meshes with positive sphere maps (see common_topology)."""
    na, nb = va.shape[0], vb.shape[0]
    ta, tb = _Tri(sa, fa), _Tri(sb, fb)

    # 1. B vertices in A: merged with A vertices, or put on A edges (B's points move).
    where_b, dist_b = _locate(sb, ta, func, "sphere_b")
    b_vert, b_edge, foot = _near(sb, tb.short, where_b, dist_b, ta)
    b_edge[b_vert >= 0] = -1
    target = sb.copy()
    m = b_vert >= 0
    target[m] = sa[b_vert[m]]
    m = b_edge >= 0
    target[m] = foot[m]
    keep = _unfolding(sb, fb, target, (b_vert >= 0) | (b_edge >= 0))
    b_vert[~keep] = -1
    b_edge[~keep] = -1
    tb.set_points(np.where(keep[:, None], target, sb))

    # 2. A vertices near B edges (of the moved map) lie on them. A's map never moves (its
    #    edges stay exact great-circle arcs): such a B edge becomes two arcs through the A
    #    vertex, bent by less than the tolerance.
    merged_a = np.full(na, -1, dtype=np.int64)
    mb = np.flatnonzero(b_vert >= 0)
    merged_a[b_vert[mb]] = mb
    where_a, dist_a = _locate(sa, tb, func, "sphere_a")
    a_edge = _near(sa, ta.short, where_a, dist_a, tb)[1]
    a_edge[merged_a >= 0] = -1
    sb = tb.s

    # Nodes: A's vertices, then B's vertices not merged, then the crossings.
    free_b = np.flatnonzero(b_vert < 0)
    node_b = np.empty(nb, dtype=np.int64)
    node_b[mb] = b_vert[mb]
    node_b[free_b] = na + np.arange(free_b.size)
    nodes_s = np.concatenate((sa, sb[free_b]))
    inner_b = free_b[b_edge[free_b] < 0]       # did not move: where_b still holds
    tri_b = where_b
    # where each node lies in A: 0 at a vertex, 1 on an edge, 2 inside a triangle
    on_edge = b_edge[free_b] >= 0
    loc_type = np.concatenate((np.zeros(na, dtype=np.int64), np.where(on_edge, 1, 2)))
    loc_idx = np.concatenate((np.arange(na, dtype=np.int64),
                              np.where(on_edge, b_edge[free_b], tri_b[free_b])))

    # 3. B edges split at the A vertices on them: the arcs to walk.
    av = np.flatnonzero(a_edge >= 0)
    ae = a_edge[av]
    lam = _edge_weights(sa[av], sb[tb.e[ae, 0]], sb[tb.e[ae, 1]])[1]
    ne = tb.e.shape[0]
    arcs, arc_edge = _chains(
        np.concatenate((np.arange(ne), np.arange(ne), ae)),
        np.concatenate((np.full(ne, -1.0), np.full(ne, 2.0), lam)),
        np.concatenate((node_b[tb.e[:, 0]], node_b[tb.e[:, 1]], av)))
    normal = np.cross(nodes_s[arcs[:, 0]], nodes_s[arcs[:, 1]])
    start = _start_faces(loc_type[arcs[:, 0]], loc_idx[arcs[:, 0]], normal, ta)
    cross_e, cross_arc, cross_step = _walk(start, normal, loc_type[arcs[:, 1]],
                                           loc_idx[arcs[:, 1]], ta, func)

    # 4. The crossings, on A's edge and on B's edge.
    a0, a1 = sa[ta.e[cross_e, 0]], sa[ta.e[cross_e, 1]]
    x = np.cross(np.cross(a0, a1), normal[cross_arc])
    x = _unit(np.where((_dot(x, a0 + a1) < 0)[:, None], -x, x))
    wa0, wa1 = _edge_weights(x, a0, a1)
    cross_b = arc_edge[cross_arc]
    wb0, wb1 = _edge_weights(x, sb[tb.e[cross_b, 0]], sb[tb.e[cross_b, 1]])
    nc = x.shape[0]
    node_c = na + free_b.size + np.arange(nc, dtype=np.int64)
    nodes_s = np.concatenate((nodes_s, x))

    # 5. The planar graph: A edges split at B vertices and crossings, arcs at crossings.
    eb_b = free_b[on_edge]
    eb_e = b_edge[eb_b]
    eb_w = _edge_weights(nodes_s[node_b[eb_b]], sa[ta.e[eb_e, 0]], sa[ta.e[eb_e, 1]])
    nea = ta.e.shape[0]
    pieces_a, _ = _chains(
        np.concatenate((np.arange(nea), np.arange(nea), eb_e, cross_e)),
        np.concatenate((np.full(nea, -1.0), np.full(nea, 2.0), eb_w[1], wa1)),
        np.concatenate((ta.e[:, 0], ta.e[:, 1], node_b[eb_b], node_c)))
    narc = arcs.shape[0]
    pieces_b, _ = _chains(
        np.concatenate((np.arange(narc), np.arange(narc), cross_arc)),
        np.concatenate((np.full(narc, -1), np.full(narc, 1 << 40), cross_step)),
        np.concatenate((arcs[:, 0], arcs[:, 1], node_c)))
    pieces = np.concatenate((pieces_a, pieces_b))
    if (pieces[:, 0] == pieces[:, 1]).any():
        _validate.fail(func, "the overlay has an edge of zero length (numerically degenerate "
                             "sphere maps)")
    k = nodes_s.shape[0]
    keys = np.unique(np.minimum(pieces[:, 0], pieces[:, 1]) * k
                     + np.maximum(pieces[:, 0], pieces[:, 1]))
    graph = np.stack((keys // k, keys % k), axis=1)
    tris = _triangulate(_faces(nodes_s, graph, func), nodes_s)
    det = _tri_det(nodes_s, tris)
    cover = float(_spherical_area(nodes_s, tris).sum()) / (4.0 * math.pi)
    if not (det > 0).all() or not abs(cover - 1.0) <= _COVER:
        _validate.fail(func, f"the overlay is inconsistent ({int(np.count_nonzero(~(det > 0)))} "
                             f"triangle(s) flat or folded on the sphere, covering it "
                             f"{cover:.6g} times); the sphere maps are numerically too "
                             f"degenerate")

    # 6. Every node on A and on B: three vertex indices and weights each.
    idx_a = np.zeros((k, 3), dtype=np.int64)
    w_a = np.zeros((k, 3))
    idx_b = np.zeros((k, 3), dtype=np.int64)
    w_b = np.zeros((k, 3))
    # A's vertices: themselves on A; on B merged, on a B edge or in a B triangle.
    idx_a[:na] = np.arange(na)[:, None]
    w_a[:na, 0] = 1.0
    rows = np.flatnonzero(merged_a >= 0)
    idx_b[rows] = merged_a[rows, None]
    w_b[rows, 0] = 1.0
    idx_b[av, :2] = tb.e[ae]
    w_b[av, 0], w_b[av, 1] = _edge_weights(sa[av], sb[tb.e[ae, 0]], sb[tb.e[ae, 1]])
    rows = np.flatnonzero((merged_a < 0) & (a_edge < 0))
    corners = fb[where_a[rows]]
    idx_b[rows] = corners
    w_b[rows] = _bary(sa[rows], sb[corners[:, 0]], sb[corners[:, 1]], sb[corners[:, 2]])
    # B's free vertices: themselves on B; on an A edge or in an A triangle.
    rows = na + np.arange(free_b.size)
    idx_b[rows] = free_b[:, None]
    w_b[rows, 0] = 1.0
    rows = node_b[eb_b]
    idx_a[rows, :2] = ta.e[eb_e]
    w_a[rows, 0], w_a[rows, 1] = eb_w
    rows = node_b[inner_b]
    corners = fa[tri_b[inner_b]]
    idx_a[rows] = corners
    w_a[rows] = _bary(sb[inner_b], sa[corners[:, 0]], sa[corners[:, 1]], sa[corners[:, 2]])
    # crossings: on both edges
    idx_a[node_c, :2] = ta.e[cross_e]
    w_a[node_c, 0], w_a[node_c, 1] = wa0, wa1
    idx_b[node_c, :2] = tb.e[cross_b]
    w_b[node_c, 0], w_b[node_c, 1] = wb0, wb1

    return (np.einsum("kj,kjd->kd", w_a, va[idx_a]), np.einsum("kj,kjd->kd", w_b, vb[idx_b]),
            tris)
