# SPDX-License-Identifier: GPL-3.0-or-later
"""FFD (techniques §5): Sederberg-Parry free-form deformation, a trivariate Bernstein (Bezier)
map controlled by a real Blender Lattice object: its box (object transform, shear
included) is the undeformed parallelepiped, its points' deformed positions the control
points. Deformation tools from two lattices, hierarchies (a child lattice acts before its
parent), falloff outside the box; the overlay draws the true Bernstein cage."""

import numpy as np
from bpy.props import EnumProperty, FloatProperty, PointerProperty
import bpy

from ...morph_addon import ffd
from ...morph_addon._validate import all_finite
from .. import budget
from .. import lattice as lattices
from .base import (DeformerError, Kind, affine, check_invertible, control_object, core,
                   in_scene, lattice_poll, lattice_signature, rebind_and_reevaluate,
                   reevaluate)

COLOR = (1.0, 0.55, 0.1, 0.9)
SLIDING = "ffd sliding"     # the cache's ``bound`` slot of a deformer's ffd.SlidingFFD
CHILD_COLOR = (0.2, 0.8, 1.0, 0.9)


class FreeForm(Kind):
    id = 'FFD'
    number = 5
    label = "FFD"
    icon = 'LATTICEDATA'
    description = ("Sederberg-Parry free-form deformation: a trivariate Bernstein (Bezier) "
                   "map controlled by a Blender Lattice object (techniques §5)")
    params = ('ffd_outside', 'ffd_falloff')
    uses_frame = False
    # the core refuses non-finite results; the falloff paths' return to object space is
    # checked here (_object_space)
    finite_output = True
    add_operator = "morph.add_ffd"
    controls = ("lattice_object", "ffd_final", "ffd_parent")
    overlay_toggle = ("show_ffd_cage", "FFD Cages",
                      "Draw each FFD lattice's Bezier-deformed cage (the map Morph's FFD uses)")
    properties = {
        "lattice_object": PointerProperty(
            type=bpy.types.Object, name="Lattice", poll=lattice_poll, update=reevaluate,
            description=("Control lattice: its box (object transform, shear included) is the "
                         "undeformed parallelepiped, its points' deformed positions the control "
                         "points"),
        ),
        "ffd_final": PointerProperty(
            type=bpy.types.Object, name="Final Lattice", poll=lattice_poll, update=reevaluate,
            description=("Optional deformation tool from two lattices: the Lattice above is the "
                         "initial box, this one's deformed points (same resolution) are applied "
                         "to it"),
        ),
        "ffd_parent": PointerProperty(
            type=bpy.types.Object, name="Parent Lattice", poll=lattice_poll, update=reevaluate,
            description=("Hierarchical FFD: the coarse lattice this fine one lives in. The "
                         "parent's FFD must come later in the stack (v' = parent(child(v)))"),
        ),
        "ffd_outside": EnumProperty(
            name="Outside", description="What happens to vertices outside the lattice box",
            items=(('KEEP', "Unchanged", "Vertices outside the box do not move"),
                   ('FALLOFF', "Falloff",
                    "Vertices outside follow the box surface's displacement, fading to zero at "
                    "the falloff distance (like Maya's lattice falloff)")),
            default='KEEP', update=rebind_and_reevaluate,
        ),
        "ffd_falloff": FloatProperty(
            name="Falloff Distance",
            description="Distance outside the box over which the effect fades",
            default=0.5, min=0.0, soft_max=10.0, subtype='DISTANCE',
            update=rebind_and_reevaluate,
        ),
    }

    def signature(self, d, ctx):
        sig = super().signature(d, ctx)
        tool = d.lattice_object
        if tool is None or tool.type != 'LATTICE':
            return sig + (None,)
        parts = [sig, tool.name, in_scene(tool)]
        for lat in (tool, d.ffd_final):
            parts.append(lattice_signature(lat, ctx.depsgraph, ctx.lattice))
        parts.append(np.asarray(ctx.world, dtype=np.float64).tobytes())
        parts.append(d.ffd_parent.name if d.ffd_parent else None)
        if d.ffd_parent is not None:
            # whether the hierarchy holds depends on the FFDs after this one
            order = list(ctx.deformers)
            later = order[order.index(d) + 1:] if d in order else []
            parts.append(tuple(x.lattice_object.name for x in later
                               if x.kind == 'FFD' and x.lattice_object is not None))
        return tuple(parts)

    def tool(self, d, depsgraph, read=None):
        """(P0, S, T, U, control points in world space (l+1, m+1, n+1, 3)) of the
        deformer's lattice as ``depsgraph`` evaluates it (None: the original data).
        ``read(lattice)``: its ``lattice.Reading`` (``EvalContext.lattice``: the one the
        signature made; None: read here)."""
        tool = control_object(d.lattice_object, 'LATTICE',
                              "lattice (pick a Lattice object, or use Add FFD)", d)
        if read is None:
            def read(lat):
                return lattices.Reading(lat, depsgraph)
        reading = read(tool)
        matrix, points, data = reading.matrix, reading.points, reading.data
        try:
            lattices.check_resolution(data, tool.name)
            origin, s, t, u = reading.frame()
            if d.ffd_final is not None:
                # A deformation tool from two lattices: the final one's deformation,
                # carried over onto the initial one's box.
                final = read(d.ffd_final)
                final_points, final_data = final.points, final.data
                if lattices.resolution(final_data) != lattices.resolution(data):
                    raise DeformerError(
                        f"final lattice '{d.ffd_final.name}' has resolution "
                        f"{lattices.resolution(final_data)}, the initial one "
                        f"{lattices.resolution(data)}")
                points = final_points
            control = lattices.to_world(matrix, points)
            # A point left where the lattice's rest grid has it is exactly at its place in
            # the undeformed lattice: Blender stores both in float32, whose rounding would
            # otherwise count as a tiny displacement of every point (and keep the core from
            # summing over the moved points alone).
            unmoved = (points == reading.rest).all(axis=3)
            if unmoved.any():
                try:
                    rest = ffd.lattice_points(origin, s, t, u,
                                              *(n - 1 for n in points.shape[:3]))
                except ValueError:
                    pass            # a degenerate box: binding it reports the problem
                else:
                    control[unmoved] = rest[unmoved]
        except lattices.LatticeError as exc:
            raise DeformerError(str(exc)) from None
        return origin, s, t, u, control

    @staticmethod
    def last_good(cache, d):
        """The last finite world control points the deformer used, or None."""
        return None if cache is None else cache.kept.get(("ffd last good", d.uid))

    def deform(self, d, co, ctx):
        self.check_hierarchy(d, ctx)
        origin, s, t, u, control = self.tool(d, ctx.depsgraph, ctx.lattice)
        if not np.all(np.isfinite(control)):
            last = self.last_good(ctx.cache, d)
            if last is None or last.shape != control.shape:
                raise DeformerError("the lattice has non-finite control points")
            ctx.warn(d, "The lattice has non-finite control points: keeping the last good ones")
            control = last
        else:
            ctx.cache.kept[("ffd last good", d.uid)] = control
        world = np.asarray(ctx.world, dtype=np.float64)
        check_invertible(world, "the object")
        # Bind in the object's own space: the Bernstein map is affine-invariant, so the box
        # and control points are carried there; only their placement relative to the
        # object decides the binding (a lattice parented to a moving object never rebinds).
        inv = np.linalg.inv(world)
        origin_l = inv[:3, :3] @ origin + inv[:3, 3]
        s_l, t_l, u_l = (inv[:3, :3] @ e for e in (s, t, u))
        control_l = control @ inv[:3, :3].T + inv[:3, 3]
        key = (origin_l.round(12).tobytes(), np.array([s_l, t_l, u_l]).round(12).tobytes(),
               control.shape, d.ffd_outside, d.ffd_falloff,
               None if d.ffd_outside == 'KEEP' else world.tobytes())
        degrees = tuple(n - 1 for n in control.shape[:3])

        def bind():
            budget.check(budget.ffd_binding_bytes(len(co), degrees),
                         f"binding {len(co):,} vertices to a "
                         f"{'x'.join(map(str, control.shape[:3]))} lattice",
                         "use a lattice with fewer points, or a vertex group")
            if d.ffd_outside == 'KEEP':
                return core(ffd.FFD, co, origin_l, s_l, t_l, u_l, degrees)
            # The falloff distance is a world distance: bind in world space.
            return WorldBinding(world, core(
                ffd.FFD, affine(co, world, np.float64), origin, s, t, u, degrees,
                outside=d.ffd_outside, falloff=d.ffd_falloff))

        if not ctx.force and ctx.cache.streams(d.uid, co, key):
            # The input or the lattice's placement changes every frame: one pass, nothing kept.
            return self.stream(d, co, ctx, world, (origin_l, s_l, t_l, u_l, control_l),
                               (origin, s, t, u, control))
        ctx.cache.bound.pop((SLIDING, d.uid), None)
        binding = ctx.cache.binding(d.uid, co, key, bind)
        if not binding.inside.any() and d.ffd_outside == 'KEEP':
            ctx.warn(d, "No vertex is inside the lattice: nothing to deform")
        # The stack runs in float32 (as Blender's modifiers do): so does the sum here.
        return core(binding.deform, control_l, out_dtype=co.dtype)

    @staticmethod
    def stream(d, co, ctx, world, local, world_tool):
        """The FFD of ``co`` made and applied block by block (``ffd.apply``), in the space
        a binding would use: the object's (outside unchanged) or the world (falloff, a world
        distance). The same result as binding then deforming. When the same input comes
        again and the lattice's edges in that space stay (a lattice translated relative to
        the object), through a ``ffd.SlidingFFD`` of the input kept while they do (the part
        of the local coordinates that depends on the points is made once)."""
        keep = d.ffd_outside == 'KEEP'
        origin, s, t, u, control = local if keep else world_tool
        sliding = FreeForm.sliding(d, co, ctx, world, (s, t, u))
        if sliding is not None:
            out, inside = core(sliding.deform, origin, control,
                               out_dtype=co.dtype if keep else np.float64, with_inside=True)
        elif keep:
            out, inside = core(ffd.apply, co, *local, dtype=np.float32, out_dtype=co.dtype,
                               with_inside=True)
        else:
            out = core(ffd.apply, affine(co, world, np.float64), *world_tool,
                       outside=d.ffd_outside, falloff=d.ffd_falloff, dtype=np.float32)
        if not keep:
            return _object_space(out, world, co.dtype)
        if not inside:
            ctx.warn(d, "No vertex is inside the lattice: nothing to deform")
        return out

    @staticmethod
    def sliding(d, co, ctx, world, edges):
        """The ``ffd.SlidingFFD`` of ``co`` for a streamed frame, or None (stream as usual):
        made at the second frame in a row with the same input array and the same edges,
        outside rule and (falloff, in world space) object placement, kept with the cache's
        bindings while they stay; None as well when it would exceed the memory budget or
        numpy could not allocate it (not tried again while the same inputs stay)."""
        keep = d.ffd_outside == 'KEEP'
        key = (np.array(edges, dtype=np.float64).tobytes(), d.ffd_outside, d.ffd_falloff,
               None if keep else world.tobytes())
        slot = (SLIDING, d.uid)
        entry = ctx.cache.bound.get(slot)
        if entry is None or entry[0] != key or entry[1] is not co:
            ctx.cache.bound[slot] = (key, co, None)       # seen once: stream this frame
            return None
        sliding = entry[2]
        if sliding is None:
            sliding = False                               # False: not made, not to retry
            dtype = co.dtype if keep else np.dtype(np.float64)
            if ffd.sliding_bytes(len(co), dtype) <= budget.MEMORY_BUDGET:
                try:
                    points = co if keep else affine(co, world, np.float64)
                    sliding = core(ffd.SlidingFFD, points, *edges, outside=d.ffd_outside,
                                   falloff=d.ffd_falloff, dtype=np.float32)
                except MemoryError:
                    pass
            ctx.cache.bound[slot] = (key, co, sliding)
        return sliding or None

    @staticmethod
    def binding_control(binding, control_world, world):
        """Control points in the space ``binding`` expects (for drag-a-point)."""
        if isinstance(binding, WorldBinding):
            return control_world, binding.binding
        inv = np.linalg.inv(np.asarray(world, dtype=np.float64))
        return control_world @ inv[:3, :3].T + inv[:3, 3], binding

    @staticmethod
    def check_hierarchy(d, ctx):
        """A child FFD (fine) runs before its parent (coarse): v' = parent(child(v))."""
        parent = d.ffd_parent
        if parent is None:
            return
        if parent == d.lattice_object:
            raise DeformerError("a lattice cannot be its own parent")
        order = list(ctx.deformers)
        index = order.index(d) if d in order else -1
        later = [x.lattice_object for x in order[index + 1:] if x.kind == 'FFD']
        if parent not in later:
            raise DeformerError(f"its parent lattice '{parent.name}' needs an FFD "
                                "deformer further down the stack (the parent acts after the child)")

    # -- overlay: the Bernstein cage -------------------------------------------------------
    def cage(self, d, depsgraph):
        """Line pairs (K, 3) of the deformer's cage (a child's moved by its parent)."""
        _, _, _, _, control = self.tool(d, depsgraph)
        lines = lattices.cage_lines(control)
        if d.ffd_parent is not None:
            lines = _through_parent(lines, d.ffd_parent, depsgraph)
        return np.stack([lines[:, :-1], lines[:, 1:]], axis=2).reshape(-1, 3)

    def overlay(self, context, obj, d, depsgraph, cache):
        if d.lattice_object is None:
            return []
        try:
            pairs = self.cage(d, depsgraph)
        except (DeformerError, lattices.LatticeError, ValueError):
            return []
        return [('LINES', pairs.astype(np.float32), CHILD_COLOR if d.ffd_parent else COLOR)]

    def draw(self, layout, obj, d):
        layout.prop(d, "lattice_object")
        layout.prop(d, "ffd_final")
        layout.prop(d, "ffd_parent")
        layout.prop(d, "ffd_outside")
        row = layout.row()
        row.active = d.ffd_outside == 'FALLOFF'
        row.prop(d, "ffd_falloff")
        col = layout.column(align=True)
        col.operator("morph.ffd_set_resolution", icon='LATTICEDATA')
        col.operator("morph.ffd_drag_points", icon='RESTRICT_SELECT_OFF')
        col.operator("morph.ffd_simulate", icon='PHYSICS')


def _through_parent(lines, parent, depsgraph):
    """The child's cage as it acts: carried by its parent level, ``parent(child)`` (the
    core's hierarchical composition, ``ffd.deform_hierarchy``)."""
    matrix, points, data = lattices.state(parent, depsgraph)
    origin, s, t, u = lattices.frame(matrix, data)
    flat = lines.reshape(-1, 3)
    moved = ffd.deform_hierarchy(flat, [(origin, s, t, u, lattices.to_world(matrix, points))])
    return moved.reshape(lines.shape)


class WorldBinding:
    """An FFD binding made in world space (falloff outside the box), used from object space."""

    def __init__(self, world, binding):
        self.world = world
        self.binding = binding
        self.inside = binding.inside

    def deform(self, control_local, out_dtype=np.float64):
        out = self.binding.deform(affine(control_local, self.world, np.float64))
        return _object_space(out, self.world, out_dtype)


def _object_space(out, world, dtype):
    """World points ``out`` in the object's space as ``dtype``, refused when not finite (a
    huge world placement can overflow there, or in float32)."""
    with np.errstate(over="ignore", invalid="ignore"):
        back = affine(out, np.linalg.inv(world), np.float64).astype(dtype, copy=False)
    if not all_finite(back):
        raise DeformerError("its result is not finite in the object's space (check the "
                            "object's and the lattice's transforms): it is skipped")
    return back


KIND = FreeForm()
