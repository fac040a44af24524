# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.morphing.morph / correspond (method choice) and package hygiene
(techniques §6)."""

import ast
import inspect
import pathlib
import unittest

import numpy as np

import morph_addon
from morph_addon import morphing as M

from . import test_morph_meshes as meshes

SPHERE = meshes.uv_sphere(16, 32)
ELLIPSOID = (meshes.uv_sphere(20, 40)[0] * [1.5, 1.0, 0.7], meshes.uv_sphere(20, 40)[1])
CYL = meshes.cylinder(0.4, 3.0, 32, 6)
VASE = meshes.vase()


class TestMorph(unittest.TestCase):
    def test_auto_picks_same(self):
        vb = SPHERE[0] * 2.0
        v, f = M.morph(*SPHERE, vb, SPHERE[1], 0.5)
        np.testing.assert_allclose(v, 1.5 * SPHERE[0], atol=1e-15)
        self.assertEqual(M.correspond(*SPHERE, vb, SPHERE[1])[3], "same")

    def test_auto_picks_star(self):
        pa, pb, f, method = M.correspond(*SPHERE, *ELLIPSOID, subdivisions=3)
        self.assertEqual(method, "star")
        self.assertEqual(pa.shape, (642, 3))
        v, f2 = M.morph(*SPHERE, *ELLIPSOID, 0.25, subdivisions=3)
        np.testing.assert_allclose(v, 0.75 * pa + 0.25 * pb, atol=1e-12)
        np.testing.assert_array_equal(f, f2)

    def test_auto_picks_axial(self):
        u = meshes.u_shape()
        # Wavy tubes of revolution: not star-shaped (the grooves hide each other), but every
        # slice is a circle about the axis.
        z = np.linspace(0.0, 4.0, 61)
        a = meshes.revolve(0.3 + 0.12 * np.sin(6 * np.pi * z / 4), z, 32)
        b = meshes.revolve(0.35 + 0.1 * np.cos(4 * np.pi * z / 4), 0.8 * z, 24)
        pa, pb, f, method = M.correspond(*a, *b, slices=10, rays=12)
        self.assertEqual(method, "axial")
        self.assertEqual(pa.shape, (122, 3))
        # The U is neither star-shaped nor axial: auto maps it to a sphere.
        pa, pb, f, method = M.correspond(*u, *CYL, slices=8, rays=8)
        self.assertEqual(method, "sphere")
        torus = meshes.torus(n_major=16, n_minor=8)
        with self.assertRaisesRegex(ValueError, r"^morph: no method applies; tried same: "
                                                r"topologies differ: .*; star: mesh A: .*; "
                                                r"axial: mesh A: .*; sphere: mesh A: "
                                                r"sphere_map: genus is 1"):
            M.morph(*torus, *CYL)

    def test_explicit_methods(self):
        v, f = M.morph(*CYL, *VASE, 0.5, method="axial", slices=8, rays=10)
        self.assertEqual(v.shape, (82, 3))
        v, f = M.morph(*CYL, *VASE, 0.5, method="star", subdivisions=2)
        self.assertEqual(v.shape, (162, 3))
        with self.assertRaisesRegex(ValueError, r"^morph: topologies differ: different vertex"):
            M.morph(*CYL, *VASE, method="same")
        with self.assertRaisesRegex(ValueError, r"^morph: option\(s\) slices not used by "
                                                r"method 'star'"):
            M.morph(*CYL, *VASE, method="star", slices=3)
        with self.assertRaisesRegex(ValueError, r"^morph: option\(s\) bogus not used by any"):
            M.morph(*CYL, *VASE, bogus=1)
        with self.assertRaisesRegex(ValueError, r"^morph: method must be one of 'auto', "
                                                r"'same', 'star', 'axial', 'sphere', got "
                                                r"'warp'"):
            M.morph(*CYL, *VASE, method="warp")
        with self.assertRaisesRegex(ValueError, r"^morph: mesh B faces must have shape"):
            M.morph(*CYL, VASE[0], VASE[1][:, :2])
        with self.assertRaisesRegex(ValueError, r"^morph: t must be in"):
            M.morph(*CYL, *VASE, 3)


class TestMorphPackage(unittest.TestCase):
    ALLOWED = {"numpy", "math", "numbers"}
    PUBLIC = {
        M.topology: ["edges", "boundary_edge_count", "nonmanifold_edge_count",
                     "nonmanifold_vertex_count", "connected_components",
                     "euler_characteristic", "genus", "validate_closed_genus0"],
        M.same: ["same_topology", "interpolate_same"],
        M.star: ["kernel_point", "is_star_shaped", "sphere_directions", "ray_mesh_hits",
                 "star_targets", "star_morph"],
        M.axial: ["principal_axis", "axial_targets", "axial_morph"],
        M.auto: ["correspond", "morph"],
        M.sampling: ["triangle_areas", "sample_surface", "point_mesh_distance",
                     "surface_distance"],
    }

    def test_imports_numpy_stdlib_or_relative(self):
        folder = pathlib.Path(M.__file__).resolve().parent
        files = sorted(folder.glob("*.py"))
        self.assertGreaterEqual(len(files), 7)
        for path in files:
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    names = [alias.name.split(".")[0] for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and not node.level:
                    names = [node.module.split(".")[0]]
                else:
                    continue
                for name in names:
                    with self.subTest(file=path.name, module=name):
                        self.assertIn(name, self.ALLOWED)

    def test_public_docstrings(self):
        self.assertIn("morphing", morph_addon.__all__)
        self.assertRegex(inspect.getdoc(M), r"techniques §6")
        for module, names in self.PUBLIC.items():
            self.assertRegex(inspect.getdoc(module), r"techniques\s+§6")
            for name in names:
                with self.subTest(function=name):
                    self.assertIn(name, module.__all__)
                    self.assertIn(name, M.__all__)
                    self.assertRegex(inspect.getdoc(getattr(module, name)) or "",
                                     r"techniques\s+§6")


if __name__ == "__main__":
    unittest.main()
