# SPDX-License-Identifier: GPL-3.0-or-later
"""The FFD per-frame kernel (factored per-axis contraction, blocks, threads) against a
brute-force Bernstein sum (techniques §5; issue 15), and morph_addon.parallel."""

import math
import threading
import unittest
from unittest import mock

import numpy as np

from morph_addon import ffd, parallel
from morph_addon.ffd import _kernel, volume
from morph_addon.ffd import binding as binding_module

BOX = ((0.5, -1.0, 2.0), (2.0, 0.0, 0.3), (0.2, 1.5, 0.0), (0.0, -0.1, 1.0))


def _brute(stu, cp):
    """``sum_ijk C(l,i) s^i (1-s)^(l-i) C(m,j) ... P_ijk`` term by term (float64)."""
    l, m, n = (d - 1 for d in cp.shape[:3])
    out = np.zeros((len(stu), 3))
    s, t, u = stu.T
    for i in range(l + 1):
        bi = math.comb(l, i) * s ** i * (1 - s) ** (l - i)
        for j in range(m + 1):
            bj = math.comb(m, j) * t ** j * (1 - t) ** (m - j)
            for k in range(n + 1):
                bk = math.comb(n, k) * u ** k * (1 - u) ** (n - k)
                out += (bi * bj * bk)[:, None] * cp[i, j, k]
    return out


def _points(n, seed, spread=(0.0, 1.0)):
    r = np.random.default_rng(seed)
    stu = r.uniform(*spread, (n, 3))
    return np.asarray(BOX[0]) + stu @ np.stack(BOX[1:])


def _small_blocks(case):
    """Blocks and thread slices small enough that small inputs take many blocks and two
    threads (the paired tables' blocks the size of the others'), for ``case``'s test."""
    for name, value in (("MIN_PARALLEL", 600), ("_MIN_BLOCK", 64), ("_MAX_BLOCK", 700),
                        ("_MAX_PAIRED_BLOCK", 700), ("_SPARSE_BLOCK", 500)):
        patch = mock.patch.object(_kernel, name, value)
        patch.start()
        case.addCleanup(patch.stop)


class TestKernel(unittest.TestCase):
    def test_matches_brute_force_every_plan(self):
        # mixed degrees put each axis last in turn; counts not multiples of the blocks
        for degrees in ((3, 3, 3), (1, 16, 2), (7, 2, 9), (16, 16, 1), (2, 5, 5), (16, 16, 16)):
            for n in (1, 17, 1000, 5003):
                if n > 1000 and np.prod(degrees) > 500:
                    continue                     # the brute force is slow there
                with self.subTest(degrees=degrees, n=n):
                    pts = _points(n, seed=n + sum(degrees))
                    b = ffd.FFD(pts, *BOX, degrees, dtype=np.float64)
                    r = np.random.default_rng(7)
                    cp = b.rest_control_points + r.normal(0, 0.3, b.rest_control_points.shape)
                    np.testing.assert_allclose(b.deform(cp), _brute(b.stu, cp), atol=1e-11)

    def test_threads_and_blocks_agree(self):
        n = 3 * _kernel.MIN_PARALLEL + 123
        pts = _points(n, seed=3, spread=(-0.2, 1.2))
        for degrees, outside in (((3, 3, 3), "KEEP"), ((8, 8, 8), "FALLOFF"),
                                 ((16, 2, 16), "KEEP")):
            for dtype in (np.float32, np.float64):
                with self.subTest(degrees=degrees, outside=outside, dtype=dtype.__name__):
                    b = ffd.FFD(pts, *BOX, degrees, outside=outside, falloff=0.4, dtype=dtype)
                    r = np.random.default_rng(1)
                    cp = b.rest_control_points + r.normal(0, 0.2, b.rest_control_points.shape)
                    one = b._deform(cp, threads=1)
                    two = b._deform(cp, threads=2)
                    three = b._deform(cp, threads=3)
                    tol = 1e-5 if dtype == np.float32 else 1e-12
                    np.testing.assert_allclose(two, one, atol=tol)
                    np.testing.assert_allclose(three, one, atol=tol)
                    if outside == "KEEP":
                        np.testing.assert_array_equal(one[~b.inside], pts[~b.inside])

    def test_float32_tables_run_in_float32(self):
        pts = _points(2000, seed=4).astype(np.float32)
        b = ffd.FFD(pts, *BOX, (4, 4, 4))
        self.assertTrue(all(t.dtype == np.float32 for t in b._tables))
        self.assertEqual(b.deform(b.rest_control_points).dtype, np.float64)

    def test_multiply_adds_count(self):
        # outer product of the two largest axes, the product with the displacement matrix,
        # the third axis per point
        self.assertEqual(_kernel.multiply_adds(10, (3, 3, 3)), 10 * (16 + 3 * 64 + 12))
        self.assertEqual(_kernel.plan((1, 16, 2)), (1, 2, 0))
        self.assertEqual(_kernel.multiply_adds(1, (1, 16, 2)), 17 * 3 + 3 * 17 * 3 * 2 + 6)
        for degrees in ((3, 3, 3), (16, 16, 16), (7, 1, 7)):
            block, sub = _kernel.sizes(degrees, 4)
            self.assertEqual(block % sub, 0)
            a, b, f = _kernel.plan(degrees)
            macs = sub * (degrees[a] + 1) * (degrees[b] + 1) * 3 * (degrees[f] + 1)
            self.assertTrue(sub == 16 or macs <= _kernel._GEMM_MACS)

    def test_no_subnormal_numbers_in_the_products(self):
        # degree 16 near the faces: B_16(t) = t^16 underflows; entries are 0 or >= 1e-10
        # (float32), so outer products stay >= 1e-20 and the scaled displacement >= 1e-12
        pts = _points(4000, seed=6, spread=(0.0, 0.08))
        b = ffd.FFD(pts, *BOX, (16, 16, 16))
        tiny = np.finfo(np.float32).tiny
        for table in b._tables:
            nonzero = table[table != 0]
            self.assertGreaterEqual(nonzero.min(), 1e-10)
            self.assertTrue((table == 0).any())
            self.assertFalse(((table > 0) & (table < tiny)).any())
        # the dropped weights are far below float32 rounding
        b64 = ffd.FFD(pts, *BOX, (16, 16, 16), dtype=np.float64)
        r = np.random.default_rng(2)
        disp = r.normal(0, 0.3, (17, 17, 17, 3))
        cp = b64.rest_control_points + disp
        err = np.abs(b.deform(cp) - _brute(b64.stu, cp)).max()
        self.assertLess(err, 2e-7 * np.abs(disp).max())

    def test_unmoved_lattice_skips_the_work_exactly(self):
        pts = _points(100, seed=5)
        b = ffd.FFD(pts, *BOX, (5, 5, 5))
        out = b.deform(b.rest_control_points)
        np.testing.assert_array_equal(out, pts)
        self.assertFalse(np.shares_memory(out, pts))


class TestBase(unittest.TestCase):
    """``displace(..., base=p)`` writes ``p + sum`` in one pass: the very values of copying
    ``p`` and adding the sum, for every sum, weight and type."""

    def _pair(self, tables, disp, p, out_dtype, weight=None, threads=1):
        added = np.array(p, dtype=out_dtype)
        _kernel.displace(tables, disp, added, None, weight, threads=threads)
        fused = np.full(p.shape, np.nan, dtype=out_dtype)     # never read
        _kernel.displace(tables, disp, fused, None, weight, threads=threads, base=p)
        return added, fused

    def setUp(self):
        _small_blocks(self)         # many blocks and two threads for these small inputs

    def test_same_values_as_copy_then_add(self):
        r = np.random.default_rng(21)
        n = 5000
        self.assertGreater(len(parallel.slices(n, 2, _kernel.MIN_PARALLEL)), 1)
        self.assertLess(_kernel.sizes((3, 3, 3), 4)[0], n // 2)
        for tdtype in (np.float32, np.float64):
            tables = [np.ascontiguousarray(r.random((4, n)), dtype=tdtype) for _ in range(3)]
            for pdtype in (np.float32, np.float64):
                p = (r.standard_normal((n, 3)) * 10).astype(pdtype)
                for out_dtype in (np.float32, np.float64):
                    for moved in (64, 1):           # the factored and the sparse sum
                        delta = np.zeros((4, 4, 4, 3))
                        delta.reshape(-1, 3)[:moved] = r.standard_normal((moved, 3))
                        for weight in (None, r.random(n)):
                            for threads in (1, 2):
                                with self.subTest(tdtype=tdtype, pdtype=pdtype,
                                                  out=out_dtype, moved=moved,
                                                  weight=weight is not None, threads=threads):
                                    added, fused = self._pair(tables, delta, p, out_dtype,
                                                              weight, threads)
                                    np.testing.assert_array_equal(fused, added)

    def test_nothing_moved_copies_the_base(self):
        r = np.random.default_rng(22)
        tables = [np.ascontiguousarray(r.random((4, 50)), dtype=np.float32) for _ in range(3)]
        for pdtype in (np.float32, np.float64):
            p = r.standard_normal((50, 3)).astype(pdtype)
            for out_dtype in (np.float32, np.float64):
                with self.subTest(p=pdtype, out=out_dtype):
                    added, fused = self._pair(tables, np.zeros((4, 4, 4, 3)), p, out_dtype)
                    np.testing.assert_array_equal(fused, p.astype(out_dtype))
                    np.testing.assert_array_equal(added, fused)

    def test_base_needs_every_point(self):
        tables = [np.ones((2, 3), dtype=np.float32)] * 3
        with self.assertRaises(ValueError):
            _kernel.displace(tables, np.ones((2, 2, 2, 3)), np.empty((5, 3)),
                             rows=np.array([0, 2, 4]), base=np.zeros((5, 3)))


class TestPaired(unittest.TestCase):
    """A binding that keeps the outer products of two axes' tables (``_kernel.Paired``, where
    they fit in ``PAIRED_BYTES_LIMIT`` bytes a point) deforms as one keeping the per-axis
    tables: the same factored sums bit for bit, the sparse sum to the rounding, the same
    weights matrix."""

    def setUp(self):
        _small_blocks(self)         # many blocks, of the same size for both kinds of tables

    def test_block_sizes(self):
        for degrees in ((3, 3, 3), (1, 3, 2)):
            for paired in (False, True):
                block, sub = _kernel.sizes(degrees, 4, paired)
                self.assertEqual(block % sub, 0)
                self.assertLessEqual(block, 700)
        with mock.patch.object(_kernel, "_MAX_PAIRED_BLOCK", 32768), \
                mock.patch.object(_kernel, "_MAX_BLOCK", 16384):
            # without outer products in the blocks, longer blocks
            self.assertGreater(_kernel.sizes((3, 3, 3), 4, True)[0],
                               _kernel.sizes((3, 3, 3), 4)[0])

    def pair(self, pts, degrees, **kw):
        paired = ffd.FFD(pts, *BOX, degrees, **kw)
        with mock.patch.object(binding_module, "PAIRED_BYTES_LIMIT", 0):
            axes = ffd.FFD(pts, *BOX, degrees, **kw)
        return paired, axes

    def test_same_deformation(self):
        r = np.random.default_rng(11)
        for degrees, dtype, pdtype, kw in (
                ((3, 3, 3), np.float32, np.float32, {}),
                ((1, 3, 2), np.float32, np.float32, {}),
                ((2, 1, 3), np.float32, np.float32, {}),
                ((1, 1, 1), np.float64, np.float64, {}),
                ((3, 3, 3), np.float32, np.float32, {"outside": "FALLOFF", "falloff": 0.3})):
            pts = _points(2500, 3).astype(pdtype)
            paired, axes = self.pair(pts, degrees, dtype=dtype, **kw)
            self.assertIsInstance(paired._tables, _kernel.Paired)
            self.assertNotIsInstance(axes._tables, _kernel.Paired)
            self.assertLess(paired.nbytes / len(pts), binding_module.PAIRED_BYTES_LIMIT + 1)
            rest = paired.rest_control_points
            full = rest + r.normal(0, 0.2, rest.shape)
            few = rest.copy()
            few[1, 0, 1] += (0.3, -0.2, 0.1)            # one displaced point: the sparse sum
            for out_dtype in (np.float32, np.float64):
                for threads in (1, 2):
                    with self.subTest(degrees=degrees, dtype=dtype, out=out_dtype,
                                      threads=threads):
                        np.testing.assert_array_equal(
                            paired._deform(full, threads=threads, out_dtype=out_dtype),
                            axes._deform(full, threads=threads, out_dtype=out_dtype))
                        tol = (2e-6 if dtype == np.float32 else 1e-14) * 0.3
                        np.testing.assert_allclose(
                            paired._deform(few, threads=threads, out_dtype=out_dtype),
                            axes._deform(few, threads=threads, out_dtype=out_dtype),
                            rtol=0, atol=tol)
            np.testing.assert_array_equal(paired.deform(rest), axes.deform(rest))
            idx = np.arange(0, len(pts), 7)
            tol = 1e-6 if dtype == np.float32 else 1e-14
            np.testing.assert_allclose(paired.weights_matrix(idx), axes.weights_matrix(idx),
                                       rtol=0, atol=tol)
            inside = idx[paired.inside[idx]]
            np.testing.assert_allclose(paired.weights_matrix(inside) @ full.reshape(-1, 3),
                                       paired.deform(full)[inside], rtol=0, atol=1e-5)
            # and the brute-force Bernstein sum
            b64 = ffd.FFD(pts, *BOX, degrees, dtype=np.float64, **kw)
            np.testing.assert_allclose(paired.deform(full)[paired.inside],
                                       _brute(b64.stu, full)[paired.inside], rtol=0,
                                       atol=2e-6 if dtype == np.float32 else 1e-12)


class TestUnscaled(unittest.TestCase):
    """A float32 frame with no weights sums the displacement itself (``Displacement.unscaled``)
    instead of the scaled one and a pass scaling back: the same result to float32 rounding,
    and the scaled sum where the displacement is near float32's largest number."""

    def test_same_as_scaled(self):
        r = np.random.default_rng(12)
        pts = _points(3000, 4).astype(np.float32)
        for degrees in ((3, 3, 3), (4, 2, 5)):
            b = ffd.FFD(pts, *BOX, degrees)
            rest = b.rest_control_points
            for cp in (rest + r.normal(0, 0.3, rest.shape),
                       np.where(np.arange(rest.size).reshape(rest.shape) == 7, rest + 0.4, rest)):
                disp = _kernel.Displacement(cp - rest, np.float32)
                self.assertIsNotNone(disp.unscaled)
                got = b._deform(cp, out_dtype=np.float32)
                with mock.patch.object(_kernel.Displacement, "_unscaled",
                                       lambda self, scaled, dtype: None):
                    want = b._deform(cp, out_dtype=np.float32)
                with self.subTest(degrees=degrees, sparse=disp.sparse):
                    np.testing.assert_allclose(got, want, rtol=0,
                                               atol=4e-7 * (np.abs(pts).max() + 1))

    def test_near_the_largest_float32(self):
        pts = _points(500, 5).astype(np.float32)
        b = ffd.FFD(pts, *BOX, (3, 3, 3))
        rest = b.rest_control_points
        cp = rest.copy()
        cp[1, 2, 1, 0] += 5e37
        disp = _kernel.Displacement(cp - rest, np.float32)
        self.assertIsNone(disp.unscaled)
        got = b.deform(cp, out_dtype=np.float32)
        self.assertTrue(np.isfinite(got).all())
        want = _brute(ffd.FFD(pts, *BOX, (3, 3, 3), dtype=np.float64).stu, cp)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e32)


class TestFiniteness(unittest.TestCase):
    """A deform whose result cannot overflow (``max |p| + 2 max |P - P_rest|`` far below the
    type's largest value) skips the finiteness pass; one that can is still checked."""

    def test_overflow_is_still_reported(self):
        pts = np.array([[0.5, 0.5, 0.5], [0.1, 0.2, 0.3]]) * 3.0e38
        box = ((0.0, 0.0, 0.0), (3.4e38, 0.0, 0.0), (0.0, 3.4e38, 0.0), (0.0, 0.0, 3.4e38))
        for dtype in (np.float32, np.float64):
            b = ffd.FFD(pts.astype(dtype), *box, (1, 1, 1), dtype=dtype)
            cp = b.rest_control_points
            cp[..., 0] += 3.0e38                    # pushes x past float32's largest value
            with self.subTest(dtype=dtype):
                with self.assertRaisesRegex(ValueError, "overflow"):
                    b.deform(cp, out_dtype=np.float32)
                out = b.deform(cp, out_dtype=np.float64)   # float64 holds it
                self.assertTrue(np.isfinite(out).all())
                np.testing.assert_allclose(out[:, 0], pts[:, 0] + 3.0e38, rtol=1e-6)

    def test_a_displacement_beyond_the_tables_type_is_reported(self):
        # float32 tables sum in float32: a displacement beyond its range can overflow there
        # even for a float64 result (numpy 2 keeps float32 times a Python float in float32,
        # numpy 1 made it float64), so the bound uses the smaller of the two types' limits:
        # the result is checked, refused or finite (and right), never inf or NaN
        pts = np.array([[0.5, 0.5, 0.5], [0.1, 0.2, 0.3]])
        b = ffd.FFD(pts, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0),
                    (1, 1, 1), dtype=np.float32)
        cp = b.rest_control_points
        cp[..., 0] += 1e39
        with self.assertRaisesRegex(ValueError, "overflow"):
            b.deform(cp, out_dtype=np.float32)
        try:
            out = b.deform(cp, out_dtype=np.float64)
        except ValueError as exc:
            self.assertIn("overflow", str(exc))
        else:
            np.testing.assert_allclose(out[:, 0], pts[:, 0] + 1e39, rtol=1e-6)
            np.testing.assert_array_equal(out[:, 1:], pts[:, 1:])
        b64 = ffd.FFD(pts, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                      (0.0, 0.0, 1.0), (1, 1, 1), dtype=np.float64)
        np.testing.assert_allclose(b64.deform(cp)[:, 0], pts[:, 0] + 1e39, rtol=1e-12)

    def test_bounded_deform_skips_the_check(self):
        pts = _points(2000, seed=23)
        b = ffd.FFD(pts, *BOX, (3, 3, 3))
        cp = b.rest_control_points + np.random.default_rng(24).normal(0, 0.5, (4, 4, 4, 3))
        calls = []
        real = ffd.binding._finite_result
        with mock.patch.object(ffd.binding, "_finite_result",
                               lambda *a: calls.append(1) or real(*a)):
            out = b.deform(cp, out_dtype=np.float32)
        self.assertEqual(calls, [])
        np.testing.assert_allclose(out, _brute(b.stu, cp), atol=1e-5)
        self.assertTrue(np.isfinite(out).all())


class TestBatchesAndBand(unittest.TestCase):
    """The factored sum's matrix products run as one batched product of ``sub`` columns per
    block (and the rest of the block): the same sums as one product per ``sub`` columns. A
    lattice displaced in some layers of the third axis only sums the band between the first
    and the last of them (``Displacement.band``): the same deformation as every layer's."""

    def _per_sub(self, tables, disp, out, base):
        """The factored sum with one plain matrix product per ``sub`` columns (no batches),
        as the kernel made it before, for reference (float32 all the way)."""
        a, b, f = _kernel.plan(disp.degrees)
        f0, f1 = disp.band
        n = out.shape[0]
        if isinstance(tables, _kernel.Paired):
            w = tables.pair.reshape(-1, n)
            last = tables.last[f0:f1]
        else:
            w = (tables[a][:, None, :] * tables[b][None, :, :]).reshape(-1, n)
            last = tables[f][f0:f1]
        _block, sub = _kernel.sizes(disp.degrees, 4, isinstance(tables, _kernel.Paired))
        y = np.empty((disp.unscaled.shape[0], n), dtype=np.float32)
        for q in range(0, n, sub):
            np.matmul(disp.unscaled, w[:, q:q + sub], out=y[:, q:q + sub])
        d = np.einsum("fxc,fc->xc", y.reshape(f1 - f0, 3, n), last)
        np.add(base, d.T, out=out)
        return out

    def test_batched_products_match_one_product_per_sub(self):
        r = np.random.default_rng(21)
        for degrees in ((3, 3, 3), (1, 3, 2), (2, 3, 2)):
            block, sub = _kernel.sizes(degrees, 4, True)
            # one point, less than a product, whole products, a remainder, several blocks
            for n in (1, sub - 1, 3 * sub, 3 * sub + 5, block + sub + 7, 2 * block + 1):
                pts = _points(n, seed=n).astype(np.float32)
                for paired in (True, False):
                    limit = binding_module.PAIRED_BYTES_LIMIT if paired else 0
                    with self.subTest(degrees=degrees, n=n, paired=paired), \
                            mock.patch.object(binding_module, "PAIRED_BYTES_LIMIT", limit):
                        b = ffd.FFD(pts, *BOX, degrees)
                        self.assertEqual(isinstance(b._tables, _kernel.Paired), paired)
                        rest = b.rest_control_points
                        disp = _kernel.Displacement(
                            r.normal(0.0, 0.2, rest.shape), np.float32)
                        self.assertFalse(disp.sparse)
                        want = self._per_sub(b._tables, disp, np.empty_like(pts), pts)
                        for threads, min_parallel in ((1, _kernel.MIN_PARALLEL), (2, 2000),
                                                      (3, 1500)):
                            # (thread slices that start and end inside blocks and products)
                            with mock.patch.object(_kernel, "MIN_PARALLEL", min_parallel):
                                got = _kernel.displace(b._tables, disp, np.empty_like(pts),
                                                       threads=threads, base=pts)
                            # (BLAS may round a batched product differently in the last bit)
                            np.testing.assert_allclose(got, want, rtol=0, atol=2e-6)
                            if threads > 1 and n >= 2 * min_parallel:
                                parts = parallel.slices(n, threads, min_parallel)
                                self.assertGreater(len(parts), 1)

    def test_products_match_one_product(self):
        # the batched products of sub columns, on views (strided rows), with and without a
        # remainder, and fewer columns than one product
        r = np.random.default_rng(3)
        matrix = r.random((12, 16), dtype=np.float32)
        wide = r.random((16, 1000), dtype=np.float32)
        for c in (1, 63, 64, 3 * 64, 3 * 64 + 5, 700):
            with self.subTest(columns=c):
                w = wide[:, 7:7 + c]                    # a strided view, as the tables' rows
                out = np.full((12, c), np.nan, dtype=np.float32)
                self.assertIs(_kernel.products(matrix, w, out, 64), out)
                np.testing.assert_allclose(out, matrix @ w, rtol=2e-6, atol=0)

    def test_band_of_the_displaced_layers(self):
        # the third axis is 0, 1 and 2 in turn
        r = np.random.default_rng(5)
        pts = _points(3000, seed=9)
        self.assertEqual([_kernel.plan(d)[2] for d in ((3, 3, 3), (4, 2, 5), (5, 4, 2))],
                         [0, 1, 2])
        for degrees in ((3, 3, 3), (2, 5, 4), (4, 2, 5), (5, 4, 2)):
            f = _kernel.plan(degrees)[2]
            size = degrees[f] + 1
            for layers in ((1,), (1, 2), (0, size - 1), tuple(range(size))):
                with self.subTest(degrees=degrees, layers=layers):
                    b = ffd.FFD(pts, *BOX, degrees, dtype=np.float64)
                    rest = b.rest_control_points
                    delta = np.zeros(rest.shape)
                    where = [slice(None)] * 3
                    where[f] = list(layers)
                    delta[tuple(where)] = r.normal(0.0, 0.3, delta[tuple(where)].shape)
                    with mock.patch.object(_kernel, "sparse_pays",
                                           lambda moved, degrees, **_: False):
                        disp = _kernel.Displacement(delta, np.float64)
                        self.assertEqual(disp.band, (min(layers), max(layers) + 1))
                        self.assertEqual(disp.matrix.shape[0], 3 * (max(layers) + 1 - min(layers)))
                        got = b.deform(rest + delta)
                    np.testing.assert_allclose(got, _brute(b.stu, rest + delta), rtol=0,
                                               atol=1e-12)

    def test_band_with_paired_and_per_frame_tables(self):
        # float32 Paired tables (a band of the last axis' table), and ffd.apply (tables made
        # per frame): the same deformation as every layer's sum, and as the brute force
        r = np.random.default_rng(8)
        pts = _points(6000, seed=4).astype(np.float32)
        for degrees in ((3, 1, 3), (3, 3, 1), (1, 3, 3)):
            f = _kernel.plan(degrees)[2]
            with self.subTest(degrees=degrees):
                b = ffd.FFD(pts, *BOX, degrees)
                self.assertIsInstance(b._tables, _kernel.Paired)
                rest = b.rest_control_points
                delta = np.zeros(rest.shape)
                where = [slice(None)] * 3
                where[f] = slice(1, 2)                  # one layer: band (1, 2)
                delta[tuple(where)] = r.normal(0.0, 0.3, delta[tuple(where)].shape)
                cp = rest + delta
                everything = (lambda moved, degrees, **_: False)
                with mock.patch.object(_kernel, "sparse_pays", everything):
                    self.assertEqual(_kernel.Displacement(delta, np.float32).band, (1, 2))
                    got = b._deform(cp, out_dtype=np.float64)
                    streamed = ffd.apply(pts, *BOX, cp, dtype=np.float32)
                b64 = ffd.FFD(pts, *BOX, degrees, dtype=np.float64)
                want = _brute(b64.stu, cp)
                np.testing.assert_allclose(got, want, rtol=0, atol=2e-6)
                np.testing.assert_allclose(streamed, want, rtol=0, atol=2e-6)

    def test_the_band_counts_in_the_choice(self):
        # 8 points of two layers (a lattice lifted in its middle): the factored sum of the
        # two layers' terms costs half that of all four, and beats the sparse sum
        degrees = (3, 3, 3)
        full = _kernel.multiply_adds(1, degrees)
        self.assertEqual(_kernel.multiply_adds(1, degrees, third=2), 16 + 3 * 16 * 2 + 3 * 2)
        self.assertLess(_kernel.multiply_adds(1, degrees, third=2), full)
        self.assertTrue(_kernel.sparse_pays(8, degrees))
        self.assertFalse(_kernel.sparse_pays(8, degrees, third=2))
        rest = ffd.lattice_points(*BOX, 3, 3, 3)
        delta = np.zeros(rest.shape)
        f = _kernel.plan(degrees)[2]
        where = [slice(1, 3)] * 3
        delta[tuple(where)] = 0.4
        disp = _kernel.Displacement(delta, np.float32)
        self.assertEqual(disp.band, (1, 3))
        self.assertFalse(disp.sparse)
        self.assertEqual(f, 0)


class TestSparseSum(unittest.TestCase):
    """A lattice with few displaced points is summed over those alone (the kernel's sparse
    sum): the same deformation as the factored sum over every point, and as the brute force."""

    def _displaced(self, rest, count, seed):
        r = np.random.default_rng(seed)
        flat = rest.copy().reshape(-1, 3)
        chosen = r.choice(flat.shape[0], count, replace=False)
        flat[chosen] += r.normal(0.0, 0.3, (count, 3))
        return flat.reshape(rest.shape)

    def _factored(self, fn):
        with mock.patch.object(_kernel, "sparse_pays", lambda moved, degrees, **_: False):
            return fn()

    def _sparse(self, fn):
        with mock.patch.object(_kernel, "sparse_pays", lambda moved, degrees, **_: True):
            return fn()

    def test_both_ways_agree_with_the_brute_force(self):
        pts = _points(3000, seed=11, spread=(-0.2, 1.2))
        for degrees in ((3, 3, 3), (7, 2, 5), (16, 1, 4), (1, 1, 1)):
            for outside in ("KEEP", "FALLOFF"):
                for dtype in (np.float32, np.float64):
                    b = ffd.FFD(pts, *BOX, degrees, outside=outside, falloff=0.3, dtype=dtype)
                    for count in (1, 2, 5):
                        cp = self._displaced(b.rest_control_points, count, seed=count)
                        disp = self._sparse(
                            lambda: _kernel.Displacement(cp - b.rest_control_points, dtype))
                        with self.subTest(degrees=degrees, outside=outside,
                                          dtype=dtype.__name__, count=count):
                            self.assertTrue(disp.sparse)
                            self.assertEqual(disp.points.shape[0], count)
                            sparse = self._sparse(lambda: b.deform(cp))
                            factored = self._factored(lambda: b.deform(cp))
                            scale = np.abs(cp - b.rest_control_points).max()
                            tol = (1e-6 if dtype == np.float32 else 1e-13) * scale
                            np.testing.assert_allclose(sparse, factored, rtol=0, atol=tol)
                            streamed = self._sparse(lambda: ffd.apply(
                                pts, *BOX, cp, outside=outside, falloff=0.3, dtype=dtype))
                            np.testing.assert_allclose(streamed, factored, rtol=0, atol=tol)
                            if outside == "KEEP":
                                inside = b.inside
                                np.testing.assert_allclose(sparse[inside],
                                                           _brute(b.stu[inside], cp),
                                                           rtol=0, atol=tol + 1e-12)
                                np.testing.assert_array_equal(sparse[~inside], pts[~inside])

    def test_threads_and_blocks_agree(self):
        n = 3 * _kernel.MIN_PARALLEL + 123
        pts = _points(n, seed=12)
        b = ffd.FFD(pts, *BOX, (3, 3, 3))
        cp = self._displaced(b.rest_control_points, 3, seed=4)
        one = b._deform(cp, threads=1)
        np.testing.assert_allclose(b._deform(cp, threads=2), one, rtol=0, atol=1e-6)
        np.testing.assert_allclose(self._factored(lambda: b._deform(cp, threads=1)), one,
                                   rtol=0, atol=1e-6)

    def test_memory_bounded_with_many_displaced_points(self):
        # 17^3 with 700 displaced points is still summed sparsely: the weight rows of
        # a block stay within the kernel's block budget, not K rows of a full block
        import tracemalloc
        pts = _points(20000, seed=13)
        b = ffd.FFD(pts, *BOX, (16, 16, 16))
        cp = self._displaced(b.rest_control_points, 700, seed=2)
        self.assertTrue(_kernel.Displacement(cp - b.rest_control_points, np.float32).sparse)
        tracemalloc.start()
        try:
            b._deform(cp, threads=1, out_dtype=np.float32)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        self.assertLess(peak, 3 * _kernel._BLOCK_BYTES + 2 * pts.nbytes)

    def test_choice_follows_the_cost(self):
        rest = ffd.lattice_points(*BOX, 3, 3, 3)
        few = _kernel.Displacement(self._displaced(rest, 2, seed=1) - rest, np.float32)
        many = _kernel.Displacement(self._displaced(rest, 64, seed=1) - rest, np.float32)
        self.assertTrue(few.sparse)
        self.assertFalse(many.sparse)
        self.assertTrue(_kernel.sparse_pays(1, (3, 3, 3)))
        self.assertFalse(_kernel.sparse_pays(64, (3, 3, 3)))
        self.assertTrue(_kernel.sparse_pays(64, (7, 7, 7)))    # 8^3: 1,624 per point
        # the rows each axis uses: those of the displaced points' indices
        rows = [sorted(set(few.points[:, ax])) for ax in range(3)]
        self.assertEqual([list(r) for r in few.rows], rows)

    def test_rounding_noise_counts_as_unmoved(self):
        # control points carried between spaces differ from the rest by ~1e-16 of the
        # coordinates: with float32 tables that is no displacement (far below its rounding)
        rest = ffd.lattice_points(*BOX, 3, 3, 3)
        r = np.random.default_rng(3)
        cp = rest * (1.0 + r.normal(0.0, 1e-16, rest.shape))
        cp[1, 2, 1] += (0.0, 0.0, 0.5)
        disp = _kernel.Displacement(cp - rest, np.float32)
        self.assertTrue(disp.sparse)
        self.assertEqual(disp.points.tolist(), [[1, 2, 1]])
        # float64 tables keep displacements down to 1e-150 of the largest: all count there
        self.assertFalse(_kernel.Displacement(cp - rest, np.float64).sparse)

    def test_rows_of_some_indices_are_those_of_the_full_table(self):
        r = np.random.default_rng(5)
        x = np.concatenate([r.random(5000), [0.0, 1.0, 1e-12, 1.0 - 1e-12, 0.5]])
        for n in (1, 2, 3, 5, 16):
            full = np.empty((n + 1, x.size), dtype=np.float32)
            volume._bernstein_rows(n, x, full, 1e-10)
            for which in ([0], [n], [n // 2], sorted({0, n // 2, n}), list(range(n + 1))):
                some = np.empty((len(which), x.size), dtype=np.float32)
                volume._bernstein_rows(n, x, some, 1e-10, which)
                with self.subTest(n=n, which=which):
                    np.testing.assert_array_equal(some, full[which])


class TestParallel(unittest.TestCase):
    def test_slices_cover_in_order(self):
        for n in (0, 1, 5, 10, 1001):
            for parts in (1, 2, 3, 7):
                with self.subTest(n=n, parts=parts):
                    sl = parallel.slices(n, parts)
                    covered = [i for s in sl for i in range(s.start, s.stop)]
                    self.assertEqual(covered, list(range(n)))
                    sizes = [s.stop - s.start for s in sl]
                    self.assertLessEqual(max(sizes) - min(sizes), 1)

    def test_run_chunks_results_in_order(self):
        for workers in (None, 1, 2, 4):
            with self.subTest(workers=workers):
                res = parallel.run_chunks(lambda s: (s.start, s.stop), 1000, 100,
                                          workers=workers)
                self.assertEqual(res[0][0], 0)
                self.assertEqual(res[-1][1], 1000)
                for a, b in zip(res, res[1:]):
                    self.assertEqual(a[1], b[0])
                if workers and workers > 1:
                    self.assertEqual(len(res), workers)
        self.assertEqual(parallel.run_chunks(lambda s: s, 50, 100, workers=4), [slice(0, 50)])

    def test_runs_on_other_threads(self):
        seen = set()
        lock = threading.Lock()

        def fn(sl):
            with lock:
                seen.add(threading.get_ident())
            return sl.stop - sl.start

        self.assertEqual(sum(parallel.run_chunks(fn, 100, 10, workers=2)), 100)
        if parallel.WORKERS > 1:
            self.assertEqual(len(seen), 2)

    def test_exception_propagates_and_pool_survives(self):
        def fn(sl):
            if sl.start == 0:
                raise KeyError("first")
            return 1

        with self.assertRaises(KeyError):
            parallel.run_chunks(fn, 100, 10, workers=3)
        self.assertEqual(parallel.run_chunks(lambda s: 1, 100, 10, workers=3), [1, 1, 1])

    def test_nested_calls_do_not_deadlock(self):
        def inner(sl):
            return sum(parallel.run_chunks(lambda s: s.stop - s.start, 40, 5, workers=4))

        self.assertEqual(parallel.run_chunks(inner, 100, 10, workers=4), [40] * 4)

    def test_threads_for_says_what_run_chunks_uses(self):
        # the given count (or the default) in the caller; 1 inside the pool's threads, where
        # a nested call runs plainly
        self.assertEqual(parallel.threads_for(3), 3)
        self.assertEqual(parallel.threads_for(0), 1)
        self.assertEqual(parallel.threads_for(), parallel.thread_count())
        inside = parallel.run_chunks(lambda s: (parallel.threads_for(4),
                                                threading.current_thread().name), 100, 10,
                                     workers=2)
        self.assertEqual(inside[0][0], 4)                   # the calling thread's slice
        self.assertEqual(inside[1][0], 1)                   # a worker's
        self.assertTrue(inside[1][1].startswith("morph"))


if __name__ == "__main__":
    unittest.main()
