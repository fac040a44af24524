# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.grid2d, two-dimensional grid deformation (techniques §2)."""

import unittest

import numpy as np

from morph_addon import grid2d

# The seed's worked example: origin (20, 12), unit cells.
ORIGIN = (20.0, 12.0)
COUNTS = (10, 8)
A = (25.6, 14.7)


def _moved_grid(origin=ORIGIN, cell=1.0, counts=COUNTS, seed=0, amount=0.3):
    rng = np.random.default_rng(seed)
    rest = grid2d.rest_grid(origin, cell, counts)
    return rest + amount * rng.standard_normal(rest.shape)


class TestRestGrid(unittest.TestCase):
    def test_values(self):
        g = grid2d.rest_grid((1.0, -2.0), (0.5, 2.0), (3, 2))
        self.assertEqual(g.shape, (4, 3, 2))
        self.assertEqual(g.dtype, np.float64)
        np.testing.assert_array_equal(g[0, 0], [1.0, -2.0])
        np.testing.assert_array_equal(g[3, 2], [2.5, 2.0])
        np.testing.assert_array_equal(g[2, 1], [2.0, 0.0])    # first index along x
        np.testing.assert_array_equal(g[:, 0, 0], [1.0, 1.5, 2.0, 2.5])
        np.testing.assert_array_equal(g[0, :, 1], [-2.0, 0.0, 2.0])
        # scalar cell size, integer inputs
        np.testing.assert_array_equal(grid2d.rest_grid((0, 0), 2, (1, 1)).reshape(-1, 2),
                                      [[0, 0], [0, 2], [2, 0], [2, 2]])


class TestBind(unittest.TestCase):
    def test_seed_worked_example(self):
        b = grid2d.bind([A], ORIGIN, 1.0, COUNTS)
        self.assertEqual(b.cell.tolist(), [[5, 2]])
        np.testing.assert_allclose(b.uv, [[0.6, 0.7]], atol=1e-12)
        self.assertEqual(b.cell.dtype, np.int64)
        self.assertTrue(b.inside.all())
        self.assertEqual(b.counts, COUNTS)
        self.assertEqual(b.n_points, 1)

    def test_non_unit_cells(self):
        # origin (1, 2), cells (0.5, 2): point (2.2, 7) has local (2.4, 2.5)
        b = grid2d.bind([[2.2, 7.0]], (1.0, 2.0), (0.5, 2.0), (5, 5))
        self.assertEqual(b.cell.tolist(), [[2, 2]])
        np.testing.assert_allclose(b.uv, [[0.4, 0.5]], atol=1e-12)

    def test_borders(self):
        # interior grid lines go to the upper cell (floor), the last line to the last cell
        pts = [[23.0, 14.7], [25.6, 15.0], [20.0, 12.0], [30.0, 20.0], [30.0, 13.5],
               [24.0, 20.0]]
        b = grid2d.bind(pts, ORIGIN, 1.0, COUNTS)
        self.assertEqual(b.cell.tolist(), [[3, 2], [5, 3], [0, 0], [9, 7], [9, 1], [4, 7]])
        np.testing.assert_allclose(b.uv, [[0.0, 0.7], [0.6, 0.0], [0, 0], [1, 1], [1, 0.5],
                                          [0, 1]], atol=1e-12)
        self.assertTrue(b.inside.all())

    def test_outside_clamped_cell_extrapolated_uv(self):
        pts = [[18.5, 14.5], [31.0, 21.5], [25.5, 10.0], [15.0, 30.0]]
        b = grid2d.bind(pts, ORIGIN, 1.0, COUNTS)
        self.assertEqual(b.cell.tolist(), [[0, 2], [9, 7], [5, 0], [0, 7]])
        np.testing.assert_allclose(b.uv, [[-1.5, 0.5], [2.0, 2.5], [0.5, -2.0], [-5.0, 11.0]],
                                   atol=1e-12)
        self.assertEqual(b.inside.tolist(), [False] * 4)

    def test_empty(self):
        b = grid2d.bind(np.zeros((0, 2)), ORIGIN, 1.0, COUNTS)
        self.assertEqual(b.cell.shape, (0, 2))
        self.assertEqual(grid2d.deform(b, grid2d.rest_grid(ORIGIN, 1.0, COUNTS)).shape, (0, 2))

    def test_binding_constructor(self):
        b = grid2d.bind([A, [18.0, 30.0]], ORIGIN, 1.0, COUNTS)
        again = grid2d.GridBinding(b.cell.astype(np.int32), b.uv.astype(np.float32), COUNTS)
        self.assertEqual(again.cell.dtype, np.int64)
        grid = _moved_grid()
        np.testing.assert_allclose(grid2d.deform(again, grid), grid2d.deform(b, grid),
                                   atol=1e-5)
        with self.assertRaises(ValueError):
            b.uv[0, 0] = 1.0   # read-only


class TestDeform(unittest.TestCase):
    def test_seed_example_weights(self):
        # Move the four corners of cell (5, 2) by known amounts: the equations of docs/techniques.md
        # section 2 weight them (1-u)(1-v) = 0.12 on P00, u(1-v) = 0.18 on P10,
        # (1-u)v = 0.28 on P01, uv = 0.42 on P11.
        b = grid2d.bind([A], ORIGIN, 1.0, COUNTS)
        grid = grid2d.rest_grid(ORIGIN, 1.0, COUNTS)
        self.assertEqual(grid[5, 2].tolist(), [25.0, 14.0])   # P00: the smallest corner
        grid[5, 2] += (1.0, 0.0)    # P00
        grid[6, 2] += (0.0, 1.0)    # P10
        grid[5, 3] += (-2.0, 0.0)   # P01
        grid[6, 3] += (0.0, 3.0)    # P11
        out = grid2d.deform(b, grid)
        # x: 25.6 + 0.12 * 1 + 0.28 * -2 = 25.16;  y: 14.7 + 0.18 * 1 + 0.42 * 3 = 16.14
        np.testing.assert_allclose(out, [[25.16, 16.14]], atol=1e-12)
        # the source's contradictory weights would give (25.66, 15.34)
        self.assertGreater(np.abs(out - [[25.66, 15.34]]).max(), 0.4)

    def test_bilinear_hand_values(self):
        # One unit cell: P00 = (0, 0), P10 = (2, 0), P01 = (0, 1), P11 = (3, 3).
        grid = np.array([[[0.0, 0.0], [0.0, 1.0]], [[2.0, 0.0], [3.0, 3.0]]])
        b = grid2d.bind([[0.5, 0.5], [0.25, 0.75], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
                        (0.0, 0.0), 1.0, (1, 1))
        out = grid2d.deform(b, grid)
        # (0.5, 0.5): P_u0 = (1, 0), P_u1 = (1.5, 2), P = (1.25, 1)
        # (0.25, 0.75): P_u0 = (0.5, 0), P_u1 = (0.75, 1.5), P = (0.6875, 1.125)
        np.testing.assert_allclose(out, [[1.25, 1.0], [0.6875, 1.125], [2.0, 0.0],
                                         [0.0, 1.0], [3.0, 3.0]], atol=1e-15)
        # extrapolated: (2, 0.5) has u = 2: P_u0 = (4, 0), P_u1 = (6, 5), P = (5, 2.5)
        b = grid2d.bind([[2.0, 0.5]], (0.0, 0.0), 1.0, (1, 1))
        np.testing.assert_allclose(grid2d.deform(b, grid), [[5.0, 2.5]], atol=1e-15)

    def test_identity(self):
        rng = np.random.default_rng(1)
        origin, cell, counts = (-3.0, 5.0), (0.3, 1.7), (7, 4)
        inside = np.array(origin) + rng.random((500, 2)) * np.array(cell) * counts
        outside = rng.uniform(-10.0, 20.0, size=(500, 2))
        on_lines = np.array(origin) + rng.integers(0, 8, (50, 2)) * np.array(cell)
        pts = np.concatenate((inside, outside, on_lines))
        b = grid2d.bind(pts, origin, cell, counts)
        self.assertFalse(b.inside.all())
        rest = grid2d.rest_grid(origin, cell, counts)
        for method in grid2d.METHODS:
            with self.subTest(method=method):
                out = grid2d.deform(b, rest, method=method)
                np.testing.assert_allclose(out, pts, rtol=0, atol=1e-12)

    def test_interpolates_grid_vertices(self):
        grid = _moved_grid()
        b = grid2d.bind(grid2d.rest_grid(ORIGIN, 1.0, COUNTS).reshape(-1, 2), ORIGIN, 1.0,
                        COUNTS)
        for method in grid2d.METHODS:
            with self.subTest(method=method):
                np.testing.assert_allclose(grid2d.deform(b, grid, method=method),
                                           grid.reshape(-1, 2), atol=1e-12)

    def test_continuous_across_cells_and_border(self):
        # Points just either side of interior grid lines, of the grid's border and of the
        # lines between the outside strips of neighbouring border cells; the border grid
        # points are moved too. Deformed neighbours stay within C * eps.
        grid = _moved_grid(amount=0.4, seed=3)
        eps = 1e-7
        ys = np.linspace(12.0, 20.0, 41)
        xs = np.linspace(20.0, 30.0, 51)
        lines = [np.stack((np.full_like(ys, x), ys), 1) for x in (20.0, 23.0, 30.0)]
        lines += [np.stack((xs, np.full_like(xs, y)), 1) for y in (12.0, 15.0, 20.0)]
        # lines x = const between outside strips (beyond y = 12 and y = 20)
        outs = np.linspace(-3.0, 3.0, 13)
        lines += [np.stack((np.full_like(outs, x), 12.0 - np.abs(outs) - 0.5), 1)
                  for x in (21.0, 26.0)]
        lines += [np.stack((12.0 + 0.0 * outs + 10.0, 20.5 + np.abs(outs)), 1)]
        lines += [np.array([[20.0, 12.0], [30.0, 20.0], [20.0, 20.0], [30.0, 12.0]])]
        base = np.concatenate(lines)
        for method in grid2d.METHODS:
            for direction in ((1.0, 0.0), (0.0, 1.0), (0.6, 0.8)):
                with self.subTest(method=method, direction=direction):
                    step = eps * np.array(direction)
                    lo = grid2d.deform(grid2d.bind(base - step, ORIGIN, 1.0, COUNTS), grid,
                                       method=method)
                    hi = grid2d.deform(grid2d.bind(base + step, ORIGIN, 1.0, COUNTS), grid,
                                       method=method)
                    jump = np.linalg.norm(hi - lo, axis=1).max()
                    self.assertLess(jump, 20 * eps)

    def test_outside_follows_border_cell(self):
        # Moving one border grid point moves nearby outside points, continuously, and an
        # outside point far from that grid point does not move.
        grid = grid2d.rest_grid(ORIGIN, 1.0, COUNTS)
        grid[0, 3] += (-1.0, 0.0)
        b = grid2d.bind([[19.0, 15.0], [19.999999, 15.0], [20.000001, 15.0], [15.0, 19.5]],
                        ORIGIN, 1.0, COUNTS)
        out = grid2d.deform(b, grid)
        # (19, 15): u = -1 in cell (0, 3), v = 0: P = 2 P00 - P10 = 2 (19, 15) - (21, 15)
        np.testing.assert_allclose(out[0], [17.0, 15.0], atol=1e-12)
        self.assertLess(np.linalg.norm(out[1] - out[2]), 1e-5)
        np.testing.assert_allclose(out[1], [18.999999, 15.0], atol=1e-5)
        np.testing.assert_allclose(out[3], [15.0, 19.5], atol=1e-12)

    def test_bicubic_hand_values(self):
        # Three unit cells along x, one along y. Catmull-Rom at t = 1/2 weighs the four
        # neighbours -1/16, 9/16, 9/16, -1/16.
        rest = grid2d.rest_grid((0.0, 0.0), 1.0, (3, 1))
        b = grid2d.bind([[1.5, 0.0], [0.5, 0.0]], (0.0, 0.0), 1.0, (3, 1))
        grid = rest.copy()
        grid[2, 0] += (0.0, 1.0)
        out = grid2d.deform(b, grid, method="bicubic")
        # (1.5, 0): neighbours i = 0..3, vertex 2 moved by 1 -> 9/16
        # (0.5, 0): neighbours i = -1..2, vertex 2 moved -> -1/16
        np.testing.assert_allclose(out, [[1.5, 0.5625], [0.5, -0.0625]], atol=1e-15)
        np.testing.assert_allclose(grid2d.deform(b, grid), [[1.5, 0.5], [0.5, 0.0]],
                                   atol=1e-15)
        # moving vertex 0 also moves the phantom P_-1 = 2 P_0 - P_1 by twice as much:
        # (0.5, 0) gets -1/16 * 2 + 9/16 = 7/16
        grid = rest.copy()
        grid[0, 0] += (0.0, 1.0)
        out = grid2d.deform(b, grid, method="bicubic")
        np.testing.assert_allclose(out[1], [0.5, 0.4375], atol=1e-15)

    def test_bicubic_affine_exact_and_differs_from_bilinear(self):
        rng = np.random.default_rng(5)
        pts = rng.uniform(15.0, 35.0, size=(300, 2))
        b = grid2d.bind(pts, ORIGIN, 1.0, COUNTS)
        m = np.array([[1.2, 0.4], [-0.3, 0.9]])
        rest = grid2d.rest_grid(ORIGIN, 1.0, COUNTS)
        affine = rest @ m.T + (3.0, -1.0)
        np.testing.assert_allclose(grid2d.deform(b, affine, method="bicubic"),
                                   pts @ m.T + (3.0, -1.0), atol=1e-11)
        grid = _moved_grid(seed=6)
        self.assertGreater(np.abs(grid2d.deform(b, grid, method="bicubic")
                                  - grid2d.deform(b, grid)).max(), 1e-3)

    def test_extrapolation_is_linear_outside(self):
        # Beyond the border, along a line leaving the grid perpendicularly, both methods are
        # linear in the distance (bicubic: continued by value and slope, not by the cubic).
        grid = _moved_grid(amount=0.4, seed=7)
        dist = np.arange(0.0, 6.0)
        rays = [np.stack((20.0 - dist, np.full_like(dist, 15.3)), 1),
                np.stack((np.full_like(dist, 27.8), 20.0 + dist), 1)]
        for method in grid2d.METHODS:
            for ray in rays:
                with self.subTest(method=method, start=ray[0].tolist()):
                    out = grid2d.deform(grid2d.bind(ray, ORIGIN, 1.0, COUNTS), grid,
                                        method=method)
                    np.testing.assert_allclose(np.diff(out, 2, axis=0), 0.0, atol=1e-12)
                    self.assertGreater(np.abs(out - ray).max(), 0.05)

    def test_float32_and_not_mutated(self):
        pts = np.array([A, [18.5, 14.5], [31.0, 21.5]], dtype=np.float32)
        grid = _moved_grid().astype(np.float32)
        pts0, grid0 = pts.copy(), grid.copy()
        b = grid2d.bind(pts, np.array(ORIGIN, np.float32), np.float32(1.0), COUNTS)
        out = grid2d.deform(b, grid)
        out_c = grid2d.deform(b, grid, method="bicubic")
        np.testing.assert_array_equal(pts, pts0)
        np.testing.assert_array_equal(grid, grid0)
        self.assertEqual(out.dtype, np.float64)
        self.assertEqual(b.uv.dtype, np.float64)
        for result in (out, out_c, b.uv, b.cell):
            self.assertFalse(np.shares_memory(result, pts) or np.shares_memory(result, grid))
        b64 = grid2d.bind(pts.astype(np.float64), ORIGIN, 1.0, COUNTS)
        np.testing.assert_allclose(out, grid2d.deform(b64, grid.astype(np.float64)),
                                   atol=1e-5)
        self.assertEqual(b.cell.tolist(), b64.cell.tolist())
        # integer input
        bi = grid2d.bind(np.array([[25, 14]]), (20, 12), 1, COUNTS)
        self.assertEqual(bi.cell.tolist(), [[5, 2]])

    def test_bad_bind(self):
        good = ([A], ORIGIN, 1.0, COUNTS)
        bad = [
            (3, (0, 4)), (3, (-1, 4)), (3, (2, 0)), (3, (1.5, 2)), (3, (True, 2)), (3, (2,)),
            (3, (1, 2, 3)), (3, "ab"), (3, 4), (3, None), (3, (grid2d.MAX_COUNT + 1, 1)),
            (2, 0.0), (2, -1.0), (2, (1.0, 0.0)), (2, (1.0, -2.0)), (2, np.nan),
            (2, (1.0, np.inf)), (2, (1.0, 2.0, 3.0)), (2, "1"), (2, None), (2, True),
            (1, (np.nan, 0.0)), (1, (0.0, np.inf)), (1, (0.0, 0.0, 0.0)), (1, "xy"),
            (0, [[1.0, 2.0, 3.0]]), (0, [1.0, 2.0]), (0, [[np.nan, 1.0]]), (0, [[np.inf, 1.0]]),
            (0, [["a", "b"]]), (0, None), (0, np.zeros((2, 2), dtype=bool)),
            (0, np.zeros((2, 2), dtype=complex)),
        ]
        cases = []
        for pos, value in bad:
            args = list(good)
            args[pos] = value
            cases.append(args)
        cases += [
            [[[1e300, 0.0]], ORIGIN, 1e-10, COUNTS],     # local coordinates overflow
            [[A], (1e308, 0.0), 1e308, COUNTS],          # the grid's extent overflows
        ]
        for args in cases:
            with self.subTest(args=args):
                with self.assertRaisesRegex(ValueError, r"^bind: "):
                    grid2d.bind(*args)

    def test_bad_rest_grid(self):
        for args in (((0, 0), 1.0, (0, 1)), ((0, 0), -1.0, (1, 1)), ((np.nan, 0), 1, (1, 1)),
                     ((0, 0), 1.0, (1.0, 1)), ((0, 0), (1, 2, 3), (1, 1)),
                     ((0, 0), 1.0, (grid2d.MAX_COUNT, grid2d.MAX_COUNT))):
            with self.subTest(args=args):
                with self.assertRaisesRegex(ValueError, r"^rest_grid: "):
                    grid2d.rest_grid(*args)

    def test_bad_deform(self):
        b = grid2d.bind([A], ORIGIN, 1.0, COUNTS)
        far = grid2d.bind([[0.0, 0.0]], ORIGIN, 1.0, COUNTS)     # uv = (-20, -12)
        rest = grid2d.rest_grid(ORIGIN, 1.0, COUNTS)
        bad = [
            (b, rest[:-1]), (b, rest[..., :1]), (b, rest.reshape(-1, 2)),
            (b, np.full(rest.shape, np.nan)), (b, np.where(rest > 25, np.inf, rest)),
            (b, rest.astype(bool)), (b, rest.astype(complex)), (b, "grid"), (b, None),
            (far, np.full(rest.shape, 1e308)), ("binding", rest), (None, rest),
        ]
        for args in bad:
            with self.subTest(shapes=[np.shape(a) for a in args]):
                with self.assertRaisesRegex(ValueError, r"^deform: "):
                    grid2d.deform(*args)
        for method in ("BILINEAR", "cubic", None, 3):
            with self.subTest(method=method):
                with self.assertRaisesRegex(ValueError, r"^deform: method"):
                    grid2d.deform(b, rest, method=method)

    def test_bad_binding_constructor(self):
        bad = [
            ([[0, 0]], [[0.5, 0.5]], (0, 1)), ([[0, 0]], [[0.5]], (1, 1)),
            ([[0.0, 0.0]], [[0.5, 0.5]], (1, 1)), ([[1, 0]], [[0.5, 0.5]], (1, 1)),
            ([[-1, 0]], [[0.5, 0.5]], (1, 1)), ([[0, 0]], [[np.nan, 0.5]], (1, 1)),
            ([[0, 0]], [[0.5, 0.5], [0.1, 0.1]], (1, 1)), ([0, 0], [[0.5, 0.5]], (1, 1)),
            ("c", [[0.5, 0.5]], (1, 1)),
        ]
        for args in bad:
            with self.subTest(args=args):
                with self.assertRaisesRegex(ValueError, r"^GridBinding: "):
                    grid2d.GridBinding(*args)


if __name__ == "__main__":
    unittest.main()
