"""Hard and soft validation with explanations, and the whole hybrid step."""

from __future__ import annotations

from reasoner.kb import KnowledgeBase
from reasoner.pipeline import Mode, ReasonerConfig, validate_ranking
from reasoner.qualities import Area, AspectRatio, FeatureSet, Qualities, Thickness
from reasoner.ranking import Ranking
from reasoner.selection import SelectionRule
from reasoner.validate import SizeMeasurement, SoftParams, hard_validate, soft_validate

CUP_LIKE = Ranking.of(
    [("rubbish_bin", 0.5), ("mug", 0.55), ("rubbish_bin", 0.6), ("glass", 0.62), ("mug", 0.7)]
)
SMALL = Qualities(Area.XS, Thickness.THICK, False, AspectRatio.TTW)


def test_hard_validation_removes_classes_that_do_not_admit_the_size(kb: KnowledgeBase) -> None:
    v = hard_validate(CUP_LIKE, SMALL, FeatureSet.AREA, kb)
    assert v.ranking.labels() == ["mug", "glass", "mug"]
    assert [r.reason for r in v.ruled_out] == ["rubbish_bin: front area XS, admits medium|large"]
    assert "mug" in v.plausible and "rubbish_bin" not in v.plausible
    assert v.warnings == []


def test_hard_validation_keeps_the_ranking_when_nothing_survives(kb: KnowledgeBase) -> None:
    huge = Qualities(Area.XL, Thickness.BULKY, False, AspectRatio.WTT)
    v = hard_validate(CUP_LIKE, huge, FeatureSet.AREA, kb)
    assert v.ranking == CUP_LIKE
    assert "ML ranking is kept" in v.warnings[0]
    assert {r.label for r in v.ruled_out} == {"rubbish_bin", "mug", "glass"}


def test_more_features_rule_out_more(kb: KnowledgeBase) -> None:
    q = Qualities(Area.SMALL, Thickness.FLAT, True, AspectRatio.WTT)
    sizes = [
        len(kb.plausible({f: c for f, c in _obs(q, fs).items()}))
        for fs in (FeatureSet.AREA, FeatureSet.AREA_FLAT, FeatureSet.AREA_FLAT_AR)
    ]
    assert sizes[0] >= sizes[1] >= sizes[2]


def _obs(q: Qualities, fs: FeatureSet):  # type: ignore[no-untyped-def]
    from reasoner.validate import observed_for

    return observed_for(q, fs)


def test_soft_validation_lowers_instead_of_removing(kb: KnowledgeBase) -> None:
    m = SizeMeasurement(front_area_m2=0.004, depth_m=0.08, width_px=40, height_px=60)
    v = soft_validate(CUP_LIKE, m, SMALL, FeatureSet.AREA, kb, SoftParams(tau=0.05))
    assert sorted(v.ranking.labels()) == sorted(CUP_LIKE.labels())  # nothing removed
    assert v.ranking.top1.label == "mug"
    # each bin entry moves by tau * -ln(floor) = 0.05 * 3.91 = 0.196
    assert v.ranking.labels() == ["mug", "glass", "rubbish_bin", "mug", "rubbish_bin"]
    bin_score = next(e.score for e in v.ranking.entries if e.label == "rubbish_bin")
    assert bin_score == __import__("pytest").approx(0.5 + 0.05 * 3.912, abs=1e-3)


def test_soft_validation_near_a_bin_edge_penalises_little(kb: KnowledgeBase) -> None:
    p = SoftParams(tau=0.05)
    near = SizeMeasurement(0.048, 0.3, 50, 50)  # just below medium, rubbish bins are medium+
    far = SizeMeasurement(0.002, 0.3, 50, 50)
    q = Qualities(Area.SMALL, Thickness.THICK, False, AspectRatio.EQ)
    r = Ranking.of([("rubbish_bin", 0.5)])
    near_score = soft_validate(r, near, q, FeatureSet.AREA, kb, p).ranking.top1.score
    far_score = soft_validate(r, far, q, FeatureSet.AREA, kb, p).ranking.top1.score
    assert 0.5 < near_score < far_score


def test_pipeline_explains_selection(kb: KnowledgeBase) -> None:
    m = SizeMeasurement(0.004, 0.08, 40, 60)
    keep = ReasonerConfig(FeatureSet.AREA, Mode.HARD, SelectionRule(epsilon=0.9, min_count=2, k=5))
    out = validate_ranking(kb, CUP_LIKE, m, keep)
    assert not out.corrected and out.ranking == CUP_LIKE and out.selection_reason.startswith("kept")
    fix = ReasonerConfig(FeatureSet.AREA, Mode.HARD, SelectionRule(policy="always"))
    out = validate_ranking(kb, CUP_LIKE, m, fix)
    assert out.corrected and out.ranking.top1.label == "mug"
    assert out.qualities.area is Area.XS
