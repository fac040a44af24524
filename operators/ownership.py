# SPDX-License-Identifier: GPL-3.0-or-later
"""Which shape keys are Morph's own.

The rule (README, "What Morph writes"): Morph writes to, or removes, only a shape key it
can show it made and that still holds what Morph last wrote into it. A name alone is no
proof (a file or a script can name any key), and neither is a memory address (a key added
after one was removed gets the freed address). The proof is a **fingerprint** of the last
write: the vertex count and the exact float32 coordinates of a few sample vertices (spread
over the mesh, plus the vertices the result moved most, so a copy of the Basis does not
match a deformed result). It is stored with the data it describes:

* the live key's fingerprint on the mesh's Key datablock (``Key["morph_fingerprint"]``),
  so objects sharing one mesh share one record;
* each baked key's fingerprint next to its name in the stack's bake list.

Checking reads only the sample vertices (a few dozen point reads), so it runs before every
write and every removal. Files written before fingerprints existed are recognised by the
old rule, Morph's key names ("Morph", "Morph.001", "MorphBake.0001"), never the reference
key.
"""

import functools
import re

import numpy as np

LIVE_KEY_NAME = "Morph"
BAKE_PREFIX = "MorphBake."
#: custom property of the mesh's Key datablock holding the live key's fingerprint
FINGERPRINT_PROP = "morph_fingerprint"

_VERSION = "m1"
_SPREAD = 16
_PEAKS = 8
_LEGACY_LIVE = re.compile(r"^Morph(\.\d{3})?$")


@functools.lru_cache(maxsize=64)
def _spread(n):
    """``_SPREAD`` indices spread evenly over ``n`` vertices (distinct, sorted; read-only)."""
    m = min(n, _SPREAD)
    spread = np.unique((np.arange(m, dtype=np.int64) * max(n - 1, 0)) // max(m - 1, 1))
    spread.flags.writeable = False
    return spread


def _stride(n):
    """Peaks are looked for among every stride-th vertex: about 1024 rows, not N."""
    return max(1, n // 1024)


def reference_rows(reference):
    """The rows of ``reference`` that :func:`sample_indices` compares a write with, as a
    float32 copy (a caller writing many times against one reference keeps it: the
    reference's rows are spread over its whole memory, slow to gather every time)."""
    ref = np.asarray(reference).reshape(-1, 3)
    return np.array(ref[::_stride(len(ref))], dtype=np.float32)


def sample_indices(coords, reference=None, rows=None):
    """Indices of the sample vertices of a write: spread over the mesh, plus up to
    ``_PEAKS`` vertices where ``coords`` differs most from ``reference`` (``rows``: its
    :func:`reference_rows`, when the caller has them)."""
    n = len(coords)
    spread = _spread(n)
    if reference is None or reference.shape != coords.shape or n <= _SPREAD:
        return spread
    stride = _stride(n)
    if rows is None or len(rows) != -(-n // stride):
        rows = reference_rows(reference)
    moved = np.abs(np.ascontiguousarray(coords[::stride]) - rows)
    # the largest of the three coordinates (numpy's reduce along a 3-wide axis is slow)
    moved = np.maximum(np.maximum(moved[:, 0], moved[:, 1]), moved[:, 2])
    k = min(_PEAKS, len(moved))
    top = np.argpartition(moved, len(moved) - k)[len(moved) - k:]
    top = top[moved[top] > 0]
    # a few dozen indices: sorted and distinct in plain Python (np.unique costs more)
    return np.array(sorted(set(spread.tolist()) | set((top * stride).tolist())),
                    dtype=np.int64)


def fingerprint(coords, reference=None, rows=None):
    """The fingerprint (a short string) of writing ``coords`` ((N, 3)) into a key
    (``rows``: :func:`reference_rows` of ``reference``, if known)."""
    c = np.ascontiguousarray(coords, dtype=np.float32).reshape(-1, 3)
    # Only the sampled rows of the reference are read (converted to float32 there).
    ref = None if reference is None else np.asarray(reference).reshape(-1, 3)
    idx = sample_indices(c, ref, rows)
    return f"{_VERSION};{len(c)};{','.join(str(int(i)) for i in idx)};{c[idx].tobytes().hex()}"


def _parse(fp):
    parts = fp.split(";") if isinstance(fp, str) else ()
    if len(parts) != 4 or parts[0] != _VERSION:
        return None
    try:
        count = int(parts[1])
        idx = [int(i) for i in parts[2].split(",")] if parts[2] else []
        want = bytes.fromhex(parts[3])
    except ValueError:
        return None
    if not idx or len(want) != 12 * len(idx) or min(idx) < 0 or max(idx) >= count:
        return None
    return count, idx, want


def fingerprint_count(fp):
    """The vertex count a fingerprint was taken at, or None when it is not one."""
    parsed = _parse(fp)
    return None if parsed is None else parsed[0]


def holds(kb, fp):
    """Does shape key ``kb`` still hold the write that ``fp`` describes?"""
    parsed = _parse(fp)
    if parsed is None:
        return False
    count, idx, want = parsed
    points = kb.points
    if len(points) != count:
        return False
    got = np.array([points[i].co[:] for i in idx], dtype=np.float32)
    return got.tobytes() == want


def is_legacy_live_name(name):
    return bool(_LEGACY_LIVE.match(name))


def live_fingerprint(keys):
    value = keys.get(FINGERPRINT_PROP) if keys is not None else None
    return value if isinstance(value, str) else ""


def set_live_fingerprint(keys, fp):
    """Stored without an RNA update (no re-evaluation, no undo step of its own)."""
    if keys.get(FINGERPRINT_PROP) != fp:
        keys[FINGERPRINT_PROP] = fp


def clear_live_fingerprint(keys):
    if keys is not None and FINGERPRINT_PROP in keys:
        del keys[FINGERPRINT_PROP]


# -- bake keys: "name<TAB>fingerprint" lines ---------------------------------------------
def bake_entries(bake_keys):
    """[(name, fingerprint or "")] of a stack's bake list; only names Bake makes count."""
    out = []
    for line in bake_keys.split("\n"):
        name, _, fp = line.partition("\t")
        if name.startswith(BAKE_PREFIX):
            out.append((name, fp))
    return out


def morph_key_names(stack):
    """Names of the shape keys the stack claims (its live key and baked keys): never part
    of the rest shape, never a blend-space target."""
    names = {stack.live_key} if stack.live_key else set()
    names.update(name for name, _fp in bake_entries(stack.bake_keys))
    return names


def format_bake_entries(entries):
    return "\n".join(f"{name}\t{fp}" if fp else name for name, fp in entries)


def owned_bake_key(keys, name, fp):
    """The baked key ``name`` when it is still what Bake wrote (legacy entries without a
    fingerprint: by name), else None."""
    kb = keys.key_blocks.get(name) if keys is not None else None
    if kb is None or kb == keys.reference_key:
        return None
    if fp and not holds(kb, fp):
        return None
    return kb
