# SPDX-License-Identifier: GPL-3.0-or-later
"""A long polyline binding runs in a worker thread with progress, and Esc puts the
deformer back as it was (issue 12, bounded time). The modal code is driven here with a
stand-in window context (background mode has no event loop)."""

import time

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_grid, addon_module, core, evaluated_positions, settle,
)


class Recorder:
    def __init__(self):
        self.calls = []

    def __getattr__(self, name):
        def record(*args, **kwargs):
            self.calls.append(name)
            return object()
        return record


class FakeContext:
    def __init__(self, obj):
        self.object = self.active_object = obj
        self.window = object()
        self.window_manager = Recorder()
        self.workspace = Recorder()
        self.scene = bpy.context.scene


class Event:
    def __init__(self, kind):
        self.type = kind


def fake_operator(cls):
    reports = []

    class Fake:
        invoke = cls.invoke
        execute = cls.execute
        _start_worker = cls._start_worker
        modal = cls.modal
        finish_worker = cls.finish_worker

        def report(self, level, message):
            reports.append((sorted(level)[0], message))

    return Fake(), reports


class TestLongBind(MorphTestCase):

    def setUp(self):
        super().setUp()
        self.obj = add_grid(x=30, y=10, size=2.0)
        activate(self.obj)
        assert bpy.ops.morph.add_polyline(source='LINE', points=6) == {'FINISHED'}
        self.d = self.obj.morph.active
        self.curve = self.d.curve_object
        self.polyline_kind = addon_module("operators.kinds.polyline")
        self.stack_ops = addon_module("operators.stack_ops")
        self.saved = self.polyline_kind.LONG_BIND_WORK
        self.polyline_kind.LONG_BIND_WORK = -1          # every binding counts as long
        self.addCleanup(setattr, self.polyline_kind, "LONG_BIND_WORK", self.saved)

    def run_modal(self, op, ctx, esc=False, limit=30.0):
        start = time.monotonic()
        result = op.invoke(ctx, Event('NONE'))
        self.assertEqual(result, {'RUNNING_MODAL'})
        while result == {'RUNNING_MODAL'}:
            self.assertLess(time.monotonic() - start, limit)
            result = op.modal(ctx, Event('ESC' if esc else 'TIMER'))
            time.sleep(0.01)
        return result

    def test_worker_binds_with_progress(self):
        from tests.blender.support import rest_positions
        rest = rest_positions(self.obj)
        self.curve.data.splines[0].points[2].co.y += 0.4      # then Bind to it as it is
        settle()
        op, reports = fake_operator(self.stack_ops.MORPH_OT_bind_deformer)
        ctx = FakeContext(self.obj)
        self.assertEqual(self.run_modal(op, ctx), {'FINISHED'})
        self.assertIn("progress_begin", ctx.window_manager.calls)
        self.assertIn("progress_end", ctx.window_manager.calls)
        self.assertEqual(reports[-1][0], 'INFO')
        self.assertEqual(self.d.status, "")
        self.assertClose(evaluated_positions(self.obj), rest, atol=1e-5)   # bound: at rest
        self.curve.data.splines[0].points[2].co.y -= 0.4
        settle()
        self.assertNotClose(evaluated_positions(self.obj), rest)

    def test_escape_restores_the_state_before(self):
        core_polyline = core("polyline")
        real = core_polyline.bind

        def slow(points, rest, progress=None):
            for i in range(200):
                if progress is not None:
                    progress(i / 200)
                time.sleep(0.01)
            return real(points, rest)

        self.stack_ops.polyline_core.bind = slow
        self.addCleanup(setattr, self.stack_ops.polyline_core, "bind", real)
        self.curve.data.splines[0].points[2].co.y += 0.4      # deformed, as bound at setup
        settle()
        deformed = evaluated_positions(self.obj)
        before = (self.d.bound_vertex_count, self.d.polyline_curve,
                  [tuple(p.co) for p in self.d.polyline_rest])
        op, reports = fake_operator(self.stack_ops.MORPH_OT_bind_deformer)
        ctx = FakeContext(self.obj)
        self.assertEqual(self.run_modal(op, ctx, esc=True), {'CANCELLED'})
        self.assertEqual((self.d.bound_vertex_count, self.d.polyline_curve,
                          [tuple(p.co) for p in self.d.polyline_rest]), before)
        self.assertIn("cancelled", reports[-1][1])
        settle()
        self.assertClose(evaluated_positions(self.obj), deformed, atol=1e-6)
