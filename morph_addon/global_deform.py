# SPDX-License-Identifier: GPL-3.0-or-later
"""Global deformations ``p' = M(p) p`` (techniques §4): taper, twist, bend, matrix fields.

All functions take an ``(N, 3)`` coordinate array and return a NEW array of the same shape
(float32 in -> float32 out, float64 in -> float64 out, integer in -> float64 out); the input is
never modified. float32 input is computed in float32 (its trigonometry is many times faster,
as for Blender's own float32 modifiers), anything else in float64. Bad input raises ValueError.

For points deformed again and again with new parameters (an animation), :class:`Binding`
validates them and prepares what depends on them alone (the axis coordinate, its runs of
equal values, its extent) once; its ``taper``, ``twist`` and ``bend`` give the same arrays
as the functions, bit for bit.
"""

import numpy as np

from . import _validate, parallel

__all__ = ["taper", "twist", "bend", "matrix_field", "Binding"]


def _other_axes(axis):
    """The two axes other than ``axis`` in cyclic (right-handed) order."""
    return (axis + 1) % 3, (axis + 2) % 3


def _dtype_limits(lim, dtype):
    """Clamp limits (possibly infinite or beyond float32) into the range of ``dtype``: the
    same clamp for every representable coordinate, and no overflowing cast in ``np.clip``."""
    big = float(np.finfo(dtype).max)
    return max(lim[0], -big), min(lim[1], big)


# -- evaluation machinery -----------------------------------------------------------
# The three deformations change two coordinates by functions of one (the axis coordinate)
# and the coordinates themselves. They run in slices of rows (split over threads by
# parallel.run_chunks, each slice in cache-sized blocks): the columns are copied into
# contiguous buffers (numpy's fast loops need contiguous operands; (N, 3) columns are
# strided), the maths runs in place on them and the results are copied into the output's
# columns. The per-value functions (trigonometry) are evaluated once per run of equal
# axis coordinates when the mesh has few such runs (grids and ring-ordered meshes such as
# UV spheres and cylinders hold each row or ring's coordinate in consecutive vertices);
# runs of one length then make blocks of whole runs (_Points.run_blocks), worked on as
# (runs, length) views with each run's values broadcast, split over threads only for
# large inputs (_MIN_CHUNK_RUN_BLOCKS); the other per-run evaluations stay on one thread.
_BLOCK = 32768          # rows per block (about: a block of whole runs holds one run at least)
_MIN_CHUNK = 65536      # rows per thread at least (smaller calls run in one thread)
_RUNS_FRACTION = 16     # per-run evaluation when the runs are at most 1/16 of the rows
# Blocks of whole runs of one length (see _Points.run_blocks) are used when there are at
# most one per this many rows (more, shorter blocks would cost more calls than they save).
_ROWS_PER_RUN_BLOCK = 4096
# Rows per thread at least for blocks of whole runs: their rows are a few products each,
# and a second thread pays only on large inputs (measured with bench/global_core.py-style
# runs, stood-up grid, two threads against one: at 1M rows taper 0.70x, twist 0.77x, bend
# 0.9x the time; at 262k bend 1.1x, the others within 10%).
_MIN_CHUNK_RUN_BLOCKS = 262144
# Rows per block when the work is split between threads: each numpy call of a thread then
# works on more rows, and the threads wait less for each other to hand over the interpreter
# (plain Python, 1M rows on two threads, blocks of 131072 against 32768 rows: stood-up grid
# taper 1.41 / 1.57 ms, twist 1.27 / 1.80, bend 3.06 / 4.37; random points 3.8 / 5.9,
# 3.9 / 5.5, 10.2 / 13.5; on one thread the shorter blocks, kept in the core's cache, win).
_THREADED_BLOCK = 131072


class _Points:
    """Validated working points ``p`` (float32 or float64) and what the deformations along
    axis ``ax`` derive from them alone, made when first needed: the axis coordinate as a
    contiguous column, its runs of equal consecutive values (when there are few) and its
    extent."""

    def __init__(self, p, ax):
        self.p = p
        self.ax = ax
        self._column = self._runs = self._extent = self._bound = None
        self._run_blocks = {}       # rows per block -> blocks of whole runs (run_blocks)
        self._pieces = {}           # (start, stop) of a block -> its runs (per_value)

    def column(self):
        if self._column is None:
            self._column = np.ascontiguousarray(self.p[:, self.ax])
        return self._column

    def runs(self):
        """``(starts, lengths)`` of the runs of equal consecutive axis values when they are
        at most 1/``_RUNS_FRACTION`` of the rows, else ``()``."""
        if self._runs is None:
            self._runs = ()
            v = self.column()
            m = v.shape[0]
            # (the first eighth of the rows first: as many changes there as allowed in all
            # of them means no runs, told at an eighth of the cost, e.g. along a grid's rows)
            head = m // 8
            if m >= 2 * _RUNS_FRACTION and (
                    int(np.count_nonzero(v[1:head] != v[:head - 1])) + 1) * _RUNS_FRACTION <= m:
                change = v[1:] != v[:-1]
                runs = int(np.count_nonzero(change)) + 1
                if runs * _RUNS_FRACTION <= m:
                    starts = np.empty(runs + 1, dtype=np.intp)
                    starts[0] = 0
                    starts[1:runs] = np.flatnonzero(change)
                    starts[1:runs] += 1
                    starts[runs] = m
                    self._runs = (starts, starts[1:] - starts[:-1])
        return self._runs

    def run_blocks(self, size=None):
        """Blocks of whole runs of one length, ``[_Block]`` covering the rows in order, of
        about ``size`` rows each (None: ``_BLOCK``), or ``()`` (no runs, or they would make
        too many blocks). A grid's rows or a UV sphere's rings are runs of one length: a
        block of ``r`` runs of ``L`` rows is then an ``(r, L)`` view, each run's value
        broadcast over its row of the view (no per-row copy of the values)."""
        size = _BLOCK if size is None else int(size)
        if size not in self._run_blocks:
            self._run_blocks[size] = ()
            runs = self.runs()
            if runs:
                starts, lengths = runs
                # groups of consecutive runs of equal length: [g[i], g[i + 1]), each in
                # blocks of at most ``steps`` runs (about ``size`` rows, one run at least)
                change = np.flatnonzero(lengths[1:] != lengths[:-1]) + 1
                groups = np.concatenate(([0], change, [lengths.shape[0]]))
                steps = np.maximum(1, size // lengths[groups[:-1]])
                count = int((-(-np.diff(groups) // steps)).sum())
                # (counted before any is made: many short groups give none, and cheaply)
                if count * _ROWS_PER_RUN_BLOCK <= self.p.shape[0]:
                    blocks = []
                    for g0, g1, step in zip(groups[:-1].tolist(), groups[1:].tolist(),
                                            steps.tolist()):
                        length = int(lengths[g0])
                        for first in range(g0, g1, step):
                            last = min(g1, first + step)
                            blocks.append(_Block(slice(int(starts[first]), int(starts[last])),
                                                 (last - first, length), first, last))
                    self._run_blocks[size] = tuple(blocks)
        return self._run_blocks[size]

    def extent(self):
        """``(min, max)`` of the axis coordinate (floats)."""
        if self._extent is None:
            v = self.column()
            self._extent = (float(v.min()), float(v.max()))
        return self._extent

    def reach(self, clamp=None):
        """The largest ``|axis coordinate|`` once clamped into ``clamp = (lo, hi)`` (None:
        not clamped), from the extent (a float; 0 for no points)."""
        if self.p.shape[0] == 0:
            return 0.0
        ends = self.extent()
        if clamp is not None:
            ends = tuple(min(max(z, clamp[0]), clamp[1]) for z in ends)
        return max(abs(ends[0]), abs(ends[1]))

    def bound(self):
        """The largest ``|coordinate|`` (a float)."""
        if self._bound is None:
            self._bound = max(float(self.p.max()), -float(self.p.min())) if self.p.size else 0.0
        return self._bound

    def per_value(self, fn):
        """``(values, per_run)``: ``values(block)`` is ``fn(axis coordinates of the block's
        rows)`` (a tuple of arrays, one value per row, or per run for a block of whole runs:
        see below). With few runs ``fn`` is evaluated once per run, here and now for every
        run (``per_run``: that tuple, one value per run; None without runs), and ``values``
        repeats each run's values over its rows in the block, or for a block of whole runs
        of one length (:meth:`run_blocks`) gives them as a column ``(r, 1)`` that
        broadcasts over its ``(r, L)`` view."""
        runs = self.runs()
        column = self.column()
        if not runs:
            return (lambda block: fn(column[block.rows])), None
        starts, lengths = runs
        once = fn(column[starts[:-1]])
        pieces = self._pieces

        def values(block):
            if block.shape is not None:
                return tuple(a[block.first:block.last, None] for a in once)
            rows = block.rows
            key = (rows.start, rows.stop)
            piece = pieces.get(key)
            if piece is None:        # the runs in these rows (the same rows every frame)
                first = int(np.searchsorted(starts, rows.start, side="right")) - 1
                last = int(np.searchsorted(starts, rows.stop, side="left"))
                counts = lengths[first:last].copy()
                counts[0] -= rows.start - starts[first]
                counts[-1] -= starts[last] - rows.stop
                piece = pieces[key] = (first, last, counts)
            first, last, counts = piece
            return tuple(a[first:last].repeat(counts) for a in once)

        return values, once


class _Block:
    """Rows ``rows`` (a slice) of the points evaluated together; for a block of whole runs
    of one length (:meth:`_Points.run_blocks`) ``shape`` is ``(r, L)`` and the runs are
    ``first:last``, else ``shape`` is None. ``view(x)``: a column ``x`` of the block's rows
    (1-D) as the block's shape (a view: writing it writes ``x``)."""

    __slots__ = ("rows", "shape", "first", "last")

    def __init__(self, rows, shape=None, first=0, last=0):
        self.rows, self.shape, self.first, self.last = rows, shape, first, last

    def view(self, x):
        return x if self.shape is None else x.reshape(self.shape)


def _run(pts, out, block_fn):
    """Run ``block_fn(block)`` over the blocks of whole runs of the points ``pts`` (a
    :class:`_Points`; :meth:`_Points.run_blocks`, on threads from ``_MIN_CHUNK_RUN_BLOCKS``
    rows a thread) when it has them, else over blocks of rows (on threads for large arrays,
    at most :func:`_workers`); split between threads, in blocks of ``_THREADED_BLOCK``
    rows. ``block_fn`` writes ``out[block.rows]`` and returns whether that part is finite."""
    n = pts.p.shape[0]
    split = parallel.threads_for() > 1 and n >= 2 * _MIN_CHUNK_RUN_BLOCKS
    # (the longer blocks exist wherever the default ones do, as there are fewer of them;
    # when only the default ones exist, they are used: a block function may need whole runs
    # whenever run_blocks() has them)
    blocks = (split and pts.run_blocks(_THREADED_BLOCK)) or pts.run_blocks()
    workers = _workers(pts)
    step = (_THREADED_BLOCK if parallel.threads_for(workers) > 1 and n >= 2 * _MIN_CHUNK
            else _BLOCK)

    # (numpy's error state is per thread: each slice sets it where it runs; an overflow is
    # found by the finiteness checks and reported as a ValueError, never as a warning)
    def chunk(sl):
        ok = True
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for lo in range(sl.start, sl.stop, step):
                ok &= bool(block_fn(_Block(slice(lo, min(lo + step, sl.stop)))))
        return ok

    def some(sl):
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return all([bool(block_fn(block)) for block in blocks[sl]])

    if blocks:
        rows = max(1, n // len(blocks))         # per block, about
        per = max(1, _MIN_CHUNK_RUN_BLOCKS // rows)
        return all(parallel.run_chunks(some, len(blocks), per))
    return all(parallel.run_chunks(chunk, n, _MIN_CHUNK, workers=workers))


def _workers(pts):
    """Threads for the row-block path of a deformation whose per-value maths runs per row
    or per run: with the values made once per run (repeated over the rows), each row is a
    few products, and a second thread only waits for the interpreter (measured:
    bench/global_core.py). Blocks of whole runs have their own rule (:func:`_run`)."""
    return 1 if pts.runs() else None


def _finish(out, ok, func, dtype):
    if not ok:
        _validate.fail(func, f"result is not finite (overflow: coordinates or parameters too "
                             f"large for {out.dtype})")
    return out.astype(dtype, copy=False)


def _column(p, rows, axis):
    # Always a copy (the callers work on it in place): ascontiguousarray would return a
    # view of a one-row block, which counts as contiguous.
    return p[rows, axis].copy()


def _all_finite(*arrays):
    return all(_validate.all_finite(a) for a in arrays)


def taper(co, axis=2, start_scale=1.0, end_scale=0.0, limits=None):
    """Taper along ``axis`` (techniques §4, "Taper").

    With ``z = co[:, axis]`` and ``z_c`` = z clamped into ``[zmin, zmax]``::

        s(z) = start_scale + (end_scale - start_scale) * (z_c - zmin) / (zmax - zmin)

    computed as ``(start_scale * (zmax - z_c) + end_scale * (z_c - zmin)) / (zmax - zmin)``;
    the two coordinates other than ``axis`` are multiplied by ``s(z)`` (scaling towards the
    axis line through the origin), the ``axis`` coordinate is unchanged.

    ``zmin, zmax`` are the minimum and maximum of ``co[:, axis]``, or ``limits = (lo, hi)``
    when given (then points outside keep the scale of the nearer limit).

    With the defaults (``axis=2, start_scale=1, end_scale=0, limits=None``) this is exactly the
    source's ``s(z) = (max z - z) / (max z - min z)``, ``x' = s x``, ``y' = s y``, ``z' = z``:
    the bottom keeps its size and the top shrinks to the axis. (With these defaults the
    computed form reduces to ``(zmax - z) / (zmax - zmin)`` bit for bit.)

    Raises ValueError for a degenerate extent (``zmax - zmin <= 1e-12 * max(1, |zmax|)``),
    limits with ``hi <= lo``, non-finite parameters or a bad ``axis``. An empty ``(0, 3)``
    array gives an empty result.
    """
    func = "taper"
    arr = _validate.points(co, func)
    ax = _validate.axis_index(axis, func)
    return _taper(_Points(_validate.working(arr), ax), arr.dtype, start_scale, end_scale,
                  limits)


def _taper(pts, dtype, start_scale, end_scale, limits):
    func = "taper"
    s0 = _validate.finite_scalar(start_scale, func, "start_scale")
    s1 = _validate.finite_scalar(end_scale, func, "end_scale")
    lim = _validate.interval(limits, func)
    p, ax = pts.p, pts.ax
    if p.shape[0] == 0:
        return p.copy().astype(dtype, copy=False)
    if lim is None:
        zmin, zmax = pts.extent()
    else:
        zmin, zmax = lim
    extent = zmax - zmin
    if not extent > 1e-12 * max(1.0, abs(zmax)):
        if lim is not None:
            _validate.fail(func, f"degenerate limits ({zmin!r}, {zmax!r}) along axis {ax}")
        if extent == 0.0:
            _validate.fail(func, f"degenerate extent along axis {ax} (all coordinates equal)")
        _validate.fail(func, f"degenerate extent along axis {ax} (extent {extent:g} too small)")
    a, b = _other_axes(ax)
    # Limits may lie beyond float32's range: the clamped coordinate is computed in float64
    # then (as a float64 scale, the product cast back), as before.
    clamp = None if lim is None else (zmin, zmax)
    column = pts.column()

    def scale(z):
        zc = z if clamp is None else np.clip(z.astype(np.float64), *clamp)
        # A zero scale's term adds (+-)0: skipped (the same value, up to the sign of a zero).
        if s1 == 0.0:
            s = zmax - zc
            if s0 != 1.0:
                s *= s0
        else:
            s = zc - zmin
            s *= s1
            if s0 != 0.0:
                t = zmax - zc
                t *= s0
                s += t
        s /= extent
        return s

    # |s| <= max(|start|, |end|) (a convex combination of the two): with both at most 1
    # in size nothing can overflow and the result needs no finiteness check (the scales
    # made are checked against 1: once for all the runs' values when there are runs).
    bounded = max(abs(s0), abs(s1)) <= 1.0
    values, per_run = pts.per_value(lambda z: (scale(z),))
    bounded_all = (bounded and per_run is not None
                   and float(per_run[0].max()) <= 1.0 and float(per_run[0].min()) >= -1.0)

    blocks = pts.run_blocks()

    def block(blk):
        # the scale of each row (its run's, repeated or broadcast, with few runs), the two
        # scaled coordinates written from the input, the axis coordinate copied
        (s,) = values(blk)
        rows = blk.rows
        xo, yo = blk.view(out[rows, a]), blk.view(out[rows, b])
        np.multiply(blk.view(p[rows, a]), s, out=xo, casting="unsafe")
        np.multiply(blk.view(p[rows, b]), s, out=yo, casting="unsafe")
        out[rows, ax] = column[rows]
        if bounded_all or (bounded and float(s.max()) <= 1.0 and float(s.min()) >= -1.0):
            return True
        return _all_finite(xo, yo)

    if blocks and p.flags.c_contiguous and per_run[0].dtype == p.dtype:
        # Blocks of whole runs of one length: each run's rows, all three coordinates, times
        # its scale in one product over contiguous memory (the same products), then the
        # axis coordinate copied over its scaled one (float64 scales of clamped
        # coordinates stay on the columns: converting the third column costs more).
        scales = per_run[0]

        def whole_rows(blk):
            rows = blk.rows
            shape = (blk.shape[0], 3 * blk.shape[1])
            o = out[rows].reshape(shape)
            np.multiply(p[rows].reshape(shape), scales[blk.first:blk.last, None], out=o,
                        casting="unsafe")
            out[rows, ax] = column[rows]
            return bounded_all or _all_finite(out[rows])

        block = whole_rows
    out = np.empty(p.shape, dtype=p.dtype)
    return _finish(out, _run(pts, out, block), func, dtype)


def twist(co, k, axis=2, limits=None):
    """Twist about ``axis`` with twist factor ``k`` (techniques §4, "Twist").

    ``theta = k * z`` with ``z = co[:, axis]`` (clamped into ``limits = (lo, hi)`` when given;
    either end may be infinite for a one-sided bound). For ``axis=2``, exactly as the source::

        x' = x cos(theta) - y sin(theta)
        y' = x sin(theta) + y cos(theta)
        z' = z

    For ``axis=0`` the pair ``(y, z)`` is rotated, for ``axis=1`` the pair ``(z, x)`` (cyclic,
    right-handed: a positive ``k`` turns counter-clockwise seen from the +axis side).
    ``k = 0`` is the identity.
    """
    func = "twist"
    arr = _validate.points(co, func)
    ax = _validate.axis_index(axis, func)
    return _twist(_Points(_validate.working(arr), ax), arr.dtype, k, limits)


def _twist(pts, dtype, k, limits):
    func = "twist"
    k = _validate.finite_scalar(k, func, "k")
    lim = _validate.interval(limits, func, allow_infinite=True)
    p, ax = pts.p, pts.ax
    clamp = None if lim is None else _dtype_limits(lim, p.dtype)
    a, b = _other_axes(ax)

    out = np.empty(p.shape, dtype=p.dtype)     # C order: the pair views need it
    # The rotated pair is adjacent in each row about Z (x, y) and X (y, z): one complex
    # number w = a + ib per row, and w' = w e^(i theta) is one complex product on a strided
    # complex view of the output (the same four products and two sums per row, in numpy's
    # complex loop: faster than four strided real ones). About Y the pair
    # (z, x) is not adjacent: each coordinate on its own.
    pair = _pair_view(out, a) if ax != 1 and p.shape[0] else None
    source = _pair_view(p, a) if pair is not None and p.flags.c_contiguous else None
    # A rotation keeps |w| (to rounding): with every input coordinate below half the
    # type's largest value and every angle finite (|k| times the largest clamped axis
    # coordinate, k itself in the type) the result is finite (no check of it needed).
    big = float(np.finfo(p.dtype).max) / 2.0
    safe = pts.bound() < big and abs(k) < big and abs(k) * pts.reach(clamp) < big
    column = pts.column()

    def angles(z):
        theta = np.clip(z, *clamp) if clamp is not None else z.copy()
        theta *= k
        return theta

    def cos_sin(z):
        theta = angles(z)
        return np.cos(theta), np.sin(theta, out=theta)

    def rotation(z):
        theta = angles(z)
        rot = np.empty(theta.shape, dtype=pair.dtype)
        np.cos(theta, out=rot.real)
        np.sin(theta, out=rot.imag)
        return (rot,)

    def by_columns(blk):
        rows = blk.rows
        z = column[rows]
        c, s = values(blk)
        # read the input columns and write the output's in place (no column copies)
        x, y = blk.view(p[rows, a]), blk.view(p[rows, b])
        xo, yo = blk.view(out[rows, a]), blk.view(out[rows, b])
        np.multiply(x, c, out=xo)
        t = y * s
        xo -= t                     # x' = x cos - y sin
        np.multiply(x, s, out=yo)
        np.multiply(y, c, out=t)
        yo += t                     # y' = x sin + y cos
        out[rows, ax] = z
        return _all_finite(xo, yo)

    def by_pairs(blk):
        (rot,) = values(blk)
        rows = blk.rows
        w = blk.view(pair[rows])
        if source is None:
            np.copyto(out[rows], p[rows])
            w *= rot
        else:
            # the rotated pair straight from the input, the axis coordinate copied
            np.multiply(blk.view(source[rows]), rot, out=w)
            out[rows, ax] = column[rows]
        return safe or _all_finite(w.real, w.imag)

    if pair is None:
        block, (values, _) = by_columns, pts.per_value(cos_sin)
    else:
        block, (values, _) = by_pairs, pts.per_value(rotation)
    return _finish(out, _run(pts, out, block), func, dtype)


def _pair_view(out, first):
    """Columns ``first, first + 1`` of the C-contiguous ``(N, 3)`` array ``out`` as one
    complex number per row (a strided view sharing ``out``'s memory)."""
    kind = np.complex64 if out.dtype == np.float32 else np.complex128
    return np.ndarray((out.shape[0],), dtype=kind, buffer=out,
                      offset=first * out.itemsize, strides=(out.strides[0],))


def bend(co, k, center=0.0, limits=None, axis=2, direction=0):
    """Barr's (1984) global bend (techniques §4, "bend (Barr 1984)").

    Parameters:
        co: ``(N, 3)`` coordinates.
        k: bending rate (curvature, 1 / radius) of the bent part of the spine; ``k = 0`` is the
            identity, a positive ``k`` bends the spine toward ``+direction`` (the centre of
            curvature is at ``z = 1/k``), a negative one toward ``-direction``.
        center: spine coordinate ``y0`` of the bend centre (the point that does not move).
        limits: ``(ymin, ymax)`` bounding the bent region along the spine (default unbounded;
            either end may be infinite). Outside it the object continues straight, along the
            tangent of the bent spine at the limit (rigid motion).
        axis: the spine axis (``y`` below), 0, 1 or 2.
        direction: the axis toward which the spine bends (``z`` below), different from
            ``axis``. The remaining coordinate is unchanged.

    With ``y = co[:, axis]``, ``z = co[:, direction]``, ``y_hat = clip(y, ymin, ymax)`` and
    ``theta = k (y_hat - y0)``::

        Y = -sin(theta) (z - 1/k) + y0  + cos(theta) (y - y_hat)
        Z =  cos(theta) (z - 1/k) + 1/k + sin(theta) (y - y_hat)

    It is evaluated in the algebraically equal, singularity-free form (``d = y_hat - y0``)::

        Y = [y + (sin(theta)/k - d) - (1 - cos(theta)) (y - y_hat)] - sin(theta) z
        Z = cos(theta) z + [(1 - cos(theta))/k + sin(theta) (y - y_hat)]
        cos(theta)         = 1 - (1 - cos(theta))
        sin(theta)/k       = d * sin(theta) / theta
        (1 - cos(theta))/k = d * sin(theta/2) * sin(theta/2) / (theta/2)
        1 - cos(theta)     = 2 sin(theta/2)**2

    (``sin(x)/x`` taken as 1 at ``x = 0``; where every ``|theta| < 1e-4`` the two quotients
    are their Taylor series ``d (1 - theta^2/6)`` and ``d theta/2 (1 - theta^2/12)``), which
    is numerically stable for ``k -> 0`` and exactly the identity for ``k == 0``.
    """
    func = "bend"
    arr = _validate.points(co, func)
    ax = _validate.axis_index(axis, func)
    return _bend(_Points(_validate.working(arr), ax), arr.dtype, k, center, limits, direction)


def _bend(pts, dtype, k, center, limits, direction):
    func = "bend"
    k = _validate.finite_scalar(k, func, "k")
    y0 = _validate.finite_scalar(center, func, "center")
    lim = _validate.interval(limits, func, allow_infinite=True)
    p, ax = pts.p, pts.ax
    dr = _validate.axis_index(direction, func, "direction")
    if dr == ax:
        _validate.fail(func, f"direction must differ from axis (both are {ax})")
    if k == 0.0 or p.shape[0] == 0:
        return p.copy().astype(dtype, copy=False)
    clamp = None if lim is None else _dtype_limits(lim, p.dtype)
    # Where every |theta| is tiny the quotients are their series (as k -> 0 the plain
    # quotient would lose theta's precision to underflow).
    with np.errstate(over="ignore", invalid="ignore"):
        y_min, y_max = pts.extent()
        reach = max(abs(y_max - y0), abs(y_min - y0))
        if clamp is not None:
            reach = min(reach, max(abs(clamp[0] - y0), abs(clamp[1] - y0)))
    tiny = abs(k) * reach < 1e-4
    other = 3 - ax - dr
    # With B the largest |coordinate| and H the largest |y_hat| (y clamped into the limits):
    # |d| <= H + |y0|, |y - y_hat| <= B + H, |sin|, |cos| <= 1 and the quotients
    # (sin theta)/k, (1 - cos theta)/k at most |d| in size, so every term is at most a few
    # times B + H + |y0|; with that and |k| times it far below the type's largest value
    # (theta finite) the result is finite: no check needed.
    size = pts.bound() + pts.reach(clamp) + abs(y0)
    limit = float(np.finfo(p.dtype).max) / 16.0
    # (k itself must fit the type too: the products with k run in it)
    finite = size < limit and abs(k) < limit and abs(k) * size < limit

    def spine(yv):
        yh = np.clip(yv, *clamp) if clamp is not None else yv
        d = yh - y0
        theta = d * k
        half = theta * 0.5
        s = np.sin(theta)
        h = np.sin(half)
        if tiny:
            t2 = theta * theta
            sin_k = t2 / -6.0
            sin_k += 1.0
            sin_k *= d                              # sin(theta)/k
            omc_k = t2 / -12.0
            omc_k += 1.0
            omc_k *= half
            omc_k *= d                              # (1 - cos(theta))/k
        else:
            # theta 0, or so small (subnormal) that theta/2 is 0: the quotients' limits
            zero = half == 0.0
            some_zero = bool(zero.any())
            safe = theta.copy()
            if some_zero:
                np.copyto(safe, 1.0, where=zero)
            sin_k = s / safe
            sin_k *= d
            safe *= 0.5
            omc_k = h / safe
            omc_k *= h
            omc_k *= d
            if some_zero:
                np.copyto(sin_k, d, where=zero)     # d sin(theta)/theta -> d
                np.copyto(omc_k, 0.0, where=zero)   # d sin^2(theta/2)/(theta/2) -> 0
        omc = h * h
        omc *= 2.0                                  # 1 - cos(theta)
        sin_k -= d                                  # sin(theta)/k - d
        if clamp is None:
            return s, omc, sin_k, omc_k
        return s, omc, sin_k, omc_k, yv - yh

    def terms(yv):
        # Y = A - sin z and Z = cos z + C with A = y + (sin/k - d) - (1 - cos)(y - y_hat),
        # cos = 1 - (1 - cos) and C = (1 - cos)/k + sin (y - y_hat): functions of y alone,
        # made once per run of equal y when there are runs (the same values as per row)
        parts = spine(yv)
        s, omc, e, omc_k = parts[:4]
        a = e
        a += yv
        if len(parts) == 5:
            rest = parts[4]
            a -= omc * rest
            omc_k += s * rest
        cos = np.subtract(1.0, omc, out=omc)
        return a, s, cos, omc_k

    values, _ = pts.per_value(terms)

    def block(blk):
        a, s, cos, c = values(blk)
        rows = blk.rows
        # computed in contiguous rows (a copy of the direction column), each written once
        # into the output's column (strided arithmetic is slower); the third copied as is
        zv = blk.view(_column(p, rows, dr))
        yo = np.multiply(zv, s)
        np.subtract(a, yo, out=yo)                  # Y = A - sin z
        zo = np.multiply(zv, cos, out=zv)
        zo += c                                     # Z = cos z + C
        blk.view(out[rows, ax])[...] = yo
        blk.view(out[rows, dr])[...] = zo
        out[rows, other] = p[rows, other]
        return finite or _all_finite(yo, zo)

    out = np.empty(p.shape, dtype=p.dtype)
    return _finish(out, _run(pts, out, block), func, dtype)


class Binding:
    """Points bound for repeated global deformations along one axis (techniques §4).

    ``Binding(co, axis=2)`` validates the ``(N, 3)`` points as the functions do (the same
    ValueError for bad input), keeps a read-only copy in the working dtype (float32 input
    stays float32, anything else float64) and prepares what the deformations derive from the
    points alone: the axis coordinate, its runs of equal consecutive values (grids and
    ring-ordered meshes hold each row's or ring's coordinate in consecutive vertices: the
    trigonometry is then evaluated once per run) and its extent. Then, for any parameters:

    * ``taper(start_scale=1.0, end_scale=0.0, limits=None)`` is ``taper(co, axis, ...)``,
    * ``twist(k, limits=None)`` is ``twist(co, k, axis, limits)``,
    * ``bend(k, center=0.0, limits=None, direction=0)`` is
      ``bend(co, k, center, limits, axis, direction)`` (``axis`` the spine),

    the same new arrays, bit for bit (the functions prepare the same things for one call).
    Attributes: ``axis``, ``n_points``, ``dtype`` (of the results: the input's, as for the
    functions) and ``nbytes`` (bytes held).
    """

    def __init__(self, co, axis=2):
        func = "Binding"
        arr = _validate.points(co, func)
        ax = _validate.axis_index(axis, func)
        p = np.array(_validate.working(arr), copy=True, order="C")
        p.flags.writeable = False
        self._points = _Points(p, ax)
        self._dtype = arr.dtype if arr.dtype.kind == "f" else np.dtype(np.float64)
        self._points.column()
        self._points.runs()
        if p.shape[0]:
            self._points.extent()
            self._points.bound()

    axis = property(lambda self: self._points.ax, doc="The axis (0, 1 or 2).")
    n_points = property(lambda self: self._points.p.shape[0], doc="Number of bound points.")
    dtype = property(lambda self: self._dtype, doc="dtype of the results.")

    @property
    def nbytes(self):
        """Bytes held: the points, their axis column and runs."""
        pts = self._points
        runs = sum(a.nbytes for a in pts.runs())
        return int(pts.p.nbytes + pts.column().nbytes + runs)

    def __repr__(self):
        return f"global_deform.Binding(n_points={self.n_points}, axis={self.axis})"

    def taper(self, start_scale=1.0, end_scale=0.0, limits=None):
        """:func:`taper` of the bound points (techniques §4, "Taper")."""
        return _taper(self._points, self._dtype, start_scale, end_scale, limits)

    def twist(self, k, limits=None):
        """:func:`twist` of the bound points (techniques §4, "Twist")."""
        return _twist(self._points, self._dtype, k, limits)

    def bend(self, k, center=0.0, limits=None, direction=0):
        """:func:`bend` of the bound points, the axis its spine (techniques §4, bend)."""
        return _bend(self._points, self._dtype, k, center, limits, direction)


def matrix_field(co, fn):
    """Apply a point-dependent matrix, ``p' = M(p) p`` (techniques §4).

    ``fn(co)`` receives the validated coordinates as a read-only ``(N, 3)`` float array (the
    input's float dtype) and must return the matrices, shape ``(N, 3, 3)`` or a single
    ``(3, 3)`` that is used for every point. ``M`` must be real and finite.

    A ValueError raised by ``fn`` propagates unchanged; any other exception is wrapped into
    ``ValueError("matrix_field: fn raised <type>: <message>")``.
    """
    func = "matrix_field"
    arr = _validate.points(co, func)
    _validate.callable_(fn, func, "fn")
    view = arr.view()
    view.flags.writeable = False
    try:
        result = fn(view)
    except ValueError:
        raise
    except Exception as exc:  # noqa: BLE001 - every failure of user code becomes ValueError
        raise ValueError(f"{func}: fn raised {type(exc).__name__}: {exc}") from exc
    m = _validate.as_array(result, func, "fn(co)")
    n = arr.shape[0]
    if m.shape not in ((3, 3), (n, 3, 3)):
        _validate.fail(func, f"fn(co) must return shape (3, 3) or ({n}, 3, 3), got {m.shape}")
    if m.dtype.kind not in "iuf":
        _validate.fail(func, f"fn(co) must return real numbers, got dtype {m.dtype}")
    m = m.astype(np.float64, copy=False)
    if not np.isfinite(m).all():
        _validate.fail(func, "fn(co) returned non-finite matrix entries")
    p = _validate.as_f64(arr)
    with np.errstate(over="ignore", invalid="ignore"):
        if m.ndim == 2:
            out = p @ m.T
        else:
            out = np.einsum("nij,nj->ni", m, p)
    return _validate.finite_result(out, func, arr.dtype)
