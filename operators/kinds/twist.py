# SPDX-License-Identifier: GPL-3.0-or-later
"""Twist (techniques §4): rotate about the axis by theta = k z:
x' = x cos kz - y sin kz, y' = x sin kz + y cos kz."""

from bpy.props import FloatProperty

from .base import AXIS_INDEX, Kind, axis_deform, draw_frame, draw_limits, reevaluate


class Twist(Kind):
    id = 'TWIST'
    number = 1
    label = "Twist"
    icon = 'MOD_SCREW'
    description = "Rotate about the axis by theta = k z (techniques §4)"
    params = ('axis', 'twist_factor', 'use_limits', 'limit_min', 'limit_max')
    finite_output = True
    properties = {
        "twist_factor": FloatProperty(
            name="Twist Factor",
            description="k in theta = k z: rotation in radians per unit length along the axis",
            default=1.0, update=reevaluate,
        ),
    }

    def deform(self, d, co, ctx):
        return axis_deform(ctx, d, co, AXIS_INDEX[d.axis], "twist", d.twist_factor,
                           limits=self.limits(d))

    def draw(self, layout, obj, d):
        draw_frame(layout, d)
        layout.prop(d, "twist_factor")
        draw_limits(layout, d)


KIND = Twist()
