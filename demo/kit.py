# SPDX-License-Identifier: GPL-3.0-or-later
"""Building blocks of the demo scene: collections, colours, labels, cameras, simple
meshes, keyframes, and visible stand-ins for what Workbench does not draw (lattices,
rays, slice rings).

Everything Morph does here goes through the add-on's operators and properties, as a user
would; this module only makes the props around them (primitives, materials, text)."""

import math

import bpy
import numpy as np
from mathutils import Matrix, Vector

FRAMES = (1, 97)      # frame 97 repeats frame 1: a loop plays frames 1..96
MID = (FRAMES[0] + FRAMES[1]) // 2

#: Workbench colours (linear RGB), used through materials (color type MATERIAL).
COLOURS = {
    "original": (0.55, 0.57, 0.61),
    "deformed": (0.90, 0.36, 0.08),
    "deformed_line": (0.35, 0.10, 0.02),
    "original_line": (0.12, 0.13, 0.15),
    "source_a": (0.10, 0.32, 0.80),
    "source_b": (0.10, 0.55, 0.18),
    "morph": (0.75, 0.20, 0.55),
    "control": (0.02, 0.05, 0.25),
    "control_2": (0.70, 0.02, 0.02),
    "ray": (0.80, 0.03, 0.03),
    "ring": (0.02, 0.02, 0.02),
    "text": (0.02, 0.02, 0.02),
    "caption": (0.08, 0.08, 0.10),
}
BACKGROUND = (0.80, 0.82, 0.86)


# ---------------------------------------------------------------------------- scene

def empty_scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = FRAMES[0], FRAMES[1] - 1   # a seamless loop
    scene.render.fps = 24
    scene.frame_set(FRAMES[0])
    return scene


def new_collection(name, parent=None):
    """A new collection under ``parent`` (the scene's), made the active one so that
    operators link what they add into it."""
    coll = bpy.data.collections.new(name)
    (parent or bpy.context.scene.collection).children.link(coll)
    layer = _layer_collection(bpy.context.view_layer.layer_collection, coll)
    bpy.context.view_layer.active_layer_collection = layer
    return coll


def _layer_collection(layer, coll):
    if layer.collection == coll:
        return layer
    for child in layer.children:
        found = _layer_collection(child, coll)
        if found is not None:
            return found
    return None


def active_collection():
    return bpy.context.view_layer.active_layer_collection.collection


def link(obj, coll=None):
    (coll or active_collection()).objects.link(obj)
    return obj


def activate(*objects):
    """Select ``objects`` (the first one active), deselect everything else."""
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]


# ---------------------------------------------------------------------------- colours

def material(key):
    """The demo's material for colour ``key`` (one per colour, reused)."""
    name = f"Demo {key}"
    mat = bpy.data.materials.get(name)
    if mat is None:
        mat = bpy.data.materials.new(name)
        mat.diffuse_color = (*COLOURS[key], 1.0)
        mat.roughness = 0.6
    return mat


def paint(obj, *keys):
    """Give ``obj`` one material slot per colour key (slot 0 first)."""
    data = obj.data
    data.materials.clear()
    for key in keys:
        data.materials.append(material(key))
    return obj


def wire_overlay(obj, thickness=0.008, line="deformed_line"):
    """Draw the mesh's edges on its surface (a Wireframe modifier into the second
    material slot): shows how the vertices moved. Added after Morph's shape key, so it
    follows the deformation."""
    if len(obj.data.materials) < 2:
        obj.data.materials.append(material(line))
    mod = obj.modifiers.new("Edges", 'WIREFRAME')
    mod.thickness = thickness
    mod.use_replace = False
    mod.use_even_offset = True
    mod.material_offset = 1
    return mod


def wire_only(obj, thickness=0.006):
    """Show the object as its edges only (so rays inside it stay visible)."""
    mod = obj.modifiers.new("Edges only", 'WIREFRAME')
    mod.thickness = thickness
    mod.use_replace = True
    mod.use_even_offset = True
    return mod


# ---------------------------------------------------------------------------- labels

def facing(elevation):
    """Rotation of a text object that faces a camera looking down by ``elevation`` degrees."""
    return (math.radians(90.0 - elevation), 0.0, 0.0)


def label(text, location, size=0.3, elevation=20.0, colour="text", align='CENTER'):
    curve = bpy.data.curves.new(f"Label {text}", 'FONT')
    curve.body = text
    curve.size = size
    curve.align_x = align
    curve.align_y = 'CENTER'
    curve.materials.append(material(colour))
    obj = bpy.data.objects.new(f"Label {text}", curve)
    obj.location = location
    obj.rotation_euler = facing(elevation)
    return link(obj)


# ---------------------------------------------------------------------------- cameras

class View:
    """Where an exhibit's picture looks: the point aimed at, the width seen there (scene
    units), the camera's elevation in degrees, and how far in front of and behind the
    target the camera sees (its clipping range)."""

    def __init__(self, target, width, elevation=20.0, aspect=1.6, lens=50.0, depth=6.0):
        self.target = Vector(target)
        self.depth = float(depth)
        self.width = float(width)
        self.elevation = float(elevation)
        self.aspect = float(aspect)
        self.lens = float(lens)

    @property
    def height(self):
        return self.width / self.aspect

    @property
    def up(self):
        e = math.radians(self.elevation)
        return Vector((0.0, math.sin(e), math.cos(e)))

    def distance(self):
        return (self.width / 2.0) / (18.0 / self.lens)      # 36 mm sensor, fit horizontally

    def location(self):
        e = math.radians(self.elevation)
        return self.target + Vector((0.0, -math.cos(e), math.sin(e))) * self.distance()

    def top(self, margin=0.09):
        """A point at the top of the picture (for the title)."""
        return self.target + self.up * (self.height * (0.5 - margin))

    def below(self, point, drop):
        """``point`` moved down the picture by ``drop`` (a caption under an object)."""
        return Vector(point) - self.up * drop


def camera(name, view, coll):
    data = bpy.data.cameras.new(name)
    data.lens = view.lens
    data.sensor_fit = 'HORIZONTAL'
    data.sensor_width = 36.0
    # Only the exhibit's own depth: the neighbours in front and behind stay out of view.
    data.clip_start = max(0.1, view.distance() - view.depth)
    data.clip_end = view.distance() + view.depth
    obj = bpy.data.objects.new(name, data)
    obj.location = view.location()
    obj.rotation_euler = (math.radians(90.0 - view.elevation), 0.0, 0.0)
    coll.objects.link(obj)
    return obj


# ---------------------------------------------------------------------------- meshes

def _cut_vertical_edges(obj, cuts):
    """Cut the object's vertical edges into ``cuts + 1`` pieces (rings all the way up:
    a deformation along z needs vertices along z)."""
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='DESELECT')
    bpy.ops.mesh.select_mode(type='EDGE')
    bpy.ops.object.mode_set(mode='OBJECT')
    for e in obj.data.edges:
        a, b = (obj.data.vertices[i].co for i in e.vertices)
        e.select = abs(a.z - b.z) > 1e-6
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.subdivide(number_cuts=cuts)
    bpy.ops.object.mode_set(mode='OBJECT')


def column(location, radius=0.5, depth=2.0, vertices=32, cuts=24, name="Column",
           colour="deformed"):
    """A cylinder standing on ``location`` (its base there) with rings all along it."""
    x, y, z = location
    bpy.ops.mesh.primitive_cylinder_add(vertices=vertices, depth=depth, radius=radius,
                                        location=(x, y, z + depth / 2.0))
    obj = bpy.context.object
    obj.name = name
    _cut_vertical_edges(obj, cuts)
    bpy.ops.object.shade_smooth()
    return paint(obj, colour)


def bar(location, size=(0.8, 0.8, 2.4), cuts=24, name="Bar", colour="deformed"):
    """A box standing on ``location`` with rings all along it."""
    x, y, z = location
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(x, y, z + size[2] / 2.0))
    obj = bpy.context.object
    obj.name = name
    obj.scale = size
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    _cut_vertical_edges(obj, cuts)
    return paint(obj, colour)


def sheet(location, size=2.0, subdivisions=24, name="Sheet", colour="deformed", scale=None):
    x, y, z = location
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions,
                                    size=size, location=(x, y, z))
    obj = bpy.context.object
    obj.name = name
    if scale is not None:
        obj.scale = scale
        bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    return paint(obj, colour)


def uv_sphere(location, radius=1.0, segments=32, rings=16, name="Sphere", colour="source_a"):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=radius,
                                         location=location)
    obj = bpy.context.object
    obj.name = name
    bpy.ops.object.shade_smooth()
    return paint(obj, colour)


def set_vertices(obj, co):
    obj.data.vertices.foreach_set("co", np.asarray(co, dtype=np.float32).ravel())
    obj.data.update()


def vertices(obj):
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def mesh_object(name, verts, faces, colour, smooth=False):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(np.asarray(verts, dtype=np.float64).tolist(), [],
                     np.asarray(faces, dtype=np.int64).tolist())
    mesh.validate()
    obj = bpy.data.objects.new(name, mesh)
    link(obj)
    paint(obj, colour)
    if smooth:
        mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    return obj


# ---------------------------------------------------------------------------- Morph

def deformer(obj, kind, **settings):
    """Add a deformer to ``obj`` with Morph's Add Deformer operator and set it up."""
    activate(obj)
    assert bpy.ops.morph.add_deformer(kind=kind) == {'FINISHED'}, kind
    d = obj.morph.deformers[obj.morph.active_index]
    for name, value in settings.items():
        setattr(d, name, value)
    return d


def spread(values, frames=FRAMES):
    """(frame, value) pairs: ``values`` at evenly spread frames over ``frames``."""
    start, end = frames
    step = (end - start) / (len(values) - 1)
    return [(round(start + i * step), value) for i, value in enumerate(values)]


def key_deformer(obj, d, prop, values, frames=FRAMES):
    """Keyframe deformer ``d``'s property ``prop`` with ``values`` over ``frames``."""
    for frame, value in spread(values, frames):
        setattr(d, prop, value)
        obj.keyframe_insert(d.path_from_id(prop), frame=frame)


def key_attribute(owner, attr, values, frames=FRAMES):
    """Keyframe ``owner.attr`` (e.g. an object's location) with ``values``."""
    for frame, value in spread(values, frames):
        setattr(owner, attr, value)
        owner.keyframe_insert(attr, frame=frame)


def key_custom(obj, prop, values, frames=FRAMES):
    """Keyframe the custom property ``obj[prop]`` with ``values``."""
    for frame, value in spread(values, frames):
        obj[prop] = value
        obj.keyframe_insert(f'["{prop}"]', frame=frame)


def lattice_points(lat):
    """(u, v, w, 3) rest positions of a lattice's points in its own space."""
    data = lat.data
    u, v, w = data.points_u, data.points_v, data.points_w
    co = np.array([p.co[:] for p in data.points], dtype=np.float64)
    return co.reshape(w, v, u, 3).transpose(2, 1, 0, 3)


def lattice_index(lat, i, j, k):
    data = lat.data
    return i + j * data.points_u + k * data.points_u * data.points_v


def key_lattice(lat, moves, frames=FRAMES, amounts=(0.0, 1.0, 0.0)):
    """Keyframe lattice points: ``moves`` maps (i, j, k) to an offset (lattice space) that
    is scaled by each of ``amounts`` in turn over ``frames``."""
    rest = lattice_points(lat)
    for frame, amount in spread(amounts, frames):
        for (i, j, k), offset in moves.items():
            index = lattice_index(lat, i, j, k)
            lat.data.points[index].co_deform = tuple(rest[i, j, k] + amount * np.asarray(offset))
            lat.data.keyframe_insert(f"points[{index}].co_deform", frame=frame)


def move_lattice(lat, moves, amount=1.0):
    rest = lattice_points(lat)
    for (i, j, k), offset in moves.items():
        lat.data.points[lattice_index(lat, i, j, k)].co_deform = tuple(
            rest[i, j, k] + amount * np.asarray(offset))


# ---------------------------------------------------------------------------- stand-ins

def poly_curve(name, polylines, radius, colour, cyclic=False):
    """A curve object of poly splines with a round bevel (Workbench draws it)."""
    curve = bpy.data.curves.new(name, 'CURVE')
    curve.dimensions = '3D'
    curve.bevel_depth = radius
    curve.bevel_resolution = 2
    curve.use_fill_caps = True
    for line in polylines:
        line = np.asarray(line, dtype=np.float64)
        spline = curve.splines.new('POLY')
        spline.points.add(len(line) - 1)
        spline.points.foreach_set("co", np.column_stack([line, np.ones(len(line))]).ravel())
        spline.use_cyclic_u = cyclic
    curve.materials.append(material(colour))
    obj = bpy.data.objects.new(name, curve)
    return link(obj)


def lattice_lines(lat, scale=(1.0, 1.0, 1.0)):
    """The rows of a lattice's rest grid along each of its axes (its control net), its
    coordinates multiplied by ``scale``."""
    grid = lattice_points(lat) * np.asarray(scale)
    u, v, w = grid.shape[:3]
    lines = [grid[:, j, k] for j in range(v) for k in range(w)]
    lines += [grid[i, :, k] for i in range(u) for k in range(w)]
    if w > 1:
        lines += [grid[i, j, :] for i in range(u) for j in range(v)]
    return lines


def lattice_standin(lat, colour="control", radius=0.012, carried_by=()):
    """A visible copy of a lattice's control net that follows its points (keyframed,
    simulated, shape keys): its rest grid as beveled poly lines deformed by Blender's
    Lattice modifier with linear interpolation, which maps each rest point exactly onto
    its control point. Parented to the lattice without its scale (round tubes of
    ``radius``), so it travels with it. ``carried_by``: further lattices applied after it
    (a coarse parent of degree 1, where linear is exact too)."""
    bpy.context.view_layer.update()
    _loc, _rot, scale = lat.matrix_world.decompose()
    obj = poly_curve(f"{lat.name} (shown)", lattice_lines(lat, scale), radius, colour)
    obj.parent = lat
    obj.matrix_parent_inverse = Matrix.Diagonal((*scale, 1.0)).inverted()
    obj.matrix_basis = Matrix.Identity(4)
    for data in [lat.data] + [c.data for c in carried_by]:
        data.interpolation_type_u = data.interpolation_type_v = 'KEY_LINEAR'
        data.interpolation_type_w = 'KEY_LINEAR'
    for tool in (lat,) + tuple(carried_by):
        mod = obj.modifiers.new(f"Follow {tool.name}", 'LATTICE')
        mod.object = tool
        mod.use_apply_on_spline = True
    return obj


def _frame_vectors(tangents):
    """Two unit normals per tangent (perpendicular to it and to each other)."""
    t = tangents / np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-12)
    helper = np.where(np.abs(t[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    n1 = np.cross(t, helper)
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    return n1, np.cross(t, n1)


def tubes(polylines, radius, sides=6, closed=False):
    """Vertices and faces of thin tubes along polylines (each an (K, 3) array, all with
    the same K so that two sets of polylines give two shape keys of one mesh)."""
    verts, faces, base = [], [], 0
    angles = 2.0 * math.pi * np.arange(sides) / sides
    for line in polylines:
        line = np.asarray(line, dtype=np.float64)
        k = len(line)
        if closed:
            tangent = np.roll(line, -1, axis=0) - np.roll(line, 1, axis=0)
        else:
            tangent = np.gradient(line, axis=0)
        n1, n2 = _frame_vectors(tangent)
        ring = (np.cos(angles)[None, :, None] * n1[:, None] + np.sin(angles)[None, :, None]
                * n2[:, None]) * radius
        verts.append((line[:, None] + ring).reshape(-1, 3))
        segments = k if closed else k - 1
        for s in range(segments):
            a, b = s, (s + 1) % k
            for j in range(sides):
                jn = (j + 1) % sides
                faces.append((base + a * sides + j, base + a * sides + jn,
                              base + b * sides + jn, base + b * sides + j))
        base += k * sides
    return np.concatenate(verts), np.asarray(faces, dtype=np.int64)


def dots(points, radius):
    """Vertices and faces of small octahedra at ``points``."""
    points = np.asarray(points, dtype=np.float64)
    corners = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                       dtype=np.float64) * radius
    tris = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                     [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]], dtype=np.int64)
    verts = (points[:, None] + corners[None]).reshape(-1, 3)
    faces = (tris[None] + 6 * np.arange(len(points))[:, None, None]).reshape(-1, 3)
    return verts, faces


def shape_keyed(name, first, faces, others, colour):
    """A mesh with ``first`` as its vertices and one shape key per entry of ``others``
    ((name, vertices), same count)."""
    obj = mesh_object(name, first, faces, colour)
    obj.shape_key_add(name="Basis", from_mix=False)
    for key_name, co in others:
        kb = obj.shape_key_add(name=key_name, from_mix=False)
        kb.points.foreach_set("co", np.asarray(co, dtype=np.float32).ravel())
    return obj


def follow_factor(obj, key_name, source, prop="morph_factor"):
    """Drive shape key ``key_name`` of ``obj`` by the custom property ``prop`` of
    ``source`` (so the stand-in plays along with a morph, without the add-on)."""
    kb = obj.data.shape_keys.key_blocks[key_name]
    fcurve = kb.driver_add("value")
    driver = fcurve.driver
    driver.type = 'SCRIPTED'
    var = driver.variables.new()
    var.name = "f"
    var.targets[0].id_type = 'OBJECT'
    var.targets[0].id = source
    var.targets[0].data_path = f'["{prop}"]'
    driver.expression = "max(0, min(f, 1))"
    return fcurve
