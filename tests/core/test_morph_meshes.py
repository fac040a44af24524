# SPDX-License-Identifier: GPL-3.0-or-later
"""Test meshes for morph_addon.morphing (techniques §6), generated here with numpy.

Every generator returns ``(vertices (N, 3) float64, faces (F, 3) int64)``, closed and
oriented outward unless said otherwise. The tests at the end check the generators.
"""

import math
import unittest

import numpy as np


def _tube_faces(rings, seg, ring_offset=0):
    """Quads (two triangles) between ``rings`` consecutive rings of ``seg`` vertices."""
    i, j = np.meshgrid(np.arange(rings - 1), np.arange(seg), indexing="ij")
    a = ring_offset + i * seg + j
    b = ring_offset + i * seg + (j + 1) % seg
    c = ring_offset + (i + 1) * seg + (j + 1) % seg
    d = ring_offset + (i + 1) * seg + j
    return np.concatenate((np.stack((a, b, c), -1).reshape(-1, 3),
                           np.stack((a, c, d), -1).reshape(-1, 3)))


def revolve(radius, z, seg=48, bottom="flat", top="flat"):
    """A closed surface of revolution about z: profile ``radius[k]`` at height ``z[k]``
    (increasing), ``seg`` vertices per ring. An end is "flat" (a cap centre vertex at the end
    ring's height) or "apex" (the end ring is replaced by a single vertex on the axis)."""
    radius, z = np.asarray(radius, float), np.asarray(z, float)
    lo = 1 if bottom == "apex" else 0
    hi = len(z) - 1 if top == "apex" else len(z)
    th = 2 * math.pi * np.arange(seg) / seg
    rr, zz = radius[lo:hi], z[lo:hi]
    rings = len(rr)
    ring = np.stack((np.outer(rr, np.cos(th)).ravel(), np.outer(rr, np.sin(th)).ravel(),
                     np.repeat(zz, seg)), axis=1)
    bot = np.array([[0.0, 0.0, z[0]]])
    tp = np.array([[0.0, 0.0, z[-1]]])
    v = np.concatenate((ring, bot, tp))
    nb, nt = rings * seg, rings * seg + 1
    j = np.arange(seg)
    faces = [_tube_faces(rings, seg),
             np.stack((np.full(seg, nb), (j + 1) % seg, j), 1),
             np.stack((np.full(seg, nt), (rings - 1) * seg + j,
                       (rings - 1) * seg + (j + 1) % seg), 1)]
    return v, np.concatenate(faces).astype(np.int64)


def uv_sphere(lat=24, lon=48, radius=1.0, centre=(0.0, 0.0, 0.0)):
    """A UV sphere: ``lat - 1`` rings of ``lon`` vertices and two poles."""
    phi = math.pi * np.arange(lat + 1) / lat
    v, f = revolve(np.sin(phi), -np.cos(phi), lon, "apex", "apex")
    return v * radius + np.asarray(centre, float), f


def superellipsoid(power=6.0, lat=48, lon=96, scale=(1.0, 1.0, 1.0), rotation=0.0,
                   centre=(0.0, 0.0, 0.0)):
    """A rounded cube ``|x|^p + |y|^p + |z|^p = 1`` (radial graph of a UV sphere), scaled,
    rotated about z by ``rotation`` and moved."""
    d, f = uv_sphere(lat, lon)
    r = np.sum(np.abs(d) ** power, axis=1) ** (-1.0 / power)
    v = d * r[:, None] * np.asarray(scale, float)
    c, s = math.cos(rotation), math.sin(rotation)
    v = v @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return v + np.asarray(centre, float), f


def cylinder(radius=0.5, height=2.0, seg=48, rings=8):
    """A capped cylinder about z from ``-height/2`` to ``height/2``."""
    z = np.linspace(-height / 2, height / 2, rings + 1)
    return revolve(np.full(rings + 1, radius), z, seg)


def vase(height=2.5, seg=40, rings=30):
    """A vase of revolution (flat bottom and top) with a bulge and a neck."""
    z = np.linspace(0.0, height, rings + 1)
    s = z / height
    r = 0.35 + 0.3 * np.sin(math.pi * s) ** 2 - 0.12 * s + 0.08 * np.sin(3 * math.pi * s)
    return revolve(r, z, seg)


def cone(radius=0.6, height=2.0, seg=36, rings=10):
    """A cone: flat bottom of ``radius``, apex at the top."""
    z = np.linspace(0.0, height, rings + 1)
    return revolve(radius * (1 - z / height), z, seg, "flat", "apex")


def torus(major=1.0, minor=0.35, n_major=40, n_minor=20):
    """A genus-1 torus about z."""
    u = 2 * math.pi * np.arange(n_major) / n_major
    w = 2 * math.pi * np.arange(n_minor) / n_minor
    uu, ww = np.meshgrid(u, w, indexing="ij")
    r = major + minor * np.cos(ww)
    v = np.stack((r * np.cos(uu), r * np.sin(uu), minor * np.sin(ww)), -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    a = i * n_minor + j
    b = ((i + 1) % n_major) * n_minor + j
    c = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
    d = i * n_minor + (j + 1) % n_minor
    f = np.concatenate((np.stack((a, b, c), -1).reshape(-1, 3),
                        np.stack((a, c, d), -1).reshape(-1, 3)))
    return v, f.astype(np.int64)


# A U-shaped outline (counter-clockwise) made of three boxes: two arms and a bottom bar,
# split into three convex quads.
_U_OUTLINE = np.array([[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]], float)
_U_QUADS = [(0, 1, 4, 5), (1, 2, 3, 4), (0, 5, 6, 7)]


def u_shape(depth=1.0):
    """A U made of three boxes (a prism over a U outline); closed, genus 0, not star-shaped."""
    n = len(_U_OUTLINE)
    v = np.concatenate((np.c_[_U_OUTLINE, np.zeros(n)], np.c_[_U_OUTLINE, np.full(n, depth)]))
    tris = [(q[0], q[1], q[2]) for q in _U_QUADS] + [(q[0], q[2], q[3]) for q in _U_QUADS]
    f = [(c + n, b + n, a + n)[::-1] for a, b, c in tris]     # top, counter-clockwise
    f += [(c, b, a) for a, b, c in tris]                       # bottom, reversed
    for i in range(n):
        j = (i + 1) % n
        f += [(i, j, j + n), (i, j + n, i + n)]
    return v, np.array(f, dtype=np.int64)


def open_sphere():
    """A UV sphere with one face removed (open: three boundary edges)."""
    v, f = uv_sphere(12, 24)
    return v, f[1:]


def triangle_areas(v, f):
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                axis=1)


def signed_volume(v, f):
    return float(np.einsum("ij,ij->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))) / 6


def diagonal(v):
    return float(np.linalg.norm(np.ptp(v, axis=0)))


class TestGenerators(unittest.TestCase):
    """The generated meshes are closed, consistently oriented outward and non-degenerate."""

    def check(self, mesh, volume=None):
        v, f = mesh
        a = f.reshape(-1)
        b = f[:, [1, 2, 0]].reshape(-1)
        directed = set(zip(a.tolist(), b.tolist()))
        self.assertEqual(len(directed), a.size)                        # no repeated half-edge
        self.assertTrue(all((y, x) in directed for x, y in directed))  # closed, oriented
        self.assertGreater(triangle_areas(v, f).min(), 0.0)
        self.assertGreater(signed_volume(v, f), 0.0)
        if volume is not None:
            self.assertAlmostEqual(signed_volume(v, f), volume, delta=0.04 * volume)

    def test_meshes(self):
        self.check(uv_sphere(40, 80), 4 / 3 * math.pi)
        self.check(cylinder(), math.pi * 0.25 * 2.0)
        self.check(vase())
        self.check(cone(), math.pi * 0.36 * 2.0 / 3)
        self.check(torus(), 2 * math.pi ** 2 * 1.0 * 0.35 ** 2)
        self.check(u_shape(), 7.0)
        self.check(superellipsoid())


if __name__ == "__main__":
    unittest.main()
