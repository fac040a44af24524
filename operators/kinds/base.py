# SPDX-License-Identifier: GPL-3.0-or-later
"""What every deformer kind shares: the ``Kind`` base class, the registry, the property
update callbacks, and helpers for frames, control objects and core calls.

A kind is stateless. ``deform(d, co, ctx)`` receives the stack's current points in the
deformer's frame ((N, 3), float32 from the live stack) and returns new points in that
frame; the stack (``live.py``) handles frames, strength and vertex-group masks. What a
kind needs from the stack comes in ``ctx`` (``live.EvalContext``): the object, its cache,
the scene time, the depsgraph, the object's world matrix, the deformers of the stack.
"""

import re

import bpy
import numpy as np

from ...morph_addon import global_deform
from ..common import DeformerError, in_scene  # noqa: F401  (re-exported)
from .. import lattice as lattices

AXIS_INDEX = {'X': 0, 'Y': 1, 'Z': 2}
AXES = (
    ('X', "X", "The frame's X axis"),
    ('Y', "Y", "The frame's Y axis"),
    ('Z', "Z", "The frame's Z axis"),
)

#: largest magnitude a numeric deformer parameter may have
PARAMETER_LIMIT = 1e30


class Kind:
    """One technique. A module of this package defines a subclass and ``KIND = Subclass()``;
    the class attributes say everything the rest of Morph needs to know of it."""
    id = ""
    #: enum number stored in .blend files: never change or reuse one
    number = -1
    label = ""
    icon = 'NONE'
    description = ""
    #: parameters (RNA property names) whose values decide the result
    params = ()
    #: RNA properties of the kind on ``MorphDeformer`` (name -> bpy.props definition)
    properties = {}
    #: property groups the properties use (registered before ``MorphDeformer``)
    classes = ()
    #: True when the result depends on a binding to the rest mesh (vertex count)
    needs_binding = False
    #: False: the kind works in the object's local space and ignores the frame object
    uses_frame = True
    #: operator that adds this kind together with its control object (menus use it)
    add_operator = None
    #: True when the numpy core already refuses non-finite results (no second check)
    finite_output = False
    #: (scene property, label, description) of this kind's viewport overlay toggle, or None
    overlay_toggle = None
    #: properties pointing at control objects (Remove may delete those Morph created)
    controls = ()

    def signature(self, d, ctx):
        """Everything the result depends on besides the input points (hashable)."""
        return tuple(_plain(getattr(d, name)) for name in self.params)

    def deform(self, d, co, ctx):
        raise NotImplementedError

    def draw(self, layout, obj, d):
        """The kind's settings in the Deformer panel."""

    def overlay(self, context, obj, d, depsgraph, cache):
        """Viewport overlay geometry for deformer ``d`` of ``obj``: a list of
        ``(primitive, positions (K, 3) float32, colour RGBA or colours (K, 4))`` with
        primitive 'LINES' (pairs) or 'POINTS'; ``cache`` is the object's live cache."""
        return []

    def check_parameters(self, d):
        """Refuse numeric parameters that are not finite or beyond ``PARAMETER_LIMIT``
        (a file may carry them; float32 maths would overflow or lose the shape)."""
        numeric = self._numeric_params(d)
        for name in numeric:
            value = getattr(d, name)
            values = value if hasattr(value, "__len__") else (value,)
            # Plain comparisons (a NaN fails them too): cheaper per frame than numpy.
            if not all(abs(x) <= PARAMETER_LIMIT for x in values):
                label = d.bl_rna.properties[name].name
                raise DeformerError(f"{label} must be a finite number within "
                                    f"+-{PARAMETER_LIMIT:g}, got {list(values)}")

    def _numeric_params(self, d):
        """The parameters whose RNA type is FLOAT or INT (looked up once per kind)."""
        cached = self.__dict__.get("_numeric")
        if cached is None:
            props = d.bl_rna.properties
            cached = tuple(n for n in self.params if props[n].type in {'FLOAT', 'INT'})
            self.__dict__["_numeric"] = cached
        return cached

    def on_bind(self, obj, d):
        """Record what the kind binds to (called by the Bind operator)."""

    def limits(self, d):
        return (d.limit_min, d.limit_max) if d.use_limits else None


# -- the registry ------------------------------------------------------------------------
#: kind id -> Kind, in enum-number order
KINDS = {}
#: called with each kind registered after the property group was (``props``)
_listeners = []


def register_kind(kind):
    """Add ``kind`` to the registry (a test or another add-on may add one at run time:
    its properties are added to ``MorphDeformer`` through the listeners)."""
    # The same id again (a module reloaded with the add-on) replaces the old entry.
    if any(k.number == kind.number for k in KINDS.values() if k.id != kind.id):
        raise ValueError(f"enum number {kind.number} of '{kind.id}' is taken")
    KINDS[kind.id] = kind
    ordered = sorted(KINDS.values(), key=lambda k: k.number)
    KINDS.clear()
    KINDS.update((k.id, k) for k in ordered)
    _items_cache.clear()
    for listener in list(_listeners):
        listener(kind)


def unregister_kind(kind_id):
    KINDS.pop(kind_id, None)
    _items_cache.clear()
    for listener in list(_listeners):
        listener(None)          # the kind enum is made again without it


def add_listener(fn):
    """``fn(kind)`` is called after a kind is registered, ``fn(None)`` after one is removed."""
    if fn not in _listeners:
        _listeners.append(fn)


def remove_listener(fn):
    if fn in _listeners:
        _listeners.remove(fn)


_items_cache = []


def enum_items(_self=None, _context=None):
    """The ``kind`` enum's items, one per registered kind (``props.kind_property`` makes the
    enum from them again when a kind is registered later; the numbers stored in files never
    change)."""
    if not _items_cache:
        _items_cache.extend((k.id, k.label, k.description, k.icon, k.number)
                            for k in KINDS.values())
    return _items_cache


# -- property update callbacks (the live stack connects itself: no import of it here) ----
_hooks = {}


def connect(evaluate, invalidate):
    """``live`` hands over its entry points: a parameter change re-evaluates the object."""
    _hooks["evaluate"], _hooks["invalidate"] = evaluate, invalidate


def reevaluate(self, _context):
    obj = self.id_data
    if isinstance(obj, bpy.types.Object) and "evaluate" in _hooks:
        _hooks["evaluate"](obj)


def rebind_and_reevaluate(self, context):
    obj = self.id_data
    if isinstance(obj, bpy.types.Object) and "invalidate" in _hooks:
        _hooks["invalidate"](obj)
    reevaluate(self, context)


def bind_and_reevaluate(self, context):
    """The control object changed: bind to it as it is now (like picking a target)."""
    obj = self.id_data
    if isinstance(obj, bpy.types.Object):
        kind = KINDS.get(self.kind)
        if kind is not None:
            kind.on_bind(obj, self)
    rebind_and_reevaluate(self, context)


#: custom property marking a control object Morph created (Remove may delete it)
CREATED_MARK = "morph_created"


def mark_created(obj):
    obj[CREATED_MARK] = True
    return obj


def lattice_poll(_self, obj):
    return obj.type == 'LATTICE'


# -- helpers -----------------------------------------------------------------------------
def control_object(obj, kind_type, what, d):
    """The deformer's control object, checked: right type, still in a scene."""
    if obj is None or obj.type != kind_type:
        raise DeformerError(f"no {what}")
    if not in_scene(obj):
        raise DeformerError(f"{what} '{obj.name}' is in no scene (deleted?)")
    return obj


def lattice_signature(lat, depsgraph, read=None):
    """Everything of a control lattice a result depends on (placement, points, rest box).
    ``read(lat)``: its ``lattice.Reading`` (e.g. ``EvalContext.lattice``, one reading per
    evaluation; None: read it here)."""
    if lat is None or lat.type != 'LATTICE':
        return None
    try:
        r = lattices.Reading(lat, depsgraph) if read is None else read(lat)
        return (lat.name, r.matrix.tobytes(), r.points.tobytes(),
                lattices.resolution(r.data), r.rest_box[1].tobytes())
    except lattices.LatticeError as exc:
        return (lat.name, str(exc))


def _plain(value):
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    try:
        return tuple(value)
    except TypeError:
        return value


_FUNCTION_PREFIX = re.compile(r"^[a-z_][a-z0-9_.]*: ")
_INNER_FUNCTION = re.compile(r"\b[a-z]+(?:_[a-z0-9]+)+: ")
_AXIS_NUMBER = re.compile(r"\baxis ([012])\b")
_AXIS_BOTH = re.compile(r"\(both are ([012])\)")


def user_message(text):
    """A message of the numpy core (``"<function>: <problem>"``, axes by number) in the
    user's words: no function names, axes by letter, the points by what they are."""
    while _FUNCTION_PREFIX.match(text):
        text = _FUNCTION_PREFIX.sub("", text, count=1)
    text = _INNER_FUNCTION.sub("", text)
    text = _AXIS_NUMBER.sub(lambda m: "axis " + "XYZ"[int(m.group(1))], text)
    text = _AXIS_BOTH.sub(lambda m: "(both are " + "XYZ"[int(m.group(1))] + ")", text)
    text = text.replace("co contains NaN or infinite values",
                        "the shape it receives has coordinates that are not numbers")
    return text


def core(call, *args, **kwargs):
    """Call the numpy core; its ValueError becomes a DeformerError in the user's words."""
    try:
        return call(*args, **kwargs)
    except ValueError as exc:
        raise DeformerError(user_message(str(exc))) from None


def axis_deform(ctx, d, co, axis, name, *args, **kwargs):
    """``global_deform.<name>`` (taper, twist or bend) of ``co`` along ``axis`` for deformer
    ``d``, through the core's ``global_deform.Binding`` of ``co`` kept between frames while
    ``co`` holds the same points (the rest shape: what depends on the points alone is
    prepared once), or through the function when ``co`` changes every frame (after an
    animated deformer: the function prepares the same things for one call, with the same
    result)."""
    key = ("axis", axis)
    if not ctx.force and ctx.cache.streams(d.uid, co, key):
        return core(getattr(global_deform, name), co, *args, axis=axis, **kwargs)
    bound = ctx.cache.binding(d.uid, co, key, lambda: core(global_deform.Binding, co, axis))
    return core(getattr(bound, name), *args, **kwargs)


def relative(matrix, world):
    """Placement of the object relative to a control object, as a cache key: bindings
    depend on it only (a control object parented to a moving mesh never rebinds)."""
    return (np.linalg.inv(matrix) @ world).round(12).tobytes()


def check_invertible(matrix, what):
    if not np.isfinite(matrix).all():
        raise DeformerError(f"{what} has a non-finite transform")
    if not abs(np.linalg.det(matrix[:3, :3])) >= 1e-12:
        raise DeformerError(f"{what} has zero scale")


def planar(co, ctx, matrix, deform_xy, uid=None):
    """Run a 2D deformation in the XY plane of the space given by ``matrix`` (world):
    object points go there, x and y are deformed, the normal coordinate is carried.
    ``uid``: the deformer's, to keep the plane coordinates of unchanged input points
    between frames (so the binding sees the same points and compares nothing)."""
    world = np.asarray(ctx.world, dtype=np.float64)
    check_invertible(world, "the object")
    check_invertible(matrix, "the control object")
    to_plane = np.linalg.inv(matrix) @ world
    kept = None if uid is None else ctx.cache.bound.get(("plane points", uid))
    if kept is not None and kept[0] is co and np.array_equal(kept[1], to_plane):
        xy = kept[2]
    else:
        xy = affine(co, to_plane, np.float64)[:, :2]
        if uid is not None:
            ctx.cache.bound[("plane points", uid)] = (co, to_plane, xy)
    moved = deform_xy(xy)
    # Only the in-plane displacement goes back (the normal coordinate is carried), through
    # the linear part of the inverse map, in float64, added to the object's own points: an
    # unmoved point comes back exactly, and no whole point makes the round trip (nor a
    # concatenation of the plane coordinates).
    delta = np.subtract(moved, xy, dtype=np.float64)
    out = delta @ np.ascontiguousarray(np.linalg.inv(to_plane)[:3, :2].T)
    out += co
    return out.astype(co.dtype, copy=False)


def affine(points, matrix, dtype):
    """``points @ M[:3, :3]^T + M[:3, 3]`` for a 4x4 ``matrix``, computed in ``dtype`` (one
    BLAS product: a float32 array times a float64 matrix, or a transposed view, takes
    numpy's slow generic loop, several times slower)."""
    m = np.asarray(matrix, dtype=np.float64)
    pts = np.asarray(points, dtype=dtype)
    out = pts @ np.ascontiguousarray(m[:3, :3].T, dtype=dtype)
    out += m[:3, 3].astype(dtype)
    return out


def orthonormal_frame(matrix):
    """The rigid frame of a placement: its origin, its X axis, its XY plane (Gram-Schmidt);
    scale and shear removed, so 2D maths done there are rigid in the world."""
    m = np.asarray(matrix, dtype=np.float64)
    if not np.isfinite(m).all():
        raise DeformerError("the plane's frame is not a finite matrix: press Bind")
    x = m[:3, 0]
    x_len = np.linalg.norm(x)
    if not x_len > 1e-12:
        raise DeformerError("the plane's frame has no X axis (zero scale): press Bind")
    x = x / x_len
    y = m[:3, 1] - np.dot(m[:3, 1], x) * x
    y_len = np.linalg.norm(y)
    if not y_len > 1e-12:
        raise DeformerError("the plane's frame is flat (X and Y axes parallel): press Bind")
    y = y / y_len
    frame = np.identity(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2], frame[:3, 3] = x, y, np.cross(x, y), m[:3, 3]
    return frame


def selected_meshes(context):
    """The selected (and active) visible mesh objects: overlays that would clutter the
    view are drawn for these only."""
    chosen = [o for o in context.selected_objects if o.type == 'MESH']
    active = context.active_object
    if active is not None and active.type == 'MESH' and active not in chosen:
        chosen.append(active)
    return [o for o in chosen if o.visible_get()]


# -- drawing helpers shared by the axis-based kinds --------------------------------------
def draw_frame(layout, d):
    layout.prop(d, "frame_object")
    layout.prop(d, "axis", expand=True)


def draw_limits(layout, d):
    layout.prop(d, "use_limits")
    col = layout.column(align=True)
    col.active = d.use_limits
    col.prop(d, "limit_min", text="Limits Min")
    col.prop(d, "limit_max", text="Max")
