# SPDX-License-Identifier: GPL-3.0-or-later
"""Bake a Morph stack to shape keys, free a bake, and apply a stack to the mesh."""

import bpy
import numpy as np
from bpy.props import BoolProperty, IntProperty

from . import animpaths, budget, kinds, live, ownership
from .stack_ops import editable_mesh_object, remove_deformer
from .stepped import SteppedOperator


def _object_mode_poll(cls, context, need_stack=True, baked=False):
    """Shared poll: a local mesh in Object Mode, with a stack if asked, and baked or not
    baked as the operator needs (``baked``)."""
    if not editable_mesh_object(cls, context):
        return False
    obj = context.object
    if obj.mode != 'OBJECT':
        cls.poll_message_set("Switch to Object Mode first")
        return False
    if need_stack and not obj.morph.deformers:
        cls.poll_message_set("The Morph stack is empty: add a deformer first")
        return False
    if obj.morph.baked != baked:
        cls.poll_message_set("The stack is baked: free the bake first" if obj.morph.baked
                             else "The Morph stack is not baked")
        return False
    return True


def free_bake(obj):
    """Remove the baked shape keys and their keyframes; live evaluation resumes."""
    stack = obj.morph
    keys = obj.data.shape_keys
    if keys is not None:
        for name, fp in ownership.bake_entries(stack.bake_keys):
            kb = ownership.owned_bake_key(keys, name, fp)
            if kb is None:
                continue        # gone, or no longer what Bake wrote: left untouched
            path = f'key_blocks["{name}"].value'
            for fcurves in animpaths.fcurve_collections(keys):
                for fc in [fc for fc in fcurves if fc.data_path == path]:
                    fcurves.remove(fc)
            obj.shape_key_remove(kb)
    stack.bake_keys = ""
    stack.baked = False
    live.forget(obj)


def read_key(kb):
    return live.read_points(kb.points, len(kb.points))


def _key_frames(frames, i):
    """(frame, value) keys so that baked key ``i`` is the only one at 1 on frame
    ``frames[i]``, with constant interpolation; the first and last hold outside."""
    keys = [(frames[i], 1.0)]
    if i > 0:
        keys.append((frames[i - 1], 0.0))
    if i < len(frames) - 1:
        keys.append((frames[i + 1], 0.0))
    return sorted(keys)


class MORPH_OT_bake_stack(SteppedOperator, bpy.types.Operator):
    """Bake the stack's result over a frame range to shape keys (one per frame, keyframed), so the file plays and renders without the add-on"""
    bl_idname = "morph.bake_stack"
    bl_label = "Bake Morph Stack"
    bl_options = {'REGISTER', 'UNDO'}

    frame_start: IntProperty(name="Start", description="First frame to bake (default: scene start)",
                             default=-1)
    frame_end: IntProperty(name="End", description="Last frame to bake (default: scene end)",
                           default=-1)
    frame_step: IntProperty(name="Step", description="Bake every n-th frame", default=1, min=1)

    step_errors = (RuntimeError, MemoryError)
    failure_prefix = "Bake failed: "
    status_text = "Baking the Morph stack... Esc: cancel"
    cancel_message = "Bake cancelled: nothing was baked"

    @classmethod
    def poll(cls, context):
        return _object_mode_poll(cls, context)

    # In steps, shared by execute (scripts) and the modal run (UI: progress, Esc cancels
    # and removes what was baked so far).
    def _start(self, context):
        scene = context.scene
        start = scene.frame_start if self.frame_start < 0 else self.frame_start
        end = scene.frame_end if self.frame_end < 0 else self.frame_end
        if end < start:
            self.report({'ERROR'}, f"Bake range is empty: end frame {end} < start frame {start}")
            return False
        self._frames = list(range(start, end + 1, self.frame_step))
        if len(self._frames) > 10000:
            self.report({'ERROR'}, f"{len(self._frames)} frames is too many to bake to shape keys")
            return False
        n = len(context.object.data.vertices)
        try:
            budget.check(budget.bake_bytes(n, len(self._frames)),
                         f"Baking {len(self._frames):,} frames of '{context.object.name}' "
                         f"({n:,} vertices)",
                         "bake fewer frames (a shorter range or a larger Step)")
        except budget.OverBudget as exc:
            self.report({'ERROR'}, f"Nothing baked: {exc}")
            return False
        self._obj = context.object
        self._entries = []
        self._reference = None
        self._current = scene.frame_current
        self._names = []
        context.window_manager.progress_begin(0, len(self._frames))
        return True

    def _step(self, context):
        """Bake the next frame; True when all are baked."""
        scene, obj = context.scene, self._obj
        frame = self._frames[len(self._names)]
        with live.suspended():          # no live evaluation of the frame change ...
            scene.frame_set(frame)
        result = []
        with live.redirected(obj, result.append):   # ... the result straight to the bake
            live.evaluate_object(obj, force=True, scene=scene)
        if not result:
            raise RuntimeError("the stack produced no result")
        trouble = live.problems(obj)
        if trouble:
            raise RuntimeError(f"frame {frame}: {trouble[0]}")
        co = np.ascontiguousarray(result[-1], dtype=np.float32)
        if not live.all_finite(co):
            raise RuntimeError(f"frame {frame}: the result is not finite")
        kb = obj.shape_key_add(name=f"{live.BAKE_PREFIX}{frame:04d}", from_mix=False)
        # Ours from the start (listed before it is filled, so a failure below still
        # removes it): never part of the rest shape's key mix.
        entry = [kb.name, ownership.fingerprint(read_key(kb))]
        self._entries.append(entry)
        obj.morph.bake_keys = ownership.format_bake_entries(self._entries)
        kb.points.foreach_set("co", co.ravel())
        keys = obj.data.shape_keys
        if getattr(self, "_reference", None) is None or len(self._reference) != len(co):
            self._reference = read_key(keys.reference_key)
        entry[1] = ownership.fingerprint(co, self._reference)
        obj.morph.bake_keys = ownership.format_bake_entries(self._entries)
        self._names.append(kb.name)
        context.window_manager.progress_update(len(self._names))
        return len(self._names) == len(self._frames)

    def _abort(self, context, message=None):
        obj = self._obj
        keys = obj.data.shape_keys
        for name, fp in getattr(self, "_entries", ()):
            kb = ownership.owned_bake_key(keys, name, fp)
            if kb is not None:
                obj.shape_key_remove(kb)
                keys = obj.data.shape_keys
        obj.morph.bake_keys = ""
        context.window_manager.progress_end()
        context.scene.frame_set(self._current)
        live.evaluate_object(obj, force=True)
        if message:
            self.report({'ERROR'}, message)
        return {'CANCELLED'}

    def _finish(self, context):
        obj, frames = self._obj, self._frames
        context.window_manager.progress_end()
        keys = obj.data.shape_keys
        for i, name in enumerate(self._names):
            kb = keys.key_blocks[name]
            for frame, value in _key_frames(frames, i):
                kb.value = value
                kb.keyframe_insert("value", frame=frame)
            fc = animpaths.find_fcurve(keys, f'key_blocks["{name}"].value')
            if fc is not None:
                for point in fc.keyframe_points:
                    point.interpolation = 'CONSTANT'
        obj.morph.baked = True
        context.scene.frame_set(self._current)
        live.evaluate_object(obj, force=True)
        self.report({'INFO'}, f"Baked {len(self._names)} frames of '{obj.name}' to shape keys")
        return {'FINISHED'}


class MORPH_OT_bake_for_export(bpy.types.Operator):
    """Bake the animated Morph stacks of the selected objects (all objects when none is selected) to shape keys over a frame range, so glTF, FBX and USD exports, and render machines without Morph, get the animation"""
    bl_idname = "morph.bake_for_export"
    bl_label = "Bake for Export"
    bl_options = {'REGISTER', 'UNDO'}

    frame_start: IntProperty(name="Start", default=-1,
                             description="First frame to bake (default: scene start)")
    frame_end: IntProperty(name="End", default=-1,
                           description="Last frame to bake (default: scene end)")
    frame_step: IntProperty(name="Step", default=1, min=1, description="Bake every n-th frame")

    @staticmethod
    def targets(context):
        chosen = [o for o in context.selected_objects if o.type == 'MESH']
        pool = chosen or [o for o in context.scene.objects if o.type == 'MESH']
        return [o for o in pool if o.morph.deformers and not o.morph.baked
                and not live.read_only_reason(o)]

    @classmethod
    def poll(cls, context):
        if context.mode != 'OBJECT':
            cls.poll_message_set("Switch to Object Mode first")
            return False
        if not cls.targets(context):
            cls.poll_message_set("No selected mesh has an unbaked Morph stack")
            return False
        return True

    def _frames(self, scene):
        start = scene.frame_start if self.frame_start < 0 else self.frame_start
        end = scene.frame_end if self.frame_end < 0 else self.frame_end
        return list(range(start, end + 1, self.frame_step))

    def size(self, context):
        frames = len(self._frames(context.scene))
        return sum(budget.bake_bytes(len(o.data.vertices), frames) // 2
                   for o in self.targets(context)), frames

    def invoke(self, context, _event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "frame_start")
        layout.prop(self, "frame_end")
        layout.prop(self, "frame_step")
        size, frames = self.size(context)
        layout.label(text=f"{len(self.targets(context))} object(s), {frames} frames: about "
                          f"{budget.size_text(size)} of shape keys", icon='INFO')

    def execute(self, context):
        targets = self.targets(context)
        size, frames = self.size(context)
        done, failed = [], []
        for obj in targets:
            with context.temp_override(active_object=obj, object=obj, selected_objects=[obj]):
                try:
                    result = bpy.ops.morph.bake_stack(frame_start=self.frame_start,
                                                      frame_end=self.frame_end,
                                                      frame_step=self.frame_step)
                except RuntimeError as exc:
                    failed.append(f"'{obj.name}': {str(exc).removeprefix('Error: ')}")
                    continue
            (done if result == {'FINISHED'} else failed).append(
                obj.name if result == {'FINISHED'} else f"'{obj.name}': cancelled")
        if failed:
            self.report({'WARNING'}, f"Baked {len(done)} of {len(targets)} objects; not baked: "
                                     + "; ".join(failed[:3]))
        else:
            self.report({'INFO'}, f"Baked {len(done)} object(s), {frames} frames "
                                  f"({budget.size_text(size)} of shape keys): exports and "
                                  "render machines without Morph now get the animation")
        return {'FINISHED'} if done else {'CANCELLED'}


class MORPH_OT_free_bake(bpy.types.Operator):
    """Remove the baked shape keys and return to live evaluation"""
    bl_idname = "morph.free_bake"
    bl_label = "Free Morph Bake"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _object_mode_poll(cls, context, need_stack=False, baked=True)

    def execute(self, context):
        obj = context.object
        free_bake(obj)
        live.evaluate_object(obj, force=True)
        return {'FINISHED'}


class MORPH_OT_apply_stack(bpy.types.Operator):
    """Make the stack's current result the mesh's rest shape and remove the deformers"""
    bl_idname = "morph.apply_stack"
    bl_label = "Apply Morph Stack"
    bl_options = {'REGISTER', 'UNDO'}

    keep_deformers: BoolProperty(
        name="Keep Deformers", default=False,
        description="Keep the deformers (disabled) instead of removing them",
    )

    @classmethod
    def poll(cls, context):
        return _object_mode_poll(cls, context)

    def execute(self, context):
        obj = context.object
        stack = obj.morph
        try:
            offset = live.stack_offset(obj)
        except kinds.DeformerError as exc:
            self.report({'ERROR'}, f"Nothing applied: {exc}")
            return {'CANCELLED'}
        if not live.all_finite(offset):
            self.report({'ERROR'}, f"Nothing applied: the stack's result for '{obj.name}' is "
                                   "not finite")
            return {'CANCELLED'}
        mesh = obj.data
        keys = mesh.shape_keys
        ours = live.morph_key_names(stack)
        n = len(mesh.vertices)
        if keys is not None:
            for kb in keys.key_blocks:
                if kb.name in ours:
                    continue
                co = live.read_points(kb.points, n).astype(np.float64) + offset
                kb.points.foreach_set("co", co.astype(np.float32).ravel())
            ref = keys.reference_key
            base = live.read_points(ref.points, n)
        else:
            base = (live.read_positions(mesh).astype(np.float64) + offset).astype(np.float32)
        mesh.vertices.foreach_set("co", base.ravel())
        if self.keep_deformers:
            for d in stack.deformers:
                d.enabled = False
        else:
            while stack.deformers:
                remove_deformer(obj, len(stack.deformers) - 1)
        live.remove_live_key(obj)
        mesh.update()
        live.evaluate_object(obj, force=True)
        self.report({'INFO'}, f"Applied the Morph stack to '{obj.name}'")
        return {'FINISHED'}


classes = (
    MORPH_OT_bake_stack,
    MORPH_OT_bake_for_export,
    MORPH_OT_free_bake,
    MORPH_OT_apply_stack,
)

register, unregister = bpy.utils.register_classes_factory(classes)
