# SPDX-License-Identifier: GPL-3.0-or-later
"""A deformer kind made only for the tests (test_architecture): one module is a whole
kind. It declares its property, its panel drawing and its evaluation, and is registered
at run time with ``kinds.register_kind``; nothing else in Morph is edited for it."""

import importlib

import numpy as np
from bpy.props import FloatVectorProperty

from tests.blender.support import ADDON_MODULE

base = importlib.import_module(ADDON_MODULE + ".operators.kinds.base")


class Shift(base.Kind):
    id = 'TEST_SHIFT'
    number = 99
    label = "Shift (test)"
    icon = 'EMPTY_ARROWS'
    description = "Moves every vertex by Offset (a kind registered by the tests)"
    params = ('test_shift_offset',)
    properties = {
        "test_shift_offset": FloatVectorProperty(
            name="Offset", size=3, subtype='TRANSLATION', update=base.reevaluate,
            description="How far every vertex moves"),
    }

    def deform(self, d, co, ctx):
        return co + np.asarray(d.test_shift_offset, dtype=co.dtype)

    def draw(self, layout, obj, d):
        layout.prop(d, "test_shift_offset")


KIND = Shift()
