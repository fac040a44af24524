# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.blend_space: blend-shape weights from a 1D or 2D position
(techniques §0, blend shapes)."""

import unittest
import warnings

import numpy as np

from morph_addon import blend_space as bs


def _random_points(seed, k=20):
    return np.random.default_rng(seed).random((k, 2)) * (3.0, 2.0) - (1.0, 0.5)


def _area(p, tris):
    a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
    return ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
            - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])) / 2.0


def _hull(p):
    """Convex hull (Andrew's monotone chain, collinear boundary points dropped), CCW."""
    pts = sorted(map(tuple, p))

    def half(seq):
        out = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _polygon_area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _boundary_edges(tris):
    count = {}
    for t in tris:
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            count[frozenset((a, b))] = count.get(frozenset((a, b)), 0) + 1
    return count


def _nearest_on_segments(q, segments):
    """Nearest point to q on any of the segments ((a, b) pairs of 2D points)."""
    best, best_d = None, np.inf
    for a, b in segments:
        e = b - a
        t = np.clip(np.dot(q - a, e) / np.dot(e, e), 0.0, 1.0)
        x = a + t * e
        d = np.linalg.norm(q - x)
        if d < best_d:
            best, best_d = x, d
    return best


SETS = {
    "random": _random_points(1),
    "random_big": _random_points(2, k=60) * 1e4 + 3e5,
    "grid": np.array([[x, y] for x in range(4) for y in range(3)], dtype=np.float64),
    "circle": bs.default_layout(9, 2, centre_first=False),
    "circle_centre": bs.default_layout(7, 2, centre_first=True),
    "square": np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]),
    "triangle": np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]]),
    "collinear_edge": np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]]),
    "tiny": _random_points(3, k=8) * 1e-6,
}


class TestTriangulate(unittest.TestCase):

    def check_valid(self, p, tris, name):
        self.assertEqual(tris.dtype, np.int64, name)
        self.assertEqual(tris.ndim, 2, name)
        self.assertTrue((_area(p, tris) > 0).all(), f"{name}: every triangle counter-clockwise")
        hull_area = _polygon_area(_hull(p))
        self.assertAlmostEqual(float(_area(p, tris).sum()) / hull_area, 1.0, places=9,
                               msg=f"{name}: the triangles tile the convex hull")
        count = _boundary_edges(tris)
        self.assertTrue(all(c in (1, 2) for c in count.values()), f"{name}: manifold")
        self.assertEqual(set(np.unique(tris)), set(range(len(p))), f"{name}: every point used")
        # Euler: T = 2K - h - 2, h = points on the hull boundary (edges used once)
        h = len({v for e, c in count.items() if c == 1 for v in e})
        self.assertEqual(len(tris), 2 * len(p) - h - 2, name)

    def test_valid_triangulations(self):
        for name, p in SETS.items():
            with self.subTest(name):
                self.check_valid(p, bs.triangulate(p), name)

    def test_delaunay_empty_circumcircles_random(self):
        for seed in range(40):
            rng = np.random.default_rng(100 + seed)
            k = int(rng.integers(3, 40))
            p = rng.standard_normal((k, 2)) * rng.uniform(0.01, 100.0)
            tris = bs.triangulate(p)
            self.check_valid(p, tris, f"seed {seed}")
            a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
            # circumcentres and radii
            d = 2 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1])
                     + c[:, 0] * (a[:, 1] - b[:, 1]))
            sa, sb, sc = (a * a).sum(1), (b * b).sum(1), (c * c).sum(1)
            ux = (sa * (b[:, 1] - c[:, 1]) + sb * (c[:, 1] - a[:, 1]) + sc * (a[:, 1] - b[:, 1])) / d
            uy = (sa * (c[:, 0] - b[:, 0]) + sb * (a[:, 0] - c[:, 0]) + sc * (b[:, 0] - a[:, 0])) / d
            centre = np.stack([ux, uy], axis=1)
            radius = np.linalg.norm(a - centre, axis=1)
            dist = np.linalg.norm(p[None, :, :] - centre[:, None, :], axis=2)
            mine = np.zeros(dist.shape, dtype=bool)
            mine[np.arange(len(tris))[:, None], tris] = True
            inside = (dist < radius[:, None] * (1 - 1e-9)) & ~mine
            self.assertFalse(inside.any(), f"seed {seed}: a point inside a circumcircle")

    def test_non_delaunay_input_order_is_fixed_by_flips(self):
        # A thin quad whose sweep diagonal is the long one: Delaunay takes the short one.
        p = np.array([[0.0, 0.0], [1.0, -0.1], [1.0, 0.1], [2.0, 0.0]])
        tris = bs.triangulate(p)
        edges = _boundary_edges(tris)
        self.assertIn(frozenset((1, 2)), edges)
        self.assertNotIn(frozenset((0, 3)), edges)

    def test_collinear_gives_no_triangles(self):
        for p in ([[0, 0], [1, 1], [3, 3]], [[0.0, 2.0], [0.0, -1.0]],
                  [[0, 0], [1, 1e-12], [2, 0]]):
            self.assertEqual(bs.triangulate(p).shape, (0, 3))
            self.assertTrue(bs.is_collinear(p))
        self.assertFalse(bs.is_collinear([[0, 0], [1, 0], [0, 1]]))

    def test_deterministic_and_permutation_invariant_set(self):
        p = SETS["random"]
        first = bs.triangulate(p)
        np.testing.assert_array_equal(first, bs.triangulate(p.copy()))
        perm = np.random.default_rng(5).permutation(len(p))
        again = bs.triangulate(p[perm])
        as_sets = {frozenset(perm[t]) for t in again}
        self.assertEqual(as_sets, {frozenset(t) for t in first})


class TestWeights2D(unittest.TestCase):

    def test_reproduces_targets_exactly(self):
        for name, p in SETS.items():
            with self.subTest(name):
                tris = bs.triangulate(p)
                w = bs.weights(p, tris, p)
                np.testing.assert_array_equal(w, np.eye(len(p)))
                for i in (0, len(p) - 1):
                    np.testing.assert_array_equal(bs.weights(p, tris, p[i]), np.eye(len(p))[i])

    def test_sum_to_one_and_non_negative(self):
        for name, p in SETS.items():
            with self.subTest(name):
                tris = bs.triangulate(p)
                lo, hi = p.min(0), p.max(0)
                q = np.random.default_rng(7).random((3000, 2)) * 3 * (hi - lo) + lo - (hi - lo)
                w = bs.weights(p, tris, q)
                self.assertEqual(w.shape, (3000, len(p)))
                self.assertTrue((w >= 0).all())
                np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-12)
                self.assertTrue(((w > 0).sum(1) <= 3).all(), "at most one triangle's corners")

    def test_hand_computed_barycentrics(self):
        p = SETS["triangle"]           # (0,0), (4,0), (0,4)
        tris = bs.triangulate(p)
        np.testing.assert_allclose(bs.weights(p, tris, (1.0, 1.0)), [0.5, 0.25, 0.25], atol=1e-14)
        np.testing.assert_allclose(bs.weights(p, tris, (2.0, 2.0)), [0.0, 0.5, 0.5], atol=1e-14)
        np.testing.assert_allclose(bs.weights(p, tris, (1.0, 2.0)), [0.25, 0.25, 0.5], atol=1e-14)
        # a fourth point outside: (1, 1) still lies in the first triangle only
        p4 = np.vstack([p, [[4.0, 4.0]]])
        tris4 = bs.triangulate(p4)
        np.testing.assert_allclose(bs.weights(p4, tris4, (1.0, 1.0)), [0.5, 0.25, 0.25, 0.0],
                                   atol=1e-14)
        np.testing.assert_allclose(bs.weights(p4, tris4, (3.0, 3.0)), [0.0, 0.25, 0.25, 0.5],
                                   atol=1e-14)

    def test_linear_inside_each_triangle(self):
        rng = np.random.default_rng(11)
        for name in ("random", "grid", "circle_centre", "random_big"):
            p = SETS[name]
            tris = bs.triangulate(p)
            lam = rng.dirichlet((1.0, 1.0, 1.0), size=(len(tris), 5)) * 0.98 + 0.02 / 3
            q = np.einsum("tsi,tid->tsd", lam, p[tris]).reshape(-1, 2)
            w = bs.weights(p, tris, q)
            expected = np.zeros_like(w)
            rows = np.arange(len(q))
            owner = np.repeat(tris, 5, axis=0)
            expected[rows[:, None], owner] = lam.reshape(-1, 3)
            np.testing.assert_allclose(w, expected, atol=1e-9, err_msg=name)

    def test_continuous_across_edges(self):
        for name in ("random", "grid", "circle", "collinear_edge"):
            p = SETS[name]
            tris = bs.triangulate(p)
            count = _boundary_edges(tris)
            interior = [tuple(e) for e, c in count.items() if c == 2]
            self.assertTrue(interior, name)
            eps = 1e-7
            for a, b in interior:
                e = p[b] - p[a]
                n = np.array([-e[1], e[0]]) / np.linalg.norm(e)
                t = np.linspace(0.05, 0.95, 7)[:, None]
                on = p[a] + t * e
                w0 = bs.weights(p, tris, on)
                for side in (+1, -1):
                    w1 = bs.weights(p, tris, on + side * eps * n)
                    self.assertLess(float(np.abs(w1 - w0).max()), 1e-5, f"{name} edge {a}-{b}")
                # on the edge only its two ends weigh
                others = np.ones(len(p), dtype=bool)
                others[[a, b]] = False
                self.assertLess(float(np.abs(w0[:, others]).max()), 1e-12)
                np.testing.assert_allclose(w0[:, b], t[:, 0], atol=1e-12)

    def test_continuous_along_random_paths_inside_and_outside(self):
        p = SETS["random"]
        tris = bs.triangulate(p)
        rng = np.random.default_rng(3)
        for _ in range(10):
            a, b = rng.random((2, 2)) * 6 - 3
            s = np.linspace(0, 1, 4001)[:, None]
            w = bs.weights(p, tris, a + s * (b - a))
            step = float(np.linalg.norm(b - a)) / 4000
            # the weights are Lipschitz: jumps shrink with the step (no discontinuity)
            jump = float(np.abs(np.diff(w, axis=0)).max())
            self.assertLess(jump, 2000 * step)

    def test_clamped_to_nearest_hull_point(self):
        for name in ("random", "grid", "circle_centre", "square"):
            p = SETS[name]
            tris = bs.triangulate(p)
            count = _boundary_edges(tris)
            boundary = [(p[a], p[b]) for (a, b) in (tuple(e) for e, c in count.items() if c == 1)]
            lo, hi = p.min(0), p.max(0)
            rng = np.random.default_rng(17)
            for _ in range(40):
                direction = rng.standard_normal(2)
                q = (lo + hi) / 2 + direction / np.linalg.norm(direction) * 2 * (hi - lo).max()
                x = _nearest_on_segments(q, boundary)
                np.testing.assert_allclose(bs.weights(p, tris, q), bs.weights(p, tris, x),
                                           atol=1e-9, err_msg=name)
            # far away: still a valid mix of hull points
            w = bs.weights(p, tris, [[1e70, -3e69], [-1e-300, 1e74]])
            self.assertTrue((w >= 0).all())
            np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-12)

    def test_outside_a_square_corner_and_side(self):
        p = SETS["square"]
        tris = bs.triangulate(p)
        np.testing.assert_array_equal(bs.weights(p, tris, (5.0, 7.0)), [0, 0, 0, 1])
        np.testing.assert_allclose(bs.weights(p, tris, (0.25, -3.0)), [0.75, 0.25, 0, 0],
                                   atol=1e-14)

    def test_collinear_falls_back_to_1d(self):
        p = np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 1.0], [3.0, 3.0]])
        tris = bs.triangulate(p)
        self.assertEqual(len(tris), 0)
        q = np.array([[0.5, 0.5], [1.5, 1.5], [2.5, 3.5], [-4.0, 1.0], [10.0, 10.0]])
        np.testing.assert_allclose(bs.weights(p, tris, q),
                                   bs.weights_1d([0.0, 2.0, 1.0, 3.0], q.mean(axis=1)),
                                   atol=1e-12)
        np.testing.assert_array_equal(bs.weights(p, tris, p), np.eye(4))
        # two points are always collinear: a segment
        np.testing.assert_allclose(bs.weights([[0, 0], [0, 2]], np.zeros((0, 3), int), (5, 0.5)),
                                   [0.75, 0.25], atol=1e-14)

    def test_dtypes_and_shapes(self):
        p = SETS["random"]
        tris = bs.triangulate(p)
        ref = bs.weights(p, tris, (0.2, 0.1))
        self.assertEqual(ref.shape, (len(p),))
        self.assertEqual(ref.dtype, np.float64)
        np.testing.assert_allclose(bs.weights(p.astype(np.float32), tris.astype(np.int32),
                                              np.float32([0.2, 0.1])), ref, atol=1e-5)
        g = SETS["grid"].astype(np.int64)
        np.testing.assert_array_equal(bs.triangulate(g), bs.triangulate(SETS["grid"]))
        self.assertEqual(bs.weights(p, tris, np.zeros((0, 2))).shape, (0, len(p)))
        self.assertEqual(bs.weights(p, tris.tolist(), [[0.2, 0.1]]).shape, (1, len(p)))


class TestWeights1D(unittest.TestCase):

    def test_piecewise_linear_by_hand(self):
        pos = [0.0, 1.0, 3.0]
        np.testing.assert_allclose(bs.weights_1d(pos, 0.25), [0.75, 0.25, 0.0])
        np.testing.assert_allclose(bs.weights_1d(pos, 2.5), [0.0, 0.25, 0.75])
        np.testing.assert_allclose(bs.weights_1d(pos, [1.0, 2.0]), [[0, 1, 0], [0, 0.5, 0.5]])

    def test_clamped_outside(self):
        pos = [2.0, -1.0, 0.5]
        np.testing.assert_array_equal(bs.weights_1d(pos, [-5.0, 9.0, 1e74]),
                                      [[0, 1, 0], [1, 0, 0], [1, 0, 0]])

    def test_exact_at_positions_unsorted(self):
        pos = np.array([3.0, -2.0, 0.1, 7.5, 1.0])
        np.testing.assert_array_equal(bs.weights_1d(pos, pos), np.eye(5))

    def test_sum_non_negative_continuous(self):
        pos = np.random.default_rng(2).random(12) * 10
        x = np.linspace(-2, 12, 20001)
        w = bs.weights_1d(pos, x)
        self.assertTrue((w >= 0).all())
        np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-12)
        gap = np.diff(np.sort(pos)).min()
        self.assertLess(float(np.abs(np.diff(w, axis=0)).max()), 1.01 * (x[1] - x[0]) / gap)

    def test_two_positions_and_dtypes(self):
        np.testing.assert_allclose(bs.weights_1d(np.float32([0, 4]), np.float32(1)), [0.75, 0.25])
        np.testing.assert_allclose(bs.weights_1d([0, 4], 3), [0.25, 0.75])


class TestMixAndLayout(unittest.TestCase):

    def test_mix_is_spec0(self):
        rng = np.random.default_rng(0)
        base = rng.random((10, 3))
        targets = rng.random((3, 10, 3))
        w = np.array([0.2, 0.0, 0.8])
        got = bs.mix(base, targets - base, w)
        np.testing.assert_allclose(got, base + 0.2 * (targets[0] - base) + 0.8 * (targets[2] - base))
        np.testing.assert_allclose(bs.mix(base, targets - base, [0.0, 1.0, 0.0]), targets[1])
        f32 = bs.mix(base.astype(np.float32), (targets - base).astype(np.float32), w)
        self.assertEqual(f32.dtype, np.float32)
        np.testing.assert_allclose(f32, got, atol=1e-6)
        np.testing.assert_array_equal(bs.mix(base, targets - base, np.zeros(3)), base)

    def test_mix_refuses(self):
        base = np.zeros((4, 3))
        for args in ((base, np.zeros((2, 5, 3)), [1, 0]), (base, np.zeros((2, 4, 3)), [1]),
                     (base, np.full((1, 4, 3), np.nan), [1]), (base, np.zeros((1, 4, 3)), [np.inf]),
                     (base, np.zeros((4, 3)), [1]), (base, np.zeros((1, 4, 3), bool), [1])):
            with self.assertRaises(ValueError):
                bs.mix(*args)

    def test_default_layout(self):
        np.testing.assert_array_equal(bs.default_layout(3, 1), [[0, 0], [1, 0], [2, 0]])
        c = bs.default_layout(5, 2, centre_first=True)
        np.testing.assert_array_equal(c[0], [0, 0])
        np.testing.assert_allclose(np.linalg.norm(c[1:], axis=1), 1.0)
        np.testing.assert_allclose(c[1], [1, 0])
        np.testing.assert_allclose(bs.default_layout(4, 2, centre_first=False),
                                   [[1, 0], [0, 1], [-1, 0], [0, -1]], atol=1e-15)
        for bad in ((0, 2), (3, 3), (3, True), (-1, 1), (2.0, 1), (bs.MAX_POINTS + 1, 2)):
            with self.assertRaises(ValueError):
                bs.default_layout(*bad)


class TestBadInput(unittest.TestCase):

    def assertRefused(self, call, *args, match=None):
        with self.assertRaises(ValueError) as cm:
            call(*args)
        self.assertTrue(str(cm.exception).startswith(call.__name__ + ": "), str(cm.exception))
        if match:
            self.assertIn(match, str(cm.exception))

    def test_points_refused(self):
        ok = SETS["square"]
        tris = bs.triangulate(ok)
        bad_points = [
            ([[0.0, 0.0]], "at least 2"),
            (np.zeros((0, 2)), "at least 2"),
            ([[0, 0], [1, 0], [0, 0]], "duplicate"),
            ([[0, 0], [1, 0], [1e-12, 0]], "duplicate"),
            ([[0, 0], [0, 0]], "coincide"),
            ([[0, 0], [np.nan, 1]], "NaN"),
            ([[0, 0], [np.inf, 1]], None),
            ([[0, 0], [1e80, 1]], "too large"),
            (np.zeros((3, 3)), "shape"),
            (np.zeros(3), "shape"),
            ([[True, False], [False, True]], "boolean"),
            ("abc", None),
            ([[0, 0], [1]], None),
            (np.random.default_rng(0).random((bs.MAX_POINTS + 1, 2)), "at most"),
            (np.array([[1 + 1j, 0], [0, 1]]), None),
        ]
        for p, match in bad_points:
            with self.subTest(p=repr(p)[:40]):
                self.assertRefused(bs.triangulate, p, match=match)
                self.assertRefused(bs.weights, p, tris, (0, 0))

    def test_triangles_and_query_refused(self):
        p = SETS["square"]
        for tris, match in (([[0, 1, 4]], "outside"), ([[0, 1, -1]], "outside"),
                            ([[0, 1]], "shape"), ([[0, 0, 1]], "repeats"),
                            ([[0.0, 1.0, 2.0]], "integer"), ([[0, 1, 3], [0, 2, 3]], None)):
            with self.subTest(tris=tris):
                if match is None:     # valid triangles: (0,1,3), (0,2,3) are fine
                    bs.weights(p, tris, (0.5, 0.5))
                    continue
                self.assertRefused(bs.weights, p, tris, (0, 0), match=match)
        line = [[0, 0], [1, 0], [2, 0]]
        self.assertRefused(bs.weights, line, [[0, 1, 2]], (0, 0), match="degenerate")
        self.assertRefused(bs.weights, p, np.zeros((0, 3), int), (0, 0), match="not collinear")
        tris = bs.triangulate(p)
        for q in ((0, np.nan), (0, 0, 0), [[0, 0, 0]], "x", (1e80, 0), (np.inf, 0), None):
            with self.subTest(q=q):
                self.assertRefused(bs.weights, p, tris, q)

    def test_weights_1d_refused(self):
        for pos, x, match in (([0.0], 0.0, "at least 2"), ([0, 1, 1], 0, "duplicate"),
                              ([0, np.nan], 0, "NaN"), ([[0, 1]], 0, "dimensional"),
                              ([0, 1], np.nan, "NaN"), ([0, 1], [[0]], "dimensional"),
                              ([0, 1], 1e80, "too large"), ([3, 3], 0, "coincide"),
                              ([0, 1], "a", None), ([True, False], 0, "boolean")):
            with self.subTest(pos=pos, x=x):
                self.assertRefused(bs.weights_1d, pos, x, match=match)

    def test_inputs_not_mutated_and_read_only_accepted(self):
        p = SETS["random"].copy()
        q = np.random.default_rng(1).random((50, 2))
        p0, q0 = p.copy(), q.copy()
        tris = bs.triangulate(p)
        t0 = tris.copy()
        for arr in (p, q, tris):
            arr.flags.writeable = False
        bs.weights(p, tris, q)
        bs.is_collinear(p)
        np.testing.assert_array_equal(p, p0)
        np.testing.assert_array_equal(q, q0)
        np.testing.assert_array_equal(tris, t0)
        pos = np.array([2.0, 0.0, 1.0])
        x = np.array([0.5, 3.0])
        pos.flags.writeable = False
        x.flags.writeable = False
        bs.weights_1d(pos, x)
        np.testing.assert_array_equal(pos, [2.0, 0.0, 1.0])
        base, off = np.ones((3, 3)), np.ones((2, 3, 3))
        base.flags.writeable = False
        bs.mix(base, off, [0.5, 0.5])
        np.testing.assert_array_equal(base, np.ones((3, 3)))

    def test_fuzz_only_value_errors(self):
        """Random garbage: a valid result or ValueError, never another exception or warning."""
        rng = np.random.default_rng(20240611)
        garbage = [None, "s", 3, 2.5, np.nan, [], [[]], np.zeros((0, 2)), np.zeros((2, 0)),
                   np.array([[1e300, 0], [0, 1e300]]), np.array([[1e-300, 0], [0, 1e-300]]),
                   np.array([[5e-324, 0], [0, 0]]), np.ones((3, 2), dtype=object),
                   np.zeros((2, 2, 2)), [[0, 1], [1]]]
        for case in range(400):
            k = int(rng.integers(1, 9))
            p = rng.standard_normal((k, 2)) * 10.0 ** rng.integers(-200, 70)
            if rng.random() < 0.3:
                p = np.round(p)           # duplicates, collinear sets
            tris = np.zeros((0, 3), int)
            if rng.random() < 0.2:
                p = garbage[int(rng.integers(len(garbage)))]
            else:
                try:
                    tris = bs.triangulate(p)
                except ValueError:
                    pass
            q = rng.standard_normal((int(rng.integers(0, 5)), 2)) * 10.0 ** rng.integers(-300, 76)
            if rng.random() < 0.2:
                q = garbage[int(rng.integers(len(garbage)))]
            if rng.random() < 0.1:
                tris = garbage[int(rng.integers(len(garbage)))]
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                for call, args in ((bs.triangulate, (p,)), (bs.weights, (p, tris, q)),
                                   (bs.is_collinear, (p,)),
                                   (bs.weights_1d, (np.asarray(p, dtype=object).ravel()[:k]
                                                    if isinstance(p, np.ndarray) else p,
                                                    q if not isinstance(q, np.ndarray)
                                                    else q.ravel()))):
                    try:
                        out = call(*args)
                    except ValueError:
                        continue
                    except Exception as exc:   # noqa: BLE001 - the contract under test
                        self.fail(f"case {case}: {call.__name__} raised {exc!r}")
                    out = np.asarray(out)
                    self.assertTrue(np.isfinite(out).all() if out.dtype.kind == "f" else True)
                    if call in (bs.weights, bs.weights_1d) and out.size:
                        self.assertTrue((out >= 0).all(), f"case {case}")
                        np.testing.assert_allclose(out.sum(-1), 1.0, atol=1e-9)


if __name__ == "__main__":
    unittest.main()
