# SPDX-License-Identifier: GPL-3.0-or-later
"""Hierarchical FFDs (techniques §5, "Composition").

A coarse deformation is also applied to the control points of its child deformations,
``v' = parent(child(v))``; a child's control points live in its parent's undeformed space, so a
fine edit stays well defined when the coarse deformation changes.
"""

import numpy as np

from .. import _validate
from ._checks import OUTSIDE_MODES, _control_points, _degrees, _frame, _frozen
from .binding import FFD
from .volume import _rest

def freeze_boundary(control_points, rest):
    """Reset the outer layer of control points to ``rest`` (techniques §5, hierarchy).

    Every control point ``P_ijk`` with ``i in {0, l}``, ``j in {0, m}`` or ``k in {0, n}``
    is set to ``rest_ijk``; inner ones are kept. With the outer layer at rest the Bernstein
    map reproduces the box's faces (``X = P`` on the surface), so a child lattice with
    ``outside="KEEP"`` is C0 with the region outside it: no crack. (With degree 1 along an
    axis every control point is on the outer layer.) Returns a new float64 array; both
    arguments must have the same shape ``(l+1, m+1, n+1, 3)``.
    """
    func = "freeze_boundary"
    cp = _control_points(control_points, func)
    r = _control_points(rest, func, "rest")
    if r.shape != cp.shape:
        _validate.fail(func, f"rest must have the shape of control_points {cp.shape}, "
                             f"got {r.shape}")
    out = cp.copy()
    for sl in (0, -1):
        out[sl, :, :] = r[sl, :, :]
        out[:, sl, :] = r[:, sl, :]
        out[:, :, sl] = r[:, :, sl]
    return out


class HierarchicalFFD:
    """Hierarchical FFD: a tree of lattices, coarse parents and fine children (techniques §5).

    ``HierarchicalFFD(origin, S, T, U, degrees, outside="KEEP", falloff=0.0,
    control_points=None)`` is a root lattice; :meth:`add_child` adds a finer lattice whose box
    (``origin, S, T, U``) and control points are given in this lattice's UNDEFORMED space
    (normally inside its box). The composed map is finest first,
    ``v' = parent(child(v))`` (for several children, in the order they were added:
    ``v' = parent(c_k(... c_1(v)))``; sibling boxes are meant not to overlap), each level the
    Bernstein map ``X(s,t,u)`` of :func:`apply` with its own outside rule. Because a child's
    control points are stored in the parent's undeformed frame, a child edit stays
    well defined when the parent's control points change later: it is carried along by
    the parent. The child's control points as displayed are ``parent(child_control_points)``
    (:meth:`displayed_control_points`). For no crack between a child (``outside="KEEP"``)
    and the parent-only region around it, the child's outer layer of control points must
    stay at rest (see :func:`freeze_boundary`).

    Attributes: ``control_points`` (get: read-only array; set: validated copy),
    ``rest_control_points``, ``degrees``, ``origin``, ``S``, ``T``, ``U``, ``outside``,
    ``falloff``, ``parent`` (None for the root) and ``children`` (a tuple).
    """

    def __init__(self, origin, S, T, U, degrees, outside="KEEP", falloff=0.0,
                 control_points=None):
        self._init("HierarchicalFFD", origin, S, T, U, degrees, outside, falloff,
                   control_points, None)

    def _init(self, func, origin, S, T, U, degrees, outside, falloff, control_points, parent):
        o, s, t, u = _frame(origin, S, T, U, func)
        self._degrees = _degrees(degrees, func)
        self._outside = _validate.choice(outside, OUTSIDE_MODES, func, "outside")
        self._falloff = _validate.finite_scalar(falloff, func, "falloff", minimum=0.0)
        self._origin, self._S, self._T, self._U = (_frozen(v.copy()) for v in (o, s, t, u))
        self._parent = parent
        self._children = []
        if control_points is None:
            self._cp = _frozen(self.rest_control_points)
        else:
            self._cp = _frozen(_control_points(control_points, func, degrees=self._degrees).copy())

    def add_child(self, origin, S, T, U, degrees, outside="KEEP", falloff=0.0,
                  control_points=None):
        """Add and return a finer child lattice (techniques §5).

        Its box and control points are given in this lattice's undeformed space.
        """
        child = HierarchicalFFD.__new__(HierarchicalFFD)
        child._init("HierarchicalFFD.add_child", origin, S, T, U, degrees, outside, falloff,
                    control_points, self)
        self._children.append(child)
        return child

    degrees = property(lambda self: self._degrees, doc="(l, m, n) (techniques §5).")
    origin = property(lambda self: self._origin, doc="Box origin P0 (techniques §5).")
    S = property(lambda self: self._S, doc="Edge vector S (techniques §5).")
    T = property(lambda self: self._T, doc="Edge vector T (techniques §5).")
    U = property(lambda self: self._U, doc="Edge vector U (techniques §5).")
    outside = property(lambda self: self._outside, doc="Outside rule (techniques §5).")
    falloff = property(lambda self: self._falloff, doc="Falloff distance (techniques §5).")
    parent = property(lambda self: self._parent, doc="Parent lattice or None (techniques §5).")
    children = property(lambda self: tuple(self._children),
                        doc="Child lattices, in order of addition (techniques §5).")

    @property
    def rest_control_points(self):
        """Undeformed lattice ``P0 + (i/l) S + (j/m) T + (k/n) U`` (techniques §5)."""
        return _rest(self._origin, self._S, self._T, self._U, self._degrees)

    @property
    def control_points(self):
        """Control points, in the parent's undeformed space (techniques §5); read-only."""
        return self._cp

    @control_points.setter
    def control_points(self, value):
        cp = _control_points(value, "HierarchicalFFD.control_points", degrees=self._degrees)
        self._cp = _frozen(cp.copy())

    def local_deform(self, points):
        """This lattice's own map only, ``X(s,t,u)`` with its outside rule (techniques §5).

        ``points`` ``(N, 3)`` in the parent's undeformed space; returns new ``(N, 3)`` float64.
        """
        return self._local_map(points, "HierarchicalFFD.local_deform")

    def _local_map(self, points, func):
        binding = FFD._build(points, self._origin, self._S, self._T, self._U, self._degrees,
                             self._outside, self._falloff, np.float64, func)
        return binding._deform(self._cp)

    def deform(self, points):
        """The composed map of this lattice's subtree, finest first (techniques §5).

        ``v' = self(c_k(... c_1(v)))`` with ``c_i`` the children's subtree maps.

        Called on the root this is the whole hierarchy ``v' = parent(child(v))`` at any depth.
        ``points`` ``(N, 3)``; returns a new ``(N, 3)`` float64 array.
        """
        func = "HierarchicalFFD.deform"
        p = _validate.as_f64(_validate.points(points, func, "points"))
        return self._subtree(p, func)

    def _subtree(self, p, func):
        for child in self._children:
            p = child._subtree(p, func)
        return self._local_map(p, func)

    def displayed_control_points(self):
        """Control points as displayed, ``parent(P_ijk)`` (techniques §5).

        For the root these are its own control points; for a child
        ``grandparent(parent(P_ijk))`` and so on (each ancestor's own map, parent first).
        Returns a new ``(l+1, m+1, n+1, 3)`` float64 array.
        """
        func = "HierarchicalFFD.displayed_control_points"
        flat = self._cp.reshape(-1, 3)
        node = self._parent
        while node is not None:
            flat = node._local_map(flat, func)
            node = node._parent
        return np.array(flat, dtype=np.float64).reshape(self._cp.shape)


def _level_map(level, index, func):
    """A callable ``points -> deformed points`` for one level of :func:`deform_hierarchy`."""
    name = f"levels[{index}]"
    if isinstance(level, HierarchicalFFD):
        return lambda p: level._local_map(p, func), None
    if isinstance(level, (str, bytes)) or not isinstance(level, (tuple, list)):
        _validate.fail(func, f"{name} must be a HierarchicalFFD, a pair (FFD, control_points) "
                             f"or a tuple (origin, S, T, U, control_points[, outside, "
                             f"falloff]), got {type(level).__name__}")
    if len(level) == 2 and isinstance(level[0], FFD):
        ffd, cp = level
        cp = _control_points(cp, func, f"{name} control_points", degrees=ffd.degrees)

        def run(p):
            binding = FFD._build(p, ffd.origin, ffd.S, ffd.T, ffd.U, ffd.degrees, ffd.outside,
                                 ffd.falloff, np.float64, func)
            return binding._deform(cp)

        return run, (ffd, cp)
    if len(level) not in (5, 7):
        _validate.fail(func, f"{name} must be (FFD, control_points) or (origin, S, T, U, "
                             f"control_points[, outside, falloff]), got {len(level)} items")
    origin, s, t, u, cp = level[:5]
    outside, falloff = level[5:] if len(level) == 7 else ("KEEP", 0.0)
    cp = _control_points(cp, func, f"{name} control_points")
    degrees = tuple(d - 1 for d in cp.shape[:3])
    _frame(origin, s, t, u, func)
    _validate.choice(outside, OUTSIDE_MODES, func, f"{name} outside")
    _validate.finite_scalar(falloff, func, f"{name} falloff", minimum=0.0)

    def run(p):
        binding = FFD._build(p, origin, s, t, u, degrees, outside, falloff, np.float64, func)
        return binding._deform(cp)

    return run, None


def deform_hierarchy(points, levels):
    """Compose FFD levels, finest first: ``v' = parent(child(v))`` (techniques §5).

    ``levels`` is a non-empty sequence, finest first; each level acts in the undeformed
    space of the next one and is one of:

    * a :class:`HierarchicalFFD` node (its own map, with its current control points);
    * a pair ``(ffd, control_points)`` with an :class:`FFD`: its box, degrees and outside
      rule are used at the incoming points. When ``points`` is None the FIRST level must be
      such a pair and its cache is used (``ffd.deform(control_points)`` on its bound points);
    * a tuple ``(origin, S, T, U, control_points)`` (outside ``"KEEP"``) or
      ``(origin, S, T, U, control_points, outside, falloff)``.

    Each level is the Bernstein map ``X(s,t,u)`` with its outside rule (see :class:`FFD`).
    Returns a new ``(N, 3)`` float64 array.
    """
    func = "deform_hierarchy"
    if isinstance(levels, (str, bytes)) or not isinstance(levels, (list, tuple)):
        _validate.fail(func, f"levels must be a list of levels, got {type(levels).__name__}")
    if len(levels) == 0:
        _validate.fail(func, "levels must not be empty")
    maps = [_level_map(level, i, func) for i, level in enumerate(levels)]
    if points is None:
        cached = maps[0][1]
        if cached is None:
            _validate.fail(func, "points may be None only when levels[0] is a pair "
                                 "(FFD, control_points)")
        ffd, cp = cached
        p = ffd._deform(cp)
        rest = maps[1:]
    else:
        p = _validate.as_f64(_validate.points(points, func, "points"))
        rest = maps
    for run, _ in rest:
        p = run(p)
    return p
