"""Decoding depth PNGs and masks: every kind of bad input gets its own error."""

from __future__ import annotations

import io
import zlib

import numpy as np
import pytest
from PIL import Image

from perception.depth import decode_depth_png, decode_mask_png, encode_depth_png
from reasoner.errors import InputTooLarge, InvalidInput


def _png(arr: np.ndarray, mode: str | None = None) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr, mode=mode).save(buf, format="PNG") if mode else Image.fromarray(arr).save(
        buf, format="PNG"
    )
    return buf.getvalue()


def test_round_trip() -> None:
    depth = np.arange(12, dtype=np.uint16).reshape(3, 4) * 1000
    assert np.array_equal(decode_depth_png(encode_depth_png(depth)), depth)


def test_not_a_png() -> None:
    with pytest.raises(InvalidInput, match="not a PNG"):
        decode_depth_png(b"GIF89a....")
    with pytest.raises(InvalidInput, match="empty"):
        decode_depth_png(b"")


def test_eight_bit_is_not_depth() -> None:
    with pytest.raises(InvalidInput, match="16-bit"):
        decode_depth_png(_png(np.zeros((4, 4), np.uint8)))
    with pytest.raises(InvalidInput, match="16-bit"):
        decode_depth_png(_png(np.zeros((4, 4, 3), np.uint8)))


def test_truncated_png() -> None:
    data = encode_depth_png(np.full((50, 50), 1234, np.uint16))
    with pytest.raises(InvalidInput):
        decode_depth_png(data[: len(data) // 2])


def test_oversized_image_is_413_before_decoding() -> None:
    data = encode_depth_png(np.ones((100, 100), np.uint16))
    with pytest.raises(InputTooLarge, match="more than the limit"):
        decode_depth_png(data, max_pixels=5000)


def _bomb(width: int, height: int) -> bytes:
    """A valid 16-bit PNG header claiming a huge image over a tiny compressed stream."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            len(body).to_bytes(4, "big") + kind + body + zlib.crc32(kind + body).to_bytes(4, "big")
        )

    ihdr = width.to_bytes(4, "big") + height.to_bytes(4, "big") + bytes([16, 0, 0, 0, 0])
    row = b"\x00" + b"\x00" * (2 * width)
    comp = zlib.compressobj(9)
    idat = b"".join(comp.compress(row) for _ in range(16)) + comp.flush()
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def test_decompression_bomb_is_refused() -> None:
    with pytest.raises(InputTooLarge):
        decode_depth_png(_bomb(60000, 60000))


def test_mask() -> None:
    mask = np.zeros((3, 4), np.uint8)
    mask[1, 2] = 255
    got = decode_mask_png(_png(mask), (3, 4))
    assert got.dtype == bool and got.sum() == 1 and got[1, 2]
    with pytest.raises(InvalidInput, match="depth crop"):
        decode_mask_png(_png(mask), (4, 4))
    with pytest.raises(InvalidInput, match="8-bit"):
        decode_mask_png(encode_depth_png(np.zeros((3, 4), np.uint16)), (3, 4))
