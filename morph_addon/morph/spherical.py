# SPDX-License-Identifier: GPL-3.0-or-later
"""Morphing by mapping to a sphere (SPEC.md section 6, "Mapping to a sphere").

For genus-0 objects that are neither star-shaped nor have an axis: both objects are mapped
onto the unit sphere with no overlaps (:func:`.sphere.sphere_map`), optionally aligned so
that user-given feature vertices meet (:func:`.sphere.align_features`), their common
topology is built there as the overlay of the two spherical triangulations
(:func:`.overlay.common_topology`) and mapped back onto both objects; the two models share
one topology and ``p(t) = (1 - t) A' + t B'`` interpolates them, reproducing A at
``t = 0`` and B at ``t = 1``.
"""

import numpy as np

from .. import _validate
from . import _mesh
from .overlay import common_topology
from .same import _lerp
from .sphere import METHODS as MAPPINGS, align_features, sphere_map

__all__ = ["MAPPINGS", "sphere_targets", "sphere_stages", "sphere_morph"]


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
                   pull_features=True, _func="sphere_targets"):
    """Both objects on one common topology by mapping to a sphere (SPEC.md section 6).

    ``mapping``: the :func:`.sphere.sphere_map` method for both objects (``"auto"``,
    ``"central"``, ``"polar"``, ``"tutte"`` or ``"flow"``). ``features``: optional ``(K, 2)``
    pairs ``(vertex of A, vertex of B)`` that must correspond: A's embedding is rotated
    onto B's and (``pull_features``, the default) the paired vertices are pulled onto their
    partners without fold-overs (:func:`.sphere.align_features`), so each pair becomes one
    vertex of the common topology; when the pull cannot avoid fold-overs ValueError says so,
    and ``pull_features=False`` keeps only the best rotation. Returns new ``(points_a (K, 3),
    points_b (K, 3), faces (T, 3))``: A's vertices first in ``points_a``, every vertex of B
    in ``points_b``. Meshes of genus other than 0, open, non-manifold or made of several
    pieces are refused with ValueError saying which (``"mesh A: ..."``).
    """
    stages = sphere_stages(vertices_a, faces_a, vertices_b, faces_b, mapping=mapping,
                           features=features, pull_features=pull_features, _func=_func)
    while True:
        try:
            next(stages)
        except StopIteration as done:
            return done.value


def sphere_stages(vertices_a, faces_a, vertices_b, faces_b, mapping="auto", features=None,
                  pull_features=True, notes=None, _func="sphere_targets"):
    """:func:`sphere_targets` in stages, for callers that show progress or may cancel: a
    generator that yields the name of each stage done (``"map A"``, ``"map B"``, then the
    overlay's result is its return value, ``StopIteration.value``). With a list ``notes``,
    feature pairs that cannot be pulled together without fold-overs only rotate A's map
    and the reason is appended to ``notes`` instead of raising."""
    func = _func
    _validate.choice(mapping, MAPPINGS, func, "mapping")
    pairs = _features(features, func)
    va, fa = _mesh.mesh(vertices_a, faces_a, func, "mesh A ")
    vb, fb = _mesh.mesh(vertices_b, faces_b, func, "mesh B ")
    sa = _prefixed(f"{func}: mesh A", sphere_map, va, fa, method=mapping)
    yield "map A"
    sb = _prefixed(f"{func}: mesh B", sphere_map, vb, fb, method=mapping)
    yield "map B"
    if pairs is not None:
        try:
            sa = _prefixed(func, align_features, sa, sb, pairs,
                           faces_a=fa if pull_features else None)
        except ValueError as exc:
            if notes is None or not pull_features:
                raise
            notes.append(str(exc))
            sa = _prefixed(func, align_features, sa, sb, pairs)
    return _prefixed(func, common_topology, va, fa, sa, vb, fb, sb)


def sphere_morph(vertices_a, faces_a, vertices_b, faces_b, t, mapping="auto", features=None,
                 pull_features=True):
    """The intermediate object at ``t`` of the sphere-mapping morph (SPEC.md section 6):
    ``p(t) = (1 - t) A' + t B'`` on the overlay of :func:`sphere_targets`. Returns new
    ``(vertices (K, 3) float64, faces (T, 3) int64)``."""
    func = "sphere_morph"
    tt = _mesh.t_value(t, func)
    pa, pb, faces = sphere_targets(vertices_a, faces_a, vertices_b, faces_b, mapping=mapping,
                                   features=features, pull_features=pull_features,
                                   _func=func)
    return _lerp(np.asarray(pa), np.asarray(pb), tt), faces
