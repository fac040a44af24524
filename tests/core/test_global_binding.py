# SPDX-License-Identifier: GPL-3.0-or-later
"""global_deform.Binding (techniques §4): points bound once for repeated taper, twist and
bend give the functions' arrays bit for bit, for grids (runs of equal axis values, the
trigonometry once per run, runs crossing the blocks) and scattered points, every axis,
limits, float32 and float64; bad input is refused as by the functions."""

import math
import unittest
from unittest import mock

import numpy as np

from morph_addon import global_deform as gd


def _grid(side, dtype, axis=2):
    """A grid stood up along ``axis``: each row of ``side`` vertices shares its coordinate."""
    x, h = np.meshgrid(np.linspace(-1.0, 1.0, side), np.linspace(-0.7, 1.3, side))
    p = np.zeros((side * side, 3))
    p[:, axis] = h.ravel()
    p[:, (axis + 1) % 3] = x.ravel()
    p[:, (axis + 2) % 3] = 0.1 * np.sin(3.0 * x.ravel())
    return p.astype(dtype)


def _scattered(n, dtype, seed=0):
    return np.random.default_rng(seed).uniform(-2.0, 2.0, (n, 3)).astype(dtype)


CASES = (
    ("taper", lambda b, axis: b.taper(0.7, 0.2),
     lambda p, axis: gd.taper(p, axis, 0.7, 0.2)),
    ("taper limits", lambda b, axis: b.taper(1.0, 0.0, limits=(-0.2, 0.9)),
     lambda p, axis: gd.taper(p, axis, 1.0, 0.0, limits=(-0.2, 0.9))),
    ("twist", lambda b, axis: b.twist(1.7), lambda p, axis: gd.twist(p, 1.7, axis)),
    ("twist limits", lambda b, axis: b.twist(-2.1, limits=(-math.inf, 0.4)),
     lambda p, axis: gd.twist(p, -2.1, axis, limits=(-math.inf, 0.4))),
    ("bend", lambda b, axis: b.bend(0.8, center=0.1, direction=(axis + 1) % 3),
     lambda p, axis: gd.bend(p, 0.8, center=0.1, axis=axis, direction=(axis + 1) % 3)),
    ("bend limits", lambda b, axis: b.bend(-1.3, limits=(-0.3, 0.6), direction=(axis + 2) % 3),
     lambda p, axis: gd.bend(p, -1.3, limits=(-0.3, 0.6), axis=axis, direction=(axis + 2) % 3)),
    ("bend tiny k", lambda b, axis: b.bend(1e-7, direction=(axis + 1) % 3),
     lambda p, axis: gd.bend(p, 1e-7, axis=axis, direction=(axis + 1) % 3)),
)


class TestBinding(unittest.TestCase):
    def check(self, points, axis):
        b = gd.Binding(points, axis)
        for label, bound, free in CASES:
            with self.subTest(case=label, axis=axis, dtype=points.dtype.name, n=len(points)):
                got = bound(b, axis)
                want = free(points, axis)
                self.assertEqual(got.dtype, want.dtype)
                np.testing.assert_array_equal(got, want)
                self.assertFalse(np.shares_memory(got, points))
        return b

    def test_same_arrays_as_the_functions(self):
        for dtype in (np.float32, np.float64):
            for axis in (0, 1, 2):
                self.check(_grid(40, dtype, axis), axis)
                self.check(_scattered(3000, dtype, seed=axis), axis)

    def test_runs_crossing_blocks_and_threads(self):
        # blocks far smaller than the data: runs start and end inside blocks and span
        # several; on one thread and on the pool
        points = _grid(97, np.float32)
        with mock.patch.object(gd, "_BLOCK", 250), mock.patch.object(gd, "_MIN_CHUNK", 1000), \
                mock.patch.object(gd, "_THREADED_BLOCK", 300):
            b = self.check(points, 2)
            self.check(_scattered(5000, np.float32), 2)      # per row, on two threads
        starts, lengths = b._points.runs()
        self.assertEqual(len(lengths), 97)
        self.assertEqual(int(lengths.sum()), len(points))
        # a run's values really are repeated over its rows: the same as per row
        with mock.patch.object(gd, "_RUNS_FRACTION", 10 ** 9):     # no runs at all
            per_row = gd.twist(points, 1.3)
        np.testing.assert_allclose(b.twist(1.3), per_row, rtol=0, atol=1e-6)

    def test_runs_give_the_per_row_values(self):
        # values made once per run and repeated equal those made row by row (to rounding)
        points = _grid(61, np.float64)
        with mock.patch.object(gd, "_BLOCK", 333):
            by_run = [bound(gd.Binding(points, 2), 2) for _, bound, _ in CASES]
            with mock.patch.object(gd, "_RUNS_FRACTION", 10 ** 9):      # no runs at all
                self.assertEqual(gd.Binding(points, 2)._points.runs(), ())
                by_row = [bound(gd.Binding(points, 2), 2) for _, bound, _ in CASES]
        for (label, _, _), a, b in zip(CASES, by_run, by_row):
            with self.subTest(case=label):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)

    def test_any_memory_layout(self):
        # Fortran-ordered and strided inputs give the C-ordered input's arrays
        base = _scattered(500, np.float64, seed=9)
        for layout in (np.asfortranarray(base), np.repeat(base, 2, axis=0)[::2]):
            for label, bound, free in CASES:
                with self.subTest(case=label, contiguous=layout.flags.c_contiguous):
                    np.testing.assert_array_equal(free(layout, 2), free(base, 2))
                    np.testing.assert_array_equal(bound(gd.Binding(layout, 2), 2),
                                                  free(base, 2))

    def test_never_a_non_finite_result(self):
        # angles that overflow or underflow: a finite result or ValueError, never NaN
        f64 = np.array([[1.0, 0.0, 1e10], [1.0, 0.0, 0.0]])
        f32 = np.array([[1.0, 0.0, 1e-3], [1.0, 0.0, 0.0]], dtype=np.float32)
        calls = (
            lambda: gd.twist(f64, 1e300), lambda: gd.twist(f32, 1e39),
            lambda: gd.twist(f32, 1e30), lambda: gd.Binding(f64).twist(1e300),
            lambda: gd.bend(f32, 1e39), lambda: gd.Binding(f32).bend(1e39),
            lambda: gd.bend(np.array([[0.0, 0.0, 5e-324], [0.0, 0.0, 1.0]]), 1.0),
            lambda: gd.bend(np.array([[0.0, 0.0, 1e-45], [0.0, 0.0, 1.0]], np.float32), 1.0),
            lambda: gd.bend(f64, 1e300, limits=(-math.inf, 1e300)),
        )
        for index, call in enumerate(calls):
            with self.subTest(call=index):
                try:
                    out = call()
                except ValueError as exc:
                    self.assertIn("not finite", str(exc))
                else:
                    self.assertTrue(np.isfinite(out).all())
        # the subnormal spine point stays (its angle is below any rounding)
        out = gd.bend(np.array([[0.0, 0.0, 5e-324], [0.0, 0.0, 1.0]]), 1.0)
        np.testing.assert_array_equal(out[0], [0.0, 0.0, 5e-324])

    def test_input_kept_and_not_mutated(self):
        points = _grid(20, np.float64)
        before = points.copy()
        b = gd.Binding(points, 2)
        points += 1.0                   # the caller's array changes: the binding keeps its copy
        np.testing.assert_array_equal(b.twist(0.5), gd.twist(before, 0.5))
        np.testing.assert_array_equal(points, before + 1.0)
        self.assertEqual(b.n_points, 400)
        self.assertEqual(b.axis, 2)
        self.assertGreaterEqual(b.nbytes, before.nbytes)

    def test_integer_points_give_float64(self):
        b = gd.Binding(np.arange(30).reshape(10, 3), 2)
        self.assertEqual(b.twist(0.3).dtype, np.float64)
        self.assertEqual(b.dtype, np.float64)

    def test_bad_input(self):
        for bad in (np.zeros((3, 2)), [[np.nan, 0, 0]], [[np.inf, 0, 0]], None, "abc"):
            with self.subTest(bad=bad):
                with self.assertRaisesRegex(ValueError, r"^Binding: "):
                    gd.Binding(bad, 2)
        with self.assertRaisesRegex(ValueError, r"^Binding: "):
            gd.Binding(np.zeros((4, 3)), 3)
        b = gd.Binding(_grid(10, np.float32), 2)
        with self.assertRaisesRegex(ValueError, r"^twist: "):
            b.twist(float("nan"))
        with self.assertRaisesRegex(ValueError, r"^bend: "):
            b.bend(0.5, direction=2)
        with self.assertRaisesRegex(ValueError, r"^taper: "):
            gd.Binding(np.zeros((5, 3)), 2).taper()     # degenerate extent

    def test_empty(self):
        b = gd.Binding(np.zeros((0, 3), dtype=np.float32), 1)
        for call in (b.taper, lambda: b.twist(1.0), lambda: b.bend(1.0)):
            out = call()
            self.assertEqual(out.shape, (0, 3))
            self.assertEqual(out.dtype, np.float32)


if __name__ == "__main__":
    unittest.main()
