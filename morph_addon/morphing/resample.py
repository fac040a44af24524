# SPDX-License-Identifier: GPL-3.0-or-later
"""A resampled common topology of sphere-mapped meshes (techniques §6, "Mapping to a
sphere"): a well-shaped spherical triangulation of a chosen size instead of the exact
overlay (:mod:`.overlay`, typically 10-30 times the inputs).

Each object ``j`` is given with a fold-over free map of its vertices onto the unit sphere
(all maps of one handedness, already aligned). The common triangulation lives on the
sphere; the distances below are in each object's space, relative to its bounding-box
diagonal, and the tolerance is ``TOLERANCE``:

1. it starts as the spherical triangulation of the object with the most triangles (the
   base: its vertices and faces, all kept);
2. the other objects' vertices are inserted where they are needed: each is located in the
   triangle holding it; in rounds, per triangle the point whose own position lies farthest
   from the triangle's chord (on any object) is inserted if farther than half the
   tolerance, splitting the triangle in three (points within it are left out: the chords
   already carry them). A point too near a side is moved towards the centre on the sphere
   (its own object's position never moves, only where it lies on the others). Linked
   vertices (feature pairs, pulled onto each other) are always inserted, as one vertex;
3. edges are flipped towards the spherical Delaunay triangulation (``x`` inside the
   circumcircle of ``(u, v, w)``: ``((v - u) x (w - u)) . (x - u) > 0``) where the flip
   keeps every spherical triangle positive, bends no object's surface by more than the
   tolerance (the distance between the two diagonals), folds no triangle over and leaves
   none below the area bar on any object nor between consecutive objects;
4. refinement: each edge is compared with the surfaces at ``_FRACTIONS`` of its length
   (the point of the object at ``unit((1 - l) s_u + l s_v)`` against ``(1 - l) P_u + l
   P_v``); edges straying farther than the tolerance are split there (2 to 4, the worst
   first, one per triangle), or flipped when the other diagonal of their quad strays less
   than half as far (a crease crossed at a vertex), then Delaunay flips again, until none
   strays or the size is reached.

Every vertex ``x`` of the result is mapped onto every object ``j``: a vertex of ``j`` is
itself, any other point is located in ``j``'s spherical triangulation ``(a, b, c)`` and
placed at ``(w_a J_i + w_b J_j + w_c J_k) / (w_a + w_b + w_c)``, ``w_a = det[x, b, c]``, ...
(the central projection, as in the overlay): every vertex lies on every object's surface
and the chords between them stay within about the tolerance of each surface (the largest
deviation found is returned in ``info``).
"""

import numpy as np

from .. import _validate
from .overlay import _Tri, _best, _bary, _dot, _locate, _prepare, _tri_det, _unit

__all__ = ["TOLERANCE", "AREA_BAR", "default_size", "resampled_topology", "resample_stages"]

TOLERANCE = 3e-3
"""Target chord deviation (flip bend and refinement), relative to each object's
bounding-box diagonal."""

AREA_BAR = 1e-10
"""Smallest triangle area a flip may leave, relative to the diagonal squared (ten times
below it no triangle is ever accepted)."""

_NUDGE = 0.05        # an inserted point keeps at least this barycentric share of its triangle
_FLIP_ROUNDS = 16
_FEW_FLIPS = 1e-3    # flipping stops once a round flips fewer than this share of the edges
_REFINE_ROUNDS = 24
_REFINE_FLIPS = 2
_FRACTIONS = (0.5, 0.25, 0.75)   # where an edge's chord is compared with the surfaces


def default_size(face_counts):
    """The default triangle count: ``max(sum F_j, 2 max F_j)`` (at most twice the larger
    input for two objects)."""
    counts = [int(c) for c in face_counts]
    return max(sum(counts), 2 * max(counts))


class _Object:
    def __init__(self, v, f, s):
        self.v, self.f, self.s = v, f, s
        self.tri = _Tri(s, f)
        self.diag = max(float(np.linalg.norm(np.ptp(v, axis=0))), 1e-300)

    def place(self, p, func, start=None, triangles=False):
        """Positions on this object of sphere points ``p`` (central projection); with
        ``triangles`` also the triangle of this object holding each point. ``start``: a
        triangle near each point to walk from (-1: none known)."""
        if not p.shape[0]:
            out = np.zeros((0, 3))
            return (out, np.zeros(0, np.int64)) if triangles else out
        where, _ = _locate(p, self.tri, func, "a resampled point", start)
        corners = self.f[where]
        w = _bary(p, self.s[corners[:, 0]], self.s[corners[:, 1]], self.s[corners[:, 2]])
        out = np.einsum("kj,kjd->kd", w, self.v[corners])
        return (out, where) if triangles else out

    def around(self, vertex):
        """A triangle of this object at each of its vertices ``vertex``."""
        return self.tri.face[self.tri.ptr[vertex]]


class _Mesh:
    """The common triangulation being built: sphere points ``s``, faces ``f``, per object
    the vertex each point is (``own[j]``, -1 for none) and the positions ``pos[j]``."""

    def __init__(self, s, f, objects, func):
        self.s = s.copy()
        self.f = f.copy()
        n = self.s.shape[0]
        self.own = [np.full(n, -1, dtype=np.int64) for _ in objects]
        # per object a triangle holding each point, where known (-1: not known), to start
        # the walks that place points near it (the points of its edges)
        self.loc = [objects[0].around(np.arange(n))]
        self.pos = [objects[0].v.copy()]       # the base: its own vertices
        for o in objects[1:]:
            pos, loc = o.place(self.s, func, triangles=True)
            self.pos.append(pos)
            self.loc.append(loc)
        a, b = f.reshape(-1), f[:, [1, 2, 0]].reshape(-1)
        self.base_keys = np.unique(np.minimum(a, b) * np.int64(1 << 31) + np.maximum(a, b))

    def insert(self, p, tri, where, owns, force, objects, tolerance, room, near=None):
        """Insert the sphere points ``p`` lying in faces ``tri`` (several per face allowed)
        where they are needed: in rounds, per face the point farthest (relative to the
        diagonal, on any object) from the chord at its direction is inserted if farther than
        ``tolerance`` (or ``force``), splitting the face in three; points within it are left
        out. ``where``: the point's positions on each object; ``owns (P, J)``: the vertex of
        each object each point is (-1: none).
        At most ``room`` points; a point whose three triangles would fall below the area
        bar on some pose is left out. ``near``: per object a triangle of it near each point
        (-1: none known; starts of later walks). Returns the number inserted."""
        todo = np.arange(p.shape[0])
        p = p.copy()
        tri = tri.copy()
        done = 0
        while todo.size and done < room:
            w = self._weights(p[todo], tri[todo])
            dev = np.zeros(todo.size)
            for j, o in enumerate(objects):
                chord = np.einsum("kj,kjd->kd", w, self.pos[j][self.f[tri[todo]]])
                dev = np.maximum(dev, np.linalg.norm(where[j][todo] - chord, axis=1) / o.diag)
            dev[force[todo]] = np.inf
            need = dev > tolerance
            todo, w, dev = todo[need], w[need], dev[need]
            if not todo.size:
                break
            pick = _best(tri[todo], dev, self.f.shape[0])
            pick = pick[pick >= 0]
            pick = pick[np.argsort(-dev[pick], kind="stable")[:room - done]]
            chosen = todo[pick]
            faces = tri[chosen]
            ww = np.maximum(w[pick], _NUDGE)
            ww = ww / ww.sum(axis=1, keepdims=True)
            corners = self.s[self.f[faces]]
            q = p[chosen]
            moved = w[pick].min(axis=1) < _NUDGE
            q[moved] = _unit(np.einsum("kj,kjd->kd", ww[moved], corners[moved]))
            # positions of the (moved) points: their own object's vertex never moves
            qpos = [where[j][chosen].copy() for j in range(len(objects))]
            if moved.any():
                for j, o in enumerate(objects):
                    other = moved & (owns[chosen, j] < 0)
                    if other.any():
                        qpos[j][other] = o.place(q[other], "resampled_topology")
            a, b, c = self.f[faces, 0], self.f[faces, 1], self.f[faces, 2]
            ok = np.ones(chosen.size, dtype=bool)
            for pos, scale in _poses_of(self.pos, qpos, objects):
                bar = 2.0 * AREA_BAR * scale ** 2
                for x, y in ((a, b), (b, c), (c, a)):
                    ok &= _area2_pts(pos[0][x], pos[0][y], pos[1]) > bar
            rest_mask = np.ones(todo.size, dtype=bool)
            rest_mask[pick[~ok]] = False          # left out for good
            chosen, faces, q, a, b, c = chosen[ok], faces[ok], q[ok], a[ok], b[ok], c[ok]
            qpos = [x[ok] for x in qpos]
            p[chosen] = q
            k0 = self.s.shape[0]
            new = k0 + np.arange(chosen.size)
            self.s = np.concatenate((self.s, q))
            for j in range(len(self.own)):
                self.own[j] = np.concatenate((self.own[j], owns[chosen, j]))
                self.pos[j] = np.concatenate((self.pos[j], qpos[j]))
                self.loc[j] = np.concatenate((self.loc[j], np.full(chosen.size, -1, np.int64)
                                              if near is None else near[j][chosen]))
            nf = self.f.shape[0]
            self.f[faces] = np.stack((a, b, new), axis=1)
            self.f = np.concatenate((self.f, np.stack((b, c, new), axis=1),
                                     np.stack((c, a, new), axis=1)))
            done += chosen.size
            # the other points of those faces go to the child holding them
            rest_mask[pick[ok]] = False
            slot = np.full(nf, -1, dtype=np.int64)
            slot[faces] = np.arange(faces.size)
            rest = todo[rest_mask]
            r = slot[tri[rest]]
            m = r >= 0
            if m.any():
                pts, rr = p[rest[m]], r[m]
                sa, sb, sc, sp = self.s[a[rr]], self.s[b[rr]], self.s[c[rr]], q[rr]
                e_ab = _dot(pts, np.cross(sa, sb))
                e_bc = _dot(pts, np.cross(sb, sc))
                e_ca = _dot(pts, np.cross(sc, sa))
                g_a = _dot(pts, np.cross(sp, sa))
                g_b = _dot(pts, np.cross(sp, sb))
                g_c = _dot(pts, np.cross(sp, sc))
                sc0 = np.minimum(np.minimum(e_ab, -g_b), g_a)
                sc1 = np.minimum(np.minimum(e_bc, -g_c), g_b)
                sc2 = np.minimum(np.minimum(e_ca, -g_a), g_c)
                which = np.argmax(np.stack((sc0, sc1, sc2), axis=1), axis=1)
                tri[rest[m]] = np.where(which == 0, faces[rr],
                                        np.where(which == 1, nf + rr, nf + faces.size + rr))
            todo = rest
        return done

    def _weights(self, p, tri):
        c = self.s[self.f[tri]]
        w = np.stack((_dot(p, np.cross(c[:, 1], c[:, 2])), _dot(p, np.cross(c[:, 2], c[:, 0])),
                      _dot(p, np.cross(c[:, 0], c[:, 1]))), axis=1)
        return w / np.maximum(w.sum(axis=1, keepdims=True), 1e-300)


def _area2_pts(a, b, c):
    return np.linalg.norm(np.cross(b - a, c - a), axis=1)


def _poses_of(corner_pos, point_pos, objects):
    """``((corner positions, point positions), scale)`` for each object and the midpoint of
    each consecutive pair (the poses whose triangles must keep an area)."""
    out = [((cp, pp), o.diag) for cp, pp, o in zip(corner_pos, point_pos, objects)]
    for j in range(len(objects) - 1):
        out.append(((0.5 * (corner_pos[j] + corner_pos[j + 1]),
                     0.5 * (point_pos[j] + point_pos[j + 1])),
                    max(objects[j].diag, objects[j + 1].diag)))
    return out


def _edge_pairs(f, n):
    """Interior edges as pairs of (face, side) half-edges."""
    h0 = f.reshape(-1)
    h1 = f[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(h0, h1) * n + np.maximum(h0, h1)
    order = np.argsort(key)
    k = key[order]
    pair = np.flatnonzero(k[1:] == k[:-1])
    return order[pair], order[pair + 1]


def _poses(mesh, objects):
    """Each object's positions and the midpoints of consecutive ones, with their scale."""
    out = [(p, o.diag) for p, o in zip(mesh.pos, objects)]
    for j in range(len(objects) - 1):
        out.append((0.5 * (mesh.pos[j] + mesh.pos[j + 1]),
                    max(objects[j].diag, objects[j + 1].diag)))
    return out


def _cross3(a, b):
    """Cross products of vectors given coordinate by coordinate (``(3, K)`` arrays)."""
    return np.stack((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]))


def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm3(a):
    return np.sqrt(_dot3(a, a))


def _flip(mesh, objects, tolerance, rounds=_FLIP_ROUNDS):
    """Delaunay flips on the sphere within the limits (see the module); returns the count.

    The points and positions are read coordinate by coordinate (``(3, K)`` gathers), so the
    products of the tests run over contiguous memory."""
    total = 0
    dirty = None
    st = np.ascontiguousarray(mesh.s.T)
    poses = [(np.ascontiguousarray(p.T), scale) for p, scale in _poses(mesh, objects)]
    for _ in range(rounds):
        f = mesh.f
        h1, h2 = _edge_pairs(f, st.shape[1])
        edges = h1.size
        if dirty is not None:
            # an edge whose two faces are unchanged and that was no candidate last round
            # fails the same tests again: only edges at faces that changed (flipped) or held
            # a candidate that lost the ranking are tested again
            near = dirty[h1 // 3] | dirty[h2 // 3]
            h1, h2 = h1[near], h2[near]
        f1, k1 = h1 // 3, h1 % 3
        f2, k2 = h2 // 3, h2 % 3
        u, v, w = f[f1, k1], f[f1, (k1 + 1) % 3], f[f1, (k1 + 2) % 3]
        x = f[f2, (k2 + 2) % 3]
        su, sv, sw, sx = st[:, u], st[:, v], st[:, w], st[:, x]
        n = _cross3(sv - su, sw - su)
        inc = _dot3(n, sx - su) / np.maximum(_norm3(n), 1e-300)
        cand = inc > 1e-12
        # the new triangles (u, x, w), (x, v, w) positive on the sphere
        d1 = _dot3(su, _cross3(sx, sw))
        d2 = _dot3(sx, _cross3(sv, sw))
        old = np.minimum(_dot3(su, _cross3(sv, sw)), _dot3(sv, _cross3(su, sx)))
        cand &= (d1 > 1e-3 * old) & (d2 > 1e-3 * old)
        idx = np.flatnonzero(cand)
        if not idx.size:
            break
        ok = np.ones(idx.size, dtype=bool)
        for j, (p, scale) in enumerate(poses):
            pu, pv, pw, px = p[:, u[idx]], p[:, v[idx]], p[:, w[idx]], p[:, x[idx]]
            bar = AREA_BAR * scale ** 2
            n1 = _cross3(px - pu, pw - pu)
            n2 = _cross3(pv - px, pw - px)
            ok &= (_norm3(n1) > 2 * bar) & (_norm3(n2) > 2 * bar)
            if j < len(objects):
                cr = _cross3(pv - pu, pw - px)
                ln = _norm3(cr)
                gap = np.abs(_dot3(pw - pu, cr)) / np.maximum(ln, 1e-300)
                ok &= gap <= tolerance * scale
                # no fold: the new normals agree with the old ones
                no = _cross3(pv - pu, pw - pu) + _cross3(pu - pv, px - pv)
                ok &= (_dot3(n1, no) > 0) & (_dot3(n2, no) > 0)
        idx = idx[ok]
        if not idx.size:
            break
        # one flip per face: an edge flips when it ranks first at both its faces
        rank = np.empty(idx.size, dtype=np.int64)
        rank[np.argsort(-inc[idx], kind="stable")] = np.arange(idx.size)[::-1]
        best = np.full(f.shape[0], -1, dtype=np.int64)
        np.maximum.at(best, f1[idx], rank)
        np.maximum.at(best, f2[idx], rank)
        passed = idx
        idx = idx[(best[f1[idx]] == rank) & (best[f2[idx]] == rank)]
        if not idx.size:
            break
        nf = f.copy()
        nf[f1[idx]] = np.stack((u[idx], x[idx], w[idx]), axis=1)
        nf[f2[idx]] = np.stack((x[idx], v[idx], w[idx]), axis=1)
        mesh.f = nf
        total += idx.size
        if idx.size < _FEW_FLIPS * edges:
            break
        dirty = np.zeros(f.shape[0], dtype=bool)
        dirty[f1[passed]] = True
        dirty[f2[passed]] = True
    return total


def _split_round(mesh, objects, tolerance, room, cache, func):
    """Split (2 to 4) the edges whose sphere midpoint ``m = unit(s_u + s_v)`` lies on some
    object farther than ``tolerance`` (relative to its diagonal) from the chord's midpoint,
    the worst first, at most one per face and ``room`` in all; returns the count split (-1
    when every chosen split was given up)."""
    f, s = mesh.f, mesh.s
    n = s.shape[0]
    h1, h2 = _edge_pairs(f, n)
    f1, k1 = h1 // 3, h1 % 3
    f2, k2 = h2 // 3, h2 % 3
    u, v, w = f[f1, k1], f[f1, (k1 + 1) % 3], f[f1, (k1 + 2) % 3]
    x = f[f2, (k2 + 2) % 3]
    key = np.minimum(u, v) * np.int64(1 << 31) + np.maximum(u, v)
    dev = np.full(key.size, -1.0)
    frac = np.full(key.size, 0.5)
    settled = np.zeros(key.size, dtype=bool)
    ck, cv, cf, cs = cache
    if ck.size:
        pos = np.clip(np.searchsorted(ck, key), 0, ck.size - 1)
        hit = ck[pos] == key
        dev[hit] = cv[pos[hit]]
        frac[hit] = cf[pos[hit]]
        settled[hit] = cs[pos[hit]]
    todo = np.flatnonzero(dev < 0)
    if todo.size:
        # an edge of the base's own triangulation is exact on the base
        native = np.zeros(todo.size, dtype=bool)
        if mesh.base_keys.size:
            at = np.clip(np.searchsorted(mesh.base_keys, key[todo]), 0,
                         mesh.base_keys.size - 1)
            native = mesh.base_keys[at] == key[todo]
        best = np.zeros(todo.size)
        for lam in _FRACTIONS:
            # the quarter points only where the midpoint strays a little already (one
            # crease crossing shows at the midpoint with at least half its depth)
            rows = np.arange(todo.size) if lam == 0.5 else np.flatnonzero(
                best > 0.25 * tolerance)
            if not rows.size:
                continue
            e = todo[rows]
            m = _unit((1.0 - lam) * s[u[e]] + lam * s[v[e]])
            d = np.zeros(rows.size)
            for j, (p, o) in enumerate(zip(mesh.pos, objects)):
                sel = np.flatnonzero(~native[rows]) if j == 0 else np.arange(rows.size)
                if not sel.size:
                    continue
                true = o.place(m[sel], func, _starts(mesh, j, u[e[sel]], v[e[sel]]))
                chord = (1.0 - lam) * p[u[e[sel]]] + lam * p[v[e[sel]]]
                d[sel] = np.maximum(d[sel], np.linalg.norm(true - chord, axis=1) / o.diag)
            worse = d > best[rows]
            best[rows[worse]] = d[worse]
            frac[e[worse]] = lam
        dev[todo] = best
    order = np.argsort(key)
    cache[:] = key[order], dev[order], frac[order], settled[order]
    idx = np.flatnonzero((dev > tolerance) & ~settled)
    if not idx.size or room <= 0:
        return 0
    if idx.size > room:
        # not room for all: the worst band first (the edges within half of the largest
        # deviation), so that the halves of a split edge still crossing a crease are split
        # again before the size goes to edges that stray less
        idx = idx[dev[idx] >= max(tolerance, 0.5 * float(dev[idx].max()))]
    rank = np.empty(idx.size, dtype=np.int64)
    rank[np.argsort(-dev[idx], kind="stable")] = np.arange(idx.size)[::-1]
    best = np.full(f.shape[0], -1, dtype=np.int64)
    np.maximum.at(best, f1[idx], rank)
    np.maximum.at(best, f2[idx], rank)
    idx = idx[(best[f1[idx]] == rank) & (best[f2[idx]] == rank)]
    idx = idx[np.argsort(-dev[idx], kind="stable")[:room]]
    if not idx.size:
        return 0
    u, v, w, x, f1, f2 = u[idx], v[idx], w[idx], x[idx], f1[idx], f2[idx]
    lam = frac[idx][:, None]
    m = _unit((1.0 - lam) * s[u] + lam * s[v])
    mpos, mloc = [], []
    for j, o in enumerate(objects):
        pos, loc = o.place(m, func, _starts(mesh, j, u, v), triangles=True)
        mpos.append(pos)
        mloc.append(loc)
    ok = np.ones(idx.size, dtype=bool)
    for pos, scale in _poses_of(mesh.pos, mpos, objects):
        bar = 2.0 * AREA_BAR * scale ** 2
        for y, z in ((u, w), (w, v), (v, x), (x, u)):
            ok &= _area2_pts(pos[0][y], pos[0][z], pos[1]) > bar
    if not ok.all():
        # a split that would leave a flat triangle is given up (settled in the cache) so
        # that the next round tries the others
        cache[3][np.searchsorted(cache[0], key[idx[~ok]])] = True
        if not ok.any():
            return -1
    u, v, w, x, f1, f2, m = u[ok], v[ok], w[ok], x[ok], f1[ok], f2[ok], m[ok]
    k0 = s.shape[0]
    new = k0 + np.arange(m.shape[0])
    mesh.s = np.concatenate((s, m))
    for j in range(len(mesh.own)):
        mesh.own[j] = np.concatenate((mesh.own[j], np.full(m.shape[0], -1, np.int64)))
        mesh.pos[j] = np.concatenate((mesh.pos[j], mpos[j][ok]))
        mesh.loc[j] = np.concatenate((mesh.loc[j], mloc[j][ok]))
    nf = f.copy()
    nf[f1] = np.stack((u, new, w), axis=1)
    nf[f2] = np.stack((v, new, x), axis=1)
    mesh.f = np.concatenate((nf, np.stack((new, v, w), axis=1), np.stack((new, u, x), axis=1)))
    return m.shape[0]


def _starts(mesh, j, a, b):
    """Triangles of object ``j`` to start the walks to points of edges ``(a, b)``: one
    holding ``a`` where known, else one holding ``b`` (-1: neither known)."""
    loc = mesh.loc[j]
    return np.where(loc[a] >= 0, loc[a], loc[b])


def _edge_deviation(mesh, objects, a, b, func):
    """Largest chord deviation (relative to the diagonal) of edges ``(a, b)`` at the
    fractions ``_FRACTIONS``."""
    sa, sb = mesh.s[a], mesh.s[b]
    best = np.zeros(a.size)
    for lam in _FRACTIONS:
        m = _unit((1.0 - lam) * sa + lam * sb)
        for j, (p, o) in enumerate(zip(mesh.pos, objects)):
            chord = (1.0 - lam) * p[a] + lam * p[b]
            true = o.place(m, func, _starts(mesh, j, a, b))
            best = np.maximum(best, np.linalg.norm(true - chord, axis=1) / o.diag)
    return best


def _deviation_flips(mesh, objects, tolerance, cache, func):
    """Flip edges whose chord strays farther than ``tolerance`` when the other diagonal of
    their quad strays less (a crease crossed at a vertex: no split can help), keeping every
    spherical triangle positive and every triangle above the area bar; returns the count."""
    f, s = mesh.f, mesh.s
    h1, h2 = _edge_pairs(f, s.shape[0])
    f1, k1 = h1 // 3, h1 % 3
    f2, k2 = h2 // 3, h2 % 3
    u, v, w = f[f1, k1], f[f1, (k1 + 1) % 3], f[f1, (k1 + 2) % 3]
    x = f[f2, (k2 + 2) % 3]
    key = np.minimum(u, v) * np.int64(1 << 31) + np.maximum(u, v)
    ck, cv = cache[0], cache[1]
    if not ck.size:
        return 0
    pos = np.clip(np.searchsorted(ck, key), 0, ck.size - 1)
    dev = np.where(ck[pos] == key, cv[pos], 0.0)
    idx = np.flatnonzero(dev > tolerance)
    if not idx.size:
        return 0
    su, sv, sw, sx = s[u[idx]], s[v[idx]], s[w[idx]], s[x[idx]]
    old = np.minimum(_dot(su, np.cross(sv, sw)), _dot(sv, np.cross(su, sx)))
    ok = (_dot(su, np.cross(sx, sw)) > 1e-3 * old) & (_dot(sx, np.cross(sv, sw)) > 1e-3 * old)
    for p, scale in _poses(mesh, objects):
        bar = 2.0 * AREA_BAR * scale ** 2
        pu, pv, pw, px = p[u[idx]], p[v[idx]], p[w[idx]], p[x[idx]]
        ok &= (_area2_pts(pu, px, pw) > bar) & (_area2_pts(px, pv, pw) > bar)
    idx = idx[ok]
    if not idx.size:
        return 0
    new = _edge_deviation(mesh, objects, w[idx], x[idx], func)
    better = new < 0.5 * dev[idx]
    idx = idx[better]
    if not idx.size:
        return 0
    rank = np.empty(idx.size, dtype=np.int64)
    rank[np.argsort(-dev[idx], kind="stable")] = np.arange(idx.size)[::-1]
    best = np.full(f.shape[0], -1, dtype=np.int64)
    np.maximum.at(best, f1[idx], rank)
    np.maximum.at(best, f2[idx], rank)
    idx = idx[(best[f1[idx]] == rank) & (best[f2[idx]] == rank)]
    nf = f.copy()
    nf[f1[idx]] = np.stack((u[idx], x[idx], w[idx]), axis=1)
    nf[f2[idx]] = np.stack((x[idx], v[idx], w[idx]), axis=1)
    mesh.f = nf
    return idx.size


def _links(links, objects, func):
    """Validated groups of ``(object, vertex)`` that must be one vertex of the result."""
    out = []
    for group in links or ():
        seen = set()
        rows = []
        for item in group:
            try:
                j, i = (int(x) for x in item)
            except (TypeError, ValueError):
                _validate.fail(func, "links must be groups of (object, vertex) pairs")
            if not (0 <= j < len(objects) and 0 <= i < objects[j].v.shape[0]):
                _validate.fail(func, f"link ({j}, {i}) names no vertex of an object")
            if j in seen:
                _validate.fail(func, f"a link names two vertices of object {j}")
            seen.add(j)
            rows.append((j, i))
        if len(rows) > 1:
            out.append(rows)
    used = [(j, i) for g in out for j, i in g]
    if len(set(used)) < len(used):
        _validate.fail(func, "a vertex is in two links")
    return out


def _fix_owned(mesh, objects):
    """Points merged after their positions were computed: each object's own vertex."""
    for j, o in enumerate(objects):
        m = mesh.own[j] >= 0
        mesh.pos[j][m] = o.v[mesh.own[j][m]]


def resample_stages(vertices, faces, spheres, size=None, tolerance=TOLERANCE, links=(),
                    _func="resampled_topology"):
    """:func:`resampled_topology` in stages: a generator yielding the name of each stage
    done (``"insert"``, ``"flip"``, ``"refine"`` ...); its return value
    (``StopIteration.value``) is the result."""
    func = _func
    count = len(vertices)
    if count < 2 or len(faces) != count or len(spheres) != count:
        _validate.fail(func, "give two or more objects, each with vertices, faces and a "
                             "sphere map")
    tol = _validate.finite_scalar(tolerance, func, "tolerance", minimum=0.0)
    if not tol > 0:
        _validate.fail(func, "tolerance must be > 0")
    objects, mirrored = [], []
    for j in range(count):
        label = str(j + 1)
        v, f, s, mir = _prepare(vertices[j], faces[j], spheres[j], func, label,
                                f"the sphere map of mesh {label}")
        objects.append(_Object(v, f, s))
        mirrored.append(mir)
    if len(set(mirrored)) > 1:
        _validate.fail(func, "the sphere maps have opposite handedness (one map is mirrored "
                             "relative to its outward faces)")
    face_counts = [o.f.shape[0] for o in objects]
    groups = _links(links, objects, func)
    # the object of most triangles is the base: its triangulation is the start
    first = int(np.argmax(face_counts))
    perm = [first] + [j for j in range(count) if j != first]
    back = [perm.index(j) for j in range(count)]
    objects = [objects[j] for j in perm]
    groups = [sorted((back[j], i) for j, i in g) for g in groups]
    target = default_size(face_counts) if size is None else \
        _validate.count(size, func, "size")
    smallest = objects[0].f.shape[0]
    if target < smallest:
        _validate.fail(func, f"size must be at least {smallest} triangles (the larger "
                             f"object's), got {target}")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        base_s, base_f = objects[0].s, objects[0].f
        mesh = _Mesh(base_s, base_f, objects, func)
        mesh.own[0] = np.arange(base_s.shape[0])
        mesh.pos[0] = objects[0].v.copy()
        # 2. every object's vertices, where needed; linked vertices (features) forced, one
        sizes = [o.v.shape[0] for o in objects]
        start = np.concatenate(([0], np.cumsum(sizes)))
        owns = np.full((int(start[-1]), count), -1, dtype=np.int64)
        for j in range(count):
            owns[start[j]:start[j + 1], j] = np.arange(sizes[j])
        p = np.concatenate([o.s for o in objects])
        keep = np.ones(p.shape[0], dtype=bool)
        force = np.zeros(p.shape[0], dtype=bool)
        for group in groups:
            rows = [int(start[j] + i) for j, i in group]
            head = rows[0]
            for (j, i), r in zip(group, rows):
                if group[0][0] == 0:
                    mesh.own[j][group[0][1]] = i      # merged with a base vertex
                else:
                    owns[head, j] = i
                if r != head:
                    keep[r] = False
            force[head] = True
        keep[:sizes[0]] = False
        p, owns, force = p[keep], owns[keep], force[keep]
        loc, _ = _locate(p, objects[0].tri, func, "a vertex")
        at, near = [], []
        for j, o in enumerate(objects):
            pos = np.empty((p.shape[0], 3))
            tri = np.empty(p.shape[0], dtype=np.int64)
            m = owns[:, j] >= 0
            pos[m] = o.v[owns[m, j]]
            tri[m] = o.around(owns[m, j])
            if j == 0:
                rows = np.flatnonzero(~m)
                corners = o.f[loc[rows]]
                w = _bary(p[rows], o.s[corners[:, 0]], o.s[corners[:, 1]], o.s[corners[:, 2]])
                pos[rows] = np.einsum("kj,kjd->kd", w, o.v[corners])
                tri[rows] = loc[rows]
            else:
                pos[~m], tri[~m] = o.place(p[~m], func, triangles=True)
            at.append(pos)
            near.append(tri)
        yield "locate"
        room = (target - mesh.f.shape[0]) // 2
        mesh.insert(p, loc, at, owns, force, objects, 0.5 * tol, room, near)
        yield "insert"
        _flip(mesh, objects, tol)
        yield "flip"
        # 4. refinement where a chord strays from a surface
        cache = [np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0, bool)]
        for _ in range(_REFINE_ROUNDS):
            room = (target - mesh.f.shape[0]) // 2
            split = _split_round(mesh, objects, tol, room, cache, func)
            fixed = _deviation_flips(mesh, objects, tol, cache, func)
            if split <= 0 and not fixed:
                break
            _flip(mesh, objects, tol, rounds=_REFINE_FLIPS)
            yield "refine"
        _split_round(mesh, objects, tol, 0, cache, func)
        deviation = float(cache[1].max()) if cache[1].size else 0.0
        _fix_owned(mesh, objects)
        f = mesh.f
        s = mesh.s
        det = _tri_det(s, f)
    if not (det > 0).all():
        _validate.fail(func, f"the resampled mesh has {int(np.count_nonzero(~(det > 0)))} "
                             f"triangle(s) flat or folded on the sphere (numerically "
                             f"degenerate sphere maps)")
    pos = [_validate.finite_result(mesh.pos[back[j]], func, what="points")
           for j in range(count)]
    if mirrored[0]:
        f = f[:, ::-1]
    info = {"triangles": int(f.shape[0]), "size": int(target), "deviation": deviation}
    return pos, np.ascontiguousarray(f, dtype=np.int64), info


def resampled_topology(vertices, faces, spheres, size=None, tolerance=TOLERANCE, links=()):
    """Two or more objects on one resampled common topology (techniques §6, "Mapping
    to a sphere"; see the module for the construction).

    ``vertices``, ``faces``, ``spheres``: sequences (one entry per object) of ``(N_j, 3)``
    vertices, ``(F_j, 3)`` faces of a closed mesh (made outward here) and ``(N_j, 3)`` unit
    vectors mapping its vertices onto the sphere without fold-overs, aligned with each
    other (all of one handedness). ``size``: the largest triangle count of the result
    (default :func:`default_size`, at least the larger object's count): the vertices of the
    object with the most triangles are all kept, then the other objects' where the chords
    need them, then edges whose chords stray farther than ``tolerance`` (relative to the
    object's bounding-box diagonal) from a surface are split. ``links``: groups of
    ``(object, vertex)`` pairs that become one vertex (feature pairs). Returns new
    ``(points, faces)``: ``points`` a list of ``(K, 3)`` float64 arrays, the common vertices
    on each object (the base object's vertices first, exactly; every inserted vertex of an
    object appears exactly in its array), ``faces (T, 3)`` int64, outward, closed, genus 0.
    Bad input raises ValueError (counts, shapes, fold-overs, opposite handedness, links).
    """
    stages = resample_stages(vertices, faces, spheres, size=size, tolerance=tolerance,
                             links=links)
    while True:
        try:
            next(stages)
        except StopIteration as done:
            return done.value[:2]
