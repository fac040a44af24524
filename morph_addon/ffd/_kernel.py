# SPDX-License-Identifier: GPL-3.0-or-later
"""The per-frame FFD evaluation from per-axis Bernstein tables (techniques §5).

For bound points with per-axis tables ``A = B^l(s)``, ``B = B^m(t)``, ``C = B^n(u)`` and the
displacement of the control points from the undeformed lattice ``D_ijk = P_ijk - P_rest_ijk``,
adds ``w sum_i A_i sum_j B_j sum_k C_k D_ijk`` to each point (``w = 1`` inside the box, the
falloff weight outside). The three contractions are factored, one axis at a time:

1. the two largest axes ``(a, b)`` are contracted together by matrix products: per block of
   points the outer products ``W = A_a (x) B_b`` are built as an ``(|a| |b|, c)`` array (one
   column per point) and ``Y = D'^T @ W`` with ``D'^T`` the displacement as a
   ``(3 |f|, |a| |b|)`` matrix (``f`` the third axis; ``|f|`` its band, below), in column
   blocks small enough that the BLAS runs each product in the calling thread, all of a
   block's made by one batched ``np.matmul`` (one numpy call per block: with a call per
   product, two threads spent their time waiting for each other to hand over the
   interpreter);
2. the third axis ``f`` per point: ``sum_f C_f Y_f`` (one ``np.einsum`` per block).

Only the third axis' band of indices from the first to the last holding a displaced control
point is summed (:attr:`Displacement.band`; a lattice moved in some of its layers), the
terms of the others being zero.

Multiply-adds per point: ``|a||b|`` (outer product) ``+ 3 |a||b||f|`` (matrix product)
``+ 3 |f|`` (last axis), with ``|x|`` the degree plus one (for ``f``, the band's length).
The products' column blocks are sized for every index of ``f`` (a band only makes them
smaller). A binding that keeps the outer products ``W`` of its points (:class:`Paired`,
made once when it binds: they do not change from frame to frame) skips the first of those
steps. Blocks of points keep the
temporaries in the core's cache; large inputs are split between threads
(:func:`morph_addon.parallel.run_chunks`). The displacement is scaled to at most 1 and the
result scaled back (a float32 frame with no falloff weights sums the displacement itself
where no sum can overflow: :attr:`Displacement.unscaled`).

When few control points are displaced (a lattice of which a handful of points were moved,
the usual sculpting tool; or an undeformed lattice moving relative to the object with one
point pulled) only their terms are summed: the sum over the ``K`` displaced points
``sum_q A_iq B_jq C_kq D_q``, the ``K`` weights made by two products each and summed with
one ``(3, K) @ (K, c)`` matrix product, ``2 K + 3 K`` multiply-adds per point instead of the
factored sum's (:func:`sparse_pays`). It is the same sum without its zero terms: the results
of the two ways agree to the rounding. Only the tables' rows of the indices those points
use are then read, so a caller making tables per frame makes only those
(:attr:`Displacement.rows`).
"""

import numpy as np

from .. import parallel

# Largest multiply-adds of one matrix product: OpenBLAS runs products of fewer than
# 2 * 65536 * 4 multiply-adds in the calling thread (larger ones wake its own threads, whose
# hand-off costs milliseconds on a busy machine); the threads here are ours.
_GEMM_MACS = 2 * 65536 * 4 - 1
# Displacement entries below this fraction of the largest are dropped, by item size (far
# below the rounding: float32's is 6e-8 of it). For float32 this also drops the rounding noise
# of control points carried from the lattice's space into the object's (about 1e-16 of the
# coordinates): they count as unmoved.
_TINY_DELTA = {4: 1e-9, 8: 1e-150}
# Multiply-adds per point and displaced control point of the sparse sum (2 products for the
# weight, 3 in the matrix product), and the weight of one element-wise multiply-add against
# one of the factored sum's matrix products (bench/ffd_core.py --sparse finds the crossover).
_SPARSE_MACS = 5
_SPARSE_SLOWDOWN = 4
# The same weight when the caller makes the tables per frame (ffd.apply, a lattice moving
# relative to the object): the sparse sum then also makes only its indices' table rows, and
# the local coordinates and tables cost the most (bench/ffd_core.py --sparse --stream).
_STREAM_SPARSE_SLOWDOWN = 2
# Bytes of the per-block outer-product buffer (the block size follows from it).
_BLOCK_BYTES = 2 << 20
_MIN_BLOCK, _MAX_BLOCK = 256, 16384
# Points per block at most with Paired tables: longer blocks, fewer numpy calls, and on two
# threads less waiting for the interpreter (measured with bench/ffd_core.py-style runs:
# faster on two threads than half as long blocks, the same on one, and twice as long no
# better).
_MAX_PAIRED_BLOCK = 32768
# Points per block of the sparse sum at most (its K weight rows take at most _BLOCK_BYTES:
# fewer points per block when many control points are displaced).
_SPARSE_BLOCK = 16384

# Points per thread below which a deform runs in the calling thread only.
MIN_PARALLEL = 32768
# Multiply-adds per point below which one thread is used. On a machine with a free core a
# second thread speeds up even 4x4x4 lattices (220 per point; bench/ffd_core.py --threads
# 1,2); on a saturated one it helps no lattice size (the worker waits for a core): there
# MORPH_THREADS=1 keeps Morph on one thread.
MIN_PARALLEL_MACS = 30

THREADS = None
"""Threads used by :func:`displace` (None: :data:`morph_addon.parallel.WORKERS`)."""


def plan(degrees):
    """``(a, b, f)``: the axes contracted by the matrix product (the two largest) and the last."""
    sizes = [d + 1 for d in degrees]
    f = min(range(3), key=lambda ax: (sizes[ax], ax))
    a, b = (ax for ax in range(3) if ax != f)
    return a, b, f


def multiply_adds(n_points, degrees, paired=False, third=None):
    """Multiply-adds of :func:`displace` for ``n_points`` evaluated points (``paired``: of
    :class:`Paired` tables, whose outer products are made once; ``third``: the indices of
    the third axis summed, :attr:`Displacement.band`'s length, None: all of them)."""
    a, b, f = plan(degrees)
    sa, sb = (degrees[ax] + 1 for ax in (a, b))
    sf = degrees[f] + 1 if third is None else int(third)
    return int(n_points) * ((0 if paired else sa * sb) + 3 * sa * sb * sf + 3 * sf)


def sizes(degrees, itemsize, paired=False):
    """``(block, sub)``: points per block of the element-wise steps and per matrix product
    (``paired``: for :class:`Paired` tables, whose blocks hold no outer products)."""
    a, b, f = plan(degrees)
    k = (degrees[a] + 1) * (degrees[b] + 1)
    # a multiple of 16 columns (the float32 kernels' register blocking; measured faster)
    sub = max(16, _GEMM_MACS // (k * 3 * (degrees[f] + 1)) // 16 * 16)
    if paired:      # the block's largest buffer is then the products' (3 |f|, block)
        block = min(_MAX_PAIRED_BLOCK,
                    max(_MIN_BLOCK, _BLOCK_BYTES // (3 * (degrees[f] + 1) * itemsize)))
    else:
        block = min(_MAX_BLOCK, max(_MIN_BLOCK, _BLOCK_BYTES // (k * itemsize)))
    sub = min(sub, block)
    return max(sub, (block // sub) * sub), sub


class Displacement:
    """The control points' displacement ``D = P - P_rest`` prepared for :func:`displace`:
    scaled to at most 1 (``scale``), entries below ``_TINY_DELTA`` of the largest set to 0.
    ``sparse``: summed over the displaced points only (:func:`sparse_pays`); then ``points``
    ``(K, 3)`` holds their ``(i, j, k)``, ``vectors`` ``(3, K)`` their scaled displacements
    and ``rows`` the Bernstein indices each axis uses (sorted); otherwise ``matrix`` is the
    factored sum's ``D'^T`` of the band ``(f0, f1)`` of the third axis' indices (``band``:
    from the first to the last index holding a displaced point) and ``rows`` every index.
    ``scale == 0``: nothing moves (``band`` None).
    ``unscaled``: ``vectors`` (sparse) or ``matrix`` times ``scale`` in ``dtype`` (the
    displacement itself, the tiny entries dropped), when ``scale`` is far enough below the
    type's largest number that no sum can overflow (the Bernstein weights sum to 1), else
    None: a float32 frame then needs no pass scaling the sum back. ``per_frame_tables``: for
    a caller making the tables per frame (the choice of :func:`sparse_pays`)."""

    def __init__(self, delta, dtype, per_frame_tables=False):
        dtype = np.dtype(dtype)
        self.degrees = tuple(d - 1 for d in delta.shape[:3])
        self.scale = float(np.abs(delta).max()) if delta.size else 0.0
        self.sparse = False
        self.unscaled = None
        self.band = None
        self.rows = tuple(np.arange(d + 1) for d in self.degrees)
        if self.scale == 0.0:
            return
        scaled = delta / self.scale
        scaled[np.abs(scaled) < _TINY_DELTA[dtype.itemsize]] = 0.0
        moved = scaled.any(axis=3)
        count = int(np.count_nonzero(moved))
        if count == 0:
            self.scale = 0.0
            return
        a, b, f = plan(self.degrees)
        # The third axis' indices from the first to the last one holding a displaced point
        # (a lattice moved in some of its layers): the factored sum adds only their terms.
        used = np.flatnonzero(moved.any(axis=(a, b)))
        self.band = (int(used[0]), int(used[-1]) + 1)
        if sparse_pays(count, self.degrees, third=self.band[1] - self.band[0],
                       per_frame_tables=per_frame_tables):
            self.sparse = True
            self.points = np.argwhere(moved)                          # C order of (i, j, k)
            self.vectors = np.ascontiguousarray(scaled[moved].T, dtype=dtype)    # (3, K)
            self.rows = tuple(np.unique(self.points[:, ax]) for ax in range(3))
            self.unscaled = self._unscaled(scaled[moved].T, dtype)
            return
        sa, sb = (self.degrees[ax] + 1 for ax in (a, b))
        f0, f1 = self.band
        # D'^T of the band: rows (i_f, xyz), columns (i_a, i_b)
        band = np.take(scaled, np.arange(f0, f1), axis=f)
        matrix = np.transpose(band, (f, 3, a, b)).reshape((f1 - f0) * 3, sa * sb)
        self.matrix = np.ascontiguousarray(matrix, dtype=dtype)
        self.unscaled = self._unscaled(matrix, dtype)

    def _unscaled(self, scaled, dtype):
        if not self.scale <= float(np.finfo(dtype).max) / 16:
            return None
        return np.ascontiguousarray(scaled * self.scale, dtype=dtype)


class Paired:
    """Tables with the outer products of the matrix product's two axes made once (a binding
    whose points stay: what :func:`displace` would make every frame, step 1 of the module).
    ``pair``: ``(|a|, |b|, M)`` C-contiguous, ``pair[i, j] = A_a[i] B_b[j]`` in the tables'
    dtype (the very values the per-frame product gives); ``last``: ``(|f|, M)``, the third
    axis' table; ``degrees``: ``(l, m, n)``; ``(a, b, f)`` as :func:`plan` gives them."""

    def __init__(self, pair, last, degrees):
        self.pair, self.last, self.degrees = pair, last, tuple(degrees)
        self.axes = plan(self.degrees)

    @property
    def dtype(self):
        return self.last.dtype

    @property
    def columns(self):
        """Points the tables hold (``M``)."""
        return self.last.shape[1]

    @property
    def arrays(self):
        return (self.pair, self.last)


def paired_bytes(degrees, itemsize):
    """Bytes per point of :class:`Paired` tables (the outer products and the third axis)."""
    a, b, f = plan(degrees)
    return ((degrees[a] + 1) * (degrees[b] + 1) + degrees[f] + 1) * itemsize


def sparse_pays(moved, degrees, third=None, per_frame_tables=False):
    """Whether summing over ``moved`` displaced control points alone is cheaper than the
    factored sum (per point: ``_SPARSE_MACS`` element-wise multiply-adds per displaced
    point, each counted ``_SPARSE_SLOWDOWN`` times, against :func:`multiply_adds` of
    ``third`` indices of the third axis; ``per_frame_tables``: for tables made per frame,
    counted ``_STREAM_SPARSE_SLOWDOWN`` times against the factored sum over every index)."""
    if per_frame_tables:
        return moved * _SPARSE_MACS * _STREAM_SPARSE_SLOWDOWN < multiply_adds(1, degrees)
    return moved * _SPARSE_MACS * _SPARSE_SLOWDOWN < multiply_adds(1, degrees, third=third)


def products(matrix, w, out, sub):
    """``out = matrix @ w`` as the kernel makes it: products of ``sub`` columns each (small
    enough that the BLAS runs them in the calling thread), all of them one batched
    ``np.matmul`` on views of both sides (no copy), the last columns one more. One numpy call
    holds the interpreter once, where one call per ``sub`` columns made two threads wait for
    each other at every call (measured: no faster on two threads than on one)."""
    c = w.shape[1]
    whole = c - c % sub
    if whole:
        batches = whole // sub
        np.matmul(matrix, w[:, :whole].reshape(-1, batches, sub).transpose(1, 0, 2),
                  out=out[:, :whole].reshape(-1, batches, sub).transpose(1, 0, 2))
    if whole < c:
        np.matmul(matrix, w[:, whole:], out=out[:, whole:])
    return out


def displace(tables, delta, out, rows=None, weight=None, threads=None, base=None):
    """``out[rows] += weight * sum_ijk A_i B_j C_k delta_ijk`` in place (see the module);
    with ``base`` (``(N, 3)``, only when ``rows`` is None) ``out = base + ...`` instead:
    ``out``'s values are not read (it may be ``np.empty``), each column is written once.

    ``tables``: three ``(deg+1, M)`` C-contiguous arrays of one float dtype (row ``i`` holds
    ``B_i`` of every point; the products run in that dtype), or, for a sparse
    :class:`Displacement`, only the rows of its ``rows`` (in that order); or a
    :class:`Paired` of every row (the outer products made once: the same sums); ``delta``:
    ``(l+1, m+1, n+1, 3)`` float64, or a :class:`Displacement` of the tables' dtype;
    ``out``: ``(N, 3)`` float64 or float32; ``rows``: None (``M == N``, column ``r`` of the
    tables is point ``r``) or ``(M,)`` distinct indices into ``out``; ``weight``: None or
    ``(M,)`` float64. Each sum is added in the type numpy's promotion of ``out``'s and the
    sum's dtypes gives (float32 tables, ``out`` and no weight keep the whole frame in
    float32; with or without ``base``: the same values).
    """
    if base is not None and rows is not None:
        raise ValueError("displace: base needs every point evaluated (rows None)")
    if base is not None and base.dtype != out.dtype:
        # rounded to out's type first, as a copy would be: the same values either way
        np.copyto(out, base, casting="unsafe")
        base = None
    paired = tables if isinstance(tables, Paired) else None
    n_eval = paired.columns if paired is not None else tables[0].shape[1]
    dtype = paired.dtype if paired is not None else tables[0].dtype
    disp = (delta if isinstance(delta, Displacement) or n_eval == 0
            else Displacement(delta, dtype))
    if n_eval == 0 or disp.scale == 0.0:
        if base is not None:
            np.copyto(out, base, casting="unsafe")
        return out
    scale = disp.scale
    degrees = disp.degrees
    narrow = out.dtype == np.float32 and dtype == np.float32
    # float32 all the way with no weight: the sums made with the displacement itself
    # (no pass scaling them back)
    unscaled = narrow and weight is None and disp.unscaled is not None
    if disp.sparse:
        vectors = disp.unscaled if unscaled else disp.vectors
        count = disp.points.shape[0]
        block = min(_SPARSE_BLOCK, max(_MIN_BLOCK, _BLOCK_BYTES // (count * dtype.itemsize)))
        sub = block
        if paired is not None:
            # each displaced point's row of the outer products and of the third axis' table
            a, b, f = paired.axes
            pair_rows = paired.pair.reshape(-1, n_eval)
            where_pair = disp.points[:, a] * (degrees[b] + 1) + disp.points[:, b]
            where_last = disp.points[:, f]
        else:
            # the table row of each displaced point's index, per axis (tables of every
            # index, or of disp.rows only)
            where = [disp.points[:, ax] if tables[ax].shape[0] == degrees[ax] + 1
                     else np.searchsorted(disp.rows[ax], disp.points[:, ax])
                     for ax in range(3)]
    else:
        matrix = disp.unscaled if unscaled else disp.matrix
        a, b, f = plan(degrees)
        sa, sb = (degrees[ax] + 1 for ax in (a, b))
        f0, f1 = disp.band
        sf = f1 - f0
        if paired is not None:
            pair_rows, tf = paired.pair.reshape(sa * sb, n_eval), paired.last[f0:f1]
        else:
            ta, tb, tf = tables[a], tables[b], tables[f][f0:f1]
        block, sub = sizes(degrees, dtype.itemsize, paired is not None)

    def factored(lo, hi, bufs):
        wbuf, ybuf, dbuf = bufs
        c = hi - lo
        y = ybuf[:, :c]
        if paired is not None:      # the outer products made once, when binding
            w = pair_rows[:, lo:hi]
        else:
            w3 = wbuf[:, :, :c]
            np.multiply(ta[:, None, lo:hi], tb[None, :, lo:hi], out=w3)
            w = w3.reshape(sa * sb, c)          # a view (the axes merge)
        products(matrix, w, y, sub)
        d = dbuf[:, :c]
        # the third axis, sum_f C_f Y_f, in one call: faster than a multiply and an add per
        # index, and the interpreter is free for the other threads while it runs
        np.einsum("fxc,fc->xc", y.reshape(sf, 3, c), tf[:, lo:hi], out=d)
        return d

    def summed(lo, hi, bufs):
        wbuf, dbuf = bufs
        c = hi - lo
        w = wbuf[:, :c]
        for q in range(count):
            if paired is not None:
                np.multiply(pair_rows[where_pair[q], lo:hi], paired.last[where_last[q], lo:hi],
                            out=w[q])
                continue
            np.multiply(tables[0][where[0][q], lo:hi], tables[1][where[1][q], lo:hi], out=w[q])
            w[q] *= tables[2][where[2][q], lo:hi]
        d = dbuf[:, :c]
        if count == 1:      # an outer product (numpy's matrix product is slow for it)
            np.multiply(vectors, w[0], out=d)
        else:
            np.matmul(vectors, w, out=d)
        return d

    def buffers(size):
        if disp.sparse:
            return (np.empty((count, size), dtype=dtype), np.empty((3, size), dtype=dtype))
        outer = (0, 0, 0) if paired is not None else (sa, sb, size)
        return (np.empty(outer, dtype=dtype), np.empty((sf * 3, size), dtype=dtype),
                np.empty((3, size), dtype=dtype))

    run = summed if disp.sparse else factored

    def work(sl):
        bufs = buffers(min(block, sl.stop - sl.start))
        for lo in range(sl.start, sl.stop, block):
            hi = min(sl.stop, lo + block)
            d = run(lo, hi, bufs)
            # added column by column (adding a transposed (c, 3) view at once, or indexing
            # whole rows, is slower)
            if unscaled:
                factor = None
            elif weight is None and narrow:
                d *= scale                                       # float32 all the way
                factor = None
            else:
                factor = scale if weight is None else scale * weight[lo:hi]
            for x in range(3):
                add = d[x] if factor is None else d[x] * factor
                if rows is None:
                    col = out[lo:hi, x]
                    if base is None:
                        np.add(col, add, out=col, casting="unsafe")
                    else:           # one pass instead of a copy of base and an add
                        np.add(base[lo:hi, x], add, out=col, casting="unsafe",
                               dtype=np.result_type(out.dtype, add.dtype))
                else:
                    out[rows[lo:hi], x] += add

    if threads is None:
        threads = THREADS
    if threads is None and multiply_adds(1, degrees) < MIN_PARALLEL_MACS:
        threads = 1
    parallel.run_chunks(work, n_eval, MIN_PARALLEL, workers=threads)
    return out
