# SPDX-License-Identifier: GPL-3.0-or-later
"""Seed-vertex warp in Edit Mode: assign a warp deformer's seeds, and the
interactive pull tool (techniques §1) for modelling."""

import bmesh
import bpy
import numpy as np
from bpy.props import EnumProperty, FloatVectorProperty, IntProperty
from bpy_extras import view3d_utils
from mathutils import Vector

from ..morph_addon import warp
from . import live
from .stack_ops import editable_mesh_object

METRICS = (
    ('HOPS', "Edges (Hops)", "Minimum number of edges to a seed (the seed's method)"),
    ('GEODESIC', "Edge Length", "Shortest path along edges, in units of the mean edge length"),
    ('EUCLIDEAN', "Euclidean", "Straight-line distance, in units of the mean edge length"),
)


def _edit_mesh_poll(cls, context):
    if not editable_mesh_object(cls, context):
        return False
    if context.mode != 'EDIT_MESH':
        cls.poll_message_set("Works in Edit Mode: press Tab and select the seed vertices")
        return False
    return True


def _bmesh_arrays(bm):
    bm.verts.ensure_lookup_table()
    co = np.array([v.co for v in bm.verts], dtype=np.float64).reshape(-1, 3)
    edges = np.array([(e.verts[0].index, e.verts[1].index) for e in bm.edges],
                     dtype=np.int64).reshape(-1, 2)
    selected = np.array([v.select for v in bm.verts], dtype=bool)
    return co, edges, selected


class MORPH_OT_warp_assign_seeds(bpy.types.Operator):
    """Make the selected vertices the seeds of the active Warp deformer (a vertex group) and bind it"""
    bl_idname = "morph.warp_assign_seeds"
    bl_label = "Assign Seeds"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        if not _edit_mesh_poll(cls, context):
            return False
        d = context.object.morph.active
        if d is None or d.kind != 'WARP':
            cls.poll_message_set("The active Morph deformer is not a Warp")
            return False
        return True

    def execute(self, context):
        obj = context.object
        d = obj.morph.active
        bm = bmesh.from_edit_mesh(obj.data)
        selected = [v for v in bm.verts if v.select]
        if not selected:
            self.report({'ERROR'}, "Select the seed vertices first")
            return {'CANCELLED'}
        name = d.seed_group or f"Morph Seeds {d.name}"
        group = obj.vertex_groups.get(name) or obj.vertex_groups.new(name=name)
        layer = bm.verts.layers.deform.verify()
        for v in bm.verts:
            weights = v[layer]
            if v.select:
                weights[group.index] = 1.0
            elif group.index in weights:
                del weights[group.index]
        bmesh.update_edit_mesh(obj.data, loop_triangles=False, destructive=False)
        d.seed_group = group.name
        d.bound_vertex_count = len(bm.verts)
        live.invalidate(obj)
        self.report({'INFO'}, f"{len(selected)} seed vertices in '{group.name}'")
        return {'FINISHED'}


class MORPH_OT_pull_seeds(bpy.types.Operator):
    """Pull the selected vertices; neighbours within n edges follow by S(i).
    Drag to move, Wheel: n, Ctrl+Wheel: k, click/Enter to confirm, right-click/Esc to cancel"""
    bl_idname = "morph.pull_seeds"
    bl_label = "Pull Seed Vertices"
    bl_options = {'REGISTER', 'UNDO', 'GRAB_CURSOR', 'BLOCKING'}

    displacement: FloatVectorProperty(
        name="Displacement", description="D: how far the selected (seed) vertices move",
        size=3, subtype='TRANSLATION',
    )
    reach: IntProperty(name="Reach (n)", description="n: vertices up to n edges away move",
                       default=3, min=0, soft_max=50)
    shape: IntProperty(name="Shape (k)",
                       description="k: 0 linear, k < 0 more elastic, k > 0 more rigid",
                       default=0, soft_min=-10, soft_max=10)
    metric: EnumProperty(name="Distance", items=METRICS, default='HOPS',
                         description="How the distance i to the seeds is measured")

    @classmethod
    def poll(cls, context):
        return _edit_mesh_poll(cls, context)

    # -- shared by execute (redo panel, scripts) and the modal tool ------------------
    def _prepare(self, context):
        self._obj = context.object
        self._bm = bmesh.from_edit_mesh(self._obj.data)
        self._rest, edges, selected = _bmesh_arrays(self._bm)
        self._seeds = np.flatnonzero(selected)
        if self._seeds.size == 0:
            self.report({'ERROR'}, "Select the vertices to pull first")
            return False
        try:
            self._distance = warp.distance(self._rest, edges, self._seeds, metric=self.metric)
        except ValueError as exc:
            self.report({'ERROR'}, str(exc))
            return False
        return True

    def _apply(self):
        factor = warp.pull_weights(self._distance, self.reach, self.shape)
        self._write(warp.displace(self._rest, factor, np.asarray(self.displacement,
                                                                  dtype=np.float64)))

    def _write(self, coords):
        for v, c in zip(self._bm.verts, coords.tolist()):
            v.co = c
        bmesh.update_edit_mesh(self._obj.data, loop_triangles=True, destructive=False)

    def execute(self, context):
        if not self._prepare(context):
            return {'CANCELLED'}
        self._apply()
        return {'FINISHED'}

    # -- modal ---------------------------------------------------------------------
    def invoke(self, context, event):
        if context.region_data is None:
            return self.execute(context)
        if not self._prepare(context):
            return {'CANCELLED'}
        world = self._obj.matrix_world
        self._pivot = world @ Vector(self._rest[self._seeds].mean(axis=0))
        self._to_local = world.inverted_safe().to_3x3()
        self._start = (event.mouse_region_x, event.mouse_region_y)
        self.displacement = (0.0, 0.0, 0.0)
        self._header(context)
        context.window_manager.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def _header(self, context):
        d = self.displacement
        context.area.header_text_set(
            f"Pull: D = ({d[0]:.3f}, {d[1]:.3f}, {d[2]:.3f})   n = {self.reach} (Wheel)   "
            f"k = {self.shape} (Ctrl+Wheel)   Click/Enter: confirm   Right-click/Esc: cancel")

    def _finish(self, context):
        context.area.header_text_set(None)

    def modal(self, context, event):
        if event.type == 'MOUSEMOVE':
            region, rv3d = context.region, context.region_data
            a = view3d_utils.region_2d_to_location_3d(region, rv3d, self._start, self._pivot)
            b = view3d_utils.region_2d_to_location_3d(
                region, rv3d, (event.mouse_region_x, event.mouse_region_y), self._pivot)
            self.displacement = self._to_local @ (b - a)
        elif event.type in {'WHEELUPMOUSE', 'WHEELDOWNMOUSE'} and event.value == 'PRESS':
            step = 1 if event.type == 'WHEELUPMOUSE' else -1
            if event.ctrl:
                self.shape += step
            else:
                self.reach = max(0, self.reach + step)
        elif event.type in {'LEFTMOUSE', 'RET', 'NUMPAD_ENTER'} and event.value == 'PRESS':
            self._apply()
            self._finish(context)
            return {'FINISHED'}
        elif event.type in {'RIGHTMOUSE', 'ESC'} and event.value == 'PRESS':
            self._write(self._rest)
            self._finish(context)
            return {'CANCELLED'}
        else:
            return {'RUNNING_MODAL'}
        self._apply()
        self._header(context)
        return {'RUNNING_MODAL'}


classes = (
    MORPH_OT_warp_assign_seeds,
    MORPH_OT_pull_seeds,
)

register, unregister = bpy.utils.register_classes_factory(classes)
