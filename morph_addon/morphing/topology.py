# SPDX-License-Identifier: GPL-3.0-or-later
"""Topology of triangle meshes: edges, boundary, manifoldness, components, genus (techniques
§6).

For a closed, connected, orientable, manifold triangle mesh with ``V`` vertices, ``E``
edges and ``F`` faces the Euler characteristic is ``chi = V - E + F = 2 - 2 g`` where ``g``
is the genus (the number of holes: 0 for a sphere, 1 for a torus). An edge is a *boundary*
edge when one face uses it and *non-manifold* when more than two do; a vertex is
non-manifold when its faces form more than one fan (two cones touching at a tip).
Every function takes ``(vertices (N, 3), faces (F, 3) int)`` (or only ``faces``), returns
new arrays or Python ints and raises ``ValueError("<function>: <problem>")`` on bad input.
"""

import numpy as np

from .. import _validate
from . import _mesh

__all__ = [
    "edges",
    "boundary_edge_count",
    "nonmanifold_edge_count",
    "nonmanifold_vertex_count",
    "connected_components",
    "euler_characteristic",
    "genus",
    "validate_closed_genus0",
]


def _components(n, a, b):
    """Labels ``0..C-1`` (in order of the smallest member) of the graph on ``n`` nodes with
    edges ``a[i] - b[i]``: hooking to the smaller label plus pointer jumping, vectorised."""
    labels = np.arange(n, dtype=np.int64)
    if a.size:
        while True:
            la, lb = labels[a], labels[b]
            low = np.minimum(la, lb)
            new = labels.copy()
            np.minimum.at(new, la, low)   # hook the roots of both ends to the smaller one
            np.minimum.at(new, lb, low)
            while True:                   # pointer jumping until every node points at a root
                nxt = new[new]
                if np.array_equal(nxt, new):
                    break
                new = nxt
            if np.array_equal(new, labels):
                break
            labels = new
    _, out = np.unique(labels, return_inverse=True)
    return out.reshape(-1).astype(np.int64)


def _faces_only(f, func):
    return _mesh.faces(f, None, func)


def edges(faces):
    """The undirected edges of a triangle mesh (techniques §6).

    ``faces``: ``(F, 3)`` vertex indices. Returns a new ``(E, 2)`` int64 array of the distinct
    edges ``(u, v)`` with ``u < v``, rows sorted; ``E`` is the ``E`` of ``chi = V - E + F``.
    """
    f = _faces_only(faces, "edges")
    return _mesh.half_edge_counts(f)[0]


def boundary_edge_count(faces):
    """Number of boundary edges, used by exactly one face (techniques §6).

    0 for a closed surface; an open mesh (a hole, a cut) has boundary edges.
    """
    f = _faces_only(faces, "boundary_edge_count")
    return int(np.count_nonzero(_mesh.half_edge_counts(f)[1] == 1))


def nonmanifold_edge_count(faces):
    """Number of non-manifold edges, shared by more than two faces (techniques §6)."""
    f = _faces_only(faces, "nonmanifold_edge_count")
    return int(np.count_nonzero(_mesh.half_edge_counts(f)[1] > 2))


def _fans(f):
    """Number of vertices whose faces form more than one fan, for an edge-manifold mesh.

    Corners ``3 f + k`` are joined across every edge used by two faces (the corners of the
    same end vertex); a vertex with corners in more than one group is non-manifold.
    """
    a = f.reshape(-1)
    b = f[:, [1, 2, 0]].reshape(-1)
    ca = np.arange(a.size, dtype=np.int64)
    cb = (ca // 3) * 3 + (ca % 3 + 1) % 3
    n = int(f.max()) + 1
    keys = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(keys, kind="stable")
    ks = keys[order]
    first = np.flatnonzero((ks[:-1] == ks[1:]) & np.r_[True, ks[1:-1] != ks[:-2]])
    # Only pairs: the caller has refused edges used by more than two faces.
    i, j = order[first], order[first + 1]
    same = a[i] == a[j]
    left = np.concatenate((ca[i], cb[i]))
    right = np.concatenate((np.where(same, ca[j], cb[j]), np.where(same, cb[j], ca[j])))
    labels = _components(a.size, left, right)
    pairs = np.unique(a * (a.size + 1) + labels)
    per_vertex = np.bincount(pairs // (a.size + 1), minlength=n)
    return int(np.count_nonzero(per_vertex > 1))


def nonmanifold_vertex_count(faces):
    """Number of non-manifold vertices (faces forming several fans), techniques §6.

    Faces around a vertex are grouped through the edges (incident to it) that exactly two of
    them share; a manifold vertex has one group. Requires no non-manifold edges (ValueError).
    """
    func = "nonmanifold_vertex_count"
    f = _faces_only(faces, func)
    if np.count_nonzero(_mesh.half_edge_counts(f)[1] > 2):
        _validate.fail(func, "faces have non-manifold edges (shared by more than two faces); "
                             "the fans of a vertex are undefined")
    return _fans(f)


def connected_components(vertices, faces):
    """Connected components of a mesh: one label per vertex (techniques §6).

    Two vertices are connected when a chain of face edges joins them. Returns a new ``(N,)``
    int64 array of labels ``0..C-1`` numbered in order of each component's lowest vertex
    index; a vertex no face uses is a component of its own. ``labels.max() + 1`` is ``C``.
    """
    func = "connected_components"
    v, f = _mesh.mesh(vertices, faces, func)
    e = _mesh.half_edge_counts(f)[0]
    return _components(v.shape[0], e[:, 0], e[:, 1])


def euler_characteristic(vertices, faces):
    """Euler characteristic ``chi = V - E + F`` (techniques §6).

    ``V`` counts the vertices used by at least one face (loose vertices are ignored), ``E``
    the distinct edges, ``F`` the faces. ``chi = 2 - 2 g`` for a closed connected orientable
    surface of genus ``g``.
    """
    func = "euler_characteristic"
    _, f = _mesh.mesh(vertices, faces, func)
    used = np.unique(f).size
    return int(used - _mesh.half_edge_counts(f)[0].shape[0] + f.shape[0])


def _genus(v, f, func):
    n = v.shape[0]
    used = np.zeros(n, dtype=bool)
    used[f.reshape(-1)] = True
    loose = int(n - np.count_nonzero(used))
    if loose:
        _validate.fail(func, f"{loose} vertex(es) are not used by any face (loose vertices); "
                             f"remove them")
    e, counts, balance = _mesh.half_edge_counts(f)
    boundary = int(np.count_nonzero(counts == 1))
    if boundary:
        _validate.fail(func, f"mesh is open: {boundary} boundary edge(s) (used by one face); "
                             f"the genus is defined for closed surfaces")
    nonmanifold = int(np.count_nonzero(counts > 2))
    if nonmanifold:
        _validate.fail(func, f"mesh is non-manifold: {nonmanifold} edge(s) shared by more than "
                             f"two faces")
    fans = _fans(f)
    if fans:
        _validate.fail(func, f"mesh is non-manifold: {fans} vertex(es) where several fans of "
                             f"faces touch")
    labels = _components(n, e[:, 0], e[:, 1])
    parts = int(labels.max()) + 1
    if parts > 1:
        _validate.fail(func, f"mesh is disconnected: {parts} connected components; the genus "
                             f"is defined per component")
    flipped = int(np.count_nonzero(balance != 0))
    if flipped:
        _validate.fail(func, f"mesh is not consistently oriented: {flipped} edge(s) are used "
                             f"twice in the same direction (recalculate normals; a "
                             f"non-orientable surface has no genus)")
    chi = n - e.shape[0] + f.shape[0]
    return (2 - chi) // 2


def genus(vertices, faces):
    """Genus ``g = (2 - chi) / 2``, ``chi = V - E + F``, of a closed mesh, techniques §6.

    The mesh must be closed (no boundary edges), manifold (no edge shared by more than two
    faces, no vertex where several fans touch), connected, consistently oriented and without
    loose vertices; otherwise ValueError names the problem and how many elements show it.
    Returns a Python int (0 for a sphere, 1 for a torus).
    """
    func = "genus"
    v, f = _mesh.mesh(vertices, faces, func)
    return _genus(v, f, func)


def validate_closed_genus0(vertices, faces):
    """Check that a mesh is a closed connected manifold of genus 0 (techniques §6).

    The conditions of :func:`genus` plus ``g = 0`` (``chi = 2``); returns None or raises
    ValueError (e.g. ``"validate_closed_genus0: genus is 1 (chi = 0), not 0"``).
    """
    func = "validate_closed_genus0"
    v, f = _mesh.mesh(vertices, faces, func)
    g = _genus(v, f, func)
    if g != 0:
        _validate.fail(func, f"genus is {g} (chi = {2 - 2 * g}), not 0: the surface has "
                             f"{g} hole(s)")
