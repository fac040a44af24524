# SPDX-License-Identifier: GPL-3.0-or-later
"""Global deformations ``p' = M(p) p`` (SPEC.md section 4): taper, twist, bend, matrix fields.

All functions take an ``(N, 3)`` coordinate array and return a NEW array of the same shape
(float32 in -> float32 out, float64 in -> float64 out, integer in -> float64 out); the input is
never modified. float32 input is computed in float32 (its trigonometry is many times faster,
as for Blender's own float32 modifiers), anything else in float64. Bad input raises ValueError.
"""


import numpy as np

from . import _validate

__all__ = ["taper", "twist", "bend", "matrix_field"]


def _other_axes(axis):
    """The two axes other than ``axis`` in cyclic (right-handed) order."""
    return (axis + 1) % 3, (axis + 2) % 3


def _dtype_limits(lim, dtype):
    """Clamp limits (possibly infinite or beyond float32) into the range of ``dtype``: the
    same clamp for every representable coordinate, and no overflowing cast in ``np.clip``."""
    big = float(np.finfo(dtype).max)
    return max(lim[0], -big), min(lim[1], big)


def taper(co, axis=2, start_scale=1.0, end_scale=0.0, limits=None):
    """Taper along ``axis`` (SPEC.md section 4, "Taper").

    With ``z = co[:, axis]`` and ``z_c`` = z clamped into ``[zmin, zmax]``::

        s(z) = start_scale + (end_scale - start_scale) * (z_c - zmin) / (zmax - zmin)

    computed as ``(start_scale * (zmax - z_c) + end_scale * (z_c - zmin)) / (zmax - zmin)``;
    the two coordinates other than ``axis`` are multiplied by ``s(z)`` (scaling towards the
    axis line through the origin), the ``axis`` coordinate is unchanged.

    ``zmin, zmax`` are the minimum and maximum of ``co[:, axis]``, or ``limits = (lo, hi)``
    when given (then points outside keep the scale of the nearer limit).

    With the defaults (``axis=2, start_scale=1, end_scale=0, limits=None``) this is exactly the
    source's ``s(z) = (max z - z) / (max z - min z)``, ``x' = s x``, ``y' = s y``, ``z' = z``:
    the bottom keeps its size and the top shrinks to the axis. (With these defaults the
    computed form reduces to ``(zmax - z) / (zmax - zmin)`` bit for bit.)

    Raises ValueError for a degenerate extent (``zmax - zmin <= 1e-12 * max(1, |zmax|)``),
    limits with ``hi <= lo``, non-finite parameters or a bad ``axis``. An empty ``(0, 3)``
    array gives an empty result.
    """
    func = "taper"
    arr = _validate.points(co, func)
    ax = _validate.axis_index(axis, func)
    s0 = _validate.finite_scalar(start_scale, func, "start_scale")
    s1 = _validate.finite_scalar(end_scale, func, "end_scale")
    lim = _validate.interval(limits, func)
    out = _validate.working(arr).copy()
    z = out[:, ax].copy()
    if lim is None:
        if z.size == 0:
            return out.astype(arr.dtype, copy=False)
        zmin, zmax = float(z.min()), float(z.max())
        zc = z
    else:
        zmin, zmax = lim
        zc = np.clip(z.astype(np.float64), zmin, zmax)     # float64: limits beyond float32
    extent = zmax - zmin
    if not extent > 1e-12 * max(1.0, abs(zmax)):
        if lim is not None:
            _validate.fail(func, f"degenerate limits ({zmin!r}, {zmax!r}) along axis {ax}")
        if extent == 0.0:
            _validate.fail(func, f"degenerate extent along axis {ax} (all coordinates equal)")
        _validate.fail(func, f"degenerate extent along axis {ax} (extent {extent:g} too small)")
    a, b = _other_axes(ax)
    with np.errstate(over="ignore", invalid="ignore"):
        s = (s0 * (zmax - zc) + s1 * (zc - zmin)) / extent
        out[:, a] *= s
        out[:, b] *= s
    return _validate.finite_result(out, func, arr.dtype)


def twist(co, k, axis=2, limits=None):
    """Twist about ``axis`` with twist factor ``k`` (SPEC.md section 4, "Twist").

    ``theta = k * z`` with ``z = co[:, axis]`` (clamped into ``limits = (lo, hi)`` when given;
    either end may be infinite for a one-sided bound). For ``axis=2``, exactly as the source::

        x' = x cos(theta) - y sin(theta)
        y' = x sin(theta) + y cos(theta)
        z' = z

    For ``axis=0`` the pair ``(y, z)`` is rotated, for ``axis=1`` the pair ``(z, x)`` (cyclic,
    right-handed: a positive ``k`` turns counter-clockwise seen from the +axis side).
    ``k = 0`` is the identity.
    """
    func = "twist"
    arr = _validate.points(co, func)
    k = _validate.finite_scalar(k, func, "k")
    ax = _validate.axis_index(axis, func)
    lim = _validate.interval(limits, func, allow_infinite=True)
    p = _validate.working(arr)
    z = p[:, ax]
    if lim is not None:
        z = np.clip(z, *_dtype_limits(lim, p.dtype))
    a, b = _other_axes(ax)
    out = np.empty_like(p)
    with np.errstate(over="ignore", invalid="ignore"):
        theta = k * z
        c, s = np.cos(theta), np.sin(theta)
        out[:, ax] = p[:, ax]
        out[:, a] = p[:, a] * c - p[:, b] * s
        out[:, b] = p[:, a] * s + p[:, b] * c
    return _validate.finite_result(out, func, arr.dtype)


def bend(co, k, center=0.0, limits=None, axis=2, direction=0):
    """Barr's (1984) global bend (SPEC.md section 4, "bend (Barr 1984)").

    Parameters:
        co: ``(N, 3)`` coordinates.
        k: bending rate (curvature, 1 / radius) of the bent part of the spine; ``k = 0`` is the
            identity, a positive ``k`` bends the spine toward ``+direction`` (the centre of
            curvature is at ``z = 1/k``), a negative one toward ``-direction``.
        center: spine coordinate ``y0`` of the bend centre (the point that does not move).
        limits: ``(ymin, ymax)`` bounding the bent region along the spine (default unbounded;
            either end may be infinite). Outside it the object continues straight, along the
            tangent of the bent spine at the limit (rigid motion).
        axis: the spine axis (``y`` below), 0, 1 or 2.
        direction: the axis toward which the spine bends (``z`` below), different from
            ``axis``. The remaining coordinate is unchanged.

    With ``y = co[:, axis]``, ``z = co[:, direction]``, ``y_hat = clip(y, ymin, ymax)`` and
    ``theta = k (y_hat - y0)``::

        Y = -sin(theta) (z - 1/k) + y0  + cos(theta) (y - y_hat)
        Z =  cos(theta) (z - 1/k) + 1/k + sin(theta) (y - y_hat)

    It is evaluated in the algebraically equal, singularity-free form (``d = y_hat - y0``)::

        Y = y - sin(theta) z + (sin(theta)/k - d) - (1 - cos(theta)) (y - y_hat)
        Z = z - (1 - cos(theta)) z + (1 - cos(theta))/k + sin(theta) (y - y_hat)
        sin(theta)/k       = d * sinc(theta / pi)
        (1 - cos(theta))/k = d * sin(theta/2) * sinc(theta / (2 pi))
        1 - cos(theta)     = 2 sin(theta/2)**2

    which is numerically stable for ``k -> 0`` and exactly the identity for ``k == 0``.
    """
    func = "bend"
    arr = _validate.points(co, func)
    k = _validate.finite_scalar(k, func, "k")
    y0 = _validate.finite_scalar(center, func, "center")
    lim = _validate.interval(limits, func, allow_infinite=True)
    ax = _validate.axis_index(axis, func)
    dr = _validate.axis_index(direction, func, "direction")
    if dr == ax:
        _validate.fail(func, f"direction must differ from axis (both are {ax})")
    p = _validate.working(arr)
    y = p[:, ax]
    z = p[:, dr]
    y_hat = y if lim is None else np.clip(y, *_dtype_limits(lim, p.dtype))
    with np.errstate(over="ignore", invalid="ignore"):
        out = _bend(p, y, z, y_hat, y0, k, ax, dr)
    return _validate.finite_result(out, func, arr.dtype)


def _bend(p, y, z, y_hat, y0, k, ax, dr):
    d = y_hat - y0
    theta = k * d
    sin_t = np.sin(theta)
    sin_half = np.sin(0.5 * theta)
    one_minus_cos = 2.0 * sin_half * sin_half
    # sin(theta)/k and (1 - cos(theta))/k, stable as k -> 0: their Taylor series in theta
    # (times d = theta / k) where |theta| is tiny, the plain quotients elsewhere.
    small = np.abs(theta) < 1e-4
    k_safe = k if k != 0.0 else 1.0
    theta2 = theta * theta
    sin_over_k = np.where(small, d * (1.0 - theta2 / 6.0), sin_t / k_safe)
    omc_over_k = np.where(small, d * theta * 0.5 * (1.0 - theta2 / 12.0), one_minus_cos / k_safe)
    rest = y - y_hat
    out = p.copy()
    out[:, ax] = y - sin_t * z + (sin_over_k - d) - one_minus_cos * rest
    out[:, dr] = z - one_minus_cos * z + omc_over_k + sin_t * rest
    return out


def matrix_field(co, fn):
    """Apply a point-dependent matrix, ``p' = M(p) p`` (SPEC.md section 4).

    ``fn(co)`` receives the validated coordinates as a read-only ``(N, 3)`` float array (the
    input's float dtype) and must return the matrices, shape ``(N, 3, 3)`` or a single
    ``(3, 3)`` that is used for every point. ``M`` must be real and finite.

    A ValueError raised by ``fn`` propagates unchanged; any other exception is wrapped into
    ``ValueError("matrix_field: fn raised <type>: <message>")``.
    """
    func = "matrix_field"
    arr = _validate.points(co, func)
    _validate.callable_(fn, func, "fn")
    view = arr.view()
    view.flags.writeable = False
    try:
        result = fn(view)
    except ValueError:
        raise
    except Exception as exc:  # noqa: BLE001 - every failure of user code becomes ValueError
        raise ValueError(f"{func}: fn raised {type(exc).__name__}: {exc}") from exc
    m = _validate.as_array(result, func, "fn(co)")
    n = arr.shape[0]
    if m.shape not in ((3, 3), (n, 3, 3)):
        _validate.fail(func, f"fn(co) must return shape (3, 3) or ({n}, 3, 3), got {m.shape}")
    if m.dtype.kind not in "iuf":
        _validate.fail(func, f"fn(co) must return real numbers, got dtype {m.dtype}")
    m = m.astype(np.float64, copy=False)
    if not np.isfinite(m).all():
        _validate.fail(func, "fn(co) returned non-finite matrix entries")
    p = _validate.as_f64(arr)
    with np.errstate(over="ignore", invalid="ignore"):
        if m.ndim == 2:
            out = p @ m.T
        else:
            out = np.einsum("nij,nj->ni", m, p)
    return _validate.finite_result(out, func, arr.dtype)
