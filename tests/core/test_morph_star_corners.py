# SPDX-License-Identifier: GPL-3.0-or-later
"""Star-shaped sampling keeps the corners and creases of coarse, sharp meshes (techniques
§6): the two-sided Hausdorff distance between each endpoint and its object stays
below 1% of the object's bounding-box diagonal, and the common mesh is a valid closed
triangle mesh."""

import math
import unittest

import numpy as np

from morph_addon import morphing as M
from morph_addon.morphing import star

from . import coarse_meshes as C
from . import test_morph_meshes as meshes

SHARP = {
    "cube": C.cube(),
    "bipyramid 13": C.star_bipyramid(5.5, height=2.0, depth=3.0, twist=0.3),
    "bipyramid 14": C.star_bipyramid(6, height=2.5),
    "bipyramid 15": C.star_bipyramid(6.5, outer=1.2, inner=0.3, height=3.0),
    "spiky 0": C.spiky(0),
    "spiky 1": C.spiky(1, centre=(0.3, -0.2, 0.1)),
    "spiky 2": C.spiky(2, spike=(1.5, 2.5)),
}
PAIRS = [("cube", "bipyramid 14"), ("bipyramid 13", "bipyramid 15"), ("bipyramid 15", "spiky 0"),
         ("spiky 0", "spiky 1"), ("spiky 2", "cube"), ("bipyramid 14", "spiky 2")]


def relative_hausdorff(points, tris, mesh, samples=8000):
    return C.hausdorff(points, tris, *mesh, samples=samples) / C.diagonal(mesh[0])


class TestCoarseMeshes(unittest.TestCase):
    def test_generators(self):
        for name, (v, f) in SHARP.items():
            with self.subTest(mesh=name):
                self.assertEqual(M.genus(v, f), 0)
                self.assertGreater(meshes.signed_volume(v, f), 0)
                self.assertTrue(M.is_star_shaped(v, f, M.kernel_point(v, f))[0])
        counts = sorted(len(v) for name, (v, f) in SHARP.items() if name != "cube")
        self.assertEqual((counts[0], counts[-1]), (13, 15))

    def test_hausdorff_helper(self):
        a = C.cube(2.0)
        b = C.cube(2.2)
        self.assertAlmostEqual(C.hausdorff(*a, *b, samples=2000), math.sqrt(3) * 0.1, delta=1e-9)
        self.assertLess(C.hausdorff(*a, *a, samples=500), 1e-12)


class TestCornerSampling(unittest.TestCase):
    def test_hausdorff_below_one_percent(self):
        report = []
        for na, nb in PAIRS:
            a, b = SHARP[na], SHARP[nb]
            pa, pb, tris = M.star_targets(*a, *b)
            for label, points, mesh in ((na, pa, a), (nb, pb, b)):
                rel = relative_hausdorff(points, tris, mesh)
                report.append(f"{label}: {100 * rel:.3f}%")
                with self.subTest(pair=(na, nb), mesh=label):
                    self.assertLess(rel, 0.01)
        print("\n[star corner sampling, two-sided Hausdorff / diagonal] " + ", ".join(report))

    def test_uniform_grid_cuts_the_tips(self):
        # The measure can fail: the icosahedron rays alone (level 4, 2562 rays) miss the
        # tips by more than 1% of the diagonal.
        a, b = SHARP["spiky 0"], SHARP["bipyramid 15"]
        pa, pb, tris = M.star_targets(*a, *b, subdivisions=4)
        self.assertGreater(relative_hausdorff(pa, tris, a), 0.01)
        self.assertGreater(relative_hausdorff(pb, tris, b), 0.01)

    def test_common_mesh_is_closed_and_outward(self):
        for na, nb in PAIRS[:3]:
            a, b = SHARP[na], SHARP[nb]
            pa, pb, tris = M.star_targets(*a, *b)
            with self.subTest(pair=(na, nb)):
                self.assertEqual(tris.dtype, np.int64)
                self.assertEqual(M.boundary_edge_count(tris), 0)
                self.assertEqual(M.nonmanifold_edge_count(tris), 0)
                self.assertEqual(M.genus(pa, tris), 0)
                self.assertEqual(np.unique(tris).size, len(pa))      # every ray used
                for points, mesh in ((pa, a), (pb, b)):
                    c = M.kernel_point(*mesh)
                    x = points[tris] - c
                    det = np.einsum("ij,ij->i", x[:, 0], np.cross(x[:, 1], x[:, 2]))
                    self.assertTrue((det > 0).all())          # turning outward about c
                # every corner of both objects is a sample
                for points, (v, _) in ((pa, a), (pb, b)):
                    gap = np.linalg.norm(v[:, None, :] - points[None], axis=2).min(axis=1)
                    self.assertLess(gap.max(), 1e-9 * C.diagonal(v))

    def test_resolution_follows_the_inputs(self):
        fine = meshes.uv_sphere(50, 100)                         # 4902 vertices
        pa, pb, tris = M.star_targets(*fine, *SHARP["cube"])
        self.assertGreaterEqual(len(pa), len(fine[0]))
        small, _, _ = M.star_targets(*SHARP["cube"], *SHARP["spiky 0"])
        self.assertLess(len(small), len(pa))
        self.assertGreaterEqual(len(small), 2562)

    def test_float32_and_inputs_not_mutated(self):
        a, b = SHARP["bipyramid 14"], SHARP["spiky 1"]
        va, fa = a[0].astype(np.float32), a[1].astype(np.int32)
        keep = (va.copy(), fa.copy(), b[0].copy(), b[1].copy())
        v, f = M.star_morph(va, fa, *b, 0.25)
        self.assertEqual(v.dtype, np.float64)
        self.assertEqual(f.dtype, np.int64)
        for before, after in zip(keep, (va, fa, *b)):
            np.testing.assert_array_equal(before, after)
        pa, pb, tris = M.star_targets(*a, *b)
        np.testing.assert_allclose(v, 0.75 * pa + 0.25 * pb, atol=1e-5)

    def test_spherical_delaunay_of_random_directions(self):
        # The hull triangulation of arbitrary direction sets: closed, outward, convex (no
        # direction above any triangle's plane).
        rng = np.random.default_rng(5)
        q = rng.normal(size=(1500, 3))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        ico = star._ICO_V / np.linalg.norm(star._ICO_V, axis=1, keepdims=True)
        p = np.concatenate((ico, q))
        tris = star._hull(p, star._ICO_F)
        self.assertEqual(len(tris), 2 * len(p) - 4)
        self.assertEqual(M.genus(p, tris), 0)
        a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
        n = np.cross(b - a, c - a)
        self.assertTrue((np.einsum("ij,ij->i", n, a) > 0).all())
        height = (p @ n.T) - np.einsum("ij,ij->i", n, a)[None, :]
        self.assertLess(height.max(), 1e-12)

    def test_shared_directions_of_a_sequence(self):
        # One sampling for a sequence: the directions of all meshes, given to each pair.
        seq = [SHARP["cube"], SHARP["spiky 0"], SHARP["bipyramid 14"]]
        dirs, tris = star.star_directions(seq)
        self.assertEqual(M.genus(dirs, tris), 0)
        first = None
        for other in seq[1:]:
            pa, pb, t2 = M.star_targets(*seq[0], *other, directions=(dirs, tris))
            np.testing.assert_array_equal(t2, tris)
            if first is None:
                first = pa
            np.testing.assert_array_equal(pa, first)        # the same model of the first
            for points, mesh in ((pa, seq[0]), (pb, other)):
                self.assertLess(relative_hausdorff(points, tris, mesh), 0.01)
        with self.assertRaisesRegex(ValueError, r"^star_targets: give either subdivisions or "
                                                r"directions"):
            M.star_targets(*seq[0], *seq[1], subdivisions=2, directions=(dirs, tris))
        with self.assertRaisesRegex(ValueError, r"^star_targets: direction triangles must "
                                                r"turn outward"):
            M.star_targets(*seq[0], *seq[1], directions=(dirs, tris[:, ::-1]))
        with self.assertRaisesRegex(ValueError, r"^star_directions: meshes must be"):
            star.star_directions([])


if __name__ == "__main__":
    unittest.main()
