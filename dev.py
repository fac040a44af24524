#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Developer tasks for Morph: build the extension zip, run the tests, make the demo.

    python dev.py build [--blender 5.3]
    python dev.py test  [--blender 5.3 --blender 4.2 ...] [-k PATTERN] [-v] [--no-package]
    python dev.py demo  [-- ARGS FOR demo/make_demo.py, e.g. --update-gallery]
    python dev.py load  [-- ARGS FOR bench/load.py]

Blender itself comes from PyPI as a Python module (the ``bpy`` wheel). Every Blender
version of ``MATRIX`` gets its own virtual environment, ``.venv/bpy-<bpy version>/``,
made with the Python that wheel needs and reused while it holds that bpy. The zip is
validated and built by Blender's own extension tool from that wheel, with tags
checked against Blender's list, and lands in ``dist/``.

``test`` runs, for each version:
  * the core tests (``tests/core``, numpy only) in the venv's plain Python with bpy
    made unimportable -- by hand: ``<venv python> -m unittest discover -s tests/core -t .``
  * the Blender tests: ``<venv python> tests/run.py --zip dist/morph-<version>.zip``,
    which installs the zip into a throw-away Blender user folder
    (``BLENDER_USER_RESOURCES``) and runs ``tests/blender/test_*.py``.
with Blender 5.3 the demo check (``tests/demo``: ``demo/make_demo.py --quick`` in a pristine
copy of the checkout leaves ``git status`` empty; ``--no-demo`` skips it, with ``-k`` it runs
only when a pattern names it, e.g. ``-k demo``), and once, without Blender, the packaged core: ``pip install .`` (pyproject.toml, numpy from
PyPI) into ``.venv/core-package/`` made with a plain Python 3.9+ (kept while pyproject.toml is
unchanged, the package reinstalled every run), then ``tests/core`` run from a folder outside
the checkout so that the installed package is what they import (``--no-package`` skips it).
It ends with a line ``TOTAL: <P> passed, <F> failed[, <S> skipped]``.

Only the standard library is used; any Python 3.9+ runs this file, on Windows,
macOS or Linux. To add a command (``bench``, say): write ``def cmd_bench(args)``
returning an exit code, decorate it with ``@command("help text", add_arguments)``,
and reuse ``ensure_venv``, ``build_zip``, ``run_streamed`` and ``blender_env``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parent
VENV_ROOT = REPO / ".venv"
DIST = REPO / "dist"
def _manifest_id(repo=os.path.dirname(os.path.abspath(__file__))):
    """The extension's id, spelled once: in blender_manifest.toml."""
    with open(os.path.join(repo, "blender_manifest.toml"), encoding="utf-8") as fh:
        return re.search(r'^id\s*=\s*"([^"]+)"', fh.read(), re.MULTILINE).group(1)


# The add-on's module: extensions of the "user_default" repository are bl_ext.user_default.<id>.
# (None where this file runs without the checkout: the packaged-core step copies it alone.)
try:
    ADDON_MODULE = "bl_ext.user_default." + _manifest_id()
except OSError:
    ADDON_MODULE = None
IS_WINDOWS = os.name == "nt"


@dataclass(frozen=True)
class Target:
    """One Blender version to build and test against."""

    blender: str  # "5.3": also the name of the wheel's data folder, bpy/<blender>/
    bpy: str  # pinned PyPI version of the bpy wheel
    python: str  # "X.Y" the wheel is built for

    @property
    def venv_dir(self) -> Path:
        return VENV_ROOT / f"bpy-{self.bpy}"

    @property
    def label(self) -> str:
        return f"Blender {self.blender} (bpy {self.bpy}, Python {self.python})"


MATRIX: dict[str, Target] = {
    "5.3": Target(blender="5.3", bpy="5.3.0", python="3.13"),
    "4.5": Target(blender="4.5", bpy="4.5.15", python="3.11"),
    "4.2": Target(blender="4.2", bpy="4.2.23", python="3.11"),
}
DEFAULT_BLENDER = "5.3"

# What the zip may contain at its top level (see [build] in blender_manifest.toml).
ZIP_ALLOWED_TOP_LEVEL = {
    "__init__.py", "blender_manifest.toml", "LICENSE", "README.md",
    "morph_addon", "operators", "panels",
}
ZIP_REQUIRED = {"__init__.py", "blender_manifest.toml", "LICENSE"}
ZIP_FORBIDDEN_PARTS = {
    "tests", "dev.py", "dist", "demo", "docs", "bench", "build", "__pycache__",
}

# Blender reads these before BLENDER_USER_RESOURCES; they could point at the real
# user folders, so the isolated environment drops them.
BLENDER_PATH_OVERRIDES = (
    "BLENDER_USER_CONFIG", "BLENDER_USER_SCRIPTS", "BLENDER_USER_EXTENSIONS",
    "BLENDER_USER_DATAFILES", "BLENDER_SYSTEM_SCRIPTS", "BLENDER_SYSTEM_EXTENSIONS",
    "BLENDER_SYSTEM_DATAFILES", "BLENDER_SYSTEM_PYTHON",
)

STEP_TIMEOUT = 30 * 60  # seconds; a hung Blender must not eat CI's whole budget
SUMMARY_RE = re.compile(
    r"^(?P<label>[A-Z]+)-TESTS: (?P<passed>\d+) passed, (?P<failed>\d+) failed"
    r"(?:, (?P<skipped>\d+) skipped)?\s*$"
)


class DevError(Exception):
    """A step could not be carried out; the message says why."""


class MissingInterpreter(DevError):
    """No Python of the version a bpy wheel needs was found."""


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


# ----------------------------------------------------------------------------
# Output and subprocesses


def say(msg: str = "") -> None:
    print(msg, flush=True)


def banner(msg: str) -> None:
    say("")
    say("=" * 78)
    say(msg)
    say("=" * 78)


def warn_loudly(msg: str) -> None:
    say("")
    say("!" * 78)
    for line in msg.splitlines():
        say("!!! " + line)
    say("!" * 78)


def format_cmd(cmd: list[str]) -> str:
    return subprocess.list2cmdline(cmd) if IS_WINDOWS else " ".join(_quote(c) for c in cmd)


def _quote(arg: str) -> str:
    if arg and re.fullmatch(r"[\w@%+=:,./-]+", arg):
        return arg
    return "'" + arg.replace("'", "'\"'\"'") + "'"


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"  # children's output reaches us line by line
    env["PYTHONIOENCODING"] = "utf-8"
    env.pop("PYTHONHOME", None)
    # A venv active in the calling shell must not leak into the children.
    env.pop("VIRTUAL_ENV", None)
    env.pop("__PYVENV_LAUNCHER__", None)
    if extra:
        env.update(extra)
    return env


def run_streamed(
    cmd: list[str],
    *,
    env: dict[str, str] | None = None,
    cwd: Path = REPO,
    timeout: float | None = STEP_TIMEOUT,
    echo: bool = True,
) -> tuple[int, list[str]]:
    """Run cmd, echoing its output live, and also return it (stdout and stderr merged)."""
    cmd = [str(c) for c in cmd]
    if echo:
        say(f"$ {format_cmd(cmd)}")
    try:
        proc = subprocess.Popen(
            cmd, cwd=str(cwd), env=env if env is not None else child_env(),
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, encoding="utf-8", errors="replace", bufsize=1,
        )
    except OSError as ex:
        raise DevError(f"cannot run {cmd[0]}: {ex}") from ex
    timed_out = []

    def kill() -> None:
        timed_out.append(True)
        proc.kill()

    timer = threading.Timer(timeout, kill) if timeout else None
    if timer:
        timer.daemon = True
        timer.start()
    lines: list[str] = []
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            sys.stdout.write(line)
            sys.stdout.flush()
            lines.append(line.rstrip("\r\n"))
        rc = proc.wait()
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    finally:
        if timer:
            timer.cancel()
    if timed_out:
        say(f"[dev] killed after {timeout:.0f} s: {format_cmd(cmd)}")
        return (rc if rc else 1), lines
    return rc, lines


def probe(cmd: list[str], code: str, timeout: float = 120) -> str | None:
    """stdout of ``cmd -c code`` if it ran cleanly, else None."""
    try:
        out = subprocess.run(
            [str(c) for c in cmd] + ["-c", code], capture_output=True, text=True,
            timeout=timeout, stdin=subprocess.DEVNULL, env=child_env(),
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


# ----------------------------------------------------------------------------
# Finding a Python X.Y

_PROBE_CODE = (
    "import sys, sysconfig; "
    "print('%d.%d' % sys.version_info[:2]); "
    "print(int(bool(sysconfig.get_config_var('Py_GIL_DISABLED')))); "
    "print(sys.executable)"
)


def _python_if_matches(cmd: list[str], want: str) -> str | None:
    """The interpreter path if ``cmd`` really runs a (GIL) Python ``want``; pyenv or
    Windows store shims may exist on PATH and still fail, so each one is run."""
    out = probe(cmd, _PROBE_CODE)
    if not out:
        return None
    lines = out.strip().splitlines()
    if len(lines) < 3 or lines[0] != want or lines[1] != "0":
        return None
    exe = lines[2].strip()
    return exe if exe and os.path.exists(exe) else None


def _version_key(name: str) -> tuple[int, ...]:
    return tuple(int(p) for p in name.split("."))


def _python_candidates(want: str):
    """Commands that may run Python ``want`` ("X.Y"), most specific first."""
    major, minor = want.split(".")
    if "%d.%d" % sys.version_info[:2] == want:
        yield [sys.executable]
    names = [f"python{want}"] + ([f"python{major}{minor}"] if IS_WINDOWS else [])
    for name in names:
        path = shutil.which(name)
        if path:
            yield [path]
    if IS_WINDOWS and shutil.which("py"):
        yield ["py", f"-{want}"]
    # pyenv / pyenv-win installs, newest patch release first.
    roots = [os.environ.get("PYENV_ROOT"), os.path.join(os.path.expanduser("~"), ".pyenv"),
             os.path.join(os.path.expanduser("~"), ".pyenv", "pyenv-win")]
    seen = set()
    for root in filter(None, roots):
        versions = os.path.join(root, "versions")
        if not os.path.isdir(versions) or versions in seen:
            continue
        seen.add(versions)
        found = [n for n in os.listdir(versions)
                 if re.fullmatch(re.escape(want) + r"(\.\d+)?", n)]
        for name in sorted(found, key=_version_key, reverse=True):
            base = os.path.join(versions, name)
            for exe in (os.path.join(base, "bin", f"python{want}"),
                        os.path.join(base, "python.exe")):
                if os.path.exists(exe):
                    yield [exe]
    # Well-known install locations that may be missing from PATH.
    if IS_WINDOWS:
        local = os.environ.get("LOCALAPPDATA", "")
        for base in (os.path.join(local, "Programs", "Python", f"Python{major}{minor}"),
                     os.path.join(os.environ.get("ProgramFiles", r"C:\Program Files"),
                                  f"Python{major}{minor}")):
            exe = os.path.join(base, "python.exe")
            if os.path.exists(exe):
                yield [exe]
    else:
        for exe in (f"/Library/Frameworks/Python.framework/Versions/{want}/bin/python{want}",
                    f"/opt/homebrew/bin/python{want}", f"/usr/local/bin/python{want}",
                    f"/usr/bin/python{want}"):
            if os.path.exists(exe):
                yield [exe]
    uv = shutil.which("uv")
    if uv:
        try:
            out = subprocess.run([uv, "python", "find", want], capture_output=True, text=True,
                                 timeout=120, stdin=subprocess.DEVNULL)
            if out.returncode == 0 and out.stdout.strip():
                yield [out.stdout.strip().splitlines()[-1]]
        except (OSError, subprocess.SubprocessError):
            pass


def find_python(want: str, override: str | None = None) -> str:
    """Path of a working Python ``want`` ("X.Y"); raises MissingInterpreter."""
    if override:
        exe = _python_if_matches([override], want)
        if not exe:
            raise DevError(f"--python-{want} {override}: that is not a working Python {want}")
        return exe
    tried = set()
    for cmd in _python_candidates(want):
        key = tuple(cmd)
        if key in tried:
            continue
        tried.add(key)
        exe = _python_if_matches(cmd, want)
        if exe:
            return exe
    raise MissingInterpreter("")


# ----------------------------------------------------------------------------
# Virtual environments


@dataclass
class Venv:
    target: Target
    python: str
    _scripts: Path | None = field(default=None, repr=False)

    @property
    def scripts_dir(self) -> Path:
        """``bpy/<X.Y>/scripts`` inside the venv: Blender's bundled scripts."""
        if self._scripts is None:
            # find_spec locates the bpy package without importing (starting) Blender.
            out = probe([self.python], "import importlib.util, os; "
                        "print(os.path.dirname(importlib.util.find_spec('bpy').origin))")
            if not out:
                raise DevError(f"bpy is not importable from {self.python}")
            scripts = Path(out.strip()) / self.target.blender / "scripts"
            if not scripts.is_dir():
                raise DevError(f"Blender scripts folder not found: {scripts}")
            self._scripts = scripts
        return self._scripts


def venv_python(venv_dir: Path) -> Path:
    return venv_dir / ("Scripts/python.exe" if IS_WINDOWS else "bin/python")


def ensure_venv(target: Target, overrides: dict[str, str] | None = None) -> Venv:
    """The venv for ``target``, created with its pinned bpy if not there yet."""
    vdir = target.venv_dir
    py = venv_python(vdir)
    marker = vdir / "morph-dev.json"
    try:
        info = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        info = {}
    if info.get("bpy") == target.bpy and py.exists() and probe([py], "pass", timeout=60) is not None:
        say(f"[dev] reusing {vdir.relative_to(REPO)} (bpy {target.bpy})")
        return Venv(target, str(py))

    override = (overrides or {}).get(target.python)
    try:
        base = find_python(target.python, override)
    except MissingInterpreter:
        raise MissingInterpreter(
            f"bpy {target.bpy} needs Python {target.python}: install it (python.org, pyenv, uv) "
            f"or pass --python-{target.python} PATH") from None
    say(f"[dev] creating {vdir.relative_to(REPO)} with {base}")
    t0 = time.monotonic()
    if vdir.exists():
        shutil.rmtree(vdir)
    vdir.parent.mkdir(parents=True, exist_ok=True)
    rc, _ = run_streamed([base, "-m", "venv", str(vdir)])
    if rc != 0 or not py.exists():
        raise DevError(f"'{base} -m venv' failed (on Debian/Ubuntu the venv module "
                       f"may need the python{target.python}-venv package)")
    pip = [str(py), "-m", "pip", "--disable-pip-version-check", "--no-input"]
    install = pip + ["install", "--progress-bar", "off", f"bpy=={target.bpy}"]
    rc, _ = run_streamed(install)
    if rc != 0:
        say("[dev] installing bpy failed; upgrading pip and trying again")
        run_streamed(pip + ["install", "--quiet", "--upgrade", "pip"])
        rc, _ = run_streamed(install)
        if rc != 0:
            raise DevError(f"pip could not install bpy=={target.bpy}")
    version = probe([py], "import importlib.metadata as m; print(m.version('bpy'))")
    if (version or "").strip() != target.bpy:
        raise DevError(f"{vdir} has bpy {version!r}, expected {target.bpy}")
    marker.write_text(json.dumps({
        "bpy": target.bpy, "python": target.python, "base_python": base,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }, indent=2) + "\n", encoding="utf-8")
    say(f"[dev] {vdir.relative_to(REPO)} ready in {time.monotonic() - t0:.0f} s")
    return Venv(target, str(py))


# ----------------------------------------------------------------------------
# Building the extension zip


def blender_ext_tool(scripts_dir: Path) -> tuple[Path, Path]:
    """Blender's extension CLI and its list of valid tags, from a scripts folder."""
    scripts_dir = Path(scripts_dir)
    tool = scripts_dir / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    tags = scripts_dir / "modules" / "_bpy_internal" / "extensions" / "tags.py"
    for path in (tool, tags):
        if not path.is_file():
            raise DevError(f"not found: {path}")
    return tool, tags


def build_zip(python: str, scripts_dir: Path, out_dir: Path = DIST,
              source_dir: Path = REPO) -> Path:
    """Validate the manifest (tags included) and build the zip with Blender's own tool.

    ``python`` must be able to run Blender's blender_ext.py: a bpy venv's Python, or
    inside a Blender binary its bundled Python (``sys.executable``)."""
    tool, tags = blender_ext_tool(scripts_dir)
    # blender_ext.py reads Blender's tags.py itself (any --valid-tags path ending in
    # .py is evaluated; JSON otherwise), exactly as Blender's own build does.
    rc, _ = run_streamed([python, tool, "validate", source_dir, "--valid-tags", tags])
    if rc != 0:
        raise DevError("blender_manifest.toml failed Blender's validation (see above)")
    out_dir.mkdir(parents=True, exist_ok=True)
    rc, lines = run_streamed([python, tool, "build", "--source-dir", source_dir,
                              "--output-dir", out_dir, "--valid-tags", tags])
    if rc != 0:
        raise DevError("Blender's extension build failed (see above)")
    created = [m.group(1) for m in map(re.compile(r'^created: "(.*)"').match, lines) if m]
    if not created or not os.path.isfile(created[-1]):
        raise DevError("the build did not report the zip it created")
    zip_path = Path(created[-1]).resolve()
    try:
        check_zip(zip_path)
    except DevError:
        zip_path.unlink()  # nobody should pick up a zip that ships the wrong files
        raise
    return zip_path


def zip_problems(names: list[str]) -> list[str]:
    problems = []
    tops = set()
    for name in names:
        parts = [p for p in name.split("/") if p]
        if not parts:
            continue
        tops.add(parts[0])
        if parts[0] not in ZIP_ALLOWED_TOP_LEVEL:
            problems.append(f"{name}: not part of the add-on (allowed at the top: "
                            f"{', '.join(sorted(ZIP_ALLOWED_TOP_LEVEL))})")
        elif any(p in ZIP_FORBIDDEN_PARTS or p.startswith(".") for p in parts):
            problems.append(f"{name}: development file")
        elif name.endswith((".pyc", ".pyo", ".zip", ".blend1")):
            problems.append(f"{name}: generated file")
    for required in sorted(ZIP_REQUIRED - tops):
        problems.append(f"{required}: missing")
    return problems


def check_zip(zip_path: Path) -> None:
    with zipfile.ZipFile(zip_path) as zf:
        names = zf.namelist()
    problems = zip_problems(names)
    if problems:
        raise DevError(
            f"{zip_path} must ship only the add-on:\n  " + "\n  ".join(problems) +
            "\nExclude it in [build] paths_exclude_pattern of blender_manifest.toml, "
            "or if it belongs to the add-on allow it in ZIP_ALLOWED_TOP_LEVEL of dev.py.")
    say(f"[dev] zip contents OK: {len(names)} files")


# ----------------------------------------------------------------------------
# Running tests


@dataclass
class Counts:
    passed: int = 0
    failed: int = 0
    skipped: int = 0

    def add(self, other: "Counts") -> None:
        self.passed += other.passed
        self.failed += other.failed
        self.skipped += other.skipped

    def __str__(self) -> str:
        text = f"{self.passed} passed, {self.failed} failed"
        return text + (f", {self.skipped} skipped" if self.skipped else "")


class _CountingResult(unittest.TextTestResult):
    """Counts successes too, so that setUpClass errors and failing subtests don't
    make 'passed = run - failed' wrong."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.successes = 0

    def addSuccess(self, test):
        super().addSuccess(test)
        self.successes += 1

    def addExpectedFailure(self, test, err):
        super().addExpectedFailure(test, err)
        self.successes += 1


def unittest_name_patterns(patterns: list[str] | None) -> list[str] | None:
    """unittest's -k semantics: a pattern without '*' matches as a substring."""
    if not patterns:
        return None
    return [p if "*" in p else f"*{p}*" for p in patterns]


def run_unittest(start_dir: str, label: str, patterns: list[str] | None = None,
                 verbosity: int = 1, pattern: str = "test*.py") -> int:
    """Discover and run tests below start_dir (module names from the repo root) and
    print ``<LABEL>-TESTS: P passed, F failed, S skipped``. Returns the exit code.
    Used by tests/run.py inside Blender and by the core-test step."""
    loader = unittest.TestLoader()
    loader.testNamePatterns = unittest_name_patterns(patterns)
    top = str(REPO)
    if not os.path.isfile(os.path.join(start_dir, "__init__.py")):
        # unittest only discovers a folder below the top level if it is a package;
        # otherwise its test modules are imported as top-level modules.
        print(f"[dev] note: {start_dir} has no __init__.py; its tests are imported as "
              "top-level modules", flush=True)
        top = start_dir
    suite = loader.discover(start_dir=start_dir, pattern=pattern, top_level_dir=top)
    runner = unittest.TextTestRunner(stream=sys.stdout, verbosity=verbosity,
                                     resultclass=_CountingResult)
    result = runner.run(suite)
    failed = len(result.failures) + len(result.errors) + len(result.unexpectedSuccesses)
    counts = Counts(result.successes, failed, len(result.skipped))
    print(f"{label}-TESTS: {counts.passed} passed, {counts.failed} failed, "
          f"{counts.skipped} skipped", flush=True)
    return 0 if failed == 0 else 1


def parse_counts(lines: list[str], label: str) -> Counts | None:
    for line in reversed(lines):
        m = SUMMARY_RE.match(line.strip())
        if m and m.group("label") == label:
            return Counts(int(m.group("passed")), int(m.group("failed")),
                          int(m.group("skipped") or 0))
    return None


@dataclass
class StepResult:
    name: str
    counts: Counts = field(default_factory=Counts)
    error: str | None = None  # set when the step could not run or crashed
    note: str | None = None
    seconds: float = 0.0


@dataclass
class VersionResult:
    target: Target | None  # None: the packaged-core step (no Blender)
    steps: list[StepResult] = field(default_factory=list)
    skipped_reason: str | None = None
    error: str | None = None  # set when the version could not be set up
    title: str = ""

    @property
    def label(self) -> str:
        return self.title or (self.target.label if self.target else "?")

    @property
    def what(self) -> str:
        return f"Blender {self.target.blender}" if self.target else self.label


def has_tests(directory: Path) -> bool:
    return directory.is_dir() and any(directory.rglob("test*.py"))


def run_core_tests(venv: Venv, patterns: list[str] | None, verbose: bool) -> StepResult:
    step = StepResult("core")
    start = REPO / "tests" / "core"
    if not has_tests(start):
        step.note = "no tests in tests/core yet"
        say(f"[dev] {step.note}")
        return step
    cmd = [venv.python, str(REPO / "dev.py"), "_core-tests"]
    cmd += [a for p in (patterns or []) for a in ("-k", p)]
    cmd += ["-v"] if verbose else []
    t0 = time.monotonic()
    rc, lines = run_streamed(cmd)
    step.seconds = time.monotonic() - t0
    _fill_step(step, rc, lines, "CORE")
    return step


# The packaged core: ``pip install .`` (pyproject.toml) into a plain venv, then tests/core
# run from outside the checkout, so that the installed package is what they import.
CORE_VENV = VENV_ROOT / "core-package"
CORE_PYTHONS = ("3.13", "3.12", "3.11", "3.10", "3.9")  # any 3.9+ will do; newest first
PIP_FLAGS = ["--disable-pip-version-check", "--no-input"]


def _digest(paths: list[Path]) -> str:
    import hashlib

    h = hashlib.sha256()
    for path in paths:
        h.update(path.relative_to(REPO).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


def core_sources() -> list[Path]:
    return sorted(p for p in (REPO / "morph_addon").rglob("*.py") if "__pycache__" not in p.parts)


def find_plain_python(overrides: dict[str, str] | None = None) -> str:
    """A working Python 3.9+ (the newest found of CORE_PYTHONS), else this one."""
    for want in CORE_PYTHONS:
        try:
            return find_python(want, (overrides or {}).get(want))
        except MissingInterpreter:
            continue
    if sys.version_info >= (3, 9):
        return sys.executable
    raise MissingInterpreter("no Python 3.9+ found for the packaged core")


def ensure_core_venv(overrides: dict[str, str] | None = None) -> str:
    """``.venv/core-package/`` with ``pip install .`` done (numpy from PyPI); reused while
    pyproject.toml and the interpreter are the same, the package itself reinstalled
    (``--no-deps --force-reinstall``, cheap) on every call. Returns its Python."""
    py = venv_python(CORE_VENV)
    marker = CORE_VENV / "morph-dev.json"
    pyproject = REPO / "pyproject.toml"
    if not pyproject.is_file():
        raise DevError("pyproject.toml is missing")
    want = _digest([pyproject])
    try:
        info = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        info = {}
    pip = [str(py), "-m", "pip"] + PIP_FLAGS
    if (info.get("pyproject") == want and py.exists()
            and probe([py], "import numpy, flit_core", timeout=60) is not None):
        say(f"[dev] reusing {CORE_VENV.relative_to(REPO)}; reinstalling the package")
        sources = _digest(core_sources())
        # No build isolation: flit_core is in the venv already, so no download either.
        rc, lines = run_streamed(pip + ["install", "--quiet", "--no-deps", "--force-reinstall",
                                        "--no-build-isolation", str(REPO)], cwd=CORE_VENV)
        if rc != 0:
            raise DevError("pip could not reinstall the package (see above)")
        info["sources"] = sources
        marker.write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
        return str(py)
    base = find_plain_python(overrides)
    say(f"[dev] creating {CORE_VENV.relative_to(REPO)} with {base}")
    t0 = time.monotonic()
    if CORE_VENV.exists():
        shutil.rmtree(CORE_VENV)
    CORE_VENV.parent.mkdir(parents=True, exist_ok=True)
    rc, _ = run_streamed([base, "-m", "venv", str(CORE_VENV)])
    if rc != 0 or not py.exists():
        raise DevError(f"'{base} -m venv' failed (on Debian/Ubuntu the venv module may need "
                       "the python3-venv package)")
    # What a user does: `pip install .` (numpy from PyPI). flit_core, the build backend,
    # is added so that later reinstalls need no download.
    rc, _ = run_streamed(pip + ["install", "--progress-bar", "off", str(REPO)], cwd=CORE_VENV)
    if rc == 0:
        rc, _ = run_streamed(pip + ["install", "--quiet", "flit_core>=3.4,<4"], cwd=CORE_VENV)
    if rc != 0:
        raise DevError("pip install . failed (see above)")
    marker.write_text(json.dumps({
        "pyproject": want, "sources": _digest(core_sources()), "base_python": base,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }, indent=2) + "\n", encoding="utf-8")
    say(f"[dev] {CORE_VENV.relative_to(REPO)} ready in {time.monotonic() - t0:.0f} s")
    return str(py)


def run_packaged_core_tests(overrides: dict[str, str] | None, patterns: list[str] | None,
                            verbose: bool) -> VersionResult:
    """``pip install .`` into a plain venv and tests/core run against that installed
    package, from a folder outside the checkout (a copy of tests/core and dev.py)."""
    res = VersionResult(None, title="Packaged core (pip install ., no Blender)")
    banner(res.title)
    step = StepResult("core")
    t0 = time.monotonic()
    try:
        python = ensure_core_venv(overrides)
    except DevError as ex:
        if isinstance(ex, MissingInterpreter) and not in_ci():
            res.skipped_reason = str(ex)
            warn_loudly(f"the packaged core was SKIPPED -- NOT TESTED\n{ex}")
        else:
            res.error = str(ex)
            say(f"error: {ex}")
        return res
    outside = Path(tempfile.mkdtemp(prefix="morph-packaged-core-"))
    try:
        shutil.copy2(REPO / "dev.py", outside / "dev.py")
        shutil.copytree(REPO / "tests" / "core", outside / "tests" / "core",
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        cmd = [python, str(outside / "dev.py"), "_core-tests", "--installed"]
        cmd += [a for p in (patterns or []) for a in ("-k", p)]
        cmd += ["-v"] if verbose else []
        rc, lines = run_streamed(cmd, cwd=outside)
    finally:
        shutil.rmtree(outside, ignore_errors=True)
    step.seconds = time.monotonic() - t0
    _fill_step(step, rc, lines, "CORE")
    res.steps.append(step)
    return res


def blender_env(user_dir: str) -> dict[str, str]:
    """Environment for a bpy/Blender child with its own user folder."""
    env = child_env({"BLENDER_USER_RESOURCES": user_dir})
    for name in BLENDER_PATH_OVERRIDES:
        env.pop(name, None)
    return env


def run_blender_tests(venv: Venv, zip_path: Path, patterns: list[str] | None,
                      verbose: bool) -> StepResult:
    step = StepResult("blender")
    cmd = [venv.python, str(REPO / "tests" / "run.py"), "--zip", str(zip_path)]
    cmd += [a for p in (patterns or []) for a in ("-k", p)]
    cmd += ["-v"] if verbose else []
    user_dir = tempfile.mkdtemp(prefix="morph-blender-user-")
    t0 = time.monotonic()
    try:
        say(f"[dev] BLENDER_USER_RESOURCES={user_dir}")
        rc, lines = run_streamed(cmd, env=blender_env(user_dir))
    finally:
        shutil.rmtree(user_dir, ignore_errors=True)
    step.seconds = time.monotonic() - t0
    _fill_step(step, rc, lines, "BLENDER")
    return step


def run_demo_check(venv: Venv, zip_path: Path, verbose: bool) -> StepResult:
    """tests/demo: ``demo/make_demo.py --quick`` in a pristine copy of the checkout leaves
    ``git status`` empty there (a minute or two: run once, with DEFAULT_BLENDER)."""
    step = StepResult("demo")
    cmd = [venv.python, str(REPO / "tests" / "run.py"), "--zip", str(zip_path), "--suite", "demo"]
    user_dir = tempfile.mkdtemp(prefix="morph-blender-user-")
    t0 = time.monotonic()
    try:
        rc, lines = run_streamed(cmd, env=blender_env(user_dir))
    finally:
        shutil.rmtree(user_dir, ignore_errors=True)
    step.seconds = time.monotonic() - t0
    _fill_step(step, rc, lines, "DEMO")
    return step


def wants_demo_check(patterns: list[str] | None) -> bool:
    """With -k, the demo check runs only when a pattern names it (e.g. -k demo)."""
    return not patterns or any(p.strip("*").lower() in "tests.demo.test_clean"
                               for p in patterns)


def _fill_step(step: StepResult, rc: int, lines: list[str], label: str) -> None:
    counts = parse_counts(lines, label)
    if counts is None:
        step.error = f"exited with code {rc} without a {label}-TESTS line"
        return
    step.counts = counts
    if rc != 0 and counts.failed == 0:
        step.error = f"exited with code {rc} although no test failed"
    elif rc == 0 and counts.failed:
        step.error = f"exited with code 0 although {counts.failed} test(s) failed"


def print_summary(results: list[VersionResult]) -> int:
    banner("Summary")
    total = Counts()
    problems = 0
    for res in results:
        if res.skipped_reason:
            say(f"{res.label}: NOT TESTED -- {res.skipped_reason}")
            continue
        if res.error:
            say(f"{res.label}: FAILED -- {res.error}")
            problems += 1
            continue
        say(f"{res.label}:")
        for step in res.steps:
            line = f"  {step.name:8} {step.counts}"
            if step.seconds:
                line += f"  ({step.seconds:.1f} s)"
            if step.note:
                line += f"  [{step.note}]"
            if step.error:
                line += f"  ERROR: {step.error}"
                problems += 1
            say(line)
            total.add(step.counts)
    ran = total.passed + total.failed
    for res in results:
        if res.skipped_reason:
            say(f"WARNING: {res.what} was skipped, not tested.")
    if problems:
        say(f"{problems} step(s) could not run or misreported; each counts as 1 failure.")
        total.failed += problems
    if ran == 0:
        say("No test ran at all: that is a failure.")
    say(f"TOTAL: {total}")
    return 0 if (total.failed == 0 and ran > 0) else 1


# ----------------------------------------------------------------------------
# Commands

CommandFn = Callable[[argparse.Namespace], int]
COMMANDS: dict[str, tuple[CommandFn, str, Callable[[argparse.ArgumentParser], None] | None]] = {}


def command(help_text: str, add_arguments: Callable[[argparse.ArgumentParser], None] | None = None):
    """Register ``cmd_<name>`` (underscores become dashes) as ``python dev.py <name>``."""
    def decorate(fn: CommandFn) -> CommandFn:
        raw = fn.__name__[len("cmd_"):]
        # cmd__name (leading underscore): an internal command, hidden from --help.
        name = ("_" if raw.startswith("_") else "") + raw.lstrip("_").replace("_", "-")
        COMMANDS[name] = (fn, help_text, add_arguments)
        return fn
    return decorate


def _add_python_overrides(parser: argparse.ArgumentParser) -> None:
    for version in sorted({t.python for t in MATRIX.values()}):
        parser.add_argument(f"--python-{version}", metavar="PATH",
                            dest=f"python_{version.replace('.', '_')}",
                            help=f"the Python {version} to make its venv with")


def _python_overrides(args: argparse.Namespace) -> dict[str, str]:
    out = {}
    for version in {t.python for t in MATRIX.values()}:
        value = getattr(args, f"python_{version.replace('.', '_')}", None)
        if value:
            out[version] = value
    return out


def _args_build(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--blender", choices=list(MATRIX), default=DEFAULT_BLENDER,
                        help=f"whose extension tool builds the zip (default {DEFAULT_BLENDER})")
    _add_python_overrides(parser)


@command("validate the manifest and build the extension zip into dist/", _args_build)
def cmd_build(args: argparse.Namespace) -> int:
    target = MATRIX[args.blender]
    try:
        venv = ensure_venv(target, _python_overrides(args))
        zip_path = build_zip(venv.python, venv.scripts_dir)
    except DevError as ex:
        say(f"error: {ex}")
        return 1
    say(f"Built: {zip_path}")
    return 0


def _args_test(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--blender", choices=list(MATRIX), action="append",
                        help="a Blender version to test (repeatable; default: all of "
                             + ", ".join(MATRIX) + ")")
    parser.add_argument("-k", dest="patterns", action="append", metavar="PATTERN",
                        help="only tests matching PATTERN (unittest -k semantics; repeatable)")
    parser.add_argument("-v", "--verbose", action="store_true", help="verbose unittest output")
    parser.add_argument("--no-package", action="store_true",
                        help="skip the packaged-core step (pip install . into .venv/core-package/, "
                             "tests/core run against the installed package)")
    parser.add_argument("--no-demo", action="store_true",
                        help="skip the demo check (tests/demo: the demo at its smallest leaves "
                             f"the checkout clean; run with Blender {DEFAULT_BLENDER} only)")
    _add_python_overrides(parser)


@command("build the zip and run the core and Blender tests for each Blender version", _args_test)
def cmd_test(args: argparse.Namespace) -> int:
    keys = list(dict.fromkeys(args.blender or MATRIX))
    overrides = _python_overrides(args)
    results = []
    t_start = time.monotonic()
    for key in keys:
        target = MATRIX[key]
        res = VersionResult(target)
        results.append(res)
        banner(target.label)
        try:
            venv = ensure_venv(target, overrides)
            zip_path = build_zip(venv.python, venv.scripts_dir)
            say(f"[dev] zip: {zip_path}")
        except MissingInterpreter as ex:
            if in_ci():
                res.error = f"{ex} (CI is set, so this is a failure)"
                say(f"error: {res.error}")
            else:
                res.skipped_reason = str(ex)
                warn_loudly(f"Blender {key} SKIPPED -- NOT TESTED\n{ex}")
            continue
        except DevError as ex:
            res.error = str(ex)
            say(f"error: {ex}")
            continue
        res.steps.append(run_core_tests(venv, args.patterns, args.verbose))
        res.steps.append(run_blender_tests(venv, zip_path, args.patterns, args.verbose))
        if key == DEFAULT_BLENDER and not args.no_demo and wants_demo_check(args.patterns):
            res.steps.append(run_demo_check(venv, zip_path, args.verbose))
    if not args.no_package:
        results.append(run_packaged_core_tests(overrides, args.patterns, args.verbose))
    code = print_summary(results)
    say(f"[dev] test took {time.monotonic() - t_start:.1f} s")
    return code


def _args_core_tests(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-k", dest="patterns", action="append", metavar="PATTERN")
    parser.add_argument("-v", "--verbose", action="store_true")
    parser.add_argument("--installed", action="store_true",
                        help="morph_addon must come from site-packages (pip install .), not "
                             "from a source tree")


@command("(internal) run tests/core with the current Python, bpy unimportable", _args_core_tests)
def cmd__core_tests(args: argparse.Namespace) -> int:
    # The core is numpy only: make any import of Blender's modules fail loudly.
    for name in ("bpy", "bmesh", "mathutils", "bpy_extras", "gpu"):
        sys.modules[name] = None  # type: ignore[assignment]
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    if args.installed:
        import sysconfig

        import morph_addon

        where = Path(morph_addon.__file__).resolve()
        site = Path(sysconfig.get_paths()["purelib"]).resolve()
        if site not in where.parents:
            print(f"FAIL: morph_addon was imported from {where}, not from the installed "
                  f"package in {site}", flush=True)
            print("CORE-TESTS: 0 passed, 1 failed, 0 skipped", flush=True)
            return 1
        print(f"[dev] testing the installed package: {where.parent}", flush=True)
    return run_unittest(str(REPO / "tests" / "core"), "CORE", args.patterns,
                        verbosity=2 if args.verbose else 1)


def _args_demo(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("demo_args", nargs=argparse.REMAINDER,
                        help="arguments for demo/make_demo.py (after --)")
    _add_python_overrides(parser)


def _run_with_addon(args: argparse.Namespace, script: Path, extra: list[str]) -> int:
    """Build the zip with bpy DEFAULT_BLENDER and run ``script`` in that venv with the zip
    in MORPH_ZIP and a throw-away Blender user folder (nothing reaches the real one)."""
    if not script.is_file():
        say(f"error: {script.relative_to(REPO)} does not exist.")
        return 1
    target = MATRIX[DEFAULT_BLENDER]
    try:
        venv = ensure_venv(target, _python_overrides(args))
        zip_path = build_zip(venv.python, venv.scripts_dir)
    except DevError as ex:
        say(f"error: {ex}")
        return 1
    extra = extra[1:] if extra[:1] == ["--"] else extra
    user_dir = tempfile.mkdtemp(prefix="morph-user-")
    try:
        env = blender_env(user_dir)
        env["MORPH_ZIP"] = str(zip_path)
        rc, _ = run_streamed([venv.python, str(script)] + extra, env=env, timeout=None)
    finally:
        shutil.rmtree(user_dir, ignore_errors=True)
    say(f"Zip: {zip_path}")
    if rc != 0:
        say(f"error: {script.relative_to(REPO)} exited with code {rc}")
    return 1 if rc else 0


@command("build the zip and run demo/make_demo.py with bpy " + DEFAULT_BLENDER, _args_demo)
def cmd_demo(args: argparse.Namespace) -> int:
    return _run_with_addon(args, REPO / "demo" / "make_demo.py", args.demo_args)


def _args_bench(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bench_args", nargs=argparse.REMAINDER,
                        help="arguments for bench/bench.py after --, e.g. -- --sizes 16,262")
    _add_python_overrides(parser)


@command("benchmark Morph against Blender's own modifiers (writes docs/benchmarks.md)",
         _args_bench)
def cmd_bench(args: argparse.Namespace) -> int:
    return _run_with_addon(args, REPO / "bench" / "bench.py", args.bench_args)


def _args_load(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("load_args", nargs=argparse.REMAINDER,
                        help="arguments for bench/load.py after --, e.g. -- --quick")
    _add_python_overrides(parser)


@command("load and memory run: 200 objects with Morph stacks playing, a 500-frame bake",
         _args_load)
def cmd_load(args: argparse.Namespace) -> int:
    return _run_with_addon(args, REPO / "bench" / "load.py", args.load_args)


# ----------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    if hasattr(sys.stdout, "reconfigure"):
        sys.stdout.reconfigure(errors="replace")  # type: ignore[union-attr]
    parser = argparse.ArgumentParser(
        prog="python dev.py", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter)
    public = [n for n in COMMANDS if not n.startswith("_")]
    sub = parser.add_subparsers(dest="command", metavar="{" + ",".join(public) + "}")
    usages = []
    for name, (_, help_text, add_arguments) in COMMANDS.items():
        kwargs = {} if name.startswith("_") else {"help": help_text}
        p = sub.add_parser(name, description=help_text, **kwargs)
        if add_arguments:
            add_arguments(p)
        if not name.startswith("_"):
            usages.append(" ".join(p.format_usage().split()).replace("usage: ", "  ", 1))
    # The top-level help lists every command's options too (e.g. test --blender 5.3).
    parser.epilog = ("options of each command (python dev.py COMMAND --help explains them):\n"
                     + "\n".join(usages))
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return 2
    try:
        return COMMANDS[args.command][0](args)
    except KeyboardInterrupt:
        say("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
