# SPDX-License-Identifier: GPL-3.0-or-later
"""Build demo/morph_demo.blend: every Morph deformer, animated and labelled.

Run it with ``python dev.py demo`` (which builds the extension zip, passes it in
MORPH_ZIP and isolates the Blender user folder). It installs the zip exactly as a user
would, builds one scene laid out on a grid, saves it and renders a Workbench preview
of the middle frame to demo/morph_demo.png.

Open the .blend in Blender with Morph installed and press Play: the sidebar's Morph
tab shows each object's stack; every parameter that moves is keyframed.
"""

import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = "bl_ext.user_default.morph"
FRAMES = (1, 96)


def install_addon():
    if ADDON in bpy.context.preferences.addons:
        return
    zip_path = os.environ.get("MORPH_ZIP")
    if not zip_path or not os.path.isfile(zip_path):
        sys.exit("make_demo.py: set MORPH_ZIP to the built extension zip "
                 "(python dev.py demo does this)")
    bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                             enable_on_install=True)
    if ADDON not in bpy.context.preferences.addons:
        sys.exit("make_demo.py: the Morph extension did not enable")


def label(text, location):
    curve = bpy.data.curves.new(f"Label {text}", 'FONT')
    curve.body = text
    curve.size = 0.35
    curve.align_x = 'CENTER'
    obj = bpy.data.objects.new(f"Label {text}", curve)
    obj.location = location
    obj.rotation_euler = (math.pi / 2, 0.0, 0.0)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def keyframes(obj, d, prop, values):
    """Keyframe ``d.prop`` at evenly spread frames with ``values`` (a ping-pong loop)."""
    start, end = FRAMES
    step = (end - start) / (len(values) - 1)
    for i, value in enumerate(values):
        setattr(d, prop, value)
        obj.keyframe_insert(d.path_from_id(prop), frame=round(start + i * step))


def deformer(kind, **settings):
    bpy.ops.morph.add_deformer(kind=kind)
    obj = bpy.context.object
    d = obj.morph.deformers[obj.morph.active_index]
    for name, value in settings.items():
        setattr(d, name, value)
    return d


def column(x, y=0.0, vertices=32, depth=2.0, cuts=24):
    bpy.ops.mesh.primitive_cylinder_add(vertices=vertices, depth=depth, radius=0.5,
                                        location=(x, y, 1.0))
    obj = bpy.context.object
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='DESELECT')
    bpy.ops.mesh.select_mode(type='EDGE')
    bpy.ops.object.mode_set(mode='OBJECT')
    for e in obj.data.edges:   # select the vertical edges and cut them into rings
        a, b = (obj.data.vertices[i].co for i in e.vertices)
        e.select = abs(a.z - b.z) > 1e-6
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.subdivide(number_cuts=cuts)
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.ops.object.shade_smooth()
    return obj


def warp_sheet(x, k, name):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=24, y_subdivisions=24, size=2.0,
                                    location=(x, 3.5, 0.0))
    obj = bpy.context.object
    obj.name = name
    mesh = obj.data
    centre = min(range(len(mesh.vertices)), key=lambda i: mesh.vertices[i].co.length)
    for v in mesh.vertices:
        v.select = v.index == centre
    for e in mesh.edges:
        e.select = False
    for p in mesh.polygons:
        p.select = False
    bpy.ops.object.mode_set(mode='EDIT')
    d = deformer('WARP', reach=8, shape=k)
    bpy.ops.morph.warp_assign_seeds()
    bpy.ops.object.mode_set(mode='OBJECT')
    keyframes(obj, d, "displacement", [(0, 0, 0), (0, 0, 1.2), (0, 0, 0)])
    label(f"Warp k = {k}", (x, 3.5, -0.9))
    return obj


def build_scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = FRAMES
    scene.render.fps = 24

    # Row 1: global deformations (SPEC 4).
    obj = column(-4.5)
    obj.name = "Taper"
    d = deformer('TAPER', end_scale=1.0)
    keyframes(obj, d, "end_scale", [1.0, 0.0, 1.0])
    label("Taper s(z)", (-4.5, 0, -0.4))

    obj = column(-1.5)
    obj.name = "Twist"
    bpy.ops.transform.resize(value=(1.0, 0.6, 1.0))
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    d = deformer('TWIST', twist_factor=0.0)
    keyframes(obj, d, "twist_factor", [0.0, 1.6, 0.0])
    label("Twist k z", (-1.5, 0, -0.4))

    obj = column(1.5, depth=3.0)
    obj.name = "Bend"
    obj.scale = (0.5, 0.5, 1.0)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    d = deformer('BEND', bend_rate=0.0, bend_center=-1.5)
    keyframes(obj, d, "bend_rate", [0.0, 1.0, 0.0])
    label("Bend (Barr)", (1.5, 0, -0.4))

    obj = column(4.5)
    obj.name = "Matrix Field"
    d = deformer('MATRIX_FIELD', m00="1 + 0.4*sin(3*z + 4*t)", m11="1 + 0.4*sin(3*z + 4*t)")
    label("M(p) p", (4.5, 0, -0.4))

    # FFD (SPEC 5): a bulging lattice tool travelling up a column (animation way a).
    obj = column(7.5, depth=3.0)
    obj.name = "FFD"
    bpy.ops.morph.add_ffd(resolution=(3, 3, 3))
    tool = obj.morph.deformers[0].lattice_object
    rest = [p.co[:] for p in tool.data.points]
    lo = [min(c[i] for c in rest) for i in range(3)]
    hi = [max(c[i] for c in rest) for i in range(3)]
    for p in tool.data.points:   # push the middle layer's ring outwards: a bulge
        x, y, z = ((p.co[i] - lo[i]) / (hi[i] - lo[i]) - 0.5 for i in range(3))
        if abs(z) < 1e-6 and (abs(x) > 1e-6 or abs(y) > 1e-6):
            p.co_deform = tuple(lo[i] + (c * 1.8 + 0.5) * (hi[i] - lo[i])
                                for i, c in enumerate((x, y, z)))
    tool.scale.z *= 0.35
    tool.location.z = -0.6
    tool.keyframe_insert("location", frame=FRAMES[0])
    tool.location.z = 2.6
    tool.keyframe_insert("location", frame=FRAMES[1])
    label("FFD tool moving", (7.5, 0, -0.4))

    # Row 2: seed-vertex warp with elastic, linear and rigid falloff (SPEC 1).
    for x, k in ((-3.0, -2), (0.0, 0), (3.0, 2)):
        warp_sheet(x, k, f"Warp k{k:+d}")

    # 2D grid (SPEC 2): a sheet whose grid's middle column sways.
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=30, y_subdivisions=30, size=2.0,
                                    location=(-3.8, -4.0, 0.0))
    sheet = bpy.context.object
    sheet.name = "2D Grid"
    bpy.ops.morph.add_grid2d(cells=(2, 2), plane='XY')
    grid = sheet.morph.deformers[0].grid_object
    middle = grid.data.points[4]            # the centre point of the 3 x 3 grid
    path = "points[4].co_deform"
    rest = middle.co[:]
    for frame, dx in ((FRAMES[0], 0.0), ((FRAMES[0] + FRAMES[1]) // 2, 0.6), (FRAMES[1], 0.0)):
        middle.co_deform = (rest[0] + dx * 0.5, rest[1] + dx * 0.3, rest[2])
        grid.data.keyframe_insert(path, frame=frame)
    label("2D grid", (-3.8, -4.0, -0.9))

    # Polyline (SPEC 3): a strip following a polyline whose end swings up.
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=60, y_subdivisions=6, size=2.0,
                                    location=(4.5, -4.0, 0.0))
    strip = bpy.context.object
    strip.name = "Polyline"
    strip.scale = (1.5, 0.25, 1.0)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    bpy.ops.morph.add_polyline(source='LINE', points=4)
    curve = strip.morph.deformers[0].curve_object
    end = curve.data.splines[0].points[3]
    x = end.co[0]
    for frame, angle in ((FRAMES[0], 0.0), ((FRAMES[0] + FRAMES[1]) // 2, 1.0), (FRAMES[1], 0.0)):
        end.co = (x * math.cos(angle), x * math.sin(angle), 0.0, 1.0)
        end.keyframe_insert("co", frame=frame)
    label("Polyline", (4.5, -4.0, -0.9))

    # 3D morphing (SPEC 6): a sphere becoming a rounded cube (star-shaped method).
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.9,
                                         location=(-7.5, 0.0, 1.0))
    sphere = bpy.context.object
    sphere.name = "Sphere"
    bpy.ops.mesh.primitive_cube_add(size=1.5, location=(-7.5, 0.0, 1.0))
    cube = bpy.context.object
    cube.name = "Cube"
    bevel = cube.modifiers.new("Bevel", 'BEVEL')
    bevel.segments, bevel.width = 3, 0.2
    for o in bpy.context.view_layer.objects:
        o.select_set(o in (sphere, cube))
    bpy.context.view_layer.objects.active = sphere
    bpy.ops.morph.morph_objects(method='STAR', subdivisions=4, animate=False)
    morphed = bpy.context.object
    for frame, value in ((FRAMES[0], 0.0), ((FRAMES[0] + FRAMES[1]) // 2, 1.0), (FRAMES[1], 0.0)):
        morphed["morph_factor"] = value
        morphed.keyframe_insert('["morph_factor"]', frame=frame)
    bpy.ops.object.shade_smooth()
    for source in (sphere, cube):
        source.hide_viewport = source.hide_render = True
    label("Star-shaped morph", (-7.5, 0, -0.4))

    # A stack of three on one object: twist, then taper, then bend.
    obj = column(0.0, y=-3.5, depth=3.0)
    obj.name = "Stack"
    obj.scale = (0.6, 0.6, 1.0)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    d = deformer('TWIST', twist_factor=0.0)
    keyframes(obj, d, "twist_factor", [0.0, 2.0, 0.0])
    deformer('TAPER', start_scale=1.0, end_scale=0.5)
    d = deformer('BEND', bend_rate=0.0, bend_center=-1.5, bend_direction='X')
    keyframes(obj, d, "bend_rate", [0.0, 0.8, 0.0])
    label("Stack: twist, taper, bend", (0.0, -3.5, -0.4))

    bpy.ops.object.camera_add(location=(0.0, -21.0, 10.5), rotation=(math.radians(62), 0, 0))
    scene.camera = bpy.context.object
    scene.camera.data.lens = 36
    bpy.ops.object.light_add(type='SUN', rotation=(0.6, 0.2, 0.4))
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.display.shading.light = 'STUDIO'
    scene.display.shading.color_type = 'OBJECT'
    scene.render.resolution_x, scene.render.resolution_y = 960, 540
    scene.frame_set(1)
    return scene


def main():
    install_addon()
    scene = build_scene()
    blend = os.path.join(HERE, "morph_demo.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    print(f"Demo scene: {blend}")
    scene.frame_set((FRAMES[0] + FRAMES[1]) // 2)
    scene.render.filepath = os.path.join(HERE, "morph_demo.png")
    bpy.ops.render.render(write_still=True)
    print(f"Preview (frame {scene.frame_current}): {scene.render.filepath}")


if __name__ == "__main__":
    main()
