# SPDX-License-Identifier: GPL-3.0-or-later
"""FFD binding memory: per-axis tables (grows with the degree sum), the estimate
``ffd.binding_bytes`` and a clean MemoryError (techniques §5; issue 12 item 4)."""

import tracemalloc
import unittest
from unittest import mock

import numpy as np

from morph_addon import ffd
from morph_addon.ffd import _kernel
from morph_addon.ffd import binding as binding_module

BOX = ((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 2.0))


def _pts(n, dtype=np.float32, spread=(0.0, 1.0), seed=0):
    r = np.random.default_rng(seed)
    return (r.uniform(*spread, (n, 3)) * 2.0).astype(dtype)


class TestBindingMemory(unittest.TestCase):
    def test_4x4x4_at_most_100_bytes_per_vertex(self):
        for pdtype in (np.float32, np.float64):
            with self.subTest(points=pdtype.__name__):
                pts = _pts(20000, pdtype)
                b = ffd.FFD(pts, *BOX, (3, 3, 3))
                self.assertLessEqual(b.nbytes / len(pts), 100)
                if pdtype is np.float32:
                    # points (3 coordinates), inside flag, the 16 outer products of two
                    # axes' tables and the third axis' 4 entries (float32): 93 bytes
                    self.assertIsInstance(b._tables, _kernel.Paired)
                    self.assertEqual(b.nbytes, len(pts) * (3 * 4 + 1 + (16 + 4) * 4))
                else:
                    # with float64 points those would take 105 bytes: 12 table entries
                    self.assertNotIsInstance(b._tables, _kernel.Paired)
                    self.assertEqual(b.nbytes, len(pts) * (3 * 8 + 1 + 12 * 4))
        # partly inside: the row indices too; the outer products would pass 100 bytes
        pts = _pts(20000, np.float32, (-0.2, 1.2))
        b = ffd.FFD(pts, *BOX, (3, 3, 3), outside="FALLOFF", falloff=0.3)
        self.assertIsNotNone(b._rows)
        self.assertNotIsInstance(b._tables, _kernel.Paired)
        self.assertLessEqual(b.nbytes / len(pts), 100)

    def test_17x17x17_grows_with_degree_sum(self):
        n = 20000
        pts = _pts(n)
        b = ffd.FFD(pts, *BOX, (16, 16, 16))
        per_vertex = b.nbytes / n
        self.assertEqual(per_vertex, 3 * 4 + 1 + 51 * 4)
        # 1M vertices: well under 300 MB (a full weight matrix would be 19.7 GB)
        self.assertLess(per_vertex * 1_000_000, 0.8 * 300e6)
        self.assertLess(ffd.binding_bytes(1_000_000, (16, 16, 16), points_dtype=np.float32),
                        300e6)
        print(f"\n[ffd memory] 17^3 binding: {per_vertex:.0f} bytes/vertex, "
              f"{per_vertex:.0f} MB at 1M vertices; 4^3: "
              f"{ffd.FFD(pts, *BOX, (3, 3, 3)).nbytes / n:.0f} bytes/vertex")

    def test_estimate_bounds_nbytes(self):
        cases = [
            dict(degrees=(3, 3, 3)),
            dict(degrees=(16, 16, 16)),
            dict(degrees=(1, 7, 16), dtype=np.float64),
            dict(degrees=(3, 3, 3), spread=(-0.5, 1.5)),                      # partly inside
            dict(degrees=(4, 2, 5), spread=(-0.5, 1.5), outside="FALLOFF", falloff=0.4),
            dict(degrees=(4, 2, 5), spread=(0.0, 1.0), outside="FALLOFF", falloff=0.4),
        ]
        for case in cases:
            for pdtype in (np.float32, np.float64):
                with self.subTest(case=case, points=pdtype.__name__):
                    case = dict(case)
                    pts = _pts(5000, pdtype, case.pop("spread", (0.0, 1.0)))
                    dtype = case.pop("dtype", np.float32)
                    b = ffd.FFD(pts, *BOX, dtype=dtype, **case)
                    est = ffd.binding_bytes(len(pts), case["degrees"], dtype, pdtype)
                    self.assertLessEqual(b.nbytes, est)
                    scratch = binding_module._bind_scratch_bytes(case["degrees"])
                    # (where the outer products fit, the estimate covers them for every
                    # point, which a partly inside binding does not keep)
                    paired = binding_module._paired_fits(
                        case["degrees"], np.dtype(dtype).itemsize, np.dtype(pdtype).itemsize,
                        rows=False)
                    slack = binding_module.PAIRED_BYTES_LIMIT if paired else 40
                    self.assertLessEqual(est, b.nbytes + len(pts) * slack + scratch + 200_000)

    def test_estimate_bounds_the_peak_allocation(self):
        # Measured with tracemalloc (numpy reports its allocations there): the whole bind,
        # temporaries included, stays within the estimate.
        n = 150_000
        for degrees, outside, spread, block in (((3, 3, 3), "KEEP", (0.0, 1.0), None),
                                                ((16, 16, 16), "KEEP", (0.0, 1.0), None),
                                                ((6, 6, 6), "FALLOFF", (-0.3, 1.3), None),
                                                # partly inside, small bind blocks (their
                                                # scratch allowance no longer hides the row
                                                # and weight pieces held while joining them)
                                                ((3, 3, 3), "FALLOFF", (0.0, 1.0), 1024),
                                                ((3, 3, 3), "KEEP", (0.0, 1.0), 1024),
                                                ((1, 1, 1), "FALLOFF", (0.0, 1.0), 1024)):
            count = 600_000 if block else n         # (their scratch: a few bytes a point)
            pts = _pts(count, np.float32, spread)
            if block:       # and a point far outside in every block
                pts[::block] += 100.0
            with self.subTest(degrees=degrees, outside=outside, block=block), \
                    mock.patch.object(binding_module, "_BIND_BLOCK",
                                      block or binding_module._BIND_BLOCK):
                tracemalloc.start()
                try:
                    base = tracemalloc.get_traced_memory()[0]
                    b = ffd.FFD(pts, *BOX, degrees, outside=outside, falloff=0.3)
                    peak = tracemalloc.get_traced_memory()[1] - base
                finally:
                    tracemalloc.stop()
                est = ffd.binding_bytes(count, degrees, np.float32, np.float32)
                self.assertLessEqual(peak, est)
                self.assertGreaterEqual(peak, b.nbytes)

    def test_estimate_without_allocating_and_linear(self):
        # a billion vertices: only arithmetic
        big = ffd.binding_bytes(10**9, (16, 16, 16))
        self.assertGreater(big, 10**9 * 51 * 4)
        a = ffd.binding_bytes(1000, (3, 3, 3), points_dtype=np.float32)
        b = ffd.binding_bytes(2000, (3, 3, 3), points_dtype=np.float32)
        # the outer products fit: made before the first pass knows whether every point is
        # inside, with the row and weight pieces of the points seen (16 bytes a point)
        self.assertEqual(b - a, 1000 * (3 * 4 + 1 + (16 + 4) * 4 + 16))
        a = ffd.binding_bytes(1000, (3, 3, 3), points_dtype=np.float64)
        b = ffd.binding_bytes(2000, (3, 3, 3), points_dtype=np.float64)
        # per-axis tables with the row and weight pieces and their joined arrays
        self.assertEqual(b - a, 1000 * (3 * 8 + 1 + 12 * 4 + 32))
        self.assertLess(ffd.binding_bytes(0, (3, 3, 3)), 10_000)

    def test_estimate_bad_input(self):
        for args in ((-1, (3, 3, 3)), (1.5, (3, 3, 3)), (10, (0, 3, 3)), (10, (3, 3, 17)),
                     (10, (3, 3)), (10, (3, 3, 3), np.int32), (10, (3, 3, 3), np.float32, "x")):
            with self.subTest(args=args):
                with self.assertRaisesRegex(ValueError, r"^binding_bytes: "):
                    ffd.binding_bytes(*args)

    def test_memory_error_is_clean(self):
        pts = _pts(1000)
        good = ffd.FFD(pts, *BOX, (4, 4, 4))
        rest = good.rest_control_points

        def fail(*args, **kwargs):
            raise MemoryError

        with mock.patch.object(binding_module, "_bernstein_rows", fail):
            with self.assertRaisesRegex(MemoryError, r"^FFD: .*1000 points.*5x5x5.*MB"):
                ffd.FFD(pts, *BOX, (4, 4, 4))
            with self.assertRaisesRegex(MemoryError, r"^apply: "):
                ffd.apply(pts, *BOX, rest + 0.01)      # a moved lattice: tables are made
        # an existing binding is untouched and still works
        np.testing.assert_array_equal(good.deform(rest), pts.astype(np.float64))


if __name__ == "__main__":
    unittest.main()
