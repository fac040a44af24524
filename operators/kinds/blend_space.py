# SPDX-License-Identifier: GPL-3.0-or-later
"""Blend Space (techniques §0, blend shapes): shape keys placed at points of a 1D or 2D space,
mixed by one keyframable position: P = B + sum w_i (T_i - B), with barycentric weights
over the targets' Delaunay triangulation (piecewise linear in 1D)."""

import itertools

import bpy
import numpy as np
from bpy.props import (CollectionProperty, EnumProperty, FloatVectorProperty, IntProperty,
                       PointerProperty, StringProperty)

from ...morph_addon import blend_space
from .. import budget, ownership
from ..common import read_points
from .base import DeformerError, Kind, control_object, core, reevaluate


class MorphBlendTarget(bpy.types.PropertyGroup):
    """A blend-space target: a shape key of the mesh placed at a point of the blend space."""
    key: StringProperty(
        name="Shape Key", update=reevaluate,
        description=("Shape key shown when the position is at this target's point; empty: "
                     "the base (the shape the stack receives, no offset)"),
    )
    point: FloatVectorProperty(
        name="Point", size=2, subtype='XYZ', update=reevaluate,
        description="Where this target sits in the blend space (in 1D only X counts)",
    )


def _empty_poll(_self, obj):
    return obj.type == 'EMPTY'


PROPERTIES = {
    "blend_dimensions": EnumProperty(
        name="Dimensions", description="Shape of the blend space the targets are placed in",
        items=(('1D', "1D", "Targets along a line: only X of the position and of the points "
                            "counts (piecewise-linear weights)"),
               ('2D', "2D", "Targets at points of a plane, mixed by barycentric weights over "
                            "their Delaunay triangulation")),
        default='2D', update=reevaluate,
    ),
    "blend_position": FloatVectorProperty(
        name="Position", size=2, subtype='XYZ', default=(0.0, 0.0), update=reevaluate,
        description=("Where the mix is taken in the blend space (keyframable; in 1D only X "
                     "counts). Outside the targets it is clamped to their nearest edge. "
                     "Ignored while a Control object is set"),
    ),
    "blend_control": PointerProperty(
        type=bpy.types.Object, name="Control", poll=_empty_poll, update=reevaluate,
        description=("Optional Empty whose position sets the blend position instead: its X and "
                     "Y location relative to its parent object (the world when it has none)"),
    ),
    "blend_targets": CollectionProperty(
        type=MorphBlendTarget, name="Targets",
        description="The blend space's targets: shape keys of the mesh and their points",
    ),
    "blend_active_target": IntProperty(
        name="Active Target", default=0, min=0,
        description="Index of the target selected in the targets list",
    ),
}


#: revisions of shape-key data read by blend spaces (a new number whenever the data differs)
_key_revisions = itertools.count(1)
#: target points (bytes) -> triangles: the Delaunay triangulation is redone only when a
#: point moves, not when the control does
_triangulations = {}


class BlendSpace(Kind):
    id = 'BLEND_SPACE'
    number = 8
    label = "Blend Space"
    icon = 'SHAPEKEY_DATA'
    description = ("Shape keys placed at points of a 1D or 2D space, mixed by one keyframable "
                   "position: P = B + sum w_i (T_i - B) with barycentric weights (techniques §0)")
    params = ('blend_dimensions', 'blend_position')
    uses_frame = False
    add_operator = "morph.add_blend_space"
    controls = ("blend_control",)
    classes = (MorphBlendTarget,)
    properties = PROPERTIES
    finite_output = True        # blend_space.mix refuses non-finite results

    # -- the position and the weights ----------------------------------------------
    @staticmethod
    def position(d):
        """The control position (x, y): the control Empty's location relative to its parent
        (its parent's space; the world when it has none), else the Position property."""
        ctrl = d.blend_control
        if ctrl is None:
            return tuple(d.blend_position)
        control_object(ctrl, 'EMPTY', "control Empty", d)
        matrix = ctrl.matrix_world
        if ctrl.parent is not None:
            matrix = ctrl.parent.matrix_world.inverted_safe() @ matrix
        return (matrix[0][3], matrix[1][3])

    @staticmethod
    def label_of(t):
        return t.key or "Base"

    def points(self, d):
        """The targets' points (K, 2), checked: at least two, none at the same place."""
        pts = np.array([t.point[:] for t in d.blend_targets], dtype=np.float64).reshape(-1, 2)
        if len(pts) < 2:
            raise DeformerError("a blend space needs at least 2 targets "
                                "(add targets, or use Add Blend Space)")
        if len(pts) > blend_space.MAX_POINTS:
            raise DeformerError(f"{len(pts)} targets, a blend space takes at most "
                                f"{blend_space.MAX_POINTS}")
        if d.blend_dimensions == '1D':
            pts[:, 1] = 0.0
        if not np.all(np.isfinite(pts)):
            raise DeformerError("a target point is not finite")
        extent = float((pts.max(axis=0) - pts.min(axis=0)).max())
        close = np.linalg.norm(pts[:, None] - pts[None], axis=-1) <= (
            blend_space.DUPLICATE_TOLERANCE * extent)
        np.fill_diagonal(close, False)
        if close.any():
            i, j = np.argwhere(close)[0]
            targets = d.blend_targets
            where = "X" if d.blend_dimensions == '1D' else "point"
            raise DeformerError(f"targets {i + 1} ('{self.label_of(targets[i])}') and "
                                f"{j + 1} ('{self.label_of(targets[j])}') have the same {where}")
        return pts

    def weights(self, d, position=None):
        """(weights (K,), collinear) at ``position`` (default: the control position)."""
        pts = self.points(d)
        q = self.position(d) if position is None else position
        if d.blend_dimensions == '1D':
            return core(blend_space.weights_1d, pts[:, 0], q[0]), False
        key = pts.tobytes()
        tris = _triangulations.get(key)
        if tris is None:
            tris = core(blend_space.triangulate, pts)
            if len(_triangulations) > 64:
                _triangulations.clear()
            _triangulations[key] = tris
        return core(blend_space.weights, pts, tris, q), len(tris) == 0

    # -- the target shape keys --------------------------------------------------------
    @staticmethod
    def key_block(obj, name, d):
        """The user shape key ``name`` of ``obj`` (None for the base: empty or reference)."""
        if not name:
            return None
        keys = obj.data.shape_keys
        kb = keys.key_blocks.get(name) if keys is not None else None
        if kb is None:
            raise DeformerError(f"shape key '{name}' not found on '{obj.name}' "
                                "(deleted? pick another in the targets list)")
        if name in ownership.morph_key_names(obj.morph):
            raise DeformerError(f"'{name}' is Morph's own shape key; "
                                "pick one of the mesh's shape keys")
        return None if kb == keys.reference_key else kb

    def target_key(self, ctx, name, d):
        """(revision, float32 (N, 3)) of a target key, or None for the base. Read with the
        fast foreach_get path and cached per object; re-read only after the rest shape was
        (the mesh or its keys may have changed), and the revision only changes when the
        coordinates do, so an unchanged key never re-evaluates the stack."""
        kb = self.key_block(ctx.obj, name, d)
        if kb is None:
            return None
        cache = ctx.cache
        entry = cache.bound.get(("blend key", name))
        if entry is not None and entry[0] == cache.rest_reads:
            return entry[1], entry[2]
        coords = read_points(kb.points, len(ctx.obj.data.vertices))
        if entry is not None and entry[2].shape == coords.shape and np.array_equal(entry[2], coords):
            revision = entry[1]
        else:
            revision = next(_key_revisions)
        cache.bound[("blend key", name)] = (cache.rest_reads, revision, coords)
        return revision, coords

    @staticmethod
    def follow_rename(ctx, d, t):
        """A target key renamed in place is followed (like vertex groups): found again as
        the one key no target names that holds exactly the coordinates last read (never by
        a memory address, which a new key may reuse); only on the original data."""
        keys = ctx.obj.data.shape_keys
        if not t.key or keys is None or t.key in keys.key_blocks:
            return
        entry = ctx.cache.bound.get(("blend key", t.key))
        if entry is None or getattr(d.id_data, "is_evaluated", False):
            return
        named = {x.key for x in d.blend_targets} | ownership.morph_key_names(ctx.obj.morph)
        n = len(ctx.obj.data.vertices)
        found = [kb for kb in keys.key_blocks
                 if kb.name not in named and kb != keys.reference_key
                 and np.array_equal(read_points(kb.points, n), entry[2])]
        if len(found) != 1:
            return
        kb = found[0]
        ctx.cache.bound[("blend key", kb.name)] = entry
        old = t.key
        for other in d.blend_targets:
            if other.key == old:
                other.key = kb.name

    @staticmethod
    def keys_with_value(obj, d):
        """Target keys Blender also adds itself (value not 0, not muted)."""
        keys = obj.data.shape_keys
        if keys is None:
            return []
        names = {t.key for t in d.blend_targets if t.key}
        return [kb for kb in keys.key_blocks if kb.name in names and kb != keys.reference_key
                and kb.value != 0.0 and not kb.mute]

    # -- the kind's interface ----------------------------------------------------------
    def signature(self, d, ctx):
        sig = super().signature(d, ctx)
        targets = tuple((t.key, tuple(t.point)) for t in d.blend_targets)
        try:
            position = self.position(d)
        except DeformerError as exc:
            position = str(exc)
        revisions = []
        for t in d.blend_targets:
            self.follow_rename(ctx, d, t)
            try:
                entry = self.target_key(ctx, t.key, d)
            except DeformerError as exc:
                entry = (str(exc),)
            revisions.append(None if entry is None else entry[0])
        # the "added a second time" note depends on which target keys have a value
        doubled = tuple(kb.name for kb in self.keys_with_value(ctx.obj, d))
        return sig + (targets, position, tuple(revisions), doubled)

    def deform(self, d, co, ctx):
        w, collinear = self.weights(d)
        keys = [self.target_key(ctx, t.key, d) for t in d.blend_targets]  # all checked
        notes = []
        if collinear:
            notes.append("The targets lie on one line: blending along it (1D)")
        doubled = self.keys_with_value(ctx.obj, d)
        if doubled:
            notes.append("Blender adds target keys with a value a second time: "
                         + ", ".join(f"'{kb.name}'" for kb in doubled[:3])
                         + (" ..." if len(doubled) > 3 else "") + " (press Zero Key Values)")
        if notes:
            ctx.warn(d, ". ".join(notes))
        reference = ctx.cache.reference
        used = [i for i in np.flatnonzero(w > 0.0) if keys[i] is not None]   # base: no offset
        if not used:
            return co.copy()
        budget.check(len(used) * reference.nbytes, f"mixing {len(used)} target shape keys",
                     "use fewer targets")
        offsets = np.empty((len(used),) + reference.shape, dtype=reference.dtype)
        for j, i in enumerate(used):
            np.subtract(keys[i][1], reference, out=offsets[j])
        return core(blend_space.mix, co, offsets, w[used])

    def draw(self, layout, obj, d):
        layout.prop(d, "blend_dimensions", expand=True)
        layout.prop(d, "blend_control")
        col = layout.column()
        col.active = d.blend_control is None
        one_d = d.blend_dimensions == '1D'
        if one_d:
            col.prop(d, "blend_position", index=0, text="Position")
        else:
            col.prop(d, "blend_position")
        row = layout.row()
        row.template_list("MORPH_UL_blend_targets", "", d, "blend_targets", d,
                          "blend_active_target", rows=3)
        side = row.column(align=True)
        side.operator("morph.add_blend_target", icon='ADD', text="")
        side.operator("morph.remove_blend_target", icon='REMOVE', text="")
        if self.keys_with_value(obj, d):
            layout.operator("morph.zero_blend_target_keys", icon='ERROR')
        try:
            weights, _ = self.weights(d)
            position = self.position(d)
        except DeformerError:
            return          # the status above says why
        box = layout.box()
        col = box.column(align=True)
        where = f"{position[0]:.3g}" if one_d else f"({position[0]:.3g}, {position[1]:.3g})"
        col.label(text=f"Weights at {where}", icon='SHAPEKEY_DATA')
        for t, w in zip(d.blend_targets, weights):
            if w > 5e-4:
                split = col.split(factor=0.7)
                split.label(text=self.label_of(t))
                split.label(text=f"{w:.3f}")
        rest = sum(1 for w in weights if w <= 5e-4)
        if rest:
            col.label(text=f"{rest} other target{'s' if rest != 1 else ''} at 0")


KIND = BlendSpace()
