# SPDX-License-Identifier: GPL-3.0-or-later
"""Mapping a closed genus-0 mesh onto the unit sphere without fold-overs (techniques §6,
"Mapping to a sphere").

For objects that are neither star-shaped nor have a star-shaped axis, both objects are mapped
onto the unit sphere so that the whole surface covers the whole sphere with no overlaps; the
common topology is then built there. :func:`sphere_map` gives every vertex a unit vector
``s_i`` such that every (outward-oriented) triangle keeps its orientation::

    det[s_a, s_b, s_c] = s_a . (s_b x s_c) > DEGENERATE

(:func:`fold_overs` counts the triangles where this fails). No method works for every
object; together these cover most genus-0 surfaces met in practice:

* ``"central"`` - central projection ``s_i = (v_i - c) / |v_i - c|`` from the point ``c`` of
  the kernel found by :func:`.star.kernel_point`; fold-free exactly when the mesh is
  star-shaped (``c`` is strictly inside every face plane).
* ``"polar"`` - two poles ``p``, ``q`` (the ends of a longest shortest path, found by two
  breadth-first sweeps). On the annulus left when their fans of triangles are removed, a
  latitude ``u`` (harmonic: ``sum_j w_ij (u_j - u_i) = 0``, with ``u = 0`` on the ring of
  ``p`` and ``u = 1`` on the ring of ``q``) and a longitude ``phi`` (harmonic with the same
  weights, the rings at angles proportional to their edge lengths, and a jump of ``2 pi``
  across a shortest path from ring to ring), in the manner of Brechbuehler, Gerig and Kuebler
  (1995). For positive weights ``(u, phi)`` embeds the annulus in the flat cylinder (the
  discrete harmonic one-forms of Gortler, Gotsman and Thurston 2006). The latitude is made
  area-proportional: ``cos theta = 1 - 2 A(u) / A`` with ``A(u)`` the surface area below the
  level ``u``, and ``s = (sin theta cos phi, sin theta sin phi, cos theta)``. Long tubes
  (helices, bent tubes) map without the exponential squeeze of the conformal methods.
* ``"tutte"`` - remove one vertex (the graph centre), put its ring of neighbours on the unit
  circle (angles proportional to the edge lengths) and solve Tutte's barycentric equations
  ``sum_j w_ij (x_j - x_i) = 0`` (positive symmetric weights) for the other vertices: by
  Tutte's theorem (Floater's form, convex weights) a planar embedding without fold-overs. The
  inverse stereographic projection ``(x, y) -> (2x, 2y, x^2 + y^2 - 1) / (x^2 + y^2 + 1)``
  puts it on the sphere with the removed vertex at the north pole, and a Moebius
  normalisation (below) centres it.
* ``"flow"`` - conformalized mean curvature flow (Kazhdan, Solomon and Ben-Chen 2012):
  ``(M_t + delta L_0) x_{t+1} = M_t x_t``, ``L_0`` the cotangent stiffness matrix of the input
  and ``M_t`` the lumped mass matrix of the current surface (rescaled to unit area each step),
  flows a genus-0 surface towards a round sphere; the result is projected from its centroid,
  Moebius-normalised and repaired (the vertices of inverted triangles, and rings around them,
  moved to the mean of their neighbours).

* ``"gnomonic"`` - the method with a guarantee, tried after the cheaper ones: every closed,
  connected, orientable genus-0 simplicial complex (whatever its geometry: slivers, thin
  prisms, self-intersections) maps without fold-overs. An induced tree ``T`` of vertices is
  grown breadth-first from the graph centre, a vertex joining only while the faces touching
  ``T`` (the disk ``D0``) stay a disk whose interior vertices are exactly ``T``; the other
  faces form a disk ``D1`` bounded by the cycle ``B`` of ``D0``. ``B`` goes on a circle in the
  plane ``z = 1`` (equal angles), the rest of ``D1`` by Tutte's barycentric equations (positive
  weights): by Tutte's theorem in Floater's form (a triangulated disk, its boundary on a
  strictly convex polygon) a straight-line embedding. The gnomonic (central) projection
  ``(x, y) -> (x, y, 1) / |(x, y, 1)|`` maps straight lines to great circles and keeps
  orientation (``det[(p_a, 1), (p_b, 1), (p_c, 1)]`` is twice the signed planar area), so
  ``D1`` becomes a fold-free geodesic triangulation of a convex spherical polygon. ``T`` goes
  in the southern hemisphere: the root at the south pole, each child ``c`` of ``t`` a step
  from ``t`` (in the plane ``z = -1``) along the bisector of the directions away from the
  antipodes of the two vertices ``l``, ``r`` next to the edge ``t c``, so the great circle
  through ``t``, ``c`` separates ``l`` from ``r`` and both triangles of the edge keep their
  orientation; the other triangles of ``D0`` (one tree vertex, an edge of ``B``) keep theirs
  because every tree point lies within the polygon of the antipodes of ``B``. (A tree of one
  vertex is the classic case: the vertex at the south pole, its ring on the circle.) Growing
  ``T`` keeps ``B`` long and every vertex of ``D1`` near it, so the exponential squeeze of
  Tutte's embedding (a long comb tooth or strip seen from one vertex's ring shrinks by a
  constant factor per ring and leaves double precision) does not arise. The equations are
  solved to working precision (dense LU with refinement up to ``_DENSE`` free vertices) and
  the result is checked with :func:`fold_overs`; in the rare floating-point case that still
  folds the method says so (ValueError) instead of returning folds. The inverse stereographic
  projection of the ``"tutte"`` method, by contrast, can turn a sliver with a huge
  circumcircle into a geodesic triangle on the wrong side.

The weights of the harmonic methods (polar, tutte) are the cotangent weights
``(cot alpha + cot beta) / 2`` clamped below to a tenth of their mean (positive). Conformal
maps squeeze protrusions (fingers) exponentially, so these methods are repeated with weights
``w_ij c_i c_j`` (a symmetric form of Yoshizawa, Belyaev and Seidel's stretch-minimising
reweighting, 2004): each round divides ``c_i`` by the local compression
``sigma_i = sqrt(target area / sphere area)`` around vertex ``i`` (smoothed), the target being
the vertex's share of ``4 pi`` by surface area. The weights stay positive, so the embedding
theorems hold in every round; the round whose worst triangle is least crowded is kept.

The Moebius normalisation repeats ``x -> ((1 - |c|^2)(x - c) - |x - c|^2 c) / |x - c|^2``
(a conformal map of the sphere taking ``c`` to the centre) with ``c`` the centroid of the
vertices weighted by their surface areas, until ``c`` is at the origin.

Every method ends with a guarded relaxation on the sphere (``relax`` sweeps): each vertex
takes a Gauss-Newton step of ``sum_t (log r_t)^2`` over its triangles ``t``, ``r_t`` the
ratio of the triangle's area on the sphere to its share of ``4 pi`` by surface area, so
crowded triangles grow and stretched ones shrink; a step that would raise its fan's energy,
or take any triangle's ratio below the smallest (or above the largest) of the sweep before,
or make it thinner than the thinnest, is shortened and finally not taken, so no triangle can
invert.

Sparse linear systems are solved in numpy: conjugate gradients with a matrix-free product
over the neighbour lists padded to a fixed width (ELLPACK: a gather and ``np.einsum`` per
column, the few longer rows by ``np.bincount``) and an additive two-level preconditioner (Jacobi plus a
dense coarse solve on aggregates: the connected pieces of the cells of a cubic grid).
:func:`align_features` rotates one embedding so that paired feature vertices of two objects
coincide best (Kabsch) and, given the faces, pulls them together exactly by a flow that never
folds a triangle (Alexa's merging of polyhedral shapes with scattered features).
:func:`area_ratios` measures how evenly an embedding spreads the vertices. Every function
returns new arrays and raises ``ValueError("<function>: <problem>")`` on bad input.
"""

import math

import numpy as np

from .. import _validate
from . import _mesh, topology
from .star import _blocking, _kernel

__all__ = [
    "METHODS",
    "AUTO_ORDER",
    "OPTIONS",
    "DEGENERATE",
    "RELAX",
    "ROUNDS",
    "FLOW_STEPS",
    "fold_overs",
    "area_ratios",
    "sphere_map",
    "align_features",
]

METHODS = ("auto", "central", "polar", "tutte", "flow", "gnomonic")
"""Method names accepted by :func:`sphere_map`."""

AUTO_ORDER = ("central", "polar", "tutte", "gnomonic", "flow")
"""The order in which ``"auto"`` tries the methods (cheapest and best spread first)."""

OPTIONS = {
    "central": ("centre", "relax"),
    "polar": ("poles", "rounds", "relax"),
    "tutte": ("vertex", "rounds", "relax"),
    "flow": ("steps", "relax"),
    "gnomonic": ("vertex", "rounds", "relax"),
}
"""Keyword options of each method (``"auto"`` accepts all and passes each method its own):
``relax`` (relaxation sweeps, an int >= 0, default ``RELAX``), ``centre`` (a point of the
kernel, default :func:`.star.kernel_point`), ``poles`` (two vertex indices, default the ends
of a longest shortest path), ``vertex`` (the vertex Tutte's method removes, or the root of the
gnomonic method's tree; default the graph centre), ``rounds`` (reweighting rounds, default ``ROUNDS``) and ``steps`` (flow steps, default
``FLOW_STEPS``)."""

DEGENERATE = 1e-13
"""A triangle is a fold-over when ``det[s_a, s_b, s_c] <= DEGENERATE`` (the triple product of
its unit vectors, about twice its area on the unit sphere)."""

RELAX = 100
"""Default number of relaxation sweeps (the relaxation stops earlier once settled)."""

ROUNDS = 12
"""Default number of reweighting rounds of the harmonic methods (polar, tutte)."""

FLOW_STEPS = 20
"""Default number of conformalized mean curvature flow steps."""

_FLOW_DELTA = 0.1            # flow time step (the surface is rescaled to unit area)
_CG_TOL = 1e-8               # relative residual of the linear solves
_CG_MAX = 20000
_SETTLED = 0.01              # relaxation stops when a sweep gains less than 1 %
_GOOD = 0.5                  # reweighting stops once every triangle has half its share


# --------------------------------------------------------------------------- mesh structure

class _Mesh:
    """Validated closed genus-0 mesh, normalised to its bounding box, with its graph."""

    def __init__(self, v, f):
        lo, hi = v.min(axis=0), v.max(axis=0)
        self.offset, self.scale = 0.5 * (lo + hi), _mesh.diagonal(v)
        self.v = (v - self.offset) / self.scale
        self.f = f
        n = v.shape[0]
        self.n = n
        a = f.reshape(-1)
        b = f[:, [1, 2, 0]].reshape(-1)
        keys = np.minimum(a, b) * n + np.maximum(a, b)
        uniq, inv = np.unique(keys, return_inverse=True)
        self.edges = np.stack((uniq // n, uniq % n), axis=1)
        self.half_edge = inv.reshape(-1, 3)          # edge id of (f0 f1), (f1 f2), (f2 f0)
        src = np.concatenate((self.edges[:, 0], self.edges[:, 1]))
        dst = np.concatenate((self.edges[:, 1], self.edges[:, 0]))
        order = np.argsort(src, kind="stable")
        self.nbr = dst[order]
        self.ptr = np.concatenate(([0], np.cumsum(np.bincount(src, minlength=n))))
        self.slot_edge = (order % self.edges.shape[0]).astype(np.int64)   # edge of each slot
        self._ell = None
        corner_order = np.argsort(a, kind="stable")
        self.corner_face = corner_order // 3         # faces of each vertex, grouped
        self.corner_ptr = np.concatenate(([0], np.cumsum(np.bincount(a, minlength=n))))
        normals = _mesh.face_normals(self.v, f)
        self.face_area = 0.5 * np.linalg.norm(normals, axis=1)
        self.mass = np.bincount(a, weights=np.repeat(self.face_area / 3.0, 3), minlength=n)

    def ell(self):
        """The neighbour slots padded to ``K`` columns (``ELLPACK``): ``(slots (N, K), the
        neighbour of each slot (N, K), extra (rows, slots) beyond K)``; the padding slot is
        ``2 E`` (weight 0, neighbour 0)."""
        if self._ell is None:
            count = np.diff(self.ptr)
            k = int(min(count.max(), max(6, np.percentile(count, 99))))
            col = np.arange(k)
            slots = np.where(col[None, :] < count[:, None], self.ptr[:-1, None] + col[None, :],
                             self.nbr.size)
            nbr = np.append(self.nbr, 0)[slots]
            over = np.flatnonzero(count > k)
            rows = np.repeat(over, count[over] - k)
            extra = (np.repeat(self.ptr[over] + k - np.cumsum(count[over] - k)
                               + (count[over] - k), count[over] - k)
                     + np.arange(rows.size))
            self._ell = slots, nbr, (rows, extra)
        return self._ell

    def neighbours(self, i):
        return self.nbr[self.ptr[i]:self.ptr[i + 1]]

    def fan(self, i):
        """The neighbours of vertex ``i`` in counter-clockwise order (seen from outside)."""
        succ = {}
        for face in self.corner_face[self.corner_ptr[i]:self.corner_ptr[i + 1]]:
            x, y, z = self.f[face]
            a, b = (y, z) if x == i else (z, x) if y == i else (x, y)
            succ[int(a)] = int(b)
        start = next(iter(succ))
        ring, k = [start], succ[start]
        while k != start:
            ring.append(k)
            k = succ[k]
        return ring

    def bfs(self, sources):
        """Hop distances from the source vertices (``-1`` for none: the mesh is connected)."""
        dist = np.full(self.n, -1, dtype=np.int64)
        frontier = np.unique(np.asarray(sources, dtype=np.int64))
        dist[frontier] = 0
        level = 0
        while frontier.size:
            level += 1
            starts = self.ptr[frontier]
            counts = self.ptr[frontier + 1] - starts
            idx = np.repeat(starts - np.cumsum(counts) + counts, counts) + np.arange(counts.sum())
            nb = self.nbr[idx]
            nb = np.unique(nb[dist[nb] < 0])
            dist[nb] = level
            frontier = nb
        return dist

    def cotan(self):
        """The cotangent weights ``(cot alpha + cot beta) / 2`` of the edges (may be <= 0)."""
        p = self.v[self.f]
        w = np.zeros(self.edges.shape[0])
        for k in range(3):                      # angle at corner k, opposite half-edge k+1
            e1 = p[:, (k + 1) % 3] - p[:, k]
            e2 = p[:, (k + 2) % 3] - p[:, k]
            cot = np.einsum("ij,ij->i", e1, e2) / np.linalg.norm(np.cross(e1, e2), axis=1)
            w += np.bincount(self.half_edge[:, (k + 1) % 3], weights=0.5 * cot,
                             minlength=w.size)
        return w

    def positive_weights(self):
        """The cotangent weights clamped below at a tenth of their mean absolute value:
        positive and symmetric, as the embedding theorems need."""
        w = self.cotan()
        return np.maximum(w, 0.1 * float(np.abs(w).mean()))

    def sweep(self):
        """Ends ``a``, ``b`` of a long shortest path (double sweep) and their distances."""
        d0 = self.bfs([0])
        a = int(np.argmax(d0))
        da = self.bfs([a])
        b = int(np.argmax(da))
        return a, b, da, self.bfs([b])


# ------------------------------------------------------------------------- linear algebra

def _laplacian(m, w, fixed):
    """``x -> L x`` on the free vertices (rows and columns of fixed vertices are zero) for the
    graph Laplacian ``(L x)_i = sum_j w_ij (x_i - x_j)`` with edge weights ``w``."""
    i, j = m.edges[:, 0], m.edges[:, 1]
    deg = np.bincount(i, weights=w, minlength=m.n) + np.bincount(j, weights=w, minlength=m.n)
    free = ~fixed
    wf = w * (free[i] & free[j])
    slots, nbr, (rows, extra) = m.ell()
    wslot = np.append(wf[m.slot_edge], 0.0)
    wl = wslot[slots]                        # padded rows: a gather, no scatter, per product
    we, ne = wslot[extra], m.nbr[extra]

    def apply(x):
        y = np.empty_like(x)
        for c in range(x.shape[1]):
            xc = np.ascontiguousarray(x[:, c])
            yc = deg * xc - np.einsum("nk,nk->n", wl, xc[nbr])
            if rows.size:
                yc -= np.bincount(rows, weights=we * xc[ne], minlength=m.n)
            y[:, c] = yc
        y[fixed] = 0.0
        return y

    return apply, deg


def _cg(apply, b, x, precond, tol=_CG_TOL, maxiter=_CG_MAX):
    """Preconditioned conjugate gradients for ``A x = b`` (columns solved together);
    ``precond(r)`` applies a symmetric positive definite approximation of ``A^-1``. Stops
    when every column's residual is below ``tol`` times its right-hand side. Returns
    ``(x, iterations)``.

    The vectors are kept column by column (each column contiguous: ``apply`` and ``precond``
    get Fortran-ordered ``(N, k)`` arrays), so the dot products and the per-column loops of
    the products read contiguous memory."""
    def op(f, v):
        return np.ascontiguousarray(f(v.T).T)

    bt = np.ascontiguousarray(np.asarray(b, dtype=np.float64).T)
    x = np.array(np.asarray(x, dtype=np.float64).T, order="C")
    r = bt - op(apply, x)
    limit = tol ** 2 * np.maximum(np.einsum("ij,ij->i", bt, bt), 1e-300)
    z = op(precond, r)
    p = z.copy()
    rz = np.einsum("ij,ij->i", r, z)
    for it in range(maxiter):
        if (np.einsum("ij,ij->i", r, r) <= limit).all():
            return x.T, it
        q = op(apply, p)
        pq = np.einsum("ij,ij->i", p, q)
        alpha = np.where(pq > 0, rz / np.where(pq > 0, pq, 1.0), 0.0)[:, None]
        x += alpha * p
        r -= alpha * q
        z = op(precond, r)
        rz_new = np.einsum("ij,ij->i", r, z)
        beta = np.where(rz > 0, rz_new / np.where(rz > 0, rz, 1.0), 0.0)[:, None]
        p *= beta
        p += z
        rz = rz_new
    return x.T, maxiter


def _aggregates(m, fixed, size=32, most=None):
    """Aggregates of the free vertices for the coarse space of :func:`_two_level`: the
    connected pieces of the cells of a cubic grid whose cells hold about ``size`` vertices'
    worth of surface (grown until there are at most ``most``: 600, up to 1500 for meshes of
    over 36k vertices, so the dense coarse solve stays cheap). Returns ``(labels (N,),
    count)``, ``-1`` for the fixed vertices."""
    if most is None:
        most = int(min(1500, max(600, m.n // 60)))
    free = ~fixed
    i, j = m.edges[:, 0], m.edges[:, 1]
    h = math.sqrt(m.face_area.sum() * max(size, m.n / most) / m.n)
    while True:
        g = np.floor(m.v / h).astype(np.int64)
        g -= g.min(axis=0)
        span = g.max(axis=0) + 1
        _, cell = np.unique((g[:, 0] * span[1] + g[:, 1]) * span[2] + g[:, 2],
                            return_inverse=True)
        cell = cell.reshape(-1)
        same = free[i] & free[j] & (cell[i] == cell[j])
        labels = topology._components(m.n, i[same], j[same])
        uniq, agg = np.unique(labels[free], return_inverse=True)
        if uniq.size <= most:
            break
        h *= 1.25
    out = np.full(m.n, -1, dtype=np.int64)
    out[free] = agg.reshape(-1)
    return out, int(uniq.size)


def _two_level(m, w, fixed, deg, aggregates):
    """Additive two-level preconditioner ``r -> r / D + P A_c^-1 P^T r`` for the Dirichlet
    Laplacian (``D`` its diagonal, ``P`` piecewise constant on :func:`_aggregates`,
    ``A_c = P^T A P`` solved densely); symmetric positive definite, so CG may use it."""
    inv = (1.0 / np.where(fixed, 1.0, deg))[:, None]
    free = ~fixed
    if not free.any():
        return lambda r: r * inv
    agg, nc = aggregates
    i, j = m.edges[:, 0], m.edges[:, 1]
    both = free[i] & free[j] & (agg[i] != agg[j])
    ci, cj, wb = agg[i[both]], agg[j[both]], w[both]
    one = free[i] != free[j]
    cf = np.where(free[i[one]], agg[i[one]], agg[j[one]])
    keys = np.concatenate((ci * nc + ci, cj * nc + cj, ci * nc + cj, cj * nc + ci, cf * nc + cf))
    vals = np.concatenate((wb, wb, -wb, -wb, w[one]))
    coarse = np.bincount(keys, weights=vals, minlength=nc * nc).reshape(nc, nc)
    try:
        coarse_inv = np.linalg.inv(coarse + 1e-14 * np.trace(coarse) / nc * np.eye(nc))
    except np.linalg.LinAlgError:
        return lambda r: r * inv
    lab = np.where(fixed, nc, agg)                      # fixed rows: a dummy aggregate
    inv1 = np.ascontiguousarray(inv[:, 0])
    padded = np.zeros((nc + 1, nc))
    padded[:nc] = coarse_inv

    def precond(r):
        k = r.shape[1]
        rc = np.empty((nc, k))
        for c in range(k):
            rc[:, c] = np.bincount(lab, weights=r[:, c], minlength=nc + 1)[:nc]
        zc = padded @ rc
        z = np.empty_like(r)
        for c in range(k):
            z[:, c] = r[:, c] * inv1 + np.ascontiguousarray(zc[:, c])[lab]
        return z

    return precond


def _solve_dirichlet(m, w, fixed, values, extra=None, x0=None, aggregates=None):
    """Solve ``sum_j w_ij (x_j - x_i) + extra_i = 0`` at the free vertices with ``x = values``
    at the fixed ones (columns of ``values``); returns the full ``(N, k)`` solution."""
    apply, deg = _laplacian(m, w, fixed)
    i, j = m.edges[:, 0], m.edges[:, 1]
    k = values.shape[1]
    known = np.where(fixed[:, None], values, 0.0)
    b = np.zeros((m.n, k))
    wb = w * (fixed[i] != fixed[j])
    for c in range(k):
        b[:, c] = (np.bincount(i, weights=wb * known[j, c], minlength=m.n)
                   + np.bincount(j, weights=wb * known[i, c], minlength=m.n))
    if extra is not None:
        b += extra
    b[fixed] = 0.0
    x = np.zeros((m.n, k)) if x0 is None else np.where(fixed[:, None], 0.0, x0)
    if aggregates is None:
        aggregates = _aggregates(m, fixed)
    x, _ = _cg(apply, b, x, _two_level(m, w, fixed, deg, aggregates))
    return np.where(fixed[:, None], values, x)


# ---------------------------------------------------------------------------- on the sphere

def _normalize(x):
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def _det_rows(a, b, c):
    """``det[a, b, c]`` of points given coordinate by coordinate (``(3, F)`` arrays)."""
    return (a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2])
            + a[2] * (b[0] * c[1] - b[1] * c[0]))


def _dot_rows(a, b):
    """Dot products of vectors given coordinate by coordinate (``(3, K)`` arrays)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _dets(s, f):
    t = np.ascontiguousarray(np.asarray(s).T)
    return _det_rows(t[:, f[:, 0]], t[:, f[:, 1]], t[:, f[:, 2]])


def _bad(s, f):
    with np.errstate(invalid="ignore"):
        d = _dets(s, f)
    return ~(d > DEGENERATE)


def _mobius(s, mass, iterations=200):
    """Moebius normalisation: repeat ``x -> ((1 - |c|^2)(x - c) - |x - c|^2 c) / |x - c|^2``
    with ``c`` the mass-weighted centroid until it is at the origin."""
    total = mass.sum()
    for _ in range(iterations):
        c = (mass[:, None] * s).sum(axis=0) / total
        cc = float(c @ c)
        if cc < 1e-18:
            break
        if cc > 0.99:                        # a big step in the same direction, stably
            c = c * math.sqrt(0.99 / cc)
            cc = 0.99
        d = s - c
        dd = np.einsum("ij,ij->i", d, d)
        s = _normalize(((1.0 - cc) * d - dd[:, None] * c) / dd[:, None])
    return s


def _shape(s, f):
    """Shape quality ``4 sqrt(3) area / (sum of squared edges)`` of the chord triangles (1 for
    an equilateral triangle, 0 for a flat one)."""
    p = s[f]
    e = p[:, [1, 2, 0]] - p
    area = 0.5 * np.linalg.norm(np.cross(e[:, 0], -e[:, 2]), axis=1)
    return 4.0 * math.sqrt(3.0) * area / np.einsum("ijk,ijk->i", e, e)


def _dets_shape(s, f):
    """:func:`_dets` and :func:`_shape` together, from one gather of the corners (laid out
    coordinate by coordinate, so every product reads contiguous memory)."""
    t = np.ascontiguousarray(s.T)
    a, b, c = t[:, f[:, 0]], t[:, f[:, 1]], t[:, f[:, 2]]
    det = _det_rows(a, b, c)
    u, v, w = b - a, c - b, a - c
    cr0 = u[1] * v[2] - u[2] * v[1]          # (b - a) x (c - b) = (b - a) x (c - a)
    cr1 = u[2] * v[0] - u[0] * v[2]
    cr2 = u[0] * v[1] - u[1] * v[0]
    area2 = np.sqrt(cr0 * cr0 + cr1 * cr1 + cr2 * cr2)
    edges = (u * u).sum(axis=0) + (v * v).sum(axis=0) + (w * w).sum(axis=0)
    return det, 2.0 * math.sqrt(3.0) * area2 / edges


def _relax(m, s, iterations):
    """Guarded relaxation of a fold-free embedding (see the module docstring).

    Each sweep gives every vertex the Gauss-Newton step, in its tangent plane, of its fan's
    energy ``E_i = sum_t (log r_t)^2`` (``r_t`` a triangle's area on the sphere over its
    share), all vertices at once. A vertex whose fan energy would rise is held back (its step
    shortened, then cancelled), and so are the corners of any triangle whose ratio would
    leave ``[min r, max r]`` of the sweep before or whose shape quality (:func:`_shape`)
    would drop below the smallest before, so the smallest ratio never drops (no triangle can
    invert or degenerate), the largest never grows and the thinnest gets no thinner. Stops when a sweep
    lowers ``sum_t (log r_t)^2`` by less than 1 %.
    """
    f = m.f
    share = 4.0 * math.pi * m.face_area / m.face_area.sum()
    order, starts = m.corner_face, m.corner_ptr[:-1]
    corner = np.argsort(f.reshape(-1), kind="stable") % 3     # which corner of order[c]
    nxt, prv = (corner + 1) % 3, (corner + 2) % 3
    eye = np.eye(3)
    v_prv, v_nxt = f[order, prv], f[order, nxt]
    det, shape = _dets_shape(s, f)
    ratio = 0.5 * det / share
    energy = float((np.log(ratio) ** 2).sum())
    for _ in range(iterations):
        floor, ceiling, thin = float(ratio.min()), float(ratio.max()), float(shape.min())
        # coordinate by coordinate ((3, corners) arrays): dA_t / ds_i at every corner
        t = np.ascontiguousarray(s.T)
        normal = t[:, f[:, 0]] + t[:, f[:, 1]] + t[:, f[:, 2]]
        normal /= np.sqrt(_dot_rows(normal, normal))
        nc = normal[:, order]
        d = t[:, v_prv] - t[:, v_nxt]
        ga = 0.5 * np.stack((nc[1] * d[2] - nc[2] * d[1], nc[2] * d[0] - nc[0] * d[2],
                             nc[0] * d[1] - nc[1] * d[0]))
        area = (ratio * share)[order]
        log_r = np.log(ratio)[order]
        g = np.add.reduceat((2.0 * log_r / area) * ga, starts, axis=1).T
        ch = 2.0 / area ** 2
        h = np.empty((m.n, 3, 3))
        for a in range(3):
            for b in range(a, 3):
                h[:, a, b] = np.add.reduceat(ch * ga[a] * ga[b], starts)
                h[:, b, a] = h[:, a, b]
        proj = eye - s[:, :, None] * s[:, None, :]            # onto the tangent plane
        ht = proj @ h @ proj + (s[:, :, None] * s[:, None, :]
                                * np.trace(h, axis1=1, axis2=2)[:, None, None])
        tiny = 1e-12 * np.trace(ht, axis1=1, axis2=2)[:, None, None] * eye
        try:
            step = -np.linalg.solve(ht + tiny, (proj @ g[:, :, None]))[:, :, 0]
        except np.linalg.LinAlgError:
            break
        step = np.where(np.isfinite(step), step, 0.0)
        fan_old = np.add.reduceat(log_r ** 2, starts)
        scale = np.ones(m.n)
        tried = None
        for attempt in range(20):
            moving = scale > 0
            if tried is None:
                prop = np.where(moving[:, None], _normalize(s + scale[:, None] * step), s)
                det, new_shape = _dets_shape(prop, f)
                new = 0.5 * det / share
            else:
                # only the vertices held back since the last attempt move differently:
                # their rows, and the triangles touching them, are computed again
                redo = np.flatnonzero(scale != tried)
                prop[redo] = np.where(moving[redo, None],
                                      _normalize(s[redo] + scale[redo, None] * step[redo]),
                                      s[redo])
                touch = np.zeros(m.n, dtype=bool)
                touch[redo] = True
                faces = np.flatnonzero(touch[f].any(axis=1))
                det_part, shape_part = _dets_shape(prop, f[faces])
                new[faces] = 0.5 * det_part / share[faces]
                new_shape[faces] = shape_part
            tried = scale.copy()
            out = ~((new >= floor) & (new <= ceiling) & (new_shape >= thin))
            with np.errstate(divide="ignore", invalid="ignore"):
                fan_new = np.add.reduceat(np.log(new)[order] ** 2, starts)
            worse = ~(fan_new <= fan_old) & moving
            if not out.any() and not worse.any():
                break
            scale[worse] = 0.0 if attempt >= 3 else 0.25 * scale[worse]
            scale[f[out].reshape(-1)] = 0.0
        else:
            break
        s, ratio, shape = prop, new, new_shape
        previous, energy = energy, float((np.log(ratio) ** 2).sum())
        if not energy < (1.0 - _SETTLED) * previous:
            break
    return s


def _untangle(m, s, rounds=50):
    """Move the vertices of inverted or degenerate triangles (and, if needed, a growing ring
    around them) to the normalised mean of their neighbours until none is left."""
    f = m.f
    i, j = m.edges[:, 0], m.edges[:, 1]
    count = np.bincount(i, minlength=m.n) + np.bincount(j, minlength=m.n)
    bad = _bad(s, f)
    best, fewest = s, int(np.count_nonzero(bad))
    grow = 0
    for r in range(rounds):
        if not bad.any():
            break
        mark = np.zeros(m.n, bool)
        mark[f[bad].reshape(-1)] = True
        for _ in range(grow):
            mark[np.concatenate((j[mark[i]], i[mark[j]]))] = True
        mean = np.stack([np.bincount(i, weights=s[j, c], minlength=m.n)
                         + np.bincount(j, weights=s[i, c], minlength=m.n) for c in range(3)],
                        axis=1) / count[:, None]
        s = s.copy()
        s[mark] = _normalize(mean[mark])
        bad = _bad(s, f)
        if np.count_nonzero(bad) < fewest:
            best, fewest = s, int(np.count_nonzero(bad))
        if r % 5 == 4:
            grow += 1
    return best


# ------------------------------------------------------------------------------- methods

def _central(m, centre):
    """Central projection from ``centre`` (normalised coordinates) or the kernel point."""
    c = _kernel(m.v, m.f, "sphere_map", "central: ") if centre is None else centre
    d = m.v - c
    return _normalize(d)


class _Harmonic:
    """A Dirichlet problem ``sum_j w_ij (x_j + J_ij - x_i) = 0`` at the free vertices, for any
    positive symmetric weights ``w`` (``J_ij`` the jumps across a cut), and the map from its
    solution to the sphere."""

    def __init__(self, m, fixed, values, cut, finish, x0=None, jumps=None):
        self.m, self.fixed, self.values, self.finish = m, fixed, values, finish
        self.cut = cut                    # edges left out (those of removed vertices)
        self.jumps = jumps                # (x, y, edge ids): phi_y seen from x is +2 pi
        self.x = x0
        self.aggregates = None

    def solve(self, w):
        m = self.m
        w = np.where(self.cut, 0.0, w)
        extra = None
        if self.jumps is not None:
            jx, jy, eid = self.jumps
            extra = np.zeros((m.n, self.values.shape[1]))
            jw = 2 * math.pi * w[eid]
            extra[:, 1] = (np.bincount(jx, weights=jw, minlength=m.n)
                           - np.bincount(jy, weights=jw, minlength=m.n))
        if self.aggregates is None:
            self.aggregates = _aggregates(m, self.fixed)
        self.x = _solve_dirichlet(m, w, self.fixed, self.values, extra, self.x,
                                  self.aggregates)
        return self.finish(self.x)


def _tutte(m, vertex):
    """Tutte's embedding of the mesh minus ``vertex`` as a :class:`_Harmonic` problem."""
    if vertex is None:
        a, b, da, db = m.sweep()
        vertex = int(np.argmin(np.maximum(da, db) * (m.n + 1) + np.minimum(da, db)))
    ring = np.array(m.fan(vertex))
    fixed = np.zeros(m.n, bool)
    fixed[ring] = True
    fixed[vertex] = True
    length = np.linalg.norm(m.v[np.roll(ring, -1)] - m.v[ring], axis=1)
    theta = 2 * math.pi * np.concatenate(([0.0], np.cumsum(length)[:-1])) / length.sum()
    values = np.zeros((m.n, 2))
    # The ring runs counter-clockwise around the removed vertex (seen from outside), so the
    # rest of the surface is on its right: clockwise in the plane keeps the other faces
    # counter-clockwise there, and the inverse stereographic projection (which mirrors,
    # seen from outside the sphere) makes them counter-clockwise on the sphere.
    values[ring, 0], values[ring, 1] = np.cos(theta), np.sin(theta)

    def finish(xy):
        r2 = np.einsum("ij,ij->i", xy, xy)
        s = np.stack((2 * xy[:, 0], 2 * xy[:, 1], r2 - 1.0), axis=1) / (r2 + 1.0)[:, None]
        s[vertex] = (0.0, 0.0, 1.0)
        if np.count_nonzero(_dets(s, m.f) < 0) > m.f.shape[0] // 2:
            s[:, 1] = -s[:, 1]                # (a safeguard: mirrored if turned inside out)
        return _mobius(s, m.mass)

    return _Harmonic(m, fixed, values, (m.edges == vertex).any(axis=1), finish)


def _flow(m, steps, delta=_FLOW_DELTA):
    """Conformalized mean curvature flow, projected, Moebius-normalised and untangled."""
    w = m.cotan()
    i, j = m.edges[:, 0], m.edges[:, 1]
    x = m.v.copy()
    area = m.face_area.sum()
    x = (x - (m.mass[:, None] * x).sum(0) / m.mass.sum()) / math.sqrt(area)
    deg = np.bincount(i, weights=w, minlength=m.n) + np.bincount(j, weights=w, minlength=m.n)
    for _ in range(steps):
        fa = 0.5 * np.linalg.norm(_mesh.face_normals(x, m.f), axis=1)
        mass = np.bincount(m.f.reshape(-1), weights=np.repeat(fa / 3.0, 3), minlength=m.n)

        def apply(y, mass=mass):
            out = (mass + delta * deg)[:, None] * y
            for c in range(y.shape[1]):
                out[:, c] -= delta * (np.bincount(i, weights=w * y[j, c], minlength=m.n)
                                      + np.bincount(j, weights=w * y[i, c], minlength=m.n))
            return out

        inv = (1.0 / (mass + delta * np.maximum(deg, 0.0)))[:, None]
        x, _ = _cg(apply, mass[:, None] * x, x, lambda r, inv=inv: r * inv, tol=1e-9,
                   maxiter=2000)
        fa = 0.5 * np.linalg.norm(_mesh.face_normals(x, m.f), axis=1)
        mass = np.bincount(m.f.reshape(-1), weights=np.repeat(fa / 3.0, 3), minlength=m.n)
        x = (x - (mass[:, None] * x).sum(0) / mass.sum()) / math.sqrt(fa.sum())
    return _untangle(m, _mobius(_normalize(x), m.mass))


def _polar(m, poles):
    """The latitude / longitude problem between two poles as a :class:`_Harmonic` problem."""
    func = "sphere_map"
    if poles is None:
        p, q, dp, dq = m.sweep()
    else:
        p, q = poles
        dp, dq = m.bfs([p]), m.bfs([q])
    if dp[q] < 3:
        _validate.fail(func, f"polar: the poles are {dp[q]} edge(s) apart; at least 3 are "
                             f"needed (the mesh is too small)")
    ring_p, ring_q = m.fan(p), m.fan(q)
    for ring, name in ((ring_p, p), (ring_q, q)):
        inside = np.zeros(m.n, bool)
        inside[ring] = True
        chords = int(np.count_nonzero(inside[m.edges[:, 0]] & inside[m.edges[:, 1]]))
        if chords != len(ring):
            _validate.fail(func, f"polar: the neighbours of pole {name} are joined by "
                                 f"{chords - len(ring)} chord edge(s) (a separating triangle)")
    # a shortest path p = w0, w1, ..., wL = q
    path = [p]
    while path[-1] != q:
        nb = m.neighbours(path[-1])
        path.append(int(nb[np.argmin(dq[nb])]))
    on_path = np.zeros(m.n, bool)
    on_path[path] = True
    # jumps across the cut: from a vertex x on the left of the path (seen travelling from
    # p to q) to a path vertex y, phi_y appears as phi_y + 2 pi
    jump_x, jump_y, ends = [], [], {}
    for k in range(1, len(path) - 1):
        fan = m.fan(path[k])
        start = fan.index(path[k + 1])
        fan = fan[start:] + fan[:start]
        side = [x for x in fan[1:fan.index(path[k - 1])]
                if not on_path[x] and x != p and x != q]
        jump_x += side
        jump_y += [path[k]] * len(side)
        if k in (1, len(path) - 2):
            ends[k] = set(side)
    fixed = np.zeros(m.n, bool)
    fixed[ring_p] = True
    fixed[ring_q] = True
    fixed[p] = fixed[q] = True
    values = np.zeros((m.n, 2))
    values[ring_q, 0] = 1.0
    for ring, end in ((ring_p, 1), (ring_q, len(path) - 2)):
        k = ring.index(path[end])
        ring = ring[k:] + ring[:k]
        if ring[1] in ends[end]:                  # go east: away from the left side
            ring = ring[:1] + ring[1:][::-1]
        ring = np.array(ring)
        length = np.linalg.norm(m.v[np.roll(ring, -1)] - m.v[ring], axis=1)
        values[ring, 1] = 2 * math.pi * np.concatenate(([0.0], np.cumsum(length)[:-1])) / \
            length.sum()
    eid = _edge_ids(m, np.array(jump_x, dtype=np.int64), np.array(jump_y, dtype=np.int64))
    jumps = (np.array(jump_x, dtype=np.int64), np.array(jump_y, dtype=np.int64), eid)
    x0 = np.zeros((m.n, 2))
    x0[:, 0] = dp / np.maximum(dp + dq, 1)
    cut = ((m.edges == p) | (m.edges == q)).any(axis=1)
    return _Harmonic(m, fixed, values, cut, lambda sol: _polar_sphere(m, sol, p, q), x0,
                     jumps)


def _area_below(m, u, keep, levels):
    """``A(x)``: the surface area where the piecewise-linear ``u`` is below each level ``x``,
    over the faces ``keep``. A triangle whose sorted values are ``a <= b <= c`` has the
    fraction ``(x - a)^2 / ((b - a)(c - a))`` below ``x`` for ``a <= x <= b`` and
    ``1 - (c - x)^2 / ((c - a)(c - b))`` for ``b <= x <= c``."""
    f = m.f[keep]
    area = m.face_area[keep]
    vals = np.sort(u[f], axis=1)
    a, b, c = vals[:, 0], vals[:, 1], vals[:, 2]
    whole = np.concatenate(([0.0], np.cumsum(area[np.argsort(c)])))
    below = whole[np.searchsorted(np.sort(c), levels, side="right")]
    lo = np.searchsorted(levels, a, side="right")
    hi = np.searchsorted(levels, c, side="left")
    count = np.maximum(hi - lo, 0)
    tri = np.repeat(np.arange(f.shape[0]), count)
    lev = np.repeat(lo - np.cumsum(count) + count, count) + np.arange(count.sum())
    x = levels[lev]
    at, bt, ct = a[tri], b[tri], c[tri]
    first = x <= bt
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(first, (x - at) ** 2 / ((bt - at) * (ct - at)),
                        1.0 - (ct - x) ** 2 / ((ct - at) * (ct - bt)))
    frac = np.clip(np.nan_to_num(frac), 0.0, 1.0)
    return below + np.bincount(lev, weights=area[tri] * frac, minlength=levels.size)


def _polar_sphere(m, sol, p, q):
    """Latitude by area and longitude: the sphere points of a polar solution ``(u, phi)``.

    ``cos theta = 1 - 2 A(u) / A`` with ``A(u)`` the area of the fan of ``p`` plus the area
    of the annulus where the (piecewise-linear) latitude is below ``u``, computed exactly at
    about a thousand levels (quantiles of ``u``) and interpolated linearly between them.
    """
    u, phi = sol[:, 0], sol[:, 1]
    fan_p = (m.f == p).any(axis=1)
    fan_q = (m.f == q).any(axis=1)
    ring = ~(fan_p | fan_q)
    inner = np.ones(m.n, bool)
    inner[[p, q]] = False
    levels = np.unique(np.concatenate(
        ([0.0, 1.0], np.quantile(u[inner], np.linspace(0.0, 1.0, min(m.n, 1025))))))
    below = m.face_area[fan_p].sum() + _area_below(m, u, ring, levels)
    share = np.clip(np.interp(u, levels, below) / m.face_area.sum(), 0.0, 1.0)
    cos_t = 1.0 - 2.0 * share
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t ** 2))
    s = np.stack((sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t), axis=1)
    s[p], s[q] = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)
    if np.count_nonzero(_dets(s, m.f) < 0) > m.f.shape[0] // 2:
        s[:, 1] = -s[:, 1]
    return s


def _reweighted(m, problem, rounds):
    """Solve a harmonic problem with the cotangent weights, then up to ``rounds`` times more
    with weights ``w_ij c_i c_j``: each round divides ``c_i`` by the local compression
    ``sigma_i = sqrt(target area / sphere area)`` around vertex ``i`` (its logarithm smoothed
    over the neighbours; ``c`` kept within ``e^+-7``). It stops after two rounds without
    improvement, once every triangle has half its share, or after three rounds without a
    fold-free result. This is a symmetric form of Yoshizawa,
    Belyaev and Seidel's stretch-minimising reweighting (``w_ij c_j`` at vertex ``i`` is the
    same system); the weights stay positive, so the embedding theorems still hold. Every
    result is untangled (:func:`_untangle`, against the chord-versus-arc effects of the map
    to the sphere); returns the fold-free one whose worst triangle
    is least crowded (``min det / (2 share)``), or the last one when none is fold-free."""
    base = m.positive_weights()
    i, j = m.edges[:, 0], m.edges[:, 1]
    deg = np.bincount(i, minlength=m.n) + np.bincount(j, minlength=m.n)
    share = 4 * math.pi * m.face_area / m.face_area.sum()
    target = 4 * math.pi * m.mass / m.mass.sum()
    log_c = np.zeros(m.n)
    best, best_score, worse, s = None, -math.inf, 0, None
    for round_ in range(rounds + 1):
        s = _untangle(m, problem.solve(base * np.exp(log_c[i] + log_c[j])))
        det = _dets(s, m.f)
        if (det > DEGENERATE).all():
            score = float((0.5 * det / share).min())
            if score > best_score:
                best, best_score, worse = s, score, 0
                if score >= _GOOD:
                    break
            else:
                worse += 1
                if worse >= 2:
                    break
        elif best is None and round_ >= 2:
            break                           # three rounds and still fold-overs: give up
        actual = np.bincount(m.f.reshape(-1), weights=np.repeat(np.maximum(det, 1e-300) / 6,
                                                                  3), minlength=m.n)
        log_ratio = np.log(target / actual)
        for _ in range(3):
            log_ratio = 0.5 * log_ratio + 0.5 * (
                np.bincount(i, weights=log_ratio[j], minlength=m.n)
                + np.bincount(j, weights=log_ratio[i], minlength=m.n)) / deg
        log_c = np.clip(log_c - 0.5 * log_ratio, -7.0, 7.0)
        log_c -= log_c.mean()
    return s if best is None else best


# ------------------------------------------------------- gnomonic Tutte (the guaranteed one)

_DENSE = 2500                # free vertices up to which Tutte's equations are solved densely
_CAP = 1.0                   # radius of the ring in the plane z = 1 (a cap of 45 degrees)


def _tutte_exact(m, w, fixed, values, x0=None):
    """Tutte's equations ``sum_j w_ij (x_j - x_i) = 0`` at the free vertices with ``x =
    values`` at the fixed ones, solved to working precision: densely (LU) for up to
    ``_DENSE`` free vertices, otherwise by conjugate gradients to a relative residual of
    ``1e-13`` followed by rounds of iterative refinement (the residual's correction solved
    again). Returns the full ``(N, 2)`` solution."""
    free = np.flatnonzero(~fixed)
    i, j = m.edges[:, 0], m.edges[:, 1]
    if free.size <= _DENSE:
        pos = np.full(m.n, -1, dtype=np.int64)
        pos[free] = np.arange(free.size)
        k = free.size
        a = np.zeros((k, k))
        b = np.zeros((k, values.shape[1]))
        deg = np.bincount(i, weights=w, minlength=m.n) + np.bincount(j, weights=w, minlength=m.n)
        a[np.arange(k), np.arange(k)] = deg[free]
        both = ~fixed[i] & ~fixed[j]
        np.add.at(a, (pos[i[both]], pos[j[both]]), -w[both])
        np.add.at(a, (pos[j[both]], pos[i[both]]), -w[both])
        for s, t in ((i, j), (j, i)):
            sel = ~fixed[s] & fixed[t]
            np.add.at(b, pos[s[sel]], w[sel][:, None] * values[t[sel]])
        x = values.copy()
        if k:
            x[free] = np.linalg.solve(a, b)
            for _ in range(2):                 # one or two steps of iterative refinement
                x[free] += np.linalg.solve(a, b - a @ x[free])
        return x
    apply, deg = _laplacian(m, w, fixed)
    known = np.where(fixed[:, None], values, 0.0)
    rhs = np.zeros_like(values)
    wb = w * (fixed[i] != fixed[j])
    for c in range(values.shape[1]):
        rhs[:, c] = (np.bincount(i, weights=wb * known[j, c], minlength=m.n)
                     + np.bincount(j, weights=wb * known[i, c], minlength=m.n))
    rhs[fixed] = 0.0
    precond = _two_level(m, w, fixed, deg, _aggregates(m, fixed))
    x = np.zeros_like(values) if x0 is None else np.where(fixed[:, None], 0.0, x0)
    x, _ = _cg(apply, rhs, x, precond, tol=1e-13, maxiter=4 * _CG_MAX)
    for _ in range(3):
        r = rhs - apply(x)
        dx, _ = _cg(apply, r, np.zeros_like(x), precond, tol=1e-10, maxiter=_CG_MAX)
        x += dx
    return np.where(fixed[:, None], values, x)


def _grow_tree(m, root, grow=True):
    """An induced tree ``T`` of vertices grown breadth-first from ``root`` such that the faces
    touching it (the disk ``D0``) are a disk whose interior vertices are exactly ``T``: a
    vertex ``u`` on the boundary joins when its only neighbour in ``T`` is ``p`` and every
    other vertex of its ring except the two next to ``p`` is outside ``D0`` (and there is at
    least one). Returns ``(order, parent, boundary)``: the tree in breadth-first order, the
    parents (``-1`` off the tree) and the boundary cycle of ``D0``, which has ``D0`` on its
    left (counter-clockwise seen from outside, as a vertex's ring runs around it)."""
    state = bytearray(m.n)                      # 0 outside D0, 1 on its boundary, 2 in T
    parent = np.full(m.n, -1, dtype=np.int64)
    state[root] = 2
    ring = m.fan(root)
    for x in ring:
        state[x] = 1
    order = [root]
    queue = list(ring) if grow else []
    head = 0
    while head < len(queue):                    # breadth-first: a list and a read position
        u = queue[head]
        head += 1
        if state[u] != 1:
            continue
        ring = m.fan(u)
        tree = [k for k, x in enumerate(ring) if state[x] == 2]
        if len(tree) != 1:
            continue
        k, size = tree[0], len(ring)
        others = [ring[(k + d) % size] for d in range(2, size - 1)]
        if not others or any(state[x] for x in others):
            continue
        state[u] = 2
        parent[u] = ring[k]
        order.append(u)
        for x in others:
            state[x] = 1
            queue.append(x)
    in_tree = np.frombuffer(bytes(state), dtype=np.uint8) == 2
    f = m.f
    d0 = in_tree[f].any(axis=1)
    a = f[d0].reshape(-1)
    b = f[d0][:, [1, 2, 0]].reshape(-1)
    keep = ~in_tree[a] & ~in_tree[b]
    succ = dict(zip(a[keep].tolist(), b[keep].tolist()))
    on_boundary = np.frombuffer(bytes(state), dtype=np.uint8) == 1
    start = next(iter(succ))
    cycle, x = [start], succ[start]
    while x != start and len(cycle) <= len(succ):
        cycle.append(x)
        x = succ.get(x, start)
    if len(cycle) != len(succ) or len(cycle) != int(np.count_nonzero(on_boundary)):
        return None
    return order, parent, np.array(cycle, dtype=np.int64)


def _gnomonic_layout(m, order, parent, cycle):
    """The fixed part of the gnomonic map: the boundary cycle on the circle of radius
    ``_CAP`` in the plane ``z = 1`` (equal angles, clockwise, so the faces inside are
    counter-clockwise) and the tree in the southern hemisphere, as points ``(u, -1)`` of the
    plane ``z = -1``: the root at the south pole, each child ``c`` of ``t`` a step from ``t``
    along the bisector of the directions away from the antipodes of the two vertices next to
    the edge ``t c`` (so the great circle through ``t`` and ``c`` separates those two vertices,
    whose triangles with ``t`` and ``c`` then keep their orientation), all within the polygon of
    the boundary's antipodes. Returns ``(B points (K, 2) in z = 1, tree points (N, 3) on the
    sphere, rows of tree vertices only)`` or None when a step cannot be oriented."""
    k = cycle.size
    theta = -2 * math.pi * np.arange(k) / k
    ring_xy = np.stack((np.cos(theta), np.sin(theta)), axis=1)
    where = np.full(m.n, -1, dtype=np.int64)
    where[cycle] = np.arange(k)
    ring_s = _normalize(np.concatenate((_CAP * ring_xy, np.ones((k, 1))), axis=1))
    height = np.zeros(m.n, dtype=np.int64)
    for c in reversed(order[1:]):
        height[parent[c]] = max(height[parent[c]], height[c] + 1)
    limit = 0.9 * math.cos(math.pi / k) * _CAP          # inside the antipodes' polygon
    uv = np.zeros((m.n, 2))
    pts = np.zeros((m.n, 3))
    pts[order[0]] = (0.0, 0.0, -1.0)
    faces_of = m.corner_face
    for c in order[1:]:
        t = parent[c]
        fc = faces_of[m.corner_ptr[c]:m.corner_ptr[c + 1]]
        both = fc[(m.f[fc] == t).any(axis=1)]
        if both.size != 2:
            return None
        apex = [int(x) for row in m.f[both] for x in row if x != c and x != t]
        if len(apex) != 2 or min(where[apex[0]], where[apex[1]]) < 0:
            return None
        p1, p2 = -_CAP * ring_xy[where[apex[0]]], -_CAP * ring_xy[where[apex[1]]]
        d1, d2 = uv[t] - p1, uv[t] - p2
        d1, d2 = d1 / np.linalg.norm(d1), d2 / np.linalg.norm(d2)
        d = d1 + d2
        if not float(np.linalg.norm(d)) > 1e-6:        # opposite: the wedge is a half-plane
            d = np.array([-d1[1], d1[0]])
        length = float(np.linalg.norm(d))
        step = (limit - float(np.linalg.norm(uv[t]))) / (height[c] + 2)
        for sign in (1.0, -1.0):
            uc = uv[t] + sign * step * d / length
            pc = _normalize(np.array([[uc[0], uc[1], -1.0]]))[0]
            pts[c] = pc
            ok = True
            for face in both:
                tri = np.where(m.f[face, :, None] == c, pc,
                               np.where(m.f[face, :, None] == t, pts[t],
                                        ring_s[where[m.f[face]]]))
                if not float(np.linalg.det(tri)) > 0.0:
                    ok = False
            if ok:
                uv[c] = uc
                break
        else:
            return None
    return _CAP * ring_xy, pts


def _gnomonic(m, vertex, rounds):
    """Tutte's embedding of the faces that do not touch an induced tree ``T`` (its boundary
    cycle on a circle at equal angles), put on the sphere by the gnomonic projection; ``T``
    laid out in the southern hemisphere (:func:`_gnomonic_layout`), the root at the south pole.
    Tutte's equations are repeated with reweighted edges as :func:`_reweighted` does (every
    round is an embedding). A tree of one vertex (its ring on the circle) is the fallback.
    Returns the fold-free round whose worst triangle is least crowded, or the last one."""
    if vertex is None:
        a, b, da, db = m.sweep()
        vertex = int(np.argmin(np.maximum(da, db) * (m.n + 1) + np.minimum(da, db)))
    share = 4 * math.pi * m.face_area / m.face_area.sum()
    target = 4 * math.pi * m.mass / m.mass.sum()
    i, j = m.edges[:, 0], m.edges[:, 1]
    deg = np.bincount(i, minlength=m.n) + np.bincount(j, minlength=m.n)
    s = None
    for grow in (True, False):
        built = _grow_tree(m, vertex, grow)
        layout = None if built is None else _gnomonic_layout(m, *built)
        if layout is None:
            continue
        order, parent, cycle = built
        ring_xy, tree_pts = layout
        in_tree = np.zeros(m.n, bool)
        in_tree[order] = True
        fixed = in_tree.copy()
        fixed[cycle] = True
        values = np.zeros((m.n, 2))
        values[cycle] = ring_xy
        base = np.where(in_tree[i] | in_tree[j], 0.0, 1.0)
        log_c = np.zeros(m.n)
        best, best_score, worse, x = None, -math.inf, 0, None
        for round_ in range(rounds + 1):
            x = _tutte_exact(m, base * np.exp(log_c[i] + log_c[j]), fixed, values, x)
            s = _normalize(np.concatenate((x, np.ones((m.n, 1))), axis=1))
            s[in_tree] = tree_pts[in_tree]
            det = _dets(s, m.f)
            if (det > DEGENERATE).all():
                score = float((0.5 * det / share).min())
                if score > best_score:
                    best, best_score, worse = s, score, 0
                    if score >= _GOOD:
                        break
                else:
                    worse += 1
                    if worse >= 2:
                        break
            actual = np.bincount(m.f.reshape(-1), weights=np.repeat(
                np.maximum(det, 1e-300) / 6, 3), minlength=m.n)
            log_ratio = np.log(target / actual)
            for _ in range(3):
                log_ratio = 0.5 * log_ratio + 0.5 * (
                    np.bincount(i, weights=log_ratio[j], minlength=m.n)
                    + np.bincount(j, weights=log_ratio[i], minlength=m.n)) / deg
            log_c = np.clip(log_c - 0.5 * log_ratio, -7.0, 7.0)
            log_c -= log_c.mean()
        if best is not None:
            return best
    return s


def _edge_ids(m, a, b):
    keys = np.minimum(a, b) * m.n + np.maximum(a, b)
    return np.searchsorted(m.edges[:, 0] * m.n + m.edges[:, 1], keys)


# ----------------------------------------------------------------------------- public API

def _simplicial(f, func):
    """Refuse faces that do not form a simplicial complex: a face listed twice, or two faces
    on the same three vertices (a face repeating a vertex is refused by :func:`._mesh.faces`).
    """
    key = np.sort(f, axis=1)
    n = int(f.max()) + 1
    if n < 2_000_000:                                   # n^3 fits in int64: one key per face
        key = (key[:, 0] * n + key[:, 1]) * n + key[:, 2]
    _, first, inverse = np.unique(key, axis=0 if key.ndim == 2 else None, return_index=True,
                                  return_inverse=True)
    earlier = first[inverse.reshape(-1)]
    again = np.flatnonzero(earlier != np.arange(f.shape[0]))
    if again.size == 0:
        return
    g = f[earlier[again]]
    h = f[again]
    # the same face (the same cyclic order) or the same three vertices the other way round
    cyclic = (g == h).all(axis=1) | (g == np.roll(h, 1, axis=1)).all(axis=1) | \
        (g == np.roll(h, 2, axis=1)).all(axis=1)
    k, j = int(again[0]), int(earlier[again[0]])
    parts = []
    if cyclic.any():
        parts.append(f"{int(np.count_nonzero(cyclic))} face(s) repeat an earlier face")
    if (~cyclic).any():
        parts.append(f"{int(np.count_nonzero(~cyclic))} face(s) have the same three vertices "
                     f"as an earlier face, turned the other way")
    _validate.fail(func, f"mesh is not a simplicial complex: {' and '.join(parts)} (first: "
                         f"face {k} {tuple(f[k].tolist())} and face {j} "
                         f"{tuple(f[j].tolist())}); remove the duplicate faces")


def _prepare(vertices, faces, func):
    """A validated closed, connected, manifold, genus-0, outward mesh as a :class:`_Mesh`."""
    v, f = _mesh.mesh(vertices, faces, func)
    _simplicial(f, func)
    g = topology._genus(v, f, func)
    if g != 0:
        _validate.fail(func, f"genus is {g} (chi = {2 - 2 * g}), not 0: the surface has {g} "
                             f"hole(s) and cannot be mapped onto a sphere")
    f = _mesh.closed_oriented(v, f, func, "mesh ")
    area = 0.5 * np.linalg.norm(_mesh.face_normals(v, f), axis=1)
    flat = np.flatnonzero(~(area > _mesh._FLAT * _mesh.diagonal(v) ** 2))
    if flat.size:
        _validate.fail(func, f"mesh has {flat.size} degenerate triangle(s) (zero area; first: "
                             f"face {int(flat[0])})")
    return _Mesh(v, f)


def _index(value, n, func, name):
    k = _validate.count(value, func, name)
    if k >= n:
        _validate.fail(func, f"{name} must be a vertex index in [0, {n}), got {k}")
    return k


def _options(m, options, func):
    """Validated method options with their defaults (``centre`` in normalised coordinates)."""
    out = {"relax": RELAX, "rounds": ROUNDS, "centre": None, "poles": None, "vertex": None,
           "steps": FLOW_STEPS}
    if "rounds" in options:
        out["rounds"] = _validate.count(options["rounds"], func, "rounds")
    if "relax" in options:
        out["relax"] = _validate.count(options["relax"], func, "relax")
    if options.get("centre") is not None:
        c = _validate.vector(options["centre"], func, "centre")
        out["centre"] = (c - m.offset) / m.scale
    if options.get("poles") is not None:
        value = options["poles"]
        if isinstance(value, (str, bytes)) or np.ndim(value) != 1 or len(value) != 2:
            _validate.fail(func, f"poles must be two vertex indices, got {value!r}")
        p, q = (_index(x, m.n, func, "poles") for x in value)
        if p == q:
            _validate.fail(func, f"poles must be two different vertices, got {p} twice")
        out["poles"] = (p, q)
    if options.get("vertex") is not None:
        out["vertex"] = _index(options["vertex"], m.n, func, "vertex")
    if "steps" in options:
        out["steps"] = _validate.count(options["steps"], func, "steps")
        if out["steps"] < 1:
            _validate.fail(func, "steps must be >= 1")
    return out


def _run(name, m, opts):
    """The embedding of one method, untangled and relaxed; may still have fold-overs."""
    with np.errstate(all="ignore"):
        if name == "central":
            c = opts["centre"]
            if c is not None:
                blocked = _blocking(m.v, m.f, c)
                if blocked:
                    _validate.fail("sphere_map", f"central: not star-shaped from centre: "
                                                 f"{blocked} faces block visibility")
            s = _central(m, c)
        elif name == "polar":
            s = _reweighted(m, _polar(m, opts["poles"]), opts["rounds"])
        elif name == "tutte":
            s = _reweighted(m, _tutte(m, opts["vertex"]), opts["rounds"])
        elif name == "gnomonic":
            s = _gnomonic(m, opts["vertex"], opts["rounds"])
        else:
            s = _flow(m, opts["steps"])
        if not _bad(s, m.f).any() and opts["relax"]:
            s = _relax(m, s, opts["relax"])
    return s


def sphere_map(vertices, faces, method="auto", **options):
    """Unit vectors ``s_i`` mapping a closed genus-0 mesh onto the sphere with no fold-overs
    (techniques §6, "Mapping to a sphere").

    Every outward-oriented triangle keeps its orientation: ``det[s_a, s_b, s_c] > DEGENERATE``
    (:func:`fold_overs` is 0). ``method``: ``"central"`` (projection from a kernel point; only
    star-shaped meshes), ``"polar"`` (harmonic latitude and longitude between two poles,
    latitude by area), ``"tutte"`` (Tutte embedding of the mesh minus a vertex, inverse
    stereographic projection, Moebius normalisation), ``"flow"`` (conformalized mean
    curvature flow), ``"gnomonic"`` (Tutte embedding of the faces away from an induced tree,
    gnomonic projection, the tree in the other hemisphere: fold-free for every genus-0
    simplicial complex) or ``"auto"``: the first of ``AUTO_ORDER`` that gives no fold-over. The
    harmonic methods are repeated with reweighted edges (``rounds``) to spread protrusions
    out; each result is relaxed on the sphere by a guarded step that never inverts a triangle
    (``relax`` sweeps). ``options``: see ``OPTIONS``; an option no candidate method uses is
    refused.

    The mesh must be closed, manifold, connected, consistently oriented, of genus 0, a
    simplicial complex (no face listed twice, no two faces on the same three vertices, no face
    repeating a vertex) and without degenerate (zero-area) triangles; an inward-oriented mesh is turned outward (as
    :func:`.star.kernel_point` does: the embedding is fold-free for ``faces[:, ::-1]``).
    Returns a new ``(N, 3)`` float64 array. ValueError names the problem (e.g.
    ``"sphere_map: genus is 1 ..."``, ``"sphere_map: mesh is open: 3 boundary edge(s) ..."``)
    or, when no method succeeds, what each gave (``"... tutte: 3 fold-over(s) ..."``).
    """
    func = "sphere_map"
    _validate.choice(method, METHODS, func, "method")
    candidates = AUTO_ORDER if method == "auto" else (method,)
    known = {k for name in candidates for k in OPTIONS[name]}
    unknown = sorted(set(options) - known)
    if unknown:
        where = "any method" if method == "auto" else f"method {method!r}"
        _validate.fail(func, f"option(s) {', '.join(unknown)} not used by {where}")
    m = _prepare(vertices, faces, func)
    opts = _options(m, options, func)
    reasons = []
    prefix = f"{func}: "
    for name in candidates:
        try:
            s = _run(name, m, opts)
        except ValueError as exc:
            text = str(exc)
            reasons.append(text[len(prefix):] if text.startswith(prefix) else text)
            continue
        bad = int(np.count_nonzero(_bad(s, m.f)))
        if bad == 0:
            return s
        why = (" (rounding in double precision: the method is fold-free in exact "
               "arithmetic)" if name == "gnomonic" else "")
        reasons.append(f"{name}: {bad} fold-over(s) of {m.f.shape[0]} triangles{why}")
    if len(reasons) == 1:
        _validate.fail(func, reasons[0])
    _validate.fail(func, "no method maps the mesh without fold-overs; tried "
                         + "; ".join(reasons))


def _unit_rows(value, func, name):
    """Validated ``(N, 3)`` finite vectors normalised to unit length (zero rows stay 0)."""
    arr = _validate.as_f64(_validate.points(value, func, name))
    if arr.shape[0] == 0:
        _validate.fail(func, f"{name} is empty")
    big = np.abs(arr).max(axis=1)
    safe = np.where(big > 0, big, 1.0)
    scaled = arr / safe[:, None]
    length = np.linalg.norm(scaled, axis=1)
    return np.where((big > 0)[:, None], scaled / np.where(length > 0, length, 1.0)[:, None],
                    0.0)


def fold_overs(sphere_points, faces):
    """Number of triangles that are inverted or degenerate on the sphere (techniques §6).

    A triangle ``(a, b, c)`` (outward-oriented) of a sphere embedding is fine when the triple
    product of its normalised points ``det[s_a, s_b, s_c] = s_a . (s_b x s_c)`` is greater
    than ``DEGENERATE``; it is counted otherwise (a point of zero length counts its triangles
    as degenerate). ``sphere_points`` ``(N, 3)`` (normalised here), ``faces`` ``(F, 3)``
    indices. Returns a Python int.
    """
    func = "fold_overs"
    s = _unit_rows(sphere_points, func, "sphere_points")
    f = _mesh.faces(faces, s.shape[0], func)
    return int(np.count_nonzero(_bad(s, f)))


def area_ratios(sphere_points, faces):
    """Spherical area of each triangle relative to the mean ``4 pi / F`` (techniques §6).

    The signed area (spherical excess) of the geodesic triangle on unit vectors ``a, b, c`` is
    ``E = 2 atan2(det[a, b, c], 1 + a.b + b.c + c.a)`` (Van Oosterom and Strackee); the ratios
    ``E F / (4 pi)`` of a fold-free embedding are positive and average 1. They measure how
    evenly an embedding spreads the vertices. Returns a new ``(F,)`` float64 array.
    """
    func = "area_ratios"
    s = _unit_rows(sphere_points, func, "sphere_points")
    f = _mesh.faces(faces, s.shape[0], func)
    a, b, c = s[f[:, 0]], s[f[:, 1]], s[f[:, 2]]
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (1.0 + np.einsum("ij,ij->i", a, b) + np.einsum("ij,ij->i", b, c)
           + np.einsum("ij,ij->i", c, a))
    return 2.0 * np.arctan2(det, den) * f.shape[0] / (4.0 * math.pi)


def _rotation_onto(a, b):
    """The smallest rotation taking unit vector ``a`` onto unit vector ``b``."""
    axis = np.cross(a, b)
    sin, cos = float(np.linalg.norm(axis)), float(a @ b)
    if sin < 1e-15:
        if cos > 0:
            return np.eye(3)
        helper = np.eye(3)[int(np.argmin(np.abs(a)))]
        axis = np.cross(a, helper)
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)       # half turn about axis
    k = axis / sin
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + sin * kx + (1.0 - cos) * (kx @ kx)


def _rotate(points, omega):
    """Each point rotated by its rotation vector (axis times angle), Rodrigues' formula."""
    angle = np.linalg.norm(omega, axis=1)
    safe = np.where(angle > 0, angle, 1.0)
    k = omega / safe[:, None]
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    kp = np.einsum("ij,ij->i", k, points)[:, None]
    return _normalize(points * cos + np.cross(k, points) * sin + k * kp * (1.0 - cos))


def _rotation_vectors(cur, target):
    """Rotation vectors (about axes through the centre) taking unit ``cur`` onto ``target``
    along great circles (any perpendicular axis for antipodal points)."""
    axis = np.cross(cur, target)
    sin = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(sin, np.einsum("ij,ij->i", cur, target))
    helper = np.eye(3)[np.argmin(np.abs(cur), axis=1)]
    other = np.cross(cur, helper)
    axis = np.where((sin > 1e-15)[:, None], axis, other)
    return axis / np.linalg.norm(axis, axis=1, keepdims=True) * angle[:, None]


def _pull(s, f, idx, targets, width, steps=32, halvings=8):
    """Move the points ``idx`` of a fold-free embedding exactly onto ``targets`` by a flow.

    Every step rotates each point ``s_i`` by ``h * omega(s_i)``, ``omega`` the Gaussian radial
    basis interpolant (``exp(-|x - y|^2 / width^2)``) of the rotation vectors still needed at
    the feature points and ``h`` the fraction of the remaining way; a step that would invert
    or degenerate a triangle is halved (up to ``halvings`` times). The last step lands on the
    targets exactly. Returns ``(points, None)`` or ``(last fold-free points, why not)``.
    """
    done = 0.0
    h = 1.0 / steps
    while True:
        omega_k = _rotation_vectors(s[idx], targets)
        if float(np.abs(omega_k).max()) == 0.0:
            return s, None
        feat = s[idx]
        gram = np.exp(-np.sum((feat[:, None] - feat[None]) ** 2, axis=2) / width ** 2)
        try:
            lam = np.linalg.solve(gram + 1e-12 * np.eye(len(idx)), omega_k)
        except np.linalg.LinAlgError:
            return s, "the features are too close together"
        field = np.exp(-np.sum((s[:, None] - feat[None]) ** 2, axis=2) / width ** 2) @ lam
        frac = min(1.0, h / max(1e-300, 1.0 - done))
        for _ in range(halvings + 1):
            new = _rotate(s, frac * field)
            if frac >= 1.0:
                new[idx] = targets
            bad = int(np.count_nonzero(_bad(new, f)))
            if not bad:
                break
            frac *= 0.5
        else:
            return s, f"{bad} fold-over(s) at the smallest step"
        done += frac * (1.0 - done)
        s = new
        if frac >= 1.0:
            return s, None


def align_features(sphere_a, sphere_b, pairs, faces_a=None):
    """Rotate embedding A so that paired feature vertices best meet B's (techniques §6).

    ``pairs`` ``(K, 2)`` integer rows ``(vertex of A, vertex of B)``. The rotation ``R``
    (proper: ``det R = +1``) minimising ``sum_k |R a_k - b_k|^2`` is Kabsch's: with
    ``H = sum_k a_k b_k^T = U S V^T``, ``R = V diag(1, 1, d) U^T``, ``d = sign det(V U^T)``;
    with one pair it is the smallest rotation taking ``a_1`` onto ``b_1``. A rotation keeps
    every triangle's orientation, so the result has the fold-overs of ``sphere_a`` (none for
    an embedding from :func:`sphere_map`). Both embeddings are normalised to unit vectors.

    With ``faces_a`` (A's outward faces; ``sphere_a`` must be fold-free for them) the paired
    vertices are then pulled exactly onto their partners (Alexa's merging of polyhedral
    shapes with scattered features) by a flow that never creates a fold-over: small steps,
    each rotating every point by a fraction of the Gaussian radial basis interpolant of the
    rotation vectors the features still need, a step that would invert or degenerate a
    triangle being halved. ValueError when a vertex of A is paired twice, two are paired with
    one point, or the flow cannot go on without fold-overs.
    Returns the new ``(N, 3)`` float64 unit vectors of A.
    """
    func = "align_features"
    a = _unit_rows(sphere_a, func, "sphere_a")
    b = _unit_rows(sphere_b, func, "sphere_b")
    arr = _validate.as_array(pairs, func, "pairs")
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        _validate.fail(func, f"pairs must have shape (K, 2) with K >= 1, got {arr.shape}")
    if arr.dtype.kind not in "iu":
        _validate.fail(func, f"pairs must be an integer array, got dtype {arr.dtype}")
    if arr.dtype.kind == "u" and arr.max() > np.iinfo(np.int64).max:
        _validate.fail(func, "pairs contains an index too large for int64")
    arr = arr.astype(np.int64)
    for col, pts, name in ((0, a, "A"), (1, b, "B")):
        lo, hi = int(arr[:, col].min()), int(arr[:, col].max())
        if lo < 0 or hi >= pts.shape[0]:
            _validate.fail(func, f"pairs column {col} must hold vertex indices of {name} in "
                                 f"[0, {pts.shape[0]}), got min {lo}, max {hi}")
    pa, pb = a[arr[:, 0]], b[arr[:, 1]]
    if not ((np.abs(pa).max(axis=1) > 0).all() and (np.abs(pb).max(axis=1) > 0).all()):
        _validate.fail(func, "a paired vertex has a zero vector (not on the sphere)")
    if arr.shape[0] == 1:
        rot = _rotation_onto(pa[0], pb[0])
    else:
        u, _, vt = np.linalg.svd(pa.T @ pb)
        d = 1.0 if np.linalg.det(vt.T @ u.T) > 0 else -1.0
        rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    out = a @ rot.T
    if faces_a is None:
        return out
    f = _mesh.faces(faces_a, a.shape[0], func, "faces_a")
    bad = int(np.count_nonzero(_bad(out, f)))
    if bad:
        _validate.fail(func, f"sphere_a has {bad} fold-over(s) for faces_a; pulling the "
                             f"features needs a fold-free embedding")
    rows = np.unique(arr, axis=0)
    idx, first = np.unique(rows[:, 0], return_index=True)
    if idx.size < rows.shape[0]:
        _validate.fail(func, "a vertex of A is paired with two different vertices of B")
    targets = b[rows[first, 1]]
    close = np.linalg.norm(targets[:, None] - targets[None], axis=2)
    np.fill_diagonal(close, np.inf)
    if idx.size > 1 and float(close.min()) < 1e-9:
        _validate.fail(func, "two vertices of A are paired with one point of B (they would "
                             "meet)")
    width = 1.0 if idx.size == 1 else float(np.clip(np.median(close.min(axis=1)), 0.3, 1.0))
    with np.errstate(all="ignore"):
        pulled, why = _pull(out, f, idx, targets, width)
    if why is not None:
        _validate.fail(func, f"cannot pull the features onto their partners without "
                             f"fold-overs ({why})")
    return pulled
