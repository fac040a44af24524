# SPDX-License-Identifier: GPL-3.0-or-later
"""Work whose inputs did not change is skipped per deformer (issue 15): in a stack, a
deformer whose settings and input are unchanged gives its last output again, and the
result is always what a full evaluation gives."""

import unittest

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, add_cylinder, add_deformer, add_grid, add_seeded_warp, addon_module,
    evaluated_positions, live, path, rest_positions, select_only,
)


class TestPerDeformerReuse(MorphTestCase):

    def setUp(self):
        super().setUp()
        self.kinds = addon_module("operators.kinds")
        self.calls = {}
        self.saved = {}
        for kind_id in ('TWIST', 'TAPER', 'BEND'):
            kind = self.kinds.KINDS[kind_id]
            original = type(kind).deform
            self.saved[kind_id] = kind

            def counting(this, d, co, ctx, _id=kind_id, _original=original):
                self.calls[_id] = self.calls.get(_id, 0) + 1
                return _original(this, d, co, ctx)

            kind.deform = counting.__get__(kind)
            self.addCleanup(delattr, kind, "deform")

    def full(self, obj):
        """The stack evaluated from scratch (every deformer, no kept output)."""
        live().evaluate_object(obj, force=True)
        return evaluated_positions(obj)

    def test_an_animated_last_deformer_reevaluates_only_itself(self):
        obj = add_cylinder(vertices=16, depth=2.0)
        add_deformer('TWIST', twist_factor=0.7)
        add_deformer('BEND', bend_rate=0.2)
        taper = add_deformer('TAPER', axis='Z')
        for frame, value in ((1, 1.0), (20, 0.2)):
            taper.end_scale = value
            obj.keyframe_insert(taper.path_from_id("end_scale"), frame=frame)
        self.scene.frame_set(2)
        self.calls.clear()
        for frame in (3, 4, 5, 6):
            self.scene.frame_set(frame)
            shown = evaluated_positions(obj)
            self.assertEqual(self.calls.pop('TAPER', 0), 1, f"frame {frame}: taper once")
            self.assertEqual(self.calls, {}, f"frame {frame}: twist and bend kept")
            np.testing.assert_array_equal(shown, self.full(obj), f"frame {frame}")
            self.calls.clear()

    def test_a_changed_first_deformer_reevaluates_everything_after_it(self):
        obj = add_cylinder(vertices=16, depth=2.0)
        twist = add_deformer('TWIST', twist_factor=0.7)
        add_deformer('BEND', bend_rate=0.2)
        add_deformer('TAPER', axis='Z')
        live().evaluate_object(obj)
        self.calls.clear()
        twist.twist_factor = 1.3          # its update callback evaluates the stack
        self.assertEqual(self.calls, {'TWIST': 1, 'BEND': 1, 'TAPER': 1})
        shown = evaluated_positions(obj)
        np.testing.assert_array_equal(shown, self.full(obj))
        # only the middle one changes: the first is kept, the other two run
        self.calls.clear()
        obj.morph.deformers[1].bend_rate = 0.4
        self.assertEqual(self.calls, {'BEND': 1, 'TAPER': 1})
        np.testing.assert_array_equal(evaluated_positions(obj), self.full(obj))

    def test_a_changed_rest_shape_reevaluates_everything(self):
        obj = add_cylinder(vertices=16, depth=2.0)
        add_deformer('TWIST', twist_factor=0.7)
        add_deformer('TAPER', axis='Z')
        live().evaluate_object(obj)
        self.calls.clear()
        co = np.empty(len(obj.data.vertices) * 3, np.float32)
        obj.data.vertices.foreach_get("co", co)
        co[2::3] *= 1.5
        obj.data.vertices.foreach_set("co", co)
        obj.data.update()
        live().touch(obj)
        live().evaluate_object(obj)
        self.assertEqual(self.calls, {'TWIST': 1, 'TAPER': 1})
        np.testing.assert_array_equal(evaluated_positions(obj), self.full(obj))

    def test_reordering_reevaluates(self):
        obj = add_cylinder(vertices=16, depth=2.0)
        add_deformer('TWIST', twist_factor=0.7)
        add_deformer('TAPER', axis='Z')
        live().evaluate_object(obj)
        self.calls.clear()
        obj.morph.deformers.move(1, 0)
        live().evaluate_object(obj)
        self.assertEqual(self.calls, {'TWIST': 1, 'TAPER': 1})
        np.testing.assert_array_equal(evaluated_positions(obj), self.full(obj))


def kept_across_frames(case, obj, uid, kind, want, frames=(2, 3, 4, 5)):
    """Play ``frames``: deformer ``uid``'s binding is a ``kind``, the same one in every frame
    (kept, not made again), and the shown points are ``want()`` (its result, to 1e-6).
    Returns the binding."""
    cache = live().cache_of(obj)
    kept = None
    for frame in frames:
        case.scene.frame_set(frame)
        shown = evaluated_positions(obj)
        binding = cache.bindings[uid][2]
        case.assertIsInstance(binding, kind)
        if kept is not None:
            case.assertIs(binding, kept, f"frame {frame}: kept, not made again")
        kept = binding
        case.assertClose(shown, want(), atol=1e-6, msg=f"frame {frame}")
    return kept


def streamed_then_bound(case, obj, uid, compare, frames=(2, 3, 4, 5, 6)):
    """Play ``frames`` while deformer ``uid``'s input changes every frame: from the third
    frame on nothing is kept for it (no binding); then show each frame again evaluated with
    a binding (forced: kept) and ``compare(streamed, bound, message)`` the two."""
    cache = live().cache_of(obj)
    shown = []
    for frame in frames:
        case.scene.frame_set(frame)
        shown.append(evaluated_positions(obj))
        if frame >= frames[2]:
            case.assertNotIn(uid, cache.bindings, f"frame {frame}: nothing kept")
            case.assertGreaterEqual(cache.rebinds[uid], 2)
    for frame, streamed in zip(frames, shown):
        case.scene.frame_set(frame)
        live().evaluate_object(obj, force=True)
        case.assertIn(uid, cache.bindings)
        compare(streamed, evaluated_positions(obj), f"frame {frame}")
    case.assertNotClose(shown[0], shown[-1], msg="the frames differ")


class TestFFDStreaming(MorphTestCase):
    """An FFD whose input or lattice placement changes every frame is evaluated block by
    block without keeping a binding (``ffd.apply``); the result is the bound one's."""

    def setup_stack(self, moving_lattice):
        obj = add_cylinder(vertices=24, depth=2.0)
        bpy.ops.object.select_all(action='DESELECT')
        obj.select_set(True)
        bpy.context.view_layer.objects.active = obj
        if not moving_lattice:
            twist = add_deformer('TWIST', twist_factor=0.0)
            for frame, value in ((1, 0.0), (10, 1.5)):
                twist.twist_factor = value
                obj.keyframe_insert(twist.path_from_id("twist_factor"), frame=frame)
        self.assertEqual(bpy.ops.morph.add_ffd(resolution=(3, 3, 3)), {'FINISHED'})
        d = obj.morph.deformers[obj.morph.active_index]
        lat = d.lattice_object
        lat.data.points[13].co_deform = (0.4, 0.3, 0.6)
        if moving_lattice:
            for frame, x in ((1, 0.0), (10, 0.6)):
                lat.location.x = x
                lat.keyframe_insert("location", index=0, frame=frame)
        bpy.context.view_layer.objects.active = obj
        return obj, d

    def check_frames(self, obj, d):
        cache = live().cache_of(obj)
        streamed_then_bound(self, obj, d.uid, lambda streamed, bound, msg: self.assertClose(
            streamed, bound, atol=2e-6, msg=msg))
        # after the animation the inputs stop changing: the next change (a lattice point
        # edited) binds, and the binding is kept from then on
        for frame in (12, 13):
            self.scene.frame_set(frame)
        lat = d.lattice_object
        lat.data.points[13].co_deform = (0.5, 0.3, 0.6)
        live().evaluate_object(obj)
        self.assertIn(d.uid, cache.bindings)
        binding = cache.bindings[d.uid][2]
        lat.data.points[13].co_deform = (0.6, 0.3, 0.6)
        live().evaluate_object(obj)
        self.assertIs(cache.bindings[d.uid][2], binding, "kept, not made again")

    def test_after_an_animated_deformer(self):
        self.check_frames(*self.setup_stack(moving_lattice=False))

    def test_moving_lattice(self):
        self.check_frames(*self.setup_stack(moving_lattice=True))

    def play_sliding(self, obj, d, expect_sliding, frames=(2, 3, 4, 5, 6, 7)):
        """Play ``frames`` of a lattice moving relative to the object: from the third
        streamed frame on a translated lattice is evaluated through one kept
        ``ffd.SlidingFFD`` (a lattice whose edges change never makes one); then each frame
        again with a binding (forced): the same points."""
        ffd = addon_module("morph_addon.ffd")
        slot = (addon_module("operators.kinds.ffd").SLIDING, d.uid)
        cache = live().cache_of(obj)
        calls = []
        original = ffd.SlidingFFD.deform

        def counting(this, *args, **kwargs):
            calls.append(this)
            return original(this, *args, **kwargs)

        ffd.SlidingFFD.deform = counting
        self.addCleanup(setattr, ffd.SlidingFFD, "deform", original)
        shown, made = [], []
        for frame in frames:
            calls.clear()
            self.scene.frame_set(frame)
            shown.append(evaluated_positions(obj))
            entry = cache.bound.get(slot)
            if frame >= frames[3]:
                self.assertIsNotNone(entry, f"frame {frame}")
                self.assertNotIn(d.uid, cache.bindings, f"frame {frame}: streamed")
                if expect_sliding:
                    self.assertIsInstance(entry[2], ffd.SlidingFFD, f"frame {frame}")
                    self.assertEqual(calls, [entry[2]], f"frame {frame}: deformed through it")
                    made.append(entry[2])
                else:
                    self.assertFalse(entry[2], f"frame {frame}: none made")
                    self.assertEqual(calls, [], f"frame {frame}")
        if expect_sliding:
            self.assertTrue(all(m is made[0] for m in made), "made once, then kept")
        for frame, streamed in zip(frames, shown):
            self.scene.frame_set(frame)
            live().evaluate_object(obj, force=True)
            self.assertIn(d.uid, cache.bindings)
            self.assertClose(streamed, evaluated_positions(obj), atol=2e-6,
                             msg=f"frame {frame}")
        self.assertNotIn(slot, cache.bound, "a binding drops it")
        self.assertNotClose(shown[0], shown[-1], msg="the frames differ")

    def test_translated_lattice_slides(self):
        obj, d = self.setup_stack(moving_lattice=True)
        self.play_sliding(obj, d, expect_sliding=True)

    def test_translated_lattice_with_falloff_slides_in_world_space(self):
        obj, d = self.setup_stack(moving_lattice=True)
        d.ffd_outside = 'FALLOFF'
        d.ffd_falloff = 0.7
        obj.rotation_euler = (0.3, 0.0, 0.4)       # world space is not the object's
        self.play_sliding(obj, d, expect_sliding=True)

    def test_falloff_with_a_moving_object_does_not_slide(self):
        # in world space the points move with the object: nothing to keep
        obj, d = self.setup_stack(moving_lattice=True)
        d.ffd_outside = 'FALLOFF'
        d.ffd_falloff = 0.7
        for frame, angle in ((1, 0.0), (10, 0.5)):
            obj.rotation_euler.z = angle
            obj.keyframe_insert("rotation_euler", index=2, frame=frame)
        self.play_sliding(obj, d, expect_sliding=False)

    def test_over_the_memory_budget_does_not_slide(self):
        # (the budget itself stays: the bindings of this small mesh must fit it)
        budget = addon_module("operators.budget")
        ffd = addon_module("morph_addon.ffd")
        saved = ffd.sliding_bytes
        ffd.sliding_bytes = lambda *args: budget.MEMORY_BUDGET + 1
        self.addCleanup(setattr, ffd, "sliding_bytes", saved)
        obj, d = self.setup_stack(moving_lattice=True)
        self.play_sliding(obj, d, expect_sliding=False)

    def test_rotating_lattice_does_not_slide(self):
        obj, d = self.setup_stack(moving_lattice=False)
        lat = d.lattice_object
        obj.morph.deformers.remove(0)               # the FFD alone, its lattice turning
        d = obj.morph.deformers[0]
        for frame, angle in ((1, 0.0), (10, 0.8)):
            lat.rotation_euler.z = angle
            lat.keyframe_insert("rotation_euler", index=2, frame=frame)
        self.play_sliding(obj, d, expect_sliding=False)


class TestGlobalBinding(MorphTestCase):
    """Taper, twist and bend keep the core's ``global_deform.Binding`` of their input while
    it holds the same points (the rest shape), and use the core's functions when it changes
    every frame: the same result either way."""

    def animate(self, obj, d, prop, values):
        for frame, value in zip((1, 10), values):
            setattr(d, prop, value)
            obj.keyframe_insert(d.path_from_id(prop), frame=frame)

    def test_kept_on_the_rest_shape(self):
        gd = addon_module("morph_addon.global_deform")
        obj = add_cylinder(vertices=16, depth=2.0)
        d = add_deformer('TWIST', twist_factor=0.0)
        self.animate(obj, d, "twist_factor", (0.0, 2.0))
        cache = live().cache_of(obj)
        kept_across_frames(self, obj, d.uid, gd.Binding,
                           lambda: gd.twist(cache.rest32, d.twist_factor, axis=2))

    def test_after_an_animated_deformer(self):
        obj = add_cylinder(vertices=16, depth=2.0)
        bend = add_deformer('BEND', bend_rate=0.0)
        self.animate(obj, bend, "bend_rate", (0.0, 0.6))
        taper = add_deformer('TAPER', axis='Z', end_scale=0.4)
        streamed_then_bound(self, obj, taper.uid, np.testing.assert_array_equal)



class TestWarpPull(MorphTestCase):
    """A warp animated through its displacement keeps the core's ``warp.Pull`` of its input
    and weights (validated once) while they stay; new seeds make a new one; an input that
    changes every frame is pulled directly (nothing kept). The result is the core's pull."""

    def warp_on_grid(self, seed, twist_first=False):
        obj = add_grid(x=11, y=11, size=2.0)
        if twist_first:         # an animated deformer before the warp (about X: the grid
            twist = add_deformer('TWIST', axis='X', twist_factor=0.0)      # lies in XY)
            for frame, value in ((1, 0.0), (10, 1.5)):
                twist.twist_factor = value
                obj.keyframe_insert(path(twist, "twist_factor"), frame=frame)
        d = add_seeded_warp(obj, [seed])
        d.reach, d.shape = 3, 1
        for frame, value in ((1, (0.0, 0.0, 0.0)), (10, (0.2, 0.0, 1.0))):
            d.displacement = value
            obj.keyframe_insert(path(d, "displacement"), frame=frame)
        return obj, d

    def test_kept_while_the_weights_stay(self):
        warp = addon_module("morph_addon.warp")
        obj, d = self.warp_on_grid(60)
        rest = rest_positions(obj)
        edges = np.array([e.vertices[:] for e in obj.data.edges])
        cache = live().cache_of(obj)
        kept = kept_across_frames(self, obj, d.uid, warp.Pull, lambda: warp.pull(
            rest, edges, [60], np.array(d.displacement), 3, 1))
        # other seeds: other weights, a new Pull (the kept one is not used for them)
        select_only(obj, [12])
        bpy.ops.object.mode_set(mode='EDIT')
        self.assertEqual(bpy.ops.morph.warp_assign_seeds(), {'FINISHED'})
        bpy.ops.object.mode_set(mode='OBJECT')
        self.scene.frame_set(6)
        shown = evaluated_positions(obj)
        self.assertIsNot(cache.bindings[d.uid][2], kept)
        seeds = np.flatnonzero(live().cache_of(obj).group(obj, d.seed_group) > 0.0)
        self.assertEqual(seeds.tolist(), [12])
        want = warp.pull(rest, edges, seeds, np.array(d.displacement), 3, 1)
        self.assertClose(shown, want, atol=1e-6)
        # a reach keyframed too: new weights every frame, each frame right
        d.reach = 2
        obj.keyframe_insert(path(d, "reach"), frame=6)
        d.reach = 5
        obj.keyframe_insert(path(d, "reach"), frame=9)
        for frame in (7, 8, 9):
            self.scene.frame_set(frame)
            want = warp.pull(rest, edges, seeds, np.array(d.displacement), d.reach, 1)
            self.assertClose(evaluated_positions(obj), want, atol=1e-6, msg=f"frame {frame}")

    def test_over_the_memory_budget_nothing_is_kept(self):
        warp = addon_module("morph_addon.warp")
        budget = addon_module("operators.budget")
        obj, d = self.warp_on_grid(60)
        rest = rest_positions(obj)
        edges = np.array([e.vertices[:] for e in obj.data.edges])
        cache = live().cache_of(obj)
        cache.drop_bindings()
        saved = budget.MEMORY_BUDGET
        budget.MEMORY_BUDGET = 1000         # below this small mesh's Pull
        self.addCleanup(setattr, budget, "MEMORY_BUDGET", saved)
        for frame in (2, 3, 4):
            self.scene.frame_set(frame)
            self.assertNotIn(d.uid, cache.bindings, f"frame {frame}")
            want = warp.pull(rest, edges, [60], np.array(d.displacement), 3, 1)
            self.assertClose(evaluated_positions(obj), want, atol=1e-6, msg=f"frame {frame}")

    def test_after_an_animated_deformer(self):
        obj, d = self.warp_on_grid(60, twist_first=True)
        self.assertEqual([x.kind for x in obj.morph.deformers], ['TWIST', 'WARP'])
        streamed_then_bound(self, obj, d.uid, np.testing.assert_array_equal)



class TestSamePoints(MorphTestCase):
    """``live._same_points`` (is a kept binding's input still the input?) is
    ``np.array_equal``: a sample of rows tells most changed arrays apart first, a change
    outside the sample is still seen; ``streams`` keeps an equal new array, so the binding
    that follows compares by identity."""

    def test_equality(self):
        same = live()._same_points
        rng = np.random.default_rng(3)
        a = rng.random((5000, 3)).astype(np.float32)
        self.assertTrue(same(a, a))
        self.assertTrue(same(a, a.copy()))
        for row in (0, 1, 4999, 2500, 77):          # sampled rows and rows between them
            b = a.copy()
            b[row, 1] += 1.0
            self.assertFalse(same(a, b), f"row {row}")
        self.assertFalse(same(a, a[:4999]))
        z = np.zeros((100, 3))
        self.assertTrue(same(z, -z))                 # values, as np.array_equal
        self.assertTrue(same(a[:3], a[:3].copy()))   # small arrays: compared whole
        self.assertFalse(same(a[:3], a[1:4]))

    def test_streams_keeps_an_equal_new_array(self):
        cache = live().ObjectCache()
        co = np.random.default_rng(4).random((300, 3)).astype(np.float32)
        made = cache.binding("u", co, "key", lambda: "binding")
        self.assertEqual(made, "binding")
        again = co.copy()
        self.assertFalse(cache.streams("u", again, "key"))
        self.assertIs(cache.bindings["u"][1], again)
        self.assertEqual(cache.binding("u", again, "key", lambda: self.fail("rebound")),
                         "binding")


if __name__ == "__main__":
    unittest.main()
