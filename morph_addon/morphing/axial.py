# SPDX-License-Identifier: GPL-3.0-or-later
"""Morphing by axial slices (techniques §6).

Each object gets an axis: a line ``o + h a`` (``a`` a unit vector; default the principal
axis of its vertices, :func:`principal_axis`). The object's part of the axis is the segment
between the smallest and largest ``h`` of its vertices, ``h_lo .. h_hi``, parametrised by
``u = (h - h_lo) / (h_hi - h_lo)`` in ``[0, 1]``. ``n`` planes perpendicular to the axis
cut it at equal parameter steps ``u_i = m + (1 - 2m) i / (n - 1)`` (``m`` a small margin so
that the end planes do not lie exactly on a flat cap). An angular reference vector ``e1``
perpendicular to the axis, and ``e2 = a x e1``, give every slice ``m`` rays from its axis
point ``c_i = o + h(u_i) a`` at constant angle steps::

    w_j = cos(theta_j) e1 + sin(theta_j) e2,      theta_j = 2 pi j / m

Each slice (the intersection of the plane with the triangles: one segment per cut
triangle, oriented counter-clockwise about ``a``) must be star-shaped about a **centre of
its own** ``c_i``: a point of its plane strictly on the inner side of every segment line.
``c_i`` is the axis point ``o + h(u_i) a`` when that sees the slice (round shapes about a
straight axis); otherwise it is moved towards the Chebyshev centre of the slice's kernel
(the deepest point of the intersection of the segments' inner half-planes, a linear
programme) just far enough to see the slice by half the kernel's inradius. The axis thus
becomes a curve through the slice centres, and bent, tapered or pointed parts, whose end
slices the straight principal axis misses, are sampled. A slice that no point of its plane
sees (the plane cuts the object in two outlines, or one that is not star-shaped) is
refused, naming it (its number and how far along the axis it lies). The ray
``c_i + r w_j`` meets segment ``P + lambda (Q - P)`` at ``r = (P x E) / (w x E)``,
``lambda = (P x w) / (w x E)`` (2-D cross products, ``E = Q - P``, coordinates relative to
``c_i``). Slices at equal ``u`` and rays at equal ``theta`` correspond; the intermediate
object has the points

    p_ij(t) = (1 - t) (c^A_i + r^A_ij w^A_j) + t (c^B_i + r^B_ij w^B_j)

joined into quads (two triangles each) between consecutive rings, closed by one fan per
end around the interpolated end points: each end slice's centre carried along the axis to
the object's extreme plane (``u = 0`` and ``u = 1``), the tip of a pointed end.
"""

import math

import numpy as np

from .. import _validate
from . import _mesh, star
from .same import _lerp

__all__ = ["DEFAULT_MARGIN", "principal_axis", "axial_targets", "axial_morph"]

DEFAULT_MARGIN = 1e-3
"""Default end margin ``m`` of the slice parameters ``u_i = m + (1 - 2m) i / (n - 1)``."""

_SLACK = 1e-9       # segment parameter slack of the 2-D ray test (rays through a vertex)
_STRICT = 1e-8      # the axis point must be inside every segment line by this * diagonal
_MAX_COUNT = 4096   # largest slices / rays


def _principal(v, func, label=""):
    origin = v.mean(axis=0)
    centred = v - origin
    cov = centred.T @ centred
    if not np.abs(cov).max() > 0.0:
        _validate.fail(func, f"{label}all vertices coincide: no principal axis")
    vals, vecs = np.linalg.eigh(cov)
    d = vecs[:, -1]
    if d[np.argmax(np.abs(d))] < 0:
        d = -d
    return origin, d / np.linalg.norm(d)


def principal_axis(vertices):
    """Principal axis of a point set, by principal component analysis (techniques §6).

    ``origin = mean(p)`` and ``direction`` the unit eigenvector of the largest eigenvalue of
    the scatter matrix ``sum (p - origin)(p - origin)^T``, signed so that its largest
    component (in absolute value) is positive (a deterministic choice, so that two similar
    objects get parallel axes). Returns new ``(origin (3,), direction (3,))`` float64.
    """
    func = "principal_axis"
    v = _mesh.vertices(vertices, func)
    return _principal(v, func)


def _default_reference(d):
    """The coordinate axis least aligned with ``d`` (the first on ties)."""
    e = np.zeros(3)
    e[int(np.argmin(np.abs(d)))] = 1.0
    return e


def _frame(d, reference, func, label):
    ref = _default_reference(d) if reference is None else reference
    e1 = ref - (ref @ d) * d
    length = float(np.linalg.norm(e1))
    if not length > 1e-6 * float(np.linalg.norm(ref)):
        _validate.fail(func, f"reference is parallel to the axis of {label.strip()}; give a "
                             f"vector perpendicular to it")
    e1 = e1 / length
    return e1, np.cross(d, e1)


def _where(index, count, u):
    """A slice named in user words: its number, and how far along the axis it lies."""
    return f"slice {index + 1} of {count} ({100.0 * u:.3g}% along the axis)"


def _loops(edge_p, edge_q):
    """Number of closed loops the segments form (segment k joins the crossings of the mesh
    edges ``edge_p[k]`` and ``edge_q[k]``), by union-find."""
    keys, inverse = np.unique(np.concatenate((edge_p, edge_q)), return_inverse=True)
    parent = list(range(keys.size))

    def root(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    half = edge_p.size
    for a, b in zip(inverse[:half].tolist(), inverse[half:].tolist()):
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[ra] = rb
    return len({root(x) for x in range(keys.size)})


def _kernel_centre(p, normal, mid, size, loops, func, label, where):
    """The slice centre when the axis point does not see the outline: from the axis point
    (the origin of these 2-D coordinates) towards the Chebyshev centre ``x*`` of the
    outline's kernel (``maximise s subject to n_k . x + s <= n_k . P_k``, in coordinates
    centred on the outline and scaled by its size), the nearest point seeing it by half the
    kernel's inradius ``s*``: ``c = a + lambda (x* - a)`` with the smallest such
    ``lambda`` (closed form, the margin being linear along the way per segment)."""
    offset = np.einsum("ij,ij->i", normal, (p - mid) / size)
    result = star._chebyshev(normal, offset) if p.shape[0] >= 3 else None
    if result is None or not result[1] > _STRICT:
        count = _loops(*loops)
        why = (f"the plane cuts the object in {count} separate outlines" if count > 1 else
               "its outline is not star-shaped (no point sees all of it)")
        _validate.fail(func, f"{label}{where} cannot be seen whole from any point of its "
                             f"plane: {why} (another axis, or mapping to a sphere, may "
                             f"work)")
    x_star, s_star = result
    need = 0.5 * s_star
    a2 = -mid / size
    margin = offset - normal @ a2
    low = margin < need
    if not low.any():
        return np.zeros(2)
    q_k = offset - normal @ x_star                              # >= s* everywhere
    lam = float(np.max((need - margin[low]) / (q_k[low] - margin[low])))
    return mid + size * (a2 + min(max(lam, 0.0), 1.0) * (x_star - a2))


def _slice(v, f, heights, level, axis_point, e1, e2, angles, func, label, index, count, u):
    """The centre of one slice and its ray distances ``(m,)``; ValueError when no point of
    the slice's plane sees its whole outline.

    The outline's segments ``P -> Q`` run counter-clockwise about the axis; a point ``x``
    sees the outline when it lies strictly on the inner side of every segment line,
    ``n . x < n . P`` (``n`` the outward unit normal of the segment). The centre is the
    axis point when it sees the outline (by ``_STRICT`` times its distance to the
    outline's farthest point), else :func:`_kernel_centre`.
    """
    s = heights - level
    neg = s[f] < 0.0
    cnt = neg.sum(axis=1)
    cut = np.flatnonzero((cnt == 1) | (cnt == 2))
    where = _where(index, count, u)
    if cut.size == 0:
        _validate.fail(func, f"{label}{where} does not meet the mesh")
    fc, nc = f[cut], neg[cut]
    lone_is_neg = cnt[cut] == 1
    k = np.where(lone_is_neg, np.argmax(nc, axis=1), np.argmin(nc, axis=1))
    rows = np.arange(cut.size)
    lone = fc[rows, k]
    k1 = fc[rows, (k + 1) % 3]
    k2 = fc[rows, (k + 2) % 3]

    def crossing(i, j):
        si, sj = s[i], s[j]
        lam = si / (si - sj)
        return v[i] + lam[:, None] * (v[j] - v[i])

    p3 = crossing(lone, k1)
    q3 = crossing(lone, k2)
    nv = v.shape[0]
    ep = np.minimum(lone, k1) * nv + np.maximum(lone, k1)
    eq = np.minimum(lone, k2) * nv + np.maximum(lone, k2)
    # The lone vertex above the plane makes (P -> Q) counter-clockwise about the axis.
    flip = lone_is_neg
    p3, q3 = np.where(flip[:, None], q3, p3), np.where(flip[:, None], p3, q3)
    ep, eq = np.where(flip, eq, ep), np.where(flip, ep, eq)
    p = np.stack(((p3 - axis_point) @ e1, (p3 - axis_point) @ e2), axis=1)
    q = np.stack(((q3 - axis_point) @ e1, (q3 - axis_point) @ e2), axis=1)
    e = q - p
    length = np.hypot(e[:, 0], e[:, 1])
    lo, hi = p.min(axis=0), p.max(axis=0)
    mid = 0.5 * (lo + hi)
    size = float(np.hypot(*(hi - lo))) or 1.0
    keep = length > 1e-12 * size
    p, e, length, ep, eq = p[keep], e[keep], length[keep], ep[keep], eq[keep]
    normal = np.stack((e[:, 1], -e[:, 0]), axis=1) / length[:, None]   # outward
    inner = -np.einsum("ij,ij->i", normal, -p)        # inner distance of the axis point
    if p.shape[0] >= 3 and inner.min() > _STRICT * (float(np.abs(p).max()) or 1.0):
        centre2 = np.zeros(2)                          # the axis point sees the slice
    else:
        centre2 = _kernel_centre(p, normal, mid, size, loops=(ep, eq), func=func,
                                 label=label, where=where)
    p = p - centre2
    w = np.stack((np.cos(angles), np.sin(angles)), axis=1)
    den = w[:, None, 0] * e[None, :, 1] - w[:, None, 1] * e[None, :, 0]     # w x E
    pe = p[:, 0] * e[:, 1] - p[:, 1] * e[:, 0]                              # P x E
    pw = p[None, :, 0] * w[:, None, 1] - p[None, :, 1] * w[:, None, 0]      # P x w
    ok = np.abs(den) > 1e-14 * length[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(ok, 1.0 / np.where(ok, den, 1.0), 0.0)
        r = pe[None, :] * inv
        lam = pw * inv
    hit = ok & (lam >= -_SLACK) & (lam <= 1.0 + _SLACK) & (r > 0.0)
    dist = np.where(hit, r, -np.inf).max(axis=1)
    missed = np.flatnonzero(~np.isfinite(dist))
    if missed.size:
        _validate.fail(func, f"{label}{where}: {missed.size} ray(s) from its centre miss "
                             f"its outline (first: ray {int(missed[0]) + 1})")
    centre = axis_point + centre2[0] * e1 + centre2[1] * e2
    return centre, dist


def _rings(v, f, axis, reference, n, m, margin, func, label):
    """Ring points ``(n, m, 3)`` and the two end points of the object."""
    f = _mesh.closed_oriented(v, f, func, label[:-2] + " ")
    if axis is None:
        o, d = _principal(v, func, label)
    else:
        o, d = axis
    e1, e2 = _frame(d, reference, func, label)
    heights = (v - o) @ d
    lo, hi = float(heights.min()), float(heights.max())
    if not hi - lo > 1e-9 * _mesh.diagonal(v):
        _validate.fail(func, f"{label}has no extent along its axis")
    u = margin + (1.0 - 2.0 * margin) * np.arange(n) / (n - 1)
    angles = 2.0 * math.pi * np.arange(m) / m
    w3 = np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2
    out = np.empty((n, m, 3))
    centres = np.empty((n, 3))
    for i in range(n):
        level = lo + u[i] * (hi - lo)
        centre, r = _slice(v, f, heights, level, o + level * d, e1, e2, angles, func, label,
                           i, n, float(u[i]))
        centres[i] = centre
        out[i] = centre + r[:, None] * w3
    # the ends: the end slices' centres carried along the axis to the end planes
    first = centres[0] + (lo - (lo + u[0] * (hi - lo))) * d
    last = centres[-1] + (hi - (lo + u[-1] * (hi - lo))) * d
    return out, first, last


def _tube_faces(n, m):
    """Quads (two triangles) between consecutive rings and a fan at each end."""
    i, j = np.meshgrid(np.arange(n - 1), np.arange(m), indexing="ij")
    a = (i * m + j).reshape(-1)
    b = (i * m + (j + 1) % m).reshape(-1)
    c = ((i + 1) * m + (j + 1) % m).reshape(-1)
    d = ((i + 1) * m + j).reshape(-1)
    side = np.concatenate((np.stack((a, b, c), 1), np.stack((a, c, d), 1)))
    jj = np.arange(m)
    bottom = np.stack((np.full(m, n * m), (jj + 1) % m, jj), 1)
    top = np.stack((np.full(m, n * m + 1), (n - 1) * m + jj, (n - 1) * m + (jj + 1) % m), 1)
    return np.concatenate((side, bottom, top)).astype(np.int64)


def _count_option(value, func, name, minimum):
    k = _validate.count(value, func, name)
    if not minimum <= k <= _MAX_COUNT:
        _validate.fail(func, f"{name} must be in {minimum}..{_MAX_COUNT}, got {k}")
    return k


def axial_targets(vertices_a, faces_a, vertices_b, faces_b, slices=32, rays=64, axis_a=None,
                  axis_b=None, reference=None, margin=DEFAULT_MARGIN, _func="axial_targets"):
    """The two endpoint models of an axial-slice morph on one topology (techniques §6).

    ``A'_ij = c^A_i + r^A_ij w^A_j`` (and likewise for B) plus the two end points of each
    axis segment; returns new ``(points_a (K, 3), points_b (K, 3), faces (T, 3))`` with
    ``K = slices * rays + 2`` and ``T = 2 rays (slices - 1) + 2 rays``, so that
    ``(1 - t) points_a + t points_b`` is :func:`axial_morph`. Same checks as
    :func:`axial_morph`.
    """
    func = _func
    va, fa = _mesh.mesh(vertices_a, faces_a, func, "mesh A ")
    vb, fb = _mesh.mesh(vertices_b, faces_b, func, "mesh B ")
    n = _count_option(slices, func, "slices", 2)
    m = _count_option(rays, func, "rays", 3)
    mg = _validate.finite_scalar(margin, func, "margin")
    if not 0.0 < mg < 0.5:
        _validate.fail(func, f"margin must be in (0, 0.5), got {mg!r}")
    ax_a = None if axis_a is None else _mesh.axis_pair(axis_a, func, "axis_a")
    ax_b = None if axis_b is None else _mesh.axis_pair(axis_b, func, "axis_b")
    ref = None
    if reference is not None:
        ref = _validate.vector(reference, func, "reference")
        if not np.linalg.norm(ref) > 0.0:
            _validate.fail(func, "reference must be a non-zero vector")
    out = []
    for v, f, ax, label in ((va, fa, ax_a, "mesh A: "), (vb, fb, ax_b, "mesh B: ")):
        rings, lo, hi = _rings(v, f, ax, ref, n, m, mg, func, label)
        out.append(np.concatenate((rings.reshape(-1, 3), lo[None], hi[None])))
    return out[0], out[1], _tube_faces(n, m)


def axial_morph(vertices_a, faces_a, vertices_b, faces_b, t, slices=32, rays=64, axis_a=None,
                axis_b=None, reference=None, margin=DEFAULT_MARGIN):
    """Morph two closed meshes by corresponding axial slices (techniques §6).

    ``p_ij(t) = (1 - t) (c^A_i + r^A_ij w^A_j) + t (c^B_i + r^B_ij w^B_j)`` for ``slices``
    planes at axis parameters ``u_i = margin + (1 - 2 margin) i / (slices - 1)`` and ``rays``
    rays at angles ``theta_j = 2 pi j / rays`` from the reference vector (see the module
    docstring; each slice is seen from a centre of its own, on the axis when possible).
    ``axis_a`` / ``axis_b``: ``(origin, direction)`` pairs, default
    :func:`principal_axis` of each mesh's vertices; ``reference``: a vector projected onto
    each axis's perpendicular plane (default the coordinate axis least aligned with the
    axis). ``t`` in ``[0, 1]``. Returns new ``(vertices (slices * rays + 2, 3) float64,
    faces int64)``: rings in slice order (ray index fastest), then the two cap centres.

    ValueError for an open, non-manifold or inconsistently oriented mesh, and naming the
    first slice that no point of its plane sees whole (``"mesh A: slice 3 of 32 (6.5% along
    the axis) cannot be seen whole from any point of its plane: the plane cuts the object
    in 2 separate outlines ..."``; slices are numbered from 1).
    """
    func = "axial_morph"
    tt = _mesh.t_value(t, func)
    pa, pb, tris = axial_targets(vertices_a, faces_a, vertices_b, faces_b, slices, rays,
                                 axis_a, axis_b, reference, margin, _func=func)
    return _lerp(pa, pb, tt), tris
