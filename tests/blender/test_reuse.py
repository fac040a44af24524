# SPDX-License-Identifier: GPL-3.0-or-later
"""Work whose inputs did not change is skipped per deformer (issue 15): in a stack, a
deformer whose settings and input are unchanged gives its last output again, and the
result is always what a full evaluation gives."""

import unittest

import numpy as np

from tests.blender.support import (
    MorphTestCase, add_cylinder, add_deformer, addon_module, evaluated_positions, live,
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


if __name__ == "__main__":
    unittest.main()
