# SPDX-License-Identifier: GPL-3.0-or-later
"""Morphing by mapping to a sphere (techniques §6, "Mapping to a sphere").

For genus-0 objects that are neither star-shaped nor have an axis: both objects are mapped
onto the unit sphere with no overlaps (:func:`.sphere_mapping.sphere_map`), optionally aligned so
that user-given feature vertices meet (:func:`.sphere_mapping.align_features`), their common
topology is built there as the overlay of the two spherical triangulations
(:func:`.overlay.common_topology`) or, for large inputs (the default ``"auto"``) and for
three or more objects, as a resampled mesh of at most twice the larger input
(:mod:`.resample`), and mapped back onto both objects; the two models share
one topology and ``p(t) = (1 - t) A' + t B'`` interpolates them, reproducing A at
``t = 0`` and B at ``t = 1``.
"""

import numpy as np

from .. import _validate
from . import _mesh
from .overlay import common_topology
from .resample import default_size, resample_stages
from .same import _lerp
from .sphere_mapping import METHODS as MAPPINGS, align_features, sphere_map

__all__ = ["MAPPINGS", "TOPOLOGIES", "AUTO_EXACT", "sphere_targets", "sphere_stages",
           "sphere_morph", "sequence_stages", "sphere_sequence", "overlay_estimate"]

TOPOLOGIES = ("auto", "exact", "resampled")
"""Common topologies: the exact overlay (:mod:`.overlay`, two objects), the resampled mesh
(:mod:`.resample`, any number of objects, at a chosen size) or ``"auto"``."""

AUTO_EXACT = 60000
"""``"auto"`` takes the exact overlay for two objects when its estimated triangle count
(:func:`overlay_estimate`) is at most this, the resampled mesh otherwise."""


def overlay_estimate(sphere_a, faces_a, sphere_b, faces_b, cells=64):
    """Estimated triangle count of the exact overlay of two sphere maps: ``F_A + F_B + 2 X``
    with the crossings ``X = sum_cells 2 L_A L_B / (pi S)`` (random segments of total
    lengths ``L_A``, ``L_B`` in a cell of area ``S``; the sphere is cut into ``cells^2 / 2``
    cells of equal area by ``z`` and longitude, each edge counted in its midpoint's cell)."""
    total = 0.0
    per = []
    for s, f in ((sphere_a, faces_a), (sphere_b, faces_b)):
        s = np.asarray(s, dtype=np.float64)
        f = np.asarray(f, dtype=np.int64)
        a = f.reshape(-1)
        b = f[:, [1, 2, 0]].reshape(-1)
        keep = a < b                      # each edge once (closed mesh)
        p, q = s[a[keep]], s[b[keep]]
        length = np.arccos(np.clip(np.einsum("ij,ij->i", p, q), -1.0, 1.0))
        mid = p + q
        mid /= np.maximum(np.linalg.norm(mid, axis=1, keepdims=True), 1e-300)
        nz, nphi = cells // 2, cells
        iz = np.clip(((mid[:, 2] + 1.0) * 0.5 * nz).astype(np.int64), 0, nz - 1)
        iphi = np.clip(((np.arctan2(mid[:, 1], mid[:, 0]) + np.pi) / (2 * np.pi)
                        * nphi).astype(np.int64), 0, nphi - 1)
        per.append(np.bincount(iz * nphi + iphi, weights=length, minlength=nz * nphi))
        total += f.shape[0]
    area = 4.0 * np.pi / (cells // 2 * cells)
    crossings = float((2.0 * per[0] * per[1] / (np.pi * area)).sum())
    return int(total + 2.0 * crossings)


def _features(value, func):
    if value is None:
        return None
    arr = _validate.as_array(value, func, "features")
    if arr.size == 0:
        return None
    if arr.ndim != 2 or arr.shape[1] != 2:
        _validate.fail(func, f"features must be (K, 2) vertex pairs (A, B), got shape "
                             f"{arr.shape}")
    return arr


def _prefixed(func, call, *args, **kwargs):
    try:
        return call(*args, **kwargs)
    except ValueError as exc:
        _validate.fail(func, str(exc))


def sphere_targets(vertices_a, faces_a, vertices_b, faces_b, mapping="auto", features=None,
                   pull_features=True, topology="auto", size=None, _func="sphere_targets"):
    """Both objects on one common topology by mapping to a sphere (techniques §6).

    ``mapping``: the :func:`.sphere_mapping.sphere_map` method for both objects (``"auto"``,
    ``"central"``, ``"polar"``, ``"tutte"`` or ``"flow"``). ``features``: optional ``(K, 2)``
    pairs ``(vertex of A, vertex of B)`` that must correspond: A's embedding is rotated
    onto B's and (``pull_features``, the default) the paired vertices are pulled onto their
    partners without fold-overs (:func:`.sphere_mapping.align_features`), so each pair becomes one
    vertex of the common topology; when the pull cannot avoid fold-overs ValueError says so,
    and ``pull_features=False`` keeps only the best rotation. Returns new ``(points_a (K, 3),
    points_b (K, 3), faces (T, 3))``: A's vertices first in ``points_a``, every vertex of B
    in ``points_b``. Meshes of genus other than 0, open, non-manifold or made of several
    pieces are refused with ValueError saying which (``"mesh A: ..."``). ``topology``:
    ``"exact"`` (the overlay), ``"resampled"`` (a mesh of at most ``size`` triangles,
    :mod:`.resample`: the vertices of A are then not kept first) or ``"auto"`` (the
    default: the exact overlay when its estimated size is at most :data:`AUTO_EXACT`
    triangles, the resampled mesh otherwise, so large inputs give a result of about their
    size instead of an overlay many times larger; see :func:`sequence_stages`).
    """
    _validate.choice(topology, TOPOLOGIES, _func, "topology")
    stages = sphere_stages(vertices_a, faces_a, vertices_b, faces_b, mapping=mapping,
                           features=features, pull_features=pull_features,
                           topology=topology, size=size, _func=_func)
    while True:
        try:
            next(stages)
        except StopIteration as done:
            return done.value


def sphere_stages(vertices_a, faces_a, vertices_b, faces_b, mapping="auto", features=None,
                  pull_features=True, notes=None, topology="auto", size=None, info=None,
                  _func="sphere_targets"):
    """:func:`sphere_targets` in stages, for callers that show progress or may cancel: a
    generator that yields the name of each stage done (``"map A"``, ``"map B"``, then those
    of the resampled mesh if it is used; the result is its return value,
    ``StopIteration.value``). With a list ``notes``, feature pairs that cannot be pulled
    together without fold-overs only rotate A's map and the reason is appended to ``notes``
    instead of raising. With a dict ``info``, the topology used (``"exact"`` or
    ``"resampled"``) and its triangle count are stored there."""
    func = _func
    _validate.choice(mapping, MAPPINGS, func, "mapping")
    _validate.choice(topology, TOPOLOGIES, func, "topology")
    pairs = _features(features, func)
    va, fa = _mesh.mesh(vertices_a, faces_a, func, "mesh A ")
    vb, fb = _mesh.mesh(vertices_b, faces_b, func, "mesh B ")
    sa = _prefixed(f"{func}: mesh A", sphere_map, va, fa, method=mapping)
    yield "map A"
    sb = _prefixed(f"{func}: mesh B", sphere_map, vb, fb, method=mapping)
    yield "map B"
    pulled = False
    if pairs is not None:
        try:
            sa = _prefixed(func, align_features, sa, sb, pairs,
                           faces_a=fa if pull_features else None)
            pulled = pull_features
        except ValueError as exc:
            if notes is None or not pull_features:
                raise
            notes.append(str(exc))
            sa = _prefixed(func, align_features, sa, sb, pairs)
    if topology == "auto":
        topology = "exact" if overlay_estimate(sa, fa, sb, fb) <= AUTO_EXACT else "resampled"
    if topology == "exact":
        pa, pb, tris = _prefixed(func, common_topology, va, fa, sa, vb, fb, sb)
        if info is not None:
            info.update(topology="exact", triangles=int(tris.shape[0]))
        return pa, pb, tris
    links = [] if not pulled else [[(0, int(a)), (1, int(b))] for a, b in pairs.tolist()]
    stages = resample_stages([va, vb], [fa, fb], [sa, sb], size=size, links=links,
                             _func=func)
    while True:
        try:
            name = next(stages)
        except StopIteration as done:
            (pa, pb), tris, extra = done.value
            break
        yield name
    if info is not None:
        info.update(extra, topology="resampled")
    return pa, pb, tris


def _pairs_list(features, count, func):
    if features is None:
        return [None] * (count - 1)
    if len(features) != count - 1:
        _validate.fail(func, f"features must hold one entry per object after the first "
                             f"({count - 1}), got {len(features)}")
    return [_features(x, func) for x in features]


def sequence_stages(vertices, faces, mapping="auto", features=None, pull_features=True,
                    notes=None, topology="auto", size=None, estimate=None,
                    _func="sphere_sequence"):
    """Two or more objects on one common topology by mapping to a sphere (docs/techniques.md section
    6), in stages: a generator yielding the name of each stage done (``"map 1"`` ...
    ``"map N"``, ``"align"``, then those of the common topology); its return value
    (``StopIteration.value``) is ``(points, faces, info)``: ``points`` a list of ``(K, 3)``
    arrays (the common vertices on each object, in order), the common faces, and ``info``
    with ``"topology"`` (``"exact"`` or ``"resampled"``) and ``"triangles"`` (plus
    ``"deviation"`` for the resampled mesh, see :func:`.resample.resample_stages`).

    ``features``: None or one entry per object after the first, ``(K, 2)`` pairs ``(vertex
    of the first, vertex of that object)``; each object's map is turned (and, with
    ``pull_features``, pulled) onto the first's so that the pairs meet, and pulled pairs
    become one vertex. With a list ``notes`` a pull that would fold the map only turns it
    and the reason is appended (``"object 2: ..."``) instead of raising. ``topology``:
    ``"exact"`` (the overlay, two objects only), ``"resampled"`` (at most ``size``
    triangles, default :func:`.resample.default_size`) or ``"auto"`` (the exact overlay of
    two objects when :func:`overlay_estimate` is at most :data:`AUTO_EXACT`). ``estimate``:
    optional callable ``(topology, triangles)`` called before the common topology is built
    (e.g. to refuse it by raising when too large).
    """
    func = _func
    _validate.choice(mapping, MAPPINGS, func, "mapping")
    _validate.choice(topology, TOPOLOGIES, func, "topology")
    count = len(vertices)
    if count < 2 or len(faces) != count:
        _validate.fail(func, "give two or more meshes (vertices and faces of each)")
    if topology == "exact" and count > 2:
        _validate.fail(func, "the exact overlay joins two objects; use the resampled "
                             "topology for three or more")
    pairs = _pairs_list(features, count, func)
    meshes = [_mesh.mesh(v, f, func, f"mesh {j + 1} ") for j, (v, f) in
              enumerate(zip(vertices, faces))]
    spheres = []
    for j, (v, f) in enumerate(meshes):
        spheres.append(_prefixed(f"{func}: mesh {j + 1}", sphere_map, v, f, method=mapping))
        yield f"map {j + 1}"
    links = {}
    for j in range(1, count):
        if pairs[j - 1] is None:
            continue
        swapped = pairs[j - 1][:, ::-1]
        pulled = pull_features
        try:
            spheres[j] = _prefixed(func, align_features, spheres[j], spheres[0], swapped,
                                   faces_a=meshes[j][1] if pull_features else None)
        except ValueError as exc:
            if notes is None or not pull_features:
                raise
            notes.append(f"object {j + 1}: {exc}")
            spheres[j] = _prefixed(func, align_features, spheres[j], spheres[0], swapped)
            pulled = False
        if pulled:
            for a, b in pairs[j - 1].tolist():
                links.setdefault(int(a), [(0, int(a))]).append((j, int(b)))
    yield "align"
    if topology == "auto":
        exact = count == 2 and overlay_estimate(spheres[0], meshes[0][1], spheres[1],
                                                meshes[1][1]) <= AUTO_EXACT
        topology = "exact" if exact else "resampled"
    if estimate is not None:
        if topology == "exact":
            estimate("exact", overlay_estimate(spheres[0], meshes[0][1], spheres[1],
                                               meshes[1][1]))
        else:
            estimate("resampled", default_size([f.shape[0] for _, f in meshes])
                     if size is None else int(size))
    if topology == "exact":
        (va, fa), (vb, fb) = meshes
        pa, pb, tris = _prefixed(func, common_topology, va, fa, spheres[0], vb, fb,
                                 spheres[1])
        return [pa, pb], tris, {"topology": "exact", "triangles": int(tris.shape[0])}
    stages = resample_stages([v for v, _ in meshes], [f for _, f in meshes], spheres,
                             size=size, links=list(links.values()), _func=func)
    while True:
        try:
            name = next(stages)
        except StopIteration as done:
            points, tris, info = done.value
            break
        yield name
    return points, tris, dict(info, topology="resampled")


def sphere_sequence(vertices, faces, mapping="auto", features=None, pull_features=True,
                    topology="auto", size=None):
    """Two or more objects on one common topology by mapping to a sphere (docs/techniques.md section
    6): :func:`sequence_stages` run to the end. Returns ``(points, faces, info)``; the
    morph between objects ``j`` and ``j + 1`` at ``t`` is ``(1 - t) points[j] + t
    points[j + 1]``."""
    stages = sequence_stages(vertices, faces, mapping=mapping, features=features,
                             pull_features=pull_features, topology=topology, size=size)
    while True:
        try:
            next(stages)
        except StopIteration as done:
            return done.value


def sphere_morph(vertices_a, faces_a, vertices_b, faces_b, t, mapping="auto", features=None,
                 pull_features=True, topology="auto", size=None):
    """The intermediate object at ``t`` of the sphere-mapping morph (techniques §6):
    ``p(t) = (1 - t) A' + t B'`` on the common topology of :func:`sphere_targets` (the same
    ``topology`` and ``size``). Returns new ``(vertices (K, 3) float64, faces (T, 3)
    int64)``."""
    func = "sphere_morph"
    tt = _mesh.t_value(t, func)
    pa, pb, faces = sphere_targets(vertices_a, faces_a, vertices_b, faces_b, mapping=mapping,
                                   features=features, pull_features=pull_features,
                                   topology=topology, size=size, _func=func)
    return _lerp(np.asarray(pa), np.asarray(pb), tt), faces
