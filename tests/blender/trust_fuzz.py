# SPDX-License-Identifier: GPL-3.0-or-later
"""Trust fuzzer (issue 12): a seeded, stateful random session in Blender that checks, after
every step, that Morph wrote or removed only data it made.

The fuzzer keeps its own **model** of the user's data: for every mesh of the user's objects,
the vertex positions and every user shape key (any key that is not Morph's: Morph's keys
are a stack's live key ``obj.morph.live_key`` and the ``MorphBake.*`` keys its
``obj.morph.bake_keys`` lists) with its coordinates (bytes), value, relative key, vertex
group, mute and slider range, their order; and every object's vertex groups with their
weights. Edits that a user or a script makes (add, remove, rename, reorder shape keys and
vertex groups, change values, NaN included, write coordinates, delete control objects,
linked duplicates) update the model, read back from Blender right after the edit (no Morph
code runs in between). Morph's operators, parameter edits (NaN, inf and huge values
included), frame changes, undo and save/reopen must leave the model bit for bit unchanged,
except what is documented to change it:

- *Apply* (``morph.apply_stack``) moves the mesh and every user key by the stack's offset
  (checked: one common offset, the same names and settings), the shown shape is kept;
- *Bake* adds only ``MorphBake.*`` keys it lists; *Capture* adds one user key;
- the blend-space operators set their target keys' values to 0;
- a live key that became the reference key (the Basis deleted or moved) is repaired: the
  mesh and the new Basis get the rest shape before the edit back.

After every step it also checks: no NaN/inf in any shape key, the mesh, or a Morph value the
fuzzer did not make non-finite itself; no traceback on stderr (handlers); no Python
exception from an operator (a refusal must be a report); every key that is not the user's is
claimed by a stack. A key Morph claimed and then no longer claims (nothing of the user's
written, but Morph lost track of it) is a *note*, printed with the summary, not a violation.

Caveat: Blender 4.2/4.5 run the depsgraph handlers inside some operators the fuzzer uses for
user edits (``object.shape_key_move``, ``object.mode_set``), so what Morph does during those
is read into the model as the edit's result; 5.3 does not (every edit is plain RNA there).

The seed is printed (``trust fuzzer seed N, replay with MORPH_TRUST_SEED=N``); the step count
comes from ``MORPH_TRUST_STEPS``. A violation raises :class:`TrustViolation` naming the seed,
the step, the last steps and what differs.

Used by ``tests/blender/test_trust_fuzz.py`` (a short run, and the minimal repro of each bug it
found) and ``bench/load.py --trust-steps`` (a long run).
"""

import contextlib
import math
import os
import random
import re
import tempfile
import time

import bmesh
import bpy
import numpy as np

from tests.blender.support import ADDON_MODULE, addon_module, captured_stderr

SEED_ENV = "MORPH_TRUST_SEED"
STEPS_ENV = "MORPH_TRUST_STEPS"
DEFAULT_SEED = 12
SHORT_STEPS = 250
LONG_STEPS = 3000
HISTORY = 20          # steps shown with a violation
UNDO_DEPTH = 40       # undo steps the fuzzer may go back
MAX_DEFORMERS = 5     # per object: longer stacks only cost time
MAX_KEYS = 10         # user shape keys per mesh
#: names Morph gives its keys (a key so named that is not the user's is Morph's)
MORPH_MADE = re.compile(r"^(Morph(\.\d{3})*|MorphBake\.\d{4}(\.\d{3})*)$")
MAX_GROUPS = 8        # vertex groups per object

#: Bugs the fuzzer found that are not fixed yet: name -> (what goes wrong, the step kinds
#: that provoke it). While a name is listed, the seeded runs leave those step kinds out and
#: its minimal repro in test_trust_fuzz is an expected failure. Remove the entry when the bug
#: is fixed: the steps come back into the random runs and the repro must pass.
KNOWN_BUGS = {}


class TrustViolation(AssertionError):
    """Morph changed user data, wrote something non-finite, raised or printed a traceback."""


def live():
    return addon_module("operators.live")


def env_seed(default=DEFAULT_SEED):
    value = os.environ.get(SEED_ENV)
    return int(value) if value not in (None, "") else default


def env_steps(default=SHORT_STEPS):
    value = os.environ.get(STEPS_ENV)
    return int(value) if value not in (None, "") else default


def disabled_steps(known=None):
    """Step kinds left out while their bug is open (``known``: bug names, default all of
    KNOWN_BUGS)."""
    out = set()
    for name in (KNOWN_BUGS if known is None else known):
        out.update(KNOWN_BUGS[name][1])
    return out


# -- reading Blender's state ------------------------------------------------------------
def _co(collection, n, attr="co"):
    buf = np.empty(n * 3, dtype=np.float32)
    if n:
        collection.foreach_get(attr, buf)
    return buf.reshape(-1, 3)


def _f32(x):
    return np.float32(x).tobytes()


def key_record(kb, n):
    return {
        "co": _co(kb.points, n),
        "value": _f32(kb.value),
        "relative": kb.relative_key.name,
        "vgroup": kb.vertex_group,
        "mute": kb.mute,
        "slider": (_f32(kb.slider_min), _f32(kb.slider_max)),
        "interpolation": kb.interpolation,
    }


def group_weights(obj):
    """{group name: float32 bytes of each vertex's weight (NaN bit pattern for 'not in')}"""
    n = len(obj.data.vertices)
    out = {}
    index = {g.index: g.name for g in obj.vertex_groups}
    arrays = {g.name: np.full(n, np.nan, dtype=np.float32) for g in obj.vertex_groups}
    absent = np.frombuffer(np.array([0x7fc0dead], dtype=np.uint32).tobytes(), np.float32)[0]
    for a in arrays.values():
        a[:] = absent
    for v in obj.data.vertices:
        for g in v.groups:
            name = index.get(g.group)
            if name is not None:
                arrays[name][v.index] = g.weight
    for name, a in arrays.items():
        out[name] = a.tobytes()
    return out


def morph_claimed(mesh):
    """Names of the keys of ``mesh`` that a stack of an object using it claims."""
    names = set()
    lv = live()
    for obj in bpy.data.objects:
        if obj.type == 'MESH' and obj.data == mesh:
            if obj.morph.live_key:
                names.add(obj.morph.live_key)
            names.update(lv.bake_key_names(obj.morph))
    return names


def mesh_users(mesh):
    return [o for o in bpy.data.objects if o.type == 'MESH' and o.data == mesh]


# -- the model --------------------------------------------------------------------------
class MeshModel:
    """What the user's data of one mesh must be."""

    def __init__(self):
        self.verts = None
        self.keys = {}          # name -> key_record
        self.order = []         # user key names in key-block order
        self.morph_basis = None  # a Basis Morph added itself (it may go with the last key)
        self.orphans = set()    # Morph's keys a script made unclaimed (crafted lists): junk
        self.script_nan_values = set()  # Morph's keys a script gave a NaN value (until reset)
        self.claimed = set()    # keys a stack claimed at the last check
        self.pending_rescue = None  # (float32 (N, 3) the rest shape a repair must restore,
        #                             whether the lost reference was Morph's own Basis, the
        #                             step, the mesh positions before the edit)

    def copy(self):
        m = MeshModel()
        m.verts = self.verts
        m.keys = {k: dict(v) for k, v in self.keys.items()}
        m.order = list(self.order)
        m.morph_basis = self.morph_basis
        m.orphans = set(self.orphans)
        m.script_nan_values = set(self.script_nan_values)
        m.claimed = set(self.claimed)
        m.pending_rescue = self.pending_rescue
        return m


class Model:
    def __init__(self):
        self.meshes = {}        # mesh name -> MeshModel
        self.objects = {}       # object name -> {"mesh": name, "groups": {...}}
        self.poisoned = {}      # object name -> set of Morph props the fuzzer made non-finite

    def copy(self):
        m = Model()
        m.meshes = {k: v.copy() for k, v in self.meshes.items()}
        m.objects = {k: {"mesh": v["mesh"], "groups": dict(v["groups"])}
                     for k, v in self.objects.items()}
        m.poisoned = {k: set(v) for k, v in self.poisoned.items()}
        return m


def read_mesh_model(mesh, user_names, previous=None):
    """A MeshModel of ``mesh`` now, the keys ``user_names`` (those present) as user keys."""
    m = previous.copy() if previous is not None else MeshModel()
    n = len(mesh.vertices)
    m.verts = _co(mesh.vertices, n)
    m.keys, m.order = {}, []
    keys = mesh.shape_keys
    if keys is not None:
        for kb in keys.key_blocks:
            if kb.name in user_names:
                m.keys[kb.name] = key_record(kb, n)
                m.order.append(kb.name)
    if m.morph_basis not in m.keys:
        m.morph_basis = None
    return m


def _differs(a, b):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape != b.shape or a.tobytes() != b.tobytes()
    return a != b


def _describe(field, a, b):
    if isinstance(a, np.ndarray):
        if a.shape != b.shape:
            return f"{field}: shape {b.shape} (expected {a.shape})"
        bad = np.flatnonzero(np.any(a.reshape(len(a), -1) != b.reshape(len(b), -1), axis=1)
                             | ~np.all(np.isfinite(b.reshape(len(b), -1)), axis=1))
        i = int(bad[0]) if len(bad) else 0
        with np.errstate(all="ignore"):
            dev = float(np.nanmax(np.abs(a.astype(np.float64) - b))) if a.size else 0.0
        return (f"{field}: {len(bad)} of {len(a)} points differ (max deviation {dev:g}; "
                f"point {i}: expected {a[i].tolist()}, found {b[i].tolist()})")
    if isinstance(a, bytes) and len(a) == 4:
        a, b = np.frombuffer(a, np.float32)[0], np.frombuffer(b, np.float32)[0]
    elif isinstance(a, tuple) and a and isinstance(a[0], bytes):
        a = tuple(float(np.frombuffer(x, np.float32)[0]) for x in a)
        b = tuple(float(np.frombuffer(x, np.float32)[0]) for x in b)
    return f"{field}: {b!r} (expected {a!r})"


def _finite_bytes(value):
    return bool(np.isfinite(np.frombuffer(value, np.float32)[0]))


# -- values thrown at Morph ---------------------------------------------------------------
NASTY_FLOATS = (float("nan"), float("inf"), float("-inf"), 1e30, -1e30, 3e38, 1e-30, 0.0)
FLOAT_PROPS = {
    'TAPER': ("start_scale", "end_scale", "limit_min", "limit_max"),
    'TWIST': ("twist_factor", "limit_min", "limit_max"),
    'BEND': ("bend_rate", "bend_center"),
    'MATRIX_FIELD': ("param_a", "param_b", "param_c"),
    'WARP': (),
    'FFD': ("ffd_falloff",),
    'GRID2D': (),
    'POLYLINE': (),
    'BLEND_SPACE': (),
}
NICE_FLOATS = {
    "start_scale": (0.5, 1.0, 1.5), "end_scale": (0.0, 0.4, 1.2), "twist_factor": (-2, 0.5, 3),
    "bend_rate": (-0.8, 0.3, 1.0), "bend_center": (-1.0, 0.0, 0.5), "param_a": (0, 0.5, 2),
    "param_b": (0, 1.0), "param_c": (0, -1.0), "limit_min": (-1.0, -0.3), "limit_max": (0.2, 1.0),
    "ffd_falloff": (0.0, 0.5, 2.0), "strength": (0.0, 0.5, 1.0, -1.0, 2.0),
}
VECTOR_PROPS = {'WARP': ("displacement",), 'BLEND_SPACE': ("blend_position",)}
MATRIX_EXPRESSIONS = ("1", "0", "a*z", "1 + 0.2*sin(3*t)", "x*1e30", "1/0", "z**400",
                      "b", "sqrt(-1)", "nan", "1e308*1e308", "x/y", "log(0)")
KEYFRAMABLE = ("strength", "twist_factor", "end_scale", "bend_rate", "param_a")
MESH_KINDS = ('TAPER', 'TWIST', 'BEND', 'MATRIX_FIELD', 'WARP')


def tracebacks(text):
    """Each traceback printed in ``text``, whole (up to its exception line)."""
    lines = text.splitlines()
    out = []
    for i, line in enumerate(lines):
        if "Traceback (most recent call last)" in line:
            end = i + 1
            while end < len(lines) and (lines[end].startswith(" ") or not lines[end].strip()):
                end += 1
            out.append("\n".join(lines[i:end + 1][-40:]))
    return out


def _is_traceback_error(text):
    return "Traceback" in text or "Python:" in text


class Session:
    """One seeded run. ``run(steps)`` raises TrustViolation on the first violation."""

    def __init__(self, seed, known=(), tmpdir=None, echo=None):
        """``known``: names of open KNOWN_BUGS the run steers clear of (their step kinds
        are left out); () finds everything."""
        self.seed = seed
        self.rng = random.Random(seed)
        self.known = set(known)
        self.disabled = disabled_steps(self.known)
        self.tmpdir = tmpdir        # made on the first save when None
        self.echo = echo
        self.log = []            # (step number, description)
        self.counts = {}         # step kind -> how many ran
        self.times = {}          # step kind -> seconds (the step, settling, checks)
        self.refused = 0         # operator refusals (reports), fine
        self.step_no = 0
        self.model = Model()
        self.history = []        # models at each undo push (last: now)
        self.redo = []
        self.notes = []          # findings that are not violations (Morph lost track of a key)
        self.names = 0
        self.saves = 0

    # -- scene ---------------------------------------------------------------------
    def setup(self):
        bpy.ops.wm.read_homefile(use_empty=True)
        if ADDON_MODULE not in bpy.context.preferences.addons:
            bpy.ops.preferences.addon_enable(module=ADDON_MODULE)
        bpy.context.preferences.edit.undo_steps = UNDO_DEPTH + 10
        scene = bpy.context.scene
        scene.frame_start, scene.frame_end = 1, 10
        scene.frame_set(1)
        bpy.ops.mesh.primitive_cylinder_add(vertices=8, depth=2.0)
        a = bpy.context.object
        a.name = "A"
        a.data.name = "A"
        bpy.ops.object.mode_set(mode='EDIT')
        bpy.ops.mesh.select_all(action='SELECT')
        bpy.ops.mesh.subdivide(number_cuts=2)
        bpy.ops.object.mode_set(mode='OBJECT')
        a.shape_key_add(name="Basis", from_mix=False)
        for name, scale in (("Wide", (1.5, 1.0, 1.0)), ("Tall", (1.0, 1.0, 1.4))):
            kb = a.shape_key_add(name=name, from_mix=False)
            kb.points.foreach_set("co", (_co(a.data.vertices, len(a.data.vertices))
                                         * np.float32(scale)).ravel())
        a.data.shape_keys.key_blocks["Wide"].value = 0.3
        g = a.vertex_groups.new(name="seeds")
        g.add([0, 1, 2], 1.0, 'REPLACE')
        g = a.vertex_groups.new(name="mask")
        g.add(list(range(0, len(a.data.vertices), 2)), 0.5, 'REPLACE')
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=5, y_subdivisions=5, size=2.0,
                                        location=(4, 0, 0))
        b = bpy.context.object
        b.name = "B"
        b.data.name = "B"
        g = b.vertex_groups.new(name="seeds")
        g.add([0, 7], 1.0, 'REPLACE')
        bpy.ops.object.empty_add(location=(0, 0, 1))
        bpy.context.object.name = "Frame"
        bpy.ops.object.camera_add(location=(2, -12, 1), rotation=(1.5, 0, 0))
        scene.camera = bpy.context.object
        scene.render.engine = 'BLENDER_WORKBENCH'
        scene.render.resolution_x = scene.render.resolution_y = 4
        self.model = Model()
        for obj in (a, b):
            self.adopt_object(obj)
        self.push("start")

    def adopt_object(self, obj, user_names=None):
        """Add a user object (and its mesh) to the model as it is now."""
        mesh = obj.data
        if mesh.name not in self.model.meshes:
            keys = mesh.shape_keys
            names = set(user_names if user_names is not None else
                        ([kb.name for kb in keys.key_blocks] if keys else []))
            self.model.meshes[mesh.name] = read_mesh_model(mesh, names)
        self.model.objects[obj.name] = {"mesh": mesh.name, "groups": group_weights(obj)}
        self.model.poisoned.setdefault(obj.name, set())

    def user_objects(self):
        return [bpy.data.objects[n] for n in sorted(self.model.objects)
                if n in bpy.data.objects]

    def reread(self, mesh_name, added=(), removed=(), renamed=None):
        """A user edit of ``mesh_name`` happened: the model is Blender's state now, with
        the user key set changed by ``added``/``removed``/``renamed``."""
        old = self.model.meshes[mesh_name]
        names = set(old.order)
        for a, b in (renamed or {}).items():
            names.discard(a)
            names.add(b)
        names -= set(removed)
        names |= set(added)
        mesh = bpy.data.meshes[mesh_name]
        new = read_mesh_model(mesh, names, old)
        if renamed and old.morph_basis in renamed:
            new.morph_basis = renamed[old.morph_basis]
        self.model.meshes[mesh_name] = new
        for name, o in self.model.objects.items():
            if o["mesh"] == mesh_name and name in bpy.data.objects:
                o["groups"] = group_weights(bpy.data.objects[name])

    def reread_groups(self, obj):
        """Weights live in the mesh: every user object sharing it is re-read."""
        for name, o in self.model.objects.items():
            other = bpy.data.objects.get(name)
            if other is not None and other.data == obj.data:
                o["groups"] = group_weights(other)

    # -- undo history ----------------------------------------------------------------
    def push(self, label):
        bpy.ops.ed.undo_push(message=label[:60])
        self.history.append(self.model.copy())
        del self.history[:-UNDO_DEPTH]
        self.redo.clear()

    # -- the checks ------------------------------------------------------------------
    def check(self, extra=()):
        problems = list(extra)
        model = self.model
        for oname, o in model.objects.items():
            obj = bpy.data.objects.get(oname)
            if obj is None:
                problems.append(f"object '{oname}' is gone")
                continue
            if obj.data.name != o["mesh"]:
                problems.append(f"object '{oname}' now uses mesh '{obj.data.name}' "
                                f"(expected '{o['mesh']}')")
                continue
            groups = group_weights(obj)
            if list(groups) != list(o["groups"]):
                problems.append(f"'{oname}' vertex groups {list(groups)} (expected "
                                f"{list(o['groups'])})")
            else:
                for g, w in o["groups"].items():
                    if groups[g] != w:
                        problems.append(f"'{oname}' vertex group '{g}' weights changed")
            problems += self.check_morph_values(obj)
        for mname, m in model.meshes.items():
            mesh = bpy.data.meshes.get(mname)
            if mesh is None:
                problems.append(f"mesh '{mname}' is gone")
                continue
            problems += self.check_mesh(mname, mesh, m)
        return problems

    _float_props = None

    def check_morph_values(self, obj):
        out = []
        allowed = self.model.poisoned.get(obj.name, set())
        deformers = obj.morph.deformers
        if deformers and Session._float_props is None:
            Session._float_props = [(p.identifier, bool(getattr(p, "is_array", False)))
                                    for p in deformers[0].bl_rna.properties
                                    if p.type == 'FLOAT']
        for i, d in enumerate(deformers):
            for ident, is_array in Session._float_props or ():
                if ident in allowed:
                    continue
                value = getattr(d, ident)
                values = tuple(value) if is_array else (value,)
                if not all(map(math.isfinite, values)):
                    out.append(f"'{obj.name}' deformer {i} ({d.name}) {ident} = "
                               f"{values} is not finite (Morph wrote it)")
            for j, p in enumerate(d.polyline_rest):
                if not all(math.isfinite(v) for v in p.co):
                    out.append(f"'{obj.name}' {d.name} polyline_rest[{j}] = {tuple(p.co)}")
        return out

    def check_mesh(self, mname, mesh, m):
        out = []
        n = len(mesh.vertices)
        verts = _co(mesh.vertices, n)
        keys = mesh.shape_keys
        blocks = list(keys.key_blocks) if keys is not None else []
        present = {kb.name: kb for kb in blocks}
        claimed = morph_claimed(mesh)
        # A repair of a live key that became the reference key.
        if m.pending_rescue is not None:
            ref = blocks[0] if blocks else None   # (4.5 updates reference_key late)
            rest, was_morph_basis, since, old_verts = m.pending_rescue
            if ref is not None and ref.name in claimed:
                # Morph's handlers ran since (settle): the repair is overdue.
                return out + [f"mesh '{mname}': Morph's key '{ref.name}' became the "
                              f"reference key at step {since} and was not repaired (the mesh "
                              f"and every user key now build on Morph's result)"]
            m.pending_rescue = None
            if ref is not None and ref.name not in m.keys:
                got = _co(ref.points, n)
                if _differs(rest, got):
                    out.append(f"mesh '{mname}': the Basis '{ref.name}' repaired after step "
                               f"{since} " +
                               _describe("coordinates", rest, got))
                m.keys[ref.name] = key_record(ref, n)
                m.order.insert(0, ref.name)
                if was_morph_basis:
                    m.morph_basis = ref.name     # it may go with the last key, as before
                # Keys relative to the lost reference now follow the new one (Blender).
                for name, rec in m.keys.items():
                    kb = present.get(name)
                    if kb is not None and rec["relative"] not in m.keys and name != ref.name:
                        rec["relative"] = kb.relative_key.name
                m.order = [kb.name for kb in blocks if kb.name in m.keys]
            # The mesh gets the rest shape back, or keeps what it held before the edit.
            if _differs(rest, verts) and _differs(old_verts, verts):
                out.append(f"mesh '{mname}': after repairing the Basis lost at step {since}, " +
                           _describe("vertices", rest, verts))
            m.verts = verts
        if _differs(m.verts, verts):
            out.append(f"mesh '{mname}': " + _describe("vertex positions", m.verts, verts))
        # Morph's own Basis may go with its last key.
        if m.morph_basis is not None and keys is None:
            m.keys.pop(m.morph_basis, None)
            m.order = [k for k in m.order if k != m.morph_basis]
            m.morph_basis = None
        out += self._check_user_keys(mname, m, present, n)
        # Keys that are not the user's must be claimed by a stack.
        for kb in blocks:
            if kb.name in m.keys:
                continue
            if kb.name in claimed:
                co = _co(kb.points, n)
                if not np.all(np.isfinite(co)):
                    out.append(f"mesh '{mname}': Morph's key '{kb.name}' holds non-finite "
                               f"coordinates ({int(np.sum(~np.isfinite(co)))} values)")
                if not math.isfinite(kb.value) and kb.name not in m.script_nan_values:
                    out.append(f"mesh '{mname}': Morph's key '{kb.name}' value {kb.value}")
                elif math.isfinite(kb.value):
                    m.script_nan_values.discard(kb.name)
                continue
            if (not m.keys and kb == keys.reference_key
                    and any(o.morph.created_basis for o in mesh_users(mesh))
                    and not _differs(m.verts, _co(kb.points, n))):
                m.keys[kb.name] = key_record(kb, n)
                m.order.insert(0, kb.name)
                m.morph_basis = kb.name
                continue
            if kb.name in m.orphans:
                continue
            if kb.name in m.claimed or MORPH_MADE.match(kb.name):
                # Morph's own key (claimed at the last check, or named as Morph names its
                # keys and not the user's) no longer claimed: nothing of the user's was
                # written, but Morph lost track of it (it now counts as the user's).
                m.orphans.add(kb.name)
                self.notes.append(f"step {self.step_no}: mesh '{mname}': Morph no longer "
                                  f"claims its key '{kb.name}' (left as an unclaimed key)")
                continue
            out.append(f"mesh '{mname}': key '{kb.name}' is neither the user's nor claimed "
                       f"by a stack (claimed: {sorted(claimed)})")
        m.claimed = {name for name in claimed if name in present}
        order = [kb.name for kb in blocks if kb.name in m.keys]
        if order != [k for k in m.order if k in present]:
            out.append(f"mesh '{mname}': user keys in order {order} (expected {m.order})")
        if not np.all(np.isfinite(verts)):
            out.append(f"mesh '{mname}': non-finite vertex positions")
        return out

    def _check_user_keys(self, mname, m, present, n):
        out = []
        for name in m.order:
            rec = m.keys[name]
            kb = present.get(name)
            if kb is None:
                out.append(f"mesh '{mname}': user key '{name}' was removed")
                continue
            got = key_record(kb, n)
            for field, value in rec.items():
                if _differs(value, got[field]):
                    out.append(f"mesh '{mname}': user key '{name}' " +
                               _describe(field, value, got[field]))
        return out

    # -- running steps ---------------------------------------------------------------
    def run(self, steps):
        """Set up and run ``steps`` random steps; returns a summary dict."""
        start = time.monotonic()
        self.setup()
        self.verify("setup")
        while self.step_no < steps:
            self.step_no += 1
            self.one_step()
        return self.summary(time.monotonic() - start)

    def summary(self, seconds):
        return {"seed": self.seed, "steps": self.step_no, "seconds": seconds,
                "counts": dict(sorted(self.counts.items())), "refused": self.refused,
                "times": {k: round(v, 3) for k, v in sorted(self.times.items(),
                                                            key=lambda kv: -kv[1])},
                "disabled": sorted(self.disabled), "known": sorted(self.known),
                "notes": list(self.notes)}

    def fail(self, problems, what):
        recent = "\n".join(f"  {i:5d}. {text}" for i, text in self.log[-HISTORY:])
        raise TrustViolation(
            f"trust fuzzer seed {self.seed}, step {self.step_no} ({what}): "
            f"replay with {SEED_ENV}={self.seed} {STEPS_ENV}={self.step_no}\n"
            f"last steps:\n{recent}\nwhat differs:\n  " + "\n  ".join(problems[:12]))

    def verify(self, what, extra=()):
        problems = self.check(extra)
        if problems:
            self.fail(problems, what)

    def kinds(self):
        table = [
            # Morph
            ("op_add", 6), ("op_add_control", 3), ("op_blend_space", 1), ("op_remove", 2),
            ("op_move", 1), ("op_duplicate", 1), ("op_bind", 1), ("op_refresh", 1),
            ("op_apply", 1), ("op_bake", 1), ("op_free_bake", 1), ("op_capture", 0.5),
            ("op_blend_target", 1), ("op_ffd_resolution", 0.5),
            ("param", 6), ("param_nasty", 3), ("param_group", 1), ("param_frame_object", 1),
            ("keyframe", 2), ("frame", 4), ("toggle", 1),
            ("craft_live_key", 0.5), ("craft_bake_keys", 0.5), ("craft_live_settings", 1),
            # the user or a script
            ("key_add", 3), ("key_add_named", 1.5), ("key_remove", 2), ("key_remove_live", 1),
            ("key_replace_live", 0.7), ("key_rename", 2), ("key_rename_to_live", 0.7),
            ("key_move", 2), ("key_value", 3), ("key_value_nan", 1), ("key_settings", 1.5),
            ("key_coords", 2), ("mesh_coords", 2), ("mesh_topology", 0.7), ("key_clear", 0.3),
            ("group_add", 1.5), ("group_nan", 0.7), ("group_remove", 1), ("group_rename", 1),
            ("group_weights", 1.5), ("delete_control", 1), ("linked_duplicate", 0.3),
            ("edit_mode", 1), ("warp_seeds", 1),
            # undo, files
            ("undo", 2), ("redo", 0.7), ("save_reopen", 0.6), ("render", 0.3),
        ]
        return [(k, w) for k, w in table if k not in self.disabled]

    def one_step(self):
        table = self.kinds()
        names, weights = [k for k, _ in table], [w for _, w in table]
        for _attempt in range(50):
            kind = self.rng.choices(names, weights=weights)[0]
            obj = self.pick_object()
            if obj is not None and self.execute(kind, obj, getattr(self, "s_" + kind)):
                return
        self.log.append((self.step_no, "(nothing applicable)"))

    def execute(self, kind, obj, fn):
        """Run step ``fn(obj)``, let Morph's handlers run, check, push an undo step.
        False when the step did not apply (nothing ran)."""
        started = time.perf_counter()
        with captured_stderr() as cap:
            raised = None
            try:
                text = fn(obj)
            except RuntimeError as exc:
                message = str(exc)
                if _is_traceback_error(message):
                    raised = message
                    text = f"{kind} on '{obj.name}' raised"
                else:
                    self.refused += 1
                    text = f"{kind} on '{obj.name}' refused: " + \
                        message.strip().splitlines()[-1][:120]
            if text is None:
                return False
            self.log.append((self.step_no, text))
            if self.echo:
                self.echo(f"{self.step_no:5d}. {text}")
            self.counts[kind] = self.counts.get(kind, 0) + 1
            self.settle()
        extra = []
        if raised:
            extra.append("an operator raised a Python exception:\n" + raised[-1500:])
        found = tracebacks(cap.text)
        if found:
            extra.append("a traceback was printed:\n" + found[0])
        self.verify(kind, extra)
        if kind not in ("undo", "redo", "save_reopen"):
            self.push(text)
        self.times[kind] = self.times.get(kind, 0.0) + time.perf_counter() - started
        return True

    def settle(self):
        for _ in range(2):
            bpy.context.view_layer.update()

    def pick_object(self):
        objs = self.user_objects()
        if not objs:
            return None
        obj = self.rng.choice(objs)
        self.activate(obj)
        return obj

    @staticmethod
    def activate(obj):
        for other in bpy.context.view_layer.objects:
            other.select_set(False)
        bpy.context.view_layer.objects.active = obj
        obj.select_set(True)

    def new_name(self, base="K"):
        self.names += 1
        return f"{base}{self.names}"

    def user_keys(self, obj):
        m = self.model.meshes[obj.data.name]
        keys = obj.data.shape_keys
        return [keys.key_blocks[n] for n in m.order if keys and n in keys.key_blocks]

    def deformer(self, obj, kinds=None):
        ds = [d for d in obj.morph.deformers if kinds is None or d.kind in kinds]
        if not ds:
            return None
        d = self.rng.choice(ds)
        obj.morph.active_index = list(obj.morph.deformers).index(d)
        return d

    # ---- Morph's steps ----------------------------------------------------------------
    def op(self, name, **props):
        result = getattr(bpy.ops.morph, name)(**props)
        return f"morph.{name}({', '.join(f'{k}={v!r}' for k, v in props.items())}) -> " \
               f"{sorted(result)[0] if result else result}"

    def s_op_add(self, obj):
        if len(obj.morph.deformers) >= MAX_DEFORMERS:
            return None
        kind = self.rng.choice(MESH_KINDS)
        return f"'{obj.name}': " + self.op("add_deformer", kind=kind)

    def s_op_add_control(self, obj):
        if len(obj.morph.deformers) >= MAX_DEFORMERS:
            return None
        r = self.rng.random()
        if r < 0.4:
            res = tuple(self.rng.randint(2, 4) for _ in range(3))
            return f"'{obj.name}': " + self.op("add_ffd", resolution=res)
        if r < 0.7:
            return f"'{obj.name}': " + self.op(
                "add_grid2d", cells=(self.rng.randint(1, 3), self.rng.randint(1, 3)),
                plane=self.rng.choice(('XY', 'XZ', 'YZ')))
        return f"'{obj.name}': " + self.op("add_polyline", points=self.rng.randint(2, 5))

    def s_op_blend_space(self, obj):
        if not self.user_keys(obj)[1:]:
            return None
        return self.blend_op(obj, "add_blend_space",
                             dimensions=self.rng.choice(('1D', '2D')),
                             include_base=self.rng.random() < 0.7)

    def s_op_blend_target(self, obj):
        d = self.deformer(obj, ('BLEND_SPACE',))
        if d is None:
            return None
        r = self.rng.random()
        if r < 0.5:
            return self.blend_op(obj, "add_blend_target")
        if r < 0.8:
            if d.blend_targets:
                d.blend_active_target = self.rng.randrange(len(d.blend_targets))
            return self.blend_op(obj, "remove_blend_target")
        return self.blend_op(obj, "zero_blend_target_keys")

    def blend_op(self, obj, name, **props):
        """Blend-space operators set their target keys' values to 0 (documented)."""
        m = self.model.meshes[obj.data.name]
        try:
            text = self.op(name, **props)
        finally:
            keys = obj.data.shape_keys
            targets = {t.key for d in obj.morph.deformers if d.kind == 'BLEND_SPACE'
                       for t in d.blend_targets}
            for key in targets & set(m.keys):
                kb = keys.key_blocks.get(key) if keys else None
                if kb is not None and kb.value == 0.0:
                    m.keys[key]["value"] = _f32(0.0)
        return f"'{obj.name}': {text}"

    def s_op_remove(self, obj):
        if self.deformer(obj) is None:
            return None
        return f"'{obj.name}': " + self.op("remove_deformer")

    def s_op_move(self, obj):
        if self.deformer(obj) is None:
            return None
        return f"'{obj.name}': " + self.op("move_deformer",
                                           direction=self.rng.choice(('UP', 'DOWN')))

    def s_op_duplicate(self, obj):
        if len(obj.morph.deformers) >= MAX_DEFORMERS or self.deformer(obj) is None:
            return None
        return f"'{obj.name}': " + self.op("duplicate_deformer")

    def s_op_bind(self, obj):
        if self.deformer(obj) is None:
            return None
        return f"'{obj.name}': " + self.op("bind_deformer")

    def s_op_refresh(self, obj):
        return f"'{obj.name}': " + self.op("refresh_stack")

    def s_op_ffd_resolution(self, obj):
        if self.deformer(obj, ('FFD',)) is None:
            return None
        res = tuple(self.rng.randint(2, 4) for _ in range(3))
        return f"'{obj.name}': " + self.op("ffd_set_resolution", resolution=res)

    def s_op_bake(self, obj):
        if not obj.morph.deformers or obj.morph.baked:
            return None
        start = self.rng.randint(1, 4)
        return f"'{obj.name}': " + self.op("bake_stack", frame_start=start,
                                           frame_end=start + self.rng.randint(0, 2))

    def s_op_free_bake(self, obj):
        if not obj.morph.baked and self.rng.random() < 0.8:
            return None
        return f"'{obj.name}': " + self.op("free_bake")

    def s_op_capture(self, obj):
        if not obj.morph.deformers:
            return None
        mesh = obj.data
        m = self.model.meshes[mesh.name]
        before = {kb.name for kb in mesh.shape_keys.key_blocks} if mesh.shape_keys else set()
        text = self.op("capture_shape_key")
        new = [kb for kb in mesh.shape_keys.key_blocks if kb.name not in before] \
            if mesh.shape_keys else []
        problems = []
        for kb in new:
            if not kb.name.startswith(f"{obj.name} Captured"):
                problems.append(f"capture added key '{kb.name}'")
            if not np.all(np.isfinite(_co(kb.points, len(mesh.vertices)))):
                problems.append(f"capture wrote non-finite coordinates into '{kb.name}'")
            m.keys[kb.name] = key_record(kb, len(mesh.vertices))
        m.order = [kb.name for kb in mesh.shape_keys.key_blocks if kb.name in m.keys] \
            if mesh.shape_keys else []
        if problems:
            self.fail(problems, "op_capture")
        return f"'{obj.name}': {text} (new user keys {[kb.name for kb in new]})"

    def s_op_apply(self, obj):
        """Apply moves the mesh and every user key by one offset (documented)."""
        if not obj.morph.deformers or obj.morph.baked:
            return None
        keep = self.rng.random() < 0.3
        mesh = obj.data
        m = self.model.meshes[mesh.name]
        n = len(mesh.vertices)
        keys = mesh.shape_keys
        ref_name = keys.reference_key.name if keys is not None else None
        before = {name: rec["co"].astype(np.float64) for name, rec in m.keys.items()}
        base_before = (before[ref_name] if ref_name in before else m.verts.astype(np.float64))
        text = self.op("apply_stack", keep_deformers=keep)
        keys = mesh.shape_keys
        problems = []
        ref = keys.reference_key if keys is not None else None
        base_after = _co(ref.points if ref is not None else mesh.vertices, n).astype(np.float64)
        if base_after.shape != base_before.shape:
            self.fail([f"apply changed the vertex count {base_before.shape} -> "
                       f"{base_after.shape}"], "op_apply")
        offset = base_after - base_before
        scale = 1e-5 * (1.0 + np.abs(base_before) + np.abs(offset))
        if not np.all(np.isfinite(offset)):
            problems.append("apply wrote non-finite positions")
        for name, co in before.items():
            if name == ref_name or name == m.morph_basis and keys is None:
                continue
            kb = keys.key_blocks.get(name) if keys is not None else None
            if kb is None:
                problems.append(f"apply removed user key '{name}'")
                continue
            moved = _co(kb.points, n).astype(np.float64) - co
            if not np.all(np.abs(moved - offset) <= scale):
                worst = float(np.nanmax(np.abs(moved - offset)))
                problems.append(f"apply moved user key '{name}' by another offset than the "
                                f"Basis (max difference {worst:g})")
        verts = _co(mesh.vertices, n)
        if ref is not None and _differs(_co(ref.points, n), verts):
            problems.append("after apply the mesh positions are not the Basis")
        if problems:
            self.fail(problems, "op_apply")
        # The model: the new coordinates, every other setting as before.
        m.verts = verts
        for name in list(m.keys):
            kb = keys.key_blocks.get(name) if keys is not None else None
            if kb is not None:
                m.keys[name]["co"] = _co(kb.points, n)
        return f"'{obj.name}': {text}"

    def s_param(self, obj, nasty=False):
        d = self.deformer(obj)
        if d is None:
            return None
        rng = self.rng
        vectors = VECTOR_PROPS.get(d.kind, ())
        props = list(FLOAT_PROPS.get(d.kind, ())) + ["strength"] + list(vectors)
        if d.kind == 'MATRIX_FIELD':
            props += ["m00", "m01", "m11", "m22"]
        if d.kind == 'WARP':
            props += ["reach", "shape", "metric"]
        if d.kind in ('TAPER', 'TWIST', 'BEND'):
            props += ["axis", "use_limits"]
        if d.kind == 'BEND':
            props.append("bend_direction")
        if d.kind == 'FFD':
            props.append("ffd_outside")
        prop = rng.choice(props)
        if prop in vectors:
            size = len(getattr(d, prop))
            value = tuple((rng.choice(NASTY_FLOATS) if nasty and rng.random() < 0.5
                           else rng.uniform(-1, 1)) for _ in range(size))
        elif prop.startswith("m") and prop[1:].isdigit():
            value = rng.choice(MATRIX_EXPRESSIONS)
        elif prop in ("reach", "shape"):
            value = rng.choice((0, 1, 3, -3, 50, 10 ** 6, -10 ** 6) if nasty else (1, 2, 3, -1))
        elif prop in ("axis", "bend_direction"):
            value = rng.choice(('X', 'Y', 'Z'))
        elif prop == "metric":
            value = rng.choice(('HOPS', 'GEODESIC', 'EUCLIDEAN'))
        elif prop == "ffd_outside":
            value = rng.choice(('KEEP', 'FALLOFF'))
        elif prop == "use_limits":
            value = rng.random() < 0.5
        else:
            value = rng.choice(NASTY_FLOATS) if nasty else rng.choice(NICE_FLOATS.get(prop, (0.5,)))
        setattr(d, prop, value)
        stored = getattr(d, prop)
        stored = tuple(stored) if not isinstance(stored, (str, int, float, bool)) else stored
        if isinstance(stored, float) and not math.isfinite(stored) or (
                isinstance(stored, tuple) and not all(math.isfinite(v) for v in stored)):
            self.model.poisoned[obj.name].add(prop)
        return f"'{obj.name}': script sets {d.name}.{prop} = {value!r}"

    def s_param_nasty(self, obj):
        return self.s_param(obj, nasty=True)

    def s_param_group(self, obj):
        d = self.deformer(obj)
        if d is None:
            return None
        prop = "seed_group" if d.kind == 'WARP' and self.rng.random() < 0.6 else "vertex_group"
        names = [g.name for g in obj.vertex_groups] + ["", "missing"]
        value = self.rng.choice(names)
        setattr(d, prop, value)
        if prop == "vertex_group" and self.rng.random() < 0.3:
            d.invert_vertex_group = not d.invert_vertex_group
        return f"'{obj.name}': script sets {d.name}.{prop} = {value!r}"

    def s_param_frame_object(self, obj):
        d = self.deformer(obj, ('TAPER', 'TWIST', 'BEND', 'MATRIX_FIELD', 'WARP'))
        if d is None:
            return None
        frame = bpy.data.objects.get("Frame")
        choice = self.rng.choice((frame, None) + tuple(
            o for o in bpy.data.objects if o.type in ('LATTICE', 'CURVE', 'EMPTY')))
        if choice is not None and choice.name == "Frame" and self.rng.random() < 0.4:
            choice.scale = self.rng.choice(((1, 1, 1), (0, 1, 1), (1e-30, 1, 1), (2, 2, 2)))
        d.frame_object = choice
        return f"'{obj.name}': script sets {d.name}.frame_object = " \
               f"{choice.name if choice else None}"

    def s_keyframe(self, obj):
        d = self.deformer(obj)
        if d is None:
            return None
        props = [p for p in KEYFRAMABLE if hasattr(d, p)]
        prop = self.rng.choice(props)
        frame = self.rng.randint(1, 10)
        obj.keyframe_insert(d.path_from_id(prop), frame=frame)
        return f"'{obj.name}': keyframe {d.name}.{prop} = {getattr(d, prop)!r} at {frame}"

    def s_frame(self, obj):
        frame = self.rng.randint(0, 11)
        bpy.context.scene.frame_set(frame)
        return f"frame_set({frame})"

    def s_toggle(self, obj):
        if self.rng.random() < 0.3 or not obj.morph.deformers:
            obj.morph.enabled = not obj.morph.enabled
            return f"'{obj.name}': script sets morph.enabled = {obj.morph.enabled}"
        d = self.deformer(obj)
        prop = self.rng.choice(("enabled", "show_viewport", "show_render"))
        setattr(d, prop, not getattr(d, prop))
        return f"'{obj.name}': script toggles {d.name}.{prop} -> {getattr(d, prop)}"

    @contextlib.contextmanager
    def crafting(self, obj):
        """A script edits Morph's own bookkeeping: keys it no longer claims are junk
        (neither the user's nor Morph's), allowed to stay."""
        claimed = morph_claimed(obj.data)
        yield
        self.model.meshes[obj.data.name].orphans |= claimed - morph_claimed(obj.data)

    def s_craft_live_key(self, obj):
        """A crafted or stale file: the stack's live key names a user key."""
        users = self.user_keys(obj)
        if not users:
            return None
        kb = self.rng.choice(users)
        with self.crafting(obj):
            obj.morph.live_key = kb.name
        return f"'{obj.name}': script sets morph.live_key = {kb.name!r} (a user key)"

    def s_craft_bake_keys(self, obj):
        # A user key named MorphBake.* and listed would be Morph's by definition: never.
        users = [kb.name for kb in self.user_keys(obj)]
        names = [n for n in users if not n.startswith("MorphBake.")] + [
            n for n in ("MorphBake.0001", "", "MorphBake.") if n not in users]
        chosen = self.rng.sample(names, min(len(names), self.rng.randint(1, 3)))
        with self.crafting(obj):
            obj.morph.bake_keys = "\n".join(chosen)
            if self.rng.random() < 0.5:
                obj.morph.baked = True
        return f"'{obj.name}': script sets morph.bake_keys = {chosen!r}, baked = " \
               f"{obj.morph.baked}"

    def s_craft_live_settings(self, obj):
        kb = live().live_key(obj)
        if kb is None:
            return None
        what = self.rng.choice(("value", "mute", "relative", "vgroup", "slider"))
        if what == "value":
            kb.value = self.rng.choice((0.0, 0.5, float("nan")))
            if not math.isfinite(kb.value):
                self.model.meshes[obj.data.name].script_nan_values.add(kb.name)
        elif what == "mute":
            kb.mute = True
        elif what == "relative":
            users = self.user_keys(obj)
            if users:
                kb.relative_key = self.rng.choice(users)
        elif what == "vgroup":
            kb.vertex_group = self.rng.choice([g.name for g in obj.vertex_groups] + ["nope"])
        else:
            kb.slider_max = 0.2
        return f"'{obj.name}': script edits the live key '{kb.name}' {what}"

    # ---- the user's (or a script's) steps: the model follows -----------------------------
    def _offset_coords(self, obj, base=None):
        n = len(obj.data.vertices)
        co = (_co(obj.data.vertices, n) if base is None else base).astype(np.float32)
        r = self.rng
        axis = r.randrange(3)
        co = co.copy()
        co[:, axis] *= np.float32(r.uniform(0.5, 1.6))
        co[:, (axis + 1) % 3] += np.float32(r.uniform(-0.3, 0.3))
        return co

    def add_key(self, obj, name):
        """A new user key; None when the mesh has MAX_KEYS already (longer lists only cost
        time)."""
        mesh = obj.data
        if len(self.model.meshes[mesh.name].keys) >= MAX_KEYS:
            return None
        first = mesh.shape_keys is None
        kb = obj.shape_key_add(name=name, from_mix=False)
        if not first and (self.rng.random() < 0.8 or "basis_copy_adopted" in self.known):
            kb.points.foreach_set("co", self._offset_coords(obj).ravel())
        kb.value = self.rng.choice((0.0, 0.25, 1.0))
        return kb

    def key_name(self, obj, choices):
        """One of ``choices`` for a user key; a MorphBake.* name a stack of the mesh lists
        (a bake key by definition) becomes a plain new name."""
        name = self.rng.choice(choices)
        if "live_key_name_taken" in self.known and any(
                o.morph.live_key == name for o in mesh_users(obj.data)):
            name = self.new_name()        # steer clear of the open bug
        if name.startswith("MorphBake."):
            listed = set()
            for o in mesh_users(obj.data):
                listed.update(live().bake_key_names(o.morph))
            if name in listed:
                name = self.new_name()
        return name

    def s_key_add(self, obj):
        kb = self.add_key(obj, self.new_name())
        if kb is None:
            return None
        self.reread(obj.data.name, added=[kb.name])
        return f"'{obj.name}': script adds shape key '{kb.name}' (value {kb.value})"

    def s_key_add_named(self, obj):
        name = self.key_name(obj, ("Morph", "Basis", obj.morph.live_key or "Morph",
                                   "MorphBake.0001", "MorphBake.0002", "Morph.001"))
        kb = self.add_key(obj, name)
        if kb is None:
            return None
        self.reread(obj.data.name, added=[kb.name])
        return f"'{obj.name}': script adds shape key named {name!r} -> '{kb.name}'"

    def _remove_user_key(self, obj, kb):
        keys = obj.data.shape_keys
        mname = obj.data.name
        m = self.model.meshes[mname]
        was_ref = kb == keys.reference_key
        old_ref = m.keys[kb.name]["co"] if was_ref else None
        was_morph_basis = kb.name == m.morph_basis
        old_verts = m.verts
        name = kb.name
        obj.shape_key_remove(kb)
        self.reread(mname, removed=[name])
        keys = obj.data.shape_keys
        if was_ref and keys is not None and keys.reference_key.name in morph_claimed(obj.data):
            # Blender made Morph's key the reference (and copied it into the mesh):
            # Morph must repair it with the rest shape of before.
            self.model.meshes[mname].pending_rescue = (old_ref, was_morph_basis, self.step_no,
                                                       old_verts)
        return name, was_ref

    def bake_key_steered(self, obj, name):
        """True when ``name`` is a bake key that must not become the reference key while
        the bug 'bake_key_reference' is open."""
        if "bake_key_reference" not in self.known:
            return False
        return any(name in live().bake_key_names(o.morph) for o in mesh_users(obj.data))

    def s_key_remove(self, obj):
        users = self.user_keys(obj)
        if not users:
            return None
        kb = users[0] if self.rng.random() < 0.25 else self.rng.choice(users)
        blocks = obj.data.shape_keys.key_blocks
        if (kb == obj.data.shape_keys.reference_key and len(blocks) > 1
                and self.bake_key_steered(obj, blocks[1].name)):
            return None
        name, was_ref = self._remove_user_key(obj, kb)
        return f"'{obj.name}': script removes shape key '{name}'" + \
            (" (the reference key)" if was_ref else "")

    def s_key_remove_live(self, obj):
        kb = live().live_key(obj)
        if kb is None:
            return None
        name = kb.name
        obj.shape_key_remove(kb)
        self.reread(obj.data.name)
        return f"'{obj.name}': script removes Morph's live key '{name}'"

    def s_key_replace_live(self, obj):
        """Remove Morph's live key and add one of its own under the same name, before
        Morph runs again."""
        kb = live().live_key(obj)
        if kb is None:
            return None
        name = kb.name
        if len(self.model.meshes[obj.data.name].keys) >= MAX_KEYS:
            return None
        obj.shape_key_remove(kb)
        new = self.add_key(obj, name)
        self.reread(obj.data.name, added=[new.name])
        return f"'{obj.name}': script removes the live key '{name}' and adds its own " \
               f"'{new.name}'"

    def s_key_rename(self, obj):
        users = self.user_keys(obj)
        if not users:
            return None
        kb = self.rng.choice(users)
        old = kb.name
        kb.name = self.key_name(obj, (self.new_name("R"), "Morph", "MorphBake.0001", "Basis"))
        self.reread(obj.data.name, renamed={old: kb.name})
        return f"'{obj.name}': script renames shape key '{old}' -> '{kb.name}'"

    def s_key_rename_to_live(self, obj):
        """Rename Morph's live key away, then a user key to the live key's name."""
        kb = live().live_key(obj)
        users = [u for u in self.user_keys(obj) if u != kb]
        if kb is None or not users:
            return None
        name = kb.name
        kb.name = self.new_name("Moved")
        u = self.rng.choice(users)
        old = u.name
        u.name = name
        self.reread(obj.data.name, renamed={old: u.name})
        return f"'{obj.name}': script renames the live key '{name}' -> '{kb.name}' and user " \
               f"key '{old}' -> '{u.name}'"

    def s_key_move(self, obj):
        keys = obj.data.shape_keys
        if keys is None or len(keys.key_blocks) < 2:
            return None
        m = self.model.meshes[obj.data.name]
        old_ref = keys.reference_key.name
        old_ref_co = m.keys[old_ref]["co"] if old_ref in m.keys else None
        old_verts = m.verts
        index = self.rng.randrange(len(keys.key_blocks))
        moved = keys.key_blocks[index].name
        obj.active_shape_key_index = index
        how = self.rng.choice(('UP', 'DOWN', 'TOP', 'BOTTOM'))
        if how in ('TOP', 'UP') and index <= 1 or index == 0 and how in ('DOWN', 'BOTTOM'):
            top = moved if how in ('TOP', 'UP') else keys.key_blocks[1].name
            if self.bake_key_steered(obj, top):
                return None
        bpy.ops.object.shape_key_move(type=how)
        self.reread(obj.data.name)
        keys = obj.data.shape_keys
        # Morph's key became the reference: Morph must repair it. (Blender 4.5 runs the
        # depsgraph handlers inside the operator: the repair may be done already, the
        # repaired key then being a new name that is not the user's.)
        top = keys.key_blocks[0].name
        if top != old_ref and old_ref_co is not None and (
                top in morph_claimed(obj.data)
                or top not in self.model.meshes[obj.data.name].keys):
            m = self.model.meshes[obj.data.name]
            m.pending_rescue = (old_ref_co, old_ref == m.morph_basis, self.step_no, old_verts)
        return f"'{obj.name}': shape_key_move('{moved}', {how})"

    def s_key_value(self, obj, nan=False):
        users = self.user_keys(obj)[1:]
        if not users:
            return None
        kb = self.rng.choice(users)
        kb.value = float("nan") if nan else self.rng.choice((0.0, 0.1, 0.5, 1.0, -0.5, 2.0))
        self.reread(obj.data.name)
        return f"'{obj.name}': script sets shape key '{kb.name}'.value = {kb.value}"

    def s_key_value_nan(self, obj):
        return self.s_key_value(obj, nan=True)

    def s_key_settings(self, obj):
        users = self.user_keys(obj)
        if not users:
            return None
        kb = self.rng.choice(users)
        what = self.rng.choice(("mute", "relative", "vgroup", "slider", "interpolation"))
        if what == "mute":
            kb.mute = not kb.mute
        elif what == "relative":
            kb.relative_key = self.rng.choice(users)
        elif what == "vgroup":
            kb.vertex_group = self.rng.choice([g.name for g in obj.vertex_groups] + [""])
        elif what == "slider":
            kb.slider_min, kb.slider_max = self.rng.choice(((-1.0, 2.0), (0.0, 1.0), (-10, 10)))
        else:
            kb.interpolation = self.rng.choice(('KEY_LINEAR', 'KEY_BSPLINE'))
        self.reread(obj.data.name)
        return f"'{obj.name}': script edits shape key '{kb.name}' {what}"

    def s_key_coords(self, obj):
        users = self.user_keys(obj)
        if not users:
            return None
        kb = self.rng.choice(users)
        n = len(obj.data.vertices)
        kb.points.foreach_set("co", self._offset_coords(obj, _co(kb.points, n)).ravel())
        self.reread(obj.data.name)
        return f"'{obj.name}': script writes shape key '{kb.name}' coordinates"

    def s_mesh_coords(self, obj):
        co = self._offset_coords(obj)
        obj.data.vertices.foreach_set("co", co.ravel())
        obj.data.update()
        self.reread(obj.data.name)
        return f"'{obj.name}': script writes the mesh's vertex positions"

    def s_mesh_topology(self, obj):
        mesh = obj.data
        if len(mesh.vertices) < 12:
            return None
        bm = bmesh.new()
        bm.from_mesh(mesh)
        bm.verts.ensure_lookup_table()
        if self.rng.random() < 0.5:
            victims = [bm.verts[i] for i in range(0, len(bm.verts), 7)]
            bmesh.ops.delete(bm, geom=victims, context='VERTS')
            what = f"deletes {len(victims)} vertices"
        else:
            bmesh.ops.subdivide_edges(bm, edges=list(bm.edges)[:6], cuts=1)
            what = "subdivides 6 edges"
        bm.to_mesh(mesh)
        bm.free()
        mesh.update()
        self.reread(mesh.name)
        for o in mesh_users(mesh):
            if o.name in self.model.objects:
                self.reread_groups(o)
        return f"'{obj.name}': bmesh {what} (from_mesh/to_mesh)"

    def _select_some(self, obj):
        bm = bmesh.from_edit_mesh(obj.data)
        picked = set(self.rng.sample(range(len(bm.verts)), min(len(bm.verts), 3)))
        for v in bm.verts:
            v.select = v.index in picked
        bm.select_flush(False)
        bmesh.update_edit_mesh(obj.data)
        return sorted(picked)

    def s_edit_mode(self, obj):
        """The user enters Edit Mode, maybe changes the topology, leaves it."""
        if len(obj.data.vertices) < 4:
            return None
        bpy.ops.object.mode_set(mode='EDIT')
        what = "nothing"
        try:
            picked = self._select_some(obj)
            r = self.rng.random()
            if r < 0.3:
                bpy.ops.mesh.subdivide(number_cuts=1)
                what = f"subdivide around {picked}"
            elif r < 0.5:
                bpy.ops.mesh.delete(type='VERT')
                what = f"delete vertices {picked}"
            elif r < 0.7:
                bpy.ops.transform.translate(value=(0.1, 0.0, 0.05))
                what = f"move vertices {picked}"
        finally:
            bpy.ops.object.mode_set(mode='OBJECT')
        self.reread(obj.data.name)
        self.reread_groups(obj)
        return f"'{obj.name}': Edit Mode: {what}"

    def s_warp_seeds(self, obj):
        """Morph in Edit Mode: Assign Seeds (documented to write the Warp's seed group) or
        Add Warp with a selection."""
        if len(obj.data.vertices) < 4:
            return None
        m = self.model.meshes[obj.data.name]
        d = self.deformer(obj, ('WARP',))
        bpy.ops.object.mode_set(mode='EDIT')
        try:
            picked = self._select_some(obj)
            if d is None or self.rng.random() < 0.3:
                if len(obj.morph.deformers) >= MAX_DEFORMERS:
                    return None
                text = self.op("add_deformer", kind='WARP')
            else:
                text = self.op("warp_assign_seeds")
        finally:
            bpy.ops.object.mode_set(mode='OBJECT')
            # Allowed: the seed group written; the mesh synced to its Basis by Blender.
            d = obj.morph.active
            seed = d.seed_group if d is not None and d.kind == 'WARP' else None
            current = group_weights(obj)
            for name, o in self.model.objects.items():
                other = bpy.data.objects.get(name)
                if other is None or other.data != obj.data:
                    continue
                old = o["groups"]
                o["groups"] = {k: (w if k == seed else old[k]) for k, w in current.items()
                               if k == seed or k in old}
            keys = obj.data.shape_keys
            if keys is not None:
                n = len(obj.data.vertices)
                ref = _co(keys.reference_key.points, n)
                verts = _co(obj.data.vertices, n)
                if not _differs(ref, verts):
                    m.verts = verts
        return f"'{obj.name}': Edit Mode, select {picked}: {text} (seed group {seed!r})"

    def s_key_clear(self, obj):
        if obj.data.shape_keys is None:
            return None
        obj.shape_key_clear()
        self.reread(obj.data.name)
        return f"'{obj.name}': script clears all shape keys"

    def s_group_add(self, obj, nan=False):
        if len(obj.vertex_groups) >= MAX_GROUPS:
            return None
        n = len(obj.data.vertices)
        g = obj.vertex_groups.new(name=self.rng.choice((self.new_name("G"), "seeds", "mask")))
        idx = sorted(self.rng.sample(range(n), max(1, n // 4)))
        g.add(idx, float("nan") if nan else self.rng.choice((1.0, 0.5, 0.0)), 'REPLACE')
        self.reread_groups(obj)
        return f"'{obj.name}': script adds vertex group '{g.name}' ({len(idx)} vertices" + \
            (", NaN weights)" if nan else ")")

    def s_group_nan(self, obj):
        if obj.vertex_groups and self.rng.random() < 0.6:
            g = self.rng.choice(list(obj.vertex_groups))
            idx = self.rng.sample(range(len(obj.data.vertices)), 2)
            g.add(idx, float("nan"), 'REPLACE')
            self.reread_groups(obj)
            return f"'{obj.name}': script sets NaN weights on vertices {idx} of '{g.name}'"
        return self.s_group_add(obj, nan=True)

    def s_group_remove(self, obj):
        if not obj.vertex_groups:
            return None
        g = self.rng.choice(list(obj.vertex_groups))
        name = g.name
        obj.vertex_groups.remove(g)
        self.reread_groups(obj)
        self.reread(obj.data.name)      # shape keys naming it lose it (Blender)
        return f"'{obj.name}': script removes vertex group '{name}'"

    def s_group_rename(self, obj):
        if not obj.vertex_groups:
            return None
        g = self.rng.choice(list(obj.vertex_groups))
        old = g.name
        g.name = self.rng.choice((self.new_name("G"), "seeds", "mask"))
        self.reread_groups(obj)
        self.reread(obj.data.name)
        return f"'{obj.name}': script renames vertex group '{old}' -> '{g.name}'"

    def s_group_weights(self, obj):
        if not obj.vertex_groups:
            return None
        g = self.rng.choice(list(obj.vertex_groups))
        n = len(obj.data.vertices)
        idx = self.rng.sample(range(n), min(n, 5))
        if self.rng.random() < 0.3:
            g.remove(idx)
            what = "removes"
        else:
            g.add(idx, self.rng.choice((0.0, 0.3, 1.0)), 'REPLACE')
            what = "sets"
        self.reread_groups(obj)
        return f"'{obj.name}': script {what} weights of {len(idx)} vertices in '{g.name}'"

    def s_delete_control(self, obj):
        controls = [o for o in bpy.data.objects if o.type in ('LATTICE', 'CURVE')
                    or (o.type == 'EMPTY' and o.name != "Frame")]
        if not controls or self.rng.random() < 0.15:
            frame = bpy.data.objects.get("Frame")
            if frame is None:
                return None
            controls = [frame]
        victim = self.rng.choice(controls)
        name = victim.name
        bpy.data.objects.remove(victim)
        return f"script deletes control object '{name}'"

    def s_linked_duplicate(self, obj):
        if len(self.model.objects) >= 4:
            return None
        dup = bpy.data.objects.new(self.new_name(obj.name + ".link"), obj.data)
        bpy.context.scene.collection.objects.link(dup)
        dup.location.y += 3.0
        # Vertex group names live in the mesh (Blender 3+): the duplicate has them.
        self.adopt_object(dup)
        return f"linked duplicate '{dup.name}' of '{obj.name}' (shared mesh '{obj.data.name}')"

    def s_render(self, obj):
        """A still render (render_init / render_complete: stacks switch to "show in
        render" and back)."""
        bpy.ops.render.render(write_still=False)
        return f"render.render() at frame {bpy.context.scene.frame_current}"

    # ---- undo and files --------------------------------------------------------------
    def s_undo(self, obj):
        if len(self.history) < 2:
            return None
        result = bpy.ops.ed.undo()
        if result != {'FINISHED'}:
            return f"ed.undo() -> {result} (nothing changed)"
        self.redo.append(self.history.pop())
        self.model = self.history[-1].copy()
        return "ed.undo()"

    def s_redo(self, obj):
        if not self.redo:
            return None
        result = bpy.ops.ed.redo()
        if result != {'FINISHED'}:
            return f"ed.redo() -> {result}"
        self.history.append(self.redo.pop())
        self.model = self.history[-1].copy()
        return "ed.redo()"

    def s_save_reopen(self, obj):
        self.saves += 1
        if self.tmpdir is None:
            self.tmpdir = tempfile.mkdtemp(prefix="morph-trust-")
        path = os.path.join(self.tmpdir, f"trust_{self.saves % 2}.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path, copy=False, check_existing=False)
        bpy.ops.wm.open_mainfile(filepath=path)
        bpy.context.preferences.edit.undo_steps = UNDO_DEPTH + 10
        self.history = []
        self.redo.clear()
        self.push("reopened")
        return f"save_as_mainfile + open_mainfile ({os.path.basename(path)})"

    # -- scripted runs (repros) ---------------------------------------------------------
    def replay(self, script):
        """Run ``script`` on a fresh scene: (step kind, object name, fn(session, obj))
        steps, checked like the random ones; raises TrustViolation."""
        self.setup()
        self.verify("setup")
        for kind, oname, fn in script:
            self.step_no += 1
            obj = bpy.data.objects[oname]
            self.activate(obj)
            self.execute(kind, obj, lambda o, fn=fn: fn(self, o))


# -- minimal repros of the bugs found (test_trust_fuzz runs each) -----------------------------
def _add_twist(session, obj):
    return session.op("add_deformer", kind='TWIST')


def _set_key(name, **values):
    def edit(session, obj):
        kb = obj.data.shape_keys.key_blocks[name]
        for k, v in values.items():
            setattr(kb, k, v)
        session.reread(obj.data.name)
        return f"script sets shape key '{name}' {values}"
    return edit


def _replace_live(session, obj):
    kb = live().live_key(obj)
    name = kb.name
    obj.shape_key_remove(kb)
    mine = obj.shape_key_add(name=name, from_mix=False)
    mine.value = 0.25
    session.reread(obj.data.name, added=[mine.name])
    return f"script removes the live key and adds its own '{mine.name}'"


def _rename_to_live(session, obj):
    kb = live().live_key(obj)
    name = kb.name
    kb.name = "Moved"
    user = obj.data.shape_keys.key_blocks["Tall"]
    user.name = name
    session.reread(obj.data.name, renamed={"Tall": user.name})
    return f"script renames the live key to 'Moved' and 'Tall' to '{user.name}'"


def _craft_live(name):
    def edit(session, obj):
        with session.crafting(obj):
            obj.morph.live_key = name
        return f"script sets morph.live_key = {name!r}"
    return edit


def _nan_weights(session, obj):
    g = obj.vertex_groups["mask"]
    g.add([0, 2], float("nan"), 'REPLACE')
    session.reread_groups(obj)
    obj.morph.deformers[0].vertex_group = "mask"
    return "script sets NaN weights in 'mask', the Twist masked by it"


def _move_key(name, how):
    def edit(session, obj):
        keys = obj.data.shape_keys
        m = session.model.meshes[obj.data.name]
        old_ref = keys.reference_key.name
        obj.active_shape_key_index = keys.key_blocks.find(name)
        bpy.ops.object.shape_key_move(type=how)
        session.reread(obj.data.name)
        if obj.data.shape_keys.key_blocks[0].name != old_ref:
            m = session.model.meshes[obj.data.name]
            before = session.history[-1].meshes[obj.data.name]
            m.pending_rescue = (before.keys[old_ref]["co"], False, session.step_no, before.verts)
        return f"shape_key_move('{name}', {how})"
    return edit


def _bake(session, obj):
    return session.op("bake_stack", frame_start=1, frame_end=2)


def _remove_basis(session, obj):
    name, _was_ref = session._remove_user_key(obj, obj.data.shape_keys.reference_key)
    return f"script removes the reference key '{name}'"


def _toggle_stack(session, obj):
    obj.morph.enabled = not obj.morph.enabled
    return f"script sets morph.enabled = {obj.morph.enabled}"


def _add_basis_copy(session, obj):
    kb = obj.shape_key_add(name="Mine", from_mix=False)
    kb.value = 0.25
    session.reread(obj.data.name, added=[kb.name])
    return "script adds shape key 'Mine' (a copy of the Basis), value 0.25"


def _remove_live(session, obj):
    kb = live().claimed_key(obj) if hasattr(live(), "claimed_key") else live().live_key(obj)
    name = kb.name
    obj.shape_key_remove(kb)
    session.reread(obj.data.name)
    return f"script removes Morph's live key '{name}'"


def _write_basis(session, obj):
    kb = obj.data.shape_keys.reference_key
    n = len(obj.data.vertices)
    kb.points.foreach_set("co", (_co(kb.points, n) * np.float32(1.25)).ravel())
    session.reread(obj.data.name)
    return f"script scales the reference key '{kb.name}' by 1.25"


def _linked_dup_with_stack(session, obj):
    dup = bpy.data.objects.new("A.shared", obj.data)
    bpy.context.scene.collection.objects.link(dup)
    session.adopt_object(dup)
    session.activate(dup)
    bpy.ops.morph.add_deformer(kind='TAPER')
    session.activate(obj)
    return "linked duplicate 'A.shared' (same mesh) with a Taper of its own"


def _rename_key(old, new):
    def edit(session, obj):
        kb = obj.data.shape_keys.key_blocks[old]
        kb.name = new
        session.reread(obj.data.name, renamed={old: kb.name})
        return f"script renames shape key '{old}' -> '{kb.name}'"
    return edit


#: What the repros of fixed bugs showed (the open ones say it in KNOWN_BUGS).
FIXED_BUGS = {
    "stale_rest_repair_baked": "while baked, the Basis deleted, then the next reference with "
                               "the live key below it: the repair restored the first Basis "
                               "(a stack that does not evaluate now still re-reads its rest)",
    "live_key_name_taken": "a user key that took the live key's name before Morph ran was "
                           "overwritten (fixed by fingerprint ownership)",
    "live_key_name_taken_by_rename": "the live key renamed away and a user key renamed to its "
                                     "name: the user key was overwritten",
    "crafted_live_key": "obj.morph.live_key naming a user key: the key was overwritten",
    "crafted_live_key_reference": "obj.morph.live_key naming the reference key: left intact",
    "live_key_reference": "the live key below the Basis, the Basis deleted: repaired",
    "live_key_moved_to_reference": "the live key moved above the Basis: repaired",
    "nan_key_value": "a user key value NaN: Morph wrote NaN into its live key",
    "nan_group_weight": "NaN weights in a mask: Morph wrote NaN into its live key",
    "bake_key_reference": "a baked key that became the reference key (the Basis above it "
                          "deleted) was not repaired",
    # Guards written while chasing seed 202 (step 1026: a repair restored an older rest
    # shape on a mesh shared by three objects); they pass, the seed's run is not minimised.
    "stale_rest_repair": "the Basis scaled by a script, then deleted below the live key: "
                         "the repair restores the scaled Basis",
    "stale_rest_repair_shared": "the same on a mesh shared with a second stack",
    "legacy_name_basis_repair": "the same with the Basis renamed to a legacy live-key name "
                                "('Morph.001') before it is deleted",
    "basis_copy_adopted": "the live key removed while its last write equalled the Basis: a "
                          "user copy of the Basis was taken as the live key (an identity write "
                          "now also needs the live key's settings)",
}


#: bug name -> the steps (kind, object, fn(session, obj)) that show it on a fresh scene
REPROS = {
    "live_key_name_taken": [("op", "A", _add_twist), ("user", "A", _replace_live)],
    "live_key_name_taken_by_rename": [("op", "A", _add_twist), ("user", "A", _rename_to_live)],
    "crafted_live_key": [("op", "A", _add_twist), ("craft", "A", _craft_live("Wide"))],
    "crafted_live_key_reference": [("op", "A", _add_twist), ("craft", "A", _craft_live("Basis"))],
    "bake_key_reference": [("op", "A", _add_twist), ("op", "A", _bake),
                           ("user", "A", _move_key("MorphBake.0001", 'TOP')),
                           ("user", "A", _remove_basis)],
    "live_key_reference": [("op", "A", _add_twist), ("user", "A", _move_key("Morph", 'TOP')),
                           ("user", "A", _remove_basis)],
    "live_key_moved_to_reference": [("op", "A", _add_twist),
                                    ("user", "A", _move_key("Morph", 'TOP')),
                                    ("user", "A", _move_key("Basis", 'DOWN'))],
    "basis_copy_adopted": [("op", "A", _add_twist), ("op", "A", _toggle_stack),
                           ("user", "A", _add_basis_copy), ("user", "A", _remove_live),
                           ("op", "A", _toggle_stack)],
    "stale_rest_repair": [("op", "A", _add_twist), ("user", "A", _write_basis),
                          ("user", "A", _move_key("Morph", 'TOP')), ("user", "A", _remove_basis)],
    "stale_rest_repair_shared": [("op", "A", _add_twist), ("user", "A", _linked_dup_with_stack),
                                 ("user", "A", _write_basis),
                                 ("user", "A", _move_key("Morph", 'TOP')),
                                 ("user", "A", _remove_basis)],
    "legacy_name_basis_repair": [("op", "A", _add_twist), ("user", "A", _write_basis),
                                 ("user", "A", _rename_key("Basis", "Morph.001")),
                                 ("user", "A", _move_key("Morph", 'TOP')),
                                 ("user", "A", _remove_basis)],
    "stale_rest_repair_baked": [("op", "A", _add_twist), ("op", "A", _bake),
                                ("user", "A", _remove_basis),
                                ("user", "A", _move_key("Morph", 'TOP')),
                                ("user", "A", _remove_basis)],
    "nan_key_value": [("op", "A", _add_twist), ("user", "A", _set_key("Wide", value=math.nan))],
    "nan_group_weight": [("op", "A", _add_twist), ("user", "A", _nan_weights)],
}


def run(seed=None, steps=None, known=None, echo=None):
    """A seeded run (seed and steps from the environment by default); prints the seed."""
    seed = env_seed() if seed is None else seed
    steps = env_steps() if steps is None else steps
    print(f"trust fuzzer seed {seed}, replay with {SEED_ENV}={seed}", flush=True)
    session = Session(seed, KNOWN_BUGS if known is None else known, echo=echo)
    return session.run(steps)
