# SPDX-License-Identifier: GPL-3.0-or-later
"""The FFD binding made in one pass over blocks split between threads (techniques §5;
issue 15): the same binding on one thread and on several, points inside, outside and in
the falloff, and its tables against the Bernstein polynomials term by term; the sliding
FFD (a lattice translated relative to fixed points) against ``ffd.apply``."""

import math
import os
import unittest

import numpy as np

from morph_addon import ffd
from morph_addon.ffd import _kernel
from morph_addon.ffd import binding as binding_module

BOX = ((0.5, -1.0, 2.0), (2.0, 0.0, 0.3), (0.2, 1.5, 0.0), (0.0, -0.1, 1.0))


def _points(n, seed, spread):
    r = np.random.default_rng(seed)
    stu = r.uniform(*spread, (n, 3))
    return np.asarray(BOX[0]) + stu @ np.stack(BOX[1:])


def _with_threads(threads, make):
    """``make()`` with ``threads`` threads for bindings (MORPH_THREADS) and streamed FFDs
    (binding.STREAM_THREADS, None by default: chosen by the sum)."""
    saved = os.environ.get("MORPH_THREADS")
    saved_stream = binding_module.STREAM_THREADS
    os.environ["MORPH_THREADS"] = str(threads)
    binding_module.STREAM_THREADS = threads
    try:
        return make()
    finally:
        binding_module.STREAM_THREADS = saved_stream
        if saved is None:
            os.environ.pop("MORPH_THREADS", None)
        else:
            os.environ["MORPH_THREADS"] = saved


class TestBindThreads(unittest.TestCase):
    # enough points for two threads (binding._PARALLEL_BIND per thread) and several blocks
    N = 2 * binding_module._PARALLEL_BIND + 12345

    def check_same(self, pts, **kw):
        one = _with_threads(1, lambda: ffd.FFD(pts, *BOX, (3, 2, 4), **kw))
        two = _with_threads(2, lambda: ffd.FFD(pts, *BOX, (3, 2, 4), **kw))
        np.testing.assert_array_equal(one.inside, two.inside)
        for a, b in zip(one._tables, two._tables):
            np.testing.assert_array_equal(a, b)
        for name in ("_rows", "_weight"):
            a, b = getattr(one, name), getattr(two, name)
            self.assertEqual(a is None, b is None, name)
            if a is not None:
                np.testing.assert_array_equal(a, b)
        cp = one.rest_control_points + np.random.default_rng(5).normal(
            scale=0.1, size=one.rest_control_points.shape)
        np.testing.assert_array_equal(one.deform(cp), two.deform(cp))
        return one

    def test_all_inside(self):
        b = self.check_same(_points(self.N, 1, (0.0, 1.0)))
        self.assertIsNone(b._rows)

    def test_some_outside_keep(self):
        pts = _points(self.N, 2, (-0.3, 1.3))
        # a run of outside points at the start of the second thread's slice
        pts[self.N // 2:self.N // 2 + 40000] += 100.0
        b = self.check_same(pts)
        inside = b.inside
        self.assertTrue(0 < inside.sum() < self.N)
        np.testing.assert_array_equal(b._rows, np.flatnonzero(inside))

    def test_tables_hold_only_the_evaluated_points(self):
        # a lattice over part of the mesh keeps tables for the points inside only
        pts = _points(self.N, 9, (-2.0, 2.0))
        for threads in (1, 2):
            b = _with_threads(threads, lambda: ffd.FFD(pts, *BOX, (3, 2, 4)))
            m = int(b.inside.sum())
            self.assertTrue(0 < m < self.N / 4)
            want = (pts.nbytes + b.inside.nbytes + 8 * m      # points, mask, row indices
                    + (4 + 3 + 5) * 4 * m)                     # float32 tables of m points
            self.assertEqual(b.nbytes, want)
            for table in b._tables:
                self.assertTrue(table.flags.c_contiguous)
                self.assertEqual(table.shape[1], m)
                self.assertTrue(table.base is None or table.base.nbytes == table.nbytes)

    def test_falloff(self):
        pts = _points(self.N, 3, (-0.3, 1.3))
        b = self.check_same(pts, outside="FALLOFF", falloff=0.5)
        self.assertIsNotNone(b._weight)
        self.assertTrue((b._weight > 0).all() and (b._weight <= 1).all())
        self.assertGreater(len(b._rows), b.inside.sum())

    def test_nothing_inside(self):
        b = self.check_same(_points(self.N, 4, (2.0, 3.0)))
        self.assertEqual(len(b._rows), 0)
        np.testing.assert_array_equal(b.deform(b.rest_control_points + 1.0), b._p)

    def test_streamed_apply_equals_the_binding(self):
        # apply makes each block's tables and sums them at once (no binding kept): the
        # same deformation as a binding's, on one thread or two, inside, outside, falloff
        rng = np.random.default_rng(7)
        pts = _points(self.N, 8, (-0.3, 1.3))
        for kw in ({}, {"outside": "FALLOFF", "falloff": 0.4}):
            for dtype in (np.float32, np.float64):
                b = ffd.FFD(pts, *BOX, (3, 2, 4), dtype=dtype, **kw)
                cp = b.rest_control_points + rng.normal(scale=0.1,
                                                        size=b.rest_control_points.shape)
                want = b.deform(cp, out_dtype=dtype)
                for threads in (1, 2):
                    got, inside = _with_threads(threads, lambda: ffd.apply(
                        pts, *BOX, cp, dtype=dtype, out_dtype=dtype, with_inside=True, **kw))
                    with self.subTest(kw=kw, dtype=dtype, threads=threads):
                        self.assertEqual(got.dtype, dtype)
                        self.assertEqual(inside, int(b.inside.sum()))
                        scale = np.abs(cp - b.rest_control_points).max()
                        tol = (1e-6 if dtype == np.float32 else 1e-13) * scale
                        np.testing.assert_allclose(got, want, rtol=0, atol=tol)
        # an undeformed lattice returns the points exactly
        b = ffd.FFD(pts, *BOX, (3, 3, 3))
        np.testing.assert_array_equal(ffd.apply(pts, *BOX, b.rest_control_points), pts)

    def test_tables_are_bernstein(self):
        pts = _points(3000, 6, (-0.1, 1.1))
        for degrees in ((1, 1, 1), (3, 5, 2), (16, 12, 7)):
            b = ffd.FFD(pts, *BOX, degrees, dtype=np.float64)
            stu = b.stu[b._rows] if b._rows is not None else b.stu
            wants = []
            for ax in range(3):
                n = degrees[ax]
                x = stu[:, ax]
                want = np.stack([math.comb(n, i) * x ** i * (1 - x) ** (n - i)
                                 for i in range(n + 1)])
                want[want < 1e-60] = 0.0
                wants.append(want)
            if isinstance(b._tables, _kernel.Paired):
                # the outer products of two axes' tables, and the third axis' table
                a, bb, f = b._tables.axes
                self.assertEqual(degrees, (1, 1, 1))
                with self.subTest(degrees=degrees, axis="pair"):
                    np.testing.assert_allclose(b._tables.pair,
                                               wants[a][:, None] * wants[bb][None],
                                               rtol=1e-13, atol=1e-300)
                    np.testing.assert_allclose(b._tables.last, wants[f], rtol=1e-13,
                                               atol=1e-300)
                continue
            for ax, table in enumerate(b._tables):
                with self.subTest(degrees=degrees, axis=ax):
                    np.testing.assert_allclose(table, wants[ax], rtol=1e-13, atol=1e-300)

    def test_tiny_entries_zero(self):
        # points on the box faces: every entry below the float32 cut is stored as 0
        pts = np.asarray(BOX[0]) + np.array([[0.0, 0.5, 1.0], [1e-3, 1.0, 0.0]]) @ np.stack(BOX[1:])
        b = ffd.FFD(pts, *BOX, (16, 16, 16))
        for table in b._tables:
            self.assertFalse(((table > 0) & (table < 1e-10)).any())


class TestSliding(unittest.TestCase):
    """``ffd.SlidingFFD``: points bound to a box's edges once, deformed for any origin (a
    lattice translated relative to them) as ``ffd.apply`` deforms them."""
    N = 2 * binding_module._PARALLEL_BIND + 12345      # two threads, several blocks

    def setUp(self):
        self.pts = _points(self.N, 11, (-0.3, 1.3))
        self.rng = np.random.default_rng(12)

    def test_equals_apply_at_any_origin(self):
        o, s, t, u = (np.asarray(v, dtype=np.float64) for v in BOX)
        for kw in ({}, {"outside": "FALLOFF", "falloff": 0.4}):
            for dtype in (np.float32, np.float64):
                for threads in (1, 2):
                    sliding = _with_threads(threads, lambda: ffd.SlidingFFD(
                        self.pts, s, t, u, dtype=dtype, **kw))
                    for shift in ((0.0, 0.0, 0.0), (0.37, -0.2, 0.05), (-1.1, 0.4, 0.9)):
                        origin = o + shift
                        for shape in ((4, 3, 5), (2, 2, 2)):
                            rest = ffd.lattice_points(origin, s, t, u,
                                                      *(n - 1 for n in shape))
                            cp = rest + self.rng.normal(scale=0.1, size=rest.shape)
                            want, n_in = ffd.apply(self.pts, origin, s, t, u, cp,
                                                   dtype=dtype, out_dtype=dtype,
                                                   with_inside=True, **kw)
                            got, inside = _with_threads(threads, lambda: sliding.deform(
                                origin, cp, out_dtype=dtype, with_inside=True))
                            with self.subTest(kw=kw, dtype=dtype, threads=threads,
                                              shift=shift, shape=shape):
                                self.assertEqual(got.dtype, dtype)
                                self.assertEqual(inside, n_in)
                                self.assertGreater(n_in, 0)
                                self.assertLess(n_in, self.N)
                                scale = np.abs(cp - rest).max()
                                tol = (2e-6 if dtype == np.float32 else 1e-12) * scale
                                np.testing.assert_allclose(got, want, rtol=0, atol=tol)
                            # an undeformed lattice returns the points exactly
                            np.testing.assert_array_equal(
                                sliding.deform(origin, rest, out_dtype=np.float64), self.pts)

    def test_far_from_the_origin(self):
        # points and box 1e4 away from their space's origin: the local coordinates' rounding
        # is relative to that distance (see the class), still far below float32's
        far = np.array([1e4, -2e4, 5e3])
        pts = self.pts + far
        o, s, t, u = (np.asarray(v, dtype=np.float64) for v in BOX)
        sliding = ffd.SlidingFFD(pts, s, t, u, dtype=np.float64)
        rest = ffd.lattice_points(o + far, s, t, u, 3, 3, 3)
        cp = rest + self.rng.normal(scale=0.1, size=rest.shape)
        want = ffd.apply(pts, o + far, s, t, u, cp, dtype=np.float64)
        np.testing.assert_allclose(sliding.deform(o + far, cp), want, rtol=0, atol=1e-9)

    def test_inputs_untouched_and_own_copy(self):
        pts = self.pts.astype(np.float32)
        keep = pts.copy()
        o, s, t, u = (np.asarray(v, dtype=np.float64) for v in BOX)
        sliding = ffd.SlidingFFD(pts, s, t, u)
        rest = ffd.lattice_points(o, s, t, u, 2, 2, 2)
        cp = rest + 0.05
        cp_keep = cp.copy()
        first = sliding.deform(o, cp, out_dtype=np.float32)
        np.testing.assert_array_equal(pts, keep)
        np.testing.assert_array_equal(cp, cp_keep)
        pts += 1.0                                  # the caller's array changes later
        np.testing.assert_array_equal(sliding.deform(o, cp, out_dtype=np.float32), first)
        self.assertEqual(sliding.n_points, self.N)
        self.assertLessEqual(sliding.nbytes, ffd.sliding_bytes(self.N, np.float32))
        self.assertGreaterEqual(sliding.nbytes, self.N * (12 + 24))

    def test_bad_input_is_refused_by_name(self):
        o, s, t, u = (np.asarray(v, dtype=np.float64) for v in BOX)
        bad = self.pts.copy()
        bad[5, 1] = np.nan
        cases = [
            (lambda: ffd.SlidingFFD(bad, s, t, u), "points"),
            (lambda: ffd.SlidingFFD(self.pts, s, t, s + 1e-300 * u), "coplanar"),
            (lambda: ffd.SlidingFFD(self.pts, s, t, u, outside="WRAP"), "outside"),
            (lambda: ffd.SlidingFFD(self.pts, s, t, u, falloff=-1.0), "falloff"),
            (lambda: ffd.SlidingFFD(self.pts, s, t, u, dtype=np.int32), "dtype"),
            (lambda: ffd.sliding_bytes(-1), "n_vertices"),
        ]
        sliding = ffd.SlidingFFD(self.pts[:100], s, t, u)
        rest = ffd.lattice_points(o, s, t, u, 2, 2, 2)
        cases += [
            (lambda: sliding.deform((np.nan, 0.0, 0.0), rest), "origin"),
            (lambda: sliding.deform(o, rest[:, :, :, :2]), "control_points"),
            # a finite origin whose local coordinates overflow: refused, never inf or NaN
            (lambda: sliding.deform((1e308, -1e308, 1e308), rest), "overflow"),
        ]
        for call, word in cases:
            with self.subTest(word=word):
                with self.assertRaises(ValueError) as caught:
                    call()
                self.assertIn(word, str(caught.exception))

    def test_same_digits_on_any_thread_count(self):
        # threads take whole blocks: a streamed frame is the same, bit for bit, on one, two
        # or three threads (every control point displaced: the factored sum's products)
        o, s, t, u = (np.asarray(v, dtype=np.float64) for v in BOX)
        pts = self.pts.astype(np.float32)
        rest = ffd.lattice_points(o, s, t, u, 3, 3, 3)
        cp = rest + self.rng.normal(scale=0.1, size=rest.shape)
        sliding = ffd.SlidingFFD(pts, s, t, u)
        first = None
        for threads in (1, 2, 3):
            got = _with_threads(threads, lambda: (
                ffd.apply(pts, o, s, t, u, cp, dtype=np.float32, out_dtype=np.float32),
                sliding.deform(o, cp, out_dtype=np.float32)))
            if first is None:
                first = got
            for a, b in zip(first, got):
                np.testing.assert_array_equal(a, b, f"{threads} threads")

    def test_estimate_bounds_the_peak_allocation(self):
        # the whole construction, temporaries included (tracemalloc sees numpy's
        # allocations), within sliding_bytes, at a size where a temporary of 24 bytes a
        # point would exceed the estimate's allowance for the blocks
        import tracemalloc
        n = 600_000
        pts = _points(n, 13, (-0.3, 1.3)).astype(np.float32)
        s, t, u = (np.asarray(v, dtype=np.float64) for v in BOX[1:])
        tracemalloc.start()
        try:
            base = tracemalloc.get_traced_memory()[0]
            sliding = ffd.SlidingFFD(pts, s, t, u)
            peak = tracemalloc.get_traced_memory()[1] - base
        finally:
            tracemalloc.stop()
        self.assertLessEqual(peak, ffd.sliding_bytes(n, np.float32))
        self.assertGreaterEqual(peak, sliding.nbytes)

    def test_empty(self):
        o, s, t, u = (np.asarray(v, dtype=np.float64) for v in BOX)
        sliding = ffd.SlidingFFD(np.empty((0, 3)), s, t, u)
        out, inside = sliding.deform(o, ffd.lattice_points(o, s, t, u, 1, 1, 1) + 1.0,
                                     with_inside=True)
        self.assertEqual(out.shape, (0, 3))
        self.assertEqual(inside, 0)


if __name__ == "__main__":
    unittest.main()
