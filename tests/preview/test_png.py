"""worker/render/png.py: what encode_png writes, decode_png reads back bit for bit."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from worker.render.png import decode_png, encode_png


@pytest.mark.parametrize("shape", [(1, 1, 4), (7, 13, 4), (64, 32, 4)])
def test_encode_png_round_trips(shape: tuple[int, int, int]):
    rgba = np.random.default_rng(0).integers(0, 256, shape, dtype=np.uint8)
    data = encode_png(rgba)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(decode_png(data), rgba)


def test_encode_png_refuses_other_arrays():
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((4, 4, 3), np.uint8))


def test_decode_png_checks_crc():
    data = bytearray(encode_png(np.zeros((2, 2, 4), np.uint8)))
    data[20] ^= 1  # inside IHDR
    with pytest.raises(ValueError, match="CRC"):
        decode_png(bytes(data))


def test_decode_png_reads_filter_up():
    rows = np.array([[1, 2, 3, 4], [10, 20, 30, 40]], np.uint8)  # one RGBA pixel per row
    up = np.array([[0, *rows[0]], [2, *(rows[1] - rows[0])]], np.uint8)
    ihdr = (1).to_bytes(4, "big") + (2).to_bytes(4, "big") + bytes([8, 6, 0, 0, 0])

    def chunk(kind: bytes, body: bytes) -> bytes:
        return len(body).to_bytes(4, "big") + kind + body + zlib.crc32(kind + body).to_bytes(4, "big")

    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(up.tobytes())) + chunk(b"IEND", b"")
    np.testing.assert_array_equal(decode_png(data).reshape(2, 4), rows)
