# SPDX-License-Identifier: GPL-3.0-or-later
"""Free-form deformation, FFD (Sederberg and Parry 1986), techniques §5.

A parallelepiped with origin ``P0`` and edge vectors ``S, T, U`` (not necessarily orthogonal)
gives every point ``P`` local coordinates ``(s, t, u)``::

    s = (T x U) . (P - P0) / ((T x U) . S)
    t = (U x S) . (P - P0) / ((U x S) . T)
    u = (S x T) . (P - P0) / ((S x T) . U)          P = P0 + s S + t T + u U

The lattice of control points ``P_ijk = P0 + (i/l) S + (j/m) T + (k/n) U`` is moved by the
user and a point maps to the trivariate Bernstein (Bezier) volume::

    X(s,t,u) = sum_i B_i^l(s) sum_j B_j^m(t) sum_k B_k^n(u) P_ijk,
    B_i^n(t) = C(n,i) t^i (1-t)^(n-i)

Control points are arrays of shape ``(l+1, m+1, n+1, 3)``; the degrees are read from that
shape and each must be in ``1..MAX_DEGREE``. Flattened control points (``(l+1)(m+1)(n+1)``
rows, e.g. the columns of :meth:`FFD.weights_matrix`) are in C order of ``(i, j, k)``, i.e.
``control_points.reshape(-1, 3)``.

The package's modules follow techniques §5:

* :mod:`.volume`: local coordinates, the lattice, the Bernstein basis, the map and its
  derivative;
* :mod:`.binding`: the cached binding for animation (:class:`FFD`), its outside rule, its
  memory (:func:`binding_bytes`), the one-shot :func:`apply` and :class:`SlidingFFD` (a
  lattice translated relative to fixed points, :func:`sliding_bytes`); :mod:`._kernel` its
  per-frame evaluation;
* :mod:`.continuity`: continuity between adjacent blocks;
* :mod:`.hierarchy`: hierarchical FFDs;
* :mod:`.drag`: direct manipulation ("drag a point", Hsu, Hughes and Kaufman 1992);
* :mod:`.degree`: degree change (least-squares resampling);
* :mod:`.springs`: a damped spring simulation of control points.

Every function returns NEW float64 arrays (float32, float64 and integer inputs are accepted)
and never modifies its inputs; bad input raises ``ValueError("<function>: <problem>")``.
"""

from ._checks import INSIDE_TOLERANCE, MAX_DEGREE, OUTSIDE_MODES
from .binding import FFD, SlidingFFD, apply, binding_bytes, sliding_bytes
from .continuity import continuity_jump, enforce_continuity
from .degree import resample
from .drag import drag_points
from .hierarchy import HierarchicalFFD, deform_hierarchy, freeze_boundary
from .springs import simulate_springs
from .volume import bernstein, deform, derivative, lattice_points, local_coords

__all__ = [
    "MAX_DEGREE",
    "INSIDE_TOLERANCE",
    "OUTSIDE_MODES",
    "local_coords",
    "lattice_points",
    "bernstein",
    "deform",
    "derivative",
    "apply",
    "FFD",
    "SlidingFFD",
    "binding_bytes",
    "sliding_bytes",
    "enforce_continuity",
    "continuity_jump",
    "freeze_boundary",
    "deform_hierarchy",
    "HierarchicalFFD",
    "drag_points",
    "resample",
    "simulate_springs",
]
