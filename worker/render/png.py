"""PNG files of RGBA pixel arrays with the standard library (zlib), no imaging library.

``encode_png`` writes 8-bit RGBA with the Sub filter on every row (one vectorized difference);
``decode_png`` reads back what it wrote (filters None, Sub and Up, no interlace): enough for
tests and for the worker's own files, not a general reader.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}  # colour type -> samples per pixel


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def encode_png(rgba: np.ndarray, *, level: int = 6) -> bytes:
    """rgba : (h, w, 4) uint8 → the bytes of a PNG file."""
    if rgba.dtype != np.uint8 or rgba.ndim != 3 or rgba.shape[2] != 4:
        raise ValueError(f"expected (h, w, 4) uint8, got {rgba.shape} {rgba.dtype}")
    h, w, _ = rgba.shape
    rows = rgba.reshape(h, w * 4)
    filtered = rows.copy()
    filtered[:, 4:] -= rows[:, :-4]  # Sub: each byte minus the same channel of the pixel to its left (mod 256)
    raw = np.concatenate([np.ones((h, 1), np.uint8), filtered], axis=1)
    header = struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)
    return _SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(raw.tobytes(), level)) \
        + _chunk(b"IEND", b"")


def decode_png(data: bytes) -> np.ndarray:
    """The pixels of an 8-bit, non-interlaced PNG whose rows use filters None, Sub or Up:
    (h, w, channels) uint8. Raises ValueError on anything else."""
    if not data.startswith(_SIGNATURE):
        raise ValueError("not a PNG file")
    pos, idat, header = len(_SIGNATURE), bytearray(), None
    while pos < len(data):
        (length,), kind = struct.unpack(">I", data[pos:pos + 4]), data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if zlib.crc32(kind + body) != struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])[0]:
            raise ValueError(f"bad CRC in chunk {kind!r}")
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
        pos += 12 + length
    if header is None:
        raise ValueError("no IHDR chunk")
    w, h, depth, colour, _, _, interlace = header
    if depth != 8 or interlace or colour not in _CHANNELS:
        raise ValueError(f"unsupported PNG (bit depth {depth}, colour type {colour}, interlace {interlace})")
    c = _CHANNELS[colour]
    raw = np.frombuffer(zlib.decompress(bytes(idat)), np.uint8).reshape(h, 1 + w * c)
    filters, rows = raw[:, 0], raw[:, 1:].copy()
    for y in range(h):  # rows depend on the row above (Up), so one row at a time
        if filters[y] == 1:
            rows[y] = np.cumsum(rows[y].reshape(w, c), axis=0, dtype=np.uint8).reshape(-1)
        elif filters[y] == 2 and y:
            rows[y] += rows[y - 1]
        elif filters[y] not in (0, 2):
            raise ValueError(f"unsupported row filter {filters[y]}")
    return rows.reshape(h, w, c)
