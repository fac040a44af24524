# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.morph.axial, morphing by axial slices (SPEC.md section 6)."""

import math
import time
import unittest

import numpy as np

from morph_addon import morph as M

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
                                                r"32 .* the plane cuts the object in 2 "
                                                r"separate outlines"):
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


if __name__ == "__main__":
    unittest.main()
