# SPDX-License-Identifier: GPL-3.0-or-later
"""Surface sampling and point-to-surface distances, to measure morphs (techniques §6).

The endpoint fidelity of a morph is the symmetric (two-sided, sampled Hausdorff) distance

    D(A, B) = max( max_{p in S_A} dist(p, B), max_{q in S_B} dist(q, A) )

between two triangle meshes, ``S_X`` points sampled uniformly by area on X (plus X's
vertices) and ``dist(p, X)`` the exact distance from ``p`` to the nearest triangle of X.
"""

import numpy as np

from .. import _validate
from . import _mesh

__all__ = ["triangle_areas", "sample_surface", "point_mesh_distance", "surface_distance"]

# Point-triangle pairs per block of point_mesh_distance.
_PAIR_BLOCK = 1 << 20


def _areas(v, f):
    return 0.5 * np.linalg.norm(_mesh.face_normals(v, f), axis=1)


def triangle_areas(vertices, faces):
    """Triangle areas ``|(b - a) x (c - a)| / 2`` (techniques §6); new ``(F,)`` float64."""
    func = "triangle_areas"
    v, f = _mesh.mesh(vertices, faces, func)
    return _areas(v, f)


def _sample(v, f, count, seed):
    area = _areas(v, f)
    total = float(area.sum())
    rng = np.random.default_rng(seed)
    if not total > 0.0:
        return v.copy()
    tri = rng.choice(f.shape[0], size=count, p=area / total)
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    a, b, c = v[f[tri, 0]], v[f[tri, 1]], v[f[tri, 2]]
    return ((1 - s)[:, None] * a + (s * (1 - r2))[:, None] * b + (s * r2)[:, None] * c)


def sample_surface(vertices, faces, count, seed=0):
    """Points spread uniformly by area over a triangle mesh (techniques §6).

    A triangle is chosen with probability proportional to its area, then the point
    ``(1 - sqrt r1) a + sqrt r1 (1 - r2) b + sqrt r1 r2 c`` for uniform ``r1, r2`` (uniform
    on the triangle). ``count`` >= 1; ``seed`` an integer for ``numpy.random.default_rng``.
    Returns a new ``(count, 3)`` float64 array.
    """
    func = "sample_surface"
    v, f = _mesh.mesh(vertices, faces, func)
    k = _validate.count(count, func, "count")
    if k < 1:
        _validate.fail(func, "count must be >= 1")
    sd = _validate.count(seed, func, "seed")
    return _sample(v, f, k, sd)


def _pair_dist2(q, a, b, c):
    """Squared distance from points ``q`` to triangles ``(a, b, c)`` (all ``(M, 3)``)."""
    e0, e1, w = b - a, c - a, q - a
    n = np.cross(e0, e1)
    nn = np.einsum("ij,ij->i", n, n)
    d00 = np.einsum("ij,ij->i", e0, e0)
    d01 = np.einsum("ij,ij->i", e0, e1)
    d11 = np.einsum("ij,ij->i", e1, e1)
    d20 = np.einsum("ij,ij->i", w, e0)
    d21 = np.einsum("ij,ij->i", w, e1)
    denom = d00 * d11 - d01 * d01
    ok = (denom > 0) & (nn > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = (d11 * d20 - d01 * d21) / denom
        gamma = (d00 * d21 - d01 * d20) / denom
        wn = np.einsum("ij,ij->i", w, n)
        plane = wn * wn / nn
    inside = ok & (beta >= 0) & (gamma >= 0) & (beta + gamma <= 1)
    best = np.where(inside, plane, np.inf)
    for s0, s1 in ((a, b), (b, c), (c, a)):
        e = s1 - s0
        ws = q - s0
        l2 = np.einsum("ij,ij->i", e, e)
        lam = np.clip(np.einsum("ij,ij->i", ws, e) / np.where(l2 > 0, l2, 1.0), 0.0, 1.0)
        r = ws - lam[:, None] * e
        np.minimum(best, np.einsum("ij,ij->i", r, r), out=best)
    return best


def _spread_bits(x):
    """Spread the low 10 bits of ``x`` (uint64) to every third bit (Morton order)."""
    x = x & np.uint64(0x3FF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x030000FF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x0300F00F)
    x = (x | (x << np.uint64(4))) & np.uint64(0x030C30C3)
    x = (x | (x << np.uint64(2))) & np.uint64(0x09249249)
    return x


def _clusters(g, size):
    """Triangle indices ``(groups, size)`` of spatially coherent groups (Morton order of the
    centroids ``g``; the last group is padded by repeating its last triangle)."""
    lo, hi = g.min(axis=0), g.max(axis=0)
    cell = np.floor((g - lo) / np.maximum(hi - lo, 1e-300) * 1023.0).astype(np.uint64)
    code = (_spread_bits(cell[:, 0]) | (_spread_bits(cell[:, 1]) << np.uint64(1))
            | (_spread_bits(cell[:, 2]) << np.uint64(2)))
    order = np.argsort(code, kind="stable")
    pad = (-order.size) % size
    order = np.concatenate((order, np.full(pad, order[-1])))
    return order.reshape(-1, size)


def _distance(p, v, f):
    """Exact distance from each point to the nearest triangle.

    Triangles are grouped (16 neighbours in Morton order of their centroids); a group with
    centre ``G`` and radius ``R`` (every point of its triangles within ``R`` of ``G``) has
    ``|q - G| - R <= dist(q, group) <= |q - G| + R``. Per point only the groups whose lower
    bound is below the smallest upper bound are kept, then the same test per triangle
    (centroid ``g``, radius ``rho``); the survivors are measured exactly
    (:func:`_pair_dist2`).
    """
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    g = (a + b + c) / 3.0
    rho = np.sqrt(np.max([np.einsum("ij,ij->i", x - g, x - g) for x in (a, b, c)], axis=0))
    groups = _clusters(g, 16 if f.shape[0] >= 256 else 1)
    gc = g[groups].mean(axis=1)
    gr = (np.linalg.norm(g[groups] - gc[:, None, :], axis=2) + rho[groups]).max(axis=1)
    gg = np.einsum("ij,ij->i", gc, gc)
    out = np.empty(p.shape[0])
    block = max(1, _PAIR_BLOCK // groups.shape[0])
    for lo in range(0, p.shape[0], block):
        q = p[lo:lo + block]
        qq = np.einsum("ij,ij->i", q, q)[:, None]
        dc = np.sqrt(np.maximum(qq - 2.0 * (q @ gc.T) + gg, 0.0))
        upper = (dc + gr).min(axis=1)
        slack = 1e-9 * (upper + np.sqrt(qq[:, 0])) + 1e-300
        ii, jj = np.nonzero(dc - gr <= (upper + slack)[:, None])
        ii = np.repeat(ii, groups.shape[1])
        tri = groups[jj].reshape(-1)
        # Second level: the same bound per triangle of the candidate groups.
        dt = np.linalg.norm(q[ii] - g[tri], axis=1)
        starts = np.flatnonzero(np.r_[True, ii[1:] != ii[:-1]])
        upper_t = np.minimum.reduceat(dt + rho[tri], starts)
        rows = np.repeat(np.arange(starts.size), np.diff(np.r_[starts, ii.size]))
        keep = dt - rho[tri] <= upper_t[rows] + slack[ii]
        ii, tri = ii[keep], tri[keep]
        d2 = _pair_dist2(q[ii], a[tri], b[tri], c[tri])
        starts = np.flatnonzero(np.r_[True, ii[1:] != ii[:-1]])
        out[lo:lo + block] = np.sqrt(np.maximum(np.minimum.reduceat(d2, starts), 0.0))
    return out


def point_mesh_distance(points, vertices, faces):
    """Distance from each point to the nearest point of a triangle mesh (techniques §6).

    Per triangle the distance is the distance to the plane when the projection
    ``q - ((q - a) . n / |n|^2) n`` has barycentric coordinates in ``[0, 1]``, else the
    smallest distance to its three edges ``|q - s - clamp((q - s) . e / |e|^2, 0, 1) e|``;
    the minimum over all triangles, vectorised; groups of nearby triangles whose bounding
    sphere is farther than the nearest group's far side are skipped (exact pruning).
    Returns a new ``(P,)`` float64 array.
    """
    func = "point_mesh_distance"
    p = _validate.as_f64(_validate.points(points, func, "points"))
    v, f = _mesh.mesh(vertices, faces, func)
    return _distance(p, v, f)


def surface_distance(vertices_a, faces_a, vertices_b, faces_b, samples=2000, seed=0):
    """Symmetric sampled distance between two meshes (techniques §6).

    ``D = max(max_{p in S_A} dist(p, B), max_{q in S_B} dist(q, A))`` where ``S_X`` is
    ``samples`` area-uniform points of X (:func:`sample_surface`) plus X's vertices and
    ``dist`` is :func:`point_mesh_distance`. Returns a Python float.
    """
    func = "surface_distance"
    va, fa = _mesh.mesh(vertices_a, faces_a, func, "mesh A ")
    vb, fb = _mesh.mesh(vertices_b, faces_b, func, "mesh B ")
    k = _validate.count(samples, func, "samples")
    sd = _validate.count(seed, func, "seed")
    used_a = va[np.unique(fa)]
    used_b = vb[np.unique(fb)]
    sa = np.concatenate((_sample(va, fa, k, sd), used_a)) if k else used_a
    sb = np.concatenate((_sample(vb, fb, k, sd + 1), used_b)) if k else used_b
    return float(max(_distance(sa, vb, fb).max(), _distance(sb, va, fa).max()))
