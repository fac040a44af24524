# SPDX-License-Identifier: GPL-3.0-or-later
"""Families of closed genus-0 triangle meshes that defeat the cheaper sphere mappings (techniques
§6, "Mapping to a sphere"), generated with numpy.

Every generator returns ``(vertices (N, 3) float64, faces (F, 3) int64)``: a closed, manifold,
connected, genus-0 simplicial complex oriented outward (positive signed volume), with no
zero-area triangle.

* :func:`prism` - a polygon extruded to a (thin) prism, caps triangulated as a ``"fan"`` from
  one corner (slivers that overlap in the cap plane) or a ``"ladder"`` (a zigzag strip);
* :func:`comb`, :func:`star_prism`, :func:`spiral_prism` - prisms of a comb with ``teeth``
  teeth, of a star with ``points`` points, of a spiral band;
* :func:`leg` - a long thin tube with few vertices per ring, rings spaced so unevenly that the
  triangle areas span ``ratio`` (1:25,000 and worse), capped by one apex at each end;
* :func:`random_sphere` - a random simplicial sphere (stacked vertices and edge flips on an
  octahedron) with random vertex positions: self-intersecting, combinatorially valid.
"""

import math

import numpy as np


def _outward(v, f):
    volume = float(np.einsum("ij,ij->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])))
    return f if volume > 0 else f[:, ::-1].copy()


def _cap(m, cap):
    """Triangles ``(i, j, k)``, ``i < j < k``, of a triangulated polygon ``0..m-1``: counter-
    clockwise in the boundary's sense (a triangle of a polygon triangulation lists its
    vertices in boundary order)."""
    if cap == "fan":
        return np.array([(0, i, i + 1) for i in range(1, m - 1)], dtype=np.int64)
    if cap != "ladder":
        raise ValueError(f"cap must be 'fan' or 'ladder', got {cap!r}")
    order, lo, hi = [], 0, m - 1
    while lo <= hi:
        order.append(lo)
        if lo != hi:
            order.append(hi)
        lo, hi = lo + 1, hi - 1
    return np.sort(np.array([order[k:k + 3] for k in range(m - 2)], dtype=np.int64), axis=1)


def prism(polygon, height, cap="fan"):
    """The prism over a counter-clockwise simple polygon ``(m, 2)`` of the given height, its
    two caps triangulated by ``cap`` (``"fan"`` from vertex 0 or ``"ladder"``); ``2 m``
    vertices, ``4 m - 4`` triangles."""
    p = np.asarray(polygon, float)
    m = p.shape[0]
    v = np.concatenate((np.c_[p, np.zeros(m)], np.c_[p, np.full(m, float(height))]))
    i = np.arange(m)
    j = (i + 1) % m
    sides = np.concatenate((np.stack((i, j, m + j), 1), np.stack((i, m + j, m + i), 1)))
    c = _cap(m, cap)
    f = np.concatenate((sides, c[:, ::-1], c + m)).astype(np.int64)
    return v, _outward(v, f)


def _jitter(p, amount, seed):
    """Points moved by up to ``amount`` (seeded): no three exactly collinear."""
    rng = np.random.default_rng(seed)
    return p + rng.uniform(-amount, amount, p.shape)


def comb(teeth=6, height=0.1, cap="fan", tooth=0.2, length=2.0, base=0.3, seed=0):
    """A comb-shaped prism: a base bar with ``teeth`` teeth of width and gap ``tooth`` and
    the given ``length``; ``8 teeth`` vertices."""
    w = tooth
    width = (2 * teeth - 1) * w
    top = base + length
    pts = [(0.0, 0.0), (width, 0.0)]
    for k in range(teeth - 1, -1, -1):
        x0 = 2 * w * k
        if k != teeth - 1:
            pts.append((x0 + w, base))
        pts += [(x0 + w, top), (x0, top)]
        if k != 0:
            pts.append((x0, base))
    p = _jitter(np.array(pts), 0.01 * w, seed)
    return prism(p, height, cap)


def star_prism(points=80, height=0.1, inner=0.3, cap="fan", seed=0):
    """A prism over a star polygon with ``points`` points (outer radius 1, inner ``inner``)."""
    t = math.pi * np.arange(2 * points) / points
    r = np.where(np.arange(2 * points) % 2 == 0, 1.0, inner)
    p = _jitter(np.stack((r * np.cos(t), r * np.sin(t)), 1), 0.02 * inner / points, seed)
    return prism(p, height, cap)


def spiral_prism(turns=3.0, samples=60, band=0.3, height=0.1, cap="ladder", seed=0):
    """A prism over a spiral band: ``turns`` turns of an Archimedean spiral of pitch 1,
    ``band`` wide, ``samples`` samples along each side."""
    t = np.linspace(0.3, 2 * math.pi * turns, samples)
    r = t / (2 * math.pi)
    outer = np.stack((r * np.cos(t), r * np.sin(t)), 1)
    r2 = r - band
    inner = np.stack((r2 * np.cos(t), r2 * np.sin(t)), 1)
    p = _jitter(np.concatenate((outer, inner[::-1])), 1e-3 * band, seed)
    area = 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
    if area < 0:
        p = p[::-1]
    return prism(p, height, cap)


def leg(rings=20, seg=3, length=10.0, radius=0.1, ratio=25000.0, seed=0):
    """A long thin capped tube along x (``rings`` rings of ``seg`` vertices, twisted a little
    along the length) whose ring spacings span ``ratio``: the longest gap is ``ratio`` times
    the shortest, so are the triangle areas (about). One apex vertex at each end."""
    rng = np.random.default_rng(seed)
    gaps = np.exp(rng.uniform(0.0, math.log(ratio), rings - 1))
    gaps[rng.integers(rings - 1)] = 1.0
    gaps[rng.integers(rings - 1)] = ratio
    x = np.concatenate(([0.0], np.cumsum(gaps)))
    x *= length / x[-1]
    th = 2 * math.pi * np.arange(seg) / seg
    twist = (0.5 + rng.uniform(0, 0.5)) * (2 * math.pi / seg) * x / length
    ang = th[None, :] + twist[:, None]
    v = np.stack((np.repeat(x, seg), radius * np.cos(ang).ravel(), radius * np.sin(ang).ravel()),
                 1)
    apex = [[-radius * 0.5, 0.0, 0.0], [length + radius * 0.5, 0.0, 0.0]]
    v = np.concatenate((v, apex))
    f = []
    for r in range(rings - 1):
        for j in range(seg):
            a, b = r * seg + j, r * seg + (j + 1) % seg
            f += [(a, b, b + seg), (a, b + seg, a + seg)]
    first, last = rings * seg, rings * seg + 1
    for j in range(seg):
        f.append((first, (j + 1) % seg, j))
        f.append((last, (rings - 1) * seg + j, (rings - 1) * seg + (j + 1) % seg))
    f = np.array(f, dtype=np.int64)
    return v, _outward(v, f)


def random_sphere(n=40, flips=200, seed=0, spread=1.0):
    """A random simplicial 2-sphere on ``n >= 6`` vertices: an octahedron with vertices
    stacked into random faces, then ``flips`` random edge flips (a flip is skipped when the
    new edge exists or an end would drop below degree 3); vertex positions random on the unit
    sphere moved by ``spread`` (0: convex positions, 1: wildly self-intersecting)."""
    rng = np.random.default_rng(seed)
    faces = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
             [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    for k in range(6, n):
        t = int(rng.integers(len(faces)))
        a, b, c = faces[t]
        faces[t] = [a, b, k]
        faces += [[b, c, k], [c, a, k]]
    f = np.array(faces, dtype=np.int64)
    for _ in range(flips):
        t = int(rng.integers(len(f)))
        e = int(rng.integers(3))
        a, b, c = f[t, e], f[t, (e + 1) % 3], f[t, (e + 2) % 3]     # edge a-b, apex c
        rows = np.flatnonzero(((f == b) & (np.roll(f, -1, axis=1) == a)).any(axis=1))
        u = rows[0]
        k = int(np.flatnonzero(f[u] == b)[0])
        d = f[u, (k + 2) % 3]                                        # triangle (b, a, d)
        if c == d:
            continue
        if ((f == c).any(axis=1) & (f == d).any(axis=1)).any():
            continue                                                 # edge c-d exists
        deg_a = int((f == a).any(axis=1).sum())
        deg_b = int((f == b).any(axis=1).sum())
        if deg_a <= 3 or deg_b <= 3:
            continue
        f[t] = (c, a, d)
        f[u] = (d, b, c)
    p = rng.standard_normal((n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    # convex positions for the stacked combinatorics do not exist in general; positions are
    # random (spread) around points on the sphere
    v = p + spread * rng.standard_normal((n, 3))
    return v, _outward(v, f)


FAMILIES = {
    "comb16": lambda: comb(teeth=6, height=0.1, cap="fan"),
    "comb_ladder": lambda: comb(teeth=10, height=0.05, cap="ladder"),
    "comb40": lambda: comb(teeth=40, height=0.01, cap="fan"),
    "star80": lambda: star_prism(80, 0.1),
    "spiral": lambda: spiral_prism(),
    "leg": lambda: leg(),
    "leg_worse": lambda: leg(rings=30, ratio=1e7, seed=3),
}
"""Named zero-argument generators of the families (for tests and the benchmark)."""
