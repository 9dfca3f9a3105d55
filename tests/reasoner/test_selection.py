"""Prediction selection: the paper's rule and the evaluation scenarios."""

from __future__ import annotations

import pytest

from reasoner.errors import InvalidInput, UnknownLabels
from reasoner.ranking import Ranking, ScoreKind
from reasoner.selection import Scenario, SelectionRule, decide, decide_scenario


def _r(*pairs: tuple[str, float], kind: str = "distance") -> Ranking:
    return Ranking.of(pairs, kind)


CONFIDENT = _r(("mug", 0.03), ("mug", 0.05), ("mug", 0.06), ("glass", 0.07), ("bottle", 0.08))
PAPER = SelectionRule(epsilon=0.04, min_count=3, k=5)


def test_confident_ranking_is_kept() -> None:
    d = decide(CONFIDENT, PAPER)
    assert not d.correct
    assert "fills 3 of the top 5" in d.reason


def test_high_distance_is_corrected() -> None:
    r = _r(("mug", 0.05), ("mug", 0.05), ("mug", 0.06), ("glass", 0.07), ("bottle", 0.08))
    d = decide(r, PAPER)
    assert d.correct and "not below epsilon 0.04" in d.reason


def test_too_few_top1_entries_is_corrected() -> None:
    r = _r(("mug", 0.01), ("glass", 0.02), ("mug", 0.03), ("bottle", 0.07), ("glass", 0.08))
    d = decide(r, PAPER)
    assert d.correct and "fills only 2 of the top 5" in d.reason


def test_similarity_scores_read_the_other_way() -> None:
    r = _r(("mug", 0.97), ("mug", 0.96), ("mug", 0.95), kind="similarity")
    assert not decide(r, SelectionRule(epsilon=0.9, min_count=3, k=5)).correct
    assert decide(r, SelectionRule(epsilon=0.98, min_count=3, k=5)).correct


def test_policies_and_scenarios() -> None:
    assert decide(CONFIDENT, SelectionRule(policy="always")).correct
    assert not decide(CONFIDENT, SelectionRule(policy="never")).correct
    assert decide_scenario(CONFIDENT, Scenario.WORST, PAPER).correct
    assert not decide_scenario(CONFIDENT, Scenario.BEST, PAPER, truth="mug").correct
    assert decide_scenario(CONFIDENT, Scenario.BEST, PAPER, truth="glass").correct
    with pytest.raises(InvalidInput):
        decide_scenario(CONFIDENT, Scenario.BEST, PAPER)


def test_bad_rules_and_rankings() -> None:
    with pytest.raises(InvalidInput):
        SelectionRule(min_count=6, k=5)
    with pytest.raises(InvalidInput):
        SelectionRule(policy="sometimes")
    with pytest.raises(InvalidInput):
        Ranking((), ScoreKind.DISTANCE)
    with pytest.raises(InvalidInput):
        _r(("mug", float("nan")))
    with pytest.raises(UnknownLabels) as err:
        _r(("mug", 0.1), ("teapot", 0.2), ("unicorn", 0.3)).check_labels({"mug"})
    assert err.value.labels == ["teapot", "unicorn"]
    assert "teapot, unicorn" in str(err.value)
