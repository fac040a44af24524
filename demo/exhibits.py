# SPDX-License-Identifier: GPL-3.0-or-later
"""The demo's exhibits: one per technique of docs/techniques.md, each built through Morph's operators
in its own collection around an origin, with its labels and a camera framing it.

``EXHIBITS`` is the table; an entry whose add-on feature is missing (``needs``) is skipped
with a printed note. ``build(exhibit, origin)`` makes one and returns a :class:`Built`.
Each picture shows what the lecture's figures show: the original beside the deformed
object, the control objects (lattices, grids and polylines drawn as thin tubes), the rays
of star-shaped sampling, the slices of the axial method, halfway morphs between their
sources."""

import importlib
import math

import bpy
import numpy as np
from mathutils import Vector

from . import kit
from .kit import FRAMES, MID

ADDON = "bl_ext.user_default.morph"
#: Morph factor keys 0 -> 1 -> 0 over FRAMES: halfway (0.5) at the first quarter.
HALFWAY = FRAMES[0] + (MID - FRAMES[0]) // 2


class Exhibit:
    """One technique: ``build(ctx)`` makes its objects (ctx: :class:`Context`); ``view``
    is (target offset, width, elevation) of its picture; ``still`` the frame pictured;
    ``animated`` whether it moves over FRAMES; ``needs()`` returns why it cannot be built
    with this add-on ("" when it can). An exhibit with ``needs`` (a feature that may not
    have landed) is optional: if it fails to build, it is skipped with a note. ``spec``:
    the section of docs/techniques.md it shows."""

    def __init__(self, key, title, build, view, still=MID, animated=True, needs=None,
                 spec=""):
        self.key = key
        self.title = title
        self.build = build
        self.view = view
        self.still = still
        self.animated = animated
        self.needs = needs or (lambda: "")
        self.optional = needs is not None
        self.spec = spec


class Context:
    """What a build function gets: the origin, the picture's view and label helpers."""

    def __init__(self, origin, view, cameras=None):
        self.origin = Vector(origin)
        self.view = view
        self.cameras = cameras
        self.still_camera = None     # set by an exhibit whose still needs its own camera
        self.still_view = None

    def p(self, x, y=0.0, z=0.0):
        return self.origin + Vector((x, y, z))

    def caption(self, text, x, y=0.0, z=0.0, scale=1.0):
        return kit.label(text, self.p(x, y, z), size=0.052 * self.view.height * scale,
                         elevation=self.view.elevation, colour="caption")


class Built:
    def __init__(self, exhibit, collection, camera, view, still_camera=None):
        self.exhibit = exhibit
        self.collection = collection
        self.camera = camera
        self.view = view
        self.still_camera = still_camera     # the still's camera when not ``camera``

    @property
    def camera_collection(self):
        return self.camera.users_collection[0]


def build(exhibit, origin=(0.0, 0.0, 0.0), cameras=None):
    """Build ``exhibit`` at ``origin`` in a new collection; None (with a printed note) when
    the add-on lacks what it needs."""
    reason = exhibit.needs()
    if reason:
        print(f"Demo: skipping '{exhibit.title}': {reason}")
        return None
    scene = bpy.context.scene
    if bpy.context.object is not None and bpy.context.object.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
    coll = kit.new_collection(exhibit.title)
    offset, width, elevation = exhibit.view
    view = kit.View(Vector(origin) + Vector(offset), width, elevation)
    ctx = Context(origin, view, cameras)
    scene.frame_set(FRAMES[0])
    try:
        exhibit.build(ctx)
    except Exception as exc:            # noqa: BLE001 - an optional exhibit must not stop the demo
        if exhibit.optional:
            print(f"Demo: skipping '{exhibit.title}': it failed to build: {exc}")
            _remove_collection(coll)
            return None
        raise
    if bpy.context.object is not None and bpy.context.object.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
    kit.label(exhibit.title, view.top(), size=0.075 * view.height, elevation=elevation)
    cam = kit.camera(f"Camera {exhibit.title}", view, cameras or coll)
    return Built(exhibit, coll, cam, view, ctx.still_camera)


def _remove_collection(coll):
    if bpy.context.object is not None and bpy.context.object.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
    for obj in list(coll.all_objects):
        bpy.data.objects.remove(obj)
    bpy.data.collections.remove(coll)


# ------------------------------------------------------------------------ availability

def _addon_module(name):
    return importlib.import_module(f"{ADDON}.{name}")


def _has_method(method):
    def needs():
        items = bpy.ops.morph.morph_objects.get_rna_type().properties["method"].enum_items
        return "" if method in items.keys() else f"Morph Objects has no method '{method}' yet"
    return needs


def _has_kind(kind):
    def needs():
        try:
            kinds = _addon_module("operators.kinds").KINDS
        except ImportError as exc:
            return f"the add-on is not installed ({exc})"
        return "" if kind in kinds else f"the add-on has no deformer kind '{kind}' yet"
    return needs


# ------------------------------------------------------------------------ techniques §1: warp

def build_warp(c):
    for x, k, word in ((-3.3, -2, "elastic"), (0.0, 0, "linear"), (3.3, 2, "rigid")):
        obj = kit.sheet(c.p(x), size=2.8, subdivisions=28, name=f"Warp k = {k}")
        mesh = obj.data
        centre = min(range(len(mesh.vertices)), key=lambda i: mesh.vertices[i].co.length)
        kit.activate(obj)
        for v in mesh.vertices:
            v.select = v.index == centre
        for e in mesh.edges:
            e.select = False
        for f in mesh.polygons:
            f.select = False
        bpy.ops.object.mode_set(mode='EDIT')
        d = kit.deformer(obj, 'WARP', reach=10, shape=k)   # in Edit Mode: seeds assigned
        bpy.ops.object.mode_set(mode='OBJECT')
        assert d.seed_group, "the warp got no seeds"
        kit.key_deformer(obj, d, "displacement", [(0, 0, 0), (0, 0, 1.3), (0, 0, 0)])
        kit.wire_overlay(obj, 0.006)
        c.caption(f"k = {k}: {word}", x, -1.9)


# ------------------------------------------------------------------------ techniques §2: grid

def _grid_sheet(c, x, name, colour, line):
    obj = kit.sheet(c.p(x), size=3.0, subdivisions=20, name=name, colour=colour)
    kit.activate(obj)
    assert bpy.ops.morph.add_grid2d(cells=(3, 3), plane='XY') == {'FINISHED'}
    kit.wire_overlay(obj, 0.006, line)
    grid = obj.morph.deformers[0].grid_object
    return obj, grid


def build_grid2d(c):
    _obj, grid = _grid_sheet(c, -2.2, "Sheet (original)", "original", "original_line")
    kit.lattice_standin(grid, radius=0.014)
    c.caption("original grid", -2.2, -2.1)
    _obj, grid = _grid_sheet(c, 2.2, "2D Grid", "deformed", "deformed_line")
    rest = kit.lattice_points(grid)
    moves = {}
    turn = math.radians(35.0)
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    for i in (1, 2):
        for j in (1, 2):
            xy = rest[i, j, 0, :2]
            moves[(i, j, 0)] = (*(rot @ xy - xy), 0.0)
    for i in (1, 2):                     # the top edge bulges up, the bottom edge in
        moves[(i, 3, 0)] = (0.0, 0.12, 0.0)
        moves[(i, 0, 0)] = (0.0, 0.10, 0.0)
    kit.key_lattice(grid, moves)
    kit.lattice_standin(grid, radius=0.014)
    c.caption("grid moved: bilinear per cell", 2.2, -2.1)


# ------------------------------------------------------------------------ techniques §3: polyline

def _strip(c, y, name, colour, line):
    obj = kit.sheet(c.p(0.0, y), size=1.0, subdivisions=48, name=name, colour=colour,
                    scale=(4.4, 0.6, 1.0))
    kit.activate(obj)
    assert bpy.ops.morph.add_polyline(source='LINE', points=5) == {'FINISHED'}
    kit.wire_overlay(obj, 0.005, line)
    curve = obj.morph.deformers[0].curve_object
    curve.data.bevel_depth = 0.03
    curve.data.bevel_resolution = 2
    curve.data.materials.append(kit.material("control"))
    return obj, curve


def build_polyline(c):
    _strip(c, 1.25, "Strip (original)", "original", "original_line")
    c.caption("original polyline", 0.0, 0.55)
    _obj, curve = _strip(c, -0.6, "Polyline", "deformed", "deformed_line")
    points = curve.data.splines[0].points
    rest = [tuple(p.co) for p in points]
    moves = [(0.15, -0.45), (0.0, 0.65), (0.0, -0.2), (0.0, 0.55), (-0.25, -0.35)]
    for frame, amount in kit.spread([0.0, 1.0, 0.0]):
        for p, r, (dx, dy) in zip(points, rest, moves):
            p.co = (r[0] + amount * dx, r[1] + amount * dy, r[2], 1.0)
            p.keyframe_insert("co", frame=frame)
    c.caption("polyline edited: vertices keep d and r = d2/d1", 0.0, -1.75)


# ------------------------------------------------------------------------ techniques §4: global

def _pair(c, make, spacing=1.35):
    """The original (grey) and the deformed copy of the same shape, side by side."""
    make(c.p(-spacing), "original", "Original")
    return make(c.p(spacing), "deformed", "Deformed")


def build_taper(c):
    def make(at, colour, name):
        return kit.column(at, radius=0.6, depth=2.4, name=f"Taper {name}", colour=colour)
    obj = _pair(c, make)
    d = kit.deformer(obj, 'TAPER', start_scale=1.0, end_scale=1.0)
    kit.key_deformer(obj, d, "end_scale", [1.0, 0.0, 1.0])
    c.caption("original object", -1.35, -0.2, -0.35)
    c.caption("tapered: x' = s(z) x, y' = s(z) y", 1.35, -0.2, -0.35)


def build_twist(c):
    def make(at, colour, name):
        return kit.bar(at, size=(0.9, 0.9, 2.4), cuts=32, name=f"Twist {name}", colour=colour)
    obj = _pair(c, make)
    d = kit.deformer(obj, 'TWIST', twist_factor=0.0)
    kit.key_deformer(obj, d, "twist_factor", [0.0, 1.2, 0.0])
    c.caption("original object", -1.35, -0.2, -0.35)
    c.caption("twisted: rotation by k z", 1.35, -0.2, -0.35)


def build_bend(c):
    kit.column(c.p(-2.0), radius=0.3, depth=3.0, cuts=40, name="Bend original",
               colour="original")
    obj = kit.column(c.p(0.2), radius=0.3, depth=3.0, cuts=40, name="Bend deformed")
    d = kit.deformer(obj, 'BEND', bend_rate=0.0, bend_center=-1.5, bend_direction='X')
    kit.key_deformer(obj, d, "bend_rate", [0.0, 0.9, 0.0])
    c.caption("original object", -2.0, -0.2, -0.35)
    c.caption("bent (Barr): curvature k", 1.0, -0.2, -0.35)


def build_matrix_field(c):
    def make(at, colour, name):
        return kit.column(at, radius=0.55, depth=2.4, cuts=32, name=f"Matrix field {name}",
                          colour=colour)
    obj = _pair(c, make)
    wave = "1 + 0.35*sin(3*z + pi*t)"
    kit.deformer(obj, 'MATRIX_FIELD', m00=wave, m11=wave)
    c.caption("original object", -1.35, -0.2, -0.35)
    c.caption("p' = M(p) p, M = diag(w, w, 1)", 1.35, -0.2, -0.35)


def build_stack(c):
    kit.bar(c.p(-2.0), size=(0.7, 0.7, 3.0), cuts=40, name="Stack original",
            colour="original")
    obj = kit.bar(c.p(0.3), size=(0.7, 0.7, 3.0), cuts=40, name="Stack deformed")
    d = kit.deformer(obj, 'TWIST', twist_factor=0.0)
    kit.key_deformer(obj, d, "twist_factor", [0.0, 1.4, 0.0])
    kit.deformer(obj, 'TAPER', start_scale=1.0, end_scale=0.45)
    d = kit.deformer(obj, 'BEND', bend_rate=0.0, bend_center=-1.5, bend_direction='X')
    kit.key_deformer(obj, d, "bend_rate", [0.0, 0.6, 0.0])
    c.caption("original object", -2.0, -0.2, -0.35)
    c.caption("twist, then taper, then bend", 1.0, -0.2, -0.35)


# ------------------------------------------------------------------------ techniques §5: FFD

def _ffd(obj, resolution, **kw):
    kit.activate(obj)
    assert bpy.ops.morph.add_ffd(resolution=resolution, **kw) == {'FINISHED'}
    d = obj.morph.deformers[obj.morph.active_index]
    return d, d.lattice_object


def _bulge_moves(lat, k, factor=0.8):
    """Push layer ``k``'s ring of points outward (a bulge), in lattice space."""
    rest = kit.lattice_points(lat)
    u, v = rest.shape[:2]
    moves = {}
    for i in range(u):
        for j in range(v):
            xy = rest[i, j, k, :2]
            if np.linalg.norm(xy) > 1e-6:
                moves[(i, j, k)] = (*(factor * xy), 0.0)
    return moves


def _bend_moves(lat, angle):
    """Control points of a lattice bent about its Y axis toward +X by ``angle`` over its
    height (each layer turned about a pivot on the +X side, like Barr's bend), as offsets
    in lattice space."""
    rest = kit.lattice_points(lat)
    lo, hi = rest.reshape(-1, 3).min(0), rest.reshape(-1, 3).max(0)
    bpy.context.view_layer.update()
    scale = np.array(lat.matrix_world.decompose()[2])
    q = rest * scale                                  # lattice space, true proportions
    height = (hi[2] - lo[2]) * scale[2]
    radius = height / angle
    pivot = hi[0] * scale[0] + radius
    base = lo[2] * scale[2]
    theta = (q[..., 2] - base) / radius
    r = pivot - q[..., 0]
    bent = q.copy()
    bent[..., 0] = pivot - r * np.cos(theta)
    bent[..., 2] = base + r * np.sin(theta)
    offsets = (bent - q) / scale
    u, v, w = rest.shape[:3]
    return {(i, j, k): tuple(offsets[i, j, k]) for i in range(u) for j in range(v)
            for k in range(w)}


def _ffd_column(c, x, name, colour, depth=2.6):
    return kit.column(c.p(x), radius=0.45, depth=depth, cuts=36, name=name, colour=colour)


def build_ffd_sequence(c):
    _ffd_column(c, -3.3, "FFD original", "original")
    # Captions below the lattices' lowest line (no cage line across a label).
    c.caption("original", -3.3, -0.2, -0.75)
    # Bulging.
    obj = _ffd_column(c, -1.4, "FFD bulge", "deformed")
    _d, bulge = _ffd(obj, (3, 3, 3))
    kit.key_lattice(bulge, _bulge_moves(bulge, 1), amounts=(0, 1, 1, 1, 0))
    kit.lattice_standin(bulge)
    c.caption("1: bulging", -1.4, -0.2, -0.75)
    # Bulging, then bending: a second FFD on the first one's result.
    obj = _ffd_column(c, 0.5, "FFD bulge then bend", "deformed")
    _d, bulge = _ffd(obj, (3, 3, 3))
    kit.key_lattice(bulge, _bulge_moves(bulge, 1), amounts=(0, 1, 1, 1, 0))
    _d, bend = _ffd(obj, (2, 2, 4))
    bend.scale.x *= 1.6            # wide enough for the bulge
    bend.scale.y *= 1.6
    kit.key_lattice(bend, _bend_moves(bend, math.radians(75.0)), amounts=(0, 0, 1, 0, 0))
    kit.lattice_standin(bulge, radius=0.009)
    kit.lattice_standin(bend, "control_2")
    c.caption("2: then bending", 0.7, -0.2, -0.75)


def build_ffd_hierarchy(c):
    _ffd_column(c, -2.8, "Hierarchy original", "original", depth=2.8)
    c.caption("original", -2.8, -0.2, -0.75)
    for x, name, coarse_too in ((-0.6, "Hierarchy fine", False),
                                (1.7, "Hierarchy fine in coarse", True)):
        obj = _ffd_column(c, x, name, "deformed", depth=2.8)
        d_fine, fine = _ffd(obj, (3, 3, 3))
        fine.scale.z *= 0.35                           # a fine lattice around the middle
        fine.scale.x *= 1.3
        fine.scale.y *= 1.3
        kit.move_lattice(fine, {(2, 1, 1): (0.6, 0.0, 0.0), (2, 0, 1): (0.2, 0.0, 0.0),
                                (2, 2, 1): (0.2, 0.0, 0.0)})
        if not coarse_too:
            kit.lattice_standin(fine, "control_2")
            c.caption("fine lattice: a bump", x, -0.2, -0.75)
            continue
        _d, coarse = _ffd(obj, (2, 2, 2), margin=0.3)
        d_fine.ffd_parent = coarse                     # the fine FFD lives in the coarse one
        moves = {(i, j, 1): (0.55, 0.0, 0.0) for i in range(2) for j in range(2)}
        moves.update({(i, j, 0): (-0.1, 0.0, 0.0) for i in range(2) for j in range(2)})
        kit.key_lattice(coarse, moves, amounts=(0, 1, 0, -1, 0))
        kit.lattice_standin(coarse)
        kit.lattice_standin(fine, "control_2", carried_by=(coarse,))
        c.caption("coarse moves it along", x + 0.3, -0.2, -0.75)


def build_ffd_tool(c):
    obj = kit.column(c.p(-1.0), radius=0.4, depth=3.0, cuts=48, name="Tool column")
    _d, tool = _ffd(obj, (3, 3, 3))
    tool.scale.z *= 0.3
    tool.scale.x *= 1.1
    tool.scale.y *= 1.1
    final = tool.copy()                                # the final lattice: a deformed copy
    final.data = tool.data.copy()
    final.name = final.data.name = "Final lattice"
    kit.link(final)
    final.location.x += 2.3
    final.location.z = c.p(0, 0, 1.5).z
    kit.move_lattice(final, _bulge_moves(final, 1, factor=0.9))
    obj.morph.deformers[0].ffd_final = final
    base = c.p(0, 0, 0).z
    kit.key_attribute(tool, "location", [(tool.location.x, tool.location.y, base + z)
                                         for z in (0.25, 2.75, 0.25)])
    kit.lattice_standin(tool)
    kit.lattice_standin(final, "control_2")
    c.caption("the initial lattice travels", -1.0, -0.2, -0.35)
    c.caption("final lattice (the tool)", 1.3, -0.2, 0.85)


def build_ffd_through(c):
    bpy.ops.mesh.primitive_cylinder_add(vertices=32, radius=0.32, depth=3.2,
                                        location=c.p(0, 0, 1.2),
                                        rotation=(0.0, math.pi / 2, 0.0))
    obj = bpy.context.object
    obj.name = "Through the tool"
    bpy.ops.object.transform_apply(location=False, rotation=True, scale=False)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='DESELECT')
    bpy.ops.object.mode_set(mode='OBJECT')
    for e in obj.data.edges:                # rings along the bar's length (x)
        a, b = (obj.data.vertices[i].co for i in e.vertices)
        e.select = abs(a.x - b.x) > 1e-6
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.subdivide(number_cuts=48)
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.ops.object.shade_smooth()
    kit.paint(obj, "deformed")
    _d, tool = _ffd(obj, (3, 3, 3), margin=0.5)
    tool.scale.x *= 0.22                               # a short tool, fixed in the world
    moves = {}
    rest = kit.lattice_points(tool)
    for j in range(3):
        for k in range(3):
            yz = rest[1, j, k, 1:]
            moves[(1, j, k)] = (0.0, *(-0.6 * yz + np.array([0.0, 0.15]) * (k != 1)))
    kit.move_lattice(tool, moves)
    base = obj.location.copy()
    kit.key_attribute(obj, "location", [base + Vector((x, 0.0, 0.0)) for x in (-1.6, 1.6, -1.6)])
    kit.lattice_standin(tool)
    c.caption("the object moves; the deformed lattice stays", 0.0, -0.2, 0.15)


def build_ffd_jiggle(c):
    obj = kit.column(c.p(0), radius=0.5, depth=2.0, cuts=24, name="Jelly")
    _d, lat = _ffd(obj, (3, 3, 4))
    # Keyframed targets that jump: the top leans right at once, holds, comes back at once,
    # then leans left. The simulated points chase them as damped springs: they overshoot
    # and wobble.
    lean = {(i, j, k): (0.5 * (k / 3) ** 2, 0.0, -0.05 * (k / 3) ** 2)
            for i in range(3) for j in range(3) for k in range(4)}
    amounts = [(1, 0.0), (12, 1.0), (40, 0.0), (64, -1.0), (86, 0.0)]
    rest = kit.lattice_points(lat)
    for frame, amount in amounts:
        for (i, j, k), offset in lean.items():
            index = kit.lattice_index(lat, i, j, k)
            lat.data.points[index].co_deform = tuple(rest[i, j, k] + amount * np.asarray(offset))
            lat.data.keyframe_insert(f"points[{index}].co_deform", frame=frame)
    for fcurve in fcurves(lat.data):
        for point in fcurve.keyframe_points:
            point.interpolation = 'CONSTANT'
    kit.activate(obj)
    result = bpy.ops.morph.ffd_simulate(stiffness=60.0, damping=1.5)
    assert result == {'FINISHED'}, result
    shown = kit.lattice_standin(lat)
    c.caption("keyed points jump; simulated springs wobble after them", 0.0, -0.2, -0.35)
    _jiggle_strip(c, obj, shown, jump=amounts[1][0], settle=amounts[2][0])


#: Where the still's strip of frames stands, behind the animated exhibit (out of its
#: camera's clipping range) and how far apart its snapshots are.
STRIP_BEHIND = 8.0
STRIP_SPACING = 2.2
STRIP_SHIFT = -0.25          # the snapshots lean right: the row a little to the left


def _jiggle_strip(c, obj, standin, jump, settle, count=5):
    """A still cannot show a wobble: the still picture is a strip of frames instead,
    snapshots of the evaluated object and its control net (plain meshes, made from what
    the simulation gives at those frames): the frame before the keyed jump, then the
    turning points of the top's sway (overshoot, swing back, ...), each labelled with its
    frame. It has a camera of its own (``c.still_camera``)."""
    top = kit.vertices(obj)[:, 2].argmax()
    # Frames are played in a scene holding only this exhibit: a frame change in the main
    # scene would evaluate every exhibit built so far.
    own = bpy.data.scenes.new("Jiggle frames (temporary)")
    own.collection.children.link(obj.users_collection[0])
    strip = bpy.data.collections.new("Jiggle frames")
    obj.users_collection[0].children.link(strip)
    try:
        with bpy.context.temp_override(scene=own, view_layer=own.view_layers[0]):
            bpy.context.evaluated_depsgraph_get()        # the active depsgraph: Morph's

            def evaluated(frame):
                own.frame_set(frame)
                return bpy.context.evaluated_depsgraph_get()

            def sway(frame):
                co = np.empty(len(obj.data.vertices) * 3, np.float32)
                obj.evaluated_get(evaluated(frame)).data.vertices.foreach_get("co", co)
                return float(co.reshape(-1, 3)[top, 0])

            last = settle
            xs = {f: sway(f) for f in range(jump, last)}
            turns = [f for f in range(jump + 1, last - 1)
                     if (xs[f] - xs[f - 1]) * (xs[f + 1] - xs[f]) < 0.0]
            frames = [jump - 1] + turns[:count - 1]
            width = STRIP_SPACING * len(frames)
            for n, frame in enumerate(frames):
                dg = evaluated(frame)
                x = (n - (len(frames) - 1) / 2.0) * STRIP_SPACING + STRIP_SHIFT
                for source in (obj, standin):
                    mesh = bpy.data.meshes.new_from_object(source.evaluated_get(dg))
                    snap = bpy.data.objects.new(f"{source.name} at frame {frame}", mesh)
                    snap.matrix_world = source.evaluated_get(dg).matrix_world
                    snap.location += Vector((x, STRIP_BEHIND, 0.0))
                    strip.objects.link(snap)
            own.frame_set(FRAMES[0])
    finally:
        bpy.data.scenes.remove(own)
    for n, frame in enumerate(frames):
        x = (n - (len(frames) - 1) / 2.0) * STRIP_SPACING + STRIP_SHIFT
        c.caption(f"frame {frame}", x, STRIP_BEHIND - 0.2, -0.35)
    c.caption(f"the keyed points jump at frame {jump}; the springs overshoot, swing back",
              0.0, STRIP_BEHIND - 0.2, -0.85)
    view = kit.View(c.origin + Vector((0.0, STRIP_BEHIND, (c.view.target - c.origin).z - 0.3)),
                    width + 0.8, c.view.elevation, depth=3.0)
    kit.label("A simulated, jiggling lattice: frames", view.top(), size=0.075 * view.height,
              elevation=c.view.elevation)
    c.still_camera = kit.camera("Camera jiggle frames", view, c.cameras or strip)
    c.still_view = view


def fcurves(id_data):
    """The F-curves of an ID's action (Blender 4.4+ keeps them in slotted channelbags)."""
    action = id_data.animation_data.action
    if not hasattr(action, "layers") or not action.layers:
        return list(action.fcurves)
    curves = []
    for layer in action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                curves.extend(bag.fcurves)
    return curves


# ------------------------------------------------------------------------ techniques §6: morphing

def _morph(first, second, method, **options):
    kit.activate(first, second)
    result = bpy.ops.morph.morph_objects(method=method, animate=False, **options)
    assert result == {'FINISHED'}, result
    morphed = bpy.context.object
    kit.key_custom(morphed, "morph_factor", [0.0, 1.0, 0.0])
    bpy.ops.object.shade_smooth()
    kit.paint(morphed, "morph")
    return morphed


def _key_points(obj, index):
    kb = obj.data.shape_keys.key_blocks[index]
    co = np.empty(len(kb.points) * 3, dtype=np.float32)
    kb.points.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def _side_by_side(c, a, b, spacing=2.6):
    """Sources built where the morph is, moved aside once it is made."""
    a.location.x -= spacing
    b.location.x += spacing


def build_same(c):
    a = kit.uv_sphere(c.p(0, 0, 1.0), radius=0.9, name="Sphere (same topology)")
    kit.activate(a)                      # triangles: one fixed split of every quad
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.mesh.quads_convert_to_tris(quad_method='FIXED', ngon_method='BEAUTY')
    bpy.ops.object.mode_set(mode='OBJECT')
    b = a.copy()                         # object 2: a copy of it with its vertices moved
    b.data = a.data.copy()
    b.name = "Pumpkin"
    kit.link(b)
    kit.paint(b, "source_b")
    co = kit.vertices(b)
    angle = np.arctan2(co[:, 1], co[:, 0])
    radial = 1.0 + 0.16 * np.cos(8 * angle) * (1 - (co[:, 2] / 0.9) ** 2)
    co[:, :2] *= radial[:, None] * 1.15
    co[:, 2] *= 0.75
    kit.set_vertices(b, co)
    _morph(a, b, 'SAME')
    _side_by_side(c, a, b)
    c.caption("object 1", -2.6, -0.2, -0.3)
    c.caption("halfway", 0.0, -0.2, -0.3)
    c.caption("object 2: same mesh", 2.6, -0.2, -0.3)


def _ray_centre(points, dirs):
    """The point all rays p = c + r d pass through (least squares)."""
    proj = np.eye(3)[None] - dirs[:, :, None] * dirs[:, None, :]
    return np.linalg.solve(proj.sum(0), np.einsum("nij,nj->i", proj, points))


def build_star(c):
    a = kit.uv_sphere(c.p(0, 0, 1.0), radius=0.9, name="Sphere (star)")
    bpy.ops.mesh.primitive_cube_add(size=1.5, location=c.p(0, 0, 1.0))
    b = bpy.context.object
    b.name = "Rounded cube"
    bevel = b.modifiers.new("Bevel", 'BEVEL')
    bevel.segments, bevel.width = 3, 0.2
    kit.paint(b, "source_b")
    morphed = _morph(a, b, 'STAR', subdivisions=4)
    dirs, _tris = _addon_module("morph_addon.morphing").sphere_directions(2)
    for obj, index, dx in ((a, 0, -2.6), (b, 1, 2.6)):
        samples = _key_points(morphed, index)
        centre = _ray_centre(samples[:len(dirs)], dirs)
        ends = samples[:len(dirs)]
        verts, faces = kit.tubes([np.array([centre, p]) for p in ends], 0.008, sides=4)
        dot_v, dot_f = kit.dots(ends, 0.035)
        shift = np.array([dx, 0.0, 0.0])
        kit.mesh_object(f"Rays of {obj.name}", verts + shift, faces, "ray")
        kit.mesh_object(f"Samples of {obj.name}", dot_v + shift, dot_f, "ring")
    _side_by_side(c, a, b)
    for obj in (a, b):
        kit.wire_only(obj, 0.008)
    c.caption("object 1: rays", -2.6, -0.2, -0.2)
    c.caption("halfway", 0.0, -0.2, -0.2)
    c.caption("object 2: rays", 2.6, -0.2, -0.2)


def _lathe(c, name, colour, radius_fn):
    obj = kit.column(c.p(0), radius=1.0, depth=2.6, vertices=48, cuts=30, name=name,
                     colour=colour)
    co = kit.vertices(obj)
    theta = np.arctan2(co[:, 1], co[:, 0])
    co[:, :2] *= radius_fn(theta, co[:, 2])[:, None]
    kit.set_vertices(obj, co)
    return obj


SLICES, RAYS = 24, 48


def build_axial(c):
    a = _lathe(c, "Vase", "source_a",
               lambda th, z: 0.42 + 0.16 * np.sin(2.3 * z + 0.6) + 0.06 * np.cos(4.5 * z))
    b = _lathe(c, "Fluted column", "source_b",
               lambda th, z: 0.5 * (1.0 + 0.22 * np.cos(5 * th + 1.1 * z)))
    morphed = _morph(a, b, 'AXIAL', slices=SLICES, rays=RAYS)
    rings_a, rings_b = (_key_points(morphed, i) for i in (0, 1))
    pick = list(range(1, SLICES, 3))

    def rings(points, shift):
        loops = [points[i * RAYS:(i + 1) * RAYS] + shift for i in pick]
        lo, hi = points[-2], points[-1]
        axis = hi - lo
        loops_v, loops_f = kit.tubes(loops, 0.014, sides=5, closed=True)
        ends = np.array([lo - 0.06 * axis, hi + 0.12 * axis]) + shift
        axis_v, axis_f = kit.tubes([np.linspace(ends[0], ends[1], RAYS)], 0.012, sides=5)
        return (np.concatenate([loops_v, axis_v]),
                np.concatenate([loops_f, axis_f + len(loops_v)]))

    for points, dx, name in ((rings_a, -2.4, "Vase slices"), (rings_b, 2.4, "Column slices")):
        verts, faces = rings(points, np.array([dx, 0.0, 0.0]))
        kit.mesh_object(name, verts, faces, "ring")
    zero = np.zeros(3)
    va, faces = rings(rings_a, zero)
    vb, _ = rings(rings_b, zero)
    middle = kit.shape_keyed("Halfway slices", va, faces, [("Object 2", vb)], "ring")
    kit.follow_factor(middle, "Object 2", morphed)
    _side_by_side(c, a, b, spacing=2.4)
    c.caption("object 1: slices", -2.4, -0.2, -0.5)
    c.caption("halfway", 0.0, -0.2, -0.5)
    c.caption("object 2: slices", 2.4, -0.2, -0.5)


def build_sphere_map(c):
    # An arch (a column bent by Morph, then applied): neither star-shaped nor sliceable
    # into star-shaped slices along one axis.
    u = kit.column(c.p(0, 0, 0.3), radius=0.3, depth=2.6, cuts=40, name="Arch",
                   colour="source_a")
    kit.deformer(u, 'BEND', bend_rate=math.pi / 2.6, bend_center=-1.3, bend_direction='X')
    kit.activate(u)
    assert bpy.ops.morph.apply_stack() == {'FINISHED'}
    co = kit.vertices(u)
    lo, hi = co.min(0), co.max(0)
    u.location += Vector(c.p(0, 0, 1.0)) - (u.matrix_world @ Vector((lo + hi) / 2))
    b = kit.uv_sphere(c.p(0, 0, 1.0), radius=0.85, name="Sphere (sphere map)",
                      colour="source_b")
    # Feature pairs (vertex groups "Feature ..." on both): the arch's feet meet the
    # sphere's left and right sides.
    middle = (lo[0] + hi[0]) / 2
    feet = [int(np.argmin(np.where(side, co[:, 2], np.inf)))
            for side in (co[:, 0] < middle, co[:, 0] >= middle)]
    ball = kit.vertices(b)
    sides = [int(np.argmin(ball[:, 0])), int(np.argmax(ball[:, 0]))]
    for name, i, j in zip(("Feature left", "Feature right"), feet, sides):
        u.vertex_groups.new(name=name).add([i], 1.0, 'REPLACE')
        b.vertex_groups.new(name=name).add([j], 1.0, 'REPLACE')
    _morph(u, b, 'SPHERE')
    _side_by_side(c, u, b, spacing=2.9)
    c.caption("object 1: not star-shaped", -2.9, -0.2, -0.3)
    c.caption("halfway", 0.0, -0.2, -0.3)
    c.caption("object 2", 2.9, -0.2, -0.3)


def _arch(c, name, colour):
    """A column bent by Morph into an arch, then applied: not star-shaped."""
    u = kit.column(c.p(0, 0, 0.3), radius=0.3, depth=2.6, cuts=40, name=name, colour=colour)
    kit.deformer(u, 'BEND', bend_rate=math.pi / 2.6, bend_center=-1.3, bend_direction='X')
    kit.activate(u)
    assert bpy.ops.morph.apply_stack() == {'FINISHED'}
    co = kit.vertices(u)
    lo, hi = co.min(0), co.max(0)
    u.location += Vector(c.p(0, 0, 1.0)) - (u.matrix_world @ Vector((lo + hi) / 2))
    return u


def _needs_sphere_sequence():
    """Sphere mapping of three or more objects (a sequence) came later than pairs: the
    exhibit is optional, skipped with a note when Morph Objects refuses it."""
    return _has_method('SPHERE')()


def build_sphere_sequence(c):
    # Three objects none of the other methods takes together: an arch (not star-shaped),
    # a sphere and a twisted bar, morphed through the Morph Objects operator in one go
    # (the active object first, the others in name order), mapping each to a sphere.
    first = _arch(c, "Sequence 1 arch", "source_a")
    second = kit.uv_sphere(c.p(0, 0, 1.0), radius=0.85, name="Sequence 2 sphere",
                           colour="source_b")
    third = kit.bar(c.p(0, 0, 0.0), size=(0.7, 0.7, 2.0), cuts=30, name="Sequence 3 bar",
                    colour="original")
    kit.deformer(third, 'TWIST', twist_factor=1.4)
    kit.activate(third)
    assert bpy.ops.morph.apply_stack() == {'FINISHED'}
    kit.activate(first, second, third)
    result = bpy.ops.morph.morph_objects(method='SPHERE', animate=False)
    assert result == {'FINISHED'}, result
    morphed = bpy.context.object
    # Factor 0 is object 1, 1 object 2, 2 object 3: there and back over the loop.
    kit.key_custom(morphed, "morph_factor", [0.0, 1.0, 2.0, 1.0, 0.0])
    bpy.ops.object.shade_smooth()
    kit.paint(morphed, "morph")
    for obj, x in ((first, -3.9), (second, -1.45), (third, 0.9)):
        obj.location.x += x
    morphed.location.x += 3.5
    c.caption("object 1", -3.9, -0.2, -0.3)
    c.caption("object 2", -1.45, -0.2, -0.3)
    c.caption("object 3", 0.9, -0.2, -0.3)
    c.caption("the morph: 1 to 2 to 3", 3.5, -0.2, -0.3)


BLEND_TARGETS = (
    ("Twist", 'TWIST', {"twist_factor": 1.6}),
    ("Taper", 'TAPER', {"start_scale": 1.0, "end_scale": 0.15}),
    ("Bend", 'BEND', {"bend_rate": 0.9, "bend_center": -1.0, "bend_direction": 'X'}),
    ("Bulge", 'MATRIX_FIELD', {"m00": "1 + 0.6*cos(1.6*z)", "m11": "1 + 0.6*cos(1.6*z)"}),
)


def build_blend_space(c):
    obj = kit.bar(c.p(-2.2, 0, 0.3), size=(0.8, 0.8, 2.0), cuts=30, name="Blend space")
    # Four blend shapes made by Morph itself: a deformer, Capture as Shape Key, remove it.
    kit.activate(obj)
    for name, kind, settings in BLEND_TARGETS:
        kit.deformer(obj, kind, **settings)
        assert bpy.ops.morph.capture_shape_key() == {'FINISHED'}
        obj.data.shape_keys.key_blocks[-1].name = name
        assert bpy.ops.morph.remove_deformer() == {'FINISHED'}
    assert bpy.ops.morph.add_blend_space(dimensions='2D', include_base=True) == {'FINISHED'}
    d = obj.morph.deformers[obj.morph.active_index]
    # The blend space drawn beside it: each target's shape at its point, and the position as
    # a red dot, the Control Empty (move it to mix; its parent's space is the blend space).
    tilt = math.radians(90.0 - c.view.elevation)
    space = bpy.data.objects.new("Blend space (diagram)", None)
    space.empty_display_type = 'CIRCLE'
    space.location = c.p(1.5, 0, 1.3)
    space.rotation_euler = (tilt, 0.0, 0.0)
    space.scale = (1.3, 1.3, 1.3)
    kit.link(space)
    rest = kit.vertices(obj)
    faces = [tuple(p.vertices) for p in obj.data.polygons]
    keys = obj.data.shape_keys.key_blocks
    centre = (rest.min(0) + rest.max(0)) / 2.0
    world = np.array(space.matrix_basis)       # (matrix_world waits for an update)
    for target in d.blend_targets:
        kb = keys[target.key] if target.key else keys[0]
        co = np.empty(len(kb.points) * 3, dtype=np.float32)
        kb.points.foreach_get("co", co)
        shape = (co.reshape(-1, 3) - centre) * 0.3
        at = world[:3, :3] @ np.array([*target.point, 0.0]) + world[:3, 3]
        kit.mesh_object(f"Blend target {target.key or 'Base'}", shape + at, faces, "original")
        # Labels at caption size, beside the shapes above and below the circle (clear of
        # its line), under the others.
        x, y = target.point[0], target.point[1]
        if abs(y) > abs(x) + 1e-6:
            where, align = at + np.array([0.32, 0.0, 0.0]), 'LEFT'
        else:
            where, align = at + np.array([0.0, 0.0, -0.5]), 'CENTER'
        kit.label(target.key or "Base", where, size=0.3, elevation=c.view.elevation,
                  colour="caption", align=align)
    control = bpy.data.objects.new("Blend position", None)
    control.empty_display_type = 'SPHERE'
    control.empty_display_size = 0.1
    control.parent = space
    kit.link(control)
    dot_v, dot_f = kit.dots([(0.0, 0.0, 0.0)], 0.09)
    dot = kit.mesh_object("Blend position (shown)", dot_v, dot_f, "ray")
    dot.parent = control
    d.blend_control = control
    path = [(0.6 * math.cos(a), 0.6 * math.sin(a), 0.0)
            for a in np.linspace(0.0, 2.0 * math.pi, 9)]
    kit.key_attribute(control, "location", path)
    circle = 0.6 * np.array([[math.cos(a), math.sin(a), 0.0]
                             for a in np.linspace(0.0, 2.0 * math.pi, 64, endpoint=False)])
    ring_v, ring_f = kit.tubes([circle @ world[:3, :3].T + world[:3, 3]], 0.012, closed=True)
    kit.mesh_object("Blend position path", ring_v, ring_f, "caption")
    c.caption("the mix at the red dot", -2.2, -0.2, 0.0)


# ------------------------------------------------------------------------ the table

EXHIBITS = [
    Exhibit("warp", "Warp: S(i) D for k < 0, 0, > 0", build_warp, ((0, 0, 0.5), 10.8, 32),
            spec="1"),
    Exhibit("grid2d", "2D grid deformation", build_grid2d, ((0, 0, 0), 9.6, 62), spec="2"),
    Exhibit("polyline", "Polyline deformation", build_polyline, ((0, 0.2, 0), 6.6, 58),
            spec="3"),
    Exhibit("taper", "Taper", build_taper, ((0, 0, 1.3), 6.4, 12), spec="4"),
    Exhibit("twist", "Twist", build_twist, ((0, 0, 1.3), 6.4, 12), spec="4"),
    Exhibit("bend", "Bend", build_bend, ((0, 0, 1.5), 7.2, 12), spec="4"),
    Exhibit("matrix_field", "Matrix field M(p) p", build_matrix_field, ((0, 0, 1.3), 6.4, 12),
            spec="4"),
    Exhibit("stack", "A stack: twist, taper, bend", build_stack, ((0, 0, 1.6), 7.4, 12),
            spec="4"),
    Exhibit("ffd_sequence", "FFD: bulging, then bending", build_ffd_sequence,
            ((0, 0, 1.5), 9.6, 14), spec="5"),     # wide: the bent cage stays below the title
    Exhibit("ffd_hierarchy", "Hierarchical FFD: coarse + fine", build_ffd_hierarchy,
            ((0, 0, 1.35), 8.4, 14), still=25, spec="5"),
    Exhibit("ffd_tool", "An FFD tool travelling over the object", build_ffd_tool,
            ((0.1, 0, 1.6), 7.4, 12), still=33, spec="5"),
    Exhibit("ffd_through", "An object moving through an FFD tool", build_ffd_through,
            ((0, 0, 1.2), 6.4, 14), still=33, spec="5"),
    Exhibit("ffd_jiggle", "A simulated, jiggling lattice", build_ffd_jiggle,
            ((0, 0, 1.2), 5.6, 12), still=20, spec="5"),
    Exhibit("same", "Morph: same topology", build_same, ((0, 0, 1.0), 8.0, 14),
            still=HALFWAY, spec="6"),
    Exhibit("star", "Morph: star-shaped, sampled by rays", build_star, ((0, 0, 1.0), 8.0, 14),
            still=HALFWAY, spec="6"),
    Exhibit("axial", "Morph: axial slices", build_axial, ((0, 0, 1.3), 7.6, 14),
            still=HALFWAY, spec="6"),
    Exhibit("sphere", "Morph: mapping to a sphere", build_sphere_map, ((0, 0, 1.0), 8.8, 14),
            still=HALFWAY, needs=_has_method('SPHERE'), spec="6"),
    Exhibit("blend_space", "Blend space: shape keys mixed at a 2D position",
            build_blend_space, ((0, 0, 1.3), 8.0, 12), still=13,
            needs=_has_kind('BLEND_SPACE'), spec="0"),
]

# A later exhibit: numbered after the others (the pictures' names stay stable).
EXHIBITS.append(
    Exhibit("sphere_sequence", "Morph: a sequence of three by sphere mapping",
            build_sphere_sequence, ((0, 0, 1.0), 10.4, 14), still=37,
            needs=_needs_sphere_sequence, spec="6"))

BY_KEY = {e.key: e for e in EXHIBITS}
