# SPDX-License-Identifier: GPL-3.0-or-later
"""Taper (techniques §4): scale across the axis by s(z) = (max z - z) / (max z - min z), or from
Start to End Scale: x' = s x, y' = s y."""

from bpy.props import FloatProperty

from .base import AXIS_INDEX, Kind, axis_deform, draw_frame, draw_limits, reevaluate


class Taper(Kind):
    id = 'TAPER'
    number = 0
    label = "Taper"
    icon = 'MOD_SIMPLEDEFORM'
    description = ("Scale across the axis by s(z) = (max z - z) / (max z - min z) "
                   "(techniques §4), or from Start to End Scale")
    params = ('axis', 'start_scale', 'end_scale', 'use_limits', 'limit_min', 'limit_max')
    finite_output = True
    # s(z) = start + (end - start) (z - zmin) / (zmax - zmin)
    properties = {
        "start_scale": FloatProperty(
            name="Start Scale",
            description="Scale at the low end of the axis (the seed's taper: 1)",
            default=1.0, update=reevaluate,
        ),
        "end_scale": FloatProperty(
            name="End Scale",
            description=("Scale at the high end of the axis (the seed's taper: 0, the top "
                         "shrinks to the axis)"),
            default=0.0, update=reevaluate,
        ),
    }

    def deform(self, d, co, ctx):
        return axis_deform(ctx, d, co, AXIS_INDEX[d.axis], "taper", start_scale=d.start_scale,
                           end_scale=d.end_scale, limits=self.limits(d))

    def draw(self, layout, obj, d):
        draw_frame(layout, d)
        col = layout.column(align=True)
        col.prop(d, "start_scale", text="Scale Start")
        col.prop(d, "end_scale", text="End")
        draw_limits(layout, d)


KIND = Taper()
