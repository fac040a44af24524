# SPDX-License-Identifier: GPL-3.0-or-later
"""The deformer kinds: how each one maps its RNA parameters onto the numpy core.

A kind is stateless. ``deform(d, co, ctx)`` receives the stack's current points in
the deformer's frame (float64, (N, 3)) and returns new points in that frame; the
caller (``live.py``) handles frames, strength and vertex-group masks. Adding a
technique means adding one class here and listing it in ``KINDS``.
"""

import itertools
import re

import numpy as np

from ..morph_addon import blend_space, expr, ffd, global_deform, grid2d, polyline, warp
from . import budget, curves
from . import lattice as lattices

AXIS_INDEX = {'X': 0, 'Y': 1, 'Z': 2}
MATRIX_ENTRIES = tuple(f"m{r}{c}" for r in range(3) for c in range(3))
MATRIX_VARIABLES = ("x", "y", "z", "t", "a", "b", "c")


#: largest magnitude a numeric deformer parameter may have
PARAMETER_LIMIT = 1e30


class DeformerError(Exception):
    """A deformer cannot run with its current settings; the message is for the user."""


class Kind:
    id = ""
    label = ""
    icon = 'NONE'
    description = ""
    #: parameters (RNA property names) whose values decide the result
    params = ()
    #: True when the result depends on a binding to the rest mesh (vertex count)
    needs_binding = False
    #: False: the kind works in the object's local space and ignores the frame object
    uses_frame = True
    #: operator that adds this kind together with its control object (menus use it)
    add_operator = None
    #: True when the numpy core already refuses non-finite results (no second check)
    finite_output = False

    def signature(self, d, ctx):
        """Everything the result depends on besides the input points (hashable)."""
        return tuple(_plain(getattr(d, name)) for name in self.params)

    def deform(self, d, co, ctx):
        raise NotImplementedError

    def check_parameters(self, d):
        """Refuse numeric parameters that are not finite or beyond ``PARAMETER_LIMIT``
        (a file may carry them; float32 maths would overflow or lose the shape)."""
        props = d.bl_rna.properties
        for name in self.params:
            if props[name].type not in {'FLOAT', 'INT'}:
                continue
            arr = np.asarray(getattr(d, name), dtype=np.float64)
            if not (np.abs(arr) <= PARAMETER_LIMIT).all():
                label = props[name].name
                raise DeformerError(f"{d.name}: {label} must be a finite number within "
                                    f"+-{PARAMETER_LIMIT:g}, got {np.ravel(arr).tolist()}")

    def on_bind(self, obj, d):
        """Record what the kind binds to (called by the Bind operator)."""

    def limits(self, d):
        return (d.limit_min, d.limit_max) if d.use_limits else None


def in_scene(obj):
    """Is the object (or, for a depsgraph copy, its original) linked into a scene?
    Deleting an object in the UI keeps it alive while a deformer still points to it."""
    return bool(getattr(obj, "original", obj).users_scene)


def control_object(obj, kind_type, what, d):
    """The deformer's control object, checked: right type, still in a scene."""
    if obj is None or obj.type != kind_type:
        raise DeformerError(f"{d.name}: no {what}")
    if not in_scene(obj):
        raise DeformerError(f"{d.name}: {what} '{obj.name}' is in no scene (deleted?)")
    return obj


def lattice_signature(lat, depsgraph):
    """Everything of a control lattice a result depends on (placement, points, rest box)."""
    if lat is None or lat.type != 'LATTICE':
        return None
    try:
        matrix, points, data = lattices.state(lat, depsgraph)
        return (lat.name, matrix.tobytes(), points.tobytes(), lattices.resolution(data),
                lattices.rest_box_local(data)[1].tobytes())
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


def _core(call, *args, **kwargs):
    try:
        return call(*args, **kwargs)
    except ValueError as exc:
        raise DeformerError(user_message(str(exc))) from None


class Taper(Kind):
    id = 'TAPER'
    label = "Taper"
    icon = 'MOD_SIMPLEDEFORM'
    description = ("Scale across the axis by s(z) = (max z - z) / (max z - min z) "
                   "(SPEC 4), or from Start to End Scale")
    params = ('axis', 'start_scale', 'end_scale', 'use_limits', 'limit_min', 'limit_max')
    finite_output = True

    def deform(self, d, co, ctx):
        return _core(global_deform.taper, co, axis=AXIS_INDEX[d.axis],
                     start_scale=d.start_scale, end_scale=d.end_scale, limits=self.limits(d))


class Twist(Kind):
    id = 'TWIST'
    label = "Twist"
    icon = 'MOD_SCREW'
    description = "Rotate about the axis by theta = k z (SPEC 4)"
    params = ('axis', 'twist_factor', 'use_limits', 'limit_min', 'limit_max')
    finite_output = True

    def deform(self, d, co, ctx):
        return _core(global_deform.twist, co, d.twist_factor, axis=AXIS_INDEX[d.axis],
                     limits=self.limits(d))


class Bend(Kind):
    id = 'BEND'
    label = "Bend"
    icon = 'MOD_CURVE'
    description = "Barr's bend: the axis curves toward Direction with curvature k (SPEC 4)"
    params = ('axis', 'bend_direction', 'bend_rate', 'bend_center', 'use_limits',
              'limit_min', 'limit_max')
    finite_output = True

    def deform(self, d, co, ctx):
        if d.bend_direction == d.axis:
            raise DeformerError("Bend: Direction must differ from Axis")
        return _core(global_deform.bend, co, d.bend_rate, center=d.bend_center,
                     limits=self.limits(d), axis=AXIS_INDEX[d.axis],
                     direction=AXIS_INDEX[d.bend_direction])


class MatrixField(Kind):
    id = 'MATRIX_FIELD'
    label = "Matrix Field"
    icon = 'MOD_LATTICE'
    description = "p' = M(p) p with nine expressions in x, y, z, t, a, b, c (SPEC 4)"
    params = MATRIX_ENTRIES + ('param_a', 'param_b', 'param_c')
    finite_output = True

    #: texts -> compiled matrix or the refusal's message; a refused text costs nothing
    #: per frame (it is not parsed again)
    _compiled = {}

    @classmethod
    def compiled(cls, d):
        texts = tuple(getattr(d, e) for e in MATRIX_ENTRIES)
        entry = cls._compiled.get(texts)
        if entry is None:
            too_long = [(e, len(t)) for e, t in zip(MATRIX_ENTRIES, texts)
                        if len(t) > expr.MAX_SOURCE_LENGTH]
            if too_long:
                e, length = too_long[0]
                entry = DeformerError(f"matrix entry {e} is too long ({length:,} characters; "
                                      f"at most {expr.MAX_SOURCE_LENGTH:,})")
            else:
                try:
                    entry = _core(expr.compile_matrix, texts, variables=MATRIX_VARIABLES)
                except DeformerError as exc:
                    entry = exc
            if len(cls._compiled) >= 256:
                cls._compiled.clear()
            cls._compiled[texts] = entry
        if isinstance(entry, DeformerError):
            raise DeformerError(str(entry))
        return entry

    def signature(self, d, ctx):
        sig = super().signature(d, ctx)
        try:
            uses_time = self.compiled(d).uses_time
        except DeformerError:
            uses_time = False
        return sig + ((ctx.time,) if uses_time else ())

    def deform(self, d, co, ctx):
        matrix = self.compiled(d)

        def fn(points):
            return matrix(points, t=ctx.time, a=d.param_a, b=d.param_b, c=d.param_c)

        return _core(global_deform.matrix_field, co, fn)


class Warp(Kind):
    id = 'WARP'
    label = "Warp"
    icon = 'MOD_WARP'
    description = "Seeds move by D, vertices i edges away by S(i) D (SPEC 1)"
    params = ('seed_group', 'displacement', 'reach', 'shape', 'metric')
    needs_binding = True

    def deform(self, d, co, ctx):
        if not d.seed_group:
            raise DeformerError("Warp: no seed vertices (select vertices in Edit Mode "
                                "and press Assign Seeds)")
        factor, moving = ctx.cache.warp_factor(ctx, d)
        disp = np.asarray(d.displacement, dtype=np.float64)
        if not np.all(np.isfinite(disp)):
            raise DeformerError("Warp: displacement is not finite")
        # Only the vertices within reach move (S(i) = 0 beyond n): update just those.
        out = co.copy()
        out[moving] += (factor[moving, None] * disp).astype(out.dtype)
        return out


class FreeForm(Kind):
    id = 'FFD'
    label = "FFD"
    icon = 'LATTICEDATA'
    description = ("Sederberg-Parry free-form deformation: a trivariate Bernstein (Bezier) "
                   "map controlled by a Blender Lattice object (SPEC 5)")
    params = ('ffd_outside', 'ffd_falloff')
    uses_frame = False
    add_operator = "morph.add_ffd"

    def signature(self, d, ctx):
        sig = super().signature(d, ctx)
        tool = d.lattice_object
        if tool is None or tool.type != 'LATTICE':
            return sig + (None,)
        parts = [sig, tool.name, in_scene(tool)]
        for lat in (tool, d.ffd_final):
            parts.append(lattice_signature(lat, ctx.depsgraph))
        parts.append(np.asarray(ctx.world, dtype=np.float64).tobytes())
        parts.append(d.ffd_parent.name if d.ffd_parent else None)
        return tuple(parts)

    def tool(self, d, depsgraph):
        """(P0, S, T, U, control points in world space (l+1, m+1, n+1, 3)) of the
        deformer's lattice as ``depsgraph`` evaluates it (None: the original data)."""
        tool = control_object(d.lattice_object, 'LATTICE',
                              "lattice (pick a Lattice object, or use Add FFD)", d)
        matrix, points, data = lattices.state(tool, depsgraph)
        try:
            lattices.check_resolution(data, tool.name)
            origin, s, t, u = lattices.frame(matrix, data)
            if d.ffd_final is not None:
                # A deformation tool from two lattices: the final one's deformation,
                # carried over onto the initial one's box.
                _, final_points, final_data = lattices.state(d.ffd_final, depsgraph)
                if lattices.resolution(final_data) != lattices.resolution(data):
                    raise DeformerError(
                        f"{d.name}: final lattice '{d.ffd_final.name}' has resolution "
                        f"{lattices.resolution(final_data)}, the initial one "
                        f"{lattices.resolution(data)}")
                points = final_points
            control = lattices.to_world(matrix, points)
        except lattices.LatticeError as exc:
            raise DeformerError(f"{d.name}: {exc}") from None
        return origin, s, t, u, control

    def deform(self, d, co, ctx):
        self.check_hierarchy(d, ctx)
        origin, s, t, u, control = self.tool(d, ctx.depsgraph)
        if not np.all(np.isfinite(control)):
            last = ctx.cache.ffd_last_good.get(d.uid)
            if last is None or last.shape != control.shape:
                raise DeformerError(f"{d.name}: the lattice has non-finite control points")
            ctx.warn(d, "The lattice has non-finite control points: keeping the last good ones")
            control = last
        else:
            ctx.cache.ffd_last_good[d.uid] = control
        world = np.asarray(ctx.world, dtype=np.float64)
        _check_invertible(world, f"{d.name}: the object")
        # Bind in the object's own space: the Bernstein map is affine-invariant, so the box
        # and control points are carried there; only their placement relative to the
        # object decides the binding (a lattice parented to a moving object never rebinds).
        inv = np.linalg.inv(world)
        origin_l = inv[:3, :3] @ origin + inv[:3, 3]
        s_l, t_l, u_l = (inv[:3, :3] @ e for e in (s, t, u))
        control_l = control @ inv[:3, :3].T + inv[:3, 3]
        key = (origin_l.round(12).tobytes(), np.array([s_l, t_l, u_l]).round(12).tobytes(),
               control.shape, d.ffd_outside, d.ffd_falloff,
               None if d.ffd_outside == 'KEEP' else world.tobytes())

        def bind():
            degrees = tuple(n - 1 for n in control.shape[:3])
            budget.check(budget.ffd_binding_bytes(len(co), degrees),
                         f"binding {len(co):,} vertices to a {'x'.join(map(str, control.shape[:3]))} "
                         "lattice", "use a lattice with fewer points, or a vertex group")
            if d.ffd_outside == 'KEEP':
                return _core(ffd.FFD, co, origin_l, s_l, t_l, u_l,
                             tuple(n - 1 for n in control.shape[:3]))
            # The falloff distance is a world distance: bind in world space.
            return _WorldBinding(world, _core(
                ffd.FFD, co @ world[:3, :3].T + world[:3, 3], origin, s, t, u,
                tuple(n - 1 for n in control.shape[:3]), outside=d.ffd_outside,
                falloff=d.ffd_falloff))

        binding = ctx.cache.binding(d.uid, co, key, bind)
        if not binding.inside.any() and d.ffd_outside == 'KEEP':
            ctx.warn(d, "No vertex is inside the lattice: nothing to deform")
        return _core(binding.deform, control_l)

    @staticmethod
    def binding_control(binding, control_world, world):
        """Control points in the space ``binding`` expects (for drag-a-point)."""
        if isinstance(binding, _WorldBinding):
            return control_world, binding.binding
        inv = np.linalg.inv(np.asarray(world, dtype=np.float64))
        return control_world @ inv[:3, :3].T + inv[:3, 3], binding

    @staticmethod
    def check_hierarchy(d, ctx):
        """A child FFD (fine) runs before its parent (coarse): v' = parent(child(v))."""
        parent = d.ffd_parent
        if parent is None:
            return
        if parent == d.lattice_object:
            raise DeformerError(f"{d.name}: a lattice cannot be its own parent")
        order = [x for x in ctx.deformers]
        index = order.index(d) if d in order else -1
        later = [x.lattice_object for x in order[index + 1:] if x.kind == 'FFD']
        if parent not in later:
            raise DeformerError(f"{d.name}: its parent lattice '{parent.name}' needs an FFD "
                                "deformer further down the stack (the parent acts after the child)")


class _WorldBinding:
    """An FFD binding made in world space (falloff outside the box), used from object space."""

    def __init__(self, world, binding):
        self.world = world
        self.binding = binding
        self.inside = binding.inside

    def deform(self, control_local):
        control = control_local @ self.world[:3, :3].T + self.world[:3, 3]
        out = self.binding.deform(control)
        inv = np.linalg.inv(self.world)
        return out @ inv[:3, :3].T + inv[:3, 3]


def _relative(matrix, world):
    """Placement of the object relative to a control object, as a cache key: bindings
    depend on it only (a control object parented to a moving mesh never rebinds)."""
    return (np.linalg.inv(matrix) @ world).round(12).tobytes()


def _planar(co, ctx, matrix, deform_xy):
    """Run a 2D deformation in the XY plane of the space given by ``matrix`` (world):
    object points go there, x and y are deformed, the normal coordinate is carried."""
    world = np.asarray(ctx.world, dtype=np.float64)
    _check_invertible(world, "the object")
    _check_invertible(matrix, "the control object")
    to_plane = np.linalg.inv(matrix) @ world
    q = co @ to_plane[:3, :3].T + to_plane[:3, 3]
    xy = deform_xy(q[:, :2])
    out = np.concatenate([xy, q[:, 2:3]], axis=1)
    back = np.linalg.inv(to_plane)
    return out @ back[:3, :3].T + back[:3, 3]


def _check_invertible(matrix, what):
    if not np.isfinite(matrix).all():
        raise DeformerError(f"{what} has a non-finite transform")
    if not abs(np.linalg.det(matrix[:3, :3])) >= 1e-12:
        raise DeformerError(f"{what} has zero scale")


class Grid2D(Kind):
    id = 'GRID2D'
    label = "2D Grid"
    icon = 'MESH_GRID'
    description = ("Bilinear deformation by a grid of cells (a flat Blender Lattice, "
                   "points W = 1) in its local XY plane (SPEC 2)")
    params = ()
    uses_frame = False
    add_operator = "morph.add_grid2d"

    def signature(self, d, ctx):
        grid = d.grid_object
        return (lattice_signature(grid, ctx.depsgraph),
                grid is not None and in_scene(grid),
                np.asarray(ctx.world, dtype=np.float64).tobytes())

    def deform(self, d, co, ctx):
        grid = control_object(d.grid_object, 'LATTICE',
                              "grid (pick a flat Lattice, or use Add 2D Grid)", d)
        matrix, points, data = lattices.state(grid, ctx.depsgraph)
        u, v, w = lattices.resolution(data)
        try:
            rest_points = lattices.rest_points_local(data)
        except lattices.LatticeError as exc:
            raise DeformerError(f"{d.name}: {exc}") from None
        if w != 1 or u < 2 or v < 2:
            raise DeformerError(f"{d.name}: '{grid.name}' must be a flat lattice with at least "
                                f"2 x 2 x 1 points (it has {u} x {v} x {w})")
        _check_invertible(matrix, f"{d.name}: grid '{grid.name}'")
        rest = rest_points[:, :, 0, :2]
        origin = rest[0, 0]
        cell = (rest[-1, -1] - rest[0, 0]) / (u - 1, v - 1)
        control = points[:, :, 0, :2]
        world = np.asarray(ctx.world, dtype=np.float64)
        key = ("grid", _relative(matrix, world), rest.tobytes())

        def deform_xy(xy):
            binding = ctx.cache.binding(
                d.uid, xy, key, lambda: _core(grid2d.bind, xy, origin, cell, (u - 1, v - 1)))
            return _core(grid2d.deform, binding, control)

        return _planar(co, ctx, matrix, deform_xy)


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


class Polyline(Kind):
    id = 'POLYLINE'
    label = "Polyline"
    icon = 'IPO_LINEAR'
    description = ("Vertices keep their position relative to a polyline's segments "
                   "(a Poly curve) as it is edited (SPEC 3)")
    params = ()
    uses_frame = False
    add_operator = "morph.add_polyline"
    # The mesh side of the binding is recomputed whenever the mesh's rest shape changes;
    # Bind records the polyline's side (its rest points and plane).

    def signature(self, d, ctx):
        curve = d.curve_object
        if curve is None or curve.type != 'CURVE':
            return (None,)
        try:
            points = curves.points_local(curve, ctx.depsgraph)
        except curves.CurveError as exc:
            points = str(exc)       # a changed problem re-evaluates (no stale message)
        return (curve.name, in_scene(curve), np.array(curve.matrix_world).tobytes(),
                points if isinstance(points, str) else points.tobytes(), self.rest(d).tobytes(),
                tuple(d.polyline_frame), d.polyline_curve,
                np.asarray(ctx.world, dtype=np.float64).tobytes())

    @staticmethod
    def rest(d):
        return np.array([p.co[:] for p in d.polyline_rest], dtype=np.float64).reshape(-1, 3)

    @staticmethod
    def frame_world(d, world):
        """The bind plane in world space: stored in the mesh object's space, so it moves
        with the object; made orthonormal again in case the object's scale changed."""
        frame_obj = np.array(d.polyline_frame, dtype=np.float64).reshape(4, 4)
        return orthonormal_frame(np.asarray(world, dtype=np.float64) @ frame_obj)

    def on_bind(self, obj, d):
        """Record the polyline as it is now, in a rigid frame of the curve's plane."""
        d.polyline_rest.clear()
        d.polyline_curve = ""
        curve = d.curve_object
        if curve is None or curve.type != 'CURVE':
            return
        try:
            points = curves.points_local(curve)
        except curves.CurveError:
            return
        matrix = np.array(curve.matrix_world, dtype=np.float64)
        world = np.array(obj.matrix_world, dtype=np.float64)
        try:
            _check_invertible(matrix, "the curve")
            _check_invertible(world, "the object")
            frame = orthonormal_frame(matrix)
        except DeformerError:
            return          # stays unbound: the deformer reports it
        d.polyline_frame = tuple((np.linalg.inv(world) @ frame).ravel())   # row-major
        in_frame = lattices.to_local(frame, lattices.to_world(matrix, points))
        for p in in_frame:
            d.polyline_rest.add().co = tuple(p)
        d.polyline_curve = curve.name

    def deform(self, d, co, ctx):
        curve = control_object(d.curve_object, 'CURVE',
                               "polyline (pick a Curve, or use Add Polyline)", d)
        try:
            points = curves.points_local(curve, ctx.depsgraph)
        except curves.CurveError as exc:
            raise DeformerError(f"{d.name}: {exc}") from None
        rest = self.rest(d)
        if len(rest) < 2 or d.polyline_curve != curve.name:
            raise DeformerError(f"{d.name}: not bound to '{curve.name}' yet: press Bind")
        if len(rest) != len(points):
            raise DeformerError(f"{d.name}: needs Bind: the polyline has {len(points)} points, "
                                f"it was bound with {len(rest)}")
        matrix = np.array(curve.matrix_world, dtype=np.float64)
        _check_invertible(matrix, f"{d.name}: curve '{curve.name}'")
        world = np.asarray(ctx.world, dtype=np.float64)
        _check_invertible(world, f"{d.name}: the object")
        frame = self.frame_world(d, world)
        now = lattices.to_local(frame, lattices.to_world(matrix, points))
        key = ("polyline", _relative(frame, world), rest.tobytes())

        def deform_xy(xy):
            # Bound once (like Blender's Surface Deform): later changes of the shape this
            # deformer receives (animated shape keys, earlier deformers) move by the
            # polyline's displacement at the bound positions, without binding again.
            binding, bound_xy = ctx.cache.bound_once(
                d.uid, xy, key, lambda: _core(polyline.bind, xy, rest[:, :2]))
            out = _core(polyline.deform, binding, now[:, :2])
            if bound_xy is not xy:
                out = out + (xy - bound_xy)
            return out

        return _planar(co, ctx, frame, deform_xy)


#: revisions of shape-key data read by blend spaces (a new number whenever the data differs)
_key_revisions = itertools.count(1)
#: target points (bytes) -> triangles: the Delaunay triangulation is redone only when a
#: point moves, not when the control does
_triangulations = {}


class BlendSpace(Kind):
    id = 'BLEND_SPACE'
    label = "Blend Space"
    icon = 'SHAPEKEY_DATA'
    description = ("Shape keys placed at points of a 1D or 2D space, mixed by one keyframable "
                   "position: P = B + sum w_i (T_i - B) with barycentric weights (SPEC 0)")
    params = ('blend_dimensions', 'blend_position')
    uses_frame = False
    add_operator = "morph.add_blend_space"
    finite_output = True        # blend_space.mix refuses non-finite results

    # -- the position and the weights ----------------------------------------------
    @staticmethod
    def position(d):
        """The control position (x, y): the control Empty's location relative to its parent
        (its parent's space; the world when it has none), else the Position property."""
        ctrl = d.blend_control
        if ctrl is None:
            return tuple(d.blend_position)
        control_object(ctrl, 'EMPTY', "control Empty", d)
        matrix = ctrl.matrix_world
        if ctrl.parent is not None:
            matrix = ctrl.parent.matrix_world.inverted_safe() @ matrix
        return (matrix[0][3], matrix[1][3])

    @staticmethod
    def label_of(t):
        return t.key or "Base"

    def points(self, d):
        """The targets' points (K, 2), checked: at least two, none at the same place."""
        pts = np.array([t.point[:] for t in d.blend_targets], dtype=np.float64).reshape(-1, 2)
        if len(pts) < 2:
            raise DeformerError(f"{d.name}: a blend space needs at least 2 targets "
                                "(add targets, or use Add Blend Space)")
        if len(pts) > blend_space.MAX_POINTS:
            raise DeformerError(f"{d.name}: {len(pts)} targets, a blend space takes at most "
                                f"{blend_space.MAX_POINTS}")
        if d.blend_dimensions == '1D':
            pts[:, 1] = 0.0
        if not np.all(np.isfinite(pts)):
            raise DeformerError(f"{d.name}: a target point is not finite")
        extent = float((pts.max(axis=0) - pts.min(axis=0)).max())
        close = np.linalg.norm(pts[:, None] - pts[None], axis=-1) <= (
            blend_space.DUPLICATE_TOLERANCE * extent)
        np.fill_diagonal(close, False)
        if close.any():
            i, j = np.argwhere(close)[0]
            targets = d.blend_targets
            where = "X" if d.blend_dimensions == '1D' else "point"
            raise DeformerError(f"{d.name}: targets {i + 1} ('{self.label_of(targets[i])}') and "
                                f"{j + 1} ('{self.label_of(targets[j])}') have the same {where}")
        return pts

    def weights(self, d, position=None):
        """(weights (K,), collinear) at ``position`` (default: the control position)."""
        pts = self.points(d)
        q = self.position(d) if position is None else position
        if d.blend_dimensions == '1D':
            return _core(blend_space.weights_1d, pts[:, 0], q[0]), False
        key = pts.tobytes()
        tris = _triangulations.get(key)
        if tris is None:
            tris = _core(blend_space.triangulate, pts)
            if len(_triangulations) > 64:
                _triangulations.clear()
            _triangulations[key] = tris
        return _core(blend_space.weights, pts, tris, q), len(tris) == 0

    # -- the target shape keys --------------------------------------------------------
    @staticmethod
    def key_block(obj, name, d):
        """The user shape key ``name`` of ``obj`` (None for the base: empty or reference)."""
        if not name:
            return None
        from . import live
        keys = obj.data.shape_keys
        kb = keys.key_blocks.get(name) if keys is not None else None
        if kb is None:
            raise DeformerError(f"{d.name}: shape key '{name}' not found on '{obj.name}' "
                                "(deleted? pick another in the targets list)")
        if name in live.morph_key_names(obj.morph):
            raise DeformerError(f"{d.name}: '{name}' is Morph's own shape key; "
                                "pick one of the mesh's shape keys")
        return None if kb == keys.reference_key else kb

    def target_key(self, ctx, name, d):
        """(revision, float32 (N, 3)) of a target key, or None for the base. Read with the
        fast foreach_get path and cached per object; re-read only after the rest shape was
        (the mesh or its keys may have changed), and the revision only changes when the
        coordinates do, so an unchanged key never re-evaluates the stack."""
        kb = self.key_block(ctx.obj, name, d)
        if kb is None:
            return None
        cache = ctx.cache
        entry = cache.shape_keys.get(name)
        if entry is not None and entry[0] is cache.rest:
            return entry[1], entry[2]
        from . import live
        coords = live.read_points(kb.points, len(ctx.obj.data.vertices))
        if entry is not None and entry[2].shape == coords.shape and np.array_equal(entry[2], coords):
            revision = entry[1]
        else:
            revision = next(_key_revisions)
        cache.shape_keys[name] = (cache.rest, revision, coords)
        return revision, coords

    @staticmethod
    def follow_rename(ctx, d, t):
        """A target key renamed in place is followed (like vertex groups): found again as
        the one key no target names that holds exactly the coordinates last read (never by
        a memory address, which a new key may reuse); only on the original data."""
        keys = ctx.obj.data.shape_keys
        if not t.key or keys is None or t.key in keys.key_blocks:
            return
        entry = ctx.cache.shape_keys.get(t.key)
        if entry is None or getattr(d.id_data, "is_evaluated", False):
            return
        from . import live
        named = {x.key for x in d.blend_targets} | live.morph_key_names(ctx.obj.morph)
        n = len(ctx.obj.data.vertices)
        found = [kb for kb in keys.key_blocks
                 if kb.name not in named and kb != keys.reference_key
                 and np.array_equal(live.read_points(kb.points, n), entry[2])]
        if len(found) != 1:
            return
        kb = found[0]
        ctx.cache.shape_keys[kb.name] = entry
        old = t.key
        for other in d.blend_targets:
            if other.key == old:
                other.key = kb.name

    @staticmethod
    def keys_with_value(obj, d):
        """Target keys Blender also adds itself (value not 0, not muted)."""
        keys = obj.data.shape_keys
        if keys is None:
            return []
        names = {t.key for t in d.blend_targets if t.key}
        return [kb for kb in keys.key_blocks if kb.name in names and kb != keys.reference_key
                and kb.value != 0.0 and not kb.mute]

    # -- the kind's interface ----------------------------------------------------------
    def signature(self, d, ctx):
        sig = super().signature(d, ctx)
        targets = tuple((t.key, tuple(t.point)) for t in d.blend_targets)
        try:
            position = self.position(d)
        except DeformerError as exc:
            position = str(exc)
        revisions = []
        for t in d.blend_targets:
            self.follow_rename(ctx, d, t)
            try:
                entry = self.target_key(ctx, t.key, d)
            except DeformerError as exc:
                entry = (str(exc),)
            revisions.append(None if entry is None else entry[0])
        return sig + (targets, position, tuple(revisions))

    def deform(self, d, co, ctx):
        w, collinear = self.weights(d)
        keys = [self.target_key(ctx, t.key, d) for t in d.blend_targets]  # all checked
        notes = []
        if collinear:
            notes.append("The targets lie on one line: blending along it (1D)")
        doubled = self.keys_with_value(ctx.obj, d)
        if doubled:
            notes.append("Blender adds target keys with a value a second time: "
                         + ", ".join(f"'{kb.name}'" for kb in doubled[:3])
                         + (" ..." if len(doubled) > 3 else "") + " (press Zero Key Values)")
        if notes:
            ctx.warn(d, ". ".join(notes))
        reference = ctx.cache.reference
        used = [i for i in np.flatnonzero(w > 0.0) if keys[i] is not None]   # base: no offset
        if not used:
            return co.copy()
        offsets = np.empty((len(used),) + reference.shape, dtype=reference.dtype)
        for j, i in enumerate(used):
            np.subtract(keys[i][1], reference, out=offsets[j])
        return _core(blend_space.mix, co, offsets, w[used])


KINDS = {k.id: k for k in (Taper(), Twist(), Bend(), MatrixField(), Warp(), FreeForm(),
                           Grid2D(), Polyline(), BlendSpace())}


def enum_items():
    return [(k.id, k.label, k.description, k.icon, i) for i, k in enumerate(KINDS.values())]


def seed_indices_from_weights(weights):
    """Seed vertices are those with a weight above zero in the seed group."""
    return np.flatnonzero(weights > 0.0)


def warp_distance(rest, edges, seeds, d):
    """The falloff's i for every vertex (SPEC 1), -1 where unreachable; cached by the caller."""
    if seeds.size == 0:
        raise DeformerError(f"Warp: vertex group '{d.seed_group}' has no vertices")
    return _core(warp.distance, rest, edges, seeds, metric=d.metric)


def warp_weights(distance, d):
    """S(i) per vertex for the deformer's n and k (0 beyond reach)."""
    return _core(warp.pull_weights, distance, d.reach, d.shape)
