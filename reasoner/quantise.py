"""Quantisation: measured sizes to qualitative values, with thresholds read from the ontology.

The paper's parameters (Section 4.3) are T = {0.007, 0.05, 0.35, 0.79} m² on the front area
(a bin includes its lower bound), Λ = {0.1, 0.2, 0.4} m on depth (a bin includes its upper
bound), λ0 = 0.1 m for flat, ω = 1.4 on the 2D aspect ratio. None of them is written here:
:class:`Thresholds` is what :mod:`reasoner.kb` reads from the bins' bounds in the ontology.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from reasoner.errors import InvalidInput, OntologyError
from reasoner.qualities import Area, AspectRatio, Qualities, Thickness


@dataclass(frozen=True, slots=True)
class Bin:
    """One qualitative value with the interval of measurements it covers."""

    notation: str
    ordinal: int
    lower: float | None = None
    lower_inclusive: bool = True
    upper: float | None = None
    upper_inclusive: bool = False

    def contains(self, x: float) -> bool:
        if self.lower is not None and (
            x < self.lower or (x == self.lower and not self.lower_inclusive)
        ):
            return False
        return not (
            self.upper is not None
            and (x > self.upper or (x == self.upper and not self.upper_inclusive))
        )

    def as_dict(self) -> dict[str, object]:
        return {
            "notation": self.notation,
            "ordinal": self.ordinal,
            "lower": self.lower,
            "lower_inclusive": self.lower_inclusive,
            "upper": self.upper,
            "upper_inclusive": self.upper_inclusive,
        }


def check_partition(name: str, bins: tuple[Bin, ...]) -> list[str]:
    """Problems that stop ``bins`` (sorted by ordinal) from partitioning the half line."""
    problems = []
    if not bins:
        return [f"{name}: no bins"]
    if bins[0].lower not in (None, 0.0):
        problems.append(f"{name}: the first bin {bins[0].notation!r} has a lower bound")
    if bins[-1].upper is not None:
        problems.append(f"{name}: the last bin {bins[-1].notation!r} has an upper bound")
    for a, b in itertools.pairwise(bins):
        if a.upper is None or b.lower is None or a.upper != b.lower:
            problems.append(
                f"{name}: bins {a.notation!r} and {b.notation!r} do not meet "
                f"(upper {a.upper}, lower {b.lower})"
            )
        elif a.upper_inclusive == b.lower_inclusive:
            problems.append(
                f"{name}: exactly one of {a.notation!r} and {b.notation!r} must include {a.upper}"
            )
    return problems


@dataclass(frozen=True, slots=True)
class Thresholds:
    """The bins of each feature, smallest first, and the aspect-ratio cutoffs."""

    area: tuple[Bin, ...]
    thickness: tuple[Bin, ...]
    flatness: tuple[Bin, ...]
    ttw_min_ratio: float
    wtt_min_ratio: float

    def __post_init__(self) -> None:
        problems = (
            check_partition("front area", self.area)
            + check_partition("thickness", self.thickness)
            + check_partition("flatness", self.flatness)
        )
        if not (self.ttw_min_ratio >= 1.0 and self.wtt_min_ratio >= 1.0):
            problems.append("aspect ratio: the TTW and WTT bounds must be at least 1")
        if problems:
            raise OntologyError("the ontology's thresholds are not usable", problems)

    def as_dict(self) -> dict[str, object]:
        return {
            "area": {"unit": "m2", "bins": [b.as_dict() for b in self.area]},
            "thickness": {"unit": "m", "bins": [b.as_dict() for b in self.thickness]},
            "flatness": {"unit": "m", "bins": [b.as_dict() for b in self.flatness]},
            "aspect_ratio": {
                "unit": "ratio",
                "ttw_min_ratio": self.ttw_min_ratio,
                "wtt_min_ratio": self.wtt_min_ratio,
            },
        }


def _bin_of(x: float, bins: tuple[Bin, ...], what: str) -> str:
    if not math.isfinite(x) or x < 0:
        raise InvalidInput(f"{what} must be a finite non-negative number, got {x}")
    for b in bins:
        if b.contains(x):
            return b.notation
    raise InvalidInput(f"{what} {x} falls in no bin")  # unreachable for a checked partition


def area_bin(front_area_m2: float, th: Thresholds) -> Area:
    """Front area (m²) to its bin: XS < T1 <= small < T2 <= ... <= XL."""
    return Area(_bin_of(front_area_m2, th.area, "front area"))


def thickness_bin(depth_m: float, th: Thresholds) -> Thickness:
    """Depth (m) to its four-bin thickness: flat <= Λ1 < thin <= Λ2 < thick <= Λ3 < bulky."""
    return Thickness(_bin_of(depth_m, th.thickness, "depth"))


def is_flat(depth_m: float, th: Thresholds) -> bool:
    """Depth (m) to flat (True, depth <= λ0) or non-flat."""
    return _bin_of(depth_m, th.flatness, "depth") == "flat"


def aspect_ratio(width_px: float, height_px: float, th: Thresholds) -> AspectRatio:
    """2D region size (pixels) to TTW (h >= w, h/w >= ω), WTT (w > h, w/h >= ω) or EQ."""
    if not (width_px > 0 and height_px > 0):
        raise InvalidInput(f"region width and height must be positive, got {width_px}x{height_px}")
    if height_px >= width_px and height_px / width_px >= th.ttw_min_ratio:
        return AspectRatio.TTW
    if width_px > height_px and width_px / height_px >= th.wtt_min_ratio:
        return AspectRatio.WTT
    return AspectRatio.EQ


def quantise(
    front_area_m2: float, depth_m: float, width_px: float, height_px: float, th: Thresholds
) -> Qualities:
    """All four qualities of one measurement."""
    return Qualities(
        area=area_bin(front_area_m2, th),
        thickness=thickness_bin(depth_m, th),
        flat=is_flat(depth_m, th),
        aspect_ratio=aspect_ratio(width_px, height_px, th),
    )
