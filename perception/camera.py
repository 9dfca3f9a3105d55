"""Pinhole intrinsics of the full camera frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

from reasoner.errors import InvalidInput


@dataclass(frozen=True, slots=True)
class Intrinsics:
    """``fx``, ``fy`` (pixels), ``cx``, ``cy`` (pixels) and the frame size."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        vals = (self.fx, self.fy, self.cx, self.cy)
        if not all(math.isfinite(v) for v in vals):
            raise InvalidInput("intrinsics must be finite numbers")
        if self.fx <= 0 or self.fy <= 0:
            raise InvalidInput(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        if self.width <= 0 or self.height <= 0 or self.width > 100_000 or self.height > 100_000:
            raise InvalidInput(f"frame size {self.width}x{self.height} makes no sense")
        if not (0 <= self.cx <= self.width and 0 <= self.cy <= self.height):
            raise InvalidInput(
                f"principal point ({self.cx}, {self.cy}) lies outside the "
                f"{self.width}x{self.height} frame"
            )


#: The KMi robot's Orbbec Astra Pro (``shared/kmi/camera-intrinsics.txt``).
KMI_ASTRA = Intrinsics(
    fx=570.342224121, fy=570.342224121, cx=314.5, cy=235.5, width=640, height=480
)
