# SPDX-License-Identifier: GPL-3.0-or-later
"""Exports that keep a live Morph stack's animation.

Morph's result is one shape key ("Morph", value 1). Exporters that write shape keys as
blend shapes (USD, glTF, FBX) therefore write the live result of one frame, with a
constant weight: the animation is lost. What keeps it (measured by
tests/blender/test_export.py, re-importing each file):

* Alembic always writes the evaluated mesh of every frame: nothing to do.
* USD keeps it when it writes the evaluated mesh's points per frame: animation on and
  shape keys off (``export_animation=True, export_shapekeys=False``). The exporter steps
  the frames through the scene's frame-change handlers, so the live stack is evaluated
  on each of them. **Export USD (Morph Animated)** runs it so, with the render settings
  (the exporter's default). Two limits of the live evaluation in the exporter's own
  depsgraph (tests/blender/test_export.py, the test_known_bug_ tests): with the render settings
  an animated *user* shape key of a Morph object is lost, and with the viewport settings
  the Morph stack itself exports as one frame.
* glTF and FBX carry mesh animation only as shape-key weights: bake first
  (``morph.bake_for_export``), then export with their animation options on.

A ``bpy.types.USDHook`` cannot help here: its ``on_export`` runs once the stage is filled
and offers only that stage (a ``pxr`` object) and the depsgraph, so changing what was
written needs ``pxr``; in the bpy wheel, where ``pxr`` is not importable, a registered
hook even aborts the process on export. Morph registers none.
"""

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from . import live


def animated_stacks(objects):
    """The mesh objects among ``objects`` whose live (unbaked) stack is animated."""
    return [o for o in objects if o.type == 'MESH' and not o.morph.baked
            and live.stack_is_animated(o)]


#: the settings of ``wm.usd_export`` that make it write every frame of a live stack
USD_ANIMATED = {"export_animation": True, "export_shapekeys": False}


class MORPH_OT_export_usd_animated(bpy.types.Operator, ExportHelper):
    """Export USD with every frame of the live Morph stacks: the meshes are written as per-frame points (animation on, shape keys off), so the file plays as the viewport does without baking"""
    bl_idname = "morph.export_usd_animated"
    bl_label = "Export USD (Morph Animated)"
    bl_options = {'REGISTER'}

    filename_ext = ".usdc"
    filter_glob: StringProperty(default="*.usd;*.usdc;*.usda;*.usdz", options={'HIDDEN'})
    selected_objects_only: BoolProperty(
        name="Selection Only", default=False,
        description="Export only the selected objects")
    @classmethod
    def poll(cls, context):
        if context.mode != 'OBJECT':
            cls.poll_message_set("Switch to Object Mode first")
            return False
        if not hasattr(bpy.ops.wm, "usd_export"):
            cls.poll_message_set("This Blender has no USD exporter")
            return False
        return True

    def execute(self, context):
        try:
            result = bpy.ops.wm.usd_export(filepath=self.filepath,
                                           selected_objects_only=self.selected_objects_only,
                                           evaluation_mode='RENDER',
                                           **USD_ANIMATED)
        except RuntimeError as exc:
            self.report({'ERROR'}, f"USD export failed: {str(exc).removeprefix('Error: ')}")
            return {'CANCELLED'}
        if result != {'FINISHED'}:
            self.report({'ERROR'}, "USD export did not finish")
            return {'CANCELLED'}
        pool = context.selected_objects if self.selected_objects_only else context.scene.objects
        count = len(animated_stacks(pool))
        scene = context.scene
        self.report({'INFO'}, f"Exported frames {scene.frame_start}-{scene.frame_end} "
                              f"({count} animated Morph stack(s)) as per-frame points; "
                              "shape keys are written as their result, not as blend shapes")
        return {'FINISHED'}


def baking_advice(objects):
    """The sentence an export of unbaked animated stacks reports (glTF, FBX: the live
    key exports as one frame), or None."""
    found = animated_stacks(objects)
    if not found:
        return None
    names = ", ".join(f"'{o.name}'" for o in found[:3]) + (" ..." if len(found) > 3 else "")
    return (f"Morph: {len(found)} animated stack(s) not baked ({names}) export as the current "
            "frame only: run Object > Morph > Bake for Export first (glTF and FBX carry mesh "
            "animation only as shape-key weights)")


def glTF2_pre_export_callback(export_settings):
    """Called by Blender's glTF exporter before it gathers the scene (it looks for this
    name on every enabled add-on's module): unbaked animated stacks are named in the
    export's report, with what to do."""
    scene = bpy.context.scene
    if export_settings.get("gltf_selected"):
        objects = bpy.context.selected_objects
    else:
        objects = scene.objects
    message = baking_advice(objects)
    if message is None:
        return
    print(message)
    log = export_settings.get("log")
    if log is not None:
        log.warning(message, popup=True)


def draw_export_menu(self, _context):
    self.layout.operator(MORPH_OT_export_usd_animated.bl_idname,
                         text="Universal Scene Description, Morph Animated (.usd*)")


classes = (MORPH_OT_export_usd_animated,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_export.append(draw_export_menu)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(draw_export_menu)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
