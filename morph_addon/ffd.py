# SPDX-License-Identifier: GPL-3.0-or-later
"""Free-form deformation, FFD (Sederberg and Parry 1986), SPEC.md section 5.

A parallelepiped with origin ``P0`` and edge vectors ``S, T, U`` (not necessarily orthogonal)
gives every point ``P`` local coordinates ``(s, t, u)``::

    s = (T x U) . (P - P0) / ((T x U) . S)
    t = (U x S) . (P - P0) / ((U x S) . T)
    u = (S x T) . (P - P0) / ((S x T) . U)          P = P0 + s S + t T + u U

The lattice of control points ``P_ijk = P0 + (i/l) S + (j/m) T + (k/n) U`` is moved by the
user and a point maps to the trivariate Bernstein (Bezier) volume::

    X(s,t,u) = sum_i B_i^l(s) sum_j B_j^m(t) sum_k B_k^n(u) P_ijk,
    B_i^n(t) = C(n,i) t^i (1-t)^(n-i)

Control points are arrays of shape ``(l+1, m+1, n+1, 3)``; the degrees are read from that
shape and each must be in ``1..MAX_DEGREE``. Flattened control points (``(l+1)(m+1)(n+1)``
rows, e.g. the columns of :meth:`FFD.weights_matrix`) are in C order of ``(i, j, k)``, i.e.
``control_points.reshape(-1, 3)``.

Besides the map itself the module offers: a cached binding for animation (:class:`FFD`),
the parameter-space derivative, continuity between adjacent blocks, hierarchical FFDs,
direct manipulation ("drag a point", Hsu, Hughes and Kaufman 1992), degree change and a damped
spring simulation of control points. Every function returns NEW float64 arrays (float32,
float64 and integer inputs are accepted) and never modifies its inputs; bad input raises
``ValueError("<function>: <problem>")``.
"""

import math
import numbers

import numpy as np

from . import _validate

__all__ = [
    "MAX_DEGREE",
    "INSIDE_TOLERANCE",
    "OUTSIDE_MODES",
    "local_coords",
    "lattice_points",
    "bernstein",
    "deform",
    "derivative",
    "apply",
    "FFD",
    "enforce_continuity",
    "continuity_jump",
    "freeze_boundary",
    "deform_hierarchy",
    "HierarchicalFFD",
    "drag_points",
    "resample",
    "simulate_springs",
]

MAX_DEGREE = 16
"""Highest supported Bernstein degree along one lattice axis (SPEC.md section 5)."""

INSIDE_TOLERANCE = 1e-9
"""A point is inside the lattice when ``-tol <= s, t, u <= 1 + tol`` (parameter units).

Points placed exactly on the box (a lattice fitted to the bounding box) get local coordinates
like ``1 + 1e-16`` through rounding; the tolerance keeps them inside.
"""

OUTSIDE_MODES = ("KEEP", "FALLOFF")

# Largest ``samples`` of continuity_jump (a samples^2 grid) and ``samples_per_degree`` of
# resample (bounds their memory on small inputs).
_MAX_SAMPLES = 1000
_MAX_SUBSTEPS = 100_000   # largest substeps per frame of simulate_springs (bounds its time)

# Vertices per block of the staged contraction (bounds the temporary memory of a deform).
_CHUNK = 4096

# |det[S, T, U]| <= _COPLANAR * |S| |T| |U| means a degenerate (flat) parallelepiped.
_COPLANAR = 1e-9

# Larger control-point coordinates are refused (the sums could overflow).
_MAX_ABS = 1e300


# ------------------------------------------------------------------------------- validation

def _degree(value, func, name):
    """A lattice degree: an integer in ``1..MAX_DEGREE``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        _validate.fail(func, f"{name} must be an integer in 1..{MAX_DEGREE}, got {value!r}")
    value = int(value)
    if not 1 <= value <= MAX_DEGREE:
        _validate.fail(func, f"{name} must be in 1..{MAX_DEGREE}, got {value}")
    return value


def _degrees(value, func, name="degrees"):
    """Three lattice degrees ``(l, m, n)``."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        _validate.fail(func, f"{name} must be a sequence of 3 integers, got {value!r}")
    try:
        items = list(value)
    except TypeError:
        _validate.fail(func, f"{name} must be a sequence of 3 integers, got {value!r}")
    if len(items) != 3:
        _validate.fail(func, f"{name} must have 3 entries (l, m, n), got {len(items)}")
    return tuple(_degree(v, func, f"{name}[{a}]") for a, v in enumerate(items))


def _frame(origin, S, T, U, func):
    """Validated float64 ``origin, S, T, U``; ValueError for a flat or degenerate box."""
    o = _validate.vector(origin, func, "origin")
    edges = [_validate.vector(v, func, name) for v, name in ((S, "S"), (T, "T"), (U, "U"))]
    norms = []
    for v, name in zip(edges, "STU"):
        with np.errstate(over="ignore", invalid="ignore"):
            norm = float(np.linalg.norm(v))
        if norm == 0.0:
            _validate.fail(func, f"edge vector {name} is zero")
        if not math.isfinite(norm):
            _validate.fail(func, f"edge vector {name} is too large (its length overflows)")
        norms.append(norm)
    s, t, u = edges
    with np.errstate(over="ignore", invalid="ignore"):
        det = float(np.dot(s, np.cross(t, u)))
    scale = norms[0] * norms[1] * norms[2]
    if not (math.isfinite(det) and math.isfinite(scale)):
        _validate.fail(func, "edge vectors S, T, U are too large (their volume overflows)")
    if not abs(det) > _COPLANAR * scale:
        _validate.fail(
            func,
            f"edge vectors S, T, U are (nearly) coplanar: |det[S,T,U]| = {abs(det):.3g} "
            f"<= {_COPLANAR:g} * |S||T||U| = {_COPLANAR * scale:.3g}",
        )
    return o, s, t, u


def _control_points(value, func, name="control_points", degrees=None):
    """Validated float64 control points ``(l+1, m+1, n+1, 3)`` with degrees in 1..MAX_DEGREE."""
    arr = _validate.as_array(value, func, name)
    if arr.dtype.kind not in "iuf":
        if arr.dtype.kind == "b":
            _validate.fail(func, f"{name} must be numeric, got a boolean array")
        _validate.fail(func, f"{name} must be real numbers, got dtype {arr.dtype}")
    if arr.ndim != 4 or arr.shape[3] != 3:
        _validate.fail(func, f"{name} must have shape (l+1, m+1, n+1, 3), got {arr.shape}")
    for axis in range(3):
        deg = arr.shape[axis] - 1
        if not 1 <= deg <= MAX_DEGREE:
            _validate.fail(
                func,
                f"{name} has degree {deg} along axis {axis} (shape {arr.shape}); "
                f"each degree must be in 1..{MAX_DEGREE}",
            )
    if degrees is not None and tuple(d - 1 for d in arr.shape[:3]) != tuple(degrees):
        want = tuple(d + 1 for d in degrees) + (3,)
        _validate.fail(func, f"{name} must have shape {want} for degrees {tuple(degrees)}, "
                             f"got {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not np.isfinite(arr).all():
        _validate.fail(func, f"{name} contains NaN or infinite values")
    if np.abs(arr).max() > _MAX_ABS:
        _validate.fail(func, f"{name} has coordinates too large (|value| > {_MAX_ABS:g})")
    return arr


def _stu(value, func, name="stu"):
    """Validated float64 ``(N, 3)`` parameters."""
    return _validate.as_f64(_validate.points(value, func, name))


def _indices(value, count, func, name="indices"):
    """A 1-D int64 index array (order and repeats kept) with entries in ``[0, count)``."""
    arr = _validate.as_array(value, func, name)
    if arr.ndim > 1:
        _validate.fail(func, f"{name} must be a 1-D integer array, got shape {arr.shape}")
    arr = arr.reshape(-1)
    if arr.size == 0 and arr.dtype.kind in "iuf":
        return np.zeros(0, dtype=np.int64)
    if arr.dtype.kind not in "iu":
        _validate.fail(func, f"{name} must be integers, got dtype {arr.dtype}")
    if arr.min() < 0 or arr.max() >= count:
        _validate.fail(func, f"{name} must be in [0, {count}), got min {arr.min()}, "
                             f"max {arr.max()}")
    return arr.astype(np.int64)


def _float_dtype(value, func):
    try:
        dtype = np.dtype(value)
    except TypeError as exc:
        _validate.fail(func, f"dtype must be float32 or float64, got {value!r} ({exc})")
    if dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
        _validate.fail(func, f"dtype must be float32 or float64, got {dtype}")
    return dtype


def _lengths(value, func):
    arr = _validate.as_array(value, func, "lengths")
    if arr.shape != (2,) or arr.dtype.kind not in "iuf":
        _validate.fail(func, f"lengths must be a pair (hA, hB) of numbers, got {value!r}")
    h = arr.astype(np.float64)
    if not (np.isfinite(h).all() and (h > 0).all()):
        _validate.fail(func, f"lengths must be finite and > 0, got {tuple(h.tolist())}")
    return float(h[0]), float(h[1])


# ---------------------------------------------------------------------------- core formulas

def _local(p, o, s, t, u, func):
    """Local coordinates (float64) of validated float64 points, seed formulas verbatim."""
    d = p - o
    tu, us, st = np.cross(t, u), np.cross(u, s), np.cross(s, t)
    out = np.empty(p.shape, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        out[:, 0] = (d @ tu) / np.dot(tu, s)
        out[:, 1] = (d @ us) / np.dot(us, t)
        out[:, 2] = (d @ st) / np.dot(st, u)
    _finite_result(out, func, "local coordinates")
    return out


def _finite_result(arr, func, what):
    if not np.isfinite(arr).all():
        _validate.fail(func, f"{what} overflow (inputs too large)")
    return arr


def _bernstein(n, t):
    """``B_i^n(t)`` for ``i = 0..n`` (n >= 0), shape ``t.shape + (n+1,)``, float64.

    The de Casteljau triangle ``B_i^r = (1-t) B_i^(r-1) + t B_(i-1)^(r-1)``: for t in [0, 1]
    every step is a convex combination of non-negative numbers (relative error O(n eps)).
    """
    t = np.asarray(t, dtype=np.float64)
    # Rows per degree index, each contiguous over the points (fast vector operations);
    # the result is the transposed view.
    out = np.zeros((n + 1,) + t.shape, dtype=np.float64)
    out[0] = 1.0
    s = 1.0 - t
    for r in range(1, n + 1):
        out[1:r + 1] = s * out[1:r + 1] + t * out[0:r]
        out[0] *= s
    return np.moveaxis(out, 0, -1)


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


def _bernstein_rows(n, t):
    """``B_k^n(t)`` as rows ``(n+1, N)`` in ``t``'s dtype, by the power form
    ``C(n,k) t^k (1-t)^(n-k)`` (cheap: about 3n vector products; exact enough in [0, 1])."""
    one = np.ones_like(t)
    s = one - t
    t_pow, s_pow = [one], [one]
    for _ in range(n):
        t_pow.append(t_pow[-1] * t)
        s_pow.append(s_pow[-1] * s)
    return np.stack([math.comb(n, k) * t_pow[k] * s_pow[n - k] for k in range(n + 1)])


def _contract_cached(w2t, u, cp):
    """``sum_(i,j) w2_ij sum_k B_k(u) cp_ijk`` per point (SPEC.md section 5), with the
    (s, t) weights' outer product cached transposed, ``w2t = (B^l(s) (x) B^m(t))^T``:
    one BLAS product ``P^T @ w2t`` gives the (s,t)-contracted points of every ``k`` layer as
    contiguous rows, then the ``u`` weights combine them. Runs in the tables' dtype
    (float32 by default: ~1e-7 relative precision, several times faster); float64 out."""
    l1, m1, n1 = cp.shape[:3]
    pk = np.ascontiguousarray(cp.reshape(l1 * m1, n1 * 3).T, dtype=w2t.dtype)
    layers = pk @ w2t                                   # (n1 * 3, N)
    bu = _bernstein_rows(n1 - 1, u)                     # (n1, N)
    out = np.empty((w2t.shape[1], 3), dtype=np.float64)
    for c in range(3):
        acc = bu[0] * layers[c]
        for k in range(1, n1):
            acc += bu[k] * layers[3 * k + c]
        out[:, c] = acc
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


def _smooth_weight(d, falloff):
    """``w = (1 - x)^2 (1 + 2x)``, ``x = d / falloff`` (C1 smoothstep from 1 to 0), 0 past 1."""
    x = np.clip(d / falloff, 0.0, 1.0)
    return (1.0 - x) ** 2 * (1.0 + 2.0 * x)


def local_coords(points, origin, S, T, U):
    """Local coordinates ``(s, t, u)`` in a parallelepiped (SPEC.md section 5).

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
    """The undeformed lattice ``P_ijk = P0 + (i/l) S + (j/m) T + (k/n) U`` (SPEC.md section 5).

    Returns a new float64 array of shape ``(l+1, m+1, n+1, 3)``; ``l, m, n`` are the degrees
    (numbers of divisions of S, T, U), integers in ``1..MAX_DEGREE``. Raises ValueError for a
    degenerate box (see :func:`local_coords`) or degrees out of range.
    """
    func = "lattice_points"
    o, s, t, u = _frame(origin, S, T, U, func)
    degrees = (_degree(l, func, "l"), _degree(m, func, "m"), _degree(n, func, "n"))
    return _rest(o, s, t, u, degrees)


def bernstein(degree, t):
    """Bernstein basis ``B_i^n(t) = C(n,i) t^i (1-t)^(n-i)``, ``i = 0..n`` (SPEC.md section 5).

    ``degree`` (``n``) is an integer in ``1..MAX_DEGREE``; ``t`` a finite scalar or array.
    Returns a new float64 array of shape ``t.shape + (n+1,)`` (``(N, n+1)`` for a 1-D ``t``).
    Evaluated with the de Casteljau recurrence ``B_i^r = (1-t) B_i^(r-1) + t B_(i-1)^(r-1)``,
    which is numerically stable on ``[0, 1]`` (each step a convex combination; the values
    are >= 0 and sum to 1 to rounding); ``t`` outside ``[0, 1]`` is allowed and gives the
    value of the same polynomial.
    """
    func = "bernstein"
    n = _degree(degree, func, "degree")
    t = _validate.finite_array(t, func, "t")
    with np.errstate(over="ignore", invalid="ignore"):
        out = _bernstein(n, t)
    return _finite_result(out, func, "Bernstein values")


def deform(stu, control_points):
    """The FFD map (SPEC.md section 5).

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
    """Partial derivative of the FFD map in parameter space (SPEC.md section 5).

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


def apply(points, origin, S, T, U, control_points, outside="KEEP", falloff=0.0):
    """One-shot FFD of world points, with the outside rule of :class:`FFD` (SPEC.md section 5).

    ``local_coords`` then ``X(s,t,u)`` for points inside the box; points outside follow
    ``outside`` exactly as documented in :class:`FFD` (``"KEEP"``: unchanged; ``"FALLOFF"``:
    ``p + w D``). The degrees are those of ``control_points``. Equal (to rounding) to
    ``FFD(points, origin, S, T, U, degrees, outside, falloff, dtype=np.float64)
    .deform(control_points)``, without keeping a cache. Returns a new ``(N, 3)`` float64 array.
    """
    func = "apply"
    cp = _control_points(control_points, func)
    degrees = tuple(d - 1 for d in cp.shape[:3])
    binding = FFD._build(points, origin, S, T, U, degrees, outside, falloff, np.float64, func)
    return binding._deform(cp)


# -------------------------------------------------------------------------------- binding

class FFD:
    """A cached FFD binding of fixed points to a lattice, for animation (SPEC.md section 5).

    ``FFD(points, origin, S, T, U, degrees, outside="KEEP", falloff=0.0, dtype=np.float32)``
    computes the local coordinates ``(s, t, u)`` of the ``(N, 3)`` ``points`` once (seed
    formulas, see :func:`local_coords`) and caches per-axis Bernstein tables ``B_i^l(s)``,
    ``B_j^m(t)``, ``B_k^n(u)`` (``(N, l+1)``, ``(N, m+1)``, ``(N, n+1)`` in ``dtype``), not
    the full ``N x (l+1)(m+1)(n+1)`` weight matrix (see :meth:`weights_matrix`). Then every
    frame :meth:`deform` maps the points through ``X(s,t,u) = sum_i B_i^l(s) sum_j B_j^m(t)
    sum_k B_k^n(u) P_ijk`` for new control points. ``degrees = (l, m, n)``, each in
    ``1..MAX_DEGREE``. With ``dtype=float32`` (default) the tables carry a relative rounding
    of about 6e-8 (an undeformed lattice reproduces points to about 1e-7 of the lattice's
    coordinates); ``dtype=float64`` is exact to float64 rounding.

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

    Attributes (read-only arrays): ``stu`` (N, 3) float64, ``inside`` (N,) bool, ``degrees``,
    ``rest_control_points`` (the undeformed :func:`lattice_points`), ``origin``, ``S``, ``T``,
    ``U``, ``outside``, ``falloff``, ``dtype``, ``n_points`` and ``nbytes`` (bytes held by the
    cache). Raises ValueError for bad points, a degenerate box, degrees out of range, an
    unknown ``outside``, a negative or non-finite ``falloff`` or a dtype other than
    float32/float64.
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
        p = _validate.as_f64(_validate.points(points, func, "points"))
        o, s, t, u = _frame(origin, S, T, U, func)
        self._degrees = _degrees(degrees, func)
        self._outside = _validate.choice(outside, OUTSIDE_MODES, func, "outside")
        self._falloff = _validate.finite_scalar(falloff, func, "falloff", minimum=0.0)
        self._dtype = _float_dtype(dtype, func)
        self._origin, self._S, self._T, self._U = (_frozen(v.copy()) for v in (o, s, t, u))
        n_pts = p.shape[0]
        stu = _local(p, o, s, t, u, func)
        tol = INSIDE_TOLERANCE
        inside = ((stu >= -tol) & (stu <= 1.0 + tol)).all(axis=1)
        self._n = n_pts
        self._stu = _frozen(stu)
        self._inside = _frozen(inside)
        # Rows of the tables: the "evaluated" points (inside, plus falloff points); the others
        # are kept as they are.
        self._fall_sub = None
        self._w = None
        self._base = None
        evaluated = inside
        param = stu[inside]
        if self._outside == "FALLOFF" and self._falloff > 0.0 and not inside.all():
            out_idx = np.flatnonzero(~inside)
            stu_o = stu[out_idx]
            stu_c = np.clip(stu_o, 0.0, 1.0)
            edges = np.stack((s, t, u))
            with np.errstate(over="ignore", invalid="ignore"):   # inf: far away, weight 0
                dist = np.linalg.norm((stu_o - stu_c) @ edges, axis=1)
            w = _smooth_weight(dist, self._falloff)
            active = w > 0.0
            if active.any():
                evaluated = inside.copy()
                evaluated[out_idx[active]] = True
                param = stu.copy()
                param[out_idx] = stu_c
                param = param[evaluated]
                fall_sub = ~inside[evaluated]
                w = w[active]
                rest_c = o + stu_c[active] @ edges
                self._fall_sub = fall_sub
                self._w = w
                self._base = p[out_idx[active]] - w[:, None] * rest_c
        self._all_evaluated = bool(evaluated.all())
        self._evaluated = None if evaluated is inside or self._all_evaluated else evaluated
        self._kept = None if self._all_evaluated else p[~evaluated]
        # Cached: the (s, t) weights' outer product (one BLAS product per frame) and the
        # u parameter (its Bernstein values are cheap to recompute each frame); about
        # 4 (l+1)(m+1) + 8 bytes per point in float32.
        l1, m1 = self._degrees[0] + 1, self._degrees[1] + 1
        bs = _bernstein(self._degrees[0], param[:, 0])
        bt = _bernstein(self._degrees[1], param[:, 1])
        self._w2t = np.ascontiguousarray(
            (bs[:, :, None] * bt[:, None, :]).reshape(-1, l1 * m1).T, dtype=self._dtype)
        self._param_u = np.ascontiguousarray(param[:, 2], dtype=self._dtype)

    # ---------------------------------------------------------------------- attributes
    @property
    def stu(self):
        """Local coordinates (N, 3) float64, read-only (SPEC.md section 5 formulas)."""
        return self._stu

    @property
    def inside(self):
        """(N,) bool: ``-1e-9 <= s, t, u <= 1 + 1e-9`` (SPEC.md section 5), read-only."""
        return self._inside

    @property
    def degrees(self):
        """``(l, m, n)`` (SPEC.md section 5)."""
        return self._degrees

    @property
    def rest_control_points(self):
        """Undeformed lattice ``P0 + (i/l) S + (j/m) T + (k/n) U`` (SPEC.md section 5)."""
        return _rest(self._origin, self._S, self._T, self._U, self._degrees)

    origin = property(lambda self: self._origin, doc="Box origin P0 (SPEC.md section 5).")
    S = property(lambda self: self._S, doc="Edge vector S (SPEC.md section 5).")
    T = property(lambda self: self._T, doc="Edge vector T (SPEC.md section 5).")
    U = property(lambda self: self._U, doc="Edge vector U (SPEC.md section 5).")
    outside = property(lambda self: self._outside, doc="Outside rule (SPEC.md section 5).")
    falloff = property(lambda self: self._falloff, doc="Falloff distance (SPEC.md section 5).")
    dtype = property(lambda self: self._dtype,
                     doc="dtype of the cached tables (SPEC.md section 5).")
    n_points = property(lambda self: self._n, doc="Number of bound points (SPEC.md section 5).")

    @property
    def nbytes(self):
        """Bytes held by the cache (tables, stu, masks, kept points; SPEC.md section 5)."""
        arrays = [self._w2t, self._param_u, self._stu, self._inside, self._evaluated,
                  self._kept, self._fall_sub, self._w, self._base]
        return int(sum(a.nbytes for a in arrays if a is not None))

    def __repr__(self):
        return (f"FFD(n_points={self._n}, degrees={self._degrees}, outside={self._outside!r}, "
                f"falloff={self._falloff!r}, dtype={self._dtype.name})")

    # ---------------------------------------------------------------------- deformation
    def deform(self, control_points):
        """Deformed points for new control points (SPEC.md section 5), a new (N, 3) float64 array.

        ``X(s,t,u) = sum_i B_i^l(s) sum_j B_j^m(t) sum_k B_k^n(u) P_ijk`` from the cached
        tables for inside points; outside points follow the ``outside`` rule (see the class).
        ``control_points`` must have shape ``(l+1, m+1, n+1, 3)``.
        """
        cp = _control_points(control_points, "FFD.deform", degrees=self._degrees)
        with np.errstate(over="ignore", invalid="ignore"):   # e.g. float32 tables: checked
            out = self._deform(cp)
        return _finite_result(out, "FFD.deform", "deformed points")

    def _deform(self, cp):
        x = _contract_cached(self._w2t, self._param_u, cp)
        if self._fall_sub is not None:
            x[self._fall_sub] = self._base + self._w[:, None] * x[self._fall_sub]
        if self._all_evaluated:
            return x
        evaluated = self._inside if self._evaluated is None else self._evaluated
        out = np.empty((self._n, 3), dtype=np.float64)
        out[evaluated] = x
        out[~evaluated] = self._kept
        return out

    def _rows(self, idx):
        """Table rows of the points ``idx`` (-1 where the point is kept unchanged)."""
        if self._all_evaluated:
            return idx.copy()
        evaluated = self._inside if self._evaluated is None else self._evaluated
        row_of = np.cumsum(evaluated) - 1
        return np.where(evaluated[idx], row_of[idx], -1)

    def _affine(self, idx):
        """``(W, c)`` with deformed points ``idx`` = ``W @ control_points.reshape(-1, 3) + c``."""
        l1, m1, n1 = (d + 1 for d in self._degrees)
        rows = self._rows(idx)
        ok = rows >= 0
        r = rows[ok]
        # The very weights deform() uses: the cached (s, t) product and the u Bernstein values.
        bu = _bernstein_rows(self._degrees[2], self._param_u[r]).T.astype(np.float64)
        w_full = np.zeros((idx.size, l1 * m1 * n1), dtype=np.float64)
        w_ok = self._w2t[:, r].T.astype(np.float64)[:, :, None] * bu[:, None, :]
        w_full[ok] = w_ok.reshape(r.size, l1 * m1 * n1)
        const = np.zeros((idx.size, 3), dtype=np.float64)
        if self._fall_sub is not None and r.size:
            fall = self._fall_sub[r]
            if fall.any():
                fall_row = np.cumsum(self._fall_sub) - 1
                f = fall_row[r[fall]]
                pos = np.flatnonzero(ok)[fall]
                w_full[pos] *= self._w[f][:, None]
                const[pos] = self._base[f]
        if not ok.all():
            kept_row = np.cumsum(~(self._inside if self._evaluated is None
                                   else self._evaluated)) - 1
            const[~ok] = self._kept[kept_row[idx[~ok]]]
        return w_full, const, ok

    def weights_matrix(self, indices=None):
        """Full FFD weights ``B_i^l(s) B_j^m(t) B_k^n(u)`` per point (SPEC.md section 5), on demand.

        Returns a new float64 array ``(len(indices), (l+1)(m+1)(n+1))`` (all points when
        ``indices`` is None), columns in C order of ``(i, j, k)``, so that for inside points
        ``deform(P)[indices] == weights_matrix(indices) @ P.reshape(-1, 3)``. It is the
        derivative of the deformed points with respect to the control points: rows of points
        kept unchanged (outside, ``"KEEP"``) are zero, rows of falloff points are ``w`` times
        the weights at ``stu_c`` (their deformed position is ``base + w X(stu_c)``).
        """
        idx = (np.arange(self._n, dtype=np.int64) if indices is None
               else _indices(indices, self._n, "FFD.weights_matrix"))
        return self._affine(idx)[0]


def _frozen(arr):
    arr.flags.writeable = False
    return arr


# ------------------------------------------------------------------------------ continuity

def _pair(A, B, axis, func):
    ax = _validate.axis_index(axis, func)
    a = _control_points(A, func, "A")
    b = _control_points(B, func, "B")
    others = [k for k in range(3) if k != ax]
    if [a.shape[k] for k in others] != [b.shape[k] for k in others]:
        _validate.fail(
            func,
            f"A and B must have the same degrees on the common face (axes {others}), got "
            f"A {a.shape[:3]} and B {b.shape[:3]}",
        )
    return a, b, ax


def enforce_continuity(A, B, axis, order, keep="A", lengths=(1.0, 1.0)):
    """Join two adjacent FFD blocks with C0 or C1 continuity across their face (SPEC.md section 5).

    ``A`` ``(lA+1, mA+1, nA+1, 3)`` and ``B`` meet across a face perpendicular to ``axis``:
    A's last layer of control points along ``axis`` is the common face with B's first layer
    (the two other degrees must match). Writing ``A[i]``/``B[i]`` for the layers along
    ``axis``, ``lA``/``lB`` for the degrees along it and ``hA, hB = lengths`` for the blocks'
    edge lengths along it (world units per unit parameter):

    * ``order=0`` (C0): ``keep="A"``: ``B[0] := A[-1]``; ``"B"``: ``A[-1] := B[0]``;
      ``"AVERAGE"``: both ``:= (A[-1] + B[0]) / 2``.
    * ``order=1`` (C1): C0, plus equal first derivatives per world unit across the face,
      ``lA (A[-1] - A[-2]) / hA = lB (B[1] - B[0]) / hB``, by moving the layer next to the
      face on the side not kept: ``keep="A"``: ``B[1] := B[0] + (lA/lB)(hB/hA)(A[-1] - A[-2])``;
      ``"B"``: ``A[-2] := A[-1] - (lB/lA)(hA/hB)(B[1] - B[0])``; ``"AVERAGE"``: the face is
      averaged and both neighbour layers are moved symmetrically to the mean derivative
      ``g = (lA (A[-1]-A[-2]) / hA + lB (B[1]-B[0]) / hB) / 2``: ``A[-2] := F - g hA / lA``,
      ``B[1] := F + g hB / lB``.

    Returns new float64 arrays ``(A2, B2)``. With degree 1 along ``axis`` the "neighbour
    layer" is the block's opposite face. Raises ValueError for mismatched face degrees,
    ``order`` not 0 or 1, an unknown ``keep`` or non-positive lengths.
    """
    func = "enforce_continuity"
    a, b, ax = _pair(A, B, axis, func)
    if (isinstance(order, (bool, np.bool_))
            or not isinstance(order, (numbers.Integral, np.integer))
            or int(order) not in (0, 1)):
        _validate.fail(func, f"order must be 0 (C0) or 1 (C1), got {order!r}")
    order = int(order)
    keep = _validate.choice(keep, ("A", "B", "AVERAGE"), func, "keep")
    h_a, h_b = _lengths(lengths, func)
    a2 = np.moveaxis(a.copy(), ax, 0)
    b2 = np.moveaxis(b.copy(), ax, 0)
    l_a, l_b = a2.shape[0] - 1, b2.shape[0] - 1
    if keep == "A":
        face = a2[-1].copy()
    elif keep == "B":
        face = b2[0].copy()
    else:
        face = 0.5 * (a2[-1] + b2[0])
    if order == 1:
        d_a = l_a * (a2[-1] - a2[-2]) / h_a
        d_b = l_b * (b2[1] - b2[0]) / h_b
        if keep == "A":
            b2[1] = face + (l_a / l_b) * (h_b / h_a) * (a2[-1] - a2[-2])
        elif keep == "B":
            a2[-2] = face - (l_b / l_a) * (h_a / h_b) * (b2[1] - b2[0])
        else:
            g = 0.5 * (d_a + d_b)
            a2[-2] = face - g * (h_a / l_a)
            b2[1] = face + g * (h_b / l_b)
    a2[-1] = face
    b2[0] = face
    return (np.ascontiguousarray(np.moveaxis(a2, 0, ax)),
            np.ascontiguousarray(np.moveaxis(b2, 0, ax)))


def continuity_jump(A, B, axis, lengths=(1.0, 1.0), samples=7):
    """Largest position and derivative jumps across two blocks' common face (SPEC.md section 5).

    On a ``samples x samples`` grid of the two face parameters in ``[0, 1]`` (A at parameter
    1 along ``axis``, B at 0; see :func:`enforce_continuity` for the layout) returns
    ``(max |X_A - X_B|, max |dX_A/dw - dX_B/dw|)`` as Python floats, where ``X`` is the
    Bernstein map of each block and ``dX/dw = (dX/dparam) / h`` the derivative per world
    unit along ``axis`` (``hA, hB = lengths``). The derivatives are ANALYTIC
    (:func:`derivative`: degree times the differenced control net), not finite differences.
    ``samples`` is an integer >= 2.
    """
    func = "continuity_jump"
    a, b, ax = _pair(A, B, axis, func)
    h_a, h_b = _lengths(lengths, func)
    q = _validate.count(samples, func, "samples")
    if q < 2:
        _validate.fail(func, f"samples must be >= 2, got {q}")
    if q > _MAX_SAMPLES:
        _validate.fail(func, f"samples must be <= {_MAX_SAMPLES}, got {q}")
    grid = np.linspace(0.0, 1.0, q)
    v, w = (g.ravel() for g in np.meshgrid(grid, grid, indexing="ij"))
    others = [k for k in range(3) if k != ax]
    stu_a = np.empty((v.size, 3))
    stu_a[:, others[0]] = v
    stu_a[:, others[1]] = w
    stu_b = stu_a.copy()
    stu_a[:, ax] = 1.0
    stu_b[:, ax] = 0.0
    with np.errstate(over="ignore", invalid="ignore"):       # overflow: checked below
        pos = np.linalg.norm(_evaluate(stu_a, a) - _evaluate(stu_b, b), axis=1).max()
        der = np.linalg.norm(_derivative(stu_a, a, ax) / h_a - _derivative(stu_b, b, ax) / h_b,
                             axis=1).max()
    _finite_result(np.array([pos, der]), func, "jumps")
    return float(pos), float(der)


# ------------------------------------------------------------------------------- hierarchy

def freeze_boundary(control_points, rest):
    """Reset the outer layer of control points to ``rest`` (SPEC.md section 5, hierarchy).

    Every control point ``P_ijk`` with ``i in {0, l}``, ``j in {0, m}`` or ``k in {0, n}``
    is set to ``rest_ijk``; inner ones are kept. With the outer layer at rest the Bernstein
    map reproduces the box's faces (``X = P`` on the surface), so a child lattice with
    ``outside="KEEP"`` is C0 with the region outside it: no crack. (With degree 1 along an
    axis every control point is on the outer layer.) Returns a new float64 array; both
    arguments must have the same shape ``(l+1, m+1, n+1, 3)``.
    """
    func = "freeze_boundary"
    cp = _control_points(control_points, func)
    r = _control_points(rest, func, "rest")
    if r.shape != cp.shape:
        _validate.fail(func, f"rest must have the shape of control_points {cp.shape}, "
                             f"got {r.shape}")
    out = cp.copy()
    for sl in (0, -1):
        out[sl, :, :] = r[sl, :, :]
        out[:, sl, :] = r[:, sl, :]
        out[:, :, sl] = r[:, :, sl]
    return out


class HierarchicalFFD:
    """Hierarchical FFD: a tree of lattices, coarse parents and fine children (SPEC.md section 5).

    ``HierarchicalFFD(origin, S, T, U, degrees, outside="KEEP", falloff=0.0,
    control_points=None)`` is a root lattice; :meth:`add_child` adds a finer lattice whose box
    (``origin, S, T, U``) and control points are given in this lattice's UNDEFORMED space
    (normally inside its box). The composed map is finest first,
    ``v' = parent(child(v))`` (for several children, in the order they were added:
    ``v' = parent(c_k(... c_1(v)))``; sibling boxes are meant not to overlap), each level the
    Bernstein map ``X(s,t,u)`` of :func:`apply` with its own outside rule. Because a child's
    control points are stored in the parent's undeformed frame, a child edit stays
    well defined when the parent's control points change later: it is carried along by
    the parent. The child's control points as displayed are ``parent(child_control_points)``
    (:meth:`displayed_control_points`). For no crack between a child (``outside="KEEP"``)
    and the parent-only region around it, the child's outer layer of control points must
    stay at rest (see :func:`freeze_boundary`).

    Attributes: ``control_points`` (get: read-only array; set: validated copy),
    ``rest_control_points``, ``degrees``, ``origin``, ``S``, ``T``, ``U``, ``outside``,
    ``falloff``, ``parent`` (None for the root) and ``children`` (a tuple).
    """

    def __init__(self, origin, S, T, U, degrees, outside="KEEP", falloff=0.0,
                 control_points=None):
        self._init("HierarchicalFFD", origin, S, T, U, degrees, outside, falloff,
                   control_points, None)

    def _init(self, func, origin, S, T, U, degrees, outside, falloff, control_points, parent):
        o, s, t, u = _frame(origin, S, T, U, func)
        self._degrees = _degrees(degrees, func)
        self._outside = _validate.choice(outside, OUTSIDE_MODES, func, "outside")
        self._falloff = _validate.finite_scalar(falloff, func, "falloff", minimum=0.0)
        self._origin, self._S, self._T, self._U = (_frozen(v.copy()) for v in (o, s, t, u))
        self._parent = parent
        self._children = []
        if control_points is None:
            self._cp = _frozen(self.rest_control_points)
        else:
            self._cp = _frozen(_control_points(control_points, func, degrees=self._degrees).copy())

    def add_child(self, origin, S, T, U, degrees, outside="KEEP", falloff=0.0,
                  control_points=None):
        """Add and return a finer child lattice (SPEC.md section 5).

        Its box and control points are given in this lattice's undeformed space.
        """
        child = HierarchicalFFD.__new__(HierarchicalFFD)
        child._init("HierarchicalFFD.add_child", origin, S, T, U, degrees, outside, falloff,
                    control_points, self)
        self._children.append(child)
        return child

    degrees = property(lambda self: self._degrees, doc="(l, m, n) (SPEC.md section 5).")
    origin = property(lambda self: self._origin, doc="Box origin P0 (SPEC.md section 5).")
    S = property(lambda self: self._S, doc="Edge vector S (SPEC.md section 5).")
    T = property(lambda self: self._T, doc="Edge vector T (SPEC.md section 5).")
    U = property(lambda self: self._U, doc="Edge vector U (SPEC.md section 5).")
    outside = property(lambda self: self._outside, doc="Outside rule (SPEC.md section 5).")
    falloff = property(lambda self: self._falloff, doc="Falloff distance (SPEC.md section 5).")
    parent = property(lambda self: self._parent, doc="Parent lattice or None (SPEC.md section 5).")
    children = property(lambda self: tuple(self._children),
                        doc="Child lattices, in order of addition (SPEC.md section 5).")

    @property
    def rest_control_points(self):
        """Undeformed lattice ``P0 + (i/l) S + (j/m) T + (k/n) U`` (SPEC.md section 5)."""
        return _rest(self._origin, self._S, self._T, self._U, self._degrees)

    @property
    def control_points(self):
        """Control points, in the parent's undeformed space (SPEC.md section 5); read-only."""
        return self._cp

    @control_points.setter
    def control_points(self, value):
        cp = _control_points(value, "HierarchicalFFD.control_points", degrees=self._degrees)
        self._cp = _frozen(cp.copy())

    def local_deform(self, points):
        """This lattice's own map only, ``X(s,t,u)`` with its outside rule (SPEC.md section 5).

        ``points`` ``(N, 3)`` in the parent's undeformed space; returns new ``(N, 3)`` float64.
        """
        return self._local_map(points, "HierarchicalFFD.local_deform")

    def _local_map(self, points, func):
        binding = FFD._build(points, self._origin, self._S, self._T, self._U, self._degrees,
                             self._outside, self._falloff, np.float64, func)
        return binding._deform(self._cp)

    def deform(self, points):
        """The composed map of this lattice's subtree, finest first (SPEC.md section 5).

        ``v' = self(c_k(... c_1(v)))`` with ``c_i`` the children's subtree maps.

        Called on the root this is the whole hierarchy ``v' = parent(child(v))`` at any depth.
        ``points`` ``(N, 3)``; returns a new ``(N, 3)`` float64 array.
        """
        func = "HierarchicalFFD.deform"
        p = _validate.as_f64(_validate.points(points, func, "points"))
        return self._subtree(p, func)

    def _subtree(self, p, func):
        for child in self._children:
            p = child._subtree(p, func)
        return self._local_map(p, func)

    def displayed_control_points(self):
        """Control points as displayed, ``parent(P_ijk)`` (SPEC.md section 5).

        For the root these are its own control points; for a child
        ``grandparent(parent(P_ijk))`` and so on (each ancestor's own map, parent first).
        Returns a new ``(l+1, m+1, n+1, 3)`` float64 array.
        """
        func = "HierarchicalFFD.displayed_control_points"
        flat = self._cp.reshape(-1, 3)
        node = self._parent
        while node is not None:
            flat = node._local_map(flat, func)
            node = node._parent
        return np.array(flat, dtype=np.float64).reshape(self._cp.shape)


def _level_map(level, index, func):
    """A callable ``points -> deformed points`` for one level of :func:`deform_hierarchy`."""
    name = f"levels[{index}]"
    if isinstance(level, HierarchicalFFD):
        return lambda p: level._local_map(p, func), None
    if isinstance(level, (str, bytes)) or not isinstance(level, (tuple, list)):
        _validate.fail(func, f"{name} must be a HierarchicalFFD, a pair (FFD, control_points) "
                             f"or a tuple (origin, S, T, U, control_points[, outside, "
                             f"falloff]), got {type(level).__name__}")
    if len(level) == 2 and isinstance(level[0], FFD):
        ffd, cp = level
        cp = _control_points(cp, func, f"{name} control_points", degrees=ffd.degrees)

        def run(p):
            binding = FFD._build(p, ffd.origin, ffd.S, ffd.T, ffd.U, ffd.degrees, ffd.outside,
                                 ffd.falloff, np.float64, func)
            return binding._deform(cp)

        return run, (ffd, cp)
    if len(level) not in (5, 7):
        _validate.fail(func, f"{name} must be (FFD, control_points) or (origin, S, T, U, "
                             f"control_points[, outside, falloff]), got {len(level)} items")
    origin, s, t, u, cp = level[:5]
    outside, falloff = level[5:] if len(level) == 7 else ("KEEP", 0.0)
    cp = _control_points(cp, func, f"{name} control_points")
    degrees = tuple(d - 1 for d in cp.shape[:3])
    _frame(origin, s, t, u, func)
    _validate.choice(outside, OUTSIDE_MODES, func, f"{name} outside")
    _validate.finite_scalar(falloff, func, f"{name} falloff", minimum=0.0)

    def run(p):
        binding = FFD._build(p, origin, s, t, u, degrees, outside, falloff, np.float64, func)
        return binding._deform(cp)

    return run, None


def deform_hierarchy(points, levels):
    """Compose FFD levels, finest first: ``v' = parent(child(v))`` (SPEC.md section 5).

    ``levels`` is a non-empty sequence, finest first; each level acts in the undeformed
    space of the next one and is one of:

    * a :class:`HierarchicalFFD` node (its own map, with its current control points);
    * a pair ``(ffd, control_points)`` with an :class:`FFD`: its box, degrees and outside
      rule are used at the incoming points. When ``points`` is None the FIRST level must be
      such a pair and its cache is used (``ffd.deform(control_points)`` on its bound points);
    * a tuple ``(origin, S, T, U, control_points)`` (outside ``"KEEP"``) or
      ``(origin, S, T, U, control_points, outside, falloff)``.

    Each level is the Bernstein map ``X(s,t,u)`` with its outside rule (see :class:`FFD`).
    Returns a new ``(N, 3)`` float64 array.
    """
    func = "deform_hierarchy"
    if isinstance(levels, (str, bytes)) or not isinstance(levels, (list, tuple)):
        _validate.fail(func, f"levels must be a list of levels, got {type(levels).__name__}")
    if len(levels) == 0:
        _validate.fail(func, "levels must not be empty")
    maps = [_level_map(level, i, func) for i, level in enumerate(levels)]
    if points is None:
        cached = maps[0][1]
        if cached is None:
            _validate.fail(func, "points may be None only when levels[0] is a pair "
                                 "(FFD, control_points)")
        ffd, cp = cached
        p = ffd._deform(cp)
        rest = maps[1:]
    else:
        p = _validate.as_f64(_validate.points(points, func, "points"))
        rest = maps
    for run, _ in rest:
        p = run(p)
    return p


# ------------------------------------------------------------------------- drag a point

def drag_points(ffd, indices, targets, control_points):
    """Direct manipulation of an FFD (Hsu, Hughes and Kaufman 1992; SPEC.md section 5).

    The minimum-norm change ``dP`` of the control points (Frobenius norm over all control
    points) that moves the deformed points ``indices`` of the binding ``ffd`` to ``targets``
    exactly when that is feasible: with ``W = ffd.weights_matrix(indices)`` and the current
    deformed positions ``X = ffd.deform(control_points)[indices]``,
    ``dP = W^+ (targets - X)`` (SVD least squares, ``np.linalg.lstsq`` with
    ``rcond=None``: singular values below ``eps * max(shape) * s_max`` are dropped). When
    the targets are not reachable (more than ``(l+1)(m+1)(n+1)`` independent constraints,
    or the same point with two targets) it is the least-squares change of minimum norm.

    ``indices``: 1-D integers in ``[0, N)``; ``targets``: ``(len(indices), 3)``;
    ``control_points``: ``(l+1, m+1, n+1, 3)``. Returns NEW control points ``P + dP``.
    Raises ValueError for out-of-range indices, shape mismatches, non-finite values and for
    points that do not depend on the control points (outside the lattice with
    ``outside="KEEP"``, or beyond the falloff distance).
    """
    func = "drag_points"
    if not isinstance(ffd, FFD):
        _validate.fail(func, f"ffd must be an FFD binding, got {type(ffd).__name__}")
    idx = _indices(indices, ffd.n_points, func)
    tgt = _validate.as_array(targets, func, "targets")
    if tgt.shape != (idx.size, 3):
        _validate.fail(func, f"targets must have shape ({idx.size}, 3) to match indices, "
                             f"got {tgt.shape}")
    tgt = _validate.finite_array(tgt, func, "targets")
    cp = _control_points(control_points, func, degrees=ffd.degrees)
    if idx.size == 0:
        return cp.copy()
    w, const, ok = ffd._affine(idx)
    if not ok.all():
        bad = idx[~ok]
        shown = ", ".join(str(i) for i in bad[:8]) + (", ..." if bad.size > 8 else "")
        _validate.fail(func, f"points [{shown}] are outside the lattice and do not depend on "
                             f"the control points (outside={ffd.outside!r})")
    flat = cp.reshape(-1, 3)
    current = w @ flat + const
    dp = np.linalg.lstsq(w, tgt - current, rcond=None)[0]
    return (flat + dp).reshape(cp.shape)


# ---------------------------------------------------------------------------- degree change

def _nodes(q):
    """Chebyshev-Lobatto nodes on [0, 1] (endpoints included), ``q >= 2``."""
    return 0.5 * (1.0 - np.cos(np.pi * np.arange(q) / (q - 1)))


def resample(control_points, new_degrees, samples_per_degree=3):
    """Control points of new degrees that best match an FFD's Bezier volume (SPEC.md section 5).

    Least squares on a tensor grid of parameters: along each axis ``q = samples_per_degree *
    max(old, new degree) + 1`` Chebyshev-Lobatto nodes ``(1 - cos(pi i / (q-1))) / 2`` (both
    ends included); the old volume ``X(s,t,u) = sum B_i^l B_j^m B_k^n P_ijk`` is sampled on
    the grid and the new control points minimise the squared error of the new volume there.
    Because grid and basis are tensor products, the solution is the per-axis pseudo-inverse
    ``P' = (Bs^+ x Bt^+ x Bu^+) X_grid``. Exact (to rounding) whenever the old volume is a
    polynomial of the new degrees: degree elevation, and any undeformed lattice.

    ``new_degrees``: three integers in ``1..MAX_DEGREE``; ``samples_per_degree``: integer
    >= 1. Returns a new float64 array ``(l'+1, m'+1, n'+1, 3)``.
    """
    func = "resample"
    cp = _control_points(control_points, func)
    new = _degrees(new_degrees, func, "new_degrees")
    spd = _validate.count(samples_per_degree, func, "samples_per_degree")
    if spd < 1:
        _validate.fail(func, f"samples_per_degree must be >= 1, got {spd}")
    if spd > _MAX_SAMPLES:
        _validate.fail(func, f"samples_per_degree must be <= {_MAX_SAMPLES}, got {spd}")
    old = tuple(d - 1 for d in cp.shape[:3])
    old_b, pinv_b = [], []
    for a in range(3):
        nodes = _nodes(spd * max(old[a], new[a]) + 1)
        old_b.append(_bernstein(old[a], nodes))
        pinv_b.append(np.linalg.pinv(_bernstein(new[a], nodes)))
    grid = np.einsum("ia,jb,kc,abcd->ijkd", *old_b, cp, optimize=True)
    return np.einsum("ai,bj,ck,ijkd->abcd", *pinv_b, grid, optimize=True)


# ---------------------------------------------------------------------------------- physics

def simulate_springs(targets, dt, mass=1.0, stiffness=50.0, damping=5.0, gravity=(0.0, 0.0, 0.0),
                     substeps=4, initial=None):
    """Damped springs pulling control points to animated targets (SPEC.md section 5, (c)).

    The third way of animating FFDs in SPEC.md section 5: control points as the result of a
    physical simulation.

    ``targets`` ``(F, K, 3)``: where each of K control points would be at each of F frames
    (keyframed or rest positions, world space), frames ``dt`` apart. Each point follows
    ``m x'' = -k (x - target) - c (x' - target') + m g`` (``m = mass``, ``k = stiffness``,
    ``c = damping``, ``g = gravity``), integrated with semi-implicit (symplectic) Euler,
    ``v += h a(x, v); x += h v``, with ``substeps`` steps ``h = dt / substeps`` per frame;
    between frames the target moves linearly (``target'`` = its per-frame velocity) and the
    force uses the target at the start of each substep. The motion starts at ``targets[0]``
    (or ``initial``, ``(K, 3)``) with the target's initial velocity
    (``(targets[1] - targets[0]) / dt``, zero for one frame). Returns a new ``(F, K, 3)``
    float64 array of positions at the frames (row 0 is the start). Deterministic: the same
    input gives bitwise the same output.

    Raises ValueError for ``mass <= 0``, negative ``stiffness`` or ``damping``, ``dt <= 0``,
    ``substeps < 1``, non-finite values, wrong shapes, and for a time step at which the
    integrator is unstable (the substep's update matrix has spectral radius > 1, e.g.
    ``h sqrt(k/m) > 2``): use more substeps.
    """
    func = "simulate_springs"
    tg = _validate.finite_array(targets, func, "targets", ndim=3)
    if tg.shape[0] < 1 or tg.shape[2] != 3:
        _validate.fail(func, f"targets must have shape (F, K, 3) with F >= 1, got {tg.shape}")
    dt = _validate.finite_scalar(dt, func, "dt")
    if not dt > 0:
        _validate.fail(func, f"dt must be > 0, got {dt!r}")
    m = _validate.finite_scalar(mass, func, "mass")
    if not m > 0:
        _validate.fail(func, f"mass must be > 0, got {m!r}")
    k = _validate.finite_scalar(stiffness, func, "stiffness", minimum=0.0)
    c = _validate.finite_scalar(damping, func, "damping", minimum=0.0)
    g = _validate.vector(gravity, func, "gravity")
    sub = _validate.count(substeps, func, "substeps")
    if sub < 1:
        _validate.fail(func, f"substeps must be >= 1, got {sub}")
    if sub > _MAX_SUBSTEPS:
        _validate.fail(func, f"substeps must be <= {_MAX_SUBSTEPS}, got {sub}")
    h = dt / sub
    # Relative motion e = x - target obeys (e, e')_(n+1) = M (e, e')_n with
    # M = [[1 - h^2 k/m, h (1 - h c/m)], [-h k/m, 1 - h c/m]]: det = 1 - h c/m,
    # trace = 2 - h^2 k/m - h c/m. Stable iff |det| <= 1 and |trace| <= 1 + det (Jury).
    det = 1.0 - h * c / m
    trace = 2.0 - h * h * k / m - h * c / m
    eps = 1e-12
    if not (math.isfinite(det) and math.isfinite(trace)) or abs(det) > 1.0 + eps \
            or abs(trace) > 1.0 + det + eps:
        _validate.fail(
            func,
            f"unstable time step: h = dt/substeps = {h:g} is too large for stiffness {k:g}, "
            f"damping {c:g} and mass {m:g} (need h*sqrt(k/m) <= 2 and h*c/m <= 2); "
            f"increase substeps",
        )
    n_frames, n_pts = tg.shape[:2]
    if initial is None:
        x = tg[0].copy()
    else:
        x = _validate.as_array(initial, func, "initial")
        if x.shape != (n_pts, 3):
            _validate.fail(func, f"initial must have shape ({n_pts}, 3), got {x.shape}")
        x = _validate.finite_array(x, func, "initial").copy()
    with np.errstate(over="ignore", invalid="ignore"):      # overflow: checked below
        out = _springs(tg, x, dt, sub, h, k / m, c / m, g)
    if not np.isfinite(out).all():
        _validate.fail(func, "the simulation overflowed (values too large)")
    return out


def _springs(tg, x, dt, sub, h, k_m, c_m, g):
    n_frames, n_pts = tg.shape[:2]
    v = (tg[1] - tg[0]) / dt if n_frames > 1 else np.zeros((n_pts, 3))
    out = np.empty(tg.shape, dtype=np.float64)
    out[0] = x
    for f in range(n_frames - 1):
        start, vel = tg[f], (tg[f + 1] - tg[f]) / dt
        for j in range(sub):
            target = start + (j / sub) * (tg[f + 1] - start)
            acc = -k_m * (x - target) - c_m * (v - vel) + g
            v = v + h * acc
            x = x + h * v
        out[f + 1] = x
    return out
