# SPDX-License-Identifier: GPL-3.0-or-later
"""Interpolating 3D shapes, morphing (techniques §6).

Morphing two objects splits into the **correspondence problem** (build models of both on one
common topology) and the **interpolation problem** (``p(t) = (1 - t) A' + t B'``). The
methods, all on triangle meshes ``(vertices (N, 3), faces (F, 3) int)``:

* :mod:`.topology` - edges, boundary / non-manifold counts, connected components, Euler
  characteristic ``chi = V - E + F`` and genus ``g = (2 - chi) / 2``;
* :mod:`.same` - same topology: corresponding vertices interpolated;
* :mod:`.star` - star-shaped polyhedra: a kernel point by linear programming, rays in the
  directions of a subdivided icosahedron, ``p_d(t) = (1-t)(c_A + r_A d) + t(c_B + r_B d)``;
* :mod:`.axial` - axial slices: principal axes, slices at equal axis parameter, rays at
  equal angles from a reference vector, rings joined into a capped tube;
* :mod:`.sphere_mapping` - mapping a closed genus-0 mesh onto the unit sphere with no fold-overs
  (central projection, polar harmonic map, Tutte embedding, conformalized curvature flow),
  feature alignment;
* :mod:`.overlay` - the common topology of two sphere-mapped meshes (the overlay of their
  spherical triangulations) mapped back onto both;
* :mod:`.resample` - a resampled common topology of sphere-mapped meshes at a chosen size
  (two or more objects);
* :mod:`.sphere_morphing` - morphing by mapping to a sphere (maps, features, overlay or resampled
  mesh; sequences of objects);
* :mod:`.auto` - :func:`morph` and :func:`correspond`, choosing the method;
* :mod:`.sampling` - surface sampling and the symmetric surface distance used to measure
  endpoint fidelity.

NumPy only; every function returns new arrays and raises ``ValueError("<function>:
<problem>")`` on bad input.
"""

from . import (auto, axial, overlay, resample, sampling, same, sphere_mapping,
               sphere_morphing, star, topology)
from .auto import METHODS, correspond, morph
from .axial import axial_morph, axial_targets, principal_axis
from .overlay import common_topology
from .same import interpolate_same, same_topology
from .sphere_mapping import align_features, area_ratios, fold_overs, sphere_map
from .resample import resampled_topology
from .sphere_morphing import overlay_estimate, sphere_morph, sphere_sequence, sphere_targets
from .sampling import point_mesh_distance, sample_surface, surface_distance, triangle_areas
from .star import (is_star_shaped, kernel_point, ray_mesh_hits, sphere_directions,
                   star_morph, star_targets)
from .topology import (boundary_edge_count, connected_components, edges, euler_characteristic,
                       genus, nonmanifold_edge_count, nonmanifold_vertex_count,
                       validate_closed_genus0)

__all__ = [
    "auto", "axial", "overlay", "resample", "sampling", "same", "sphere_mapping",
    "sphere_morphing", "star",
    "topology",
    "METHODS", "correspond", "morph",
    "axial_morph", "axial_targets", "principal_axis",
    "common_topology",
    "interpolate_same", "same_topology",
    "align_features", "area_ratios", "fold_overs", "sphere_map",
    "sphere_morph", "sphere_targets", "sphere_sequence", "overlay_estimate",
    "resampled_topology",
    "point_mesh_distance", "sample_surface", "surface_distance", "triangle_areas",
    "is_star_shaped", "kernel_point", "ray_mesh_hits", "sphere_directions", "star_morph",
    "star_targets",
    "boundary_edge_count", "connected_components", "edges", "euler_characteristic", "genus",
    "nonmanifold_edge_count", "nonmanifold_vertex_count", "validate_closed_genus0",
]
