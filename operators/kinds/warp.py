# SPDX-License-Identifier: GPL-3.0-or-later
"""Warp (techniques §1): seed vertices move by D, a vertex i edges away by S(i) D with
S(i) = 1 - (i/(n+1))^(k+1) (k >= 0), (1 - i/(n+1))^(1-k) (k < 0). The distances i are
computed once per seeds/metric/rest shape and kept in the object's cache, with the
weights and a ``warp.Pull`` of the input and weights (kept while they stay); only the
pull is redone when D changes."""

import itertools

import numpy as np
from bpy.props import EnumProperty, FloatVectorProperty, IntProperty, StringProperty

from ...morph_addon import warp
from .. import budget
from ..common import read_positions
from .base import (DeformerError, Kind, core, rebind_and_reevaluate, reevaluate,
                   selected_meshes)

# Serial numbers of the weights made (a kept warp.Pull is of the weights with its serial).
_WEIGHTS_SERIAL = itertools.count()


def falloff_colours(s):
    """RGBA per S value: 1 red, 0.5 yellow-green, towards 0 blue."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    r = np.clip(2.0 * s, 0.0, 1.0)
    g = 1.0 - np.abs(2.0 * s - 1.0)
    b = np.clip(1.0 - 2.0 * s, 0.0, 1.0)
    return np.stack((r, g, b, np.full_like(s, 0.95)), axis=1)


class Warp(Kind):
    id = 'WARP'
    number = 4
    label = "Warp"
    icon = 'MOD_WARP'
    description = "Seeds move by D, vertices i edges away by S(i) D (techniques §1)"
    params = ('seed_group', 'displacement', 'reach', 'shape', 'metric')
    needs_binding = True
    finite_output = True        # warp.displace refuses a non-finite result
    overlay_toggle = ("show_warp_falloff", "Warp Falloff",
                      "Colour the vertices a warp moves by their S(i) on selected objects "
                      "(red: the seed, blue: the edge of the reach)")
    properties = {
        "seed_group": StringProperty(
            name="Seeds", description="Vertex group holding the seed vertices (weight > 0)",
            update=rebind_and_reevaluate,
        ),
        "displacement": FloatVectorProperty(
            name="Displacement", description="D: how far the seeds move (in the frame's space)",
            size=3, default=(0.0, 0.0, 0.0), subtype='TRANSLATION', update=reevaluate,
        ),
        "reach": IntProperty(
            name="Reach (n)", description="n: vertices up to n edges from a seed move",
            default=3, min=0, soft_max=50, update=reevaluate,
        ),
        "shape": IntProperty(
            name="Shape (k)",
            description="k: 0 linear, k < 0 more elastic, k > 0 more rigid falloff",
            default=0, soft_min=-10, soft_max=10, update=reevaluate,
        ),
        "metric": EnumProperty(
            name="Distance",
            description="How the distance i to the seeds is measured",
            items=(
                ('HOPS', "Edges (Hops)", "Minimum number of edges to a seed (the seed's method)"),
                ('GEODESIC', "Edge Length",
                 "Shortest path along edges, in units of the mean edge length"),
                ('EUCLIDEAN', "Euclidean",
                 "Straight-line distance, in units of the mean edge length"),
            ),
            default='HOPS', update=rebind_and_reevaluate,
        ),
    }

    @staticmethod
    def factor(ctx, d):
        """``(S per vertex, indices of the vertices it moves, serial)`` for the deformer's
        seeds, n and k, cached: hop counts depend on topology only, the other metrics on the
        rest positions too. ``serial`` is new whenever the weights are made again."""
        cache = ctx.cache
        dkey = (d.seed_group, d.metric, None if d.metric == 'HOPS' else cache.rest_version)
        entry = cache.derived.get(("warp distance", d.uid))
        if entry is None or entry[0] != dkey:
            seeds = np.flatnonzero(cache.group(ctx.obj, d.seed_group) > 0.0)
            if seeds.size == 0:
                raise DeformerError(f"vertex group '{d.seed_group}' has no vertices")
            distance = core(warp.distance, cache.rest, cache.mesh_edges(ctx.obj.data), seeds,
                            metric=d.metric)
            entry = (dkey, distance)
            cache.derived[("warp distance", d.uid)] = entry
        wkey = (dkey, d.reach, d.shape)
        cached = cache.derived.get(("warp weights", d.uid))
        if cached is None or cached[0] != wkey:
            factor = core(warp.pull_weights, entry[1], d.reach, d.shape)
            cached = (wkey, factor, np.flatnonzero(factor), next(_WEIGHTS_SERIAL))
            cache.derived[("warp weights", d.uid)] = cached
        return cached[1], cached[2], cached[3]

    def deform(self, d, co, ctx):
        if not d.seed_group:
            raise DeformerError("no seed vertices (select vertices in Edit Mode "
                                "and press Assign Seeds)")
        factor, moving, serial = self.factor(ctx, d)
        disp = np.asarray(d.displacement, dtype=np.float64)
        if not np.all(np.isfinite(disp)):
            raise DeformerError("displacement is not finite")
        # Only the vertices within reach move (S(i) = 0 beyond n): update just those.
        # With fixed input and weights (the displacement animated), through a warp.Pull of
        # them kept between frames (validated once); an input that changes every frame (an
        # animated deformer before this one) is pulled directly, nothing kept.
        # (over the memory budget nothing is kept either)
        key = ("pull", serial)          # these weights (made again: a new serial)
        if ((not ctx.force and ctx.cache.streams(d.uid, co, key))
                or warp.pull_bytes(len(co), moving.size, co.dtype) > budget.MEMORY_BUDGET):
            return core(warp.displace, co, factor, disp, moving)
        pull = ctx.cache.binding(d.uid, co, key, lambda: core(warp.Pull, co, factor, moving))
        return core(pull.deform, disp)

    @staticmethod
    def falloff(cache, d):
        """``(S, moved indices)`` of the deformer's last evaluation, or None."""
        cached = None if cache is None else cache.derived.get(("warp weights", d.uid))
        return None if cached is None else (cached[1], cached[2])

    def overlay(self, context, obj, d, depsgraph, cache):
        falloff = self.falloff(cache, d)
        if falloff is None or obj not in selected_meshes(context):
            return []
        factor, moved = falloff
        positions = world_positions(obj, depsgraph)
        if positions is None or moved.size == 0 or moved.max() >= positions.shape[0]:
            return []
        return [('POINTS', positions[moved].astype(np.float32),
                 falloff_colours(factor[moved]).astype(np.float32))]

    def draw(self, layout, obj, d):
        layout.prop(d, "frame_object")
        layout.prop_search(d, "seed_group", obj, "vertex_groups")
        if obj.mode == 'EDIT':
            layout.operator("morph.warp_assign_seeds", icon='VERTEXSEL')
        else:
            layout.operator("morph.bind_deformer", icon='FILE_REFRESH', text="Rebind")
        layout.prop(d, "displacement")
        layout.prop(d, "reach")
        layout.prop(d, "shape")
        layout.prop(d, "metric")


def world_positions(obj, depsgraph):
    """The evaluated mesh's vertices in world space, or None when its topology differs."""
    mesh = obj.evaluated_get(depsgraph).data
    if mesh is None or len(mesh.vertices) != len(obj.data.vertices):
        return None
    m = np.array(obj.matrix_world, dtype=np.float64)
    return read_positions(mesh) @ m[:3, :3].T + m[:3, 3]


KIND = Warp()
