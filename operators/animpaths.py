# SPDX-License-Identifier: GPL-3.0-or-later
"""F-Curves of deformer parameters follow their deformer when the stack changes.

Keyframes on a deformer live on the object's action under data paths such as
``morph.deformers[2].twist_factor``. Moving, removing or inserting deformers changes
the indices, so those paths are rewritten here. Works with legacy actions (Blender
4.2-4.3: ``Action.fcurves``) and layered, slotted actions (4.4+: channel bags).
"""

import re

_PATH = re.compile(r'^morph\.deformers\[(\d+)\](.*)$')


def fcurve_collections(id_data, drivers=True):
    """Every F-Curve collection animating ``id_data`` (action channels, then drivers)."""
    anim = id_data.animation_data
    if anim is None:
        return []
    pairs = [(anim.action, getattr(anim, "action_slot", None))]
    pairs += [(strip.action, getattr(strip, "action_slot", None))
              for track in anim.nla_tracks for strip in track.strips]
    found, seen = [], set()
    for action, slot in pairs:
        key = (action and action.as_pointer(), slot and slot.as_pointer())
        if key not in seen:   # the active action can also sit in a strip (tweak mode)
            seen.add(key)
            found += _action_fcurves(action, slot)
    if drivers:
        found.append(anim.drivers)
    return found


def _action_fcurves(action, slot):
    """F-Curve collections of ``action`` for ``slot`` (layered) or all (legacy)."""
    if action is None:
        return []
    layers = getattr(action, "layers", None)
    if layers:
        bags = (strip.channelbag(slot) if slot is not None else None
                for layer in layers for strip in layer.strips)
        return [bag.fcurves for bag in bags if bag is not None]
    if hasattr(action, "fcurves"):
        return [action.fcurves]
    return []


def find_fcurve(id_data, data_path, index=0):
    for fcurves in fcurve_collections(id_data, drivers=False):
        for fc in fcurves:
            if fc.data_path == data_path and fc.array_index == index:
                return fc
    return None


def remap_deformer_paths(obj, mapping):
    """Rewrite ``morph.deformers[i]`` paths: ``mapping[i]`` is the new index or None
    (the deformer is gone: its F-Curves and drivers are removed). Indices not in
    ``mapping`` stay."""
    for fcurves in fcurve_collections(obj):
        doomed, renamed = [], []
        for fc in fcurves:
            match = _PATH.match(fc.data_path)
            if match is None or int(match.group(1)) not in mapping:
                continue
            new = mapping[int(match.group(1))]
            if new is None:
                doomed.append(fc)
            else:
                renamed.append((fc, f"morph.deformers[{new}]{match.group(2)}"))
        for fc in doomed:
            fcurves.remove(fc)
        # Two passes, so that no two curves share a path in between (swaps).
        for fc, path in renamed:
            fc.data_path = "~morph~" + path
        for fc, path in renamed:
            fc.data_path = path


def move_mapping(count, source, target):
    """Index mapping for moving item ``source`` to position ``target``."""
    order = list(range(count))
    order.insert(target, order.pop(source))
    return {old: new for new, old in enumerate(order)}


def remove_mapping(count, index):
    mapping = {index: None}
    mapping.update({i: i - 1 for i in range(index + 1, count)})
    return mapping


def insert_mapping(count, index):
    """Mapping for a new item inserted at ``index`` (existing ones from index shift up)."""
    return {i: i + 1 for i in range(index, count)}
