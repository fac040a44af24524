# SPDX-License-Identifier: GPL-3.0-or-later
"""Small helpers every part of Morph's Blender side shares: the error type a deformer
reports with, reading points, vertex groups and bounds of meshes, placing control objects.
Nothing here imports another Morph module (so anything may import it)."""

import numpy as np
from mathutils import Matrix


class DeformerError(Exception):
    """A deformer cannot run with its current settings; the message is for the user."""


def read_points(collection, count, attr="co"):
    """(count, 3) float32 of a collection's vector attribute (one foreach_get)."""
    buf = np.empty(count * 3, dtype=np.float32)
    collection.foreach_get(attr, buf)
    return buf.reshape(-1, 3)


def read_positions(mesh):
    """The mesh's vertex positions (float32 (N, 3)), through the position attribute."""
    n = len(mesh.vertices)
    attr = mesh.attributes.get("position")
    if attr is not None and attr.domain == 'POINT' and attr.data_type == 'FLOAT_VECTOR':
        return read_points(attr.data, n, "vector")
    return read_points(mesh.vertices, n)


def read_group_weights(obj, name):
    """Weights of vertex group ``name`` per vertex (0 outside the group); a weight that is
    not a number is refused by name (object, group, vertex count)."""
    group = obj.vertex_groups.get(name)
    if group is None:
        raise DeformerError(f"Vertex group '{name}' not found on '{obj.name}'")
    index = group.index
    weights = np.zeros(len(obj.data.vertices), dtype=np.float64)
    for v in obj.data.vertices:
        for g in v.groups:
            if g.group == index:
                weights[v.index] = g.weight
                break
    bad = np.count_nonzero(~np.isfinite(weights))
    if bad:
        raise DeformerError(
            f"vertex group '{name}' of '{obj.name}' has {bad} vertices whose weight is not a "
            "number: fix the weights (e.g. Normalize or Assign in Edit Mode)")
    return weights


def vertex_bounds(obj, selected_only):
    """(min, max) corners of the mesh's (selected) vertices in object space, or None."""
    mesh = obj.data
    n = len(mesh.vertices)
    co = read_positions(mesh).astype(np.float64)
    if selected_only:
        sel = np.zeros(n, dtype=bool)
        mesh.vertices.foreach_get("select", sel)
        co = co[sel]
    if co.shape[0] == 0:
        return None
    return co.min(axis=0), co.max(axis=0)


def follow(control, obj, local):
    """Parent the control object to the mesh at ``local`` (object space): it moves with
    the mesh, and shear from the mesh's own transform is kept exactly."""
    control.parent = obj
    control.matrix_parent_inverse = Matrix.Identity(4)
    control.matrix_basis = Matrix(np.asarray(local, dtype=np.float64).tolist())


def in_scene(obj):
    """Is the object (or, for a depsgraph copy, its original) linked into a scene?
    Deleting an object in the UI keeps it alive while a deformer still points to it."""
    return bool(getattr(obj, "original", obj).users_scene)
