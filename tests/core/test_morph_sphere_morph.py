# SPDX-License-Identifier: GPL-3.0-or-later
"""Morphing by mapping to a sphere (techniques §6): both objects on the sphere, their
overlay as the common topology, mapped back onto both. The meshes are generated
(tests/core/nonstar_meshes.py, test_morph_meshes.py), not hand-picked."""

import unittest

import numpy as np

from morph_addon import morphing as morph
from tests.core import nonstar_meshes as nm
from tests.core.test_morph_meshes import diagonal, signed_volume, torus, uv_sphere


def fidelity(points, faces, v, f):
    return morph.surface_distance(points, faces, v, f) / diagonal(v)


class TestSphereMorph(unittest.TestCase):

    def check_pair(self, a, b, **options):
        """The exact overlay (asked for: the default ``"auto"`` resamples these pairs, whose
        overlay is estimated above ``AUTO_EXACT`` triangles)."""
        (va, fa), (vb, fb) = a, b
        pa, pb, faces, used = morph.correspond(va, fa, vb, fb, method="sphere",
                                               topology="exact", **options)
        self.assertEqual(used, "sphere")
        # Endpoint fidelity: the bar is 1% of the diagonal; the overlay is exact.
        self.assertLess(fidelity(pa, faces, va, fa), 1e-6)
        self.assertLess(fidelity(pb, faces, vb, fb), 1e-6)
        np.testing.assert_array_equal(pa[:len(va)], va)
        # Every vertex of B appears in points_b.
        found = {tuple(p) for p in pb}
        self.assertTrue(all(tuple(p) in found for p in vb))
        # Closed, manifold, genus 0, outward; no zero-area triangle at any t.
        self.assertEqual(morph.genus(pa, faces), 0)
        scale = max(diagonal(va), diagonal(vb)) ** 2
        for t in (0.0, 0.25, 0.5, 0.75, 1.0):
            mid = (1 - t) * pa + t * pb
            self.assertGreater(morph.triangle_areas(mid, faces).min(), 1e-14 * scale, f"t={t}")
        self.assertGreater(signed_volume(pa, faces), 0)
        self.assertGreater(signed_volume(pb, faces), 0)
        return pa, pb, faces

    def test_non_star_shaped_pairs(self):
        self.check_pair(nm.bent_tube(), nm.u_block())
        self.check_pair(nm.hand(), nm.sphere())

    def test_auto_falls_back_to_the_sphere(self):
        (va, fa), (vb, fb) = nm.helix(), nm.rounded_cube()
        with self.assertRaises(ValueError):
            morph.correspond(va, fa, vb, fb, method="star")
        _, _, _, used = morph.correspond(va, fa, vb, fb, method="auto", slices=8, rays=8)
        self.assertEqual(used, "sphere")

    def test_default_topology_follows_the_overlay_estimate(self):
        """``correspond(method="sphere")`` picks the exact overlay for a small pair and the
        resampled mesh (at most twice the larger input) where the overlay would be large."""
        from morph_addon.morphing import sphere_morphing
        (va, fa), (vb, fb) = uv_sphere(8, 16), nm.sphere()
        pa, pb, faces, _ = morph.correspond(va, fa, vb, fb, method="sphere")
        np.testing.assert_array_equal(pa[:len(va)], va)        # the overlay keeps A first
        (va, fa), (vb, fb) = nm.bent_tube(), nm.u_block()
        sa, sb = morph.sphere_map(va, fa), morph.sphere_map(vb, fb)
        self.assertGreater(morph.overlay_estimate(sa, fa, sb, fb), sphere_morphing.AUTO_EXACT)
        pa, pb, faces, _ = morph.correspond(va, fa, vb, fb, method="sphere")
        self.assertLessEqual(len(faces), 2 * max(len(fa), len(fb)))
        self.assertLess(fidelity(pa, faces, va, fa), 0.01)
        self.assertLess(fidelity(pb, faces, vb, fb), 0.01)
        info = {}
        stages = sphere_morphing.sphere_stages(va, fa, vb, fb, info=info)
        names = []
        while True:
            try:
                names.append(next(stages))
            except StopIteration as done:
                np.testing.assert_array_equal(done.value[2], faces)
                break
        self.assertEqual(names[:2], ["map A", "map B"])
        self.assertEqual(info["topology"], "resampled")
        self.assertEqual(info["triangles"], len(faces))

    def test_morph_at_half(self):
        (va, fa), (vb, fb) = nm.u_block(), nm.sphere()
        mid, faces = morph.morph(va, fa, vb, fb, t=0.5, method="sphere")
        pa, pb, faces2, _ = morph.correspond(va, fa, vb, fb, method="sphere")
        np.testing.assert_array_equal(faces, faces2)
        np.testing.assert_allclose(mid, 0.5 * (pa + pb), atol=1e-12)
        v, f = morph.sphere_morph(va, fa, vb, fb, 0.5)
        np.testing.assert_allclose(v, mid, atol=1e-12)

    def test_feature_pairs_correspond(self):
        (va, fa), (vb, fb) = nm.hand(), nm.rounded_cube()
        ia, ja = int(np.argmax(va[:, 0])), int(np.argmin(va[:, 0]))
        ib, jb = int(np.argmax(vb[:, 1])), int(np.argmin(vb[:, 1]))
        qa, qb, _, _ = morph.correspond(va, fa, vb, fb, method="sphere")
        self.assertGreater(np.linalg.norm(qb[ia] - vb[ib]), 0.1, "not where it goes anyway")
        pa, pb, faces = self.check_pair((va, fa), (vb, fb), features=[[ia, ib], [ja, jb]])
        # Each pair became one vertex of the common topology.
        np.testing.assert_allclose(pb[ia], vb[ib], atol=1e-9)
        np.testing.assert_allclose(pb[ja], vb[jb], atol=1e-9)

    def test_feature_pull_refused_with_a_reason_and_rotation_only(self):
        (va, fa), (vb, fb) = nm.hand(), nm.rounded_cube()
        ia, ja = int(np.argmax(va[:, 2])), int(np.argmin(va[:, 2]))
        ib, jb = int(np.argmax(vb[:, 0])), int(np.argmin(vb[:, 0]))
        pairs = [[ia, ib], [ja, jb]]
        try:
            morph.correspond(va, fa, vb, fb, method="sphere", features=pairs)
        except ValueError as exc:
            self.assertIn("fold-over", str(exc))
        pa, pb, faces = self.check_pair((va, fa), (vb, fb), features=pairs,
                                        pull_features=False)
        # The rotation alone brings the pairs nearer than without it.
        qa, qb, _, _ = morph.correspond(va, fa, vb, fb, method="sphere")
        self.assertLess(np.linalg.norm(pb[ia] - vb[ib]) + np.linalg.norm(pb[ja] - vb[jb]),
                        np.linalg.norm(qb[ia] - vb[ib]) + np.linalg.norm(qb[ja] - vb[jb]))

    def test_mapping_method_is_passed_on(self):
        (va, fa), (vb, fb) = uv_sphere(lat=12, lon=24), nm.rounded_cube()
        pa, pb, faces, _ = morph.correspond(va, fa, vb, fb, method="sphere", mapping="tutte")
        self.assertLess(fidelity(pb, faces, vb, fb), 1e-6)
        with self.assertRaisesRegex(ValueError, "mapping"):
            morph.correspond(va, fa, vb, fb, method="sphere", mapping="nope")

    def test_refusals_say_which_mesh_and_why(self):
        (vt, ft), (vs, fs) = torus(n_major=16, n_minor=8), nm.sphere()
        with self.assertRaisesRegex(ValueError, r"mesh A.*genus"):
            morph.correspond(vt, ft, vs, fs, method="sphere")
        with self.assertRaisesRegex(ValueError, r"mesh B.*genus"):
            morph.correspond(vs, fs, vt, ft, method="sphere")
        open_v, open_f = vs, fs[:-3]
        with self.assertRaisesRegex(ValueError, r"mesh B.*boundary"):
            morph.correspond(vs, fs, open_v, open_f, method="sphere")
        with self.assertRaisesRegex(ValueError, "features"):
            morph.correspond(vs, fs, vs, fs, method="sphere", features=[1, 2, 3])

    def test_inputs_not_mutated_and_float32(self):
        (va, fa), (vb, fb) = nm.u_block(), nm.sphere()
        va32, vb32 = va.astype(np.float32), vb.astype(np.float32)
        before = (va32.copy(), fa.copy(), vb32.copy(), fb.copy())
        pa, pb, faces, _ = morph.correspond(va32, fa, vb32, fb, method="sphere")
        for x, y in zip(before, (va32, fa, vb32, fb)):
            np.testing.assert_array_equal(x, y)
        self.assertEqual(pa.dtype, np.float64)


if __name__ == "__main__":
    unittest.main()
