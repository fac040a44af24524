# SPDX-License-Identifier: GPL-3.0-or-later
"""Genus-0 test meshes that are not star-shaped (techniques §6, mapping to a sphere),
plus convex ones, generated with numpy.

Every generator returns ``(vertices (N, 3) float64, faces (F, 3) int64)``: a closed, manifold,
connected, genus-0 triangle mesh oriented outward (positive signed volume).

* :func:`bent_tube` - a capped tube along a circular arc (half a circle by default);
* :func:`helix` - a capped tube along a helix of two and a half turns;
* :func:`u_block` - a U made of three boxes, voxel-built with square faces;
* :func:`hand` - a palm block with four fingers and a thumb, voxel-built;
* :func:`sphere` and :func:`rounded_cube` - convex ones (from :mod:`.test_morph_meshes`).

The default sizes have about 2-3k vertices; :func:`helix_20k` has about 20k (benchmark).
``NONSTAR`` and ``CONVEX`` map names to zero-argument generators.
"""

import math

import numpy as np

from . import test_morph_meshes as meshes


def _outward(v, f):
    """Faces flipped if needed so that the signed volume is positive."""
    volume = float(np.einsum("ij,ij->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])))
    return f if volume > 0 else f[:, ::-1].copy()


def _frames(path):
    """Unit tangents and parallel-transported normals / binormals along a polyline."""
    t = np.gradient(path, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    n = np.empty_like(t)
    seed = np.eye(3)[int(np.argmin(np.abs(t[0])))]
    n[0] = seed - (seed @ t[0]) * t[0]
    n[0] /= np.linalg.norm(n[0])
    for k in range(1, len(t)):
        m = n[k - 1] - (n[k - 1] @ t[k]) * t[k]
        n[k] = m / np.linalg.norm(m)
    return t, n, np.cross(t, n)


def sweep(path, radius, seg=16, cap_rings=4):
    """A tube of ``radius`` swept along ``path`` ``(R, 3)`` (``seg`` vertices per ring) with a
    rounded (hemispherical) cap of ``cap_rings`` rings and an apex vertex at each end."""
    path = np.asarray(path, float)
    t, n, b = _frames(path)
    phi = 0.5 * math.pi * np.arange(1, cap_rings + 1) / (cap_rings + 1)   # from the apex
    # ring centres, radii and frames: start cap, the path, end cap
    centres = np.concatenate((path[0] - np.outer(radius * np.cos(phi), t[0]), path,
                              path[-1] + np.outer(radius * np.cos(phi[::-1]), t[-1])))
    radii = np.concatenate((radius * np.sin(phi), np.full(len(path), radius),
                            radius * np.sin(phi[::-1])))
    nn = np.concatenate((np.repeat(n[:1], cap_rings, 0), n, np.repeat(n[-1:], cap_rings, 0)))
    bb = np.concatenate((np.repeat(b[:1], cap_rings, 0), b, np.repeat(b[-1:], cap_rings, 0)))
    th = 2 * math.pi * np.arange(seg) / seg
    ring = (centres[:, None, :] + radii[:, None, None]
            * (np.cos(th)[None, :, None] * nn[:, None, :]
               + np.sin(th)[None, :, None] * bb[:, None, :])).reshape(-1, 3)
    rings = len(centres)
    v = np.concatenate((ring, [path[0] - radius * t[0]], [path[-1] + radius * t[-1]]))
    first, last = rings * seg, rings * seg + 1
    j = np.arange(seg)
    f = np.concatenate((meshes._tube_faces(rings, seg),
                        np.stack((np.full(seg, first), (j + 1) % seg, j), 1),
                        np.stack((np.full(seg, last), (rings - 1) * seg + j,
                                  (rings - 1) * seg + (j + 1) % seg), 1))).astype(np.int64)
    return v, _outward(v, f)


def bent_tube(arc=math.pi, bend_radius=1.0, radius=0.3, seg=24, rings=90, cap_rings=5):
    """A capped tube along a circular arc of angle ``arc`` (half a circle by default) in the
    xy plane; not star-shaped (the inner walls at both ends face each other)."""
    a = np.linspace(0.0, arc, rings)
    path = np.stack((bend_radius * np.cos(a), bend_radius * np.sin(a), np.zeros(rings)), 1)
    return sweep(path, radius, seg, cap_rings)


def helix(turns=2.5, helix_radius=1.0, pitch=0.9, radius=0.3, seg=16, rings=140,
          cap_rings=4):
    """A capped tube along a helix about z of ``turns`` turns (rise ``pitch`` per turn)."""
    a = np.linspace(0.0, 2 * math.pi * turns, rings)
    path = np.stack((helix_radius * np.cos(a), helix_radius * np.sin(a),
                     pitch * a / (2 * math.pi)), 1)
    return sweep(path, radius, seg, cap_rings)


def helix_20k():
    """The benchmark helix: 2.5 turns, 32 vertices per ring, about 20k vertices."""
    return helix(seg=32, rings=610, cap_rings=8)


def voxel_surface(occupied, size=1.0):
    """The closed boundary surface of a set of unit cubes ``occupied[i, j, k]`` (bool 3-D
    array), each square side split into two triangles, scaled by ``size``. Manifold when the
    cubes meet only face to face (no two touching along an edge or a corner alone)."""
    occ = np.pad(np.asarray(occupied, bool), 1)
    quads = []
    for axis in range(3):
        u, w = (axis + 1) % 3, (axis + 2) % 3
        eu, ew, ea = np.eye(3, dtype=np.int64)[[u, w, axis]]
        corners = np.stack((0 * eu, eu, eu + ew, ew))                  # counter-clockwise
        for side in (1, -1):
            shifted = np.roll(occ, -side, axis=axis)
            cells = np.argwhere(occ & ~shifted)
            base = cells + (ea if side == 1 else 0)
            q = base[:, None, :] + corners[None, :, :]
            quads.append(q if side == 1 else q[:, ::-1])
    q = np.concatenate(quads)                                          # (Q, 4, 3) grid points
    keys, inverse = np.unique(q.reshape(-1, 3), axis=0, return_inverse=True)
    idx = inverse.reshape(-1, 4)
    f = np.concatenate((idx[:, [0, 1, 2]], idx[:, [0, 2, 3]])).astype(np.int64)
    v = (keys - 1).astype(np.float64) * size
    return v, _outward(v, f)


def _boxes(shape, boxes, resolution):
    occ = np.zeros(tuple(s * resolution for s in shape), bool)
    for lo, hi in boxes:
        occ[tuple(slice(a * resolution, b * resolution) for a, b in zip(lo, hi))] = True
    return occ


def u_block(resolution=7, depth=2):
    """A U of three boxes (two 1 x 3 arms on a 3 x 1 bar, ``depth`` thick), built from cubes of
    side ``1 / resolution``: square faces instead of the long slivers of ``u_shape``."""
    boxes = [((0, 0, 0), (3, 1, depth)), ((0, 1, 0), (1, 3, depth)), ((2, 1, 0), (3, 3, depth))]
    return voxel_surface(_boxes((3, 3, depth), boxes, resolution), 1.0 / resolution)


def hand(resolution=2):
    """A hand-like block: a palm (11 x 3 x 8) with four fingers (2 x 2 x 6-7, one unit apart)
    on top and a thumb (4 x 2 x 2) on one side; cubes of side ``1 / resolution``."""
    palm = ((4, 0, 0), (15, 3, 8))
    fingers = [((4 + 3 * i, 0, 8), (6 + 3 * i, 2, 8 + (6, 7, 7, 6)[i])) for i in range(4)]
    thumb = ((0, 0, 2), (4, 2, 4))
    return voxel_surface(_boxes((15, 3, 15), [palm, thumb] + fingers, resolution),
                         1.0 / resolution)


def sphere():
    """A UV sphere of radius 1 (1986 vertices)."""
    return meshes.uv_sphere(32, 64)


def rounded_cube():
    """A rounded cube ``|x|^6 + |y|^6 + |z|^6 = 1``, scaled and rotated (2522 vertices)."""
    return meshes.superellipsoid(6.0, 36, 72, scale=(1.0, 0.8, 1.3), rotation=0.4)


NONSTAR = {"bent_tube": bent_tube, "helix": helix, "u_block": u_block, "hand": hand}
"""Non-star-shaped genus-0 meshes of about 2-3k vertices."""

CONVEX = {"sphere": sphere, "rounded_cube": rounded_cube}
"""Convex meshes of about 2-3k vertices."""
