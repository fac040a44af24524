# SPDX-License-Identifier: GPL-3.0-or-later
"""The demo leaves the checkout clean (issue 16): ``demo/make_demo.py`` at its smallest
size (``--quick``: every exhibit, small stills, a two-frame animation), run in a pristine
git repository holding the files of this checkout, leaves ``git status --porcelain``
empty there: its scene file and pictures go to ignored places (demo/morph_demo.blend,
demo/gallery/), the committed gallery (docs/gallery/) is written only with
``--update-gallery``.

It takes a minute or more, so it is not part of tests/blender: ``python dev.py test`` runs
it once, with Blender 5.3 (the demo's version), as its "demo" step:
``<venv python> tests/run.py --zip ZIP --suite demo``."""

import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import bpy  # noqa: F401  (this suite runs inside Blender)

from tests.blender.support import fresh_blender_command

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TIMEOUT = 900      # seconds: a hang is a failure


def git(cwd, *args):
    return subprocess.run(["git", "-c", "core.quotepath=off", *args], cwd=cwd, check=True,
                          capture_output=True, text=True).stdout


def checkout_copy(dest):
    """A git repository at ``dest`` with this checkout's files (tracked and new, not
    ignored) committed: what a fresh clone of this work would hold."""
    listed = git(REPO, "ls-files", "-z", "--cached", "--others", "--exclude-standard")
    for name in filter(None, listed.split("\0")):
        src = os.path.join(REPO, name)
        if not os.path.isfile(src):            # deleted in the work tree
            continue
        os.makedirs(os.path.dirname(os.path.join(dest, name)), exist_ok=True)
        shutil.copy2(src, os.path.join(dest, name))
    git(dest, "init", "-q")
    git(dest, "add", "-A")
    git(dest, "-c", "user.name=test", "-c", "user.email=test@example.invalid",
        "commit", "-q", "-m", "copy")


@unittest.skipUnless(shutil.which("git"), "git is not installed")
class TestDemoLeavesTheCheckoutClean(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="morph-demo-clean-")
        cls.repo = os.path.join(cls.tmp, "repo")
        checkout_copy(cls.repo)
        cls.before = git(cls.repo, "status", "--porcelain", "--untracked-files=all")
        zip_path = os.environ.get("MORPH_ZIP", "")
        script = os.path.join(cls.repo, "demo", "make_demo.py")
        code = (f"import os, sys, runpy\n"
                f"sys.argv = [{script!r}, '--quick']\n"
                f"try:\n"
                f"    runpy.run_path({script!r}, run_name='__main__')\n"
                f"except SystemExit as exc:\n"
                f"    sys.stdout.flush(); sys.stderr.flush()\n"
                f"    os._exit(exc.code if isinstance(exc.code, int) else 1)\n"
                f"sys.stdout.flush(); sys.stderr.flush(); os._exit(0)\n")
        user = os.path.join(cls.tmp, "user")           # a Blender user folder of its own
        env = dict(os.environ, BLENDER_USER_RESOURCES=user, MORPH_ZIP=zip_path)
        cls.proc = subprocess.run(fresh_blender_command(code), cwd=cls.repo, env=env,
                                  capture_output=True, text=True, timeout=TIMEOUT)
        cls.after = git(cls.repo, "status", "--porcelain", "--untracked-files=all")
        cls.gallery = os.path.join(cls.repo, "demo", "gallery")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_the_demo_ran(self):
        output = self.proc.stdout[-3000:] + self.proc.stderr[-3000:]
        self.assertTrue(os.environ.get("MORPH_ZIP"), "tests/run.py sets MORPH_ZIP")
        self.assertEqual(self.proc.returncode, 0, output)
        self.assertIn("Demo: done", self.proc.stdout, output)
        self.assertNotIn("Traceback (most recent call last)", self.proc.stderr, output)

    def test_git_status_is_empty_after_the_demo(self):
        self.assertEqual(self.before, "", "the copy starts clean")
        self.assertEqual(self.after, "", "the demo changed or added files git sees")

    def test_the_pictures_are_written_outside_the_tracked_tree(self):
        for name in ("contact_sheet.png", "animation.gif", "13_ffd_jiggle.png"):
            self.assertTrue(os.path.isfile(os.path.join(self.gallery, name)), name)
        self.assertTrue(os.path.isfile(os.path.join(self.repo, "demo", "morph_demo.blend")))

    def test_one_progress_line_per_exhibit_and_no_saved_lines(self):
        out = self.proc.stdout + self.proc.stderr
        self.assertNotIn("Saved: '", out)
        self.assertNotIn("Video append frame", out)
        built = out.count("Demo: built '")
        self.assertGreaterEqual(built, 18)
        self.assertEqual(out.count("Gallery: "), built, out[-3000:])


if __name__ == "__main__":
    unittest.main()
