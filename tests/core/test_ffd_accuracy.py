# SPDX-License-Identifier: GPL-3.0-or-later
"""FFD accuracy: an undeformed lattice leaves points where they are, anywhere and at any
degree, and the float32 path's rounding (techniques §5; issue 14 item 4)."""

import unittest

import numpy as np

from morph_addon import ffd

rng = np.random.default_rng(1405)


def _box(offset, size=2.0):
    """A sheared box of edge ~``size`` whose centre is ``offset`` units from the origin."""
    s = np.array([size, 0.0, 0.0])
    t = np.array([0.1 * size, size, 0.0])
    u = np.array([0.0, -0.05 * size, size])
    origin = np.full(3, offset / np.sqrt(3.0)) - 0.5 * (s + t + u)
    return origin, s, t, u


def _points(box, n, dtype, seed=0):
    r = np.random.default_rng(seed)
    origin, s, t, u = box
    # inside, on the faces and a few outside
    stu = r.uniform(-0.05, 1.05, (n, 3))
    stu[: n // 10, 0] = 1.0
    stu[n // 10: n // 5, 2] = 0.0
    return (origin + stu @ np.stack((s, t, u))).astype(dtype)


def _ulps(out, pts):
    """Largest error in units in the last place of the points' dtype, at the magnitude of
    the data (the spacing of the dtype at the largest coordinate)."""
    unit = np.spacing(np.abs(pts).max().astype(pts.dtype)).astype(np.float64)
    return float(np.abs(out - pts.astype(np.float64)).max() / unit)


def _blender_like_control(box, r):
    """Control points as a Blender lattice stores an undeformed grid: float32 lattice-space
    coordinates ``-0.5 + i/(r-1)`` mapped to the world by the lattice object's matrix (box
    origin at the lattice's corner, edges its columns)."""
    origin, s, t, u = box
    lin = np.stack((s, t, u), axis=1)
    centre = origin + 0.5 * (s + t + u)
    axis = (-0.5 + np.arange(r) / (r - 1)).astype(np.float32).astype(np.float64)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    return grid @ lin.T + centre


class TestExactAtRest(unittest.TestCase):
    def test_rest_lattice_is_identity_every_degree_and_distance(self):
        # deform = p + sum B (P - P_rest): with P = P_rest every point comes back bitwise
        for offset in (0.0, 1000.0, 1e5):
            for pdtype in (np.float32, np.float64):
                box = _box(offset)
                pts = _points(box, 3000, pdtype, seed=int(offset) % 97)
                for deg in range(1, ffd.MAX_DEGREE + 1):
                    for tdtype in (np.float32, np.float64):
                        with self.subTest(offset=offset, points=pdtype.__name__, degree=deg,
                                          tables=tdtype.__name__):
                            degrees = (deg, max(1, deg - 1), min(16, deg + 1))
                            b = ffd.FFD(pts, *box, degrees, dtype=tdtype)
                            rest = ffd.lattice_points(*box, *degrees)
                            out = b.deform(rest)
                            self.assertLessEqual(_ulps(out, pts), 2.0)
                            self.assertEqual(_ulps(out, pts), 0.0)
                            self.assertTrue(b.inside.any() and not b.inside.all())

    def test_rest_lattice_with_falloff_and_apply(self):
        for offset in (1000.0, 1e5):
            box = _box(offset)
            pts = _points(box, 2000, np.float32, seed=3)
            for deg in (1, 5, 12, 16):
                with self.subTest(offset=offset, degree=deg):
                    rest = ffd.lattice_points(*box, deg, deg, deg)
                    b = ffd.FFD(pts, *box, (deg,) * 3, outside="FALLOFF", falloff=0.5)
                    self.assertEqual(_ulps(b.deform(rest), pts), 0.0)
                    self.assertEqual(_ulps(ffd.apply(pts, *box, rest), pts), 0.0)

    def test_blender_rounded_rest_grid_within_two_ulps(self):
        # A lattice's undeformed grid as Blender stores it (float32 lattice coordinates)
        # differs from the exact rest by rounding: still within 2 float32 ulps of the data.
        worst = {}
        for offset in (0.0, 1000.0, 1e5):
            box = _box(offset)
            pts = _points(box, 3000, np.float32, seed=5)
            for deg in range(1, ffd.MAX_DEGREE + 1):
                control = _blender_like_control(box, deg + 1)
                for tdtype in (np.float32, np.float64):
                    b = ffd.FFD(pts, *box, (deg,) * 3, dtype=tdtype)
                    ulps = _ulps(b.deform(control).astype(np.float32), pts)
                    worst[offset] = max(worst.get(offset, 0.0), ulps)
                    with self.subTest(offset=offset, degree=deg, tables=tdtype.__name__):
                        self.assertLessEqual(ulps, 2.0)
        print(f"\n[ffd accuracy] rest grid rounded like Blender's, worst float32 ulps: "
              + ", ".join(f"{k:g} units: {v:.2f}" for k, v in worst.items()))

    def test_deformed_lattice_far_from_origin_matches_near(self):
        # The displacement form is translation invariant: the same edit on the same shape
        # 1e5 units away moves the points by the same amounts (to float64 rounding there).
        deg = 6
        cp_disp = rng.normal(0.0, 0.2, (deg + 1,) * 3 + (3,))
        moved = []
        for offset in (0.0, 1e5):
            box = _box(offset)
            pts = _points(box, 500, np.float64, seed=9)
            b = ffd.FFD(pts, *box, (deg,) * 3, dtype=np.float64)
            moved.append(b.deform(b.rest_control_points + cp_disp) - pts)
        np.testing.assert_allclose(moved[1], moved[0], atol=1e-10)


class TestFloat32Accuracy(unittest.TestCase):
    def _errors(self, deg, offset, seed):
        box = _box(offset)
        pts = _points(box, 20000, np.float32, seed=seed)
        b32 = ffd.FFD(pts, *box, (deg,) * 3)
        b64 = ffd.FFD(pts, *box, (deg,) * 3, dtype=np.float64)
        r = np.random.default_rng(seed)
        disp = r.normal(0.0, 0.2, (deg + 1,) * 3 + (3,))       # a tenth of the box
        cp = b64.rest_control_points + disp
        x32, x64 = b32.deform(cp), b64.deform(cp)
        err = np.abs(x32 - x64).max()
        return err / np.abs(disp).max(), err / np.abs(x64).max()

    def test_degree_12_relative_error(self):
        for offset in (0.0, 1000.0):
            rel_disp, rel_coord = self._errors(12, offset, seed=12)
            with self.subTest(offset=offset):
                self.assertLess(rel_disp, 2e-7)       # documented bound, of the displacement
                self.assertLess(rel_coord, 1e-7)      # documented 1e-7 relative accuracy
                self.assertGreater(rel_disp, 0.0)     # float32 tables do round
        print(f"\n[ffd accuracy] degree 12 float32: {rel_disp:.2e} of the displacement, "
              f"{rel_coord:.2e} of the coordinates")

    def test_every_degree_bound(self):
        for deg in (1, 3, 8, 16):
            with self.subTest(degree=deg):
                rel_disp, _ = self._errors(deg, 0.0, seed=deg)
                self.assertLess(rel_disp, 2e-7)


if __name__ == "__main__":
    unittest.main()
