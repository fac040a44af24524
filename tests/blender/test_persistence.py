# SPDX-License-Identifier: GPL-3.0-or-later
"""Save and reopen, undo, bake and apply, renders of a reopened file in a fresh
Blender process, and a baked file playing with the add-on disabled."""

import json
import math
import os
import subprocess
import sys
import tempfile
import textwrap
import unittest

import bpy
import numpy as np

from tests.blender.support import (
    ADDON_MODULE, MorphTestCase, activate, add_cylinder, add_deformer, add_grid, core,
    ensure_enabled, evaluated_positions, key_snapshot, live, path, rest_positions, run_undoable,
    select_only,
)

FRAMES = (1, 7, 13, 23)


def animated_scene():
    """Cylinder with twist + taper + bend animated, and a warped grid: every kind."""
    scene = bpy.context.scene
    obj = add_cylinder(vertices=16, depth=2.0, name="Pillar")
    d = add_deformer('TWIST', twist_factor=0.0)
    obj.keyframe_insert(path(d, "twist_factor"), frame=1)
    d.twist_factor = 1.5
    obj.keyframe_insert(path(d, "twist_factor"), frame=23)
    d = add_deformer('TAPER', end_scale=1.0)
    obj.keyframe_insert(path(d, "end_scale"), frame=1)
    d.end_scale = 0.4
    obj.keyframe_insert(path(d, "end_scale"), frame=23)
    d = add_deformer('BEND', bend_rate=0.0, bend_center=-1.0)
    obj.keyframe_insert(path(d, "bend_rate"), frame=1)
    d.bend_rate = 0.6
    obj.keyframe_insert(path(d, "bend_rate"), frame=23)
    d = add_deformer('MATRIX_FIELD', m01="0.2*sin(t)")
    grid = add_grid(x=6, y=6, size=2.0, name="Sheet")
    grid.location.x = 4.0
    select_only(grid, [0])
    bpy.ops.object.mode_set(mode='EDIT')
    d = add_deformer('WARP', reach=2, shape=1)
    bpy.ops.morph.warp_assign_seeds()
    bpy.ops.object.mode_set(mode='OBJECT')
    d.displacement = (0.0, 0.0, 0.0)
    grid.keyframe_insert(path(d, "displacement"), frame=1)
    d.displacement = (0.0, 0.0, 1.0)
    grid.keyframe_insert(path(d, "displacement"), frame=23)
    scene.frame_set(1)
    return obj, grid


def positions_at(objects, frames):
    out = {}
    for frame in frames:
        bpy.context.scene.frame_set(frame)
        for obj in objects:
            out[(obj.name, frame)] = evaluated_positions(obj)
    return out


class TestSaveReload(MorphTestCase):

    def test_save_reopen_same_result(self):
        pillar, sheet = animated_scene()
        before = positions_at((pillar, sheet), FRAMES)
        self.assertNotClose(before[("Pillar", 23)], before[("Pillar", 1)])
        self.assertNotClose(before[("Sheet", 23)], before[("Sheet", 1)])
        filepath = os.path.join(tempfile.mkdtemp(), "saved.blend")
        bpy.ops.wm.save_as_mainfile(filepath=filepath)
        bpy.ops.wm.open_mainfile(filepath=filepath)
        objs = [bpy.data.objects["Pillar"], bpy.data.objects["Sheet"]]
        self.assertEqual(len(objs[0].morph.deformers), 4)
        after = positions_at(objs, FRAMES[::-1])
        for k in before:
            self.assertClose(after[k], before[k], msg=str(k))

    def test_reopened_file_renders_frame_by_frame_in_fresh_process(self):
        pillar, sheet = animated_scene()
        expected = positions_at((pillar, sheet), FRAMES)
        tmp = tempfile.mkdtemp()
        filepath = os.path.join(tmp, "render.blend")
        out_json = os.path.join(tmp, "seen.json")
        scene = bpy.context.scene
        bpy.ops.object.camera_add(location=(2, -10, 1), rotation=(1.5, 0, 0))
        scene.camera = bpy.context.object
        scene.render.engine = 'BLENDER_WORKBENCH'
        scene.render.resolution_x = scene.render.resolution_y = 24
        scene.render.filepath = os.path.join(tmp, "frame_")
        scene.frame_start, scene.frame_end = 1, 23
        scene.frame_step = 6   # frames 1, 7, 13, 19
        scene.frame_set(5)
        bpy.ops.wm.save_as_mainfile(filepath=filepath)
        script = textwrap.dedent(f"""
            import json, sys, numpy as np, bpy
            bpy.ops.preferences.addon_enable(module={ADDON_MODULE!r})
            bpy.ops.wm.open_mainfile(filepath={filepath!r})
            seen = {{}}
            def grab(scene, depsgraph=None):
                for name in ("Pillar", "Sheet"):
                    obj = bpy.data.objects[name]
                    kb = obj.data.shape_keys.key_blocks[obj.morph.live_key]
                    co = np.empty(len(kb.points) * 3, np.float32)
                    kb.points.foreach_get("co", co)
                    seen[f"{{name}}:{{scene.frame_current}}"] = co.tolist()
            bpy.app.handlers.render_post.append(grab)
            bpy.ops.render.render(animation=True)
            json.dump(seen, open({out_json!r}, "w"))
            import os; os._exit(0)
        """)
        cmd = [sys.executable, "-c", script]
        if bpy.app.binary_path and not sys.executable.endswith(("python", "python3")) \
                and "python" not in os.path.basename(sys.executable):
            cmd = [bpy.app.binary_path, "--background", "--factory-startup", "--python-expr",
                   script]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                              env=dict(os.environ))
        self.assertEqual(proc.returncode, 0, proc.stdout[-2000:] + proc.stderr[-2000:])
        seen = json.load(open(out_json))
        rendered = sorted({int(k.split(":")[1]) for k in seen})
        self.assertEqual(rendered, [1, 7, 13, 19])
        for frame in (1, 7, 13):
            for name in ("Pillar", "Sheet"):
                got = np.array(seen[f"{name}:{frame}"]).reshape(-1, 3)
                # No user shape keys: the live key holds the deformed positions.
                self.assertClose(got, expected[(name, frame)], msg=f"{name} frame {frame}")
        self.assertTrue(os.path.exists(os.path.join(tmp, "frame_0007.png")))


class TestAddonDisabled(MorphTestCase):

    def test_file_opens_without_morph_and_the_stack_comes_back(self):
        gd = core("global_deform")
        obj = add_cylinder(name="Kept")
        rest = rest_positions(obj)
        add_deformer('TWIST', twist_factor=0.9)
        filepath = os.path.join(tempfile.mkdtemp(), "with_morph.blend")
        bpy.ops.wm.save_as_mainfile(filepath=filepath)
        handlers_before = sum(len(getattr(bpy.app.handlers, name)) for name in dir(bpy.app.handlers)
                              if isinstance(getattr(bpy.app.handlers, name), list))
        bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
        try:
            bpy.ops.wm.open_mainfile(filepath=filepath)
            obj = bpy.data.objects["Kept"]
            self.assertClose(rest_positions(obj), rest, msg="the rest shape is intact")
            # Blender 5 keeps add-on properties apart from custom properties.
            stored = (obj.bl_system_properties_get() if hasattr(obj, "bl_system_properties_get")
                      else obj)
            self.assertIn("morph", stored.keys(), "the stack's data is kept in the file")
        finally:
            ensure_enabled()
        obj = bpy.data.objects["Kept"]
        self.assertEqual(len(obj.morph.deformers), 1)
        obj.morph.deformers[0].twist_factor = 0.5
        self.assertClose(evaluated_positions(obj), gd.twist(rest, 0.5))
        # Five more disable/enable cycles leave exactly one copy of each handler.
        for _ in range(5):
            bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
            ensure_enabled()
        handlers_after = sum(len(getattr(bpy.app.handlers, name)) for name in dir(bpy.app.handlers)
                             if isinstance(getattr(bpy.app.handlers, name), list))
        self.assertEqual(handlers_after, handlers_before)


class TestRenderedPixels(MorphTestCase):

    def test_command_line_style_render_shows_the_animated_deformation(self):
        """The pixels, not the data: a tapering cylinder seen by an orthographic camera
        covers much less of the image's upper band at the end of the taper."""
        scene = self.scene
        obj = add_cylinder(vertices=32, depth=2.0)
        obj.scale = (1.5, 1.5, 1.0)
        bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
        d = add_deformer('TAPER', end_scale=1.0)
        obj.keyframe_insert(path(d, "end_scale"), frame=1)
        d.end_scale = 0.0
        obj.keyframe_insert(path(d, "end_scale"), frame=10)
        bpy.ops.object.camera_add(location=(0, -10, 0), rotation=(math.pi / 2, 0, 0))
        camera = bpy.context.object
        camera.data.type = 'ORTHO'
        camera.data.ortho_scale = 4.0
        scene.camera = camera
        scene.render.engine = 'BLENDER_WORKBENCH'
        scene.render.resolution_x = scene.render.resolution_y = 32
        scene.render.film_transparent = True
        tmp = tempfile.mkdtemp()
        scene.render.filepath = os.path.join(tmp, "f_")
        scene.frame_start, scene.frame_end, scene.frame_step = 1, 10, 9
        scene.frame_set(5)
        filepath = os.path.join(tmp, "pixels.blend")
        bpy.ops.wm.save_as_mainfile(filepath=filepath)
        script = textwrap.dedent(f"""
            import bpy, os
            bpy.ops.preferences.addon_enable(module={ADDON_MODULE!r})
            bpy.ops.wm.open_mainfile(filepath={filepath!r})
            bpy.ops.render.render(animation=True)
            os._exit(0)
        """)
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                              timeout=600)
        self.assertEqual(proc.returncode, 0, proc.stderr[-2000:])

        def upper_band_coverage(name):
            image = bpy.data.images.load(os.path.join(tmp, name))
            pixels = np.array(image.pixels[:]).reshape(32, 32, 4)
            return float(pixels[22:24, :, 3].sum())

        wide, narrow = upper_band_coverage("f_0001.png"), upper_band_coverage("f_0010.png")
        self.assertGreater(wide, 20.0)
        self.assertLess(narrow, 0.5 * wide, f"frame 1: {wide}, frame 10: {narrow}")


class TestUndo(MorphTestCase):

    def _undo(self):
        self.assertEqual(bpy.ops.ed.undo(), {'FINISHED'})
        return bpy.data.objects["U"]

    def test_undo_add_apply_bake(self):
        obj = add_cylinder(name="U")
        bpy.ops.ed.undo_push(message="start")
        rest = rest_positions(obj)
        snapshot = key_snapshot(obj)
        run_undoable("add_deformer", kind='TWIST')
        obj.morph.deformers[0].twist_factor = 1.0
        bpy.ops.ed.undo_push(message="twist factor")
        twisted = evaluated_positions(obj)
        self.assertNotClose(twisted, rest)
        obj = self._undo()   # the factor
        obj = self._undo()   # the deformer
        self.assertEqual(len(obj.morph.deformers), 0)
        self.assertEqual(key_snapshot(obj).keys(), snapshot.keys())
        self.assertClose(evaluated_positions(obj), rest)
        bpy.ops.ed.redo()
        obj = bpy.data.objects["U"]
        self.assertEqual(len(obj.morph.deformers), 1)
        bpy.ops.ed.redo()
        obj = bpy.data.objects["U"]
        self.assertClose(evaluated_positions(obj), twisted, msg="redo re-evaluates")

        activate(obj)
        run_undoable("apply_stack")
        obj = bpy.data.objects["U"]
        self.assertClose(rest_positions(obj), twisted)
        self.assertEqual(len(obj.morph.deformers), 0)
        self.assertIsNone(obj.data.shape_keys)
        obj = self._undo()
        self.assertClose(rest_positions(obj), rest)
        self.assertEqual(len(obj.morph.deformers), 1)
        self.assertClose(evaluated_positions(obj), twisted)

        activate(obj)
        d = obj.morph.deformers[0]
        obj.keyframe_insert(path(d, "twist_factor"), frame=1)
        d.twist_factor = 0.0
        obj.keyframe_insert(path(d, "twist_factor"), frame=5)
        bpy.ops.ed.undo_push(message="animated")
        keys_before = key_snapshot(obj).keys()
        count_before = len(obj.data.shape_keys.key_blocks)
        run_undoable("bake_stack", frame_start=1, frame_end=5)
        obj = bpy.data.objects["U"]
        self.assertTrue(obj.morph.baked)
        self.assertEqual(len(obj.data.shape_keys.key_blocks), count_before + 5)
        obj = self._undo()
        self.assertFalse(obj.morph.baked)
        self.assertEqual(key_snapshot(obj).keys(), keys_before)
        bpy.context.scene.frame_set(1)
        self.assertClose(evaluated_positions(obj), twisted)


class TestBake(MorphTestCase):

    def test_bake_reproduces_live_and_plays_without_addon(self):
        pillar, sheet = animated_scene()
        frames = list(range(1, 24))
        live_result = positions_at((pillar, sheet), frames)
        for obj in (pillar, sheet):
            activate(obj)
            self.assertEqual(bpy.ops.morph.bake_stack(frame_start=1, frame_end=23), {'FINISHED'})
            self.assertTrue(obj.morph.baked)
        baked = positions_at((pillar, sheet), frames)
        for k in live_result:
            self.assertClose(baked[k], live_result[k], msg=f"baked {k}")
        # Exactly one baked key is active on every frame.
        for frame in frames:
            self.scene.frame_set(frame)
            on = [kb.name for kb in pillar.data.shape_keys.key_blocks
                  if kb.name.startswith("MorphBake.") and kb.value > 0.0]
            self.assertEqual(on, [f"MorphBake.{frame:04d}"])
        filepath = os.path.join(tempfile.mkdtemp(), "baked.blend")
        bpy.ops.wm.save_as_mainfile(filepath=filepath)
        bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
        try:
            self.assertFalse(hasattr(bpy.types.Object, "morph"))
            bpy.ops.wm.open_mainfile(filepath=filepath)
            objs = [bpy.data.objects["Pillar"], bpy.data.objects["Sheet"]]
            without = positions_at(objs, frames[::-1])
            for k in live_result:
                self.assertClose(without[k], live_result[k], msg=f"add-on disabled {k}")
        finally:
            ensure_enabled()
        # Free the bake: live evaluation resumes and the baked keys are gone.
        bpy.ops.wm.open_mainfile(filepath=filepath)
        pillar = bpy.data.objects["Pillar"]
        activate(pillar)
        self.assertEqual(bpy.ops.morph.free_bake(), {'FINISHED'})
        self.assertFalse(any(kb.name.startswith("MorphBake.")
                             for kb in pillar.data.shape_keys.key_blocks))
        again = positions_at([pillar], (7,))
        self.assertClose(again[("Pillar", 7)], live_result[("Pillar", 7)])

    def test_apply_makes_result_the_rest_shape(self):
        gd = core("global_deform")
        obj = add_cylinder()
        rest = rest_positions(obj)
        add_deformer('TWIST', twist_factor=0.7)
        self.assertEqual(bpy.ops.morph.apply_stack(), {'FINISHED'})
        self.assertClose(rest_positions(obj), gd.twist(rest, 0.7))
        self.assertEqual(len(obj.morph.deformers), 0)
        self.assertIsNone(obj.data.shape_keys)
        self.assertClose(evaluated_positions(obj), gd.twist(rest, 0.7))

    def test_apply_with_user_shape_keys_keeps_them(self):
        obj = add_cylinder()
        obj.shape_key_add(name="Basis", from_mix=False)
        obj.shape_key_add(name="Wide", from_mix=False)
        add_deformer('TWIST', twist_factor=0.7)
        result = evaluated_positions(obj)
        self.assertEqual(bpy.ops.morph.apply_stack(), {'FINISHED'})
        self.assertEqual([kb.name for kb in obj.data.shape_keys.key_blocks], ["Basis", "Wide"])
        self.assertClose(evaluated_positions(obj), result)


if __name__ == "__main__":
    unittest.main()
