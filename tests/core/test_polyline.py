# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.polyline, polyline deformation (techniques §3)."""

import math
import time
import unittest

import numpy as np

from morph_addon import polyline as pl

# The issue's example: an L turning left by 90 degrees at (10, 0); the bisector there is
# the line x + y = 10.
ELL = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
# A U: the regions of segments 0 and 2 overlap inside it.
YOU = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
# A hook: straight, then a 150-degree left turn; a gap opens inside the turn.
HOOK = np.array([[-5.0, 0.0], [0.0, 0.0], [1.0, 0.0],
                 [1.0 + math.cos(math.radians(150)), math.sin(math.radians(150))]])


def _rotation(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _wiggly(n=12, seed=0):
    """A random polyline with turns of at most 60 degrees and lengths 0.5..2."""
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.uniform(-1.0, 1.0, n - 1)) + 0.3
    steps = rng.uniform(0.5, 2.0, n - 1)[:, None] * np.stack((np.cos(heading),
                                                                 np.sin(heading)), 1)
    return np.concatenate(([[0.0, 0.0]], np.cumsum(steps, axis=0)))


def _grid(x0, x1, y0, y1, h):
    xs = np.arange(x0, x1 + 1e-9, h)
    ys = np.arange(y0, y1 + 1e-9, h)
    xx, yy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack((xx, yy), axis=-1)


def _max_stretch(out, h):
    """Largest deformed distance between grid neighbours, in units of the rest spacing."""
    dx = np.linalg.norm(np.diff(out, axis=0), axis=-1)
    dy = np.linalg.norm(np.diff(out, axis=1), axis=-1)
    return max(dx.max(), dy.max()) / h, dx, dy


class TestBindHandCases(unittest.TestCase):
    def test_issue_example(self):
        b = pl.bind([[5.0, 2.0]], ELL)
        self.assertEqual(b.segment.tolist(), [0])
        self.assertAlmostEqual(b.d[0], 2.0, places=14)
        self.assertAlmostEqual(b.r[0], 0.625, places=14)   # d2 = 5, d1 = 8 (cut at (8, 2))
        self.assertTrue(b.enclosed[0])
        self.assertEqual((b.n_vertices, b.n_segments, b.n_points), (3, 2, 1))

    def test_ell_hand_values(self):
        pts = [[5.0, -2.0],   # right of segment 0: cut from x = 0 to x = 12 -> r = 5/12
               [12.0, 5.0],   # right of segment 1: d = -2, cut from y = -2 to 10 -> 7/12
               [8.0, 7.0],    # left of segment 1: d = 2, cut from y = 2 to 10 -> 5/8
               [10.0, 0.0],   # the corner: on both regions, d = 0, lowest segment
               [0.0, 3.0]]    # on the first end perpendicular: r = 0
        b = pl.bind(pts, ELL)
        self.assertEqual(b.segment.tolist(), [0, 1, 1, 0, 0])
        np.testing.assert_allclose(b.d, [-2.0, -2.0, 2.0, 0.0, 3.0], atol=1e-14)
        np.testing.assert_allclose(b.r, [5 / 12, 7 / 12, 5 / 8, 1.0, 0.0], atol=1e-14)
        cA, cB = pl.boundary_slopes(ELL)
        np.testing.assert_allclose(cA, [0.0, 1.0], atol=1e-15)   # tan(45 deg)
        np.testing.assert_allclose(cB, [-1.0, 0.0], atol=1e-15)

    def test_right_turn_mirrors(self):
        mirror = ELL * (1.0, -1.0)
        b = pl.bind([[5.0, -2.0], [8.0, -7.0]], mirror)
        self.assertEqual(b.segment.tolist(), [0, 1])
        np.testing.assert_allclose(b.d, [-2.0, -2.0], atol=1e-14)   # now on the right
        np.testing.assert_allclose(b.r, [0.625, 0.625], atol=1e-14)
        cA, cB = pl.boundary_slopes(mirror)
        np.testing.assert_allclose(cA, [0.0, -1.0], atol=1e-15)
        np.testing.assert_allclose(cB, [1.0, 0.0], atol=1e-15)

    def test_45_degree_turn(self):
        # turn of 45 degrees at (4, 0): c = tan(22.5 deg) = sqrt(2) - 1; point (2, 1) is cut
        # from x = 0 to x = 4 - (sqrt(2) - 1) -> r = 2 / (5 - sqrt(2))
        b = pl.bind([[2.0, 1.0]], [[0.0, 0.0], [4.0, 0.0], [5.0, 1.0]])
        self.assertEqual(b.segment.tolist(), [0])
        self.assertAlmostEqual(b.r[0], 2 / (5 - math.sqrt(2)), places=14)
        cA, _ = pl.boundary_slopes([[0.0, 0.0], [4.0, 0.0], [5.0, 1.0]])
        self.assertAlmostEqual(cA[1], math.sqrt(2) - 1, places=15)

    def test_nearest_of_several(self):
        # Inside the U both segment 0 and segment 2 enclose these points; the smaller |d|
        # wins. (2, 3): segment 0, d = 3, cut x in [0, 7]; (2, 7): segment 2 (running to -x),
        # d = 3, s = 8, cut s in [3, 10] -> r = 5/7.
        b = pl.bind([[2.0, 3.0], [2.0, 7.0]], YOU)
        self.assertEqual(b.segment.tolist(), [0, 2])
        np.testing.assert_allclose(b.d, [3.0, 3.0], atol=1e-14)
        np.testing.assert_allclose(b.r, [2 / 7, 5 / 7], atol=1e-14)
        self.assertTrue(b.enclosed.all())

    def test_collinear_gives_perpendicular(self):
        line = [[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]]
        cA, cB = pl.boundary_slopes(line)
        np.testing.assert_array_equal(np.abs(cA), [0.0, 0.0])
        np.testing.assert_array_equal(np.abs(cB), [0.0, 0.0])
        b = pl.bind([[1.5, 4.0], [2.5, -1.0], [0.5, 2.0]], line)
        self.assertEqual(b.segment.tolist(), [1, 1, 0])
        np.testing.assert_allclose(b.d, [4.0, -1.0, 2.0], atol=1e-15)
        np.testing.assert_allclose(b.r, [0.25, 0.75, 0.5], atol=1e-15)

    def test_uncovered_ends(self):
        # beyond the first end perpendicular: segment 0, r = d2 / L = -3/10
        # beyond the last one: segment 1, r = 1 + (13 - 10)/10
        b = pl.bind([[-3.0, 1.0], [5.0, 13.0]], ELL)
        self.assertEqual(b.segment.tolist(), [0, 1])
        np.testing.assert_allclose(b.d, [1.0, 5.0], atol=1e-14)
        np.testing.assert_allclose(b.r, [-0.3, 1.3], atol=1e-14)
        self.assertEqual(b.enclosed.tolist(), [False, False])

    def test_two_points(self):
        b = pl.bind([[1.0, 1.0], [-1.0, 0.0], [3.0, -1.0]], [[0.0, 0.0], [2.0, 0.0]])
        self.assertEqual(b.segment.tolist(), [0, 0, 0])
        np.testing.assert_allclose(b.d, [1.0, 0.0, -1.0], atol=1e-15)
        np.testing.assert_allclose(b.r, [0.5, -0.5, 1.5], atol=1e-15)

    def test_binding_constructor(self):
        b = pl.bind([[5.0, 2.0], [-3.0, 1.0]], ELL)
        again = pl.PolylineBinding(b.segment.astype(np.int32), b.d.astype(np.float32),
                                   b.r, 3)
        np.testing.assert_allclose(pl.deform(again, ELL), [[5.0, 2.0], [-3.0, 1.0]],
                                   atol=1e-6)
        with self.assertRaises(ValueError):
            b.d[0] = 1.0   # read-only


class TestDeformHandCases(unittest.TestCase):
    def test_stretch_last_segment(self):
        b = pl.bind([[8.0, 7.0], [5.0, 2.0], [5.0, 13.0]], ELL)
        moved = ELL.copy()
        moved[2] = (10.0, 20.0)
        out = pl.deform(b, moved)
        # (8, 7): d = 2, r = 5/8 on a cut now from y = 2 to 20 -> y = 2 + 5/8 * 18 = 13.25
        # (5, 2): segment 0 and its bisector are unchanged
        # (5, 13): r = 1.3, extrapolated by 0.3 * L' = 6 beyond y = 20
        np.testing.assert_allclose(out, [[8.0, 13.25], [5.0, 2.0], [5.0, 26.0]], atol=1e-13)

    def test_straighten(self):
        # Straightening the L makes the bisector at (10, 0) the perpendicular x = 10.
        b = pl.bind([[5.0, 2.0], [8.0, 7.0]], ELL)
        out = pl.deform(b, [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
        np.testing.assert_allclose(out, [[6.25, 2.0], [16.25, 2.0]], atol=1e-13)

    def test_identity(self):
        rng = np.random.default_rng(2)
        for seed, poly in enumerate((ELL, YOU, HOOK, _wiggly(12, 1), _wiggly(40, 2))):
            with self.subTest(poly=seed):
                lo, hi = poly.min(axis=0) - 3.0, poly.max(axis=0) + 3.0
                pts = rng.uniform(lo, hi, size=(3000, 2))
                pts = np.concatenate((pts, poly, 0.5 * (poly[1:] + poly[:-1])))
                b = pl.bind(pts, poly)
                out = pl.deform(b, poly)
                scale = np.abs(pts).max()
                np.testing.assert_allclose(out, pts, rtol=0, atol=1e-12 * scale)
                if seed >= 2:
                    self.assertFalse(b.enclosed.all())

    def test_rigid_motion(self):
        rng = np.random.default_rng(3)
        for seed, poly in enumerate((ELL, YOU, HOOK, _wiggly(15, 4))):
            with self.subTest(poly=seed):
                lo, hi = poly.min(axis=0) - 2.0, poly.max(axis=0) + 2.0
                pts = rng.uniform(lo, hi, size=(2000, 2))
                b = pl.bind(pts, poly)
                rot = _rotation(2.1 + seed)
                shift = np.array([5.0, -3.0])
                out = pl.deform(b, poly @ rot.T + shift)
                np.testing.assert_allclose(out, pts @ rot.T + shift, rtol=0, atol=1e-10)
                # not just the identity: a non-rigid change does move the points otherwise
                bent = poly.copy()
                bent[-1] += (0.5, 0.5)
                self.assertGreater(np.abs(pl.deform(b, bent) - pts).max(), 0.1)

    def test_self_intersecting(self):
        # Segment 2 crosses segment 0 and segment 3 crosses it again: accepted, nearest |d|.
        poly = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0], [5.0, -5.0], [5.0, 8.0]])
        rng = np.random.default_rng(4)
        pts = np.concatenate((rng.uniform(-3.0, 13.0, size=(3000, 2)),
                              [[7.5, 0.0], [5.0, 0.0], [5.0, 5.0]]))   # crossings
        b = pl.bind(pts, poly)
        np.testing.assert_allclose(pl.deform(b, poly), pts, atol=1e-12)
        moved = poly + rng.normal(scale=0.3, size=poly.shape)
        self.assertTrue(np.isfinite(pl.deform(b, moved)).all())
        # the crossing point (7.5, 0) lies on segments 0 and 2 (d = 0 for both): segment 0
        self.assertEqual(b.segment[-3], 0)
        self.assertAlmostEqual(b.d[-3], 0.0, places=12)


class TestContinuity(unittest.TestCase):
    def test_bent_strip_stays_smooth(self):
        # A dense grid of points around a straight polyline, also beyond both ends; the
        # second half of the polyline is rotated. Neighbours must stay neighbours, also across
        # the boundary lines: with half-width w the parallel lines stretch by at most
        # 1 + w tan(theta / 2) at a bend of theta. Perpendicular (not bisecting) boundary
        # lines would tear the strip apart at the bend by 2 w sin(theta / 2).
        h, w = 0.05, 1.5
        grid = _grid(-1.0, 11.0, -w, w, h)
        line = np.stack((np.arange(11.0), np.zeros(11)), axis=1)
        b = pl.bind(grid.reshape(-1, 2), line)
        seg = b.segment.reshape(grid.shape[:2])
        crossing = np.diff(seg, axis=0) != 0
        self.assertGreater(crossing.sum(), 500)
        self.assertFalse(b.enclosed.all())   # beyond the ends too
        bends = {"left 40": ((5, 0.7),), "right 40": ((5, -0.7),), "left 69": ((5, 1.2),),
                 "S": ((3, 0.5), (7, -0.9))}
        for label, turns in bends.items():
            with self.subTest(bend=label):
                bent = line.copy()
                for vertex, angle in turns:
                    pivot = bent[vertex].copy()
                    bent[vertex:] = (bent[vertex:] - pivot) @ _rotation(angle).T + pivot
                out = pl.deform(b, bent).reshape(grid.shape)
                stretch, dx, _ = _max_stretch(out, h)
                bound = 1.0 + w * max(math.tan(abs(a) / 2) for _, a in turns) + 0.01
                self.assertLess(stretch, bound)
                self.assertLess(dx[crossing].max() / h, bound)
                self.assertGreater(stretch, 1.2)   # it did bend

    def test_bent_polyline_moved(self):
        # Bind around an already bent polyline (an arc), then bend it differently.
        angles = np.linspace(0.0, 2.0, 9)
        arc = 6.0 * np.stack((np.sin(angles), 1.0 - np.cos(angles)), axis=1)
        h = 0.05
        grid = _grid(-0.5, 6.5, -1.0, 4.5, h)
        # keep the points within 1 of the arc, where the boundary lines do not cross
        dist = np.abs(np.linalg.norm(grid - (0.0, 6.0), axis=-1) - 6.0)
        b = pl.bind(grid.reshape(-1, 2), arc)
        straight = np.stack((6.0 * angles, np.zeros_like(angles)), axis=1)
        out = pl.deform(b, straight).reshape(grid.shape)
        near = (dist[1:] < 1.0) & (dist[:-1] < 1.0)
        dx = np.linalg.norm(np.diff(out, axis=0), axis=-1)
        # unrolling an arc of radius 6 stretches by at most 6 / (6 - 1) on the inner side
        self.assertLess(dx[near].max() / h, 1.25)
        seg = b.segment.reshape(grid.shape[:2])
        self.assertGreater((np.diff(seg, axis=0) != 0)[near].sum(), 100)

    def test_continuous_across_end_perpendiculars(self):
        # Points either side of the first and last boundary lines (uncovered outside) stay
        # together under an arbitrary move of the polyline.
        eps = 1e-7
        ys = np.linspace(-6.0, 9.5, 32)
        start = np.stack((np.zeros_like(ys), ys), axis=1)        # x = 0, normal (1, 0)
        # (near x = 0 the two segments' regions meet in the point (0, 10) where the cut of
        # segment 0 shrinks to nothing: the the techniques' construction itself is not continuous there)
        xs = np.concatenate((np.linspace(-6.0, -0.5, 12), np.linspace(0.5, 9.5, 19)))
        end = np.stack((xs, np.full_like(xs, 10.0)), axis=1)     # y = 10, normal (0, 1)
        rng = np.random.default_rng(5)
        moved = ELL + rng.normal(scale=1.0, size=ELL.shape)
        for base, normal in ((start, (1.0, 0.0)), (end, (0.0, 1.0))):
            with self.subTest(normal=normal):
                step = eps * np.array(normal)
                a = pl.bind(base - step, ELL)
                c = pl.bind(base + step, ELL)
                self.assertEqual(a.segment.tolist(), c.segment.tolist())
                self.assertFalse((a.enclosed & c.enclosed).any())   # one side is outside
                jump = np.linalg.norm(pl.deform(a, moved) - pl.deform(c, moved), axis=1)
                self.assertLess(jump.max(), 50 * eps)

    def test_extrapolation_bounded_near_crossing(self):
        # Beyond the first end, near the height (10) where the segment's boundary lines
        # cross, the cut d1 is tiny; r is measured in segment lengths, so moving the corner
        # by 2 moves these points by a fraction of that (r = d2 / d1 would throw them far).
        pts = np.array([[-1.0, 9.0], [-1.0, 9.5], [-1.0, 9.9], [-1.0, 9.99], [-1.0, 9.999]])
        b = pl.bind(pts, ELL)
        self.assertEqual(b.segment.tolist(), [0] * 5)
        np.testing.assert_allclose(b.r, -0.1, atol=1e-14)
        moved = ELL.copy()
        moved[1] = (12.0, 0.0)
        out = pl.deform(b, moved)
        np.testing.assert_allclose(out, np.stack((np.full(5, -1.2), pts[:, 1]), 1),
                                   atol=1e-12)

    def test_beyond_crossing_measured_from_first_line(self):
        # A sharp right turn at point 1: segment 0's boundary lines (x' = 0 and the bisector)
        # cross at d* < 0 on its right. Points past the crossing that segment 0 gets lie
        # beyond both lines; their r is measured from the first line, so they stay continuous
        # across the second line's extension (measuring from the nearer line would switch
        # formulas there).
        poly = np.array([[1.91, 0.67], [-0.95, 0.63], [-0.1, 2.42]])
        cA, cB = pl.boundary_slopes(poly)
        a, t = poly[0], (poly[1] - poly[0]) / np.linalg.norm(poly[1] - poly[0])
        n = np.array([-t[1], t[0]])
        length = np.linalg.norm(poly[1] - poly[0])
        d_star = length / (cA[0] - cB[0])
        self.assertLess(d_star, 0.0)
        d = d_star - np.array([0.5, 1.0, 2.0, 4.0])          # past the crossing
        s = length + cB[0] * d                                # on the second line
        normal_b = (-t + cB[0] * n) / math.hypot(1.0, cB[0])   # its inward normal
        on_line = a + d[:, None] * n + s[:, None] * t
        eps = 1e-7
        inner = pl.bind(on_line + eps * normal_b, poly)
        outer = pl.bind(on_line - eps * normal_b, poly)
        self.assertEqual(inner.segment.tolist(), [0] * 4)
        self.assertEqual(outer.segment.tolist(), [0] * 4)
        # beyond both lines: r = (s - c_A d) / L, from the first line
        np.testing.assert_allclose(outer.r, (s - cA[0] * d) / length, atol=1e-6)
        self.assertTrue((outer.r < 0).all())
        rng = np.random.default_rng(9)
        moved = poly + rng.normal(scale=0.2, size=poly.shape)
        jump = np.linalg.norm(pl.deform(inner, moved) - pl.deform(outer, moved), axis=1)
        self.assertLess(jump.max(), 50 * eps)

    def test_gap_inside_sharp_bend(self):
        # Inside the hook's 150-degree turn, x > 0 beyond the last segment's end perpendicular
        # and above segment 1's narrow region, no region encloses the point: the nearest region
        # is segment 0's strip (x <= 0), so points just right of x = 0 keep segment 0 and stay
        # next to their neighbours just left of it.
        eps = 1e-7
        ys = np.linspace(0.32, 0.45, 14)
        base = np.stack((np.zeros_like(ys), ys), axis=1)
        left = pl.bind(base - (eps, 0.0), HOOK)
        right = pl.bind(base + (eps, 0.0), HOOK)
        self.assertEqual(right.segment.tolist(), [0] * ys.size)
        self.assertFalse(right.enclosed.any())
        self.assertTrue(left.enclosed.all())
        np.testing.assert_allclose(pl.deform(right, HOOK), base + (eps, 0.0), atol=1e-14)
        rng = np.random.default_rng(6)
        moved = HOOK + rng.normal(scale=0.1, size=HOOK.shape)
        jump = np.linalg.norm(pl.deform(right, moved) - pl.deform(left, moved), axis=1)
        self.assertLess(jump.max(), 50 * eps)
        # a dense grid around the hook, gap included: bound, reproduced, finite when moved
        pts = _grid(-2.0, 3.0, -2.0, 3.0, 0.05).reshape(-1, 2)
        b = pl.bind(pts, HOOK)
        self.assertGreater((~b.enclosed).sum(), 50)
        np.testing.assert_allclose(pl.deform(b, HOOK), pts, atol=1e-13)
        self.assertTrue(np.isfinite(pl.deform(b, moved)).all())


class TestBadInput(unittest.TestCase):
    def test_bad_polylines(self):
        cases = {
            "one point": [[0.0, 0.0]],
            "no points": np.zeros((0, 2)),
            "zero-length": [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 0.0]],
            "nearly zero-length": [[0.0, 0.0], [1.0, 0.0], [1.0 + 1e-14, 0.0], [2.0, 0.0]],
            "all equal": [[1.0, 1.0], [1.0, 1.0]],
            "fold-back": [[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]],
            "nearly fold-back": [[0.0, 0.0], [1.0, 0.0], [0.0, 1e-8]],
            "3-D": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            "1-D": [0.0, 1.0],
            "NaN": [[0.0, 0.0], [np.nan, 1.0]],
            "inf": [[0.0, 0.0], [np.inf, 1.0]],
            "strings": [["a", "b"], ["c", "d"]],
            "bool": np.ones((2, 2), dtype=bool),
            "complex": np.array([[0, 0], [1, 1]], dtype=complex),
            "None": None,
            "overflowing lengths": [[-1e308, 0.0], [1e308, 0.0]],
        }
        for label, poly in cases.items():
            with self.subTest(label):
                with self.assertRaisesRegex(ValueError, r"^bind: "):
                    pl.bind([[0.5, 0.5]], poly)
        with self.assertRaisesRegex(ValueError, r"zero-length segment 1 \(points 1 and 2"):
            pl.bind([[0.5, 0.5]], cases["zero-length"])
        with self.assertRaisesRegex(ValueError, r"folds back .* at point 1"):
            pl.bind([[0.5, 0.5]], cases["fold-back"])
        with self.assertRaisesRegex(ValueError, r"^boundary_slopes: .*at least 2 points"):
            pl.boundary_slopes([[0.0, 0.0]])

    def test_bad_points(self):
        for pts in ([[1.0, 2.0, 3.0]], [1.0, 2.0], [[np.nan, 0.0]], [[0.0, np.inf]],
                    [["a", "b"]], None, np.zeros((2, 2), dtype=bool),
                    np.zeros((1, 2), dtype=complex), [[1.7e308, 0.0]]):
            with self.subTest(points=pts):
                with self.assertRaisesRegex(ValueError, r"^bind: "):
                    pl.bind(pts, [[-1e308, 0.0], [-0.9e308, 0.0]])

    def test_bad_deform(self):
        b = pl.bind([[5.0, 2.0]], ELL)
        bad = [
            (b, ELL[:2]), (b, YOU), (b, ELL[:, :1]), (b, [[0, 0], [10, 0], [10, 0]]),
            (b, [[0, 0], [10, 0], [0, 0]]), (b, np.where(ELL > 5, np.nan, ELL)),
            (b, ELL.astype(bool)), (b, "ELL"), (b, None), ("binding", ELL), (None, ELL),
        ]
        for args in bad:
            with self.subTest(shapes=[np.shape(a) for a in args]):
                with self.assertRaisesRegex(ValueError, r"^deform: "):
                    pl.deform(*args)
        far = pl.bind([[1e307, 1e307]], ELL)
        with self.assertRaisesRegex(ValueError, r"^deform: .*overflow"):
            pl.deform(far, ELL * 1e301)

    def test_bad_binding_constructor(self):
        bad = [
            ([0], [1.0], [0.5], 1), ([0], [1.0], [0.5], 2.0), ([1], [1.0], [0.5], 2),
            ([-1], [1.0], [0.5], 3), ([0.0], [1.0], [0.5], 3), ([0], [np.nan], [0.5], 3),
            ([0], [1.0], [np.inf], 3), ([0, 1], [1.0], [0.5], 3), ([[0]], [[1.0]], [[0.5]], 3),
            ("0", [1.0], [0.5], 3), ([0], [1.0], [0.5], True),
        ]
        for args in bad:
            with self.subTest(args=args):
                with self.assertRaisesRegex(ValueError, r"^PolylineBinding: "):
                    pl.PolylineBinding(*args)


class TestDtypesAndMutation(unittest.TestCase):
    def test_float32_and_not_mutated(self):
        rng = np.random.default_rng(7)
        poly = _wiggly(8, 3).astype(np.float32)
        pts = rng.uniform(-2.0, 8.0, size=(500, 2)).astype(np.float32)
        poly0, pts0 = poly.copy(), pts.copy()
        b = pl.bind(pts, poly)
        moved = poly + np.float32(0.2)
        moved0 = moved.copy()
        out = pl.deform(b, moved)
        np.testing.assert_array_equal(poly, poly0)
        np.testing.assert_array_equal(pts, pts0)
        np.testing.assert_array_equal(moved, moved0)
        self.assertEqual(out.dtype, np.float64)
        self.assertEqual((b.d.dtype, b.r.dtype, b.segment.dtype),
                         (np.float64, np.float64, np.int64))
        for arr in (out, b.d, b.r, b.segment):
            for source in (poly, pts, moved):
                self.assertFalse(np.shares_memory(arr, source))
        b64 = pl.bind(pts.astype(np.float64), poly.astype(np.float64))
        np.testing.assert_allclose(pl.deform(b, poly), pts, atol=1e-5)
        np.testing.assert_allclose(out, pl.deform(b64, moved.astype(np.float64)), atol=1e-5)
        # integers, empty
        bi = pl.bind(np.array([[5, 2]]), ELL.astype(int))
        self.assertAlmostEqual(bi.r[0], 0.625, places=14)
        empty = pl.bind(np.zeros((0, 2)), ELL)
        self.assertEqual(pl.deform(empty, ELL).shape, (0, 2))


class TestSpeed(unittest.TestCase):
    def test_million_points_fifty_segments(self):
        rng = np.random.default_rng(8)
        poly = _wiggly(51, 9)
        lo, hi = poly.min(axis=0) - 2.0, poly.max(axis=0) + 2.0
        pts = rng.uniform(lo, hi, size=(1_000_000, 2))
        start = time.perf_counter()
        b = pl.bind(pts, poly)
        bind_time = time.perf_counter() - start
        start = time.perf_counter()
        out = pl.deform(b, poly)
        deform_time = time.perf_counter() - start
        print(f"\n  polyline.bind: 1,000,000 points, 50 segments: {bind_time:.2f} s; "
              f"deform: {deform_time:.2f} s", end=" ")
        self.assertEqual(b.n_points, 1_000_000)
        np.testing.assert_allclose(out, pts, atol=1e-11)


if __name__ == "__main__":
    unittest.main()
