# SPDX-License-Identifier: GPL-3.0-or-later
"""Degree change of an FFD lattice by least squares (techniques §5).

New control points of other degrees whose Bernstein volume best matches the old one.
"""

import numpy as np

from .. import _validate
from ._checks import _MAX_SAMPLES, _control_points, _degrees
from .volume import _bernstein

def _nodes(q):
    """Chebyshev-Lobatto nodes on [0, 1] (endpoints included), ``q >= 2``."""
    return 0.5 * (1.0 - np.cos(np.pi * np.arange(q) / (q - 1)))


def resample(control_points, new_degrees, samples_per_degree=3):
    """Control points of new degrees that best match an FFD's Bezier volume (techniques §5).

    Least squares on a tensor grid of parameters: along each axis ``q = samples_per_degree *
    max(old, new degree) + 1`` Chebyshev-Lobatto nodes ``(1 - cos(pi i / (q-1))) / 2`` (both
    ends included); the old volume ``X(s,t,u) = sum B_i^l B_j^m B_k^n P_ijk`` is sampled on
    the grid and the new control points minimise the squared error of the new volume there.
    Because grid and basis are tensor products, the solution is the per-axis pseudo-inverse
    ``P' = (Bs^+ x Bt^+ x Bu^+) X_grid``. Exact (to rounding) whenever the old volume is a
    polynomial of the new degrees: degree elevation, and any undeformed lattice.

    ``new_degrees``: three integers in ``1..MAX_DEGREE``; ``samples_per_degree``: integer
    >= 1. Returns a new float64 array ``(l'+1, m'+1, n'+1, 3)``.
    """
    func = "resample"
    cp = _control_points(control_points, func)
    new = _degrees(new_degrees, func, "new_degrees")
    spd = _validate.count(samples_per_degree, func, "samples_per_degree")
    if spd < 1:
        _validate.fail(func, f"samples_per_degree must be >= 1, got {spd}")
    if spd > _MAX_SAMPLES:
        _validate.fail(func, f"samples_per_degree must be <= {_MAX_SAMPLES}, got {spd}")
    old = tuple(d - 1 for d in cp.shape[:3])
    old_b, pinv_b = [], []
    for a in range(3):
        nodes = _nodes(spd * max(old[a], new[a]) + 1)
        old_b.append(_bernstein(old[a], nodes))
        pinv_b.append(np.linalg.pinv(_bernstein(new[a], nodes)))
    grid = np.einsum("ia,jb,kc,abcd->ijkd", *old_b, cp, optimize=True)
    return np.einsum("ai,bj,ck,ijkd->abcd", *pinv_b, grid, optimize=True)
