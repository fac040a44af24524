# SPDX-License-Identifier: GPL-3.0-or-later
"""Pictures of the demo: one Workbench render per exhibit (a scene of its own holding only
its collection and camera), a contact sheet composed from them, and an animation of the animated
exhibits (tiles of small renders per frame) written as a GIF (``gif.py``) and, when
Blender has FFmpeg, an MP4.

Images are numpy arrays (H, W, 3 or 4) of floats in 0..1, top row first; they are read
and written with ``bpy.data.images`` (PNG)."""

import os
import re
import struct
import sys
import tempfile
import zlib

import bpy
import numpy as np

from . import kit

STILL_SIZE = (640, 400)
STILL_AA = '8'
TILE_SIZE = (240, 150)


# ---------------------------------------------------------------------------- rendering

def setup_render(scene, size=STILL_SIZE):
    """Workbench, studio light, material colours, a light background, PNG output."""
    scene.render.engine = 'BLENDER_WORKBENCH'
    shading = scene.display.shading
    shading.light = 'STUDIO'
    shading.color_type = 'MATERIAL'
    shading.show_object_outline = True
    shading.show_specular_highlight = True
    shading.show_cavity = False
    shading.show_shadows = False
    scene.display.render_aa = STILL_AA
    scene.view_settings.view_transform = 'Standard'
    scene.view_settings.look = 'None'
    if scene.world is None:
        scene.world = bpy.data.worlds.new("Demo background")
    scene.world.color = kit.BACKGROUND
    scene.render.film_transparent = False
    scene.render.use_compositing = False      # nothing to composite: skip the pass
    scene.render.use_sequencer = False
    scene.render.dither_intensity = 0.0       # flat colours: smaller files, exact tests
    no_stamps(scene)
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):            # Blender 5.0+
        settings.media_type = 'IMAGE'
    settings.file_format = 'PNG'
    settings.color_mode = 'RGB'
    settings.color_depth = '8'
    settings.compression = 90


def no_stamps(scene):
    """No date, file name or render time written into the images and videos (the same
    input gives the same bytes)."""
    for prop in scene.render.bl_rna.properties:
        if prop.identifier.startswith("use_stamp") and not prop.is_readonly:
            setattr(scene.render, prop.identifier, False)


def picture_scene(built, main=None):
    """A scene of its own for one exhibit's pictures: its collection and camera linked in
    (the same objects, not copies) and the main scene's render settings. A frame change
    there evaluates only that exhibit's stacks, a render builds only its depsgraph."""
    name = f"Picture {built.exhibit.title}"
    scene = bpy.data.scenes.get(name)
    if scene is None:
        main = main or bpy.context.scene
        scene = bpy.data.scenes.new(name)
        scene.collection.children.link(built.collection)
        scene.collection.objects.link(built.camera)
        if built.still_camera is not None:
            scene.collection.objects.link(built.still_camera)
        setup_render(scene, STILL_SIZE)
        scene.world = main.world
        scene.frame_start, scene.frame_end = main.frame_start, main.frame_end
        scene.render.fps, scene.render.fps_base = main.render.fps, main.render.fps_base
        scene.camera = built.camera
    return scene


def remove_picture_scenes(built_list):
    for built in built_list:
        scene = bpy.data.scenes.get(f"Picture {built.exhibit.title}")
        if scene is not None:
            bpy.data.scenes.remove(scene)


class acting:
    """``with acting(scene):`` the context's scene is ``scene`` and its depsgraph the
    active one, so that a frame change there writes the animated values back to the
    objects (Blender does that only for an active depsgraph; Morph reads them there)."""

    def __init__(self, scene):
        self.scene = scene

    def __enter__(self):
        self._override = bpy.context.temp_override(scene=self.scene,
                                                   view_layer=self.scene.view_layers[0])
        self._override.__enter__()
        bpy.context.evaluated_depsgraph_get()      # made active by this
        return self.scene

    def __exit__(self, *exc):
        return self._override.__exit__(*exc)


def set_frame(scene, frame):
    with acting(scene):
        scene.frame_set(frame)


#: What Blender prints for every picture and video frame it writes: kept off the console
#: (the demo prints one line per exhibit instead).
ROUTINE_OUTPUT = re.compile(r"\bSaved: '|^\s*Saved: |Video append frame|Append frame \d|"
                            r"^Time: \d|^\s*\(Saving: ")


class quiet:
    """``with quiet(): ...``: what Blender's C code writes to standard output and error
    meanwhile (file-descriptor level) is captured; afterwards the lines other than
    ``ROUTINE_OUTPUT`` (and ``also``, a regular expression) are printed, so warnings and
    errors still show."""

    def __init__(self, also=None):
        self.also = re.compile(also) if also else None

    def __enter__(self):
        sys.stdout.flush()
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile(mode="w+b")
        self._saved = (os.dup(1), os.dup(2))
        os.dup2(self._file.fileno(), 1)
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, *_exc):
        sys.stdout.flush()
        sys.stderr.flush()
        for fd, saved in zip((1, 2), self._saved):
            os.dup2(saved, fd)
            os.close(saved)
        self._file.seek(0)
        text = self._file.read().decode("utf-8", "replace")
        self._file.close()
        shown = [line for line in text.splitlines(keepends=True)
                 if line.strip() and not ROUTINE_OUTPUT.search(line)
                 and not (self.also and self.also.search(line))]
        if shown:
            sys.stderr.write("".join(shown))
            sys.stderr.flush()
        return False


def render(scene, path, size=None):
    """Render ``scene`` through its camera to the PNG ``path`` and return the picture."""
    if size is not None:
        scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.filepath = path
    with acting(scene), quiet():
        bpy.ops.render.render(write_still=True, scene=scene.name)
    return read_png(path)


#: PNG chunks kept by ``tidy_png``: the image and nothing about where or when it was made.
PNG_KEPT = (b"IHDR", b"PLTE", b"sRGB", b"IDAT", b"IEND")


def tidy_png(path):
    """Rewrite the PNG ``path`` with only the chunks of ``PNG_KEPT`` (no EXIF, colour
    profile or other metadata): the same pixels give the same bytes."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG file")
    out, i = [data[:8]], 8
    while i < len(data):
        (n,) = struct.unpack(">I", data[i:i + 4])
        kind = data[i + 4:i + 8]
        if kind in PNG_KEPT:
            out.append(data[i:i + 12 + n])
        i += 12 + n
    with open(path, "wb") as f:
        f.write(b"".join(out))
    return path


def render_exhibit(built, path, size=STILL_SIZE, frame=None):
    """The picture of one exhibit at its still frame (or ``frame``), written to ``path``."""
    scene = picture_scene(built)
    set_frame(scene, built.exhibit.still if frame is None else frame)
    if built.still_camera is None or frame is not None:
        return render(scene, path, size)
    scene.camera = built.still_camera           # e.g. a strip of frames for the still
    try:
        return render(scene, path, size)
    finally:
        scene.camera = built.camera


# ---------------------------------------------------------------------------- images

def read_png(path):
    """(H, W, 4) float32 pixels of an image file, top row first."""
    img = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = img.size
        px = np.empty(w * h * img.channels, dtype=np.float32)
        img.pixels.foreach_get(px)
        px = px.reshape(h, w, img.channels)[::-1]
        if img.channels == 3:
            px = np.concatenate([px, np.ones((h, w, 1), np.float32)], axis=2)
        return np.ascontiguousarray(px[..., :4])
    finally:
        bpy.data.images.remove(img)


def write_png(path, pixels):
    """Write (H, W, 3|4) floats in 0..1 (top row first) as an 8-bit RGB PNG."""
    pixels = np.asarray(pixels, dtype=np.float32)
    h, w = pixels.shape[:2]
    rgba = np.ones((h, w, 4), dtype=np.float32)
    rgba[..., :3] = np.clip(pixels[..., :3], 0.0, 1.0)
    img = bpy.data.images.new(os.path.basename(path), w, h, alpha=False)
    try:
        img.pixels.foreach_set(rgba[::-1].ravel())
        img.filepath_raw = path
        img.file_format = 'PNG'
        img.save()
    finally:
        bpy.data.images.remove(img)
    return path


def to_bytes(pixels):
    return np.round(np.clip(np.asarray(pixels)[..., :3], 0.0, 1.0) * 255.0).astype(np.uint8)


def downscale(pixels, factor):
    """Average ``factor`` x ``factor`` blocks (the size must divide)."""
    if factor == 1:
        return np.asarray(pixels)
    h, w, c = pixels.shape
    return pixels.reshape(h // factor, factor, w // factor, factor, c).mean(axis=(1, 3))


def compose(images, columns, gap=8, background=(1.0, 1.0, 1.0)):
    """Lay equal-size images out on a grid, ``gap`` pixels apart and around."""
    if not images:
        raise ValueError("compose: no images")
    h, w = images[0].shape[:2]
    if any(im.shape[:2] != (h, w) for im in images):
        raise ValueError("compose: the images differ in size")
    columns = max(1, min(columns, len(images)))
    rows = -(-len(images) // columns)
    sheet = np.empty((rows * h + (rows + 1) * gap, columns * w + (columns + 1) * gap, 3),
                     dtype=np.float32)
    sheet[:] = background
    for n, im in enumerate(images):
        r, c = divmod(n, columns)
        y, x = gap + r * (h + gap), gap + c * (w + gap)
        sheet[y:y + h, x:x + w] = im[..., :3]
    return sheet


def contact_sheet(paths, out_path, columns=4, factor=2, gap=8):
    """Compose the PNGs ``paths`` (their labels are in the pictures), each shrunk by
    ``factor``, into the PNG ``out_path``."""
    images = [downscale(read_png(p)[..., :3], factor) for p in paths]
    return write_png(out_path, compose(images, columns, gap))


def stats(pixels):
    """Mean, largest per-channel standard deviation, and share of pixels whose colour
    differs from the top-left one (the background) by more than 0.04."""
    rgb = np.asarray(pixels, dtype=np.float64)[..., :3]
    off = np.abs(rgb - rgb[0, 0]).max(axis=2) > 0.04
    return float(rgb.mean()), float(rgb.std(axis=(0, 1)).max()), float(off.mean())


# ---------------------------------------------------------------------------- animation

def animation_frames(built_list, frames, tile=TILE_SIZE, columns=4, gap=4, aa='FXAA',
                     progress=None):
    """One tiled picture (uint8) per frame: every exhibit of ``built_list`` through its
    camera, anti-aliased with ``aa`` samples (fewer than the stills': small tiles).
    Exhibit by exhibit (``progress(built, seconds)`` after each), all its frames."""
    import time

    tiles = []                                   # per exhibit, per frame: uint8 pictures
    with tempfile.TemporaryDirectory(prefix="morph-demo-") as tmp:
        path = os.path.join(tmp, "tile.png")
        for built in built_list:
            t0 = time.monotonic()
            scene = picture_scene(built)
            scene.display.render_aa = aa
            try:
                mine = []
                for frame in frames:
                    set_frame(scene, frame)
                    mine.append(to_bytes(render(scene, path, tile)))
                tiles.append(mine)
            finally:
                scene.display.render_aa = STILL_AA
            if progress:
                progress(built, time.monotonic() - t0)
    out = []
    for n in range(len(frames)):
        pictures = [t[n].astype(np.float32) / 255.0 for t in tiles]
        out.append(to_bytes(compose(pictures, columns, gap)))
    return out


def write_mp4(frames, path, fps):
    """Encode uint8 frames as an H.264 MP4 with Blender's FFmpeg (the sequencer plays
    the frames as an image sequence). Returns False when this Blender has no FFmpeg."""
    if not bpy.app.build_options.codec_ffmpeg:
        return False
    h, w = frames[0].shape[:2]
    w, h = w - w % 2, h - h % 2                           # H.264 wants even sizes
    scene = bpy.data.scenes.new("Morph demo animation")
    try:
        with tempfile.TemporaryDirectory(prefix="morph-demo-mp4-") as tmp:
            names = []
            for n, frame in enumerate(frames):
                names.append(f"f{n:04d}.png")
                write_png(os.path.join(tmp, names[-1]), frame[:h, :w].astype(np.float32) / 255.0)
            editor = scene.sequence_editor_create()
            strips = editor.strips if hasattr(editor, "strips") else editor.sequences
            strip = strips.new_image("frames", os.path.join(tmp, names[0]), 1, 1)
            for name in names[1:]:
                strip.elements.append(name)
            scene.frame_start, scene.frame_end = 1, len(names)
            scene.render.fps = fps
            scene.render.resolution_x, scene.render.resolution_y = w, h
            scene.render.resolution_percentage = 100
            scene.view_settings.view_transform = 'Standard'
            no_stamps(scene)
            settings = scene.render.image_settings
            if hasattr(settings, "media_type"):
                settings.media_type = 'VIDEO'
            settings.file_format = 'FFMPEG'
            ff = scene.render.ffmpeg
            ff.format = 'MPEG4'
            ff.codec = 'H264'
            ff.constant_rate_factor = 'HIGH'
            ff.ffmpeg_preset = 'GOOD'
            ff.gopsize = 24
            scene.render.use_file_extension = False
            scene.render.filepath = path
            if os.path.exists(path):
                os.remove(path)
            with quiet():
                bpy.ops.render.render(animation=True, scene=scene.name)
    finally:
        bpy.data.scenes.remove(scene)
    return os.path.isfile(path)
