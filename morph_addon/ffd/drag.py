# SPDX-License-Identifier: GPL-3.0-or-later
"""Direct manipulation of an FFD, "drag a point" (Hsu, Hughes and Kaufman 1992; techniques §5).

The minimum-norm control-point change moving chosen deformed points to targets.
"""

import numpy as np

from .. import _validate
from ._checks import _control_points, _indices
from .binding import FFD

def drag_points(ffd, indices, targets, control_points):
    """Direct manipulation of an FFD (Hsu, Hughes and Kaufman 1992; techniques §5).

    The minimum-norm change ``dP`` of the control points (Frobenius norm over all control
    points) that moves the deformed points ``indices`` of the binding ``ffd`` to ``targets``
    exactly when that is feasible: with ``W = ffd.weights_matrix(indices)`` and the current
    deformed positions ``X = ffd.deform(control_points)[indices]``,
    ``dP = W^+ (targets - X)`` (SVD least squares, ``np.linalg.lstsq`` with
    ``rcond=None``: singular values below ``eps * max(shape) * s_max`` are dropped). When
    the targets are not reachable (more than ``(l+1)(m+1)(n+1)`` independent constraints,
    or the same point with two targets) it is the least-squares change of minimum norm.

    ``indices``: 1-D integers in ``[0, N)``; ``targets``: ``(len(indices), 3)``;
    ``control_points``: ``(l+1, m+1, n+1, 3)``. Returns NEW control points ``P + dP``.
    Raises ValueError for out-of-range indices, shape mismatches, non-finite values and for
    points that do not depend on the control points (outside the lattice with
    ``outside="KEEP"``, or beyond the falloff distance).
    """
    func = "drag_points"
    if not isinstance(ffd, FFD):
        _validate.fail(func, f"ffd must be an FFD binding, got {type(ffd).__name__}")
    idx = _indices(indices, ffd.n_points, func)
    tgt = _validate.as_array(targets, func, "targets")
    if tgt.shape != (idx.size, 3):
        _validate.fail(func, f"targets must have shape ({idx.size}, 3) to match indices, "
                             f"got {tgt.shape}")
    tgt = _validate.finite_array(tgt, func, "targets")
    cp = _control_points(control_points, func, degrees=ffd.degrees)
    if idx.size == 0:
        return cp.copy()
    w, const, ok = ffd._affine(idx)
    if not ok.all():
        bad = idx[~ok]
        shown = ", ".join(str(i) for i in bad[:8]) + (", ..." if bad.size > 8 else "")
        _validate.fail(func, f"points [{shown}] are outside the lattice and do not depend on "
                             f"the control points (outside={ffd.outside!r})")
    flat = cp.reshape(-1, 3)
    current = w @ flat + const
    dp = np.linalg.lstsq(w, tgt - current, rcond=None)[0]
    return (flat + dp).reshape(cp.shape)
