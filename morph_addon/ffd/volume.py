# SPDX-License-Identifier: GPL-3.0-or-later
"""Local coordinates, the lattice and the Bernstein volume (techniques §5).

``s = (T x U).(P - P0) / ((T x U).S)`` (likewise t, u), the lattice
``P_ijk = P0 + (i/l) S + (j/m) T + (k/n) U``, the Bernstein basis
``B_i^n(t) = C(n,i) t^i (1-t)^(n-i)`` and the map
``X(s,t,u) = sum_i B_i^l(s) sum_j B_j^m(t) sum_k B_k^n(u) P_ijk`` with its parameter-space
derivative.
"""

import numpy as np

from .. import _validate
from ._checks import (_CHUNK, _control_points, _degree, _finite_result, _frame, _stu)


def _face_normals(s, t, u):
    """``((T x U, S), (U x S, T), (S x T, U))``: each local coordinate's normal and edge."""
    return ((np.cross(t, u), s), (np.cross(u, s), t), (np.cross(s, t), u))


def _local_rows(p, o, normals, func):
    """Local coordinates of points ``p`` ``(c, 3)`` as three rows ``(3, c)`` float64, the
    seed formulas (element-wise dot products, no BLAS: the same digits whatever the block
    of points) on contiguous rows, the points transposed once. ``normals``:
    :func:`_face_normals` of the box."""
    d = np.array(p.T, dtype=np.float64, order="C")       # a copy to work in
    d -= o[:, None]
    out = np.empty(d.shape, dtype=np.float64)
    tmp = np.empty(d.shape[1], dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        for a, (n, e) in enumerate(normals):
            row = out[a]
            np.multiply(d[0], n[0], out=row)
            np.multiply(d[1], n[1], out=tmp)
            row += tmp
            np.multiply(d[2], n[2], out=tmp)
            row += tmp
            row /= np.dot(n, e)
    _finite_result(out, func, "local coordinates")
    return out


def _local(p, o, s, t, u, func):
    """Local coordinates ``(N, 3)`` float64 of validated float64 points, seed formulas
    verbatim (:func:`_local_rows`, transposed)."""
    return np.ascontiguousarray(_local_rows(p, o, _face_normals(s, t, u), func).T)


_BERNSTEIN_STEP = 16384   # columns per step: the two (n+1, step) float64 rows stay in L2


def _bernstein_rows(n, x, out, tiny, which=None):
    """``out[i] = B_i^n(x) = C(n, i) x^i (1 - x)^(n - i)`` for ``i = 0..n`` (``x`` one row
    of parameters, ``out`` ``(n + 1, c)`` of the table's dtype). For ``x`` in [0, 1] these
    are products of non-negative numbers: relative error O(n eps). ``tiny``: entries below
    it (once rounded to the table's type) stored as 0 (None: none); every
    ``B_i^n(x) >= m^n`` with ``m = min(x, 1 - x)``, so the zeroing is skipped when no
    parameter is within ``(2 tiny)^(1/n)`` of 0 or 1 (entries of at least ``2 tiny`` stay
    at least ``tiny`` once rounded).
    ``which``: only the rows of these indices (distinct), into ``out`` ``(len(which), c)``:
    each row is computed on its own (the same values, bit for bit, as in the full table),
    from the powers ``x^i`` and ``(1 - x)^i`` by repeated products, made once per step."""
    c = x.shape[0]
    if c == 0:
        return
    if n == 0:
        out[0] = 1.0
        return
    which = list(range(n + 1)) if which is None else [int(i) for i in which]
    top_up, top_down = max(which), n - min(which)          # highest powers needed
    step = min(c, _BERNSTEIN_STEP)
    up_buf = np.empty((max(top_up, 1) + 1, step), dtype=np.float64)      # x^i, i >= 2
    down_buf = np.empty((max(top_down, 1) + 1, step), dtype=np.float64)  # (1 - x)^i, i >= 1
    row_buf = np.empty(step, dtype=np.float64)
    binoms = [1.0] * (n + 1)
    for i in range(n):
        binoms[i + 1] = binoms[i] * (n - i) / (i + 1)
    edge = None if tiny is None else (2.0 * tiny) ** (1.0 / n)
    for lo in range(0, c, step):
        hi = min(c, lo + step)
        xs = x[lo:hi]
        up, down = up_buf[:, :hi - lo], down_buf[:, :hi - lo]
        np.subtract(1.0, xs, out=down[1])
        for i in range(2, max(top_up, top_down) + 1):
            if i <= top_up:
                np.multiply(up[i - 1] if i > 2 else xs, xs, out=up[i])
            if i <= top_down:
                np.multiply(down[i - 1], down[1], out=down[i])
        zero = edge is not None and (xs.min() < edge or xs.max() > 1.0 - edge)
        for q, i in enumerate(which):
            x_i = xs if i == 1 else up[i]           # x^i (i >= 1)
            target = out[q, lo:hi]
            # the last product (or the copy) writes the table row, rounded to its type once
            if i == 0:
                np.copyto(target, down[n], casting="same_kind")     # 1 * (1 - x)^n
            elif i == n:
                np.copyto(target, x_i, casting="same_kind")         # x^n * 1
            else:                                   # C(n, i) >= 2 here
                row = row_buf[:hi - lo]
                np.multiply(x_i, down[n - i], out=row)
                np.multiply(row, binoms[i], out=target, casting="same_kind")
            if zero:
                target[target < tiny] = 0.0


def _bernstein(n, t):
    """``B_i^n(t)`` for ``i = 0..n`` (n >= 0), shape ``t.shape + (n+1,)``, float64:
    :func:`_bernstein_rows` on the flattened parameters (rows per degree index, contiguous
    over the points), the result its transposed view."""
    t = np.asarray(t, dtype=np.float64)
    out = np.empty((n + 1, t.size), dtype=np.float64)
    _bernstein_rows(n, t.reshape(-1), out, None)
    return np.moveaxis(out.reshape((n + 1,) + t.shape), 0, -1)


def _contract(bs, bt, bu, cp):
    """``sum_i bs_i sum_j bt_j sum_k bu_k cp_ijk`` per row; tables ``(N, deg+1)``, float64 out.

    Staged: ``u`` is contracted with one BLAS matrix product per block of vertices, then the
    ``(s, t)`` weights with a batched product; blocks of ``_CHUNK`` vertices bound the
    temporary memory to about ``_CHUNK * (l+1)(m+1) * 32`` bytes.
    """
    n_pts = bs.shape[0]
    l1, m1, n1 = cp.shape[:3]
    out = np.empty((n_pts, 3), dtype=np.float64)
    pu = np.ascontiguousarray(cp.transpose(2, 0, 1, 3).reshape(n1, l1 * m1 * 3))
    for a in range(0, n_pts, _CHUNK):
        b = min(n_pts, a + _CHUNK)
        y = (bu[a:b] @ pu).reshape(b - a, l1 * m1, 3)
        w = (bs[a:b, :, None].astype(np.float64) * bt[a:b, None, :]).reshape(b - a, 1, l1 * m1)
        np.matmul(w, y, out=out[a:b, None, :])
    return out


def _tables(stu, degrees):
    return tuple(_bernstein(degrees[a], stu[:, a]) for a in range(3))


def _evaluate(stu, cp):
    """Bezier volume at validated float64 ``stu`` for control points of any degrees >= 0."""
    degrees = tuple(d - 1 for d in cp.shape[:3])
    return _contract(*_tables(stu, degrees), cp)


def _derivative(stu, cp, axis):
    """Parameter-space partial derivative: degree times the differenced control net."""
    deg = cp.shape[axis] - 1
    return _evaluate(stu, deg * np.diff(cp, axis=axis))


def _rest(o, s, t, u, degrees):
    l, m, n = degrees
    i = (np.arange(l + 1) / l)[:, None, None, None]
    j = (np.arange(m + 1) / m)[None, :, None, None]
    k = (np.arange(n + 1) / n)[None, None, :, None]
    return o + i * s + j * t + k * u


def local_coords(points, origin, S, T, U):
    """Local coordinates ``(s, t, u)`` in a parallelepiped (techniques §5).

    The box has origin ``P0 = origin`` and edge vectors ``S, T, U`` (any three linearly
    independent vectors, not necessarily orthogonal)::

        s = (T x U) . (P - P0) / ((T x U) . S)
        t = (U x S) . (P - P0) / ((U x S) . T)
        u = (S x T) . (P - P0) / ((S x T) . U)

    so that ``P = P0 + s S + t T + u U``; the box is ``0 <= s, t, u <= 1``.

    ``points``: ``(N, 3)``; returns a new ``(N, 3)`` float64 array. Raises ValueError when
    S, T, U are (nearly) coplanar, ``|det[S,T,U]| <= 1e-9 |S||T||U|``, when one is zero, or
    for non-finite values and wrong shapes.
    """
    func = "local_coords"
    p = _validate.as_f64(_validate.points(points, func, "points"))
    o, s, t, u = _frame(origin, S, T, U, func)
    return _local(p, o, s, t, u, func)


def lattice_points(origin, S, T, U, l, m, n):
    """The undeformed lattice ``P_ijk = P0 + (i/l) S + (j/m) T + (k/n) U`` (techniques §5).

    Returns a new float64 array of shape ``(l+1, m+1, n+1, 3)``; ``l, m, n`` are the degrees
    (numbers of divisions of S, T, U), integers in ``1..MAX_DEGREE``. Raises ValueError for a
    degenerate box (see :func:`local_coords`) or degrees out of range.
    """
    func = "lattice_points"
    o, s, t, u = _frame(origin, S, T, U, func)
    degrees = (_degree(l, func, "l"), _degree(m, func, "m"), _degree(n, func, "n"))
    return _rest(o, s, t, u, degrees)


def bernstein(degree, t):
    """Bernstein basis ``B_i^n(t) = C(n,i) t^i (1-t)^(n-i)``, ``i = 0..n`` (techniques §5).

    ``degree`` (``n``) is an integer in ``1..MAX_DEGREE``; ``t`` a finite scalar or array.
    Returns a new float64 array of shape ``t.shape + (n+1,)`` (``(N, n+1)`` for a 1-D ``t``).
    Evaluated as the products ``C(n,i) t^i (1-t)^(n-i)`` (powers by repeated products),
    numerically stable on ``[0, 1]`` (products of non-negative numbers: relative error
    O(n eps); the values are >= 0 and sum to 1 to rounding); ``t`` outside ``[0, 1]`` is
    allowed and gives the value of the same polynomial. The FFD bindings make their tables
    with the same function.
    """
    func = "bernstein"
    n = _degree(degree, func, "degree")
    t = _validate.finite_array(t, func, "t")
    with np.errstate(over="ignore", invalid="ignore"):
        out = _bernstein(n, t)
    return _finite_result(out, func, "Bernstein values")


def deform(stu, control_points):
    """The FFD map (techniques §5).

    ``X(s,t,u) = sum_i B_i^l(s) sum_j B_j^m(t) sum_k B_k^n(u) P_ijk``.

    ``stu``: ``(N, 3)`` local coordinates (e.g. from :func:`local_coords`), evaluated as given:
    there is no inside/outside logic here (outside ``[0, 1]`` the polynomial is
    extrapolated; see :class:`FFD` and :func:`apply` for the documented outside behaviour).
    ``control_points``: ``(l+1, m+1, n+1, 3)``, each degree in ``1..MAX_DEGREE``.
    Returns a new ``(N, 3)`` float64 array. The sums are contracted in stages (``u``, then
    ``t`` and ``s``), vectorised over the points.
    """
    func = "deform"
    stu = _stu(stu, func)
    cp = _control_points(control_points, func)
    with np.errstate(over="ignore", invalid="ignore"):
        out = _evaluate(stu, cp)
    return _finite_result(out, func, "deformed points")


def derivative(stu, control_points, axis):
    """Partial derivative of the FFD map in parameter space (techniques §5).

    ``dX/ds`` (``axis=0``), ``dX/dt`` (1) or ``dX/du`` (2).

    Analytic, in parameter space: for axis 0
    ``dX/ds = l sum_i B_i^(l-1)(s) sum_j B_j^m(t) sum_k B_k^n(u) (P_(i+1)jk - P_ijk)``,
    i.e. the Bezier volume of the differenced control net (one degree less along ``axis``)
    times the degree; likewise for the other axes. ``stu``: ``(N, 3)``; returns ``(N, 3)``
    float64. Divide by the box edge length along ``axis`` for a derivative per world unit
    (for an undeformed lattice ``dX/ds = S``).
    """
    func = "derivative"
    stu = _stu(stu, func)
    cp = _control_points(control_points, func)
    ax = _validate.axis_index(axis, func)
    with np.errstate(over="ignore", invalid="ignore"):
        out = _derivative(stu, cp, ax)
    return _finite_result(out, func, "derivatives")
