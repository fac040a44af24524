# SPDX-License-Identifier: GPL-3.0-or-later
"""FFD operators (techniques §5): add a control lattice, change its degree, drag a point of
the deformed mesh, simulate jiggling control points, join two lattices with C0/C1
continuity."""

import bpy
import numpy as np
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    IntVectorProperty,
)
from mathutils import Matrix, Vector

from ..morph_addon import ffd
from . import animpaths, budget, common, continuity, kinds, live
from .props import AXES, CONTINUITY_ORDERS
from . import lattice as lattices
from .stack_ops import add_deformer, editable_mesh_object, remove_deformer, report_added
from .stepped import SteppedOperator


def active_ffd(context):
    obj = context.object
    d = obj.morph.active if obj is not None and obj.type == 'MESH' else None
    return d if d is not None and d.kind == 'FFD' else None


def _ffd_poll(cls, context, need_lattice=True):
    if not editable_mesh_object(cls, context, need_deformer=True):
        return False
    d = active_ffd(context)
    if d is None:
        cls.poll_message_set("The active Morph deformer is not an FFD")
        return False
    if need_lattice and (d.lattice_object is None or d.lattice_object.type != 'LATTICE'):
        cls.poll_message_set("The FFD has no lattice: pick one in its Lattice field")
        return False
    if need_lattice and (d.lattice_object.library is not None
                         or d.lattice_object.data.library is not None):
        cls.poll_message_set("The lattice is linked from a library (read-only)")
        return False
    return True


def _writable_points_poll(cls, context):
    """Operators that write control points: the lattice must show what they write."""
    if not _ffd_poll(cls, context):
        return False
    d = active_ffd(context)
    target = d.ffd_final or d.lattice_object
    if target.data.shape_keys is not None:
        cls.poll_message_set(f"'{target.name}' has shape keys, which override its points: "
                             "remove them first")
        return False
    if not d.enabled:
        cls.poll_message_set("The FFD is disabled")
        return False
    return True


def lattice_animated(lattice_obj):
    """True when the lattice's points are keyframed/driven or it has shape keys."""
    data = lattice_obj.data
    if data.shape_keys is not None:
        return True
    return any(fc.data_path.startswith("points[")
               for fcs in animpaths.fcurve_collections(data) for fc in fcs)


def new_lattice(name, resolution, box_world, collection):
    """A new lattice object whose rest box is ``box_world`` applied to the unit box
    [-0.5, 0.5]^3 (whatever spacing Blender gives the new lattice's rest grid)."""
    data = bpy.data.lattices.new(name)
    lat = kinds.base.mark_created(bpy.data.objects.new(name, data))
    collection.objects.link(lat)
    # With an object, Blender spaces the rest grid in the unit box (as Add > Lattice does).
    data.points_u, data.points_v, data.points_w = resolution
    unit_to_rest = Matrix(lattices.box_matrix(data).tolist())
    lat.matrix_world = box_world @ unit_to_rest.inverted()
    return lat


class MORPH_OT_add_ffd(bpy.types.Operator):
    """Add a free-form deformation: a new Lattice object fitted to the object (or, in Edit Mode, to the selected vertices) and an FFD deformer bound to it"""
    bl_idname = "morph.add_ffd"
    bl_label = "Add FFD"
    bl_options = {'REGISTER', 'UNDO'}

    resolution: IntVectorProperty(
        name="Points", size=3, default=(4, 4, 4), min=2, max=ffd.MAX_DEGREE + 1,
        description="Control points per axis (degree + 1): 4 is a cubic Bezier per axis",
    )
    fit: EnumProperty(
        name="Fit", description="What the lattice box encloses",
        items=(('OBJECT', "Object", "All vertices of the object"),
               ('SELECTION', "Selection", "The selected vertices (Edit Mode)")),
        default='OBJECT',
    )
    margin: FloatProperty(
        name="Margin", description="Extra size around the fitted box, relative to its size",
        default=0.02, min=0.0, soft_max=0.5,
    )
    to_active: BoolProperty(
        name="For the Active FFD",
        description="Give the active FFD deformer the new lattice (e.g. after its lattice was "
                    "deleted) instead of adding a deformer",
        default=False,
    )

    @classmethod
    def poll(cls, context):
        return editable_mesh_object(cls, context)

    def invoke(self, context, event):
        if context.object.mode == 'EDIT':
            self.fit = 'SELECTION'
        return self.execute(context)

    def execute(self, context):
        obj = context.object
        if obj.mode == 'EDIT':
            obj.update_from_editmode()
        others = [o for o in context.selected_objects
                  if o.type == 'MESH' and o != obj and not live.read_only_reason(o)]
        if others and obj.mode == 'OBJECT' and self.fit == 'OBJECT' and not self.to_active:
            return self._for_selection(context, [obj] + others)
        bounds = common.vertex_bounds(obj, self.fit == 'SELECTION')
        if bounds is None:
            self.report({'ERROR'}, "Nothing to fit: the mesh has no vertices" if self.fit == 'OBJECT'
                        else "Select the vertices the lattice should enclose")
            return {'CANCELLED'}
        lo, hi = bounds
        size = hi - lo
        # A flat object still needs a box with volume.
        thin = max(float(size.max()) * 0.05, 1e-3)
        size = np.maximum(size, thin) * (1.0 + self.margin)
        centre = (lo + hi) / 2.0
        local = Matrix.Translation(Vector(centre)) @ Matrix.Diagonal(Vector((*size, 1.0)))
        collection = obj.users_collection[0] if obj.users_collection else context.scene.collection
        active = obj.morph.active
        if self.to_active and (active is None or active.kind != 'FFD'):
            self.report({'ERROR'}, "The active deformer is not an FFD")
            return {'CANCELLED'}
        if not self._within_budget(len(obj.data.vertices), f"'{obj.name}' ("):
            return {'CANCELLED'}
        lat = d = None
        try:
            lat = new_lattice(f"{obj.name} FFD", tuple(self.resolution),
                              obj.matrix_world @ local, collection)
            d = active if self.to_active else add_deformer(obj, 'FFD')
            d.lattice_object = lat
            live.evaluate_object(obj, force=True)
        except MemoryError:
            self._roll_back(obj, lat, None if self.to_active else d)
            self.report({'ERROR'}, f"Not enough memory to add an FFD to '{obj.name}': "
                                   "nothing was added")
            return {'CANCELLED'}
        report_added(self, obj, d, f"{'Gave' if self.to_active else 'Added'} {d.name} "
                                   f"{'a new' if self.to_active else 'with'} lattice '{lat.name}'")
        return {'FINISHED'}

    def _for_selection(self, context, meshes):
        """Several meshes selected: one lattice fitted around all of them (in world space)
        and an FFD deformer on each, bound to it."""
        corners = []
        for o in meshes:
            bounds = common.vertex_bounds(o, False)
            if bounds is None:
                continue
            m = np.array(o.matrix_world, dtype=np.float64)
            lo, hi = bounds
            box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
            corners.append(box @ m[:3, :3].T + m[:3, 3])
        if not corners:
            self.report({'ERROR'}, "Nothing to fit: the selected meshes have no vertices")
            return {'CANCELLED'}
        pts = np.concatenate(corners)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        size = hi - lo
        thin = max(float(size.max()) * 0.05, 1e-3)
        size = np.maximum(size, thin) * (1.0 + self.margin)
        world = Matrix.Translation(Vector((lo + hi) / 2.0)) @ Matrix.Diagonal(Vector((*size, 1.0)))
        if not self._within_budget(max(len(o.data.vertices) for o in meshes), "("):
            return {'CANCELLED'}
        obj = context.object
        collection = obj.users_collection[0] if obj.users_collection else context.scene.collection
        lat = new_lattice(f"{obj.name} FFD", tuple(self.resolution), world, collection)
        added = []
        try:
            for o in meshes:
                d = add_deformer(o, 'FFD')
                d.lattice_object = lat
                added.append((o, d))
                live.evaluate_object(o, force=True)
        except MemoryError:
            for o, d in added:
                self._roll_back(o, None, d)
            self._roll_back(obj, lat, None)
            self.report({'ERROR'}, "Not enough memory to add the FFDs: nothing was added")
            return {'CANCELLED'}
        trouble = [f"'{o.name}': {live.status(o, d)}" for o, d in added if live.status(o, d)]
        message = (f"Added an FFD to {len(added)} objects with lattice '{lat.name}'")
        if trouble:
            self.report({'WARNING'}, message + "; " + "; ".join(trouble[:3]))
        else:
            self.report({'INFO'}, message)
        return {'FINISHED'}

    def _within_budget(self, n, who):
        """Refuse (reported) a binding of ``n`` vertices above the memory budget."""
        try:
            budget.check(budget.ffd_binding_bytes(n, [r - 1 for r in self.resolution]),
                         f"Binding {who}{n:,} vertices) to a "
                         f"{'x'.join(map(str, self.resolution))} lattice",
                         "choose fewer lattice points")
        except budget.OverBudget as exc:
            self.report({'ERROR'}, f"Nothing added: {exc}")
            return False
        return True

    @staticmethod
    def _roll_back(obj, lat, d):
        if d is not None:
            stack = obj.morph
            for i, x in enumerate(stack.deformers):
                if x.uid == d.uid:
                    remove_deformer(obj, i)
                    break
        if lat is not None:
            data = lat.data
            bpy.data.objects.remove(lat)
            if data is not None and data.users == 0:
                bpy.data.lattices.remove(data)
        live.evaluate_object(obj, force=True)


class MORPH_OT_ffd_set_resolution(bpy.types.Operator):
    """Change the FFD lattice's points per axis; the current deformation is resampled (exact when raising the degree), not lost"""
    bl_idname = "morph.ffd_set_resolution"
    bl_label = "Set FFD Resolution"
    bl_options = {'REGISTER', 'UNDO'}

    resolution: IntVectorProperty(
        name="Points", size=3, default=(4, 4, 4), min=2, max=ffd.MAX_DEGREE + 1,
        description="New control points per axis (degree + 1)",
    )

    @classmethod
    def poll(cls, context):
        return _ffd_poll(cls, context)

    def invoke(self, context, event):
        self.resolution = lattices.resolution(active_ffd(context).lattice_object.data)
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        d = active_ffd(context)
        lat = d.lattice_object
        if d.ffd_final is not None:
            self.report({'ERROR'}, "This FFD uses a final lattice too: both must keep the same "
                                   "resolution (clear Final Lattice first)")
            return {'CANCELLED'}
        if lattice_animated(lat):
            self.report({'ERROR'}, f"'{lat.name}' has keyframed points or shape keys: changing its "
                                   "resolution would renumber them; remove them first")
            return {'CANCELLED'}
        data = lat.data
        try:
            lattices.check_resolution(data, lat.name)
            grid = ffd.resample(lattices.control_points_local(data),
                                tuple(n - 1 for n in self.resolution))
        except (lattices.LatticeError, ValueError) as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        before = lattices.box_matrix(data)
        data.points_u, data.points_v, data.points_w = self.resolution
        after = lattices.box_matrix(data)
        if not np.allclose(before, after):
            # Blender respaced the rest grid: keep the box where it was in the world.
            keep = before @ np.linalg.inv(after)
            lat.matrix_basis = lat.matrix_basis @ Matrix(keep.tolist())
            grid = grid @ np.linalg.inv(keep)[:3, :3].T + np.linalg.inv(keep)[:3, 3]
        lattices.write_control_points_local(data, grid)
        live.evaluate_object(context.object, force=True)
        return {'FINISHED'}


class MorphDragTarget(bpy.types.PropertyGroup):
    index: IntProperty(name="Vertex", min=0, description="Index of the mesh vertex to move")
    target: FloatVectorProperty(name="Target", size=3, subtype='TRANSLATION',
                                description="Where the vertex should go (world space)")


def ffd_binding(obj, d):
    """(core binding, control points in its space, matrix from that space to world) of an
    FFD deformer after a fresh evaluation."""
    if d.strength != 1.0 or d.vertex_group:
        raise kinds.DeformerError(f"{d.name}: dragging needs Strength 1 and no vertex group mask "
                                  "(they scale the FFD's effect)")
    live.evaluate_object(obj, force=True)
    if live.status_code(obj, d) not in (None, live.WARNING):
        raise kinds.DeformerError(live.status(obj, d))
    cache = live.cache_of(obj)
    entry = cache.bindings.get(d.uid) if cache is not None else None
    kind = kinds.KINDS['FFD']
    if entry is None or kind.last_good(cache, d) is None:
        raise kinds.DeformerError(f"{d.name} did not evaluate (is it enabled?)")
    world = np.array(obj.matrix_world, dtype=np.float64)
    control, binding = kind.binding_control(entry[2], kind.last_good(cache, d), world)
    space = np.identity(4) if binding is not entry[2] else world
    return binding, control, space


def write_world_control_points(d, control_world):
    """Store world-space control points back into the lattice the FFD reads them from."""
    tool = d.lattice_object
    target = d.ffd_final if d.ffd_final is not None else tool
    local = lattices.to_local(np.array(tool.matrix_world), control_world)
    lattices.write_control_points_local(target.data, local)


def solve_drag(binding, control, space, indices, targets_world):
    """World control points after the minimum-norm change (Hsu, Hughes and Kaufman 1992)
    that puts vertices ``indices`` of the FFD's output at ``targets_world``."""
    targets = lattices.to_local(space, np.asarray(targets_world, dtype=np.float64))
    moved = ffd.drag_points(binding, np.asarray(indices), targets, control)
    return lattices.to_world(space, moved)


def drag(obj, d, indices, targets_world):
    """Drag vertices of the FFD's output to world targets, exactly."""
    moved = solve_drag(*ffd_binding(obj, d), indices, targets_world)
    write_world_control_points(d, moved)
    live.evaluate_object(obj, force=True)
    return moved


class MORPH_OT_ffd_drag_points(bpy.types.Operator):
    """Put points of the deformed mesh exactly where you want them: the lattice's control points move by the smallest change that does it. Interactive: click a vertex and drag; Esc cancels"""
    bl_idname = "morph.ffd_drag_points"
    bl_label = "Drag Mesh Points (FFD)"
    bl_options = {'REGISTER', 'UNDO', 'BLOCKING'}

    targets: CollectionProperty(type=MorphDragTarget, name="Targets",
                                description="Vertices and where they should go (world space)")

    @classmethod
    def poll(cls, context):
        return _writable_points_poll(cls, context)

    def execute(self, context):
        obj = context.object
        d = active_ffd(context)
        if not self.targets:
            self.report({'ERROR'}, "No targets given")
            return {'CANCELLED'}
        indices = [t.index for t in self.targets]
        if max(indices) >= len(obj.data.vertices):
            self.report({'ERROR'}, f"Vertex {max(indices)} does not exist "
                                   f"(the mesh has {len(obj.data.vertices)})")
            return {'CANCELLED'}
        try:
            drag(obj, d, indices, [tuple(t.target) for t in self.targets])
        except (ValueError, kinds.DeformerError, lattices.LatticeError) as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        return {'FINISHED'}

    # -- interactive: pick the vertex nearest the mouse, then drag it -----------------
    def invoke(self, context, event):
        if context.region_data is None:
            return self.execute(context)
        from bpy_extras import view3d_utils
        obj = context.object
        d = active_ffd(context)
        try:
            self._solver = ffd_binding(obj, d)
        except kinds.DeformerError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        self._lattice_before = lattices.control_points_local(
            (d.ffd_final or d.lattice_object).data)
        depsgraph = context.evaluated_depsgraph_get()
        shown = obj.evaluated_get(depsgraph).data
        world = obj.matrix_world
        mouse = Vector((event.mouse_region_x, event.mouse_region_y))
        best, best_dist = None, 30.0
        for v in shown.vertices:
            p = view3d_utils.location_3d_to_region_2d(context.region, context.region_data,
                                                      world @ v.co)
            if p is not None and (p - mouse).length < best_dist:
                best, best_dist = v.index, (p - mouse).length
        if best is None or best >= len(obj.data.vertices):
            self.report({'WARNING'}, "Click near a vertex of the deformed mesh")
            return {'CANCELLED'}
        self._index = best
        self._depth = world @ shown.vertices[best].co
        context.window_manager.modal_handler_add(self)
        context.area.header_text_set("Drag: move the vertex   Click/Enter: confirm   "
                                     "Right-click/Esc: cancel")
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        from bpy_extras import view3d_utils
        obj = context.object
        d = active_ffd(context)
        if event.type == 'MOUSEMOVE':
            target = view3d_utils.region_2d_to_location_3d(
                context.region, context.region_data,
                (event.mouse_region_x, event.mouse_region_y), self._depth)
            try:
                moved = solve_drag(*self._solver, [self._index], [tuple(target)])
            except (ValueError, lattices.LatticeError) as exc:
                context.area.header_text_set(f"Drag: {exc}")
                return {'RUNNING_MODAL'}
            write_world_control_points(d, moved)
            live.evaluate_object(obj, force=True)
            return {'RUNNING_MODAL'}
        if event.type in {'LEFTMOUSE', 'RET', 'NUMPAD_ENTER'} and event.value == 'PRESS':
            context.area.header_text_set(None)
            return {'FINISHED'}
        if event.type in {'RIGHTMOUSE', 'ESC'} and event.value == 'PRESS':
            lattices.write_control_points_local((d.ffd_final or d.lattice_object).data,
                                                self._lattice_before)
            live.evaluate_object(obj, force=True)
            context.area.header_text_set(None)
            return {'CANCELLED'}
        return {'RUNNING_MODAL'}


def _fcurves_for_point(data, point_index):
    """The three F-Curves of a point's co_deform in the data's own assigned action (never
    an NLA strip's), created there if missing."""
    action = data.animation_data.action
    path = f"points[{point_index}].co_deform"
    if hasattr(action, "fcurve_ensure_for_datablock"):       # layered actions (4.4+)
        return [action.fcurve_ensure_for_datablock(data, path, index=c) for c in range(3)]
    return [action.fcurves.find(path, index=c) or action.fcurves.new(path, index=c)
            for c in range(3)]


def bake_control_points(lattice_obj, frames, local_points):
    """Keyframe co_deform of every point at ``frames`` with ``local_points``
    (F, u, v, w, 3) in lattice space, replacing the points' earlier keys, in the action
    assigned to the lattice data."""
    data = lattice_obj.data
    u, v, w = lattices.resolution(data)
    flat = np.asarray(local_points).transpose(0, 3, 2, 1, 4).reshape(len(frames), -1, 3)
    frames = np.asarray(frames, dtype=np.float64)
    for p in range(flat.shape[1]):
        for c, fc in enumerate(_fcurves_for_point(data, p)):
            fc.keyframe_points.clear()
            fc.keyframe_points.add(len(frames))
            co = np.empty(len(frames) * 2, dtype=np.float64)
            co[0::2] = frames
            co[1::2] = flat[:, p, c]
            fc.keyframe_points.foreach_set("co", co)
            for point in fc.keyframe_points:
                point.interpolation = 'LINEAR'
            fc.update()


def _assign_action(data, action):
    if data.animation_data is None:
        if action is None:
            return
        data.animation_data_create()
    data.animation_data.action = action


def _new_data_action(data, name):
    """A new action of the lattice data's own, assigned to it (never the object's)."""
    action = bpy.data.actions.new(name)
    _assign_action(data, action)
    return action


def _result_action(lat):
    name = lat.morph.sim_result_action
    return bpy.data.actions.get(name) if name else None


def simulation_source(lat):
    """The action the simulation reads its targets from: the user's own, never an
    earlier simulation's result (re-simulating does not compound)."""
    anim = lat.data.animation_data
    current = anim.action if anim is not None else None
    result = _result_action(lat)
    if result is not None and current == result:
        name = lat.morph.sim_source_action
        source = bpy.data.actions.get(name) if name else None
        if source is not None:
            return source
    return current


def capture_static(lat, points_local):
    """Unanimated points: keep them as a one-key action before the baked result takes
    over their static values, so that re-simulating starts from them again."""
    _new_data_action(lat.data, f"{lat.data.name} (before simulation)")
    bake_control_points(lat, [bpy.context.scene.frame_current], points_local[None])
    return lat.data.animation_data.action


def store_simulation(lat, source, frames, local):
    """Bake the simulated points into a new action; the source action is kept as is."""
    old = _result_action(lat)
    if source is not None:
        _assign_action(lat.data, source.copy())
    else:
        _new_data_action(lat.data, "")
    if old is not None and old != source and old.users == 0:
        bpy.data.actions.remove(old)     # the previous run's result
    bake_control_points(lat, frames, local)
    result = lat.data.animation_data.action
    result.name = f"{lat.data.name} (simulated)"
    if source is not None:
        source.use_fake_user = True
    lat.morph.sim_source_action = source.name if source is not None else ""
    lat.morph.sim_result_action = result.name


class MORPH_OT_ffd_simulate(SteppedOperator, bpy.types.Operator):
    """Simulate the FFD lattice's control points as damped springs pulled toward their keyframed positions (they lag and jiggle when the lattice moves), and bake the result to keyframes"""
    bl_idname = "morph.ffd_simulate"
    bl_label = "Simulate FFD Lattice"
    bl_options = {'REGISTER', 'UNDO'}

    frame_start: IntProperty(name="Start", default=-1,
                             description="First frame (default: scene start)")
    frame_end: IntProperty(name="End", default=-1, description="Last frame (default: scene end)")
    mass: FloatProperty(name="Mass", default=1.0, min=1e-4, description="Mass of each control point")
    stiffness: FloatProperty(name="Stiffness", default=60.0, min=0.0,
                             description="Spring constant pulling a point toward its target")
    damping: FloatProperty(name="Damping", default=4.0, min=0.0,
                           description="Damping of the point's velocity relative to its target")
    gravity: FloatVectorProperty(name="Gravity", size=3, default=(0.0, 0.0, 0.0),
                                 subtype='ACCELERATION', description="Constant acceleration")
    substeps: IntProperty(name="Substeps", default=8, min=1, max=100,
                          description="Integration steps per frame")

    step_errors = (lattices.LatticeError,)
    status_text = "Simulating the lattice... Esc: cancel"
    cancel_message = "Simulation cancelled: nothing was changed"

    @classmethod
    def poll(cls, context):
        return _writable_points_poll(cls, context)

    def _frames(self, scene):
        start = scene.frame_start if self.frame_start < 0 else self.frame_start
        end = scene.frame_end if self.frame_end < 0 else self.frame_end
        return list(range(start, end + 1))

    # The work in steps, shared by execute (scripts) and the modal run (UI: progress
    # in the status bar, Esc cancels and leaves everything as it was).
    def _start(self, context):
        scene = context.scene
        self._frames_list = self._frames(scene)
        if len(self._frames_list) < 2:
            self.report({'ERROR'}, "Simulate needs at least two frames")
            return False
        self._lattice = active_ffd(context).lattice_object
        self._previous = (self._lattice.data.animation_data.action
                          if self._lattice.data.animation_data else None)
        self._current = scene.frame_current
        self._static = lattices.control_points_local(self._lattice.data)
        self._source = simulation_source(self._lattice)
        _assign_action(self._lattice.data, self._source)  # targets: the user's own keys
        self._matrices, self._targets = [], []
        context.window_manager.progress_begin(0, len(self._frames_list))
        return True

    def _step(self, context):
        i = len(self._targets)
        with live.suspended():   # only the lattice is needed: no stack evaluates meanwhile
            context.scene.frame_set(self._frames_list[i])
        matrix, points, _data = lattices.state(self._lattice, context.evaluated_depsgraph_get())
        self._matrices.append(matrix)
        self._targets.append(lattices.to_world(matrix, points))
        context.window_manager.progress_update(i + 1)
        return len(self._targets) == len(self._frames_list)

    def _abort(self, context, message=None):
        context.window_manager.progress_end()
        _assign_action(self._lattice.data, self._previous)
        context.scene.frame_set(self._current)
        if message:
            self.report({'ERROR'}, message)
        return {'CANCELLED'}

    def _finish(self, context):
        scene = context.scene
        context.window_manager.progress_end()
        shape = self._targets[0].shape
        fps = scene.render.fps / scene.render.fps_base
        try:
            sim = ffd.simulate_springs(np.array([t.reshape(-1, 3) for t in self._targets]),
                                       1.0 / fps, mass=self.mass, stiffness=self.stiffness,
                                       damping=self.damping, gravity=tuple(self.gravity),
                                       substeps=self.substeps)
        except ValueError as exc:
            return self._abort(context, str(exc))
        local = np.array([lattices.to_local(m, x.reshape(shape))
                          for m, x in zip(self._matrices, sim)])
        source = self._source or capture_static(self._lattice, self._static)
        store_simulation(self._lattice, source, self._frames_list, local)
        scene.frame_set(self._current)
        self.report({'INFO'}, f"Simulated {len(self._frames_list)} frames of "
                              f"'{self._lattice.name}'")
        return {'FINISHED'}


class MORPH_OT_ffd_join_lattices(bpy.types.Operator):
    """Join the selected lattice to the active one across their common face with C0 or C1 continuity (the selected one follows the active one)"""
    bl_idname = "morph.ffd_join_lattices"
    bl_label = "Join Lattices (Continuity)"
    bl_options = {'REGISTER', 'UNDO'}

    order: EnumProperty(name="Continuity", default='C1', items=CONTINUITY_ORDERS,
                        description="Continuity class across the common face")
    axis: EnumProperty(name="Axis", default='X', items=AXES,
                       description="Lattice axis across which the selected lattice follows")
    keep_enforcing: BoolProperty(name="Keep Enforcing", default=True,
                                 description="Re-enforce whenever either lattice is edited")

    @classmethod
    def poll(cls, context):
        lats = [o for o in context.selected_objects if o.type == 'LATTICE']
        if context.object is None or context.object.type != 'LATTICE' or len(lats) != 2:
            cls.poll_message_set("Select two lattices, the one to follow last (active)")
            return False
        return True

    def execute(self, context):
        a = context.object
        b = next(o for o in context.selected_objects if o.type == 'LATTICE' and o != a)
        for lat in (a, b):
            if lat.library is not None or lat.data.library is not None:
                self.report({'ERROR'}, f"'{lat.name}' is linked from a library (read-only)")
                return {'CANCELLED'}
        a.morph.continuity_partner = b
        a.morph.continuity_order = self.order
        a.morph.continuity_axis = self.axis
        a.morph.continuity_live = self.keep_enforcing
        try:
            continuity.enforce(a)
        except (ValueError, lattices.LatticeError) as exc:
            a.morph.continuity_partner = None
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        return {'FINISHED'}


classes = (
    MorphDragTarget,
    MORPH_OT_add_ffd,
    MORPH_OT_ffd_set_resolution,
    MORPH_OT_ffd_drag_points,
    MORPH_OT_ffd_simulate,
    MORPH_OT_ffd_join_lattices,
)

register, unregister = bpy.utils.register_classes_factory(classes)
