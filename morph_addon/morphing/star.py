# SPDX-License-Identifier: GPL-3.0-or-later
"""Morphing star-shaped polyhedra (techniques §6).

A closed polyhedron is star-shaped when some point sees all of it; the set of such points,
the **kernel**, is the intersection of the inner half-spaces of its faces::

    K = { x : n_f . (x - p_f) <= 0 for every face f }

(``n_f`` the unit outward normal, ``p_f`` a vertex of face ``f``). :func:`kernel_point`
finds the point of ``K`` deepest inside (the Chebyshev centre), a linear programme

    maximise s   subject to   n_f . x + s <= n_f . p_f   for every face f

solved here by a revised simplex method on its dual (4 equality rows, one column per
face; by cutting planes on meshes of more than 32768 faces). Both surfaces are then sampled by rays
``c + r d`` from their centres, each ray hitting the surface once (:func:`ray_mesh_hits`,
Moller-Trumbore), and the intermediate mesh has one vertex per direction::

    p_d(t) = (1 - t) (c_A + r_A(d) d) + t (c_B + r_B(d) d)

The directions (:func:`star_directions`, the default) are a geodesic grid whose size
follows the inputs' resolution, plus rays through the corners and along the creases of
both meshes, triangulated by the convex hull of the unit directions (their spherical
Delaunay triangulation): tips and sharp edges fall on rays instead of between them. The
fidelity measure is the two-sided Hausdorff distance between each endpoint model and its
object, ``max(max_{p in A'} dist(p, A), max_{q in A} dist(q, A'))``, relative to the
object's bounding-box diagonal (:func:`.sampling.surface_distance`): below 1% on coarse,
sharp star-shaped meshes (cubes, 13-15 vertex spiky shapes, star bipyramids: 0.01-0.7%),
where the icosahedron rays alone (:func:`sphere_directions`, ``subdivisions=4``) cut the
tips off by 2-4%.

Meshes must be closed and consistently oriented (the orientation is made outward by the
sign of the enclosed volume). Arrays returned are new float64 / int64 arrays; bad input
and shapes that are not star-shaped raise ``ValueError("<function>: <problem>")``.
"""

import math

import numpy as np

from .. import _validate
from . import _mesh, raycast
from .same import _lerp

__all__ = [
    "STRICT",
    "MAX_SUBDIVISIONS",
    "kernel_point",
    "is_star_shaped",
    "MAX_RAYS",
    "HULL_LIMIT",
    "sphere_directions",
    "star_directions",
    "ray_mesh_hits",
    "star_targets",
    "star_morph",
]

STRICT = 1e-8
"""A centre sees a face when ``n_f . (c - p_f) < -STRICT * diagonal`` (strictly inside its
plane, by a margin relative to the bounding-box diagonal)."""

MAX_SUBDIVISIONS = 7
"""Highest icosahedron subdivision level (``10 * 4^7 + 2 = 163842`` directions)."""

# Barycentric slack of the ray-triangle test (defined in .raycast): a ray through an edge
# or a vertex hits both (all) neighbouring triangles instead of slipping between them.
_BARY_SLACK = raycast._BARY_SLACK

_LP_TOL = 1e-11
_LP_MAX_ITER = 20000


# ------------------------------------------------------------------------------- LP solver

def _simplex(mat, rhs, cost, basis, allowed):
    """Revised simplex for ``min cost . y, mat y = rhs, y >= 0`` from a feasible ``basis``.

    ``mat`` (m, n) with small m. Dantzig's rule, switching to Bland's rule (smallest index)
    while the objective stalls, which prevents cycling. Returns ``(status, basis)`` with
    status "optimal" or "unbounded".
    """
    stall, best = 0, math.inf
    for _ in range(_LP_MAX_ITER):
        bmat = mat[:, basis]
        x_b = np.linalg.solve(bmat, rhs)
        pi = np.linalg.solve(bmat.T, cost[basis])
        reduced = cost - pi @ mat
        reduced[~allowed] = math.inf
        reduced[basis] = math.inf
        objective = float(cost[basis] @ x_b)
        if objective < best - 1e-14:
            best, stall = objective, 0
        else:
            stall += 1
        if stall > 10:
            candidates = np.flatnonzero(reduced < -_LP_TOL)
            if candidates.size == 0:
                return "optimal", basis
            j = int(candidates[0])
        else:
            j = int(np.argmin(reduced))
            if not reduced[j] < -_LP_TOL:
                return "optimal", basis
        d = np.linalg.solve(bmat, mat[:, j])
        rows = np.flatnonzero(d > 1e-12)
        if rows.size == 0:
            return "unbounded", basis
        ratios = np.maximum(x_b[rows], 0.0) / d[rows]
        low = ratios.min()
        ties = rows[ratios <= low + 1e-15]
        leave = int(ties[np.argmin(np.asarray(basis)[ties])])
        basis = basis.copy()
        basis[leave] = j
    return "iterations", basis


def _chebyshev(normals, offsets):
    """Maximise ``s`` subject to ``normals x + s <= offsets``; returns ``(x, s)`` or None
    when the region is unbounded (the normals do not surround the origin).

    ``normals`` ``(F, dim)`` (3 for meshes, 2 for the slices of :mod:`.axial`). Solved
    through the dual ``min offsets . y, [normals | 1]^T y = (0, ..., 0, 1), y >= 0`` (two
    phases with ``dim + 1`` artificial columns); the primal optimum is the dual's simplex
    multipliers.
    """
    f, dim = normals.shape
    k = dim + 1
    mat = np.zeros((k, f + k))
    mat[:dim, :f] = normals.T
    mat[dim, :f] = 1.0
    mat[:, f:] = np.eye(k)
    rhs = np.zeros(k)
    rhs[dim] = 1.0
    basis = np.arange(f, f + k)
    phase1 = np.zeros(f + k)
    phase1[f:] = 1.0
    allowed = np.ones(f + k, dtype=bool)
    status, basis = _simplex(mat, rhs, phase1, basis, allowed)
    x_b = np.linalg.solve(mat[:, basis], rhs)
    if status != "optimal" or float(phase1[basis] @ x_b) > 1e-9:
        return None
    for row in range(k):                 # drive artificials (at zero) out of the basis
        if basis[row] >= f:
            inv_row = np.linalg.solve(mat[:, basis].T, np.eye(k)[row])
            vals = np.abs(inv_row @ mat[:, :f])
            vals[basis[basis < f]] = 0.0
            j = int(np.argmax(vals))
            if vals[j] > 1e-9:
                basis = basis.copy()
                basis[row] = j
    if (basis >= f).any():
        return None
    cost = np.concatenate((offsets, np.zeros(k)))
    allowed[f:] = False
    status, basis = _simplex(mat, rhs, cost, basis, allowed)
    if status != "optimal":
        return None
    z = np.linalg.solve(mat[:, basis].T, cost[basis])
    return z[:dim], float(z[dim])


_CUT_FACES = 32768        # meshes of more faces: the kernel's LP by cutting planes
_CUT_START = 1024         # constraints of the first cutting-plane round
_CUT_ADD = 1024           # most violated constraints added per round


def _chebyshev_cuts(normals, offsets):
    """:func:`_chebyshev` on many faces by cutting planes: solved on a subset (the faces
    whose normals are most aligned with 42 spread directions, and a fixed sample), then
    the most violated faces added until none is (the subset's optimum is then the whole
    problem's: it is feasible for all faces and optimal for fewer)."""
    f = normals.shape[0]
    if f <= _CUT_FACES:
        return _chebyshev(normals, offsets)
    spread = _icosphere(1)[0]
    extreme = np.argmax(normals @ spread.T, axis=0)
    sample = np.linspace(0, f - 1, _CUT_START).astype(np.int64)
    subset = np.unique(np.concatenate((extreme, sample)))
    while True:
        result = _chebyshev(normals[subset], offsets[subset])
        if result is None:
            return _chebyshev(normals, offsets)
        x, s = result
        slack = normals @ x + s - offsets
        bad = np.flatnonzero(slack > 1e-12)
        bad = bad[~np.isin(bad, subset)]
        if bad.size == 0:
            return result
        worst = bad[np.argsort(-slack[bad], kind="stable")[:_CUT_ADD]]
        subset = np.union1d(subset, worst)


# ------------------------------------------------------------------------------ kernel

def _planes(v, f):
    """Unit outward normals and offsets ``n . p`` of the non-degenerate faces."""
    n = _mesh.face_normals(v, f)
    length = np.linalg.norm(n, axis=1)
    keep = length > _mesh._FLAT * _mesh.diagonal(v) ** 2
    unit = n[keep] / length[keep, None]
    return unit, np.einsum("ij,ij->i", unit, v[f[keep, 0]])


def _blocking(v, f, centre):
    """Number of faces whose plane the centre is not strictly inside (by STRICT * diag)."""
    unit, off = _planes(v, f)
    slack = unit @ centre - off
    return int(np.count_nonzero(slack >= -STRICT * _mesh.diagonal(v)))


def _kernel(v, f, func, label=""):
    """The Chebyshev centre of the kernel of a closed, outward-oriented mesh."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    mid, diag = 0.5 * (lo + hi), _mesh.diagonal(v)
    w = (v - mid) / diag
    unit, off = _planes(w, f)
    result = _chebyshev_cuts(unit, off)
    if result is None:
        _validate.fail(func, f"{label}kernel is unbounded or could not be found (the mesh "
                             f"does not enclose a region)")
    x, s = result
    centre = mid + diag * x
    if not s > STRICT:
        blocked = _blocking(v, f, centre)
        _validate.fail(func, f"{label}not star-shaped: {max(blocked, 1)} faces block "
                             f"visibility (from the deepest point, the kernel is empty)")
    return centre


def kernel_point(vertices, faces):
    """A point strictly inside the kernel of a closed star-shaped mesh (techniques §6).

    The kernel is ``{x : n_f . (x - p_f) <= 0 for all faces f}`` (outward unit normals
    ``n_f``); the returned point is its Chebyshev centre, the solution of the linear
    programme ``maximise s subject to n_f . x + s <= n_f . p_f`` (the centre of the largest
    ball inside the kernel), solved by a two-phase revised simplex method on the dual in
    coordinates scaled to the bounding box. It is inside every face plane by at least
    ``STRICT`` times the bounding-box diagonal. Returns a new ``(3,)`` float64 array.

    ValueError for an open, non-manifold or inconsistently oriented mesh, and
    ``"kernel_point: not star-shaped: N faces block visibility ..."`` when the kernel is
    empty (``N`` counted from the LP's best point).
    """
    func = "kernel_point"
    v, f = _mesh.mesh(vertices, faces, func)
    f = _mesh.closed_oriented(v, f, func, "mesh ")
    return _kernel(v, f, func)


def is_star_shaped(vertices, faces, centre):
    """Whether ``centre`` sees the whole mesh, and how many faces block (techniques §6).

    ``centre`` is in the kernel when ``n_f . (c - p_f) < 0`` for every face (outward unit
    normals; degenerate faces are skipped); here strictly, by ``STRICT`` times the
    bounding-box diagonal. Returns ``(star_shaped, blocking)``: a bool and the number of
    faces whose plane the centre is not strictly inside. ValueError for an open,
    non-manifold or inconsistently oriented mesh.
    """
    func = "is_star_shaped"
    v, f = _mesh.mesh(vertices, faces, func)
    c = _validate.vector(centre, func, "centre")
    f = _mesh.closed_oriented(v, f, func, "mesh ")
    blocked = _blocking(v, f, c)
    return blocked == 0, blocked


# --------------------------------------------------------------------------------- rays

_PHI = (1.0 + math.sqrt(5.0)) / 2.0
_ICO_V = np.array([[-1, _PHI, 0], [1, _PHI, 0], [-1, -_PHI, 0], [1, -_PHI, 0],
                   [0, -1, _PHI], [0, 1, _PHI], [0, -1, -_PHI], [0, 1, -_PHI],
                   [_PHI, 0, -1], [_PHI, 0, 1], [-_PHI, 0, -1], [-_PHI, 0, 1]], dtype=np.float64)
_ICO_F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
                   [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
                   [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
                   [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)


def _icosphere(level):
    v = _ICO_V / np.linalg.norm(_ICO_V, axis=1, keepdims=True)
    f = _ICO_F
    for _ in range(level):
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        n = v.shape[0]
        starts = np.concatenate((a, b, c))
        ends = np.concatenate((b, c, a))
        keys = np.minimum(starts, ends) * n + np.maximum(starts, ends)
        uniq, inverse = np.unique(keys, return_inverse=True)
        inverse = inverse.reshape(-1)
        mids = v[uniq // n] + v[uniq % n]
        mids /= np.linalg.norm(mids, axis=1, keepdims=True)
        k = f.shape[0]
        ab, bc, ca = n + inverse[:k], n + inverse[k:2 * k], n + inverse[2 * k:]
        v = np.concatenate((v, mids))
        f = np.concatenate((np.stack((a, ab, ca), 1), np.stack((b, bc, ab), 1),
                            np.stack((c, ca, bc), 1), np.stack((ab, bc, ca), 1)))
    return v, f


def sphere_directions(subdivisions):
    """Unit directions of a subdivided icosahedron and its triangles (techniques §6).

    Level 0 is the icosahedron (12 directions, 20 triangles); each level splits every
    triangle into four at its edge midpoints, pushed onto the unit sphere: ``K = 10 * 4^s + 2``
    directions and ``T = 20 * 4^s`` triangles (level 4: 2562 and 5120). The triangles are
    oriented outward (counter-clockwise seen from outside). ``subdivisions``: an integer in
    ``0..MAX_SUBDIVISIONS``. Returns new ``(dirs (K, 3) float64, tris (T, 3) int64)``.
    """
    func = "sphere_directions"
    level = _validate.count(subdivisions, func, "subdivisions")
    if level > MAX_SUBDIVISIONS:
        _validate.fail(func, f"subdivisions must be <= {MAX_SUBDIVISIONS}, got {level}")
    return _icosphere(level)


def _hits(v, f, origin, dirs):
    """Farthest hit distance per ray (NaN for a miss), vectorised Moller-Trumbore.

    With ``e1 = v1 - v0, e2 = v2 - v0, n = e1 x e2, w = o - v0``:
    ``det = -d . n``, ``u = d . (e2 x w) / det``, ``v = d . (w x e1) / det``,
    ``t = e2 . (w x e1) / det``; a hit when ``u, v >= -1e-9, u + v <= 1 + 1e-9, t > 0``.
    Only the candidate pairs of a cube-map bucket grid around the origin are tested
    (:func:`.raycast.farthest_hits`; all pairs for small inputs), with the result of
    testing every pair.
    """
    return raycast.farthest_hits(v, f, origin, dirs)


def _directions(value, func, name="dirs"):
    d = _validate.as_f64(_validate.points(value, func, name))
    if d.shape[0] == 0:
        _validate.fail(func, f"{name} is empty")
    big = np.abs(d).max(axis=1)      # pre-scale: no overflow (1e300) / underflow (1e-300)
    if not (big > 0).all():
        _validate.fail(func, f"{name} contains a zero vector (row {int(np.argmin(big))})")
    d = d / big[:, None]
    length = np.linalg.norm(d, axis=1)
    return d / length[:, None]


def ray_mesh_hits(vertices, faces, origin, dirs):
    """Distance along each ray ``origin + r d`` to its farthest hit (techniques §6).

    Vectorised Moller-Trumbore ray-triangle intersection: with ``e1 = v1 - v0``,
    ``e2 = v2 - v0``, ``w = origin - v0``, ``det = -d . (e1 x e2)``,
    ``u = d . (e2 x w) / det``, ``v = d . (w x e1) / det``, ``r = e2 . (w x e1) / det``;
    a hit when ``u, v >= 0``, ``u + v <= 1`` (with a 1e-9 slack so rays through edges and
    vertices do not slip through) and ``r > 0``. ``dirs`` ``(K, 3)`` are normalised first,
    so ``r`` is a distance. For a star-shaped mesh seen from its kernel every ray hits
    exactly once. All rays share the origin, so only the (ray, face) pairs of a
    central-projection bucket grid are tested: the faces' cones from the origin binned
    into the cells of a cube map, each ray tested against the faces of its cell
    (:mod:`.raycast`); the result is that of testing every pair (brute force for small
    inputs). Returns a new ``(K,)`` float64 array; ValueError names how many rays miss
    (and the first one).
    """
    func = "ray_mesh_hits"
    v, f = _mesh.mesh(vertices, faces, func)
    o = _validate.vector(origin, func, "origin")
    d = _directions(dirs, func)
    r = _hits(v, f, o, d)
    missed = np.flatnonzero(np.isnan(r))
    if missed.size:
        _validate.fail(func, f"{missed.size} of {d.shape[0]} rays miss the mesh (first: ray "
                             f"{int(missed[0])}, direction {tuple(np.round(d[missed[0]], 6))})")
    return r


# ------------------------------------------------------------------- adaptive directions

MAX_RAYS = 163842
"""Most rays of the resolution-following grid (:func:`star_directions`): the icosahedron
grid of frequency 128, the size of level 7 of :func:`sphere_directions`."""

HULL_LIMIT = 20000
"""Most rays for which :func:`star_directions` adds the rays through the corners and along
the creases of the meshes to the grid (and triangulates them all by their convex hull):
a grid of more rays (inputs of more than about 20000 vertices) is used alone, and corner
and crease rays beyond this count are left out (corners are kept first)."""

_BASE_FREQ = 16          # the grid of the adaptive sampling has at least 10 * 16^2 + 2 rays
_MAX_FREQ = 128
_MERGE = 1e-6            # directions closer than this * grid spacing are one ray
_CLEAR = 0.5             # grid rays closer than this * spacing to a corner / crease ray go
_CHAIN = 0.5             # crease rays every this * spacing along the crease
_CREASE = 0.3            # an edge whose faces turn by more radians is a crease
_DEFICIT = 0.5           # a vertex whose angle deficit exceeds this (radians) is a tip
_ZIGZAG = 1e-3           # ... alternately this * spacing to either side of it
_FLIP_EPS = 1e-13        # a hull edge is flipped when the violation exceeds this (relative)
_FLAT_EPS = 1e-12        # a hull triangle with det(a, b, c) below this (relative) is flat
_FLIP_ROUNDS = 400


def _norm3(x):
    return np.sqrt(np.einsum("ij,ij->i", x, x))


def _rotation(axis, angle):
    """Rotation matrix about the unit ``axis`` by ``angle`` (Rodrigues)."""
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


_GENERIC = _rotation([0.31, 0.57, 0.76], 0.4137)


def _det(a, b, c):
    """``a . (b x c)`` row by row."""
    return np.einsum("ij,ij->i", a, np.cross(b, c))


def _geodesic(n):
    """Unit directions ``(10 n^2 + 2, 3)`` and outward triangles ``(20 n^2, 3)`` of the
    icosahedron with every face split into ``n^2`` triangles (class-I geodesic grid: the
    points ``((n - i - j) A + i B + j C) / n`` of each face ``(A, B, C)``, pushed onto the
    unit sphere)."""
    iv = _ICO_V / np.linalg.norm(_ICO_V, axis=1, keepdims=True)
    f = _ICO_F
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    i, j = i[keep], j[keep]
    local = np.full((n + 1, n + 1), -1, dtype=np.int64)
    local[i, j] = np.arange(i.size)
    count = i.size
    wts = np.stack((n - i - j, i, j), 1)
    # a point shared by faces has the same (vertex, weight) pairs in each: its key
    code = np.where(wts[None] > 0, f[:, None, :] * (n + 1) + wts[None], 4095)
    code = np.sort(code, axis=2).astype(np.int64)
    key = (code[..., 0] * 4096 + code[..., 1]) * 4096 + code[..., 2]
    _, first, inverse = np.unique(key.reshape(-1), return_index=True, return_inverse=True)
    inverse = inverse.reshape(20, count)
    face, row = np.divmod(first, count)
    pts = (wts[row, 0, None] * iv[f[face, 0]] + wts[row, 1, None] * iv[f[face, 1]]
           + wts[row, 2, None] * iv[f[face, 2]])
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    up = ii + jj <= n - 1
    ui, uj = ii[up], jj[up]
    dn = ii + jj <= n - 2
    di, dj = ii[dn], jj[dn]
    lt = np.concatenate((np.stack((local[ui, uj], local[ui + 1, uj], local[ui, uj + 1]), 1),
                         np.stack((local[di + 1, dj], local[di + 1, dj + 1],
                                   local[di, dj + 1]), 1)))
    return pts, inverse[:, lt].reshape(-1, 3)


def _spacing(n):
    """Angular edge length of the frequency-``n`` grid (the icosahedron's edge / n)."""
    return math.atan2(2.0, 1.0 + math.sqrt(5.0)) * 2.0 / n


def _close_pairs(q, p, radius):
    """Pairs ``(i, j)`` with ``|q_i - p_j| < radius`` (a hashed grid of cell ``radius``)."""
    if q.shape[0] == 0 or p.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    big = np.array([73856093, 19349663, 83492791], dtype=np.int64)

    def hashed(cells):
        return (cells * big).sum(axis=1)

    pc = np.floor(p / radius).astype(np.int64)
    pk = hashed(pc)
    order = np.argsort(pk, kind="stable")
    sk = pk[order]
    qc = np.floor(q / radius).astype(np.int64)
    ii, jj = [], []
    for off in np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1)
                         for z in (-1, 0, 1)], dtype=np.int64):
        k = hashed(qc + off)
        lo = np.searchsorted(sk, k, "left")
        hi = np.searchsorted(sk, k, "right")
        n = hi - lo
        rows = np.repeat(np.arange(q.shape[0]), n)
        cols = order[np.repeat(lo - np.cumsum(n) + n, n) + np.arange(int(n.sum()))]
        ii.append(rows)
        jj.append(cols)
    ii, jj = np.concatenate(ii), np.concatenate(jj)
    d = q[ii] - p[jj]
    near = np.einsum("ij,ij->i", d, d) < radius * radius
    ii, jj = ii[near], jj[near]
    if ii.size:                       # hash collisions of different offsets: one each
        pair = np.unique(ii * p.shape[0] + jj)
        ii, jj = pair // p.shape[0], pair % p.shape[0]
    return ii, jj


def _crease_rays(v, f, c, step):
    """Directions from ``c`` through the corners of a mesh and along its creases, every
    ``step`` radians along each crease.

    A crease is an edge whose two faces turn by more than ``_CREASE`` radians (the angle
    between their normals); a corner is a vertex on a crease or whose angle deficit
    ``|2 pi - sum of its face angles|`` exceeds ``_DEFICIT`` (a tip). Smooth surfaces have
    none: the grid samples them.
    """
    a = f.reshape(-1)
    b = f[:, [1, 2, 0]].reshape(-1)
    face = np.repeat(np.arange(f.shape[0]), 3)
    n = int(f.max()) + 1
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    key, a, b, face = key[order], a[order], b[order], face[order]
    pair = np.flatnonzero(key[1:] == key[:-1])           # closed mesh: each edge twice
    normal = _mesh.face_normals(v, f)
    length = np.linalg.norm(normal, axis=1)
    unit = normal / np.where(length > 0, length, 1.0)[:, None]
    cos = np.einsum("ij,ij->i", unit[face[pair]], unit[face[pair + 1]])
    crease = pair[cos < math.cos(_CREASE)]
    # face angles at each corner of each triangle -> angle deficit per vertex
    x = v[f]
    angles = np.empty(f.shape)
    for i in range(3):
        e1 = x[:, (i + 1) % 3] - x[:, i]
        e2 = x[:, (i + 2) % 3] - x[:, i]
        angles[:, i] = np.arctan2(_norm3(np.cross(e1, e2)), np.einsum("ij,ij->i", e1, e2))
    total = np.bincount(f.reshape(-1), weights=angles.reshape(-1), minlength=n)
    used = np.zeros(n, dtype=bool)
    used[f.reshape(-1)] = True
    sharp = used & (np.abs(2.0 * math.pi - total) > _DEFICIT)
    sharp[a[crease]] = True
    sharp[b[crease]] = True
    dv = v[np.flatnonzero(sharp)] - c
    corners = dv / np.linalg.norm(dv, axis=1, keepdims=True)
    da = v[a[crease]] - c
    db = v[b[crease]] - c
    da /= np.linalg.norm(da, axis=1, keepdims=True)
    db /= np.linalg.norm(db, axis=1, keepdims=True)
    theta = np.arccos(np.clip(np.einsum("ij,ij->i", da, db), -1.0, 1.0))
    count = np.floor(theta / step).astype(np.int64)
    keep = count > 0
    da, db, theta, count = da[keep], db[keep], theta[keep], count[keep]
    own = np.repeat(np.arange(count.size), count)
    k = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count) + 1
    lam = k / (count[own] + 1.0)
    th = theta[own]
    s = np.sin(th)
    chain = (np.sin((1.0 - lam) * th) / s)[:, None] * da[own] + (np.sin(lam * th) / s)[:, None] * db[own]
    # off the crease by +-_ZIGZAG * step in turn: no three rays on one great circle (which
    # would make flat hull triangles)
    side = np.cross(da, db)
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    chain += np.where(k % 2 == 0, _ZIGZAG * step, -_ZIGZAG * step)[:, None] * side[own]
    chain /= np.linalg.norm(chain, axis=1, keepdims=True)
    return corners, chain


def _score(p, t, q):
    """``min(det(a, b, q), det(b, c, q), det(c, a, q))`` for triangles ``t`` and points
    ``q`` (row by row): >= 0 when ``q`` lies in the spherical triangle."""
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    return np.minimum(np.minimum(_det(a, b, q), _det(b, c, q)), _det(c, a, q))


def _hull(p, start):
    """Outward triangles of the convex hull of the unit vectors ``p`` (its spherical
    Delaunay triangulation); ``start`` triangulates ``p[:12]`` (the icosahedron).

    Incremental insertion in rounds: every triangle holding points to insert takes the one
    deepest inside it (largest smallest ``det``) and is split in three; then edges are
    flipped (Lawson) until the hull is convex: the edge ``ab`` of the triangles ``(a, b,
    c)`` and ``(b, a, d)`` is flipped to ``cd`` when ``d`` lies above the plane of ``(a,
    b, c)``, ``((b - a) x (c - a)) . (d - a) > 0``, a matching of such edges at a time.
    Every point not yet inserted remembers its triangle through the splits and flips.
    Returns ``None`` when the flips do not settle (rounding on near-duplicate points).
    """
    n = p.shape[0]
    tri = np.empty((2 * n - 4, 3), dtype=np.int64)
    m = start.shape[0]
    tri[:m] = start
    pend = np.arange(12, n)
    scores = np.stack([_score(p, np.broadcast_to(start[k], (pend.size, 3)), p[pend])
                       for k in range(m)], 1)
    loc = np.argmax(scores, axis=1)
    while pend.size:
        score = _score(p, tri[loc], p[pend])
        order = np.lexsort((-score, loc))
        head = np.r_[True, loc[order][1:] != loc[order][:-1]]
        chosen = order[head]
        pts, t0 = pend[chosen], loc[chosen]
        k = t0.size
        a, b, c = tri[t0, 0], tri[t0, 1], tri[t0, 2]
        t1, t2 = np.arange(m, m + k), np.arange(m + k, m + 2 * k)
        tri[t0] = np.stack((a, b, pts), 1)
        tri[t1] = np.stack((b, c, pts), 1)
        tri[t2] = np.stack((c, a, pts), 1)
        m += 2 * k
        rest = np.ones(pend.size, dtype=bool)
        rest[chosen] = False
        pend, loc = pend[rest], loc[rest]
        slot = np.full(m, -1, dtype=np.int64)
        slot[t0] = np.arange(k)
        moved = np.flatnonzero(slot[loc] >= 0)
        if moved.size:
            s = slot[loc[moved]]
            cand = np.stack((t0[s], t1[s], t2[s]), 1)
            q = p[pend[moved]]
            sc = np.stack([_score(p, tri[cand[:, r]], q) for r in range(3)], 1)
            loc[moved] = cand[np.arange(moved.size), np.argmax(sc, axis=1)]
        dirty = np.concatenate((t0, t1, t2))
        for _ in range(_FLIP_ROUNDS):
            dirty = _flip(p, tri, m, n, dirty, pend, loc)
            if dirty is None:
                break
        else:
            return None
    return tri[:m]


def _flip(p, tri, m, n, dirty, pend, loc):
    """One round of flips of the non-convex edges of the triangles ``dirty`` (a matching:
    each triangle in at most one flip), in place; returns the flipped triangles or
    ``None`` when every edge is convex."""
    tt = tri[:m]
    ha = tt.reshape(-1)
    hb = tt[:, [1, 2, 0]].reshape(-1)
    ho = tt[:, [2, 0, 1]].reshape(-1)
    key = ha * n + hb
    srt = np.argsort(key)
    skey = key[srt]
    mark = np.zeros(m, dtype=bool)
    mark[dirty] = True
    he = np.flatnonzero(np.repeat(mark, 3))
    tw = srt[np.searchsorted(skey, hb[he] * n + ha[he])]
    he = np.unique(np.minimum(he, tw))
    tw = srt[np.searchsorted(skey, hb[he] * n + ha[he])]
    pa, pb, pc, pd = p[ha[he]], p[hb[he]], p[ho[he]], p[ho[tw]]
    ab, ac, ad = pb - pa, pc - pa, pd - pa
    scale = np.linalg.norm(ab, axis=1) * np.linalg.norm(ac, axis=1) * np.linalg.norm(ad, axis=1)
    viol = _det(ad, ab, ac) / scale
    # A flat triangle (a point inserted on an edge, det(a, b, c) ~ 0) flips its longest
    # edge, whatever the neighbour.
    dt = np.unique(dirty)
    x, y, z = p[tt[dt, 0]], p[tt[dt, 1]], p[tt[dt, 2]]
    lengths = np.stack((_norm3(y - x), _norm3(z - y), _norm3(x - z)), 1)
    flat = _det(x, y, z) <= _FLAT_EPS * lengths.prod(axis=1)
    if flat.any():
        long_he = 3 * dt[flat] + np.argmax(lengths[flat], axis=1)
        long_tw = srt[np.searchsorted(skey, hb[long_he] * n + ha[long_he])]
        forced = np.minimum(long_he, long_tw)
        viol[np.isin(he, forced)] = np.inf
    bad = viol > _FLIP_EPS
    # ... and only into two triangles turning the right way about the origin (a
    # non-convex quadrilateral is never flipped)
    bad[bad] = (_det(pc[bad], pa[bad], pd[bad]) > 0) & (_det(pd[bad], pb[bad], pc[bad]) > 0)
    bad = np.flatnonzero(bad)
    if bad.size == 0:
        return None
    he, tw = he[bad], tw[bad]
    rank = np.empty(bad.size, dtype=np.int64)
    rank[np.argsort(-viol[bad], kind="stable")] = np.arange(bad.size)
    ta, tb = he // 3, tw // 3
    best = np.full(m, np.iinfo(np.int64).max)
    np.minimum.at(best, ta, rank)
    np.minimum.at(best, tb, rank)
    ok = (best[ta] == rank) & (best[tb] == rank)
    he, tw, ta, tb = he[ok], tw[ok], ta[ok], tb[ok]
    a, b, c, d = ha[he], hb[he], ho[he], ho[tw]
    tri[ta] = np.stack((c, a, d), 1)
    tri[tb] = np.stack((d, b, c), 1)
    slot = np.full(m, -1, dtype=np.int64)
    slot[ta] = np.arange(ta.size)
    slot[tb] = np.arange(ta.size)
    moved = np.flatnonzero(slot[loc] >= 0)
    if moved.size:
        s = slot[loc[moved]]
        side = _det(p[d[s]], p[c[s]], p[pend[moved]])
        loc[moved] = np.where(side >= 0, ta[s], tb[s])
    return np.concatenate((ta, tb))


def _frequency(count):
    """Grid frequency following a resolution of ``count`` vertices: the smallest ``n >=
    16`` with ``10 n^2 + 2 >= count``, at most 128."""
    n = math.ceil(math.sqrt(max(count - 2, 0) / 10.0))
    return int(min(max(n, _BASE_FREQ), _MAX_FREQ))


def _adaptive(items):
    """Directions and outward triangles sampling the meshes ``items`` (``(v, f, centre)``
    each, closed and outward); see :func:`star_directions`."""
    counts = [int(np.count_nonzero(np.bincount(f.reshape(-1)))) for _, f, _ in items]
    freq = _frequency(max(counts))
    grid, tris = _geodesic(freq)
    if grid.shape[0] > HULL_LIMIT:
        return grid, tris
    # the grid turned to a generic attitude: no grid ray or grid edge on the symmetry
    # planes of axis-aligned inputs (rays exactly on an edge make flat triangles)
    grid = grid @ _GENERIC.T
    step = _spacing(freq)
    parts = [[], []]
    for v, f, c in items:
        corners, chain = _crease_rays(v, f, c, _CHAIN * step)
        parts[0].append(corners)
        parts[1].append(chain)
    extra = np.concatenate(parts[0] + parts[1])
    if extra.shape[0] == 0:
        return grid, tris
    extra = extra[:max(0, HULL_LIMIT - grid.shape[0])]     # corners first
    ico = (_ICO_V / np.linalg.norm(_ICO_V, axis=1, keepdims=True)) @ _GENERIC.T
    # one ray for directions closer than _MERGE * step (the first kept: corners first)
    i, j = _close_pairs(extra, extra, _MERGE * step)
    drop = np.zeros(extra.shape[0], dtype=bool)
    drop[np.maximum(i, j)[i != j]] = True
    drop[_close_pairs(extra, ico, _MERGE * step)[0]] = True
    extra = extra[~drop]
    # grid rays near a corner or crease ray (and the icosahedron's, which start the hull) go
    near = np.zeros(grid.shape[0], dtype=bool)
    near[_close_pairs(grid, extra, _CLEAR * step)[0]] = True
    near[_close_pairs(grid, ico, _MERGE * step)[0]] = True
    p = np.concatenate((ico, grid[~near], extra))
    hull = _hull(p, _ICO_F)
    if hull is None or not (_det(p[hull[:, 0]], p[hull[:, 1]], p[hull[:, 2]]) > 0).all():
        return grid, tris
    return p, hull


def star_directions(meshes, centres=None):
    """Ray directions sampling star-shaped meshes, and their triangles (techniques §6).

    ``meshes``: a sequence of ``(vertices, faces)`` closed meshes (two for a morph, more
    for a sequence of morphs sharing one sampling); ``centres``: one point per mesh in its
    kernel (default :func:`kernel_point`). The directions are

    * a geodesic grid (the icosahedron's faces split into ``n^2`` triangles, the points
      pushed onto the unit sphere) with ``10 n^2 + 2 >= max(vertex counts)`` rays, at least
      2562 and at most ``MAX_RAYS`` (163842; finer detail of larger inputs is not kept);
    * while the grid has at most ``HULL_LIMIT`` rays: the rays from each centre through
      its mesh's corners (vertices on a crease, or tips: angle deficit above 0.5 rad) and
      along its creases (edges whose faces turn by more than 0.3 rad, a ray every half
      grid spacing), grid rays closer than half a spacing to them left out; all of them
      triangulated by their convex hull, the spherical Delaunay triangulation (incremental
      insertion with edge flips). The grid alone is used above the limit, or when the hull
      cannot be made (rounding on near-duplicate rays).

    A corner ray meets its mesh exactly at the corner and a crease ray on the crease, so
    the sampled surface keeps tips and sharp edges: the two-sided Hausdorff distance to
    the object (module docstring) stays below 1% of its diagonal on coarse, sharp meshes.
    Returns new ``(dirs (K, 3) float64 unit vectors, tris (T, 3) int64)``, the triangles
    oriented outward (``det(d_a, d_b, d_c) > 0``), closed, genus 0.
    """
    func = "star_directions"
    if isinstance(meshes, (str, bytes)) or not hasattr(meshes, "__len__") or len(meshes) < 1:
        _validate.fail(func, "meshes must be a non-empty sequence of (vertices, faces) pairs")
    if centres is not None and (not hasattr(centres, "__len__") or len(centres) != len(meshes)):
        _validate.fail(func, "centres must give one point per mesh")
    items = []
    for k, pair in enumerate(meshes):
        label = f"mesh {k + 1} "
        if not hasattr(pair, "__len__") or len(pair) != 2:
            _validate.fail(func, f"{label}must be a (vertices, faces) pair")
        v, f = _mesh.mesh(pair[0], pair[1], func, label)
        f = _mesh.closed_oriented(v, f, func, label)
        c = _centre(v, f, None if centres is None else centres[k], func, f"{label[:-1]}: ",
                    f"centre {k + 1}")
        items.append((v, f, c))
    return _adaptive(items)


def _given_directions(value, func):
    if not hasattr(value, "__len__") or len(value) != 2:
        _validate.fail(func, "directions must be a (dirs, tris) pair, as star_directions "
                             "returns")
    d = _directions(value[0], func, "directions")
    t = _mesh.faces(value[1], d.shape[0], func, "direction triangles")
    if np.unique(t).size != d.shape[0]:
        _validate.fail(func, "direction triangles must use every direction")
    _mesh.closed_oriented(d, t, func, "direction triangles ")
    if not (_det(d[t[:, 0]], d[t[:, 1]], d[t[:, 2]]) > 0).all():
        _validate.fail(func, "direction triangles must turn outward about the origin "
                             "(det(d_a, d_b, d_c) > 0)")
    return d, t.copy()


# --------------------------------------------------------------------------------- morph

def _centre(v, f, value, func, label, name):
    if value is None:
        return _kernel(v, f, func, label)
    c = _validate.vector(value, func, name)
    blocked = _blocking(v, f, c)
    if blocked:
        _validate.fail(func, f"{label}not star-shaped from {name}: {blocked} faces block "
                             f"visibility")
    return c


def _sample(v, f, c, dirs, func, label):
    r = _hits(v, f, c, dirs)
    missed = np.flatnonzero(np.isnan(r) | ~(r > 0))
    if missed.size:
        _validate.fail(func, f"{label}{missed.size} of {dirs.shape[0]} rays from the centre "
                             f"miss the surface (first: ray {int(missed[0])})")
    return c + r[:, None] * dirs


def _level(subdivisions, func):
    if subdivisions is None:
        return None
    level = _validate.count(subdivisions, func, "subdivisions")
    if level > MAX_SUBDIVISIONS:
        _validate.fail(func, f"subdivisions must be <= {MAX_SUBDIVISIONS}, got {level}")
    return level


def star_targets(vertices_a, faces_a, vertices_b, faces_b, subdivisions=None, centre_a=None,
                 centre_b=None, directions=None, _func="star_targets"):
    """The two endpoint models of a star-shaped morph on one topology (techniques §6).

    ``A'_d = c_A + r_A(d) d`` and ``B'_d = c_B + r_B(d) d`` for the directions ``d`` of
    :func:`star_directions` (``subdivisions=None``, the default: rays through the corners
    and along the creases of both meshes, the count following their resolution) or of
    :func:`sphere_directions` (an integer level: the subdivided icosahedron alone, the same
    rays for any inputs) or, when given, ``directions``: a ``(dirs, tris)`` pair from
    :func:`star_directions` (e.g. of a whole sequence of meshes, so that every pair of it
    shares one sampling; ``subdivisions`` must then be None). Returns new ``(points_a (K,
    3), points_b (K, 3), tris (T, 3))`` so that ``(1 - t) points_a + t points_b`` is
    :func:`star_morph`. Same checks as :func:`star_morph`.
    """
    func = _func
    va, fa = _mesh.mesh(vertices_a, faces_a, func, "mesh A ")
    vb, fb = _mesh.mesh(vertices_b, faces_b, func, "mesh B ")
    level = _level(subdivisions, func)
    given = None
    if directions is not None:
        if level is not None:
            _validate.fail(func, "give either subdivisions or directions, not both")
        given = _given_directions(directions, func)
    fa = _mesh.closed_oriented(va, fa, func, "mesh A ")
    fb = _mesh.closed_oriented(vb, fb, func, "mesh B ")
    ca = _centre(va, fa, centre_a, func, "mesh A: ", "centre_a")
    cb = _centre(vb, fb, centre_b, func, "mesh B: ", "centre_b")
    if given is not None:
        dirs, tris = given
    elif level is None:
        dirs, tris = _adaptive([(va, fa, ca), (vb, fb, cb)])
    else:
        dirs, tris = _icosphere(level)
    return (_sample(va, fa, ca, dirs, func, "mesh A: "), _sample(vb, fb, cb, dirs, func,
                                                                 "mesh B: "), tris)


def star_morph(vertices_a, faces_a, vertices_b, faces_b, t, subdivisions=None, centre_a=None,
               centre_b=None):
    """Morph two star-shaped closed meshes by rays from kernel points (techniques §6).

    ``p_d(t) = (1 - t) (c_A + r_A(d) d) + t (c_B + r_B(d) d)`` for the ``K`` unit directions
    ``d``, ``r_X(d)`` the distance from ``c_X`` to the surface of X along ``d``
    (:func:`ray_mesh_hits`). By default (``subdivisions=None``) the directions are those of
    :func:`star_directions` for both meshes: a grid following their resolution (2562 to
    163842 rays) plus rays through their corners and along their creases, so that the
    two-sided Hausdorff distance between each endpoint and its object (module docstring)
    stays below 1% of its diagonal on coarse, sharp meshes; an integer ``subdivisions``
    gives the subdivided icosahedron of :func:`sphere_directions` instead (level 4: 2562
    vertices, 5120 triangles, the same rays whatever the inputs). The centres default to
    :func:`kernel_point`; a given ``centre_a`` / ``centre_b`` is verified with
    :func:`is_star_shaped`. ``t`` in ``[0, 1]``. Returns new ``(vertices (K, 3) float64,
    faces (T, 3) int64)`` (a closed genus-0 mesh, oriented outward).

    ValueError for an open, non-manifold or inconsistently oriented mesh and
    ``"star_morph: mesh A: not star-shaped: N faces block visibility ..."`` when a mesh has
    no kernel (or the given centre is not in it).
    """
    func = "star_morph"
    tt = _mesh.t_value(t, func)
    pa, pb, tris = star_targets(vertices_a, faces_a, vertices_b, faces_b, subdivisions,
                                centre_a, centre_b, _func=func)
    return _lerp(pa, pb, tt), tris
