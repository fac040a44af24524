# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.morphing.resample: a resampled common topology of sphere-mapped meshes
at a chosen size (techniques §6, "Mapping to a sphere"), and of sequences of objects
by mapping to a sphere (morph_addon.morphing.sphere_morphing.sphere_sequence).

The bars: both endpoints within 1% of the bounding-box diagonal (the sampled two-sided
distance of sampling.surface_distance), no triangle below 1e-12 of the diagonal squared at
t in {0, .25, .5, .75, 1}, closed genus 0 and outward, at most the size."""

import math
import unittest

import numpy as np

from morph_addon import morphing as M
from morph_addon.morphing import resample

from . import nonstar_meshes as nm
from . import test_morph_meshes as meshes

FIDELITY = 0.01
AREA_BAR = 1e-12


def _unit(v, centre=(0.0, 0.0, 0.0)):
    d = np.asarray(v, float) - np.asarray(centre, float)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _diag(v):
    return float(np.linalg.norm(np.ptp(np.asarray(v, float), axis=0)))


def _volume(v, f):
    return float(np.einsum("ij,ij->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))) / 6


class _Check(unittest.TestCase):
    def check(self, label, objects, points, faces, size):
        """The bars of the module docstring for ``points[j]`` against ``objects[j]`` and
        between consecutive objects; prints sizes and distances."""
        self.assertEqual(faces.dtype, np.int64)
        self.assertLessEqual(len(faces), size, label)
        M.validate_closed_genus0(points[0], faces)
        dists = []
        for j, ((v, f), p) in enumerate(zip(objects, points)):
            self.assertEqual(p.shape, points[0].shape)
            self.assertEqual(p.dtype, np.float64)
            d = M.surface_distance(p, faces, v, f, samples=4000) / _diag(v)
            dists.append(d)
            self.assertLess(d, FIDELITY, f"{label}: object {j}")
            self.assertGreater(_volume(p, faces), 0.0, f"{label}: object {j}")
        mins = []
        for j in range(len(objects) - 1):
            diag = max(_diag(objects[j][0]), _diag(objects[j + 1][0]))
            for t in (0.0, 0.25, 0.5, 0.75, 1.0):
                rel = M.triangle_areas((1 - t) * points[j] + t * points[j + 1], faces) / diag ** 2
                mins.append(float(rel.min()))
                self.assertGreater(mins[-1], AREA_BAR, f"{label}: {j}->{j + 1} t={t}")
        print(f"\n[resampled {label}] inputs {[len(f) for _, f in objects]} triangles -> "
              f"{len(faces)} (size {size}); endpoint distance "
              f"{', '.join(f'{d:.1e}' for d in dists)} of the diagonal; smallest area / "
              f"diag^2 {min(mins):.1e}")


class TestResampledPairs(_Check):
    def test_sphere_against_rounded_cube(self):
        va, fa = meshes.uv_sphere(30, 60, radius=1.0, centre=(0.3, -0.2, 0.5))
        vb, fb = meshes.superellipsoid(6.0, 24, 50, scale=(1.0, 0.8, 1.3), rotation=0.4,
                                       centre=(-0.5, 0.2, 0.1))
        sa, sb = _unit(va, (0.3, -0.2, 0.5)), _unit(vb, (-0.5, 0.2, 0.1))
        (pa, pb), f = M.resampled_topology([va, vb], [fa, fb], [sa, sb])
        size = resample.default_size([len(fa), len(fb)])
        self.assertEqual(size, 2 * max(len(fa), len(fb)))
        self.check("sphere-rounded cube", [(va, fa), (vb, fb)], [pa, pb], f, size)
        # the larger object is the base: its vertices are the first rows, exactly
        np.testing.assert_array_equal(pa[:len(va)], va)
        # far below the exact overlay
        overlay = M.overlay_estimate(sa, fa, sb, fb)
        self.assertLess(len(f), overlay / 3)

    def test_cone_against_superellipsoid_at_chosen_sizes(self):
        va, fa = meshes.cone(radius=0.6, height=2.0, seg=36, rings=10)
        vb, fb = meshes.superellipsoid(4.0, 30, 60, scale=(0.7, 0.7, 1.2))
        sa, sb = _unit(va, (0, 0, 0.5)), _unit(vb)
        sizes = []
        for size in (2 * len(fb), 3 * len(fb)):
            (pa, pb), f = M.resampled_topology([va, vb], [fa, fb], [sa, sb], size=size)
            self.check(f"cone-superellipsoid {size}", [(va, fa), (vb, fb)], [pa, pb], f, size)
            sizes.append(len(f))
        self.assertLessEqual(sizes[0], sizes[1])

    def test_non_star_shaped_pair(self):
        """Sphere maps of very different shapes (a hand against a sphere), at twice the
        larger input."""
        (va, fa), (vb, fb) = nm.hand(), nm.sphere()
        sa, sb = M.sphere_map(va, fa), M.sphere_map(vb, fb)
        (pa, pb), f = M.resampled_topology([va, vb], [fa, fb], [sa, sb])
        self.check("hand-sphere", [(va, fa), (vb, fb)], [pa, pb], f,
                   2 * max(len(fa), len(fb)))

    def test_linked_vertices_become_one(self):
        va, fa = meshes.uv_sphere(16, 32)
        vb, fb = meshes.superellipsoid(4.0, 12, 24, scale=(0.7, 0.7, 1.2))
        sa, sb = _unit(va), _unit(vb)
        ia, ib = int(np.argmax(va[:, 2])), int(np.argmax(vb[:, 0]))
        sb_moved = sb.copy()
        # rotate B's map so that B's vertex ib lies at A's vertex ia (as a pull would)
        axis = np.cross(sb[ib], sa[ia])
        angle = math.atan2(np.linalg.norm(axis), float(sb[ib] @ sa[ia]))
        axis /= np.linalg.norm(axis)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rot = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
        sb_moved = sb @ rot.T
        (pa, pb), f = M.resampled_topology([va, vb], [fa, fb], [sa, sb_moved],
                                           links=[[(0, ia), (1, ib)]])
        row = np.flatnonzero((pa == va[ia]).all(axis=1))
        self.assertEqual(row.size, 1)
        np.testing.assert_array_equal(pb[row[0]], vb[ib])
        self.check("linked", [(va, fa), (vb, fb)], [pa, pb], f, 2 * len(fa))

    def test_float32_and_inputs_not_mutated(self):
        va, fa = meshes.uv_sphere(12, 24)
        vb, fb = meshes.superellipsoid(6.0, 12, 24)
        args = [va.astype(np.float32), vb.astype(np.float32)], [fa, fb], \
            [_unit(va).astype(np.float32), _unit(vb).astype(np.float32)]
        copies = [[a.copy() for a in group] for group in args]
        (pa, pb), f = M.resampled_topology(*args)
        for group, saved in zip(args, copies):
            for a, b in zip(group, saved):
                np.testing.assert_array_equal(a, b)
        self.check("float32", [(va, fa), (vb, fb)], [pa, pb], f, 2 * len(fa))

    def test_bad_input(self):
        va, fa = meshes.uv_sphere(8, 16)
        vb, fb = meshes.superellipsoid(6.0, 8, 16)
        sa, sb = _unit(va), _unit(vb)
        with self.assertRaisesRegex(ValueError, "^resampled_topology: size must be at least"):
            M.resampled_topology([va, vb], [fa, fb], [sa, sb], size=10)
        with self.assertRaisesRegex(ValueError, "two or more objects"):
            M.resampled_topology([va], [fa], [sa])
        with self.assertRaisesRegex(ValueError, "opposite handedness"):
            M.resampled_topology([va, vb], [fa, fb], [sa, sb * np.array([1, 1, -1])])
        bad = sb.copy()
        bad[fb[0, 0]] = -bad[fb[0, 0]]
        with self.assertRaisesRegex(ValueError, "fold-over"):
            M.resampled_topology([va, vb], [fa, fb], [sa, bad])
        with self.assertRaisesRegex(ValueError, "link"):
            M.resampled_topology([va, vb], [fa, fb], [sa, sb], links=[[(0, 0), (0, 1)]])
        torus_v, torus_f = meshes.torus()
        with self.assertRaisesRegex(ValueError, "mesh 2"):
            M.sphere_sequence([va, torus_v], [fa, torus_f])


class TestDefaultSizeFidelity(_Check):
    """At the default size (twice the larger input) the endpoints stay within 1% of the
    diagonal on pairs whose creases need repeated splits: a bent tube against the
    voxel-built U (sharp edges everywhere) and 5k-vertex helices against the rounded cube.
    The size is spent on the edges that stray most first, so the largest chord deviation
    found (``info["deviation"]``, at midpoints and quarter points) stays below 1% too;
    splitting every straying edge in turn ran out of size with 1.6% left on the U."""

    def pair(self, label, a, b):
        objects = [a, b]
        points, faces, info = M.sphere_sequence([v for v, _ in objects],
                                                [f for _, f in objects], topology="resampled")
        size = resample.default_size([len(f) for _, f in objects])
        self.assertEqual(info["size"], size)
        self.check(label, objects, points, faces, size)
        self.assertLess(info["deviation"], FIDELITY, label)
        for seed in (1, 2):
            for (v, f), p in zip(objects, points):
                self.assertLess(M.surface_distance(p, faces, v, f, samples=4000, seed=seed)
                                / _diag(v), FIDELITY, f"{label} seed {seed}")

    def test_bent_tube_against_u_block(self):
        self.pair("bent tube-U", nm.bent_tube(), nm.u_block())

    def test_helix_5k_against_rounded_cube(self):
        self.pair("helix 5k-rounded cube", nm.helix(seg=24, rings=200), nm.rounded_cube())

    def test_fine_helix_against_rounded_cube(self):
        """16 vertices a ring, 300 rings: long thin triangles, the size nearly all used."""
        self.pair("helix 16x300-rounded cube", nm.helix(seg=16, rings=300), nm.rounded_cube())


class TestSequences(_Check):
    def test_three_objects_one_topology(self):
        objects = [meshes.uv_sphere(20, 40), meshes.superellipsoid(6.0, 20, 40, scale=(1, .8, 1.3)),
                   meshes.cone(radius=0.6, height=2.0, seg=30, rings=8)]
        vs, fs = [v for v, _ in objects], [f for _, f in objects]
        points, faces, info = M.sphere_sequence(vs, fs)
        self.assertEqual(info["topology"], "resampled")
        self.assertEqual(info["triangles"], len(faces))
        self.assertEqual(len(points), 3)
        self.check("sequence of 3", objects, points, faces, info["size"])
        self.assertEqual(info["size"], sum(len(f) for f in fs))

    def test_non_star_sequence_with_features(self):
        objects = [nm.u_block(), nm.sphere(), meshes.superellipsoid(4.0, 16, 32)]
        vs, fs = [v for v, _ in objects], [f for _, f in objects]
        top = int(np.argmax(vs[0][:, 2]))
        features = [np.array([[top, int(np.argmax(v[:, 2]))]]) for v in vs[1:]]
        points, faces, info = M.sphere_sequence(vs, fs, features=features)
        self.check("U-sphere-superellipsoid", objects, points, faces, info["size"])
        # the feature vertices are one vertex of the common mesh
        row = np.flatnonzero((points[0] == vs[0][top]).all(axis=1))
        self.assertEqual(row.size, 1)
        for (v, _), p, pair in zip(objects[1:], points[1:], features):
            np.testing.assert_array_equal(p[row[0]], v[pair[0, 1]])

    def test_exact_overlay_takes_two(self):
        objects = [meshes.uv_sphere(8, 16), meshes.superellipsoid(6.0, 8, 16),
                   meshes.cone(seg=12, rings=4)]
        with self.assertRaisesRegex(ValueError, "exact overlay joins two objects"):
            M.sphere_sequence([v for v, _ in objects], [f for _, f in objects],
                              topology="exact")
        points, faces, info = M.sphere_sequence([v for v, _ in objects[:2]],
                                                [f for _, f in objects[:2]])
        self.assertEqual(info["topology"], "exact")     # small: auto takes the overlay
        np.testing.assert_array_equal(points[0][:len(objects[0][0])], objects[0][0])

    def test_correspond_with_the_resampled_topology(self):
        (va, fa), (vb, fb) = meshes.uv_sphere(16, 32), meshes.superellipsoid(6.0, 16, 32)
        pa, pb, f, used = M.correspond(va, fa, vb, fb, method="sphere",
                                       topology="resampled", size=1500)
        self.assertEqual(used, "sphere")
        self.check("correspond", [(va, fa), (vb, fb)], [pa, pb], f, 1500)


if __name__ == "__main__":
    unittest.main()
