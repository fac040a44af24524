# SPDX-License-Identifier: GPL-3.0-or-later
"""The cached FFD binding for animation, its outside rule and memory (techniques §5).

Points are bound once to a lattice (local coordinates and per-axis Bernstein tables); every
frame the Bernstein volume ``X(s,t,u) = sum_i B_i^l(s) sum_j B_j^m(t) sum_k B_k^n(u) P_ijk``
is evaluated as the bound point plus the volume of the control points' displacement from the
undeformed lattice, ``X = p + sum B (P - P_rest)`` (equal because the Bernstein volume of the
undeformed lattice is the identity, ``sum B P_rest = P0 + s S + t T + u U = p``).
"""

import numpy as np

from .. import _validate, parallel
from . import _kernel
from ._checks import (INSIDE_TOLERANCE, OUTSIDE_MODES, _control_points, _degrees,
                      _finite_result, _float_dtype, _frame, _frozen, _indices)
from .volume import _bernstein_rows, _face_normals, _local, _local_rows, _rest

# Points per block while binding (bounds the temporary memory of a bind).
_BIND_BLOCK = 16384
# Points per thread below which a bind runs in the calling thread only.
_PARALLEL_BIND = 65536
# Threads of a streamed FFD (``apply``, ``SlidingFFD``); None: one for a sparse sum (few
# displaced control points: each block is many short numpy calls, and a second thread
# contends for the interpreter more than it gains), the default count for the factored sum
# over every point. bench/ffd_core.py --stream compares thread counts through this setting.
STREAM_THREADS = None
# Points per block of a streamed FFD, whatever the thread count (the same blocks, so the same
# products and rounding, on one thread or several). Measured in Blender, a taper animated
# before a 4x4x4 FFD with every point moved (the FFD streamed), ms per frame at 262k / 1M:
# blocks of 65536 points on two threads 23.9 / 87.1, of 16384 on two 27.6 / 106.1, of 16384
# on one 24.9 / 90.4, of 65536 on one 24.3 / 91.5: each thread's numpy calls four times
# longer, the two threads wait less for each other to hand over the interpreter. The block's
# temporaries are about 0.2 KB a point (local coordinates, tables, products).
_STREAM_BLOCK = 65536

# Table entries below these (by table item size) are stored as 0: their weight is far below
# the tables' rounding, and products of such values would be subnormal numbers, which
# processors multiply on a slow path (degree-16 tables near the box faces are full of them).
_TINY = {4: 1e-10, 8: 1e-60}
# Bytes per point a binding may hold to keep the outer products of the matrix product's two
# axes (``_kernel.Paired``: every frame's first step done once) instead of their two tables;
# the performance issue's bound for a 4x4x4 binding (float32 tables and points: 93 bytes a
# point, where the per-axis tables take 61). Above it the binding keeps the per-axis tables.
PAIRED_BYTES_LIMIT = 100


def _smooth_weight(d, falloff):
    """``w = (1 - x)^2 (1 + 2x)``, ``x = d / falloff`` (C1 smoothstep from 1 to 0), 0 past 1."""
    x = np.clip(d / falloff, 0.0, 1.0)
    return (1.0 - x) ** 2 * (1.0 + 2.0 * x)


def _bind_scratch_bytes(degrees):
    """Upper bound of the temporary bytes of one bind block: float64 copies of the points,
    their local coordinates and the expression temporaries (9 triples), masks, and the
    Bernstein rows of one axis with their two temporaries."""
    per_point = 8 * (3 * 9 + 3 * (max(degrees) + 1)) + 16
    if _paired_fits(degrees, 4, 4, rows=False):     # (at the smallest item sizes)
        per_point += 8 * sum(sorted(d + 1 for d in degrees)[1:])  # a Paired block's two tables
    threads = max(parallel.MAX_THREADS, parallel.thread_count())
    return _BIND_BLOCK * per_point * threads                   # a block per thread


def _paired_fits(degrees, item, p_item, rows):
    """Whether a binding keeps :class:`_kernel.Paired` tables: its bytes per point with them
    (points, inside mask, outer products and third table; with ``rows`` the row indices and
    falloff weights, at most 16 more) stay within :data:`PAIRED_BYTES_LIMIT`."""
    per_point = 3 * p_item + 1 + _kernel.paired_bytes(degrees, item) + (16 if rows else 0)
    return per_point <= PAIRED_BYTES_LIMIT


def binding_bytes(n_vertices, degrees, dtype=np.float32, points_dtype=np.float64):
    """Upper bound of the bytes an :class:`FFD` binding allocates (techniques §5).

    For ``n_vertices`` points of dtype ``points_dtype`` bound to a lattice of ``degrees``
    ``(l, m, n)`` with tables of ``dtype`` (the :class:`FFD` argument): the most the binding
    holds at once while it is made, ``n_vertices * (3 p + 1 + max((l+m+n+3) d + 32, P + 16))``
    bytes with ``p``, ``d`` the two item sizes: its copy of the points, the inside mask, and
    either the per-axis Bernstein tables with, when only some points are evaluated or a
    falloff applies, their row indices and weights (the pieces of each and the joined arrays,
    8 bytes a point each), or, where they fit in :data:`PAIRED_BYTES_LIMIT` bytes a point,
    the ``P`` bytes of the outer products of two axes' tables and the third (e.g. a 4x4x4
    lattice; made before the first pass knows whether every point is inside) with the row
    and weight pieces; plus the bounded temporaries of binding (blocks of points: about 11
    MB per thread, at most four threads, whatever ``n_vertices``). What the binding keeps
    (its :attr:`FFD.nbytes`) is at most that.
    Computed without allocating anything, so a caller can refuse a binding above a memory
    budget before making it. The per-frame :meth:`FFD.deform` allocates its ``(N, 3)``
    float64 result (24 bytes per point) and about 1 MB of blocks per thread besides.
    Raises ValueError for a negative count, degrees out of ``1..MAX_DEGREE`` or a dtype other
    than float32/float64.
    """
    func = "binding_bytes"
    n = _validate.count(n_vertices, func, "n_vertices")
    degrees = _degrees(degrees, func)
    item = _float_dtype(dtype, func).itemsize
    p_item = _float_dtype(points_dtype, func).itemsize
    tables = sum(d + 1 for d in degrees) * item + 32
    if _paired_fits(degrees, item, p_item, rows=False):
        tables = max(tables, _kernel.paired_bytes(degrees, item) + 16)
    per_point = 3 * p_item + 1 + tables
    rest = 8 * 3 * np.prod([d + 1 for d in degrees]) + 4 * 8 * 3
    scratch = _bind_scratch_bytes(degrees) if n else 0
    return int(n * per_point + rest + scratch)


def apply(points, origin, S, T, U, control_points, outside="KEEP", falloff=0.0,
          dtype=np.float64, out_dtype=np.float64, with_inside=False):
    """One-shot FFD of world points, with the outside rule of :class:`FFD` (techniques §5).

    ``local_coords`` then ``X(s,t,u)`` for points inside the box; points outside follow
    ``outside`` exactly as documented in :class:`FFD` (``"KEEP"``: unchanged; ``"FALLOFF"``:
    ``p + w D``). The degrees are those of ``control_points``. Equal to
    ``FFD(points, origin, S, T, U, degrees, outside, falloff, dtype).deform(control_points,
    out_dtype)``, without keeping a cache: block by block, the local coordinates, the
    Bernstein tables (products in ``dtype``) and the sum are made at once, so only
    block-sized temporaries are allocated (for points that change every frame). Returns a
    new ``(N, 3)`` array of ``out_dtype``; with ``with_inside`` the pair ``(points, number of
    points inside the box)``.
    """
    func = "apply"
    cp = _control_points(control_points, func)
    degrees = tuple(d - 1 for d in cp.shape[:3])
    pts = _validate.points(points, func, "points")
    o, s, t, u = _frame(origin, S, T, U, func)
    outside = _validate.choice(outside, OUTSIDE_MODES, func, "outside")
    falloff = _validate.finite_scalar(falloff, func, "falloff", minimum=0.0)
    dtype = _float_dtype(dtype, func)
    out_dtype = _float_dtype(out_dtype, func)
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            out, inside = _stream(pts, o, s, t, u, cp, degrees, outside, falloff, dtype,
                                  out_dtype, func)
    except MemoryError:
        raise MemoryError(f"{func}: not enough memory to deform {pts.shape[0]} points "
                          f"(needs about {pts.shape[0] * 3 * out_dtype.itemsize / 2**20:.0f} "
                          f"MB for the result)") from None
    out = _finite_result(out, func, "deformed points")
    return (out, inside) if with_inside else out


class FFD:
    """A cached FFD binding of fixed points to a lattice, for animation (techniques §5).

    ``FFD(points, origin, S, T, U, degrees, outside="KEEP", falloff=0.0, dtype=np.float32)``
    computes the local coordinates ``(s, t, u)`` of the ``(N, 3)`` ``points`` once (seed
    formulas, see :func:`local_coords`) and caches per-axis Bernstein tables ``B_i^l(s)``,
    ``B_j^m(t)``, ``B_k^n(u)`` (``(N, l+1)``, ``(N, m+1)``, ``(N, n+1)`` in ``dtype``), not
    the full ``N x (l+1)(m+1)(n+1)`` weight matrix (see :meth:`weights_matrix`): the binding
    grows with the degree sum, ``(l+m+n+3)`` table entries per point (see
    :func:`binding_bytes`). Where the outer products of the two largest axes' tables and the
    third axis' table fit in :data:`PAIRED_BYTES_LIMIT` bytes a point with the rest (a 4x4x4
    lattice of float32 points: 93 bytes), it keeps those instead (``_kernel.Paired``), the
    first step of every frame's sum done once. Then every frame :meth:`deform` maps the points through
    ``X(s,t,u) = sum_i B_i^l(s) sum_j B_j^m(t) sum_k B_k^n(u) P_ijk`` for new control points,
    evaluated as ``X = p + sum_ijk B_i^l(s) B_j^m(t) B_k^n(u) (P_ijk - P_rest_ijk)`` (the
    bound point plus the volume of the control points' displacement from the undeformed
    lattice :attr:`rest_control_points`; the two are equal, the Bernstein volume of the
    undeformed lattice being the identity). ``degrees = (l, m, n)``, each in
    ``1..MAX_DEGREE``.

    Accuracy: an undeformed lattice (control points equal to :attr:`rest_control_points`)
    returns every point exactly (bitwise, as float64), at any distance from the origin and any
    degree. For deformed lattices the rounding is relative to the DISPLACEMENT, not to the
    coordinates (table entries below ``1e-10``, float32, or ``1e-60``, float64, are stored
    as 0; their weight is far below the rounding): with ``dtype=float32`` (default; the
    products run in float32) the error is
    at most about ``2e-7 * max |P - P_rest|`` (measured up to ``1.3e-7`` of it at degrees 1
    to 16, ``1.1e-7`` at degree 12), so within ``1e-7`` of the coordinates' magnitude for any
    displacement up to half of it (tests/core/test_ffd_accuracy.py); with
    ``dtype=float64`` about ``1e-15`` of the displacement.

    Inside means ``-INSIDE_TOLERANCE <= s, t, u <= 1 + INSIDE_TOLERANCE`` (``[0, 1]``
    inclusive, widened by 1e-9 for points exactly on the box); inside points always get the
    full Bernstein map at their own ``(s, t, u)``. Points outside:

    * ``outside="KEEP"`` (default): unchanged (``p' = p``). Simple and exact, but not
      continuous at the box surface if the outer layer of control points is moved.
    * ``outside="FALLOFF"`` with ``falloff > 0`` (a distance in the units of the points, like
      Maya's lattice "falloff distance"): ``p' = p + w D`` with
      ``D = X(stu_c) - P(stu_c)`` the lattice's displacement at the clamped parameter
      ``stu_c = clip(stu, 0, 1)`` (the nearest point of the box in parameter space, whose
      undeformed position is ``P(stu_c) = P0 + s_c S + t_c T + u_c U``), and
      ``w = (1 - x)^2 (1 + 2x)``, ``x = min(d / falloff, 1)`` (a C1 smoothstep from 1 at the
      box surface to 0 at ``d = falloff``), ``d = |P(stu) - P(stu_c)|`` the world distance
      ``|(s - s_c) S + (t - t_c) T + (u - u_c) U|``. Continuous across the box surface, and
      the identity for an undeformed lattice. ``falloff = 0`` behaves as ``"KEEP"``.

    Attributes (read-only arrays): ``stu`` (N, 3) float64 (recomputed from the kept points on
    each access), ``inside`` (N,) bool, ``degrees``, ``rest_control_points`` (the undeformed
    :func:`lattice_points`), ``origin``, ``S``, ``T``, ``U``, ``outside``, ``falloff``,
    ``dtype``, ``n_points`` and ``nbytes`` (bytes held by the cache). Raises ValueError for
    bad points, a degenerate box, degrees out of range, an unknown ``outside``, a negative or
    non-finite ``falloff`` or a dtype other than float32/float64, and MemoryError (with the
    size needed; nothing is kept) when numpy cannot allocate the binding.
    """

    def __init__(self, points, origin, S, T, U, degrees, outside="KEEP", falloff=0.0,
                 dtype=np.float32):
        self._setup(points, origin, S, T, U, degrees, outside, falloff, dtype, "FFD")

    @classmethod
    def _build(cls, points, origin, S, T, U, degrees, outside, falloff, dtype, func):
        obj = cls.__new__(cls)
        obj._setup(points, origin, S, T, U, degrees, outside, falloff, dtype, func)
        return obj

    def _setup(self, points, origin, S, T, U, degrees, outside, falloff, dtype, func):
        p = _validate.points(points, func, "points")
        o, s, t, u = _frame(origin, S, T, U, func)
        degrees = _degrees(degrees, func)
        outside = _validate.choice(outside, OUTSIDE_MODES, func, "outside")
        falloff = _validate.finite_scalar(falloff, func, "falloff", minimum=0.0)
        dtype = _float_dtype(dtype, func)
        try:
            state = _bind(p, o, s, t, u, degrees, outside, falloff, dtype, func)
        except MemoryError:
            need = binding_bytes(p.shape[0], degrees, dtype, p.dtype)
            raise MemoryError(
                f"{func}: not enough memory to bind {p.shape[0]} points to a "
                f"{degrees[0] + 1}x{degrees[1] + 1}x{degrees[2] + 1} lattice "
                f"(needs about {need / 2**20:.0f} MB)") from None
        # Everything is computed before anything is stored: a failed bind leaves no state.
        self._degrees, self._outside, self._falloff, self._dtype = degrees, outside, falloff, dtype
        self._origin, self._S, self._T, self._U = (_frozen(v.copy()) for v in (o, s, t, u))
        for name, value in state.items():
            setattr(self, name, value)

    # ---------------------------------------------------------------------- attributes
    @property
    def stu(self):
        """Local coordinates (N, 3) float64, read-only (techniques §5 formulas)."""
        return _frozen(_local(_validate.as_f64(self._p), self._origin, self._S, self._T,
                              self._U, "FFD.stu"))

    @property
    def inside(self):
        """(N,) bool: ``-1e-9 <= s, t, u <= 1 + 1e-9`` (techniques §5), read-only."""
        return self._inside

    @property
    def degrees(self):
        """``(l, m, n)`` (techniques §5)."""
        return self._degrees

    @property
    def rest_control_points(self):
        """Undeformed lattice ``P0 + (i/l) S + (j/m) T + (k/n) U`` (techniques §5)."""
        return self._rest.copy()

    origin = property(lambda self: self._origin, doc="Box origin P0 (techniques §5).")
    S = property(lambda self: self._S, doc="Edge vector S (techniques §5).")
    T = property(lambda self: self._T, doc="Edge vector T (techniques §5).")
    U = property(lambda self: self._U, doc="Edge vector U (techniques §5).")
    outside = property(lambda self: self._outside, doc="Outside rule (techniques §5).")
    falloff = property(lambda self: self._falloff, doc="Falloff distance (techniques §5).")
    dtype = property(lambda self: self._dtype,
                     doc="dtype of the cached tables (techniques §5).")
    n_points = property(lambda self: self._n, doc="Number of bound points (techniques §5).")

    @property
    def nbytes(self):
        """Bytes held by the cache (points, tables, masks; techniques §5), per point about
        ``3 p + 1 + (l+m+n+3) d`` for point and table item sizes ``p``, ``d`` (or, with the
        outer products of two axes kept, ``3 p + 1 + (|a||b| + |f|) d``)."""
        arrays = [self._p, self._inside, self._rows, self._weight, *_table_arrays(self._tables)]
        if self._n == 0:
            return 0
        return int(sum(a.nbytes for a in arrays if a is not None))

    def __repr__(self):
        return (f"FFD(n_points={self._n}, degrees={self._degrees}, outside={self._outside!r}, "
                f"falloff={self._falloff!r}, dtype={self._dtype.name})")

    # ---------------------------------------------------------------------- deformation
    def deform(self, control_points, out_dtype=np.float64):
        """Deformed points for new control points (techniques §5), a new (N, 3) array of
        ``out_dtype`` (float64 by default; float32 adds the displacement in float32, the
        type the tables of a float32 binding are multiplied in, for a frame that stays in
        float32: the rounding is then also that of float32 coordinates, and an undeformed
        lattice still returns the bound points exactly, as float32).

        ``X(s,t,u) = sum_i B_i^l(s) sum_j B_j^m(t) sum_k B_k^n(u) P_ijk`` from the cached
        tables for inside points, as ``p + sum B (P - P_rest)``; outside points follow the
        ``outside`` rule (see the class). ``control_points`` must have shape
        ``(l+1, m+1, n+1, 3)``.
        """
        cp = _control_points(control_points, "FFD.deform", degrees=self._degrees)
        out_dtype = _float_dtype(out_dtype, "FFD.deform")
        with np.errstate(over="ignore", invalid="ignore"):   # e.g. float32 tables: checked
            out, bound = self._deform(cp, out_dtype=out_dtype, with_bound=True)
        # (the sum runs in the tables' type, the result is of out_dtype: the smaller limit)
        if bound < float(min(np.finfo(out_dtype).max, np.finfo(self._dtype).max)) / 4:
            return out          # finite: no value can exceed the bound (see _deform)
        return _finite_result(out, "FFD.deform", "deformed points")

    def _deform(self, cp, threads=None, out_dtype=np.float64, with_bound=False):
        """The deformed points; ``with_bound``: ``(points, bound)`` with ``bound`` a bound
        on their magnitude, ``max |p| + 2 max |P - P_rest|`` (each point moves by
        ``w sum B D``, ``0 <= w <= 1``, Bernstein weights of sum 1: at most ``max |D|``, the
        factor 2 covering the rounding; the bound is infinite if ``D`` overflowed)."""
        n_eval = _columns(self._tables)
        delta = cp - self._rest
        disp = _kernel.Displacement(delta, self._dtype) if n_eval else None
        moves = disp is not None and disp.scale != 0.0
        if moves and self._rows is None:
            # every point is evaluated: the sum is added to the bound points as each column
            # is written (no copy of them first)
            out = np.empty(self._p.shape, dtype=out_dtype)
            _kernel.displace(self._tables, disp, out, None, self._weight, threads=threads,
                             base=self._p)
        else:
            out = np.array(self._p, dtype=out_dtype)
            if moves:
                _kernel.displace(self._tables, disp, out, self._rows, self._weight,
                                 threads=threads)
        if not with_bound:
            return out
        if self._reach is None:
            self._reach = float(np.abs(self._p).max()) if self._n else 0.0
        return out, self._reach + 2.0 * (disp.scale if moves else 0.0)

    def _table_rows(self, idx):
        """Table rows of the points ``idx`` (-1 where the point is kept unchanged)."""
        if self._rows is None:
            return idx.copy()
        pos = np.searchsorted(self._rows, idx)
        pos = np.minimum(pos, max(self._rows.size - 1, 0))
        hit = self._rows.size > 0
        ok = (self._rows[pos] == idx) if hit else np.zeros(idx.shape, dtype=bool)
        return np.where(ok, pos, -1)

    def _affine(self, idx):
        """``(W, c, ok)``: deformed points ``idx`` = ``W @ control_points.reshape(-1, 3) + c``;
        ``ok`` marks the points that depend on the control points."""
        l1, m1, n1 = (d + 1 for d in self._degrees)
        rows = self._table_rows(idx)
        ok = rows >= 0
        r = rows[ok]
        # The very weights deform() uses: the products of the cached tables.
        tables = self._tables
        if isinstance(tables, _kernel.Paired):
            a, b, f = tables.axes
            pair = tables.pair[:, :, r].astype(np.float64)              # (|a|, |b|, r)
            last = tables.last[:, r].astype(np.float64)                 # (|f|, r)
            # the products straight into (r, i, j, k) order (no copy of a transposed view)
            w_ok = np.empty((r.size, l1, m1, n1), dtype=np.float64)
            np.multiply(pair[:, :, None, :], last[None, None, :, :],
                        out=np.moveaxis(w_ok, (a + 1, b + 1, f + 1, 0), (0, 1, 2, 3)))
        else:
            ta, tb, tc = (t[:, r].T.astype(np.float64) for t in tables)
            w_ok = (ta[:, :, None, None] * tb[:, None, :, None] * tc[:, None, None, :])
        w_ok = w_ok.reshape(r.size, l1 * m1 * n1)
        if self._weight is not None:
            w_ok *= self._weight[r][:, None]
        w_full = np.zeros((idx.size, l1 * m1 * n1), dtype=np.float64)
        w_full[ok] = w_ok
        # deformed = p + W (P - P_rest) = W P + (p - W P_rest)
        const = np.array(self._p[idx], dtype=np.float64)
        const[ok] -= w_ok @ self._rest.reshape(-1, 3)
        return w_full, const, ok

    def weights_matrix(self, indices=None):
        """Full FFD weights ``B_i^l(s) B_j^m(t) B_k^n(u)`` per point (techniques §5), on demand.

        Returns a new float64 array ``(len(indices), (l+1)(m+1)(n+1))`` (all points when
        ``indices`` is None), columns in C order of ``(i, j, k)``, so that for inside points
        ``deform(P)[indices] == weights_matrix(indices) @ P.reshape(-1, 3)``. It is the
        derivative of the deformed points with respect to the control points: rows of points
        kept unchanged (outside, ``"KEEP"``) are zero, rows of falloff points are ``w`` times
        the weights at ``stu_c`` (their deformed position is ``p + w (X(stu_c) - P(stu_c))``).
        """
        idx = (np.arange(self._n, dtype=np.int64) if indices is None
               else _indices(indices, self._n, "FFD.weights_matrix"))
        return self._affine(idx)[0]


def sliding_bytes(n_vertices, points_dtype=np.float64):
    """Upper bound of the bytes a :class:`SlidingFFD` of ``n_vertices`` points of
    ``points_dtype`` keeps (techniques §5): its copy of the points and three float64 rows of
    the points' part of the local coordinates, ``n (3 p + 24)`` bytes, plus the bounded
    temporaries of making those rows (blocks of points). Raises ValueError for a negative
    count or a dtype other than float32/float64."""
    func = "sliding_bytes"
    n = _validate.count(n_vertices, func, "n_vertices")
    p_item = _float_dtype(points_dtype, func).itemsize
    scratch = _BIND_BLOCK * 8 * 3 * 4 * max(parallel.MAX_THREADS, parallel.thread_count())
    return int(n * (3 * p_item + 24) + (scratch if n else 0))


class SlidingFFD:
    """FFD of fixed points in a box whose edges stay while its origin moves (techniques §5).

    ``SlidingFFD(points, S, T, U, outside="KEEP", falloff=0.0, dtype=np.float32)``: the seed
    formulas ``s = (T x U).(P - P0) / ((T x U).S)`` (likewise t, u) are linear in
    ``P - P0``, so ``s = (T x U).P / ((T x U).S) - (T x U).P0 / ((T x U).S)``: the first
    part, which depends on the points alone, is computed once per point (three float64
    rows, 24 bytes a point, see :func:`sliding_bytes`) and every :meth:`deform` with a new
    origin subtracts the second, one number per axis, before the inside test, the falloff,
    the Bernstein tables (``dtype``) and the sum of :func:`apply`. For a lattice translated
    relative to the points every frame (keyframed location), where a binding would be made
    again each frame: the same result as :func:`apply` with that origin, up to the rounding
    of the local coordinates (about ``1e-16`` times the points' distance from the origin of
    their space, over the box's size, where apply's is relative to the distance from
    ``P0``). An undeformed lattice still returns every point exactly.

    Raises ValueError for non-finite or non-(N, 3) points, degenerate edges, an unknown
    ``outside``, a negative or non-finite ``falloff`` or a dtype other than
    float32/float64.
    """

    def __init__(self, points, S, T, U, outside="KEEP", falloff=0.0, dtype=np.float32):
        func = "SlidingFFD"
        p = _validate.points(points, func, "points")
        _, s, t, u = _frame(np.zeros(3), S, T, U, func)
        outside = _validate.choice(outside, OUTSIDE_MODES, func, "outside")
        falloff = _validate.finite_scalar(falloff, func, "falloff", minimum=0.0)
        dtype = _float_dtype(dtype, func)
        n = p.shape[0]
        normals = _face_normals(s, t, u)
        zero = np.zeros(3)
        try:
            pts = _frozen(np.array(p, copy=True))
            linear = np.empty((3, n), dtype=np.float64)

            def chunk(sl):
                for lo in range(sl.start, sl.stop, _BIND_BLOCK):
                    hi = min(sl.stop, lo + _BIND_BLOCK)
                    # the seed formulas with P0 = 0 (the subtraction of zero is exact)
                    linear[:, lo:hi] = _local_rows(pts[lo:hi], zero, normals, func)

            with np.errstate(over="ignore", invalid="ignore"):
                parallel.run_chunks(chunk, n, _PARALLEL_BIND)
        except MemoryError:
            raise MemoryError(f"{func}: not enough memory for {n} points (needs about "
                              f"{sliding_bytes(n, p.dtype) / 2**20:.0f} MB)") from None
        self._p, self._linear = pts, _frozen(linear)
        # (no |linear| temporary: that would be another 24 bytes a point)
        self._reach = max(float(linear.max()), -float(linear.min())) if n else 0.0
        self._edges, self._normals = (s, t, u), normals
        self._outside, self._falloff, self._dtype = outside, falloff, dtype

    n_points = property(lambda self: self._p.shape[0], doc="Number of points (techniques §5).")
    S = property(lambda self: self._edges[0], doc="Edge vector S (techniques §5).")
    T = property(lambda self: self._edges[1], doc="Edge vector T (techniques §5).")
    U = property(lambda self: self._edges[2], doc="Edge vector U (techniques §5).")
    outside = property(lambda self: self._outside, doc="Outside rule (techniques §5).")
    falloff = property(lambda self: self._falloff, doc="Falloff distance (techniques §5).")
    dtype = property(lambda self: self._dtype, doc="dtype of the tables (techniques §5).")

    @property
    def nbytes(self):
        """Bytes held (the points and the three rows; techniques §5)."""
        return int(self._p.nbytes + self._linear.nbytes)

    def __repr__(self):
        return (f"SlidingFFD(n_points={self.n_points}, outside={self._outside!r}, "
                f"falloff={self._falloff!r}, dtype={self._dtype.name})")

    def deform(self, origin, control_points, out_dtype=np.float64, with_inside=False):
        """The FFD of the points in the box at ``origin`` (edges ``S, T, U``) with
        ``control_points`` ``(l+1, m+1, n+1, 3)`` (any degrees in ``1..MAX_DEGREE``): what
        ``apply(points, origin, S, T, U, control_points, outside, falloff, dtype,
        out_dtype, with_inside)`` returns (see the class for the rounding), a new
        ``(N, 3)`` array of ``out_dtype``; with ``with_inside`` the pair ``(points, number
        of points inside the box)``."""
        func = "SlidingFFD.deform"
        cp = _control_points(control_points, func)
        degrees = tuple(d - 1 for d in cp.shape[:3])
        out_dtype = _float_dtype(out_dtype, func)
        o = _validate.vector(origin, func, "origin")
        # the origin's part by the same formulas as the points' (a point at the origin gets
        # exactly 0; refused if it overflows)
        shift = _local_rows(o[None, :], np.zeros(3), self._normals, func)[:, 0]
        s, t, u = self._edges
        # a difference of finite values overflows only near the type's limit
        check = not self._reach + float(np.abs(shift).max()) < np.finfo(np.float64).max / 4
        linear = self._linear

        def local(lo, hi):
            stu = np.subtract(linear[:, lo:hi], shift[:, None])
            return _finite_result(stu, func, "local coordinates") if check else stu

        try:
            with np.errstate(over="ignore", invalid="ignore"):
                out, inside = _stream(self._p, o, s, t, u, cp, degrees, self._outside,
                                      self._falloff, self._dtype, out_dtype, func,
                                      local=local)
        except MemoryError:
            raise MemoryError(f"{func}: not enough memory to deform {self.n_points} points "
                              f"(needs about {self.n_points * 3 * out_dtype.itemsize / 2**20:.0f}"
                              " MB for the result)") from None
        out = _finite_result(out, func, "deformed points")
        return (out, inside) if with_inside else out


def _block(pts, lo, hi, o, normals, edges, use_falloff, falloff, func):
    """One block of points ``lo:hi``: :func:`_classify` of their local coordinates."""
    return _classify(_local_rows(pts[lo:hi], o, normals, func), edges, use_falloff, falloff)


def _classify(stu, edges, use_falloff, falloff):
    """One block's local coordinates ``stu`` ``(3, c)`` float64 (the caller's own array:
    falloff points' columns are clamped in it): ``(inside, stu of the evaluated points
    (3, m), their indices in the block or None for all, their falloff weights or None)``;
    falloff points get the clamped parameter (see :class:`FFD`)."""
    tol = INSIDE_TOLERANCE
    c = stu.shape[1]
    ins = ((stu >= -tol) & (stu <= 1.0 + tol)).all(axis=0)
    if ins.all():
        return ins, stu, None, None
    sel = ins.copy()
    w = None
    if use_falloff:
        out_idx = np.flatnonzero(~ins)
        stu_o = np.take(stu, out_idx, axis=1)
        clamped = np.clip(stu_o, 0.0, 1.0)
        with np.errstate(over="ignore", invalid="ignore"):          # inf: weight 0
            dist = np.linalg.norm((stu_o - clamped).T @ edges, axis=1)
        w_out = _smooth_weight(dist, falloff)
        stu[:, out_idx] = clamped              # falloff points: the clamped parameter
        sel[out_idx[w_out > 0.0]] = True
        w = np.ones(c, dtype=np.float64)
        w[out_idx] = w_out
    idx = np.flatnonzero(sel)
    # (np.take: indexing the second axis with an index array is slower)
    return ins, np.take(stu, idx, axis=1), idx, None if w is None else w[idx]


def _stream(p, o, s, t, u, cp, degrees, outside, falloff, dtype, out_dtype, func,
            local=None):
    """``(deformed points, number inside)`` without keeping a binding: each block's local
    coordinates and tables are made and summed at once (what a binding made for one frame
    would give; for inputs that change every frame, e.g. after an animated deformer, or a
    lattice moving relative to the object). Only block-sized temporaries. ``local(lo, hi)``:
    the local coordinates ``(3, hi - lo)`` float64 of the points ``lo:hi``, a new array
    (None: the seed formulas, :func:`_local_rows`)."""
    n = p.shape[0]
    out = np.array(p, dtype=out_dtype)
    # prepared once; when few control points are displaced only the table rows their
    # indices use are made (the kernel's sparse sum)
    disp = _kernel.Displacement(cp - _rest(o, s, t, u, degrees), dtype, per_frame_tables=True)
    edges = np.stack((s, t, u))
    normals = _face_normals(s, t, u)
    if local is None:
        def local(lo, hi):
            return _local_rows(p[lo:hi], o, normals, func)
    use_falloff = outside == "FALLOFF" and falloff > 0.0
    tiny = _TINY[dtype.itemsize]
    moves = disp.scale != 0.0

    def chunk(blocks):
        inside = 0
        for b in range(blocks.start, blocks.stop):
            lo, hi = b * _STREAM_BLOCK, min(n, (b + 1) * _STREAM_BLOCK)
            ins, stu, idx, w = _classify(local(lo, hi), edges, use_falloff, falloff)
            inside += int(np.count_nonzero(ins))
            m = stu.shape[1]
            if not moves or m == 0:
                continue
            tables = []
            for ax in range(3):
                table = np.empty((len(disp.rows[ax]), m), dtype=dtype)
                _bernstein_rows(degrees[ax], stu[ax], table, tiny, disp.rows[ax])
                tables.append(table)
            _kernel.displace(tables, disp, out[lo:hi], idx, w, threads=1)
        return inside

    workers = STREAM_THREADS
    if workers is None and (not moves or disp.sparse):
        workers = 1
    # Threads take whole blocks: the blocks (and so every product and its rounding) are the
    # same whatever the thread count.
    inside = sum(parallel.run_chunks(chunk, -(-n // _STREAM_BLOCK),
                                     max(1, _PARALLEL_BIND // _STREAM_BLOCK), workers=workers))
    return out, inside


def _new_tables(degrees, n, dtype, paired):
    """Empty tables of ``n`` points: per axis (a tuple of three), or :class:`_kernel.Paired`."""
    if not paired:
        return tuple(np.empty((d + 1, n), dtype=dtype) for d in degrees)
    a, b, f = _kernel.plan(degrees)
    return _kernel.Paired(np.empty((degrees[a] + 1, degrees[b] + 1, n), dtype=dtype),
                          np.empty((degrees[f] + 1, n), dtype=dtype), degrees)


def _write_tables(degrees, stu, tables, lo, hi, tiny):
    """The Bernstein tables of the parameters ``stu`` ``(3, hi - lo)`` into columns ``lo:hi``
    of ``tables``; for :class:`_kernel.Paired`, the two axes' tables of the block and their
    outer products (the values :func:`_kernel.displace` would make from them)."""
    if not isinstance(tables, _kernel.Paired):
        for ax in range(3):
            _bernstein_rows(degrees[ax], stu[ax], tables[ax][:, lo:hi], tiny)
        return
    a, b, f = tables.axes
    dtype = tables.dtype
    ta = np.empty((degrees[a] + 1, hi - lo), dtype=dtype)
    tb = np.empty((degrees[b] + 1, hi - lo), dtype=dtype)
    _bernstein_rows(degrees[a], stu[a], ta, tiny)
    _bernstein_rows(degrees[b], stu[b], tb, tiny)
    np.multiply(ta[:, None, :], tb[None, :, :], out=tables.pair[:, :, lo:hi])
    _bernstein_rows(degrees[f], stu[f], tables.last[:, lo:hi], tiny)


def _table_arrays(tables):
    return tables.arrays if isinstance(tables, _kernel.Paired) else tables


def _columns(tables):
    return tables.columns if isinstance(tables, _kernel.Paired) else tables[0].shape[1]


def _bind(p, o, s, t, u, degrees, outside, falloff, dtype, func):
    """The arrays of a binding (a dict of attributes), computed over blocks of points split
    between threads (:func:`morph_addon.parallel.run_chunks`): local coordinates, the
    inside test, the falloff weights and the Bernstein tables. One pass when every point
    is evaluated (the tables are written where they belong); when some are not (outside
    the box, beyond the falloff), the first pass stops making tables once it sees that,
    and a second pass makes them for the evaluated points only, into tables of their size
    (never more memory than one set of tables for every point, :func:`binding_bytes`)."""
    n = p.shape[0]
    pts = _frozen(np.array(p, copy=True))
    edges = np.stack((s, t, u))
    inside = np.empty(n, dtype=bool)
    use_falloff = outside == "FALLOFF" and falloff > 0.0
    paired = _paired_fits(degrees, dtype.itemsize, pts.dtype.itemsize, rows=False)
    full = _new_tables(degrees, n, dtype, paired)
    tiny = _TINY[dtype.itemsize]
    normals = _face_normals(s, t, u)
    some_left_out = [False]         # set by any thread: tables wait for the second pass

    def chunk(sl):
        """Blocks of ``sl``: (evaluated count, row pieces, weight pieces)."""
        rows, weights = [], []
        count = 0
        for lo in range(sl.start, sl.stop, _BIND_BLOCK):
            hi = min(sl.stop, lo + _BIND_BLOCK)
            ins, stu, idx, w = _block(pts, lo, hi, o, normals, edges, use_falloff, falloff, func)
            inside[lo:hi] = ins
            if idx is None:
                rows.append((lo, hi))       # every point of the block (indices if needed)
            else:
                rows.append(idx + lo)
                some_left_out[0] = True
            if use_falloff:
                weights.append(np.ones(stu.shape[1], dtype=np.float64) if w is None else w)
            count += stu.shape[1]
            if not some_left_out[0]:
                _write_tables(degrees, stu, full, lo, hi, tiny)
        return count, rows, weights

    parts = parallel.run_chunks(chunk, n, _PARALLEL_BIND)
    n_eval = sum(part[0] for part in parts)
    weight = row_index = None
    if n_eval == n and not some_left_out[0]:
        tables = full
    else:
        full = None                         # its memory first
        row_index = np.concatenate(
            [np.arange(*r, dtype=np.int64) if isinstance(r, tuple) else r
             for part in parts for r in part[1]] or [np.empty(0, dtype=np.int64)])
        paired = _paired_fits(degrees, dtype.itemsize, pts.dtype.itemsize, rows=True)
        tables = _new_tables(degrees, n_eval, dtype, paired)

        def second(sl):
            for lo in range(sl.start, sl.stop, _BIND_BLOCK):
                hi = min(sl.stop, lo + _BIND_BLOCK)
                r = row_index[lo:hi]
                stu = _local_rows(pts[r], o, normals, func)
                beyond = ~inside[r]         # falloff points: the clamped parameter
                if beyond.any():
                    stu[:, beyond] = np.clip(stu[:, beyond], 0.0, 1.0)
                _write_tables(degrees, stu, tables, lo, hi, tiny)

        if n_eval:
            parallel.run_chunks(second, n_eval, _PARALLEL_BIND)
        if use_falloff and n_eval:
            weight = np.concatenate([w for part in parts for w in part[2]])
            if (weight == 1.0).all():
                weight = None
        if n_eval == n:
            row_index = None                # every point evaluated (some by the falloff)
    for table in _table_arrays(tables):
        _frozen(table)
    return {
        "_n": n,
        "_p": pts,
        "_inside": _frozen(inside),
        "_rows": None if row_index is None else _frozen(row_index),
        "_weight": None if weight is None else _frozen(weight),
        "_tables": tables,
        "_rest": _frozen(_rest(o, s, t, u, degrees)),
        "_reach": None,             # max |p|, found by the first deform that needs it
    }
