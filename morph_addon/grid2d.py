# SPDX-License-Identifier: GPL-3.0-or-later
"""Two-dimensional grid deformation (techniques §2).

A grid of ``counts = (nx, ny)`` cells with origin ``O = (ox, oy)`` and cell size
``h = (hx, hy)`` is axis-aligned at rest, so local -> global is a scale plus a translation::

    G_ij = O + (i hx, j hy)            i = 0..nx, j = 0..ny        (the rest grid)
    (a, b) = ((x - ox) / hx, (y - oy) / hy)                        (local coordinates)
    cell = (floor(a), floor(b)),  (u, v) = (a, b) - cell           (in-cell coordinates)

After the user moves the grid vertices ``P_ij`` every point is rebuilt by bilinear
interpolation in its cell, with ``P00 = P_(i,j)`` the cell corner with the smallest
coordinates, ``u`` along the grid's first axis and ``v`` along its second (techniques §2,
**Decision**: the equations, not the source's weights, are authoritative)::

    P_u0 = (1 - u) P00 + u P10
    P_u1 = (1 - u) P01 + u P11
    P_uv = (1 - v) P_u0 + v P_u1

Worked example (techniques §2): origin (20, 12), unit cells, point (25.6, 14.7) has local
coordinates (5.6, 2.7), cell (5, 2) and ``(u, v) = (0.6, 0.7)``.

Grids are arrays of shape ``(nx + 1, ny + 1, 2)`` indexed ``[i, j]`` (``i`` along x). Cell
borders and points outside the grid follow the rules documented in :func:`bind`. An optional
Catmull-Rom bicubic reconstruction is offered by :func:`deform` (``method="bicubic"``); the
bilinear one of techniques §2 is the default. Every function returns NEW float64 arrays (float32,
float64 and integer inputs are accepted), never modifies its inputs, and raises
``ValueError("<function>: <problem>")`` for bad input.
"""

import numbers

import numpy as np

from . import _validate

__all__ = [
    "METHODS",
    "MAX_COUNT",
    "MAX_VERTICES",
    "GridBinding",
    "rest_grid",
    "bind",
    "deform",
]

METHODS = ("bilinear", "bicubic")
"""Reconstruction methods of :func:`deform`; ``"bilinear"`` is techniques §2's."""

MAX_COUNT = 1 << 20
"""Largest number of cells along one grid axis (keeps every index far inside int64)."""

MAX_VERTICES = 1 << 26
"""Largest number of vertices ``(nx + 1)(ny + 1)`` of a grid made by :func:`rest_grid` (1 GiB)."""

# Points per block of the bicubic gather (bounds its temporary memory to ~16 MB).
_CHUNK = 1 << 16


# ------------------------------------------------------------------------------- validation

def _counts(value, func, name="counts"):
    """Two cell counts ``(nx, ny)``, integers in ``1..MAX_COUNT``."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        _validate.fail(func, f"{name} must be a pair (nx, ny) of positive integers, "
                             f"got {value!r}")
    try:
        items = list(value)
    except TypeError:
        _validate.fail(func, f"{name} must be a pair (nx, ny) of positive integers, "
                             f"got {value!r}")
    if len(items) != 2:
        _validate.fail(func, f"{name} must have 2 entries (nx, ny), got {len(items)}")
    out = []
    for axis, item in enumerate(items):
        if isinstance(item, (bool, np.bool_)) or not isinstance(item, (numbers.Integral,
                                                                        np.integer)):
            _validate.fail(func, f"{name}[{axis}] must be a positive integer, got {item!r}")
        item = int(item)
        if item < 1:
            _validate.fail(func, f"{name}[{axis}] must be >= 1 (a grid needs at least one "
                                 f"cell per axis), got {item}")
        if item > MAX_COUNT:
            _validate.fail(func, f"{name}[{axis}] must be <= {MAX_COUNT}, got {item}")
        out.append(item)
    return tuple(out)


def _cell_size(value, func, name="cell_size"):
    """A positive finite scalar or pair -> float64 ``(2,)``."""
    arr = _validate.as_array(value, func, name)
    if arr.ndim == 0:
        arr = np.array([arr, arr])
    if arr.shape != (2,):
        _validate.fail(func, f"{name} must be a number or a pair (hx, hy), got shape "
                             f"{arr.shape}")
    arr = _validate.vector(arr, func, name, dim=2)
    if not (arr > 0).all():
        _validate.fail(func, f"{name} must be > 0, got {tuple(arr.tolist())}")
    return arr


def _frame(origin, cell_size, counts, func):
    o = _validate.vector(origin, func, "origin", dim=2)
    h = _cell_size(cell_size, func)
    n = _counts(counts, func)
    with np.errstate(over="ignore", invalid="ignore"):
        far = o + h * np.array(n, dtype=np.float64)
    if not np.isfinite(far).all():
        _validate.fail(func, "the grid is too large (origin + counts * cell_size overflows)")
    return o, h, n


def _grid(value, counts, func, name="grid"):
    """Validated float64 grid vertices ``(nx + 1, ny + 1, 2)``."""
    arr = _validate.as_array(value, func, name)
    want = (counts[0] + 1, counts[1] + 1, 2)
    if arr.dtype.kind not in "iuf":
        if arr.dtype.kind == "b":
            _validate.fail(func, f"{name} must be numeric, got a boolean array")
        _validate.fail(func, f"{name} must be real numbers, got dtype {arr.dtype}")
    if arr.shape != want:
        _validate.fail(func, f"{name} must have shape {want} for counts {counts}, "
                             f"got {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not np.isfinite(arr).all():
        _validate.fail(func, f"{name} contains NaN or infinite values")
    return arr


# ---------------------------------------------------------------------------------- binding

class GridBinding:
    """Points bound to a grid: integer cells and in-cell coordinates (techniques §2).

    ``GridBinding(cell, uv, counts)``: ``cell`` ``(N, 2)`` integers with
    ``0 <= cell[:, a] < counts[a]``, ``uv`` ``(N, 2)`` finite in-cell coordinates ``(u, v)``
    (in ``[0, 1]`` inside the grid, beyond it for extrapolated points; see :func:`bind`),
    ``counts = (nx, ny)``. Usually made by :func:`bind`; the constructor lets a binding
    stored elsewhere (e.g. as mesh attributes) be rebuilt. The arrays are copied.

    Attributes (read-only arrays): ``cell`` (N, 2) int64, ``uv`` (N, 2) float64, ``counts``,
    ``n_points`` and ``inside`` (N,) bool: ``0 <= u, v <= 1``, i.e. the point lies in the grid
    (``False`` marks extrapolated points).
    """

    def __init__(self, cell, uv, counts):
        func = "GridBinding"
        n = _counts(counts, func)
        c = _validate.as_array(cell, func, "cell")
        if c.ndim != 2 or c.shape[1] != 2:
            _validate.fail(func, f"cell must have shape (N, 2), got {c.shape}")
        if c.size == 0 and c.dtype.kind in "iuf":
            c = c.astype(np.int64)
        if c.dtype.kind not in "iu":
            _validate.fail(func, f"cell must be integers, got dtype {c.dtype}")
        if c.size and ((c < 0).any() or (c >= np.array(n)).any()):
            _validate.fail(func, f"cell indices must satisfy 0 <= cell[:, a] < counts[a] "
                                 f"= {n}")
        w = _validate.points(uv, func, "uv", dim=2)
        if w.shape[0] != c.shape[0]:
            _validate.fail(func, f"uv has {w.shape[0]} rows but cell has {c.shape[0]}")
        self._set(c.astype(np.int64), np.array(w, dtype=np.float64), n)

    @classmethod
    def _make(cls, cell, uv, counts):
        obj = cls.__new__(cls)
        obj._set(cell, uv, counts)
        return obj

    def _set(self, cell, uv, counts):
        self._cell = _validate.frozen(cell)
        self._uv = _validate.frozen(uv)
        self._counts = counts
        self._per_frame = None

    def _frame_arrays(self):
        """What every bilinear frame reads, made once: the flat cell index ``i ny + j`` and
        ``u``, ``v`` as contiguous rows (24 bytes per point)."""
        if self._per_frame is None:
            u = np.ascontiguousarray(self._uv[:, 0])
            v = np.ascontiguousarray(self._uv[:, 1])
            flat = self._cell[:, 0] * self._counts[1] + self._cell[:, 1]
            self._per_frame = (flat, u, v)
        return self._per_frame

    cell = property(lambda self: self._cell,
                    doc="(N, 2) int64 cell indices (i, j) (techniques §2), read-only.")
    uv = property(lambda self: self._uv,
                  doc="(N, 2) float64 in-cell coordinates (u, v) (techniques §2).")
    counts = property(lambda self: self._counts,
                      doc="Cells per axis (nx, ny) (techniques §2).")
    n_points = property(lambda self: self._cell.shape[0],
                        doc="Number of bound points (techniques §2).")

    @property
    def inside(self):
        """(N,) bool, ``0 <= u, v <= 1``: inside the grid, not extrapolated (techniques §2)."""
        return ((self._uv >= 0.0) & (self._uv <= 1.0)).all(axis=1)

    def __repr__(self):
        return f"GridBinding(n_points={self.n_points}, counts={self._counts})"


# ------------------------------------------------------------------------------ functions

def rest_grid(origin, cell_size, counts):
    """The undeformed grid ``G_ij = O + (i hx, j hy)`` (techniques §2).

    Axis-aligned, so local -> global is a scale plus a translation. ``origin``: ``(2,)``;
    ``cell_size``: a positive number or a pair ``(hx, hy)``; ``counts = (nx, ny)``: positive
    integers (cells per axis, at most ``MAX_COUNT``, and at most ``MAX_VERTICES`` grid
    vertices in all). Returns a new float64 array of shape
    ``(nx + 1, ny + 1, 2)``, ``[i, j]`` with ``i`` along the first axis (x).
    """
    func = "rest_grid"
    o, h, n = _frame(origin, cell_size, counts, func)
    if (n[0] + 1) * (n[1] + 1) > MAX_VERTICES:
        _validate.fail(func, f"a grid of {n[0]} x {n[1]} cells has more than MAX_VERTICES = "
                             f"{MAX_VERTICES} vertices")
    try:
        out = np.empty((n[0] + 1, n[1] + 1, 2), dtype=np.float64)
    except MemoryError:
        _validate.fail(func, f"not enough memory for a grid of {n[0]} x {n[1]} cells")
    out[..., 0] = (o[0] + h[0] * np.arange(n[0] + 1, dtype=np.float64))[:, None]
    out[..., 1] = (o[1] + h[1] * np.arange(n[1] + 1, dtype=np.float64))[None, :]
    return out


def bind(points, origin, cell_size, counts):
    """Bind 2-D points to a rest grid: cell and in-cell coordinates (techniques §2).

    Local coordinates ``(a, b) = ((x - ox) / hx, (y - oy) / hy)``; the cell is
    ``(i, j) = (floor(a), floor(b))`` clamped to ``0..nx-1`` and ``0..ny-1``, and
    ``(u, v) = (a - i, b - j)``. Example: origin (20, 12), unit cells, point (25.6, 14.7)
    -> cell (5, 2), uv (0.6, 0.7).

    * Interior cell borders: ``floor`` decides, so a point on the line between cells ``i - 1``
      and ``i`` belongs to cell ``i`` with ``u = 0`` (both cells give the same position, the
      choice only has to be consistent). The last grid line belongs to the last cell
      (``u = 1`` or ``v = 1``).
    * Points outside the grid: the cell index is clamped to the border cell and ``(u, v)``
      is NOT clamped, so the point is extrapolated with the bilinear formula of that border
      cell (``u < 0`` or ``u > 1``, likewise ``v``). The resulting map is continuous
      everywhere (across the grid's border and between the outside strips of neighbouring
      border cells), so nothing jumps when a border grid point moves, and the rest grid
      reproduces outside points too. Far outside, moves of the border points are amplified
      linearly with the distance (``inside`` tells which points are extrapolated).

    ``points``: ``(N, 2)``; ``origin``: ``(2,)``; ``cell_size``: a positive number or
    ``(hx, hy)``; ``counts = (nx, ny)``, positive integers. Returns a :class:`GridBinding`.
    """
    func = "bind"
    p = _validate.as_f64(_validate.points(points, func, "points", dim=2))
    o, h, n = _frame(origin, cell_size, counts, func)
    with np.errstate(over="ignore", invalid="ignore"):
        local = (p - o) / h
    if not np.isfinite(local).all():
        _validate.fail(func, "local grid coordinates overflow (points too far from the grid "
                             "for this cell size)")
    top = np.array(n, dtype=np.float64) - 1.0
    cell_f = np.clip(np.floor(local), 0.0, top)
    uv = local - cell_f
    return GridBinding._make(cell_f.astype(np.int64), uv, n)


def _catmull_rom(t):
    """Catmull-Rom weights for the neighbours ``-1, 0, 1, 2`` at ``t``, shape ``(N, 4)``.

    For ``t`` outside ``[0, 1]`` the weights are continued linearly from the nearest end
    ``t0 = clip(t, 0, 1)``: ``w(t0) + (t - t0) w'(t0)`` (value and slope of the cell edge).
    """
    t0 = np.clip(t, 0.0, 1.0)
    t2 = t0 * t0
    t3 = t2 * t0
    w = np.stack((-t3 + 2.0 * t2 - t0,
                  3.0 * t3 - 5.0 * t2 + 2.0,
                  -3.0 * t3 + 4.0 * t2 + t0,
                  t3 - t2), axis=1)
    slope = np.stack((-3.0 * t2 + 4.0 * t0 - 1.0,
                      9.0 * t2 - 10.0 * t0,
                      -9.0 * t2 + 8.0 * t0 + 1.0,
                      3.0 * t2 - 2.0 * t0), axis=1)
    return 0.5 * (w + (t - t0)[:, None] * slope)


def _pad(grid):
    """The grid with one ring of phantom points, linearly extrapolated (axis 0, then 1)."""
    g = np.concatenate((2.0 * grid[:1] - grid[1:2], grid, 2.0 * grid[-1:] - grid[-2:-1]),
                       axis=0)
    return np.concatenate((2.0 * g[:, :1] - g[:, 1:2], g, 2.0 * g[:, -1:] - g[:, -2:-1]),
                          axis=1)


_BILINEAR_BLOCK = 8192


def _bilinear(binding, grid):
    """``P_uv = (1 - v) ((1 - u) P00 + u P10) + v ((1 - u) P01 + u P11)`` per point, in
    that order of operations: each cell's four corners as one row of a table, gathered
    once per block of points, then the formula on contiguous rows."""
    flat, u, v = binding._frame_arrays()
    nx, ny = binding.counts
    corners = np.concatenate((grid[:-1, :-1], grid[1:, :-1], grid[:-1, 1:], grid[1:, 1:]),
                             axis=2).reshape(nx * ny, 8)          # P00, P10, P01, P11
    n = flat.shape[0]
    out = np.empty((n, 2), dtype=np.float64)
    gathered = np.empty((min(n, _BILINEAR_BLOCK), 8), dtype=np.float64)
    a = np.empty(min(n, _BILINEAR_BLOCK), dtype=np.float64)
    b = np.empty_like(a)
    one_minus_u = np.empty_like(a)
    one_minus_v = np.empty_like(a)
    for lo in range(0, n, _BILINEAR_BLOCK):
        hi = min(n, lo + _BILINEAR_BLOCK)
        m = hi - lo
        g = gathered[:m]
        np.take(corners, flat[lo:hi], axis=0, out=g)
        bu, bv = u[lo:hi], v[lo:hi]
        bomu = np.subtract(1.0, bu, out=one_minus_u[:m])
        bomv = np.subtract(1.0, bv, out=one_minus_v[:m])
        pa, pb = a[:m], b[:m]
        for k in range(2):
            np.multiply(bomu, g[:, k], out=pa)               # p_u0 = (1-u) P00 + u P10
            pa += bu * g[:, 2 + k]
            np.multiply(bomu, g[:, 4 + k], out=pb)           # p_u1 = (1-u) P01 + u P11
            pb += bu * g[:, 6 + k]
            pa *= bomv                                       # (1-v) p_u0 + v p_u1
            pb *= bv
            np.add(pa, pb, out=out[lo:hi, k])
    return out


def _bicubic(cell, uv, grid):
    padded = _pad(grid)
    offsets = np.arange(4)
    out = np.empty(uv.shape, dtype=np.float64)
    for a in range(0, uv.shape[0], _CHUNK):
        b = min(uv.shape[0], a + _CHUNK)
        wu = _catmull_rom(uv[a:b, 0])
        wv = _catmull_rom(uv[a:b, 1])
        # padded index of neighbour -1 of cell i is i (the ring shifts indices by one)
        ii = cell[a:b, 0, None] + offsets
        jj = cell[a:b, 1, None] + offsets
        patch = padded[ii[:, :, None], jj[:, None, :]]          # (n, 4, 4, 2)
        out[a:b] = np.einsum("na,nb,nabk->nk", wu, wv, patch)
    return out


def deform(binding, grid, method="bilinear"):
    """Rebuild bound points from moved grid vertices (techniques §2).

    ``method="bilinear"`` (default, techniques §2's): with ``(i, j) = binding.cell`` and
    ``(u, v) = binding.uv``, ``P00 = grid[i, j]`` (the corner with the smallest coordinates
    at rest), ``P10 = grid[i+1, j]``, ``P01 = grid[i, j+1]``, ``P11 = grid[i+1, j+1]``::

        P_u0 = (1 - u) P00 + u P10
        P_u1 = (1 - u) P01 + u P11
        P_uv = (1 - v) P_u0 + v P_u1

    i.e. weights ``(1-u)(1-v)`` on P00, ``u(1-v)`` on P10, ``(1-u)v`` on P01 and ``uv`` on P11.
    Extrapolated points (outside the grid at binding) use the same formula with their
    unclamped ``(u, v)``, see :func:`bind`.

    ``method="bicubic"``: the tensor-product Catmull-Rom spline through the grid vertices,
    ``P = sum_a sum_b w_a(u) w_b(v) P_(i+a, j+b)`` for ``a, b = -1..2`` with
    ``w_-1(t) = (-t^3 + 2t^2 - t)/2``, ``w_0 = (3t^3 - 5t^2 + 2)/2``,
    ``w_1 = (-3t^3 + 4t^2 + t)/2``, ``w_2 = (t^3 - t^2)/2``. It interpolates the grid
    vertices, is C1 across cell borders, and uses phantom vertices beyond the grid's border
    extrapolated linearly (``P_-1 = 2 P_0 - P_1``, likewise at the other end and along the
    second axis), so an undeformed (or any affinely moved) grid is reproduced exactly.
    Extrapolated points (``u`` or ``v`` outside ``[0, 1]``) continue the spline linearly
    across the grid's border: each axis's weights become ``w(t0) + (t - t0) w'(t0)`` with
    ``t0 = clip(t, 0, 1)`` (value plus slope at the border), which keeps the map C1 there,
    reproduces affine grids and avoids the cubic growth of a polynomial extrapolation.

    ``binding``: a :class:`GridBinding`; ``grid``: ``(nx + 1, ny + 1, 2)`` matching
    ``binding.counts``. Returns a new ``(N, 2)`` float64 array. The rest grid
    (:func:`rest_grid` with the binding's origin, cell size and counts) reproduces every point
    to float64 rounding, with both methods.
    """
    func = "deform"
    if not isinstance(binding, GridBinding):
        _validate.fail(func, f"binding must be a GridBinding, got {type(binding).__name__}")
    _validate.choice(method, METHODS, func, "method")
    g = _grid(grid, binding.counts, func)
    with np.errstate(over="ignore", invalid="ignore"):
        if method == "bilinear":
            out = _bilinear(binding, g)
        else:
            out = _bicubic(binding.cell, binding.uv, g)
    if not _validate.all_finite(out):
        _validate.fail(func, "deformed points overflow (grid or uv values too large)")
    return out
