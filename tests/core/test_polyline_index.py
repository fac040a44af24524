# SPDX-License-Identifier: GPL-3.0-or-later
"""polyline.bind's indexed search against the exhaustive rule it replaces (techniques §3).

``_reference_bind`` is a frozen copy of the exhaustive binding bind used before the index
(every point tested against every segment). The indexed search must give the same segment,
``d`` and ``r`` bit for bit: it evaluates the winner with the same floating-point operations
and only leaves out segments it has proved cannot win.
"""

import math
import unittest
from unittest import mock

import numpy as np

from morph_addon import polyline as pl


# ------------------------------------------------------------ the frozen exhaustive rule

def _reference_block(p, fr):
    ax, ay = fr.A[:, 0], fr.A[:, 1]
    tx, ty = fr.t[:, 0], fr.t[:, 1]
    cA, cB, L = fr.cA, fr.cB, fr.L
    rx = p[:, :1] - ax
    ry = p[:, 1:] - ay
    s = rx * tx + ry * ty
    d = ry * tx - rx * ty
    gA = s - cA * d
    gB = (L + cB * d) - s
    wA = 1.0 / np.sqrt(1.0 + cA * cA)
    wB = 1.0 / np.sqrt(1.0 + cB * cB)
    dA = gA * wA
    dB = gB * wB
    k_ab = -(1.0 + cA * cB) * wA * wB
    out_a = gA < 0.0
    out_b = gB < 0.0
    parallel = cA == cB
    den = np.where(parallel, 1.0, cA - cB)
    d_apex = np.where(parallel, 0.0, L / den)
    s_apex = cA * d_apex
    apex = np.hypot(s - s_apex, d - d_apex)
    apex = np.where(parallel, np.maximum(-dA, -dB), apex)
    dist = np.where(out_a & ~out_b, np.where(dB - dA * k_ab >= 0.0, -dA, apex), 0.0)
    dist = np.where(out_b & ~out_a, np.where(dA - dB * k_ab >= 0.0, -dB, apex), dist)
    dist = np.where(out_a & out_b, apex, dist)
    best = dist.min(axis=1, keepdims=True)
    tied = dist <= best + 1e-9 * (fr.extent + best)
    seg = np.argmin(np.where(tied, np.abs(d), np.inf), axis=1)
    pick = seg[:, None]

    def take(a):
        return np.take_along_axis(a, pick, axis=1)[:, 0]

    d_k, ga, gb = take(d), take(gA), take(gB)
    length = L[seg]
    inside = (ga >= 0.0) & (gb >= 0.0)
    total = ga + gb
    with np.errstate(divide="ignore", invalid="ignore"):
        r_in = np.where(total > 0.0, ga / total, 0.0)
    use_a = ga < 0.0
    r = np.where(inside, r_in, np.where(use_a, ga / length, 1.0 - gb / length))
    return seg, d_k, r


def _reference_bind(points, polyline):
    """(segment, d, r) by testing every segment for every point (the rule before the index)."""
    p = np.asarray(points, dtype=np.float64)
    fr = pl._Frames(np.asarray(polyline, dtype=np.float64), "reference")
    rows = max(1, (1 << 14) // fr.L.shape[0])
    out = [np.empty(p.shape[0], np.int64), np.empty(p.shape[0]), np.empty(p.shape[0])]
    with np.errstate(over="ignore", invalid="ignore"):
        for a in range(0, p.shape[0], rows):
            for arr, part in zip(out, _reference_block(p[a:a + rows], fr)):
                arr[a:a + rows] = part
    return tuple(out)


def _indexed(points, polyline):
    """The indexed search itself (bind searches tiny problems exhaustively)."""
    p = np.asarray(points, dtype=np.float64)
    q = np.asarray(polyline, dtype=np.float64)
    fr = pl._Frames(q, "test")
    scale = max(float(np.abs(q).max()), float(np.abs(p).max()) if p.size else 0.0)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return pl._bind_indexed(p, fr, scale)


# ----------------------------------------------------------------------------- geometry

def _wiggly(n, seed, turn=1.0):
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.uniform(-turn, turn, n - 1))
    steps = rng.uniform(0.5, 2.0, n - 1)[:, None] * np.stack((np.cos(heading),
                                                                 np.sin(heading)), 1)
    return np.concatenate(([[0.0, 0.0]], np.cumsum(steps, axis=0)))


def _spiral(n, turns=6.0):
    th = np.linspace(0.0, 2.0 * math.pi * turns, n)
    return np.stack((th * np.cos(th), th * np.sin(th)), 1)


def _zigzag(n, angle_deg):
    """Alternating turns of +-angle: segments of length 1."""
    half = math.radians(angle_deg) / 2.0
    heading = np.where(np.arange(n - 1) % 2 == 0, half, -half)
    steps = np.stack((np.cos(heading), np.sin(heading)), 1)
    return np.concatenate(([[0.0, 0.0]], np.cumsum(steps, axis=0)))


def _box_points(poly, n, rng, margin=3.0):
    lo, hi = poly.min(axis=0) - margin, poly.max(axis=0) + margin
    return rng.uniform(lo, hi, size=(n, 2))


def _boundary_points(poly, rng, reach=4.0):
    """Points exactly on boundary lines (bisectors, end perpendiculars), on the vertices,
    on the segments and at the segments' midpoints."""
    q = np.asarray(poly, dtype=np.float64)
    t = np.diff(q, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    n = np.stack((-t[:, 1], t[:, 0]), 1)
    dirs = np.concatenate((n[:1], n[:-1] + n[1:], n[-1:]))        # boundary line directions
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    ts = rng.uniform(-reach, reach, (q.shape[0], 6))
    ts[:, 0] = 0.0
    on_lines = (q[:, None, :] + ts[:, :, None] * dirs[:, None, :]).reshape(-1, 2)
    mids = 0.5 * (q[1:] + q[:-1])
    along = q[:-1] + rng.uniform(0, 1, (q.shape[0] - 1, 1)) * (q[1:] - q[:-1])
    return np.concatenate((on_lines, q, mids, along))


class _Same:
    def assertSame(self, points, poly, msg=""):
        ref = _reference_bind(points, poly)
        got = _indexed(points, poly)
        for name, a, b in zip(("segment", "d", "r"), ref, got):
            bad = np.flatnonzero(~((a == b) | (np.isnan(a) & np.isnan(b))))
            if bad.size:
                i = bad[0]
                self.fail(f"{msg}: {bad.size} points differ in {name}; first {i} at "
                          f"{np.asarray(points)[i]}: reference {ref[0][i]}, {ref[1][i]!r}, "
                          f"{ref[2][i]!r}; indexed {got[0][i]}, {got[1][i]!r}, {got[2][i]!r}")
        return got


class TestSameAsExhaustive(_Same, unittest.TestCase):
    def test_random_wiggly_polylines(self):
        rng = np.random.default_rng(1)
        for seed in range(4):
            poly = _wiggly(int(rng.integers(20, 200)), seed)
            self.assertSame(_box_points(poly, 6000, rng), poly, f"wiggly {seed}")

    def test_sharp_turns(self):
        rng = np.random.default_rng(2)
        for seed in range(4):
            poly = _wiggly(60, seed + 10, turn=3.0)       # turns up to ~170 degrees
            self.assertSame(_box_points(poly, 6000, rng), poly, f"sharp {seed}")

    def test_collinear_segments(self):
        rng = np.random.default_rng(3)
        poly = np.stack((np.arange(0.0, 41.0), np.zeros(41)), 1)
        grid = np.stack(np.meshgrid(np.arange(-3.0, 44.0, 0.5),
                                    np.arange(-5.0, 5.5, 0.5)), -1).reshape(-1, 2)
        pts = np.concatenate((grid, _boundary_points(poly, rng), _box_points(poly, 3000, rng)))
        self.assertSame(pts, poly, "collinear")
        # Uneven spacing along one line, and a line at an angle.
        xs = np.cumsum(rng.uniform(0.1, 2.0, 60))
        uneven = np.stack((xs, 0.5 * xs), 1)
        self.assertSame(np.concatenate((_boundary_points(uneven, rng),
                                        _box_points(uneven, 3000, rng))), uneven, "collinear 2")

    def test_zigzags(self):
        rng = np.random.default_rng(4)
        for angle in (90.0, 150.0, 179.0):
            poly = _zigzag(80, angle)
            pts = np.concatenate((_boundary_points(poly, rng), _box_points(poly, 4000, rng)))
            grid = np.stack(np.meshgrid(np.linspace(-3, poly[:, 0].max() + 3, 120),
                                        np.linspace(-4, 4, 41)), -1).reshape(-1, 2)
            self.assertSame(np.concatenate((pts, grid)), poly, f"zigzag {angle}")

    def test_spirals(self):
        rng = np.random.default_rng(5)
        for n, turns in ((400, 6.0), (1500, 12.0)):
            poly = _spiral(n, turns)
            pts = np.concatenate((_boundary_points(poly, rng, reach=10.0),
                                  _box_points(poly, 8000, rng, margin=20.0)))
            self.assertSame(pts, poly, f"spiral {n}")

    def test_polyline_round_a_centre(self):
        # All bisectors of a regular polygon meet at its centre: a many-way tie there.
        th = np.linspace(0.0, 2 * math.pi * 0.95, 200)
        poly = np.stack((np.cos(th), np.sin(th)), 1) * 5.0
        rng = np.random.default_rng(6)
        pts = np.concatenate((np.zeros((50, 2)), rng.normal(0, 1e-6, (200, 2)),
                              rng.normal(0, 0.5, (2000, 2)), _box_points(poly, 3000, rng)))
        self.assertSame(pts, poly, "circle")

    def test_u_hook_and_self_intersecting(self):
        rng = np.random.default_rng(7)
        you = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
        hook = np.array([[-5.0, 0.0], [0.0, 0.0], [1.0, 0.0],
                         [1.0 + math.cos(math.radians(150)), math.sin(math.radians(150))]])
        star = np.array([[math.cos(a), math.sin(a)] for a in np.arange(11) * 4 * math.pi / 5])
        for name, poly in (("U", you), ("hook", hook), ("star", star * 10)):
            poly = np.repeat(poly, 1, axis=0)
            # Subdivide so the index has work to do (each segment in 7 collinear parts).
            fine = np.concatenate([np.linspace(a, b, 8)[:-1] for a, b in zip(poly[:-1],
                                                                           poly[1:])]
                                  + [poly[-1:]])
            for q in (poly, fine):
                pts = np.concatenate((_boundary_points(q, rng), _box_points(q, 5000, rng)))
                self.assertSame(pts, q, name)

    def test_far_points_and_far_polyline(self):
        rng = np.random.default_rng(8)
        poly = _wiggly(100, 3)
        far = rng.normal(0, 1, (2000, 2))
        far /= np.linalg.norm(far, axis=1)[:, None]
        for dist in (1e2, 1e4, 1e7, 1e12):
            self.assertSame(np.concatenate((far * dist, _box_points(poly, 500, rng))), poly,
                            f"far {dist:g}")
        for offset in (1e4, 1e7):
            moved = poly + offset
            self.assertSame(_box_points(moved, 4000, rng), moved, f"offset {offset:g}")
        tiny = poly * 1e-9
        self.assertSame(_box_points(tiny, 4000, rng, margin=3e-9), tiny, "tiny")

    def test_duplicate_and_clustered_points(self):
        rng = np.random.default_rng(9)
        poly = _wiggly(150, 4)
        pts = np.concatenate((np.repeat(poly[40:41], 3000, axis=0),
                              np.repeat([[3.0, -2.0]], 500, axis=0),
                              poly[10] + rng.normal(0, 1e-12, (500, 2)),
                              _box_points(poly, 2000, rng)))
        self.assertSame(pts, poly, "clustered")

    def test_float32_points_and_polyline(self):
        rng = np.random.default_rng(10)
        poly = _wiggly(120, 5).astype(np.float32)
        pts = _box_points(poly, 20000, rng).astype(np.float32)
        b = pl.bind(pts, poly)
        ref = _reference_bind(pts.astype(np.float64), poly.astype(np.float64))
        np.testing.assert_array_equal(b.segment, ref[0])
        np.testing.assert_array_equal(b.d, ref[1])
        np.testing.assert_array_equal(b.r, ref[2])

    def test_bind_uses_the_index_and_many_chunks(self):
        # bind itself, several chunks.
        rng = np.random.default_rng(11)
        poly = _spiral(300, 5.0)
        pts = np.concatenate((_box_points(poly, 12000, rng, margin=10.0),
                              _boundary_points(poly, rng)))
        ref = _reference_bind(pts, poly)
        with mock.patch.object(pl, "_CHUNK", 1000):
            b = pl.bind(pts, poly)
        np.testing.assert_array_equal(b.segment, ref[0])
        np.testing.assert_array_equal(b.d, ref[1])
        np.testing.assert_array_equal(b.r, ref[2])

    def test_uncertified_points_are_searched_exhaustively(self):
        # A band bound that is too small drops the true winners; the leaf check must catch
        # every such point and search it exhaustively.
        rng = np.random.default_rng(12)
        poly = _wiggly(80, 6)
        pts = _box_points(poly, 5000, rng)
        real = pl._band_bound

        def too_small(*args):
            return real(*args) * 0.5

        with mock.patch.object(pl, "_band_bound", too_small), \
                mock.patch.object(pl, "_bind_block", wraps=pl._bind_block) as exhaustive:
            self.assertSame(pts, poly, "halved band bound")
        self.assertTrue(exhaustive.called)

    def test_index_prunes(self):
        # Not a timing test: the index must test far fewer pairs than points x segments.
        rng = np.random.default_rng(13)
        poly = _spiral(2000, 8.0)
        pts = _box_points(poly, 20000, rng, margin=5.0)
        counted = []
        real = pl._evaluate

        def counting(xs, ys, pts_, cstart, ccount, *rest):
            counted.append(int(ccount.sum()))
            return real(xs, ys, pts_, cstart, ccount, *rest)

        with mock.patch.object(pl, "_evaluate", counting):
            self.assertSame(pts, poly, "spiral count")
        self.assertLess(sum(counted), 0.01 * pts.shape[0] * (poly.shape[0] - 1))


class TestProgressAndCost(unittest.TestCase):
    def test_progress_reports_fractions(self):
        rng = np.random.default_rng(14)
        poly = _wiggly(50, 7)
        pts = _box_points(poly, 5000, rng)
        seen = []
        with mock.patch.object(pl, "_CHUNK", 1024):
            b = pl.bind(pts, poly, progress=seen.append)
        self.assertEqual(len(seen), 5)
        self.assertEqual(seen, sorted(seen))
        self.assertEqual(seen[-1], 1.0)
        self.assertTrue(all(0.0 < f <= 1.0 for f in seen))
        np.testing.assert_array_equal(b.segment, _reference_bind(pts, poly)[0])
        # The exhaustive path (a tiny problem) reports too.
        seen = []
        pl.bind(pts[:10], poly[:4], progress=seen.append)
        self.assertEqual(seen[-1], 1.0)

    def test_progress_exception_cancels(self):
        rng = np.random.default_rng(15)
        poly = _wiggly(50, 8)
        pts = _box_points(poly, 5000, rng)

        class Cancelled(Exception):
            pass

        calls = []

        def cancel(fraction):
            calls.append(fraction)
            raise Cancelled

        with mock.patch.object(pl, "_CHUNK", 1024):
            with self.assertRaises(Cancelled):
                pl.bind(pts, poly, progress=cancel)
        self.assertEqual(len(calls), 1)
        with self.assertRaises(Cancelled):
            pl.bind(pts[:10], poly[:4], progress=cancel)

    def test_progress_must_be_callable(self):
        with self.assertRaisesRegex(ValueError, "progress must be callable"):
            pl.bind([[0.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]], progress=3)

    def test_bind_cost(self):
        work, peak = pl.bind_cost(1_000_000, 10_000)
        self.assertIsInstance(work, int)
        self.assertIsInstance(peak, int)
        self.assertLess(work, 1_000_000 * 9_999 // 50)
        self.assertLess(peak, 500 * 2 ** 20)
        small = pl.bind_cost(1000, 10_000)
        self.assertLess(small[0], work)
        self.assertLessEqual(small[1], peak)
        self.assertEqual(pl.bind_cost(10, 3)[0], 20)      # exhaustive: points x segments
        for bad in ((-1, 10), (10, 1), (1.5, 10), ("a", 10)):
            with self.assertRaises(ValueError):
                pl.bind_cost(*bad)


def _reference_deform(binding, polyline):
    fr = pl._Frames(np.asarray(polyline, dtype=np.float64), "reference")
    k, d, r = binding.segment, binding.d, binding.r
    length = fr.L[k]
    s_a = fr.cA[k] * d
    s_b = length + fr.cB[k] * d
    s = np.where(r < 0.0, s_a + r * length,
                 np.where(r > 1.0, s_b + (r - 1.0) * length, (1.0 - r) * s_a + r * s_b))
    t = fr.t[k]
    normal = np.stack((-t[:, 1], t[:, 0]), axis=1)
    return fr.A[k] + d[:, None] * normal + s[:, None] * t


class TestDeformUnchanged(unittest.TestCase):
    def test_same_as_before(self):
        rng = np.random.default_rng(16)
        x = np.arange(0.0, 60.0)
        poly = np.stack((x, np.sin(0.3 * x)), 1)   # points beyond both end perpendiculars
        pts = _box_points(poly, 150_000, rng)      # several deform blocks
        b = pl.bind(pts, poly)
        self.assertTrue((b.r < 0).any() and (b.r > 1).any())   # extrapolated points too
        moved = poly + rng.normal(0, 0.2, poly.shape)
        np.testing.assert_array_equal(pl.deform(b, moved), _reference_deform(b, moved))
        np.testing.assert_allclose(pl.deform(b, poly), pts, atol=1e-9)


if __name__ == "__main__":
    unittest.main()
