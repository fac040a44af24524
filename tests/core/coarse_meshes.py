# SPDX-License-Identifier: GPL-3.0-or-later
"""Coarse, sharp test meshes and a two-sided Hausdorff distance (techniques §6).

Every generator returns ``(vertices (N, 3) float64, faces (F, 3) int64)``, closed and
oriented outward. The star-shaped ones are radial graphs seen from the origin (every face
has the origin strictly on its inner side), with few vertices and sharp tips; the
elongated ones (for axial slices) are swept along a curve and end in points.
"""

import math

import numpy as np

from morph_addon.morphing import sampling


def _outward(v, f):
    vol = np.einsum("ij,ij->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))
    return f if vol > 0 else f[:, ::-1].copy()


def cube(size=2.0, centre=(0.0, 0.0, 0.0)):
    """A cube of edge ``size``: 8 vertices, 12 triangles."""
    c = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    v = (c - 0.5) * size + np.asarray(centre, float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = [(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads]
    return v, _outward(v, np.array(f, dtype=np.int64))


def star_bipyramid(points=6, outer=1.0, inner=0.4, height=2.5, depth=None, twist=0.0,
                   centre=(0.0, 0.0, 0.0)):
    """A bipyramid over a star polygon: ``2 points`` equator vertices alternating between
    radius ``outer`` (the star's points) and ``inner``, and two sharp tips at ``+height``
    and ``-depth`` (default ``height``): ``2 points + 2`` vertices. ``points`` may be a
    half-integer's worth: an odd equator count ``2 points`` rounded (e.g. 5.5 -> 11
    vertices, two outer ones adjacent)."""
    k = int(round(2 * points))
    th = 2 * math.pi * np.arange(k) / k + twist
    r = np.where(np.arange(k) % 2 == 0, outer, inner)
    eq = np.stack((r * np.cos(th), r * np.sin(th), np.zeros(k)), 1)
    depth = height if depth is None else depth
    v = np.concatenate((eq, [[0.0, 0.0, height], [0.0, 0.0, -depth]]))
    j = np.arange(k)
    f = np.concatenate((np.stack((j, (j + 1) % k, np.full(k, k)), 1),
                        np.stack(((j + 1) % k, j, np.full(k, k + 1)), 1)))
    return v + np.asarray(centre, float), _outward(v, f.astype(np.int64))


def spiky(seed=0, spike=(1.3, 1.9), valley=(0.35, 0.55), centre=(0.0, 0.0, 0.0)):
    """14 vertices: spikes along the 6 axis directions (radius in ``spike``) and valleys
    along the 8 cube diagonals (radius in ``valley``), joined as the tetrakis hexahedron
    (24 triangles); random radii from ``seed``."""
    rng = np.random.default_rng(seed)
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                    float)
    diag = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)],
                    float) / math.sqrt(3.0)
    d = np.concatenate((axes, diag))
    faces = []
    for i, a in enumerate(axes):           # each axis spike: 4 triangles to its 4 corners
        near = [6 + j for j in range(8) if diag[j] @ a > 0]
        # order the four corners around the axis
        u = np.cross(a, [0.3, 0.5, 0.7])
        u /= np.linalg.norm(u)
        w = np.cross(a, u)
        ang = [math.atan2(diag[j - 6] @ w, diag[j - 6] @ u) for j in near]
        ring = [near[k] for k in np.argsort(ang)]
        for k in range(4):
            faces.append((i, ring[k], ring[(k + 1) % 4]))
    f = np.array(faces, dtype=np.int64)
    r = np.concatenate((rng.uniform(*spike, 6), rng.uniform(*valley, 8)))
    v = d * r[:, None]
    return v + np.asarray(centre, float), _outward(v, f)


def _frames(path):
    t = np.gradient(path, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(t[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    n = np.empty_like(t)
    n[0] = np.cross(t[0], ref)
    n[0] /= np.linalg.norm(n[0])
    for i in range(1, len(t)):              # parallel transport
        x = n[i - 1] - (n[i - 1] @ t[i]) * t[i]
        n[i] = x / np.linalg.norm(x)
    return t, n, np.cross(t, n)


def swept(path, radius, seg=12):
    """A tube along ``path`` (R, 3) with ring radii ``radius`` (R,), whose first and last
    path points are single tip vertices (pointed ends)."""
    path, radius = np.asarray(path, float), np.asarray(radius, float)
    _, n, b = _frames(path)
    th = 2 * math.pi * np.arange(seg) / seg
    inner = slice(1, len(path) - 1)
    rings = (path[inner, None, :] + radius[inner, None, None]
             * (np.cos(th)[None, :, None] * n[inner, None, :]
                + np.sin(th)[None, :, None] * b[inner, None, :]))
    rcount = rings.shape[0]
    v = np.concatenate((rings.reshape(-1, 3), path[[0, -1]]))
    i, j = np.meshgrid(np.arange(rcount - 1), np.arange(seg), indexing="ij")
    a, bb = i * seg + j, i * seg + (j + 1) % seg
    c, d = (i + 1) * seg + (j + 1) % seg, (i + 1) * seg + j
    side = np.concatenate((np.stack((a, bb, c), -1).reshape(-1, 3),
                           np.stack((a, c, d), -1).reshape(-1, 3)))
    jj = np.arange(seg)
    lo, hi = rcount * seg, rcount * seg + 1
    caps = np.concatenate((np.stack((np.full(seg, lo), (jj + 1) % seg, jj), 1),
                           np.stack((np.full(seg, hi), (rcount - 1) * seg + jj,
                                     (rcount - 1) * seg + (jj + 1) % seg), 1)))
    f = np.concatenate((side, caps)).astype(np.int64)
    return v, _outward(v, f)


def spindle(length=4.0, radius=0.5, rings=24, seg=16, power=0.6):
    """An ellipsoid-like spindle along x with pointed ends: radius
    ``radius * (1 - s^2)^power`` at ``x = s length / 2``, ``s`` in [-1, 1]."""
    s = np.linspace(-1.0, 1.0, rings + 2)
    path = np.stack((0.5 * length * s, np.zeros_like(s), np.zeros_like(s)), 1)
    return swept(path, radius * np.clip(1 - s * s, 0, None) ** power, seg)


def banana(length=4.0, bend=0.5, radius=0.45, rings=30, seg=16):
    """A slightly curved spindle: the spindle's path bent into an arc of sagitta
    ``bend * length / 4`` in the xz-plane, pointed at both ends."""
    s = np.linspace(-1.0, 1.0, rings + 2)
    x = 0.5 * length * s
    z = bend * length / 4 * (1.0 - s * s)
    path = np.stack((x, np.zeros_like(s), z), 1)
    return swept(path, radius * np.clip(1 - s * s, 0, None) ** 0.6, seg)


def leg(length=5.0, rings=36, seg=14):
    """A bent, tapered leg: thick at the hip, bent at the knee (about 35 degrees), thin at
    the ankle, pointed at both ends (hip and toe tips)."""
    s = np.linspace(0.0, 1.0, rings + 2)
    knee = 0.5
    ang = np.radians(35.0) * np.clip((s - knee + 0.15) / 0.3, 0.0, 1.0)
    step = length / (rings + 1)
    dirs = np.stack((np.sin(ang), np.zeros_like(ang), -np.cos(ang)), 1)
    path = np.concatenate(([[0.0, 0.0, 0.0]], np.cumsum(dirs[1:] * step, axis=0)))
    width = 0.55 - 0.35 * s
    tip = np.minimum(np.clip(s / 0.08, 0, 1), np.clip((1 - s) / 0.08, 0, 1)) ** 0.5
    return swept(path, width * tip, seg)


def hausdorff(va, fa, vb, fb, samples=20000, seed=0):
    """Two-sided Hausdorff distance between two triangle meshes, from dense samples:
    ``max(max_{p in S_A} dist(p, B), max_{q in S_B} dist(q, A))`` with ``S_X`` the vertices
    of X and ``samples`` area-uniform points on it, ``dist`` the exact point-to-triangle
    distance (morph_addon.morphing.sampling.surface_distance)."""
    return sampling.surface_distance(va, fa, vb, fb, samples=samples, seed=seed)


def diagonal(v):
    v = np.asarray(v, float)
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
