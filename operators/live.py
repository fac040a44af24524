# SPDX-License-Identifier: GPL-3.0-or-later
"""Live, non-destructive evaluation of Morph stacks.

How the result reaches the screen: Python cannot register a modifier, so the stack's
result is written into one shape key of the object's own, the *live key* (named
"Morph", value 1, relative to the reference key). The mesh's vertex coordinates and
the user's shape keys are only read, never written.

The stack deforms the object's **rest shape**: the reference key mixed with the user's
relative shape keys at their current values (what Blender's shape keys would show),
or the mesh positions when the mesh has no shape keys. The live key holds
``reference + (stack(rest) - rest)``, so Blender's shape-key evaluation
(reference + sum of value * offset) yields exactly ``stack(rest)``.

The live key is Morph's own, and proven so before every write (``ownership``): its value,
mute, "relative to" and vertex group are reset on every write, a rename is followed (by
its fingerprint), a key that does not hold Morph's last write is left untouched (a new live
key is made), and if the live key becomes the reference key in this session (the Basis
was deleted) the rest shape is restored instead of deforming the deformed result again.
Nothing non-finite is ever written.

Evaluation is skipped when nothing it depends on changed (a signature of all
parameters, frame matrices, time when used, user key values and render/viewport),
and bindings (hop distances, vertex-group weights, the rest shape itself) are cached
per object and recomputed only when their inputs change.

What a frame change costs is measured by ``bench/output_probe.py`` (figures in
docs/benchmarks.md): Blender evaluates the mesh once per frame, after
``frame_change_post`` writes the live key; a frame where nothing changed writes nothing
and evaluates nothing. That one evaluation (copying the Key's blocks, mixing the keys) is
the price of the shape-key route that a modifier would not pay.
"""

import math
import traceback
import weakref

import bpy
import numpy as np

from . import budget, curves, kinds, ownership
from . import lattice as lattices
from ..morph_addon._validate import all_finite  # noqa: F401  (the core's check, one for both)
from .common import read_group_weights, read_points, read_positions  # noqa: F401
from .ownership import BAKE_PREFIX, LIVE_KEY_NAME  # noqa: F401  (public names)

#: object key -> ObjectCache
_caches = {}
#: (object key, deformer uid or "") -> message shown in the panel
_status = {}
#: object key -> notice (not a problem) shown in the panel when there is no problem
_notes = {}
#: set while Morph itself evaluates: nested triggers (RNA updates, depsgraph
#: notifications caused by our own shape-key write) do not re-enter.
_busy = False
#: set between render_init and render_complete/cancel: stacks use "show in render"
render_active = False
#: objects whose live key Morph wrote outside a frame change: the next depsgraph
#: update of their mesh is our own, not a user edit (see ``handlers``).
_own_writes = set()


def object_key(obj):
    return obj.session_uid


# Rows compared first by _same_points.
_SAMPLE_ROWS = 32


def _same_points(a, b):
    """Equal arrays (``np.array_equal``); arrays that differ are mostly told apart by a
    sample of their rows first (an input that changes every frame: no whole comparison)."""
    if a is b:
        return True
    if a.shape != b.shape:
        return False
    n = a.shape[0] if a.ndim else 0
    if n >= 2 * _SAMPLE_ROWS and not np.array_equal(a[::n // _SAMPLE_ROWS],
                                                   b[::n // _SAMPLE_ROWS]):
        return False
    return bool(np.array_equal(a, b))


class ObjectCache:
    """What one object's stack derived from its rest mesh, reused between frames."""

    def __init__(self):
        self.rest = None            # float64 (N, 3): the rest shape the stack deforms
        self.rest32 = None          # the same in float32: what the stack runs on
        self.rest_is_reference = False  # no user shape key offsets: live key = result
        self.reference = None       # float32 (N, 3), read-only: the reference key / mesh
        self.signature = None       # inputs of the last written result
        self.touched = True         # the mesh may have changed: re-read the rest shape
        self.mode = None
        self.user_keys = None       # (name, value, mute) of the user's shape keys
        self.edges = None
        self.group_names = None     # names of the object's vertex groups, by index
        self.group_weights = {}     # vertex group name -> float64 (N,)
        self.rest_version = 0       # bumped when the rest shape changes
        self.rest_reads = 0         # bumped each time the mesh and its keys are read again
        self.live_pointer = None    # address of the key last written (this session only)
        self.live_count = None      # its vertex count then
        self.edited_since_write = False   # an Edit Mode round trip since that write
        self.bindings = {}          # uid -> (key, input points, binding) of FFD/grid/polyline
        self.outputs = {}           # uid -> (settings, input, output, warning): see _evaluate
        self.rebinds = {}           # uid -> evaluations in a row that needed a new binding
        self.streamed = {}          # uid -> (key, input points) of its last streamed frame
        # What kinds derive and keep, under keys of their own ((name, uid) ...):
        self.derived = {}           # from vertex groups and the rest shape (dropped with them)
        self.bound = {}             # from the mesh (dropped with the bindings)
        self.kept = {}              # kept while the object lives (e.g. last good controls)
        self.applied_notice = None  # why the stack was switched off (result in the mesh)
        self.key_notice = None      # what Morph found about its live key (ownership)
        self._reference_rows = None  # (weak reference to the reference, its rows)

    def reference_rows(self):
        """``ownership.reference_rows`` of :attr:`reference`, kept while it is the same
        array (a new reading replaces the array; it is never changed in place). The kept
        rows do not keep a replaced reference alive."""
        ref = self.reference
        if ref is None:
            return None
        kept = self._reference_rows
        if kept is None or kept[0]() is not ref:
            kept = self._reference_rows = (weakref.ref(ref), ownership.reference_rows(ref))
        return kept[1]

    def drop_bindings(self):
        self.edges = None
        self.bindings.clear()
        self.rebinds.clear()
        self.streamed.clear()
        self.bound.clear()
        self.drop_weights()
        self.signature = None
        self.outputs.clear()

    def _current(self, uid, co, key):
        """Deformer ``uid``'s kept ``(key, points, binding)`` when it was made for ``key``
        and points equal to ``co``, else None; equal points in a new array (the rest shape
        read again, an input made again) are kept in its place, so the next look compares
        by identity."""
        entry = self.bindings.get(uid)
        if entry is None or entry[0] != key or not _same_points(entry[1], co):
            return None
        if entry[1] is not co:
            self.bindings[uid] = entry = (key, co, entry[2])
        return entry

    def binding(self, uid, co, key, bind):
        """The binding of deformer ``uid`` (FFD, grid, polyline) for input points ``co``;
        rebuilt by ``bind()`` only when ``key`` (control object placement relative to the
        object, rest box...) or the input points change."""
        entry = self._current(uid, co, key)
        if entry is not None:
            self.rebinds[uid] = 0
            if isinstance(entry[2], _FailedBinding):
                raise kinds.DeformerError(entry[2].message)     # not retried until inputs change
            return entry[2]
        self.rebinds[uid] = self.rebinds.get(uid, 0) + 1
        self.streamed.pop(uid, None)
        self.bindings.pop(uid, None)            # the old binding's memory first
        try:
            binding = bind()
        except MemoryError:
            message = ("not enough memory to bind it to the mesh (it is tried again when the "
                       "mesh or its control object changes)")
            self.bindings[uid] = (key, co, _FailedBinding(message))
            raise kinds.DeformerError(message) from None
        except (kinds.DeformerError, budget.OverBudget) as exc:
            self.bindings[uid] = (key, co, _FailedBinding(str(exc)))
            raise kinds.DeformerError(str(exc)) from None
        self.bindings[uid] = (key, co, binding)
        return binding

    def streams(self, uid, co, key):
        """True when deformer ``uid``'s binding is out of date again, as it was at its last
        evaluation, and its inputs (``co``, ``key``) still change: its input moves every
        frame (an animated deformer before it, a control object moving relative to the
        object), so the caller evaluates without making a binding to keep (one frame's
        binding costs the same, and nothing would reuse it). Inputs that stop changing get
        a kept binding again at the next evaluation."""
        if self._current(uid, co, key) is not None:
            return False
        if self.rebinds.get(uid, 0) < 1:
            return False
        last = self.streamed.get(uid)
        if last is not None and last[0] == key and _same_points(last[1], co):
            return False        # unchanged since the last frame: bind and keep it now
        self.bindings.pop(uid, None)
        self.streamed[uid] = (key, co)
        self.rebinds[uid] += 1
        return True

    def bound_once(self, uid, co, key, bind):
        """``(binding, points it was made with)`` of deformer ``uid``: made by ``bind()``
        from ``co`` the first time (after Bind, a load or a topology change) and kept while
        ``key`` and the vertex count stay, whatever ``co`` holds later."""
        entry = self.bindings.get(uid)
        if entry is not None and entry[0] == key and entry[1].shape == co.shape:
            if isinstance(entry[2], _FailedBinding):
                raise kinds.DeformerError(entry[2].message)
            return entry[2], entry[1]
        binding = self.binding(uid, np.array(co), key, bind)
        return binding, self.bindings[uid][1]

    def drop_weights(self):
        """Vertex-group weights (masks, seeds) and what was derived from them."""
        self.group_weights.clear()
        self.derived.clear()
        self.signature = None
        self.outputs.clear()

    # -- bindings, computed on first use ---------------------------------------
    def mesh_edges(self, mesh):
        if self.edges is None or self.edges.shape[0] != len(mesh.edges):
            edges = np.empty(len(mesh.edges) * 2, dtype=np.int32)
            mesh.edges.foreach_get("vertices", edges)
            self.edges = edges.reshape(-1, 2)
        return self.edges

    def group(self, obj, name):
        weights = self.group_weights.get(name)
        if weights is None:
            weights = read_group_weights(obj, name)
            self.group_weights[name] = weights
        return weights


class _FailedBinding:
    """A binding that could not be made, remembered so it is not retried every frame."""

    def __init__(self, message):
        self.message = message


class EvalContext:
    """What a kind may read while deforming: the object, its cache, the scene time,
    the depsgraph (for evaluated lattices), the object's world matrix and the stack."""

    def __init__(self, obj, cache, time, depsgraph=None, world=None, deformers=()):
        self.obj = obj
        self.cache = cache
        self.time = time
        self._depsgraph = depsgraph
        self.world = obj.matrix_world if world is None else world
        self.deformers = list(deformers)
        self.warnings = {}
        self.force = False          # a forced evaluation keeps every binding it makes
        self._lattices = {}         # lattice object pointer -> its lattice.Reading

    def lattice(self, lat):
        """``lattice.Reading`` of lattice object ``lat`` in this evaluation's depsgraph,
        read once per evaluation (a deformer's signature and its deform read the same
        lattice; nothing changes it in between)."""
        key = lat.as_pointer()
        reading = self._lattices.get(key)
        if reading is None:
            reading = self._lattices[key] = lattices.Reading(lat, self.depsgraph)
        return reading

    @property
    def depsgraph(self):
        """Fetched on first use: only lattices need it (asking may evaluate the scene)."""
        if self._depsgraph is None:
            self._depsgraph = _context_depsgraph()
        return self._depsgraph

    def warn(self, d, message):
        """A non-fatal message for deformer ``d`` (it still applies)."""
        self.warnings[d.uid] = message

    @property
    def defer_binds(self):
        """A callable ``(uid, key, points, bind) -> None`` when long bindings should be
        handed to it (the Bind operator runs them with progress and Esc) instead of made
        here; None: bind here (frame changes, renders, scripts)."""
        return _bind_deferrals.get(object_key(self.obj))


# -- reading (helpers in common) -------------------------------------------------
def bake_key_names(stack):
    """The baked keys the stack lists; only names Bake makes count, so a stale or crafted
    list can never claim a key of the user's (Free Bake also checks each key's
    fingerprint before removing it: ``ownership.owned_bake_key``)."""
    return [name for name, _fp in ownership.bake_entries(stack.bake_keys)]


morph_key_names = ownership.morph_key_names


def evaluated(id_data, depsgraph):
    """The depsgraph's copy of ``id_data`` (animated values live there during renders)."""
    if depsgraph is None:
        return id_data
    try:
        return id_data.evaluated_get(depsgraph)
    except (RuntimeError, ReferenceError):
        return id_data


def user_key_state(obj, depsgraph=None):
    """(name, value, mute, group) of the user's shape keys: the rest shape depends on them."""
    keys = obj.data.shape_keys
    if keys is None:
        return ()
    ours = morph_key_names(obj.morph)
    reference = keys.reference_key.name if keys.reference_key else None
    keys = evaluated(keys, depsgraph)
    return tuple((kb.name, kb.value, kb.mute, kb.vertex_group, kb.relative_key.name)
                 for kb in keys.key_blocks if kb.name not in ours) + (keys.use_relative,
                                                                       reference)


def read_rest(obj, depsgraph=None, group=None):
    """(rest float64 (N,3), reference float32 (N,3), read-only) of a mesh object (see
    module doc). Key values are taken from ``depsgraph``'s copy when given (animated in
    renders); ``group(name)`` supplies vertex-group weights (cached by the caller)."""
    mesh = obj.data
    keys = mesh.shape_keys
    if keys is None or keys.reference_key is None:
        ref = read_positions(mesh)
        _check_finite_points(ref, f"the mesh of '{obj.name}'")
        ref.flags.writeable = False
        return ref.astype(np.float64), ref
    n = len(mesh.vertices)
    reference = keys.reference_key
    ref = read_points(reference.points, n)
    _check_finite_points(ref, f"the reference shape key '{reference.name}' of '{obj.name}'")
    ref.flags.writeable = False
    rest = ref.astype(np.float64)
    if not keys.use_relative:
        return rest, ref
    ours = morph_key_names(obj.morph)
    values = {kb.name: kb.value for kb in evaluated(keys, depsgraph).key_blocks}
    for kb in keys.key_blocks:
        value = values.get(kb.name, kb.value)
        if kb == reference or kb.name in ours or kb.mute or value == 0.0:
            continue
        if not math.isfinite(value):
            raise RestProblem(f"shape key '{kb.name}' of '{obj.name}' has a value that is not "
                              f"a number ({value}): set it to a number")
        basis = kb.relative_key
        points = read_points(kb.points, n)
        _check_finite_points(points, f"shape key '{kb.name}' of '{obj.name}'")
        offset = points.astype(np.float64)
        if basis != reference:
            base = read_points(basis.points, n)
            _check_finite_points(base, f"shape key '{basis.name}' of '{obj.name}'")
            offset -= base
        else:
            offset -= ref
        weight = value
        if kb.vertex_group:
            try:
                weights = (group or (lambda name: read_group_weights(obj, name)))(kb.vertex_group)
                weight = weight * weights[:, None]
            except kinds.DeformerError as exc:
                if kb.vertex_group in obj.vertex_groups:
                    raise RestProblem(str(exc)) from None
                # Blender ignores a missing group, so do we
        rest += weight * offset
    return rest, ref


class RestProblem(kinds.DeformerError):
    """The rest shape (mesh, shape keys, their values and groups) cannot be read as
    finite numbers: nothing is deformed, the last good result stays."""


def _check_finite_points(points, what):
    if not all_finite(points):
        bad = int((~np.isfinite(points)).any(axis=1).sum())
        raise RestProblem(f"{what} has {bad} vertices with coordinates that are not numbers")


def frame_matrix(obj, d):
    """4x4 numpy matrix from the object's local space to the deformer's frame, or None."""
    frame = d.frame_object
    if frame is None:
        return None
    if not kinds.in_scene(frame):
        raise kinds.DeformerError(f"frame object '{frame.name}' is in no scene "
                                  "(deleted?): pick another frame or clear it")
    matrix = np.array(frame.matrix_world, dtype=np.float64)
    if not np.isfinite(matrix).all():
        raise kinds.DeformerError(f"frame object '{frame.name}' has a location, rotation or "
                                  "scale that is not a number")
    world = np.array(obj.matrix_world, dtype=np.float64)
    if not np.isfinite(world).all():
        raise kinds.DeformerError(f"'{obj.name}' has a location, rotation or scale that is not "
                                  "a number")
    return np.array(frame.matrix_world.inverted_safe() @ obj.matrix_world, dtype=np.float64)


def scene_time(scene):
    """t of the matrix field: scene time in seconds."""
    fps = scene.render.fps / scene.render.fps_base
    return scene.frame_current_final / fps if fps > 0 else float(scene.frame_current_final)


def active_deformers(stack, render):
    if stack.baked or not stack.enabled:
        return []
    return [d for d in stack.deformers
            if d.enabled and (d.show_render if render else d.show_viewport)]


# -- status ------------------------------------------------------------------------
def status(obj, d=None):
    """The message the panel shows for an object (d=None) or one of its deformers."""
    okey = object_key(obj)
    if d is not None:
        return _status.get((okey, d.uid))
    return _status.get((okey, "")) or _notes.get(okey)


def _set_note(okey, message):
    """An object-level notice (what Morph found and did; not a problem: Apply and Bake
    still run), shown when there is no problem."""
    if _notes.get(okey) != message:
        if message is None:
            _notes.pop(okey, None)
        else:
            _notes[okey] = message
        _redraw()


#: status codes (control flow never depends on a message's wording)
ERROR, WARNING, NEEDS_BIND = 'ERROR', 'WARNING', 'NEEDS_BIND'
#: (object key, deformer uid or "") -> code of the message in _status
_codes = {}


def status_code(obj, d=None):
    """``None`` (fine), ``WARNING`` (applies, with a warning), ``NEEDS_BIND`` (press Bind)
    or ``ERROR`` (does not apply) for an object's stack (d=None) or one deformer."""
    return _codes.get((object_key(obj), d.uid if d is not None else ""))


def _set_status(okey, uid, message, code=ERROR):
    k = (okey, uid)
    if message is None:
        _codes.pop(k, None)
    else:
        _codes[k] = code
    if _status.get(k) != message:
        if message is None:
            _status.pop(k, None)
        else:
            _status[k] = message
        _redraw()


def _redraw():
    wm = getattr(bpy.context, "window_manager", None)
    if wm is None:
        return
    for window in wm.windows:
        for area in window.screen.areas:
            if area.type == 'VIEW_3D':
                area.tag_redraw()


# -- the live key: Morph's own, proven by its fingerprint (ownership.py) -------------
def claimed_key(obj):
    """The key the stack's record names as its live key (not proof that it is Morph's)."""
    keys = obj.data.shape_keys
    name = obj.morph.live_key
    if keys is None or not name:
        return None
    return keys.key_blocks.get(name)


def live_key(obj):
    """The stack's live key when it is provably Morph's (see ``ownership``), else None."""
    keys = obj.data.shape_keys
    kb = claimed_key(obj)
    if kb is None or kb == keys.reference_key:
        return None
    return kb if _proven(obj, kb, keys, _caches.get(object_key(obj))) else None


def _proven(obj, kb, keys, cache):
    """Is ``kb`` the key Morph last wrote? Its fingerprint says so; after a topology edit
    in this session (the key was resized with the mesh) the key Morph wrote last, still at
    its place, is; a file from before fingerprints: Morph's key name, never the reference."""
    fp = ownership.live_fingerprint(keys)
    if fp:
        if ownership.holds(kb, fp):
            return _settings_or_distinct(kb, keys, fp)
        n = len(obj.data.vertices)
        if cache is None or cache.live_pointer != kb.as_pointer() or kb.name != obj.morph.live_key:
            return False
        if cache.edited_since_write:
            return True         # rewritten by Blender's Edit Mode round trip, this session
        return (ownership.fingerprint_count(fp) not in (None, n)
                and cache.live_count not in (None, n))
    return kb != keys.reference_key and ownership.is_legacy_live_name(kb.name)


def _settings_or_distinct(kb, keys, fp):
    """A key holding Morph's last write is Morph's when it also has the live key's settings
    (value 1, relative to the reference ...), or when that write differs from the reference
    key (then no copy of the Basis can hold it): a write equal to the Basis (an identity
    stack) proves nothing by itself."""
    if _live_key_settings_ok(kb, keys):
        return True
    return not ownership.holds(keys.reference_key, fp)


def _find_own_key(obj, keys):
    """The one key (not the reference) that holds Morph's last write, or None (none, or
    more than one: then none is provably Morph's)."""
    fp = ownership.live_fingerprint(keys)
    found = []
    for kb in keys.key_blocks:
        if kb == keys.reference_key:
            continue
        if fp:
            if ownership.holds(kb, fp) and _settings_or_distinct(kb, keys, fp):
                found.append(kb)
        elif ownership.is_legacy_live_name(kb.name):
            found.append(kb)
    return found[0] if len(found) == 1 else None


def _drop_claim(obj):
    stack = obj.morph
    if stack.live_key:
        stack.live_key = ""


def _verify_live_key(obj, cache):
    """Check the stack's claim on its live key before anything is written: follow a
    renamed key (found by its fingerprint), restore the rest shape when Morph's key became
    the reference key in this session, and drop a claim on a key that is not provably
    Morph's (it is left untouched; a fresh live key is made). Returns a notice or None;
    the notice also stays on the stack's status for the session (``ObjectCache.key_notice``)."""
    notice = _settle_live_key(obj, cache)
    if notice and cache is not None:
        cache.key_notice = notice
    return notice


def _settle_live_key(obj, cache):
    stack = obj.morph
    keys = obj.data.shape_keys
    if keys is None or not stack.live_key:
        return None
    kb = keys.key_blocks.get(stack.live_key)
    if kb is not None and kb == keys.reference_key:
        if (cache is not None and cache.live_pointer == kb.as_pointer()
                and ownership.holds(kb, ownership.live_fingerprint(keys))):
            return _rescue_reference(obj, cache, kb)
        named = kb.name
        _drop_claim(obj)
        found = _find_own_key(obj, keys)
        if found is not None:
            stack.live_key = found.name
        return (f"The stack's record named '{named}', the reference key, as its live key: "
                "that key was left untouched"
                + (f"; Morph's result is in '{found.name}'" if found is not None else
                   "; the result is shown in a new key"))
    if kb is not None and _proven(obj, kb, keys, cache):
        return None
    named = stack.live_key
    _drop_claim(obj)
    found = _find_own_key(obj, keys)
    if found is not None:
        stack.live_key = found.name         # renamed by the user: follow it
        if kb is None:
            return None
        return (f"The stack's record named '{named}' as its live key, but that shape key is "
                f"not Morph's: it was left untouched; Morph's result is in '{found.name}'")
    if kb is None:
        return None                         # deleted: a new live key is made
    return (f"Shape key '{named}' does not hold what Morph last wrote (edited by hand or by "
            "a script, or named by a file from elsewhere): Morph left it untouched and shows "
            "its result in a new key; delete it if it is not yours")


def _live_key_settings_ok(kb, keys):
    return (kb.value == 1.0 and not kb.mute and kb.vertex_group == ""
            and kb.relative_key == keys.reference_key and kb != keys.reference_key)


def _enforce_live_key_settings(kb, keys):
    if kb.value != 1.0:
        kb.slider_max = max(kb.slider_max, 1.0)
        kb.value = 1.0
    if kb.mute:
        kb.mute = False
    if kb.vertex_group:
        kb.vertex_group = ""
    if kb.relative_key != keys.reference_key:
        kb.relative_key = keys.reference_key


def _rescue_reference(obj, cache, kb):
    """Morph's live key became the reference key in this session (the Basis was deleted,
    or the live key was moved to the top): make it the Basis again with the rest shape
    Morph knows, and hand it over to the user."""
    restored = _restore_rest(obj, cache, kb)
    if ownership.is_legacy_live_name(kb.name):
        kb.name = "Basis"
    obj.morph.live_key = ""
    ownership.clear_live_fingerprint(obj.data.shape_keys)
    cache.touched = True
    return ("The Morph shape key had become the reference key: "
            + ("the rest shape was restored" if restored else
               "it is now the Basis (the rest shape before it could not be recovered)"))


def _restore_rest(obj, cache, kb):
    """Write the rest shape Morph knows (this session) into key ``kb`` and the mesh; False
    when it is not known (or not finite)."""
    n = len(obj.data.vertices)
    if cache.reference is None or cache.reference.shape[0] != n or not np.isfinite(
            cache.reference).all():
        return False
    flat = np.ascontiguousarray(cache.reference, dtype=np.float32).ravel()
    kb.points.foreach_set("co", flat)
    obj.data.vertices.foreach_set("co", flat)
    return True


def _rescue_bake_reference(obj, cache):
    """A baked key of Morph's became the reference key (the Basis was deleted while the
    baked key was right below it): restore the rest shape Morph knows into it (this
    session only), make it the Basis and take it off the bake list: it is the user's now."""
    keys = obj.data.shape_keys
    ref = keys.reference_key
    stack = obj.morph
    entries = ownership.bake_entries(stack.bake_keys)
    entry = next(((name, fp) for name, fp in entries if name == ref.name), None)
    if entry is None or (entry[1] and not ownership.holds(ref, entry[1])):
        return None
    restored = _restore_rest(obj, cache, ref)
    stack.bake_keys = ownership.format_bake_entries([e for e in entries if e != entry])
    ref.name = "Basis"
    cache.touched = True
    cache.key_notice = ("A baked shape key had become the reference key: it is the Basis now, "
                        + ("with the rest shape restored" if restored else
                           "holding that baked frame (the rest shape before it could not be "
                           "recovered)"))
    return cache.key_notice


def _result_applied(obj, cache):
    """Every shape key is gone while the stack had its live key. If the mesh is no longer
    the rest shape Morph knows, the result went into it (Convert to Mesh, Delete All Shape
    Keys with Apply Mix): the stack is switched off so it does not deform a second time,
    and the message says so. Keys deleted without applying leave the rest shape: the stack
    rebuilds its key as usual (None)."""
    stack = obj.morph
    if obj.data.shape_keys is not None or not stack.live_key:
        return None
    stack.live_key = ""
    stack.created_basis = False
    ref = cache.reference
    n = len(obj.data.vertices)
    if ref is not None and ref.shape[0] == n and np.array_equal(read_positions(obj.data), ref):
        return None
    stack.enabled = False
    cache.signature = None
    cache.touched = True
    cache.applied_notice = ("The stack's result is now in the mesh (its shape keys were "
                            "removed, e.g. by Convert to Mesh): the stack was switched off "
                            "so it does not deform twice; switch it on to deform this mesh")
    return cache.applied_notice


def ensure_live_key(obj, settled=False):
    """The stack's live key, checked; a new one when there is none that is Morph's.
    ``settled``: ``_verify_live_key`` just ran, so a claim still standing is proven (it is
    not proven a second time)."""
    if settled:
        kb = claimed_key(obj)
        if kb is not None and kb == obj.data.shape_keys.reference_key:
            kb = None
    else:
        kb = live_key(obj)
    if kb is not None:
        return kb
    stack = obj.morph
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
        stack.created_basis = True
    active = obj.active_shape_key_index
    kb = obj.shape_key_add(name=LIVE_KEY_NAME, from_mix=False)
    kb.slider_max = 1.0
    kb.value = 1.0
    stack.live_key = kb.name
    # Ours from its first moment: a key just made holds the reference shape.
    keys = obj.data.shape_keys
    ownership.set_live_fingerprint(keys, ownership.fingerprint(read_points(kb.points, len(kb.points))))
    # Keep the user's key active: Edit Mode and sculpting edit the active key, and
    # edits on the live key would be overwritten by the next evaluation.
    obj.active_shape_key_index = active
    return kb


_sinks = {}     # object key -> callable receiving the result instead of the live key
_bind_deferrals = {}   # object key -> callable taking long bindings (see EvalContext)
#: set while evaluating for a depsgraph whose evaluated copies carry the animation
_retime_writes = False


class deferring_binds:
    """``with live.deferring_binds(obj, take):`` long bindings met while evaluating ``obj``
    are handed to ``take(uid, key, points, bind)`` instead of made (the deformer reports
    that it is binding); ``store_binding`` puts the finished one in place."""

    def __init__(self, obj, take):
        self._key, self._take = object_key(obj), take

    def __enter__(self):
        _bind_deferrals[self._key] = self._take

    def __exit__(self, *_exc):
        _bind_deferrals.pop(self._key, None)


def failed_binding(message):
    """A binding that is not there, with the message the deformer shows instead."""
    return _FailedBinding(message)


def store_binding(obj, uid, key, points, binding):
    """A binding made outside the evaluation (the Bind operator's worker thread)."""
    cache = _caches.setdefault(object_key(obj), ObjectCache())
    cache.bindings[uid] = (key, points, binding)
    cache.signature = None


class redirected:
    """``with live.redirected(obj, sink):`` evaluations of ``obj`` hand their result
    (float32-convertible (N, 3), what the live key would hold) to ``sink`` and write no
    shape key (Bake: the result goes straight into its baked key, and the live key is not
    written as well). Note: writing any key's points tags the whole Key datablock, so
    Blender copies every key made so far at the next frame change; a long bake of a big
    mesh slows down as it goes, the same as baking with plain bpy calls."""

    def __init__(self, obj, sink):
        self._key, self._sink = object_key(obj), sink

    def __enter__(self):
        _sinks[self._key] = self._sink

    def __exit__(self, *_exc):
        _sinks.pop(self._key, None)
        cache = _caches.get(self._key)
        if cache is not None:
            cache.signature = None      # the live key was not written meanwhile


class NotFinite(Exception):
    """A result that is not finite everywhere: never written."""


def _write(obj, coords, checked=False):
    """Write ``coords`` (what the live key holds) into Morph's live key, after proving the
    key is Morph's (``_verify_live_key``; returns its notice, if any). Refuses
    (``NotFinite``) anything non-finite: no NaN or infinity ever reaches a shape key.
    ``checked``: ``coords`` is a float32 array the caller has just found finite."""
    checked = checked and isinstance(coords, np.ndarray) and coords.dtype == np.float32
    coords = np.ascontiguousarray(coords, dtype=np.float32)
    if not checked and not all_finite(coords):
        bad = int((~np.isfinite(coords)).any(axis=1).sum())
        raise NotFinite(f"the result has {bad} vertices with non-finite coordinates")
    sink = _sinks.get(object_key(obj))
    if sink is not None:
        sink(coords)
        return None
    cache = _caches.get(object_key(obj))
    # (taken while the result is still in the processor's caches; stored once written)
    fp = ownership.fingerprint(coords, None if cache is None else cache.reference,
                               None if cache is None else cache.reference_rows())
    notice = _verify_live_key(obj, cache)
    kb = ensure_live_key(obj, settled=True)
    keys = obj.data.shape_keys
    _enforce_live_key_settings(kb, keys)
    kb.points.foreach_set("co", coords.ravel())
    ownership.set_live_fingerprint(keys, fp)
    if cache is not None:
        cache.live_pointer = kb.as_pointer()
        cache.live_count = len(coords)
        cache.edited_since_write = False
    if not _in_frame_change:
        _own_writes.add(object_key(obj))
    # Tagging the Key is enough: it re-evaluates the object's mesh with the new key data
    # (Blender 5.x's foreach_set tags it as well, 4.2's does not). Tagging the Mesh too
    # only made Blender copy the mesh datablock again every frame (bench/output_probe.py).
    keys.update_tag()
    if _retime_writes:
        # A render's (or another scene's) depsgraph: our write makes it copy the Key again
        # from the original, whose animated values are not this frame's; have it evaluate
        # the Key's animation again too, or an animated user key would be lost.
        keys.update_tag(refresh={'TIME'})
    return notice


def mesh_users(obj):
    """Other mesh objects of the file that use ``obj``'s mesh (linked duplicates)."""
    mesh = obj.data
    if mesh is None or mesh.users <= 1:
        return []
    return [o for o in bpy.data.objects if o.data == mesh and o != obj]


def remove_live_key(obj):
    """Remove the live key (and a Basis that Morph added, if nothing else uses it), only
    when it is provably Morph's and no other object showing this mesh still uses it."""
    stack = obj.morph
    others = [o for o in mesh_users(obj) if _mesh_has_stack(o) and o.morph.deformers]
    kb = live_key(obj)
    keys = obj.data.shape_keys
    if kb is not None and not others:
        obj.shape_key_remove(kb)
        ownership.clear_live_fingerprint(obj.data.shape_keys)
    stack.live_key = ""
    keys = obj.data.shape_keys
    if (stack.created_basis and not others and keys is not None and len(keys.key_blocks) == 1
            and np.array_equal(read_points(keys.key_blocks[0].points, len(obj.data.vertices)),
                               read_positions(obj.data))):
        obj.shape_key_clear()       # the Basis Morph added, unchanged: the mesh keeps it
    if obj.data.shape_keys is None:
        stack.created_basis = False
    forget(obj)


# -- evaluation --------------------------------------------------------------------
def _apply(obj, d, co, ctx):
    if not math.isfinite(d.strength):
        raise kinds.DeformerError(f"{d.name}: strength is not a finite number")
    kind = kinds.KINDS.get(d.kind)
    if kind is None:
        raise kinds.DeformerError(f"{d.name}: unknown kind '{d.kind}' (newer Morph version?)")
    kind.check_parameters(d)
    matrix = frame_matrix(obj, d) if kind.uses_frame else None
    if matrix is None:
        out = kind.deform(d, co, ctx)
    else:
        lin, shift = matrix[:3, :3], matrix[:3, 3]
        try:
            inv = np.linalg.inv(lin)
        except np.linalg.LinAlgError:
            raise kinds.DeformerError(f"{d.name}: the frame object has zero scale") from None
        # in float64 there and back (the frame's placement may be far from the object)
        out = kind.deform(d, kinds.base.affine(co, matrix, np.float64), ctx)
        back = np.identity(4)
        back[:3, :3] = inv
        back[:3, 3] = -(inv @ shift)
        out = kinds.base.affine(out, back, np.float64)
    # (the caller checks the result finite, after the strength and mask below, unless
    # it is a kind's own output that its core function refuses to return non-finite)
    factor = d.strength
    if d.vertex_group:
        mask = ctx.cache.group(ctx.obj, d.vertex_group)
        factor = factor * ((1.0 - mask) if d.invert_vertex_group else mask)[:, None]
    elif factor == 1.0:
        return out, kind.finite_output and matrix is None
    return co + factor * (out - co), False


def _signature(obj, deformers, render, ctx, user_keys, n):
    parts = [render, user_keys, n]
    world = None
    for d in deformers:
        kind = kinds.KINDS.get(d.kind)
        frame = d.frame_object
        if frame is not None and world is None:
            world = tuple(map(tuple, obj.matrix_world))
        parts.append((
            d.uid, d.kind, d.strength, d.vertex_group, d.invert_vertex_group,
            d.bound_vertex_count,
            None if frame is None else (frame.name, tuple(map(tuple, frame.matrix_world)),
                                        world, kinds.in_scene(frame)),
            kind.signature(d, ctx) if kind is not None else None,
        ))
    return tuple(parts)


def _evaluate(obj, render, force, scene, depsgraph=None):
    if obj.type != 'MESH':
        return
    stack = obj.morph
    graph = depsgraph
    # During an animation render, and for a scene that is not the window's (a script's
    # ``other_scene.frame_set()``), only that depsgraph's copy carries the animated values
    # (nothing is flushed back to the original); for the active depsgraph the original has
    # them and is never stale, so it is what we read there.
    if depsgraph is None or not _reads_copies(depsgraph):
        depsgraph = None
    source = evaluated(obj, depsgraph)
    if [d.uid for d in source.morph.deformers] != [d.uid for d in stack.deformers]:
        source, depsgraph = obj, None
    okey = object_key(obj)
    mesh = obj.data
    reason = read_only_reason(obj)
    if reason:
        _set_status(okey, "", reason + ": Morph cannot evaluate its stack here "
                                       "(make the object and its mesh local)")
        return
    cache = _caches.setdefault(okey, ObjectCache())
    if obj.mode == 'EDIT':
        # The edit mesh is not written back until Edit Mode ends; leaving it re-binds.
        cache.mode = obj.mode
        _set_status(okey, "", "Paused in Edit Mode: the stack shows again when you leave it")
        return
    if cache.mode != obj.mode:
        # Leaving Edit/Weight Paint mode may have changed topology, seeds or weights, and
        # Blender's edit-mesh round trip rewrites every shape key (e.g. an edited Basis
        # moves the keys relative to it): Morph's own key, still at its place, stays Morph's.
        cache.drop_bindings()
        cache.touched = True
        if cache.mode == 'EDIT':
            cache.edited_since_write = True
        cache.mode = obj.mode
    group_names = tuple(g.name for g in obj.vertex_groups)
    if group_names != cache.group_names:
        if cache.group_names is not None:
            _follow_group_renames(obj, cache.group_names, group_names)
        cache.group_names = group_names
        cache.drop_weights()
    keys = mesh.shape_keys
    notice = None
    shared, owner = _shared_mesh(obj)
    if owner is not None:
        # Another object's stack shows on this mesh: this one writes, claims and repairs
        # nothing (only the stack that is shown may).
        _set_status(okey, "", f"Shares its mesh '{mesh.name}' with '{owner.name}', whose Morph "
                              f"stack is shown on both: press Make Single User to give "
                              f"'{obj.name}' a mesh of its own")
        return
    claimed = claimed_key(obj)
    if stack.live_key and (claimed is None or claimed == keys.reference_key
                           or cache.live_pointer != claimed.as_pointer()):
        # Renamed, deleted, promoted to reference, or not seen yet in this session:
        # settle which key is Morph's before the rest shape is read.
        notice = _verify_live_key(obj, cache)
    if keys is not None and stack.bake_keys:
        notice = _rescue_bake_reference(obj, cache) or notice
    applied = _result_applied(obj, cache)
    if applied:
        _set_status(okey, "", applied)
        return
    keys = mesh.shape_keys
    if keys is not None and not keys.use_relative:
        _set_status(okey, "", "Absolute shape keys (Relative off) are not supported: turn "
                              "Relative on in the Shape Keys panel")
        return
    if render and not any(d.enabled and d.show_render != d.show_viewport
                          for d in source.morph.deformers):
        render = False      # the same stack: the viewport's result and signature hold
    deformers = active_deformers(source.morph, render)
    n = len(mesh.vertices)
    if not deformers:
        cache.outputs.clear()
    if not deformers and (cache.touched or cache.reference is None
                          or cache.reference.shape[0] != n):
        # Not evaluating (baked, off): still know the rest shape a repair would restore.
        try:
            rest, cache.reference = read_rest(obj, depsgraph)
            if cache.rest is not None and not _same_points(cache.rest, rest):
                cache.rest_version += 1     # what was derived from the old one is stale
            cache.rest = rest
            cache.rest32 = None         # the next live evaluation reads it again
            cache.touched = False
        except RestProblem:
            pass
    if not deformers:
        if live_key(obj) is not None and cache.signature != ("off", n):
            try:
                notice = _write(obj, read_rest(obj)[1]) or notice
            except (RestProblem, NotFinite) as exc:
                _set_status(okey, "", _sentence(exc))
                return
            cache.signature = ("off", n)
        _set_status(okey, "", None if stack.baked or stack.enabled else cache.applied_notice)
        _set_note(okey, "Baked: free the bake to edit the stack live" if stack.baked
                  else notice or cache.key_notice)
        return
    cache.applied_notice = None
    if n == 0:
        _set_status(okey, "", "The mesh has no vertices: nothing to deform")
        return

    user_keys = user_key_state(obj, depsgraph)
    if user_keys != cache.user_keys:
        cache.user_keys = user_keys
        cache.touched = True
    if cache.touched or cache.rest32 is None or cache.rest.shape[0] != n:
        try:
            rest, ref = read_rest(obj, depsgraph, lambda name: cache.group(obj, name))
        except RestProblem as exc:
            # Nothing to deform: the live key keeps the last good result (finite).
            _set_status(okey, "", _sentence(exc) + ": Morph shows its last good result")
            cache.signature = None
            return
        same = False
        cache.rest_reads += 1
        if cache.rest is None or cache.rest.shape != rest.shape:
            cache.drop_bindings()
        elif not np.array_equal(cache.rest, rest):
            cache.rest_version += 1
            cache.signature = None
        else:
            same = cache.rest32 is not None
        if not same:
            cache.rest = rest
            # The stack runs in float32 like Blender's own modifiers (the result is float32
            # anyway, and float32 trigonometry is many times faster).
            cache.rest32 = rest.astype(np.float32)
        # (an unchanged rest shape keeps its arrays: what was bound or kept from them holds)
        cache.reference = ref
        cache.rest_is_reference = bool(np.array_equal(cache.rest32, ref))
        cache.touched = False

    ctx = EvalContext(obj, cache, scene_time(scene), graph, source.matrix_world, deformers)
    ctx.force = force
    sig = _signature(source, deformers, render, ctx, user_keys, n)
    kb = claimed_key(obj)
    if (not force and sig == cache.signature and kb is not None
            and kb.as_pointer() == cache.live_pointer and _live_key_settings_ok(kb, keys)):
        return      # nothing changed (every write proves the key first: see _write)

    stale = [d for d in deformers
             if kinds.KINDS.get(d.kind) is not None and kinds.KINDS[d.kind].needs_binding
             and d.bound_vertex_count not in (0, n)]
    for d in deformers:
        _set_status(okey, d.uid, None)
    if stale:
        for d in stale:
            _set_status(okey, d.uid, f"Needs rebind: bound to {d.bound_vertex_count} vertices, "
                                     f"the mesh now has {n}", NEEDS_BIND)
        _set_status(okey, "", "A deformer needs rebinding: showing the rest shape")
        notice = _write(obj, cache.reference) or notice
        cache.signature = sig
        return

    co = cache.rest32
    # In a stack of several deformers, one whose settings and input did not change gives
    # its last output again (an animated deformer re-evaluates only itself and those after).
    # (``force``: everything is evaluated again, and kept for the next time)
    keep_outputs = len(deformers) > 1
    if not keep_outputs:
        cache.outputs.clear()
    for index, d in enumerate(deformers):
        kind = kinds.KINDS.get(d.kind)
        if kind is not None and kind.needs_binding and d.bound_vertex_count == 0:
            cache.outputs.pop(d.uid, None)
            _set_status(okey, d.uid, "Not bound yet: press Bind", NEEDS_BIND)
            continue
        part = (index, sig[3 + index])
        kept = cache.outputs.get(d.uid) if keep_outputs and not force else None
        if kept is not None and kept[0] == part and kept[1] is co:
            co = kept[2]
            _set_status(okey, d.uid, kept[3], WARNING)
            continue
        cache.outputs.pop(d.uid, None)
        try:
            out, known_finite = _apply(source, d, co, ctx)
            if not known_finite and not all_finite(out):
                raise kinds.DeformerError("its result is not finite (check the parameters): "
                                          "it is skipped")
        except kinds.DeformerError as exc:
            _set_status(okey, d.uid, _deformer_message(d, exc))
        except MemoryError:
            _set_status(okey, d.uid, "not enough memory to evaluate it: it is skipped (it is "
                                     "tried again when one of its inputs changes)")
        else:
            warning = ctx.warnings.get(d.uid)
            _set_status(okey, d.uid, warning, WARNING)
            if keep_outputs:
                cache.outputs[d.uid] = (part, co, out, warning)
            co = out
    for uid in set(cache.outputs) - {d.uid for d in deformers}:
        del cache.outputs[uid]          # removed or switched off: nothing kept for it
    result = co if cache.rest_is_reference else cache.reference + (co - cache.rest)
    problem = None
    try:
        # each deformer's output was found finite above (and the rest is)
        notice = _write(obj, result, checked=result is co) or notice
    except NotFinite as exc:
        problem = _sentence(exc) + ": nothing was written, the last good result stays"
    _set_status(okey, "", problem)
    _set_note(okey, notice or cache.key_notice or shared)
    cache.signature = sig


def _shared_mesh(obj):
    """(notice, owner): objects sharing ``obj``'s mesh share its shape keys, so one stack's
    result is shown on all of them. The stack shown is that of the first object by name
    whose stack has deformers; ``owner`` is that object when it is not ``obj`` (then ``obj``
    must not write), and ``notice`` says who else shows ``obj``'s result."""
    others = mesh_users(obj)
    if not others:
        return None, None
    stacked = sorted((o for o in others + [obj] if o.morph.deformers), key=lambda o: o.name)
    if stacked and stacked[0] != obj and obj.morph.deformers:
        return None, stacked[0]
    names = ", ".join(f"'{o.name}'" for o in sorted(others, key=lambda o: o.name)[:3])
    more = " ..." if len(others) > 3 else ""
    return (f"Its mesh '{obj.data.name}' is also used by {names}{more}, which show this "
            f"stack's result too: press Make Single User to deform only '{obj.name}'"), None


def _sentence(exc):
    text = kinds.user_message(str(exc))
    return text[:1].upper() + text[1:]


def _deformer_message(d, exc):
    """A deformer's message without a leading copy of its own name (the panel and
    ``problems`` add the name once)."""
    text = kinds.user_message(str(exc))
    for prefix in (f"{d.name}: ", f"{kinds.KINDS[d.kind].label}: " if d.kind in kinds.KINDS
                   else None):
        if prefix and text.startswith(prefix):
            text = text[len(prefix):]
    return text


def _reads_copies(depsgraph):
    """Must animated values be read from ``depsgraph``'s evaluated copies?"""
    if getattr(depsgraph, "mode", 'VIEWPORT') == 'RENDER':
        return True
    try:
        context_scene = bpy.context.scene
        graph_scene = depsgraph.scene
        active = bpy.context.view_layer.depsgraph
    except (AttributeError, ReferenceError, RuntimeError):
        return False
    if context_scene is None or graph_scene is None:
        return False
    if getattr(graph_scene, "original", graph_scene) != context_scene:
        return True         # another scene's frame_set
    # A depsgraph of its own (an exporter stepping frames): only the active one writes
    # animated values back to the originals.
    return active is not None and depsgraph.as_pointer() != active.as_pointer()


def _context_depsgraph():
    try:
        return bpy.context.evaluated_depsgraph_get()
    except (AttributeError, RuntimeError):
        return None


def read_only_reason(obj):
    """Why Morph must not write this object's mesh data, or None."""
    mesh = obj.data
    keys = getattr(mesh, "shape_keys", None)
    for data in (obj, mesh, keys):
        if data is not None and getattr(data, "override_library", None) is not None:
            return "Library override (its shape keys cannot be written)"
    if obj.library is not None or getattr(mesh, "library", None) is not None:
        return "Linked from a library (read-only)"
    return None


def problems(obj):
    """Messages of the object and its deformers after the last evaluation, each naming
    the object (and the deformer)."""
    okey = object_key(obj)
    found = [f"'{obj.name}': {_status[(okey, '')]}"] if (okey, "") in _status else []
    found += [f"'{obj.name}', {d.name}: {_status[(okey, d.uid)]}" for d in obj.morph.deformers
              if (okey, d.uid) in _status]
    return found


def notes(obj):
    """The object's notice (what Morph found and did, not a problem), naming the object."""
    note = _notes.get(object_key(obj))
    return [f"'{obj.name}': {note}"] if note else []


def _follow_group_renames(obj, old, new):
    """A vertex group renamed in place: deformers referring to it follow (like modifiers)."""
    if len(old) != len(new):
        return
    renamed = {a: b for a, b in zip(old, new) if a != b and a not in new}
    if not renamed:
        return
    for d in obj.morph.deformers:
        if d.vertex_group in renamed:
            d.vertex_group = renamed[d.vertex_group]
        if d.seed_group in renamed:
            d.seed_group = renamed[d.seed_group]


def _is_rendering(depsgraph=None):
    if render_active:
        return True
    return depsgraph is not None and getattr(depsgraph, "mode", 'VIEWPORT') == 'RENDER'


def _evaluate_guarded(obj, render, force, scene, depsgraph=None):
    """One object's evaluation; an unexpected error is reported on that object and the
    rest of the scene still evaluates (a handler must never stop on one object)."""
    global _retime_writes
    _retime_writes = depsgraph is not None and _reads_copies(depsgraph)
    try:
        _evaluate(obj, render, force, scene, depsgraph)
    except MemoryError:
        _set_status(object_key(obj), "", "Not enough memory to evaluate the Morph stack: it is "
                                         "tried again when one of its inputs changes")
    except (kinds.DeformerError, NotFinite) as exc:
        _set_status(object_key(obj), "", _sentence(exc))
    except (ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError,
            lattices.LatticeError, curves.CurveError) as exc:
        _set_status(object_key(obj), "", f"Morph could not evaluate this object: "
                                         f"{kinds.user_message(str(exc))}")
        traceback.print_exc()


def evaluate_object(obj, render=None, force=False, scene=None):
    """Evaluate one object's stack now (no-op when unchanged unless ``force``)."""
    global _busy
    if _busy:
        return
    _busy = True
    try:
        _evaluate_guarded(obj, _is_rendering() if render is None else render, force,
                          scene or bpy.context.scene)
    finally:
        _busy = False


_in_frame_change = False


def evaluate_frame(scene, depsgraph, meshes=None):
    """Frame-change entry: writes here are evaluated by the frame update itself.
    ``meshes``: the scene's mesh objects when the caller already has them."""
    global _in_frame_change
    _in_frame_change = True
    # Tagged updates are evaluated by the frame change without a depsgraph_update_post:
    # a mark left by an earlier write would hide the next genuine edit.
    _own_writes.clear()
    try:
        evaluate_all(scene, depsgraph, meshes=meshes)
    finally:
        _in_frame_change = False


class suspended:
    """``with live.suspended():`` parameter updates inside do not evaluate (batch edits)."""

    def __enter__(self):
        global _busy
        self._was, _busy = _busy, True

    def __exit__(self, *_exc):
        global _busy
        _busy = self._was


def has_stack(obj):
    return obj.type == 'MESH' and _mesh_has_stack(obj)


def _mesh_has_stack(obj):
    return len(obj.morph.deformers) > 0 or obj.morph.live_key != ""


def meshes_and_lattices(objects):
    """``(mesh objects, lattice objects)`` of ``objects``, each object's type read once:
    the handlers look at no other object, and they run every frame in scenes that may
    hold thousands of objects (bench/output_probe.py measures it)."""
    meshes, lattices = [], []
    for obj in objects:
        kind = obj.type
        if kind == 'MESH':
            meshes.append(obj)
        elif kind == 'LATTICE':
            lattices.append(obj)
    return meshes, lattices


def evaluate_all(scene=None, depsgraph=None, force=False, meshes=None):
    """Evaluate every Morph stack in ``scene`` (all objects of the file when None),
    reading animated parameters from ``depsgraph`` when given. ``meshes``: the mesh
    objects to consider when the caller already sorted them (``meshes_and_lattices``)."""
    global _busy
    if _busy:
        return
    _busy = True
    try:
        render = _is_rendering(depsgraph)
        if meshes is None:
            objects = scene.objects if scene is not None else bpy.data.objects
            meshes = meshes_and_lattices(objects)[0]
        current = scene or bpy.context.scene
        for obj in meshes:
            if _mesh_has_stack(obj):
                _evaluate_guarded(obj, render, force, current, depsgraph)
    finally:
        _busy = False


def touch(obj):
    """The object's mesh may have changed: re-read its rest shape on next evaluation.
    Unless the change was Morph's own write, vertex-group weights are re-read too (a
    vertex group operator such as Invert or Normalize changes only them)."""
    okey = object_key(obj)
    cache = _caches.get(okey)
    if cache is None:
        return
    cache.touched = True
    if okey in _own_writes:
        _own_writes.discard(okey)
    else:
        cache.drop_weights()


def invalidate(obj):
    """Drop the object's bindings (vertex groups, distances): recomputed on next use."""
    cache = _caches.get(object_key(obj))
    if cache is not None:
        cache.drop_bindings()
        cache.touched = True


def forget(obj):
    okey = object_key(obj)
    _caches.pop(okey, None)
    _notes.pop(okey, None)
    for k in [k for k in _status if k[0] == okey]:
        del _status[k]
        _codes.pop(k, None)


def clear_all():
    _caches.clear()
    _status.clear()
    _codes.clear()
    _notes.clear()
    _own_writes.clear()


def stack_offset(obj):
    """``stack(rest) - rest`` per vertex (float64 (N, 3)) after a fresh evaluation: what the
    live key adds on top of the reference key. Raises DeformerError with the first problem
    of the object or its deformers when the stack cannot give a complete result."""
    evaluate_object(obj, force=True)
    trouble = problems(obj)
    if trouble:
        raise kinds.DeformerError(trouble[0])
    cache = _caches.get(object_key(obj))
    kb = live_key(obj)
    if cache is None or kb is None or cache.reference is None:
        raise kinds.DeformerError("the stack has no result")
    n = len(obj.data.vertices)
    return read_points(kb.points, n).astype(np.float64) - cache.reference


def stack_is_animated(obj):
    """Does the object's live stack change over time (keyframed or driven deformer
    parameters, animated control objects or frame objects, a matrix field using t)?"""
    if not obj.morph.deformers or obj.morph.baked:
        return False

    def animated(idb):
        anim = getattr(idb, "animation_data", None)
        if anim is not None and (anim.action is not None or len(anim.drivers)):
            return True
        data = getattr(idb, "data", None)
        keys = getattr(data, "shape_keys", None)
        return data is not None and (getattr(getattr(data, "animation_data", None), "action",
                                             None) is not None or
                                     (keys is not None and keys.animation_data is not None))

    anim = obj.animation_data
    if anim is not None:
        paths = [fc.data_path for fc in getattr(anim.action, "fcurves", ()) or ()]
        paths += [fc.data_path for fc in anim.drivers]
        if any(p.startswith("morph.") for p in paths) or (anim.action is not None
                                                          and not paths):
            return True
    for d in obj.morph.deformers:
        kind = kinds.KINDS.get(d.kind)
        for name in (kind.controls if kind is not None else ()) + ("frame_object",):
            control = getattr(d, name, None)
            if control is not None and animated(control):
                return True
        if d.kind == 'MATRIX_FIELD':
            try:
                if kind.compiled(d).uses_time:
                    return True
            except kinds.DeformerError:
                pass
    return False


def cache_of(obj):
    """The object's live cache (bindings, rest shape, what kinds keep), or None."""
    return _caches.get(object_key(obj))


def is_busy():
    """True while Morph itself evaluates (handlers must not re-enter)."""
    return _busy


kinds.connect(evaluate_object, invalidate)
