# SPDX-License-Identifier: GPL-3.0-or-later
"""Choosing a morphing method (techniques §6).

Every method builds two models of the objects on one common topology (the correspondence
problem) and interpolates them linearly, ``p(t) = (1 - t) A' + t B'`` (the interpolation
problem). ``"auto"`` takes the first method that applies: same topology, then star-shaped,
then axial slices, then mapping to a sphere.
"""

from .. import _validate
from . import _mesh
from .axial import axial_targets
from .same import _difference, _lerp
from .sphere_morphing import sphere_targets
from .star import star_targets

__all__ = ["METHODS", "OPTIONS", "correspond", "morph"]

METHODS = ("auto", "same", "star", "axial", "sphere")
"""Method names accepted by :func:`morph` and :func:`correspond`."""

OPTIONS = {
    "same": (),
    "star": ("subdivisions", "centre_a", "centre_b"),
    "axial": ("slices", "rays", "axis_a", "axis_b", "reference", "margin"),
    "sphere": ("mapping", "features", "pull_features", "topology", "size"),
}
"""Keyword options of each method (``"auto"`` accepts all and passes each method its own)."""


def _run(name, va, fa, vb, fb, options, func):
    own = {k: v for k, v in options.items() if k in OPTIONS[name]}
    if name == "same":
        reason = _difference(fa, fb, va.shape[0], vb.shape[0])
        if reason:
            _validate.fail(func, f"topologies differ: {reason}")
        return va.copy(), vb.copy(), fa.copy()
    if name == "star":
        return star_targets(va, fa, vb, fb, _func=func, **own)
    if name == "sphere":
        return sphere_targets(va, fa, vb, fb, _func=func, **own)
    return axial_targets(va, fa, vb, fb, _func=func, **own)


def correspond(vertices_a, faces_a, vertices_b, faces_b, method="auto", **options):
    """Two models of A and B on one common topology (techniques §6).

    Returns new ``(points_a (K, 3), points_b (K, 3), faces (T, 3), method)`` where ``method``
    is the one used; ``(1 - t) points_a + t points_b`` is the morph at ``t`` (so the two
    arrays are the shape keys of the morph). ``method``: ``"same"`` (identical face lists,
    :func:`~.same.interpolate_same`), ``"star"`` (:func:`~.star.star_morph`), ``"axial"``
    (:func:`~.axial.axial_morph`), ``"sphere"`` (:func:`~.sphere_morphing.sphere_morph`) or
    ``"auto"``: same topology when it holds, else star-shaped when both meshes are, else
    axial slices, else mapping to a sphere; when none applies ValueError lists each method
    tried and why it failed. ``options`` are the keyword options of the methods (see
    ``OPTIONS``); an option no candidate method uses is refused.
    """
    func = "correspond"
    return _correspond(vertices_a, faces_a, vertices_b, faces_b, method, options, func)


def _correspond(vertices_a, faces_a, vertices_b, faces_b, method, options, func):
    _validate.choice(method, METHODS, func, "method")
    candidates = ("same", "star", "axial", "sphere") if method == "auto" else (method,)
    known = {k for name in candidates for k in OPTIONS[name]}
    unknown = sorted(set(options) - known)
    if unknown:
        where = "any method" if method == "auto" else f"method {method!r}"
        _validate.fail(func, f"option(s) {', '.join(unknown)} not used by {where}")
    va, fa = _mesh.mesh(vertices_a, faces_a, func, "mesh A ")
    vb, fb = _mesh.mesh(vertices_b, faces_b, func, "mesh B ")
    if method != "auto":
        return _run(method, va, fa, vb, fb, options, func) + (method,)
    reasons = []
    for name in candidates:
        try:
            return _run(name, va, fa, vb, fb, options, name) + (name,)
        except ValueError as exc:
            reasons.append(str(exc))
    _validate.fail(func, "no method applies; tried " + "; ".join(reasons))


def morph(vertices_a, faces_a, vertices_b, faces_b, t=0.5, method="auto", **options):
    """The intermediate object at ``t``: ``p(t) = (1 - t) A' + t B'`` (techniques §6).

    ``A'``, ``B'`` and the common faces are those of :func:`correspond` with the same
    ``method`` (``"auto"``, ``"same"``, ``"star"``, ``"axial"`` or ``"sphere"``) and ``options``; ``t`` in
    ``[0, 1]``. Returns new ``(vertices (K, 3) float64, faces (T, 3) int64)``. With
    ``"auto"`` a ValueError names every method tried and why it failed, e.g. ``"morph: no
    method applies; tried same: topologies differ: ...; star: mesh A: not star-shaped: 12
    faces block visibility ...; axial: mesh A: slice 5 ... is not star-shaped ..."``.
    """
    func = "morph"
    tt = _mesh.t_value(t, func)
    pa, pb, faces, _ = _correspond(vertices_a, faces_a, vertices_b, faces_b, method, options,
                                   func)
    return _lerp(pa, pb, tt), faces
