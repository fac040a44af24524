# SPDX-License-Identifier: GPL-3.0-or-later
"""Viewport overlays that show what the deformers do (toggles in the Viewport Overlays
popover, "Morph" section; saved with the scene):

* FFD cages: Blender draws a lattice with its own interpolation; Morph's FFD is the
  Bernstein map of techniques §5, which differs, so the true deformed iso-lines are drawn on top
  (a child lattice of a hierarchy is drawn moved by its parent, as it acts);
* warp falloff: the vertices a warp moves, coloured by their S(i) (techniques §1), red at the
  seed (S = 1) through yellow to blue at the edge of the reach;
* polyline boundary lines: the bisectors and end perpendiculars through the polyline's
  points that decide which segment a vertex belongs to (techniques §3)."""

import bpy
import numpy as np
from bpy.props import BoolProperty, FloatProperty, PointerProperty

from ..operators import kinds, live

_handle = None


def geometry(context, kind_ids=None):
    """What the overlays draw: ``[(kind id, primitive, positions, colour(s))]`` from each
    enabled, visible deformer whose kind has an overlay switched on (``kind_ids``: only
    those kinds, whatever the toggles say)."""
    settings = getattr(context.scene, "morph_overlay", None)
    depsgraph = context.evaluated_depsgraph_get()
    out = []
    for obj in context.visible_objects:
        if obj.type != 'MESH':
            continue
        cache = live.cache_of(obj)
        for d in obj.morph.deformers:
            kind = kinds.KINDS.get(d.kind)
            if kind is None or kind.overlay_toggle is None or not (d.enabled and d.show_viewport):
                continue
            if kind_ids is not None:
                if kind.id not in kind_ids:
                    continue
            elif settings is None or not getattr(settings, kind.overlay_toggle[0], False):
                continue
            for primitive, positions, colour in kind.overlay(context, obj, d, depsgraph, cache):
                out.append((kind.id, primitive, positions, colour))
    return out


class MorphOverlaySettings(bpy.types.PropertyGroup):
    """One toggle per kind with an overlay (``Kind.overlay_toggle``), and the point size."""
    point_size: FloatProperty(
        name="Point Size", default=6.0, min=1.0, max=30.0,
        description="Size of the overlay points in pixels")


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
        for kind in kinds.KINDS.values():
            if kind.overlay_toggle is not None and hasattr(settings, kind.overlay_toggle[0]):
                col.prop(settings, kind.overlay_toggle[0])
        col.prop(settings, "point_size")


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
    items = geometry(context)
    gpu.state.blend_set('ALPHA')
    lines = [(p, c) for _k, prim, p, c in items if prim == 'LINES' and len(p)]
    if lines:
        shader = gpu.shader.from_builtin('UNIFORM_COLOR')
        gpu.state.line_width_set(2.0)
        for segments, color in lines:
            batch = batch_for_shader(shader, 'LINES', {"pos": segments})
            shader.uniform_float("color", color)
            batch.draw(shader)
        gpu.state.line_width_set(1.0)
    points = [(p, c) for _k, prim, p, c in items if prim == 'POINTS' and len(p)]
    if points:
        positions = np.concatenate([p for p, _c in points]).astype(np.float32)
        colours = np.concatenate([c for _p, c in points]).astype(np.float32)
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


def _toggle_annotations():
    for kind in kinds.KINDS.values():
        if kind.overlay_toggle is not None:
            name, label, description = kind.overlay_toggle
            yield name, BoolProperty(name=label, default=True, description=description)


classes = (MorphOverlaySettings, MORPH_PT_overlay)


def register():
    global _handle
    MorphOverlaySettings.__annotations__.update(dict(_toggle_annotations()))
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
