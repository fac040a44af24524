# SPDX-License-Identifier: GPL-3.0-or-later
"""Load and memory: many Morph stacks playing at once, and the memory of a long bake.

Run with Blender 5.3 as a module, the extension installed from the built zip into a
throw-away user folder (as ``bench/bench.py`` does)::

    <bpy 5.3 venv python> bench/load.py [--zip dist/morph-0.1.0.zip] [--quick]

Load: ``--objects`` mesh objects (default 200), each a ~``--vertices-per-object`` grid
(2k) with a 3-deformer stack (FFD on its own keyframed lattice, keyframed twist, taper),
play ``--frames`` frames (100). Every object's Morph messages and the console (stderr)
must stay free of errors; the script stops with an error otherwise. Printed: the time of
``scene.frame_set`` per frame with the stacks and with the same stacks disabled, and the
difference, the add-on's per-frame cost.

Memory: bake ``--bake-frames`` frames (500) of a ``--vertices`` (100k) grid with an
animated twist and measure the process's peak resident memory (VmHWM, reset before the
bake where Linux allows it) before and after, next to the bound: the baked shape keys'
size (frames x vertices x 12 bytes) plus one frame's arrays (numpy's peak during one
evaluation of the stack, traced with tracemalloc). Printed: the figures and whether the
bound holds.

Trust (issue 12): a long run of the trust fuzzer (``tests/blender/trust_fuzz.py``):
``--trust-steps`` random steps (3000) mixing Morph operators, a user's and a script's edits,
undo and save/reopen, checking after every step that Morph changed no user data and wrote
nothing non-finite. Seed: ``--trust-seed`` (default ``$MORPH_TRUST_SEED``, else a new one,
printed: replay with ``MORPH_TRUST_SEED=<seed>``). The step kinds of the bugs listed in
``trust_fuzz.KNOWN_BUGS`` are left out unless ``--trust-all``. Printed: the step count, the
seed and the violation, if any (the script then fails). ``--trust-only`` runs only this part;
``--trust-steps 0`` skips it.

``--quick`` uses tiny sizes (a check that the script works, not a measurement).
"""

import argparse
import importlib
import glob
import os
import resource
import statistics
import sys
import tempfile
import time
import tracemalloc

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
# Run as a script, this folder comes first on the path and "bench" would be bench.py:
# import from the repository instead (bench.bench, tests.blender.support).
sys.path[:] = [REPO] + [p for p in sys.path if os.path.abspath(p or os.curdir) not in (HERE, REPO)]
if __name__ == "__main__" and "bpy" not in sys.modules \
        and not os.environ.get("BLENDER_USER_RESOURCES"):
    # Never install into the real user's Blender folder (read when bpy starts).
    os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="morph-load-user-")

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from bench.bench import ADDON, install  # noqa: E402
from tests.blender.support import captured_stderr, tracebacks  # noqa: E402

LAST_FRAME = 100


def live():
    return sys.modules[f"{ADDON}.operators.live"]


# -- scene building ----------------------------------------------------------------
def standing_grid(vertices, name):
    """A grid of about ``vertices`` vertices stood up in XZ (height along Z)."""
    side = max(int(round(vertices ** 0.5)), 2)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=side - 1, y_subdivisions=side - 1, size=2.0)
    obj = bpy.context.object
    obj.name = name
    obj.data.transform(((1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 0, 0, 1)))
    return obj


def keyframe_deformer(obj, d, prop, first, last, frames=(1, LAST_FRAME)):
    for frame, value in zip(frames, (first, last)):
        setattr(d, prop, value)
        obj.keyframe_insert(d.path_from_id(prop), frame=frame)


def add_stack(obj, frames=(1, LAST_FRAME)):
    """FFD (own 3x3x3 lattice, a keyframed point), keyframed twist, taper."""
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.morph.add_ffd(resolution=(3, 3, 3)) == {'FINISHED'}
    lat = obj.morph.deformers[-1].lattice_object
    point = lat.data.points[26]
    lat.data.keyframe_insert("points[26].co_deform", frame=frames[0])
    point.co_deform = (point.co_deform[0] + 0.2, point.co_deform[1], point.co_deform[2] + 0.2)
    lat.data.keyframe_insert("points[26].co_deform", frame=frames[1])
    assert bpy.ops.morph.add_deformer(kind='TWIST') == {'FINISHED'}
    keyframe_deformer(obj, obj.morph.deformers[-1], "twist_factor", 0.0, 1.5, frames)
    assert bpy.ops.morph.add_deformer(kind='TAPER') == {'FINISHED'}
    obj.morph.deformers[-1].end_scale = 0.6


def build_load_scene(objects, vertices):
    """``objects`` standing grids with a 3-deformer stack each, side by side."""
    bpy.ops.wm.read_homefile(use_empty=True)
    install()
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, LAST_FRAME
    per_row = max(int(objects ** 0.5), 1)
    built = []
    for i in range(objects):
        obj = standing_grid(vertices, f"Load.{i:03d}")
        obj.location = (3.0 * (i % per_row), 3.0 * (i // per_row), 0.0)
        add_stack(obj)
        built.append(obj)
    scene.frame_set(1)
    return built


# -- load ----------------------------------------------------------------------------
def play(scene, frames):
    """Seconds of ``scene.frame_set`` for each of ``frames``."""
    times = []
    for frame in frames:
        start = time.perf_counter()
        scene.frame_set(frame)
        times.append(time.perf_counter() - start)
    return times


def set_stacks(objects, enabled):
    for obj in objects:
        obj.morph.enabled = enabled


def problems(objects):
    """{object name: Morph messages} of the objects that have any."""
    found = {}
    for obj in objects:
        messages = live().problems(obj)
        if messages:
            found[obj.name] = messages
    return found


def run_load(objects=200, vertices=2000, frames=100):
    """Play ``frames`` frames with the stacks on, then off; returns the figures."""
    built = build_load_scene(objects, vertices)
    scene = bpy.context.scene
    order = [1 + (f % LAST_FRAME) for f in range(1, frames + 1)]
    errors = {}
    with captured_stderr() as cap:
        play(scene, order[:2])                      # warm-up: bindings are made here
        with_stacks = play(scene, order)
        errors.update(problems(built))
        set_stacks(built, False)
        play(scene, order[:2])
        without = play(scene, order)
        errors.update({k: v for k, v in problems(built).items() if k not in errors})
        set_stacks(built, True)
    return {
        "objects": objects,
        "vertices": len(built[0].data.vertices),
        "frames": frames,
        "with_ms": [t * 1000.0 for t in with_stacks],
        "without_ms": [t * 1000.0 for t in without],
        "problems": errors,
        "tracebacks": tracebacks(cap.text),
    }


def print_load(result):
    w, wo = result["with_ms"], result["without_ms"]
    cost = statistics.median(w) - statistics.median(wo)
    print(f"\nLoad: {result['objects']} objects x {result['vertices']:,} vertices, "
          f"3 deformers each (FFD, twist, taper), {result['frames']} frames")
    print("| frame_set per frame | median (ms) | mean (ms) | max (ms) |")
    print("| --- | ---: | ---: | ---: |")
    for label, values in (("stacks on", w), ("stacks disabled", wo)):
        print(f"| {label} | {statistics.median(values):.1f} | {statistics.mean(values):.1f} "
              f"| {max(values):.1f} |")
    print(f"| add-on cost (on - disabled) | {cost:.1f} | "
          f"{statistics.mean(w) - statistics.mean(wo):.1f} | |")
    print(f"Add-on cost per object and frame: {cost / result['objects']:.3f} ms "
          f"({cost / result['objects'] / result['vertices'] * 1e6:.1f} ns per vertex)")
    print(f"Handler errors: {len(result['problems'])} objects with messages, "
          f"{len(result['tracebacks'])} tracebacks on stderr")


# -- memory --------------------------------------------------------------------------
def _status_kb(field):
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


def reset_peak():
    """Make the peak resident size the current one (Linux: clear_refs 5). False where
    that is not possible: the peak then includes everything this process did before."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def peak_bytes():
    """Peak resident set size of this process (VmHWM, else getrusage's ru_maxrss)."""
    kb = _status_kb("VmHWM")
    if kb is None:
        kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb * 1024


def rss_bytes():
    kb = _status_kb("VmRSS")
    return kb * 1024 if kb is not None else peak_bytes()


def run_memory(vertices=100_000, frames=500):
    """Bake ``frames`` frames of an animated twist on a ``vertices`` grid; returns figures."""
    bpy.ops.wm.read_homefile(use_empty=True)
    install()
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    obj = standing_grid(vertices, "Baked")
    n = len(obj.data.vertices)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.morph.add_deformer(kind='TWIST') == {'FINISHED'}
    keyframe_deformer(obj, obj.morph.deformers[-1], "twist_factor", 0.0, 2.0, (1, frames))
    scene.frame_set(2)
    tracemalloc.start()
    live().evaluate_object(obj, force=True)
    frame_arrays = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    reset = reset_peak()
    before_rss, before_peak = rss_bytes(), peak_bytes()
    stamps = []

    def stamp(*_args):
        stamps.append(time.perf_counter())

    bpy.app.handlers.frame_change_post.append(stamp)
    start = time.perf_counter()
    try:
        with captured_stderr() as cap:
            result = bpy.ops.morph.bake_stack(frame_start=1, frame_end=frames)
    finally:
        bpy.app.handlers.frame_change_post.remove(stamp)
    seconds = time.perf_counter() - start
    after_peak = peak_bytes()
    keys = frames * n * 12
    baked = len([kb for kb in obj.data.shape_keys.key_blocks
                 if kb.name.startswith(live().BAKE_PREFIX)])
    # Without a reset the peak before may be an earlier, larger one: compare with the
    # resident size then, which the bake can only have added to.
    growth = after_peak - (before_peak if reset else before_rss)
    # Seconds per baked frame (between frame changes), at the start and at the end.
    steps = np.diff(stamps[:frames + 1]) if len(stamps) > 2 else np.zeros(1)
    tenth = max(len(steps) // 10, 1)
    # Blender's own cost of holding as many shape keys, made by plain bpy calls on a
    # copy of the mesh in the same process (nothing freed in between: honest growth).
    plain = bpy.data.objects.new("Plain", obj.data.copy())
    bpy.context.scene.collection.objects.link(plain)
    plain.shape_key_clear()
    plain.shape_key_add(name="Basis", from_mix=False)
    co = np.zeros(n * 3, np.float32)
    reset_peak()
    plain_before = peak_bytes() if reset else rss_bytes()
    for i in range(frames):
        plain.shape_key_add(name=f"Plain.{i:04d}", from_mix=False).points.foreach_set("co", co)
    bpy.context.view_layer.update()
    plain_growth = peak_bytes() - plain_before
    return {
        "vertices": n, "frames": frames, "baked_keys": baked, "result": sorted(result),
        "seconds": seconds, "first_frames_s": float(np.mean(steps[:tenth])),
        "last_frames_s": float(np.mean(steps[-tenth:])), "peak_reset": reset,
        "rss_before": before_rss, "peak_before": before_peak, "peak_after": after_peak,
        "growth": growth, "shape_keys_bytes": keys, "frame_arrays_bytes": frame_arrays,
        "bound": keys + frame_arrays, "holds": growth <= keys + frame_arrays,
        "plain_keys_growth": plain_growth,
        "problems": [p for p in live().problems(obj) if not p.startswith("Baked")],
        "tracebacks": tracebacks(cap.text),
    }


def print_memory(m):
    mb = 1024.0 * 1024.0
    print(f"\nMemory: bake {m['frames']} frames of a {m['vertices']:,}-vertex grid "
          f"(animated twist): {m['baked_keys']} baked keys in {m['seconds']:.1f} s")
    print("| figure | MB |")
    print("| --- | ---: |")
    rows = (("resident before the bake", m["rss_before"]),
            ("peak before the bake" + ("" if m["peak_reset"] else " (not reset: earlier peak)"),
             m["peak_before"]),
            ("peak after the bake", m["peak_after"]),
            ("growth of the peak", m["growth"]),
            (f"baked shape keys ({m['frames']} x {m['vertices']:,} x 12 bytes)",
             m["shape_keys_bytes"]),
            ("one frame's arrays (numpy peak of one evaluation)", m["frame_arrays_bytes"]),
            ("bound: shape keys + one frame", m["bound"]),
            (f"plain Blender: growth of the peak for {m['frames']} shape keys added by bpy",
             m["plain_keys_growth"]))
    for label, value in rows:
        print(f"| {label} | {value / mb:.1f} |")
    print(f"Growth / bound = {m['growth'] / m['bound']:.2f}: the bound "
          f"{'holds' if m['holds'] else 'does NOT hold'}; growth / plain Blender's for as many "
          f"keys = {m['growth'] / max(m['plain_keys_growth'], 1):.2f}")
    print(f"Bake time per frame: {m['first_frames_s'] * 1000:.1f} ms over the first tenth of "
          f"the frames, {m['last_frames_s'] * 1000:.1f} ms over the last tenth")


# -- trust ---------------------------------------------------------------------------
def run_trust(steps=3000, seed=None, include_known=False):
    """A long trust-fuzzer run; returns its summary with "violation" (None or the text)."""
    from tests.blender import trust_fuzz
    if seed is None:
        seed = trust_fuzz.env_seed(default=int.from_bytes(os.urandom(3), "big"))
    known = () if include_known else tuple(trust_fuzz.KNOWN_BUGS)
    bpy.ops.wm.read_homefile(use_empty=True)
    install()
    print(f"\ntrust fuzzer seed {seed}, replay with {trust_fuzz.SEED_ENV}={seed}", flush=True)
    session = trust_fuzz.Session(seed, known)
    start = time.perf_counter()
    try:
        summary = session.run(steps)
        summary["violation"] = None
    except trust_fuzz.TrustViolation as exc:
        summary = session.summary(time.perf_counter() - start)
        summary["violation"] = str(exc)
    return summary


def print_trust(t):
    print(f"\nTrust: {t['steps']} steps with seed {t['seed']} in {t['seconds']:.1f} s "
          f"({t['refused']} refused by Morph with a report)")
    if t["disabled"]:
        print(f"Left out for the open bugs {', '.join(t['known'])}: "
              f"{', '.join(t['disabled'])} (--trust-all takes them too)")
    print("Steps taken: " + ", ".join(f"{k} {v}" for k, v in t["counts"].items()))
    for note in t.get("notes", [])[:20]:
        print("Note (not a violation): " + note)
    print("Violation: " + (t["violation"] or "none"))


def default_zip():
    found = sorted(glob.glob(os.path.join(REPO, "dist", "morph-*.zip")), key=os.path.getmtime)
    return found[-1] if found else None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--objects", type=int, default=200)
    parser.add_argument("--vertices-per-object", type=int, default=2000)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--bake-frames", type=int, default=500)
    parser.add_argument("--vertices", type=int, default=100_000,
                        help="vertices of the baked mesh (memory measurement)")
    parser.add_argument("--trust-steps", type=int, default=3000,
                        help="steps of the trust fuzzer (0: skip it)")
    parser.add_argument("--trust-seed", type=int, default=None,
                        help="seed of the trust fuzzer (default $MORPH_TRUST_SEED, else random)")
    parser.add_argument("--trust-all", action="store_true",
                        help="the trust fuzzer takes the steps of known open bugs too")
    parser.add_argument("--trust-only", action="store_true",
                        help="run only the trust fuzzer (no load or memory measurement)")
    parser.add_argument("--quick", action="store_true", help="tiny sizes: check the script")
    parser.add_argument("--zip", default=os.environ.get("MORPH_ZIP") or default_zip(),
                        help="the extension zip (default: $MORPH_ZIP, else the newest dist/*.zip)")
    args = parser.parse_args(argv)
    if args.quick:
        args.objects, args.vertices_per_object, args.frames = 3, 100, 5
        args.bake_frames, args.vertices = 5, 1000
        args.trust_steps = min(args.trust_steps, 50)
    if ADDON not in bpy.context.preferences.addons:
        if not args.zip:
            raise SystemExit("load.py: no zip: build one (python dev.py build) or pass --zip")
        os.environ["MORPH_ZIP"] = os.path.abspath(args.zip)
    failures = []
    memory = load = None
    if not args.trust_only:
        # Memory first: its peak is then this process's own, even where it cannot be reset.
        memory = run_memory(args.vertices, args.bake_frames)
        print_memory(memory)
        load = run_load(args.objects, args.vertices_per_object, args.frames)
        print_load(load)
    if not args.trust_only:
        # Budgets against measurements: bake (above), a 17^3 FFD binding, a big polyline bind.
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import trust_load
        budget = importlib.import_module(ADDON + ".operators.budget")
        bake = dict(memory, estimate=budget.bake_bytes(memory["vertices"], memory["frames"]))
        big = 1000 if args.quick else 1_000_000
        trust_load.print_rows(trust_load.ffd_memory(big, 17),
                              trust_load.polyline_bind_time(big, 100 if args.quick else 10_000),
                              bake)
    if args.trust_steps > 0:
        trust = run_trust(args.trust_steps, args.trust_seed, args.trust_all)
        print_trust(trust)
        if trust["violation"]:
            failures.append(f"trust fuzzer seed {trust['seed']}: a violation at step "
                            f"{trust['steps']} (above)")
    if memory is not None and (memory["result"] != ['FINISHED']
                               or memory["baked_keys"] != args.bake_frames):
        failures.append(f"the bake did not finish: {memory['result']}, "
                        f"{memory['baked_keys']} keys")
    for what, result in (("load", load), ("bake", memory)):
        if result is None:
            continue
        if result["problems"]:
            failures.append(f"{what}: Morph messages: {result['problems']}")
        if result["tracebacks"]:
            failures.append(f"{what}: tracebacks on stderr: {result['tracebacks'][:2]}")
    if failures:
        raise SystemExit("load.py: " + "; ".join(failures))
    return memory, load


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)     # skip bpy's exit-time teardown (see tests/run.py finish())
