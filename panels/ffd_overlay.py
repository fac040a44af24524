# SPDX-License-Identifier: GPL-3.0-or-later
"""Viewport overlay: the FFD lattices' Bezier-deformed cages.

Blender draws a lattice with its own interpolation; Morph's FFD is the Bernstein
map of SPEC 5, which differs, so the true deformed iso-lines are drawn on top (a
child lattice of a hierarchy is drawn moved by its parent, as it acts)."""

import bpy
import numpy as np

from ..operators import kinds, lattice as lattices

_handle = None
COLOR = (1.0, 0.55, 0.1, 0.9)
CHILD_COLOR = (0.2, 0.8, 1.0, 0.9)


def cage_segments(context):
    """(segments (K, 3) as line pairs, colour) for every visible FFD of visible meshes."""
    depsgraph = context.evaluated_depsgraph_get()
    out = []
    for obj in context.visible_objects:
        if obj.type != 'MESH':
            continue
        ffds = [d for d in obj.morph.deformers if d.kind == 'FFD' and d.enabled
                and d.show_viewport and d.lattice_object is not None]
        for d in ffds:
            try:
                _, _, _, _, control = kinds.KINDS['FFD'].tool(d, depsgraph)
                lines = lattices.cage_lines(control)
                if d.ffd_parent is not None:
                    lines = _through_parent(lines, d.ffd_parent, depsgraph)
            except (kinds.DeformerError, lattices.LatticeError, ValueError):
                continue
            pairs = np.stack([lines[:, :-1], lines[:, 1:]], axis=2).reshape(-1, 3)
            out.append((pairs.astype(np.float32), CHILD_COLOR if d.ffd_parent else COLOR))
    return out


def _through_parent(lines, parent, depsgraph):
    from ..morph_addon import ffd
    matrix, points, data = lattices.state(parent, depsgraph)
    origin, s, t, u = lattices.frame(matrix, data)
    flat = lines.reshape(-1, 3)
    binding = ffd.FFD(flat, origin, s, t, u, tuple(n - 1 for n in points.shape[:3]))
    return binding.deform(lattices.to_world(matrix, points)).reshape(lines.shape)


def draw():
    context = bpy.context
    space = context.space_data
    if space is None or not getattr(space.overlay, "show_overlays", True):
        return
    import gpu
    from gpu_extras.batch import batch_for_shader
    shader = gpu.shader.from_builtin('UNIFORM_COLOR')
    gpu.state.blend_set('ALPHA')
    gpu.state.line_width_set(2.0)
    for segments, color in cage_segments(context):
        batch = batch_for_shader(shader, 'LINES', {"pos": segments})
        shader.uniform_float("color", color)
        batch.draw(shader)
    gpu.state.line_width_set(1.0)
    gpu.state.blend_set('NONE')


def register():
    global _handle
    if _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(draw, (), 'WINDOW', 'POST_VIEW')


def unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, 'WINDOW')
        _handle = None
