# SPDX-License-Identifier: GPL-3.0-or-later
"""Build demo/morph_demo.blend and the picture gallery: every Morph technique, animated
and labelled.

Run it with ``python dev.py demo`` (which builds the extension zip, passes it in
MORPH_ZIP, isolates the Blender user folder and prints where the zip is). It installs the
zip as a user would, builds one scene with one exhibit per technique of docs/techniques.md laid out
on a grid (``exhibits.py``; each in its own collection, with its labels and camera), saves
it as ``demo/morph_demo.blend``, then renders with Workbench into ``demo/gallery/`` (not
tracked by git: the checkout stays clean):

* ``<nn>_<exhibit>.png``: one picture per technique (640 x 400),
* ``contact_sheet.png``: all of them on one sheet,
* ``animation.gif`` (and ``animation.mp4`` when Blender has FFmpeg): twelve animated
  exhibits over the frame range (every 4th frame), tiled.

``--update-gallery`` writes them to ``docs/gallery/`` instead (the committed gallery the
README shows). The PNG files keep no metadata, so the same input gives the same bytes.

Open the .blend in Blender with Morph installed and press Play: the sidebar's Morph tab
shows each object's stack; every parameter that moves is keyframed. Each exhibit has a
camera ("Camera <title>") to look through.

Options (after ``--`` with dev.py): ``--only KEY,KEY`` build just those exhibits (their
.blend goes to demo/gallery/ too), ``--no-gallery``, ``--no-animation``, ``--out DIR``,
``--update-gallery``, ``--quick`` (the smallest run: small stills and a two-frame
animation; used by the test that the demo leaves the checkout clean).
"""

import argparse
import math
import os
import re
import sys
import time

import bpy
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from demo import exhibits, gallery, gif, kit  # noqa: E402

ADDON = exhibits.ADDON
COLUMNS = 5
CELL = (13.0, 13.0)          # spacing of the exhibits on the grid (x, y)
ANIMATION_STEP = 4           # every 4th frame: 24 frames at 6 fps
ANIMATION_COLUMNS = 4
#: Exhibits left out of the animation (it stays at 12 tiles, 3 rows of 4, and within the
#: demo's time): the four global deformers are in the stack's tile together, the 2D grid
#: moves like the polyline, the axial morph like the other morphs. Their stills stay.
ANIMATION_LEAVES_OUT = {"taper", "twist", "bend", "matrix_field", "grid2d", "axial",
                        "sphere_sequence"}
QUICK_STILL = (320, 200)     # --quick: the stills' size, and two animation frames
QUICK_TILE = (120, 76)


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


def cell(n):
    row, col = divmod(n, COLUMNS)
    return ((col - (COLUMNS - 1) / 2.0) * CELL[0], row * CELL[1], 0.0)   # first row at the back


def labels_to_meshes():
    """Every text object becomes a plain mesh of the same look: text is turned into
    triangles again by every render (most of a small render's time), a mesh is not."""
    dg = bpy.context.evaluated_depsgraph_get()
    texts = [o for o in bpy.data.objects if o.type == 'FONT']
    meshes = [bpy.data.meshes.new_from_object(o.evaluated_get(dg)) for o in texts]
    for obj, mesh in zip(texts, meshes):
        name = obj.name
        flat = bpy.data.objects.new(name, mesh)
        flat.parent = obj.parent
        flat.matrix_parent_inverse = obj.matrix_parent_inverse
        flat.matrix_basis = obj.matrix_basis
        for coll in obj.users_collection:
            coll.objects.link(flat)
        curve = obj.data
        bpy.data.objects.remove(obj)
        bpy.data.curves.remove(curve)
        flat.name = mesh.name = name


def build_scene(chosen):
    """The scene with the chosen exhibits; returns (scene, built exhibits)."""
    scene = kit.empty_scene()
    gallery.setup_render(scene)
    cameras = kit.new_collection("Cameras")
    built = []
    for entry in chosen:
        t0 = time.monotonic()
        with gallery.quiet(also=r"^Info: "):        # the operators' reports
            made = exhibits.build(entry, cell(len(built)), cameras)
        if made is not None:
            built.append(made)
            print(f"Demo: built '{entry.title}' in {time.monotonic() - t0:.1f} s")
    labels_to_meshes()
    # The overview camera (orthographic): every exhibit at once; the file opens with it.
    rows = -(-len(built) // COLUMNS)
    elevation = math.radians(55.0)
    depth = (rows - 1) * CELL[1]
    data = bpy.data.cameras.new("Camera overview")
    data.type = 'ORTHO'
    data.ortho_scale = max(COLUMNS * CELL[0], (depth * math.sin(elevation) + 6.0) * 16 / 9)
    data.clip_end = 1000.0
    overview = bpy.data.objects.new("Camera overview", data)
    target = Vector((0.0, depth / 2.0, 1.0))
    overview.location = target + 100.0 * Vector((0.0, -math.cos(elevation), math.sin(elevation)))
    overview.rotation_euler = (math.pi / 2 - elevation, 0.0, 0.0)
    cameras.objects.link(overview)
    bpy.ops.object.select_all(action='DESELECT')
    scene.camera = overview
    scene.frame_set(kit.MID)
    return scene, built


def picture_name(built):
    """``<nn>_<key>.png``, numbered by the exhibit's place in the table (stable names)."""
    return f"{exhibits.EXHIBITS.index(built.exhibit) + 1:02d}_{built.exhibit.key}.png"


def render_gallery(scene, built, out, replace=True, size=gallery.STILL_SIZE, tidy=False):
    """The pictures and contact sheet in ``out``; ``replace``: remove pictures of an
    earlier run first (exhibits that were skipped then or now); ``tidy``: strip the PNG
    files' metadata (gallery.tidy_png)."""
    os.makedirs(out, exist_ok=True)
    if replace:
        for name in os.listdir(out):
            if re.fullmatch(r"\d\d_[a-z0-9_]+\.png", name):
                os.remove(os.path.join(out, name))
    paths = []
    for b in built:
        t0 = time.monotonic()
        path = os.path.join(out, picture_name(b))
        gallery.render_exhibit(b, path, size)
        if tidy:
            gallery.tidy_png(path)
        paths.append(path)
        print(f"Gallery: {os.path.basename(path)} ({time.monotonic() - t0:.1f} s)", flush=True)
    if not paths:
        print("Gallery: no exhibit was built: no contact sheet")
        return paths
    sheet = gallery.contact_sheet(paths, os.path.join(out, "contact_sheet.png"), columns=4)
    if tidy:
        gallery.tidy_png(sheet)
    print(f"Contact sheet: {sheet}")
    return paths


def render_animation(scene, built, out, quick=False, mp4=True):
    animated = [b for b in built
                if b.exhibit.animated and b.exhibit.key not in ANIMATION_LEAVES_OUT]
    if not animated:
        print("Animation: no animated exhibit was built: no animation")
        return
    step = ANIMATION_STEP
    frames = list(range(kit.FRAMES[0], kit.FRAMES[1], step))
    if quick:
        frames = frames[:2]
    fps = scene.render.fps // step
    t0 = time.monotonic()

    def progress(b, seconds):
        print(f"Animation: '{b.exhibit.title}', {len(frames)} frames ({seconds:.1f} s)",
              flush=True)

    pictures = gallery.animation_frames(animated, frames, QUICK_TILE if quick else
                                        gallery.TILE_SIZE, ANIMATION_COLUMNS,
                                        progress=progress)
    path = os.path.join(out, "animation.gif")
    size = gif.write(path, pictures, delay_cs=round(100 / fps))
    print(f"Animation: {path} ({len(pictures)} frames, {size / 1e6:.2f} MB, "
          f"{time.monotonic() - t0:.0f} s)")
    if not mp4:
        return
    path = os.path.join(out, "animation.mp4")
    if gallery.write_mp4(pictures, path, fps):
        print(f"Animation: {path} ({os.path.getsize(path) / 1e6:.2f} MB)")
    else:
        print("Animation: this Blender has no FFmpeg: no MP4 (the GIF is written)")


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="make_demo.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", help="comma-separated exhibit keys: " +
                        ", ".join(exhibits.BY_KEY))
    parser.add_argument("--no-gallery", action="store_true")
    parser.add_argument("--no-animation", action="store_true")
    parser.add_argument("--out", help="where the pictures go (default demo/gallery; "
                        "docs/gallery with --update-gallery)")
    parser.add_argument("--update-gallery", action="store_true",
                        help="write the committed gallery, docs/gallery/ (the full demo only)")
    parser.add_argument("--quick", action="store_true",
                        help="the smallest run: small stills, a two-frame animation")
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    t_start = time.monotonic()
    install_addon()
    chosen = exhibits.EXHIBITS
    if args.only:
        keys = [k.strip() for k in args.only.split(",") if k.strip()]
        unknown = [k for k in keys if k not in exhibits.BY_KEY]
        if unknown:
            sys.exit(f"make_demo.py: unknown exhibit(s) {unknown}; known: "
                     f"{', '.join(exhibits.BY_KEY)}")
        chosen = [exhibits.BY_KEY[k] for k in keys]
    if args.update_gallery and (args.only or args.quick or args.out):
        sys.exit("make_demo.py: --update-gallery writes the full gallery: not with --only, "
                 "--quick or --out")
    scene, built = build_scene(chosen)
    if args.out:
        out = os.path.abspath(args.out)
    elif args.update_gallery:
        out = os.path.join(REPO, "docs", "gallery")
    else:
        out = os.path.join(HERE, "gallery")
    # A partial scene (--only) does not replace the full demo file.
    blend = os.path.join(HERE, "gallery" if args.only else "", "morph_demo.blend")
    os.makedirs(os.path.dirname(blend), exist_ok=True)
    with gallery.quiet(also=r"^Info: Saved"):
        bpy.ops.wm.save_as_mainfile(filepath=blend, compress=True)
    print(f"Demo scene: {blend} ({len(built)} exhibits, built in "
          f"{time.monotonic() - t_start:.0f} s)")
    if not args.no_gallery:
        render_gallery(scene, built, out, replace=not args.only,
                       size=QUICK_STILL if args.quick else gallery.STILL_SIZE, tidy=True)
    if not args.no_animation:
        os.makedirs(out, exist_ok=True)
        render_animation(scene, built, out, quick=args.quick)
    gallery.remove_picture_scenes(built)
    gallery.set_frame(scene, kit.MID)
    print(f"Demo: done in {time.monotonic() - t_start:.0f} s; pictures in {out}")


if __name__ == "__main__":
    main()
