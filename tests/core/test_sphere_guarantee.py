# SPDX-License-Identifier: GPL-3.0-or-later
"""The guarantee behind ``sphere_map(..., method="auto")`` (techniques §6, "Mapping to a
sphere"): every closed, connected, orientable genus-0 simplicial complex maps with zero
fold-overs; meshes that are not simplicial complexes are refused by name. The families are
those of :mod:`.genus0_families` (combs, star prisms, spirals, legs with slivers, random
simplicial spheres) that defeated the central, polar, Tutte and flow methods."""

import math
import unittest

import numpy as np

from morph_addon.morphing import sphere_mapping as S
from morph_addon.morphing import topology

from . import genus0_families as G


def _outward_faces(v, f):
    """The faces as ``sphere_map`` orients them (outward by the signed volume)."""
    volume = float(np.einsum("ij,ij->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])))
    return f if volume > 0 else f[:, ::-1]


def _area_ratio(v, f):
    a = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return float(a.max() / a.min())


class Check:
    def check(self, name, v, f, method="auto", **kw):
        self.assertEqual(topology.genus(v, f), 0, name)
        s = S.sphere_map(v, f, method, **kw)
        self.assertEqual(s.shape, v.shape, name)
        self.assertEqual(s.dtype, np.float64, name)
        self.assertTrue(np.isfinite(s).all(), name)
        np.testing.assert_allclose(np.linalg.norm(s, axis=1), 1.0, atol=1e-12)
        g = _outward_faces(v, f)
        self.assertEqual(S.fold_overs(s, g), 0, name)
        # fold-free triangles covering the sphere once: the spherical areas add to 4 pi
        total = float(S.area_ratios(s, g).sum()) * 4 * math.pi / g.shape[0]
        self.assertAlmostEqual(total, 4 * math.pi, places=6, msg=name)
        return s


class TestFamilies(unittest.TestCase, Check):
    def test_issue_meshes_defeat_the_cheaper_methods(self):
        # Thin prisms like those of the issue fold with every method before the gnomonic one.
        for name in ("comb16", "comb_ladder", "star80", "spiral"):
            with self.subTest(mesh=name):
                v, f = G.FAMILIES[name]()
                for method in ("polar", "tutte"):
                    with self.assertRaisesRegex(ValueError, rf"^sphere_map: {method}: "
                                                            r"[1-9][0-9]* fold-over"):
                        S.sphere_map(v, f, method)
                self.check(name, v, f)
                self.check(name, v, f, "gnomonic")

    def test_combs(self):
        for teeth in (3, 4, 7, 12, 25, 40):
            for height in (0.01, 0.1, 1.0):
                for cap in ("fan", "ladder"):
                    with self.subTest(teeth=teeth, height=height, cap=cap):
                        v, f = G.comb(teeth, height, cap, seed=teeth)
                        self.assertEqual(v.shape[0], 8 * teeth)
                        self.check(f"comb {teeth} {height} {cap}", v, f, "gnomonic")
        v, f = G.comb(6, 0.1, "fan")
        self.check("comb auto", v, f)

    def test_stars_and_spirals(self):
        for points in (5, 20, 80):
            for cap in ("fan", "ladder"):
                with self.subTest(points=points, cap=cap):
                    self.check(f"star {points} {cap}", *G.star_prism(points, 0.05, cap=cap),
                               method="gnomonic")
        for turns in (1.5, 3.0, 5.0):
            for cap in ("fan", "ladder"):
                with self.subTest(turns=turns, cap=cap):
                    v, f = G.spiral_prism(turns, int(40 * turns), 0.3, 0.05, cap)
                    self.check(f"spiral {turns} {cap}", v, f, "gnomonic")
        self.check("spiral auto", *G.spiral_prism())

    def test_legs_with_slivers(self):
        for ratio in (25000.0, 1e6, 1e9):
            for seg in (3, 4, 6):
                with self.subTest(ratio=ratio, seg=seg):
                    v, f = G.leg(25, seg, ratio=ratio, seed=seg)
                    self.assertGreater(_area_ratio(v, f), ratio / 100)
                    self.check(f"leg {ratio:g} {seg}", v, f, "gnomonic")
        v, f = G.leg(ratio=25000.0)
        self.assertGreater(_area_ratio(v, f), 24000.0)
        self.check("leg auto", v, f)

    def test_random_simplicial_spheres(self):
        for seed in range(12):
            with self.subTest(seed=seed):
                n = 6 + 17 * seed
                v, f = G.random_sphere(n, 5 * n, seed, spread=(0.0, 0.3, 1.0)[seed % 3])
                self.check(f"random {seed}", v, f, "gnomonic")

    def test_sizes(self):
        # the tetrahedron, the octahedron, and a larger comb with ladder caps
        tv = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
        tf = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
        self.check("tetrahedron", tv, tf, "gnomonic")
        self.check("octahedron", *G.random_sphere(6, 0, 1, spread=0.0), method="gnomonic")
        v, f = G.comb(120, 0.02, "ladder", tooth=0.05, length=3.0)
        self.assertEqual(v.shape[0], 960)
        self.check("comb 120", v, f, "gnomonic")

    def test_options_and_auto_order(self):
        self.assertIn("gnomonic", S.METHODS)
        self.assertEqual(S.AUTO_ORDER.index("gnomonic"), S.AUTO_ORDER.index("tutte") + 1)
        v, f = G.FAMILIES["comb_ladder"]()
        for kw in ({"vertex": 5}, {"rounds": 0}, {"relax": 0}, {"vertex": 0, "relax": 3}):
            with self.subTest(**kw):
                self.check("comb_ladder", v, f, "gnomonic", **kw)
        with self.assertRaisesRegex(ValueError, r"^sphere_map: option\(s\) poles not used by "
                                                r"method 'gnomonic'"):
            S.sphere_map(v, f, "gnomonic", poles=(0, 5))


class TestConstruction(unittest.TestCase, Check):
    def test_raw_construction_is_fold_free(self):
        # Without reweighting or relaxation: the tree layout and Tutte's embedding alone.
        for name in G.FAMILIES:
            with self.subTest(mesh=name):
                self.check(name, *G.FAMILIES[name](), method="gnomonic", rounds=0, relax=0)

    def test_tree_and_its_disk(self):
        v, f = G.FAMILIES["spiral"]()
        m = S._prepare(v, f, "test")
        order, parent, cycle = S._grow_tree(m, 0)
        self.assertGreater(len(order), 10)
        self.assertEqual(len(set(cycle.tolist())), cycle.size)           # a simple cycle
        tree = np.zeros(m.n, bool)
        tree[order] = True
        self.assertFalse(tree[cycle].any())
        # the tree is induced: its only edges are those to the parents
        e = m.edges[tree[m.edges[:, 0]] & tree[m.edges[:, 1]]]
        self.assertEqual(e.shape[0], len(order) - 1)
        for a, b in e:
            self.assertTrue(parent[a] == b or parent[b] == a)
        # every vertex of a face touching the tree is on the tree or on the cycle
        d0 = np.unique(m.f[tree[m.f].any(axis=1)])
        on = np.zeros(m.n, bool)
        on[cycle] = True
        self.assertTrue((tree[d0] | on[d0]).all())
        self.assertEqual(int(np.count_nonzero(on)), cycle.size)
        # one vertex only: its ring
        order, parent, cycle = S._grow_tree(m, 0, grow=False)
        self.assertEqual(order, [0])
        self.assertEqual(sorted(cycle.tolist()), sorted(m.fan(0)))

    def test_honest_failure(self):
        # A floating-point failure is reported, never returned: here no triangle can pass.
        v, f = G.FAMILIES["comb16"]()
        old = S.DEGENERATE
        S.DEGENERATE = 1.0
        try:
            with self.assertRaisesRegex(ValueError, r"^sphere_map: gnomonic: [1-9][0-9]* "
                                                    r"fold-over\(s\) of 92 triangles \(rounding "
                                                    r"in double precision: the method is "
                                                    r"fold-free in exact arithmetic\)$"):
                S.sphere_map(v, f, "gnomonic")
        finally:
            S.DEGENERATE = old


class TestInput(unittest.TestCase, Check):
    def test_float32_inward_and_no_mutation(self):
        v, f = G.FAMILIES["comb16"]()
        v0, f0 = v.copy(), f.copy()
        s = S.sphere_map(v.astype(np.float32), f.astype(np.int32))
        self.assertEqual(S.fold_overs(s, f), 0)
        inward = S.sphere_map(v, f[:, ::-1].copy(), "gnomonic")
        self.assertEqual(S.fold_overs(inward, f), 0)
        self.assertEqual(S.fold_overs(inward, f[:, ::-1]), f.shape[0])
        np.testing.assert_array_equal(v, v0)
        np.testing.assert_array_equal(f, f0)
        v.setflags(write=False)
        f.setflags(write=False)
        self.check("read-only", v, f, "gnomonic")

    def test_not_a_simplicial_complex(self):
        v, f = G.FAMILIES["comb16"]()
        cases = [
            (np.concatenate((f, f[3:4])), r"1 face\(s\) repeat an earlier face \(first: face "
                                          r"92 .* and face 3 "),
            (np.concatenate((f, np.roll(f[3:5], 1, axis=1))), r"2 face\(s\) repeat an "
                                                              r"earlier face"),
            (np.concatenate((f, f[7:8, ::-1])), r"1 face\(s\) have the same three vertices as "
                                                r"an earlier face, turned the other way"),
            (np.array([[0, 1, 2], [0, 2, 1]]), r"1 face\(s\) have the same three vertices"),
        ]
        for faces, pattern in cases:
            with self.subTest(pattern=pattern):
                for method in ("auto", "gnomonic"):
                    with self.assertRaisesRegex(ValueError, r"^sphere_map: mesh is not a "
                                                            r"simplicial complex: " + pattern):
                        S.sphere_map(v, faces, method)
        g = f.copy()
        g[5, 2] = g[5, 0]
        with self.assertRaisesRegex(ValueError, r"^sphere_map: faces has 1 triangle\(s\) "
                                                r"repeating a vertex index \(first: face 5"):
            S.sphere_map(v, g)


if __name__ == "__main__":
    unittest.main()
