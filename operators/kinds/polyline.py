# SPDX-License-Identifier: GPL-3.0-or-later
"""Polyline (techniques §3): vertices keep their place relative to a polyline's segments (a Poly
curve) as it is edited: each vertex belongs to a segment (the boundary lines are the
bisectors between segments and the perpendiculars at the ends), with its signed distance
d and ratio r = d2/d1 kept. Bind records the polyline in a rigid frame of its plane; the
mesh side is bound once (like Blender's Surface Deform)."""

import bpy
import numpy as np
from bpy.props import CollectionProperty, FloatVectorProperty, PointerProperty, StringProperty

from ...morph_addon import polyline
from .. import curves
from .. import lattice as lattices
from .base import (DeformerError, Kind, bind_and_reevaluate, check_invertible, control_object,
                   core, in_scene, orthonormal_frame, planar, relative,
                   selected_meshes)

BOUNDARY_COLOR = (0.85, 0.3, 1.0, 0.8)
#: binding work (``polyline.bind_cost``) above which the Bind operator binds in a worker
#: thread with progress and Esc (about a second here)
LONG_BIND_WORK = 2_000_000


class MorphPoint(bpy.types.PropertyGroup):
    """A stored point (e.g. the polyline as it was when the deformer was bound)."""
    co: FloatVectorProperty(name="Position", size=3, subtype='TRANSLATION',
                            description="Position in the curve's local space")


def _curve_poll(_self, obj):
    return obj.type == 'CURVE'


class Polyline(Kind):
    id = 'POLYLINE'
    number = 7
    label = "Polyline"
    icon = 'IPO_LINEAR'
    description = ("Vertices keep their position relative to a polyline's segments "
                   "(a Poly curve) as it is edited (techniques §3)")
    params = ()
    uses_frame = False
    add_operator = "morph.add_polyline"
    controls = ("curve_object",)
    classes = (MorphPoint,)
    overlay_toggle = ("show_polyline_boundaries", "Polyline Boundaries",
                      "Draw the boundary lines (bisectors and end perpendiculars) of "
                      "polyline deformers on selected objects")
    properties = {
        "curve_object": PointerProperty(
            type=bpy.types.Object, name="Polyline", poll=_curve_poll, update=bind_and_reevaluate,
            description=("Control polyline: the first (Poly) spline of this curve, in its local "
                         "XY plane; picking a curve binds to it as it is now"),
        ),
        "polyline_rest": CollectionProperty(
            type=MorphPoint, name="Bound Polyline",
            description="The polyline's points when the deformer was bound, in its plane (internal)",
        ),
        "polyline_frame": FloatVectorProperty(
            name="Bound Plane", size=16, options={'HIDDEN'},
            default=(1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1),
            description="The polyline's plane when bound, in the object's space (internal)",
        ),
        "polyline_curve": StringProperty(
            name="Bound Curve", options={'HIDDEN'},
            description="Name of the curve the polyline binding was made with (internal)",
        ),
    }

    def signature(self, d, ctx):
        curve = d.curve_object
        if curve is None or curve.type != 'CURVE':
            return (None,)
        try:
            points = curves.points_local(curve, ctx.depsgraph)
        except curves.CurveError as exc:
            points = str(exc)       # a changed problem re-evaluates (no stale message)
        return (curve.name, in_scene(curve), np.array(curve.matrix_world).tobytes(),
                points if isinstance(points, str) else points.tobytes(), self.rest(d).tobytes(),
                tuple(d.polyline_frame), d.polyline_curve,
                np.asarray(ctx.world, dtype=np.float64).tobytes())

    @staticmethod
    def rest(d):
        return np.array([p.co[:] for p in d.polyline_rest], dtype=np.float64).reshape(-1, 3)

    @staticmethod
    def frame_world(d, world):
        """The bind plane in world space: stored in the mesh object's space, so it moves
        with the object; made orthonormal again in case the object's scale changed."""
        frame_obj = np.array(d.polyline_frame, dtype=np.float64).reshape(4, 4)
        return orthonormal_frame(np.asarray(world, dtype=np.float64) @ frame_obj)

    def on_bind(self, obj, d):
        """Record the polyline as it is now, in a rigid frame of the curve's plane."""
        d.polyline_rest.clear()
        d.polyline_curve = ""
        curve = d.curve_object
        if curve is None or curve.type != 'CURVE':
            return
        try:
            points = curves.points_local(curve)
        except curves.CurveError:
            return
        matrix = np.array(curve.matrix_world, dtype=np.float64)
        world = np.array(obj.matrix_world, dtype=np.float64)
        try:
            check_invertible(matrix, "the curve")
            check_invertible(world, "the object")
            frame = orthonormal_frame(matrix)
        except DeformerError:
            return          # stays unbound: the deformer reports it
        d.polyline_frame = tuple((np.linalg.inv(world) @ frame).ravel())   # row-major
        in_frame = lattices.to_local(frame, lattices.to_world(matrix, points))
        for p in in_frame:
            d.polyline_rest.add().co = tuple(p)
        d.polyline_curve = curve.name

    def deform(self, d, co, ctx):
        curve = control_object(d.curve_object, 'CURVE',
                               "polyline (pick a Curve, or use Add Polyline)", d)
        try:
            points = curves.points_local(curve, ctx.depsgraph)
        except curves.CurveError as exc:
            raise DeformerError(str(exc)) from None
        rest = self.rest(d)
        if len(rest) < 2 or d.polyline_curve != curve.name:
            raise DeformerError(f"not bound to '{curve.name}' yet: press Bind")
        if len(rest) != len(points):
            raise DeformerError(f"needs Bind: the polyline has {len(points)} points, "
                                f"it was bound with {len(rest)}")
        matrix = np.array(curve.matrix_world, dtype=np.float64)
        check_invertible(matrix, f"curve '{curve.name}'")
        world = np.asarray(ctx.world, dtype=np.float64)
        check_invertible(world, "the object")
        frame = self.frame_world(d, world)
        now = lattices.to_local(frame, lattices.to_world(matrix, points))
        key = ("polyline", relative(frame, world), rest.tobytes())

        def deform_xy(xy):
            # Bound once (like Blender's Surface Deform): later changes of the shape this
            # deformer receives (animated shape keys, earlier deformers) move by the
            # polyline's displacement at the bound positions, without binding again.
            def make():
                take = ctx.defer_binds
                if take is not None and (polyline.bind_cost(len(xy), len(rest))[0]
                                         > LONG_BIND_WORK):
                    take(d.uid, key, np.array(xy), rest[:, :2].copy())
                    raise DeformerError("binding (see the progress bar; Esc cancels)")
                return core(polyline.bind, xy, rest[:, :2])

            binding, bound_xy = ctx.cache.bound_once(d.uid, xy, key, make)
            out = core(polyline.deform, binding, now[:, :2])
            if bound_xy is not xy:
                out = out + (xy - bound_xy)
            return out

        return planar(co, ctx, frame, deform_xy, d.uid)

    # -- overlay: the boundary lines --------------------------------------------------------
    def overlay(self, context, obj, d, depsgraph, cache):
        curve = d.curve_object
        if curve is None or obj not in selected_meshes(context):
            return []
        try:
            local = curves.points_local(curve)
        except curves.CurveError:
            return []
        matrix = np.array(curve.matrix_world)
        try:
            lines = boundary_lines(lattices.to_world(matrix, local), matrix, _half_size(obj))
        except DeformerError:
            return []
        return [] if lines is None else [('LINES', lines.astype(np.float32), BOUNDARY_COLOR)]

    def draw(self, layout, obj, d):
        layout.prop(d, "curve_object")
        bound = len(d.polyline_rest)
        layout.label(text=f"Bound to {bound} polyline points" if bound else "Not bound",
                     icon='LINKED' if bound else 'UNLINKED')
        layout.operator("morph.bind_deformer", icon='FILE_REFRESH', text="Bind")


def boundary_lines(points, matrix, reach):
    """Line pairs through the polyline ``points`` (P, 3) (world) along their boundary
    lines in the plane of ``matrix`` (the curve's world matrix), ``reach`` to each side.
    The lines are the core's (``polyline.boundary_slopes``: ``s = c_A d`` through a
    segment's start, ``s = L + c_B d`` through its end, in the segment's frame), so the
    overlay shows what binding uses; a polyline the core refuses draws nothing (None)."""
    frame = orthonormal_frame(matrix)
    local = lattices.to_local(frame, points)[:, :2]
    try:
        c_a, c_b = polyline.boundary_slopes(local)
    except ValueError:
        return None
    t = np.diff(local, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    n = np.stack((-t[:, 1], t[:, 0]), axis=1)                  # left normals
    along = np.concatenate((c_a[:, None] * t + n, c_b[-1] * t[-1:] + n[-1:]))
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    direction = along[:, :1] * frame[:3, 0] + along[:, 1:] * frame[:3, 1]
    pairs = np.stack((points - reach * direction, points + reach * direction), axis=1)
    return pairs.reshape(-1, 3)


def _half_size(obj):
    m = np.array(obj.matrix_world, dtype=np.float64)
    corners = np.array([c[:] for c in obj.bound_box]) @ m[:3, :3].T + m[:3, 3]
    return max(0.5 * float(np.linalg.norm(corners.max(0) - corners.min(0))), 1e-3)


KIND = Polyline()
