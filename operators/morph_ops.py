# SPDX-License-Identifier: GPL-3.0-or-later
"""3D morphing (techniques §6) and blend shapes (techniques §0) in Blender.

"Morph Objects" builds one new mesh whose shape keys are the selected objects on one
common topology (the correspondence problem), so the interpolation is Blender's own
shape-key mix: a keyframable "morph_factor" custom property drives the keys (drivers, no
add-on needed to play it). "Capture as Shape Key" keeps a Morph stack's current result as a
blend shape."""

import re

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, IntProperty

from ..morph_addon import morphing
from . import kinds, live
from .stack_ops import editable_mesh_object
from .stepped import SteppedOperator

METHODS = (
    ('AUTO', "Auto", "Same topology if it holds, else star-shaped, else axial slices"),
    ('SAME', "Same Topology", "The objects share vertices and faces: interpolate vertices"),
    ('STAR', "Star-Shaped", "Sample both surfaces by rays from a kernel point"),
    ('AXIAL', "Axial Slices", "Slices along each object's axis, sampled by rays at equal angles"),
    ('SPHERE', "Sphere Mapping",
     "Map the objects onto a sphere without overlaps and build their common mesh there "
     "(closed genus-0 objects of any shape)"),
)
TOPOLOGIES = (
    ('AUTO', "Auto", "The exact overlay for two objects when it stays small, else the "
                     "resampled mesh"),
    ('EXACT', "Exact Overlay", "Every vertex of both objects and every crossing of their "
                               "edges on the sphere: exact endpoints, but often 10-30 times "
                               "the inputs (two objects)"),
    ('RESAMPLED', "Resampled", "A mesh of the chosen size on the sphere, refined where the "
                               "objects need it (endpoints within a fraction of a percent)"),
)
METHOD_LABELS = {"same": "Same Topology", "star": "Star-Shaped", "axial": "Axial Slices",
                 "sphere": "Sphere Mapping"}
MEMORY_BUDGET = 4 * 1024 ** 3
"""Bytes the morph may allocate; a larger estimate is refused with a message."""
BYTES_PER_TRIANGLE = {"exact": 1000, "resampled": 1500}
"""Estimated peak bytes per triangle of the common mesh (core and Blender mesh)."""
CORE_METHOD = {'AUTO': "auto", 'SAME': "same", 'STAR': "star", 'AXIAL': "axial",
               'SPHERE': "sphere"}
MAPPINGS = (
    ('AUTO', "Auto", "The first mapping that gives no fold-over: central, polar, Tutte, "
                     "gnomonic (never fails on a valid genus-0 mesh), flow"),
    ('CENTRAL', "Central Projection", "Project from a point of the kernel (star-shaped only)"),
    ('POLAR', "Polar", "Harmonic latitude and longitude between two poles, latitude by area "
                       "(long, branching and coiled shapes)"),
    ('TUTTE', "Tutte", "Tutte embedding, inverse stereographic projection, Moebius centring"),
    ('GNOMONIC', "Gnomonic", "Tutte embedding away from a tree, gnomonic projection: "
                             "fold-free for every genus-0 mesh"),
    ('FLOW', "Curvature Flow", "Conformalized mean curvature flow onto a sphere"),
)
FEATURE_PREFIX = "Feature"
FACTOR = "morph_factor"


_INTERNAL = re.compile(r"\b[a-z]+(?:_[a-z0-9]+)+: ")
_METHOD_TAG = re.compile(r"(^|; |tried )(same|star|axial|sphere): ")


def user_message(text, names):
    """A core ValueError message in a user's words: internal function names removed,
    method names spelled as in the menu, "mesh A"/"mesh 2" replaced by object names."""
    text = _INTERNAL.sub("", str(text))
    text = re.sub(r"^(correspond|morph): ", "", text)
    text = _METHOD_TAG.sub(lambda m: m.group(1) + METHOD_LABELS[m.group(2)] + ": ", text)
    letters = {"A": 0, "B": 1}

    def name(index):
        return f"'{names[index]}'" if 0 <= index < len(names) else "an object"

    text = re.sub(r"\bmesh ([AB])\b", lambda m: name(letters[m.group(1)]), text)
    text = re.sub(r"\bmesh (\d+)\b", lambda m: name(int(m.group(1)) - 1), text)
    text = re.sub(r"\bsphere_([ab])\b", lambda m: "the sphere map of "
                  + name(letters[m.group(1).upper()]), text)
    text = re.sub(r"\b([AB])'s\b", lambda m: name(letters[m.group(1)]) + "'s", text)
    text = text.replace("(vertices and faces of each)", "")
    return text


def _gigabytes(count):
    """A byte count for a message: "3.2 GB", "0.004 GB"."""
    return f"{count / 1024 ** 3:.2g} GB"


def triangle_mesh(obj, depsgraph):
    """World-space ``(vertices, triangles, features)`` of the object as shown (modifiers,
    Morph stack); ``features`` is ``{group name: vertex}`` for its vertex groups named
    "Feature..." (the vertex of highest weight of each, on the evaluated mesh)."""
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
        mesh.loop_triangles.foreach_get("vertices", tris)
        found = feature_vertices(obj, mesh)
    finally:
        evaluated.to_mesh_clear()
    m = np.array(obj.matrix_world, dtype=np.float64)
    co = co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    return co, tris.reshape(-1, 3), found


def feature_vertices(obj, mesh):
    """``{group name: vertex index}``: for each of the object's "Feature..." vertex groups
    the vertex of ``mesh`` with the highest weight in it (groups without vertices skipped)."""
    wanted = {g.index: g.name for g in obj.vertex_groups if g.name.startswith(FEATURE_PREFIX)}
    best = {}
    if not wanted:
        return best
    for v in mesh.vertices:
        for g in v.groups:
            name = wanted.get(g.group)
            if name is not None and g.weight > 0.0 and g.weight > best.get(name, (0.0, -1))[0]:
                best[name] = (g.weight, v.index)
    return {name: index for name, (_, index) in best.items()}


class MORPH_OT_morph_objects(SteppedOperator, bpy.types.Operator):
    """Morph between the selected mesh objects (the active one first): a new object with one shape key per source on a common topology, mixed by its keyframable morph_factor"""
    bl_idname = "morph.morph_objects"
    bl_label = "Morph Objects"
    bl_options = {'REGISTER', 'UNDO'}

    method: EnumProperty(name="Method", items=METHODS, default='AUTO',
                         description="How the correspondence between the objects is built")
    subdivisions: IntProperty(name="Star Resolution", default=0, min=0, max=6,
                              description="Icosahedron subdivisions of the ray directions "
                                          "(star-shaped): 10 * 4^n + 2 rays; 0: Auto, rays "
                                          "following the objects' resolution and through their "
                                          "corners and sharp edges (two objects; a sequence "
                                          "uses 4, the same rays for every object)")
    slices: IntProperty(name="Slices", default=32, min=2, max=512,
                        description="Slices along the axis (axial method)")
    rays: IntProperty(name="Rays per Slice", default=64, min=3, max=1024,
                      description="Rays at equal angles in each slice (axial method)")
    mapping: EnumProperty(name="Sphere Mapping", items=MAPPINGS, default='AUTO',
                          description="How each object is mapped onto the sphere (Sphere "
                                      "Mapping method)")
    use_features: BoolProperty(
        name="Feature Pairs", default=True,
        description="Vertex groups named \"Feature...\" present on both objects pair their "
                    "highest-weight vertices: the maps are turned and pulled so that each "
                    "pair meets (Sphere Mapping method)")
    topology: EnumProperty(name="Common Mesh", items=TOPOLOGIES, default='AUTO',
                           description="The common mesh of the Sphere Mapping method")
    size: IntProperty(name="Size", default=0, min=0, soft_max=2000000,
                      description="Largest triangle count of the resampled common mesh (0: "
                                  "at most twice the larger object's, or the sum of all "
                                  "for a sequence)")
    animate: BoolProperty(name="Animate", default=True,
                          description="Keyframe the morph factor over the scene's frame range")

    step_errors = (ValueError,)
    failure_prefix = ""
    status_text = "Morphing objects... Esc: cancel"
    cancel_message = "Morph cancelled: nothing was made"
    steps_per_tick = 1

    @classmethod
    def poll(cls, context):
        meshes = [o for o in context.selected_objects if o.type == 'MESH']
        if len(meshes) < 2 or context.object not in meshes:
            cls.poll_message_set("Select two or more mesh objects, the first shape active")
            return False
        if context.mode != 'OBJECT':
            cls.poll_message_set("Morph Objects works in Object Mode")
            return False
        return True

    def _options(self, method, features=None):
        sphere = {"mapping": self.mapping.lower()}
        if features is not None:
            sphere["features"] = features
        subdivisions = self.subdivisions or (
            None if len(getattr(self, "_others", ()) or ()) <= 1 else 4)
        if method == "star":
            return {"subdivisions": subdivisions}
        if method == "axial":
            return {"slices": self.slices, "rays": self.rays}
        if method == "sphere":
            return sphere
        if method == "auto":
            return {"subdivisions": subdivisions, "slices": self.slices, "rays": self.rays,
                    **sphere}
        return {}

    def _features(self, i):
        """Feature pairs (vertex of the first, vertex of object i) from groups named alike."""
        if not self.use_features:
            return None
        mine, theirs = self._source[2], self._meshes[i][2]
        names = sorted(set(mine) & set(theirs))
        return [[mine[n], theirs[n]] for n in names] or None

    def draw(self, _context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "method")
        if self.method in {'AUTO', 'STAR'}:
            layout.prop(self, "subdivisions")
        if self.method in {'AUTO', 'AXIAL'}:
            layout.prop(self, "slices")
            layout.prop(self, "rays")
        if self.method in {'AUTO', 'SPHERE'}:
            layout.prop(self, "mapping")
            layout.prop(self, "use_features")
            layout.prop(self, "topology")
            if self.topology != 'EXACT':
                layout.prop(self, "size")
        layout.prop(self, "animate")

    def _names(self):
        return [self._first.name] + [o.name for o in self._others]

    def _fail(self, text, names=None):
        """A core message for the user: names the objects, no internal names."""
        names = names or self._names()
        quoted = ", ".join(f"'{n}'" for n in names[:-1]) + f" and '{names[-1]}'"
        raise ValueError(f"Cannot morph {quoted}: {user_message(text, names)}")

    # In steps, shared by execute (scripts) and the modal run (UI: progress, Esc cancels;
    # nothing is created before the last step).
    def _start(self, context):
        self._first = context.object
        self._others = sorted((o for o in context.selected_objects
                               if o.type == 'MESH' and o != self._first), key=lambda o: o.name)
        self._method = CORE_METHOD[self.method]
        depsgraph = context.evaluated_depsgraph_get()
        self._source = triangle_mesh(self._first, depsgraph)
        self._meshes = [triangle_mesh(o, depsgraph) for o in self._others]
        self._base = self._faces = self._used = None
        self._targets = []
        self._stages = None
        self._stage_count = 0
        self._info = None
        self._reasons = []
        # Auto tries same, star, axial pair by pair; sphere mapping (chosen or the fallback)
        # runs in stages (maps, align, common mesh) over all objects: Esc between them.
        self._tried = ["same", "star", "axial"] if self._method == "auto" else []
        self._staged = self._method == "sphere"
        self._total = self._sphere_total() if self._staged else len(self._others)
        context.window_manager.progress_begin(0, self._total)
        return True

    def _sphere_total(self):
        return len(self._others) + 1 + 2 + 4

    def _step(self, context):
        """The next correspondence (or stage of the sphere mapping); True when all are done."""
        try:
            if self._staged:
                return self._sphere_step(context)
            return self._pair_step(context)
        except MemoryError:
            self._stages = None
            raise ValueError(f"Out of memory while morphing {len(self._others) + 1} objects: "
                             f"nothing was made; choose the Resampled common mesh with a "
                             f"smaller Size, or objects with fewer vertices") from None

    def _pair_step(self, context):
        i = len(self._targets)
        va, fa, _ = self._source
        vb, fb, _ = self._meshes[i]
        names = [self._first.name, self._others[i].name]
        if self._method != "auto":
            try:
                pa, pb, tris, used = morphing.correspond(
                    va, fa, vb, fb, method=self._method,
                    **self._options(self._method, self._features(i)))
            except ValueError as exc:
                self._fail(exc, names)
            return self._add_target(context, pa, pb, tris, used)
        for name in list(self._tried):
            try:
                pa, pb, tris, _ = morphing.correspond(va, fa, vb, fb, method=name,
                                                      **self._options(name))
            except ValueError as exc:
                self._reasons.append(f"{METHOD_LABELS[name]} ('{names[1]}'): "
                                     f"{user_message(exc, names)}")
                if self._base is not None:
                    break              # the earlier pairs' method does not fit this one
                self._tried.remove(name)
                continue
            if self._base is None:
                self._tried = [name]   # every further pair on the same sampling
            try:
                return self._add_target(context, pa, pb, tris, name)
            except ValueError as exc:
                self._reasons.append(str(exc))
                break
        # no pairwise method fits every object: sphere mapping for all of them
        self._staged = True
        self._targets = []
        self._base = self._faces = None
        self._total = self._sphere_total()
        context.window_manager.progress_begin(0, self._total)
        return False

    def _check_memory(self, topology, triangles):
        need = triangles * BYTES_PER_TRIANGLE[topology]
        if need > MEMORY_BUDGET:
            what = "the exact overlay" if topology == "exact" else "the resampled mesh"
            raise ValueError(
                f"{what} would have about {triangles:,} triangles and need about "
                f"{_gigabytes(need)}, more than the {_gigabytes(MEMORY_BUDGET)} budget; "
                f"nothing was made: choose the Resampled common mesh with a smaller Size")

    def _sphere_step(self, context):
        if self._stages is None:
            features = None
            if self.use_features:
                features = [self._features(i) for i in range(len(self._others))]
                if all(x is None for x in features):
                    features = None
                else:
                    features = [x if x is not None else np.zeros((0, 2), np.int64)
                                for x in features]
            self._notes = []
            self._stages = morphing.sphere_morphing.sequence_stages(
                [self._source[0]] + [m[0] for m in self._meshes],
                [self._source[1]] + [m[1] for m in self._meshes],
                mapping=self.mapping.lower(), features=features, notes=self._notes,
                topology=self.topology.lower(), size=self.size or None,
                estimate=self._check_memory, _func="morph")
        try:
            next(self._stages)
        except StopIteration as done:
            names = self._names()
            for note in self._notes:
                # The pairs cannot be pulled together without overlaps: they only turn the maps.
                self.report({'WARNING'}, "Feature pairs only orient the sphere maps: "
                                         + user_message(note, names))
            points, tris, self._info = done.value
            self._used = "sphere"
            self._base, self._faces = points[0], tris
            self._targets = [(o.name, p) for o, p in zip(self._others, points[1:])]
            context.window_manager.progress_update(self._total)
            return True
        except ValueError as exc:
            self._stages = None
            text = str(exc)
            if self._reasons:
                text = "no method applies; tried " + "; ".join(self._reasons) + \
                    f"; Sphere Mapping: {user_message(text, self._names())}"
                raise ValueError(f"Cannot morph the selected objects: {text}") from None
            self._fail(text)
        self._stage_count += 1
        context.window_manager.progress_update(min(self._stage_count, self._total))
        return False

    def _add_target(self, context, pa, pb, tris, used):
        other = self._others[len(self._targets)]
        if self._base is None:
            self._base, self._faces, self._used = pa, tris, used
        elif tris.shape != self._faces.shape or not np.array_equal(tris, self._faces) \
                or not np.allclose(pa, self._base, atol=1e-9):
            raise ValueError(f"'{other.name}' does not share the sampling of "
                             f"'{self._first.name}' and the others with "
                             f"{METHOD_LABELS[used]}")
        self._targets.append((other.name, pb))
        context.window_manager.progress_update(len(self._targets))
        return len(self._targets) == len(self._others)

    def _abort(self, context, message=None):
        context.window_manager.progress_end()
        self._targets = []
        self._stages = None
        if message:
            self.report({'ERROR'}, message)
        return {'CANCELLED'}

    def _finish(self, context):
        context.window_manager.progress_end()
        before = set(bpy.data.objects), set(bpy.data.meshes)
        try:
            obj = self._build(context, self._first, self._base, self._faces, self._targets)
        except MemoryError:
            for o in set(bpy.data.objects) - before[0]:
                bpy.data.objects.remove(o)
            for m in set(bpy.data.meshes) - before[1]:
                bpy.data.meshes.remove(m)
            self.report({'ERROR'}, f"Out of memory while making the morph of "
                                   f"{1 + len(self._targets)} objects: nothing was made")
            return {'CANCELLED'}
        how = METHOD_LABELS.get(self._used, self._used)
        if self._info is not None:
            tris = self._info["triangles"]
            if self._info["topology"] == "exact":
                how += f", exact overlay of {tris:,} triangles"
            else:
                how += (f", resampled mesh of {tris:,} triangles (size {self._info['size']:,},"
                        f" chords within {100 * self._info['deviation']:.2g}% of the "
                        f"objects' size)")
                if self._info["deviation"] > 0.01:
                    self.report({'WARNING'}, "The resampled mesh strays more than 1% from the "
                                             "objects: raise its Size")
        self.report({'INFO'}, f"Morphed {1 + len(self._targets)} objects ({how}): "
                              f"'{obj.name}'")
        return {'FINISHED'}

    def _build(self, context, first, base, faces, targets):
        name = f"Morph {first.name}"
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata(base.tolist(), [], faces.tolist())
        mesh.validate()
        obj = bpy.data.objects.new(name, mesh)
        (first.users_collection[0] if first.users_collection
         else context.scene.collection).objects.link(obj)
        obj.shape_key_add(name=first.name, from_mix=False)
        obj[FACTOR] = 0.0
        ui = obj.id_properties_ui(FACTOR)
        ui.update(min=0.0, max=float(len(targets)), soft_min=0.0, soft_max=float(len(targets)),
                  description="Morph factor: 0 is the first object, 1 the second, ...")
        keys = []
        for source, points in targets:
            kb = obj.shape_key_add(name=source, from_mix=False)
            kb.points.foreach_set("co", points.astype(np.float32).ravel())
            keys.append(kb)
        # Key i is fully on at factor i; the last one stays on beyond it.
        drive_in_betweens(obj, keys, [float(i) for i in range(1, len(keys) + 1)], FACTOR)
        if self.animate:
            scene = context.scene
            obj[FACTOR] = 0.0
            obj.keyframe_insert(f'["{FACTOR}"]', frame=scene.frame_start)
            obj[FACTOR] = float(len(targets))
            obj.keyframe_insert(f'["{FACTOR}"]', frame=scene.frame_end)
            obj[FACTOR] = 0.0
        for other in context.selected_objects:
            other.select_set(False)
        context.view_layer.objects.active = obj
        obj.select_set(True)
        return obj


def in_between_expression(left, peak, right):
    """Piecewise-linear weight of a target placed at ``peak`` between its neighbours
    (``right`` None: the last target, which stays at 1 beyond its position)."""
    rise = f"(f - {left!r}) / {peak - left!r}"
    if right is None:
        return f"max(0, min({rise}, 1))"
    return f"max(0, min({rise}, ({right!r} - f) / {right - peak!r}))"


def drive_in_betweens(obj, keys, positions, prop):
    """Drive shape keys ``keys`` (in order) from custom property ``prop``: key i is fully
    on at ``positions[i]`` and blends linearly with its neighbours (the Basis at 0)."""
    for i, kb in enumerate(keys):
        kb.driver_remove("value")
        fcurve = kb.driver_add("value")
        driver = fcurve.driver
        driver.type = 'SCRIPTED'
        var = driver.variables.new()
        var.name = "f"
        var.targets[0].id_type = 'OBJECT'
        var.targets[0].id = obj
        var.targets[0].data_path = f'["{prop}"]'
        left = positions[i - 1] if i > 0 else 0.0
        right = positions[i + 1] if i + 1 < len(positions) else None
        driver.expression = in_between_expression(left, positions[i], right)


SLIDERS = "_morph_sliders"
"""Custom property (hidden: leading underscore) listing the sliders In-Between Targets made
on the object, so that it only ever replaces its own."""


def made_sliders(obj):
    value = obj.get(SLIDERS)
    return set(value.split(",")) if isinstance(value, str) and value else set()


def mark_slider(obj, name):
    obj[SLIDERS] = ",".join(sorted(made_sliders(obj) | {name}))


def free_slider_name(obj, name):
    """``name`` if the object has no such property or In-Between Targets made it, else the
    first free ``name_1``, ``name_2``, ..."""
    ours = made_sliders(obj)
    candidate, k = name, 0
    while candidate in obj.keys() and candidate not in ours:
        k += 1
        candidate = f"{name}_{k}"
    return candidate


class MORPH_OT_in_between_targets(bpy.types.Operator):
    """Put the object's shape keys on one slider as in-between targets (Maya-style): each key is fully on at its position along the slider and blends linearly with its neighbours"""
    bl_idname = "morph.in_between_targets"
    bl_label = "In-Between Targets"
    bl_options = {'REGISTER', 'UNDO'}

    positions: bpy.props.StringProperty(
        name="Positions", default="",
        description=("Slider positions of the keys after the Basis, comma separated and "
                     "increasing, the last one 1 (empty: evenly spaced)"),
    )
    slider: bpy.props.StringProperty(name="Slider", default="blend",
                                     description="Name of the custom property that drives them")

    @classmethod
    def poll(cls, context):
        if not editable_mesh_object(cls, context):
            return False
        keys = context.object.data.shape_keys
        if keys is None or len(keys.key_blocks) < 2:
            cls.poll_message_set("The object needs a Basis and at least one more shape key")
            return False
        return True

    def execute(self, context):
        obj = context.object
        stack = obj.morph
        ours = live.morph_key_names(stack)
        keys = [kb for kb in obj.data.shape_keys.key_blocks[1:] if kb.name not in ours]
        if not keys:
            self.report({'ERROR'}, "No shape keys of your own after the Basis")
            return {'CANCELLED'}
        try:
            positions = ([float(x) for x in self.positions.split(",")] if self.positions.strip()
                         else [(i + 1) / len(keys) for i in range(len(keys))])
        except ValueError:
            self.report({'ERROR'}, f"Positions must be numbers separated by commas: "
                                   f"'{self.positions}'")
            return {'CANCELLED'}
        if len(positions) != len(keys):
            self.report({'ERROR'}, f"{len(positions)} positions for {len(keys)} shape keys")
            return {'CANCELLED'}
        if any(not b > a for a, b in zip([0.0] + positions, positions)):
            self.report({'ERROR'}, "Positions must increase from above 0")
            return {'CANCELLED'}
        if not self.slider.isidentifier():
            self.report({'ERROR'}, f"'{self.slider}' is not a valid property name")
            return {'CANCELLED'}
        slider = free_slider_name(obj, self.slider)
        if slider != self.slider:
            self.report({'WARNING'}, f"'{obj.name}' already has a property '{self.slider}' "
                                     f"of its own, left as it was: the slider is '{slider}'")
        obj[slider] = 0.0
        obj.id_properties_ui(slider).update(
            min=0.0, max=max(positions), soft_min=0.0, soft_max=max(positions),
            description="In-between slider: each shape key is fully on at its position")
        mark_slider(obj, slider)
        drive_in_betweens(obj, keys, positions, slider)
        self.report({'INFO'}, f"{len(keys)} in-between targets on '{slider}'")
        return {'FINISHED'}


class MORPH_OT_capture_shape_key(bpy.types.Operator):
    """Keep the Morph stack's current result as a new shape key (a blend shape to mix, keyframe and drive like any other)"""
    bl_idname = "morph.capture_shape_key"
    bl_label = "Capture as Shape Key"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        if not editable_mesh_object(cls, context):
            return False
        if not context.object.morph.deformers:
            cls.poll_message_set("The Morph stack is empty: nothing to capture")
            return False
        return True

    def execute(self, context):
        obj = context.object
        try:
            offset = live.stack_offset(obj)
        except kinds.DeformerError as exc:
            self.report({'ERROR'}, f"Nothing captured: {exc}")
            return {'CANCELLED'}
        reference = obj.data.shape_keys.reference_key
        key_co = live.read_points(reference.points, len(obj.data.vertices)) + offset
        kb = obj.shape_key_add(name=f"{obj.name} Captured", from_mix=False)
        kb.points.foreach_set("co", key_co.astype(np.float32).ravel())
        kb.value = 0.0
        self.report({'INFO'}, f"Captured the stack as shape key '{kb.name}'")
        return {'FINISHED'}


classes = (
    MORPH_OT_morph_objects,
    MORPH_OT_in_between_targets,
    MORPH_OT_capture_shape_key,
)

register, unregister = bpy.utils.register_classes_factory(classes)
