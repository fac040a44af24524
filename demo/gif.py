# SPDX-License-Identifier: GPL-3.0-or-later
"""A small animated-GIF writer (numpy + Python, no other package): one global palette of at
most 255 colours (median cut), LZW-compressed frames, and frame differencing (pixels that
did not change are transparent, each frame cropped to the box that changed), looping
forever.

``write(path, frames, delay_cs)`` with frames as (H, W, 3) uint8 arrays. ``decode(data)``
reads such a file back (used by the tests to check the encoder)."""

import struct

import numpy as np

TRANSPARENT = 255          # palette index kept for "unchanged since the previous frame"
_MAX_CODE = 4096


def palette(frames, colours=255):
    """(palette (K, 3) uint8, lookup from 15-bit colour keys to palette index) by median
    cut: the colours of all frames in 5-bit-per-channel bins, weighted by their pixel
    counts; the box with the largest ``range * sqrt(pixels)`` is split at the weighted
    median of its widest channel until there are ``colours`` boxes; each palette colour is
    its box's mean. Deterministic (stable sorts, first maximum)."""
    counts = np.zeros(1 << 15, dtype=np.int64)
    sums = np.zeros((1 << 15, 3), dtype=np.float64)
    for frame in frames:
        keys = _keys(frame)
        counts += np.bincount(keys, minlength=1 << 15)
        flat = frame.reshape(-1, 3).astype(np.float64)
        for ch in range(3):
            sums[:, ch] += np.bincount(keys, weights=flat[:, ch], minlength=1 << 15)
    used = np.flatnonzero(counts)
    weight = counts[used].astype(np.float64)
    colour = sums[used] / weight[:, None]
    boxes = [np.arange(len(used))]

    def score(box):
        if len(box) < 2:
            return -1.0
        spread = colour[box].max(axis=0) - colour[box].min(axis=0)
        return float(spread.max()) * float(np.sqrt(weight[box].sum()))

    scores = [score(boxes[0])]
    while len(boxes) < colours:
        best = int(np.argmax(scores))
        if scores[best] <= 0.0:
            break
        box = boxes[best]
        ch = int(np.argmax(colour[box].max(axis=0) - colour[box].min(axis=0)))
        box = box[np.argsort(colour[box, ch], kind="stable")]
        cumulative = np.cumsum(weight[box])
        cut = int(np.searchsorted(cumulative, cumulative[-1] / 2.0))
        cut = min(max(cut, 1), len(box) - 1)
        boxes[best], scores[best] = box[:cut], score(box[:cut])
        boxes.append(box[cut:])
        scores.append(score(box[cut:]))
    pal = np.empty((len(boxes), 3), dtype=np.uint8)
    lookup = np.zeros(1 << 15, dtype=np.uint8)
    for i, box in enumerate(boxes):
        mean = (colour[box] * weight[box, None]).sum(axis=0) / weight[box].sum()
        pal[i] = np.clip(np.round(mean), 0, 255).astype(np.uint8)
        lookup[used[box]] = i
    return pal, lookup


def _keys(frame):
    f = frame.reshape(-1, 3).astype(np.int64) >> 3
    return (f[:, 0] << 10) | (f[:, 1] << 5) | f[:, 2]


def lzw(indices, min_code_size=8):
    """GIF LZW of a sequence of palette indices (bytes): codes of growing width, packed
    least significant bit first; a clear code when the 12-bit table is full."""
    clear = 1 << min_code_size
    end = clear + 1
    out = bytearray()
    acc = 0
    nbits = 0
    size = min_code_size + 1
    next_code = end + 1
    table = {}

    def emit(code, size):
        nonlocal acc, nbits
        acc |= code << nbits
        nbits += size
        while nbits >= 8:
            out.append(acc & 255)
            acc >>= 8
            nbits -= 8

    data = bytes(indices)
    emit(clear, size)
    if not data:
        emit(end, size)
        if nbits:
            out.append(acc & 255)
        return bytes(out)
    prefix = data[0]
    get = table.get
    for byte in data[1:]:
        key = (prefix << 8) | byte
        code = get(key)
        if code is not None:
            prefix = code
            continue
        emit(prefix, size)
        if next_code < _MAX_CODE:
            table[key] = next_code
            next_code += 1
            if next_code == (1 << size) + 1 and size < 12:
                size += 1
        else:
            emit(clear, size)
            table.clear()
            get = table.get
            size = min_code_size + 1
            next_code = end + 1
        prefix = byte
    emit(prefix, size)
    # The decoder adds an entry for the last code too: it may need the wider size.
    if next_code == (1 << size) and size < 12:
        size += 1
    emit(end, size)
    if nbits:
        out.append(acc & 255)
    return bytes(out)


def _blocks(data):
    out = bytearray()
    for i in range(0, len(data), 255):
        chunk = data[i:i + 255]
        out.append(len(chunk))
        out += chunk
    out.append(0)
    return bytes(out)


def encode(frames, delay_cs=8):
    """The bytes of a looping GIF of ``frames`` ((H, W, 3) uint8, all one size)."""
    frames = [np.ascontiguousarray(f[..., :3], dtype=np.uint8) for f in frames]
    if not frames:
        raise ValueError("encode: no frames")
    h, w = frames[0].shape[:2]
    if any(f.shape[:2] != (h, w) for f in frames):
        raise ValueError("encode: frames differ in size")
    pal, lookup = palette(frames)
    table = np.zeros((256, 3), dtype=np.uint8)
    table[:len(pal)] = pal
    out = bytearray(b"GIF89a")
    out += struct.pack("<HHBBB", w, h, 0xF7, 0, 0)         # global table of 256 colours
    out += table.tobytes()
    out += b"\x21\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00"   # loop forever
    previous = None
    for frame in frames:
        index = lookup[_keys(frame)].reshape(h, w)
        if previous is None:
            box, pixels = (0, 0, w, h), index
        else:
            changed = index != previous
            if not changed.any():
                changed[0, 0] = True                         # a 1-pixel frame keeps the delay
            rows = np.flatnonzero(changed.any(axis=1))
            cols = np.flatnonzero(changed.any(axis=0))
            top, bottom, left, right = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
            pixels = np.where(changed, index, TRANSPARENT)[top:bottom, left:right]
            box = (int(left), int(top), int(right - left), int(bottom - top))
        # Graphic control: keep the previous frame under this one, transparent index 255.
        out += struct.pack("<BBBBHBB", 0x21, 0xF9, 4, (1 << 2) | 1, delay_cs, TRANSPARENT, 0)
        out += b"\x2c" + struct.pack("<HHHHB", *box, 0)
        out.append(8)
        out += _blocks(lzw(np.ascontiguousarray(pixels).tobytes()))
        previous = index
    out.append(0x3B)
    return bytes(out)


def write(path, frames, delay_cs=8):
    data = encode(frames, delay_cs)
    with open(path, "wb") as fh:
        fh.write(data)
    return len(data)


# ---------------------------------------------------------------------------- decoding

def _unlzw(data, min_code_size):
    """The textbook GIF LZW decoder (the reader's side, independent of :func:`lzw`)."""
    clear = 1 << min_code_size
    end = clear + 1
    pos = 0
    nbits_total = len(data) * 8
    out = bytearray()
    value = int.from_bytes(data, "little")

    def reset():
        return [bytes([i]) for i in range(clear)] + [b"", b""], min_code_size + 1

    table, size = reset()
    prev = None
    while pos + size <= nbits_total:
        code = (value >> pos) & ((1 << size) - 1)
        pos += size
        if code == clear:
            table, size = reset()
            prev = None
            continue
        if code == end:
            break
        if prev is None:
            entry = table[code]
        else:
            if code < len(table):
                entry = table[code]
                new = table[prev] + entry[:1]
            elif code == len(table):
                entry = table[prev] + table[prev][:1]
                new = entry
            else:
                raise ValueError(f"bad LZW code {code} (table has {len(table)})")
            if len(table) < _MAX_CODE:
                table.append(new)
            if len(table) == (1 << size) and size < 12:
                size += 1
        out += entry
        prev = code
    return bytes(out)


def decode(data):
    """Frames ((H, W, 3) uint8, composed as a viewer shows them) of a GIF written by
    :func:`encode` (global palette, transparency and "do not dispose" frames)."""
    if data[:6] not in (b"GIF89a", b"GIF87a"):
        raise ValueError("decode: not a GIF")
    w, h, packed, _bg, _aspect = struct.unpack("<HHBBB", data[6:13])
    pos = 13
    table = None
    if packed & 0x80:
        n = 2 << (packed & 7)
        table = np.frombuffer(data[pos:pos + 3 * n], dtype=np.uint8).reshape(n, 3)
        pos += 3 * n
    canvas = np.zeros((h, w, 3), dtype=np.uint8)
    frames, transparent = [], None
    while pos < len(data):
        tag = data[pos]
        pos += 1
        if tag == 0x3B:
            break
        if tag == 0x21:
            label = data[pos]
            pos += 1
            body = bytearray()
            while data[pos]:
                body += data[pos + 1:pos + 1 + data[pos]]
                pos += 1 + data[pos]
            pos += 1
            if label == 0xF9:
                transparent = body[3] if body[0] & 1 else None
            continue
        if tag != 0x2C:
            raise ValueError(f"decode: unexpected block {tag:#x}")
        left, top, fw, fh, _flags = struct.unpack("<HHHHB", data[pos:pos + 9])
        pos += 9
        min_code = data[pos]
        pos += 1
        body = bytearray()
        while data[pos]:
            body += data[pos + 1:pos + 1 + data[pos]]
            pos += 1 + data[pos]
        pos += 1
        pixels = np.frombuffer(_unlzw(bytes(body), min_code), dtype=np.uint8)
        if pixels.size < fw * fh:
            raise ValueError("decode: frame data too short")
        pixels = pixels[:fw * fh].reshape(fh, fw)
        region = canvas[top:top + fh, left:left + fw]
        keep = np.zeros(pixels.shape, bool) if transparent is None else pixels == transparent
        region[~keep] = table[pixels[~keep]]
        frames.append(canvas.copy())
    return frames
