"""A fast decoder for the PNGs the pipeline meets most: 8-bit grey, not interlaced, rows filtered with
None, Sub or Up (what ``cv2.imwrite`` writes, so the simulator's frames and ``hoverfuse convert``'s).

libpng through ``cv2.imread`` spends most of a 752×480 frame in zlib 1.2's inflate; libdeflate (the
``deflate`` package) inflates the same stream ~3× faster and releases the GIL, and the Up filter is a
running sum down the columns. Anything else (colour, 16 bit, palette, interlace, the Average and Paeth
filters, a bad CRC or checksum, ``deflate`` not installed) returns None, and the caller decodes the file
with cv2 as before. PNG is lossless, so both give the same pixels (tests/pyref/datasets/test_datasets_frames.py asserts it).
"""
from __future__ import annotations

import struct
import zlib

import numpy as np

try:
    import deflate as _deflate
    _crc32 = _deflate.crc32  # ~6x zlib 1.2's
except ImportError:  # optional: without it every frame goes through cv2
    _deflate = None
    _crc32 = zlib.crc32

SIGNATURE = b"\x89PNG\r\n\x1a\n"
FILTER_NONE, FILTER_SUB, FILTER_UP = 0, 1, 2
# chunks that cannot change the pixels cv2 returns; any other (tRNS, gAMA, sBIT, PLTE, …) goes to cv2
HARMLESS_CHUNKS = {b"IHDR", b"IDAT", b"IEND", b"tEXt", b"zTXt", b"iTXt", b"tIME", b"pHYs"}


def _chunks(data: bytes):
    """(type, payload) of each chunk, CRC checked; None on any structural problem."""
    out, i = [], len(SIGNATURE)
    while i + 12 <= len(data):
        (n,) = struct.unpack_from(">I", data, i)
        kind = data[i + 4:i + 8]
        end = i + 8 + n
        if end + 4 > len(data):
            return None
        if _crc32(data[i + 4:end]) != struct.unpack_from(">I", data, end)[0]:
            return None
        out.append((kind, data[i + 8:end]))
        if kind == b"IEND":
            return out
        i = end + 4
    return None


def _grey8_size(ihdr: bytes) -> tuple[int, int] | None:
    """(width, height) when the header is 8-bit grey, deflate, standard filters, not interlaced."""
    if len(ihdr) != 13:
        return None
    width, height, depth, colour, compression, filtering, interlace = struct.unpack(">IIBBBBB", ihdr)
    if (depth, colour, compression, filtering, interlace) != (8, 0, 0, 0, 0) or width == 0 or height == 0:
        return None
    return width, height


def _unfilter(raw: np.ndarray) -> np.ndarray | None:
    """Undo the row filters of an (h, 1 + w) scanline array; None for Average or Paeth rows."""
    kinds = raw[:, 0]
    rows = raw[:, 1:]
    if np.all(kinds[1:] == FILTER_UP) and kinds[0] in (FILTER_NONE, FILTER_UP):
        # Up on the first row adds a zero row above: all rows are one running sum (mod 256). In place on
        # a contiguous copy: 3x faster than np.cumsum of the strided view.
        out = np.ascontiguousarray(rows)
        return np.add.accumulate(out, axis=0, out=out)
    if np.any(kinds > FILTER_UP):
        return None
    out = np.empty_like(rows)
    previous = np.zeros(rows.shape[1], np.uint8)
    for r, kind in enumerate(kinds):
        if kind == FILTER_NONE:
            out[r] = rows[r]
        elif kind == FILTER_SUB:
            np.cumsum(rows[r], dtype=np.uint8, out=out[r])
        else:
            np.add(previous, rows[r], out=out[r])
        previous = out[r]
    return out


def decode_grey8(data: bytes) -> np.ndarray | None:
    """The (h, w) uint8 image of a PNG file's bytes, or None when this fast path does not apply."""
    if _deflate is None or not data.startswith(SIGNATURE):
        return None
    chunks = _chunks(data)
    if not chunks or chunks[0][0] != b"IHDR":
        return None
    size = _grey8_size(chunks[0][1])
    if size is None or any(kind not in HARMLESS_CHUNKS for kind, _ in chunks):
        return None
    width, height = size
    stream = b"".join(payload for kind, payload in chunks if kind == b"IDAT")
    try:
        raw = _deflate.zlib_decompress(stream, height * (width + 1))  # checks the Adler-32 too
    except Exception:  # corrupt stream: let cv2 say so in its own way
        return None
    if len(raw) != height * (width + 1):
        return None
    return _unfilter(np.frombuffer(raw, np.uint8).reshape(height, width + 1))
