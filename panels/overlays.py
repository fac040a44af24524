# SPDX-License-Identifier: GPL-3.0-or-later
"""Viewport overlays that show what the deformers do (toggles in the Viewport Overlays
popover, "Morph" section; saved with the scene):

* FFD cages: Blender draws a lattice with its own interpolation; Morph's FFD is the
  Bernstein map of SPEC 5, which differs, so the true deformed iso-lines are drawn on top
  (a child lattice of a hierarchy is drawn moved by its parent, as it acts);
* warp falloff: the vertices a warp moves, coloured by their S(i) (SPEC 1), red at the
  seed (S = 1) through yellow to blue at the edge of the reach;
* polyline boundary lines: the bisectors and end perpendiculars through the polyline's
  points that decide which segment a vertex belongs to (SPEC 3)."""

import bpy
import numpy as np
from bpy.props import BoolProperty, FloatProperty, PointerProperty

from ..morph_addon import polyline as polylines
from ..operators import curves, kinds, lattice as lattices, live

_handle = None
COLOR = (1.0, 0.55, 0.1, 0.9)
CHILD_COLOR = (0.2, 0.8, 1.0, 0.9)
BOUNDARY_COLOR = (0.85, 0.3, 1.0, 0.8)


def cage_segments(context):
    """(segments (K, 3) as line pairs, colour) for every visible FFD of visible meshes."""
    depsgraph = context.evaluated_depsgraph_get()
    out = []
    for obj in context.visible_objects:
        if obj.type != 'MESH':
            continue
        ffds = [d for d in obj.morph.deformers if d.kind == 'FFD' and d.enabled
                and d.show_viewport and d.lattice_object is not None]
        for d in ffds:
            try:
                _, _, _, _, control = kinds.KINDS['FFD'].tool(d, depsgraph)
                lines = lattices.cage_lines(control)
                if d.ffd_parent is not None:
                    lines = _through_parent(lines, d.ffd_parent, depsgraph)
            except (kinds.DeformerError, lattices.LatticeError, ValueError):
                continue
            pairs = np.stack([lines[:, :-1], lines[:, 1:]], axis=2).reshape(-1, 3)
            out.append((pairs.astype(np.float32), CHILD_COLOR if d.ffd_parent else COLOR))
    return out


def _through_parent(lines, parent, depsgraph):
    from ..morph_addon import ffd
    matrix, points, data = lattices.state(parent, depsgraph)
    origin, s, t, u = lattices.frame(matrix, data)
    flat = lines.reshape(-1, 3)
    binding = ffd.FFD(flat, origin, s, t, u, tuple(n - 1 for n in points.shape[:3]))
    return binding.deform(lattices.to_world(matrix, points)).reshape(lines.shape)


def warp_points(context):
    """(positions (K, 3) world, colours (K, 4)) of the vertices each warp of the selected
    meshes moves, coloured by the S(i) of the last evaluation (SPEC 1)."""
    depsgraph = context.evaluated_depsgraph_get()
    out_p, out_c = [], []
    for obj in _selected_meshes(context):
        warps = [d for d in obj.morph.deformers if d.kind == 'WARP' and d.enabled
                 and d.show_viewport]
        if not warps:
            continue
        positions = None
        for d in warps:
            falloff = live.warp_falloff(obj, d)
            if falloff is None:
                continue
            factor, moved = falloff
            if positions is None:
                positions = _world_positions(obj, depsgraph)
                if positions is None:
                    break
            if moved.size == 0 or moved.max() >= positions.shape[0]:
                continue
            out_p.append(positions[moved])
            out_c.append(falloff_colours(factor[moved]))
    if not out_p:
        return np.zeros((0, 3), np.float32), np.zeros((0, 4), np.float32)
    return (np.concatenate(out_p).astype(np.float32),
            np.concatenate(out_c).astype(np.float32))


def falloff_colours(s):
    """RGBA per S value: 1 red, 0.5 yellow-green, towards 0 blue."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    r = np.clip(2.0 * s, 0.0, 1.0)
    g = 1.0 - np.abs(2.0 * s - 1.0)
    b = np.clip(1.0 - 2.0 * s, 0.0, 1.0)
    return np.stack((r, g, b, np.full_like(s, 0.95)), axis=1)


def polyline_segments(context):
    """Line pairs (K, 3) of every polyline deformer's boundary lines (SPEC 3) on the
    selected meshes: through each point of the curve as it is now, the bisector of the
    neighbouring segments (the perpendicular at the two ends), in the curve's plane,
    reaching half the mesh's size to either side."""
    out = []
    for obj in _selected_meshes(context):
        for d in obj.morph.deformers:
            curve = d.curve_object
            if d.kind != 'POLYLINE' or not d.enabled or not d.show_viewport or curve is None:
                continue
            try:
                local = curves.points_local(curve)
            except curves.CurveError:
                continue
            matrix = np.array(curve.matrix_world)
            try:
                lines = boundary_lines(lattices.to_world(matrix, local), matrix,
                                       _half_size(obj))
            except kinds.DeformerError:
                continue
            if lines is not None:
                out.append(lines)
    return np.concatenate(out).astype(np.float32) if out else np.zeros((0, 3), np.float32)


def boundary_lines(points, matrix, reach):
    """Line pairs through the polyline ``points`` (P, 3) (world) along their boundary
    lines in the plane of ``matrix`` (the curve's world matrix), ``reach`` to each side.
    The lines are the core's (``polyline.boundary_slopes``: ``s = c_A d`` through a
    segment's start, ``s = L + c_B d`` through its end, in the segment's frame), so the
    overlay shows what binding uses; a polyline the core refuses draws nothing (None)."""
    frame = kinds.orthonormal_frame(matrix)
    local = lattices.to_local(frame, points)[:, :2]
    try:
        c_a, c_b = polylines.boundary_slopes(local)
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


def _selected_meshes(context):
    chosen = [o for o in context.selected_objects if o.type == 'MESH']
    active = context.active_object
    if active is not None and active.type == 'MESH' and active not in chosen:
        chosen.append(active)
    return [o for o in chosen if o.visible_get()]


def _world_positions(obj, depsgraph):
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.data
    if mesh is None or len(mesh.vertices) != len(obj.data.vertices):
        return None
    m = np.array(obj.matrix_world, dtype=np.float64)
    return live.read_positions(mesh) @ m[:3, :3].T + m[:3, 3]


def _half_size(obj):
    m = np.array(obj.matrix_world, dtype=np.float64)
    corners = np.array([c[:] for c in obj.bound_box]) @ m[:3, :3].T + m[:3, 3]
    return max(0.5 * float(np.linalg.norm(corners.max(0) - corners.min(0))), 1e-3)


class MorphOverlaySettings(bpy.types.PropertyGroup):
    show_ffd_cage: BoolProperty(
        name="FFD Cages", default=True,
        description="Draw each FFD lattice's Bezier-deformed cage (the map Morph's FFD uses)")
    show_warp_falloff: BoolProperty(
        name="Warp Falloff", default=True,
        description="Colour the vertices a warp moves by their S(i) on selected objects "
                    "(red: the seed, blue: the edge of the reach)")
    show_polyline_boundaries: BoolProperty(
        name="Polyline Boundaries", default=True,
        description="Draw the boundary lines (bisectors and end perpendiculars) of "
                    "polyline deformers on selected objects")
    point_size: FloatProperty(
        name="Point Size", default=6.0, min=1.0, max=30.0,
        description="Size of the warp falloff points in pixels")


class MORPH_PT_overlay(bpy.types.Panel):
    """The Morph section of the Viewport Overlays popover."""
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'HEADER'
    bl_parent_id = "VIEW3D_PT_overlay"
    bl_label = "Morph"

    def draw(self, context):
        settings = context.scene.morph_overlay
        layout = self.layout
        layout.active = getattr(context.space_data.overlay, "show_overlays", True)
        col = layout.column(align=True)
        col.prop(settings, "show_ffd_cage")
        col.prop(settings, "show_warp_falloff")
        col.prop(settings, "show_polyline_boundaries")
        row = col.row()
        row.active = settings.show_warp_falloff
        row.prop(settings, "point_size")


def draw():
    context = bpy.context
    space = context.space_data
    if space is None or not getattr(space.overlay, "show_overlays", True):
        return
    settings = getattr(context.scene, "morph_overlay", None)
    if settings is None:
        return
    import gpu
    from gpu_extras.batch import batch_for_shader
    gpu.state.blend_set('ALPHA')
    if settings.show_ffd_cage or settings.show_polyline_boundaries:
        shader = gpu.shader.from_builtin('UNIFORM_COLOR')
        gpu.state.line_width_set(2.0)
        lines = cage_segments(context) if settings.show_ffd_cage else []
        if settings.show_polyline_boundaries:
            boundary = polyline_segments(context)
            if boundary.size:
                lines.append((boundary, BOUNDARY_COLOR))
        for segments, color in lines:
            batch = batch_for_shader(shader, 'LINES', {"pos": segments})
            shader.uniform_float("color", color)
            batch.draw(shader)
        gpu.state.line_width_set(1.0)
    if settings.show_warp_falloff:
        positions, colours = warp_points(context)
        if positions.size:
            try:    # Blender 4.5+: sized points that every GPU backend draws
                shader = gpu.shader.from_builtin('POINT_FLAT_COLOR')
                shader.uniform_float("size", settings.point_size)
            except (ValueError, TypeError):
                shader = gpu.shader.from_builtin('FLAT_COLOR')
            gpu.state.point_size_set(settings.point_size)
            gpu.state.depth_test_set('LESS_EQUAL')
            batch = batch_for_shader(shader, 'POINTS', {"pos": positions, "color": colours})
            batch.draw(shader)
            gpu.state.depth_test_set('NONE')
            gpu.state.point_size_set(1.0)
    gpu.state.blend_set('NONE')


classes = (MorphOverlaySettings, MORPH_PT_overlay)


def register():
    global _handle
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.morph_overlay = PointerProperty(
        type=MorphOverlaySettings, name="Morph Overlays",
        description="Which Morph overlays the 3D Viewport draws")
    if _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(draw, (), 'WINDOW', 'POST_VIEW')


def unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, 'WINDOW')
        _handle = None
    del bpy.types.Scene.morph_overlay
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
