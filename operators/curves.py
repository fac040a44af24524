# SPDX-License-Identifier: GPL-3.0-or-later
"""Curve objects as control polylines (techniques §3): the first spline, of type POLY, in
the curve's local XY plane. Keyframed points and curve shape keys both count (the
depsgraph does not apply curve shape keys to spline points, so they are mixed here)."""

import numpy as np


class CurveError(Exception):
    """The curve cannot be used as a control polyline; the message is for the user."""


def spline(curve_obj):
    data = curve_obj.data
    if curve_obj.type != 'CURVE' or not data.splines:
        raise CurveError(f"'{curve_obj.name}' has no spline: draw a polyline (Poly spline)")
    first = data.splines[0]
    if first.type != 'POLY':
        raise CurveError(f"the first spline of '{curve_obj.name}' is {first.type.title()}: "
                         "Morph needs a Poly spline (Curve > Set Spline Type > Poly)")
    if len(first.points) < 2:
        raise CurveError(f"the polyline of '{curve_obj.name}' has {len(first.points)} point: "
                         "it needs at least two")
    return first


def points_local(curve_obj, depsgraph=None):
    """(P, 3) positions of the polyline's points in the curve's local space."""
    source = curve_obj
    if depsgraph is not None and getattr(depsgraph, "mode", 'VIEWPORT') == 'RENDER':
        source = curve_obj.evaluated_get(depsgraph)
    first = spline(source)
    count = len(first.points)
    co = np.empty(count * 4, dtype=np.float32)
    first.points.foreach_get("co", co)
    out = co.reshape(-1, 4)[:, :3].astype(np.float64)
    keys = curve_obj.data.shape_keys
    if keys is None or keys.reference_key is None or not keys.use_relative:
        return out
    values = {kb.name: kb.value for kb in (source.data.shape_keys or keys).key_blocks}

    def key_points(kb):
        data = np.empty(len(kb.data) * 3, dtype=np.float32)
        kb.data.foreach_get("co", data)
        return data.reshape(-1, 3)[:count].astype(np.float64)

    reference = keys.reference_key
    mix = key_points(reference)
    for kb in keys.key_blocks:
        value = values.get(kb.name, kb.value)
        if kb == reference or kb.mute or value == 0.0:
            continue
        mix += value * (key_points(kb) - key_points(kb.relative_key))
    return mix
