# SPDX-License-Identifier: GPL-3.0-or-later
"""Property groups: a per-object stack of Morph deformers (``Object.morph``).

Every numeric parameter is an RNA property, so it can be keyframed (I over the
field, ``obj.keyframe_insert('morph.deformers[0].twist_factor')``) and driven.
Changing a parameter re-evaluates the object's stack at once; animated values
are picked up by the frame-change handler (``handlers.py``).
"""

import uuid

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from . import kinds, live


_reevaluate = kinds.base.reevaluate
_rebind_and_reevaluate = kinds.base.rebind_and_reevaluate
_lattice_poll = kinds.base.lattice_poll


def _deformer_status(self):
    obj = self.id_data
    if not isinstance(obj, bpy.types.Object):
        return ""
    return live.status(obj, self) or ""


def _stack_status(self):
    obj = self.id_data
    if not isinstance(obj, bpy.types.Object):
        return ""
    return live.status(obj) or ""


def _frame_object_poll(self, obj):
    return obj is not self.id_data


CONTINUITY_ORDERS = (
    ('C0', "C0", "The shared face's control points coincide"),
    ('C1', "C1", "C0, and the first derivatives across the face match"),
)

AXES = kinds.AXES


class MorphDeformer(bpy.types.PropertyGroup):
    """One deformer of a Morph stack (like one modifier). The properties below are common
    to every kind (like a modifier's header, mask and frame); each kind's own are added
    from its module in ``kinds`` (``_kind_annotations``), with today's RNA names."""

    # `name` comes from PropertyGroup; it is what the UI list shows.
    uid: StringProperty(
        name="ID", description="Internal identifier of this deformer (caches are keyed by it)",
        options={'HIDDEN'},
    )
    # `kind` (an enum of the registered kinds) is added at register time: see kind_property.

    # --- common to every kind, like a modifier's header and mask ---
    enabled: BoolProperty(
        name="Enabled", description="Evaluate this deformer (off: the stack skips it)",
        default=True, update=_reevaluate,
    )
    show_viewport: BoolProperty(
        name="Realtime", description="Display the deformer in the viewport",
        default=True, update=_reevaluate,
    )
    show_render: BoolProperty(
        name="Render", description="Use the deformer during render",
        default=True, update=_reevaluate,
    )
    strength: FloatProperty(
        name="Strength",
        description="Blend between the deformer's input (0) and its full effect (1)",
        default=1.0, soft_min=0.0, soft_max=1.0, min=-10.0, max=10.0, update=_reevaluate,
    )
    vertex_group: StringProperty(
        name="Vertex Group",
        description="Only vertices in this group are deformed, scaled by their weight",
        update=_rebind_and_reevaluate,
    )
    invert_vertex_group: BoolProperty(
        name="Invert", description="Invert the vertex group mask",
        default=False, update=_reevaluate,
    )
    frame_object: PointerProperty(
        type=bpy.types.Object, name="Frame",
        description=("Object whose space is the deformation frame (origin and axes); "
                     "empty: the deformed object's own local space"),
        poll=_frame_object_poll, update=_reevaluate,
    )
    axis: EnumProperty(
        name="Axis", description="Axis of the deformation in its frame",
        items=AXES, default='Z', update=_reevaluate,
    )
    use_limits: BoolProperty(
        name="Limits",
        description="Restrict the deformation to a range along the axis (in frame units)",
        default=False, update=_reevaluate,
    )
    limit_min: FloatProperty(
        name="Lower Limit", description="Start of the deformed range along the axis",
        default=-1.0, update=_reevaluate, subtype='DISTANCE',
    )
    limit_max: FloatProperty(
        name="Upper Limit", description="End of the deformed range along the axis",
        default=1.0, update=_reevaluate, subtype='DISTANCE',
    )

    bound_vertex_count: IntProperty(
        name="Bound Vertex Count",
        description="Vertex count when this deformer was bound (0: not bound)",
        default=0, min=0, options={'HIDDEN'},
    )

    status: StringProperty(
        name="Status", get=_deformer_status,
        description=("Why this deformer does not apply, or a warning about it, after the last "
                     "evaluation (empty: it applies); read-only"),
    )

    def new_uid(self):
        self.uid = uuid.uuid4().hex


class MorphStack(bpy.types.PropertyGroup):
    """The Morph stack of one object: ``Object.morph``."""

    deformers: CollectionProperty(
        type=MorphDeformer, name="Deformers",
        description="The deformers, evaluated from first to last on the rest shape",
    )
    active_index: IntProperty(name="Active Deformer", default=0, min=0,
                              description="Index of the deformer shown in the panel")
    status: StringProperty(
        name="Status", get=_stack_status,
        description=("What the stack as a whole reports after the last evaluation (empty: "
                     "nothing); read-only. Each deformer has its own status too"),
    )
    enabled: BoolProperty(
        name="Morph Stack", description="Evaluate this object's Morph stack",
        default=True, update=_reevaluate,
    )
    live_key: StringProperty(
        name="Live Shape Key",
        description="Shape key that shows the stack's live result (never edit it by hand)",
        default="",
    )
    created_basis: BoolProperty(
        name="Created Basis",
        description="Morph added the Basis shape key (it is removed with the stack)",
        default=False, options={'HIDDEN'},
    )
    baked: BoolProperty(
        name="Baked",
        description="The stack is baked to shape keys; live evaluation is off until the bake is freed",
        default=False,
    )
    bake_keys: StringProperty(
        name="Baked Keys", description="Names of the baked shape keys (internal)",
        default="", options={'HIDDEN'},
    )

    # --- on Lattice objects: continuity with an adjacent lattice (techniques §5) ---
    continuity_partner: PointerProperty(
        type=bpy.types.Object, name="Joined Lattice", poll=_lattice_poll,
        description="Adjacent lattice whose common face is kept continuous with this one",
    )
    continuity_order: EnumProperty(
        name="Continuity", description="Continuity class kept across the common face",
        items=CONTINUITY_ORDERS, default='C1',
    )
    continuity_axis: EnumProperty(
        name="Axis", items=AXES, default='X',
        description="Lattice axis across which the partner follows this lattice",
    )
    sim_source_action: StringProperty(
        name="Simulation Source", options={'HIDDEN'},
        description="Action the lattice's simulated points were computed from (kept unchanged)",
    )
    sim_result_action: StringProperty(
        name="Simulation Result", options={'HIDDEN'},
        description="Action holding the baked simulation of the lattice's points",
    )
    continuity_live: BoolProperty(
        name="Keep Enforcing", default=True,
        description="Re-enforce the continuity whenever either lattice is edited",
    )

    @property
    def active(self):
        if 0 <= self.active_index < len(self.deformers):
            return self.deformers[self.active_index]
        return None


def kind_property():
    """The ``kind`` enum: the registered kinds' items, fixed when it is made (a static enum:
    reading ``d.kind`` costs a dynamic enum's items callback 100 times over, and the frame
    handler reads it for every deformer). A kind registered later re-makes it
    (``_add_kind``); the numbers stored in files never change."""
    return EnumProperty(name="Kind", description="The technique this deformer applies",
                        items=list(kinds.enum_items()))


def _kind_annotations():
    """Every registered kind's properties, checked: one name, one kind."""
    owners = {}
    for kind in kinds.KINDS.values():
        for name, prop in kind.properties.items():
            if name in MorphDeformer.__annotations__ and name not in owners:
                raise ValueError(f"kind '{kind.id}': property '{name}' is a common one")
            if name in owners:
                raise ValueError(f"kind '{kind.id}': property '{name}' belongs to "
                                 f"'{owners[name]}'")
            owners[name] = kind.id
            yield name, prop


def _kind_classes():
    seen = []
    for kind in kinds.KINDS.values():
        seen.extend(c for c in kind.classes if c not in seen)
    return seen


classes = []


def _add_kind(kind):
    """A kind registered after the property group: its classes and properties now (None:
    a kind was removed; only the enum changes, properties stay as Blender keeps data)."""
    if not classes:
        return
    if kind is not None:
        for cls in kind.classes:
            if cls not in classes:
                bpy.utils.register_class(cls)
                classes.insert(0, cls)
        for name, prop in kind.properties.items():
            setattr(MorphDeformer, name, prop)
    MorphDeformer.kind = kind_property()


def register():
    MorphDeformer.__annotations__["kind"] = kind_property()
    MorphDeformer.__annotations__.update(dict(_kind_annotations()))
    for cls in _kind_classes() + [MorphDeformer, MorphStack]:
        bpy.utils.register_class(cls)
        classes.append(cls)
    bpy.types.Object.morph = PointerProperty(
        type=MorphStack, name="Morph", description="Morph deformer stack",
    )
    kinds.add_listener(_add_kind)


def unregister():
    kinds.remove_listener(_add_kind)
    del bpy.types.Object.morph
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
    classes.clear()
