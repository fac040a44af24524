# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.morphing.topology and .same (techniques §6)."""

import unittest

import numpy as np

from morph_addon import morphing as M

from . import test_morph_meshes as meshes

TET_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


class TestTopology(unittest.TestCase):
    def test_tetrahedron_hand_values(self):
        np.testing.assert_array_equal(M.edges(TET_F),
                                      [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
        self.assertEqual(M.euler_characteristic(TET_V, TET_F), 4 - 6 + 4)
        self.assertEqual(M.genus(TET_V, TET_F), 0)
        self.assertEqual(M.boundary_edge_count(TET_F), 0)
        self.assertEqual(M.nonmanifold_edge_count(TET_F), 0)
        self.assertIsNone(M.validate_closed_genus0(TET_V, TET_F))

    def test_genus_of_generated_meshes(self):
        for name, mesh in [("sphere", meshes.uv_sphere()), ("cylinder", meshes.cylinder()),
                           ("cone", meshes.cone()), ("u", meshes.u_shape()),
                           ("ico", M.sphere_directions(3))]:
            with self.subTest(mesh=name):
                self.assertEqual(M.genus(*mesh), 0)
                self.assertEqual(M.euler_characteristic(*mesh), 2)
        self.assertEqual(M.genus(*meshes.torus()), 1)
        self.assertEqual(M.euler_characteristic(*meshes.torus()), 0)

    def test_torus_refused_as_genus0(self):
        with self.assertRaisesRegex(ValueError, r"^validate_closed_genus0: genus is 1"):
            M.validate_closed_genus0(*meshes.torus())

    def test_open_refused(self):
        v, f = meshes.open_sphere()
        self.assertEqual(M.boundary_edge_count(f), 3)
        with self.assertRaisesRegex(ValueError, r"^genus: mesh is open: 3 boundary edge"):
            M.genus(v, f)
        with self.assertRaisesRegex(ValueError, r"open"):
            M.validate_closed_genus0(v, f)

    def test_disconnected(self):
        v1, f1 = meshes.uv_sphere(8, 16)
        v = np.concatenate((v1, v1 + 3.0))
        f = np.concatenate((f1, f1 + len(v1)))
        labels = M.connected_components(v, f)
        self.assertEqual(labels.shape, (len(v),))
        np.testing.assert_array_equal(labels, np.repeat([0, 1], len(v1)))
        with self.assertRaisesRegex(ValueError, r"^genus: mesh is disconnected: 2 connected"):
            M.genus(v, f)
        # A loose vertex is a component of its own, and refused by genus.
        vl = np.concatenate((v1, [[5.0, 5, 5]]))
        self.assertEqual(M.connected_components(vl, f1).max(), 1)
        with self.assertRaisesRegex(ValueError, r"^genus: 1 vertex\(es\) are not used"):
            M.genus(vl, f1)

    def test_components_long_chain(self):
        # A strip of 2000 triangles: one component however the labels propagate.
        n = 1000
        top = np.arange(n)
        f = np.concatenate((np.stack((top[:-1], top[1:], top[:-1] + n), 1),
                            np.stack((top[1:], top[1:] + n, top[:-1] + n), 1)))
        v = np.zeros((2 * n, 3))
        v[:, 0] = np.tile(np.arange(n), 2)
        v[n:, 1] = 1.0
        self.assertTrue((M.connected_components(v, f[::-1]) == 0).all())

    def test_nonmanifold(self):
        # Three triangles on one edge.
        v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]])
        f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
        self.assertEqual(M.nonmanifold_edge_count(f), 1)
        with self.assertRaisesRegex(ValueError, r"^genus: mesh is open"):
            M.genus(v, f)
        # Two tetrahedra sharing only a vertex: edge-manifold, one non-manifold vertex.
        v2 = np.concatenate((TET_V, -TET_V[1:]))
        f2 = np.concatenate((TET_F, np.where(TET_F == 0, 0, TET_F + 3)[:, ::-1]))
        self.assertEqual(M.nonmanifold_edge_count(f2), 0)
        self.assertEqual(M.nonmanifold_vertex_count(f2), 1)
        with self.assertRaisesRegex(ValueError, r"^genus: mesh is non-manifold: 1 vertex"):
            M.genus(v2, f2)
        self.assertEqual(M.nonmanifold_vertex_count(meshes.uv_sphere()[1]), 0)

    def test_inconsistent_orientation(self):
        v, f = meshes.uv_sphere(8, 16)
        f = f.copy()
        f[0] = f[0, ::-1]
        with self.assertRaisesRegex(ValueError, r"^genus: mesh is not consistently oriented: "
                                                r"3 edge"):
            M.genus(v, f)

    def test_bad_input(self):
        v, f = TET_V, TET_F
        cases = [
            (lambda: M.edges(np.zeros((3, 2), int)), r"^edges: faces must have shape \(F, 3\)"),
            (lambda: M.edges(f.astype(float)), r"^edges: faces must be an integer array"),
            (lambda: M.edges(np.zeros((0, 3), int)), r"^edges: faces is empty"),
            (lambda: M.edges([[0, 0, 1]]), r"^edges: faces has 1 triangle\(s\) repeating"),
            (lambda: M.edges([[-1, 0, 1]]), r"^edges: faces contains negative"),
            (lambda: M.genus(v, f + 1), r"^genus: faces contains vertex indices outside"),
            (lambda: M.genus(v[:, :2], f), r"^genus: vertices must have shape \(N, 3\)"),
            (lambda: M.genus(np.where(v == 1, np.nan, v), f), r"^genus: vertices contains NaN"),
            (lambda: M.genus("abc", f), r"^genus: vertices must be numeric"),
            (lambda: M.connected_components(v, [[0, 1, 2, 3]]), r"^connected_components: "),
            (lambda: M.euler_characteristic(v, None), r"^euler_characteristic: "),
            (lambda: M.nonmanifold_vertex_count([[0, 1, 2], [1, 0, 3], [0, 1, 4]]),
             r"^nonmanifold_vertex_count: faces have non-manifold edges"),
        ]
        for call, pattern in cases:
            with self.subTest(pattern=pattern):
                with self.assertRaisesRegex(ValueError, pattern):
                    call()

    def test_dtypes_and_not_mutated(self):
        v, f = meshes.uv_sphere(8, 16)
        for dt in (np.float32, np.float64, np.int64):
            self.assertEqual(M.genus(v.astype(dt) if dt != np.int64 else (v * 100).astype(dt),
                                     f.astype(np.int32)), 0)
        before = f.copy()
        M.edges(f)
        np.testing.assert_array_equal(f, before)


class TestSame(unittest.TestCase):
    def test_interpolation(self):
        va, f = meshes.uv_sphere(8, 16)
        vb = va * [2.0, 1.0, 0.5] + 1.0
        out, faces = M.interpolate_same(va, vb, f, f, 0.25)
        np.testing.assert_allclose(out, 0.75 * va + 0.25 * vb, atol=1e-15)
        np.testing.assert_array_equal(faces, f)
        self.assertFalse(np.shares_memory(faces, f))
        np.testing.assert_array_equal(M.interpolate_same(va, vb, f, f, 0)[0], va)
        np.testing.assert_array_equal(M.interpolate_same(va, vb, f, f, 1)[0], vb)
        out32, _ = M.interpolate_same(va.astype(np.float32), vb, f, f, 0.5)
        self.assertEqual(out32.dtype, np.float64)

    def test_same_topology_reasons(self):
        va, f = meshes.uv_sphere(8, 16)
        self.assertEqual(M.same_topology(f, f, len(va), len(va)), (True, ""))
        ok, why = M.same_topology(f, f, len(va), len(va) + 1)
        self.assertFalse(ok)
        self.assertIn("different vertex counts", why)
        g = f.copy()
        g[3] = g[3, [0, 2, 1]]
        ok, why = M.same_topology(f, g)
        self.assertFalse(ok)
        self.assertRegex(why, r"face lists differ in 1 face\(s\) \(first: face 3")
        self.assertIn("different face counts", M.same_topology(f, f[1:])[1])

    def test_mismatched_refused(self):
        va, fa = meshes.uv_sphere(8, 16)
        vb, fb = meshes.uv_sphere(10, 16)
        with self.assertRaisesRegex(ValueError, r"^interpolate_same: topologies differ: "
                                                r"different vertex counts \(114 and 146\)"):
            M.interpolate_same(va, vb, fa, fb, 0.5)
        g = fa.copy()
        g[[0, 1]] = g[[1, 0]]
        with self.assertRaisesRegex(ValueError, r"^interpolate_same: topologies differ: face "
                                                r"lists differ in 2"):
            M.interpolate_same(va, va, fa, g, 0.5)
        for bad in (-0.1, 1.5, float("nan"), "0.5", True):
            with self.subTest(t=bad):
                with self.assertRaisesRegex(ValueError, r"^interpolate_same: t must"):
                    M.interpolate_same(va, va, fa, fa, bad)


if __name__ == "__main__":
    unittest.main()
