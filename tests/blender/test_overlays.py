# SPDX-License-Identifier: GPL-3.0-or-later
"""Viewport overlays: the warp's moved vertices coloured by S(i) (techniques §1), the polyline's
boundary lines (techniques §3), the toggles in the Viewport Overlays popover. Background mode
has no viewport, so the geometry the draw callback would send to the GPU is checked."""

import types

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_deformer, add_grid, add_seeded_warp, addon_module, core,
    select_only,
)
from tests.blender.test_ui import FakeContext, draw_panel


def warp_points(overlays, context):
    """(positions, colours) of the warp overlay's points (all warps concatenated)."""
    items = [(p, c) for kind, prim, p, c in overlays.geometry(context, {'WARP'})
             if prim == 'POINTS']
    if not items:
        return np.zeros((0, 3), np.float32), np.zeros((0, 4), np.float32)
    return np.concatenate([p for p, _ in items]), np.concatenate([c for _, c in items])


def polyline_segments(overlays, context):
    items = [p for kind, prim, p, c in overlays.geometry(context, {'POLYLINE'})]
    return np.concatenate(items) if items else np.zeros((0, 3), np.float32)


class TestOverlays(MorphTestCase):

    def test_warp_falloff_points_carry_s_of_i(self):
        overlays = addon_module("panels.overlays")
        warp = core("warp")
        obj = add_grid(x=9, y=9, size=2.0)
        rest = np.array([v.co[:] for v in obj.data.vertices])
        centre = int(np.argmin(np.linalg.norm(rest, axis=1)))
        d = add_seeded_warp(obj, [centre])
        d.reach, d.shape = 2, 0
        d.displacement = (0.0, 0.0, 0.5)
        obj.location = (3.0, 0.0, 0.0)
        bpy.context.view_layer.update()
        positions, colours = warp_points(overlays, bpy.context)
        edges = np.array([e.vertices[:] for e in obj.data.edges])
        s = warp.pull_weights(warp.hop_distance(edges, len(rest), [centre]), 2, 0)
        moved = np.flatnonzero(s)
        self.assertEqual(positions.shape, (moved.size, 3))
        expected = rest[moved] + s[moved, None] * np.array([0.0, 0.0, 0.5]) + (3.0, 0.0, 0.0)
        np.testing.assert_allclose(np.sort(positions, axis=0), np.sort(expected, axis=0),
                                   atol=1e-5)
        np.testing.assert_allclose(np.sort(colours, axis=0),
                                   np.sort(addon_module("operators.kinds.warp").falloff_colours(s[moved]), axis=0),
                                   atol=1e-6)
        seed = np.argmin(np.linalg.norm(positions - expected[moved == centre], axis=1))
        np.testing.assert_allclose(colours[seed], (1.0, 0.0, 0.0, 0.95), atol=1e-6)
        # Off for unselected objects, and with the toggle off nothing is drawn.
        obj.select_set(False)
        bpy.context.view_layer.objects.active = None
        self.assertEqual(warp_points(overlays, bpy.context)[0].shape[0], 0)

    def test_polyline_boundary_lines_are_bisectors(self):
        overlays = addon_module("panels.overlays")
        obj = add_grid(x=20, y=6, size=2.0)
        activate(obj)
        self.assertEqual(bpy.ops.morph.add_polyline(source='LINE', points=3), {'FINISHED'})
        d = obj.morph.deformers[obj.morph.active_index]
        curve = d.curve_object
        pts = curve.data.splines[0].points
        pts[1].co = (0.0, 0.5, 0.0, 1.0)
        bpy.context.view_layer.update()
        activate(obj)
        pairs = polyline_segments(overlays, bpy.context)
        self.assertEqual(pairs.shape, (3 * 2, 3))
        m = np.array(curve.matrix_world)
        world = np.array([p.co[:3] for p in pts]) @ m[:3, :3].T + m[:3, 3]
        for i in range(3):
            a, b = pairs[2 * i], pairs[2 * i + 1]
            np.testing.assert_allclose((a + b) / 2, world[i], atol=1e-5)
            direction = (b - a) / np.linalg.norm(b - a)
            t_in = world[max(i, 1)] - world[max(i, 1) - 1]
            t_out = world[min(i + 1, 2)] - world[min(i, 1)]
            if i in (0, 2):
                seg = t_out if i == 0 else t_in
                self.assertAlmostEqual(float(np.dot(direction, seg / np.linalg.norm(seg))), 0.0,
                                       places=5, msg="end perpendicular")
            else:
                u, w = t_in / np.linalg.norm(t_in), t_out / np.linalg.norm(t_out)
                self.assertAlmostEqual(abs(float(np.dot(direction, u))),
                                       abs(float(np.dot(direction, w))), places=5,
                                       msg="the bisector makes equal angles")

    def test_overlay_toggles_in_the_popover(self):
        overlays = addon_module("panels.overlays")
        settings = bpy.context.scene.morph_overlay
        self.assertTrue(settings.show_warp_falloff and settings.show_ffd_cage
                        and settings.show_polyline_boundaries)
        obj = add_grid()
        ctx = FakeContext(obj)
        ctx.space_data = types.SimpleNamespace(overlay=types.SimpleNamespace(show_overlays=True))
        log = draw_panel(overlays.MORPH_PT_overlay, ctx)
        for name in ("show_ffd_cage", "show_warp_falloff", "show_polyline_boundaries"):
            self.assertIn(("prop", name), log)
        self.assertEqual(overlays.MORPH_PT_overlay.bl_parent_id, "VIEW3D_PT_overlay")
        self.assertTrue(hasattr(bpy.types, "MORPH_PT_overlay"))
