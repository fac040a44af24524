# SPDX-License-Identifier: GPL-3.0-or-later
"""Build demo/morph_demo.blend and the picture gallery: every Morph technique, animated
and labelled.

Run it with ``python dev.py demo`` (which builds the extension zip, passes it in
MORPH_ZIP, isolates the Blender user folder and prints where the zip is). It installs the
zip as a user would, builds one scene with one exhibit per technique of SPEC.md laid out
on a grid (``exhibits.py``; each in its own collection, with its labels and camera), saves
it, then renders with Workbench:

* ``docs/gallery/<nn>_<exhibit>.png``: one picture per technique (640 x 400),
* ``docs/gallery/contact_sheet.png``: all of them on one sheet,
* ``docs/gallery/overview.png``: the whole scene,
* ``docs/gallery/animation.gif`` (and ``animation.mp4`` when Blender has FFmpeg): the
  animated exhibits over the frame range, tiled.

Open the .blend in Blender with Morph installed and press Play: the sidebar's Morph tab
shows each object's stack; every parameter that moves is keyframed. Each exhibit has a
camera ("Camera <title>") to look through.

Options (after ``--`` with dev.py): ``--only KEY,KEY`` build just those exhibits (their
.blend and pictures go to demo/gallery/, not committed), ``--no-gallery``, ``--no-animation``,
``--out DIR``. The same run gives the same files, byte for byte.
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
ANIMATION_STEP = 2           # every 2nd frame: 48 frames at 12 fps
ANIMATION_COLUMNS = 4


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


def build_scene(chosen):
    """The scene with the chosen exhibits; returns (scene, built exhibits)."""
    scene = kit.empty_scene()
    gallery.setup_render(scene)
    cameras = kit.new_collection("Cameras")
    built = []
    for entry in chosen:
        t0 = time.monotonic()
        made = exhibits.build(entry, cell(len(built)), cameras)
        if made is not None:
            built.append(made)
            print(f"Demo: built '{entry.title}' in {time.monotonic() - t0:.1f} s")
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


def render_gallery(scene, built, out, replace=True):
    """The pictures, contact sheet and overview in ``out``; ``replace``: remove pictures
    of an earlier run first (exhibits that were skipped then or now)."""
    os.makedirs(out, exist_ok=True)
    if replace:
        for name in os.listdir(out):
            if re.fullmatch(r"\d\d_[a-z0-9_]+\.png", name):
                os.remove(os.path.join(out, name))
    paths = []
    for b in built:
        path = os.path.join(out, picture_name(b))
        gallery.render_exhibit(b, path, gallery.STILL_SIZE)
        paths.append(path)
        print(f"Gallery: {path}")
    sheet = gallery.contact_sheet(paths, os.path.join(out, "contact_sheet.png"), columns=4)
    print(f"Contact sheet: {sheet}")
    gallery.set_frame(scene, kit.MID)
    overview = os.path.join(out, "overview.png")
    gallery.render(scene, overview, (960, 540))
    print(f"Overview: {overview}")
    return paths


def render_animation(scene, built, out):
    animated = [b for b in built if b.exhibit.animated]
    frames = list(range(kit.FRAMES[0], kit.FRAMES[1], ANIMATION_STEP))
    fps = scene.render.fps // ANIMATION_STEP
    t0 = time.monotonic()

    def progress(done, total):
        if done % 8 == 0 or done == total:
            print(f"Animation: {done}/{total} frames ({time.monotonic() - t0:.0f} s)")

    pictures = gallery.animation_frames(animated, frames, gallery.TILE_SIZE,
                                        ANIMATION_COLUMNS, progress=progress)
    path = os.path.join(out, "animation.gif")
    size = gif.write(path, pictures, delay_cs=round(100 / fps))
    print(f"Animation: {path} ({len(pictures)} frames, {size / 1e6:.2f} MB)")
    mp4 = os.path.join(out, "animation.mp4")
    if gallery.write_mp4(pictures, mp4, fps):
        print(f"Animation: {mp4} ({os.path.getsize(mp4) / 1e6:.2f} MB)")
    else:
        print("Animation: this Blender has no FFmpeg: no MP4 (the GIF is written)")


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="make_demo.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", help="comma-separated exhibit keys: " +
                        ", ".join(exhibits.BY_KEY))
    parser.add_argument("--no-gallery", action="store_true")
    parser.add_argument("--no-animation", action="store_true")
    parser.add_argument("--out", help="where the pictures go (default docs/gallery, or "
                        "demo/gallery with --only)")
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
    scene, built = build_scene(chosen)
    out = args.out or os.path.join(*((HERE, "gallery") if args.only else (REPO, "docs", "gallery")))
    # A partial scene (--only) does not replace the full demo file.
    blend = os.path.join(HERE, "gallery" if args.only else "", "morph_demo.blend")
    os.makedirs(os.path.dirname(blend), exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=blend, compress=True)
    print(f"Demo scene: {blend} ({len(built)} exhibits, built in "
          f"{time.monotonic() - t_start:.0f} s)")
    if not args.no_gallery:
        render_gallery(scene, built, out, replace=not args.only)
    if not args.no_animation:
        os.makedirs(out, exist_ok=True)
        render_animation(scene, built, out)
    gallery.remove_picture_scenes(built)
    gallery.set_frame(scene, kit.MID)
    print(f"Demo: done in {time.monotonic() - t_start:.0f} s")


if __name__ == "__main__":
    main()
