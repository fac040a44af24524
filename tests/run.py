# SPDX-License-Identifier: GPL-3.0-or-later
"""Blender-side test entry point: install the built zip, then run tests/blender.

Two ways to run it:

  * with Blender as a Python module (what ``python dev.py test`` does)::

        <venv python> tests/run.py --zip dist/morph-0.1.0.zip [-k PATTERN] [-v]

  * inside a real Blender binary::

        blender --background --factory-startup --python-exit-code 1 \\
                --python tests/run.py [-- --zip ZIP] [-k PATTERN]

Without ``--zip`` the zip is built with the running Blender's own extension tool.
The zip is installed with ``bpy.ops.extensions.package_install_files`` into the
"user_default" repository of the Blender user folder given by
``BLENDER_USER_RESOURCES``. When that variable is not set, a throw-away folder is
used instead (the real user's Blender folder is never written to): with the module
the variable is set before bpy starts; inside a Blender binary, which has already
started, the same command is run again in a child process with it set.

Prints ``BLENDER-TESTS: <P> passed, <F> failed, <S> skipped`` (``DEMO-TESTS`` with
``--suite demo``) and exits non-zero on any failure or error.
"""

import os
import re
import sys

# A Blender binary imports bpy before it runs a --python script; plain Python hasn't.
IN_BLENDER_BINARY = "bpy" in sys.modules

import argparse  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
def _manifest_id(repo=os.path.dirname(os.path.dirname(os.path.abspath(__file__)))):
    """The extension's id, spelled once: in blender_manifest.toml."""
    with open(os.path.join(repo, "blender_manifest.toml"), encoding="utf-8") as fh:
        return re.search(r'^id\s*=\s*"([^"]+)"', fh.read(), re.MULTILINE).group(1)


# The add-on's module: extensions of the "user_default" repository are bl_ext.user_default.<id>.
ADDON = "bl_ext.user_default." + _manifest_id()
USER_DIR_VARS = (
    # Blender reads these before BLENDER_USER_RESOURCES: drop them when isolating.
    "BLENDER_USER_CONFIG", "BLENDER_USER_SCRIPTS", "BLENDER_USER_EXTENSIONS",
    "BLENDER_USER_DATAFILES",
)


def finish(code):
    """Exit with ``code``, for certain, skipping Blender's teardown: a Blender binary
    handles SystemExit itself, and bpy 4.2 as a module can crash in its exit-time
    destructors once an add-on has registered PropertyGroups (a segfault, rc 139,
    after all tests passed). Everything worth keeping is flushed first."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def parse_args():
    if IN_BLENDER_BINARY:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    else:
        argv = sys.argv[1:]
    parser = argparse.ArgumentParser(prog="tests/run.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--zip", help="the extension zip to install (default: build one)")
    parser.add_argument("-k", dest="patterns", action="append", metavar="PATTERN",
                        help="only tests matching PATTERN (unittest -k semantics; repeatable)")
    parser.add_argument("-v", "--verbose", action="store_true", help="(tests are always listed)")
    parser.add_argument("--suite", choices=("blender", "demo"), default="blender",
                        help="tests/blender (default), or tests/demo: the demo leaves the "
                             "checkout clean (minutes; dev.py test runs it once, with 5.3)")
    return parser.parse_args(argv)


def relaunch_isolated():
    """Run this same Blender command again with a throw-away user folder."""
    import bpy

    user_dir = tempfile.mkdtemp(prefix="morph-blender-user-")
    env = dict(os.environ, BLENDER_USER_RESOURCES=user_dir)
    for name in USER_DIR_VARS:
        env.pop(name, None)
    cmd = [bpy.app.binary_path] + sys.argv[1:]
    print(f"[run.py] BLENDER_USER_RESOURCES is not set: running again with {user_dir}", flush=True)
    try:
        return subprocess.run(cmd, env=env).returncode
    finally:
        shutil.rmtree(user_dir, ignore_errors=True)


def build_zip(out_dir):
    """Build the zip with the running Blender's extension tool (see dev.build_zip)."""
    import bpy
    import dev

    return str(dev.build_zip(sys.executable, bpy.utils.system_resource("SCRIPTS"),
                             out_dir=dev.Path(out_dir)))


def install(zip_path):
    import addon_utils
    import bpy

    user_dir = os.path.realpath(os.environ["BLENDER_USER_RESOURCES"])
    extensions = os.path.realpath(bpy.utils.user_resource("EXTENSIONS"))
    if os.path.commonpath([user_dir, extensions]) != user_dir:
        raise SystemExit(f"refusing to install: the extensions folder {extensions} is "
                         f"not inside BLENDER_USER_RESOURCES={user_dir}")
    print(f"[run.py] Blender {bpy.app.version_string}; installing {zip_path}", flush=True)
    result = bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True)
    if result != {"FINISHED"}:
        raise SystemExit(f"installing {zip_path} returned {result}")
    enabled = ADDON in bpy.context.preferences.addons
    loaded = addon_utils.check(ADDON)[1]
    if not (enabled and loaded):
        raise SystemExit(f"FAILED: {ADDON} is not enabled after installing {zip_path} "
                         f"(in preferences: {enabled}, loaded: {loaded}); see the errors above")
    print(f"[run.py] {ADDON} installed and enabled", flush=True)


def main():
    args = parse_args()
    if REPO not in sys.path:
        sys.path.insert(0, REPO)  # for `import morph_addon`, `from tests.blender import ...`
    temp_dirs = []
    if not os.environ.get("BLENDER_USER_RESOURCES"):
        if IN_BLENDER_BINARY:
            return relaunch_isolated()
        # bpy is not started yet: it will read this when it starts.
        temp_dirs.append(tempfile.mkdtemp(prefix="morph-blender-user-"))
        os.environ["BLENDER_USER_RESOURCES"] = temp_dirs[-1]
        for name in USER_DIR_VARS:
            os.environ.pop(name, None)
    try:
        import bpy  # noqa: F401  (starts Blender when it is the module)
        import dev

        zip_path = args.zip
        if zip_path:
            zip_path = os.path.abspath(zip_path)
            if not os.path.isfile(zip_path):
                raise SystemExit(f"no such zip: {zip_path}")
        else:
            temp_dirs.append(tempfile.mkdtemp(prefix="morph-build-"))
            zip_path = build_zip(temp_dirs[-1])
        install(zip_path)
        os.environ["MORPH_ZIP"] = zip_path      # for tests that start the demo (as dev.py demo)
        return dev.run_unittest(os.path.join(REPO, "tests", args.suite), args.suite.upper(),
                                args.patterns, verbosity=2, pattern="test_*.py")
    finally:
        for path in temp_dirs:
            shutil.rmtree(path, ignore_errors=True)


if __name__ == "__main__":
    try:
        code = main()
    except SystemExit as ex:
        if isinstance(ex.code, str):
            print(ex.code, file=sys.stderr)
            code = 1
        else:
            code = ex.code or 0
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 1
    finish(code)
