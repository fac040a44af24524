# SPDX-License-Identifier: GPL-3.0-or-later
"""The deformer kinds, one module each.

Every module of this package (except ``base``) defines one kind: a ``Kind`` subclass and
``KIND = Subclass()``, holding everything of that technique: its RNA properties (added to
``MorphDeformer`` by ``props``), its panel drawing (the sidebar calls ``draw``), its viewport
overlay (``overlay``, with a toggle in the Overlays popover) and its evaluation
(``deform``, ``signature``), on top of its numpy core module. The modules are found by
name, so adding a technique is adding one module here. A kind can also be registered at
run time (``register_kind``: a test registers one that way).
"""

import importlib
import pkgutil

from .base import (  # noqa: F401  (the registry's public names)
    AXES, AXIS_INDEX, KINDS, PARAMETER_LIMIT, DeformerError, Kind, add_listener, connect,
    check_invertible, control_object, core, enum_items, in_scene, lattice_signature,
    orthonormal_frame, register_kind, remove_listener, unregister_kind, user_message,
)


def _builtin_modules():
    names = sorted(m.name for m in pkgutil.iter_modules(__path__)
                   if m.name != "base" and not m.name.startswith("_"))
    return [importlib.import_module(f"{__name__}.{name}") for name in names]


for _module in _builtin_modules():
    register_kind(_module.KIND)
