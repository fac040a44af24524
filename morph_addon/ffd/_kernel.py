# SPDX-License-Identifier: GPL-3.0-or-later
"""The per-frame FFD evaluation from per-axis Bernstein tables (techniques §5).

For bound points with per-axis tables ``A = B^l(s)``, ``B = B^m(t)``, ``C = B^n(u)`` and the
displacement of the control points from the undeformed lattice ``D_ijk = P_ijk - P_rest_ijk``,
adds ``w sum_i A_i sum_j B_j sum_k C_k D_ijk`` to each point (``w = 1`` inside the box, the
falloff weight outside). The three contractions are factored, one axis at a time:

1. the two largest axes ``(a, b)`` are contracted together by matrix products: per block of
   points the outer products ``W = A_a (x) B_b`` are built as an ``(|a| |b|, c)`` array (one
   column per point) and ``Y = D'^T @ W`` with ``D'^T`` the displacement as a
   ``(3 |f|, |a| |b|)`` matrix (``f`` the third axis), in column blocks small enough that
   the BLAS runs each product in the calling thread;
2. the third axis ``f`` per point: ``sum_f C_f Y_f``.

Multiply-adds per point: ``|a||b|`` (outer product) ``+ 3 |a||b||f|`` (matrix product)
``+ 3 |f|`` (last axis), with ``|x|`` the degree plus one. Blocks of points keep the
temporaries in the core's cache; large inputs are split between threads
(:func:`morph_addon.parallel.run_chunks`). The displacement is scaled to at most 1 and the
result scaled back in float64.
"""

import numpy as np

from .. import parallel

# Largest multiply-adds of one matrix product: OpenBLAS runs products of fewer than
# 2 * 65536 * 4 multiply-adds in the calling thread (larger ones wake its own threads, whose
# hand-off costs milliseconds on a busy machine); the threads here are ours.
_GEMM_MACS = 2 * 65536 * 4 - 1
# Displacement entries below this fraction of the largest are dropped, by item size (far
# below the rounding; keeps the products out of the subnormal range).
_TINY_DELTA = {4: 1e-12, 8: 1e-150}
# Bytes of the per-block outer-product buffer (the block size follows from it).
_BLOCK_BYTES = 1 << 20
_MIN_BLOCK, _MAX_BLOCK = 256, 8192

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


def multiply_adds(n_points, degrees):
    """Multiply-adds of :func:`displace` for ``n_points`` evaluated points."""
    a, b, f = plan(degrees)
    sa, sb, sf = (degrees[ax] + 1 for ax in (a, b, f))
    return int(n_points) * (sa * sb + 3 * sa * sb * sf + 3 * sf)


def sizes(degrees, itemsize):
    """``(block, sub)``: points per block of the element-wise steps and per matrix product."""
    a, b, f = plan(degrees)
    k = (degrees[a] + 1) * (degrees[b] + 1)
    # a multiple of 16 columns (the float32 kernels' register blocking; measured faster)
    sub = max(16, _GEMM_MACS // (k * 3 * (degrees[f] + 1)) // 16 * 16)
    block = min(_MAX_BLOCK, max(_MIN_BLOCK, _BLOCK_BYTES // (k * itemsize)))
    sub = min(sub, block)
    return max(sub, (block // sub) * sub), sub


def displace(tables, delta, out, rows=None, weight=None, threads=None):
    """``out[rows] += weight * sum_ijk A_i B_j C_k delta_ijk`` in place (see the module).

    ``tables``: three ``(deg+1, M)`` C-contiguous arrays of one float dtype (row ``i`` holds
    ``B_i`` of every point; the products run in that dtype); ``delta``:
    ``(l+1, m+1, n+1, 3)`` float64; ``out``: ``(N, 3)`` float64 or float32 (the sums are
    added in ``out``'s type: float32 keeps the whole frame in float32); ``rows``: None (``M == N``,
    column ``r`` of the tables is point ``r``) or ``(M,)`` distinct indices into ``out``;
    ``weight``: None or ``(M,)`` float64.
    """
    n_eval = tables[0].shape[1]
    if n_eval == 0:
        return out
    dtype = tables[0].dtype
    degrees = tuple(t.shape[0] - 1 for t in tables)
    a, b, f = plan(degrees)
    ta, tb, tf = tables[a], tables[b], tables[f]
    sa, sb, sf = ta.shape[0], tb.shape[0], tf.shape[0]
    # D'^T: rows (i_f, xyz), columns (i_a, i_b), scaled to at most 1 with entries below
    # _TINY_DELTA of the largest set to 0: no subnormal products with the tables' entries
    # (which are 0 or above 1e-10 in float32, see binding._TINY)
    scale = float(np.abs(delta).max())
    if scale == 0.0:
        return out
    dmat = np.transpose(delta, (f, 3, a, b)).reshape(sf * 3, sa * sb) / scale
    dmat[np.abs(dmat) < _TINY_DELTA[dtype.itemsize]] = 0.0
    dmat = np.ascontiguousarray(dmat, dtype=dtype)
    block, sub = sizes(degrees, dtype.itemsize)
    narrow = out.dtype == np.float32 and dtype == np.float32

    def run(lo, hi, wbuf, ybuf, dbuf, tbuf):
        c = hi - lo
        w = wbuf[:, :, :c]
        np.multiply(ta[:, None, lo:hi], tb[None, :, lo:hi], out=w)
        w2 = w.reshape(sa * sb, -1) if c == wbuf.shape[2] else None
        y = ybuf[:, :c]
        for q in range(0, c, sub):
            r = min(c, q + sub)
            src = w2[:, q:r] if w2 is not None else w[:, :, q:r].reshape(sa * sb, r - q)
            np.matmul(dmat, src, out=y[:, q:r])
        d = dbuf[:, :c]
        tmp = tbuf[:, :c]
        cf = tf[:, lo:hi]
        np.multiply(cf[0], y[0:3], out=d)
        for k in range(1, sf):
            np.multiply(cf[k], y[3 * k:3 * k + 3], out=tmp)
            d += tmp
        if weight is None:
            if narrow:                                       # float32 all the way
                d *= scale
                moved = d.T
            else:
                moved = d.T * scale                          # (c, 3) float64
        else:
            moved = d.T * (scale * weight[lo:hi, None])
        if rows is None:
            np.add(out[lo:hi], moved, out=out[lo:hi], casting="unsafe")
        else:
            out[rows[lo:hi]] += moved

    def work(sl):
        size = min(block, sl.stop - sl.start)
        wbuf = np.empty((sa, sb, size), dtype=dtype)
        ybuf = np.empty((sf * 3, size), dtype=dtype)
        dbuf = np.empty((3, size), dtype=dtype)
        tbuf = np.empty((3, size), dtype=dtype)
        for lo in range(sl.start, sl.stop, block):
            run(lo, min(sl.stop, lo + block), wbuf, ybuf, dbuf, tbuf)

    if threads is None:
        threads = THREADS
    if threads is None and multiply_adds(1, degrees) < MIN_PARALLEL_MACS:
        threads = 1
    parallel.run_chunks(work, n_eval, MIN_PARALLEL, workers=threads)
    return out
