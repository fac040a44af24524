# SPDX-License-Identifier: GPL-3.0-or-later
"""2D Grid (techniques §2): bilinear deformation by a grid of cells, a flat Blender Lattice
(points W = 1) in its local XY plane:
P = (1-v)((1-u)P00 + uP10) + v((1-u)P01 + uP11); the normal coordinate is carried."""

import bpy
import numpy as np
from bpy.props import PointerProperty

from ...morph_addon import grid2d
from .. import lattice as lattices
from .base import (DeformerError, Kind, check_invertible, control_object, core, in_scene,
                   lattice_poll, lattice_signature, planar, rebind_and_reevaluate, relative)


class Grid2D(Kind):
    id = 'GRID2D'
    number = 6
    label = "2D Grid"
    icon = 'MESH_GRID'
    description = ("Bilinear deformation by a grid of cells (a flat Blender Lattice, "
                   "points W = 1) in its local XY plane (techniques §2)")
    params = ()
    uses_frame = False
    add_operator = "morph.add_grid2d"
    controls = ("grid_object",)
    properties = {
        "grid_object": PointerProperty(
            type=bpy.types.Object, name="Grid", poll=lattice_poll, update=rebind_and_reevaluate,
            description=("Control grid: a flat Lattice (points W = 1); vertices are bound in its "
                         "local XY plane, the coordinate normal to it is carried unchanged"),
        ),
    }

    def signature(self, d, ctx):
        grid = d.grid_object
        return (lattice_signature(grid, ctx.depsgraph, ctx.lattice),
                grid is not None and in_scene(grid),
                np.asarray(ctx.world, dtype=np.float64).tobytes())

    def deform(self, d, co, ctx):
        grid = control_object(d.grid_object, 'LATTICE',
                              "grid (pick a flat Lattice, or use Add 2D Grid)", d)
        reading = ctx.lattice(grid)
        matrix, points, data = reading.matrix, reading.points, reading.data
        u, v, w = lattices.resolution(data)
        try:
            rest_points = reading.rest
        except lattices.LatticeError as exc:
            raise DeformerError(str(exc)) from None
        if w != 1 or u < 2 or v < 2:
            raise DeformerError(f"'{grid.name}' must be a flat lattice with at least "
                                f"2 x 2 x 1 points (it has {u} x {v} x {w})")
        check_invertible(matrix, f"grid '{grid.name}'")
        rest = rest_points[:, :, 0, :2]
        origin = rest[0, 0]
        cell = (rest[-1, -1] - rest[0, 0]) / (u - 1, v - 1)
        control = points[:, :, 0, :2]
        world = np.asarray(ctx.world, dtype=np.float64)
        key = ("grid", relative(matrix, world), rest.tobytes())

        def deform_xy(xy):
            binding = ctx.cache.binding(
                d.uid, xy, key, lambda: core(grid2d.bind, xy, origin, cell, (u - 1, v - 1)))
            return core(grid2d.deform, binding, control)

        return planar(co, ctx, matrix, deform_xy, d.uid)

    def draw(self, layout, obj, d):
        layout.prop(d, "grid_object")
        if d.grid_object is not None and d.grid_object.type == 'LATTICE':
            data = d.grid_object.data
            layout.label(text=f"{data.points_u - 1} x {data.points_v - 1} cells, "
                              "edit the grid in Edit Mode", icon='MESH_GRID')


KIND = Grid2D()
