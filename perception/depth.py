"""Decoding and checking depth crops and masks.

Depth crops are 16-bit single-channel PNGs, 0 meaning "no reading". Decoding checks the
header before it decompresses anything, so a decompression bomb or an oversized image is
refused without allocating it.
"""

from __future__ import annotations

import io
import warnings

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from reasoner.errors import InputTooLarge, InvalidInput

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_SIXTEEN_BIT_MODES = {"I;16", "I;16B", "I;16L", "I"}


def _open_png(data: bytes, what: str, max_pixels: int) -> Image.Image:
    if not data:
        raise InvalidInput(f"the {what} is empty")
    if not data.startswith(PNG_SIGNATURE):
        raise InvalidInput(f"the {what} is not a PNG (bad signature)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            img = Image.open(io.BytesIO(data), formats=["PNG"])
    except (Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
        raise InputTooLarge(f"the {what} is too large to decode: {exc}") from None
    except (OSError, ValueError, SyntaxError) as exc:
        raise InvalidInput(f"the {what} is not a readable PNG: {exc}") from None
    w, h = img.size
    if w <= 0 or h <= 0:
        raise InvalidInput(f"the {what} has no pixels")
    if w * h > max_pixels:
        raise InputTooLarge(
            f"the {what} has {w}x{h} = {w * h} pixels, more than the limit {max_pixels}"
        )
    return img


def _load(img: Image.Image, what: str) -> NDArray[np.generic]:
    try:
        img.load()
        return np.asarray(img)
    except (OSError, ValueError, SyntaxError, EOFError) as exc:
        raise InvalidInput(f"the {what} PNG is truncated or corrupt: {exc}") from None


def decode_depth_png(data: bytes, max_pixels: int = 640 * 480) -> NDArray[np.uint16]:
    """16-bit PNG bytes to a ``(H, W) uint16`` depth image (sensor units, 0 = no reading)."""
    img = _open_png(data, "depth image", max_pixels)
    if img.mode not in _SIXTEEN_BIT_MODES:
        raise InvalidInput(
            f"the depth image must be a 16-bit single-channel PNG, got mode {img.mode!r} "
            "(8-bit or colour images carry no usable depth)"
        )
    arr = np.asarray(_load(img, "depth image"), dtype=np.int64 if img.mode == "I" else None)
    if arr.dtype != np.uint16:
        if int(arr.min()) < 0 or int(arr.max()) > 65535:
            raise InvalidInput("depth values must fit 16 bits")
        arr = arr.astype(np.uint16)
    return np.ascontiguousarray(arr)


def decode_mask_png(
    data: bytes, shape: tuple[int, int], max_pixels: int = 640 * 480
) -> NDArray[np.bool_]:
    """8-bit (or 1-bit) PNG bytes to a ``(H, W) bool`` mask of the depth crop's shape."""
    img = _open_png(data, "mask", max_pixels)
    if img.mode not in ("L", "1", "P"):
        raise InvalidInput(f"the mask must be an 8-bit single-channel PNG, got mode {img.mode!r}")
    arr = _load(img, "mask")
    if arr.shape != shape:
        raise InvalidInput(
            f"the mask is {arr.shape[1]}x{arr.shape[0]}, the depth crop {shape[1]}x{shape[0]}"
        )
    return np.asarray(arr, dtype=np.uint8) > 0


def encode_depth_png(depth: NDArray[np.uint16]) -> bytes:
    """``(H, W) uint16`` depth to 16-bit PNG bytes (for clients and tests)."""
    if depth.ndim != 2 or depth.dtype != np.uint16:
        raise InvalidInput("expected a (H, W) uint16 array")
    buf = io.BytesIO()
    Image.fromarray(depth).save(buf, format="PNG")
    return buf.getvalue()
