# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.morphing.star and .sampling (techniques §6)."""

import math
import time
import unittest
from unittest import mock

import numpy as np

from morph_addon import morphing as M
from morph_addon.morphing import raycast, star

from . import test_morph_meshes as meshes


def _box(lo=(-1.0, -1.0, -1.0), hi=(1.0, 1.0, 1.0)):
    """An axis-aligned box as 12 outward triangles."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    v = lo + corners * (hi - lo)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = [(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads]
    return v, np.array(f, dtype=np.int64)


def _bumpy(level=4):
    """A non-convex radial graph over an icosphere: star-shaped from the origin only."""
    d, f = M.sphere_directions(level)
    r = 1.0 + 0.35 * np.sin(5 * d[:, 0]) * np.cos(4 * d[:, 1]) + 0.2 * d[:, 2] ** 3
    return d * r[:, None], f


SPHERE = meshes.uv_sphere(40, 80, radius=1.0, centre=(0.3, -0.2, 0.5))
ROUNDED = meshes.superellipsoid(6.0, 48, 96, scale=(1.0, 0.8, 1.3), rotation=0.4,
                                centre=(-0.5, 0.2, 0.1))


class TestSamplingHelpers(unittest.TestCase):
    def test_point_triangle_distance_hand_values(self):
        v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
        f = np.array([[0, 1, 2]])
        pts = np.array([[0.2, 0.2, 0.5], [2.0, 0.0, 0.0], [-1.0, -1.0, 0.0], [1.0, 1.0, 1.0],
                        [0.5, -0.5, 0.0]])
        want = [0.5, 1.0, math.sqrt(2), math.sqrt(0.5 + 1.0), 0.5]
        np.testing.assert_allclose(M.point_mesh_distance(pts, v, f), want, atol=1e-12)

    def test_surface_distance_of_spheres(self):
        a = meshes.uv_sphere(24, 48, radius=1.0)
        b = meshes.uv_sphere(24, 48, radius=1.1)
        self.assertAlmostEqual(M.surface_distance(*a, *b, samples=500), 0.1, delta=0.01)
        self.assertLess(M.surface_distance(*a, *a, samples=500), 1e-9)
        s = M.sample_surface(*a, 1000, seed=3)
        self.assertEqual(s.shape, (1000, 3))
        self.assertLess(np.abs(np.linalg.norm(s, axis=1) - 1).max(), 0.01)
        self.assertAlmostEqual(M.triangle_areas(*a).sum(), 4 * math.pi, delta=0.05)


class TestKernel(unittest.TestCase):
    def test_box_centre(self):
        v, f = _box((1.0, 2.0, 3.0), (3.0, 4.0, 5.0))
        np.testing.assert_allclose(M.kernel_point(v, f), [2.0, 3.0, 4.0], atol=1e-9)
        self.assertEqual(M.is_star_shaped(v, f, [2.0, 3.0, 4.0]), (True, 0))
        ok, blocked = M.is_star_shaped(v, f, [0.0, 3.0, 4.0])   # outside the x = 1 side
        self.assertFalse(ok)
        self.assertEqual(blocked, 2)
        # Inward-oriented faces are turned outward by the sign of the volume.
        np.testing.assert_allclose(M.kernel_point(v, f[:, ::-1]), [2.0, 3.0, 4.0], atol=1e-9)

    def test_nonconvex_star(self):
        v, f = _bumpy()
        c = M.kernel_point(v, f)
        self.assertEqual(M.is_star_shaped(v, f, c), (True, 0))
        self.assertEqual(M.is_star_shaped(v, f, [0.0, 0.0, 0.0]), (True, 0))
        self.assertFalse(M.is_star_shaped(v, f, [0.7, 0.0, 0.0])[0])
        r = M.ray_mesh_hits(v, f, c, M.sphere_directions(3)[0])
        self.assertTrue((r > 0).all())

    def test_u_not_star_shaped(self):
        v, f = meshes.u_shape()
        with self.assertRaisesRegex(ValueError, r"^kernel_point: not star-shaped: [1-9][0-9]* "
                                                r"faces block visibility"):
            M.kernel_point(v, f)
        for centre in ([0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [2.5, 2.5, 0.5]):
            ok, blocked = M.is_star_shaped(v, f, centre)
            self.assertFalse(ok)
            self.assertGreater(blocked, 0)
        with self.assertRaisesRegex(ValueError, r"^star_morph: mesh A: not star-shaped: "
                                                r"[1-9][0-9]* faces block visibility"):
            M.star_morph(v, f, *SPHERE, 0.5)

    def test_refusals(self):
        with self.assertRaisesRegex(ValueError, r"^kernel_point: mesh is open: 3 boundary"):
            M.kernel_point(*meshes.open_sphere())
        with self.assertRaisesRegex(ValueError, r"^star_morph: mesh B is open"):
            M.star_morph(*SPHERE, *meshes.open_sphere(), 0.5)
        v, f = meshes.uv_sphere(8, 16)
        g = f.copy()
        g[0] = g[0, ::-1]
        with self.assertRaisesRegex(ValueError, r"^is_star_shaped: mesh is not consistently "
                                                r"oriented"):
            M.is_star_shaped(v, g, [0, 0, 0])
        with self.assertRaisesRegex(ValueError, r"^star_morph: mesh B: not star-shaped from "
                                                r"centre_b: [0-9]+ faces block visibility"):
            M.star_morph(v, f, v, f, 0.5, centre_b=[0.0, 0.0, 1.5])
        for kwargs, pattern in [({"subdivisions": 9}, r"subdivisions must be <= 7"),
                                ({"subdivisions": -1}, r"subdivisions must be a non-negative"),
                                ({"centre_a": [0, 0]}, r"centre_a must have shape \(3,\)"),
                                ({"t": 2.0}, r"t must be in \[0, 1\]")]:
            with self.subTest(kwargs=kwargs):
                args = {"t": 0.5, **kwargs}
                with self.assertRaisesRegex(ValueError, r"^star_morph: " + pattern):
                    M.star_morph(v, f, v, f, **args)


class TestRays(unittest.TestCase):
    def test_sphere_directions(self):
        for level in range(5):
            d, t = M.sphere_directions(level)
            self.assertEqual(d.shape, (10 * 4 ** level + 2, 3))
            self.assertEqual(t.shape, (20 * 4 ** level, 3))
            np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-15)
            self.assertEqual(M.genus(d, t), 0)
            normals = np.cross(d[t[:, 1]] - d[t[:, 0]], d[t[:, 2]] - d[t[:, 0]])
            self.assertTrue((np.einsum("ij,ij->i", normals, d[t].mean(axis=1)) > 0).all())
        # Uniform spread: nearest-neighbour spacing varies by less than a factor 1.5.
        d, t = M.sphere_directions(4)
        e = M.edges(t)
        length = np.linalg.norm(d[e[:, 0]] - d[e[:, 1]], axis=1)
        self.assertLess(length.max() / length.min(), 1.5)
        with self.assertRaisesRegex(ValueError, r"^sphere_directions: subdivisions"):
            M.sphere_directions(2.0)

    def test_box_hand_values(self):
        v, f = _box()
        dirs = np.array([[1.0, 0, 0], [1, 1, 0], [1, 1, 1], [0, 0, -3], [1, 0.5, 0.25]])
        want = [1.0, math.sqrt(2), math.sqrt(3), 1.0, math.sqrt(1 + 0.25 + 0.0625)]
        np.testing.assert_allclose(M.ray_mesh_hits(v, f, [0, 0, 0], dirs), want, atol=1e-12)
        # Farthest hit: from outside, the ray crosses the box twice.
        np.testing.assert_allclose(M.ray_mesh_hits(v, f, [-3, 0, 0], [[1, 0, 0]]), [4.0])
        with self.assertRaisesRegex(ValueError, r"^ray_mesh_hits: 1 of 2 rays miss the mesh "
                                                r"\(first: ray 1"):
            M.ray_mesh_hits(v, f, [-3, 0, 0], [[1, 0, 0], [-1, 0, 0]])
        with self.assertRaisesRegex(ValueError, r"^ray_mesh_hits: dirs contains a zero"):
            M.ray_mesh_hits(v, f, [0, 0, 0], [[0, 0, 0]])

    def test_rays_through_vertices_hit(self):
        # The level-2 icosphere's directions are vertices of the level-4 one.
        d2, _ = M.sphere_directions(2)
        v4, f4 = M.sphere_directions(4)
        np.testing.assert_allclose(M.ray_mesh_hits(v4, f4, [0, 0, 0], d2), 1.0, atol=1e-12)


def _unit(d):
    d = np.asarray(d, float)
    d = d[np.linalg.norm(d, axis=1) > 1e-9]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _boundary_dirs(rng):
    """Directions on the cube map's face boundaries, edges and corners (ties of |d_m|)."""
    corners = [[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)]
    t = rng.uniform(-1.0, 1.0, 60)
    one = np.ones(60)
    edges = np.concatenate([np.c_[one, one, t], np.c_[-one, t, one], np.c_[t, -one, -one],
                            np.c_[one, t, 0 * t], rng.normal(size=(60, 3)) * [1, 1, 0]])
    return _unit(np.concatenate([corners, edges]))


def _forced_grid(v, f, origin, dirs):
    """raycast.farthest_hits with the brute-force shortcut for small inputs switched off."""
    with mock.patch.object(raycast, "_BRUTE_PAIRS", 0), \
            mock.patch.object(raycast, "_BRUTE_RAYS", 0):
        return raycast.farthest_hits(np.asarray(v, float), np.asarray(f, np.int64),
                                     np.asarray(origin, float), dirs)


class TestRayGrid(unittest.TestCase):
    """The cube-map bucket grid of raycast.farthest_hits returns the brute force's hits."""

    def assert_same_hits(self, v, f, origin, dirs, label):
        want = raycast.brute_force(np.asarray(v, float), np.asarray(f, np.int64),
                                   np.asarray(origin, float), dirs)
        got = _forced_grid(v, f, origin, dirs)
        with self.subTest(case=label):
            # bit for bit, NaN (miss) in the same places
            np.testing.assert_array_equal(got, want, err_msg=label)
        return want

    def test_meshes_from_many_origins(self):
        rng = np.random.default_rng(11)
        box = _box()
        cases = {"box": box, "icosahedron": M.sphere_directions(0),
                 "sphere": meshes.uv_sphere(16, 32, centre=(0.3, -0.2, 0.5)),
                 "rounded": meshes.superellipsoid(6.0, 16, 32, scale=(1.0, 0.8, 1.3),
                                                  rotation=0.4),
                 "bumpy": _bumpy(3), "torus": meshes.torus(n_major=24, n_minor=12),
                 "vase": meshes.vase(seg=16, rings=12), "u": meshes.u_shape(),
                 "cone": meshes.cone(seg=16, rings=4)}
        for name, (v, f) in cases.items():
            mids = v[f[:, [0, 1]]].mean(axis=1)            # points on edges
            origins = {"centre": v.mean(axis=0), "off": v.mean(axis=0) + [0.05, -0.1, 0.07],
                       "vertex": v[0], "on face": v[f[3]].mean(axis=0),
                       "outside": v.max(axis=0) + [0.5, 0.2, 1.0], "zero": np.zeros(3)}
            for where, o in origins.items():
                through = np.concatenate([v, mids])          # rays through vertices, edges
                through = through[rng.permutation(len(through))[:400]]
                dirs = _unit(np.concatenate([rng.normal(size=(200, 3)), _boundary_dirs(rng),
                                             through - o]))
                self.assert_same_hits(v, f, o, dirs, f"{name} from {where}")
        # the box corners sit on the cube map's corners, its edges on the face boundaries
        r = self.assert_same_hits(*box, [0, 0, 0], _boundary_dirs(rng), "box boundary rays")
        self.assertFalse(np.isnan(r).any())

    def test_rays_through_vertices_and_edges(self):
        v, f = M.sphere_directions(4)
        mids = v[f[:, [0, 1]]].mean(axis=1)
        dirs = _unit(np.concatenate([v, mids]))
        got = _forced_grid(v, f, [0, 0, 0], dirs)
        want = np.concatenate([np.ones(len(v)), np.linalg.norm(mids, axis=1)])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(got, raycast.brute_force(v, f, np.zeros(3), dirs))

    def test_triangle_soups(self):
        # Random triangles, not meshes: huge and tiny ones, ones through the origin or on
        # coordinate planes, degenerate ones, ones snapped to a grid (ties on the cube
        # map's boundaries), and rays clustered in one cell.
        rng = np.random.default_rng(7)
        for trial in range(70):
            n = int(rng.integers(1, 200))
            scale = 10.0 ** rng.uniform(-3, 1, size=(n, 1, 1))
            tri = rng.normal(size=(n, 1, 3)) * rng.uniform(0.1, 3) + scale * rng.normal(
                size=(n, 3, 3))
            kind = trial % 7
            if kind == 1:
                tri[: n // 4] *= 50
            elif kind == 2:
                tri[: n // 3, 0] = 0.0
                tri[n // 3: n // 2, :, 2] = 0.0
            elif kind == 3:
                q = n // 4
                tri[:q, 2] = tri[:q, 0] + 0.5 * (tri[:q, 1] - tri[:q, 0])
            elif kind == 4:
                tri = np.round(tri * 2.0) / 2.0
            elif kind == 6:
                tri[: n // 5] *= 1000.0
            v = tri.reshape(-1, 3)
            f = np.arange(3 * n).reshape(-1, 3)
            o = np.zeros(3) if trial % 2 else rng.normal(size=3) * 0.3
            if kind == 5:
                dirs = _unit(rng.normal(size=3) + 1e-3 * rng.normal(size=(500, 3)))
            else:
                dirs = _unit(np.concatenate([rng.normal(size=(int(rng.integers(50, 500)), 3)),
                                             _boundary_dirs(rng), v - o]))
            self.assert_same_hits(v, f, o, dirs, f"soup {trial} (kind {kind})")

    def test_paths_and_blocks(self):
        # A large triangle tested against the rays inside its box, one through the origin
        # (a flat cone) against every ray, and tiny pair blocks: still the brute force's.
        rng = np.random.default_rng(3)
        v, f = _bumpy(3)
        origin = np.array([0.01, 0.02, -0.01])
        extra = np.array([[-3.0, -3, 2], [3, -3, 2], [0, 4, 2],          # large
                          origin, origin + [1, 0, 0], origin + [0, 0, 1]])  # through it
        v2 = np.concatenate([v, extra])
        f2 = np.concatenate([f, len(v) + np.array([[0, 1, 2], [3, 4, 5]])])
        dirs = _unit(rng.normal(size=(300, 3)))
        used = {"_cast_boxes": [], "_cast_all": []}

        def spy(name):
            real = getattr(raycast, name)

            def wrapper(best, which, *args):
                used[name].append(which[0].size if isinstance(which, tuple) else which.size)
                return real(best, which, *args)
            return wrapper

        with mock.patch.object(raycast, "_cast_boxes", spy("_cast_boxes")), \
                mock.patch.object(raycast, "_cast_all", spy("_cast_all")):
            self.assert_same_hits(v2, f2, origin, dirs, "mixed sizes")
        self.assertGreater(sum(used["_cast_boxes"]), 0)
        self.assertGreater(sum(used["_cast_all"]), 0)
        with mock.patch.object(raycast, "_PAIR_BLOCK", 997):
            self.assert_same_hits(v2, f2, origin, dirs, "small blocks")

    def test_grid_prunes_pairs(self):
        # Not a timing: the number of (ray, triangle) pairs the grid tests.
        v, f = _bumpy(5)                                 # 20480 triangles
        dirs, _ = M.sphere_directions(4)                 # 2562 rays
        tested = [0]
        real = raycast._Best.pairs

        def count(best, rays, tris):
            tested[0] += rays.size
            return real(best, rays, tris)

        with mock.patch.object(raycast._Best, "pairs", count):
            r = M.ray_mesh_hits(v, f, [0, 0, 0], dirs)
        self.assertGreaterEqual(tested[0], len(dirs))
        self.assertLess(tested[0], 0.002 * len(f) * len(dirs))
        unit = star._directions(dirs, "test")          # as ray_mesh_hits normalises them
        np.testing.assert_array_equal(r, raycast.brute_force(v, f, np.zeros(3), unit))
        print(f"\n[ray grid] {len(dirs)} rays x {len(f)} triangles: {tested[0]} pairs tested "
              f"({tested[0] / len(dirs):.1f} per ray; brute force {len(f)} per ray)")

class TestStarMorph(unittest.TestCase):
    def test_endpoint_fidelity(self):
        start = time.perf_counter()
        results = {}
        for name, (a, b) in {"sphere-rounded": (SPHERE, ROUNDED),
                             "bumpy-sphere": (_bumpy(4), SPHERE)}.items():
            pa, pb, tris = M.star_targets(*a, *b)     # = star_morph at t = 0 and t = 1
            for t, src, v in ((0.0, a, pa), (1.0, b, pb)):
                f = tris
                rel = M.surface_distance(v, f, *src, samples=1500) / meshes.diagonal(src[0])
                results[(name, t)] = rel
                with self.subTest(pair=name, t=t):
                    self.assertLess(rel, 0.01)
        print(f"\n[star fidelity, relative to the bbox diagonal] "
              + ", ".join(f"{k[0]} t={k[1]:g}: {r:.5f}" for k, r in results.items())
              + f" ({time.perf_counter() - start:.2f} s)")

    def test_intermediate_and_formula(self):
        a, b = SPHERE, ROUNDED
        for sub in (4, None):
            pa, pb, tris = M.star_targets(*a, *b, subdivisions=sub)
            if sub == 4:
                self.assertEqual(pa.shape, (2562, 3))
            for t in (0.0, 0.3, 0.5, 1.0):
                v, f = M.star_morph(*a, *b, t, subdivisions=sub)
                np.testing.assert_allclose(v, (1 - t) * pa + t * pb, atol=1e-12)
                np.testing.assert_array_equal(f, tris)
                area = meshes.triangle_areas(v, f)
                self.assertGreater(area.min(), 1e-9 * meshes.diagonal(v) ** 2)
                self.assertGreater(meshes.signed_volume(v, f), 0.0)       # still outward
            # The two samples of a vertex lie on one direction from their centres, and the
            # intermediate points on rays from the interpolated centre.
            ca, cb = M.kernel_point(*a), M.kernel_point(*b)
            ua = (pa - ca) / np.linalg.norm(pa - ca, axis=1, keepdims=True)
            ub = (pb - cb) / np.linalg.norm(pb - cb, axis=1, keepdims=True)
            np.testing.assert_allclose(ua, ub, atol=1e-9)
            if sub == 4:
                np.testing.assert_allclose(ua, M.sphere_directions(4)[0], atol=1e-12)
            v, _ = M.star_morph(*a, *b, 0.5, subdivisions=sub)
            np.testing.assert_allclose(np.cross(v - 0.5 * (ca + cb), ua), 0.0, atol=1e-9)

    def test_given_centres_and_float32(self):
        v, f = meshes.uv_sphere(16, 32)
        out, _ = M.star_morph(v.astype(np.float32), f.astype(np.int32), 2 * v, f, 0.5,
                              subdivisions=2, centre_a=[0.1, 0, 0], centre_b=[0, 0.2, 0])
        self.assertEqual(out.dtype, np.float64)
        self.assertEqual(out.shape, (162, 3))
        before = v.copy()
        M.star_morph(v, f, v, f, 0.5, subdivisions=1)
        np.testing.assert_array_equal(v, before)

    def test_speed(self):
        # Not a timing assertion (speed lives in bench/): the figure is printed.
        start = time.perf_counter()
        v, _ = M.star_morph(*_bumpy(5), *ROUNDED, 0.5)
        elapsed = time.perf_counter() - start
        print(f"\n[star_morph 20480 + 9024 faces, {len(v)} rays] {elapsed:.2f} s")
        self.assertGreaterEqual(len(v), 10242)          # follows the finer input (10242)


if __name__ == "__main__":
    unittest.main()
