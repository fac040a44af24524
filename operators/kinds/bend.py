# SPDX-License-Identifier: GPL-3.0-or-later
"""Bend (techniques §4): Barr's (1984) global bend, the axis curves toward Direction with
curvature k from Bend Center on."""

from bpy.props import EnumProperty, FloatProperty

from .base import (AXES, AXIS_INDEX, DeformerError, Kind, axis_deform, draw_frame,
                   draw_limits, reevaluate)


class Bend(Kind):
    id = 'BEND'
    number = 2
    label = "Bend"
    icon = 'MOD_CURVE'
    description = "Barr's bend: the axis curves toward Direction with curvature k (techniques §4)"
    params = ('axis', 'bend_direction', 'bend_rate', 'bend_center', 'use_limits',
              'limit_min', 'limit_max')
    finite_output = True
    properties = {
        "bend_rate": FloatProperty(
            name="Bend Rate",
            description=("k: curvature of the bent spine in radians per unit length (1/k is "
                         "the radius)"),
            default=0.5, update=reevaluate,
        ),
        "bend_center": FloatProperty(
            name="Bend Center",
            description=("Position along the axis where the bend starts (the bend angle is "
                         "zero there)"),
            default=0.0, update=reevaluate, subtype='DISTANCE',
        ),
        "bend_direction": EnumProperty(
            name="Direction",
            description="Axis toward which the spine curves (must differ from the bend axis)",
            items=AXES, default='X', update=reevaluate,
        ),
    }

    def deform(self, d, co, ctx):
        if d.bend_direction == d.axis:
            raise DeformerError("Direction must differ from Axis")
        return axis_deform(ctx, d, co, AXIS_INDEX[d.axis], "bend", d.bend_rate,
                           center=d.bend_center, limits=self.limits(d),
                           direction=AXIS_INDEX[d.bend_direction])

    def draw(self, layout, obj, d):
        draw_frame(layout, d)
        layout.prop(d, "bend_direction", expand=True)
        layout.prop(d, "bend_rate")
        layout.prop(d, "bend_center")
        draw_limits(layout, d)


KIND = Bend()
