"""Ranking validation against the size knowledge base, hard and soft, with explanations.

*Hard* (the paper): keep the entries whose class admits every observed quality of the
feature set; if none survives, keep the ML ranking and say so.

*Soft* (beyond the paper): re-score every entry by how plausible the measured size is for
its class, so that a measurement near a bin edge or a class prior that is slightly off
lowers a class instead of removing it. For a feature measured as ``x`` with log-normal
uncertainty σ (``ln x`` ~ N(ln x̂, σ²)), the plausibility of class ``c`` is the probability
that the true value lies in one of the bins ``c`` admits::

    p_f(c) = max(floor, Σ_{bins b admitted by c} Φ((ln hi_b − ln x̂)/σ) − Φ((ln lo_b − ln x̂)/σ))

The aspect ratio is treated the same way on ``ln(h/w)``, with TTW above ``ln ω`` and WTT
below ``−ln ω``. The entry's score moves by ``τ · Σ_f −ln p_f(c)`` in the score's own
units (added to a distance, subtracted from a similarity), and the ranking is re-sorted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from reasoner.errors import InvalidInput
from reasoner.kb import KBClass, KnowledgeBase, code_of
from reasoner.qualities import (
    FLATNESS_NOTATION,
    Area,
    AspectRatio,
    Feature,
    FeatureSet,
    Qualities,
    Thickness,
)
from reasoner.quantise import Bin, Thresholds
from reasoner.ranking import Entry, Ranking, ScoreKind

FEATURE_NAMES = {
    Feature.AREA: "front area",
    Feature.THICKNESS: "thickness",
    Feature.FLAT: "flatness",
    Feature.ASPECT_RATIO: "aspect ratio",
}


def observed_codes(
    area: str | None = None,
    thickness: str | None = None,
    flat: bool | None = None,
    aspect_ratio: str | None = None,
) -> dict[Feature, str]:
    """Validate API values (any subset) and map them to the ontology's codes."""
    out: dict[Feature, str] = {}
    try:
        if area is not None:
            out[Feature.AREA] = Area(area).value
        if thickness is not None:
            out[Feature.THICKNESS] = Thickness(thickness).value
        if flat is not None:
            out[Feature.FLAT] = FLATNESS_NOTATION[bool(flat)]
        if aspect_ratio is not None:
            out[Feature.ASPECT_RATIO] = AspectRatio(aspect_ratio).value
    except ValueError as exc:
        raise InvalidInput(
            f"{exc}; area is one of {', '.join(a.value for a in Area)}, thickness one of "
            f"{', '.join(t.value for t in Thickness)}, aspect_ratio one of "
            f"{', '.join(r.value for r in AspectRatio)}"
        ) from None
    return out


@dataclass(frozen=True, slots=True)
class RuledOut:
    """A class of the ranking that the size rules out, and why."""

    label: str
    feature: Feature
    observed: str
    admits: tuple[str, ...]

    @property
    def reason(self) -> str:
        return (
            f"{self.label}: {FEATURE_NAMES[self.feature]} {self.observed}, admits "
            f"{'|'.join(self.admits) or 'nothing'}"
        )


@dataclass(frozen=True)
class Validation:
    """The validated ranking, what was removed or lowered, and notes."""

    ranking: Ranking
    plausible: list[str]
    ruled_out: list[RuledOut] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def _first_violation(cls: KBClass, observed: dict[Feature, str]) -> RuledOut | None:
    for feature, code in observed.items():
        if not cls.admits(feature, code):
            return RuledOut(cls.label, feature, code, cls.admissible_codes(feature))
    return None


def observed_for(qualities: Qualities, features: FeatureSet) -> dict[Feature, str]:
    return {f: code_of(f, qualities.value(f)) for f in features.features}


def hard_validate(
    ranking: Ranking, qualities: Qualities, features: FeatureSet, kb: KnowledgeBase
) -> Validation:
    """Keep the entries whose class admits the observed qualities (the paper's rule)."""
    observed = observed_for(qualities, features)
    allowed = kb.plausible_set(observed)
    ruled = [
        r
        for label in ranking.classes()
        if label not in allowed and (r := _first_violation(kb.classes[label], observed))
    ]
    plausible = kb.plausible(observed)
    kept = tuple(e for e in ranking.entries if e.label in allowed)
    if not kept:
        return Validation(
            ranking,
            plausible,
            ruled,
            ["no entry of the ranking admits the observed size: the ML ranking is kept"],
        )
    return Validation(Ranking(kept, ranking.score_kind), plausible, ruled)


# ---------------------------------------------------------------------------- soft


@dataclass(frozen=True, slots=True)
class SoftParams:
    """Uncertainty of the measurements (log-space σ), floor and weight τ of the penalty."""

    area_sigma: float = 0.35
    depth_sigma: float = 0.8
    ratio_sigma: float = 0.2
    floor: float = 0.02
    tau: float = 0.02

    def __post_init__(self) -> None:
        if min(self.area_sigma, self.depth_sigma, self.ratio_sigma) <= 0:
            raise InvalidInput("soft validation sigmas must be positive")
        if not 0 < self.floor <= 1 or self.tau < 0:
            raise InvalidInput("soft validation needs 0 < floor <= 1 and tau >= 0")


def _phi(z: float) -> float:
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


def _mass(lo: float | None, hi: float | None, mu: float, sigma: float) -> float:
    """P(lo <= X < hi) for X ~ N(mu, sigma²); bounds in the log domain, None = unbounded."""
    a = 0.0 if lo is None else _phi((lo - mu) / sigma)
    b = 1.0 if hi is None else _phi((hi - mu) / sigma)
    return max(0.0, b - a)


def _log_bounds(b: Bin) -> tuple[float | None, float | None]:
    lo = None if b.lower is None or b.lower <= 0 else math.log(b.lower)
    hi = None if b.upper is None else math.log(b.upper)
    return lo, hi


@dataclass(frozen=True, slots=True)
class SizeMeasurement:
    """What the reasoner needs of a size estimate (metres, m², pixels)."""

    front_area_m2: float
    depth_m: float
    width_px: float
    height_px: float


def bin_masses(
    feature: Feature, m: SizeMeasurement, th: Thresholds, p: SoftParams
) -> dict[str, float]:
    """For each bin (code) of ``feature``, the probability that the true value lies in it."""
    if feature is Feature.ASPECT_RATIO:
        mu = math.log(max(m.height_px, 1e-9) / max(m.width_px, 1e-9))
        ttw, wtt = math.log(th.ttw_min_ratio), -math.log(th.wtt_min_ratio)
        return {
            "TTW": _mass(ttw, None, mu, p.ratio_sigma),
            "EQ": _mass(wtt, ttw, mu, p.ratio_sigma),
            "WTT": _mass(None, wtt, mu, p.ratio_sigma),
        }
    if feature is Feature.AREA:
        bins, x, sigma = th.area, m.front_area_m2, p.area_sigma
    elif feature is Feature.THICKNESS:
        bins, x, sigma = th.thickness, m.depth_m, p.depth_sigma
    else:
        bins, x, sigma = th.flatness, m.depth_m, p.depth_sigma
    mu = math.log(max(x, 1e-6))
    return {b.notation: _mass(*_log_bounds(b), mu, sigma) for b in bins}


def soft_validate(
    ranking: Ranking,
    measurement: SizeMeasurement,
    qualities: Qualities,
    features: FeatureSet,
    kb: KnowledgeBase,
    params: SoftParams,
) -> Validation:
    """Re-score every entry by the plausibility of the measured size for its class.

    The bins' probabilities are computed once per detection; a class's plausibility is the
    sum over the bins it admits.
    """
    observed = observed_for(qualities, features)
    masses = {f: bin_masses(f, measurement, kb.thresholds, params) for f in features.features}
    penalty: dict[str, float] = {}
    lowered = []
    for label in ranking.classes():
        cls = kb.classes[label]
        nats = 0.0
        for feature, per_bin in masses.items():
            allowed = cls.admissible.get(feature)
            mass = 1.0 if allowed is None else sum(per_bin[c] for c in allowed)
            nats -= math.log(max(params.floor, min(1.0, mass)))
        penalty[label] = params.tau * nats
        if nats > 0 and (r := _first_violation(cls, observed)) is not None:
            lowered.append(r)
    sign = 1.0 if ranking.score_kind is ScoreKind.DISTANCE else -1.0
    rescored = [Entry(e.label, e.score + sign * penalty[e.label]) for e in ranking.entries]
    order = sorted(range(len(rescored)), key=lambda i: (sign * rescored[i].score, i))
    return Validation(
        Ranking(tuple(rescored[i] for i in order), ranking.score_kind),
        kb.plausible(observed),
        lowered,
    )
