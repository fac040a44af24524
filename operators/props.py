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
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from . import kinds, live


def _reevaluate(self, _context):
    obj = self.id_data
    if isinstance(obj, bpy.types.Object):
        live.evaluate_object(obj)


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


def _rebind_and_reevaluate(self, context):
    obj = self.id_data
    if isinstance(obj, bpy.types.Object):
        live.invalidate(obj)
    _reevaluate(self, context)


def _frame_object_poll(self, obj):
    return obj is not self.id_data


def _bind_and_reevaluate(self, context):
    """The control object changed: bind to it as it is now (like picking a target)."""
    obj = self.id_data
    if isinstance(obj, bpy.types.Object):
        kind = kinds.KINDS.get(self.kind)
        if kind is not None:
            kind.on_bind(obj, self)
    _rebind_and_reevaluate(self, context)


def _lattice_poll(self, obj):
    return obj.type == 'LATTICE'


def _curve_poll(self, obj):
    return obj.type == 'CURVE'


def _empty_poll(self, obj):
    return obj.type == 'EMPTY'


class MorphPoint(bpy.types.PropertyGroup):
    """A stored point (e.g. the polyline as it was when the deformer was bound)."""
    co: FloatVectorProperty(name="Position", size=3, subtype='TRANSLATION',
                            description="Position in the curve's local space")


class MorphBlendTarget(bpy.types.PropertyGroup):
    """A blend-space target: a shape key of the mesh placed at a point of the blend space."""
    key: StringProperty(
        name="Shape Key", update=_reevaluate,
        description=("Shape key shown when the position is at this target's point; empty: "
                     "the base (the shape the stack receives, no offset)"),
    )
    point: FloatVectorProperty(
        name="Point", size=2, subtype='XYZ', update=_reevaluate,
        description="Where this target sits in the blend space (in 1D only X counts)",
    )


def _matrix_entry(row, col):
    return StringProperty(
        name=f"M{row}{col}", default="1" if row == col else "0", update=_reevaluate,
        description=(f"Row {row + 1}, column {col + 1} of M(p): an expression in x, y, z, "
                     "t (seconds), a, b, c"),
    )


CONTINUITY_ORDERS = (
    ('C0', "C0", "The shared face's control points coincide"),
    ('C1', "C1", "C0, and the first derivatives across the face match"),
)

AXES = (
    ('X', "X", "The frame's X axis"),
    ('Y', "Y", "The frame's Y axis"),
    ('Z', "Z", "The frame's Z axis"),
)


class MorphDeformer(bpy.types.PropertyGroup):
    """One deformer of a Morph stack (like one modifier)."""

    # `name` comes from PropertyGroup; it is what the UI list shows.
    uid: StringProperty(
        name="ID", description="Internal identifier of this deformer (caches are keyed by it)",
        options={'HIDDEN'},
    )
    kind: EnumProperty(
        name="Kind", description="The technique this deformer applies",
        items=kinds.enum_items(),
    )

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

    # --- TAPER: s(z) = start + (end - start) (z - zmin) / (zmax - zmin) ---
    start_scale: FloatProperty(
        name="Start Scale",
        description="Scale at the low end of the axis (the seed's taper: 1)",
        default=1.0, update=_reevaluate,
    )
    end_scale: FloatProperty(
        name="End Scale",
        description="Scale at the high end of the axis (the seed's taper: 0, the top shrinks to the axis)",
        default=0.0, update=_reevaluate,
    )

    # --- TWIST: theta = k z ---
    twist_factor: FloatProperty(
        name="Twist Factor",
        description="k in theta = k z: rotation in radians per unit length along the axis",
        default=1.0, update=_reevaluate,
    )

    # --- BEND (Barr 1984) ---
    bend_rate: FloatProperty(
        name="Bend Rate",
        description="k: curvature of the bent spine in radians per unit length (1/k is the radius)",
        default=0.5, update=_reevaluate,
    )
    bend_center: FloatProperty(
        name="Bend Center",
        description="Position along the axis where the bend starts (the bend angle is zero there)",
        default=0.0, update=_reevaluate, subtype='DISTANCE',
    )
    bend_direction: EnumProperty(
        name="Direction",
        description="Axis toward which the spine curves (must differ from the bend axis)",
        items=AXES, default='X', update=_reevaluate,
    )

    # --- MATRIX_FIELD: p' = M(p) p, entries are safe expressions ---
    m00: _matrix_entry(0, 0)
    m01: _matrix_entry(0, 1)
    m02: _matrix_entry(0, 2)
    m10: _matrix_entry(1, 0)
    m11: _matrix_entry(1, 1)
    m12: _matrix_entry(1, 2)
    m20: _matrix_entry(2, 0)
    m21: _matrix_entry(2, 1)
    m22: _matrix_entry(2, 2)
    param_a: FloatProperty(name="a", default=0.0, update=_reevaluate,
                           description="Keyframable parameter 'a' used in the matrix expressions")
    param_b: FloatProperty(name="b", default=0.0, update=_reevaluate,
                           description="Keyframable parameter 'b' used in the matrix expressions")
    param_c: FloatProperty(name="c", default=0.0, update=_reevaluate,
                           description="Keyframable parameter 'c' used in the matrix expressions")

    # --- WARP: seeds move by D, others by S(i) D ---
    seed_group: StringProperty(
        name="Seeds", description="Vertex group holding the seed vertices (weight > 0)",
        update=_rebind_and_reevaluate,
    )
    displacement: FloatVectorProperty(
        name="Displacement", description="D: how far the seeds move (in the frame's space)",
        size=3, default=(0.0, 0.0, 0.0), subtype='TRANSLATION', update=_reevaluate,
    )
    reach: IntProperty(
        name="Reach (n)", description="n: vertices up to n edges from a seed move",
        default=3, min=0, soft_max=50, update=_reevaluate,
    )
    shape: IntProperty(
        name="Shape (k)",
        description="k: 0 linear, k < 0 more elastic, k > 0 more rigid falloff",
        default=0, soft_min=-10, soft_max=10, update=_reevaluate,
    )
    metric: EnumProperty(
        name="Distance",
        description="How the distance i to the seeds is measured",
        items=(
            ('HOPS', "Edges (Hops)", "Minimum number of edges to a seed (the seed's method)"),
            ('GEODESIC', "Edge Length",
             "Shortest path along edges, in units of the mean edge length"),
            ('EUCLIDEAN', "Euclidean",
             "Straight-line distance, in units of the mean edge length"),
        ),
        default='HOPS', update=_rebind_and_reevaluate,
    )
    # --- FFD: a Blender Lattice object is the control lattice ---
    lattice_object: PointerProperty(
        type=bpy.types.Object, name="Lattice", poll=_lattice_poll, update=_reevaluate,
        description=("Control lattice: its box (object transform, shear included) is the "
                     "undeformed parallelepiped, its points' deformed positions the control points"),
    )
    ffd_final: PointerProperty(
        type=bpy.types.Object, name="Final Lattice", poll=_lattice_poll, update=_reevaluate,
        description=("Optional deformation tool from two lattices: the Lattice above is the "
                     "initial box, this one's deformed points (same resolution) are applied to it"),
    )
    ffd_parent: PointerProperty(
        type=bpy.types.Object, name="Parent Lattice", poll=_lattice_poll, update=_reevaluate,
        description=("Hierarchical FFD: the coarse lattice this fine one lives in. The parent's "
                     "FFD must come later in the stack (v' = parent(child(v)))"),
    )
    ffd_outside: EnumProperty(
        name="Outside", description="What happens to vertices outside the lattice box",
        items=(('KEEP', "Unchanged", "Vertices outside the box do not move"),
               ('FALLOFF', "Falloff",
                "Vertices outside follow the box surface's displacement, fading to zero at "
                "the falloff distance (like Maya's lattice falloff)")),
        default='KEEP', update=_rebind_and_reevaluate,
    )
    ffd_falloff: FloatProperty(
        name="Falloff Distance", description="Distance outside the box over which the effect fades",
        default=0.5, min=0.0, soft_max=10.0, subtype='DISTANCE', update=_rebind_and_reevaluate,
    )

    # --- GRID2D: a flat Blender Lattice (points W = 1) is the grid ---
    grid_object: PointerProperty(
        type=bpy.types.Object, name="Grid", poll=_lattice_poll, update=_rebind_and_reevaluate,
        description=("Control grid: a flat Lattice (points W = 1); vertices are bound in its "
                     "local XY plane, the coordinate normal to it is carried unchanged"),
    )

    # --- POLYLINE: a Curve with one Poly spline ---
    curve_object: PointerProperty(
        type=bpy.types.Object, name="Polyline", poll=_curve_poll, update=_bind_and_reevaluate,
        description=("Control polyline: the first (Poly) spline of this curve, in its local XY "
                     "plane; picking a curve binds to it as it is now"),
    )
    polyline_rest: CollectionProperty(
        type=MorphPoint, name="Bound Polyline",
        description="The polyline's points when the deformer was bound, in its plane (internal)",
    )
    polyline_frame: FloatVectorProperty(
        name="Bound Plane", size=16, options={'HIDDEN'},
        default=(1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1),
        description="The polyline's plane when bound, in the object's space (internal)",
    )
    polyline_curve: StringProperty(
        name="Bound Curve", options={'HIDDEN'},
        description="Name of the curve the polyline binding was made with (internal)",
    )

    # --- BLEND_SPACE: shape keys at points, mixed by barycentric weights (SPEC 0) ---
    blend_dimensions: EnumProperty(
        name="Dimensions", description="Shape of the blend space the targets are placed in",
        items=(('1D', "1D", "Targets along a line: only X of the position and of the points "
                            "counts (piecewise-linear weights)"),
               ('2D', "2D", "Targets at points of a plane, mixed by barycentric weights over "
                            "their Delaunay triangulation")),
        default='2D', update=_reevaluate,
    )
    blend_position: FloatVectorProperty(
        name="Position", size=2, subtype='XYZ', default=(0.0, 0.0), update=_reevaluate,
        description=("Where the mix is taken in the blend space (keyframable; in 1D only X "
                     "counts). Outside the targets it is clamped to their nearest edge. "
                     "Ignored while a Control object is set"),
    )
    blend_control: PointerProperty(
        type=bpy.types.Object, name="Control", poll=_empty_poll, update=_reevaluate,
        description=("Optional Empty whose position sets the blend position instead: its X and "
                     "Y location relative to its parent object (the world when it has none)"),
    )
    blend_targets: CollectionProperty(
        type=MorphBlendTarget, name="Targets",
        description="The blend space's targets: shape keys of the mesh and their points",
    )
    blend_active_target: IntProperty(
        name="Active Target", default=0, min=0,
        description="Index of the target selected in the targets list",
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

    # --- on Lattice objects: continuity with an adjacent lattice (SPEC 5) ---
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


classes = (
    MorphPoint,
    MorphBlendTarget,
    MorphDeformer,
    MorphStack,
)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.morph = PointerProperty(
        type=MorphStack, name="Morph", description="Morph deformer stack",
    )


def unregister():
    del bpy.types.Object.morph
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
