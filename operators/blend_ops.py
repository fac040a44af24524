# SPDX-License-Identifier: GPL-3.0-or-later
"""Blend spaces (techniques §0, blend shapes): the mesh's shape keys placed at points of a 1D or 2D
space and mixed by one keyframable position, as a BLEND_SPACE deformer of the Morph stack.

The deformer adds ``sum_i w_i (T_i - B)`` to what the stack receives (``kinds.BlendSpace``),
so the target keys themselves must stay at value 0 (otherwise Blender adds them too): the
operators that add targets set their values to 0, undoably."""

import re

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty
from mathutils import Matrix

from ..morph_addon import blend_space
from . import animpaths, kinds, live
from .common import follow
from .stack_ops import add_deformer, editable_mesh_object, report_added

DIMENSIONS = (
    ('1D', "1D", "Targets evenly along X (the base first): only X of the position counts"),
    ('2D', "2D", "Targets on a circle around the base (at the centre)"),
)


def user_shape_keys(obj):
    """The mesh's own shape keys: not the reference key, not Morph's live or baked keys."""
    keys = obj.data.shape_keys if obj.type == 'MESH' else None
    if keys is None:
        return []
    ours = live.morph_key_names(obj.morph)
    return [kb for kb in keys.key_blocks if kb != keys.reference_key and kb.name not in ours]


def animated_keys(obj, names):
    """Of ``names``, the shape keys whose value is keyframed or driven (zeroing won't stick)."""
    keys = obj.data.shape_keys
    if keys is None:
        return []
    paths = {f'key_blocks["{name}"].value': name for name in names}
    return sorted({paths[fc.data_path] for fcurves in animpaths.fcurve_collections(keys)
                   for fc in fcurves if fc.data_path in paths})


def remove_target_paths(obj, deformer_index, index):
    """F-Curves of the removed target's point go, later targets' move up one index."""
    pattern = re.compile(rf'^morph\.deformers\[{deformer_index}\]\.blend_targets\[(\d+)\](.*)$')
    for fcurves in animpaths.fcurve_collections(obj):
        doomed, renamed = [], []
        for fc in fcurves:
            match = pattern.match(fc.data_path)
            if match is None or int(match.group(1)) < index:
                continue
            if int(match.group(1)) == index:
                doomed.append(fc)
            else:
                renamed.append((int(match.group(1)), fc,
                                f"morph.deformers[{deformer_index}].blend_targets"
                                f"[{int(match.group(1)) - 1}]{match.group(2)}"))
        for fc in doomed:
            fcurves.remove(fc)
        for _, fc, path in sorted(renamed, key=lambda item: item[0]):   # up: no clashes
            fc.data_path = path


def zero_target_keys(obj, d):
    """Set the values of the deformer's target keys to 0; returns the names changed."""
    changed = []
    for kb in kinds.KINDS['BLEND_SPACE'].keys_with_value(obj, d):
        kb.value = 0.0
        changed.append(kb.name)
    return changed


def _zero_report(op, obj, changed):
    if not changed:
        return ""
    stuck = animated_keys(obj, changed)
    if stuck:
        op.report({'WARNING'}, "Animated or driven, their value returns: "
                               + ", ".join(f"'{n}'" for n in stuck))
    return f"; set {len(changed)} shape key value{'s' if len(changed) != 1 else ''} to 0"


def blend_space_poll(cls, context):
    """Shared poll: the active deformer of the active mesh is a Blend Space."""
    if not editable_mesh_object(cls, context, need_deformer=True):
        return False
    if context.object.morph.active.kind != 'BLEND_SPACE':
        cls.poll_message_set("The active Morph deformer is not a Blend Space")
        return False
    return True


class MORPH_OT_add_blend_space(bpy.types.Operator):
    """Add a blend space: the mesh's shape keys placed at points of a 1D or 2D space (evenly along a line, or on a circle around the base), mixed by one keyframable position; their own values are set to 0"""
    bl_idname = "morph.add_blend_space"
    bl_label = "Add Blend Space"
    bl_options = {'REGISTER', 'UNDO'}

    dimensions: EnumProperty(name="Dimensions", items=DIMENSIONS, default='2D',
                             description=("Lay the targets out along a line or in a plane "
                                          "(two targets always make a line: 1D)"))
    include_base: BoolProperty(
        name="Base Target", default=True,
        description=("Add the base (the shape the stack receives) as a target too: first on "
                     "the line, or at the centre of the circle"),
    )
    add_control: BoolProperty(
        name="Control Empty", default=False,
        description=("Also add an Empty, parented to the mesh, whose X/Y location is the blend "
                     "position: move it in the viewport to mix the shapes"),
    )

    @classmethod
    def poll(cls, context):
        if not editable_mesh_object(cls, context):
            return False
        if not user_shape_keys(context.object):
            cls.poll_message_set("The mesh has no shape keys to blend: add shape keys "
                                 "(Object Data properties > Shape Keys) first")
            return False
        return True

    def execute(self, context):
        obj = context.object
        keys = user_shape_keys(obj)
        names = ([""] if self.include_base else []) + [kb.name for kb in keys]
        if len(names) < 2:
            self.report({'ERROR'}, "A blend space needs at least 2 targets: add another shape "
                                   "key, or keep Base Target on")
            return {'CANCELLED'}
        if len(names) > blend_space.MAX_POINTS:
            self.report({'ERROR'}, f"A blend space holds at most {blend_space.MAX_POINTS} "
                                   f"targets; the mesh has {len(keys)} shape keys")
            return {'CANCELLED'}
        if len(names) == 2:
            self.dimensions = '1D'          # two points always make a line
        dims = 1 if self.dimensions == '1D' else 2
        points = blend_space.default_layout(len(names), dims, centre_first=self.include_base)
        with live.suspended():
            d = add_deformer(obj, 'BLEND_SPACE')
            d.blend_dimensions = self.dimensions
            for name, point in zip(names, points):
                target = d.blend_targets.add()
                target.key = name
                target.point = tuple(point)
            if self.include_base:
                d.blend_position = tuple(points[0])
            changed = zero_target_keys(obj, d)
            if self.add_control:
                d.blend_control = self._control(context, obj, d)
        live.evaluate_object(obj, force=True)
        note = _zero_report(self, obj, changed)
        report_added(self, obj, d, f"Added {d.name} with {len(names)} targets{note}")
        return {'FINISHED'}

    @staticmethod
    def _control(context, obj, d):
        empty = kinds.base.mark_created(bpy.data.objects.new(f"{obj.name} Blend Control", None))
        empty.empty_display_type = 'SPHERE'
        empty.empty_display_size = 0.1
        (obj.users_collection[0] if obj.users_collection
         else context.scene.collection).objects.link(empty)
        x, y = d.blend_position
        follow(empty, obj, Matrix.Translation((x, y, 0.0)))
        empty.lock_location[2] = True          # only X and Y count
        if d.blend_dimensions == '1D':
            empty.lock_location[1] = True
        return empty


class MORPH_OT_add_blend_target(bpy.types.Operator):
    """Add a target to the active blend space, beside the others: the given shape key, else the active one if it is not a target yet, else the first that is not (the base when all are); its value is set to 0"""
    bl_idname = "morph.add_blend_target"
    bl_label = "Add Blend Target"
    bl_options = {'REGISTER', 'UNDO'}

    key: StringProperty(name="Shape Key", default="",
                        description="Shape key of the new target (empty: chosen as described)")

    @classmethod
    def poll(cls, context):
        return blend_space_poll(cls, context)

    def execute(self, context):
        obj = context.object
        d = obj.morph.active
        used = {t.key for t in d.blend_targets}
        candidates = user_shape_keys(obj)
        if self.key:
            if self.key not in {kb.name for kb in candidates}:
                self.report({'ERROR'}, f"'{obj.name}' has no shape key '{self.key}' to blend "
                                       "(Morph's own and the reference key are not targets)")
                return {'CANCELLED'}
            name = self.key
        else:
            active = obj.active_shape_key
            free = [kb.name for kb in candidates if kb.name not in used]
            if active is not None and active.name in free:
                name = active.name
            elif free:
                name = free[0]
            else:
                name = ""                 # the base (or a second point of a used key)
        existing = [t.point[:] for t in d.blend_targets]
        x = max((p[0] for p in existing), default=-1.0) + 1.0
        with live.suspended():
            target = d.blend_targets.add()
            target.key = name
            target.point = (x, 0.0)
            d.blend_active_target = len(d.blend_targets) - 1
            changed = zero_target_keys(obj, d)
        live.evaluate_object(obj, force=True)
        note = _zero_report(self, obj, changed)
        self.report({'INFO'}, f"Added target '{name or 'Base'}' at ({x:g}, 0){note}")
        return {'FINISHED'}


class MORPH_OT_remove_blend_target(bpy.types.Operator):
    """Remove the selected target from the active blend space (its shape key stays on the mesh; keyframes of its point go with it)"""
    bl_idname = "morph.remove_blend_target"
    bl_label = "Remove Blend Target"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        if not blend_space_poll(cls, context):
            return False
        d = context.object.morph.active
        if not 0 <= d.blend_active_target < len(d.blend_targets):
            cls.poll_message_set("No target is selected in the list")
            return False
        return True

    def execute(self, context):
        obj = context.object
        d = obj.morph.active
        index = d.blend_active_target
        with live.suspended():
            remove_target_paths(obj, obj.morph.active_index, index)
            d.blend_targets.remove(index)
            d.blend_active_target = max(0, min(index, len(d.blend_targets) - 1))
        live.evaluate_object(obj, force=True)
        return {'FINISHED'}


class MORPH_OT_zero_blend_target_keys(bpy.types.Operator):
    """Set the values of the blend space's target shape keys to 0: the blend space mixes them itself, so Blender would otherwise add them a second time"""
    bl_idname = "morph.zero_blend_target_keys"
    bl_label = "Zero Key Values"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return blend_space_poll(cls, context)

    def execute(self, context):
        obj = context.object
        with live.suspended():
            changed = zero_target_keys(obj, obj.morph.active)
        if not changed:
            self.report({'INFO'}, "Every target key already has value 0 (or is muted)")
            return {'CANCELLED'}
        live.evaluate_object(obj, force=True)
        note = _zero_report(self, obj, changed)
        self.report({'INFO'}, note[2:].capitalize())
        return {'FINISHED'}


classes = (
    MORPH_OT_add_blend_space,
    MORPH_OT_add_blend_target,
    MORPH_OT_remove_blend_target,
    MORPH_OT_zero_blend_target_keys,
)

register, unregister = bpy.utils.register_classes_factory(classes)
