# SPDX-License-Identifier: GPL-3.0-or-later
"""Pure-numpy deformation core of Morph.

This package holds the mathematics of the add-on and nothing Blender-specific: it never
imports ``bpy``, ``mathutils``, ``bmesh`` or ``scipy``, only numpy and the standard library,
so it runs and is tested outside Blender. Every function takes arrays and returns NEW arrays
(inputs are never modified) and raises ``ValueError`` for bad input. The formulas follow
``docs/techniques.md``:

* :mod:`.global_deform` - global deformations ``p' = M(p) p`` (section 4): taper, twist,
  Barr's bend and arbitrary matrix fields;
* :mod:`.warp` - pulling seed vertices with attenuated displacement (section 1): the falloff
  ``S(i)``, hop/geodesic/Euclidean distances and the pull itself;
* :mod:`.expr` - a safe (no ``eval``) compiler for user-written matrix-field expressions;
* :mod:`.ffd` - free-form deformation (section 5): local coordinates in a parallelepiped,
  the trivariate Bernstein map, cached bindings, continuity, hierarchy, drag-a-point,
  degree change and spring-simulated control points;
* :mod:`.grid2d` - two-dimensional grid deformation (section 2): rest grid, binding to
  cells and in-cell coordinates, bilinear (and optional Catmull-Rom bicubic) reconstruction;
* :mod:`.polyline` - polyline deformation (section 3): boundary lines, binding to segment,
  signed distance and ratio, reconstruction from a moved polyline;
* :mod:`.blend_space` - blend shapes (section 0): targets at points of a 1D or 2D
  parameter space, Delaunay triangulation and barycentric weights, the mix
  ``v = v_base + sum_i w_i (v_i - v_base)``;
* :mod:`.morphing` - interpolating 3D shapes (section 6), a sub-package: topology checks and
  genus, same-topology interpolation, star-shaped morphing (kernel point by linear
  programming, rays from a subdivided icosahedron), axial slices, and ``morph`` choosing
  the method.

Internal imports are relative, because the package is imported both as ``morph_addon`` and
as ``bl_ext.<repository>.<extension>.morph_addon`` inside Blender.
"""

from . import blend_space, expr, ffd, global_deform, grid2d, morphing, polyline, warp

__all__ = ["blend_space", "expr", "ffd", "global_deform", "grid2d", "morphing", "polyline", "warp"]
