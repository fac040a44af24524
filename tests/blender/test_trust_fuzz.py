# SPDX-License-Identifier: GPL-3.0-or-later
"""Trust (issue 12): Morph writes or removes only data it made. A seeded, stateful fuzzer
(``tests/blender/trust_fuzz.py``) mixes Morph operators, edits a user or a script makes, undo
and save/reopen, and checks after every step that no user shape key, vertex group or mesh
was changed by Morph and nothing non-finite was written.

The short run here takes ``MORPH_TRUST_STEPS`` steps (default trust_fuzz.SHORT_STEPS) with
seed ``MORPH_TRUST_SEED`` (printed; default trust_fuzz.DEFAULT_SEED); ``python dev.py load``
runs a long one. Each bug the fuzzer found has a minimal repro below: an expected failure
while it is listed in ``trust_fuzz.KNOWN_BUGS`` (its steps are left out of the random run),
an ordinary test once the entry is removed."""

import tempfile
import unittest

from tests.blender import trust_fuzz
from tests.blender.support import MorphTestCase


#: frequent step kinds every run of 200 steps or more takes (any seed, but for ~1 in 1000)
CORE_STEPS = {"undo", "frame", "op_add", "param", "param_nasty", "key_add", "key_remove",
              "key_value", "mesh_coords"}


class TestTrustFuzz(MorphTestCase):

    def test_seeded_random_session_changes_no_user_data(self):
        seed, steps = trust_fuzz.env_seed(), trust_fuzz.env_steps()
        print(f"\ntrust fuzzer seed {seed}, replay with {trust_fuzz.SEED_ENV}={seed}")
        session = trust_fuzz.Session(seed, trust_fuzz.KNOWN_BUGS,
                                     tmpdir=tempfile.mkdtemp(prefix="morph-trust-"))
        summary = session.run(steps)
        print(f"trust fuzzer: {summary['steps']} steps in {summary['seconds']:.1f} s, "
              f"{summary['refused']} refused by Morph (reports); open bugs steered clear of: "
              f"{', '.join(summary['known']) or 'none'} (step kinds left out: "
              f"{', '.join(summary['disabled']) or 'none'})")
        for note in summary["notes"][:10]:
            print("  note:", note)
        self.assertEqual(summary["steps"], steps)
        # The run exercised most kinds of step, and these always (a few hundred steps do).
        if steps >= 200:
            kinds = {k for k, _ in session.kinds()}
            missing = kinds - set(summary["counts"])
            self.assertLessEqual(len(missing), len(kinds) // 5,
                                 f"step kinds never taken: {sorted(missing)}")
            self.assertEqual(sorted(CORE_STEPS - set(summary["counts"])), [])

    def test_known_bugs_have_repros(self):
        self.assertEqual(sorted(set(trust_fuzz.KNOWN_BUGS) - set(trust_fuzz.REPROS)), [])
        self.assertEqual(sorted(set(trust_fuzz.REPROS) - set(trust_fuzz.KNOWN_BUGS)
                                - set(trust_fuzz.FIXED_BUGS)), [], "a repro without a doc")
        kinds = {k for k, _ in trust_fuzz.Session(0).kinds()}
        for name, (_what, steps) in trust_fuzz.KNOWN_BUGS.items():
            self.assertTrue(set(steps) <= kinds, name)


def _repro_test(name):
    def test(self):
        session = trust_fuzz.Session(0, tmpdir=tempfile.mkdtemp(prefix="morph-trust-"))
        session.replay(trust_fuzz.REPROS[name])
    test.__name__ = f"test_repro_{name}"
    test.__doc__ = (trust_fuzz.KNOWN_BUGS[name][0] if name in trust_fuzz.KNOWN_BUGS
                    else trust_fuzz.FIXED_BUGS.get(name, name))
    return unittest.expectedFailure(test) if name in trust_fuzz.KNOWN_BUGS else test


class TestTrustRepros(MorphTestCase):
    """The minimal step sequences of the bugs the fuzzer found."""


for _name in trust_fuzz.REPROS:
    setattr(TestTrustRepros, f"test_repro_{_name}", _repro_test(_name))
