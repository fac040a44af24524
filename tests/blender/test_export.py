# SPDX-License-Identifier: GPL-3.0-or-later
"""Exports keep a Morph stack's animation, or the tests say which do not (issue 16).

Each case exports an animated Twist stack, re-imports the file into a fresh scene and
compares the re-imported mesh's world positions at frames 1, 5 and 10 with the viewport's
(the original object's evaluated mesh at those frames). Importers may split vertices
(glTF splits them at seams) and change the axes or units (FBX, glTF): re-imported
vertices are matched to the original ones by their frame-1 positions, where the twist is
zero, and compared in world space.

What the tests establish (the README table in the export report):

* live stack: Alembic and **Export USD (Morph Animated)** keep every frame; USD with its
  default settings, glTF and FBX write the live key as one fixed shape (static), and a
  glTF export names the unbaked animated stacks and says to bake them;
* after **Bake for Export**: USD (with animation on), Alembic, glTF and FBX all match.
"""

import os
import tempfile
import unittest

import bpy
import numpy as np

from tests.blender.support import activate, add_cylinder, addon, addon_module, ensure_enabled, reset_scene

#: frames compared between the viewport and the re-imported file
FRAMES = (1, 5, 10)
LAST_FRAME = 10
#: float32 positions of size ~1, through an exporter's axis/unit conversion and back
TOLERANCE = 1e-5
#: a frame whose viewport differs from frame 1 by more than this is animated
MOVES = 0.1


def has_operator(module, name):
    return name in dir(getattr(bpy.ops, module))


def world_positions(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3).astype(np.float64)
    matrix = np.array(evaluated.matrix_world)
    return co @ matrix[:3, :3].T + matrix[:3, 3]


def animated_column(bake=False):
    """A subdivided cylinder whose Twist is keyframed from 0 (frame 1) to 1.5 (frame 10);
    returns its viewport positions at FRAMES."""
    scene = reset_scene()
    scene.frame_start, scene.frame_end = 1, LAST_FRAME
    obj = add_cylinder(vertices=12, depth=2.0, name="Column")
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.mesh.subdivide(number_cuts=4)
    bpy.ops.object.mode_set(mode='OBJECT')
    assert bpy.ops.morph.add_deformer(kind='TWIST') == {'FINISHED'}
    d = obj.morph.deformers[0]
    for frame, value in ((1, 0.0), (LAST_FRAME, 1.5)):
        d.twist_factor = value
        obj.keyframe_insert(d.path_from_id("twist_factor"), frame=frame)
    if bake:
        assert bpy.ops.morph.bake_for_export(frame_start=1, frame_end=LAST_FRAME) == {'FINISHED'}
        assert obj.morph.baked
    viewport = {}
    for frame in FRAMES:
        scene.frame_set(frame)
        viewport[frame] = world_positions(obj)
    scene.frame_set(1)
    return viewport


def export(fmt, path, **options):
    if fmt == "usd":
        result = bpy.ops.wm.usd_export(filepath=path, **options)
    elif fmt == "usd_animated":
        result = bpy.ops.morph.export_usd_animated(filepath=path, **options)
    elif fmt == "abc":
        result = bpy.ops.wm.alembic_export(filepath=path, start=1, end=LAST_FRAME, **options)
    elif fmt == "glb":
        result = bpy.ops.export_scene.gltf(filepath=path, export_format='GLB', **options)
    elif fmt == "fbx":
        result = bpy.ops.export_scene.fbx(filepath=path, **options)
    else:
        raise ValueError(fmt)
    assert result == {'FINISHED'}, (fmt, result)
    assert os.path.getsize(path) > 0


def reimport(fmt, path):
    """Positions at FRAMES of the one mesh the file holds, imported into a fresh scene."""
    bpy.ops.wm.read_homefile(use_empty=True)
    ensure_enabled()
    scene = bpy.context.scene
    if fmt.startswith("usd"):
        bpy.ops.wm.usd_import(filepath=path)
    elif fmt == "abc":
        bpy.ops.wm.alembic_import(filepath=path)
    elif fmt == "glb":
        bpy.ops.import_scene.gltf(filepath=path)
    elif fmt == "fbx":
        bpy.ops.import_scene.fbx(filepath=path)
    meshes = [o for o in scene.objects if o.type == 'MESH']
    assert len(meshes) == 1, [o.name for o in scene.objects]
    positions = {}
    for frame in FRAMES:
        scene.frame_set(frame)
        positions[frame] = world_positions(meshes[0])
    return positions


def deviations(viewport, imported):
    """Largest distance per frame between re-imported vertices and the viewport's
    vertices they came from (matched by frame-1 position)."""
    a, b = viewport[FRAMES[0]], imported[FRAMES[0]]
    distance = np.linalg.norm(b[:, None, :] - a[None, :, :], axis=2)
    match = distance.argmin(axis=1)
    assert distance[np.arange(len(b)), match].max() < TOLERANCE, "frame 1 does not match"
    assert set(match) == set(range(len(a))), "some vertices are missing from the file"
    return {f: float(np.abs(imported[f] - viewport[f][match]).max()) for f in FRAMES}


class ExportCase(unittest.TestCase):
    bake = False

    def round_trip(self, fmt, ext, **options):
        viewport = animated_column(bake=self.bake)
        for frame in FRAMES[1:]:
            self.assertGreater(np.abs(viewport[frame] - viewport[1]).max(), MOVES,
                               "the stack must animate for the test to mean anything")
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, f"column.{ext}")
            export(fmt, path, **options)
            imported = reimport(fmt, path)
        return deviations(viewport, imported), imported

    def assert_matches(self, fmt, ext, **options):
        errors, _ = self.round_trip(fmt, ext, **options)
        for frame, error in errors.items():
            self.assertLess(error, TOLERANCE, f"{fmt} frame {frame}: {errors}")

    def assert_static(self, fmt, ext, **options):
        """The file holds one fixed shape: every frame re-imports as frame 1."""
        errors, imported = self.round_trip(fmt, ext, **options)
        for frame in FRAMES[1:]:
            self.assertGreater(errors[frame], MOVES, f"{fmt} frame {frame}: {errors}")
            np.testing.assert_allclose(imported[frame], imported[1], atol=TOLERANCE)

    def assert_user_key_kept(self, fmt, ext, bake=False, **options):
        """The animated column plus a user shape key "Lift" (+0.5 in z) keyed 0 -> 1 over
        frames 1 -> 10: the export (after Bake for Export when ``bake``) re-imports as
        the viewport shows both."""
        viewport = animated_column()
        obj = bpy.data.objects["Column"]
        scene = bpy.context.scene
        user = obj.shape_key_add(name="Lift", from_mix=False)
        co = np.empty(len(user.points) * 3, dtype=np.float32)
        user.points.foreach_get("co", co)
        co = co.reshape(-1, 3)
        co[:, 2] += 0.5
        user.points.foreach_set("co", co.ravel())
        for frame, value in ((1, 0.0), (LAST_FRAME, 1.0)):
            user.value = value
            user.keyframe_insert("value", frame=frame)
        for frame in FRAMES:
            scene.frame_set(frame)
            viewport[frame] = world_positions(obj)
        scene.frame_set(1)
        self.assertGreater(np.abs(viewport[LAST_FRAME][:, 2] - viewport[1][:, 2]).max(), 0.4)
        if bake:
            activate(obj)
            self.assertEqual(bpy.ops.morph.bake_for_export(frame_start=1, frame_end=LAST_FRAME),
                             {'FINISHED'})
            for frame in FRAMES:     # the bake shows what the live stack showed
                scene.frame_set(frame)
                np.testing.assert_allclose(world_positions(obj), viewport[frame],
                                           atol=TOLERANCE)
            scene.frame_set(1)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, f"column.{ext}")
            export(fmt, path, **options)
            errors = deviations(viewport, reimport(fmt, path))
        for frame, error in errors.items():
            self.assertLess(error, TOLERANCE, f"frame {frame}: {errors}")

    def require(self, module, name):
        if not has_operator(module, name):
            self.skipTest(f"bpy.ops.{module}.{name} is not available in this Blender")


class TestLiveStackExport(ExportCase):
    """An animated, unbaked stack: which formats keep its animation."""

    def test_alembic_keeps_every_frame(self):
        self.assert_matches("abc", "abc")

    def test_usd_animated_operator_keeps_every_frame(self):
        self.assert_matches("usd_animated", "usdc")

    def test_usd_animation_without_shape_keys_keeps_every_frame(self):
        """What Export USD (Morph Animated) sets: per-frame points of the evaluated mesh."""
        self.assert_matches("usd", "usdc", export_animation=True, export_shapekeys=False)

    def test_usd_default_settings_are_static(self):
        # Defaults: no animation; the live key is written as a blend shape.
        self.assert_static("usd", "usdc")

    def test_usd_with_shape_keys_is_static_even_animated(self):
        # The live key is one fixed blend shape at weight 1: frames 5 and 10 = frame 1.
        self.assert_static("usd", "usdc", export_animation=True, export_shapekeys=True)

    def test_gltf_is_static(self):
        self.require("export_scene", "gltf")
        self.assert_static("glb", "glb")

    def test_fbx_is_static(self):
        self.require("export_scene", "fbx")
        self.assert_static("fbx", "fbx")

    def test_usd_animated_keeps_an_animated_user_shape_key(self):
        """Shape keys are written as per-frame points, so an animated user key plays next
        to the Morph stack (the exporter's render depsgraph re-evaluates the Key's animation
        after Morph's write)."""
        self.assert_user_key_kept("usd_animated", "usdc")

    def test_usd_viewport_settings_keep_every_frame(self):
        """With ``evaluation_mode='VIEWPORT'`` the exporter steps frames in a depsgraph of its
        own: Morph reads the animated values there (not the originals)."""
        self.assert_matches("usd", "usdc", export_animation=True, export_shapekeys=False,
                            evaluation_mode='VIEWPORT')


class TestBakedExport(ExportCase):
    """After Bake for Export every format that carries shape-key animation matches."""
    bake = True

    def test_usd_with_animation(self):
        self.assert_matches("usd", "usdc", export_animation=True)

    def test_usd_default_settings_write_no_animation(self):
        # export_animation is off by default: even the bake exports as frame 1.
        self.assert_static("usd", "usdc")

    def test_usd_animated_operator(self):
        self.assert_matches("usd_animated", "usdc")

    def test_alembic(self):
        self.assert_matches("abc", "abc")

    def test_gltf(self):
        self.require("export_scene", "gltf")
        self.assert_matches("glb", "glb")

    def test_fbx(self):
        self.require("export_scene", "fbx")
        self.assert_matches("fbx", "fbx")

    def test_gltf_with_an_animated_user_shape_key(self):
        """The bake holds the stack's result over the user's animated key as it was
        mixed on each frame; glTF plays both."""
        self.require("export_scene", "gltf")
        self.assert_user_key_kept("glb", "glb", bake=True)

    def test_usd_with_an_animated_user_shape_key(self):
        self.assert_user_key_kept("usd", "usdc", bake=True, export_animation=True)


class TestExportOperator(unittest.TestCase):
    def test_in_file_export_menu_and_object_menu(self):
        reset_scene()
        export_ops = addon_module("operators.export_ops")
        self.assertIn(export_ops.draw_export_menu,
                      bpy.types.TOPBAR_MT_file_export._dyn_ui_initialize())
        self.assertEqual(export_ops.USD_ANIMATED,
                         {"export_animation": True, "export_shapekeys": False})

    def test_polls_in_edit_mode_with_a_reason(self):
        reset_scene()
        add_cylinder()
        bpy.ops.object.mode_set(mode='EDIT')
        self.assertFalse(bpy.ops.morph.export_usd_animated.poll())
        bpy.ops.object.mode_set(mode='OBJECT')
        self.assertTrue(bpy.ops.morph.export_usd_animated.poll())

    def test_animated_stacks_lists_unbaked_animated_ones(self):
        animated_column()
        export_ops = addon_module("operators.export_ops")
        self.assertEqual([o.name for o in export_ops.animated_stacks(bpy.data.objects)],
                         ["Column"])
        assert bpy.ops.morph.bake_for_export(frame_start=1, frame_end=LAST_FRAME) == {'FINISHED'}
        self.assertEqual(export_ops.animated_stacks(bpy.data.objects), [])


class TestGltfSaysWhy(unittest.TestCase):
    """A glTF export of an unbaked animated stack names it and says to bake first (the
    exporter calls Morph's glTF2_pre_export_callback and shows its log's warnings)."""

    def export_messages(self, bake):
        if not has_operator("export_scene", "gltf"):
            self.skipTest("bpy.ops.export_scene.gltf is not available in this Blender")
        animated_column(bake=bake)
        module = addon()
        original = module.glTF2_pre_export_callback
        seen = []

        def spy(settings):
            original(settings)
            seen.append([text for _kind, text in settings["log"].popup_handler.buffer])

        module.glTF2_pre_export_callback = spy
        try:
            with tempfile.TemporaryDirectory() as tmp:
                export("glb", os.path.join(tmp, "column.glb"))
        finally:
            module.glTF2_pre_export_callback = original
        self.assertEqual(len(seen), 1, "the glTF exporter did not call Morph's callback")
        return [m for m in seen[0] if m.startswith("Morph:")]

    def test_live_stack_is_named_with_what_to_do(self):
        messages = self.export_messages(bake=False)
        self.assertEqual(len(messages), 1, messages)
        self.assertIn("'Column'", messages[0])
        self.assertIn("Bake for Export", messages[0])

    def test_baked_stack_exports_without_a_warning(self):
        self.assertEqual(self.export_messages(bake=True), [])


if __name__ == "__main__":
    unittest.main()
