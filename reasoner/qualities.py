"""The qualitative size vocabulary: feature values, feature sets.

The short codes here are the API's vocabulary; the ontology maps each to an individual via
``skos:notation`` and carries the thresholds. The knowledge base checks on load that the
two agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Area(StrEnum):
    """Front-area bins, smallest first."""

    XS = "XS"
    SMALL = "small"
    MEDIUM = "medium"
    LARGE = "large"
    XL = "XL"


class Thickness(StrEnum):
    """Depth bins on the four-bin scale, thinnest first."""

    FLAT = "flat"
    THIN = "thin"
    THICK = "thick"
    BULKY = "bulky"


class AspectRatio(StrEnum):
    """Aspect ratio of the 2D region."""

    TTW = "TTW"
    EQ = "EQ"
    WTT = "WTT"


#: ``skos:notation`` of the two flatness individuals.
FLATNESS_NOTATION = {True: "flat", False: "non-flat"}


class Feature(StrEnum):
    """A size feature that the knowledge base describes."""

    AREA = "area"
    THICKNESS = "thickness"
    FLAT = "flat"
    ASPECT_RATIO = "aspect_ratio"


class FeatureSet(StrEnum):
    """The paper's five ablations (Section 4.2)."""

    AREA = "area"
    AREA_FLAT = "area+flat"
    AREA_THIN = "area+thin"
    AREA_FLAT_AR = "area+flat+AR"
    AREA_THIN_AR = "area+thin+AR"

    @property
    def features(self) -> tuple[Feature, ...]:
        return _FEATURES[self]


_FEATURES: dict[FeatureSet, tuple[Feature, ...]] = {
    FeatureSet.AREA: (Feature.AREA,),
    FeatureSet.AREA_FLAT: (Feature.AREA, Feature.FLAT),
    FeatureSet.AREA_THIN: (Feature.AREA, Feature.THICKNESS),
    FeatureSet.AREA_FLAT_AR: (Feature.AREA, Feature.FLAT, Feature.ASPECT_RATIO),
    FeatureSet.AREA_THIN_AR: (Feature.AREA, Feature.THICKNESS, Feature.ASPECT_RATIO),
}


@dataclass(frozen=True, slots=True)
class Qualities:
    """The qualitative description of one observed object."""

    area: Area
    thickness: Thickness
    flat: bool
    aspect_ratio: AspectRatio

    def value(self, feature: Feature) -> str | bool:
        """The observed value of ``feature`` (a short code, or a bool for flatness)."""
        return {
            Feature.AREA: self.area.value,
            Feature.THICKNESS: self.thickness.value,
            Feature.FLAT: self.flat,
            Feature.ASPECT_RATIO: self.aspect_ratio.value,
        }[feature]

    def as_dict(self) -> dict[str, str | bool]:
        return {
            "area": self.area.value,
            "thickness": self.thickness.value,
            "flat": self.flat,
            "aspect_ratio": self.aspect_ratio.value,
        }
