# SPDX-License-Identifier: GPL-3.0-or-later
"""The per-frame FFD evaluation from per-axis Bernstein tables (SPEC.md section 5).

For bound points with per-axis tables ``A = B^l(s)``, ``B = B^m(t)``, ``C = B^n(u)`` and the
displacement of the control points from the undeformed lattice ``D_ijk = P_ijk - P_rest_ijk``,
adds ``w sum_i A_i sum_j B_j sum_k C_k D_ijk`` to each point (``w = 1`` inside the box, the
falloff weight outside). The three contractions are factored, one axis at a time:

1. the two largest axes ``(a, b)`` are contracted together by one matrix product per block of
   points: ``Y = (A_a (x) B_b) @ D'`` with the per-point outer products ``(c, |a| |b|)`` built
   in the block and ``D'`` the displacement as an ``(|a| |b|, 3 |f|)`` matrix (``f`` the third
   axis);
2. the third axis ``f`` per point: ``sum_f C_f Y_f``.

Multiply-adds per point: ``|a||b|`` (outer product) ``+ 3 |a||b||f|`` (matrix product)
``+ 3 |f|`` (last axis), with ``|x|`` the degree plus one. Blocks of points keep the
temporaries in the core's cache; large inputs are split between threads
(:func:`morph_addon.parallel.run_chunks`).
"""

import numpy as np

from .. import parallel

# Largest multiply-adds of one matrix product: OpenBLAS runs products of fewer than
# 2 * 65536 * 4 multiply-adds in the calling thread (larger ones wake its own threads, whose
# hand-off costs milliseconds on a busy machine); the threads here are ours.
_GEMM_MACS = 2 * 65536 * 4 - 1
# Bytes of the per-block outer-product buffer (the block size follows from it).
_BLOCK_BYTES = 1 << 20
_MIN_BLOCK, _MAX_BLOCK = 256, 8192

# Points per thread below which a deform runs in the calling thread only.
MIN_PARALLEL = 32768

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
    sub = max(16, _GEMM_MACS // (k * 3 * (degrees[f] + 1)))
    block = min(_MAX_BLOCK, max(_MIN_BLOCK, _BLOCK_BYTES // (k * itemsize)))
    sub = min(sub, block)
    return max(sub, (block // sub) * sub), sub


def displace(tables, delta, out, rows=None, weight=None, threads=None):
    """``out[rows] += weight * sum_ijk A_i B_j C_k delta_ijk`` in place (see the module).

    ``tables``: three ``(deg+1, M)`` C-contiguous arrays of one float dtype (row ``i`` holds
    ``B_i`` of every point; the products run in that dtype); ``delta``:
    ``(l+1, m+1, n+1, 3)`` float64; ``out``: ``(N, 3)`` float64; ``rows``: None (``M == N``,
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
    # D'^T: rows (i_f, xyz), columns (i_a, i_b)
    dmat = np.ascontiguousarray(
        np.transpose(delta, (f, 3, a, b)).reshape(sf * 3, sa * sb), dtype=dtype)
    block, sub = sizes(degrees, dtype.itemsize)

    def run(lo, nsub, csub, wbuf, ybuf, dbuf, tbuf):
        hi = lo + nsub * csub
        w = wbuf[:nsub * sa * sb * csub].reshape(nsub, sa, sb, csub)
        np.multiply(ta[:, None, lo:hi].reshape(sa, 1, nsub, csub),
                    tb[None, :, lo:hi].reshape(1, sb, nsub, csub),
                    out=w.transpose(1, 2, 0, 3))
        y = ybuf[:nsub * sf * 3 * csub].reshape(nsub, sf * 3, csub)
        for q in range(nsub):
            np.matmul(dmat, w[q].reshape(sa * sb, csub), out=y[q])
        yv = y.reshape(nsub, sf, 3, csub)
        d = dbuf[:nsub * 3 * csub].reshape(nsub, 3, csub)
        tmp = tbuf[:nsub * 3 * csub].reshape(nsub, 3, csub)
        cf = tf[:, lo:hi].reshape(sf, nsub, 1, csub)
        np.multiply(cf[0], yv[:, 0], out=d)
        for k in range(1, sf):
            np.multiply(cf[k], yv[:, k], out=tmp)
            d += tmp
        moved = d.transpose(0, 2, 1)                       # (nsub, csub, 3)
        if weight is not None:
            moved = moved * weight[lo:hi].reshape(nsub, csub, 1)
        if rows is None:
            out[lo:hi].reshape(nsub, csub, 3)[...] += moved
        else:
            out[rows[lo:hi]] += moved.reshape(nsub * csub, 3)

    def work(sl):
        size = min(block, sl.stop - sl.start)
        wbuf = np.empty(size * sa * sb, dtype=dtype)
        ybuf = np.empty(size * sf * 3, dtype=dtype)
        dbuf = np.empty(size * 3, dtype=dtype)
        tbuf = np.empty(size * 3, dtype=dtype)
        lo = sl.start
        while lo < sl.stop:
            left = sl.stop - lo
            if left >= block:
                nsub, csub = block // sub, sub
            elif left >= sub:
                nsub, csub = left // sub, sub
            else:
                nsub, csub = 1, left
            run(lo, nsub, csub, wbuf, ybuf, dbuf, tbuf)
            lo += nsub * csub

    parallel.run_chunks(work, n_eval, MIN_PARALLEL,
                        workers=threads if threads is not None else THREADS)
    return out
