# SPDX-License-Identifier: GPL-3.0-or-later
"""Morphing meshes of the same topology (techniques §6).

When two models share their topology (the same vertex count and the identical face list)
the correspondence is given by the vertex indices and the interpolation is
``p_i(t) = (1 - t) a_i + t b_i``.
"""

import numpy as np

from .. import _validate
from . import _mesh

__all__ = ["same_topology", "interpolate_same"]


def _difference(fa, fb, count_a, count_b):
    """Why two validated topologies differ ("" when they are the same)."""
    if count_a is not None and count_b is not None and count_a != count_b:
        return f"different vertex counts ({count_a} and {count_b})"
    if fa.shape[0] != fb.shape[0]:
        return f"different face counts ({fa.shape[0]} and {fb.shape[0]})"
    rows = np.flatnonzero((fa != fb).any(axis=1))
    if rows.size:
        k = int(rows[0])
        return (f"face lists differ in {rows.size} face(s) (first: face {k} is "
                f"{tuple(fa[k].tolist())} in A and {tuple(fb[k].tolist())} in B)")
    return ""


def _count(value, func, name):
    if value is None:
        return None
    return _validate.count(value, func, name)


def same_topology(faces_a, faces_b, vertex_count_a=None, vertex_count_b=None):
    """Whether two meshes have the same topology, and why not (techniques §6).

    Same topology means identical face lists (the same ``(F, 3)`` vertex indices, row by
    row, in the same order) and, when both counts are given, the same number of vertices.
    Returns ``(same, reason)``: ``(True, "")`` or ``(False, "<how they differ>")`` such as
    ``"different vertex counts (8 and 10)"`` or ``"face lists differ in 2 face(s) (first:
    face 3 is (0, 1, 2) in A and (0, 2, 1) in B)"``.
    """
    func = "same_topology"
    ca = _count(vertex_count_a, func, "vertex_count_a")
    cb = _count(vertex_count_b, func, "vertex_count_b")
    fa = _mesh.faces(faces_a, ca, func, "faces_a")
    fb = _mesh.faces(faces_b, cb, func, "faces_b")
    reason = _difference(fa, fb, ca, cb)
    return (not reason), reason


def interpolate_same(vertices_a, vertices_b, faces_a, faces_b, t):
    """Interpolate corresponding vertices ``p_i(t) = (1 - t) a_i + t b_i`` (techniques §6).

    Both meshes must have the same topology (see :func:`same_topology`); otherwise ValueError
    says how they differ. ``t`` in ``[0, 1]``. Returns new ``(vertices (N, 3) float64,
    faces (F, 3) int64)``; ``t = 0`` gives A's and ``t = 1`` B's coordinates exactly.
    """
    func = "interpolate_same"
    va, fa = _mesh.mesh(vertices_a, faces_a, func, "mesh A ")
    vb, fb = _mesh.mesh(vertices_b, faces_b, func, "mesh B ")
    tt = _mesh.t_value(t, func)
    reason = _difference(fa, fb, va.shape[0], vb.shape[0])
    if reason:
        _validate.fail(func, f"topologies differ: {reason}")
    return _lerp(va, vb, tt), fa.copy()


def _lerp(a, b, t):
    """``(1 - t) a + t b`` with the endpoints reproduced exactly."""
    if t == 0.0:
        return np.array(a, dtype=np.float64)
    if t == 1.0:
        return np.array(b, dtype=np.float64)
    return (1.0 - t) * a + t * b
