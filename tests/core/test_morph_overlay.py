# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.morphing.overlay: the common topology of two sphere-mapped meshes
(techniques §6, "Mapping to a sphere").

The sphere maps are made here from star-shaped test meshes by central projection
``normalize(v - centre)`` (fold-over free), or are the unit directions of (perturbed)
icospheres.
"""

import math
import unittest

import numpy as np

from morph_addon import morphing as M
from morph_addon.morphing import overlay

from . import test_morph_meshes as meshes

AREA_BAR = 1e-12        # smallest triangle area accepted, relative to diagonal^2
FIDELITY = 1e-9         # endpoint surface distance accepted, relative to the diagonal


def _unit(v, centre=(0.0, 0.0, 0.0)):
    d = np.asarray(v, float) - np.asarray(centre, float)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _rotation(axis, angle):
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _perturbed_icosphere(level, seed, amount=0.25):
    """An icosphere whose directions are moved at random by up to ~``amount`` of an edge
    (still fold-over free, asserted) and whose radii vary in [1, 1.2]: ``(v, f, sphere)``."""
    d, f = M.sphere_directions(level)
    rng = np.random.default_rng(seed)
    edge = np.linalg.norm(d[f[0, 0]] - d[f[0, 1]])
    s = _unit(d + amount * edge * rng.normal(size=d.shape) / math.sqrt(3))
    det = np.einsum("ij,ij->i", s[f[:, 0]], np.cross(s[f[:, 1]], s[f[:, 2]]))
    assert (det > 0).all()
    return s * (1.0 + 0.2 * rng.random(len(s)))[:, None], f, s


def _volume(v, f):
    return float(np.einsum("ij,ij->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))) / 6


def _rows(a):
    return {tuple(r) for r in np.asarray(a, np.float64).tolist()}


class _Check(unittest.TestCase):
    def check(self, label, va, fa, sa, vb, fb, sb):
        """Run common_topology and check everything the overlay promises; returns
        ``(points_a, points_b, faces)`` and prints the area distribution."""
        pa, pb, f = overlay.common_topology(va, fa, sa, vb, fb, sb)
        va64, vb64 = np.asarray(va, np.float64), np.asarray(vb, np.float64)
        na = len(va64)
        self.assertEqual(pa.dtype, np.float64)
        self.assertEqual(pb.dtype, np.float64)
        self.assertEqual(f.dtype, np.int64)
        self.assertEqual(pa.shape, pb.shape)
        self.assertEqual(f.shape[1], 3)
        # every original vertex appears exactly: A's as the first rows, B's somewhere
        self.assertTrue(np.array_equal(pa[:na], va64))
        self.assertTrue(_rows(vb64) <= _rows(pb))
        # closed, manifold, connected, consistently oriented, genus 0, outward
        M.validate_closed_genus0(pa, f)
        for t in (0.0, 0.5, 1.0):
            self.assertGreater(_volume((1 - t) * pa + t * pb, f), 0.0, f"{label}: t={t}")
        # each endpoint reproduces its object: on its surface, covering it once
        diag_a = np.linalg.norm(np.ptp(va64, axis=0))
        diag_b = np.linalg.norm(np.ptp(vb64, axis=0))
        dist_a = M.surface_distance(pa, f, va64, fa, samples=2000) / diag_a
        dist_b = M.surface_distance(pb, f, vb64, fb, samples=2000) / diag_b
        self.assertLess(dist_a, FIDELITY, label)
        self.assertLess(dist_b, FIDELITY, label)
        area_a, area_b = M.triangle_areas(va64, fa).sum(), M.triangle_areas(vb64, fb).sum()
        self.assertAlmostEqual(M.triangle_areas(pa, f).sum() / area_a, 1.0, delta=1e-9)
        self.assertAlmostEqual(M.triangle_areas(pb, f).sum() / area_b, 1.0, delta=1e-9)
        # no degenerate triangle at the endpoints nor in between
        diag = max(diag_a, diag_b)
        mins = []
        for t in (0.0, 0.25, 0.5, 0.75, 1.0):
            rel = M.triangle_areas((1 - t) * pa + t * pb, f) / diag ** 2
            mins.append(float(rel.min()))
            self.assertGreater(mins[-1], AREA_BAR, f"{label}: t={t}")
        rel = M.triangle_areas(0.5 * (pa + pb), f) / diag ** 2
        print(f"\n[overlay {label}] A {na} + B {len(vb64)} vertices -> K {len(pa)}, T {len(f)}"
              f"; endpoint distance {dist_a:.1e} / {dist_b:.1e}; smallest "
              f"area / diag^2 at t=0,.25,.5,.75,1: {', '.join(f'{m:.1e}' for m in mins)}; "
              f"at t=.5 quantiles 0.1% {np.quantile(rel, 1e-3):.1e}, 1% "
              f"{np.quantile(rel, 1e-2):.1e}, median {np.median(rel):.1e}")
        return pa, pb, f


class TestEndpointFidelity(_Check):
    def test_sphere_to_rounded_cube(self):
        va, fa = meshes.uv_sphere(30, 60, radius=1.0, centre=(0.3, -0.2, 0.5))
        vb, fb = meshes.superellipsoid(6.0, 24, 50, scale=(1.0, 0.8, 1.3), rotation=0.4,
                                       centre=(-0.5, 0.2, 0.1))
        self.check("sphere-rounded cube", va, fa, _unit(va, (0.3, -0.2, 0.5)), vb, fb,
                   _unit(vb, (-0.5, 0.2, 0.1)))

    def test_cone_to_superellipsoid(self):
        va, fa = meshes.cone(radius=0.6, height=2.0, seg=36, rings=10)
        vb, fb = meshes.superellipsoid(4.0, 30, 60, scale=(0.7, 0.7, 1.2))
        self.check("cone-superellipsoid", va, fa, _unit(va, (0, 0, 0.5)), vb, fb, _unit(vb))

    def test_perturbed_icosphere_to_uv_sphere(self):
        va, fa, sa = _perturbed_icosphere(3, seed=7)
        vb, fb = meshes.uv_sphere(20, 40, radius=2.0)
        self.check("perturbed icosphere-uv sphere", va, fa, sa, vb, fb, _unit(vb))

    def test_two_perturbed_icospheres(self):
        va, fa, sa = _perturbed_icosphere(3, seed=1)
        vb, fb, sb = _perturbed_icosphere(2, seed=2, amount=0.3)
        self.check("perturbed icospheres", va, fa, sa, vb, fb, sb)

    def test_dense_against_coarse(self):
        """Sphere triangles of very different sizes: a tetrahedron (each of its triangles a
        quarter of the sphere) against a dense UV sphere."""
        tv = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
        tf = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
        va, fa = meshes.uv_sphere(40, 80)
        self.check("uv sphere-tetrahedron", va, fa, _unit(va), tv, tf,
                   _unit(tv) @ _rotation((0, 1, 0), 0.2).T)


class TestSameMeshes(_Check):
    def test_identical_meshes(self):
        v, f = meshes.superellipsoid(5.0, 16, 32)
        pa, pb, tris = self.check("identical", v, f, _unit(v), v * 1.5, f, _unit(v))
        self.assertEqual(len(pa), len(v))                     # nothing added
        self.assertTrue(np.array_equal(pb, v * 1.5))
        canon = lambda t: {tuple(np.roll(r, -int(np.argmin(r)))) for r in t.tolist()}
        self.assertEqual(canon(tris), canon(f))

    def test_rotated_on_the_sphere(self):
        va, fa, sa = _perturbed_icosphere(3, seed=3)
        vb = va * (1.0 + 0.1 * np.sin(3 * va[:, :1]))
        for angle in (0.7, 0.05, 1e-3):
            rot = _rotation((1.0, 2.0, 0.5), angle)
            self.check(f"rotated by {angle:g}", va, fa, sa, vb, fa, sa @ rot.T)

    def test_nearly_coincident_vertices_merge(self):
        """A rotation far below the snapping tolerance merges every vertex pair."""
        v, f = meshes.uv_sphere(16, 32)
        s = _unit(v)
        pa, pb, tris = self.check("rotated by 1e-9", v, f, s, v * 2.0, f,
                                  s @ _rotation((0.3, 1.0, 0.2), 1e-9).T)
        self.assertEqual(len(pa), len(v))
        self.assertTrue(np.array_equal(pb, v * 2.0))


class TestDegenerateCases(_Check):
    def test_b_vertices_at_a_vertices_and_on_a_edges(self):
        """Icosphere level 2 against level 3: every A vertex is a B vertex, every other B
        vertex the midpoint of an A edge (on it exactly), half of B's edges lie along A's
        (collinear arcs); the overlay is B's mesh itself."""
        d2, f2 = M.sphere_directions(2)
        d3, f3 = M.sphere_directions(3)
        pa, pb, tris = self.check("icosphere 2-3", d2 * 1.3, f2, d2,
                                  d3 * (1.0 + 0.2 * d3[:, :1]), f3, d3)
        self.assertEqual(len(pa), len(d3))
        self.assertEqual(len(tris), len(f3))

    def test_b_vertex_exactly_at_one_a_vertex(self):
        """One B vertex put exactly at an A vertex (and one exactly on an A edge), the rest in
        general position."""
        va, fa, sa = _perturbed_icosphere(2, seed=11)
        vb, fb, sb = _perturbed_icosphere(2, seed=12)
        sb = sb @ _rotation((1, 0, 1), 0.3).T
        at = int(np.argmin(np.linalg.norm(sb - sa[40], axis=1)))
        sb[at] = sa[40]                                    # exactly at A's vertex 40
        edges = M.edges(fa)
        mids = _unit(sa[edges[:, 0]] + sa[edges[:, 1]])
        gap = np.linalg.norm(sb[:, None, :] - mids[None], axis=2)
        gap[at] = np.inf
        on, edge = np.unravel_index(np.argmin(gap), gap.shape)
        sb[on] = mids[edge]                                # exactly on an A edge
        det = np.einsum("ij,ij->i", sb[fb[:, 0]], np.cross(sb[fb[:, 1]], sb[fb[:, 2]]))
        self.assertTrue((det > 0).all())          # still a valid map
        pa, pb, _ = self.check("vertex at vertex", va, fa, sa, vb, fb, sb)
        self.assertTrue(np.array_equal(pb[40], vb[at]))    # merged into A's vertex 40
        self.assertEqual(len(pa), len(np.unique(np.round(pa, 12), axis=0)))

    def test_b_vertices_on_a_edges(self):
        """UV spheres of 12 and 24 latitudes, 24 longitudes: B's odd rings lie on A's meridian
        edges and B's meridians along A's."""
        va, fa = meshes.uv_sphere(12, 24)
        vb, fb = meshes.uv_sphere(24, 24, radius=1.5)
        self.check("uv 12-24 latitudes", va, fa, _unit(va), vb, fb, _unit(vb))

    def test_b_edges_through_a_vertices(self):
        """UV spheres of 12 and 11 latitudes: A's ring vertices lie on B's meridian edges,
        the meridians overlap (collinear arcs), only the poles coincide."""
        va, fa = meshes.uv_sphere(12, 24)
        vb, fb = meshes.uv_sphere(11, 24, radius=0.5)
        self.check("uv 12-11 latitudes", va, fa, _unit(va), vb, fb, _unit(vb))

    def test_half_step_longitudes(self):
        """B's meridians half-way between A's, all rings at A's latitudes: every B ring vertex
        on A's latitude circle, the equator's on A's equator edges."""
        va, fa = meshes.uv_sphere(12, 24)
        s = _unit(va)
        rot = _rotation((0, 0, 1), math.pi / 24)
        self.check("half-step longitudes", va, fa, s, va @ rot.T, fa, s @ rot.T)

    def test_mirrored_maps(self):
        """Both maps mirrored (every spherical triangle negative) are accepted and the result
        is outward; one mirrored map against a direct one is refused."""
        va, fa = meshes.uv_sphere(10, 20)
        vb, fb = meshes.superellipsoid(4.0, 12, 26)
        mirror = np.array([-1.0, 1.0, 1.0])
        self.check("mirrored", va, fa, _unit(va) * mirror, vb, fb, _unit(vb) * mirror)
        with self.assertRaisesRegex(ValueError, "^common_topology: .*handedness"):
            overlay.common_topology(va, fa, _unit(va) * mirror, vb, fb, _unit(vb))


class TestInput(unittest.TestCase):
    def setUp(self):
        self.va, self.fa = meshes.uv_sphere(8, 16)
        self.sa = _unit(self.va)
        self.vb, self.fb = meshes.superellipsoid(4.0, 8, 18)
        self.sb = _unit(self.vb)

    def call(self, **change):
        args = dict(vertices_a=self.va, faces_a=self.fa, sphere_a=self.sa,
                    vertices_b=self.vb, faces_b=self.fb, sphere_b=self.sb)
        args.update(change)
        return overlay.common_topology(**args)

    def test_float32_accepted(self):
        pa64, pb64, f64 = self.call()
        pa, pb, f = self.call(vertices_a=self.va.astype(np.float32),
                              sphere_a=self.sa.astype(np.float32),
                              vertices_b=self.vb.astype(np.float32),
                              sphere_b=self.sb.astype(np.float32))
        self.assertEqual(pa.dtype, np.float64)
        self.assertTrue(np.array_equal(pa[:len(self.va)], self.va.astype(np.float32)))
        va32 = self.va.astype(np.float32).astype(np.float64)
        diag = np.linalg.norm(np.ptp(va32, axis=0))
        self.assertLess(M.surface_distance(pa, f, va32, self.fa) / diag, FIDELITY)
        M.validate_closed_genus0(pa, f)
        self.assertLess(abs(len(pa) - len(pa64)), 0.05 * len(pa64))

    def test_inputs_not_mutated(self):
        arrays = [self.va, self.fa, self.sa, self.vb, self.fb, self.sb]
        copies = [a.copy() for a in arrays]
        for a in arrays:
            a.setflags(write=False)
        self.call()
        for a, c in zip(arrays, copies):
            self.assertTrue(np.array_equal(a, c))

    def test_inward_faces_made_outward(self):
        pa, pb, f = self.call(faces_a=self.fa[:, ::-1], faces_b=self.fb[:, ::-1])
        self.assertGreater(_volume(pa, f), 0.0)
        self.assertGreater(_volume(pb, f), 0.0)

    def test_bad_input(self):
        swapped = self.sa.copy()
        i, j = self.fa[3, 0], self.fa[3, 1]
        swapped[[i, j]] = swapped[[j, i]]
        nan = self.sb.copy()
        nan[4, 1] = np.nan
        loose_v = np.vstack((self.va, [[5.0, 5.0, 5.0]]))
        flipped = self.fa.copy()
        flipped[0] = flipped[0, ::-1]
        cases = [
            (dict(sphere_a=self.sa[:, :2]), "sphere_a must have shape"),
            (dict(sphere_a=self.sa[:-1]), "sphere_a must have one point per vertex"),
            (dict(sphere_b=self.sb * 2.0), "sphere_b must hold unit vectors"),
            (dict(sphere_b=nan), "sphere_b contains NaN"),
            (dict(sphere_a=np.full_like(self.sa, 1e300)), "unit vectors"),
            (dict(sphere_a="abc"), "sphere_a"),
            (dict(sphere_a=swapped), "sphere_a has .* fold-over"),
            (dict(sphere_b=np.tile([[0.0, 0.0, 1.0]], (len(self.sb), 1))), "fold-over"),
            (dict(faces_a=self.fa[1:]), "mesh A is open"),
            (dict(faces_b=self.fb + len(self.vb)), "faces contains vertex indices outside"),
            (dict(faces_a=flipped), "not consistently oriented"),
            (dict(vertices_a=loose_v, sphere_a=_unit(loose_v)), "loose vertices"),
            (dict(vertices_b=self.vb[:, :2]), "vertices must have shape"),
            (dict(faces_b=self.fb.astype(float)), "integer array"),
        ]
        for change, message in cases:
            with self.subTest(change=list(change)):
                with self.assertRaisesRegex(ValueError, "^common_topology: .*" + message):
                    self.call(**change)


class TestFigures(_Check):
    def test_two_to_three_thousand_vertices(self):
        """Two ~2.5k vertex meshes, maps turned against each other: the full checks of
        ``check`` (exact endpoints, closed genus 0, no degenerate triangle at any t) and the
        size of the overlay against the estimate from the crossings."""
        va, fa = meshes.uv_sphere(35, 70)
        vb, fb = meshes.superellipsoid(6.0, 35, 72, scale=(1.0, 0.8, 1.3), rotation=0.4)
        sa, sb = _unit(va), _unit(vb) @ _rotation((1, 2, 3), 0.7).T
        pa, pb, f = self.check("2.5k-2.5k", va, fa, sa, vb, fb, sb)
        # every vertex of both, plus the crossings: more than the inputs together
        self.assertGreaterEqual(len(pa), len(va) + len(vb) - 2 * len(va) // 10)
        self.assertGreater(len(f), len(fa) + len(fb))
        self.assertEqual(len(f), 2 * len(pa) - 4)
        estimate = M.overlay_estimate(sa, fa, sb, fb)
        self.assertLess(abs(estimate - len(f)) / len(f), 0.25,
                        f"estimate {estimate}, overlay {len(f)}")


if __name__ == "__main__":
    unittest.main()
