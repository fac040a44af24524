# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.morphing.axial, morphing by axial slices (techniques §6)."""

import math
import time
import unittest

import numpy as np

from morph_addon import morphing as M

from . import coarse_meshes as C
from . import test_morph_meshes as meshes


def _rotate(v, angle=0.5, axis=0):
    c, s = math.cos(angle), math.sin(angle)
    r = np.eye(3)
    i, j = [k for k in range(3) if k != axis]
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return v @ r.T


CYL = meshes.cylinder(0.5, 2.0, 48, 8)
VASE = meshes.vase()
VASE_MOVED = (_rotate(VASE[0], 0.4, 0) + [1.0, -2.0, 0.5], VASE[1])
CONE = meshes.cone()


class TestPrincipalAxis(unittest.TestCase):
    def test_axis_of_cylinder(self):
        o, d = M.principal_axis(CYL[0])
        np.testing.assert_allclose(o, 0.0, atol=1e-12)
        np.testing.assert_allclose(d, [0.0, 0.0, 1.0], atol=1e-12)
        v = _rotate(CYL[0], 0.3, 1) + 5.0
        o, d = M.principal_axis(v)
        np.testing.assert_allclose(o, 5.0, atol=1e-12)
        np.testing.assert_allclose(d, _rotate(np.array([[0.0, 0, 1]]), 0.3, 1)[0], atol=1e-12)
        self.assertGreater(d[np.argmax(np.abs(d))], 0)
        with self.assertRaisesRegex(ValueError, r"^principal_axis: all vertices coincide"):
            M.principal_axis(np.ones((4, 3)))


class TestAxialMorph(unittest.TestCase):
    def test_endpoint_fidelity(self):
        start = time.perf_counter()
        results = {}
        for name, (a, b) in {"cylinder-vase": (CYL, VASE_MOVED),
                             "vase-cone": (VASE, CONE)}.items():
            pa, pb, faces = M.axial_targets(*a, *b)     # = axial_morph at t = 0 and t = 1
            for t, src, v in ((0.0, a, pa), (1.0, b, pb)):
                rel = M.surface_distance(v, faces, *src, samples=1500) / meshes.diagonal(src[0])
                results[(name, t)] = rel
                with self.subTest(pair=name, t=t):
                    self.assertLess(rel, 0.01)
        print("\n[axial fidelity, relative to the bbox diagonal] "
              + ", ".join(f"{k[0]} t={k[1]:g}: {r:.5f}" for k, r in results.items())
              + f" ({time.perf_counter() - start:.2f} s)")

    def test_intermediate(self):
        pa, pb, faces = M.axial_targets(*CYL, *VASE_MOVED, slices=20, rays=30)
        self.assertEqual(pa.shape, (20 * 30 + 2, 3))
        self.assertEqual(faces.shape, (2 * 30 * 19 + 2 * 30, 3))
        self.assertEqual(M.genus(pa, faces), 0)
        for t in (0.0, 0.25, 0.5, 0.75, 1.0):
            v, f = M.axial_morph(*CYL, *VASE_MOVED, t, slices=20, rays=30)
            np.testing.assert_allclose(v, (1 - t) * pa + t * pb, atol=1e-12)
            area = meshes.triangle_areas(v, f)
            self.assertGreater(area.min(), 1e-9 * meshes.diagonal(v) ** 2)
            self.assertGreater(meshes.signed_volume(v, f), 0.0)
        # Rays at constant angle steps from the reference: ring 0 of the cylinder starts on +x.
        v, _ = M.axial_morph(*CYL, *CONE, 0.0, rays=4)
        np.testing.assert_allclose(v[:4, :2], [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]],
                                   atol=1e-9)
        v, _ = M.axial_morph(*CYL, *CONE, 0.0, rays=4, reference=[0.0, 1.0, 0.3])
        np.testing.assert_allclose(v[0, :2], [0.0, 0.5], atol=1e-9)

    def test_given_axis(self):
        # The cylinder lying along x, with its axis given.
        v = CYL[0][:, [2, 1, 0]] * [1, 1, -1]
        f = CYL[1]
        out, _ = M.axial_morph(v, f, *CYL, 0.0, slices=8, rays=16,
                               axis_a=([0, 0, 0], [2.0, 0, 0]))
        self.assertAlmostEqual(out[:, 0].max(), 1.0, delta=1e-9)
        np.testing.assert_allclose(np.hypot(out[:-2, 1], out[:-2, 2]), 0.5, atol=0.005)

    def test_refusals(self):
        u = meshes.u_shape()
        with self.assertRaisesRegex(ValueError, r"^axial_morph: mesh A: slice [0-9]+ of 32 "
                                                r"\([0-9.]+% along the axis\) cannot be seen "
                                                r"whole from any point of its plane"):
            M.axial_morph(*u, *CYL, 0.5)
        # A torus sliced across its hole: slice 1 is a single loop, the middle ones are two.
        with self.assertRaisesRegex(ValueError, r"^axial_morph: mesh B: slice [2-9][0-9]* of "
                                                r"32 .* cannot be seen whole from any point "
                                                r"of its plane: (the plane cuts the object "
                                                r"in 2 separate outlines|its outline is not "
                                                r"star-shaped)"):
            M.axial_morph(*CYL, *meshes.torus(), 0.5, axis_b=([0, 0, 0], [1, 0, 0]))
        with self.assertRaisesRegex(ValueError, r"^axial_morph: mesh A is open: 3 boundary"):
            M.axial_morph(*meshes.open_sphere(), *CYL, 0.5)
        cases = [({"slices": 1}, r"slices must be in 2\.\.4096"),
                 ({"rays": 2}, r"rays must be in 3\.\.4096"),
                 ({"margin": 0.5}, r"margin must be in \(0, 0\.5\)"),
                 ({"axis_a": [0, 0, 1]}, r"axis_a must be a pair \(origin, direction\)"),
                 ({"axis_b": [[0, 0, 0], [0, 0, 0]]}, r"axis_b direction must be a non-zero"),
                 ({"reference": [0, 0, 2]}, r"reference is parallel to the axis of mesh A"),
                 ({"reference": [0, 0, 0]}, r"reference must be a non-zero vector"),
                 ({"t": -1}, r"t must be in \[0, 1\]")]
        for kwargs, pattern in cases:
            with self.subTest(kwargs=kwargs):
                args = {"t": 0.5, **kwargs}
                with self.assertRaisesRegex(ValueError, r"^axial_morph: " + pattern):
                    M.axial_morph(*CYL, *CONE, **args)

    def test_dtypes_not_mutated(self):
        v, f = CYL
        before = v.copy()
        out, faces = M.axial_morph(v.astype(np.float32), f.astype(np.uint32), *CONE, 0.5,
                                   slices=6, rays=8)
        self.assertEqual(out.dtype, np.float64)
        self.assertEqual(faces.dtype, np.int64)
        np.testing.assert_array_equal(v, before)


POINTED = {"spindle": C.spindle(), "banana": C.banana(), "leg": C.leg()}


class TestPointedEnds(unittest.TestCase):
    """Elongated parts with pointed ends: each slice is seen from a centre of its own (the
    axis becomes a curve through the slice centres), so the tiny end slices that the
    straight principal axis misses are sampled too."""

    def test_elongated_pointed_parts_morph(self):
        report = []
        for na, nb in (("spindle", "banana"), ("banana", "leg"), ("leg", "spindle")):
            a, b = POINTED[na], POINTED[nb]
            pa, pb, faces = M.axial_targets(*a, *b, slices=64)
            self.assertEqual(M.genus(pa, faces), 0)
            for label, points, mesh in ((na, pa, a), (nb, pb, b)):
                rel = C.hausdorff(points, faces, *mesh, samples=8000) / C.diagonal(mesh[0])
                report.append(f"{na}-{nb} {label}: {100 * rel:.3f}%")
                with self.subTest(pair=(na, nb), mesh=label):
                    self.assertLess(rel, 0.01)
            for t in (0.25, 0.5, 0.75):
                v, f = M.axial_morph(*a, *b, t, slices=64)
                self.assertGreater(meshes.signed_volume(v, f), 0.0)
        print("\n[axial, pointed ends, two-sided Hausdorff / diagonal] " + ", ".join(report))

    def test_slice_centres_follow_the_bend(self):
        v, f = POINTED["banana"]
        o, d = M.principal_axis(v)
        pa, _, _ = M.axial_targets(v, f, *CYL, slices=16, rays=24)
        rings = pa[:-2].reshape(16, 24, 3)
        off = rings.mean(axis=1) - o
        off -= (off @ d)[:, None] * d                      # distance from the straight axis
        dist = np.linalg.norm(off, axis=1)
        self.assertGreater(dist[[0, -1]].min(), 0.2)       # the ends are off the axis ...
        # ... and the end points are the tips
        np.testing.assert_allclose(np.sort(pa[-2:, 0]), [-2.0, 2.0], atol=0.02)
        np.testing.assert_allclose(pa[-2:, 2], 0.0, atol=0.02)

    def test_refusal_names_the_slice(self):
        torus = meshes.torus()
        with self.assertRaises(ValueError) as caught:
            M.axial_morph(*POINTED["banana"], *torus, 0.5, axis_b=([0, 0, 0], [1, 0, 0]))
        message = str(caught.exception)
        self.assertRegex(message, r"^axial_morph: mesh B: slice ([0-9]+) of 32 \(([0-9.]+)% "
                                  r"along the axis\) cannot be seen whole from any point of "
                                  r"its plane: (the plane cuts the object in 2 separate "
                                  r"outlines|its outline is not star-shaped)")
        for internal in ("_slice", "_rings", "chebyshev", "kernel", "axis parameter"):
            self.assertNotIn(internal, message)
        number, where = [float(x) for x in
                         __import__("re").search(r"slice ([0-9]+) of 32 \(([0-9.]+)%",
                                                 message).groups()]
        self.assertGreater(number, 1)                      # the first slice is an oval
        self.assertAlmostEqual(where, 100 * (1e-3 + (1 - 2e-3) * (number - 1) / 31), delta=0.1)

    def test_float32_not_mutated(self):
        v, f = POINTED["leg"]
        keep = v.copy(), f.copy()
        out, faces = M.axial_morph(v.astype(np.float32), f.astype(np.int32),
                                   *POINTED["spindle"], 0.5, slices=12, rays=16)
        self.assertEqual(out.dtype, np.float64)
        self.assertTrue(np.isfinite(out).all())
        np.testing.assert_array_equal(v, keep[0])
        np.testing.assert_array_equal(f, keep[1])


if __name__ == "__main__":
    unittest.main()
