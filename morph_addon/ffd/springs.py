# SPDX-License-Identifier: GPL-3.0-or-later
"""Control points driven by a physical simulation (techniques §5, "Animating FFDs" (c)).

Damped springs pulling each control point to its animated target.
"""

import math

import numpy as np

from .. import _validate
from ._checks import _MAX_SUBSTEPS

def simulate_springs(targets, dt, mass=1.0, stiffness=50.0, damping=5.0, gravity=(0.0, 0.0, 0.0),
                     substeps=4, initial=None):
    """Damped springs pulling control points to animated targets (techniques §5, (c)).

    The third way of animating FFDs in techniques §5: control points as the result of a
    physical simulation.

    ``targets`` ``(F, K, 3)``: where each of K control points would be at each of F frames
    (keyframed or rest positions, world space), frames ``dt`` apart. Each point follows
    ``m x'' = -k (x - target) - c (x' - target') + m g`` (``m = mass``, ``k = stiffness``,
    ``c = damping``, ``g = gravity``), integrated with semi-implicit (symplectic) Euler,
    ``v += h a(x, v); x += h v``, with ``substeps`` steps ``h = dt / substeps`` per frame;
    between frames the target moves linearly (``target'`` = its per-frame velocity) and the
    force uses the target at the start of each substep. The motion starts at ``targets[0]``
    (or ``initial``, ``(K, 3)``) with the target's initial velocity
    (``(targets[1] - targets[0]) / dt``, zero for one frame). Returns a new ``(F, K, 3)``
    float64 array of positions at the frames (row 0 is the start). Deterministic: the same
    input gives bitwise the same output.

    Raises ValueError for ``mass <= 0``, negative ``stiffness`` or ``damping``, ``dt <= 0``,
    ``substeps < 1``, non-finite values, wrong shapes, and for a time step at which the
    integrator is unstable (the substep's update matrix has spectral radius > 1, e.g.
    ``h sqrt(k/m) > 2``): use more substeps.
    """
    func = "simulate_springs"
    tg = _validate.finite_array(targets, func, "targets", ndim=3)
    if tg.shape[0] < 1 or tg.shape[2] != 3:
        _validate.fail(func, f"targets must have shape (F, K, 3) with F >= 1, got {tg.shape}")
    dt = _validate.finite_scalar(dt, func, "dt")
    if not dt > 0:
        _validate.fail(func, f"dt must be > 0, got {dt!r}")
    m = _validate.finite_scalar(mass, func, "mass")
    if not m > 0:
        _validate.fail(func, f"mass must be > 0, got {m!r}")
    k = _validate.finite_scalar(stiffness, func, "stiffness", minimum=0.0)
    c = _validate.finite_scalar(damping, func, "damping", minimum=0.0)
    g = _validate.vector(gravity, func, "gravity")
    sub = _validate.count(substeps, func, "substeps")
    if sub < 1:
        _validate.fail(func, f"substeps must be >= 1, got {sub}")
    if sub > _MAX_SUBSTEPS:
        _validate.fail(func, f"substeps must be <= {_MAX_SUBSTEPS}, got {sub}")
    h = dt / sub
    # Relative motion e = x - target obeys (e, e')_(n+1) = M (e, e')_n with
    # M = [[1 - h^2 k/m, h (1 - h c/m)], [-h k/m, 1 - h c/m]]: det = 1 - h c/m,
    # trace = 2 - h^2 k/m - h c/m. Stable iff |det| <= 1 and |trace| <= 1 + det (Jury).
    det = 1.0 - h * c / m
    trace = 2.0 - h * h * k / m - h * c / m
    eps = 1e-12
    if not (math.isfinite(det) and math.isfinite(trace)) or abs(det) > 1.0 + eps \
            or abs(trace) > 1.0 + det + eps:
        _validate.fail(
            func,
            f"unstable time step: h = dt/substeps = {h:g} is too large for stiffness {k:g}, "
            f"damping {c:g} and mass {m:g} (need h*sqrt(k/m) <= 2 and h*c/m <= 2); "
            f"increase substeps",
        )
    n_frames, n_pts = tg.shape[:2]
    if initial is None:
        x = tg[0].copy()
    else:
        x = _validate.as_array(initial, func, "initial")
        if x.shape != (n_pts, 3):
            _validate.fail(func, f"initial must have shape ({n_pts}, 3), got {x.shape}")
        x = _validate.finite_array(x, func, "initial").copy()
    with np.errstate(over="ignore", invalid="ignore"):      # overflow: checked below
        out = _springs(tg, x, dt, sub, h, k / m, c / m, g)
    if not np.isfinite(out).all():
        _validate.fail(func, "the simulation overflowed (values too large)")
    return out


def _springs(tg, x, dt, sub, h, k_m, c_m, g):
    n_frames, n_pts = tg.shape[:2]
    v = (tg[1] - tg[0]) / dt if n_frames > 1 else np.zeros((n_pts, 3))
    out = np.empty(tg.shape, dtype=np.float64)
    out[0] = x
    for f in range(n_frames - 1):
        start, vel = tg[f], (tg[f + 1] - tg[f]) / dt
        for j in range(sub):
            target = start + (j / sub) * (tg[f + 1] - start)
            acc = -k_m * (x - target) - c_m * (v - vel) + g
            v = v + h * acc
            x = x + h * v
        out[f + 1] = x
    return out
