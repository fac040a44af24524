# SPDX-License-Identifier: GPL-3.0-or-later
"""Operators that edit a Morph stack: add, remove, move, duplicate, bind, refresh."""

import re
import threading

import bpy
from bpy.props import BoolProperty, EnumProperty

from ..morph_addon import polyline as polyline_core
from . import animpaths, kinds, live


def editable_mesh_object(cls, context, need_deformer=False):
    """Shared poll: the active object is a local mesh (with a deformer if asked).
    Sets a poll message that says what is missing."""
    obj = context.object
    if obj is None:
        cls.poll_message_set("No active object: select a mesh object")
        return False
    if obj.type != 'MESH':
        cls.poll_message_set(f"Morph deformers work on mesh objects; '{obj.name}' is a "
                             f"{obj.type.lower().replace('_', ' ')}")
        return False
    reason = live.read_only_reason(obj)
    if reason:
        cls.poll_message_set(f"'{obj.name}': {reason.lower()}; make it local to use Morph")
        return False
    if need_deformer and obj.morph.active is None:
        cls.poll_message_set("The Morph stack has no active deformer")
        return False
    return True


def unique_name(stack, base):
    names = {d.name for d in stack.deformers}
    if base not in names:
        return base
    i = 1
    while f"{base}.{i:03d}" in names:
        i += 1
    return f"{base}.{i:03d}"


def bind(obj, d):
    """Record the mesh the deformer is bound to and drop cached bindings."""
    d.bound_vertex_count = len(obj.data.vertices)
    kind = kinds.KINDS.get(d.kind)
    if kind is not None:
        kind.on_bind(obj, d)
    live.invalidate(obj)


def copy_settings(src, dst):
    for prop in src.bl_rna.properties:
        ident = prop.identifier
        if ident in {"rna_type", "name", "uid"}:
            continue
        if prop.type == 'COLLECTION':        # e.g. the bound polyline's points
            items = getattr(dst, ident)
            items.clear()
            for item in getattr(src, ident):
                copy_settings(item, items.add())
            continue
        if prop.is_readonly:
            continue
        value = getattr(src, ident)
        if getattr(prop, "is_array", False):
            value = tuple(value)
        setattr(dst, ident, value)


def add_deformer(obj, kind):
    """Append a new deformer of ``kind`` to the object's stack and return it."""
    stack = obj.morph
    d = stack.deformers.add()
    d.new_uid()
    d.kind = kind
    d.name = unique_name(stack, kinds.KINDS[kind].label)
    stack.active_index = len(stack.deformers) - 1
    if kinds.KINDS[kind].needs_binding:
        bind(obj, d)
    return d


def report_added(op, obj, d, message):
    """Report an added deformer: INFO when it evaluates, WARNING with the reason when not."""
    trouble = live.status(obj, d)
    if trouble:
        op.report({'WARNING'}, f"{message}, but it cannot evaluate yet: {trouble}")
    else:
        op.report({'INFO'}, message)


def remove_deformer(obj, index):
    stack = obj.morph
    animpaths.remap_deformer_paths(obj, animpaths.remove_mapping(len(stack.deformers), index))
    stack.deformers.remove(index)
    stack.active_index = min(stack.active_index, max(len(stack.deformers) - 1, 0))
    if not stack.deformers and not stack.baked:
        live.remove_live_key(obj)


class MORPH_OT_add_deformer(bpy.types.Operator):
    """Add a deformer to the end of the active object's Morph stack"""
    bl_idname = "morph.add_deformer"
    bl_label = "Add Morph Deformer"
    bl_options = {'REGISTER', 'UNDO'}

    kind: EnumProperty(name="Kind", items=kinds.enum_items,
                       description="Technique of the new deformer")

    @classmethod
    def poll(cls, context):
        return editable_mesh_object(cls, context)

    @classmethod
    def description(cls, _context, properties):
        return kinds.KINDS[properties.kind].description

    def execute(self, context):
        obj = context.object
        d = add_deformer(obj, self.kind)
        if self.kind == 'WARP' and obj.mode == 'EDIT':
            obj.update_from_editmode()
            if obj.data.total_vert_sel:
                bpy.ops.morph.warp_assign_seeds()
            else:
                self.report({'WARNING'}, f"Added {d.name} without seeds: select vertices "
                                         "and press Assign Seeds")
                return {'FINISHED'}
        live.evaluate_object(obj, force=True)
        report_added(self, obj, d, f"Added {d.name}")
        return {'FINISHED'}


class _ActiveDeformerOperator:
    """Mix-in: an undoable operator on the active deformer of the active mesh object."""
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return editable_mesh_object(cls, context, need_deformer=True)


def removable_controls(obj, d):
    """Control objects of deformer ``d`` that Morph created and that no other deformer of
    any object uses: Remove may delete them with the deformer."""
    kind = kinds.KINDS.get(d.kind)
    if kind is None:
        return []
    mine = []
    for name in kind.controls:
        control = getattr(d, name, None)
        if control is not None and control.get(kinds.base.CREATED_MARK) and control not in mine:
            mine.append(control)
    if not mine:
        return []
    used = set()
    for other in bpy.data.objects:
        for x in other.morph.deformers:
            if other == obj and x.uid == d.uid:
                continue
            k = kinds.KINDS.get(x.kind)
            for name in (k.controls if k is not None else ()):
                control = getattr(x, name, None)
                if control is not None:
                    used.add(control.name)
    return [c for c in mine if c.name not in used]


def delete_controls(controls):
    for control in controls:
        data = control.data
        bpy.data.objects.remove(control)
        if data is not None and data.users == 0:
            for collection in (bpy.data.lattices, bpy.data.curves):
                if data.name in collection and collection[data.name] == data:
                    collection.remove(data)
                    break


class MORPH_OT_remove_deformer(_ActiveDeformerOperator, bpy.types.Operator):
    """Remove the active deformer from the Morph stack (its keyframes go with it)"""
    bl_idname = "morph.remove_deformer"
    bl_label = "Remove Morph Deformer"

    remove_control: BoolProperty(
        name="Remove Control Object", default=False,
        description=("Also delete the lattice, grid, curve or Empty that Morph created for this "
                     "deformer, when no other deformer uses it"),
    )

    def invoke(self, context, event):
        obj = context.object
        controls = removable_controls(obj, obj.morph.active)
        if controls and context.window is not None:
            self._names = ", ".join(f"'{c.name}'" for c in controls)
            self.remove_control = True
            return context.window_manager.invoke_props_dialog(self)
        return self.execute(context)

    def draw(self, _context):
        self.layout.prop(self, "remove_control",
                         text=f"Also delete {getattr(self, '_names', 'its control object')}")

    def execute(self, context):
        obj = context.object
        controls = removable_controls(obj, obj.morph.active) if self.remove_control else []
        remove_deformer(obj, obj.morph.active_index)
        if controls:
            names = ", ".join(f"'{c.name}'" for c in controls)
            delete_controls(controls)
            self.report({'INFO'}, f"Removed the deformer and {names}")
        live.evaluate_object(obj, force=True)
        return {'FINISHED'}


class MORPH_OT_move_deformer(_ActiveDeformerOperator, bpy.types.Operator):
    """Move the active deformer up or down the stack (its keyframes follow it)"""
    bl_idname = "morph.move_deformer"
    bl_label = "Move Morph Deformer"

    direction: EnumProperty(
        name="Direction", description="Where to move the deformer",
        items=(('UP', "Up", "Evaluate it earlier"), ('DOWN', "Down", "Evaluate it later")),
    )

    def execute(self, context):
        obj = context.object
        stack = obj.morph
        source = stack.active_index
        target = source - 1 if self.direction == 'UP' else source + 1
        if not 0 <= target < len(stack.deformers):
            self.report({'WARNING'}, "The deformer is already at that end of the stack")
            return {'CANCELLED'}
        animpaths.remap_deformer_paths(
            obj, animpaths.move_mapping(len(stack.deformers), source, target))
        stack.deformers.move(source, target)
        stack.active_index = target
        live.evaluate_object(obj, force=True)
        return {'FINISHED'}


class MORPH_OT_duplicate_deformer(_ActiveDeformerOperator, bpy.types.Operator):
    """Duplicate the active deformer below itself, with the same settings"""
    bl_idname = "morph.duplicate_deformer"
    bl_label = "Duplicate Morph Deformer"

    def execute(self, context):
        obj = context.object
        stack = obj.morph
        index = stack.active_index
        d = stack.deformers.add()
        # Adding may reallocate the collection: fetch the source only now.
        source = stack.deformers[index]
        with live.suspended():
            copy_settings(source, d)
        d.new_uid()
        d.name = unique_name(stack, re.sub(r"\.\d{3}$", "", source.name))
        animpaths.remap_deformer_paths(obj, animpaths.insert_mapping(len(stack.deformers) - 1,
                                                                     index + 1))
        stack.deformers.move(len(stack.deformers) - 1, index + 1)
        stack.active_index = index + 1
        live.evaluate_object(obj, force=True)
        return {'FINISHED'}


class MORPH_OT_bind_deformer(bpy.types.Operator):
    """Bind the active deformer to the mesh as it is now (after vertices were added or removed)"""
    bl_idname = "morph.bind_deformer"
    bl_label = "Bind Morph Deformer"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        if not editable_mesh_object(cls, context, need_deformer=True):
            return False
        if context.object.mode == 'EDIT':
            cls.poll_message_set("Leave Edit Mode to bind")
            return False
        return True

    def execute(self, context):
        obj = context.object
        bind(obj, obj.morph.active)
        live.evaluate_object(obj, force=True)
        return {'FINISHED'}

    # -- the UI: long bindings in a worker thread, progress, Esc restores ----------------
    def invoke(self, context, _event):
        obj = context.object
        if context.window is None:
            return self.execute(context)
        self._obj, self._jobs = obj, []
        d = obj.morph.active
        self._saved = {name: getattr(d, name) for name in ("bound_vertex_count",
                                                             "polyline_curve")}
        self._saved_rest = [tuple(p.co) for p in d.polyline_rest]
        self._saved_frame = tuple(d.polyline_frame)
        cache = live.cache_of(obj)
        self._saved_binding = None if cache is None else cache.bindings.get(d.uid)
        bind(obj, d)
        with live.deferring_binds(obj, lambda *job: self._jobs.append(job)):
            live.evaluate_object(obj, force=True)
        if not self._jobs:
            return {'FINISHED'}
        return self._start_worker(context)

    def _start_worker(self, context):
        uid, key, points, rest = self._jobs[0]
        self._state = {"fraction": 0.0, "cancel": False, "result": None, "error": None}
        state = self._state

        def progress(fraction):
            state["fraction"] = fraction
            if state["cancel"]:
                raise KeyboardInterrupt("cancelled")

        def work():
            try:
                state["result"] = polyline_core.bind(points, rest, progress=progress)
            except KeyboardInterrupt:
                state["error"] = "cancelled"
            except (ValueError, MemoryError) as exc:
                state["error"] = str(exc) or "not enough memory"

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        context.workspace.status_text_set("Binding the polyline... Esc: cancel")
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        if event.type == 'ESC':
            self._state["cancel"] = True
        if event.type not in {'TIMER', 'ESC'}:
            return {'RUNNING_MODAL'}
        context.window_manager.progress_update(int(100 * self._state["fraction"]))
        if self._thread.is_alive():
            return {'RUNNING_MODAL'}
        return self.finish_worker(context)

    def finish_worker(self, context):
        """The worker ended: store its binding, or put things back as they were."""
        wm = context.window_manager
        if getattr(self, "_timer", None) is not None:
            wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        obj, state = self._obj, self._state
        uid, key, points, _rest = self._jobs[0]
        if state["result"] is None:
            # Put back what Bind changed: the recorded polyline and the old binding (or,
            # when there was none, a note that it still needs binding: not bound here).
            d = next((x for x in obj.morph.deformers if x.uid == uid), None)
            if d is not None:
                with live.suspended():
                    for name, value in self._saved.items():
                        setattr(d, name, value)
                    d.polyline_rest.clear()
                    for co in self._saved_rest:
                        d.polyline_rest.add().co = co
                    d.polyline_frame = self._saved_frame
            if self._saved_binding is not None:
                live.store_binding(obj, uid, *self._saved_binding)
            else:
                live.store_binding(obj, uid, key, points, live.failed_binding(
                    "not bound: the binding was cancelled (press Bind)"))
            live.evaluate_object(obj, force=True)
            message = state["error"] or "cancelled"
            self.report({'WARNING'} if message == "cancelled" else {'ERROR'},
                        "Bind cancelled: nothing changed" if message == "cancelled"
                        else f"Bind failed: {message}")
            return {'CANCELLED'}
        live.store_binding(obj, uid, key, points, state["result"])
        live.evaluate_object(obj, force=True)
        self.report({'INFO'}, f"Bound {len(points):,} vertices")
        return {'FINISHED'}


class MORPH_OT_refresh_stack(bpy.types.Operator):
    """Re-read the mesh, vertex groups and seeds and re-evaluate the Morph stack"""
    bl_idname = "morph.refresh_stack"
    bl_label = "Refresh Morph Stack"
    bl_options = {'REGISTER'}

    @classmethod
    def poll(cls, context):
        return editable_mesh_object(cls, context)

    def execute(self, context):
        obj = context.object
        live.invalidate(obj)
        live.evaluate_object(obj, force=True)
        return {'FINISHED'}


class MORPH_OT_make_single_user(bpy.types.Operator):
    """Give the active object a copy of its shared mesh, so its Morph stack deforms only it"""
    bl_idname = "morph.make_single_user"
    bl_label = "Make Single User"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        if not editable_mesh_object(cls, context):
            return False
        if not live.mesh_users(context.object):
            cls.poll_message_set(f"'{context.object.name}' does not share its mesh")
            return False
        return True

    def execute(self, context):
        obj = context.object
        shared = obj.data
        others = live.mesh_users(obj)
        # The live key in the shared mesh is Morph's only if proven; its copy in the new
        # mesh is then Morph's too (same fingerprint on the copied Key).
        owned = live.live_key(obj) is not None
        obj.data = shared.copy()
        live.forget(obj)
        keep = [o for o in others if o.morph.deformers]
        if owned and not keep and others:
            # Nobody left on the shared mesh has a stack: Morph's key there must go, or
            # the other objects keep showing this object's result.
            other = others[0]
            kb = live.live_key(other) if other.morph.live_key else None
            if kb is None:
                keys = shared.shape_keys
                name = obj.morph.live_key
                candidate = keys.key_blocks.get(name) if keys is not None else None
                if candidate is not None and live.ownership.holds(
                        candidate, live.ownership.live_fingerprint(keys)):
                    kb = candidate
            if kb is not None:
                other.shape_key_remove(kb)
                live.ownership.clear_live_fingerprint(shared.shape_keys)
            for o in others:
                o.morph.live_key = ""
                live.forget(o)
        live.evaluate_object(obj, force=True)
        for o in others:
            live.evaluate_object(o, force=True)
        self.report({'INFO'}, f"'{obj.name}' has its own mesh '{obj.data.name}' now")
        return {'FINISHED'}


class MORPH_MT_add_deformer(bpy.types.Menu):
    bl_idname = "MORPH_MT_add_deformer"
    bl_label = "Add Morph Deformer"
    bl_description = "Add a deformer to the Morph stack"

    def draw(self, _context):
        layout = self.layout
        for kind in kinds.KINDS.values():
            if kind.add_operator:   # comes with its control object (lattice, curve)
                layout.operator(kind.add_operator, text=kind.label, icon=kind.icon)
                continue
            layout.operator(MORPH_OT_add_deformer.bl_idname, text=kind.label,
                            icon=kind.icon).kind = kind.id


classes = (
    MORPH_OT_add_deformer,
    MORPH_OT_remove_deformer,
    MORPH_OT_move_deformer,
    MORPH_OT_duplicate_deformer,
    MORPH_OT_bind_deformer,
    MORPH_OT_refresh_stack,
    MORPH_OT_make_single_user,
    MORPH_MT_add_deformer,
)

register, unregister = bpy.utils.register_classes_factory(classes)
