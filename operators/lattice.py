# SPDX-License-Identifier: GPL-3.0-or-later
"""Blender Lattice objects as Sederberg-Parry control lattices (techniques §5).

A Blender lattice stores its undeformed grid (``points[].co``, the box
[-0.5, 0.5]^3 in lattice space) and the user's control points (``points[].co_deform``)
with the first axis varying fastest. Here they become the core's layout
``(l+1, m+1, n+1, 3)``, and the lattice object's world matrix (shear included)
gives the parallelepiped's origin ``P0`` and edge vectors ``S, T, U``.
"""

import math

import numpy as np

from ..morph_addon import ffd


class LatticeError(Exception):
    """The lattice cannot be used as a control lattice; the message is for the user."""


def resolution(lattice_data):
    return (lattice_data.points_u, lattice_data.points_v, lattice_data.points_w)


def check_resolution(lattice_data, name):
    res = resolution(lattice_data)
    for axis, count in zip("UVW", res):
        if count < 2:
            raise LatticeError(f"lattice '{name}' has 1 point along {axis}: FFD needs at least 2 "
                               "(degree 1) per axis")
        if count - 1 > ffd.MAX_DEGREE:
            raise LatticeError(f"lattice '{name}' has {count} points along {axis}: the most "
                               f"supported is {ffd.MAX_DEGREE + 1} (degree {ffd.MAX_DEGREE})")
    return res


def _points(lattice_data, attr):
    n = len(lattice_data.points)
    flat = np.empty(n * 3, dtype=np.float32)
    lattice_data.points.foreach_get(attr, flat)
    u, v, w = resolution(lattice_data)
    # Blender: index = i + j*u + k*u*v  ->  [k, j, i] ; core: [i, j, k]
    return flat.astype(np.float64).reshape(w, v, u, 3).transpose(2, 1, 0, 3)


def control_points_local(lattice_data):
    """co_deform as (u, v, w, 3) in lattice space."""
    return _points(lattice_data, "co_deform")


def write_control_points_local(lattice_data, grid):
    """Write (u, v, w, 3) lattice-space control points into co_deform."""
    flat = np.ascontiguousarray(np.asarray(grid, dtype=np.float64).transpose(2, 1, 0, 3),
                                dtype=np.float32).ravel()
    lattice_data.points.foreach_set("co_deform", flat)
    lattice_data.update_tag()


#: (lattice data session uid, resolution) -> rest grid, read while not in Edit Mode: in
#: Edit Mode Blender reports points[].co against the wrong array (garbage values). The
#: session uid is never reused within a session; the cache is dropped on load and undo.
_rest_grids = {}


def clear_cache():
    _rest_grids.clear()


def rest_points_local(lattice_data):
    """co (the undeformed grid) as (u, v, w, 3) in lattice space."""
    key = (getattr(lattice_data, "original", lattice_data).session_uid, resolution(lattice_data))
    if getattr(lattice_data, "is_editmode", False):
        grid = _rest_grids.get(key)
        if grid is None:
            raise LatticeError(f"lattice '{lattice_data.name}' was never seen outside Edit Mode: "
                               "leave Edit Mode once so Morph can read its rest grid")
        return grid
    grid = _points(lattice_data, "co")
    _rest_grids[key] = grid
    return grid


def rest_box_local(lattice_data):
    """(min corner, edge lengths) of the undeformed grid in lattice space."""
    return _box(rest_points_local(lattice_data))


def _box(rest_grid):
    rest = rest_grid.reshape(-1, 3)
    lo, hi = rest.min(axis=0), rest.max(axis=0)
    return lo, hi - lo


def box_matrix(lattice_data):
    """4x4 matrix mapping the unit box [-0.5, 0.5]^3 onto the lattice's rest box in
    lattice space (Blender's rest grid spacing depends on how the lattice was made)."""
    lo, size = rest_box_local(lattice_data)
    m = np.diag([*size, 1.0])
    m[:3, 3] = lo + size / 2.0
    return m


def frame(matrix_world, lattice_data):
    """The parallelepiped (P0, S, T, U) in world space (non-orthogonal when sheared)."""
    return _frame(matrix_world, *rest_box_local(lattice_data))


def _frame(matrix_world, lo, size):
    m = np.asarray(matrix_world, dtype=np.float64)
    lin = m[:3, :3]
    origin = lin @ lo + m[:3, 3]
    return origin, lin[:, 0] * size[0], lin[:, 1] * size[1], lin[:, 2] * size[2]


def to_world(matrix_world, points_local):
    m = np.asarray(matrix_world, dtype=np.float64)
    return points_local @ m[:3, :3].T + m[:3, 3]


def to_local(matrix_world, points_world):
    m = np.asarray(matrix_world, dtype=np.float64)
    try:
        inv = np.linalg.inv(m)
    except np.linalg.LinAlgError:
        raise LatticeError("the lattice object has zero scale") from None
    return points_world @ inv[:3, :3].T + inv[:3, 3]


def state(lattice_obj, depsgraph):
    """(matrix_world, control points (u,v,w,3) in lattice space, lattice data) as the
    depsgraph evaluates them: lattice shape keys, keyframes and drivers included.

    In the viewport, a lattice without shape keys is read from its original data, which
    keyframes, drivers and edits reach at once (the depsgraph's copy may lag behind an
    edit made in the same update); renders and shape-keyed lattices use the copy."""
    source = lattice_obj
    rendering = getattr(depsgraph, "mode", 'VIEWPORT') == 'RENDER'
    if depsgraph is not None and (rendering or lattice_obj.data.shape_keys is not None):
        try:
            source = lattice_obj.evaluated_get(depsgraph)
        except (RuntimeError, ReferenceError):
            source = lattice_obj
    data = source.data
    if len(data.points) != math.prod(resolution(data)):
        data = lattice_obj.data
    return np.array(source.matrix_world, dtype=np.float64), control_points_local(data), data


class Reading:
    """A lattice as :func:`state` reads it (``matrix``, ``points``, ``data``), with its
    rest grid and rest box read on first use and kept: one evaluation reads a lattice for
    its signature and again to deform (``EvalContext.lattice`` keeps one reading per
    lattice for the evaluation). ``rest`` raises LatticeError as
    :func:`rest_points_local` does. Its arrays are shared: read-only."""

    __slots__ = ("matrix", "points", "data", "_rest", "_box")

    def __init__(self, lattice_obj, depsgraph):
        self.matrix, self.points, self.data = state(lattice_obj, depsgraph)
        self.matrix.flags.writeable = self.points.flags.writeable = False
        self._rest = self._box = None

    @property
    def rest(self):
        """:func:`rest_points_local` of the data (a read-only view)."""
        if self._rest is None:
            rest = rest_points_local(self.data).view()
            rest.flags.writeable = False
            self._rest = rest
        return self._rest

    @property
    def rest_box(self):
        """:func:`rest_box_local` of the data."""
        if self._box is None:
            self._box = _box(self.rest)
        return self._box

    def frame(self):
        """:func:`frame` of the lattice."""
        return _frame(self.matrix, *self.rest_box)


def cage_lines(control_world, samples=16):
    """The Bezier-deformed cage: every grid line of the lattice (s along the first axis
    at t = j/m, u = k/n, and likewise for the other two axes) mapped by the Bernstein
    volume X(s,t,u) of techniques §5. Returns (L, samples, 3) world points; since the map
    differs from Blender's own lattice interpolation, this is what users should see."""
    control = np.asarray(control_world, dtype=np.float64)
    degrees = [n - 1 for n in control.shape[:3]]
    ramp = np.linspace(0.0, 1.0, samples)
    params = []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for a in np.linspace(0.0, 1.0, degrees[others[0]] + 1):
            for b in np.linspace(0.0, 1.0, degrees[others[1]] + 1):
                stu = np.empty((samples, 3))
                stu[:, axis] = ramp
                stu[:, others[0]] = a
                stu[:, others[1]] = b
                params.append(stu)
    stu = np.concatenate(params)
    return ffd.deform(stu, control).reshape(len(params), samples, 3)
