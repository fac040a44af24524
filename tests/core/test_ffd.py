# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.ffd, free-form deformation (techniques §5)."""

import inspect
import math
import time
import unittest

import numpy as np

from morph_addon import ffd

# A sheared (non-orthogonal) box used for the hand-computed values below.
#   T x U = (2, -2, 1), (T x U).S = 4;  U x S = (0, 4, -2), (U x S).T = 4;
#   S x T = (0, 0, 2),  (S x T).U = 4.
P0 = np.array([1.0, 2.0, 3.0])
SS = np.array([2.0, 0.0, 0.0])
TT = np.array([1.0, 1.0, 0.0])
UU = np.array([0.0, 1.0, 2.0])

# A random-looking, strongly non-orthogonal box for the property tests.
BOX = (np.array([-1.0, 0.5, 2.0]), np.array([2.0, 0.3, 0.1]), np.array([0.4, 1.5, -0.2]),
       np.array([0.2, 0.5, 1.2]))


def _edges(box=BOX):
    return np.stack(box[1:])


def _points_inside(n, seed=0, box=BOX):
    rng = np.random.default_rng(seed)
    stu = rng.random((n, 3))
    return box[0] + stu @ _edges(box), stu


def _random_cp(degrees, seed=0, box=BOX, amount=0.3):
    rng = np.random.default_rng(seed)
    rest = ffd.lattice_points(*box, *degrees)
    return rest + amount * rng.standard_normal(rest.shape)


def _brute(stu, cp):
    """The seed formula as a plain triple sum with math.comb (no numpy vectorisation)."""
    l, m, n = (d - 1 for d in cp.shape[:3])
    out = []
    for s, t, u in stu.tolist():
        acc = [0.0, 0.0, 0.0]
        for i in range(l + 1):
            bi = math.comb(l, i) * s ** i * (1 - s) ** (l - i)
            for j in range(m + 1):
                bj = math.comb(m, j) * t ** j * (1 - t) ** (m - j)
                for k in range(n + 1):
                    bk = math.comb(n, k) * u ** k * (1 - u) ** (n - k)
                    for d in range(3):
                        acc[d] += bi * bj * bk * cp[i, j, k, d]
        out.append(acc)
    return np.array(out)


def _size(cp):
    return float(np.ptp(cp.reshape(-1, 3), axis=0).max())


# ------------------------------------------------------------------------- local coords

class TestLocalCoords(unittest.TestCase):
    def test_sheared_box_hand_values(self):
        # P - P0 = (3, 2.5, 2): s = (6 - 5 + 2)/4 = 0.75, t = (10 - 4)/4 = 1.5, u = 4/4 = 1
        # P - P0 = (1, 0.5, 0.5): s = (2 - 1 + 0.5)/4 = 0.375, t = (2 - 1)/4 = 0.25, u = 0.25
        pts = np.array([[4.0, 4.5, 5.0], [2.0, 2.5, 3.5], [1.0, 2.0, 3.0], [3.0, 2.0, 3.0]])
        out = ffd.local_coords(pts, P0, SS, TT, UU)
        np.testing.assert_allclose(
            out, [[0.75, 1.5, 1.0], [0.375, 0.25, 0.25], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            atol=1e-15)
        # An orthogonal projection (P - P0).S / |S|^2 would give s = 1.5 for the first point.
        self.assertNotAlmostEqual(out[0, 0], 1.5)

    def test_round_trip(self):
        rng = np.random.default_rng(1)
        stu = rng.uniform(-1.0, 2.0, size=(300, 3))
        pts = BOX[0] + stu @ _edges()
        out = ffd.local_coords(pts, *BOX)
        np.testing.assert_allclose(out, stu, atol=1e-13)
        np.testing.assert_allclose(BOX[0] + out @ _edges(), pts, atol=1e-13)

    def test_float32_int_and_not_mutated(self):
        pts = np.array([[4.0, 4.5, 5.0], [2.0, 2.5, 3.5]], dtype=np.float32)
        before = pts.copy()
        out = ffd.local_coords(pts, P0, SS, TT, UU)
        self.assertEqual(out.dtype, np.float64)
        np.testing.assert_array_equal(pts, before)
        np.testing.assert_allclose(out, [[0.75, 1.5, 1.0], [0.375, 0.25, 0.25]], atol=1e-6)
        out = ffd.local_coords(np.array([[4, 4, 5]]), P0.astype(int), SS, TT, UU)
        np.testing.assert_allclose(out, ffd.local_coords([[4.0, 4.0, 5.0]], P0, SS, TT, UU))
        self.assertEqual(ffd.local_coords(np.zeros((0, 3)), P0, SS, TT, UU).shape, (0, 3))

    def test_degenerate_boxes(self):
        n = np.cross(SS, TT) / np.linalg.norm(np.cross(SS, TT))
        cases = {
            "coplanar": (SS, TT, SS + TT),
            "nearly coplanar": (SS, TT, SS + TT + 1e-11 * n),
            "zero": (SS, np.zeros(3), UU),
            "parallel": (SS, 3 * SS, UU),
        }
        for label, (s, t, u) in cases.items():
            with self.subTest(label):
                with self.assertRaisesRegex(ValueError, r"^local_coords: "):
                    ffd.local_coords([[0.0, 0.0, 0.0]], P0, s, t, u)
        # just above the threshold: accepted
        out = ffd.local_coords([[0.0, 0.0, 0.0]], P0, SS, TT, SS + TT + 1e-6 * n)
        self.assertTrue(np.isfinite(out).all())

    def test_bad_input(self):
        good = ([[0.0, 0.0, 0.0]], P0, SS, TT, UU)
        bad_values = [
            (0, np.zeros(3)), (0, np.zeros((2, 2))), (0, [[np.nan, 0, 0]]), (0, [[np.inf, 0, 0]]),
            (0, [["a", "b", "c"]]), (0, None), (0, np.zeros((2, 3), dtype=bool)),
            (1, [0.0, 0.0]), (1, [np.nan, 0, 0]), (2, [np.inf, 0, 0]), (3, "abc"),
            (4, np.zeros((3, 3))), (2, [1e200, 0, 0]), (0, [[1e308, -1e308, 1e308]]),
        ]
        for pos, value in bad_values:
            args = list(good)
            args[pos] = value
            with self.subTest(pos=pos, value=value):
                with self.assertRaisesRegex(ValueError, r"^local_coords: "):
                    ffd.local_coords(*args)


class TestLatticePoints(unittest.TestCase):
    def test_values(self):
        lat = ffd.lattice_points(P0, SS, TT, UU, 2, 3, 4)
        self.assertEqual(lat.shape, (3, 4, 5, 3))
        self.assertEqual(lat.dtype, np.float64)
        np.testing.assert_allclose(lat[1, 2, 3], P0 + 0.5 * SS + (2 / 3) * TT + 0.75 * UU)
        np.testing.assert_allclose(lat[0, 0, 0], P0)
        np.testing.assert_allclose(lat[-1, -1, -1], P0 + SS + TT + UU)
        # P_1,2,3 = (1,2,3) + (1,0,0) + (2/3,2/3,0) + (0,0.75,1.5)
        np.testing.assert_allclose(lat[1, 2, 3], [1 + 1 + 2 / 3, 2 + 2 / 3 + 0.75, 4.5])

    def test_bad_degrees(self):
        for bad in (0, -1, ffd.MAX_DEGREE + 1, 1.5, True, "2", None):
            with self.subTest(bad=bad):
                with self.assertRaisesRegex(ValueError, r"^lattice_points: "):
                    ffd.lattice_points(P0, SS, TT, UU, 2, bad, 2)
        with self.assertRaisesRegex(ValueError, r"^lattice_points: .*coplanar"):
            ffd.lattice_points(P0, SS, TT, SS - TT, 2, 2, 2)


# ---------------------------------------------------------------------------- bernstein

class TestBernstein(unittest.TestCase):
    def test_max_degree(self):
        self.assertGreaterEqual(ffd.MAX_DEGREE, 12)
        self.assertEqual(ffd.MAX_DEGREE, 16)

    def test_matches_comb_formula_every_degree(self):
        t = np.concatenate([np.linspace(0.0, 1.0, 23), [-0.5, -0.1, 1.1, 1.7]])
        for n in range(1, ffd.MAX_DEGREE + 1):
            with self.subTest(n=n):
                b = ffd.bernstein(n, t)
                self.assertEqual(b.shape, (t.size, n + 1))
                ref = np.array([[math.comb(n, i) * x ** i * (1 - x) ** (n - i)
                                 for i in range(n + 1)] for x in t.tolist()])
                np.testing.assert_allclose(b, ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())
                inside = t[:23]
                np.testing.assert_allclose(b[:23].sum(axis=1), 1.0, atol=1e-14)
                self.assertTrue((b[:23] >= 0).all())
                # linear precision: sum_i (i/n) B_i(t) = t
                np.testing.assert_allclose(b[:23] @ (np.arange(n + 1) / n), inside, atol=1e-14)

    def test_stable_near_ends(self):
        # relative accuracy of tiny values at high degree
        t = np.array([1e-8, 1 - 1e-8, 0.999])
        b = ffd.bernstein(ffd.MAX_DEGREE, t)
        n = ffd.MAX_DEGREE
        for row, x in zip(b, t.tolist()):
            for i in (0, 1, n - 1, n):
                ref = math.comb(n, i) * x ** i * (1 - x) ** (n - i)
                self.assertAlmostEqual(row[i] / ref, 1.0, delta=1e-8)

    def test_shapes_and_dtypes(self):
        self.assertEqual(ffd.bernstein(3, 0.5).shape, (4,))
        np.testing.assert_allclose(ffd.bernstein(3, 0.5), [1 / 8, 3 / 8, 3 / 8, 1 / 8])
        self.assertEqual(ffd.bernstein(2, np.zeros((2, 5), np.float32)).dtype, np.float64)
        self.assertEqual(ffd.bernstein(2, [0, 1]).tolist(), [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

    def test_bad(self):
        for degree, t in ((0, 0.5), (ffd.MAX_DEGREE + 1, 0.5), (2.0, 0.5), (True, 0.5),
                          (2, np.nan), (2, [0.1, np.inf]), (2, "x"), (2, None), (16, 1e30)):
            with self.subTest(degree=degree, t=t):
                with self.assertRaisesRegex(ValueError, r"^bernstein: "):
                    ffd.bernstein(degree, t)


# ------------------------------------------------------------------------------- deform

class TestDeform(unittest.TestCase):
    def test_brute_force(self):
        rng = np.random.default_rng(2)
        for degrees in ((1, 1, 1), (2, 3, 4), (3, 1, 2), (5, 2, 1)):
            with self.subTest(degrees=degrees):
                cp = rng.standard_normal(tuple(d + 1 for d in degrees) + (3,))
                stu = rng.uniform(-0.2, 1.2, size=(20, 3))
                np.testing.assert_allclose(ffd.deform(stu, cp), _brute(stu, cp), atol=1e-12)

    def test_brute_force_every_degree(self):
        rng = np.random.default_rng(3)
        for d in range(1, 13):
            with self.subTest(d=d):
                degrees = (d, (d % 3) + 1, 13 - d)
                cp = rng.standard_normal(tuple(x + 1 for x in degrees) + (3,))
                stu = rng.random((3, 3))
                np.testing.assert_allclose(ffd.deform(stu, cp), _brute(stu, cp), atol=1e-11)

    def test_identity_lattice(self):
        for degrees in ((1, 1, 1), (2, 3, 4), (12, 12, 12), (ffd.MAX_DEGREE,) * 3, (1, 16, 7)):
            with self.subTest(degrees=degrees):
                pts, stu = _points_inside(500, seed=sum(degrees))
                rest = ffd.lattice_points(*BOX, *degrees)
                out = ffd.deform(ffd.local_coords(pts, *BOX), rest)
                np.testing.assert_allclose(out, pts, rtol=0, atol=1e-13 * 4)

    def test_float32_and_not_mutated(self):
        cp = _random_cp((2, 3, 2))
        stu = np.random.default_rng(4).random((30, 3))
        before_cp, before_stu = cp.copy(), stu.copy()
        out = ffd.deform(stu, cp)
        np.testing.assert_array_equal(cp, before_cp)
        np.testing.assert_array_equal(stu, before_stu)
        self.assertFalse(np.shares_memory(out, cp) or np.shares_memory(out, stu))
        out32 = ffd.deform(stu.astype(np.float32), cp.astype(np.float32))
        self.assertEqual(out32.dtype, np.float64)
        np.testing.assert_allclose(out32, out, atol=1e-5)

    def test_bad(self):
        cp = _random_cp((2, 2, 2))
        stu = np.full((4, 3), 0.5)
        bad = [
            (np.zeros((4, 2)), cp), (np.array([[np.nan, 0, 0]]), cp), (stu, cp[..., :2]),
            (stu, cp[0]), (stu, np.zeros((1, 3, 3, 3))), (stu, np.zeros((18, 2, 2, 3))),
            (stu, np.full((3, 3, 3, 3), np.inf)), (stu, cp.astype(complex)), (stu, "cp"),
            (stu, np.zeros((3, 3, 3, 3), dtype=bool)), (stu, np.full((2, 2, 2, 3), 1e301)),
            (np.full((1, 3), 1e30), np.ones((17, 17, 17, 3))),
        ]
        for args in bad:
            with self.subTest(shapes=[np.shape(a) for a in args]):
                with self.assertRaisesRegex(ValueError, r"^deform: "):
                    ffd.deform(*args)


class TestDerivative(unittest.TestCase):
    def test_against_finite_differences(self):
        cp = _random_cp((3, 2, 4), seed=5)
        stu = np.random.default_rng(6).uniform(0.1, 0.9, size=(25, 3))
        h = 1e-6
        for axis in range(3):
            with self.subTest(axis=axis):
                e = np.zeros(3)
                e[axis] = h
                fd = (ffd.deform(stu + e, cp) - ffd.deform(stu - e, cp)) / (2 * h)
                np.testing.assert_allclose(ffd.derivative(stu, cp, axis), fd, atol=1e-7)

    def test_undeformed_lattice(self):
        stu = np.random.default_rng(7).random((10, 3))
        for axis, edge in enumerate(BOX[1:]):
            for degrees in ((1, 1, 1), (3, 5, 2)):
                rest = ffd.lattice_points(*BOX, *degrees)
                d = ffd.derivative(stu, rest, axis)
                np.testing.assert_allclose(d, np.broadcast_to(edge, d.shape), atol=1e-13)

    def test_bad(self):
        cp = _random_cp((2, 2, 2))
        for axis in (3, -1, 1.0, True, None):
            with self.assertRaisesRegex(ValueError, r"^derivative: "):
                ffd.derivative(np.zeros((1, 3)), cp, axis)
        with self.assertRaisesRegex(ValueError, r"^derivative: "):
            ffd.derivative(np.zeros((1, 2)), cp, 0)


# ------------------------------------------------------------------------------ binding

def _pts_mixed(n=400, seed=8):
    """Points inside and outside BOX: stu in [-0.6, 1.6]^3."""
    rng = np.random.default_rng(seed)
    stu = rng.uniform(-0.6, 1.6, size=(n, 3))
    return BOX[0] + stu @ _edges(), stu


class TestFFD(unittest.TestCase):
    def test_identity_every_kind(self):
        for degrees in ((1, 1, 1), (2, 3, 4), (12, 12, 12)):
            pts, _ = _points_inside(400, seed=sum(degrees))
            for dtype, tol in ((np.float64, 1e-12), (np.float32, 2e-6)):
                with self.subTest(degrees=degrees, dtype=dtype):
                    b = ffd.FFD(pts, *BOX, degrees, dtype=dtype)
                    np.testing.assert_allclose(b.deform(b.rest_control_points), pts, atol=tol)

    def test_matches_module_deform_and_attributes(self):
        pts, _ = _pts_mixed()
        cp = _random_cp((3, 2, 4), seed=9)
        b = ffd.FFD(pts, *BOX, (3, 2, 4), dtype=np.float64)
        stu = ffd.local_coords(pts, *BOX)
        np.testing.assert_array_equal(b.stu, stu)
        inside = ((stu >= 0) & (stu <= 1)).all(axis=1)
        np.testing.assert_array_equal(b.inside, inside)
        self.assertTrue(0 < inside.sum() < len(pts))
        self.assertEqual(b.degrees, (3, 2, 4))
        np.testing.assert_array_equal(b.rest_control_points, ffd.lattice_points(*BOX, 3, 2, 4))
        out = b.deform(cp)
        np.testing.assert_allclose(out[inside], ffd.deform(stu[inside], cp), atol=1e-12)
        np.testing.assert_array_equal(out[~inside], pts[~inside])  # KEEP
        b32 = ffd.FFD(pts, *BOX, (3, 2, 4))
        self.assertEqual(b32.dtype, np.float32)
        np.testing.assert_allclose(b32.deform(cp), out, atol=1e-5)
        np.testing.assert_allclose(ffd.apply(pts, *BOX, cp), out, atol=1e-13)
        self.assertFalse(b.stu.flags.writeable or b.inside.flags.writeable)

    def test_points_on_the_box_are_inside(self):
        # corners and faces of the box, computed from the edges (rounding puts some at 1+eps)
        grid = np.array(np.meshgrid(*[np.linspace(0, 1, 5)] * 3, indexing="ij")).reshape(3, -1).T
        pts = BOX[0] + grid @ _edges()
        b = ffd.FFD(pts, *BOX, (2, 2, 2), dtype=np.float64)
        self.assertTrue(b.inside.all())
        cp = _random_cp((2, 2, 2), seed=10)
        np.testing.assert_allclose(b.deform(cp), ffd.deform(grid, cp), atol=1e-12)

    def test_inputs_not_mutated(self):
        pts, _ = _pts_mixed(50)
        cp = _random_cp((2, 2, 2))
        before_pts, before_cp = pts.copy(), cp.copy()
        origin = BOX[0].copy()
        b = ffd.FFD(pts, origin, *BOX[1:], (2, 2, 2), outside="FALLOFF", falloff=0.5)
        out = b.deform(cp)
        out2 = b.deform(cp)
        np.testing.assert_array_equal(pts, before_pts)
        np.testing.assert_array_equal(cp, before_cp)
        np.testing.assert_array_equal(origin, BOX[0])
        np.testing.assert_array_equal(out, out2)
        self.assertFalse(np.shares_memory(out, out2) or np.shares_memory(out, pts))
        out[:] = 0.0  # the caller owns the result: the binding is unaffected
        np.testing.assert_array_equal(b.deform(cp), out2)
        rest = b.rest_control_points
        rest[:] = 0.0
        self.assertFalse(np.array_equal(b.rest_control_points, rest))

    def test_falloff_identity_for_undeformed(self):
        pts, _ = _pts_mixed(600, seed=11)
        b = ffd.FFD(pts, *BOX, (3, 3, 3), outside="FALLOFF", falloff=0.8, dtype=np.float64)
        np.testing.assert_allclose(b.deform(b.rest_control_points), pts, atol=1e-12)

    def test_falloff_formula_by_hand(self):
        cp = _random_cp((2, 2, 2), seed=12)
        # outside along s only: stu = (1.1, 0.3, 0.6): stu_c = (1, 0.3, 0.6), d = 0.1 |S|
        stu = np.array([[1.1, 0.3, 0.6], [0.4, -0.05, 1.02], [2.5, 0.5, 0.5], [0.5, 0.5, 0.5]])
        pts = BOX[0] + stu @ _edges()
        falloff = 0.5
        b = ffd.FFD(pts, *BOX, (2, 2, 2), outside="FALLOFF", falloff=falloff, dtype=np.float64)
        out = b.deform(cp)
        for row in range(2):
            stu_c = np.clip(stu[row], 0, 1)
            rest_c = BOX[0] + stu_c @ _edges()
            d = np.linalg.norm(pts[row] - rest_c)
            x = d / falloff
            w = (1 - x) ** 2 * (1 + 2 * x)
            self.assertTrue(0 < w < 1)
            expected = pts[row] + w * (_brute(stu_c[None], cp)[0] - rest_c)
            np.testing.assert_allclose(out[row], expected, atol=1e-12)
        np.testing.assert_array_equal(out[2], pts[2])  # beyond the falloff distance
        np.testing.assert_allclose(out[3], _brute(stu[3:], cp)[0], atol=1e-12)
        # falloff = 0 behaves as KEEP
        keep = ffd.FFD(pts, *BOX, (2, 2, 2), outside="FALLOFF", falloff=0.0).deform(cp)
        np.testing.assert_array_equal(keep[:3], pts[:3])

    def test_falloff_continuous_at_surface(self):
        cp = _random_cp((3, 2, 2), seed=13, amount=0.5)
        rng = np.random.default_rng(14)
        base = rng.random((20, 3))
        for axis in range(3):
            for side in (0.0, 1.0):
                jumps = []
                for eps in (1e-3, 1e-5, 1e-7):
                    inner, outer = base.copy(), base.copy()
                    inner[:, axis] = side + (eps if side == 0 else -eps)
                    outer[:, axis] = side + (-eps if side == 0 else eps)
                    pts = BOX[0] + np.vstack([inner, outer]) @ _edges()
                    b = ffd.FFD(pts, *BOX, (3, 2, 2), outside="FALLOFF", falloff=0.7,
                                dtype=np.float64)
                    self.assertEqual(b.inside.tolist(), [True] * 20 + [False] * 20)
                    out = b.deform(cp)
                    jumps.append(np.linalg.norm(out[:20] - out[20:], axis=1).max())
                with self.subTest(axis=axis, side=side):
                    self.assertLess(jumps[2], 1e-5)
                    self.assertLess(jumps[1], jumps[0])
                # KEEP is not continuous there (the outer layer moved): the test can fail
                keep = ffd.FFD(pts, *BOX, (3, 2, 2), dtype=np.float64).deform(cp)
                self.assertGreater(np.linalg.norm(keep[:20] - keep[20:], axis=1).max(), 1e-2)

    def test_nbytes(self):
        pts, _ = _points_inside(10000)
        b = ffd.FFD(pts, *BOX, (3, 3, 3))
        per_vertex = b.nbytes / len(pts)
        self.assertLessEqual(per_vertex, 100)
        self.assertGreaterEqual(per_vertex, 48)
        b64 = ffd.FFD(pts, *BOX, (3, 3, 3), dtype=np.float64)
        self.assertGreater(b64.nbytes, b.nbytes)

    def test_weights_matrix(self):
        pts, _ = _pts_mixed(200, seed=15)
        cp = _random_cp((2, 3, 1), seed=16)
        b = ffd.FFD(pts, *BOX, (2, 3, 1), dtype=np.float64)
        w = b.weights_matrix()
        self.assertEqual(w.shape, (200, 3 * 4 * 2))
        ins = b.inside
        np.testing.assert_allclose(w[ins] @ cp.reshape(-1, 3), b.deform(cp)[ins], atol=1e-12)
        np.testing.assert_array_equal(w[~ins], 0.0)
        np.testing.assert_allclose(w[ins].sum(axis=1), 1.0, atol=1e-13)
        idx = np.flatnonzero(ins)[[3, 0, 3]]
        np.testing.assert_array_equal(b.weights_matrix(idx), w[idx])
        # brute force weight of one entry: B_1^2(s) B_2^3(t) B_0^1(u)
        s, t, u = b.stu[idx[1]]
        ref = 2 * s * (1 - s) * 3 * t * t * (1 - t) * (1 - u)
        self.assertAlmostEqual(w[idx[1]].reshape(3, 4, 2)[1, 2, 0], ref, places=14)
        with self.assertRaisesRegex(ValueError, r"^FFD.weights_matrix: "):
            b.weights_matrix([200])
        with self.assertRaisesRegex(ValueError, r"^FFD.weights_matrix: "):
            b.weights_matrix([0.5])

    def test_falloff_weights_matrix(self):
        pts, _ = _pts_mixed(300, seed=17)
        cp = _random_cp((2, 2, 2), seed=18)
        b = ffd.FFD(pts, *BOX, (2, 2, 2), outside="FALLOFF", falloff=0.6, dtype=np.float64)
        # deformed = W @ P + c: linear in the control points with the slope W
        cp2 = _random_cp((2, 2, 2), seed=19)
        w = b.weights_matrix()
        np.testing.assert_allclose(b.deform(cp2) - b.deform(cp),
                                   w @ (cp2 - cp).reshape(-1, 3), atol=1e-12)
        self.assertTrue((w[~b.inside].sum(axis=1) > 0).any())

    def test_bad(self):
        pts, _ = _points_inside(5)
        good = dict(points=pts, origin=BOX[0], S=BOX[1], T=BOX[2], U=BOX[3], degrees=(2, 2, 2))
        bad = [
            dict(points=np.zeros((3, 2))), dict(points=[[np.nan, 0, 0]]), dict(degrees=(2, 2)),
            dict(degrees=(0, 2, 2)), dict(degrees=(2, 2, 17)), dict(degrees=3),
            dict(degrees=(2, 2.5, 2)), dict(U=BOX[1] + BOX[2]), dict(S=[0, 0, 0]),
            dict(outside="CLAMP"), dict(outside=None), dict(falloff=-1.0),
            dict(falloff=np.nan), dict(falloff="1"), dict(dtype=np.int32), dict(dtype="foo"),
        ]
        for change in bad:
            with self.subTest(change=change):
                kwargs = dict(good, **change)
                with self.assertRaisesRegex(ValueError, r"^FFD: "):
                    ffd.FFD(**kwargs)
        b = ffd.FFD(**good)
        for cp in (np.zeros((3, 3, 4, 3)), np.zeros((3, 3, 3)), np.full((3, 3, 3, 3), np.nan),
                   "x", None):
            with self.subTest(cp=np.shape(cp)):
                with self.assertRaisesRegex(ValueError, r"^FFD.deform: "):
                    b.deform(cp)

    def test_empty(self):
        b = ffd.FFD(np.zeros((0, 3)), *BOX, (2, 2, 2))
        self.assertEqual(b.deform(b.rest_control_points).shape, (0, 3))
        self.assertEqual(b.nbytes, 0)

    def test_benchmark_print(self):
        n = 262144
        pts, _ = _points_inside(n, seed=20)
        t0 = time.perf_counter()
        b = ffd.FFD(pts, *BOX, (3, 3, 3))
        bind = time.perf_counter() - t0
        cp = _random_cp((3, 3, 3), seed=21)
        b.deform(cp)
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            out = b.deform(cp)
            times.append(time.perf_counter() - t0)
        print(f"\n[ffd benchmark] FFD.deform {n} points 4x4x4 float32 tables: "
              f"best {min(times) * 1e3:.1f} ms, median {sorted(times)[2] * 1e3:.1f} ms; "
              f"bind {bind * 1e3:.0f} ms; cache {b.nbytes / n:.1f} bytes/vertex")
        self.assertEqual(out.shape, (n, 3))


# ------------------------------------------------------------------------------ continuity

def _block_pair(axis, deg_a, deg_b, face, seed):
    """Random control nets of two blocks meeting across a face perpendicular to ``axis``."""
    rng = np.random.default_rng(seed)
    shape_a = [face[0], face[1]]
    shape_a.insert(axis, deg_a)
    shape_b = [face[0], face[1]]
    shape_b.insert(axis, deg_b)
    a = rng.standard_normal(tuple(d + 1 for d in shape_a) + (3,))
    b = rng.standard_normal(tuple(d + 1 for d in shape_b) + (3,))
    return a, b


class TestContinuity(unittest.TestCase):
    def test_c0_and_c1_jumps(self):
        lengths = (1.5, 0.7)
        for axis in range(3):
            for keep in ("A", "B", "AVERAGE"):
                a, b = _block_pair(axis, 3, 2, (2, 4), seed=axis)
                size = max(_size(a), _size(b))
                pos0, der0 = ffd.continuity_jump(a, b, axis, lengths)
                self.assertGreater(pos0, 1e-2 * size)
                self.assertGreater(der0, 1e-2 * size)
                a0, b0 = ffd.enforce_continuity(a, b, axis, 0, keep=keep, lengths=lengths)
                pos, der = ffd.continuity_jump(a0, b0, axis, lengths)
                with self.subTest(axis=axis, keep=keep, order=0):
                    self.assertLess(pos, 1e-9 * size)
                    self.assertGreater(der, 1e-3 * size)
                a1, b1 = ffd.enforce_continuity(a, b, axis, 1, keep=keep, lengths=lengths)
                pos, der = ffd.continuity_jump(a1, b1, axis, lengths)
                with self.subTest(axis=axis, keep=keep, order=1):
                    self.assertLess(pos, 1e-9 * size)
                    self.assertLess(der, 1e-9 * size)
                    # the lengths matter: with the wrong ones the derivative jumps
                    self.assertGreater(ffd.continuity_jump(a1, b1, axis)[1], 1e-3 * size)

    def test_which_side_moves(self):
        axis = 1
        a, b = _block_pair(axis, 2, 3, (2, 2), seed=5)
        A = np.moveaxis(a, axis, 0)
        B = np.moveaxis(b, axis, 0)
        a2, b2 = ffd.enforce_continuity(a, b, axis, 1, keep="A", lengths=(2.0, 1.0))
        np.testing.assert_array_equal(a2, a)
        B2 = np.moveaxis(b2, axis, 0)
        np.testing.assert_array_equal(B2[0], A[-1])
        # B[1] = B[0] + (lA/lB)(hB/hA)(A[-1] - A[-2]) = A[-1] + (2/3)(1/2)(A[-1] - A[-2])
        np.testing.assert_allclose(B2[1], A[-1] + (1 / 3) * (A[-1] - A[-2]), atol=1e-15)
        np.testing.assert_array_equal(B2[2:], B[2:])
        a3, b3 = ffd.enforce_continuity(a, b, axis, 1, keep="B", lengths=(2.0, 1.0))
        np.testing.assert_array_equal(b3, b)
        A3 = np.moveaxis(a3, axis, 0)
        np.testing.assert_array_equal(A3[-1], B[0])
        np.testing.assert_allclose(A3[-2], B[0] - (3 / 2) * 2 * (B[1] - B[0]), atol=1e-14)
        np.testing.assert_array_equal(A3[:-2], A[:-2])
        a4, b4 = ffd.enforce_continuity(a, b, axis, 0, keep="AVERAGE")
        A4, B4 = np.moveaxis(a4, axis, 0), np.moveaxis(b4, axis, 0)
        np.testing.assert_allclose(A4[-1], 0.5 * (A[-1] + B[0]))
        np.testing.assert_array_equal(A4[-1], B4[0])
        np.testing.assert_array_equal(A4[:-1], A[:-1])
        np.testing.assert_array_equal(B4[1:], B[1:])

    def test_adjacent_rest_lattices_are_c1_in_world(self):
        # two adjacent boxes of different lengths and degrees along x: zero jumps
        o = np.array([0.3, -0.2, 0.1])
        sa, sb = np.array([1.5, 0.0, 0.0]), np.array([0.7, 0.0, 0.0])
        t, u = np.array([0.2, 1.0, 0.0]), np.array([0.1, 0.3, 0.9])
        a = ffd.lattice_points(o, sa, t, u, 3, 2, 2)
        b = ffd.lattice_points(o + sa, sb, t, u, 2, 2, 2)
        pos, der = ffd.continuity_jump(a, b, 0, lengths=(1.5, 0.7))
        self.assertLess(pos, 1e-13)
        self.assertLess(der, 1e-13)
        # C1 after an edit of A near the face, B follows; one-sided world derivatives agree
        rng = np.random.default_rng(6)
        a_edit = a + 0.1 * rng.standard_normal(a.shape)
        a1, b1 = ffd.enforce_continuity(a_edit, b, 0, 1, keep="A", lengths=(1.5, 0.7))
        y = o + 1.5 * np.array([1.0, 0, 0]) + 0.4 * t + 0.6 * u  # a point on the common face
        h = 1e-5
        e = np.array([h, 0.0, 0.0])
        fa = lambda p: ffd.apply(np.array([p]), o, sa, t, u, a1)[0]
        fb = lambda p: ffd.apply(np.array([p]), o + sa, sb, t, u, b1)[0]
        np.testing.assert_allclose(fa(y), fb(y), atol=1e-12)
        left = (fa(y) - fa(y - e)) / h
        right = (fb(y + e) - fb(y)) / h
        np.testing.assert_allclose(left, right, atol=1e-3)

    def test_hand_value_of_jump(self):
        a = np.zeros((2, 2, 2, 3))
        b = np.zeros((3, 2, 2, 3))
        b[..., 2] = 0.5  # B shifted up by 0.5: position jump 0.5, derivatives both zero
        self.assertEqual(ffd.continuity_jump(a, b, 0), (0.5, 0.0))
        b = np.zeros((3, 2, 2, 3))
        b[1:, ..., 0] = 1.0  # B: x = 2 * (1 - (1-w)^2) ... dX/dw at 0 = 2 * 1 = 2
        pos, der = ffd.continuity_jump(a, b, 0, lengths=(1.0, 4.0))
        self.assertEqual(pos, 0.0)
        self.assertAlmostEqual(der, 0.5, places=15)

    def test_bad(self):
        a, b = _block_pair(0, 2, 3, (2, 3), seed=7)  # A (3, 3, 4), B (4, 3, 4)
        with self.assertRaisesRegex(ValueError, r"^enforce_continuity: .*same degrees"):
            ffd.enforce_continuity(a, b, 1, 0)
        with self.assertRaisesRegex(ValueError, r"^continuity_jump: .*same degrees"):
            ffd.continuity_jump(a, b, 2)
        cases = [dict(order=2), dict(order=-1), dict(order=1.0), dict(order=True),
                 dict(keep="C"), dict(keep=None), dict(lengths=(0, 1)), dict(lengths=(1, -1)),
                 dict(lengths=(1, np.nan)), dict(lengths=(1,)), dict(lengths="ab"),
                 dict(axis=3), dict(axis=None)]
        for change in cases:
            kwargs = dict(axis=0, order=1, keep="A", lengths=(1, 1), **{})
            kwargs.update(change)
            with self.subTest(change=change):
                with self.assertRaisesRegex(ValueError, r"^enforce_continuity: "):
                    ffd.enforce_continuity(a, b, **kwargs)
        for samples in (1, 0, 2.5, True):
            with self.assertRaisesRegex(ValueError, r"^continuity_jump: "):
                ffd.continuity_jump(a, b, 0, samples=samples)
        with self.assertRaisesRegex(ValueError, r"^continuity_jump: "):
            ffd.continuity_jump(a, b[:, :, :2], 0)

    def test_not_mutated(self):
        a, b = _block_pair(2, 2, 2, (2, 2), seed=8)
        a0, b0 = a.copy(), b.copy()
        a2, b2 = ffd.enforce_continuity(a, b, 2, 1, keep="AVERAGE")
        np.testing.assert_array_equal(a, a0)
        np.testing.assert_array_equal(b, b0)
        self.assertFalse(np.shares_memory(a2, a) or np.shares_memory(b2, b))


# ------------------------------------------------------------------------------- hierarchy

PARENT = (np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0]), np.array([1.0, 3.0, 0.0]),
          np.array([0.0, 0.5, 2.0]))
CHILD = (np.array([1.5, 1.0, 0.5]), np.array([1.0, 0.2, 0.0]), np.array([0.0, 1.0, 0.1]),
         np.array([0.1, 0.0, 0.8]))


def _child_cp(degrees=(3, 3, 3), seed=30, frozen=True):
    rest = ffd.lattice_points(*CHILD, *degrees)
    cp = rest + 0.15 * np.random.default_rng(seed).standard_normal(rest.shape)
    return ffd.freeze_boundary(cp, rest) if frozen else cp


class TestHierarchy(unittest.TestCase):
    def setUp(self):
        self.parent_cp = _random_cp((2, 2, 2), seed=31, box=PARENT, amount=0.4)
        self.child_cp = _child_cp()
        rng = np.random.default_rng(32)
        self.points = PARENT[0] + rng.random((300, 3)) @ np.stack(PARENT[1:])
        self.root = ffd.HierarchicalFFD(*PARENT, (2, 2, 2), control_points=self.parent_cp)
        self.child = self.root.add_child(*CHILD, (3, 3, 3), control_points=self.child_cp)

    def _compose(self, v, parent_cp=None, child_cp=None):
        parent_cp = self.parent_cp if parent_cp is None else parent_cp
        child_cp = self.child_cp if child_cp is None else child_cp
        return ffd.apply(ffd.apply(v, *CHILD, child_cp), *PARENT, parent_cp)

    def test_exact_composition(self):
        expected = self._compose(self.points)
        np.testing.assert_array_equal(self.root.deform(self.points), expected)
        np.testing.assert_array_equal(
            ffd.deform_hierarchy(self.points, [self.child, self.root]), expected)
        np.testing.assert_array_equal(
            ffd.deform_hierarchy(self.points, [(*CHILD, self.child_cp),
                                               (*PARENT, self.parent_cp, "KEEP", 0.0)]),
            expected)
        child_binding = ffd.FFD(self.points, *CHILD, (3, 3, 3), dtype=np.float64)
        parent_binding = ffd.FFD(self.points[:1], *PARENT, (2, 2, 2))
        np.testing.assert_array_equal(
            ffd.deform_hierarchy(self.points, [(child_binding, self.child_cp),
                                               (parent_binding, self.parent_cp)]), expected)
        cached = ffd.deform_hierarchy(None, [(child_binding, self.child_cp),
                                             (parent_binding, self.parent_cp)])
        np.testing.assert_allclose(cached, expected, atol=1e-12)
        # the child really does something, and so does the parent
        self.assertGreater(np.abs(self.child.local_deform(self.points) - self.points).max(), 1e-3)
        self.assertGreater(np.abs(expected - self.child.local_deform(self.points)).max(), 1e-2)

    def test_displayed_control_points(self):
        shown = self.child.displayed_control_points()
        expected = ffd.apply(self.child_cp.reshape(-1, 3), *PARENT, self.parent_cp)
        np.testing.assert_array_equal(shown, expected.reshape(shown.shape))
        np.testing.assert_array_equal(self.root.displayed_control_points(), self.parent_cp)

    def test_child_edit_survives_parent_change(self):
        new_parent = _random_cp((2, 2, 2), seed=33, box=PARENT, amount=0.6)
        self.root.control_points = new_parent
        np.testing.assert_array_equal(self.child.control_points, self.child_cp)
        np.testing.assert_array_equal(self.root.deform(self.points),
                                      self._compose(self.points, parent_cp=new_parent))
        shown = self.child.displayed_control_points()
        expected = ffd.apply(self.child_cp.reshape(-1, 3), *PARENT, new_parent)
        np.testing.assert_array_equal(shown, expected.reshape(shown.shape))
        # the child's displacement, seen in the parent's undeformed frame, is unchanged
        child_only = self.child.local_deform(self.points)
        np.testing.assert_array_equal(child_only, ffd.apply(self.points, *CHILD, self.child_cp))

    def _crack(self, root, axis, side):
        rng = np.random.default_rng(34)
        base = rng.uniform(0.1, 0.9, size=(30, 3))
        jumps = []
        for eps in (1e-3, 1e-5, 1e-7):
            inner, outer = base.copy(), base.copy()
            inner[:, axis] = side + (eps if side == 0 else -eps)
            outer[:, axis] = side + (-eps if side == 0 else eps)
            pts = CHILD[0] + np.vstack([inner, outer]) @ np.stack(CHILD[1:])
            out = root.deform(pts)
            jumps.append(np.linalg.norm(out[:30] - out[30:], axis=1).max())
        return jumps

    def test_no_crack(self):
        for axis in range(3):
            for side in (0.0, 1.0):
                jumps = self._crack(self.root, axis, side)
                with self.subTest(axis=axis, side=side):
                    self.assertLess(jumps[2], 1e-5)
                    self.assertLess(jumps[1], 0.1 * jumps[0])
        # the same child with its outer layer moved cracks: the test can fail
        root = ffd.HierarchicalFFD(*PARENT, (2, 2, 2), control_points=self.parent_cp)
        root.add_child(*CHILD, (3, 3, 3), control_points=_child_cp(frozen=False))
        self.assertGreater(max(self._crack(root, 0, 1.0)[2], self._crack(root, 2, 0.0)[2]), 1e-3)

    def test_depth_three(self):
        gc_box = (np.array([1.8, 1.3, 0.7]), np.array([0.4, 0.0, 0.0]),
                  np.array([0.0, 0.4, 0.0]), np.array([0.0, 0.0, 0.3]))
        rest = ffd.lattice_points(*gc_box, 2, 2, 2)
        gc_cp = rest.copy()
        gc_cp[1, 1, 1] += [0.05, -0.02, 0.04]
        gc = self.child.add_child(*gc_box, (2, 2, 2), control_points=gc_cp)
        self.assertIs(gc.parent, self.child)
        self.assertEqual(self.child.children, (gc,))
        expected = ffd.apply(ffd.apply(ffd.apply(self.points, *gc_box, gc_cp), *CHILD,
                                       self.child_cp), *PARENT, self.parent_cp)
        np.testing.assert_array_equal(self.root.deform(self.points), expected)
        np.testing.assert_array_equal(
            ffd.deform_hierarchy(self.points, [gc, self.child, self.root]), expected)
        shown = gc.displayed_control_points().reshape(-1, 3)
        ref = ffd.apply(ffd.apply(gc_cp.reshape(-1, 3), *CHILD, self.child_cp), *PARENT,
                        self.parent_cp)
        np.testing.assert_array_equal(shown, ref)

    def test_freeze_boundary(self):
        rest = ffd.lattice_points(*CHILD, 3, 2, 4)
        cp = rest + np.random.default_rng(35).standard_normal(rest.shape)
        before = cp.copy()
        out = ffd.freeze_boundary(cp, rest)
        np.testing.assert_array_equal(cp, before)
        inner = np.zeros(rest.shape[:3], dtype=bool)
        inner[1:-1, 1:-1, 1:-1] = True
        np.testing.assert_array_equal(out[inner], cp[inner])
        np.testing.assert_array_equal(out[~inner], rest[~inner])
        with self.assertRaisesRegex(ValueError, r"^freeze_boundary: "):
            ffd.freeze_boundary(cp, rest[:3])

    def test_bad(self):
        with self.assertRaisesRegex(ValueError, r"^deform_hierarchy: "):
            ffd.deform_hierarchy(self.points, [])
        with self.assertRaisesRegex(ValueError, r"^deform_hierarchy: "):
            ffd.deform_hierarchy(self.points, [42])
        with self.assertRaisesRegex(ValueError, r"^deform_hierarchy: "):
            ffd.deform_hierarchy(self.points, [(*CHILD,)])
        with self.assertRaisesRegex(ValueError, r"^deform_hierarchy: "):
            ffd.deform_hierarchy(None, [self.child])
        with self.assertRaisesRegex(ValueError, r"^deform_hierarchy: "):
            ffd.deform_hierarchy(self.points, [(*CHILD, np.zeros((2, 2, 3)))])
        with self.assertRaisesRegex(ValueError, r"^deform_hierarchy: "):
            ffd.deform_hierarchy(self.points, "levels")
        with self.assertRaisesRegex(ValueError, r"^HierarchicalFFD.control_points: "):
            self.child.control_points = np.zeros((3, 3, 3, 3))
        with self.assertRaisesRegex(ValueError, r"^HierarchicalFFD.add_child: "):
            self.root.add_child(*CHILD, (0, 2, 2))
        with self.assertRaisesRegex(ValueError, r"^HierarchicalFFD: "):
            ffd.HierarchicalFFD(*PARENT, (2, 2, 2), outside="X")
        with self.assertRaisesRegex(ValueError, r"^HierarchicalFFD.deform: "):
            self.root.deform(np.zeros((2, 2)))


# ------------------------------------------------------------------------------------ drag

class TestDrag(unittest.TestCase):
    def setUp(self):
        self.points, _ = _pts_mixed(300, seed=40)
        self.cp = _random_cp((3, 3, 3), seed=41)
        self.binding = ffd.FFD(self.points, *BOX, (3, 3, 3), dtype=np.float64)
        self.idx = np.flatnonzero(self.binding.inside)[:6]
        rng = np.random.default_rng(42)
        self.targets = self.binding.deform(self.cp)[self.idx] + 0.2 * rng.standard_normal((6, 3))

    def test_targets_reached_minimum_norm(self):
        cp0, t0 = self.cp.copy(), self.targets.copy()
        new = ffd.drag_points(self.binding, self.idx, self.targets, self.cp)
        np.testing.assert_array_equal(self.cp, cp0)
        np.testing.assert_array_equal(self.targets, t0)
        out = self.binding.deform(new)
        np.testing.assert_allclose(out[self.idx], self.targets, atol=1e-9)
        # the pinv formula
        w = self.binding.weights_matrix(self.idx)
        x = self.binding.deform(self.cp)[self.idx]
        dp = np.linalg.pinv(w) @ (self.targets - x)
        np.testing.assert_allclose((new - self.cp).reshape(-1, 3), dp, atol=1e-10)
        # any other solution (add a null-space component of W) is larger
        _, _, vt = np.linalg.svd(w)
        null = vt[len(self.idx):]
        rng = np.random.default_rng(43)
        norm = np.linalg.norm(dp)
        for _ in range(5):
            other = dp + null.T @ rng.standard_normal((null.shape[0], 3)) * 0.1
            np.testing.assert_allclose(w @ other, self.targets - x, atol=1e-10)
            self.assertGreater(np.linalg.norm(other), norm)
        # points far from the dragged ones move less than the dragged ones
        self.assertGreater(np.abs(out - self.binding.deform(self.cp)).max(), 0.05)

    def test_float32_binding_and_falloff_point(self):
        # float64 tables: exact; float32 tables (the default, faster): float32 precision.
        for dtype, atol in ((np.float64, 1e-9), (np.float32, 2e-6)):
            binding = ffd.FFD(self.points, *BOX, (3, 3, 3), outside="FALLOFF", falloff=1.0,
                              dtype=dtype)
            w = binding.weights_matrix()
            outside_dep = np.flatnonzero(~binding.inside & (w.sum(axis=1) > 0))
            self.assertGreater(outside_dep.size, 0)
            idx = np.concatenate([self.idx[:3], outside_dep[:2]])
            targets = binding.deform(self.cp)[idx] + 0.1
            new = ffd.drag_points(binding, idx, targets, self.cp)
            np.testing.assert_allclose(binding.deform(new)[idx], targets, atol=atol,
                                       err_msg=str(dtype))

    def test_bad(self):
        outside = np.flatnonzero(~self.binding.inside)[:1]
        cases = [
            ("outside the lattice", (self.binding, outside, np.zeros((1, 3)), self.cp)),
            ("in \\[0, 300\\)", (self.binding, [300], np.zeros((1, 3)), self.cp)),
            ("in \\[0, 300\\)", (self.binding, [-1], np.zeros((1, 3)), self.cp)),
            ("integers", (self.binding, [0.5], np.zeros((1, 3)), self.cp)),
            ("targets", (self.binding, self.idx, np.zeros((5, 3)), self.cp)),
            ("targets", (self.binding, self.idx, np.full((6, 3), np.nan), self.cp)),
            ("control_points", (self.binding, self.idx, self.targets, self.cp[:3])),
            ("FFD binding", ("ffd", self.idx, self.targets, self.cp)),
            ("1-D", (self.binding, [[1, 2]], np.zeros((2, 3)), self.cp)),
        ]
        for message, args in cases:
            with self.subTest(message=message):
                with self.assertRaisesRegex(ValueError, r"^drag_points: .*" + message):
                    ffd.drag_points(*args)

    def test_empty_indices(self):
        new = ffd.drag_points(self.binding, [], np.zeros((0, 3)), self.cp)
        np.testing.assert_array_equal(new, self.cp)
        self.assertFalse(np.shares_memory(new, self.cp))


# -------------------------------------------------------------------------------- resample

class TestResample(unittest.TestCase):
    def _compare(self, old, new, tol):
        stu = np.random.default_rng(50).random((200, 3))
        size = _size(old)
        np.testing.assert_allclose(ffd.deform(stu, new), ffd.deform(stu, old), atol=tol * size)

    def test_degree_elevation_exact(self):
        for old_deg, new_deg in (((2, 3, 1), (4, 5, 3)), ((1, 1, 1), (2, 1, 3)),
                                 ((3, 3, 3), (12, 12, 12)), ((1, 2, 1), (16, 16, 16))):
            with self.subTest(old=old_deg, new=new_deg):
                old = _random_cp(old_deg, seed=sum(old_deg))
                new = ffd.resample(old, new_deg)
                self.assertEqual(new.shape, tuple(d + 1 for d in new_deg) + (3,))
                self._compare(old, new, 1e-9)
        # hand check of linear elevation 1 -> 2 along s: middle point is the average
        old = _random_cp((1, 1, 1), seed=51)
        new = ffd.resample(old, (2, 1, 1))
        np.testing.assert_allclose(new[1], 0.5 * (old[0] + old[1]), atol=1e-12)

    def test_undeformed_lattice_exact(self):
        for old_deg, new_deg in (((4, 2, 3), (2, 5, 1)), ((12, 1, 3), (1, 16, 2))):
            with self.subTest(old=old_deg, new=new_deg):
                rest = ffd.lattice_points(*BOX, *old_deg)
                new = ffd.resample(rest, new_deg)
                np.testing.assert_allclose(new, ffd.lattice_points(*BOX, *new_deg), atol=1e-9)

    def test_reduction_round_trip_and_least_squares(self):
        old = _random_cp((2, 2, 2), seed=52)
        up = ffd.resample(old, (5, 4, 3))
        np.testing.assert_allclose(ffd.resample(up, (2, 2, 2)), old, atol=1e-9)
        # a true reduction only approximates, and is better than a naive subsampling
        fine = _random_cp((4, 4, 4), seed=53, amount=0.5)
        low = ffd.resample(fine, (2, 2, 2))
        naive = fine[::2, ::2, ::2]
        stu = np.random.default_rng(54).random((500, 3))
        err = np.linalg.norm(ffd.deform(stu, low) - ffd.deform(stu, fine), axis=1).mean()
        err_naive = np.linalg.norm(ffd.deform(stu, naive) - ffd.deform(stu, fine), axis=1).mean()
        self.assertGreater(err, 1e-4)
        self.assertLess(err, err_naive)

    def test_reduction_is_least_squares_on_the_documented_grid(self):
        fine = _random_cp((4, 3, 4), seed=55, amount=0.5)
        low = ffd.resample(fine, (2, 2, 1), samples_per_degree=3)
        # q = 3 * max(old, new) + 1 Chebyshev-Lobatto nodes per axis: 13, 10, 13
        axes = [0.5 * (1 - np.cos(np.pi * np.arange(q) / (q - 1))) for q in (13, 10, 13)]
        grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
        target = ffd.deform(grid, fine)

        def sse(cp):
            return float(((ffd.deform(grid, cp) - target) ** 2).sum())

        best = sse(low)
        rng = np.random.default_rng(56)
        for _ in range(10):
            self.assertGreater(sse(low + 1e-3 * rng.standard_normal(low.shape)), best)
        self.assertFalse(np.allclose(ffd.resample(fine, (2, 2, 1), samples_per_degree=1), low))

    def test_bad(self):
        cp = _random_cp((2, 2, 2))
        for args in ((cp, (0, 2, 2)), (cp, (2, 2)), (cp, (2, 2, 17)), (cp[0], (2, 2, 2)),
                     (cp, (2, 2, 2), 0), (cp, (2, 2, 2), 1.5), (cp, "abc")):
            with self.subTest(args=[np.shape(a) for a in args]):
                with self.assertRaisesRegex(ValueError, r"^resample: "):
                    ffd.resample(*args)


# --------------------------------------------------------------------------------- springs

def _step_targets(frames=120, k=2):
    tg = np.zeros((frames, k, 3))
    tg[5:, :, 0] = 1.0
    return tg


class TestSprings(unittest.TestCase):
    def test_constant_target_stays(self):
        tg = np.tile(np.array([[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0]]), (30, 1, 1))
        out = ffd.simulate_springs(tg, 1 / 24)
        self.assertEqual(out.shape, (30, 2, 3))
        np.testing.assert_array_equal(out, tg)

    def test_step_overshoot_and_settle(self):
        tg = _step_targets()
        out = ffd.simulate_springs(tg, 1 / 24, stiffness=50.0, damping=2.0)
        x = out[:, 0, 0]
        # the target ramps from 0 (frame 4) to 1 (frame 5), then stays at 1
        np.testing.assert_array_equal(x[:5], 0.0)
        self.assertLess(x[5], 0.5)  # lag
        self.assertLess(x[6], 1.0)
        self.assertGreater(x.max(), 1.05)  # overshoot (jiggle)
        self.assertLess(abs(x[-1] - 1.0), 1e-2)  # settles
        overshoot = [x.max() - 1.0]
        for damping in (5.0, 10.0, 20.0):
            more = ffd.simulate_springs(tg, 1 / 24, stiffness=50.0, damping=damping)[:, 0, 0]
            overshoot.append(more.max() - 1.0)
        self.assertEqual(overshoot, sorted(overshoot, reverse=True))
        self.assertLess(overshoot[-1], 0.5 * overshoot[0])

    def test_semi_implicit_euler_by_hand(self):
        # k = 50, c = 5, m = 1, dt = 0.1, 2 substeps: h = 0.05; target 0, start at x = 1, v = 0
        #   substep 1: a = -50 * 1 = -50;              v = -2.5;    x = 1 - 0.125 = 0.875
        #   substep 2: a = -50 * 0.875 + 5 * 2.5 = -31.25; v = -4.0625; x = 0.671875
        # (explicit Euler would give x = 1 after substep 1, and 0.875 after substep 2)
        out = ffd.simulate_springs(np.zeros((2, 1, 3)), 0.1, substeps=2,
                                   initial=[[1.0, 0.0, 0.0]])
        self.assertAlmostEqual(out[1, 0, 0], 0.671875, places=12)
        np.testing.assert_array_equal(out[:, 0, 1:], 0.0)
        # with a target moving by 1 per frame, frame 0 -> 1, start on it: exactly on target
        tg = np.zeros((2, 1, 3))
        tg[1, 0, 0] = 1.0
        out = ffd.simulate_springs(tg, 0.1, substeps=2)
        self.assertAlmostEqual(out[1, 0, 0], 1.0, places=12)

    def test_moving_target_followed(self):
        frames = np.arange(40, dtype=float)[:, None, None]
        tg = np.zeros((40, 1, 3)) + frames * np.array([0.1, -0.05, 0.02])
        out = ffd.simulate_springs(tg, 1 / 24)
        np.testing.assert_allclose(out, tg, atol=1e-12)

    def test_gravity_and_initial(self):
        tg = np.zeros((400, 1, 3))
        out = ffd.simulate_springs(tg, 1 / 24, mass=2.0, stiffness=40.0, damping=10.0,
                                   gravity=(0.0, 0.0, -9.81))
        np.testing.assert_allclose(out[-1, 0], [0.0, 0.0, -2.0 * 9.81 / 40.0], atol=1e-6)
        init = np.array([[0.0, 0.5, 0.0]])
        out = ffd.simulate_springs(tg[:100], 1 / 24, initial=init)
        np.testing.assert_array_equal(out[0], init)
        self.assertGreater(abs(out[1, 0, 1]), 0.0)
        self.assertLess(abs(out[-1, 0, 1]), 0.01)

    def test_deterministic_and_not_mutated(self):
        rng = np.random.default_rng(60)
        tg = np.cumsum(rng.standard_normal((50, 8, 3)) * 0.1, axis=0)
        before = tg.copy()
        a = ffd.simulate_springs(tg, 1 / 30, substeps=3, damping=1.0)
        b = ffd.simulate_springs(tg.copy(), 1 / 30, substeps=3, damping=1.0)
        np.testing.assert_array_equal(tg, before)
        self.assertEqual(a.tobytes(), b.tobytes())
        self.assertFalse(np.shares_memory(a, tg))
        self.assertGreater(np.abs(a - tg).max(), 1e-3)  # it does lag behind the targets

    def test_bad(self):
        tg = _step_targets(10)
        cases = [dict(mass=0.0), dict(mass=-1.0), dict(stiffness=-1.0), dict(damping=-0.1),
                 dict(dt=0.0), dict(dt=-1.0), dict(dt=np.nan), dict(substeps=0),
                 dict(substeps=1.5), dict(gravity=(0, 0)), dict(gravity=(0, np.inf, 0)),
                 dict(initial=np.zeros((3, 3))), dict(initial=np.full((2, 3), np.nan)),
                 dict(targets=np.zeros((10, 2, 2))), dict(targets=np.zeros((10, 3))),
                 dict(targets=np.zeros((0, 2, 3))), dict(targets=np.full((4, 1, 3), np.nan)),
                 dict(stiffness=1e6, substeps=1), dict(damping=1e4, substeps=1),
                 dict(mass=True)]
        for change in cases:
            kwargs = dict(targets=tg, dt=1 / 24)
            kwargs.update(change)
            with self.subTest(change={k: np.shape(v) for k, v in change.items()}):
                with self.assertRaisesRegex(ValueError, r"^simulate_springs: "):
                    ffd.simulate_springs(**kwargs)


# --------------------------------------------------------------------------------- package

class TestDocs(unittest.TestCase):
    def test_public_docstrings_cite_spec(self):
        for name in ffd.__all__:
            obj = getattr(ffd, name)
            if not (callable(obj)):
                continue
            with self.subTest(name=name):
                self.assertRegex(inspect.getdoc(obj) or "", r"techniques §5")
        for cls in (ffd.FFD, ffd.HierarchicalFFD):
            for name, member in vars(cls).items():
                if name.startswith("_"):
                    continue
                with self.subTest(cls=cls.__name__, member=name):
                    self.assertRegex(inspect.getdoc(member) or "", r"techniques §5")

    def test_all_names_exist(self):
        for name in ("local_coords", "lattice_points", "MAX_DEGREE", "bernstein", "deform",
                     "FFD", "derivative", "enforce_continuity", "continuity_jump",
                     "deform_hierarchy", "HierarchicalFFD", "freeze_boundary", "drag_points",
                     "resample", "simulate_springs"):
            with self.subTest(name=name):
                self.assertIn(name, ffd.__all__)
                self.assertTrue(hasattr(ffd, name))


if __name__ == "__main__":
    unittest.main()
