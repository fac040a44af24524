# SPDX-License-Identifier: GPL-3.0-or-later
"""Add a 2D grid (a flat Lattice) or a control polyline (a Poly curve) to a mesh, as a
GRID2D or POLYLINE deformer (techniques §2 and 3)."""

import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty, IntProperty, IntVectorProperty

from . import lattice as lattices
from . import common, kinds, live
from .common import follow
from .stack_ops import add_deformer, editable_mesh_object, report_added

PLANES = (
    ('XY', "XY", "The object's XY plane (Z is carried unchanged)"),
    ('XZ', "XZ", "The object's XZ plane (Y is carried unchanged)"),
    ('YZ', "YZ", "The object's YZ plane (X is carried unchanged)"),
)
PLANE_AXES = {'XY': (0, 1, 2), 'XZ': (0, 2, 1), 'YZ': (1, 2, 0)}


def plane_matrix(origin, e1, e2):
    """4x4 matrix whose XY plane is spanned by unit vectors e1, e2 through origin."""
    normal = np.cross(e1, e2)
    m = np.identity(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = e1, e2, normal, origin
    return m


def _collection(obj, context):
    return obj.users_collection[0] if obj.users_collection else context.scene.collection


class MORPH_OT_add_grid2d(bpy.types.Operator):
    """Add a 2D grid deformation: a flat Lattice (points W = 1) fitted to the object in the chosen plane, and a 2D Grid deformer bound to it"""
    bl_idname = "morph.add_grid2d"
    bl_label = "Add 2D Grid"
    bl_options = {'REGISTER', 'UNDO'}

    cells: IntVectorProperty(name="Cells", size=2, default=(4, 4), min=1, max=63,
                             description="Grid cells along the plane's two axes")
    plane: EnumProperty(name="Plane", items=PLANES, default='XY',
                        description="Plane of the object the grid lies in")
    margin: FloatProperty(name="Margin", default=0.02, min=0.0, soft_max=0.5,
                          description="Extra size around the fitted grid, relative to its size")

    @classmethod
    def poll(cls, context):
        return editable_mesh_object(cls, context)

    def execute(self, context):
        obj = context.object
        if obj.mode == 'EDIT':
            obj.update_from_editmode()
        bounds = common.vertex_bounds(obj, False)
        if bounds is None:
            self.report({'ERROR'}, "The mesh has no vertices to fit a grid to")
            return {'CANCELLED'}
        lo, hi = bounds
        a, b, _n = PLANE_AXES[self.plane]
        size = np.maximum(hi - lo, max(float((hi - lo).max()) * 0.05, 1e-3)) * (1 + self.margin)
        centre = (lo + hi) / 2.0
        data = bpy.data.lattices.new(f"{obj.name} Grid")
        grid = kinds.base.mark_created(bpy.data.objects.new(data.name, data))
        _collection(obj, context).objects.link(grid)
        # With an object, Blender keeps the rest grid in the unit box when resized later.
        data.points_u, data.points_v, data.points_w = self.cells[0] + 1, self.cells[1] + 1, 1
        rest = lattices.rest_points_local(data)[:, :, 0, :2].reshape(-1, 2)
        r_lo, r_size = rest.min(axis=0), rest.max(axis=0) - rest.min(axis=0)
        e1, e2 = np.eye(3)[a], np.eye(3)[b]
        local = plane_matrix(centre, e1, e2)
        local[:3, 0] *= size[a] / r_size[0]
        local[:3, 1] *= size[b] / r_size[1]
        local[:3, 3] -= local[:3, 0] * (r_lo[0] + r_size[0] / 2) + local[:3, 1] * (r_lo[1] + r_size[1] / 2)
        follow(grid, obj, local)
        d = add_deformer(obj, 'GRID2D')
        d.grid_object = grid
        live.evaluate_object(obj, force=True)
        report_added(self, obj, d, f"Added {d.name} with grid '{grid.name}'")
        return {'FINISHED'}


def edge_chain(obj):
    """Selected edges of the mesh as one ordered open chain of vertex indices."""
    mesh = obj.data
    edges = [tuple(e.vertices) for e in mesh.edges if e.select]
    if not edges:
        raise ValueError("Select a chain of edges in Edit Mode")
    neighbours = {}
    for a, b in edges:
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    ends = [v for v, n in neighbours.items() if len(n) == 1]
    if any(len(n) > 2 for n in neighbours.values()) or len(ends) != 2:
        raise ValueError("The selected edges must form one open chain (no branches, no loop)")
    chain, previous = [min(ends)], None
    while len(chain) <= len(edges):
        nxt = [v for v in neighbours[chain[-1]] if v != previous]
        if not nxt:
            break
        previous = chain[-1]
        chain.append(nxt[0])
    if len(chain) != len(edges) + 1:
        raise ValueError("The selected edges must form one connected chain")
    return chain


class MORPH_OT_add_polyline(bpy.types.Operator):
    """Add a polyline deformation: a Poly curve made from the selected edge chain (Edit Mode) or a straight line along the object's longest axis, and a Polyline deformer bound to it"""
    bl_idname = "morph.add_polyline"
    bl_label = "Add Polyline"
    bl_options = {'REGISTER', 'UNDO'}

    source: EnumProperty(
        name="From", default='LINE', description="Where the polyline comes from",
        items=(('LINE', "Straight Line", "A straight line along the object's longest axis"),
               ('EDGES', "Selected Edges", "The selected chain of edges (Edit Mode)")),
    )
    points: IntProperty(name="Points", default=5, min=2, max=1000,
                        description="Points of the straight line")

    @classmethod
    def poll(cls, context):
        return editable_mesh_object(cls, context)

    def invoke(self, context, event):
        self.source = 'EDGES' if context.object.mode == 'EDIT' else 'LINE'
        return self.execute(context)

    def execute(self, context):
        obj = context.object
        if obj.mode == 'EDIT':
            obj.update_from_editmode()
        co = live.read_positions(obj.data).astype(np.float64)
        if len(co) == 0:
            self.report({'ERROR'}, "The mesh has no vertices")
            return {'CANCELLED'}
        if self.source == 'EDGES':
            try:
                chain = co[edge_chain(obj)]
            except ValueError as exc:
                self.report({'ERROR'}, str(exc))
                return {'CANCELLED'}
            centre = chain.mean(axis=0)
            _, _, vt = np.linalg.svd(chain - centre)
            e1, e2 = vt[0], vt[1]
            if np.dot(chain[-1] - chain[0], e1) < 0:
                e1 = -e1
            frame = plane_matrix(centre, e1, e2)
            inv = np.linalg.inv(frame)
            local = chain @ inv[:3, :3].T + inv[:3, 3]
            local[:, 2] = 0.0
        else:
            lo, hi = co.min(axis=0), co.max(axis=0)
            order = np.argsort(hi - lo)[::-1]
            e1, e2 = np.eye(3)[order[0]], np.eye(3)[order[1]]
            if np.linalg.det(np.stack([e1, e2, np.cross(e1, e2)])) < 0:
                e2 = -e2
            frame = plane_matrix((lo + hi) / 2.0, e1, e2)
            half = (hi - lo)[order[0]] / 2.0
            local = np.zeros((self.points, 3))
            local[:, 0] = np.linspace(-half, half, self.points)
        steps = np.linalg.norm(np.diff(local, axis=0), axis=1)
        if steps.min() <= 1e-9 * max(float(steps.max()), 1e-12):
            self.report({'ERROR'}, "The polyline would have repeated points (zero-length "
                                   "segments): select a chain without overlapping vertices, or "
                                   "give the object some extent")
            return {'CANCELLED'}
        curve = bpy.data.curves.new(f"{obj.name} Polyline", 'CURVE')
        curve.dimensions = '3D'
        spline = curve.splines.new('POLY')
        spline.points.add(len(local) - 1)
        spline.points.foreach_set("co", np.column_stack([local, np.ones(len(local))]).ravel())
        curve_obj = kinds.base.mark_created(bpy.data.objects.new(curve.name, curve))
        _collection(obj, context).objects.link(curve_obj)
        follow(curve_obj, obj, frame)
        context.view_layer.update()          # world matrices for the binding
        d = add_deformer(obj, 'POLYLINE')
        d.curve_object = curve_obj           # binds to the curve as it is now
        live.evaluate_object(obj, force=True)
        report_added(self, obj, d, f"Added {d.name} with polyline '{curve_obj.name}'")
        return {'FINISHED'}


classes = (
    MORPH_OT_add_grid2d,
    MORPH_OT_add_polyline,
)

register, unregister = bpy.utils.register_classes_factory(classes)
