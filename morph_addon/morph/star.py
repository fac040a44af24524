# SPDX-License-Identifier: GPL-3.0-or-later
"""Morphing star-shaped polyhedra (SPEC.md section 6).

A closed polyhedron is star-shaped when some point sees all of it; the set of such points,
the **kernel**, is the intersection of the inner half-spaces of its faces::

    K = { x : n_f . (x - p_f) <= 0 for every face f }

(``n_f`` the unit outward normal, ``p_f`` a vertex of face ``f``). :func:`kernel_point`
finds the point of ``K`` deepest inside (the Chebyshev centre), a linear programme

    maximise s   subject to   n_f . x + s <= n_f . p_f   for every face f

solved here by a revised simplex method on its dual (4 equality rows, one column per
face). Both surfaces are then sampled by rays ``c + r d`` from their centres in the
directions ``d`` of a subdivided icosahedron (:func:`sphere_directions`), each ray hitting
the surface once (:func:`ray_mesh_hits`, Moller-Trumbore), and the intermediate mesh has
one vertex per direction and the icosahedron's triangles::

    p_d(t) = (1 - t) (c_A + r_A(d) d) + t (c_B + r_B(d) d)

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
    "sphere_directions",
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

    Solved through the dual ``min offsets . y, [normals | 1]^T y = (0, 0, 0, 1), y >= 0``
    (two phases with four artificial columns); the primal optimum is the dual's simplex
    multipliers.
    """
    f = normals.shape[0]
    mat = np.zeros((4, f + 4))
    mat[:3, :f] = normals.T
    mat[3, :f] = 1.0
    mat[:, f:] = np.eye(4)
    rhs = np.array([0.0, 0.0, 0.0, 1.0])
    basis = np.arange(f, f + 4)
    phase1 = np.zeros(f + 4)
    phase1[f:] = 1.0
    allowed = np.ones(f + 4, dtype=bool)
    status, basis = _simplex(mat, rhs, phase1, basis, allowed)
    x_b = np.linalg.solve(mat[:, basis], rhs)
    if status != "optimal" or float(phase1[basis] @ x_b) > 1e-9:
        return None
    for row in range(4):                 # drive artificials (at zero) out of the basis
        if basis[row] >= f:
            inv_row = np.linalg.solve(mat[:, basis].T, np.eye(4)[row])
            vals = np.abs(inv_row @ mat[:, :f])
            vals[basis[basis < f]] = 0.0
            j = int(np.argmax(vals))
            if vals[j] > 1e-9:
                basis = basis.copy()
                basis[row] = j
    if (basis >= f).any():
        return None
    cost = np.concatenate((offsets, np.zeros(4)))
    allowed[f:] = False
    status, basis = _simplex(mat, rhs, cost, basis, allowed)
    if status != "optimal":
        return None
    z = np.linalg.solve(mat[:, basis].T, cost[basis])
    return z[:3], float(z[3])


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
    result = _chebyshev(unit, off)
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
    """A point strictly inside the kernel of a closed star-shaped mesh (SPEC.md section 6).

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
    """Whether ``centre`` sees the whole mesh, and how many faces block (SPEC.md section 6).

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
    """Unit directions of a subdivided icosahedron and its triangles (SPEC.md section 6).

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
    """Distance along each ray ``origin + r d`` to its farthest hit (SPEC.md section 6).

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


def star_targets(vertices_a, faces_a, vertices_b, faces_b, subdivisions=4, centre_a=None,
                 centre_b=None, _func="star_targets"):
    """The two endpoint models of a star-shaped morph on one topology (SPEC.md section 6).

    ``A'_d = c_A + r_A(d) d`` and ``B'_d = c_B + r_B(d) d`` for the directions ``d`` of
    :func:`sphere_directions`; returns new ``(points_a (K, 3), points_b (K, 3), tris (T, 3))``
    so that ``(1 - t) points_a + t points_b`` is :func:`star_morph`. Same checks as
    :func:`star_morph`.
    """
    func = _func
    va, fa = _mesh.mesh(vertices_a, faces_a, func, "mesh A ")
    vb, fb = _mesh.mesh(vertices_b, faces_b, func, "mesh B ")
    level = _validate.count(subdivisions, func, "subdivisions")
    if level > MAX_SUBDIVISIONS:
        _validate.fail(func, f"subdivisions must be <= {MAX_SUBDIVISIONS}, got {level}")
    fa = _mesh.closed_oriented(va, fa, func, "mesh A ")
    fb = _mesh.closed_oriented(vb, fb, func, "mesh B ")
    ca = _centre(va, fa, centre_a, func, "mesh A: ", "centre_a")
    cb = _centre(vb, fb, centre_b, func, "mesh B: ", "centre_b")
    dirs, tris = _icosphere(level)
    return (_sample(va, fa, ca, dirs, func, "mesh A: "), _sample(vb, fb, cb, dirs, func,
                                                                 "mesh B: "), tris)


def star_morph(vertices_a, faces_a, vertices_b, faces_b, t, subdivisions=4, centre_a=None,
               centre_b=None):
    """Morph two star-shaped closed meshes by rays from kernel points (SPEC.md section 6).

    ``p_d(t) = (1 - t) (c_A + r_A(d) d) + t (c_B + r_B(d) d)`` for the ``K`` unit directions
    ``d`` of :func:`sphere_directions(subdivisions) <sphere_directions>` (default level 4:
    2562 vertices, 5120 triangles), ``r_X(d)`` the distance from ``c_X`` to the surface of
    X along ``d`` (:func:`ray_mesh_hits`). The centres default to :func:`kernel_point`; a
    given ``centre_a`` / ``centre_b`` is verified with :func:`is_star_shaped`. ``t`` in
    ``[0, 1]``. Returns new ``(vertices (K, 3) float64, faces (T, 3) int64)`` (the
    icosahedron's triangles, oriented outward).

    ValueError for an open, non-manifold or inconsistently oriented mesh and
    ``"star_morph: mesh A: not star-shaped: N faces block visibility ..."`` when a mesh has
    no kernel (or the given centre is not in it).
    """
    func = "star_morph"
    tt = _mesh.t_value(t, func)
    pa, pb, tris = star_targets(vertices_a, faces_a, vertices_b, faces_b, subdivisions,
                                centre_a, centre_b, _func=func)
    return _lerp(pa, pb, tt), tris
