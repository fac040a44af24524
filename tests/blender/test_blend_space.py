# SPDX-License-Identifier: GPL-3.0-or-later
"""The blend space (techniques §0) as a Morph deformer: shape keys at points of a 1D or 2D space,
mixed by a keyframable position (or a control Empty), compared with the numpy core:
evaluated = base + sum_i w_i (key_i - base)."""

import os
import tempfile
import unittest

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_deformer, add_grid, addon_module, core, evaluated_positions,
    path, rest_positions, run_undoable, settle,
)
from tests.blender.support import live as live_module

KEYS = ("Smile", "Frown", "Puff")


def read_key(kb):
    co = np.empty(len(kb.points) * 3, dtype=np.float32)
    kb.points.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def write_key(obj, kb, coords):
    kb.points.foreach_set("co", np.asarray(coords, dtype=np.float32).ravel())
    obj.data.update_tag()


def keyed_mesh(name="Face", value=0.4):
    """A grid with a Basis and three distinct shape keys, each at ``value``."""
    obj = add_grid(x=6, y=6, size=2.0, name=name)
    obj.shape_key_add(name="Basis", from_mix=False)
    base = rest_positions(obj)
    rng = np.random.default_rng(7)
    for i, key in enumerate(KEYS):
        kb = obj.shape_key_add(name=key, from_mix=False)
        offset = np.zeros_like(base)
        offset[:, 2] = 0.3 * (i + 1) * np.sin((i + 1) * base[:, 0]) + 0.1 * rng.random(len(base))
        offset[:, i % 2] += 0.05 * (i + 1)
        write_key(obj, kb, base + offset)
        kb.value = value
    return obj


class BlendSpaceCase(MorphTestCase):

    def setUp(self):
        super().setUp()
        self.bs = core("blend_space")
        self.kinds = addon_module("operators.kinds")

    def add(self, **props):
        props.setdefault("dimensions", '2D')
        run_undoable("add_blend_space", **props)
        obj = bpy.context.object
        return obj.morph.deformers[obj.morph.active_index]

    def keys(self, obj):
        blocks = obj.data.shape_keys.key_blocks
        return {kb.name: read_key(kb) for kb in blocks}

    def expected(self, obj, d, position):
        """base + sum_i w_i (key_i - base) with the core's weights at ``position``."""
        keys = self.keys(obj)
        base = keys["Basis"]
        pts = np.array([t.point[:] for t in d.blend_targets], dtype=np.float64)
        if d.blend_dimensions == '1D':
            w = self.bs.weights_1d(pts[:, 0], position[0])
        else:
            w = self.bs.weights(pts, self.bs.triangulate(pts), position)
        out = base.copy()
        for t, wi in zip(d.blend_targets, w):
            if t.key:
                out += wi * (keys[t.key] - base)
        return out


class TestBlendSpace(BlendSpaceCase):

    def test_add_lays_out_targets_and_zeroes_key_values(self):
        obj = keyed_mesh()
        d = self.add()
        self.assertEqual(d.kind, 'BLEND_SPACE')
        self.assertEqual([t.key for t in d.blend_targets], [""] + list(KEYS))
        pts = np.array([t.point[:] for t in d.blend_targets])
        np.testing.assert_allclose(pts, self.bs.default_layout(4, 2, centre_first=True), atol=1e-6)
        for key in KEYS:
            self.assertEqual(obj.data.shape_keys.key_blocks[key].value, 0.0)
        self.assertEqual(live_module().problems(obj), [])
        # at the base's point the mesh shows the base
        self.assertClose(evaluated_positions(obj), self.keys(obj)["Basis"])

    def test_keyframed_position_matches_core(self):
        obj = keyed_mesh()
        d = self.add()
        d.blend_position = (-0.4, 0.3)
        obj.keyframe_insert(path(d, "blend_position"), frame=1)
        d.blend_position = (0.9, -0.2)
        obj.keyframe_insert(path(d, "blend_position"), frame=11)
        seen = set()
        for frame in (1, 4, 8, 11, 15, 3):
            self.scene.frame_set(frame)
            position = tuple(d.blend_position)
            seen.add(tuple(round(v, 6) for v in position))
            self.assertClose(evaluated_positions(obj), self.expected(obj, d, position),
                             atol=1e-5, msg=f"frame {frame}")
        self.assertGreaterEqual(len(seen), 4, "the keyframed position must move")
        self.scene.frame_set(8)
        self.assertNotClose(evaluated_positions(obj), self.keys(obj)["Basis"])

    def test_each_target_at_its_point_and_clamped_outside(self):
        obj = keyed_mesh()
        d = self.add()
        keys = self.keys(obj)
        for t in d.blend_targets:
            d.blend_position = tuple(t.point)
            self.assertClose(evaluated_positions(obj), keys[t.key or "Basis"], atol=1e-5,
                             msg=t.key or "base")
        # far outside beyond Smile (at (1, 0)): clamped to the hull, Smile itself
        d.blend_position = (25.0, 0.0)
        self.assertClose(evaluated_positions(obj), keys["Smile"], atol=1e-5)

    def test_one_dimensional(self):
        obj = keyed_mesh()
        d = self.add(dimensions='1D')
        self.assertEqual(d.blend_dimensions, '1D')
        np.testing.assert_allclose([t.point[0] for t in d.blend_targets], [0, 1, 2, 3])
        d.blend_position = (0.0, 5.0)       # Y is ignored in 1D
        obj.keyframe_insert(path(d, "blend_position"), index=0, frame=1)
        d.blend_position[0] = 3.0
        obj.keyframe_insert(path(d, "blend_position"), index=0, frame=13)
        for frame in (1, 5, 7, 13):
            self.scene.frame_set(frame)
            self.assertClose(evaluated_positions(obj),
                             self.expected(obj, d, tuple(d.blend_position)), atol=1e-5)
        self.scene.frame_set(7)       # x = 1.5: half Smile, half Frown
        keys = self.keys(obj)
        base = keys["Basis"]
        self.assertClose(evaluated_positions(obj),
                         base + 0.5 * (keys["Smile"] - base) + 0.5 * (keys["Frown"] - base),
                         atol=1e-5)

    def test_control_empty_moves_the_mix(self):
        obj = keyed_mesh()
        d = self.add(add_control=True)
        empty = d.blend_control
        self.assertIsNotNone(empty)
        self.assertEqual(empty.type, 'EMPTY')
        self.assertEqual(empty.parent, obj)
        self.assertTrue(empty.lock_location[2])
        empty.location = (0.3, 0.45, 0.0)
        settle()
        self.assertClose(evaluated_positions(obj), self.expected(obj, d, (0.3, 0.45)), atol=1e-5)
        # the mesh moves with its control (parented): the mix stays
        before = evaluated_positions(obj)
        obj.location = (3.0, -1.0, 2.0)
        obj.rotation_euler = (0.3, 0.2, 1.0)
        settle()
        self.assertClose(evaluated_positions(obj), before, atol=1e-5)
        # keyframed control (the property is ignored while a control is set)
        d.blend_position = (0.9, 0.0)
        empty.keyframe_insert("location", frame=1)
        empty.location = (-0.5, -0.6, 0.0)
        empty.keyframe_insert("location", frame=9)
        for frame in (1, 5, 9):
            self.scene.frame_set(frame)
            xy = (empty.location.x, empty.location.y)
            self.assertClose(evaluated_positions(obj), self.expected(obj, d, xy), atol=1e-5,
                             msg=f"frame {frame}")
        # an unparented control: its world X/Y
        bpy.ops.object.empty_add(location=(0.2, -0.1, 4.0))
        free = bpy.context.active_object
        activate(obj)
        d.blend_control = free
        settle()
        self.assertClose(evaluated_positions(obj), self.expected(obj, d, (0.2, -0.1)), atol=1e-5)
        # cleared: the property again
        d.blend_control = None
        settle()
        self.assertClose(evaluated_positions(obj), self.expected(obj, d, (0.9, 0.0)), atol=1e-5)
        # a control deleted in the UI (still referenced, in no scene) is reported
        d.blend_control = free
        for collection in list(free.users_collection):
            collection.objects.unlink(free)
        settle()
        self.assertIn("in no scene", live_module().status(obj, d))
        bpy.data.objects.remove(free)
        settle()
        self.assertIsNone(d.blend_control)
        self.assertIsNone(live_module().status(obj, d))

    def test_editing_a_target_key_reevaluates_and_nothing_else_does(self):
        obj = keyed_mesh()
        d = self.add()
        d.blend_position = (0.5, 0.1)
        settle()
        live = live_module()
        writes = []
        original = live._write

        def counting(o, coords, **kwargs):
            writes.append(o.name)
            return original(o, coords, **kwargs)

        live._write = counting
        try:
            for _ in range(3):
                live.evaluate_object(obj)
                settle()
            self.scene.frame_set(self.scene.frame_current)
            self.assertEqual(writes, [], "nothing changed: nothing is recomputed")
            kb = obj.data.shape_keys.key_blocks["Smile"]
            moved = read_key(kb)
            moved[:, 2] += 0.25
            write_key(obj, kb, moved)
            settle()
            self.assertTrue(writes, "an edited target key re-evaluates")
        finally:
            live._write = original
        self.assertClose(evaluated_positions(obj), self.expected(obj, d, (0.5, 0.1)), atol=1e-5)
        # a key that does not weigh here changes nothing visible, but the result is right
        kb = obj.data.shape_keys.key_blocks["Puff"]
        write_key(obj, kb, read_key(kb) + 0.1)
        settle()
        self.assertClose(evaluated_positions(obj), self.expected(obj, d, (0.5, 0.1)), atol=1e-5)
        # edited in Edit Mode (the active key), then back
        obj.active_shape_key_index = list(obj.data.shape_keys.key_blocks.keys()).index("Frown")
        bpy.ops.object.mode_set(mode='EDIT')
        bpy.ops.mesh.select_all(action='SELECT')
        bpy.ops.transform.translate(value=(0.0, 0.0, 0.2))
        bpy.ops.object.mode_set(mode='OBJECT')
        settle()
        self.assertClose(evaluated_positions(obj), self.expected(obj, d, (0.5, 0.1)), atol=1e-5)

    def test_stack_input_other_deformers_and_strength(self):
        gd = core("global_deform")
        obj = keyed_mesh()
        add_deformer('TWIST', twist_factor=0.8)
        d = self.add()
        d.blend_position = (0.2, 0.3)
        d.strength = 0.5
        settle()
        keys = self.keys(obj)
        base = keys["Basis"]
        blended = self.expected(obj, d, (0.2, 0.3))
        twisted = gd.twist(base, 0.8)
        self.assertClose(evaluated_positions(obj), twisted + 0.5 * (blended - base), atol=1e-5)

    def test_save_reopen_still_live(self):
        obj = keyed_mesh()
        d = self.add()
        d.blend_position = (0.0, 0.0)
        obj.keyframe_insert(path(d, "blend_position"), frame=1)
        d.blend_position = (-0.3, 0.7)
        obj.keyframe_insert(path(d, "blend_position"), frame=9)
        before = {}
        for frame in (1, 5, 9):
            self.scene.frame_set(frame)
            before[frame] = evaluated_positions(obj)
        filepath = os.path.join(tempfile.mkdtemp(), "blend_space.blend")
        bpy.ops.wm.save_as_mainfile(filepath=filepath)
        bpy.ops.wm.open_mainfile(filepath=filepath)
        obj = bpy.data.objects["Face"]
        d = obj.morph.deformers[0]
        self.assertEqual(len(d.blend_targets), 4)
        for frame in (9, 5, 1):
            bpy.context.scene.frame_set(frame)
            self.assertClose(evaluated_positions(obj), before[frame], msg=f"frame {frame}")
        # still live: edit a point
        d.blend_targets[1].point = (0.5, 0.0)
        bpy.context.scene.frame_set(5)
        self.assertClose(evaluated_positions(obj),
                         self.expected(obj, d, tuple(d.blend_position)), atol=1e-5)

    def test_undo_of_add_restores_key_values(self):
        obj = keyed_mesh(name="U", value=0.4)
        bpy.ops.ed.undo_push(message="start")
        rest = evaluated_positions(obj)
        self.add()
        obj = bpy.data.objects["U"]
        self.assertEqual([obj.data.shape_keys.key_blocks[k].value for k in KEYS], [0.0] * 3)
        self.assertEqual(bpy.ops.ed.undo(), {'FINISHED'})
        obj = bpy.data.objects["U"]
        self.assertEqual(len(obj.morph.deformers), 0)
        for k in KEYS:
            self.assertAlmostEqual(obj.data.shape_keys.key_blocks[k].value, 0.4, places=6)
        self.assertClose(evaluated_positions(obj), rest)
        bpy.ops.ed.redo()
        obj = bpy.data.objects["U"]
        self.assertEqual(obj.morph.deformers[0].kind, 'BLEND_SPACE')
        self.assertEqual(obj.data.shape_keys.key_blocks["Smile"].value, 0.0)

    def test_missing_target_key_is_reported(self):
        obj = keyed_mesh()
        d = self.add()
        d.blend_position = (0.5, 0.0)
        settle()
        live = live_module()
        shown = evaluated_positions(obj)
        # a key renamed in place is followed (like vertex groups)
        obj.data.shape_keys.key_blocks["Smile"].name = "Grin"
        settle()
        self.assertEqual(d.blend_targets[1].key, "Grin")
        self.assertIsNone(live.status(obj, d))
        self.assertClose(evaluated_positions(obj), shown)
        # a deleted key is reported; the deformer is skipped (the rest shape shows)
        obj.shape_key_remove(obj.data.shape_keys.key_blocks["Grin"])
        settle()
        message = live.status(obj, d)
        self.assertIsNotNone(message)
        self.assertIn("'Grin' not found", message)
        self.assertClose(evaluated_positions(obj), self.keys(obj)["Basis"])
        # a name typed that does not exist
        d.blend_targets[1].key = "Nothing"
        settle()
        self.assertIn("'Nothing' not found", live.status(obj, d))
        d.blend_targets[1].key = "Frown"
        settle()
        self.assertIsNone(live.status(obj, d))
        # a Morph key as a target is refused
        d.blend_targets[3].key = "Morph"
        settle()
        self.assertIn("Morph's own shape key", live.status(obj, d))

    def test_bad_setups_are_reported(self):
        obj = keyed_mesh()
        d = self.add()
        live = live_module()
        d.blend_targets[2].point = tuple(d.blend_targets[1].point)
        settle()
        self.assertIn("same point", live.status(obj, d))
        # collinear 2D targets: blended along the line, with a warning
        for i, t in enumerate(d.blend_targets):
            t.point = (float(i), float(i))
        d.blend_position = (1.5, 1.5)
        settle()
        self.assertIn("one line", live.status(obj, d))
        self.assertClose(evaluated_positions(obj), self.expected(obj, d, (1.5, 1.5)), atol=1e-5)
        # a key with a value is added twice by Blender: warned, fixed by the button
        obj.data.shape_keys.key_blocks["Frown"].value = 0.5
        settle()
        self.assertIn("second time", live.status(obj, d))
        run_undoable("zero_blend_target_keys")
        self.assertEqual(obj.data.shape_keys.key_blocks["Frown"].value, 0.0)
        settle()
        self.assertNotIn("second time", live.status(obj, d) or "")
        # fewer than two targets
        while len(d.blend_targets) > 1:
            d.blend_active_target = 0
            run_undoable("remove_blend_target")
        obj = bpy.data.objects["Face"]
        d = obj.morph.deformers[0]
        self.assertIn("at least 2 targets", live.status(obj, d))

    def test_operators_refuse_bad_input_with_reports(self):
        obj = add_grid(name="Plain")
        self.assertFalse(bpy.types.MORPH_OT_add_blend_space.poll(bpy.context))
        with self.assertRaises(RuntimeError):
            bpy.ops.morph.add_blend_space()      # poll: no shape keys
        obj = keyed_mesh()
        d = self.add()
        with self.assertRaisesRegex(RuntimeError, "no shape key 'Nope'"):
            bpy.ops.morph.add_blend_target(key="Nope")     # an error report, nothing added
        activate(obj)
        add_deformer('TWIST')
        self.assertFalse(bpy.types.MORPH_OT_add_blend_target.poll(bpy.context))
        obj.morph.active_index = 0
        self.assertTrue(bpy.types.MORPH_OT_add_blend_target.poll(bpy.context))
        self.assertEqual(len(d.blend_targets), 4)
        # only the base and one key, with the base off: a single target is refused
        single = add_grid(name="Single")
        single.shape_key_add(name="Basis")
        single.shape_key_add(name="Only")
        with self.assertRaisesRegex(RuntimeError, "at least 2 targets"):
            bpy.ops.morph.add_blend_space(include_base=False)
        self.assertEqual(len(single.morph.deformers), 0)
        self.assertEqual(bpy.ops.morph.add_blend_space(include_base=True), {'FINISHED'})
        self.assertEqual(single.morph.deformers[0].blend_dimensions, '1D')

    def test_add_and_remove_targets(self):
        obj = keyed_mesh()
        d = self.add(include_base=False)
        self.assertEqual([t.key for t in d.blend_targets], list(KEYS))
        obj.keyframe_insert(path(d.blend_targets[2], "point"), frame=1)
        run_undoable("add_blend_target")           # every key is a target: the base
        obj = bpy.data.objects["Face"]
        d = obj.morph.deformers[0]
        self.assertEqual(d.blend_targets[-1].key, "")
        self.assertEqual(tuple(d.blend_targets[-1].point), (2.0, 0.0))
        d.blend_active_target = 1
        run_undoable("remove_blend_target")
        obj = bpy.data.objects["Face"]
        d = obj.morph.deformers[0]
        self.assertEqual([t.key for t in d.blend_targets], ["Smile", "Puff", ""])
        paths = {fc.data_path for fc in addon_module("operators.animpaths").fcurve_collections(obj)[0]}
        self.assertIn("morph.deformers[0].blend_targets[1].point", paths)
        self.assertNotIn("morph.deformers[0].blend_targets[2].point", paths)
        obj.data.shape_keys.key_blocks["Frown"].value = 0.7
        bpy.ops.morph.add_blend_target(key="Frown")
        self.assertEqual(d.blend_targets[-1].key, "Frown")
        self.assertEqual(obj.data.shape_keys.key_blocks["Frown"].value, 0.0)
        d.blend_position = (0.3, 0.2)
        settle()
        self.assertClose(evaluated_positions(obj), self.expected(obj, d, (0.3, 0.2)), atol=1e-5)

    def test_duplicate_deformer_copies_targets(self):
        obj = keyed_mesh()
        d = self.add()
        d.strength = 0.5
        self.assertEqual(bpy.ops.morph.duplicate_deformer(), {'FINISHED'})
        copy = obj.morph.deformers[1]
        self.assertEqual([(t.key, tuple(t.point)) for t in copy.blend_targets],
                         [(t.key, tuple(t.point)) for t in obj.morph.deformers[0].blend_targets])

    def test_panel_and_menus_draw(self):
        from tests.blender.test_ui import Drawer, FakeContext, RecordingLayout, draw_panel
        sidebar = addon_module("panels.sidebar")
        menus = addon_module("panels.menus")
        obj = keyed_mesh()
        d = self.add()
        d.blend_position = (0.3, 0.1)
        settle()
        ctx = FakeContext(obj)
        log = draw_panel(sidebar.MORPH_PT_deformer, ctx, header=True)
        drawn = {entry[1] for entry in log if entry[0] in ("prop", "prop_search")}
        for name in ("blend_dimensions", "blend_position", "blend_control", "strength"):
            self.assertIn(name, drawn)
        self.assertIn(("template_list", "MORPH_UL_blend_targets"), log)
        self.assertIn(("operator", "morph.add_blend_target"), log)
        self.assertIn(("operator", "morph.remove_blend_target"), log)
        self.assertNotIn(("operator", "morph.zero_blend_target_keys"), log)
        labels = [entry[1] for entry in log if entry[0] == "label"]
        self.assertIn("Weights at (0.3, 0.1)", labels)
        w = self.kinds.KINDS['BLEND_SPACE'].weights(d)[0]
        shown = [f"{x:.3f}" for x in w if x > 5e-4]
        self.assertEqual([label for label in labels if label[:1].isdigit() and "." in label],
                         shown)
        obj.data.shape_keys.key_blocks["Smile"].value = 0.2
        log = draw_panel(sidebar.MORPH_PT_deformer, ctx)
        self.assertIn(("operator", "morph.zero_blend_target_keys"), log)
        for item in d.blend_targets:
            item_log = []
            sidebar.MORPH_UL_blend_targets.draw_item(None, None, RecordingLayout(item_log), d,
                                                     item, 0, d, "blend_active_target", 0)
            self.assertIn(("prop", "point"), item_log)
            self.assertIn(("prop_search", "key"), item_log)
        log = []
        menus.MORPH_MT_object.draw(Drawer(log), ctx)
        self.assertIn(("operator", "morph.add_blend_space"), log)
        log = []
        addon_module("operators.stack_ops").MORPH_MT_add_deformer.draw(Drawer(log), None)
        self.assertIn(("operator", "morph.add_blend_space"), log)


if __name__ == "__main__":
    unittest.main()
