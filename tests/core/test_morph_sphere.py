# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.morphing.sphere: mapping genus-0 meshes onto the sphere without fold-overs
(techniques §6, "Mapping to a sphere"), and of the test meshes in nonstar_meshes."""

import math
import time
import unittest

import numpy as np

from morph_addon.morphing import sphere_mapping as S
from morph_addon.morphing import star, topology

from . import nonstar_meshes as nm
from . import test_morph_meshes as meshes

_CACHE = {}


def _mesh(name):
    """A test mesh by name (generated once)."""
    if name not in _CACHE:
        gens = {**nm.NONSTAR, **nm.CONVEX, "helix_20k": nm.helix_20k,
                "u_shape": meshes.u_shape}
        _CACHE[name] = gens[name]()
    return _CACHE[name]


def _auto(name):
    """``sphere_map(mesh, "auto")`` of a test mesh (computed once) and its time."""
    key = ("auto", name)
    if key not in _CACHE:
        start = time.perf_counter()
        s = S.sphere_map(*_mesh(name))
        _CACHE[key] = s, time.perf_counter() - start
    return _CACHE[key]


def _spherical_area_sum(s, f):
    """Sum of the signed spherical areas: 4 pi when the sphere is covered exactly once."""
    return float(S.area_ratios(s, f).sum()) * 4 * math.pi / f.shape[0]


def _share_ratios(v, f, s):
    """Area of each triangle on the sphere over its share of 4 pi by surface area."""
    area = meshes.triangle_areas(v, f)
    return S.area_ratios(s, f) * area.mean() / area


def _random_rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


class TestMeshes(unittest.TestCase):
    """The generated meshes are closed, manifold, genus 0, outward, and (non-)star-shaped."""

    def test_meshes(self):
        for name in list(nm.NONSTAR) + list(nm.CONVEX) + ["helix_20k"]:
            with self.subTest(mesh=name):
                v, f = _mesh(name)
                self.assertEqual(v.dtype, np.float64)
                self.assertEqual(f.dtype, np.int64)
                topology.validate_closed_genus0(v, f)       # closed, manifold, connected
                self.assertEqual(topology.genus(v, f), 0)
                self.assertGreater(meshes.signed_volume(v, f), 0.0)
                self.assertGreater(meshes.triangle_areas(v, f).min(),
                                   1e-6 * meshes.diagonal(v) ** 2)
                if name == "helix_20k":
                    self.assertTrue(18000 <= v.shape[0] <= 22000, v.shape)
                else:
                    self.assertTrue(1900 <= v.shape[0] <= 3000, v.shape)
                if name in nm.CONVEX:
                    c = star.kernel_point(v, f)
                    self.assertEqual(star.is_star_shaped(v, f, c), (True, 0))
                else:
                    with self.assertRaisesRegex(ValueError, r"^kernel_point: not star-shaped"):
                        star.kernel_point(v, f)
                    ok, blocked = star.is_star_shaped(v, f, v.mean(axis=0))
                    self.assertFalse(ok)
                    self.assertGreater(blocked, 0)


class TestFoldOvers(unittest.TestCase):
    def setUp(self):
        self.s, self.f = star.sphere_directions(1)        # an outward icosphere (42 points)

    def test_hand_made(self):
        s, f = self.s, self.f
        self.assertEqual(S.fold_overs(s, f), 0)
        self.assertEqual(S.fold_overs(3.0 * s, f), 0)     # points are normalised
        g = f.copy()
        g[5] = g[5, [0, 2, 1]]                           # one triangle listed inverted
        self.assertEqual(S.fold_overs(s, g), 1)
        self.assertEqual(S.fold_overs(s, f[:, ::-1]), f.shape[0])
        # Push vertex 0 past the far side of its ring: its whole fan turns over.
        ring = np.flatnonzero((f == 0).any(axis=1))
        t = s.copy()
        t[0] = -s[0] + 0.01 * s[1]
        self.assertGreaterEqual(S.fold_overs(t, f), 1)
        self.assertLessEqual(S.fold_overs(t, f), ring.size)
        # Two coincident points: the two triangles on their edge are degenerate.
        a, b = f[0, 0], f[0, 1]
        t = s.copy()
        t[b] = t[a]
        self.assertEqual(S.fold_overs(t, f), 2)
        t = s.copy()
        t[a] = 0.0                                       # a zero vector: its fan
        self.assertEqual(S.fold_overs(t, f), int((f == a).any(axis=1).sum()))
        # A tiny triangle is fine, a flat one is not.
        tri = np.array([[0, 1, 2]])
        p = np.array([[1.0, 0, 0], [1.0, 1e-6, 0], [1.0, 0, 1e-6]])
        self.assertEqual(S.fold_overs(p, tri), 0)
        p[2] = [1.0, 0.5e-6, 0.0]
        self.assertEqual(S.fold_overs(p, tri), 1)

    def test_area_ratios(self):
        r = S.area_ratios(self.s, self.f)
        self.assertEqual(r.shape, (self.f.shape[0],))
        self.assertAlmostEqual(float(r.mean()), 1.0, places=12)      # they tile the sphere
        self.assertGreater(r.min(), 0.5)
        self.assertAlmostEqual(_spherical_area_sum(self.s, self.f), 4 * math.pi, places=10)
        # one octant triangle has area pi / 2
        r = S.area_ratios(np.eye(3), [[0, 1, 2]])
        self.assertAlmostEqual(float(r[0]) * 4 * math.pi, math.pi / 2, places=12)
        self.assertLess(S.area_ratios(np.eye(3), [[0, 2, 1]])[0], 0.0)

    def test_refusals(self):
        for args, pattern in [((self.s[:, :2], self.f), r"sphere_points must have shape"),
                              ((self.s, self.f[:, :2]), r"faces must have shape"),
                              ((self.s, self.f + 100), r"faces contains vertex indices"),
                              ((np.full((3, 3), np.nan), [[0, 1, 2]]), r"NaN"),
                              ((self.s, self.f.astype(float)), r"integer array")]:
            with self.subTest(pattern=pattern):
                with self.assertRaisesRegex(ValueError, r"^fold_overs: .*" + pattern):
                    S.fold_overs(*args)
                with self.assertRaisesRegex(ValueError, r"^area_ratios: .*" + pattern):
                    S.area_ratios(*args)


class TestSphereMap(unittest.TestCase):
    def check_embedding(self, name, s, v, f):
        self.assertEqual(s.shape, v.shape)
        self.assertEqual(s.dtype, np.float64)
        self.assertTrue(np.isfinite(s).all())
        np.testing.assert_allclose(np.linalg.norm(s, axis=1), 1.0, atol=1e-12)
        self.assertEqual(S.fold_overs(s, f), 0, name)
        # fold-free triangles covering the sphere once: the spherical areas add to 4 pi
        self.assertAlmostEqual(_spherical_area_sum(s, f), 4 * math.pi, places=8)

    def test_auto_on_every_mesh(self):
        lines = []
        for name in list(nm.NONSTAR) + list(nm.CONVEX) + ["u_shape"]:
            with self.subTest(mesh=name):
                v, f = _mesh(name)
                s, elapsed = _auto(name)
                self.check_embedding(name, s, v, f)
                r = S.area_ratios(s, f)
                q = _share_ratios(v, f, s)
                if name != "u_shape":                      # spread, not bunched in one spot
                    self.assertGreater(float(np.median(r)), 0.5, name)
                    self.assertGreater(float(q.min()), 0.01, name)
                lines.append(f"{name}: area/mean min {r.min():.3f} median {np.median(r):.3f}, "
                             f"area/share min {q.min():.3f} ({elapsed:.2f} s)")
        print("\n[sphere_map auto, triangle area on the sphere relative to 4 pi / F and to "
              "its share by surface area]\n  " + "\n  ".join(lines))

    def test_central(self):
        for name in nm.CONVEX:
            with self.subTest(mesh=name):
                v, f = _mesh(name)
                s = S.sphere_map(v, f, "central", relax=0)
                self.check_embedding(name, s, v, f)
                c = star.kernel_point(v, f)
                # the kernel point is a linear programme's result (computed here for the raw
                # and there for the normalised mesh): equal to about 1e-9 of the object's size
                np.testing.assert_allclose(s, (v - c) / np.linalg.norm(v - c, axis=1)[:, None],
                                           atol=1e-8)
                self.assertEqual(S.fold_overs(S.sphere_map(v, f, "central"), f), 0)
        v, f = _mesh("sphere")
        s = S.sphere_map(v, f, "central", centre=[0.1, 0.2, -0.1], relax=0)
        d = v - [0.1, 0.2, -0.1]
        np.testing.assert_allclose(s, d / np.linalg.norm(d, axis=1)[:, None], atol=1e-12)
        with self.assertRaisesRegex(ValueError, r"^sphere_map: central: not star-shaped from "
                                                r"centre: [1-9][0-9]* faces block"):
            S.sphere_map(v, f, "central", centre=[0.0, 0.0, 3.0])
        for name in ("u_shape", "u_block"):
            with self.subTest(mesh=name):
                with self.assertRaisesRegex(ValueError, r"^sphere_map: central: not "
                                                        r"star-shaped: [1-9][0-9]* faces"):
                    S.sphere_map(*_mesh(name), "central")

    def test_polar(self):
        for name in nm.NONSTAR:
            with self.subTest(mesh=name):
                v, f = _mesh(name)
                s = S.sphere_map(v, f, "polar")
                self.check_embedding(name, s, v, f)
        # given poles: they go to the north and south poles before the relaxation
        v, f = _mesh("bent_tube")
        n = v.shape[0]
        s = S.sphere_map(v, f, "polar", poles=(n - 2, n - 1), relax=0, rounds=0)
        self.check_embedding("bent_tube", s, v, f)
        np.testing.assert_allclose(s[[n - 2, n - 1]], [[0, 0, 1], [0, 0, -1]], atol=1e-15)
        # along the tube, the latitude follows the arc: the cap ends are at the poles
        z = s[:, 2]
        self.assertGreater(z[:24].min(), 0.9)              # first ring (by the first cap)
        self.assertLess(z[-26:-2].max(), -0.9)             # last ring
        with self.assertRaisesRegex(ValueError, r"^sphere_map: polar: the poles are 1 edge\(s\) "
                                                r"apart"):
            S.sphere_map(v, f, "polar", poles=(f[0, 0], f[0, 1]))

    def test_tutte(self):
        for name in ("bent_tube", "u_block", "hand"):
            with self.subTest(mesh=name):
                v, f = _mesh(name)
                s = S.sphere_map(v, f, "tutte")
                self.check_embedding(name, s, v, f)
        # Without reweighting or relaxation: the Moebius-normalised Tutte embedding; the
        # removed vertex's ring, on the equator before the Moebius map, is still on a circle.
        v, f = _mesh("u_block")
        s = S.sphere_map(v, f, "tutte", vertex=7, relax=0, rounds=0)
        self.check_embedding("u_block", s, v, f)
        area = meshes.triangle_areas(v, f)
        mass = np.bincount(f.reshape(-1), weights=np.repeat(area / 3, 3), minlength=len(v))
        np.testing.assert_allclose(mass @ s / mass.sum(), 0.0, atol=1e-8)
        ring = np.unique(f[(f == 7).any(axis=1)])
        ring = ring[ring != 7]
        normal = np.cross(s[ring[1]] - s[ring[0]], s[ring[2]] - s[ring[0]])
        np.testing.assert_allclose((s[ring] - s[ring[0]]) @ normal, 0.0, atol=1e-12)
        # The reweighting spreads the fingers of the hand out.
        v, f = _mesh("hand")
        plain = S.sphere_map(v, f, "tutte", relax=0, rounds=0)
        better = S.sphere_map(v, f, "tutte", relax=0)
        self.assertGreater(_share_ratios(v, f, better).min(),
                           100 * _share_ratios(v, f, plain).min())
        # A long helix squeezes beyond double precision: Tutte's method reports fold-overs.
        with self.assertRaisesRegex(ValueError, r"^sphere_map: tutte: [1-9][0-9]* fold-over\(s\) "
                                                r"of 4736 triangles$"):
            S.sphere_map(*_mesh("helix"), "tutte")

    def test_relaxation_is_guarded(self):
        # The relaxation starts from the unrelaxed embedding; the smallest ratio of a
        # triangle's sphere area to its share never drops, and it does spread the vertices.
        for name, method in (("hand", "tutte"), ("u_block", "polar"), ("hand", "polar")):
            with self.subTest(mesh=name, method=method):
                v, f = _mesh(name)
                before = S.sphere_map(v, f, method, relax=0)
                after = S.sphere_map(v, f, method)
                self.check_embedding(name, after, v, f)
                low, high = _share_ratios(v, f, before).min(), _share_ratios(v, f, after).min()
                self.assertGreaterEqual(high, low)
                self.assertGreater(np.abs(after - before).max(), 1e-3)

    def test_flow(self):
        for name in ("bent_tube", "u_block", "hand"):
            with self.subTest(mesh=name):
                v, f = _mesh(name)
                s = S.sphere_map(v, f, "flow")
                self.check_embedding(name, s, v, f)
        s = S.sphere_map(*_mesh("rounded_cube"), "flow", steps=5)
        self.check_embedding("rounded_cube", s, *_mesh("rounded_cube"))

    def test_every_method_fails(self):
        # The gnomonic method maps every genus-0 simplicial complex: without it in the order
        # of "auto", the message lists what every other method gave.
        v, f = _mesh("helix")
        s = S.sphere_map(v, f, poles=(f[0, 0], f[0, 1]), steps=3)
        self.check_embedding("helix", s, v, f)
        order = S.AUTO_ORDER
        S.AUTO_ORDER = tuple(name for name in order if name != "gnomonic")
        try:
            with self.assertRaises(ValueError) as cm:
                S.sphere_map(v, f, poles=(f[0, 0], f[0, 1]), steps=3)
        finally:
            S.AUTO_ORDER = order
        text = str(cm.exception)
        self.assertTrue(text.startswith("sphere_map: no method maps the mesh without fold-overs;"
                                        " tried central: not star-shaped: "), text)
        self.assertIn("; polar: the poles are 1 edge(s) apart", text)
        self.assertRegex(text, r"; tutte: [1-9][0-9]* fold-over\(s\) of 4736 triangles; "
                               r"flow: [1-9][0-9]* fold-over\(s\) of 4736 triangles$")

    def test_refusals(self):
        v, f = _mesh("sphere")
        cases = [(meshes.torus(), r"genus is 1 \(chi = 0\), not 0"),
                 (meshes.open_sphere(), r"mesh is open: 3 boundary edge\(s\)")]
        # non-manifold: two tetrahedra sharing an edge; and sharing only a vertex
        tv = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
        tf = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
        two = np.concatenate((tv, tv[2:] * [-1, -1, 1] + [0.2, 0, 0]))
        edge = np.concatenate((tf, np.where(tf >= 2, tf + 2, tf)[:, ::-1]))
        cases.append(((two, edge), r"mesh is non-manifold: 1 edge\(s\) shared by more than two"))
        three = np.concatenate((tv, -tv[1:]))
        vert = np.concatenate((tf, np.where(tf > 0, tf + 3, 0)))
        cases.append(((three, vert), r"mesh is non-manifold: 1 vertex\(es\) where several fans"))
        cases.append(((np.concatenate((v, v + 3)), np.concatenate((f, f + len(v)))),
                      r"mesh is disconnected: 2 connected components"))
        flat = v.copy()
        a, b, c = f[100]
        flat[c] = 0.5 * (flat[a] + flat[b])
        cases.append(((flat, f), r"mesh has [1-9][0-9]* degenerate triangle\(s\) \(zero area"))
        cases.append(((np.concatenate((v, [[5.0, 5, 5]])), f), r"1 vertex\(es\) are not used"))
        g = f.copy()
        g[3] = g[3, ::-1]
        cases.append(((v, g), r"mesh is not consistently oriented"))
        cases.append(((v[:, :2], f), r"vertices must have shape"))
        cases.append(((v, f + len(v)), r"faces contains vertex indices outside"))
        for (vv, ff), pattern in cases:
            with self.subTest(pattern=pattern):
                with self.assertRaisesRegex(ValueError, r"^sphere_map: " + pattern):
                    S.sphere_map(vv, ff)
        for kwargs, pattern in [({"method": "conformal"}, r"method must be one of"),
                                ({"method": "central", "poles": (0, 5)},
                                 r"option\(s\) poles not used by method 'central'"),
                                ({"bogus": 1}, r"option\(s\) bogus not used by any method"),
                                ({"relax": -1}, r"relax must be a non-negative integer"),
                                ({"rounds": 1.5}, r"rounds must be a non-negative integer"),
                                ({"poles": (3, 3)}, r"poles must be two different vertices"),
                                ({"poles": (0, 10 ** 6)}, r"poles must be a vertex index"),
                                ({"poles": "ab"}, r"poles must be two vertex indices"),
                                ({"vertex": len(v)}, r"vertex must be a vertex index"),
                                ({"steps": 0}, r"steps must be >= 1"),
                                ({"centre": [0, 0]}, r"centre must have shape \(3,\)")]:
            with self.subTest(kwargs=kwargs):
                with self.assertRaisesRegex(ValueError, r"^sphere_map: " + pattern):
                    S.sphere_map(v, f, **kwargs)

    def test_inward_float32_and_no_mutation(self):
        v, f = _mesh("bent_tube")
        v0, f0 = v.copy(), f.copy()
        s = S.sphere_map(v, f[:, ::-1])                   # inward: turned outward
        self.assertEqual(S.fold_overs(s, f), 0)
        self.assertEqual(S.fold_overs(s, f[:, ::-1]), f.shape[0])
        s32 = S.sphere_map(v.astype(np.float32), f.astype(np.int32))
        self.check_embedding("bent_tube float32", s32, v, f)
        np.testing.assert_array_equal(v, v0)
        np.testing.assert_array_equal(f, f0)
        # the mapping does not depend on the position or size of the object
        moved = S.sphere_map(3.0 * v + [10.0, -4.0, 2.0], f)
        np.testing.assert_allclose(moved, S.sphere_map(v, f), atol=1e-6)

    def test_tiny_meshes(self):
        tv = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
        tf = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
        for method in ("auto", "central", "tutte"):
            with self.subTest(method=method):
                self.assertEqual(S.fold_overs(S.sphere_map(tv, tf, method), tf), 0)
        with self.assertRaisesRegex(ValueError, r"^sphere_map: polar: the poles are 1 edge"):
            S.sphere_map(tv, tf, "polar")
        u = meshes.u_shape()
        s, _ = _auto("u_shape")
        self.check_embedding("u_shape", s, *u)

    def test_speed_20k(self):
        v, f = _mesh("helix_20k")
        s, elapsed = _auto("helix_20k")
        self.check_embedding("helix_20k", s, v, f)
        r = S.area_ratios(s, f)
        q = _share_ratios(v, f, s)
        print(f"\n[sphere_map auto, helix of {v.shape[0]} vertices / {f.shape[0]} faces] "
              f"{elapsed:.2f} s, 0 fold-overs, area/mean min {r.min():.3f} median "
              f"{np.median(r):.3f}, area/share min {q.min():.3f}")


class TestAlignFeatures(unittest.TestCase):
    def test_recovers_rotation(self):
        v, f = _mesh("hand")
        a, _ = _auto("hand")
        for seed, k in ((1, 1), (2, 2), (3, 5), (4, 40)):
            with self.subTest(pairs=k):
                rot = _random_rotation(seed)
                b = a @ rot.T
                idx = np.random.default_rng(seed).choice(len(v), size=k, replace=False)
                pairs = np.stack((idx, idx), axis=1)
                out = S.align_features(a, b, pairs)
                self.assertEqual(S.fold_overs(out, f), 0)
                np.testing.assert_allclose(out[idx], b[idx], atol=1e-9)
                if k >= 2:
                    np.testing.assert_allclose(out, b, atol=1e-9)

    def test_pull_exactly(self):
        v, f = _mesh("hand")
        a, _ = _auto("hand")
        rng = np.random.default_rng(7)
        # B's embedding: A's rotated after a smooth warp, so the features of A are displaced
        # from a rigid motion by up to ~0.1 radian; they are pulled onto B's exactly.
        warp = S._rotate(a, 0.1 * np.tanh(a @ rng.standard_normal((3, 3))))
        b = warp @ _random_rotation(8).T
        self.assertEqual(S.fold_overs(b, f), 0)
        idx = rng.choice(len(v), size=8, replace=False)
        pairs = np.stack((idx, idx), axis=1)
        rigid = S.align_features(a, b, pairs)
        self.assertGreater(np.abs(rigid[idx] - b[idx]).max(), 1e-3)
        out = S.align_features(a, b, pairs, f)
        np.testing.assert_allclose(out[idx], b[idx], atol=1e-12)
        self.assertEqual(S.fold_overs(out, f), 0)
        np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
        self.assertGreater(S.area_ratios(out, f).min(), 0.05)
        # pairs with other vertices of B (the nearest neighbour of each feature, B being A
        # rotated), and a repeated pair
        b = a @ _random_rotation(9).T
        near = []
        for k in idx[:4]:
            ring = np.unique(f[(f == k).any(axis=1)])
            ring = ring[ring != k]
            near.append(int(ring[np.argmax(a[ring] @ a[k])]))
        pairs = np.concatenate((np.stack((idx[:4], near), axis=1), [[idx[0], near[0]]]))
        out = S.align_features(a, b, pairs, f)
        np.testing.assert_allclose(out[idx[:4]], b[near], atol=1e-12)
        self.assertEqual(S.fold_overs(out, f), 0)
        # Two neighbours trading places would collide on the way: refused.
        i, j = f[0, 0], f[0, 1]
        with self.assertRaisesRegex(ValueError, r"^align_features: cannot pull the features "
                                                r"onto their partners without fold-overs"):
            S.align_features(a, a, [[i, j], [j, i], [idx[3], idx[3]]], f)
        with self.assertRaisesRegex(ValueError, r"^align_features: a vertex of A is paired "
                                                r"with two different"):
            S.align_features(a, a, [[i, j], [i, i]], f)
        with self.assertRaisesRegex(ValueError, r"^align_features: two vertices of A are "
                                                r"paired with one point of B"):
            S.align_features(a, a, [[i, j], [j, j]], f)
        with self.assertRaisesRegex(ValueError, r"^align_features: sphere_a has 1 fold-over"):
            S.align_features(a, a, [[i, i]], np.concatenate((f[:1, ::-1], f[1:])))

    def test_one_pair_and_proper(self):
        s, f = star.sphere_directions(2)
        out = S.align_features(s, s, [[0, 17]])
        np.testing.assert_allclose(out[0], s[17], atol=1e-12)
        self.assertEqual(S.fold_overs(out, f), 0)
        far = int(np.argmin(s @ s[0]))                      # the antipode
        out = S.align_features(s, s, [[0, far]])
        np.testing.assert_allclose(out[0], s[far], atol=1e-12)
        self.assertEqual(S.fold_overs(out, f), 0)
        # B mirrored: the best proper rotation still keeps every triangle's orientation
        mirror = s * [1.0, 1.0, -1.0]
        out = S.align_features(s, mirror, np.stack((np.arange(20), np.arange(20)), 1))
        self.assertEqual(S.fold_overs(out, f), 0)
        np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
        before = s.copy()
        S.align_features(s, 2 * s, [[1, 2], [3, 4]])
        np.testing.assert_array_equal(s, before)

    def test_refusals(self):
        s, _ = star.sphere_directions(1)
        for pairs, pattern in [(np.zeros((0, 2), int), r"pairs must have shape \(K, 2\)"),
                               ([[0, 1, 2]], r"pairs must have shape \(K, 2\)"),
                               ([0, 1], r"pairs must have shape \(K, 2\)"),
                               ([[0.0, 1.0]], r"pairs must be an integer array"),
                               ([[0, 42]], r"pairs column 1 must hold vertex indices of B"),
                               ([[-1, 0]], r"pairs column 0 must hold vertex indices of A"),
                               ("ab", r"pairs must have shape")]:
            with self.subTest(pairs=pairs):
                with self.assertRaisesRegex(ValueError, r"^align_features: " + pattern):
                    S.align_features(s, s, pairs)
        with self.assertRaisesRegex(ValueError, r"^align_features: sphere_b must have shape"):
            S.align_features(s, s[:, :2], [[0, 0]])
        z = s.copy()
        z[3] = 0.0
        with self.assertRaisesRegex(ValueError, r"^align_features: a paired vertex has a zero"):
            S.align_features(z, s, [[3, 0]])


if __name__ == "__main__":
    unittest.main()
