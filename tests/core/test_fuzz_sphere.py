# SPDX-License-Identifier: GPL-3.0-or-later
"""Seeded fuzzing of the sphere-mapping guarantee (techniques §6, "Mapping to a sphere"):
random members of the :mod:`.genus0_families` (combs with fan and ladder caps, star prisms,
spirals, legs with slivers, random simplicial spheres), randomly moved, scaled, turned
inward, given as float32, or broken into non-simplicial input. Every valid one must map with
zero fold-overs; every broken one must be refused with a message naming the problem.

Reproducible: the seed is printed; ``MORPH_SPHERE_FUZZ_SEED=<seed>`` replays a run and
``MORPH_SPHERE_FUZZ_CASES=<n>`` changes the number of cases (default 30).
"""

import math
import os
import random
import unittest

import numpy as np

from morph_addon.morphing import sphere_mapping as S

from . import genus0_families as G

SEED = int(os.environ.get("MORPH_SPHERE_FUZZ_SEED", str(random.SystemRandom().randrange(10 ** 9))))
CASES = int(os.environ.get("MORPH_SPHERE_FUZZ_CASES", "30"))


def _member(rng):
    """A random family member and its description."""
    kind = rng.choice(["comb", "star", "spiral", "leg", "random"])
    seed = int(rng.integers(10 ** 6))
    if kind == "comb":
        args = dict(teeth=int(rng.integers(3, 41)), height=float(10 ** rng.uniform(-2, 0)),
                    cap=str(rng.choice(["fan", "ladder"])), seed=seed,
                    length=float(rng.uniform(0.5, 4.0)))
        return f"comb({args})", G.comb(**args)
    if kind == "star":
        args = dict(points=int(rng.integers(3, 100)), height=float(10 ** rng.uniform(-2, 0)),
                    inner=float(rng.uniform(0.05, 0.8)), cap=str(rng.choice(["fan", "ladder"])),
                    seed=seed)
        return f"star_prism({args})", G.star_prism(**args)
    if kind == "spiral":
        turns = float(rng.uniform(1.0, 5.0))
        args = dict(turns=turns, samples=int(turns * rng.integers(15, 40)),
                    band=float(rng.uniform(0.1, 0.5)), height=float(10 ** rng.uniform(-2, 0)),
                    cap=str(rng.choice(["fan", "ladder"])), seed=seed)
        return f"spiral_prism({args})", G.spiral_prism(**args)
    if kind == "leg":
        args = dict(rings=int(rng.integers(3, 40)), seg=int(rng.integers(3, 8)),
                    length=float(rng.uniform(2.0, 40.0)), ratio=float(10 ** rng.uniform(3, 9)),
                    seed=seed)
        return f"leg({args})", G.leg(**args)
    n = int(rng.integers(6, 250))
    args = dict(n=n, flips=int(rng.integers(0, 6 * n)), seed=seed,
                spread=float(rng.choice([0.0, 0.2, 1.0])))
    return f"random_sphere({args})", G.random_sphere(**args)


def _keeps_areas(v, f):
    """Whether no triangle becomes (nearly) degenerate in these coordinates (float32 rounding
    flattens the worst slivers of a leg; ``sphere_map`` rightly refuses zero-area triangles)."""
    v = v.astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return bool(area.min() > 1e-11 * float(np.sum(np.ptp(v, axis=0) ** 2)))


def _rotation(rng):
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


class TestFuzzSphere(unittest.TestCase):
    def test_fuzz(self):
        print(f"\n[sphere fuzz] MORPH_SPHERE_FUZZ_SEED={SEED} MORPH_SPHERE_FUZZ_CASES={CASES}")
        rng = np.random.default_rng(SEED)
        for case in range(CASES):
            what, (v, f) = _member(rng)
            v = v @ _rotation(rng).T * float(10 ** rng.uniform(-2, 2)) + rng.uniform(-5, 5, 3)
            outward = f
            if rng.random() < 0.3:
                f = f[:, ::-1].copy()
            if rng.random() < 0.3 and _keeps_areas(v.astype(np.float32), f):
                v, f = v.astype(np.float32), f.astype(np.int32)
            method = "auto" if rng.random() < 0.2 else "gnomonic"
            broken = rng.random() < 0.15
            if broken:
                k = int(rng.integers(f.shape[0]))
                extra = f[k:k + 1] if rng.random() < 0.5 else f[k:k + 1, ::-1]
                f = np.concatenate((f, extra))
            label = (f"case {case} of seed {SEED}: {what} method={method} broken={broken} "
                     f"dtype={v.dtype}")
            with self.subTest(case=case):
                v0, f0 = v.copy(), f.copy()
                if broken:
                    with self.assertRaisesRegex(ValueError, r"^sphere_map: mesh is not a "
                                                            r"simplicial complex: ", msg=label):
                        S.sphere_map(v, f, method)
                    continue
                s = S.sphere_map(v, f, method)
                np.testing.assert_array_equal(v, v0)
                np.testing.assert_array_equal(f, f0)
                self.assertEqual(S.fold_overs(s, outward), 0, label)
                total = float(S.area_ratios(s, outward).sum()) * 4 * math.pi / f0.shape[0]
                self.assertAlmostEqual(total, 4 * math.pi, places=6, msg=label)


if __name__ == "__main__":
    unittest.main()
