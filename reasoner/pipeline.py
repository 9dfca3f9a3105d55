"""The hybrid step for one detection: quantise, select, validate, explain."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from reasoner.kb import KnowledgeBase
from reasoner.qualities import FeatureSet, Qualities
from reasoner.quantise import quantise
from reasoner.ranking import Ranking
from reasoner.selection import Scenario, SelectionRule, decide_scenario
from reasoner.validate import (
    RuledOut,
    SizeMeasurement,
    SoftParams,
    hard_validate,
    soft_validate,
)


class Mode(StrEnum):
    HARD = "hard"
    SOFT = "soft"


@dataclass(frozen=True)
class ReasonerConfig:
    """How to validate: feature set, mode, selection rule and soft parameters."""

    features: FeatureSet = FeatureSet.AREA_FLAT_AR
    mode: Mode = Mode.SOFT
    rule: SelectionRule = field(default_factory=SelectionRule)
    soft: SoftParams = field(default_factory=SoftParams)


@dataclass(frozen=True)
class Outcome:
    """Everything the service and the batch command report for one detection."""

    qualities: Qualities
    corrected: bool
    selection_reason: str
    plausible_classes: list[str]
    ranking: Ranking
    ruled_out: list[RuledOut]
    warnings: list[str]


def validate_ranking(
    kb: KnowledgeBase,
    ranking: Ranking,
    measurement: SizeMeasurement,
    config: ReasonerConfig,
    scenario: Scenario = Scenario.SELECTED,
    truth: str | None = None,
) -> Outcome:
    """Run ``ranking`` through selection and (if selected) validation against ``kb``."""
    ranking.check_labels(kb.classes)
    qualities = quantise(
        measurement.front_area_m2,
        measurement.depth_m,
        measurement.width_px,
        measurement.height_px,
        kb.thresholds,
    )
    decision = decide_scenario(ranking, scenario, config.rule, truth)
    if config.mode is Mode.SOFT:
        result = soft_validate(ranking, measurement, qualities, config.features, kb, config.soft)
    else:
        result = hard_validate(ranking, qualities, config.features, kb)
    if not decision.correct:
        return Outcome(qualities, False, decision.reason, result.plausible, ranking, [], [])
    return Outcome(
        qualities,
        True,
        decision.reason,
        result.plausible,
        result.ranking,
        result.ruled_out,
        result.warnings,
    )
